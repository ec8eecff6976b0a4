"""Benchmark: sweep throughput with 1 and 2 local workers, what starting a sweep costs with forked and
spawned workers, and reset against instantiate.

Run with ``./dev python benchmarks/sweep_throughput.py [--runs 8] [--repeats 3]``.
The 1- and 2-worker sweeps of the same runs alternate, and the medians of the repeats
are compared, because the machine is shared and noisy: what matters is the ratio
measured side by side in one run of this script, not the absolute numbers.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from truckapp.build import build_fmus  # noqa: E402
from truckapp.systems import SSP_MODELS  # noqa: E402
from orchestrator.execution import Execution, RunConfig  # noqa: E402
from orchestrator.observer import Recorder  # noqa: E402
from orchestrator.ssp import read_system  # noqa: E402
from orchestrator.cli import parse_grid  # noqa: E402
from orchestrator import sweep  # noqa: E402
from orchestrator.sweep import SweepSpec, SweepStore, run_sweep  # noqa: E402


def sweep_seconds(runs: int, workers: int, stop: float) -> float:
    """Wall seconds of a sweep of ``runs`` seeds of day_assisted, start-up of the workers included."""
    spec = SweepSpec(ssp=str(SSP_MODELS / "day_assisted.ssd"), grid=parse_grid(["AssistController.w_y=0.05"]),
                     seeds=runs, seed_variable="Driver.seed", stop_time=stop, metrics="truckapp.kpi:kpi_metrics")
    with tempfile.TemporaryDirectory() as tmp:
        store = SweepStore(Path(tmp) / "bench.sqlite")
        started = time.perf_counter()
        summary = run_sweep(spec, store, workers=workers, progress=False)
        wall = time.perf_counter() - started
        store.close()
    assert summary.ok == runs, summary.errors
    return wall


def sweep_rates(runs: int, workers: int, stop: float) -> tuple[float, float]:
    """Runs per minute of a sweep of ``2 * runs`` runs, and of its second half alone: that sweep's time less
    the time of a sweep of ``runs`` runs, so without what starting a sweep costs (spawning the workers,
    instantiating the FMUs), which a study of thousands of runs pays once; NaN when the longer sweep took no
    longer (too few runs to tell them from the noise)."""
    short, long = sweep_seconds(runs, workers, stop), sweep_seconds(2 * runs, workers, stop)
    return 60.0 * 2 * runs / long, 60.0 * runs / (long - short) if long > short else math.nan


def median(values) -> float:
    """The median of the values that are numbers (NaN: none is)."""
    numbers = [v for v in values if not math.isnan(v)]
    return statistics.median(numbers) if numbers else math.nan


def shown(value: float, digits: int) -> str:
    return "n/a" if math.isnan(value) else f"{value:.{digits}f}"


@contextlib.contextmanager
def workers_started_by(method: str | None):
    """The sweep's own choice of start method (:func:`orchestrator.sweep.start_method`) overruled, for a
    comparison; None keeps it."""
    chosen = sweep.start_method
    if method is not None:
        sweep.start_method = lambda: method
    try:
        yield
    finally:
        sweep.start_method = chosen


def startup_seconds(method: str, workers: int) -> float:
    """Wall seconds of a sweep of ``workers`` runs of one step, its workers started by ``method``: what
    starting a sweep costs."""
    with workers_started_by(method):
        return sweep_seconds(workers, workers, 0.02)


def reuse_cost(repeats: int) -> tuple[float, float]:
    """Median seconds per run of 0.1 s simulated: instances reset, against instantiated anew."""
    system = read_system(SSP_MODELS / "day_assisted.ssd")
    execution = Execution(system, RunConfig(stop_time=0.1))
    reset, fresh = [], []
    for _ in range(repeats):  # every run after the first resets the kept instances
        started = time.perf_counter()
        execution.run([Recorder()], keep=True)
        reset.append(time.perf_counter() - started)
    for _ in range(repeats):  # the first frees the kept instances; each run instantiates anew
        started = time.perf_counter()
        execution.run([Recorder()], keep=False)
        fresh.append(time.perf_counter() - started)
    execution.close()
    return statistics.median(reset[1:]), statistics.median(fresh[1:])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8, help="runs of the shorter sweep (default 8; the longer has twice as many)")
    parser.add_argument("--repeats", type=int, default=3, help="sweeps per worker count (default 3)")
    parser.add_argument("--stop-time", type=float, default=20.0, help="simulated seconds per run (default 20)")
    parser.add_argument("--start-method", choices=("fork", "spawn"),
                        help="start the workers of the throughput sweeps so (default: as a sweep chooses)")
    args = parser.parse_args()
    build_fmus()
    rates = {1: [], 2: []}
    for _ in range(args.repeats):
        for workers in (1, 2):
            with workers_started_by(args.start_method):
                rates[workers].append(sweep_rates(args.runs, workers, args.stop_time))
    print(f"sweeps of {args.runs} and {2 * args.runs} runs x {args.stop_time:g} s simulated (day_assisted), "
          f"{args.repeats} repeats each, workers {args.start_method or sweep.start_method()}ed")
    print(f"| workers | runs per minute, sweep of {2 * args.runs} | runs per minute, its second {args.runs} "
          f"(no start-up) |")
    print("|---|---|---|")
    for workers in (1, 2):
        whole, marginal = (median(r[i] for r in rates[workers]) for i in (0, 1))
        print(f"| {workers} | {shown(whole, 1)} | {shown(marginal, 1)} |")
    for i, label in ((0, f"whole sweeps of {2 * args.runs}"), (1, "without the start-up")):
        one, two = (median(r[i] for r in rates[w]) for w in (1, 2))
        print(f"speed-up with 2 workers, {label}: {shown(two / one, 2)} (goal >= 1.8)")
    startup = {(m, w): [] for m in ("fork", "spawn") for w in (1, 2)}
    for _ in range(max(args.repeats, 5)):
        for key in startup:
            startup[key].append(startup_seconds(*key))
    print(f"starting a sweep (a sweep of one step per worker, median of {max(args.repeats, 5)}; this machine's "
          f"choice: {sweep.start_method()}): " + ", ".join(
              f"{w} worker{'s' * (w > 1)} {statistics.median(startup['fork', w]):.2f} s forked, "
              f"{statistics.median(startup['spawn', w]):.2f} s spawned" for w in (1, 2)))
    reset, fresh = reuse_cost(7)
    print(f"a run of 0.1 s simulated: {1e3 * reset:.1f} ms with instances reset, {1e3 * fresh:.1f} ms instantiated "
          f"anew (median of 6): reset saves {1e3 * (fresh - reset):.1f} ms per run")
    return 0


if __name__ == "__main__":
    sys.exit(main())
