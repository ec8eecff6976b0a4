"""Shared by every test folder; nothing here needs the truck project (tests/engine runs without it)."""
import os
import sys

import pytest

# FMUs built with plain pythonfmu (no guard of ours) corrupt the heap when the process tears
# down (see orchestrator.cli.exit_with): the test process ends with pytest's own status
# instead of a teardown that may abort after every test has reported.
_exit_status = {}


def pytest_sessionfinish(session, exitstatus):
    _exit_status["value"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    # not inside a tool that runs pytest in its own process (mutmut does), which would end with it
    if "value" in _exit_status and "MUTANT_UNDER_TEST" not in os.environ:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_exit_status["value"])
