"""The compliance suite: the project's FMUs pass it, and it finds the problems it looks for."""
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from conftest import build_plain_fmu
from fmus.build import FMUS, HERE
from orchestrator.compliance import check_fmu, check_package

pytestmark = pytest.mark.fmu


def test_project_fmu_passes_every_check(fmu_path, model_name):
    assert check_fmu(fmu_path, HERE / FMUS[model_name]) == []


PLAIN_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class PlainSlave(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x = 1.0
        self.register_variable(Real("x", causality=Fmi2Causality.output))

    def do_step(self, t, dt):
        self.x += dt
        return True
'''


@pytest.fixture(scope="module")
def plain_pythonfmu_fmu(tmp_path_factory):
    """An FMU as pythonfmu builds it by default, without this project's glue and shim."""
    return build_plain_fmu(tmp_path_factory.mktemp("plain"), "plain_slave.py", PLAIN_SLAVE) / "PlainSlave.fmu"


def test_finds_the_problems_of_a_default_pythonfmu_build(plain_pythonfmu_fmu):
    problems = check_fmu(plain_pythonfmu_fmu)
    assert any("InitialUnknowns does not contain the expected set" in p for p in problems)
    assert "variable 'x' is a Real without a unit" in problems
    assert "no DefaultExperiment with stopTime and stepSize" in problems
    assert "fmi2DoStep before initialization returned OK, not an error" in problems
    assert not any(p.startswith("no reference result") for p in problems)  # none was asked for


def test_check_command_exit_status(plain_pythonfmu_fmu, built_fmus):
    root = Path(__file__).resolve().parent.parent
    bad = subprocess.run([sys.executable, "-m", "orchestrator.cli", "check", str(plain_pythonfmu_fmu)],
                         capture_output=True, text=True, cwd=root)
    assert bad.returncode == 1
    assert f"{plain_pythonfmu_fmu}: variable 'x' is a Real without a unit" in bad.stdout.splitlines()
    assert bad.stdout.splitlines()[-1] == "1 FMU(s) checked, 1 with problems"


def make_zip(path, names):
    with zipfile.ZipFile(path, "w") as z:
        for name, data in names.items():
            z.writestr(name, data)
    return path


def test_package_problems(tmp_path, built_fmus):
    with zipfile.ZipFile(built_fmus["SteeringFeedback"]) as z:
        description = z.read("modelDescription.xml")
    fmu = make_zip(tmp_path / "bad.fmu", {"modelDescription.xml": description, "../evil.txt": "x",
                                          "binaries/win64/Other.dll": "x", "resources\\a.txt": "x"})
    problems = check_package(fmu)
    assert "unsafe path in the archive: '../evil.txt'" in problems
    assert "unsafe path in the archive: 'resources\\a.txt'" in problems
    assert "binaries/win64/ has no SteeringFeedback.dll" in problems
    assert check_package(make_zip(tmp_path / "empty.fmu", {"x.txt": "x"})) == [
        "no modelDescription.xml at the root of the archive"]
    (tmp_path / "not.fmu").write_text("not a zip")
    assert check_package(tmp_path / "not.fmu")[0].startswith("not a zip archive")
