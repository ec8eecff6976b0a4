"""Benchmark: what one macro step of the main job costs, and where the time goes.

Run with ``./dev python benchmarks/step_cost.py [--repeats 3] [--stop-time 20]``.

In one run of this script, side by side and alternating (the machine is shared and
noisy: the ratios measured together are what counts, not the absolute numbers):

- the plain Python loop over the core models (:func:`truckapp.system.simulate_system`);
- the co-simulation of the five FMUs of ``ssp_models/day_assisted.ssd``, without recording,
  recording every output, and recording only what the KPIs read (what a sweep's run records);
- the same co-simulation with every core model frozen (``outputs`` and ``step`` return the
  first answer they gave, again and again): what the FMI layer, the glue and the engine cost
  without the core's work (a lower bound: with values that never change, the glue skips the
  records it would rebuild);
- per FMU, the microseconds per step spent in fmi2DoStep, in getting its outputs and in
  setting its inputs (timed around the engine's calls, which adds about 0.2 us to each),
  beside what its core model's ``outputs`` and ``step`` cost in the plain loop;
- eq. 5's three parts (the visible road, the area profile's set-up, the gaze search), timed
  around them for the poses of a plain-loop run replayed;

then, once each, the main job's real-time factor and peak memory (one 120 s run of
day_assisted with results, in a fresh process, as ``python -m orchestrator run`` does
it) and the runs per minute of sweeps with 1 and 2 workers, whole and without their start-up (a sweep
of 2N runs less one of N). Medians of the repeats.

The co-simulation's runs with and without recording reuse one execution's instances (reset
between runs; another set of recorded variables only rewires them), so that no run's time
holds an instantiation.

The plain loop and the co-simulation are timed in CPU seconds of this process
(``time.process_time``): on a shared virtual machine the time other guests take from it
(steal) inflates wall-clock times by up to half from one run to the next; the calls of the
per-FMU table are short and timed by the wall clock; the main job's real-time factor and
the sweeps are wall-clock times, what a user waits for. ``compare_trees.py`` puts two
checkouts side by side.
"""
from __future__ import annotations

import argparse
import contextlib
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from orchestrator.execution import Execution, RunConfig  # noqa: E402
from orchestrator.instance import FmuInstance  # noqa: E402
from orchestrator.observer import Recorder  # noqa: E402
from orchestrator.ssp import read_system  # noqa: E402
from truckapp.build import build_fmus  # noqa: E402
from truckapp.components import COMPONENTS, component  # noqa: E402
from truckapp.kpi import kpi_metrics  # noqa: E402
from truckapp.system import SCENARIOS, simulate_system  # noqa: E402
from truckapp.systems import SSP_MODELS  # noqa: E402
from truckassist import inattention  # noqa: E402
from truckassist.inattention import AreaProfile  # noqa: E402
from truckassist.vehicle import point_ahead  # noqa: E402

from sweep_throughput import median, shown, sweep_rates  # noqa: E402

SYSTEM = SSP_MODELS / "day_assisted.ssd"
TIMED_CALLS = {"do_step": "doStep", "get_outputs": "get outputs", "set_inputs": "set inputs"}


def plain_loop(stop: float) -> float:
    """CPU seconds per macro step of the plain loop."""
    scenario = SCENARIOS["day_assisted"]
    started = time.process_time()
    simulate_system(scenario.config, stop, scenario.step)
    return (time.process_time() - started) / round(stop / scenario.step)


def timed_into(spent: dict[str, float], name: str, function):
    """``function``, adding the seconds each call takes to ``spent[name]``."""
    def call(*args):
        started = time.perf_counter()
        try:
            return function(*args)
        finally:
            spent[name] += time.perf_counter() - started
    return call


@contextlib.contextmanager
def core_methods_replaced(replacement):
    """Inside: each core model's ``outputs`` and ``step`` is ``replacement(original, component name, method name)``
    (the FMUs run in this process on the same classes, so theirs too)."""
    patched = []
    for spec in COMPONENTS:
        for method in ("outputs", "step"):
            original = getattr(spec.model, method)
            patched.append((spec.model, method, original))
            setattr(spec.model, method, replacement(original, spec.name, method))
    try:
        yield
    finally:
        for cls, method, original in patched:
            setattr(cls, method, original)


def core_costs(stop: float) -> dict[str, float]:
    """Seconds per macro step in each core model's ``outputs`` and ``step``, in the plain loop."""
    scenario = SCENARIOS["day_assisted"]
    spent: dict[str, float] = defaultdict(float)
    with core_methods_replaced(lambda original, name, _: timed_into(spent, name, original)):
        simulate_system(scenario.config, stop, scenario.step)
    steps = round(stop / scenario.step)
    return {name: total / steps for name, total in spent.items()}


def eq5_parts(stop: float) -> dict[str, float]:
    """Seconds per macro step in the three parts of eq. 5 (:meth:`InattentionMonitor.areas`), for the poses and
    head yaws of one plain-loop run replayed: the visible road (the closest point and the corridor's ring), the
    area profile's set-up, and the gaze search (A_max and the gaze's own area)."""
    scenario = SCENARIOS["day_assisted"]
    result = simulate_system(scenario.config, stop, scenario.step)
    monitor = component("Inattention").model(scenario.config.of("Inattention"))
    spent: dict[str, float] = defaultdict(float)
    columns = (result[n].tolist() for n in ("TruckKinematics.x_rear", "TruckKinematics.y_rear",
                                            "TruckKinematics.theta", "Driver.head_yaw"))
    sights = [(point_ahead(x, y, theta, monitor.params.eye_offset), theta, yaw) for x, y, theta, yaw in zip(*columns)]
    monitor.visible_road = timed_into(spent, "visible road", monitor.visible_road)
    monitor.gaze_search = timed_into(spent, "gaze search", monitor.gaze_search)
    inattention.AreaProfile = timed_into(spent, "area profile", AreaProfile)
    try:
        s_hint = None
        for eye, theta, yaw in sights:
            s_hint = monitor.areas(eye, theta, yaw, s_hint)[3]
    finally:
        inattention.AreaProfile = AreaProfile
    return {name: spent[name] / len(sights) for name in ("visible road", "area profile", "gaze search")}


def first_answer(original, _, method):
    """A core model's method frozen: per model instance, the first answer it gave, again and again."""
    key = f"_frozen_{method}"

    def call(model, *args):
        if key not in model.__dict__:
            model.__dict__[key] = original(model, *args)
        return model.__dict__[key]
    return call


class CoSimulation:
    """One prepared execution of day_assisted, run again and again (instances reset between runs)."""

    def __init__(self, stop: float):
        self.execution = Execution(read_system(SYSTEM), RunConfig(stop_time=stop))
        self.execution.run([Recorder()], keep=True)   # instantiate with every output exchanged
        self.execution.run([], keep=True)

    def seconds_per_step(self, record: bool | list[str]) -> float:
        """CPU seconds per macro step of one run, recording every output (True), those named, or nothing."""
        observers = [] if record is False else [Recorder(None if record is True else record)]
        started = time.process_time()
        steps = self.execution.run(observers, keep=True)
        return (time.process_time() - started) / steps

    def call_costs(self) -> dict[str, dict[str, float]]:
        """Seconds per macro step in each timed call, per instance (a run with every output recorded)."""
        spent: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
        originals = {name: getattr(FmuInstance, name) for name in TIMED_CALLS}

        def timed(name, original):
            def call(instance, *args):
                started = time.perf_counter()
                try:
                    return original(instance, *args)
                finally:
                    spent[instance.name][name] += time.perf_counter() - started
            return call

        for name, original in originals.items():
            setattr(FmuInstance, name, timed(name, original))
        try:
            steps = self.execution.run([Recorder()], keep=True)
        finally:
            for name, original in originals.items():
                setattr(FmuInstance, name, original)
        return {instance: {name: total / steps for name, total in calls.items()} for instance, calls in spent.items()}

    def close(self):
        self.execution.close()


def main_job_run() -> tuple[float, float, float]:
    """(real-time factor of the whole process, of its steps alone, peak RSS in MB) of one 120 s run."""
    script = (
        "import resource, sys, time\n"
        "from orchestrator.cli import main\n"
        "started = time.perf_counter()\n"
        "code = main(sys.argv[1:])\n"
        "wall = time.perf_counter() - started\n"
        "print(wall, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)\n"
        "sys.exit(code)\n")
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", script, "run", str(SYSTEM), "--stop-time", "120", "--out", out,
                               ], cwd=ROOT, capture_output=True, text=True)
        process_wall = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"main-job run failed: {done.stderr.strip().splitlines()[-1:]}")
    wall, rss = map(float, done.stdout.split()[-2:])
    return 120.0 / process_wall, 120.0 / wall, rss


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="repeats of each measurement (default 3)")
    parser.add_argument("--stop-time", type=float, default=20.0, help="simulated seconds per timed run (default 20)")
    parser.add_argument("--sweep-runs", type=int, default=8,
                        help="runs of the shorter sweep (default 8, the longer twice as many; 0: no sweep)")
    args = parser.parse_args()
    build_fmus()
    cosim = CoSimulation(args.stop_time)
    loop, bare, recorded, for_kpis, frozen = [], [], [], [], []
    calls: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    cores: dict[str, list[float]] = defaultdict(list)
    eq5: dict[str, list[float]] = defaultdict(list)
    for _ in range(args.repeats):
        for name, cost in eq5_parts(args.stop_time).items():
            eq5[name].append(cost)
        loop.append(plain_loop(args.stop_time))
        for name, cost in core_costs(args.stop_time).items():
            cores[name].append(cost)
        bare.append(cosim.seconds_per_step(record=False))
        recorded.append(cosim.seconds_per_step(record=True))
        for_kpis.append(cosim.seconds_per_step(record=list(kpi_metrics.variables)))
        with core_methods_replaced(first_answer):
            frozen.append(cosim.seconds_per_step(record=False))
        for instance, costs in cosim.call_costs().items():
            for name, cost in costs.items():
                calls[instance][name].append(cost)
    cosim.close()

    us = 1e6
    print(f"day_assisted, {args.stop_time:g} s simulated at T0 = {SCENARIOS['day_assisted'].step:g} s, "
          f"medians of {args.repeats} alternating repeats")
    print()
    print("| what | CPU us per macro step | ratio to the plain loop |")
    print("|---|---|---|")
    for label, values in (("plain loop over the core", loop), ("co-simulation, no recording", bare),
                          ("co-simulation, every output recorded", recorded),
                          ("co-simulation, the KPIs' variables recorded (a sweep's run)", for_kpis),
                          ("co-simulation, core models frozen (FMI layer, glue and engine alone)", frozen)):
        print(f"| {label} | {us * median(values):.0f} | {median(values) / median(loop):.2f} |")
    print()
    print("| FMU | " + " | ".join(TIMED_CALLS.values()) + " | total | of which its core model (plain loop) |")
    print("|---|" + "---|" * (len(TIMED_CALLS) + 2))
    for instance, costs in sorted(calls.items(), key=lambda item: -sum(median(v) for v in item[1].values())):
        cells = [us * median(costs[name]) for name in TIMED_CALLS]
        print(f"| {instance} | " + " | ".join(f"{c:.0f} us" for c in cells) + f" | {sum(cells):.0f} us | "
              f"{us * median(cores[instance]):.0f} us |")
    print(f"\nthe core models together: {us * sum(median(v) for v in cores.values()):.0f} us per step; the plain loop's "
          f"own bookkeeping the rest of its {us * median(loop):.0f} us")
    print("eq. 5 (the Inattention core), its parts per step (the plain loop's poses replayed, wall clock): "
          + ", ".join(f"{name} {us * median(values):.0f} us" for name, values in eq5.items()))
    print()
    process, steps, rss = main_job_run()
    print(f"main job (day_assisted, 120 s, results written): {process:.0f} times real time for the whole process, "
          f"{steps:.0f} times for the run itself; peak RSS {rss:.0f} MB")
    if args.sweep_runs:
        rates = {1: [], 2: []}
        for _ in range(args.repeats):
            for workers in (1, 2):
                rates[workers].append(sweep_rates(args.sweep_runs, workers, args.stop_time))
        (whole_1, marginal_1), (whole_2, marginal_2) = (
            tuple(median(r[i] for r in rates[w]) for i in (0, 1)) for w in (1, 2))
        print(f"sweep of {2 * args.sweep_runs} runs x {args.stop_time:g} s: {whole_1:.1f} runs per minute with 1 worker, "
              f"{whole_2:.1f} with 2 ({whole_2 / whole_1:.2f} times); without the start-up (the second "
              f"{args.sweep_runs} runs): {shown(marginal_1, 1)} and {shown(marginal_2, 1)} "
              f"({shown(marginal_2 / marginal_1, 2)} times)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
