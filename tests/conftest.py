"""Shared fixtures: the built FMUs (built once per session, only if their sources changed), and
plain pythonfmu builds of other people's slaves."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fmus.build import FMUS, build_fmus


@pytest.fixture(scope="session")
def built_fmus():
    """model name -> path of the built .fmu."""
    return build_fmus()


@pytest.fixture(params=list(FMUS))
def model_name(request):
    """Each of the five FMU model names in turn."""
    return request.param


@pytest.fixture
def fmu_path(built_fmus, model_name):
    return built_fmus[model_name]



def build_plain_fmu(folder: Path, script: str, source: str) -> Path:
    """An FMU as pythonfmu builds it by default from ``source``, without this project's glue and shim."""
    (folder / script).write_text(source)
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", script, "-d", "."], check=True,
                   capture_output=True, cwd=folder)
    return folder
