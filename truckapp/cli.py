"""The project's ``orchestrator`` command: the engine's generic commands, extended for the truck project.

    orchestrator run [SSP] [--stop-time T] [--step T0] [--set NAME=VALUE]... [--track NAME|CSV]
                     [--algorithm A] [--record NAME]... [--out DIR] [--allow-step-mismatch]
    orchestrator info SSP [--stop-time T] [--step T0]
    orchestrator check [FMU ...] [--reference DIR]
    orchestrator simulate FMU [--stop-time T] [--step T0] [--set NAME=VALUE]... [--input CSV] [--out CSV]
    orchestrator sweep SSP --grid NAME=v1,v2,... [--seeds N] [--stat NAME]... [--set NAME=VALUE]...
                       [--track NAME|CSV] [--workers N | --scheduler ADDRESS] [--out DIR]
    orchestrator study [--seeds N] [--workers N | --scheduler ADDRESS] [--out DIR]
    orchestrator stability [--w W] [--step T0] [--speed U] [--limits] [--out DIR]
    orchestrator build [--force]

What the application adds to the engine's commands (:mod:`orchestrator.cli`):

- ``run`` without an SSP is the main job, the paper's experiment: the same driver and
  distraction schedule on the day road with the assistant off and on, results, figures
  (Fig. 10-15) and a KPI table; a run of one of the project's systems builds the FMUs
  first, and prints the KPIs;
- ``--track`` puts the project's systems on another road and the truck at its start;
- T0 is one fact: in a run of the project's systems the controller's ``sample_time`` is
  the macro step; a ``--set AssistController.sample_time`` that differs from it is an
  error, unless ``--allow-step-mismatch``;
- ``sweep`` reports the KPIs of every run and seeds ``Driver.seed``; ``check`` without
  FMUs checks the project's five against their reference results;
- ``study``, ``stability`` and ``build``.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
from pathlib import Path

import truckassist  # noqa: F401  first in sys.modules: every FMU meets this copy of the core, or refuses to run

from orchestrator import cli as engine
from orchestrator.ssp import read_system
from truckassist.model import DEFAULT_STEP, InputError

from . import AppError

__all__ = ["main", "entry", "COMMANDS"]

PAPER_RUNS = ("day_unassisted", "day_assisted")
KPI_METRICS = "truckapp.kpi:kpi_metrics"
SEED_VARIABLE = "Driver.seed"
SAMPLE_TIME = "AssistController.sample_time"


def _add_track(p):
    p.add_argument("--track", metavar="NAME|CSV",
                   help="the project's systems on another road: a built-in track or a CSV of x,y points; sets the "
                        "road of every component and the truck's start on the road's first point")


def _track_values(args) -> dict[str, str]:
    if not args.track:
        return {}
    from .system import track_values

    try:
        return track_values(args.track)
    except InputError as e:
        raise AppError(f"--track: {e}") from None


def _is_ours(ssp: Path) -> bool:
    from .systems import SSP_MODELS, SSP_OUT

    return Path(ssp).resolve().parent in (SSP_MODELS.resolve(), (SSP_OUT / "fmi3").resolve())


def _build_if_ours(ssp: Path) -> None:
    """Build the project's FMUs first when the system is one of ``ssp_models/`` (of ``build/ssp/fmi3/``: the
    FMI 3.0 ones, and those systems)."""
    if _is_ours(ssp):
        from .build import build_fmus
        from .systems import SSP_MODELS, fmi3_systems

        if Path(ssp).resolve().parent == SSP_MODELS.resolve():
            build_fmus()
        else:
            fmi3_systems()


def _one_step(ssp: Path, step: float | None, values: dict[str, str], allow_mismatch: bool) -> dict[str, str]:
    """``values`` with the controller's sample_time set to the macro step of a run of ``ssp``.

    The T0 of eq. 8-10 is the step the controller is stepped with; a run of the project's
    systems passes it to the controller, so that its first command uses it too.
    """
    if not _is_ours(ssp):
        return values
    if step is None:
        with read_system(ssp) as system:
            step = system.default_experiment.step_size
    macro_step = step or DEFAULT_STEP
    if SAMPLE_TIME in values and not allow_mismatch:
        try:
            asked = float(values[SAMPLE_TIME])
        except ValueError:
            return values  # the engine names the bad value
        if asked != macro_step:
            raise AppError(f"{SAMPLE_TIME} = {asked:g} s differs from the macro step {macro_step:g} s: the T0 of "
                           f"eq. 8-10 would not be the step the controller is stepped with (add "
                           f"--allow-step-mismatch to run it so)")
    return {**values, SAMPLE_TIME: values.get(SAMPLE_TIME, repr(float(macro_step)))}


def _kpi_rows(reports) -> dict | None:
    from .kpi import run_kpis

    rows = {}
    for report in reports:
        try:
            rows[report.name] = run_kpis(report.result)
        except ValueError:
            return None  # not the truck system: no KPIs
    return rows


def _run_arguments(p):
    engine.add_run_arguments(p, ssp_required=False)
    _add_track(p)
    _add_fmi(p)
    p.add_argument("--allow-step-mismatch", action="store_true",
                   help=f"run with a {SAMPLE_TIME} other than the macro step")


def _cmd_run(args) -> int:
    from .build import build_fmus
    from .systems import SSP_MODELS

    out_dir = Path(args.out)
    if args.ssp:
        if args.fmi == 3:
            raise AppError("--fmi 3 runs the main job on the FMI 3.0 FMUs; for a system of your own, "
                                    "reference FMI 3.0 FMUs in it (build/ssp/fmi3/ holds the project's)")
        systems = [Path(args.ssp)]
        _build_if_ours(systems[0])
    elif args.fmi == 3:
        from .systems import fmi3_systems

        ours = fmi3_systems()
        systems = [ours[name] for name in PAPER_RUNS]
    else:
        build_fmus()
        systems = [SSP_MODELS / f"{name}.ssd" for name in PAPER_RUNS]
    reports = []
    for ssp in systems:
        values = engine.parse_assignments(args.set)
        values = _one_step(ssp, args.step, {**_track_values(args), **values}, args.allow_step_mismatch)
        config = engine.run_config(args, values)
        if _is_ours(ssp):  # the project's own files must say exactly what they mean
            config = dataclasses.replace(config, strict=True)
        report = engine.run_system(ssp, config, args.record, out_dir)
        engine.print_warnings(report.warnings)
        print(report.summary())
        reports.append(report)
    rows = _kpi_rows(reports)
    if rows:
        from .kpi import kpi_table

        print()
        print(kpi_table(rows))
    if not args.ssp:
        _main_job_figures({r.name: r.result for r in reports}, args.track, out_dir)
    return 0


def _main_job_figures(results: dict, track: str | None, out_dir: Path) -> None:
    from truckassist.tracks import lane_margin

    from .figures import write_figures
    from .system import SCENARIOS

    controller = SCENARIOS["day_assisted"].config.controller
    figures = write_figures(results["day_unassisted"], results["day_assisted"], track or controller.track,
                            out_dir / "figures", lane_margin(controller.lane_width, controller.truck_width))
    from .view import scene_of, write_view

    view = write_view({name: results[name] for name in ("day_unassisted", "day_assisted")}, scene_of(track),
                      out_dir / "view.html")
    print(f"\nfigures: {', '.join(str(f) for f in figures)}\nreplay: {view}")


def _cmd_info(args) -> int:
    _build_if_ours(Path(args.ssp))
    return engine.engine_command("info").run(args)


def _check_arguments(p):
    engine.add_check_arguments(p, fmus_required=False)
    p.epilog = ("Without FMUs: the project's five, each against the reference result in its folder, which the core "
                "made, so to 1e-12 unless --tolerance says otherwise.")


PROJECT_TOLERANCE = 1e-12
"""The project's FMUs are held to their references to this (relative): the references come from the same core."""


def _cmd_check(args) -> int:
    if args.fmus:
        return engine.engine_command("check").run(args)
    from .build import build_fmus, folder_of

    tolerance = PROJECT_TOLERANCE if args.tolerance is None else args.tolerance
    return engine.check_fmus([(path, folder_of(model)) for model, path in build_fmus().items()], args.strict,
                             tolerance, args.format)


def _sweep_arguments(p):
    engine.add_sweep_arguments(p, seed_variable=SEED_VARIABLE, metrics=KPI_METRICS)
    _add_track(p)


def _has_kpi_variables(ssp: Path) -> bool:
    """Whether a system has every variable the KPIs are computed from (the project's systems, and others
    made of its FMUs)."""
    from orchestrator import OrchestratorError
    from orchestrator.execution import Execution

    from .kpi import REQUIRED_COLUMNS

    with read_system(ssp) as system, contextlib.closing(Execution(system, times_required=False)) as execution:
        try:
            for name in REQUIRED_COLUMNS:
                execution.variable(name, "KPIs")
        except OrchestratorError:
            return False
    return True


def _cmd_sweep(args) -> int:
    ssp = Path(args.ssp)
    _build_if_ours(ssp)
    values = _one_step(ssp, args.step, {**_track_values(args), **engine.parse_assignments(args.set)}, False)
    spec = engine.sweep_spec(args, values)
    if _is_ours(ssp):
        spec = dataclasses.replace(spec, strict=True)
    elif spec.metrics == KPI_METRICS and not _has_kpi_variables(ssp):   # another system: no KPIs, as `run` gives
        spec = dataclasses.replace(spec, metrics=None)
    _, complete = engine.run_sweep_command(spec, Path(args.out), args)
    return 0 if complete else engine.EXIT_FAILED


def _study_arguments(p):
    p.add_argument("--seeds", type=int, default=100, help="driver seeds per configuration (default 100)")
    p.add_argument("--stop-time", type=float, help="stop time of every run, s (default: the full roads, the SSDs')")
    engine.add_parallel_arguments(p)


def _cmd_study(args) -> int:
    from orchestrator.sweep import SweepSpec

    from .build import build_fmus
    from .study import scene_of, study_table, summarize, write_study_figure
    from .systems import SSP_MODELS

    if args.seeds < 1:   # a sweep without seeds would run each configuration once, unseeded
        raise AppError(f"--seeds {args.seeds}: a study needs at least one driver seed")
    build_fmus()
    out_dir = Path(args.out)
    rows, complete = [], True
    for name in ("day_assisted", "night_assisted"):
        ssp = SSP_MODELS / f"{name}.ssd"
        spec = SweepSpec(ssp=str(ssp), grid=(("AssistController.assist_enabled", ("false", "true")),),
                         seeds=args.seeds, seed_variable=SEED_VARIABLE, metrics=KPI_METRICS, strict=True,
                         stop_time=args.stop_time)
        with read_system(ssp) as system:
            scene = scene_of(system)
        sweep_rows, sweep_complete = engine.run_sweep_command(spec, out_dir, args)
        complete = complete and sweep_complete
        rows += [{**r, "scene": scene} for r in sweep_rows]
    results = summarize(rows)
    table = study_table(results)
    (out_dir / "study.md").write_text(table + "\n")
    figure = write_study_figure(rows, results, out_dir / "study.png")
    print()
    print(table)
    print(f"\ntable: {out_dir / 'study.md'}, figure: {figure}")
    return 0 if complete else engine.EXIT_FAILED


def _stability_arguments(p):
    p.add_argument("--w", type=float, default=0.5, help="error weight w (default 0.5)")
    p.add_argument("--step", type=float, default=DEFAULT_STEP, help=f"sampling time T0, s (default {DEFAULT_STEP:g})")
    p.add_argument("--speed", type=float, default=20.0, help="speed U, m/s (default 20)")
    p.add_argument("--limits", action="store_true", help="also measure the limits with speed lag and lock (slow)")
    p.add_argument("--out", default="out", help="output folder of the figure (default out)")


def _cmd_stability(args) -> int:
    from .stability import LoopPoint, convergence_limits, error_dependent_pole, report, write_figure

    for option, value, high, rule in (("--w", args.w, 2.0, "must lie in (0, 2)"),
                                      ("--step", args.step, math.inf, "must be positive and finite"),
                                      ("--speed", args.speed, math.inf, "must be positive and finite")):
        if not 0.0 < value < high:
            raise AppError(f"{option} {value:g}: {rule}")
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
    _, e = r.paper_step
    print("eq. 13 step response e(k), k = 0..5:    " + ", ".join(f"{v:.4f}" for v in e[:6]))
    _, e = r.paper_impulse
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
        at = LoopPoint().step
        print(f"with speed lag and steering lock, from 0.5 m at U = {args.speed:g} m/s: largest w at T0 = {at:g} s "
              f"{limits['largest_w']:g}; smallest T0 at w = 0.5: {limits['smallest_step']:g} s; linear prediction "
              f"within 2 % up to an offset of {limits['linear_up_to']:g} m (w = 0.5, T0 = {at:g} s)")
    return 0


def _view_arguments(p):
    p.add_argument("results", nargs="+", metavar="RESULTS.csv", help="one run, or two to play side by side")
    p.add_argument("--track", metavar="NAME|CSV", help="the road the runs drove on (default: the day scene's)")
    p.add_argument("--out", metavar="FILE", help="the page to write (default: view.html beside the first results)")


def _cmd_view(args) -> int:
    from .view import read_runs, scene_of, write_view

    if len(args.results) > 2:
        raise AppError(f"a replay shows one or two runs, not {len(args.results)}")
    out = Path(args.out) if args.out else Path(args.results[0]).with_name("view.html")
    print(f"view: {write_view(read_runs(args.results), scene_of(args.track), out)}")
    return 0


def _live_arguments(p):
    p.add_argument("ssp", nargs="?", metavar="SSP", help="the system (default: ssp_models/day_assisted.ssd)")
    p.add_argument("--config", metavar="TOML", help="devices and calibration (see --write-config)")
    p.add_argument("--write-config", metavar="FILE", help="write the default configuration to FILE and stop")
    p.add_argument("--stop-time", type=float, metavar="T", help="end of the drive, s (default: the system's; Esc or "
                                                                 "closing the window ends it before)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a value for the run")
    _add_track(p)
    p.add_argument("--no-view", action="store_true", help="no window")
    p.add_argument("--out", default="out", help="folder of live.csv and live_trace.csv (default out)")


def _cmd_live(args) -> int:
    from .live import default_config_text, drive, read_config
    from .systems import SSP_MODELS

    if args.write_config:
        try:
            Path(args.write_config).write_text(default_config_text(), encoding="utf-8")
        except OSError as e:
            raise AppError(f"--write-config {args.write_config}: cannot be written ({e.strerror})") from None
        print(f"live config: {args.write_config}")
        return 0
    config = read_config(args.config)
    ssp = Path(args.ssp) if args.ssp else SSP_MODELS / "day_assisted.ssd"
    _build_if_ours(ssp)
    values = _one_step(ssp, None, {**_track_values(args), **engine.parse_assignments(args.set), "Driver.live": "true"},
                       False)
    done = drive(ssp, values, config, Path(args.out), args.stop_time, with_view=not args.no_view)
    print(f"{ssp.stem}: {done.steps} steps to t = {done.result['time'][-1]:g} s: {done.csv}")
    print(done.pacing.summary())
    print(f"the drive's trace: {done.trace}; rerun it with the assistant on and off:\n"
          f"  orchestrator run ssp_models/day_assisted.ssd --set Driver.replay_file={done.trace}\n"
          f"  orchestrator run ssp_models/day_unassisted.ssd --set Driver.replay_file={done.trace}")
    return 0


def _add_fmi(p):
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="the FMI version of the project's FMUs (default 2; 3: build/fmus3, on pythonfmu3)")


def _build_arguments(p):
    p.add_argument("--force", action="store_true", help="rebuild every FMU")
    _add_fmi(p)


def _cmd_build(args) -> int:
    from .build import build_fmus
    from .systems import pack_systems

    for path in build_fmus(force=args.force, fmi=args.fmi).values():
        print(path)
    for path in pack_systems(fmi=args.fmi).values():
        print(path)
    return 0


COMMANDS: tuple[engine.Command, ...] = (
    engine.Command("run", "run an SSP system; without one, the paper's experiment (the main job)", _run_arguments,
                   _cmd_run),
    engine.Command("info", "components, connections, parameters, unconnected inputs and experiment of an SSP system",
                   engine.engine_command("info").add_arguments, _cmd_info),
    engine.Command("check", "FMI compliance checks (default: the project's FMUs): errors, warnings and notes",
                   _check_arguments, _cmd_check),
    engine.engine_command("simulate"),
    engine.engine_command("flatten"),
    engine.Command("sweep", "grids of parameters times driver seeds, in parallel, into a resumable store",
                   _sweep_arguments, _cmd_sweep),
    engine.Command("study", "assistant off vs on, day and night, over many driver seeds", _study_arguments, _cmd_study),
    engine.Command("stability", "section g: poles of the paper's model and of the full loop, and a figure",
                   _stability_arguments, _cmd_stability),
    engine.Command("live", "a person drives: the run paced to the wall clock, a wheel, head tracking, force "
                           "feedback, a live view", _live_arguments, _cmd_live),
    engine.Command("view", "a replay of one or two runs in one HTML file that any browser opens offline",
                   _view_arguments, _cmd_view),
    engine.Command("build", "build the FMUs (those whose sources changed) and pack the SSP systems", _build_arguments,
                   _cmd_build),
)


def main(argv=None, handle_signals: bool = False) -> int:
    return engine.main(argv, COMMANDS, prog="orchestrator",
                       description="FMI co-simulation of the inattention-aware truck assistant",
                       user_errors=(InputError,), handle_signals=handle_signals)


def entry() -> None:
    """The ``orchestrator`` console script: :func:`main`, then the process ends with its status."""
    engine.exit_with(main(handle_signals=True))


if __name__ == "__main__":
    entry()
