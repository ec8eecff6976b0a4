"""Reference results of the FMUs, computed from the core models (not from the FMUs).

Each FMU folder keeps, in the FMI cross-check layout,

- ``<Model>_in.csv``   the input signals,
- ``<Model>_ref.csv``  the reference outputs,
- ``<Model>_ref.opt``  start time, stop time, step size and tolerance,

all made here by :func:`core_reference`: the core model stepped the way
``fmpy.simulate_fmu`` steps an FMU (t_k = k * step; inputs at t_k: Reals
interpolated linearly, Booleans held; a step of t_k+1 - t_k; outputs recorded at
t_k+1 before the inputs change).

Run ``python -m truckapp.reference`` to write them again after the core changed; a test
fails while they are out of date. The experiments themselves (stop time, input signals,
outputs kept) are part of each component's entry in :mod:`truckapp.components`.
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from orchestrator.results import write_csv, write_options
from truckassist.model import DEFAULT_STEP

from .build import folder_of
from .components import COMPONENTS, component

__all__ = ["reference_files", "core_reference", "input_signals", "write_reference", "STEP"]

STEP = DEFAULT_STEP


def reference_files(model: str) -> tuple[Path, Path, Path]:
    """Paths of ``<Model>_in.csv``, ``<Model>_ref.csv`` and ``<Model>_ref.opt``."""
    folder = folder_of(model)
    return folder / f"{model}_in.csv", folder / f"{model}_ref.csv", folder / f"{model}_ref.opt"


def input_signals(model: str) -> np.ndarray:
    """The input signals of a model's reference, as a structured array sampled every STEP."""
    reference = component(model).reference
    t = np.arange(int(round(reference.stop_time / STEP)) + 1) * STEP
    signals = reference.inputs(t)
    out = np.zeros(len(t), dtype=[("time", "f8")] + [(n, "f8") for n in signals])
    out["time"] = t
    for name, values in signals.items():
        out[name] = values
    return out


def _input_at(signals: np.ndarray, name: str, time: float, discrete: bool):
    t = signals["time"]
    if discrete:  # held from the last sample at or before ``time``
        return signals[name][max(int(np.searchsorted(t, time, side="right")) - 1, 0)]
    return float(np.interp(time, t, signals[name]))


def core_reference(model: str, signals: np.ndarray | None = None, stop_time: float | None = None,
                   step: float = STEP, params=None) -> np.ndarray:
    """Run the core model of an FMU as ``fmpy.simulate_fmu`` runs the FMU (with other ``params``
    than the defaults if given).

    Returns every output, one row per communication point.
    """
    cls = component(model).model
    signals = input_signals(model) if signals is None else signals
    stop_time = component(model).reference.stop_time if stop_time is None else stop_time
    core = cls(params)
    kinds = {f.name: type(f.default) for f in dataclasses.fields(cls.Inputs)}

    def inputs_at(time):
        values = {}
        for name, kind in kinds.items():
            if name in signals.dtype.names:
                v = _input_at(signals, name, time, kind is not float)
                values[name] = kind(v)
        return cls.Inputs(**values)

    fields = dataclasses.fields(cls.Outputs)
    n = int(round(stop_time / step))
    result = np.zeros(n + 1, dtype=[("time", "f8")] + [(f.name, "f8") for f in fields])
    state, inputs = core.initial_state(), inputs_at(0.0)
    for k in range(n + 1):
        t = k * step
        out = core.outputs(state, inputs)
        result[k] = (t, *(float(getattr(out, f.name)) for f in fields))
        if k < n:
            inputs = inputs_at(t)
            state = core.step(state, inputs, t, (k + 1) * step - t)
    return result


def write_reference(model: str) -> None:
    """Write the three reference files of a model."""
    reference = component(model).reference
    in_csv, ref_csv, opt = reference_files(model)
    signals = input_signals(model)
    write_csv(in_csv, signals)
    write_csv(ref_csv, core_reference(model, signals), ["time", *reference.outputs])
    write_options(opt, 0.0, reference.stop_time, STEP)


def main(argv=None) -> int:
    for model in (argv if argv else [c.name for c in COMPONENTS]):
        write_reference(model)
        print(*reference_files(model), sep="\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
