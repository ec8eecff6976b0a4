"""Shared fixtures: the built FMUs (built once per session, only if their sources changed)."""
from __future__ import annotations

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


# After many pythonfmu instances were loaded and freed in one process, the interpreter's
# own teardown now and then aborts with "corrupted double-linked list" (glibc), after
# every test has run and reported; the fault is in pythonfmu's native library, not in a
# test. End the test process at once with pytest's exit status instead of tearing the
# interpreter down, so that the status is the tests' verdict.
_exit_status = {}


def pytest_sessionfinish(session, exitstatus):
    _exit_status["value"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    if "value" in _exit_status:
        import os
        import sys

        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_exit_status["value"])
