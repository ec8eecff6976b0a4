"""The SSP reader's object model: documents holding every element the reader keeps, read into exactly the
structure written out by hand.

The other engine tests run what they read; here the typed object model itself is compared whole
(dataclass equality: every kept field), so that a value read wrongly and never used by a run, or
used only by the SSD writer, is seen too; and the writer's SSD and .ssp archive read back into the
structure they were written from.
"""
import dataclasses
import nturl2path
import urllib.parse
import urllib.request
import zipfile
from pathlib import Path

import pytest
from lxml import etree

from orchestrator import OrchestratorError, ssp
from orchestrator.ssp import (Component, Connection, Connector, DefaultExperiment, Enumeration, LinearTransformation,
                              MappingEntry, MappingTransformation, Parameter, ParameterBinding, ParameterMapping,
                              ParameterSet, System, SystemStructure, read_system, resolve_uri)
from orchestrator.ssp_writer import pack_ssp, write_ssd
from orchestrator.units import UnitDefinition
from ssd_text import HEAD, TAIL, schema_problems, values

OSP = 'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"'
OMS = 'xmlns:oms="https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"'

SSV = '''<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="tyres">
  <ssv:Parameters>
    <ssv:Parameter name="stiffness"><ssv:Real value="1.5e5" unit="kN/rad"/></ssv:Parameter>
    <ssv:Parameter name="axles"><ssv:Integer value="3"/></ssv:Parameter>
    <ssv:Parameter name="winter"><ssv:Boolean value="true"/></ssv:Parameter>
    <ssv:Parameter name="label"><ssv:String value="N3 truck"/></ssv:Parameter>
    <ssv:Parameter name="mode"><ssv:Enumeration value="fast"/></ssv:Parameter>
  </ssv:Parameters>
  <ssv:Units>
    <ssc:Unit name="kN/rad"><ssc:BaseUnit kg="1" m="1" s="-2" rad="-1" factor="1000"/></ssc:Unit>
  </ssv:Units>
</ssv:ParameterSet>
'''

SSM = '''<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0">
  <ssm:MappingEntry source="stiffness" target="c_alpha"><ssc:LinearTransformation factor="0.5" offset="2"/></ssm:MappingEntry>
  <ssm:MappingEntry source="axles" target="n" suppressUnitConversion="true"/>
  <ssm:MappingEntry source="mode" target="m">
    <ssc:EnumerationMappingTransformation>
      <ssc:MapEntry source="fast" target="slow"/><ssc:MapEntry source="slow" target="fast"/>
    </ssc:EnumerationMappingTransformation>
  </ssm:MappingEntry>
</ssm:ParameterMapping>
'''

BODY = '''
  <ssd:System name="Truck" description="a truck and its driver">
    <ssd:Connectors>
      <ssd:Connector name="speed" kind="input"><ssc:Real unit="km/h"/></ssd:Connector>
      <ssd:Connector name="gear" kind="output"><ssc:Enumeration name="Mode"/></ssd:Connector>
      <ssd:Connector name="mass" kind="parameter"><ssc:Real/></ssd:Connector>
      <ssd:Connector name="load" kind="calculatedParameter"><ssc:Integer/></ssd:Connector>
      <ssd:Connector name="bus" kind="inout"><ssc:String/></ssd:Connector>
    </ssd:Connectors>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding>
        <ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="inline">
            <ssv:Parameters><ssv:Parameter name="mass"><ssv:Real value="4e4"/></ssv:Parameter></ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues>
        <ssd:ParameterMapping>
          <ssm:ParameterMapping version="1.0">
            <ssm:MappingEntry source="mass" target="Tyres.m">
              <ssc:IntegerMappingTransformation><ssc:MapEntry source="1" target="2"/></ssc:IntegerMappingTransformation>
            </ssm:MappingEntry>
          </ssm:ParameterMapping>
        </ssd:ParameterMapping>
      </ssd:ParameterBinding>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="Tyres" source="parts/tyres%20v2.fmu" type="application/x-fmu-sharedlibrary" implementation="CoSimulation">
        <ssd:Connectors>
          <ssd:Connector name="c_alpha" kind="parameter"><ssc:Real unit="N/rad"/></ssd:Connector>
          <ssd:Connector name="slip" kind="output"><ssc:Boolean/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="tyres.ssv" prefix="front.">
            <ssd:ParameterMapping source="tyres.ssm"/>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:System name="Cab">
        <ssd:Connectors><ssd:Connector name="warning" kind="output"><ssc:Boolean/></ssd:Connector></ssd:Connectors>
        <ssd:Elements>
          <ssd:Component name="Driver" source="../driver.fmu">
            <ssd:Connectors><ssd:Connector name="alarm" kind="output"><ssc:Boolean/></ssd:Connector></ssd:Connectors>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections><ssd:Connection startElement="Driver" startConnector="alarm" endConnector="warning"/></ssd:Connections>
      </ssd:System>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startConnector="speed" endElement="Tyres" endConnector="c_alpha" suppressUnitConversion="true">
        <ssc:LinearTransformation factor="3.6" offset="-1"/>
      </ssd:Connection>
      <ssd:Connection startElement="" startConnector="mass" endElement="Tyres" endConnector="c_alpha">
        <ssc:LinearTransformation/>
      </ssd:Connection>
      <ssd:Connection startElement="Cab" startConnector="warning" endElement="Tyres" endConnector="slip">
        <ssc:BooleanMappingTransformation>
          <ssc:MapEntry source="true" target="false"/><ssc:MapEntry source="0" target="1"/>
        </ssc:BooleanMappingTransformation>
      </ssd:Connection>
      <ssd:Connection startElement="Tyres" startConnector="slip" endConnector="gear"/>
    </ssd:Connections>
    <ssd:Annotations>
      <ssc:Annotation type="org.openmodelica">
        <oms:Annotations><oms:SimulationInformation><oms:FixedStepMaster stepSize="0.05"/></oms:SimulationInformation>
        </oms:Annotations>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:System>
  <ssd:Enumerations>
    <ssc:Enumeration name="Mode"><ssc:Item name="slow" value="1"/><ssc:Item name="fast" value="2"/></ssc:Enumeration>
    <ssc:Enumeration name="Light"><ssc:Item name="off" value="0"/></ssc:Enumeration>
  </ssd:Enumerations>
  <ssd:Units>
    <ssc:Unit name="km/h"><ssc:BaseUnit m="1" s="-1" factor="0.2777777777777778"/></ssc:Unit>
    <ssc:Unit name="degF"><ssc:BaseUnit K="1" factor="0.5555555555555556" offset="255.37222222222223"/></ssc:Unit>
    <ssc:Unit name="1"><ssc:BaseUnit/></ssc:Unit>
  </ssd:Units>
  {experiment}
'''

OSP_EXPERIMENT = '''<ssd:DefaultExperiment startTime="0.5" stopTime="4">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.01"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>'''


def write(folder: Path, experiment: str, version: str = "1.0") -> Path:
    (folder / "tyres.ssv").write_text(SSV)
    (folder / "tyres.ssm").write_text(SSM)
    path = folder / "rich.ssd"
    head = HEAD.format(name="rich", version=version).replace(f' version="{version}" name=',
                                                            f' {OSP} {OMS} version="{version}" name=')
    path.write_text(head + BODY.format(experiment=experiment) + TAIL)
    return path


def expected(path: Path, experiment: DefaultExperiment) -> SystemStructure:
    tyres_set = ParameterSet("tyres", (
        Parameter("stiffness", "Real", 1.5e5, "kN/rad"), Parameter("axles", "Integer", 3),
        Parameter("winter", "Boolean", True), Parameter("label", "String", "N3 truck"),
        Parameter("mode", "Enumeration", "fast")),
        units=(UnitDefinition("kN/rad", (1, 1, -2, 0, 0, 0, 0, -1), 1000.0),))
    tyres_mapping = ParameterMapping((
        MappingEntry("stiffness", "c_alpha", LinearTransformation(0.5, 2.0)),
        MappingEntry("axles", "n", None, True),
        MappingEntry("mode", "m", MappingTransformation("Enumeration", (("fast", "slow"), ("slow", "fast"))))),
        str(path.parent / "tyres.ssm"))
    tyres = Component("Tyres", "parts/tyres%20v2.fmu", (
        Connector("c_alpha", "parameter", "Real", "N/rad"), Connector("slip", "output", "Boolean")),
        (ParameterBinding(tyres_set, "tyres.ssv", "front.", tyres_mapping, "tyres.ssm"),))
    cab = System("Cab", (Component("Driver", "../driver.fmu", (Connector("alarm", "output", "Boolean"),)),),
                 (Connector("warning", "output", "Boolean"),), (Connection("Driver", "alarm", None, "warning"),))
    inline = ParameterBinding(ParameterSet("inline", (Parameter("mass", "Real", 4e4),)), None, "",
                              ParameterMapping((MappingEntry("mass", "Tyres.m",
                                                             MappingTransformation("Integer", ((1, 2),))),),
                                               str(path)))
    root = System("Truck", (tyres, cab), (
        Connector("speed", "input", "Real", "km/h"), Connector("gear", "output", "Enumeration", None, "Mode"),
        Connector("mass", "parameter", "Real"), Connector("load", "calculatedParameter", "Integer"),
        Connector("bus", "inout", "String")), (
        Connection(None, "speed", "Tyres", "c_alpha", LinearTransformation(3.6, -1.0), True),
        Connection(None, "mass", "Tyres", "c_alpha", LinearTransformation(1.0, 0.0)),
        Connection("Cab", "warning", "Tyres", "slip", MappingTransformation("Boolean", ((True, False), (False, True)))),
        Connection("Tyres", "slip", None, "gear")),
        (inline,), "a truck and its driver", 0.05)
    units = (UnitDefinition("km/h", (0, 1, -1, 0, 0, 0, 0, 0), 0.2777777777777778),
             UnitDefinition("degF", (0, 0, 0, 0, 1, 0, 0, 0), 0.5555555555555556, 255.37222222222223),
             UnitDefinition("1"))
    enumerations = (Enumeration("Mode", (("slow", 1), ("fast", 2))), Enumeration("Light", (("off", 0),)))
    return SystemStructure("rich", root, experiment, path, units, enumerations, "1.0")


@pytest.mark.parametrize("experiment, default", [
    (OSP_EXPERIMENT, DefaultExperiment(0.5, 4.0, 0.01)),                   # libcosim's step, over OMSimulator's
    ('<ssd:DefaultExperiment stopTime="2"/>', DefaultExperiment(None, 2.0, 0.05)),   # OMSimulator's step
    ("", DefaultExperiment(None, None, 0.05)),
], ids=["osp-step", "oms-step", "no-experiment"])
def test_a_document_reads_into_the_structure_it_describes(tmp_path, experiment, default):
    path = write(tmp_path, experiment)
    with read_system(path) as structure:
        assert structure == expected(path, default)
        assert structure.files == (path, tmp_path / "tyres.ssv", tmp_path / "tyres.ssm")
        assert structure.where() == str(path)


@pytest.mark.parametrize("experiment, default", [
    (OSP_EXPERIMENT, DefaultExperiment(0.5, 4.0, 0.01)),
    ('<ssd:DefaultExperiment stopTime="2"/>', DefaultExperiment(None, 2.0, 0.05)),
    ("", DefaultExperiment(None, None, 0.05)),
], ids=["osp-step", "oms-step", "no-experiment"])
def test_a_structure_written_back_reads_into_the_same_structure(tmp_path, experiment, default):
    # the SSP writer (orchestrator.ssp_writer.write_ssd): what the reader keeps, it writes, and the step in both
    # tools' annotations
    with read_system(write(tmp_path, experiment)) as structure:
        copy = tmp_path / "copy"
        copy.mkdir()
        for name in ("tyres.ssv", "tyres.ssm"):
            (copy / name).write_bytes((tmp_path / name).read_bytes())
        written = write_ssd(structure, copy / "rich.ssd")
    with read_system(written) as again:   # where the two tools' steps differed, both now hold the one a run takes
        want = expected(written, default)
        assert again == dataclasses.replace(want, system=dataclasses.replace(want.system, step_size=default.step_size))
    text = written.read_text()
    assert ('<osp:FixedStepAlgorithm baseStepSize="{0!r}"/>'.format(default.step_size) in text) and \
        f'stepSize="{default.step_size!r}"' in text


MADE = SystemStructure("made", System(
    "Root",
    (System("Inner", (Component("A", "a.fmu"),), (Connector("spare", "input", None),
                                                  Connector("e", "output", "Enumeration"))),
     Component("B", "b.fmu", (Connector("mode", "input", "Enumeration", None, "Mode"),
                              Connector("u", "input", "Real", "twice")),
               (ParameterBinding(ParameterSet("values", (
                   Parameter("k", "Real", 2.5, "twice"), Parameter("n", "Integer", 3), Parameter("on", "Boolean", True),
                   Parameter("label", "String", "a < b"), Parameter("mode", "Enumeration", "fast"),
                   Parameter("blob", "Binary", b"\xca\xfe")),
                   units=(UnitDefinition("twice", (0, 1, 0, 0, 0, 0, 0, 0), 2.0, 1.0),)), None, "B.",
                   ParameterMapping((MappingEntry("k", "u", LinearTransformation(2.0, 1.0)),
                                     MappingEntry("n", "m", MappingTransformation("Integer", ((3, 4),)))))),))),
    (), (Connection("Inner", "e", "B", "mode"),)),
    DefaultExperiment(0.0, 2.0, 0.1), units=(UnitDefinition("twice", (0, 1, 0, 0, 0, 0, 0, 0), 2.0, 1.0),),
    enumerations=(Enumeration("Mode", (("slow", 1), ("fast", 2))),))


def test_a_structure_made_in_code_is_written_valid_and_reads_back_the_same(tmp_path):
    # a system after which a component follows, a connector of no named enumeration, one of no type, a unit with a
    # factor and an offset in the SSD and in an inline parameter set, every parameter type, an inline mapping
    written = write_ssd(MADE, tmp_path / "new" / "folder" / "made.ssd")
    assert schema_problems(written) == []
    inner, b = MADE.system.elements
    binding = b.bindings[0]   # an inline mapping is named by the SSD it is read from
    b = dataclasses.replace(b, bindings=(dataclasses.replace(binding, mapping=dataclasses.replace(
        binding.mapping, source=str(written))),))
    want = dataclasses.replace(MADE, path=written, system=dataclasses.replace(MADE.system, elements=(inner, b),
                                                                              step_size=0.1))
    with read_system(written) as again:
        assert again == want
    text = written.read_text()
    assert text.startswith("<?xml version='1.0' encoding='UTF-8'?>\n") and "\n    <ssd:Elements>" in text


def test_the_step_is_written_for_both_tools_that_read_one(tmp_path):
    document = etree.parse(str(write_ssd(MADE, tmp_path / "made.ssd")))
    osp = document.xpath("/ssd:SystemStructureDescription/ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation"
                         f"[@type='{ssp.OSP_ANNOTATION}']/osp:Algorithm/osp:FixedStepAlgorithm/@baseStepSize",
                         namespaces=ssp.NS)
    oms = document.xpath(f"/ssd:SystemStructureDescription/ssd:System/ssd:Annotations/ssc:Annotation"
                         f"[@type='{ssp.OMS_ANNOTATION}']/oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster",
                         namespaces=ssp.NS)
    assert osp == ["0.1"]
    # as OMSimulator writes it
    assert [dict(e.attrib) for e in oms] == [{"description": "oms-ma", "stepSize": "0.1", "absoluteTolerance": "0.0001",
                                              "relativeTolerance": "0.0001"}]


def test_a_packed_archive_holds_every_file_under_a_uri_of_its_name(tmp_path):
    # names with a space, a '%', a '#' and a '?': a member's name is the file's, its URI in the SSD names it
    folder = tmp_path / "models"
    (folder / "parts").mkdir(parents=True)
    names = ["tyres v2.fmu", "100%41.fmu", "cab#1.fmu", "what?.fmu"]
    for i, name in enumerate(names):
        (folder / "parts" / name).write_bytes(bytes([i]) * 8)
    (folder / "set #1.ssv").write_text(SSV)
    (folder / "map one.ssm").write_text(SSM)
    # a referenced SSD in a folder of its own: its component and its binding resolve against that folder
    (folder / "sub").mkdir()
    (folder / "sub" / "inner.fmu").write_bytes(b"inner")
    (folder / "sub" / "inner.ssv").write_text(SSV.replace('name="tyres"', 'name="inner"'))
    (folder / "sub" / "inner.ssm").write_text(SSM.replace('target="c_alpha"', 'target="inner_c"'))
    inner_binding = ('<ssd:ParameterBindings><ssd:ParameterBinding source="inner.ssv"><ssd:ParameterMapping '
                     'source="inner.ssm"/></ssd:ParameterBinding></ssd:ParameterBindings>')
    (folder / "sub" / "inner.ssd").write_text(
        HEAD.format(name="inner", version="1.0") + f'<ssd:System name="Inner">{inner_binding}<ssd:Elements>'
        f'<ssd:Component name="I" source="inner.fmu">{inner_binding}</ssd:Component></ssd:Elements></ssd:System>' + TAIL)
    inline = values(("k", "Real", "2", ""))   # inline values: nothing to pack
    elements = "".join(f'<ssd:Component name="C{i}" source="parts/{urllib.parse.quote(n)}">{inline}</ssd:Component>'
                       for i, n in enumerate(names))
    elements += '<ssd:Component name="Sub" source="sub/inner.ssd" type="application/x-ssp-definition"/>'
    binding = ('<ssd:ParameterBindings><ssd:ParameterBinding source="set%20%231.ssv">'
               '<ssd:ParameterMapping source="map%20one.ssm"/></ssd:ParameterBinding></ssd:ParameterBindings>')
    ssd = folder / "system.ssd"
    ssd.write_text(HEAD.format(name="packed", version="1.0")
                   + f'<ssd:System name="Root">{binding}<ssd:Elements>{elements}</ssd:Elements></ssd:System>' + TAIL)
    archive = pack_ssp(ssd, tmp_path / "new" / "folder" / "packed.ssp")
    with zipfile.ZipFile(pack_ssp(ssd, tmp_path / "again.ssp")) as again, zipfile.ZipFile(archive) as first:
        assert again.namelist() == first.namelist()   # packed into a folder that is there as well
    with zipfile.ZipFile(archive) as z:
        assert sorted(z.namelist()) == sorted(["SystemStructure.ssd", "resources/set #1.ssv", "resources/map one.ssm",
                                               "resources/inner.fmu", "resources/inner.ssv", "resources/inner.ssm"]
                                              + [f"resources/{n}" for n in names])
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_DEFLATED}
    with read_system(archive) as structure:
        *components, sub = structure.system.elements
        # escaped where a URI would name another file, else as it is (OMSimulator reads a source as a path)
        assert [c.source for c in components] == ["resources/tyres v2.fmu", "resources/100%2541.fmu",
                                                  "resources/cab%231.fmu", "resources/what%3F.fmu"]
        assert [structure.resolve_component(c).read_bytes() for c in components] == [bytes([i]) * 8 for i in range(4)]
        inner = sub.elements[0]
        assert structure.resolve_component(inner).read_bytes() == b"inner"
        for binding in (sub.bindings[0], inner.bindings[0]):
            assert binding.parameter_set.name == "inner" and binding.mapping.entries[0].target == "inner_c"
        assert components[0].bindings[0].parameter_set.parameters[0].value == 2.0
        binding = structure.system.bindings[0]
        assert binding.parameter_set.name == "tyres" and binding.mapping.entries[0].target == "c_alpha"


def test_what_a_structure_keeps_for_messages_and_paths(tmp_path):
    path = write(tmp_path, "")
    lines = path.read_text().splitlines()

    def line_of(text: str) -> str:
        return f"{path}, line {next(i for i, line in enumerate(lines, 1) if text in line)}"

    with read_system(path) as structure:
        tyres, cab = structure.system.elements
        assert structure.system.where == line_of('<ssd:System name="Truck"')
        assert tyres.where == line_of('<ssd:Component name="Tyres"') and cab.where == line_of('<ssd:System name="Cab"')
        assert tyres.connectors[1].where == line_of('<ssd:Connector name="slip"')
        assert structure.system.connections[2].where == line_of('<ssd:Connection startElement="Cab"')
        binding = tyres.bindings[0]
        assert binding.parameter_set.source == str(tmp_path / "tyres.ssv")
        assert binding.parameter_set.parameters[0].where == f"{tmp_path / 'tyres.ssv'}, line 5"
        assert tyres.base == tmp_path and cab.components[0].base == tmp_path and structure.system.base == tmp_path
        # percent-decoded and resolved against the SSD's folder, as RFC 3986 says
        assert structure.resolve_component(tyres) == tmp_path / "parts" / "tyres v2.fmu"
        assert structure.resolve_component(cab.components[0]) == tmp_path.parent / "driver.fmu"
        assert structure.resolve("tyres.ssv") == tmp_path / "tyres.ssv"   # the SSD's folder, not the working one
        assert structure.fmu_files() == [tmp_path / "parts" / "tyres v2.fmu", tmp_path.parent / "driver.fmu"]
        assert structure.component("Cab.Driver") is cab.components[0] and structure.system.element("Cab") is cab
        assert structure.system.element("Nobody") is None
        assert structure.display(tmp_path / "x.fmu") == str(tmp_path / "x.fmu")
        assert structure.description == "a truck and its driver"


@pytest.mark.parametrize("uri, expected", [
    ("a.fmu", "{base}/a.fmu"),
    ("parts/a%20b.fmu", "{base}/parts/a b.fmu"),          # percent-decoded
    ("../a.fmu", "{base}/../a.fmu"),
    ("/abs/a.fmu", "/abs/a.fmu"),
    ("file:/abs/a.fmu", "/abs/a.fmu"),
    ("file:///abs/a%23.fmu", "/abs/a#.fmu"),
    ("file://localhost/abs/a.fmu", "/abs/a.fmu"),
    ("FILE:///abs/a.fmu", "/abs/a.fmu"),
])
def test_a_uri_reference_names_a_local_file(tmp_path, uri, expected):
    assert resolve_uri(uri, tmp_path, "S") == Path(expected.format(base=tmp_path)).resolve()


def test_a_one_letter_scheme_is_a_windows_drive_not_a_scheme(tmp_path):
    assert resolve_uri("C:/models/a.fmu", tmp_path, "S").name == "a.fmu"


def test_a_file_uri_is_made_a_path_the_platforms_way(tmp_path, monkeypatch):
    # on Windows "file:///C:/models/a%20b.fmu" is C:\models\a b.fmu: what Windows' conversion gives is what is opened
    # (here, on POSIX, that string is one relative name)
    monkeypatch.setattr(urllib.request, "url2pathname", nturl2path.url2pathname)
    assert resolve_uri("file:///C:/models/a%20b.fmu", tmp_path, "S").name == "C:\\models\\a b.fmu"


@pytest.mark.parametrize("uri, message", [
    ("http://example.com/a.fmu", "S: 'http://example.com/a.fmu': the URI scheme 'http' is not supported (only files: "
                                 "relative references and file: URIs)"),
    ("xy:a.fmu", "S: 'xy:a.fmu': the URI scheme 'xy' is not supported (only files: relative references and file: "
                 "URIs)"),
    ("file://server/share/a.fmu", "S: 'file://server/share/a.fmu': a file on another host (server) is not supported"),
])
def test_a_uri_that_names_no_local_file_is_refused(tmp_path, uri, message):
    with pytest.raises(OrchestratorError) as refused:
        resolve_uri(uri, tmp_path, "S")
    assert str(refused.value) == message


def test_the_schemas_are_compiled_when_first_needed_and_then_kept(tmp_path, monkeypatch):
    monkeypatch.setattr(ssp, "_schemas", {})
    path = write(tmp_path, "")
    read_system(path).close()
    assert set(ssp._schemas) == {"SystemStructureDescription.xsd", "SystemStructureParameterValues.xsd",
                                 "SystemStructureParameterMapping.xsd"}
    kept = dict(ssp._schemas)
    path.write_text(path.read_text().replace('<ssd:Connector name="bus" kind="inout">', '<ssd:Connector name="bus">'))
    with pytest.raises(OrchestratorError, match="not valid SSP 1.0"):
        read_system(path)
    assert ssp._schemas == kept


def test_an_ssp_archive_is_named_by_its_members_and_read_as_its_ssd(tmp_path):
    folder = tmp_path / "content"
    folder.mkdir()
    write(folder, "")
    archive = tmp_path / "truck.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        z.write(folder / "rich.ssd", "SystemStructure.ssd")
        for name in ("tyres.ssv", "tyres.ssm"):
            z.write(folder / name, name)
    with read_system(archive) as structure:
        assert structure.archive == archive and structure.where() == f"{archive}:SystemStructure.ssd"
        extracted = structure.path.parent
        assert structure.display(extracted / "tyres.ssv") == f"{archive}:tyres.ssv"
        assert structure.system.bindings[0].mapping.source == f"{archive}:SystemStructure.ssd"
        tyres = structure.system.elements[0]
        assert tyres.bindings[0].parameter_set.source == f"{archive}:tyres.ssv"
        assert tyres.bindings[0].mapping.source == f"{archive}:tyres.ssm"
        assert tyres.where == f"{archive}:SystemStructure.ssd, line {tyres_line(folder / 'rich.ssd')}"


def tyres_line(path: Path) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if '<ssd:Component name="Tyres"' in line)


def test_a_structure_made_in_code_is_named_by_its_name_and_resolves_against_the_working_folder(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    made = SystemStructure("made", System("Root"))
    assert made.where() == "made"
    assert made.resolve("a.fmu") == tmp_path / "a.fmu"
    assert made.resolve("a.fmu", tmp_path / "elsewhere") == tmp_path / "elsewhere" / "a.fmu"
    assert made.resolve(str(tmp_path / "b.fmu"), tmp_path / "elsewhere") == tmp_path / "b.fmu"   # absolute: itself
    with pytest.raises(OrchestratorError) as refused:   # named by the structure's name, as it has no file
        made.resolve("http://host/a.fmu")
    assert str(refused.value) == ("made: 'http://host/a.fmu': the URI scheme 'http' is not supported (only files: "
                                  "relative references and file: URIs)")


def test_the_components_of_a_referenced_ssd_resolve_against_its_own_folder(tmp_path):
    (tmp_path / "sub").mkdir()
    inner = ('<ssd:System name="Inner"><ssd:Elements><ssd:Component name="B" source="b.fmu"/></ssd:Elements>'
             '</ssd:System>')
    (tmp_path / "sub" / "inner.ssd").write_text(HEAD.format(name="inner", version="1.0") + inner + TAIL)
    outer = ('<ssd:System name="Outer"><ssd:Elements><ssd:Component name="Sub" source="sub/inner.ssd" '
             'type="application/x-ssp-definition"/><ssd:Component name="A" source="a.fmu"/></ssd:Elements></ssd:System>')
    (tmp_path / "outer.ssd").write_text(HEAD.format(name="outer", version="1.0") + outer + TAIL)
    with read_system(tmp_path / "outer.ssd") as structure:
        assert structure.resolve_component(structure.component("Sub.B")) == tmp_path / "sub" / "b.fmu"
        assert structure.resolve_component(structure.component("A")) == tmp_path / "a.fmu"
        assert structure.fmu_files() == [tmp_path / "sub" / "b.fmu", tmp_path / "a.fmu"]


@pytest.mark.parametrize("annotation, step", [
    ('<oms:FixedStepMaster stepSize="0.25"/>', 0.25),
    ('<oms:VariableStepMaster absoluteTolerance="1e-4"/>', None),     # no fixed step to take
    ('<oms:FixedStepMaster stepSize=""/>', None),
], ids=["fixed", "variable", "empty"])
def test_the_step_of_omsimulators_annotation_is_read_when_it_gives_one(tmp_path, annotation, step):
    path = tmp_path / "oms.ssd"
    path.write_text(HEAD.format(name="oms", version="1.0").replace(' version="1.0" name=', f' {OMS} version="1.0" name=')
                    + '<ssd:System name="s"><ssd:Annotations><ssc:Annotation type="org.openmodelica"><oms:Annotations>'
                    f'<oms:SimulationInformation>{annotation}</oms:SimulationInformation></oms:Annotations>'
                    '</ssc:Annotation></ssd:Annotations></ssd:System>' + TAIL)
    with read_system(path) as structure:
        assert structure.system.step_size == step and structure.default_experiment.step_size == step


@pytest.mark.parametrize("version, experiment, message", [
    ("1.0", OSP_EXPERIMENT.replace('baseStepSize="0.01"', 'baseStepSize="fast"'), "baseStepSize: 'fast' is not a valid Real"),
    ("1.0", OSP_EXPERIMENT.replace(' baseStepSize="0.01"', ''), "baseStepSize: '' is not a valid Real"),
    # SSP 1.0's schema refuses these itself
    ("2.0", '<ssd:DefaultExperiment startTime="soon"/>', "startTime: 'soon' is not a valid Real"),
    ("2.0", '<ssd:DefaultExperiment stopTime="later"/>', "stopTime: 'later' is not a valid Real"),
])
def test_a_time_of_the_default_experiment_that_is_no_number_is_named_with_its_place(tmp_path, version, experiment,
                                                                                     message):
    path = write(tmp_path, experiment, version)
    lines = path.read_text().splitlines()
    tag = "<osp:FixedStepAlgorithm" if "baseStepSize" in message else "<ssd:DefaultExperiment"
    line = next(i for i, text in enumerate(lines, 1) if tag in text)
    with pytest.raises(OrchestratorError) as refused:
        read_system(path)
    assert str(refused.value) == f"{path}, line {line}: {message}"


@pytest.mark.parametrize("version, file, old, new, message", [
    # libxml2 takes these for xs:double, Python's float does not
    ("1.0", "rich.ssd", 'factor="3.6"', 'factor="3.6E"', "LinearTransformation factor: '3.6E' is not a valid Real"),
    ("1.0", "rich.ssd", 'factor="0.2777777777777778"', 'factor="1e+"', "BaseUnit factor: '1e+' is not a valid Real"),
    ("1.0", "tyres.ssm", 'factor="0.5"', 'factor="0.5e"', "LinearTransformation factor: '0.5e' is not a valid Real"),
    # xs:double has them; a conversion cannot use them
    ("1.0", "rich.ssd", 'offset="-1"', 'offset="-INF"', "LinearTransformation offset: '-INF' is not a finite number"),
    ("1.0", "tyres.ssv", 'factor="1000"', 'factor="NaN"', "BaseUnit factor: 'NaN' is not a finite number"),
    # SSP 2.0 files are read without a schema
    ("2.0", "rich.ssd", '<ssc:Item name="off" value="0"/>', '<ssc:Item name="off" value="none"/>',
     "Item value: 'none' is not a valid Integer"),
    ("2.0", "rich.ssd", '<ssc:Item name="off" value="0"/>', '<ssc:Item name="off"/>', "item 'off' has no value"),
    ("2.0", "rich.ssd", 's="-1" factor', 's="-1.5" factor', "BaseUnit s: '-1.5' is not a valid Integer"),
])
def test_a_number_of_a_unit_transformation_or_enumeration_that_is_none_is_named_with_its_place(
        tmp_path, version, file, old, new, message):
    path = write(tmp_path, "", version)
    edited = tmp_path / file
    text = edited.read_text()
    assert text.count(old) == 1
    edited.write_text(text.replace(old, new))
    line = next(i for i, row in enumerate(edited.read_text().splitlines(), 1) if new in row)
    with pytest.raises(OrchestratorError) as refused:
        read_system(path).close()
    assert str(refused.value).endswith(f"{file}, line {line}: {message}"), str(refused.value)


def test_a_base_unit_attribute_ssp_does_not_define_is_left_as_it_is(tmp_path):
    path = write(tmp_path, "", "2.0")   # SSP 2.0: no schema to refuse it
    path.write_text(path.read_text().replace('s="-1" factor', 's="-1" future="x" factor'))
    structure = read_system(path)
    (kmh,) = [u for u in structure.units if u.name == "km/h"]
    assert (kmh.factor, kmh.exponents[:3]) == (0.2777777777777778, (0, 1, -1))
    structure.close()


INTEGER_SSM = ('<?xml version="1.0"?>\n<ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructure'
               'ParameterMapping" xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="2.0">\n'
               '<ssm:MappingEntry source="gear" target="n"><ssc:IntegerMappingTransformation>\n'
               '<ssc:MapEntry source="{source}" target="{target}"/>\n'
               '</ssc:IntegerMappingTransformation></ssm:MappingEntry></ssm:ParameterMapping>\n')


@pytest.mark.parametrize("source, target, message", [
    ("1", "-2", None),
    ("1.5", "2", "MapEntry source: '1.5' is not a valid Integer"),
    ("1", "2.5", "MapEntry target: '2.5' is not a valid Integer"),
])
def test_an_integer_mapping_reads_integers_and_names_what_is_none(tmp_path, source, target, message):
    path = tmp_path / "m.ssm"
    path.write_text(INTEGER_SSM.format(source=source, target=target))   # SSP 2.0: no schema to refuse them first
    if message is None:
        (entry,) = ssp.read_ssm(path).entries
        assert entry.transformation == MappingTransformation("Integer", ((1, -2),))
        assert [type(v) for v in entry.transformation.table[0]] == [int, int]
    else:
        with pytest.raises(OrchestratorError) as refused:
            ssp.read_ssm(path)
        assert str(refused.value) == f"{path}, line 4: {message}"


def test_a_bad_step_of_omsimulators_annotation_is_named_with_its_place(tmp_path):
    path = write(tmp_path, "")
    path.write_text(path.read_text().replace('stepSize="0.05"', 'stepSize="fast"'))
    line = next(i for i, text in enumerate(path.read_text().splitlines(), 1) if "FixedStepMaster" in text)
    with pytest.raises(OrchestratorError) as refused:
        read_system(path)
    assert str(refused.value) == f"{path}, line {line}: stepSize: 'fast' is not a valid Real"


def test_malformed_xml_is_named_by_its_line_once_with_libxml2s_words(tmp_path):
    path = tmp_path / "bad.ssd"
    path.write_text("<a>\n<b></a>\n")
    with pytest.raises(OrchestratorError) as refused:
        read_system(path)
    assert str(refused.value) == f"{path}, line 2: not well-formed XML (Opening and ending tag mismatch: b line 2 and a)"


def test_a_document_without_a_version_is_named(tmp_path):
    path = tmp_path / "bare.ssd"
    path.write_text(HEAD.format(name="t", version="1.0").replace(' version="1.0" name=', ' name=')
                    + '<ssd:System name="s"/>' + TAIL)
    with pytest.raises(OrchestratorError) as refused:
        read_system(path)
    assert str(refused.value) == f"{path}, line 2: SSP version '' is not supported (1.0 and 2.0 are)"


def test_an_ssp_2_unit_without_base_units_is_dimensionless(tmp_path):
    path = tmp_path / "units.ssd"
    path.write_text(HEAD.format(name="t", version="2.0") + '<ssd:System name="s"/><ssd:Units><ssc:Unit name="1"/>'
                    '<ssc:Unit name="km"><ssc:BaseUnit m="1" factor="1000"/></ssc:Unit></ssd:Units>' + TAIL)
    with read_system(path) as structure:
        assert structure.units == (UnitDefinition("1"), UnitDefinition("km", (0, 1, 0, 0, 0, 0, 0, 0), 1000.0))
