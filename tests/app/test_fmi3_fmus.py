"""The project's FMUs built for FMI 3.0 (pythonfmu3): valid, compliant, and the same numbers as the FMI 2.0 builds."""
import subprocess
import sys

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from orchestrator.compliance import check_fmu
from orchestrator.execution import RunConfig, simulate
from orchestrator.observer import Recorder
from orchestrator.ssp import read_system
from truckapp.build import DEFAULT_OUT3, build_fmus, folder_of
from truckapp.cli import PROJECT_TOLERANCE
from truckapp.systems import SSP_MODELS, fmi3_systems

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="session")
def built_fmus3():
    """model name -> path of the FMI 3.0 build."""
    return build_fmus(fmi=3)


@pytest.fixture(scope="session")
def systems3(built_fmus3):
    return fmi3_systems()


def test_the_fmi3_build_is_valid_fmi3(built_fmus3, model_name):
    path = built_fmus3[model_name]
    assert path.parent == DEFAULT_OUT3
    assert validate_fmu(str(path)) == []
    description = read_model_description(str(path))
    assert description.fmiVersion == "3.0"
    assert [v.name for v in description.modelVariables if v.causality == "independent"] == ["time"]


def test_the_fmi3_build_passes_every_check_against_its_reference(built_fmus3, model_name):
    findings = check_fmu(built_fmus3[model_name], folder_of(model_name), tolerance=PROJECT_TOLERANCE)
    assert [f for f in findings if f.severity != "info"] == []  # a missing reference would be a warning


FMI3_TYPE = {"Real": "Float64", "Integer": "Int32"}


def test_the_fmi3_build_has_the_variables_of_the_fmi2_build(built_fmus, built_fmus3, model_name):
    def signature(path):
        description = read_model_description(str(path))
        return {(v.name, FMI3_TYPE.get(v.type, v.type), v.causality, v.variability, v.start, v.unit) for v in description.modelVariables
                if v.name != "time"}
    assert signature(built_fmus3[model_name]) == signature(built_fmus[model_name])


@pytest.mark.parametrize("name", ["day_assisted", "night_assisted"])
def test_a_system_on_fmi3_fmus_equals_it_on_fmi2_fmus_bit_for_bit(built_fmus, systems3, name):
    def cosimulate(ssd):
        recorder = Recorder()
        simulate(read_system(ssd), RunConfig(stop_time=4.0), [recorder])
        return recorder.result
    on_fmi2, on_fmi3 = cosimulate(SSP_MODELS / f"{name}.ssd"), cosimulate(systems3[name])
    assert on_fmi2.dtype.names == on_fmi3.dtype.names
    assert len(on_fmi2) == 201
    for column in on_fmi2.dtype.names:
        assert np.array_equal(on_fmi2[column], on_fmi3[column]), column


def test_run_of_a_users_system_refuses_fmi3_with_one_line(tmp_path):
    done = subprocess.run([sys.executable, "-m", "truckapp.cli", "run", str(SSP_MODELS / "day_assisted.ssd"),
                           "--fmi", "3", "--out", str(tmp_path)], capture_output=True, text=True)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "--fmi 3" in done.stderr
