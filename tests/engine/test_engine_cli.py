"""The engine's own command (``python -m orchestrator``) on other people's FMUs: runs, checks, exit codes."""
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmu_factory import PLAIN_SLAVE, build_plain_fmu, chain_system
from orchestrator.compliance import check_fmu, check_package
from orchestrator.results import read_csv

ROOT = Path(__file__).resolve().parents[2]


def engine(*argv):
    return subprocess.run([sys.executable, "-m", "orchestrator", *argv], capture_output=True, text=True, cwd=ROOT)


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    return chain_system(tmp_path_factory.mktemp("chain"))


@pytest.fixture(scope="module")
def plain_pythonfmu_fmu(tmp_path_factory):
    """An FMU as pythonfmu builds it by default, without this project's glue and shim."""
    return build_plain_fmu(tmp_path_factory.mktemp("plain"), "plain_slave.py", PLAIN_SLAVE) / "PlainSlave.fmu"


def test_run_a_system_of_someone_elses_fmus(chain, tmp_path):
    result = engine("run", str(chain), "--step", "0.125", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert "foreign: 8 steps to t = 1 s" in result.stdout
    run_result = read_csv(tmp_path / "foreign.csv")
    t = np.arange(9) * 0.125
    np.testing.assert_array_equal(run_result["clock.y"], t)
    np.testing.assert_array_equal(run_result["gain.y"], np.concatenate([[0.0], 2.0 * t[:-1]]))


def test_info_needs_no_step(chain):
    # neither the SSD nor the plain FMUs give a step: info shows what a run would need instead of failing
    result = engine("info", str(chain))
    assert result.returncode == 0, result.stderr
    assert "experiment: start 0 s, stop 1 s, step none" in result.stdout
    assert "a run needs:" in result.stdout and "no step size" in result.stdout
    assert "clock.y -> gain.u" in result.stdout


def test_run_without_a_step_is_one_line_naming_what_is_missing(chain, tmp_path):
    result = engine("run", str(chain), "--out", str(tmp_path))
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1
    assert "chain.ssd: no step size: neither the system nor its FMUs have a default one; give one" in result.stderr


def test_finds_the_problems_of_a_default_pythonfmu_build(plain_pythonfmu_fmu):
    problems = check_fmu(plain_pythonfmu_fmu)
    assert any("InitialUnknowns does not contain the expected set" in p for p in problems)
    assert "variable 'x' is a Real without a unit" in problems
    assert "no DefaultExperiment with stopTime and stepSize" in problems
    assert "fmi2DoStep before initialization returned OK, not an error" in problems
    assert not any(p.startswith("no reference result") for p in problems)  # none was asked for


def test_check_command_exit_status(plain_pythonfmu_fmu):
    bad = engine("check", str(plain_pythonfmu_fmu))
    assert bad.returncode == 1
    assert f"{plain_pythonfmu_fmu}: variable 'x' is a Real without a unit" in bad.stdout.splitlines()
    assert bad.stdout.splitlines()[-1] == "1 FMU(s) checked, 1 with problems"


def make_zip(path, names):
    with zipfile.ZipFile(path, "w") as z:
        for name, data in names.items():
            z.writestr(name, data)
    return path


def test_package_problems(tmp_path, plain_pythonfmu_fmu):
    with zipfile.ZipFile(plain_pythonfmu_fmu) as z:
        description = z.read("modelDescription.xml")
    fmu = make_zip(tmp_path / "bad.fmu", {"modelDescription.xml": description, "../evil.txt": "x",
                                          "binaries/win64/Other.dll": "x", "resources\\a.txt": "x"})
    problems = check_package(fmu)
    assert "unsafe path in the archive: '../evil.txt'" in problems
    assert "unsafe path in the archive: 'resources\\a.txt'" in problems
    assert "binaries/win64/ has no PlainSlave.dll" in problems
    assert check_package(make_zip(tmp_path / "empty.fmu", {"x.txt": "x"})) == [
        "no modelDescription.xml at the root of the archive"]
    (tmp_path / "not.fmu").write_text("not a zip")
    assert check_package(tmp_path / "not.fmu")[0].startswith("not a zip archive")
