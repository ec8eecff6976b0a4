"""Nothing lost, nothing stale: runs killed, interrupted or out of disk, and bad input as one line and exit 2.

Runs go through the engine's own command in a child process (``python -m orchestrator``),
on native FMUs compiled in the tests, with a private temporary folder, so that what a run
leaves behind can be seen.
"""
import os
import re
import resource
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cfmu import CModel, Var, build
from fmu_factory import NONE_LATER_SLAVE, PLAIN_SLAVE, UNDECIDED_LATER_SLAVE, build_plain_fmu
from orchestrator.results import read_csv

ROOT = Path(__file__).resolve().parents[2]

CLOCK = CModel("SlowClock", [Var("y", causality="output"), Var("n", "Integer", "output", initial="exact", start=0)],
               outputs="V(y) = t;", step="V(n) += 1;", dependencies={"y": [], "n": []}, stop_time=100.0,
               step_size=1e-4)
SEEDED = CModel("Seeded", [Var("seed", "Integer", "parameter", start=1), Var("y", "Integer", "output")],
                outputs="V(y) = V(seed);", dependencies={"y": []})


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fmus")
    return {m.name: build(m, folder) for m in (CLOCK, SEEDED)}


def system(folder: Path, fmu: Path, name="long") -> Path:
    path = folder / f"{name}.ssd"
    path.write_text(f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="{name}">
  <ssd:System name="Root"><ssd:Elements><ssd:Component name="C" source="{fmu}"/></ssd:Elements></ssd:System>
</ssd:SystemStructureDescription>
''')
    return path


def start(args, tmp):
    env = {**os.environ, "TMPDIR": str(tmp)}
    return subprocess.Popen([sys.executable, "-m", "orchestrator", *args], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def engine(*args, tmp=None, **kw):
    env = {**os.environ, **({"TMPDIR": str(tmp)} if tmp else {})}
    return subprocess.run([sys.executable, "-m", "orchestrator", *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, **kw)


def wait_for_rows(path: Path, rows: int, timeout: float = 60.0) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if path.exists() and path.read_text().count("\n") > rows:
            return
        time.sleep(0.1)
    raise AssertionError(f"{path} did not get {rows} rows")


@pytest.fixture
def private_tmp(tmp_path):
    folder = tmp_path / "tmp"
    folder.mkdir()
    return folder


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_signal_midway_ends_the_run_like_ctrl_c_keeping_the_rows_and_no_temporary_folder(fmus, tmp_path, private_tmp,
                                                                                         sig):
    out = tmp_path / "out"
    out.mkdir()
    (out / "long.csv").write_text('"time"\n0\n')   # the result of an earlier run
    child = start(["run", str(system(tmp_path, fmus["SlowClock"])), "--out", str(out)], private_tmp)
    wait_for_rows(out / "long.partial.csv", 100)   # streamed within a second of wall time
    assert not (out / "long.csv").exists()          # the earlier result cannot look like this run's
    child.send_signal(sig)
    _, err = child.communicate(timeout=60)
    assert child.returncode == 130
    assert err.strip().splitlines()[-1] == f"orchestrator: interrupted ({signal.Signals(sig).name})"
    rows = read_csv(out / "long.partial.csv")
    assert len(rows) > 100 and rows["time"][-1] == pytest.approx((len(rows) - 1) * 1e-4)
    assert not (out / "long.csv").exists()
    assert list(private_tmp.iterdir()) == []       # the unpacked FMU is gone


def test_sigkill_midway_leaves_a_partial_file_with_the_rows_flushed(fmus, tmp_path, private_tmp):
    out = tmp_path / "out"
    child = start(["run", str(system(tmp_path, fmus["SlowClock"])), "--out", str(out)], private_tmp)
    wait_for_rows(out / "long.partial.csv", 100)
    time.sleep(1.5)  # at least one more flush
    child.kill()
    child.communicate(timeout=60)
    rows = read_csv(out / "long.partial.csv")
    assert len(rows) > 100 and not (out / "long.csv").exists()


def test_a_full_disk_midway_keeps_what_was_written_and_says_so(fmus, tmp_path):
    out = tmp_path / "out"

    def small_files():  # the child may write files of 64 kB at most, as if the disk were full
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (64_000, 64_000))

    result = subprocess.run([sys.executable, "-m", "orchestrator", "run", str(system(tmp_path, fmus["SlowClock"])),
                             "--stop-time", "10", "--out", str(out)], cwd=ROOT, capture_output=True, text=True,
                            preexec_fn=small_files)
    assert result.returncode == 1 and result.stderr.count("\n") == 1
    assert "long.partial.csv: File too large after" in result.stderr and "rows; those are kept" in result.stderr
    assert len(read_csv(out / "long.partial.csv")) > 100


def test_interrupting_simulate_keeps_the_rows(fmus, tmp_path, private_tmp):
    out = tmp_path / "clock.csv"
    child = start(["simulate", str(fmus["SlowClock"]), "--out", str(out)], private_tmp)
    wait_for_rows(tmp_path / "clock.partial.csv", 100)
    child.send_signal(signal.SIGINT)
    child.communicate(timeout=60)
    assert child.returncode == 130
    assert len(read_csv(tmp_path / "clock.partial.csv")) > 100 and not out.exists()
    assert list(private_tmp.iterdir()) == []


def _interrupted_at_line(k: int, action) -> bool:
    """Run ``action`` with a KeyboardInterrupt raised at the k-th line it runs in orchestrator/results.py (as
    a signal would arrive there); whether it was interrupted."""
    seen = [0]

    def trace(frame, event, arg):
        if not frame.f_code.co_filename.endswith("orchestrator/results.py"):
            return None

        def line(frame, event, arg):
            if event == "line":
                seen[0] += 1
                if seen[0] == k:
                    raise KeyboardInterrupt
            return line
        return line

    sys.settrace(trace)
    try:
        action()
    except KeyboardInterrupt:
        return True
    finally:
        sys.settrace(None)
    return False


def test_an_interruption_at_any_line_of_writing_loses_no_row_and_writes_none_twice(tmp_path):
    from orchestrator.results import ResultFile

    times = np.arange(700) * 1e-3

    def hand(file):   # as the writers do: the rows from those the file has taken
        first = file.handed
        file.write_columns([times[first:], times[first:] * 2.0])

    k, interruptions = 1, 0
    while True:
        file = ResultFile(tmp_path / "r.csv", ["time", "y"])
        if not _interrupted_at_line(k, lambda: hand(file)):
            file.complete()
            break
        interruptions += 1
        hand(file)          # what the run's end writes (Recorder.finished, simulate's finally)
        rows = read_csv(file.abandon())
        np.testing.assert_array_equal(rows["time"], times, err_msg=f"interrupted at line {k}")
        k += 1
    assert interruptions > 20 and len(read_csv(tmp_path / "r.csv")) == 700   # three chunks, each line tried


@pytest.fixture(scope="module")
def none_later(tmp_path_factory):
    folder = tmp_path_factory.mktemp("none_later")
    system(folder, build_plain_fmu(folder, "none_later.py", NONE_LATER_SLAVE) / "NoneLater.fmu", "none_later")
    return folder


@pytest.fixture(scope="module")
def undecided_later(tmp_path_factory):
    folder = tmp_path_factory.mktemp("undecided_later")
    system(folder, build_plain_fmu(folder, "undecided_later.py", UNDECIDED_LATER_SLAVE) / "UndecidedLater.fmu",
           "undecided_later")
    return folder


@pytest.mark.parametrize("command, target, who", [("run", "undecided_later.ssd", "C"),
                                                  ("simulate", "UndecidedLater.fmu", "{folder}/UndecidedLater.fmu")])
def test_a_step_answer_an_fmus_python_code_cannot_give_is_one_line_and_the_rows_are_kept(undecided_later, tmp_path,
                                                                                        command, target, who):
    result = engine(command, str(undecided_later / target), "--stop-time", "1", "--step", "0.1",
                    "--out", str(tmp_path / ("r.csv" if command == "simulate" else "r")), timeout=120)
    assert result.returncode == 1 and result.stderr.count("\n") == 1, result.stderr
    assert result.stderr.startswith(f"orchestrator: error: {who.format(folder=undecided_later)}: fmi2DoStep at t = 0.4 s "
                                    f"failed in the FMU's Python code (ValueError: neither true nor false) "
                                    f"(results up to then in "), result.stderr
    partial = Path(result.stderr.split("results up to then in ")[1].rstrip(")\n"))
    assert list(read_csv(partial)["time"]) == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])


@pytest.mark.parametrize("command, target, who", [("run", "none_later.ssd", "C"),
                                                  ("simulate", "NoneLater.fmu", "{folder}/NoneLater.fmu")])
def test_a_value_an_fmus_python_code_cannot_hand_over_is_one_line_and_the_rows_are_kept(none_later, tmp_path, command,
                                                                                       target, who):
    # pythonfmu's C++ reads it without looking and leaves the Python exception set: no internal error of ours
    result = engine(command, str(none_later / target), "--stop-time", "1", "--step", "0.1",
                    "--out", str(tmp_path / ("r.csv" if command == "simulate" else "r")), timeout=120)
    assert result.returncode == 1 and result.stderr.count("\n") == 1
    assert result.stderr.startswith(f"orchestrator: error: {who.format(folder=none_later)}: fmi2GetReal at t = 0.5 s "
                                    f"failed in the FMU's Python code (TypeError: must be real number, not NoneType) "
                                    f"(results up to then in ")
    partial = Path(result.stderr.split("results up to then in ")[1].rstrip(")\n"))
    assert list(read_csv(partial)["time"]) == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])


def test_check_says_what_an_fmus_python_code_left(none_later):
    result = engine("check", str(none_later / "NoneLater.fmu"), timeout=300)
    assert re.search(rf"NoneLater.fmu: error: stepping failed at t = [0-9.e-]+ s: in the FMU's Python code "
                     rf"\(TypeError: must be real number, not NoneType\)", result.stdout), result.stdout


@pytest.fixture(scope="module")
def broken(tmp_path_factory, fmus):
    """FMUs broken as users meet them: no linux64 binary; a pythonfmu FMU without its resources/."""
    folder = tmp_path_factory.mktemp("broken")
    with zipfile.ZipFile(fmus["Seeded"]) as z:
        description = z.read("modelDescription.xml")
    with zipfile.ZipFile(folder / "WindowsOnly.fmu", "w") as z:
        z.writestr("modelDescription.xml", description)
        z.writestr("binaries/win64/Seeded.dll", b"MZ")
    plain = build_plain_fmu(folder, "plain_slave.py", PLAIN_SLAVE) / "PlainSlave.fmu"
    with zipfile.ZipFile(plain) as z:
        entries = [(i, z.read(i)) for i in z.infolist() if not i.filename.startswith("resources/")]
    with zipfile.ZipFile(folder / "NoResources.fmu", "w") as z:
        for info, data in entries:
            z.writestr(info, data)
    (folder / "modelDescription.xml").write_bytes(description)
    with zipfile.ZipFile(folder / "system.zip", "w") as z:   # an SSP archive under another name
        z.writestr("SystemStructure.ssd", "<not/>")
    return folder


@pytest.mark.parametrize("args, message", [
    (["run", "{broken}/windows.ssd"], "WindowsOnly.fmu: no binary for linux64 (binaries/linux64/Seeded.so); it has win64"),
    (["simulate", "{broken}/WindowsOnly.fmu"], "no binary for linux64"),
    (["simulate", "{broken}/NoResources.fmu"], "a pythonfmu FMU without its Python script in resources/"),
    (["simulate", "{broken}/modelDescription.xml"], "not a readable FMU"),
    (["run", "{fmus}/Seeded.fmu"], "Seeded.fmu: an FMU, not an SSP system (.ssd or .ssp); simulate and check take FMUs"),
    (["info", "{broken}/WindowsOnly.fmu"], "WindowsOnly.fmu: an FMU, not an SSP system"),
    (["run", "{broken}/system.zip"], "system.zip: a zip archive; an SSP archive is named .ssp"),
    (["simulate", "{broken}"], "a folder, not an FMU file"),
    (["simulate", "{fmus}/Seeded.fmu", "--out", "{broken}"], "is a folder; give the result file's name"),
    (["simulate", "{fmus}/Seeded.fmu", "--set", "seed=4294967321"],
     "4294967321 is outside the range of an FMI Integer (-2147483648 to 2147483647)"),
    (["run", "{broken}/seeded.ssd", "--stop-time", "inf"], "stop time inf s: must be finite"),
    (["run", "{broken}/seeded.ssd", "--stop-time", "1e15", "--step", "1e-3"], "would be 1e+18 steps"),
    (["run", "{broken}/seeded.ssd", "--out", "/dev/null/out"], "--out /dev/null/out: cannot be made"),
    (["run", "{broken}/seeded.ssd", "--out", "{broken}/modelDescription.xml"], "is a file, not a folder"),
    (["run", "{broken}/seeded.ssd", "--stop-time", "1e5", "--step", "1e-4"], "would keep 2e+09 values in memory"),
    (["sweep", "{broken}/seeded.ssd", "--grid", "C.seed=1,2", "--scheduler", "tcp://127.0.0.1:9",
      "--out", "{broken}/sweeps"], "scheduler tcp://127.0.0.1:9: cannot connect"),
    (["sweep", "{broken}/seeded.ssd", "--grid", "C.seed=1,2", "--metrics", "no_such_module:f", "--out",
      "{broken}/sweeps"], "metrics 'no_such_module:f': cannot be imported (ModuleNotFoundError"),
])
def test_bad_input_is_one_line_and_exit_2(fmus, broken, args, message):
    if not (broken / "windows.ssd").exists():
        system(broken, broken / "WindowsOnly.fmu", "windows")
        system(broken, fmus["Seeded"], "seeded")
    args = [a.format(broken=broken, fmus=fmus["Seeded"].parent) for a in args]
    result = engine(*args, timeout=120)
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("orchestrator: error: ")
    assert message in result.stderr


def test_an_internal_error_is_one_line_with_the_traceback_in_a_file(tmp_path):
    # a bug of ours, made here by breaking the engine in the child: exit 3, one line, and the traceback kept
    code = ("import sys; import orchestrator.cli as cli\n"
            "def broken(args): raise ZeroDivisionError('planted')\n"
            "commands = [cli.Command('boom', 'a bug', lambda p: None, broken)]\n"
            "sys.exit(cli.main(['boom'], commands))\n")
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 3 and result.stderr.count("\n") == 1
    assert result.stderr.startswith("orchestrator: internal error: ZeroDivisionError: planted (a bug, please report it")
    log = result.stderr.split("traceback in ")[1].split(",")[0]
    assert "ZeroDivisionError: planted" in Path(log).read_text()
    os.unlink(log)
