"""The project's SSP systems: written from the registry, one fact in one place, read back, packed."""
import zipfile

import pytest
from lxml import etree

from orchestrator.ssp import NS, read_system
from orchestrator.ssp_writer import pack_ssp, write_ssd
from truckapp.components import shared_parameters
from truckapp.system import CONNECTIONS, SCENARIOS
from truckapp.systems import SSP_MODELS, system_structure, write_systems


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
    signals = [(k.start_element, k.start_connector, k.end_element, k.end_connector) for k in system.connections
               if k.start_element is not None]
    assert signals == list(CONNECTIONS)
    assert system.default_experiment.step_size == 0.02
    assert system.default_experiment.stop_time == SCENARIOS[scenario].stop_time
    controller = {p.name: p.value for p in system.component("AssistController").bindings[0].parameter_set.parameters}
    assert controller["assist_enabled"] == SCENARIOS[scenario].config.controller.assist_enabled
    system_values = {p.name: p.value for b in system.system.bindings for p in b.parameter_set.parameters}
    assert system_values["track"] == SCENARIOS[scenario].config.controller.track


def test_each_shared_fact_is_written_once_and_connected_to_every_reader(scenario):
    system = read_system(SSP_MODELS / f"{scenario}.ssd")
    shared = shared_parameters()
    assert {k.name for k in system.system.connectors} == set(shared)
    assert {k.kind for k in system.system.connectors} == {"parameter"}
    fed = {(k.start_connector, k.end_element) for k in system.connections if k.start_element is None}
    assert fed == {(name, owner) for name, owners in shared.items() for owner in owners}
    for c in system.components:  # no component binds a shared fact itself
        assert not {p.name for b in c.bindings for p in b.parameter_set.parameters} & set(shared)
    files = [p for b in system.system.bindings for p in b.parameter_set.parameters]
    assert sorted(p.name for p in files) == sorted(shared)  # each bound once, at the system's level


def test_the_step_is_in_the_annotations_libcosim_and_omsimulator_read(scenario):
    root = etree.parse(str(SSP_MODELS / f"{scenario}.ssd")).getroot()
    osp = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    oms = root.find("ssd:System/ssd:Annotations/ssc:Annotation/oms:Annotations/oms:SimulationInformation/"
                    "oms:FixedStepMaster", NS)
    assert float(osp.get("baseStepSize")) == float(oms.get("stepSize")) == 0.02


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
    assert again.system.connectors == structure.system.connectors
    assert again.default_experiment == structure.default_experiment


def test_pack_ssp(built_fmus, tmp_path):
    archive = pack_ssp(SSP_MODELS / "day_assisted.ssd", tmp_path / "day.ssp")
    with zipfile.ZipFile(archive) as z:
        names = set(z.namelist())
    assert "SystemStructure.ssd" in names
    assert {f"resources/{m}.fmu" for m in built_fmus} <= names
    assert {"resources/controller_assisted.ssv", "resources/shared.ssv", "resources/shared_day.ssv"} <= names
    with read_system(archive) as system:
        assert system.component("Driver").source == "resources/Driver.fmu"
        assert system.resolve_component(system.component("Driver")).is_file()
        extracted = system.resolve_component(system.component("Driver"))
    assert not extracted.exists()  # the extracted copy is gone


