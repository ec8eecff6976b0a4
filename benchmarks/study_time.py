"""Benchmark: where a finished study's (or any sweep's) time went, read from its stores.

Run with ``./dev python benchmarks/study_time.py [OUT]`` after ``orchestrator study --out OUT``
(default ``out/study``); every ``*.sweep.sqlite`` in OUT is read, nothing is run.

Each stored run carries its wall time in its worker (reset, steps, metrics) and when it
finished. Per store this prints its span (from the first run's start to the last run's end),
how many runs were running at once at most (the workers), the share of the span the workers
spent in runs (a worker's first run holds its unpacking and instantiating the FMUs; the rest
is starting the workers, handing out runs, storing results and waiting for the last run), and
per configuration the median seconds per run and per macro step.
A study's time is then its steps times the step cost in a worker, over the workers: the step
cost itself is ``step_cost.py``'s, and how two workers share this machine's two cores is
``sweep_throughput.py``'s.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import sqlite3
import statistics
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from orchestrator import OrchestratorError  # noqa: E402
from orchestrator.cli import reader_gone  # noqa: E402
from orchestrator.execution import Execution, RunConfig  # noqa: E402
from orchestrator.ssp import read_system  # noqa: E402


def most_at_once(intervals: list[tuple[float, float]]) -> int:
    """The most intervals (start, end) open at one time."""
    events = sorted([(start, 1) for start, _ in intervals] + [(end, -1) for _, end in intervals])
    running = peak = 0
    for _, change in events:   # an end sorts before a start at the same time: back to back is not at once
        running += change
        peak = max(peak, running)
    return peak


TIMES = ("start_time", "stop_time", "step")   # of a run's configuration, those that set how many steps it has


def steps_of(times: dict, ssp: str) -> int:
    """Macro steps of a run of ``times`` (some of :data:`TIMES`; a missing one or None: its system's default)."""
    with read_system(ssp) as system, contextlib.closing(Execution(system, RunConfig(**times))) as execution:
        return execution.n_steps


def report(store: Path, seed_variable: str) -> list[str]:
    """Lines on where the time of the sweep stored in ``store`` went, its runs grouped by what they set besides
    ``seed_variable``."""
    with contextlib.closing(sqlite3.connect(store)) as db:
        runs = db.execute("SELECT system, configuration, params, wall, finished FROM runs "
                          "WHERE status = 'ok'").fetchall()
    if not runs:
        return [f"{store.name}: no finished run"]
    intervals = [(finished - wall, finished) for *_, wall, finished in runs]
    span = max(max(end for _, end in intervals) - min(start for start, _ in intervals), 1e-9)
    workers = most_at_once(intervals)
    in_runs = sum(wall for *_, wall, _ in runs)
    values = [json.loads(params) for _, _, params, _, _ in runs]
    common = set.intersection(*(set(v.items()) for v in values))   # set in every run alike: no group's name
    steps = {}
    groups = defaultdict(list)
    for (system, configuration, _, wall, _), run_values in zip(runs, values):
        times = {k: v for k, v in json.loads(configuration).items() if k in TIMES}
        key = (system, json.dumps(times, sort_keys=True))
        if key not in steps:
            steps[key] = steps_of(times, system)
        swept = sorted(kv for kv in run_values.items() if kv[0] != seed_variable and kv not in common)
        groups[", ".join(f"{k}={v}" for k, v in swept) or "all runs"].append((wall, steps[key]))
    all_steps = sum(n for walls in groups.values() for _, n in walls)
    lines = [f"{store.name}: {len(runs)} runs in {span:.1f} s, at most {workers} at once; the runs took {in_runs:.1f} s, "
             f"{in_runs / (span * workers):.1%} of {workers} x the span, {1e6 * in_runs / all_steps:.0f} us per macro "
             f"step on average"]
    for name, walls in sorted(groups.items()):
        per_run, per_step = statistics.median(w for w, _ in walls), statistics.median(w / n for w, n in walls)
        lines.append(f"  {name}: {len(walls)} run{'s' * (len(walls) > 1)}, median {per_run:.2f} s per run, "
                     f"{1e6 * per_step:.0f} us per macro step")
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", default="out/study", help="the study's output folder (default out/study)")
    parser.add_argument("--seed-variable", default="Driver.seed",
                        help="the variable the seeds set, not a group of its own (default Driver.seed)")
    args = parser.parse_args()
    stores = sorted(Path(args.out).glob("*.sweep.sqlite"))
    if not stores:
        print(f"{args.out}: no sweep store (*.sweep.sqlite) here; run `orchestrator study --out {args.out}` first",
              file=sys.stderr)
        return 2
    status = 0
    for store in stores:
        try:
            print("\n".join(report(store, args.seed_variable)), flush=True)
        except (OrchestratorError, sqlite3.Error) as e:   # a store of a system since moved, or not a store
            print(f"{store}: {e}", file=sys.stderr)
            status = 2
        except BrokenPipeError:   # `study_time.py | head`
            return reader_gone()
    return status


if __name__ == "__main__":
    sys.exit(main())
