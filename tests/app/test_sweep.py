"""Sweeps: the runs of a spec, the resumable store, local processes and a Dask cluster, reuse by reset."""
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from truckapp.systems import SSP_MODELS
from orchestrator import OrchestratorError
from orchestrator.execution import Execution, RunConfig
from orchestrator.observer import Recorder
from orchestrator.ssp import read_system
from orchestrator.cli import parse_grid
from orchestrator.sweep import SweepSpec, SweepStore, run_sweep, runs_of

ROOT = Path(__file__).resolve().parents[2]
DAY = str(SSP_MODELS / "day_assisted.ssd")


def spec(**kw):
    base = dict(ssp=DAY, grid=parse_grid(["AssistController.w_y=0.05,0.1"]), seeds=2, seed_variable="Driver.seed",
                stop_time=1.0,
                metrics="truckapp.kpi:kpi_metrics", stats=("TruckKinematics.u",))
    base.update(kw)
    return SweepSpec(**base)


def test_runs_are_the_grid_times_the_seeds_with_stable_ids():
    runs = runs_of(spec(grid=parse_grid(["A.x=1,2,3", "B.y=a,b"]), seeds=4))
    assert len(runs) == 24 and len({i for i, _ in runs}) == 24
    assert runs == runs_of(spec(grid=parse_grid(["A.x=1,2,3", "B.y=a,b"]), seeds=4))
    assert {v["Driver.seed"] for _, v in runs} == {"1", "2", "3", "4"}
    assert runs_of(spec(seeds=0, grid=()))[0][1] == {}


@pytest.mark.parametrize("item", ["A.b", "A.b=", "=1,2", "A.b=1,,2"])
def test_bad_grid(item):
    with pytest.raises(OrchestratorError, match="expected NAME=v1,v2"):
        parse_grid([item])


@pytest.mark.fmu
def test_local_sweep_stores_every_run_and_resumes(built_fmus, tmp_path):
    store = SweepStore(tmp_path / "s.sqlite")
    summary = run_sweep(spec(), store, workers=2, progress=False)
    assert (summary.total, summary.ok, summary.failed, summary.skipped) == (4, 4, 0, 0)
    rows = store.rows()
    assert {r["status"] for r in rows} == {"ok"}
    assert all(r["TruckKinematics.u.min"] <= r["TruckKinematics.u.mean"] <= r["TruckKinematics.u.max"] for r in rows)
    assert all("rms_path_error" in r for r in rows)
    again = run_sweep(spec(), store, workers=2, progress=False)
    assert (again.skipped, again.ok) == (4, 0)
    order = [run_id for run_id, _ in runs_of(spec())]
    csv = store.export_csv(tmp_path / "s.csv", order).read_text().splitlines()
    assert len(csv) == 5 and csv[0].startswith("id,ssp,AssistController.w_y,Driver.seed,status,error")
    assert [line.split(",")[0] for line in csv[1:]] == order  # the sweep's order, whichever run finished first
    store.close()


@pytest.mark.fmu
def test_a_failing_run_is_recorded_and_the_sweep_goes_on(built_fmus, tmp_path):
    store = SweepStore(tmp_path / "s.sqlite")
    summary = run_sweep(spec(grid=parse_grid(["AssistController.w_y=0.05,2"]), seeds=1), store, workers=1,
                        progress=False)
    assert (summary.ok, summary.failed) == (1, 1)
    failed = [r for r in store.rows() if r["status"] == "failed"]
    assert failed[0]["AssistController.w_y"] == "2"
    assert "parameter 'w_y' = 2 is outside its valid range" in failed[0]["error"]
    store.close()


@pytest.mark.fmu
def test_killed_sweep_loses_no_finished_run_and_resumes(built_fmus, tmp_path):
    command = [sys.executable, "-m", "truckapp.cli", "sweep", DAY, "--grid", "AssistController.w_y=0.05,0.1,0.2",
               "--seeds", "2", "--stop-time", "3", "--workers", "1", "--out", str(tmp_path)]
    child = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
    db = tmp_path / "day_assisted.sweep.sqlite"
    deadline = time.time() + 120
    stored = 0
    while time.time() < deadline and stored < 2:
        time.sleep(0.2)
        if db.exists():
            try:
                stored = sqlite3.connect(str(db)).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
            except sqlite3.OperationalError:
                pass
    os.killpg(child.pid, signal.SIGKILL)
    child.wait()
    assert 2 <= stored < 6
    finished = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    assert finished.returncode == 0, finished.stderr
    kept = sqlite3.connect(str(db)).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    assert kept == 6
    line = finished.stdout.splitlines()[0]
    done = int(line.split(", ")[1].split()[0])
    assert done >= stored and f"{6 - done} ran" in line


@pytest.mark.fmu
def test_dask_cluster_runs_the_same_sweep(built_fmus, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        remote = SweepStore(tmp_path / "dask.sqlite")
        summary = run_sweep(spec(), remote, scheduler=cluster.scheduler_address, progress=False)
        assert (summary.ok, summary.failed) == (4, 0)
    local = SweepStore(tmp_path / "local.sqlite")
    run_sweep(spec(), local, workers=2, progress=False)
    by_id = {r["id"]: r for r in local.rows()}
    for row in remote.rows():
        assert row["rms_path_error"] == by_id[row["id"]]["rms_path_error"]
        assert row["TruckKinematics.u.rms"] == by_id[row["id"]]["TruckKinematics.u.rms"]


@pytest.mark.fmu
def test_reset_run_equals_a_fresh_run_bit_for_bit(built_fmus):
    system = read_system(DAY)
    reused = Execution(system, RunConfig(stop_time=3.0))
    results = []
    for seed in ("3", "4", "3"):  # the third run follows a reset after another seed
        recorder = Recorder()
        reused.run([recorder], values={"Driver.seed": seed}, keep=True)
        results.append(recorder.result)
    assert len(reused.instances) == 5  # kept for the next run
    reused.close()
    fresh = Execution(system, RunConfig(stop_time=3.0, values={"Driver.seed": "3"}))
    recorder = Recorder()
    fresh.run([recorder])
    fresh.close()
    for name in recorder.result.dtype.names:
        np.testing.assert_array_equal(results[0][name], recorder.result[name], err_msg=name)
        np.testing.assert_array_equal(results[2][name], recorder.result[name], err_msg=name)
    assert not np.array_equal(results[1]["Driver.head_yaw"], results[0]["Driver.head_yaw"])
