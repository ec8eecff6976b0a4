"""FMI 3.0 co-simulation FMUs (compiled in the tests, tests/cfmu3.py) in simulate, check and run, alone and beside
FMI 2.0 ones in one system; every value worked out by hand."""
import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cfmu import CModel, Var, build, with_description
from orchestrator import OrchestratorError, RunFailed
from orchestrator.compliance import check_fmu
from orchestrator.execution import Execution, RunConfig
from orchestrator.observer import Recorder
from orchestrator.results import read_csv, write_csv
from orchestrator.single import SingleRun, simulate_single
from orchestrator.ssp import read_system
from test_systems import ssd

STEP = 0.1

# n counts the steps; the other outputs are functions of n, of the time and of the input u; the run ends
# when the FMU asks to, at t = 0.8 s
ALL_TYPES = CModel(
    "AllTypes",
    [Var("u", "Float64", causality="input", start=0.0, unit="m"),
     Var("half", "Float32", causality="output", unit="m"), Var("minus", "Int8", causality="output"),
     Var("big", "UInt64", causality="output"), Var("odd", "Boolean", causality="output"),
     Var("parity", "String", causality="output"), Var("blob", "Binary", causality="output", initial="exact",
                                                         start="666f6f"),
     Var("vec", "Float64", causality="output", dimensions=(3,), unit="m"),
     Var("n", "Int32", causality="output", initial="exact", start=0), Var("y", "Float64", causality="output", unit="m")],
    outputs='V(y) = 2 * V(u); V(half) = 0.5 * V(n); V(minus) = -V(n); V(big) = 4000000000LL * V(n); V(odd) = V(n) % 2;'
            ' strcpy(V(parity), V(odd) ? "odd" : "even"); A(vec)[0] = V(n); A(vec)[1] = 2 * V(n); A(vec)[2] = t;',
    step="V(n) += 1; if (t + h > 0.75) m->v.terminated = 1;",
    dependencies={"y": ["u"], "half": [], "minus": [], "big": [], "odd": [], "parity": [], "blob": [], "vec": [],
                  "n": []},
    units={"m": {"m": 1}}, stop_time=1.0, step_size=STEP, fmi_version=3)


@pytest.fixture(scope="module")
def all_types(tmp_path_factory):
    return build(ALL_TYPES, tmp_path_factory.mktemp("fmi3"))


def expected(n_rows: int) -> dict:
    n = np.arange(n_rows)
    t = n * STEP
    return {"n": n, "half": 0.5 * n, "minus": -n, "big": 4_000_000_000 * n, "odd": n % 2 == 1,
            "parity": np.where(n % 2 == 1, "odd", "even"), "vec": np.column_stack([n, 2 * n, t])}


def test_simulate_records_every_type_and_stops_where_the_fmu_asks(all_types, tmp_path):
    result = simulate_single(all_types, SingleRun(), tmp_path / "r.csv")
    assert len(result) == 9 and result["time"][-1] == pytest.approx(0.8)   # asked to terminate at 0.8 s
    for name, values in expected(9).items():
        if name == "vec":
            np.testing.assert_allclose(np.stack(result[name]), values, rtol=0, atol=1e-12)
        else:
            assert list(result[name]) == list(values), name
    assert list(result["blob"]) == ["666f6f"] * 9
    written = read_csv(tmp_path / "r.csv")
    assert list(written["parity"][:3]) == ["even", "odd", "even"] and written["big"][2] == 8e9
    assert written["vec"][2] == "2.0 4.0 0.2"   # an array: its elements separated by spaces


def reference_of(rows: int) -> np.ndarray:
    values = expected(rows)
    reference = np.zeros(rows, dtype=[("time", "f8"), ("n", "f8"), ("minus", "f8"), ("odd", "?"), ("parity", "O"),
                                      ("vec", "O"), ("blob", "O")])
    reference["time"] = np.arange(rows) * STEP
    for name in ("n", "minus", "odd", "parity"):
        reference[name] = values[name]
    reference["vec"] = [" ".join(repr(float(x)) for x in row) for row in values["vec"]]
    reference["blob"] = "666f6f"
    return reference


def test_check_passes_a_sound_fmi3_fmu_with_its_reference(all_types, tmp_path):
    write_csv(tmp_path / "AllTypes_out.csv", reference_of(9))
    findings = check_fmu(all_types, tmp_path, strict=True)
    assert [f for f in findings if f.severity != "info"] == []
    assert any(f.message.startswith("the FMU asked to terminate at t = 0.8 s") and f.section == "FMI 3.0, 4.2.1"
               for f in findings)


@pytest.mark.parametrize("column, row, wrong", [("n", 3, 9), ("parity", 2, "odd"), ("vec", 4, "4.0 8.0 0.5")])
def test_check_compares_fmi3_types_and_arrays(all_types, tmp_path, column, row, wrong):
    reference = reference_of(9)
    reference[column][row] = wrong
    write_csv(tmp_path / "AllTypes_out.csv", reference)
    errors = [f for f in check_fmu(all_types, tmp_path) if f.severity == "error"]
    assert len(errors) == 1 and f"'{column}" in errors[0].message


@pytest.mark.parametrize("defect, text, section", [
    ("reset-keeps-state", "after fmi3Reset the run differs", "FMI 3.0, 2.3.1"),
    ("serialize-loses-state", "serialized state", "FMI 3.0, 2.2.7.4"),
    ("wrong-guid", "instantiation failed", "FMI 3.0, 2.3.1"),
    ("no-state-checks", "fmi3DoStep before initialization returned OK", "FMI 3.0, 2.3"),
    ("set-state-ignored", "after setting a state got earlier, the run does not continue", "FMI 3.0, 2.2.7.4"),
    ("nondeterministic", "a second run in a fresh instance differs from the first", ""),
])
def test_check_finds_the_defects_of_an_fmi3_fmu(tmp_path, defect, text, section):
    fmu = build(dataclasses.replace(ALL_TYPES, defects={defect}), tmp_path)
    findings = check_fmu(fmu, strict=True)
    assert any(text in f.message and f.section == section for f in findings), "\n".join(map(str, findings))


# -- a system of both versions --------------------------------------------------------------------------

GAIN2 = CModel("Gain2", [Var("u", causality="input", start=0.0, unit="mm"), Var("k", causality="parameter", start=3.0),
                         Var("count", "Integer", causality="input", start=0), Var("y", causality="output", unit="mm"),
                         Var("twice", "Integer", causality="output")],
               outputs="V(y) = V(k) * V(u); V(twice) = 2 * V(count);", dependencies={"y": ["u"], "twice": ["count"]},
               units={"mm": {"m": 1, "factor": 0.001}})


def mixed_system(folder):
    build(ALL_TYPES, folder)
    build(GAIN2, folder)
    return ssd(folder, '''\
        <ssd:System name="Root">
          <ssd:Elements>
            <ssd:Component name="A" source="AllTypes.fmu">
              <ssd:Connectors>
                <ssd:Connector name="u" kind="input"><ssc:Real unit="m"/></ssd:Connector>
                <ssd:Connector name="y" kind="output"><ssc:Real unit="m"/></ssd:Connector>
                <ssd:Connector name="n" kind="output"><ssc:Integer/></ssd:Connector>
              </ssd:Connectors>
              <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="p">
                <ssv:Parameters><ssv:Parameter name="u"><ssv:Real value="0.25"/></ssv:Parameter></ssv:Parameters>
              </ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
            </ssd:Component>
            <ssd:Component name="G" source="Gain2.fmu">
              <ssd:Connectors>
                <ssd:Connector name="u" kind="input"><ssc:Real unit="mm"/></ssd:Connector>
                <ssd:Connector name="count" kind="input"><ssc:Integer/></ssd:Connector>
              </ssd:Connectors>
            </ssd:Component>
          </ssd:Elements>
          <ssd:Connections>
            <ssd:Connection startElement="A" startConnector="y" endElement="G" endConnector="u"/>
            <ssd:Connection startElement="A" startConnector="n" endElement="G" endConnector="count"/>
          </ssd:Connections>
        </ssd:System>
        <ssd:Units>
          <ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>
          <ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>
        </ssd:Units>
        <ssd:DefaultExperiment startTime="0" stopTime="1"/>
    ''', name="mixed")


def test_a_system_mixes_fmi2_and_fmi3_components(tmp_path):
    recorder = Recorder()
    with read_system(mixed_system(tmp_path)) as system:
        execution = Execution(system, RunConfig(step=STEP))
        try:
            steps = execution.run([recorder])
            notes = [text for _, text in execution.warnings()]
        finally:
            execution.close()
    result = recorder.result
    # A asks to terminate after the step to 0.8 s: the run ends at the communication point before
    assert steps == 7 and execution.terminated.instance == "A" and "terminateSimulation" in str(execution.terminated)
    n = np.arange(8)
    assert list(result["A.n"]) == list(n) and result["A.n"].dtype.kind == "i"
    np.testing.assert_array_equal(result["G.twice"], 2 * n)
    np.testing.assert_allclose(result["G.y"], 3.0 * 500.0)   # y = 2 u = 0.5 m = 500 mm, times k = 3
    assert list(result["A.parity"][:2]) == ["even", "odd"] and result["A.odd"].dtype == bool
    assert any("not recorded" in note and "A.blob (Binary)" in note and "A.vec (an array)" in note for note in notes)


def test_arrays_and_binaries_are_not_exchanged_in_a_system(tmp_path):
    build(ALL_TYPES, tmp_path)
    path = ssd(tmp_path, '''\
        <ssd:System name="Root">
          <ssd:Elements><ssd:Component name="A" source="AllTypes.fmu"/></ssd:Elements>
        </ssd:System>
        <ssd:DefaultExperiment startTime="0" stopTime="1"/>
    ''', name="arrays")
    for name, message in (("A.vec", "A.vec: an array; arrays are not exchanged in systems"),
                          ("A.blob", "A.blob: Binary values cannot be exchanged")):
        with read_system(path) as system, pytest.raises(OrchestratorError, match=message):
            execution = Execution(system, RunConfig(step=STEP))
            try:
                execution.run([Recorder([name])])
            finally:
                execution.close()


# -- clocks: declared by FMI 3.0 co-simulation FMUs, ticking without a value ------------------------------------

# n counts the steps; tick is a clock of constant interval (its value cannot be read: fmi3GetClock fails)
TICKING = CModel("Ticking", [Var("tick", "Clock", causality="output"),
                             Var("n", "Int32", causality="output", initial="exact", start=0)],
                 step="V(n) += 1;", dependencies={"tick": [], "n": []}, stop_time=0.3, step_size=STEP, fmi_version=3)


@pytest.fixture(scope="module")
def ticking(tmp_path_factory):
    return build(TICKING, tmp_path_factory.mktemp("clock"))


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_a_single_run_ends_where_an_output_becomes_infinite_and_keeps_what_it_recorded(tmp_path, fmi_version):
    real = "Real" if fmi_version == 2 else "Float64"
    blowup = CModel(f"Blowup{fmi_version}", [Var("k", real, "parameter", start=1.0), Var("y", real, causality="output"),
                                            Var("steps", "Integer" if fmi_version == 2 else "Int32", "output")],
                    outputs="V(y) = t < 0.25 ? t : V(k) / (t - t); V(steps) = (int)(t * 10.0 + 0.5);",
                    dependencies={"y": [], "steps": []}, stop_time=1.0, step_size=0.1, fmi_version=fmi_version)
    fmu = build(blowup, tmp_path)
    with pytest.raises(RunFailed) as failed:   # as a system's run does (exit status 1)
        simulate_single(fmu, SingleRun(start_values={"k": "-2"}), tmp_path / "r.csv")
    partial = tmp_path / "r.partial.csv"
    assert str(failed.value) == f"{fmu}: y became -inf at t = 0.3 s (results up to then in {partial})"
    kept = read_csv(partial)
    assert list(kept["steps"]) == [0, 1, 2, 3] and list(kept["y"][:3]) == pytest.approx([0.0, 0.1, 0.2])
    assert not (tmp_path / "r.csv").exists()


def test_a_single_run_records_every_output_but_a_clock(ticking, tmp_path):
    result = simulate_single(ticking, SingleRun(), tmp_path / "r.csv")
    assert result.dtype.names == ("time", "n") and list(result["n"]) == [0, 1, 2, 3]
    assert read_csv(tmp_path / "r.csv").dtype.names == ("time", "n")


@pytest.mark.parametrize("asked, message", [
    (("n", "tick"), "'tick' is a clock: it ticks and has no value to record"),
    (("n", "nothing"), "no variable 'nothing' to record"),
])
def test_a_single_run_asked_to_record_what_has_no_value_says_so_before_it_starts(ticking, tmp_path, asked, message):
    with pytest.raises(OrchestratorError) as refused:
        simulate_single(ticking, SingleRun(outputs=asked), tmp_path / "r.csv")
    assert str(refused.value) == f"{ticking}: {message}"
    assert list(tmp_path.iterdir()) == []   # nothing written, not even a partial file


def test_a_system_records_every_output_but_a_clock_and_says_which_it_left(ticking):
    path = ssd(ticking.parent, '''\
        <ssd:System name="Root">
          <ssd:Elements><ssd:Component name="T" source="Ticking.fmu"/></ssd:Elements>
        </ssd:System>''', name="ticking")
    recorder = Recorder()
    with read_system(path) as system:
        execution = Execution(system, RunConfig())
        try:
            assert execution.output_variables() == ["T.n"] and execution.unrecorded_outputs() == ["T.tick (Clock)"]
            execution.run([recorder])
        finally:
            execution.close()
    assert list(recorder.result.dtype.names) == ["time", "T.n"] and list(recorder.result["T.n"]) == [0, 1, 2, 3]


def test_check_passes_an_fmu_with_a_clock_against_its_reference_without_the_clock(ticking, tmp_path):
    reference = np.zeros(4, dtype=[("time", "f8"), ("n", "f8")])
    reference["time"], reference["n"] = np.arange(4) * STEP, np.arange(4)
    write_csv(tmp_path / "Ticking_out.csv", reference)
    findings = check_fmu(ticking, tmp_path, strict=True)
    assert [f for f in findings if f.severity != "info"] == []
    reference["n"][2] = 7
    write_csv(tmp_path / "Ticking_out.csv", reference)
    errors = [f.message for f in check_fmu(ticking, tmp_path) if f.severity == "error"]
    assert len(errors) == 1 and "'n'" in errors[0]


# -- FMUs without a co-simulation interface, named for what they have --------------------------------------

def with_interfaces(fmu, interfaces, into):
    """A copy of ``fmu`` whose model description offers ``interfaces`` (element names) instead of CoSimulation."""
    def edit(text):
        start = text.index("<CoSimulation ")
        element = text[start:text.index("/>", start) + 2]
        return text.replace(element, "".join(element.replace("CoSimulation", i) for i in interfaces))
    return with_description(fmu, edit, into / f"{fmu.stem}_{'_'.join(interfaces) or 'none'}.fmu")


@pytest.mark.parametrize("fmi_version, interfaces, kind", [
    (2, ["ModelExchange"], "a model-exchange"),
    (3, ["ModelExchange"], "a model-exchange"),
    (3, ["ScheduledExecution"], "a scheduled-execution"),   # like the Reference FMUs' Clocks
    (3, ["ModelExchange", "ScheduledExecution"], "a model-exchange and scheduled-execution"),
    (3, [], "an interface-less"),
])
def test_an_fmu_without_a_co_simulation_interface_is_named_for_what_it_has(tmp_path, fmi_version, interfaces, kind):
    plain = CModel(f"Plain{fmi_version}", [Var("y", "Real" if fmi_version == 2 else "Float64", causality="output")],
                   outputs="V(y) = 1.0;", dependencies={"y": []}, fmi_version=fmi_version)
    fmu = with_interfaces(build(plain, tmp_path), interfaces, tmp_path)
    with pytest.raises(OrchestratorError) as refused:
        simulate_single(fmu, SingleRun(), tmp_path / "r.csv")
    assert str(refused.value) == f"{fmu}: {kind} FMU; only FMI 2.0 and 3.0 co-simulation FMUs are supported"


# -- 64-bit integers: the engine holds numbers as doubles, exact up to 2^53 ---------------------------------------

# W counts up from its parameter by one a step, as an Int64 and a UInt64; E echoes an Int64 input
COUNTER64 = CModel("Counter64", [Var("base", "Int64", "parameter", start=0), Var("ubase", "UInt64", "parameter", start=0),
                                 Var("signed", "Int64", "output"), Var("unsigned", "UInt64", "output")],
                   outputs="V(signed) = V(base) + (long long)(t * 10.0 + 0.5);"
                           " V(unsigned) = V(ubase) + (unsigned long long)(t * 10.0 + 0.5);",
                   dependencies={"signed": [], "unsigned": []}, stop_time=0.5, step_size=STEP, fmi_version=3)
ECHO64 = CModel("Echo64", [Var("u", "Int64", causality="input", start=0), Var("y", "Int64", causality="output")],
                outputs="V(y) = V(u);", dependencies={"y": ["u"]}, stop_time=0.5, step_size=STEP, fmi_version=3)


@pytest.fixture(scope="module")
def counting64(tmp_path_factory):
    folder = tmp_path_factory.mktemp("wide")
    build(COUNTER64, folder)
    build(ECHO64, folder)
    return ssd(folder, '''\
        <ssd:System name="Root">
          <ssd:Elements><ssd:Component name="W" source="Counter64.fmu"/><ssd:Component name="E" source="Echo64.fmu"/>
          </ssd:Elements>
          <ssd:Connections><ssd:Connection startElement="W" startConnector="signed" endElement="E" endConnector="u"/>
          </ssd:Connections>
        </ssd:System>''', name="wide")


def run_counting(path, values):
    recorder = Recorder()
    with read_system(path) as system:
        execution = Execution(system, RunConfig(step=STEP, values=values))
        try:
            execution.run([recorder])
            return recorder.result, None
        except OrchestratorError as e:   # RunFailed once stepping, else a failed initialization
            return recorder.result, str(e)
        finally:
            execution.close()


@pytest.mark.parametrize("values", [{"W.base": str(2 ** 53 - 5), "W.ubase": str(2 ** 53 - 5)},
                                    {"W.base": str(-2 ** 53)}], ids=["up to 2^53", "down to -2^53"])
def test_64_bit_integers_up_to_2_53_are_exchanged_and_recorded_exactly(counting64, values):
    result, failed = run_counting(counting64, values)
    base = int(values["W.base"])
    assert failed is None and [int(v) for v in result["E.y"]] == [base + k for k in range(6)]
    assert [int(v) for v in result["W.signed"]] == [base + k for k in range(6)]


@pytest.mark.parametrize("variable, base, at, value", [
    ("W.base", 2 ** 53 - 2, 0.3, 2 ** 53 + 1),              # 2^53 + 1 would pass on as 2^53
    ("W.base", -2 ** 63, 0.0, -2 ** 63),
    ("W.ubase", 2 ** 64 - 8, 0.0, 2 ** 64 - 8),             # as a double 2^64, which a UInt64 cannot take: 0
], ids=["beyond 2^53", "the least Int64", "near the largest UInt64"])
def test_a_64_bit_integer_beyond_2_53_stops_the_run_naming_it_and_keeps_the_rows_before(counting64, variable, base,
                                                                                          at, value):
    result, failed = run_counting(counting64, {variable: str(base)})
    output = "W.signed" if variable == "W.base" else "W.unsigned"
    assert f"{output} = {value} at t = {at:g} s: outside +-2^53, the integers the engine passes on and records " \
           f"exactly" in failed
    if at == 0.0:   # read when the outputs are first exchanged, before any row
        assert f"system.ssd: initialization failed: {output} = " in failed
        return
    assert len(result) == round(at / STEP)   # the rows up to the step before, exact
    assert [int(v) for v in result["W.signed"]] == [base + k for k in range(len(result))]


# -- Binary start values: given in hexadecimal (an SSV's ssv:Binary, a run's value), set as bytes ------------------

BLOB = CModel("Blob", [Var("blob", "Binary", causality="parameter", start="00"),
                       Var("size", "Int32", causality="output"), Var("first", "Int32", causality="output")],
              outputs="V(size) = (int)L(blob); V(first) = L(blob) ? (unsigned char)V(blob)[0] : -1;",
              dependencies={"size": [], "first": []}, stop_time=0.2, step_size=STEP, fmi_version=3)


def blob_system(folder, bound: str):
    """A system of one Blob FMU, B, its parameter bound to the SSV value element ``bound`` (none if empty)."""
    build(BLOB, folder)
    binding = (f'<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" '
               f'name="p"><ssv:Parameters><ssv:Parameter name="blob">{bound}</ssv:Parameter></ssv:Parameters>'
               f'</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>') if bound else ""
    return ssd(folder, f'''\
        <ssd:System name="Root">
          <ssd:Elements><ssd:Component name="B" source="Blob.fmu">{binding}</ssd:Component></ssd:Elements>
        </ssd:System>''', name="blob")


@pytest.mark.parametrize("bound, values, size, first", [
    ("", {}, 1, 0),                                     # the FMU's start
    ('<ssv:Binary value="CAFE01"/>', {}, 3, 0xCA),      # an SSV's xs:hexBinary
    ('<ssv:Binary value="CAFE01"/>', {"B.blob": "ff"}, 1, 0xFF),   # the run's value over the binding
])
def test_a_binary_parameter_takes_its_value_in_hexadecimal_from_a_binding_or_the_run(tmp_path, bound, values, size,
                                                                                      first):
    path = blob_system(tmp_path, bound)
    recorder = Recorder()
    with read_system(path) as system:
        execution = Execution(system, RunConfig(step=STEP, values=values))
        try:
            execution.run([recorder])
        finally:
            execution.close()
    assert list(recorder.result["B.size"]) == [size] * 3 and list(recorder.result["B.first"]) == [first] * 3


def test_simulate_sets_a_binary_given_in_hexadecimal(tmp_path):
    result = simulate_single(build(BLOB, tmp_path), SingleRun(start_values={"blob": "01ff"}))
    assert list(result["size"]) == [2] * 3 and list(result["first"]) == [1] * 3


def test_info_shows_a_binary_in_hexadecimal_as_the_ssv_gives_it(tmp_path):
    path = blob_system(tmp_path, '<ssv:Binary value="CAFE01"/>')
    shown = subprocess.run([sys.executable, "-m", "orchestrator", "info", str(path)], capture_output=True, text=True,
                           cwd=Path(__file__).resolve().parents[2])
    assert shown.returncode == 0 and "values set:\n  B.blob = cafe01\n" in shown.stdout
