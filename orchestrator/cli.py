"""The ``orchestrator`` command.

    orchestrator run [SSP] [--stop-time T] [--step T0] [--set Component.variable=VALUE]... [--track NAME|CSV]
                     [--algorithm jacobi|jacobi-delayed|gauss-seidel] [--record Component.variable]... [--out DIR]
    orchestrator info SSP
    orchestrator check [FMU ...] [--reference DIR]
    orchestrator stability [--w W] [--step T0] [--speed U] [--limits] [--out DIR]
    orchestrator sweep SSP --grid Component.param=v1,v2,... [--grid ...] [--seeds N] [--stat Component.variable]...
                       [--set Component.variable=VALUE]... [--track NAME|CSV]
                       [--workers N | --scheduler ADDRESS] [--out DIR]
    orchestrator study [--seeds N] [--workers N | --scheduler ADDRESS] [--out DIR]
    orchestrator build [--force]
    orchestrator simulate FMU [--stop-time T] [--step T0] [--set NAME=VALUE]... [--input CSV] [--out CSV]

``run`` without an SSP is the project's main job, the paper's experiment: the same
driver and distraction schedule on the day road with the assistant off and on,
results, figures (Fig. 10-15) and a KPI table. This module is the only one that
wires the generic master to the truck project (the FMU build, the SSP systems of
``ssp_models/``, the KPIs and the figures).

Bad input ends with one line ``orchestrator: error: ...`` and exit status 2; a run
that fails midway ends with one line and status 1, and keeps what it recorded.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import truckassist.kpi  # noqa: F401  first in sys.modules, so that FMUs bundling another copy are refused

from . import OrchestratorError
from .execution import Execution, RunConfig
from .instance import SlaveError
from .observer import Recorder
from .results import read_csv, write_csv
from .single import SingleRun, parse_assignments, simulate_single
from .ssp import read_system

EXIT_FAILED = 1
EXIT_USAGE = 2

PAPER_RUNS = ("day_unassisted", "day_assisted")


def _set_values(args) -> dict[str, str]:
    """``--track`` (the project's system on another road), then ``--set``, which wins."""
    values = {}
    if args.track:
        from truckassist.system import track_values

        try:
            values = track_values(args.track)
        except ValueError as e:
            raise OrchestratorError(f"--track: {e}") from None
    values.update(parse_assignments(args.set))
    return values


def _run_config(args) -> RunConfig:
    return RunConfig(stop_time=args.stop_time, step=args.step, algorithm=args.algorithm, values=_set_values(args))


def _build_if_ours(ssp: Path) -> None:
    """Build the project's FMUs first when the system is one of ``ssp_models/``."""
    from fmus.build import build_fmus
    from fmus.systems import SSP_MODELS

    if Path(ssp).resolve().parent == SSP_MODELS.resolve():
        build_fmus()


def _run_one(ssp: Path, config: RunConfig, record, out_dir: Path):
    """Run one system; returns (name, result, csv path, wall seconds)."""
    system = read_system(ssp)
    name = system.name or ssp.stem
    csv = out_dir / f"{name}.csv"
    recorder = Recorder(record or None, csv)
    execution = Execution(system, config)
    started = time.perf_counter()
    try:
        execution.run([recorder])
    except SlaveError as e:
        raise SlaveError(f"{e} (results up to then in {csv})", e.fatal) from None
    finally:
        execution.close()
    return name, recorder.result, csv, time.perf_counter() - started


def _kpi_rows(results: dict):
    from truckassist.kpi import run_kpis

    rows = {}
    for name, result in results.items():
        try:
            rows[name] = run_kpis(result)
        except ValueError:
            return None  # not the truck system: no KPIs
    return rows


def _cmd_run(args) -> int:
    out_dir = Path(args.out)
    config = _run_config(args)
    if args.ssp:
        systems = [Path(args.ssp)]
        _build_if_ours(systems[0])
    else:
        from fmus.build import build_fmus
        from fmus.systems import SSP_MODELS

        build_fmus()
        systems = [SSP_MODELS / f"{name}.ssd" for name in PAPER_RUNS]
    results = {}
    for ssp in systems:
        name, result, csv, wall = _run_one(ssp, config, args.record, out_dir)
        results[name] = result
        steps = len(result) - 1
        print(f"{name}: {steps} steps to t = {result['time'][-1]:g} s in {wall:.1f} s "
              f"({1e3 * wall / max(steps, 1):.2f} ms per step): {csv}")
    rows = _kpi_rows(results)
    if rows:
        from truckassist.kpi import kpi_table

        print()
        print(kpi_table(rows))
    if not args.ssp:
        from truckassist.figures import write_figures
        from truckassist.system import SCENARIOS

        controller = SCENARIOS["day_assisted"].config.controller
        margin = 0.5 * (controller.lane_width - controller.truck_width)
        figures = write_figures(results["day_unassisted"], results["day_assisted"], args.track or controller.track,
                                out_dir / "figures", margin)
        print(f"\nfigures: {', '.join(str(f) for f in figures)}")
    return 0


def _cmd_info(args) -> int:
    system = read_system(args.ssp)
    execution = Execution(system, RunConfig(stop_time=system.default_experiment.stop_time or 1.0))
    try:
        d = system.default_experiment
        print(f"system {system.name} ({system.path})")
        print(f"  experiment: start {d.start_time:g} s, stop {execution.stop_time:g} s, step {execution.step:g} s")
        print("components:")
        for c in system.components:
            model = execution.component_models[c.name]
            sources = ", ".join(b.source or "inline" for b in c.bindings) or "none"
            print(f"  {c.name}: {model.path} ({len(execution.start_values[c.name])} values set from {sources})")
        print("connections:")
        for k in system.connections:
            t = k.transformation
            scale = f"  (x {t.factor:g} + {t.offset:g})" if t else ""
            print(f"  {k.start} -> {k.end}{scale}")
        print("parameters:")
        for c in system.components:
            for name, value in execution.start_values[c.name].items():
                print(f"  {c.name}.{name} = {value!r}")
        print("unconnected inputs (at their start values):")
        for c in system.components:
            for v in execution.component_models[c.name].description.modelVariables:
                if v.causality == "input" and (c.name, v.name) not in execution.links_by_name:
                    print(f"  {c.name}.{v.name} = {execution.start_values[c.name].get(v.name, v.start)}")
    finally:
        execution.close()
    return 0


def _cmd_check(args) -> int:
    from .compliance import check_fmu

    if args.fmus:
        targets = [(Path(f), Path(args.reference) if args.reference else Path(f).parent) for f in args.fmus]
    else:
        from fmus.build import FMUS, HERE, build_fmus

        built = build_fmus()
        targets = [(built[m], HERE / folder) for m, folder in FMUS.items()]
    failed = 0
    for fmu, reference in targets:
        problems = check_fmu(fmu, reference)
        failed += bool(problems)
        for problem in problems:
            print(f"{fmu}: {problem}")
        if not problems:
            print(f"{fmu}: ok")
    print(f"{len(targets)} FMU(s) checked, {failed} with problems")
    return EXIT_FAILED if failed else 0


def _cmd_stability(args) -> int:
    from truckassist.stability import LoopPoint, convergence_limits, error_dependent_pole, report, write_figure

    if not 0.0 < args.w < 2.0 or args.step <= 0.0 or args.speed <= 0.0:
        raise OrchestratorError("--w must lie in (0, 2), --step and --speed must be positive")
    point = LoopPoint(w=args.w, step=args.step, speed=args.speed)
    r = report(point)

    def poles(values):
        return ", ".join(f"{complex(p).real:.4f}" + (f"{complex(p).imag:+.4f}j" if abs(complex(p).imag) > 1e-12 else "")
                         for p in values)

    def inside(values):
        return "inside the unit circle" if all(abs(p) < 1.0 for p in values) else "NOT inside the unit circle"

    print(f"w = {args.w:g}, T0 = {args.step:g} s, U = {args.speed:g} m/s, a = {point.a:g} m")
    print(f"paper, eq. 13 (z - 1)/(z + W - 1):      poles {poles(r.paper_poles)}  {inside(r.paper_poles)}")
    print(f"full loop, exact arcs (y, theta):       poles {poles(r.full_poles)}  {inside(r.full_poles)}")
    print(f"full loop, Euler truck of eq. 7:        poles {poles(r.euler_poles)}  {inside(r.euler_poles)}")
    k, e = r.paper_step
    print("eq. 13 step response e(k), k = 0..5:    " + ", ".join(f"{v:.4f}" for v in e[:6]))
    k, e = r.paper_impulse
    print("eq. 13 impulse response e(k), k = 0..5: " + ", ".join(f"{v:.4f}" for v in e[:6]))
    errors = [0.0, 0.1, 0.5, 1.0, 2.0]
    print("pole 1 - W(e), W(e) = w/(1 + |e|):      " + ", ".join(
        f"e = {x:g} m: {error_dependent_pole(args.w, x):.4f}" for x in errors))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figure = out / "stability.png"
    write_figure(point, figure)
    print(f"figure: {figure}")
    if args.limits:
        limits = convergence_limits(speed=args.speed)
        print(f"with speed lag and steering lock, from 0.5 m at U = {args.speed:g} m/s: largest w at T0 = 0.02 s "
              f"{limits['largest_w']:g}; smallest T0 at w = 0.5: {limits['smallest_step']:g} s; linear prediction "
              f"within 2 % up to an offset of {limits['linear_up_to']:g} m (w = 0.5, T0 = 0.02 s)")
    return 0


KPI_METRICS = "truckassist.kpi:kpi_metrics"
SEED_VARIABLE = "Driver.seed"


def _sweep(spec, out_dir: Path, args):
    from .sweep import SweepStore, run_sweep, runs_of

    stem = Path(spec.ssp).stem
    store = SweepStore(out_dir / f"{stem}.sweep.sqlite")
    order = [run_id for run_id, _ in runs_of(spec)]  # the table in the sweep's order, not as runs finished
    try:
        summary = run_sweep(spec, store, workers=args.workers, scheduler=args.scheduler)
        csv = store.export_csv(out_dir / f"{stem}.sweep.csv", order)
        rows = store.rows(order)
    finally:
        store.close()
    print(f"{stem}: {summary.total} runs, {summary.skipped} already done, {summary.ok} ran, {summary.failed} failed"
          f" in {summary.wall:.1f} s: {csv}")
    for error in summary.errors[:5]:
        print(f"  failed: {error}")
    return rows


def _cmd_sweep(args) -> int:
    from .sweep import SweepSpec, parse_grid

    _build_if_ours(Path(args.ssp))
    spec = SweepSpec(ssp=str(Path(args.ssp).resolve()), grid=parse_grid(args.grid), seeds=args.seeds,
                     seed_variable=args.seed_variable, stats=tuple(args.stat), metrics=KPI_METRICS, stop_time=args.stop_time, step=args.step,
                     fixed=tuple(_set_values(args).items()))
    _sweep(spec, Path(args.out), args)
    return 0


def _cmd_study(args) -> int:
    from fmus.build import build_fmus
    from fmus.systems import SSP_MODELS
    from truckassist.study import study_figure, study_table, summarize

    from .sweep import SweepSpec

    build_fmus()
    out_dir = Path(args.out)
    rows = []
    for name in ("day_assisted", "night_assisted"):
        spec = SweepSpec(ssp=str(SSP_MODELS / f"{name}.ssd"), grid=(("AssistController.assist_enabled", ("false", "true")),),
                         seeds=args.seeds, seed_variable=SEED_VARIABLE, metrics=KPI_METRICS)
        rows += [r for r in _sweep(spec, out_dir, args) if int(r["Driver.seed"]) <= args.seeds]
    results = summarize(rows)
    table = study_table(results)
    (out_dir / "study.md").write_text(table + "\n")
    figure = study_figure(rows, results, out_dir / "study.png")
    print()
    print(table)
    print(f"\ntable: {out_dir / 'study.md'}, figure: {figure}")
    return 0


def _cmd_build(args) -> int:
    from fmus.build import build_fmus
    from fmus.systems import pack_systems

    for path in build_fmus(force=args.force).values():
        print(path)
    for path in pack_systems().values():
        print(path)
    return 0


def _cmd_simulate(args) -> int:
    inputs = read_csv(args.input) if args.input else None
    run = SingleRun(stop_time=args.stop_time, step=args.step, start_values=parse_assignments(args.set), inputs=inputs)
    result = simulate_single(args.fmu, run)
    out = Path(args.out) if args.out else Path("out") / f"{Path(args.fmu).stem}.csv"
    write_csv(out, result)
    print(f"{len(result) - 1} steps to t = {result['time'][-1]:g} s: {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="orchestrator",
                                     description="FMI co-simulation of the inattention-aware truck assistant")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def track(p):
        p.add_argument("--track", metavar="NAME|CSV",
                       help="the project's systems on another road: a built-in track or a CSV of x,y points; sets "
                            "every component's track and the truck's start on the road's first point")

    p = sub.add_parser("run", help="run an SSP system; without one, the paper's experiment (the main job)")
    p.add_argument("ssp", nargs="?", metavar="SSP", help=".ssd or .ssp file (default: the paper's day runs)")
    p.add_argument("--stop-time", type=float, help="stop time, s (default: the SSD's default experiment)")
    p.add_argument("--step", type=float, help="macro step T0, s (default: the SSD's annotation, else the FMUs')")
    p.add_argument("--set", action="append", default=[], metavar="Component.variable=VALUE",
                   help="a parameter or start value, over the SSD's bindings (repeatable)")
    track(p)
    p.add_argument("--algorithm", default="jacobi", choices=["jacobi", "jacobi-delayed", "gauss-seidel"],
                   help="coupling (default jacobi; jacobi-delayed is libcosim's)")
    p.add_argument("--record", action="append", metavar="Component.variable",
                   help="a variable to record (repeatable; default: every output)")
    p.add_argument("--out", default="out", help="output folder (default out)")
    p.set_defaults(run=_cmd_run)

    p = sub.add_parser("info", help="components, connections, parameters and unconnected inputs of an SSP system")
    p.add_argument("ssp", metavar="SSP", help=".ssd or .ssp file")
    p.set_defaults(run=_cmd_info)

    p = sub.add_parser("check", help="FMI compliance checks (default: the project's FMUs); one line per problem")
    p.add_argument("fmus", nargs="*", metavar="FMU", help="FMU files (default: the project's five)")
    p.add_argument("--reference", metavar="DIR",
                   help="folder of <Model>_ref.csv, _in.csv, _ref.opt (default: the FMU's folder)")
    p.set_defaults(run=_cmd_check)

    p = sub.add_parser("stability", help="section g: poles of the paper's model and of the full loop, and a figure")
    p.add_argument("--w", type=float, default=0.5, help="error weight w (default 0.5)")
    p.add_argument("--step", type=float, default=0.02, help="sampling time T0, s (default 0.02)")
    p.add_argument("--speed", type=float, default=20.0, help="speed U, m/s (default 20)")
    p.add_argument("--limits", action="store_true", help="also measure the limits with speed lag and lock (slow)")
    p.add_argument("--out", default="out", help="output folder of the figure (default out)")
    p.set_defaults(run=_cmd_stability)

    def parallel(p):
        where = p.add_mutually_exclusive_group()
        where.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
        where.add_argument("--scheduler", metavar="ADDRESS", help="address of a Dask distributed scheduler")
        p.add_argument("--out", default="out", help="output folder for the store and the CSV (default out)")

    p = sub.add_parser("sweep", help="grids of parameters times driver seeds, in parallel, into a resumable store")
    p.add_argument("ssp", metavar="SSP", help=".ssd or .ssp file")
    p.add_argument("--grid", action="append", default=[], metavar="Component.param=v1,v2,...", help="repeatable")
    p.add_argument("--seeds", type=int, default=0, help="seeds 1..N per grid point")
    p.add_argument("--seed-variable", default=SEED_VARIABLE, metavar="Component.variable",
                   help=f"the variable the seeds go to (default {SEED_VARIABLE})")
    p.add_argument("--stat", action="append", default=[], metavar="Component.variable",
                   help="also report min, max, mean and RMS of this variable (repeatable)")
    p.add_argument("--set", action="append", default=[], metavar="Component.variable=VALUE",
                   help="a value for every run (repeatable)")
    track(p)
    p.add_argument("--stop-time", type=float, help="stop time, s (default: the SSD's)")
    p.add_argument("--step", type=float, help="macro step, s (default: the SSD's)")
    parallel(p)
    p.set_defaults(run=_cmd_sweep)

    p = sub.add_parser("study", help="assistant off vs on, day and night, over many driver seeds")
    p.add_argument("--seeds", type=int, default=100, help="driver seeds per configuration (default 100)")
    parallel(p)
    p.set_defaults(run=_cmd_study)

    p = sub.add_parser("build", help="build the FMUs (those whose sources changed) and pack the SSP systems")
    p.add_argument("--force", action="store_true", help="rebuild every FMU")
    p.set_defaults(run=_cmd_build)

    p = sub.add_parser("simulate", help="simulate one FMU alone with fmpy")
    p.add_argument("fmu", metavar="FMU", help="the .fmu file")
    p.add_argument("--stop-time", type=float, help="stop time, s (default: the FMU's default experiment)")
    p.add_argument("--step", type=float, help="communication step, s (default: the FMU's default experiment)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a start value (repeatable)")
    p.add_argument("--input", metavar="CSV", help="input signals, a cross-check CSV file")
    p.add_argument("--out", metavar="CSV", help="result file (default out/<FMU>.csv)")
    p.set_defaults(run=_cmd_simulate)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except SlaveError as e:
        print(f"orchestrator: error: {e}", file=sys.stderr)
        return EXIT_FAILED
    except (OrchestratorError, ValueError, RuntimeError) as e:
        print(f"orchestrator: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("orchestrator: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of our output went away (`orchestrator info ... | head`): not an error
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
