"""The ``orchestrator`` command.

    orchestrator build [--force] [--out DIR] [MODEL ...]
    orchestrator simulate FMU [--stop-time T] [--step T0] [--set NAME=VALUE]... [--input CSV] [--out CSV]
    orchestrator main [--out DIR]

``main`` is the project's main job: build the five FMUs, simulate each alone with
fmpy on its reference inputs, and compare it with the core and with its reference
result. This module is the only one that wires the generic master to the truck
project (the FMU build and the reference results).

Bad input ends with one line ``orchestrator: error: ...`` and exit status 2.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from . import OrchestratorError
from .crosscheck import compare_to_reference
from .results import read_csv, write_csv
from .single import SingleRun, parse_assignments, simulate_single

EXIT_USAGE = 2
EXIT_FAILED = 1


def _cmd_build(args) -> int:
    from fmus.build import build_fmus

    for path in build_fmus(args.models or None, Path(args.out), args.force).values():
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


def _cmd_main(args) -> int:
    from fmus.build import FMUS, build_fmus
    from fmus.reference import REFERENCES, STEP, core_reference, reference_files

    fmus = build_fmus()
    out_dir = Path(args.out) / "fmus"
    print(f"{'FMU':<18}{'steps':>7}{'wall s':>9}{'max |FMU-core|':>16}  cross-check vs reference result")
    failed = 0
    for model in FMUS:
        in_csv, ref_csv, _ = reference_files(model)
        inputs = read_csv(in_csv)
        started = time.perf_counter()
        result = simulate_single(fmus[model], SingleRun(stop_time=REFERENCES[model][0], step=STEP, inputs=inputs))
        wall = time.perf_counter() - started
        write_csv(out_dir / f"{model}.csv", result)
        core = core_reference(model, inputs)
        diff = max(float(np.max(np.abs(result[n].astype(float) - core[n]))) for n in core.dtype.names)
        problems = compare_to_reference(result, read_csv(ref_csv))
        failed += bool(problems) or diff > 1e-9
        verdict = "pass" if not problems else "FAIL: " + "; ".join(problems)
        print(f"{model:<18}{len(result) - 1:>7}{wall:>9.2f}{diff:>16.2e}  {verdict}")
    print(f"results in {out_dir}/")
    return EXIT_FAILED if failed else 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="orchestrator", description="FMI co-simulation of the inattention-aware truck assistant")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("build", help="build the project's FMUs into build/fmus (only those whose sources changed)")
    p.add_argument("models", nargs="*", metavar="MODEL", help="models to build (default: all five)")
    p.add_argument("--out", default="build/fmus", help="output folder (default build/fmus)")
    p.add_argument("--force", action="store_true", help="rebuild even when up to date")
    p.set_defaults(run=_cmd_build)

    p = sub.add_parser("simulate", help="simulate one FMU alone with fmpy")
    p.add_argument("fmu", metavar="FMU", help="the .fmu file")
    p.add_argument("--stop-time", type=float, help="stop time, s (default: the FMU's default experiment)")
    p.add_argument("--step", type=float, help="communication step T0, s (default: the FMU's default experiment)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a start value (repeatable)")
    p.add_argument("--input", metavar="CSV", help="input signals, a cross-check CSV file")
    p.add_argument("--out", metavar="CSV", help="result file (default out/<FMU>.csv)")
    p.set_defaults(run=_cmd_simulate)

    p = sub.add_parser("main", help="the main job: build the FMUs and check each against the core")
    p.add_argument("--out", default="out", help="output folder (default out)")
    p.set_defaults(run=_cmd_main)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (OrchestratorError, ValueError, RuntimeError) as e:
        print(f"orchestrator: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("orchestrator: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
