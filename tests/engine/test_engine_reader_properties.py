"""Every reader of the engine on generated and mutated input: nothing but the engine's own error comes out,
and what the writers write reads back as it was (hypothesis)."""
import string
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orchestrator import OrchestratorError
from orchestrator.results import ResultFile, read_csv, write_csv
from orchestrator.ssp import (LinearTransformation, MappingEntry, MappingTransformation, Parameter, ParameterMapping,
                              ParameterSet, read_ssm, read_ssv, read_system)
from orchestrator.ssp_writer import write_ssm, write_ssv

PROPERTIES = settings(max_examples=int(__import__("os").environ.get("PROPERTY_EXAMPLES", "60")), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

names = st.text(string.ascii_letters + string.digits + "_.[]", min_size=1, max_size=12).filter(
    lambda n: n.strip() == n and n != "time")
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
texts = st.text(st.characters(blacklist_categories=("Cs", "Cc")), max_size=20)


def parameters():
    real = st.builds(lambda n, v: Parameter(n, "Real", v, None), names, finite)
    integer = st.builds(lambda n, v: Parameter(n, "Integer", v), names, st.integers(-2**31, 2**31 - 1))
    boolean = st.builds(lambda n, v: Parameter(n, "Boolean", v), names, st.booleans())
    text = st.builds(lambda n, v: Parameter(n, "String", v), names, texts)
    return st.lists(st.one_of(real, integer, boolean, text), max_size=8, unique_by=lambda p: p.name)


@PROPERTIES
@given(parameters())
def test_a_written_parameter_set_reads_back_as_it_was(tmp_path, params):
    path = write_ssv(ParameterSet("p", tuple(params)), tmp_path / "p.ssv")
    again = read_ssv(path)
    assert [(p.name, p.type, p.value) for p in again.parameters] == [(p.name, p.type, p.value) for p in params]


transformations = st.one_of(st.none(), st.builds(LinearTransformation, finite, finite),
                            st.builds(lambda pairs: MappingTransformation("Integer", tuple(pairs)),
                                      st.lists(st.tuples(st.integers(-100, 100), st.integers(-100, 100)), min_size=1,
                                               max_size=4)))


@PROPERTIES
@given(st.lists(st.builds(MappingEntry, names, names, transformations, st.booleans()), max_size=6))
def test_a_written_parameter_mapping_reads_back_as_it_was(tmp_path, entries):
    path = write_ssm(ParameterMapping(tuple(entries)), tmp_path / "m.ssm")
    assert read_ssm(path).entries == tuple(entries)


def mutated(text: str):
    """Text with a few random edits: characters deleted, inserted or replaced, lines swapped or cut."""
    def apply(edits):
        out = text
        for kind, where, what in edits:
            i = where % (len(out) + 1)
            if kind == 0:
                out = out[:i] + out[i + 1:]
            elif kind == 1:
                out = out[:i] + what + out[i:]
            elif kind == 2:
                out = out[:i] + what + out[i + len(what):]
            else:
                out = out[:i]
        return out
    return st.lists(st.tuples(st.integers(0, 3), st.integers(0, 10**6), st.text(max_size=3)), min_size=1,
                    max_size=4).map(apply)


SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="t">
  <ssd:System name="Root">
    <ssd:Connectors><ssd:Connector name="k" kind="parameter"><ssc:Real unit="m"/></ssd:Connector></ssd:Connectors>
    <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
      <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
        <ssv:Parameter name="k"><ssv:Real value="2.5" unit="m"/></ssv:Parameter>
      </ssv:Parameters></ssv:ParameterSet>
    </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="A" source="a%20b.fmu"><ssd:Connectors>
        <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors></ssd:Component>
      <ssd:System name="Sub"><ssd:Connectors><ssd:Connector name="u" kind="input"><ssc:Integer/></ssd:Connector>
      </ssd:Connectors></ssd:System>
    </ssd:Elements>
    <ssd:Connections><ssd:Connection startElement="A" startConnector="y" endElement="Sub" endConnector="u">
      <ssc:LinearTransformation factor="2" offset="1"/></ssd:Connection></ssd:Connections>
  </ssd:System>
  <ssd:Units><ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit></ssd:Units>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
"""


def test_the_ssd_the_mutations_start_from_reads():
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "s.ssd").write_text(SSD)
        system = read_system(Path(tmp) / "s.ssd")
        assert system.system.connectors[0].name == "k" and system.connections[0].transformation.factor == 2.0


@PROPERTIES
@given(mutated(SSD))
def test_a_mutated_ssd_gives_the_system_or_the_engines_error(tmp_path, text):
    (tmp_path / "s.ssd").write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        read_system(tmp_path / "s.ssd")
    except OrchestratorError as e:
        assert "\n" not in str(e).strip() or "s.ssd" in str(e)


SSV = write_ssv.__module__ and """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="p">
  <ssv:Parameters>
    <ssv:Parameter name="a"><ssv:Real value="1.5" unit="km/h"/></ssv:Parameter>
    <ssv:Parameter name="b"><ssv:Integer value="3"/></ssv:Parameter>
    <ssv:Parameter name="c"><ssv:Boolean value="true"/></ssv:Parameter>
    <ssv:Parameter name="d"><ssv:Enumeration value="fast"/></ssv:Parameter>
  </ssv:Parameters>
  <ssv:Units><ssc:Unit name="km/h"><ssc:BaseUnit m="1" s="-1" factor="0.2777777777777778"/></ssc:Unit></ssv:Units>
</ssv:ParameterSet>
"""


@PROPERTIES
@given(mutated(SSV))
def test_a_mutated_ssv_gives_the_set_or_the_engines_error(tmp_path, text):
    (tmp_path / "p.ssv").write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        read_ssv(tmp_path / "p.ssv")
    except OrchestratorError:
        pass


@PROPERTIES
@given(mutated('<?xml version="1.0"?><ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructure'
               'ParameterMapping" xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0">'
               '<ssm:MappingEntry source="a" target="b"><ssc:LinearTransformation factor="2"/></ssm:MappingEntry>'
               '</ssm:ParameterMapping>'))
def test_a_mutated_ssm_gives_the_mapping_or_the_engines_error(tmp_path, text):
    (tmp_path / "m.ssm").write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        read_ssm(tmp_path / "m.ssm")
    except OrchestratorError:
        pass


columns = st.lists(names, min_size=1, max_size=5, unique=True)


@PROPERTIES
@given(columns, st.integers(0, 20), st.data())
def test_a_written_result_reads_back_as_it_was(tmp_path, column_names, rows, data):
    kinds = data.draw(st.lists(st.sampled_from(["f8", "i8", "?", "O"]), min_size=len(column_names),
                               max_size=len(column_names)))
    result = np.zeros(rows, dtype=[("time", "f8")] + list(zip(column_names, kinds)))
    result["time"] = np.arange(rows) * 0.1
    for name, kind in zip(column_names, kinds):
        values = {"f8": finite, "i8": st.integers(-2**53, 2**53), "?": st.booleans(),
                  "O": st.text(string.printable, max_size=8).filter(lambda t: not _is_number(t))}[kind]
        result[name] = data.draw(st.lists(values, min_size=rows, max_size=rows)) if rows else []
    for path in (write_csv(tmp_path / "a.csv", result), _streamed(tmp_path / "b.csv", result)):
        again = read_csv(path)
        assert list(again.dtype.names) == list(result.dtype.names) and len(again) == rows
        for name, kind in zip(result.dtype.names, ["f8", *kinds]):
            if kind == "O" and rows and any(result[name]):
                assert list(again[name]) == list(result[name])
            elif kind != "O":
                assert np.array_equal(again[name].astype(float), result[name].astype(float))


def _is_number(text):
    try:
        float(text)
        return True
    except ValueError:
        return text.strip().lower() in ("true", "false") or text.strip() == ""


def _streamed(path, result):
    file = ResultFile(path, list(result.dtype.names))
    for row in result:
        file.write(row.tolist())
    return file.complete()


@PROPERTIES
@given(mutated('"time","x","flag","label"\n0.0,1.5,1,"a"\n0.1,2.5,0,"b"\n0.2,3.5,1,"c,d"\n'))
def test_a_mutated_result_gives_the_array_or_one_error_line(tmp_path, text):
    (tmp_path / "r.csv").write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        data = read_csv(tmp_path / "r.csv")
    except ValueError as e:
        assert "r.csv" in str(e)
    else:
        assert data.dtype.names[0] == "time" and np.all(np.diff(data["time"]) >= 0)
