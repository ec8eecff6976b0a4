"""Benchmark: this checkout against another (an older commit), side by side.

Run with ``./dev python benchmarks/compare_trees.py OTHER [--rounds 3] [--stop-time 20]``,
where OTHER is another checkout of the project, e.g. ``git worktree add /tmp/before <commit>``.

Each round measures, in a fresh process per checkout and alternating between them, the plain
loop and the co-simulation of day_assisted without and with recording and with its core
models frozen (the FMI layer, glue and engine alone), as ``step_cost.py`` does (medians of 3
within the process); the medians of the rounds and this checkout's time over the other's are
printed. Time is the process's CPU time (``time.process_time``): on a shared virtual machine
the time other guests take from it (steal) would otherwise make two runs minutes apart
differ by half. Each checkout builds its own FMUs (into its own ``build/``) and imports only
its own code.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MEASURES = ("plain loop", "co-simulation, no recording", "co-simulation, every output recorded",
            "co-simulation, core models frozen")


def measure(root: Path, stop: float) -> dict[str, float]:
    """In this process, with the code of ``root``: microseconds of CPU per macro step of each measure."""
    import time

    sys.path[:0] = [str(root), str(root / "benchmarks")]
    time.perf_counter = time.process_time   # step_cost times with perf_counter: CPU time instead
    from step_cost import CoSimulation, core_methods_replaced, first_answer, plain_loop
    from truckapp.build import build_fmus

    build_fmus()
    cosim = CoSimulation(stop)
    got: dict[str, list[float]] = {m: [] for m in MEASURES}
    for _ in range(3):
        got[MEASURES[0]].append(plain_loop(stop))
        got[MEASURES[1]].append(cosim.seconds_per_step(record=False))
        got[MEASURES[2]].append(cosim.seconds_per_step(record=True))
        with core_methods_replaced(first_answer):
            got[MEASURES[3]].append(cosim.seconds_per_step(record=False))
    cosim.close()
    return {m: 1e6 * statistics.median(v) for m, v in got.items()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("other", type=Path, help="another checkout of the project (e.g. a git worktree)")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds (default 3)")
    parser.add_argument("--stop-time", type=float, default=20.0, help="simulated seconds per run (default 20)")
    parser.add_argument("--measure", type=Path, help=argparse.SUPPRESS)   # the child's side
    args = parser.parse_args()
    if args.measure:
        print(json.dumps(measure(args.measure.resolve(), args.stop_time)))
        return 0
    trees = {"other": args.other.resolve(), "this": ROOT}
    for label, root in trees.items():
        if not (root / "benchmarks" / "step_cost.py").is_file():
            raise SystemExit(f"{root}: not a checkout of this project (no benchmarks/step_cost.py)")
    results: dict[str, list[dict]] = {label: [] for label in trees}
    for _ in range(args.rounds):
        for label, root in trees.items():
            done = subprocess.run([sys.executable, __file__, str(args.other), "--measure", str(root),
                                   "--stop-time", str(args.stop_time)], cwd=root, capture_output=True, text=True)
            if done.returncode != 0:
                raise SystemExit(f"measuring {root} failed: {done.stderr.strip().splitlines()[-1:]}")
            results[label].append(json.loads(done.stdout.strip().splitlines()[-1]))
    print(f"day_assisted, {args.stop_time:g} s simulated, CPU us per macro step, medians of {args.rounds} "
          f"alternating rounds")
    print(f"other: {trees['other']}\n")
    print("| what | other | this | this / other |")
    print("|---|---|---|---|")
    for m in MEASURES:
        other, this = (statistics.median(r[m] for r in results[label]) for label in ("other", "this"))
        print(f"| {m} | {other:.0f} | {this:.0f} | {this / other:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
