"""Run one SSP system in OMSimulator and in the orchestrator, and print how far their results differ.

    python tools/omsimulator_compare.py SSP [--stop-time T] [--step T0] [--algorithm jacobi]

Needs OMSimulator 3.0's Python package (``from OMSimulator import SSP``) on the path; it is
not on PyPI in a form that installs here (its package downloads binaries at install time),
so the script is not part of the tests. OMSimulator 3.0's Python API reads ``.ssp``
archives: give one (``orchestrator build`` packs the project's systems as
``build/ssp/<name>.ssp``). Both runs use the same stop time and fixed macro step;
OMSimulator writes a CSV result at every step, and for every variable both record
(OMSimulator names it ``<root>.<Component>.<variable>``) the script prints the largest
absolute and relative difference at the common communication points (OMSimulator writes a row
before and one after the exchange at each; the one after is taken), largest first.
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
    from OMSimulator import SSP, Settings

    Settings.suppressPath = True
    model = SSP(str(ssp), temp_dir=str(folder / "oms_temp"))
    instance = model.instantiate()
    result = folder / "omsimulator.csv"
    instance.setResultFile(str(result))
    instance.setStopTime(stop)
    instance.setFixedStepSize(step)
    instance.initialize()
    instance.simulate()
    instance.terminate()
    instance.delete()
    data = read_csv(result)
    with read_system(ssp) as system:
        prefix = system.system.name + "."
    data.dtype.names = [n[len(prefix):] if n.startswith(prefix) else n for n in data.dtype.names]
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
    # OMSimulator writes a row before and a row after the exchange at a communication point: take the last
    t_theirs = theirs["time"]
    picked = [int(np.searchsorted(t_theirs, t + 1e-9 * max(1.0, abs(t)), side="right")) - 1 for t in ours["time"]]
    for name in common:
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
