"""The SSP object model: the project's systems, round trips, and rejected content."""
import textwrap
import zipfile

import pytest

from truckapp.systems import SSP_MODELS, system_structure, write_systems
from orchestrator import OrchestratorError
from orchestrator.ssp import pack_ssp, read_ssv, read_system, write_ssd
from truckapp.system import CONNECTIONS, SCENARIOS


@pytest.fixture(params=list(SCENARIOS))
def scenario(request):
    return request.param


def test_system_files_are_current(tmp_path):
    written = write_systems(tmp_path)
    for path in written:
        committed = SSP_MODELS / path.relative_to(tmp_path)
        assert committed.read_text() == path.read_text(), f"{committed}: run python -m truckapp.systems"


def test_project_system_reads_back(scenario):
    system = read_system(SSP_MODELS / f"{scenario}.ssd")
    assert [c.name for c in system.components] == ["Driver", "Inattention", "AssistController", "SteeringFeedback",
                                                   "TruckKinematics"]
    assert [(k.start_element, k.start_connector, k.end_element, k.end_connector) for k in system.connections] == \
        list(CONNECTIONS)
    assert system.default_experiment.step_size == 0.02
    assert system.default_experiment.stop_time == SCENARIOS[scenario].stop_time
    controller = {p.name: p.value for p in system.component("AssistController").bindings[0].parameter_set.parameters}
    assert controller["assist_enabled"] == SCENARIOS[scenario].config.controller.assist_enabled
    assert controller["track"] == SCENARIOS[scenario].config.controller.track


def test_write_and_read_round_trip(tmp_path):
    structure = system_structure("night_assisted")
    path = write_ssd(structure, tmp_path / "copy" / "night.ssd")
    (tmp_path / "copy" / "parameters").symlink_to(SSP_MODELS / "parameters")
    again = read_system(path)
    for written, read in zip(structure.components, again.components):
        assert (read.name, read.source, read.connectors) == (written.name, written.source, written.connectors)
        assert [b.parameter_set.parameters for b in read.bindings] == \
            [b.parameter_set.parameters for b in written.bindings]
    assert again.connections == structure.connections
    assert again.default_experiment == structure.default_experiment


def test_pack_ssp(built_fmus, tmp_path):
    archive = pack_ssp(SSP_MODELS / "day_assisted.ssd", tmp_path / "day.ssp")
    with zipfile.ZipFile(archive) as z:
        names = set(z.namelist())
    assert "SystemStructure.ssd" in names
    assert {f"resources/{m}.fmu" for m in built_fmus} <= names
    assert "resources/controller_day.ssv" in names
    system = read_system(archive, tmp_path / "unpacked")
    assert system.component("Driver").source == "resources/Driver.fmu"
    assert system.resolve(system.component("Driver").source).is_file()


SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="t">
  <ssd:System name="s">
    <ssd:Elements>
{elements}
    </ssd:Elements>
{connections}
  </ssd:System>
</ssd:SystemStructureDescription>
"""
COMPONENT = """      <ssd:Component name="A" source="a.fmu">
        <ssd:Connectors>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
{bindings}
      </ssd:Component>"""


def ssd(tmp_path, elements=None, connections="", bindings=""):
    path = tmp_path / "bad.ssd"
    text = SSD.format(elements=elements if elements is not None else COMPONENT.format(bindings=bindings),
                      connections=connections)
    path.write_text(textwrap.dedent(text))
    return path


@pytest.mark.parametrize("kwargs, message", [
    (dict(elements="<ssd:Component"), "not well-formed XML"),
    (dict(elements='      <ssd:Component source="a.fmu"/>'), "not valid SSP 1.0"),
    (dict(connections='<ssd:Connections><ssd:Connection startElement="A" startConnector="y" endElement="B" '
                      'endConnector="u"/></ssd:Connections>'), "connection to unknown component 'B'"),
    (dict(connections='<ssd:Connections><ssd:Connection startElement="A" startConnector="z" endElement="A" '
                      'endConnector="u"/></ssd:Connections>'), "component 'A' has no connector 'z'"),
    (dict(connections='<ssd:Connections><ssd:Connection startConnector="y" endElement="A" '
                      'endConnector="u"/></ssd:Connections>'), "the system's own connectors are not supported"),
    (dict(elements='      <ssd:System name="inner"/>'), "System is not supported"),
    (dict(elements='      <ssd:Component name="A" source="b.ssp" type="application/x-ssp-package"/>'),
     "of type 'application/x-ssp-package' is not supported"),
    (dict(bindings='<ssd:ParameterBindings><ssd:ParameterBinding source="missing.ssv"/></ssd:ParameterBindings>'),
     "parameter file 'missing.ssv' not found"),
    (dict(bindings='<ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv"><ssd:ParameterMapping '
                   'source="m.ssm"/></ssd:ParameterBinding></ssd:ParameterBindings>'), "ParameterMapping is not supported"),
])
def test_unsupported_or_broken_ssd_is_rejected_with_its_place(tmp_path, kwargs, message):
    path = ssd(tmp_path, **kwargs)
    with pytest.raises(OrchestratorError, match=message) as info:
        read_system(path)
    assert str(path) in str(info.value)


def test_enumeration_parameter_is_rejected(tmp_path):
    ssv = tmp_path / "p.ssv"
    ssv.write_text('<?xml version="1.0"?><ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructure'
                   'ParameterValues" version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="mode">'
                   '<ssv:Enumeration value="fast"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>')
    with pytest.raises(OrchestratorError, match=r"p.ssv, line 1: parameter 'mode': the type Enumeration is not supported"):
        read_ssv(ssv)
