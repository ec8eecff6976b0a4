"""The engine's command line, ``python -m orchestrator``: generic commands for anyone's FMUs and SSP files.

    python -m orchestrator run SSP [--stop-time T] [--step T0] [--set NAME=VALUE]... [--algorithm A]
                                   [--record NAME]... [--out DIR]
    python -m orchestrator info SSP [--stop-time T] [--step T0]
    python -m orchestrator check FMU... [--reference DIR]
    python -m orchestrator simulate FMU [--stop-time T] [--step T0] [--set NAME=VALUE]... [--input CSV] [--out CSV]
    python -m orchestrator flatten SSP --out FILE.ssd
    python -m orchestrator sweep SSP --grid NAME=v1,v2,... [--seeds N --seed-variable NAME] [--stat NAME]...
                                     [--metrics MODULE:FUNCTION] [--set NAME=VALUE]... [--workers N | --scheduler ADDRESS]

Each command is a :class:`Command`: its arguments and what it does. An application
extends the command line by passing its own list of commands to :func:`main` (the
project's ``orchestrator`` command is :mod:`truckapp.cli`); the pieces a command is made
of (:func:`add_run_arguments`, :func:`run_config`, :func:`run_system`, ...) are public
for that.

Exit status: 0 done; 1 a run failed midway (its results are kept); 2 bad input, one line
``orchestrator: error: ...`` naming the file, element or value; 3 an internal error (a
bug: one line, the traceback in a log file or on screen with ``--debug``); 130
interrupted.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from . import OrchestratorError, RunFailed
from .execution import Execution, RunConfig
from .observer import Recorder
from .results import read_csv
from .single import SingleRun, simulate_single
from .ssp import read_system

__all__ = ["Command", "ENGINE_COMMANDS", "engine_command", "main", "exit_with", "reader_gone", "build_parser", "parse_assignments", "parse_grid",
           "add_run_arguments", "run_config", "run_system", "RunReport", "print_warnings", "add_parallel_arguments",
           "EXIT_FAILED", "EXIT_USAGE", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "add_check_arguments", "check_fmus"]

EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130


@dataclass(frozen=True)
class Command:
    """One subcommand: its name, one line of help, its arguments and what it does (returns the exit status)."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


STRICT_HELP = ("what SSP lets a run go on with is an error (default: a warning): a name in a parameter binding that "
               "matches nothing, a unit without a definition, a connector's unit unlike its FMU variable's")


# -- the syntax of values on the command line ---------------------------------------------

def parse_assignments(assignments: Sequence[str], option: str = "--set") -> dict[str, str]:
    """``["name=value", ...]`` as a dict; a malformed item, or a name given twice (which value was meant?),
    raises OrchestratorError naming it."""
    values = {}
    for item in assignments:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise OrchestratorError(f"{option} '{item}': expected NAME=VALUE")
        if name in values:
            raise OrchestratorError(f"{option} '{item}': {name} is given a value twice ({values[name]} first); "
                                    f"give it once")
        values[name] = value.strip()
    return values


def parse_grid(items: Sequence[str]) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """``["C.p=1,2,3", ...]`` as ((name, values), ...); a malformed item raises OrchestratorError."""
    grid = []
    for item in items:
        name, sep, values = item.partition("=")
        if not sep or not name.strip() or not values.strip() or any(not v.strip() for v in values.split(",")):
            raise OrchestratorError(f"--grid '{item}': expected NAME=v1,v2,...")
        grid.append((name.strip(), tuple(v.strip() for v in values.split(","))))
    return tuple(grid)


# -- run ------------------------------------------------------------------------------------

def add_run_arguments(p: argparse.ArgumentParser, ssp_required: bool = True) -> None:
    """The arguments of ``run``: the system, its times, values, algorithm, what to record, where."""
    p.add_argument("ssp", nargs=None if ssp_required else "?", metavar="SSP", help=".ssd or .ssp file")
    add_time_arguments(p)
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter or start value (Component.variable, or a system parameter), over the SSD's "
                        "bindings (repeatable)")
    p.add_argument("--algorithm", default="jacobi", choices=["jacobi", "jacobi-delayed", "gauss-seidel"],
                   help="coupling (default jacobi; jacobi-delayed is libcosim's)")
    p.add_argument("--record", action="append", metavar="NAME", help="a variable to record (repeatable; default: "
                                                                     "every output)")
    p.add_argument("--out", default="out", help="output folder (default out)")
    p.add_argument("--strict", action="store_true", help=STRICT_HELP)


def add_time_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--stop-time", type=float, help="stop time, s (default: the SSD's, else the FMUs' default experiment)")
    p.add_argument("--step", type=float, help="macro step T0, s (default: the SSD's, else the FMUs' default experiment)")


def run_config(args: argparse.Namespace, values: dict[str, str] | None = None) -> RunConfig:
    """The RunConfig of ``run``'s arguments; ``values`` are applied before those of ``--set``, which win."""
    merged = dict(values or {})
    merged.update(parse_assignments(args.set))
    return RunConfig(stop_time=args.stop_time, step=args.step, algorithm=args.algorithm, values=merged,
                     strict=args.strict)


@dataclass(frozen=True)
class RunReport:
    """What one run of a system gave: its name, the recorded result, the CSV, wall time and FMU warnings."""

    name: str
    result: object
    csv: Path
    wall: float
    warnings: list[tuple[str, str]]

    @property
    def steps(self) -> int:
        return len(self.result) - 1

    def summary(self) -> str:
        return (f"{self.name}: {self.steps} steps to t = {self.result['time'][-1]:g} s in {self.wall:.1f} s "
                f"({1e3 * self.wall / max(self.steps, 1):.2f} ms per step): {self.csv}")


def result_name(name: str, fallback: str) -> str:
    """A file name for a system's results that stays in the output folder, whatever the SSD calls it."""
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in (name or "")).strip("._")
    return safe or fallback


def output_folder(path: Path, option: str = "--out") -> Path:
    """``path`` as a folder results can be written to (made if need be), or one line saying why not."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OrchestratorError(f"{option} {path}: is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OrchestratorError(f"{option} {path}: cannot be made ({e.strerror})") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise OrchestratorError(f"{option} {path}: cannot be written to")
    return path


def run_system(ssp: Path, config: RunConfig, record: list[str] | None, out_dir: Path) -> RunReport:
    """Run one system, recording ``record`` (default every output) into ``out_dir/<name>.csv``
    (``<name>.partial.csv`` until the run is complete)."""
    out_dir = output_folder(out_dir)
    with read_system(ssp) as system:
        name = result_name(system.name, Path(ssp).stem)
        csv = Path(out_dir) / f"{name}.csv"
        recorder = Recorder(record or None, csv)
        execution = Execution(system, config)
        started = time.perf_counter()
        try:
            execution.run([recorder])
        except RunFailed as e:
            print_warnings(execution.warnings())
            raise RunFailed(f"{e} (results up to then in {recorder.written or recorder.file.partial})") from None
        finally:
            execution.close()
        if execution.terminated is not None:
            print(f"orchestrator: note: {execution.terminated}; the run ends there", file=sys.stderr)
        return RunReport(name, recorder.result, csv, time.perf_counter() - started, execution.warnings())


def print_warnings(warnings: list[tuple[str, str]]) -> None:
    """The warnings of a run, each once, on standard error: the engine's, and what FMUs logged."""
    for who, text in dict.fromkeys(warnings):
        print(f"orchestrator: warning: {who + ': ' if who else ''}{text}", file=sys.stderr)


def _cmd_run(args) -> int:
    report = run_system(Path(args.ssp), run_config(args), args.record, Path(args.out))
    print_warnings(report.warnings)
    print(report.summary())
    return 0


# -- info -----------------------------------------------------------------------------------

def _shown(value, quoted: bool = True) -> str:
    """A value as ``info`` shows it: a Binary in hexadecimal (as an SSV writes it), else as Python writes it
    (``quoted``: text in quotes)."""
    if isinstance(value, bytes):
        return value.hex()
    return repr(value) if quoted else str(value)


def _info_arguments(p):
    p.add_argument("ssp", metavar="SSP", help=".ssd or .ssp file")
    add_time_arguments(p)


def _cmd_info(args) -> int:
    with read_system(args.ssp) as system:
        execution = Execution(system, RunConfig(stop_time=args.stop_time, step=args.step), times_required=False)
        try:
            _print_info(system, execution)
        finally:
            execution.close()
    return 0


def _print_info(system, execution) -> None:
    e, flat = execution.experiment, execution.flat

    def shown(value):
        return f"{value:g} s" if value is not None else "none"

    print(f"system {system.name} ({system.where()}, SSP {system.version})")
    print(f"  experiment: start {shown(e.start)}, stop {shown(e.stop)}, step {shown(e.step)}")
    print(f"    from: start {e.origin['start']}, stop {e.origin['stop']}, step {e.origin['step']}")
    for problem in e.problems:
        print(f"  a run needs: {problem}")
    print("components:")
    for name, c in flat.components.items():
        sources = ", ".join(b.source or "inline" for b in c.element.bindings) or "none"
        print(f"  {name}: {c.model.shown} ({len(execution.start_values[name])} values set; bindings: {sources})")
    print("connections (FMU to FMU, through every level):")
    for r in flat.routes:
        scale = f"  (x {r.affine.factor:g} + {r.affine.offset:g})" if not r.affine.is_identity else ""
        print(f"  {r.start} -> {r.end}{scale}")
    parameters = flat.system_parameters()
    if parameters:
        print("system parameters:")
        for name, value in parameters.items():
            print(f"  {name} = {_shown(value)}")
    print("values set:")
    for name, values in execution.start_values.items():
        for variable, value in values.items():
            print(f"  {name}.{variable} = {_shown(value)}")
    print("unconnected inputs (at their start values):")
    for qualified in flat.unconnected_inputs():
        component, v = execution.variable(qualified, "input")
        print(f"  {qualified} = {_shown(execution.start_values[component].get(v.name, v.start), quoted=False)}")
    cycles = execution.cycles
    if cycles:
        print("algebraic loops (outputs that depend on each other at once):")
        for group in cycles:
            print(f"  {', '.join(group)}: jacobi solves it by fixed-point iteration at every communication point; "
                  f"jacobi-delayed and gauss-seidel break it by a step of delay")


# -- check ----------------------------------------------------------------------------------

def add_check_arguments(p, fmus_required: bool = True):
    p.add_argument("fmus", nargs="+" if fmus_required else "*", metavar="FMU", help="FMU files (FMI 2.0 or 3.0)")
    p.add_argument("--reference", metavar="PATH",
                   help="a reference result (<model>_ref.csv with _in.csv and _ref.opt, or <model>_out.csv), or a "
                        "folder holding one (default: the FMU's folder, then the FMU itself)")
    p.add_argument("--tolerance", type=float, metavar="REL",
                   help="compare Reals with the reference within this relative tolerance instead of the FMI "
                        "cross-check band (for references made by the same code as the FMU)")
    p.add_argument("--strict", action="store_true",
                   help="also call functions in a wrong state (undefined behaviour), each in its own process, "
                        "and fail on warnings")
    p.add_argument("--format", choices=("text", "json"), default="text", help="output format (default text)")


def check_fmus(targets: list[tuple[Path, Path | None]], strict: bool = False, tolerance: float | None = None,
               output: str = "text") -> int:
    """Check each (FMU, reference or None); print the findings; the exit status: 1 when there is an error
    (with ``strict``, also a warning)."""
    from .compliance import as_json, as_text, check_fmu, exit_status

    for _, reference in targets:   # a reference asked for and not there is a typo, not "no reference"
        if reference is not None and not reference.exists():
            raise OrchestratorError(f"{reference}: no such reference file or folder (--reference)")
    results = {}
    for fmu, reference in targets:
        findings = check_fmu(fmu, reference, strict=strict, tolerance=tolerance)
        results[str(fmu)] = findings
        if output == "text":
            for line in as_text(str(fmu), findings):
                print(line)
    failing = [fmu for fmu, findings in results.items() if exit_status(findings, strict)]
    if output == "json":
        print(as_json(results))
    else:
        print(f"{len(targets)} FMU(s) checked, {len(failing)} failing" + (" (warnings count)" if strict else ""))
    return EXIT_FAILED if failing else 0


def _cmd_check(args) -> int:
    missing = [f for f in args.fmus if not Path(f).is_file()]
    if missing:
        raise OrchestratorError(f"{missing[0]}: no such FMU file" if not Path(missing[0]).exists() else
                                f"{missing[0]}: a folder, not an FMU file")
    return check_fmus([(Path(f), Path(args.reference) if args.reference else None) for f in args.fmus],
                      args.strict, args.tolerance, args.format)


# -- simulate -------------------------------------------------------------------------------

def _simulate_arguments(p):
    p.add_argument("fmu", metavar="FMU", help="the .fmu file")
    p.add_argument("--stop-time", type=float, help="stop time, s (default: the FMU's default experiment)")
    p.add_argument("--step", type=float, help="communication step, s (default: the FMU's default experiment)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a start value (repeatable)")
    p.add_argument("--input", metavar="CSV", help="input signals, a cross-check CSV file")
    p.add_argument("--out", metavar="CSV", help="result file (default out/<FMU>.csv)")


def _cmd_simulate(args) -> int:
    try:
        inputs = read_csv(args.input) if args.input else None
    except ValueError as e:
        raise OrchestratorError(f"--input: {e}") from None
    out = Path(args.out) if args.out else Path("out") / f"{Path(args.fmu).stem}.csv"
    if out.is_dir():
        raise OrchestratorError(f"--out {out}: is a folder; give the result file's name")
    output_folder(out.parent)
    run = SingleRun(stop_time=args.stop_time, step=args.step, start_values=parse_assignments(args.set), inputs=inputs)
    notes = []
    result = simulate_single(args.fmu, run, out, notes)
    for note in notes:
        print(f"orchestrator: note: {note}", file=sys.stderr)
    print(f"{len(result) - 1} steps to t = {result['time'][-1]:g} s: {out}")
    return 0


# -- flatten ---------------------------------------------------------------------------------

def _flatten_arguments(p):
    p.add_argument("ssp", metavar="SSP", help=".ssd or .ssp file")
    p.add_argument("--out", required=True, metavar="FILE.ssd", help="the flat SSD to write")
    p.add_argument("--strict", action="store_true", help=STRICT_HELP)


def _cmd_flatten(args) -> int:
    from .ssp_writer import write_flat_ssd

    with read_system(args.ssp) as system:
        if system.archive is not None:
            raise OrchestratorError(f"{args.ssp}: flatten an .ssd (the flat SSD refers to the FMUs where they are)")
        notes = []
        path = write_flat_ssd(system, args.out, args.strict, notes)
    print_warnings([("", note) for note in notes])
    print(path)
    return 0


# -- sweep ----------------------------------------------------------------------------------

def _worker_count_argument(text: str) -> int:
    try:
        count = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
    if count < 1:
        raise argparse.ArgumentTypeError(f"{count}: a sweep needs at least one worker")
    return count


def add_parallel_arguments(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_worker_count_argument, metavar="N",
                       help="local worker processes (default: one per core)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="address of a Dask distributed scheduler")
    p.add_argument("--out", default="out", help="output folder for the store and the CSV (default out)")


def add_sweep_arguments(p: argparse.ArgumentParser, seed_variable: str | None = None,
                        metrics: str | None = None) -> None:
    p.add_argument("ssp", metavar="SSP", help=".ssd or .ssp file")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=v1,v2,...", help="repeatable")
    p.add_argument("--seeds", type=int, default=0, help="seeds 1..N per grid point")
    p.add_argument("--seed-variable", default=seed_variable, metavar="NAME",
                   help="the Integer variable the seeds go to" + (f" (default {seed_variable})" if seed_variable else ""))
    p.add_argument("--stat", action="append", default=[], metavar="NAME",
                   help="also report min, max, mean and RMS of this variable (repeatable)")
    p.add_argument("--metrics", default=metrics, metavar="MODULE:FUNCTION",
                   help="a function of the recorded result returning a dict of metrics per run; the result holds "
                        "every output, or only what the function names in an attribute 'variables'"
                        + (f" (default {metrics})" if metrics else ""))
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a value for every run (repeatable)")
    add_time_arguments(p)
    p.add_argument("--strict", action="store_true", help=STRICT_HELP)
    add_parallel_arguments(p)


def sweep_spec(args: argparse.Namespace, values: dict[str, str] | None = None):
    """The SweepSpec of ``sweep``'s arguments; ``values`` go before those of ``--set``."""
    from .sweep import SweepSpec

    fixed = dict(values or {})
    fixed.update(parse_assignments(args.set))
    if args.seeds < 0:
        raise OrchestratorError(f"--seeds {args.seeds}: must not be negative")
    if args.seeds and not args.seed_variable:
        raise OrchestratorError("--seeds needs --seed-variable (the Integer variable the seeds go to)")
    return SweepSpec(ssp=str(Path(args.ssp).resolve()), grid=parse_grid(args.grid), seeds=args.seeds,
                     seed_variable=args.seed_variable, stats=tuple(args.stat), metrics=args.metrics,
                     stop_time=args.stop_time, step=args.step, fixed=tuple(fixed.items()), strict=args.strict)


def run_sweep_command(spec, out_dir: Path, args) -> tuple[list[dict], bool]:
    """Run a sweep into ``out_dir/<system>.sweep.sqlite`` and its CSV; print a summary; (its rows, whether
    every run finished)."""
    from .sweep import SweepStore, run_sweep

    stem = result_name(Path(spec.ssp).stem, "sweep")
    store = SweepStore(out_dir / f"{stem}.sweep.sqlite")
    try:
        summary = run_sweep(spec, store, workers=args.workers, scheduler=args.scheduler)
        csv = store.export_csv(out_dir / f"{stem}.sweep.csv", summary.order)
        rows = store.rows(summary.order)
    finally:
        store.close()
    print(f"{stem}: {summary.total} runs, {summary.reused} reused from the store, {summary.ok} ran, "
          f"{summary.failed} failed, {summary.lost} lost in {summary.wall:.1f} s: {csv}")
    for error in summary.errors[:5]:
        print(f"  not done: {error}")
    return rows, summary.complete


def _cmd_sweep(args) -> int:
    _, complete = run_sweep_command(sweep_spec(args), Path(args.out), args)
    return 0 if complete else EXIT_FAILED


ENGINE_COMMANDS: tuple[Command, ...] = (
    Command("run", "run an SSP system", add_run_arguments, _cmd_run),
    Command("info", "components, connections, parameters, unconnected inputs and experiment of an SSP system",
            _info_arguments, _cmd_info),
    Command("check", "FMI 2.0 and 3.0 compliance checks of FMUs: errors, warnings and notes", add_check_arguments,
            _cmd_check),
    Command("simulate", "simulate one FMU alone with fmpy", _simulate_arguments, _cmd_simulate),
    Command("flatten", "write a system as one level (FMUs, FMU-to-FMU connections, start values) for tools that "
                       "read no more", _flatten_arguments, _cmd_flatten),
    Command("sweep", "grids of values times seeds, in parallel, into a resumable store", add_sweep_arguments,
            _cmd_sweep),
)


def engine_command(name: str) -> Command:
    """One of :data:`ENGINE_COMMANDS` by name, for an application that extends or reuses it."""
    return next(c for c in ENGINE_COMMANDS if c.name == name)


def build_parser(commands: Sequence[Command] = ENGINE_COMMANDS, prog: str = "python -m orchestrator",
                 description: str = "A generic SSP/FMI co-simulation master on fmpy") -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=description)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an internal error")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in commands:
        p = sub.add_parser(command.name, help=command.help, description=command.help)
        command.add_arguments(p)
        p.set_defaults(run=command.run)
    return parser


def _internal_error(error: BaseException, debug: bool) -> int:
    text = "".join(traceback.format_exception(error))
    if debug:
        print(text, file=sys.stderr, end="")
        print(f"orchestrator: internal error: {type(error).__name__}: {error}", file=sys.stderr)
        return EXIT_INTERNAL
    handle, log = tempfile.mkstemp(prefix="orchestrator-traceback-", suffix=".txt")
    with os.fdopen(handle, "w") as f:
        f.write(text)
    print(f"orchestrator: internal error: {type(error).__name__}: {error} (a bug, please report it; traceback in "
          f"{log}, or run with --debug)", file=sys.stderr)
    return EXIT_INTERNAL


class _Signals:
    """SIGTERM and SIGHUP are an interruption like SIGINT; a second signal while the first is being
    handled (files closed, FMUs freed, temporary folders removed) is ignored, so that cleanup finishes."""

    def __init__(self):
        self.received = None

    def __call__(self, number, frame):
        if self.received is None:
            self.received = number
            raise KeyboardInterrupt

    def install(self) -> None:
        for name in ("SIGINT", "SIGTERM", "SIGHUP"):
            if hasattr(signal, name):
                signal.signal(getattr(signal, name), self)


def main(argv: Sequence[str] | None = None, commands: Sequence[Command] = ENGINE_COMMANDS,
         prog: str = "python -m orchestrator", description: str = "A generic SSP/FMI co-simulation master on fmpy",
         user_errors: tuple[type[BaseException], ...] = (), handle_signals: bool = False) -> int:
    """Parse ``argv``, run the command, and turn what goes wrong into one line and an exit status.

    ``user_errors`` are an application's own exception types for bad input (exit 2, like
    :class:`~orchestrator.OrchestratorError`). ``handle_signals`` (the command-line entry
    points) makes SIGTERM and SIGHUP an interruption like SIGINT.
    """
    args = build_parser(commands, prog, description).parse_args(argv)
    signals = _Signals()
    if handle_signals:
        signals.install()
    try:
        return args.run(args)
    except RunFailed as e:
        print(f"orchestrator: error: {e}", file=sys.stderr)
        return EXIT_FAILED
    except (OrchestratorError, *user_errors) as e:
        print(f"orchestrator: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        name = signal.Signals(signals.received).name if signals.received else "SIGINT"
        print(f"orchestrator: interrupted ({name})", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return reader_gone()
    except Exception as e:  # a bug of ours, not bad input
        return _internal_error(e, args.debug)


def reader_gone() -> int:
    """What to do when the reader of standard output went away (``... | head``): not an error, so exit 0,
    with standard output pointed at the null device so that flushing it at exit raises nothing more."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    return 0


def exit_with(status: int) -> None:
    """End the process with ``status`` once the output is flushed, without unloading the FMUs' libraries.

    Some FMU libraries crash when the process tears down (pythonfmu 0.7.0's destructor
    writes to memory its own static destructors already freed: glibc then aborts with
    "corrupted double-linked list" after everything was done and written). Results and
    messages are out by then, so the status is the command's, not the library's.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


if __name__ == "__main__":
    exit_with(main(handle_signals=True))
