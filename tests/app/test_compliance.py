"""The compliance suite on the project's FMUs: no error, no warning, against their references to 1e-12."""
import dataclasses

import pytest

from orchestrator.compliance import check_fmu
from orchestrator.results import read_csv, write_csv
from truckapp.build import folder_of
from truckapp.cli import PROJECT_TOLERANCE
from truckapp.components import component
from truckapp.reference import core_reference

pytestmark = pytest.mark.fmu


def test_project_fmu_passes_every_check(fmu_path, model_name):
    findings = check_fmu(fmu_path, folder_of(model_name), strict=True, tolerance=PROJECT_TOLERANCE)
    assert [f for f in findings if f.severity != "info"] == []


def test_the_driver_without_its_reaction_delay_fails_against_its_reference(built_fmus, tmp_path):
    # what the cross-check band let pass: a reference of the driver made with reaction_time = 0
    params = dataclasses.replace(component("Driver").model.Parameters(), reaction_time=0.0)
    write_csv(tmp_path / "Driver_ref.csv", core_reference("Driver", params=params))
    folder = folder_of("Driver")
    for name in ("Driver_in.csv", "Driver_ref.opt"):
        (tmp_path / name).write_bytes((folder / name).read_bytes())
    errors = [f for f in check_fmu(built_fmus["Driver"], tmp_path, tolerance=PROJECT_TOLERANCE) if f.severity == "error"]
    assert any("'steering_wheel_angle'" in f.message for f in errors)
    assert all(f.section == "FMI cross-check rules" for f in errors)
    assert read_csv(tmp_path / "Driver_ref.csv")["time"][-1] > 1.0
