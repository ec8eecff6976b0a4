"""Sweeps of the project's systems: identities that follow the parameter files, the KPIs as metrics, a killed
sweep command resumed, a Dask cluster, reuse by reset. How a sweep works on any FMU is tested in
tests/engine/test_sweep_store_and_workers.py."""
import dataclasses
import math
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cfmu import CModel, Var, build
from ssd_text import component, ssd
from truckapp.kpi import kpi_metrics, REQUIRED_COLUMNS, run_kpis
from truckapp.systems import SSP_MODELS
from orchestrator.execution import Execution, RunConfig
from orchestrator.observer import Recorder
from orchestrator.ssp import read_system
from orchestrator.cli import parse_grid
from orchestrator.execution import simulate
from orchestrator.sweep import SweepSpec, SweepStore, run_sweep, runs_of

ROOT = Path(__file__).resolve().parents[2]
DAY = str(SSP_MODELS / "day_assisted.ssd")


def spec(**kw):
    base = dict(ssp=DAY, grid=parse_grid(["AssistController.w_y=0.05,0.1"]), seeds=2, seed_variable="Driver.seed",
                stop_time=1.0,
                metrics="truckapp.kpi:kpi_metrics", stats=("TruckKinematics.u",))
    base.update(kw)
    return SweepSpec(**base)


@pytest.mark.fmu
def test_an_edited_parameter_file_or_another_system_of_the_same_name_is_a_new_run(built_fmus, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(SSP_MODELS / "parameters", copy / "parameters")
    (copy / "day_assisted.ssd").write_text((SSP_MODELS / "day_assisted.ssd").read_text()
                                           .replace("../build/fmus/", str(ROOT / "build" / "fmus") + "/"))

    def ids(path):
        with read_system(path) as system:
            return {r.id for r in runs_of(spec(ssp=str(path)), system.digest())}

    original, copied = ids(SSP_MODELS / "day_assisted.ssd"), ids(copy / "day_assisted.ssd")
    assert original.isdisjoint(copied)       # another file of the same name
    ssv = copy / "parameters" / "driver.ssv"
    text = ssv.read_text()
    assert '<ssv:Real value="24.0" unit="m/s"/>' in text
    ssv.write_text(text.replace('<ssv:Real value="24.0" unit="m/s"/>', '<ssv:Real value="23.0" unit="m/s"/>'))
    assert ids(copy / "day_assisted.ssd").isdisjoint(copied)   # an edited parameter file


@pytest.mark.fmu
def test_local_sweep_stores_every_run_and_resumes(built_fmus, tmp_path):
    store = SweepStore(tmp_path / "s.sqlite")
    summary = run_sweep(spec(), store, workers=2, progress=False)
    assert (summary.total, summary.ok, summary.failed, summary.lost, summary.reused) == (4, 4, 0, 0, 0)
    rows = store.rows(summary.order)
    assert {r["status"] for r in rows} == {"ok"}
    assert all("rms_path_error" in r for r in rows)
    # the statistics and KPIs of each run (which recorded only what they need) against the same run computed here,
    # every output recorded
    for row in rows:
        recorder = Recorder()
        with read_system(DAY) as system:
            simulate(system, RunConfig(stop_time=1.0, strict=True, values={"AssistController.w_y": row[
                "AssistController.w_y"], "Driver.seed": row["Driver.seed"]}), [recorder])
        u = recorder.result["TruckKinematics.u"]
        kpis = dataclasses.asdict(run_kpis(recorder.result))
        assert row["TruckKinematics.u.rms"] == pytest.approx(math.sqrt(sum(x * x for x in u) / len(u)), rel=1e-12)
        assert (row["TruckKinematics.u.min"], row["TruckKinematics.u.max"]) == (min(u), max(u))
        assert row["TruckKinematics.u.mean"] == pytest.approx(sum(u) / len(u), rel=1e-12)
        assert {name: row[name] for name in kpis} == kpis
    again = run_sweep(spec(), store, workers=2, progress=False)
    assert (again.reused, again.ok) == (4, 0)
    csv = store.export_csv(tmp_path / "s.csv", summary.order).read_text().splitlines()
    assert len(csv) == 5 and csv[0].startswith("id,system,system_digest,stop_time,step,algorithm,AssistController.w_y,"
                                               "Driver.seed,status,error,attempts")
    assert [line.split(",")[0] for line in csv[1:]] == summary.order  # the sweep's order, whichever finished first
    # another sweep on the same store (another stop time): its CSV holds its own runs only
    other = run_sweep(spec(stop_time=0.5, grid=parse_grid(["AssistController.w_y=0.05"]), seeds=1), store, workers=1,
                      progress=False)
    assert len(store.export_csv(tmp_path / "o.csv", other.order).read_text().splitlines()) == 2
    store.close()


@pytest.mark.fmu
def test_a_failing_run_is_recorded_and_the_sweep_goes_on(built_fmus, tmp_path):
    store = SweepStore(tmp_path / "s.sqlite")
    summary = run_sweep(spec(grid=parse_grid(["AssistController.w_y=0.05,2"]), seeds=1), store, workers=1,
                        progress=False)
    assert (summary.ok, summary.failed, summary.complete) == (1, 1, False)
    failed = [r for r in store.rows() if r["status"] == "failed"]
    assert failed[0]["AssistController.w_y"] == "2"
    assert "parameter 'w_y' = 2 is outside its valid range" in failed[0]["error"]
    store.close()


def children_of(pid: int) -> list[int]:
    """The processes whose parent is ``pid``, from /proc."""
    children = []
    for entry in Path("/proc").iterdir():
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if entry.name.isdigit() and int(fields[1]) == pid:
            children.append(int(entry.name))
    return children


def running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.fmu
@pytest.mark.parametrize("killed", ["its process group", "its process alone"])
def test_killed_sweep_loses_no_finished_run_and_resumes(built_fmus, tmp_path, killed):
    # a sweep killed alone (as the out-of-memory killer would) takes its worker with it: the worker ends at
    # its run's end, when it finds nobody to take the result
    command = [sys.executable, "-m", "truckapp.cli", "sweep", DAY, "--grid", "AssistController.w_y=0.05,0.1,0.2",
               "--seeds", "2", "--stop-time", "10", "--workers", "1", "--out", str(tmp_path)]
    child = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
    db = tmp_path / "day_assisted.sweep.sqlite"
    deadline = time.time() + 120
    stored = 0
    while time.time() < deadline and stored < 2:
        time.sleep(0.05)   # a run takes about 0.3 s: the sweep is caught part-way
        if db.exists():
            try:
                stored = sqlite3.connect(str(db)).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
            except sqlite3.OperationalError:
                pass
    workers = children_of(child.pid)
    assert len(workers) == 1
    if killed == "its process group":
        os.killpg(child.pid, signal.SIGKILL)
    else:
        os.kill(child.pid, signal.SIGKILL)
    child.wait()
    deadline = time.time() + 20
    while time.time() < deadline and any(running(pid) for pid in workers):
        time.sleep(0.05)
    assert not any(running(pid) for pid in workers)
    assert 2 <= stored < 6
    finished = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    assert finished.returncode == 0, finished.stderr
    kept = sqlite3.connect(str(db)).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    assert kept == 6
    line = finished.stdout.splitlines()[0]
    done = int(line.split(", ")[1].split()[0])
    assert "reused from the store" in line and done >= stored and f"{6 - done} ran" in line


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
    assert set(by_id) == {r["id"] for r in remote.rows()}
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


@pytest.mark.fmu
def test_the_sweep_command_exits_1_when_runs_failed(built_fmus, tmp_path):
    command = [sys.executable, "-m", "truckapp.cli", "sweep", DAY, "--grid", "AssistController.w_y=0.05,2",
               "--stop-time", "0.5", "--workers", "1", "--out", str(tmp_path)]
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 1, result.stderr
    assert "2 runs, 0 reused from the store, 1 ran, 1 failed, 0 lost" in result.stdout


def test_the_kpis_name_what_a_sweep_records_for_them():
    assert kpi_metrics.variables == REQUIRED_COLUMNS


def test_the_sweep_command_on_another_system_gives_no_kpis(tmp_path):
    model = CModel("Gain", [Var("k", causality="parameter", start=1.0), Var("y", causality="output")],
                   outputs="V(y) = V(k) * t;", dependencies={"y": []}, stop_time=1.0, step_size=0.5)
    build(model, tmp_path)
    system = ssd(tmp_path, f'<ssd:System name="Root"><ssd:Elements>{component("G", "Gain")}</ssd:Elements>'
                           f'</ssd:System>')
    command = [sys.executable, "-m", "truckapp.cli", "sweep", str(system), "--grid", "G.k=1,2", "--stat", "G.y",
               "--workers", "1", "--out", str(tmp_path / "out")]
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    header, *rows = (tmp_path / "out" / f"{system.stem}.sweep.csv").read_text().splitlines()
    assert header == "id,system,system_digest,stop_time,step,algorithm,G.k,status,error,attempts,G.y.min,G.y.max," \
                     "G.y.mean,G.y.rms,wall_s"
    assert [row.split(",")[11] for row in rows] == ["1.0", "2.0"]   # y = k t up to 1 s
