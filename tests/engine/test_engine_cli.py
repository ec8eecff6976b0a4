"""The engine's own command (``python -m orchestrator``) on other people's FMUs: runs, checks, exit codes."""
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cfmu import CModel, Var, build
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


def test_simulate_says_once_on_standard_error_which_inputs_a_table_leaves_out(tmp_path):
    fmu = build(CModel("Pair", [Var("u", causality="input", start=0.0), Var("w", causality="input", start=0.0),
                                Var("v", causality="input", start=0.0), Var("y", causality="output")],
                       outputs="V(y) = V(u) + V(w) + V(v);", dependencies={"y": ["u", "w", "v"]}), tmp_path)
    table = tmp_path / "in.csv"
    table.write_text('"time","w"\n0,1\n1,1\n')
    result = engine("simulate", str(fmu), "--input", str(table), "--out", str(tmp_path / "r.csv"))
    assert result.returncode == 0, result.stderr
    assert result.stdout == f"10 steps to t = 1 s: {tmp_path / 'r.csv'}\n"
    assert result.stderr == (f"orchestrator: note: {fmu}: inputs without a column in the table keep their start "
                             f"values: u, v\n")


def test_finds_the_problems_of_a_default_pythonfmu_build(plain_pythonfmu_fmu):
    findings = {(f.severity, f.message, f.section) for f in check_fmu(plain_pythonfmu_fmu, strict=True)}
    assert ("error", "ModelStructure/InitialUnknowns does not contain the expected set of variables. Expected {x} but "
                     "was {}.", "FMI 2.0, 2.2.8") in findings
    assert ("warning", "1 real variable(s) without a unit: 'x'", "FMI 2.0, 2.2.2") in findings
    assert ("warning", "no DefaultExperiment: importers must be told start, stop and step", "FMI 2.0, 2.2.5") in findings
    assert ("info", "no canGetAndSetFMUstate: FMU state is not checked", "FMI 2.0, 4.3.1") in findings
    assert any(s == "warning" and m.startswith("fmi2DoStep before initialization returned OK") and c == "FMI 2.0, 4.2.4"
               for s, m, c in findings)
    assert any(s == "warning" and m.startswith("no reference result") for s, m, _ in findings)


def test_check_command_exit_status_and_json(plain_pythonfmu_fmu):
    bad = engine("check", str(plain_pythonfmu_fmu))
    assert bad.returncode == 1   # the model structure error
    lines = bad.stdout.splitlines()
    assert f"{plain_pythonfmu_fmu}: warning: 1 real variable(s) without a unit: 'x' [FMI 2.0, 2.2.2]" in lines
    assert lines[-1] == "1 FMU(s) checked, 1 failing"
    report = json.loads(engine("check", str(plain_pythonfmu_fmu), "--format", "json").stdout)
    assert report[0]["fmu"] == str(plain_pythonfmu_fmu) and report[0]["errors"] == 1
    assert {"severity": "warning", "message": "1 real variable(s) without a unit: 'x'",
            "section": "FMI 2.0, 2.2.2"} in report[0]["findings"]
    missing = engine("check", str(plain_pythonfmu_fmu.parent / "nothing.fmu"))
    assert missing.returncode == 2 and missing.stderr.count("\n") == 1 and "nothing.fmu: no such FMU file" in missing.stderr
    typo = plain_pythonfmu_fmu.parent / "Plain_rfe.csv"
    no_reference = engine("check", str(plain_pythonfmu_fmu), "--reference", str(typo))
    assert (no_reference.returncode, no_reference.stdout, no_reference.stderr) == (
        2, "", f"orchestrator: error: {typo}: no such reference file or folder (--reference)\n")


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
    findings = {str(f) for f in check_package(fmu)[0]}
    assert "error: unsafe path in the archive: '../evil.txt' (absolute, with '..' or a backslash) [FMI 2.0, 2.3]" in findings
    assert "error: unsafe path in the archive: 'resources\\a.txt' (absolute, with '..' or a backslash) [FMI 2.0, 2.3]" in findings
    assert "error: binaries/win64/ has no PlainSlave.dll [FMI 2.0, 2.3]" in findings
    empty, md = check_package(make_zip(tmp_path / "empty.fmu", {"x.txt": "x"}))
    assert md is None and [f.message for f in empty] == ["not an FMU archive: no modelDescription.xml at the root of the archive"]
    (tmp_path / "not.fmu").write_text("not a zip")
    assert check_package(tmp_path / "not.fmu")[0][0].message.startswith("not an FMU archive: not a zip archive")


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


@pytest.mark.parametrize("workers, message", [("0", "0: a sweep needs at least one worker"),
                                              ("-2", "-2: a sweep needs at least one worker"),
                                              ("two", "invalid int value: 'two'")])
def test_a_worker_count_below_one_is_a_usage_error(chain, tmp_path, workers, message):
    result = engine("sweep", str(chain), "--workers", workers, "--out", str(tmp_path))
    assert result.returncode == 2 and result.stderr.endswith(f"error: argument --workers: {message}\n")
    assert not list(tmp_path.iterdir())


def test_flatten_warns_of_what_it_left_out_and_with_strict_refuses(chain, tmp_path):
    loose = chain.parent / "loose.ssd"
    binding = ('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet '
               'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="p">'
               '<ssv:Parameters><ssv:Parameter name="nothing"><ssv:Real value="1"/></ssv:Parameter></ssv:Parameters>'
               '</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>')
    text = chain.read_text()
    at = text.index("</ssd:Connectors>", text.index('name="gain"')) + len("</ssd:Connectors>")
    loose.write_text(text[:at] + binding + text[at:])
    result = engine("flatten", str(loose), "--out", str(tmp_path / "flat.ssd"))
    assert result.returncode == 0 and result.stdout == f"{tmp_path / 'flat.ssd'}\n"
    assert result.stderr.startswith("orchestrator: warning: ") and "has no variable 'nothing'; ignored" in result.stderr
    strict = engine("flatten", str(loose), "--out", str(tmp_path / "strict.ssd"), "--strict")
    assert strict.returncode == 2 and strict.stderr.count("\n") == 1 and "has no variable 'nothing'" in strict.stderr
    assert not (tmp_path / "strict.ssd").exists()
