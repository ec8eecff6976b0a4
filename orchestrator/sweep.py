"""Sweeps: many runs of one SSP system, in worker processes or on a Dask cluster.

A :class:`SweepSpec` names the system, the grids of ``Component.variable`` values and
the number of seeds; its runs are the cartesian product of the grids times the seeds,
each with a stable id. :func:`run_sweep` sends the runs still missing from the store
to an executor (a local process pool, or a Dask cluster's executor: the same
``submit``/``as_completed`` path), and writes every finished run to an SQLite store in
its own transaction, so that a killed sweep loses no finished run and the same
command resumes with the missing ones. A run that fails is stored with its error.

Every worker process keeps one :class:`~orchestrator.execution.Execution` per system
and resets its FMU instances between runs (fmi2Reset) instead of instantiating them
again. What a run reports is a flat dict: the metrics of an optional user function
(``module:function`` taking the recorded result), and min, max, mean and RMS of each
variable asked for.
"""
from __future__ import annotations

import atexit
import concurrent.futures
import hashlib
import importlib
import itertools
import json
import os
import sqlite3
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import OrchestratorError

__all__ = ["SweepSpec", "runs_of", "SweepStore", "run_sweep", "run_one", "SweepSummary"]


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep; ``metrics`` is ``"module:function"`` (result array -> dict) or None."""

    ssp: str
    grid: tuple[tuple[str, tuple[str, ...]], ...] = ()
    seeds: int = 0
    seed_variable: str | None = None           # the Integer variable the seeds 1..N go to
    stats: tuple[str, ...] = ()
    metrics: str | None = None
    stop_time: float | None = None
    step: float | None = None
    algorithm: str = "jacobi"
    fixed: tuple[tuple[str, str], ...] = ()   # Component.variable=value for every run


def runs_of(spec: SweepSpec) -> list[tuple[str, dict[str, str]]]:
    """(id, values) of every run: grids times seeds; the id hashes the system and the values."""
    names = [n for n, _ in spec.grid]
    combos = itertools.product(*(values for _, values in spec.grid)) if spec.grid else [()]
    seeds = [str(s) for s in range(1, spec.seeds + 1)] or [None]
    runs = []
    for combo in combos:
        for seed in seeds:
            values = dict(spec.fixed)
            values.update(zip(names, combo))
            if seed is not None:
                values[spec.seed_variable] = seed
            key = json.dumps({"ssp": Path(spec.ssp).name, "stop": spec.stop_time, "step": spec.step,
                              "algorithm": spec.algorithm, "values": values}, sort_keys=True)
            runs.append((hashlib.sha256(key.encode()).hexdigest()[:16], values))
    return runs


class SweepStore:
    """An SQLite file of finished runs, one transaction per run."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(str(self.path))
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("CREATE TABLE IF NOT EXISTS runs (id TEXT PRIMARY KEY, ssp TEXT, params TEXT, status TEXT, "
                        "error TEXT, metrics TEXT, wall REAL, finished REAL)")
        self.db.commit()

    def done(self) -> set[str]:
        return {row[0] for row in self.db.execute("SELECT id FROM runs")}

    def add(self, run_id: str, ssp: str, params: dict, status: str, error: str | None, metrics: dict,
            wall: float) -> None:
        with self.db:  # one transaction: the run is stored whole or not at all
            self.db.execute("INSERT OR REPLACE INTO runs VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                            (run_id, ssp, json.dumps(params), status, error, json.dumps(metrics), wall, time.time()))

    def rows(self, order: list[str] | None = None) -> list[dict]:
        """The stored runs, in the order of the run ids ``order`` (others last), else as they finished."""
        position = {run_id: k for k, run_id in enumerate(order or ())}
        stored = sorted(self.db.execute("SELECT * FROM runs ORDER BY finished"),
                        key=lambda row: position.get(row[0], len(position)))
        return [{"id": run_id, "ssp": ssp, **json.loads(params), "status": status, "error": error or "",
                 **json.loads(metrics), "wall_s": wall}
                for run_id, ssp, params, status, error, metrics, wall, _ in stored]

    def export_csv(self, path: str | Path, order: list[str] | None = None) -> Path:
        """All stored runs as CSV (ordered as :meth:`rows`): id, system, parameters, status, error, metrics,
        wall time."""
        import csv

        rows = self.rows(order)
        columns = []
        for row in rows:
            columns += [c for c in row if c not in columns]
        path = Path(path)
        with open(path, "w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=columns)
            writer.writeheader()
            writer.writerows(rows)
        return path

    def close(self) -> None:
        self.db.close()


# -- the worker side ----------------------------------------------------------------------

_executions: dict = {}   # per worker process: (ssp, config) -> Execution with its instances kept


def _execution(spec: SweepSpec):
    from .execution import Execution, RunConfig
    from .ssp import read_system

    key = _key(spec)
    if not _executions:
        atexit.register(_close_all)  # remove the FMUs this worker unpacked
    if key not in _executions:
        _executions[key] = Execution(read_system(spec.ssp), RunConfig(stop_time=spec.stop_time, step=spec.step,
                                                                      algorithm=spec.algorithm))
    return _executions[key]


def _key(spec: SweepSpec) -> tuple:
    return (spec.ssp, spec.stop_time, spec.step, spec.algorithm)


def _close_all() -> None:
    while _executions:
        _executions.popitem()[1].close()


def _statistics(result: np.ndarray, names) -> dict:
    out = {}
    for name in names:
        values = result[name].astype(float)
        out.update({f"{name}.min": float(values.min()), f"{name}.max": float(values.max()),
                    f"{name}.mean": float(values.mean()), f"{name}.rms": float(np.sqrt(np.mean(values ** 2)))})
    return out


def run_one(spec: SweepSpec, run_id: str, values: dict[str, str]) -> tuple[str, str, str | None, dict, float]:
    """One run in this worker: (id, status, error, metrics, wall seconds). Never raises."""
    from .observer import Recorder

    started = time.perf_counter()
    try:
        metrics_function = None
        if spec.metrics:
            module, _, function = spec.metrics.partition(":")
            metrics_function = getattr(importlib.import_module(module), function)
        execution = _execution(spec)
        recorder = Recorder(None)
        execution.run([recorder], values=values, keep=True)
        metrics = _statistics(recorder.result, spec.stats)
        if metrics_function is not None:
            metrics.update(metrics_function(recorder.result))
        return run_id, "ok", None, metrics, time.perf_counter() - started
    except Exception as e:  # a failed run is a result of the sweep, not its end
        failed = _executions.pop(_key(spec), None)  # start the next run of this worker afresh
        if failed is not None:
            failed.close()
        return run_id, "failed", f"{type(e).__name__}: {e}" if not isinstance(e, OrchestratorError) else str(e), \
            {}, time.perf_counter() - started


# -- the driving side ---------------------------------------------------------------------

@dataclass
class SweepSummary:
    total: int
    skipped: int                 # already in the store
    ok: int = 0
    failed: int = 0
    wall: float = 0.0
    errors: list[str] = field(default_factory=list)


def _worker_count(workers: int | None) -> int:
    return workers or max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


def run_sweep(spec: SweepSpec, store: SweepStore, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True) -> SweepSummary:
    """Run the missing runs of ``spec`` and store them; returns what happened.

    ``scheduler`` is the address of an existing Dask distributed scheduler; without
    it the runs go to ``workers`` local processes.
    """
    if not Path(spec.ssp).exists():
        raise OrchestratorError(f"{spec.ssp}: no such file")
    if spec.seeds and not spec.seed_variable:
        raise OrchestratorError("a sweep over seeds needs the variable the seeds go to (seed_variable)")
    _check_spec(spec)
    runs = runs_of(spec)
    done = store.done()
    todo = [(run_id, values) for run_id, values in runs if run_id not in done]
    summary = SweepSummary(total=len(runs), skipped=len(runs) - len(todo))
    if not todo:
        return summary
    started = time.perf_counter()
    client = None
    if scheduler:
        from distributed import Client

        client = Client(scheduler, timeout="20s")
        executor = client.get_executor(pure=False)
    else:
        import multiprocessing

        executor = concurrent.futures.ProcessPoolExecutor(
            max_workers=min(_worker_count(workers), len(todo)), mp_context=multiprocessing.get_context("spawn"))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(runs), initial=summary.skipped, unit="run", desc=Path(spec.ssp).stem, dynamic_ncols=True)
    try:
        futures = {executor.submit(run_one, spec, run_id, values): (run_id, values) for run_id, values in todo}
        for future in concurrent.futures.as_completed(futures):
            run_id, values = futures[future]
            try:
                _, status, error, metrics, wall = future.result()
            except Exception as e:  # the worker itself died
                status, error, metrics, wall = "failed", f"worker lost: {e}", {}, 0.0
            store.add(run_id, str(spec.ssp), values, status, error, metrics, wall)
            if status == "ok":
                summary.ok += 1
            else:
                summary.failed += 1
                summary.errors.append(f"{values}: {error}")
            if bar is not None:
                bar.set_postfix(failed=summary.failed)
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        executor.shutdown(wait=True, cancel_futures=True) if client is None else None
        if client is not None:
            client.close()
    summary.wall = time.perf_counter() - started
    return summary


def _check_spec(spec: SweepSpec) -> None:
    """Refuse a sweep whose names are wrong before any worker starts."""
    from .execution import Execution, RunConfig
    from .ssp import read_system

    values = dict(spec.fixed)
    values.update({name: vals[0] for name, vals in spec.grid})
    if spec.seeds:
        values[spec.seed_variable] = "1"
    with read_system(spec.ssp) as system:
        execution = Execution(system, RunConfig(stop_time=spec.stop_time, step=spec.step, algorithm=spec.algorithm,
                                                values=values))
        try:
            for name in spec.stats:
                execution.variable(name, f"statistic of {name}")
            for name, vals in spec.grid:
                for v in vals:
                    execution.flat.start_values({**values, name: v})
        finally:
            execution.close()
