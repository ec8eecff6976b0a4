"""Sweeps on a small native FMU: the runs of a spec, the store, one worker's runs in this process, local
worker processes (lost ones too) and a Dask cluster.

The FMU is a ramp, ``y = seed + gain * t``, recorded at t = 0, 0.25, ..., 1 s (its own default
experiment says 2 s in steps of 0.5 s), so that every statistic of a run is worked out here by
hand; ``gain < 0`` makes its first step fail.
The worker's side (:func:`~orchestrator.sweep.run_one`, its executions, its loop) is also
run in this process: what runs only in child processes is invisible to coverage tools.
"""
import math
import multiprocessing
import os
import re
import signal
import sqlite3
import subprocess
import sys
import tempfile
import textwrap
import threading

import numpy as np
import pytest

from cfmu import CModel, Var, build
from orchestrator import OrchestratorError, sweep
from orchestrator.cli import parse_assignments, parse_grid
from orchestrator.execution import RunConfig
from orchestrator.sweep import MAX_ATTEMPTS, SweepSpec, SweepStore, run_one, run_sweep, runs_of, statistics
from ssd_text import component, ssd, values
import sweep_faults
from sweep_faults import MARKER, STARTS

RAMP = CModel("Ramp", [Var("gain", causality="parameter", start=1.0), Var("seed", "Integer", "parameter", start=0),
                       Var("y", causality="output"), Var("twice", causality="local")],
              outputs="V(y) = V(seed) + V(gain) * t; V(twice) = 2.0 * V(y);",
              step="if (V(gain) < 0.0) return fmi2Error;", dependencies={"y": []}, stop_time=2.0, step_size=0.5)
TIMES = (0.0, 0.25, 0.5, 0.75, 1.0)
GUARD_HINT = (': each worker imports the main script again, so a script that runs a sweep must be a file and start it '
              'under `if __name__ == "__main__":`')


def ramp(seed, gain):
    return [seed + gain * t for t in TIMES]


def rms(values):
    return math.sqrt(sum(v * v for v in values) / len(values))


@pytest.fixture(autouse=True)
def deadline():
    """Each test here takes seconds: one that hangs (a sweep waiting for ever on a worker or a cluster)
    fails after 30 s instead of holding the test run."""
    def expire(number, frame):
        raise TimeoutError("this sweep test ran for more than 30 s")
    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(30)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


@pytest.fixture(scope="module")
def system_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ramp")
    build(RAMP, folder)
    return str(ssd(folder, f'<ssd:System name="Root"><ssd:Elements>{component("C", "Ramp")}</ssd:Elements>'
                           f'</ssd:System>', name="ramp"))


@pytest.fixture
def spec(system_file):
    def make(**kw):
        base = dict(ssp=system_file, grid=parse_grid(["C.gain=2,3"]), seeds=2, seed_variable="C.seed", stop_time=1.0,
                    step=0.25, stats=("C.y",))
        return SweepSpec(**{**base, **kw})
    return make


@pytest.fixture(params=["fork", "spawn"])
def start(request, monkeypatch):
    """Local workers forked, then spawned (which one a sweep takes depends on the platform and on threads:
    :func:`~orchestrator.sweep.start_method`, tested below)."""
    monkeypatch.setattr(sweep, "start_method", lambda: request.param)
    return request.param


@pytest.fixture
def worker():
    """This process as a sweep's worker: its executions closed after the test."""
    yield sweep
    sweep._close_all()
    assert sweep._executions == {}


def test_runs_are_the_grid_times_the_seeds_with_stable_ids(spec):
    runs = runs_of(spec(grid=parse_grid(["A.x=1,2,3", "B.y=a,b"]), seeds=4), "digest")
    assert len(runs) == 24 and len({r.id for r in runs}) == 24
    assert runs == runs_of(spec(grid=parse_grid(["A.x=1,2,3", "B.y=a,b"]), seeds=4), "digest")
    assert [r.values for r in runs[:5]] == [{"A.x": "1", "B.y": "a", "C.seed": s} for s in "1234"] + \
        [{"A.x": "1", "B.y": "b", "C.seed": "1"}]
    assert runs_of(spec(seeds=0, grid=()), "digest")[0].values == {}
    fixed = runs_of(spec(seeds=0, grid=parse_grid(["C.gain=5"]), fixed=(("C.gain", "1"), ("C.seed", "7"))), "d")
    # runs_of alone lets a grid's value win over a fixed one; run_sweep refuses a name both swept and fixed
    assert [r.values for r in fixed] == [{"C.gain": "5", "C.seed": "7"}]


@pytest.mark.parametrize("change", [
    dict(stop_time=2.0), dict(step=0.01), dict(algorithm="gauss-seidel"), dict(stats=("C.twice",)),
    dict(metrics="sweep_faults:samples"), dict(strict=True), dict(fixed=(("C.other", "20"),)),
])
def test_a_run_is_identified_by_everything_that_determines_it(spec, change):
    ids = {r.id for r in runs_of(spec(), "digest")}
    assert not ids & {r.id for r in runs_of(spec(**change), "digest")}
    assert not ids & {r.id for r in runs_of(spec(), "another system digest")}


def test_values_on_the_command_line_are_name_value_pairs():
    assert parse_assignments([" A.b = 1 ", "C=", "D=x=y"]) == {"A.b": "1", "C": "", "D": "x=y"}


@pytest.mark.parametrize("items, message", [
    (["A.b"], "--set 'A.b': expected NAME=VALUE"), ([" =1"], "--set ' =1': expected NAME=VALUE"),
    (["A.b=1", "A.b =2"], "--set 'A.b =2': A.b is given a value twice (1 first); give it once")])
def test_bad_values_on_the_command_line(items, message):
    with pytest.raises(OrchestratorError) as refused:
        parse_assignments(items)
    assert str(refused.value) == message


@pytest.mark.parametrize("item", ["A.b", "A.b=", "=1,2", "A.b=1,,2"])
def test_bad_grid(item):
    with pytest.raises(OrchestratorError, match="expected NAME=v1,v2"):
        parse_grid([item])


def test_statistics_are_min_max_mean_and_rms_of_each_column():
    result = np.array([(3, 1.0), (-4, 2.0)], dtype=[("a", np.int32), ("b", float)])
    stats = statistics(result, ["a", "b"])
    assert stats == {"a.min": -4.0, "a.max": 3.0, "a.mean": -0.5, "a.rms": math.sqrt(12.5),
                     "b.min": 1.0, "b.max": 2.0, "b.mean": 1.5, "b.rms": math.sqrt(2.5)}
    assert all(type(v) is float for v in stats.values())
    assert statistics(result, []) == {}


def test_a_run_in_this_process_reports_its_statistics_and_metrics(spec, worker):
    run_id, status, error, metrics, wall = run_one(spec(metrics="sweep_faults:samples"), "r1",
                                                   {"C.gain": "2", "C.seed": "1"})
    assert (run_id, status, error) == ("r1", "ok", None) and 0 < wall < 60
    y = ramp(1, 2)
    assert metrics == {"C.y.min": 1.0, "C.y.max": 3.0, "C.y.mean": 2.0, "C.y.rms": pytest.approx(rms(y), rel=1e-15),
                       "samples": 5.0}
    assert metrics["C.y.rms"] == pytest.approx(math.sqrt(4.5), rel=1e-15)


@pytest.mark.parametrize("metrics, stats, recorded", [
    ("sweep_faults:columns", (), "time,C.y"),                          # every output
    ("sweep_faults:columns", ("C.twice",), "time,C.y,C.twice"),        # and the statistics'
    ("sweep_faults:columns_of_twice", (), "time,C.twice"),             # those the function names
    ("sweep_faults:columns_of_twice", ("C.y", "C.twice"), "time,C.twice,C.y"),
])
def test_a_run_records_what_its_metrics_function_names_and_the_statistics(spec, worker, metrics, stats, recorded):
    _, status, error, reported, _ = run_one(spec(metrics=metrics, stats=stats), "r", {"C.gain": "2", "C.seed": "1"})
    assert (status, error, reported["columns"]) == ("ok", None, recorded)
    if "C.y" in stats:
        assert reported["C.y.max"] == 3.0


def test_statistics_of_a_variable_that_is_not_an_output(spec, worker):
    _, status, error, metrics, _ = run_one(spec(stats=("C.twice", "C.y")), "r", {"C.gain": "2", "C.seed": "1"})
    assert (status, error) == ("ok", None)
    assert (metrics["C.twice.min"], metrics["C.twice.max"], metrics["C.y.max"]) == (2.0, 6.0, 3.0)


def test_a_worker_keeps_one_execution_per_system_and_run_configuration(spec, worker):
    first = spec()
    run_one(first, "a", {"C.gain": "2", "C.seed": "1"})
    kept = dict(worker._executions)
    assert list(kept) == [(first.ssp, 1.0, 0.25, "jacobi", False)]
    _, execution = kept[(first.ssp, 1.0, 0.25, "jacobi", False)]
    assert execution.config == RunConfig(stop_time=1.0, step=0.25, algorithm="jacobi", strict=False)
    assert len(execution.instances) == 1     # kept: the next run resets it rather than instantiating again
    # the kept execution serves the next run, with its own values, from the start again
    _, status, _, metrics, _ = run_one(spec(grid=()), "b", {"C.gain": "3", "C.seed": "2"})
    assert status == "ok" and worker._executions == kept
    assert (metrics["C.y.min"], metrics["C.y.max"]) == (2.0, 5.0)
    run_one(spec(stop_time=0.5, algorithm="gauss-seidel", strict=True), "c", {"C.gain": "2", "C.seed": "1"})
    assert len(worker._executions) == 2
    other = worker._executions[(first.ssp, 0.5, 0.25, "gauss-seidel", True)][1]
    assert other.config == RunConfig(stop_time=0.5, step=0.25, algorithm="gauss-seidel", strict=True)
    executions = [execution for _, execution in worker._executions.values()]
    worker._close_all()
    assert worker._executions == {} and all(not e.instances for e in executions)


@pytest.mark.parametrize("values, metrics, error", [
    ({"C.gain": "-1", "C.seed": "1"}, None, r"^C: fmi2DoStep returned error at t = 0 s \(no message\)$"),
    ({"C.seed": "x"}, None, r"^value C.seed = x: 'x' is not a valid Integer$"),
    ({"C.gain": "2"}, "no_such_module:f",
     r"^metrics 'no_such_module:f': cannot be imported \(ModuleNotFoundError: No module named 'no_such_module'\)$"),
    ({"C.gain": "2"}, "sweep_faults:broken", r"^ZeroDivisionError: division by zero$"),   # named by its type
    ({"C.gain": "2"}, "sweep_faults:samples:x", r"^metrics 'sweep_faults:samples:x': module 'sweep_faults' has no "
                                                r"function 'samples:x'$"),
])
def test_a_failed_run_is_a_result_and_the_worker_starts_the_next_afresh(spec, worker, values, metrics, error):
    import re

    run_one(spec(), "before", {"C.gain": "1"})
    run_id, status, message, reported, wall = run_one(spec(metrics=metrics), "bad", values)
    assert (run_id, status, reported) == ("bad", "failed", {}) and 0 < wall < 60
    assert re.search(error, message), message
    if metrics is None:
        assert worker._executions == {}     # dropped: the next run instantiates again
    _, status, _, reported, _ = run_one(spec(), "after", {"C.gain": "2", "C.seed": "1"})
    assert status == "ok" and reported["C.y.max"] == 3.0


def test_a_run_whose_system_cannot_be_read_fails_without_raising(spec, worker, tmp_path):
    (tmp_path / "broken.ssd").write_text("<not/>")
    _, status, message, _, _ = run_one(spec(ssp=str(tmp_path / "broken.ssd")), "r", {})
    assert status == "failed" and "broken.ssd" in message and worker._executions == {}


def test_the_worker_loop_runs_what_it_is_sent_in_order_until_none(spec, worker):
    parent, child = multiprocessing.Pipe()
    for task in [("a", {"C.gain": "2", "C.seed": "1"}), ("b", {"C.gain": "-1"}), ("c", {"C.gain": "3", "C.seed": "0"})]:
        parent.send(task)
    parent.send(None)
    parent.send(("never", {}))
    interrupt = signal.getsignal(signal.SIGINT)
    try:
        sweep._worker_main(child, spec())
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN   # the sweep decides when its workers stop
    finally:
        signal.signal(signal.SIGINT, interrupt)
    assert parent.recv() == sweep._STARTED   # first of all: the worker runs
    outcomes = [parent.recv() for _ in range(3)]
    assert [(o[0], o[1]) for o in outcomes] == [("a", "ok"), ("b", "failed"), ("c", "ok")]
    assert outcomes[2][3]["C.y.max"] == 3.0
    assert not parent.poll(0.2)         # nothing after the third
    assert worker._executions == {}     # closed when told to stop


def test_the_store_keeps_runs_their_attempts_and_order(tmp_path):
    store = SweepStore(tmp_path / "sub" / "s.sqlite")
    for run_id, status, attempts in [("b", "ok", 1), ("a", "lost", 3), ("c", "failed", 2)]:
        store.add(run_id, "sys.ssd", "0123456789abcdef0123", {"stop_time": 1.0, "step": 0.5, "algorithm": "jacobi",
                                                               "stats": []},
                  {"C.gain": "2"}, status, None if status == "ok" else "why", {"m": 1.5} if status == "ok" else {},
                  0.25, attempts)
    assert store.finished() == {"b", "c"}          # a lost run is tried again
    assert [(r["id"], r["attempts"]) for r in store.rows()] == [("b", 1), ("a", 3), ("c", 2)]   # as they finished
    assert [r["id"] for r in store.rows(["c", "x", "b"])] == ["c", "b"]
    assert store.rows(["b"]) == [{"id": "b", "system": "sys.ssd", "system_digest": "0123456789abcdef",
                                  "stop_time": 1.0, "step": 0.5, "algorithm": "jacobi", "C.gain": "2", "status": "ok",
                                  "error": "", "attempts": 1, "m": 1.5, "wall_s": 0.25}]
    store.add("a", "sys.ssd", "d", {}, {}, "ok", None, {}, 0.1, 4)   # a run again replaces its row
    assert store.rows(["a"])[0]["attempts"] == 4 and store.finished() == {"a", "b", "c"}
    csv = store.export_csv(tmp_path / "s.csv", ["c", "b"]).read_text().splitlines()
    assert csv == ["id,system,system_digest,stop_time,step,algorithm,C.gain,status,error,attempts,wall_s,m",
                   "c,sys.ssd,0123456789abcdef,1.0,0.5,jacobi,2,failed,why,2,0.25,",
                   "b,sys.ssd,0123456789abcdef,1.0,0.5,jacobi,2,ok,,1,0.25,1.5"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.csv", "sub"]   # nothing written aside is left
    store.close()
    store.close()   # twice is harmless
    reopened = SweepStore(tmp_path / "sub" / "s.sqlite")
    assert reopened.finished() == {"a", "b", "c"}
    reopened.close()


def test_a_store_of_before_runs_had_identities_is_kept_aside(tmp_path):
    path = tmp_path / "old.sqlite"
    db = sqlite3.connect(str(path))
    db.execute("CREATE TABLE runs (id TEXT PRIMARY KEY, status TEXT)")
    db.execute("INSERT INTO runs VALUES ('x', 'ok')")
    db.commit()
    db.close()
    store = SweepStore(path)
    assert store.finished() == set()
    assert store.db.execute("SELECT * FROM runs_without_identity").fetchall() == [("x", "ok")]
    store.close()


@pytest.mark.parametrize("make, message", [
    (lambda tmp: tmp / "text.sqlite", r"text.sqlite: not a sweep store"),
    (lambda tmp: "/dev/null/s.sqlite", r"^/dev/null/s.sqlite: cannot be opened \(/dev/null is not a folder\)$"),
])
def test_what_is_not_a_store_is_one_line(tmp_path, make, message):
    (tmp_path / "text.sqlite").write_text("not a database, long enough to be read as one " * 40)
    with pytest.raises(OrchestratorError, match=message):
        SweepStore(make(tmp_path))
    if "text" in message:   # the lock is let go: the file can be tried again
        with pytest.raises(OrchestratorError, match="not a sweep store"):
            SweepStore(make(tmp_path))


def test_a_second_sweep_on_the_same_store_is_refused(tmp_path):
    first = SweepStore(tmp_path / "s.sqlite")
    with pytest.raises(OrchestratorError, match=rf"s.sqlite is in use by another sweep \(pid {os.getpid()}, since "):
        SweepStore(tmp_path / "s.sqlite")
    first.close()
    SweepStore(tmp_path / "s.sqlite").close()   # free again


def check_rows(rows, stop=1.0):
    """Each stored run's statistics against the ramp worked out by hand from its values."""
    for row in rows:
        y = [v for v, t in zip(ramp(int(row["C.seed"]), float(row["C.gain"])), TIMES) if t <= stop]
        assert row["status"] == "ok" and row["attempts"] == 1
        assert (row["C.y.min"], row["C.y.max"]) == (min(y), max(y))
        assert row["C.y.mean"] == pytest.approx(sum(y) / len(y), rel=1e-15)
        assert row["C.y.rms"] == pytest.approx(rms(y), rel=1e-15)


def test_a_local_sweep_stores_every_run_and_resumes(spec, start, tmp_path, capsys, monkeypatch):
    private = tmp_path / "tmp"
    private.mkdir()
    monkeypatch.setenv("TMPDIR", str(private))   # where the workers unpack the FMU: spawned ones
    monkeypatch.setattr(tempfile, "tempdir", str(private))   # and forked ones (this process has its folder)
    store = SweepStore(tmp_path / "s.sqlite")
    summary = run_sweep(spec(), store, workers=2, progress=True)
    assert list(private.iterdir()) == []         # the workers ended cleanly and removed what they unpacked
    assert (summary.total, summary.ok, summary.failed, summary.lost, summary.reused) == (4, 4, 0, 0, 0)
    assert summary.complete and summary.errors == [] and summary.wall > 0
    assert "4/4" in capsys.readouterr().err     # the progress bar
    rows = store.rows(summary.order)
    assert [(r["C.gain"], r["C.seed"]) for r in rows] == [("2", "1"), ("2", "2"), ("3", "1"), ("3", "2")]
    check_rows(rows)
    again = run_sweep(spec(), store, workers=2, progress=True)
    assert (again.total, again.reused, again.ok, again.order) == (4, 4, 0, summary.order)
    assert capsys.readouterr().err == ""        # nothing ran, no bar
    # another sweep on the same store (another stop time): its own runs, its CSV holds them only
    other = run_sweep(spec(stop_time=0.5, grid=parse_grid(["C.gain=2"]), seeds=1), store, workers=1, progress=False)
    assert (other.total, other.reused, other.ok) == (1, 0, 1)
    check_rows(store.rows(other.order), stop=0.5)
    csv = store.export_csv(tmp_path / "o.csv", other.order).read_text().splitlines()
    assert len(csv) == 2 and csv[1].startswith(f"{other.order[0]},{spec().ssp},")
    store.close()


def test_a_failing_run_is_stored_and_the_sweep_goes_on(spec, tmp_path):
    store = SweepStore(tmp_path / "s.sqlite")
    summary = run_sweep(spec(grid=parse_grid(["C.gain=-1,2"]), seeds=1), store, workers=1, progress=False)
    assert (summary.ok, summary.failed, summary.lost, summary.complete) == (1, 1, 0, False)
    assert summary.errors == ["{'C.gain': '-1', 'C.seed': '1'}: C: fmi2DoStep returned error at t = 0 s (no message)"]
    failed, ok = store.rows(summary.order)
    assert (failed["status"], failed["attempts"]) == ("failed", 1)
    check_rows([ok])
    assert store.finished() == set(summary.order)    # a run that failed by itself is not run again
    store.close()


def test_a_lost_worker_costs_only_its_run_which_is_tried_again(spec, start, tmp_path, monkeypatch):
    monkeypatch.setenv(MARKER, str(tmp_path / "died"))
    store = SweepStore(tmp_path / "s.sqlite")
    summary = run_sweep(spec(grid=(), seeds=4, metrics="sweep_faults:die_once"), store, workers=2, progress=False)
    assert (summary.ok, summary.lost, summary.failed) == (4, 0, 0)
    assert sorted(r["attempts"] for r in store.rows(summary.order)) == [1, 1, 1, 2]   # one run, once more
    assert {r["samples"] for r in store.rows()} == {5.0}
    store.close()


def test_a_run_whose_worker_always_dies_is_lost_and_tried_again_on_resume(spec, start, tmp_path):
    store = SweepStore(tmp_path / "s.sqlite")
    dying = spec(grid=parse_grid(["C.gain=1,2"]), seeds=0, seed_variable=None, metrics="sweep_faults:always_die")
    summary = run_sweep(dying, store, workers=1, progress=False)
    assert (summary.ok, summary.lost, summary.complete) == (0, 2, False)
    assert summary.errors == [f"{{'C.gain': '{g}'}}: worker lost {MAX_ATTEMPTS} times (last exit status 9)"
                              for g in "12"]
    rows = store.rows(summary.order)
    assert [(r["status"], r["attempts"]) for r in rows] == [("lost", MAX_ATTEMPTS)] * 2
    assert store.finished() == set()   # a resume runs them again
    store.close()


def test_workers_that_exit_before_they_start_stop_the_sweep_after_three_in_a_row(spec, start, tmp_path,
                                                                                 monkeypatch):
    # in this process, with workers that exit at once in place of the real ones (the script tests below run
    # the sweep in a child process, which mutmut does not see)
    monkeypatch.setenv(STARTS, str(tmp_path))
    monkeypatch.setattr(sweep, "_worker_main", sweep_faults.exit_before_start)
    store = SweepStore(tmp_path / "s.sqlite")
    with pytest.raises(OrchestratorError) as refused:
        run_sweep(spec(), store, workers=1, progress=False)
    said = f"sweep workers exit before they start ({MAX_ATTEMPTS} in a row, exit status 1; their error is printed above)"
    # the main guard is named where it is the likely reason: only a spawned worker imports the main script
    assert str(refused.value) == said + {"fork": "", "spawn": GUARD_HINT}[start]
    assert sorted(int(p.name) for p in tmp_path.iterdir() if p.name.isdigit()) == list(range(1, MAX_ATTEMPTS + 1))
    assert store.rows() == []
    store.close()


def test_a_worker_that_starts_ends_the_row_of_those_that_did_not(spec, start, tmp_path, monkeypatch):
    # workers 1 and 2 exit before they start, 3 starts and dies in its first run (die_once), 4 and 5 exit
    # before they start, 6 runs the rest: never three in a row, and only the run that died is charged
    monkeypatch.setenv(STARTS, str(tmp_path))
    monkeypatch.setenv(MARKER, str(tmp_path / "died"))
    monkeypatch.setattr(sweep, "_worker_main", sweep_faults.start_every_third)
    store = SweepStore(tmp_path / "s.sqlite")
    summary = run_sweep(spec(grid=(), seeds=2, metrics="sweep_faults:die_once"), store, workers=1, progress=False)
    assert (summary.ok, summary.lost, summary.failed) == (2, 0, 0)
    assert sorted(r["attempts"] for r in store.rows()) == [1, 2]
    assert len([p for p in tmp_path.iterdir() if p.name.isdigit()]) == 6
    store.close()


SWEEP_SCRIPT = textwrap.dedent("""\
    import os, sys
    from orchestrator.cli import parse_grid
    from orchestrator.sweep import SweepSpec, SweepStore, run_sweep
    {before}
    spec = SweepSpec(ssp=sys.argv[1], grid=parse_grid(["C.gain=2,3,4"]), stop_time=1.0, step=0.25)
    {guard}
        summary = run_sweep(spec, SweepStore(sys.argv[2]), workers=2, progress=False)
        print(summary.ok, summary.lost)
    """)


def run_script(script: str, *args: str, stdin: bool = False, tmp_path=None) -> subprocess.CompletedProcess:
    if stdin:
        return subprocess.run([sys.executable, "-", *args], input=script, capture_output=True, text=True, timeout=25)
    path = tmp_path / "my_sweep.py"
    path.write_text(script)
    return subprocess.run([sys.executable, str(path), *args], capture_output=True, text=True, timeout=25)


def test_a_worker_that_died_before_it_was_sent_its_run_costs_the_run_nothing(spec, start, tmp_path, monkeypatch):
    # workers 1 and 2 exit at once and are gone before the sweep sends them a run (their pipes broken); 3 runs
    monkeypatch.setenv(STARTS, str(tmp_path))
    monkeypatch.setattr(sweep, "_worker_main", sweep_faults.start_every_third)
    started = sweep._LocalPool._start

    def start_and_give_it_time_to_die(pool):
        worker = started(pool)
        worker.process.join(2.0 if start == "spawn" else 0.5)
        return worker
    monkeypatch.setattr(sweep._LocalPool, "_start", start_and_give_it_time_to_die)
    store = SweepStore(tmp_path / "s.sqlite")
    summary = run_sweep(spec(grid=(), seeds=2), store, workers=1, progress=False)
    assert (summary.ok, summary.lost, summary.failed) == (2, 0, 0)
    assert [r["attempts"] for r in store.rows()] == [1, 1]
    assert len([p for p in tmp_path.iterdir() if p.name.isdigit()]) == 3
    store.close()


# a script whose process runs another thread: its sweep's workers are spawned (start_method)
WITH_A_THREAD = "import threading, time\nthreading.Thread(target=time.sleep, args=(60,), daemon=True).start()"


@pytest.mark.parametrize("stdin", [False, True], ids=["script without a main guard", "script on standard input"])
def test_a_script_without_a_main_guard_sweeps_on_forked_workers(spec, tmp_path, stdin):
    script = SWEEP_SCRIPT.format(before="", guard="if True:")
    done = run_script(script, spec().ssp, str(tmp_path / "s.sqlite"), stdin=stdin, tmp_path=tmp_path)
    assert (done.returncode, done.stdout.split(), done.stderr) == (0, ["3", "0"], "")


@pytest.mark.parametrize("stdin", [False, True], ids=["script without a main guard", "script on standard input"])
def test_spawned_workers_that_cannot_start_stop_the_sweep_in_one_line_and_cost_no_run(spec, tmp_path, stdin):
    store_file = tmp_path / "s.sqlite"
    store = SweepStore(store_file)
    first = run_sweep(spec(grid=parse_grid(["C.gain=2"]), seeds=0, seed_variable=None), store, workers=1,
                      progress=False)
    store.close()
    assert first.ok == 1
    script = SWEEP_SCRIPT.format(before=WITH_A_THREAD, guard="if True:")   # spawn runs it again in every worker
    done = run_script(script, spec().ssp, str(store_file), stdin=stdin, tmp_path=tmp_path)
    assert done.returncode == 1
    message = done.stderr.strip().splitlines()[-1]
    assert message == (f"orchestrator.OrchestratorError: sweep workers exit before they start ({MAX_ATTEMPTS} in a "
                       f"row, exit status 1; their error is printed above){GUARD_HINT}")
    # each worker said why; no more were started than the limit and the one that was starting beside them
    # (the last traceback is the script's), not three per run (9) as for workers lost while running
    assert MAX_ATTEMPTS <= done.stderr.count("Traceback (most recent call last)") - 1 <= MAX_ATTEMPTS + 1
    store = SweepStore(store_file)
    assert [(r["C.gain"], r["status"]) for r in store.rows()] == [("2", "ok")]   # what was done is kept, none lost
    store.close()


def test_a_spawned_worker_that_exits_before_it_starts_costs_its_run_nothing(spec, tmp_path):
    # the first worker to import the script exits at once (as an import-time failure would); the others run
    before = (f"{WITH_A_THREAD}\n"
              "if __name__ != '__main__':\n"
              "    try:\n"
              "        os.close(os.open(sys.argv[2] + '.once', os.O_CREAT | os.O_EXCL | os.O_WRONLY))\n"
              "        sys.exit(3)\n"
              "    except FileExistsError:\n"
              "        pass")
    script = SWEEP_SCRIPT.format(before=before, guard='if __name__ == "__main__":')
    done = run_script(script, spec().ssp, str(tmp_path / "s.sqlite"), tmp_path=tmp_path)
    assert (done.returncode, done.stdout.split()) == (0, ["3", "0"]), done.stderr
    store = SweepStore(tmp_path / "s.sqlite")
    assert [r["attempts"] for r in store.rows()] == [1, 1, 1]   # the worker that never started charged no run
    store.close()


@pytest.mark.parametrize("change, message", [
    (dict(ssp="/no/such.ssd"), r"^/no/such.ssd: no such file$"),
    (dict(seed_variable=None), r"^a sweep over seeds needs the variable the seeds go to \(seed_variable\)$"),
    (dict(stats=("C.nothing",)), r"C.nothing"),
    (dict(grid=parse_grid(["C.seed=1,x"]), seeds=0), r"^value C.seed = x: 'x' is not a valid Integer$"),
    (dict(grid=parse_grid(["C.nothing=1"])), r"C.nothing"),
    (dict(seeds=3, seed_variable="C.gain"), None),   # seeds to a Real: fine
    (dict(seeds=3000000000), r"3000000000 is outside the range of an FMI Integer"),
    (dict(stop_time=float("inf")), r"stop time inf s: must be finite"),
    (dict(metrics="sweep_faults"), r"^metrics 'sweep_faults': expected module:function$"),
    (dict(metrics=":samples"), r"^metrics ':samples': expected module:function$"),
    (dict(metrics="sweep_faults:"), r"^metrics 'sweep_faults:': expected module:function$"),
    (dict(metrics="sweep_faults:MARKER"), r"^metrics 'sweep_faults:MARKER': module 'sweep_faults' has no function "
                                          r"'MARKER'$"),
    (dict(metrics="no_such_module:f"), r"^metrics 'no_such_module:f': cannot be imported \(ModuleNotFoundError"),
    (dict(metrics="sweep_faults:reads_nothing"), r"^metrics 'sweep_faults:reads_nothing': component 'C' \(Ramp.fmu\) "
                                                 r"has no variable 'nothing'$"),
    (dict(metrics="sweep_faults:names_as_text"), r"^metrics 'sweep_faults:names_as_text': its 'variables' must be a "
                                                 r"list of variable names, not 'C.y'$"),
    (dict(grid=parse_grid(["C.gain=2", "C.gain=3"])), r"^grid: 'C.gain' is swept twice; give all its values at once$"),
    (dict(fixed=(("C.gain", "2"),)), r"^grid: 'C.gain' is swept and also given one value for every run \(--set\)$"),
    (dict(grid=parse_grid(["C.gain=2,3,2"])), r"^grid: 'C.gain' takes the value 2 twice$"),
    (dict(grid=parse_grid(["C.seed=1,2"])), r"^'C.seed' takes the seeds 1..2; it cannot also be swept or set$"),
    (dict(grid=(), fixed=(("C.seed", "5"),)), r"^'C.seed' takes the seeds 1..2; it cannot also be swept or set$"),
    # what only the check's own execution meets, with the spec's step, algorithm and values
    (dict(step=0.3), r"stop time 1 s is not a whole number of steps of 0.3 s"),
    (dict(algorithm="nope"), r"^unknown algorithm 'nope'"),
    (dict(grid=(), seeds=0, fixed=(("C.nothing", "1"),)), r"C.nothing"),   # no grid, no seeds: only the values
])
def test_a_sweep_with_wrong_names_or_values_is_refused_before_any_run(spec, tmp_path, change, message):
    store = SweepStore(tmp_path / "s.sqlite")
    try:
        if message is None:
            assert run_sweep(spec(**change, grid=()), store, workers=1, progress=False).ok == 3
        else:
            with pytest.raises(OrchestratorError, match=message):
                run_sweep(spec(**change), store, workers=1, progress=False)
            assert store.rows() == []
    finally:
        store.close()


# an FMI 3.0 FMU with outputs of every kind a statistic might be asked of
OUTPUTS = CModel("Outputs", [Var("n", "Int32", causality="output", initial="exact", start=0),
                             Var("on", "Boolean", causality="output", initial="exact", start=0),
                             Var("label", "String", causality="output"),
                             Var("blob", "Binary", causality="output", initial="exact", start="00"),
                             Var("vec", "Float64", causality="output", dimensions=(2,))],
                  outputs='strcpy(V(label), "text"); A(vec)[0] = t; A(vec)[1] = 2 * t;', step="V(n) += 1; V(on) = 1;",
                  dependencies={"n": [], "on": [], "label": [], "blob": [], "vec": []}, stop_time=1.0, step_size=0.5,
                  fmi_version=3)


@pytest.mark.parametrize("stat, said", [
    ("O.label", "statistic of O.label: a String has no min, max, mean or RMS (numbers only)"),
    ("O.blob", "statistic of O.blob: a Binary has no min, max, mean or RMS (numbers only)"),
    ("O.vec", "statistic of O.vec: an array has no min, max, mean or RMS (numbers only)"),
    ("O.n", 2.0), ("O.on", 1.0),   # numbers, and Booleans as 0 and 1: their max over the run
])
def test_a_statistic_of_what_is_no_number_is_refused_before_any_run(tmp_path, stat, said):
    """``said``: the refusal, or the statistic's max where there is none."""
    # each run would fail on it: a String's text is no float, a Binary or an array is not recorded
    build(OUTPUTS, tmp_path)
    path = ssd(tmp_path, f'''<ssd:System name="Root"><ssd:Elements>{component("O", "Outputs")}</ssd:Elements>
        </ssd:System>''', name="outputs")
    store = SweepStore(tmp_path / "s.sqlite")
    try:
        spec = SweepSpec(ssp=str(path), stats=(stat,))
        if not isinstance(said, str):
            summary = run_sweep(spec, store, workers=1, progress=False)
            assert summary.ok == 1 and store.rows()[0][f"{stat}.max"] == said
        else:
            with pytest.raises(OrchestratorError, match=f"^{re.escape(said)}$"):
                run_sweep(spec, store, workers=1, progress=False)
            assert store.rows() == []
    finally:
        store.close()


@pytest.mark.parametrize("workers", [0, -1])
def test_a_sweep_without_a_worker_is_refused(spec, tmp_path, workers):
    store = SweepStore(tmp_path / "s.sqlite")
    try:   # it waited for ever on no worker
        with pytest.raises(OrchestratorError, match=rf"^workers = {workers}: a sweep needs at least one worker$"):
            run_sweep(spec(), store, workers=workers, progress=False)
        assert store.rows() == []
    finally:
        store.close()


def test_with_strict_a_binding_that_matches_nothing_is_refused_before_any_run(spec, tmp_path):
    build(RAMP, tmp_path)
    bound = ssd(tmp_path, f'<ssd:System name="Root"><ssd:Elements>'
                          f'{component("C", "Ramp", bindings=values(("nothing", "Real", 1, "")))}'
                          f'</ssd:Elements></ssd:System>', name="bound")
    store = SweepStore(tmp_path / "s.sqlite")
    try:
        assert run_sweep(spec(ssp=str(bound), grid=(), seeds=1), store, workers=1, progress=False).ok == 1
        with pytest.raises(OrchestratorError, match="nothing"):
            run_sweep(spec(ssp=str(bound), grid=(), seeds=1, strict=True), store, workers=1, progress=False)
    finally:
        store.close()


def test_a_changed_system_file_makes_new_runs(spec, tmp_path):
    build(RAMP, tmp_path)
    body = f'<ssd:System name="Root"><ssd:Elements>{component("C", "Ramp")}</ssd:Elements></ssd:System>'
    system_path = ssd(tmp_path, body, name="ramp")
    store = SweepStore(tmp_path / "s.sqlite")
    try:
        first = run_sweep(spec(ssp=str(system_path)), store, workers=1, progress=False)
        assert (first.total, first.reused) == (4, 0)
        ssd(tmp_path, "<!-- edited -->" + body, name="ramp")   # the same system in other bytes: a new identity
        again = run_sweep(spec(ssp=str(system_path)), store, workers=1, progress=False)
        assert (again.total, again.reused, again.ok) == (4, 0, 4) and not set(again.order) & set(first.order)
    finally:
        store.close()


def test_a_sweep_shows_its_progress_unless_told_not_to(spec, tmp_path, capsys):
    store = SweepStore(tmp_path / "s.sqlite")
    try:
        run_sweep(spec(grid=(), seeds=1), store, workers=1)
        assert "1/1" in capsys.readouterr().err
        run_sweep(spec(grid=(), seeds=2), store, workers=1, progress=False)
        assert capsys.readouterr().err == ""
    finally:
        store.close()


def test_an_unreachable_scheduler_is_refused_before_any_run(spec, tmp_path):
    store = SweepStore(tmp_path / "s.sqlite")
    with pytest.raises(OrchestratorError, match=r"^scheduler tcp://127.0.0.1:9: cannot connect \(Connection refused\)$"):
        run_sweep(spec(), store, scheduler="tcp://127.0.0.1:9", progress=False)
    with pytest.raises(OrchestratorError, match=r"^scheduler 127.0.0.1:9: cannot connect \(Connection refused\)$"):
        sweep._reachable("127.0.0.1:9")   # no scheme: TCP
    with pytest.raises(OrchestratorError, match=r"^scheduler tcp://127.0.0.1:99999: cannot connect \(Port out of "
                                                r"range 0-65535\)$"):
        sweep._reachable("tcp://127.0.0.1:99999")
    with pytest.raises(OrchestratorError, match=r"^scheduler tcp://nohost: cannot connect"):
        sweep._reachable("tcp://nohost")
    assert store.rows() == []
    store.close()


@pytest.mark.parametrize("raised, reason", [
    (TimeoutError("timed out"), "timed out"),        # a scheduler whose host does not answer: 10 s at most
    (ConnectionRefusedError(111, "Connection refused"), "Connection refused"),
    (OSError(), "OSError"),                          # no message: its type
])
def test_what_an_unreachable_scheduler_says(monkeypatch, raised, reason):
    import socket

    asked = []

    def connect(address, timeout=None):
        asked.append((address, timeout))
        raise raised
    monkeypatch.setattr(socket, "create_connection", connect)
    with pytest.raises(OrchestratorError, match=rf"^scheduler tcp://h:1234: cannot connect \({reason}\)$"):
        sweep._reachable("tcp://h:1234")
    assert asked == [(("h", 1234), 10.0)]


class FakeClient:
    """distributed.Client as _on_cluster uses it, running the runs in this process, one at a time: a run whose
    gain is 99 is lost by the cluster (KilledWorker). Tells what it was asked."""

    made = []

    def __init__(self, address, timeout=None):
        if address.endswith(":1"):
            raise TimeoutError("Timed out trying to connect")
        self.address, self.timeout, self.pure, self.closed = address, timeout, None, False
        FakeClient.made.append(self)

    def get_executor(self, pure=True):
        import concurrent.futures

        from distributed.scheduler import KilledWorker

        self.pure = pure
        client = self

        class Executor:
            def submit(self, function, spec, run_id, values):
                assert not client.closed
                future = concurrent.futures.Future()
                if values.get("C.gain") == "99":
                    last = type("WorkerState", (), {"address": "tcp://127.0.0.1:4711"})()
                    future.set_exception(KilledWorker(run_id, last, 3))
                else:
                    future.set_result(function(spec, run_id, values))
                return future
        return Executor()

    def close(self):
        self.closed = True


@pytest.fixture
def listening():
    """An address where something listens (what _reachable asks of a scheduler)."""
    import socket

    with socket.create_server(("127.0.0.1", 0)) as server:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"


def test_a_sweep_on_a_cluster_stores_what_its_executor_returns(spec, worker, tmp_path, monkeypatch, listening):
    import distributed

    FakeClient.made.clear()
    monkeypatch.setattr(distributed, "Client", FakeClient)
    store = SweepStore(tmp_path / "s.sqlite")
    summary = run_sweep(spec(grid=parse_grid(["C.gain=-1,2,99"]), seeds=1), store, scheduler=listening,
                        progress=False)
    assert (summary.ok, summary.failed, summary.lost) == (1, 1, 1)
    failed, ok, lost = store.rows(summary.order)
    assert (failed["status"], failed["attempts"], lost["status"], lost["attempts"]) == ("failed", 1, "lost", MAX_ATTEMPTS)
    assert lost["error"].startswith("worker lost 3 times (last exit status ") and "4711" in lost["error"]
    check_rows([ok])
    client, = FakeClient.made
    assert (client.address, client.timeout, client.pure, client.closed) == (listening, "20s", False, True)
    with pytest.raises(OrchestratorError, match=r"^scheduler tcp://127.0.0.1:1: cannot connect \(Timed out trying "
                                                r"to connect\)$"):
        sweep._on_cluster(spec(), [], "tcp://127.0.0.1:1", None)
    store.close()


@pytest.mark.skipif("MUTANT_UNDER_TEST" in os.environ,
                    reason="a Dask cluster cannot start in mutmut's forked test processes (they hang)")
def test_a_dask_cluster_runs_the_same_sweep(spec, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        store = SweepStore(tmp_path / "dask.sqlite")
        summary = run_sweep(spec(grid=parse_grid(["C.gain=-1,2,3"])), store, scheduler=cluster.scheduler_address,
                            progress=False)
    assert (summary.ok, summary.failed, summary.lost) == (4, 2, 0)
    rows = store.rows(summary.order)
    assert [r["status"] for r in rows] == ["failed"] * 2 + ["ok"] * 4
    check_rows(rows[2:])
    store.close()


def test_the_worker_count_defaults_to_the_cores_this_process_may_use(monkeypatch):
    assert sweep._worker_count(3) == 3
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0}, raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 8)
    assert sweep._worker_count(None) == 1          # the cores this process may use, not all of them
    monkeypatch.delattr(os, "sched_getaffinity")   # where the platform cannot say: all cores
    assert sweep._worker_count(None) == 8
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert sweep._worker_count(None) == 1


@pytest.mark.parametrize("platform, threads, method", [
    ("linux", 1, "fork"), ("linux", 2, "spawn"), ("darwin", 1, "spawn"), ("win32", 1, "spawn")])
def test_workers_are_forked_on_linux_where_no_other_thread_runs(monkeypatch, platform, threads, method):
    monkeypatch.setattr(sys, "platform", platform)
    monkeypatch.setattr(threading, "active_count", lambda: threads)
    assert sweep.start_method() == method


def test_a_thread_of_this_process_makes_the_workers_spawned():
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        assert sweep.start_method() == "spawn"
    finally:
        stop.set()
        thread.join()


def test_the_progress_bar_starts_no_thread(capsys):
    before = threading.active_count()
    bar = sweep._progress_bar(4, 1, "ramp")   # tqdm's own would start its monitor thread
    assert threading.active_count() == before
    bar.update(1)
    bar.close()
    assert "ramp:  50%" in capsys.readouterr().err


def test_local_workers_are_fresh_processes_that_end_with_the_sweep(spec, start):
    pool = sweep._LocalPool(spec(), 1)
    worker = pool._start()
    process = worker.process
    assert process.daemon and (worker.task, worker.started) == (None, False)   # a sweep that dies takes its workers with it
    assert worker.spawned == (start == "spawn")
    pool.close()
    assert process.exitcode == 0 and pool._workers == []


def test_forked_workers_end_when_the_sweeps_ends_of_their_pipes_close(spec, monkeypatch):
    # as when the sweep's process is killed: a worker sees its pipe end only when every copy of the sweep's
    # end is closed, and a fork holds copies of its own and of the earlier workers'
    monkeypatch.setattr(sweep, "start_method", lambda: "fork")
    pool = sweep._LocalPool(spec(), 2)
    workers = [pool._start(), pool._start()]
    pool._workers = []
    try:
        for worker in workers:
            assert worker.connection.recv() == sweep._STARTED
        for worker in workers:   # the first while the second, forked after it, still runs
            worker.connection.close()
            worker.process.join(10)
            assert worker.process.exitcode == 0   # quietly: nobody is left to take a result
    finally:   # a worker left behind would hold the test run's output open
        for worker in workers:
            worker.process.kill()


def test_a_forked_worker_does_not_hold_the_stores_lock(spec, tmp_path, monkeypatch):
    # a sweep killed while its workers run leaves its store to the next sweep
    monkeypatch.setattr(sweep, "start_method", lambda: "fork")
    store = SweepStore(tmp_path / "s.sqlite")
    pool = sweep._LocalPool(spec(), 1)
    worker = pool._start()
    try:
        assert worker.connection.recv() == sweep._STARTED
        store._lock.close()   # as a killed process's files are closed: without unlocking
        assert worker.process.is_alive()
        SweepStore(tmp_path / "s.sqlite").close()   # not refused as "in use by another sweep"
    finally:
        pool.close()
        store.close()


def test_a_fork_closes_its_copy_of_every_open_stores_lock_and_leaves_the_database(tmp_path):
    # what a forked worker does first (os.register_at_fork), here in this process, where mutmut sees it; its
    # effect across processes is the test above
    store = SweepStore(tmp_path / "s.sqlite")
    sweep._close_store_locks_in_child()
    assert store._lock.closed and store not in sweep._open_stores
    SweepStore(tmp_path / "s.sqlite").close()   # this process held the lock's only copy
    assert store.finished() == set()            # the database is the parent's to close
    store.close()


def test_a_forked_worker_leaves_its_parents_executions_alone(spec, worker, tmp_path, monkeypatch):
    unpacked = tmp_path / "tmp"
    unpacked.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(unpacked))
    monkeypatch.setattr(sweep, "start_method", lambda: "fork")
    assert run_one(spec(), "here", {"C.gain": "2"})[1] == "ok"   # an execution of this process, kept
    kept, folders = dict(sweep._executions), sorted(unpacked.iterdir())
    assert len(kept) == 1 and len(folders) == 1
    pool = sweep._LocalPool(spec(), 1)
    started = pool._start()
    assert started.connection.recv() == sweep._STARTED
    pool.close()   # the worker ends, and closes its own executions only: its copy of this one is not its own
    assert started.process.exitcode == 0
    assert sweep._executions == kept and sorted(unpacked.iterdir()) == folders
    assert run_one(spec(), "again", {"C.gain": "3"})[1] == "ok"