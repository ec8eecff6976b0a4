"""Shared by every test folder; nothing here needs the truck project (tests/engine runs without it)."""
import os
import sys
from pathlib import Path

import pytest

_USERS_RESULTS = Path(__file__).resolve().parent.parent / "out"   # where the CLI writes by default


def _files_in(folder: Path) -> dict[str, int]:
    return {p.relative_to(folder).as_posix(): p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()} \
        if folder.is_dir() else {}


@pytest.fixture(scope="session", autouse=True)
def users_results_left_alone():
    """The project's out/ folder holds the user's own results: a test that runs the CLI there without ``--out``
    would replace them (a run removes an earlier result of its name with its first row)."""
    before = _files_in(_USERS_RESULTS)
    yield
    after = _files_in(_USERS_RESULTS)
    changed = sorted(name for name in before.keys() | after.keys() if before.get(name) != after.get(name))
    if changed:
        pytest.fail(f"the tests changed the project's out/ folder ({', '.join(changed)}): give the CLI --out in a "
                    f"temporary folder, or run it there")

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
