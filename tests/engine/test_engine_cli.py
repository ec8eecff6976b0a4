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


@pytest.fixture(scope="module")
def loop_system(tmp_path_factory):
    """Two native FMUs y = u/2 + c coupled both ways (an algebraic loop), in an SSD whose name would
    leave the output folder."""
    from cfmu import CModel, Var, build

    folder = tmp_path_factory.mktemp("loop")
    half = CModel("Half", [Var("u", causality="input", start=0.0), Var("c", causality="parameter", start=0.0),
                           Var("y", causality="output")], outputs="V(y) = 0.5 * V(u) + V(c);",
                  dependencies={"y": ["u"]}, stop_time=None, step_size=None)
    build(half, folder)
    (folder / "loop.ssd").write_text('''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="../../escaped">
  <ssd:System name="Root">
    <ssd:Elements>
      <ssd:Component name="A" source="Half.fmu"/>
      <ssd:Component name="B" source="Half.fmu"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="A" startConnector="y" endElement="B" endConnector="u"/>
      <ssd:Connection startElement="B" startConnector="y" endElement="A" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>
''')
    return folder / "loop.ssd"


def test_info_lists_the_loop_and_what_a_run_needs(loop_system):
    result = engine("info", str(loop_system))
    assert result.returncode == 0, result.stderr
    assert "experiment: start 0 s, stop none, step none" in result.stdout
    assert "algebraic loops (outputs that depend on each other at once):\n  A, B: jacobi solves it" in result.stdout


def test_run_solves_the_loop_and_keeps_the_results_inside_the_output_folder(loop_system, tmp_path):
    out = tmp_path / "out"
    result = engine("run", str(loop_system), "--stop-time", "1", "--step", "0.5", "--set", "A.c=1", "--out", str(out))
    assert result.returncode == 0, result.stderr
    written = list(out.iterdir())
    assert [p.name for p in written] == ["escaped.csv"]   # name="../../escaped" does not leave --out
    data = read_csv(written[0])
    np.testing.assert_allclose(data["A.y"], 4.0 / 3.0, rtol=1e-9)


def test_flatten_writes_what_libcosim_reads(loop_system, tmp_path):
    result = engine("flatten", str(loop_system), "--out", str(tmp_path / "flat.ssd"))
    assert result.returncode == 0, result.stderr
    text = (tmp_path / "flat.ssd").read_text()
    assert 'startElement="A"' in text and "ssd:Connectors" not in text.split("<ssd:Elements>")[0]
