"""The compliance suite on the project's FMUs: they pass every check against their reference results."""
import pytest

from orchestrator.compliance import check_fmu
from truckapp.build import folder_of

pytestmark = pytest.mark.fmu


def test_project_fmu_passes_every_check(fmu_path, model_name):
    assert check_fmu(fmu_path, folder_of(model_name)) == []
