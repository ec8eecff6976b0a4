"""Sweeps: many runs of one SSP system, in worker processes or on a Dask cluster, into a store that keeps them.

A :class:`SweepSpec` names the system, the grids of values and the number of seeds; its
runs are the cartesian product of the grids times the seeds. A run's identity is a digest
of everything that determines its result: the system (the bytes of the SSD, of every
file it references and of every FMU, :meth:`~orchestrator.ssp.SystemStructure.digest`),
the run's values, stop time, step, algorithm, strictness and what is asked of it
(statistics, metrics function). A changed input is a new run, never a stale one; every
stored row carries its identity and its run configuration.

:func:`run_sweep` sends the runs missing from the store to workers, and stores every
finished run in its own transaction (SQLite), so that a killed sweep loses no finished
run and the same command resumes with the missing ones. Outcomes:

- ``ok``: the run finished; its metrics are stored;
- ``failed``: the run itself failed (an FMU error, a bad value); deterministic, so it is
  not run again for the same identity;
- ``lost``: the infrastructure failed it (the worker process died, a cluster lost it),
  after :data:`MAX_ATTEMPTS` tries on fresh workers; a resume tries it again.

Local workers are processes the sweep manages itself: one run each at a time, so a
worker that dies (killed, out of memory) costs only the run it had, which is tried again
on a new worker. On Linux a worker is a fork of the sweep's process when that process
runs no other thread (:func:`start_method`): it starts with what the sweep has imported
already, about 0.4 s sooner than a spawned one, and holds nothing of its parent that
outlives it (the other workers' pipes, the store's lock). Elsewhere, or beside threads, it
is spawned, and multiprocessing's spawn imports the main script again in each worker,
which a script without a ``__main__`` guard or read from standard input does not allow: a
worker that exits before it starts costs no run, and after :data:`MAX_ATTEMPTS` such
workers in a row the sweep stops with an :class:`OrchestratorError`, keeping what is
stored. One store serves one sweep at a time: a second sweep on the same store
is refused while the first holds its lock.

Every worker keeps one :class:`~orchestrator.execution.Execution` per system and resets
its FMU instances between runs (fmi2Reset) instead of instantiating them again. What a
run reports is a flat dict: the metrics of an optional user function (``module:function``
taking the recorded result), and min, max, mean and RMS of each variable asked for. A run
records every output, or, when the metrics function names the variables it reads in an
attribute ``variables`` (a list of ``Component.variable``), only those and the statistics'
variables: each recorded output is one more value fetched from its FMU per step.
"""
from __future__ import annotations

import atexit
import fcntl
import hashlib
import importlib
import itertools
import json
import multiprocessing
import multiprocessing.connection
import os
import sqlite3
import sys
import threading
import time
import weakref
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import OrchestratorError
from .values import with_article

__all__ = ["SweepSpec", "Run", "runs_of", "SweepStore", "run_sweep", "run_one", "SweepSummary", "statistics",
           "start_method", "MAX_ATTEMPTS"]

MAX_ATTEMPTS = 3   # tries of a run whose worker was lost; also: workers in a row that exit before they start
_STARTED = "started"   # a local worker's first message: it runs, so a later loss is its run's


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
    fixed: tuple[tuple[str, str], ...] = ()   # name=value for every run
    strict: bool = False

    def configuration(self) -> dict:
        """What, besides its values and the system, determines a run's result and report."""
        return {"stop_time": self.stop_time, "step": self.step, "algorithm": self.algorithm, "strict": self.strict,
                "stats": list(self.stats), "metrics": self.metrics}


@dataclass(frozen=True)
class Run:
    id: str
    values: dict


def runs_of(spec: SweepSpec, system_digest: str) -> list[Run]:
    """Every run of the spec: grids times seeds, each identified by the digest of all that determines it."""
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
            key = json.dumps({"system": system_digest, "values": values, **spec.configuration()}, sort_keys=True)
            runs.append(Run(hashlib.sha256(key.encode()).hexdigest()[:24], values))
    return runs


_SCHEMA = ("CREATE TABLE IF NOT EXISTS runs (id TEXT PRIMARY KEY, system TEXT, system_digest TEXT, configuration TEXT, "
           "params TEXT, status TEXT, error TEXT, metrics TEXT, wall REAL, attempts INTEGER, finished REAL)")


_open_stores: weakref.WeakSet = weakref.WeakSet()   # of this process, whose locks a forked worker lets go


def _close_store_locks_in_child() -> None:
    """In a forked process: close this copy of every open store's lock file, without unlocking it (the lock is
    the parent's). Kept, it would keep the store locked while the worker outlives a killed sweep."""
    for store in list(_open_stores):
        store._lock.close()
    _open_stores.clear()


os.register_at_fork(after_in_child=_close_store_locks_in_child)


class SweepStore:
    """An SQLite file of finished runs, one transaction per run, held by one sweep at a time.

    Raises
    ------
    OrchestratorError
        When another sweep holds the store, or the file cannot be opened.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._lock = open(self.path.with_name(self.path.name + ".lock"), "a+")
        except FileExistsError as e:   # a file where a folder of the path should be
            raise OrchestratorError(f"{self.path}: cannot be opened ({e.filename} is not a folder)") from None
        except OSError as e:
            raise OrchestratorError(f"{self.path}: cannot be opened ({e.strerror})") from None
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.seek(0)
            holder = self._lock.read().strip() or "another process"
            self._lock.close()
            raise OrchestratorError(f"{self.path} is in use by another sweep ({holder}); wait for it to finish or give "
                                    f"another output folder") from None
        self._lock.seek(0)
        self._lock.truncate()
        self._lock.write(f"pid {os.getpid()}, since {time.strftime('%Y-%m-%d %H:%M:%S')}")
        self._lock.flush()
        _open_stores.add(self)
        try:
            self.db = sqlite3.connect(str(self.path))
            self.db.execute("PRAGMA journal_mode=WAL")
            columns = {row[1] for row in self.db.execute("PRAGMA table_info(runs)")}
            if columns and "system_digest" not in columns:  # a store of before runs had identities: kept aside
                self.db.execute("ALTER TABLE runs RENAME TO runs_without_identity")
            self.db.execute(_SCHEMA)
            self.db.commit()
        except sqlite3.Error as e:
            self.close()
            raise OrchestratorError(f"{self.path}: not a sweep store ({e})") from None

    def finished(self) -> set[str]:
        """Ids of runs that need not run again: those that finished, or failed by themselves."""
        return {row[0] for row in self.db.execute("SELECT id FROM runs WHERE status IN ('ok', 'failed')")}

    def add(self, run_id: str, system: str, system_digest: str, configuration: dict, params: dict, status: str,
            error: str | None, metrics: dict, wall: float, attempts: int) -> None:
        with self.db:  # one transaction: the run is stored whole or not at all
            self.db.execute("INSERT OR REPLACE INTO runs VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                            (run_id, system, system_digest, json.dumps(configuration), json.dumps(params), status, error,
                             json.dumps(metrics), wall, attempts, time.time()))

    def rows(self, order: list[str] | None = None) -> list[dict]:
        """The stored runs with the ids ``order``, in that order (all stored runs when None, as they finished)."""
        stored = {row[0]: row for row in self.db.execute("SELECT * FROM runs ORDER BY finished")}
        ids = order if order is not None else list(stored)
        out = []
        for run_id in ids:
            if run_id not in stored:
                continue
            _, system, digest, configuration, params, status, error, metrics, wall, attempts, _ = stored[run_id]
            config = json.loads(configuration)
            out.append({"id": run_id, "system": system, "system_digest": digest[:16],
                        **{k: v for k, v in config.items() if k in ("stop_time", "step", "algorithm")},
                        **json.loads(params), "status": status, "error": error or "", "attempts": attempts,
                        **json.loads(metrics), "wall_s": wall})
        return out

    def export_csv(self, path: str | Path, order: list[str]) -> Path:
        """The runs ``order`` (a sweep's, in its order) as CSV: identity, configuration, parameters, outcome,
        metrics, wall time. Written aside, then renamed, so the file is always whole."""
        import csv

        rows = self.rows(order)
        columns = []
        for row in rows:
            columns += [c for c in row if c not in columns]
        path = Path(path)
        partial = path.with_name(path.name + ".partial")
        with open(partial, "w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=columns)
            writer.writeheader()
            writer.writerows(rows)
        os.replace(partial, path)
        return path

    def close(self) -> None:
        db = getattr(self, "db", None)
        if db is not None:
            db.close()
            self.db = None
        if not self._lock.closed:
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()
        _open_stores.discard(self)


# -- the worker side ----------------------------------------------------------------------

_executions: dict = {}   # per worker process: (ssp, config) -> (system, Execution) with its instances kept


def _execution(spec: SweepSpec):
    from .execution import Execution, RunConfig
    from .ssp import read_system

    key = _key(spec)
    if key not in _executions:
        system = read_system(spec.ssp)
        config = RunConfig(stop_time=spec.stop_time, step=spec.step, algorithm=spec.algorithm, strict=spec.strict)
        try:
            _executions[key] = (system, Execution(system, config))
        except BaseException:
            system.close()
            raise
    return _executions[key][1]


def _key(spec: SweepSpec) -> tuple:
    return (spec.ssp, spec.stop_time, spec.step, spec.algorithm, spec.strict)


def _drop(key) -> None:
    system, execution = _executions.pop(key, (None, None))
    if execution is not None:
        execution.close()
        system.close()


def _close_all() -> None:
    while _executions:
        _drop(next(iter(_executions)))


atexit.register(_close_all)   # a worker removes the FMUs its executions unpacked


def _metrics_function(spec: SweepSpec):
    """The function ``spec.metrics`` names (``module:function``), or None."""
    if not spec.metrics:
        return None
    module, colon, name = spec.metrics.partition(":")
    if not (module and colon and name):
        raise OrchestratorError(f"metrics '{spec.metrics}': expected module:function")
    try:
        function = getattr(importlib.import_module(module), name, None)
    except Exception as e:   # not found, or failing as it is imported
        raise OrchestratorError(f"metrics '{spec.metrics}': cannot be imported ({type(e).__name__}: {e})") from None
    if not callable(function):
        raise OrchestratorError(f"metrics '{spec.metrics}': module '{module}' has no function '{name}'")
    variables = getattr(function, "variables", None)
    if variables is not None and (isinstance(variables, str) or not all(isinstance(v, str) for v in variables)):
        raise OrchestratorError(f"metrics '{spec.metrics}': its 'variables' must be a list of variable names, "
                                f"not {variables!r}")
    return function


def _recorded(spec: SweepSpec, metrics_function, execution) -> list[str]:
    """What a run records: the variables its metrics function reads (those it names in its attribute
    ``variables``, else every output), then those of the statistics."""
    named = getattr(metrics_function, "variables", None)
    recorded = list(named) if named is not None else execution.output_variables()
    return recorded + [name for name in spec.stats if name not in recorded]


def statistics(result: np.ndarray, names) -> dict:
    """min, max, mean and RMS of each named column of a result."""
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
        metrics_function = _metrics_function(spec)
        execution = _execution(spec)
        recorder = Recorder(_recorded(spec, metrics_function, execution))
        execution.run([recorder], values=values, keep=True)
        metrics = statistics(recorder.result, spec.stats)
        if metrics_function is not None:
            metrics.update(metrics_function(recorder.result))
        return run_id, "ok", None, metrics, time.perf_counter() - started
    except Exception as e:  # a failed run is a result of the sweep, not its end
        _drop(_key(spec))  # start the next run of this worker afresh
        return run_id, "failed", f"{type(e).__name__}: {e}" if not isinstance(e, OrchestratorError) else str(e), \
            {}, time.perf_counter() - started


def _worker_main(connection, spec: SweepSpec, inherited=()) -> None:
    """A local worker: runs what it is sent, one at a time, until it is sent None or its sweep is gone.

    ``inherited`` are the sweep's ends of the workers' pipes, which a forked worker holds copies of: closed
    first, so that every worker sees the end of its pipe when the sweep's process dies."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the sweep decides when its workers stop
    if inherited:   # forked: the copies of the parent's pipes and executions are the parent's to close
        for end in inherited:
            end.close()
        _executions.clear()
    try:
        connection.send(_STARTED)
        while True:
            task = connection.recv()
            if task is None:
                break
            connection.send(run_one(spec, *task))
    except (EOFError, BrokenPipeError, ConnectionResetError):
        pass   # the sweep's process is gone: nobody is left to take a result
    finally:
        _close_all()


@dataclass(eq=False)
class _Worker:
    process: multiprocessing.process.BaseProcess
    connection: multiprocessing.connection.Connection
    spawned: bool = False        # it imports the main script again (else a fork)
    task: Run | None = None      # the run it has
    started: bool = False        # it said so: a loss from now on is its run's


def start_method() -> str:
    """How a sweep starts its local workers: ``"fork"`` on Linux when this process runs no other thread,
    else ``"spawn"``.

    A fork starts with the modules and the metrics function the sweep has imported already (about 0.4 s of
    a spawned worker's start), and needs no ``__main__`` guard. It is not used beside other threads, whose locks a fork would copy
    mid-use, nor on macOS, whose system libraries do not survive one (where Python spawns by default
    too). Threads that numpy's BLAS starts are not Python threads and not counted: it makes itself ready
    for a fork.
    """
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return "fork"
    return "spawn"


class _LocalPool:
    """Worker processes, each running one run at a time; a worker that dies is replaced and costs only its run."""

    def __init__(self, spec: SweepSpec, count: int):
        self.spec = spec
        self.count = count
        self._workers: list[_Worker] = []
        self._failed_starts = 0          # workers in a row that exited before they started

    def _start(self) -> _Worker:
        method = start_method()
        context = multiprocessing.get_context(method)
        parent, child = context.Pipe()
        # a fork holds copies of the sweep's ends of every pipe, its own too; a spawned worker holds none
        inherited = [parent, *(w.connection for w in self._workers)] if method == "fork" else []
        process = context.Process(target=_worker_main, args=(child, self.spec, inherited), daemon=True)
        process.start()
        child.close()
        worker = _Worker(process, parent, spawned=method == "spawn")
        self._workers.append(worker)
        return worker

    def run(self, tasks: list[Run], attempts: dict[str, int], on_done) -> None:
        """Run every task; ``on_done(run, outcome, attempts)``; outcome None when its worker was lost
        :data:`MAX_ATTEMPTS` times."""
        queue = list(tasks)
        for _ in range(min(self.count, len(queue))):
            self._start()
        try:
            while queue or any(w.task is not None for w in self._workers):
                for worker in self._workers:
                    if worker.task is None and queue:
                        worker.task = queue.pop(0)
                        try:
                            worker.connection.send((worker.task.id, worker.task.values))
                        except OSError:   # it died before it was sent its run (a fork can, that soon): the wait
                            pass          # below sees it end, and its run goes back to the queue
                busy = [w for w in self._workers if w.task is not None]
                waited = [w.connection for w in busy] + [w.process.sentinel for w in busy]
                ready = multiprocessing.connection.wait(waited)
                for worker in busy:
                    process, connection, task = worker.process, worker.connection, worker.task
                    if connection in ready:
                        try:
                            outcome = connection.recv()
                        except (EOFError, OSError):
                            outcome = None
                        if outcome == _STARTED:
                            worker.started, self._failed_starts, outcome = True, 0, None
                        if outcome is not None:
                            worker.task = None
                            on_done(task, outcome, attempts.get(task.id, 0) + 1)
                            continue
                    if process.sentinel in ready or not process.is_alive():
                        process.join()
                        self._workers.remove(worker)
                        connection.close()
                        if not worker.started:   # not its run's fault
                            queue.insert(0, task)
                            self._failed_start(process.exitcode, worker.spawned)
                        else:
                            attempts[task.id] = attempts.get(task.id, 0) + 1
                            if attempts[task.id] < MAX_ATTEMPTS:
                                queue.insert(0, task)  # again, on a fresh worker
                            else:
                                on_done(task, None, attempts[task.id], process.exitcode)
                        if queue:
                            self._start()
        finally:
            self.close()

    def _failed_start(self, exitcode, spawned: bool) -> None:
        self._failed_starts += 1
        if self._failed_starts >= MAX_ATTEMPTS:
            why = (": each worker imports the main script again, so a script that runs a sweep must be a file and "
                   "start it under `if __name__ == \"__main__\":`") if spawned else ""
            raise OrchestratorError(f"sweep workers exit before they start ({self._failed_starts} in a row, exit "
                                    f"status {exitcode}; their error is printed above){why}")

    def close(self) -> None:
        for worker in self._workers:
            try:
                worker.connection.send(None)
            except (OSError, BrokenPipeError):
                pass
        deadline = time.time() + 10.0
        for worker in self._workers:
            worker.process.join(max(0.0, deadline - time.time()))
            if worker.process.is_alive():
                worker.process.terminate()
                worker.process.join()
            worker.connection.close()
        self._workers = []


# -- the driving side ---------------------------------------------------------------------

@dataclass
class SweepSummary:
    total: int
    reused: int                  # already in the store with the same identity
    ok: int = 0
    failed: int = 0
    lost: int = 0
    wall: float = 0.0
    errors: list[str] = field(default_factory=list)
    order: list[str] = field(default_factory=list)   # the sweep's run ids, in its order

    @property
    def complete(self) -> bool:
        return self.failed == 0 and self.lost == 0


def _worker_count(workers: int | None) -> int:
    if workers is not None:
        return workers
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


def run_sweep(spec: SweepSpec, store: SweepStore, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True) -> SweepSummary:
    """Run the runs of ``spec`` the store does not hold yet, and store them; returns what happened.

    ``scheduler`` is the address of an existing Dask distributed scheduler; without
    it the runs go to ``workers`` local processes.
    """
    from .ssp import read_system

    if workers is not None and workers < 1:
        raise OrchestratorError(f"workers = {workers}: a sweep needs at least one worker")
    if not Path(spec.ssp).exists():
        raise OrchestratorError(f"{spec.ssp}: no such file")
    if spec.seeds and not spec.seed_variable:
        raise OrchestratorError("a sweep over seeds needs the variable the seeds go to (seed_variable)")
    with read_system(spec.ssp) as system:
        digest = system.digest()
        _check_spec(spec, system)
    runs = runs_of(spec, digest)
    done = store.finished()
    todo = [r for r in runs if r.id not in done]
    summary = SweepSummary(total=len(runs), reused=len(runs) - len(todo), order=[r.id for r in runs])
    if not todo:
        return summary
    if scheduler:
        _reachable(scheduler)
    started = time.perf_counter()
    bar = _progress_bar(len(runs), summary.reused, Path(spec.ssp).stem) if progress else None

    def store_outcome(run: Run, outcome, attempts: int, exitcode=None):
        if outcome is None:
            status, error, metrics, wall = "lost", f"worker lost {attempts} times (last exit status {exitcode})", {}, 0.0
        else:
            _, status, error, metrics, wall = outcome
        store.add(run.id, str(spec.ssp), digest, spec.configuration(), run.values, status, error, metrics, wall, attempts)
        setattr(summary, status, getattr(summary, status) + 1)
        if status != "ok":
            summary.errors.append(f"{run.values}: {error}")
        if bar is not None:
            bar.set_postfix(failed=summary.failed, lost=summary.lost)
            bar.update(1)

    try:
        if scheduler:
            _on_cluster(spec, todo, scheduler, store_outcome)
        else:
            _LocalPool(spec, min(_worker_count(workers), len(todo))).run(todo, {}, store_outcome)
    finally:
        if bar is not None:
            bar.close()
    summary.wall = time.perf_counter() - started
    return summary


def _progress_bar(total: int, done: int, name: str):
    """A tqdm bar without tqdm's monitor thread (which would make the workers spawned: :func:`start_method`);
    the bar is updated at every run anyway."""
    from tqdm import tqdm

    class Bar(tqdm):
        monitor_interval = 0

    return Bar(total=total, initial=done, unit="run", desc=name, dynamic_ncols=True)


def _on_cluster(spec: SweepSpec, todo: list[Run], scheduler: str, store_outcome) -> None:
    """The runs on a Dask distributed cluster: its executor's submit / as_completed; a run whose workers
    the cluster lost (KilledWorker, after the cluster's own retries) is stored as lost."""
    import concurrent.futures

    from distributed import Client
    from distributed.scheduler import KilledWorker

    try:
        client = Client(scheduler, timeout="20s")
    except (OSError, TimeoutError) as e:
        raise OrchestratorError(f"scheduler {scheduler}: cannot connect ({e})") from None
    try:
        executor = client.get_executor(pure=False)
        futures = {executor.submit(run_one, spec, r.id, r.values): r for r in todo}
        for future in concurrent.futures.as_completed(futures):
            run = futures[future]
            try:
                store_outcome(run, future.result(), 1)
            except KilledWorker as e:
                store_outcome(run, None, MAX_ATTEMPTS, str(e))
    finally:
        client.close()


def _reachable(scheduler: str) -> None:
    """Fail at once, in one line, when nothing listens at the scheduler's address."""
    import socket
    import urllib.parse

    address = urllib.parse.urlsplit(scheduler if "://" in scheduler else f"tcp://{scheduler}")
    try:
        with socket.create_connection((address.hostname, address.port), timeout=10.0):
            pass
    except (OSError, ValueError, TypeError) as e:
        reason = getattr(e, "strerror", None) or str(e) or type(e).__name__
        raise OrchestratorError(f"scheduler {scheduler}: cannot connect ({reason})") from None


def _check_spec(spec: SweepSpec, system) -> None:
    """Refuse a sweep whose names, values or metrics function are wrong before any worker starts."""
    from .execution import Execution, RunConfig, recordable

    metrics_function = _metrics_function(spec)
    fixed = dict(spec.fixed)
    swept = [name for name, _ in spec.grid]
    for name, vals in spec.grid:
        if swept.count(name) > 1:   # the runs would take the last grid's values only
            raise OrchestratorError(f"grid: '{name}' is swept twice; give all its values at once")
        if name in fixed:
            raise OrchestratorError(f"grid: '{name}' is swept and also given one value for every run (--set)")
        twice = next((v for v in vals if vals.count(v) > 1), None)
        if twice is not None:   # the same run twice
            raise OrchestratorError(f"grid: '{name}' takes the value {twice} twice")
    if spec.seeds and (spec.seed_variable in swept or spec.seed_variable in fixed):
        raise OrchestratorError(f"'{spec.seed_variable}' takes the seeds 1..{spec.seeds}; it cannot also be swept "
                                f"or set")

    values = fixed
    values.update({name: vals[0] for name, vals in spec.grid})
    if spec.seeds:
        values[spec.seed_variable] = "1"
    execution = Execution(system, RunConfig(stop_time=spec.stop_time, step=spec.step, algorithm=spec.algorithm,
                                            values=values, strict=spec.strict))
    try:
        for name in spec.stats:
            _, variable = execution.variable(name, f"statistic of {name}")
            if not recordable(variable) or variable.type == "String":   # else every run would fail on it
                what = "an array" if getattr(variable, "dimensions", None) else with_article(variable.type)
                raise OrchestratorError(f"statistic of {name}: {what} has no min, max, mean or RMS (numbers only)")
        for name in getattr(metrics_function, "variables", None) or ():
            execution.variable(name, f"metrics '{spec.metrics}'")
        for name, vals in spec.grid:
            for v in vals:
                execution.flat.start_values({**values, name: v})
        if spec.seeds:
            execution.flat.start_values({**values, spec.seed_variable: str(spec.seeds)})
    finally:
        execution.close()
