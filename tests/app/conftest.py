"""Fixtures of the application's tests: the project's FMUs, built once per session (only if their sources changed)."""
from __future__ import annotations

import pytest

from truckapp.build import FMUS, build_fmus


@pytest.fixture(scope="session")
def built_fmus():
    """model name -> path of the built .fmu."""
    return build_fmus()


@pytest.fixture(params=list(FMUS))
def model_name(request):
    """Each of the project's FMU model names in turn."""
    return request.param


@pytest.fixture
def fmu_path(built_fmus, model_name):
    return built_fmus[model_name]
