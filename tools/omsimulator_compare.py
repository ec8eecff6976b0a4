"""Run one SSP system in OMSimulator and in the orchestrator, and print how far their results differ.

    python tools/omsimulator_compare.py SSP [--stop-time T] [--step T0] [--algorithm jacobi]

Needs OMSimulator's Python package (``from OMSimulator import OMSimulator``) in the
environment; it is not on PyPI in a form that installs here, so the script is not part of
the tests. Both runs use the same stop time and fixed macro step; OMSimulator writes a CSV
result at every step, and for every variable both record (OMSimulator names it
``<model>.<root>.<Component>.<variable>``) the script prints the largest absolute and
relative difference at the common communication points, largest first.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from orchestrator.execution import Execution, RunConfig
from orchestrator.observer import Recorder
from orchestrator.results import read_csv
from orchestrator.ssp import read_system


def omsimulator_run(ssp: Path, stop: float, step: float, folder: Path) -> np.ndarray:
    from OMSimulator import OMSimulator

    oms = OMSimulator()
    oms.setTempDirectory(str(folder / "oms_temp"))
    model, status = oms.importFile(str(ssp))
    if status != 0:
        raise SystemExit(f"OMSimulator could not import {ssp} (status {status})")
    with read_system(ssp) as system:
        root = system.system.name
    result = folder / "omsimulator.csv"
    oms.setResultFile(model, str(result), 1)
    oms.setStopTime(model, stop)
    oms.setFixedStepSize(f"{model}.{root}", step)
    for call in ("instantiate", "initialize", "simulate", "terminate"):
        status = getattr(oms, call)(model)
        if status not in (0, 1):  # ok, warning
            raise SystemExit(f"OMSimulator: {call} returned status {status}")
    oms.delete(model)
    data = read_csv(result)
    prefix = f"{model}.{root}."
    names = [n[len(prefix):] if n.startswith(prefix) else n for n in data.dtype.names]
    data.dtype.names = names
    return data


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ssp", type=Path)
    parser.add_argument("--stop-time", type=float)
    parser.add_argument("--step", type=float)
    parser.add_argument("--algorithm", default="jacobi")
    args = parser.parse_args(argv)
    recorder = Recorder()
    with read_system(args.ssp) as system:
        execution = Execution(system, RunConfig(stop_time=args.stop_time, step=args.step, algorithm=args.algorithm))
        stop, step = execution.stop_time, execution.step
        execution.run([recorder])
        execution.close()
    ours = recorder.result
    with tempfile.TemporaryDirectory() as tmp:
        theirs = omsimulator_run(args.ssp, stop, step, Path(tmp))
    common = [n for n in ours.dtype.names if n != "time" and n in theirs.dtype.names and ours[n].dtype != object]
    rows = []
    for name in common:
        t_theirs = theirs["time"]
        picked = [int(np.argmin(np.abs(t_theirs - t))) for t in ours["time"]]
        a, b = ours[name].astype(float), theirs[name].astype(float)[picked]
        diff = np.abs(a - b)
        scale = np.maximum(np.abs(a), 1e-300)
        rows.append((float(diff.max()), float((diff / scale).max()), name))
    print(f"{args.ssp}: {len(ours) - 1} steps of {step:g} s to {stop:g} s, {len(common)} variables in both")
    print("| variable | max abs difference | max relative difference |")
    print("|---|---|---|")
    for absolute, relative, name in sorted(rows, reverse=True):
        print(f"| {name} | {absolute:.3g} | {relative:.3g} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
