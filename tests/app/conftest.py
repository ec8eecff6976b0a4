"""Fixtures of the application's tests: the project's FMUs, built once per session (only if their sources changed),
and Debian's Chromium where a test needs a browser."""
from __future__ import annotations

import os
import shutil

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


@pytest.fixture(scope="session")
def chromium() -> str:
    """The path of Debian's Chromium; without it the test is skipped, or fails with REQUIRE_BROWSER=1 (as in CI)."""
    path = shutil.which("chromium") or "/usr/bin/chromium"
    if not os.path.exists(path):
        if os.environ.get("REQUIRE_BROWSER") == "1":
            pytest.fail(f"REQUIRE_BROWSER=1 but no Chromium at {path} (apt-get install chromium)")
        pytest.skip(f"no Chromium at {path} (apt-get install chromium; .ci/run installs it)")
    return path
