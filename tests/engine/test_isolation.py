"""The engine is generic: none of its modules imports the truck core, the application or the FMU folders."""
import os
import re
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import orchestrator

from isolation import PROJECT_PACKAGES

ROOT = Path(__file__).resolve().parents[2]
ENGINE_MODULES = sorted(m.name for m in pkgutil.walk_packages(orchestrator.__path__, "orchestrator.")
                        if not m.name.endswith("__main__"))


def test_every_engine_module_imports_without_the_project():
    code = ("import importlib, sys\n"
            f"for name in {ENGINE_MODULES!r}:\n"
            "    importlib.import_module(name)\n"
            f"print(sorted(n for n in sys.modules if n.split('.')[0] in {PROJECT_PACKAGES!r}))\n")
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert child.returncode == 0, child.stderr
    assert child.stdout.strip() == "[]"
    assert len(ENGINE_MODULES) >= 12  # every module, not a few


def test_python_m_orchestrator_is_the_engines_command():
    child = subprocess.run([sys.executable, "-m", "orchestrator", "--help"], capture_output=True, text=True, cwd=ROOT)
    assert child.returncode == 0
    commands = re.findall(r"^    (\w+) ", child.stdout, re.M)
    assert commands == ["run", "info", "check", "simulate", "flatten", "sweep"]


@pytest.mark.skipif(os.environ.get("ORCHESTRATOR_ENGINE_ONLY") == "1", reason="this test runs the folder so")
def test_the_engines_tests_run_with_the_project_unimportable():
    env = {**os.environ, "ORCHESTRATOR_ENGINE_ONLY": "1"}
    child = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(Path(__file__).parent)],
                           capture_output=True, text=True, cwd=ROOT, env=env)
    assert child.returncode == 0, child.stdout[-3000:]
    assert " passed" in child.stdout.splitlines()[-1] and "failed" not in child.stdout.splitlines()[-1]
