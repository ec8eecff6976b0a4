"""Reference results of the FMUs, computed from the core models (not from the FMUs).

Each FMU folder keeps, in the FMI cross-check layout,

- ``<Model>_in.csv``   the input signals,
- ``<Model>_ref.csv``  the reference outputs,
- ``<Model>_ref.opt``  start time, stop time, step size and tolerance,

all made here by :func:`core_reference`: the core model stepped the way
``fmpy.simulate_fmu`` steps an FMU (t_k = k * step; inputs at t_k: Reals
interpolated linearly, Booleans held; a step of t_k+1 - t_k; outputs recorded at
t_k+1 before the inputs change).

Run ``python -m fmus.reference`` to write them again after the core changed; a test
fails while they are out of date.
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from orchestrator.results import write_csv, write_options
from truckassist.system import COMPONENTS
from truckassist.tracks import resolve_track

from .build import FMUS, HERE

__all__ = ["REFERENCES", "reference_files", "core_reference", "input_signals", "write_reference"]

STEP = 0.02


def _along_path(t: np.ndarray, speed: float, lateral=None, yaw_offset=None):
    """Rear-axle pose of a truck driving along the default track at ``speed``."""
    path = resolve_track("day")
    x, y, heading, _ = path.sample(speed * t)
    if lateral is not None:
        x, y = x - np.sin(heading) * lateral, y + np.cos(heading) * lateral
    if yaw_offset is not None:
        heading = heading + yaw_offset
    return x, y, heading


def _truck(t):
    u = np.minimum(3.0 * t, 15.0)
    omega = 0.25 * np.sin(0.5 * t)  # beyond the lock at low speed, within it at 15 m/s
    return {"u_cmd": u, "omega_cmd": omega}


def _controller(t):
    x_rear, y_rear, theta = _along_path(t, 18.0, lateral=0.5 * np.sin(0.4 * t), yaw_offset=0.02 * np.sin(0.3 * t))
    a = 1.5
    return {"x": x_rear + a * np.cos(theta), "y": y_rear + a * np.sin(theta), "theta": theta,
            "i_p": 0.5 + 0.5 * np.sin(0.7 * t), "u_h": np.full_like(t, 20.0), "omega_h": 0.01 * np.cos(0.2 * t)}


def _inattention(t):
    x, y, theta = _along_path(t, 20.0)
    # on the road, a 5 s glance to the right (raises the warning at 20 m/s), then a sweep
    yaw = np.where(t < 4.0, 0.0, np.where(t < 9.0, 1.0, 1.2 * np.sin(0.8 * (t - 9.0))))
    return {"head_yaw": yaw, "x_rear": x, "y_rear": y, "theta": theta, "u": np.full_like(t, 20.0)}


def _feedback(t):
    return {"u": np.minimum(2.0 * t, 20.0), "omega": 0.1 * np.sin(0.5 * t), "i_p": t / t[-1],
            "warning": (t > 3.01) & (t < 6.01), "assisted_wheel_angle": 0.5 * np.sin(0.4 * t),
            "driver_wheel_angle": 0.3 * np.sin(0.6 * t)}


def _driver(t):
    x, y, theta = _along_path(t, 20.0)
    return {"x_rear": x, "y_rear": y, "theta": theta, "u": np.full_like(t, 20.0)}


# model -> (stop time, input signals, outputs kept in the reference)
REFERENCES = {
    "TruckKinematics": (20.0, _truck, ["x", "y", "theta", "u", "omega", "wheel_angle", "steering_wheel_angle"]),
    "AssistController": (20.0, _controller, ["u_ref", "omega_ref", "v_d", "rho", "theta_err", "curvature",
                                             "progress", "lateral_error"]),
    "Inattention": (20.0, _inattention, ["i_p", "area", "area_max", "attentive_yaw", "eyes_off_road_time", "warning"]),
    "SteeringFeedback": (10.0, _feedback, ["torque_wheel", "torque_steering", "torque_aligning_device",
                                           "torque_guidance", "torque_device", "vibration"]),
    "Driver": (20.0, _driver, ["u_h", "omega_h", "steering_wheel_angle", "head_yaw", "eyes_on_road"]),
}


def reference_files(model: str) -> tuple[Path, Path, Path]:
    """Paths of ``<Model>_in.csv``, ``<Model>_ref.csv`` and ``<Model>_ref.opt``."""
    folder = HERE / FMUS[model]
    return folder / f"{model}_in.csv", folder / f"{model}_ref.csv", folder / f"{model}_ref.opt"


def input_signals(model: str) -> np.ndarray:
    """The input signals of a model's reference, as a structured array sampled every STEP."""
    stop, make, _ = REFERENCES[model]
    t = np.arange(int(round(stop / STEP)) + 1) * STEP
    signals = make(t)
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
                   step: float = STEP) -> np.ndarray:
    """Run the core model of an FMU as ``fmpy.simulate_fmu`` runs the FMU.

    Returns every output, one row per communication point.
    """
    cls = COMPONENTS[model]
    signals = input_signals(model) if signals is None else signals
    stop_time = REFERENCES[model][0] if stop_time is None else stop_time
    core = cls()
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
    stop, _, kept = REFERENCES[model]
    in_csv, ref_csv, opt = reference_files(model)
    signals = input_signals(model)
    write_csv(in_csv, signals)
    write_csv(ref_csv, core_reference(model, signals), ["time", *kept])
    write_options(opt, 0.0, stop, STEP)


def main(argv=None) -> int:
    for model in (argv if argv else list(FMUS)):
        write_reference(model)
        print(*reference_files(model), sep="\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
