"""The closed loop of Fig. 1: its wiring, its scenarios, and a plain Python loop over it.

:data:`CONNECTIONS` is the wiring of the components of :data:`truckapp.components.COMPONENTS`,
the one the SSP systems in ``ssp_models/`` are written from. :data:`SCENARIOS` are the
paper's runs (day and night, assistant on and off). :func:`simulate_system` is the
reference the co-simulation is checked against: the same core models stepped at T0, every
input of a communication point taken from the outputs of that same point (the components
are evaluated in :data:`EVALUATION_ORDER`, which follows from the models' feedthrough:
sources first), then all models stepped with those inputs held over the step.
"""
from __future__ import annotations

import dataclasses
import operator
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from orchestrator.algorithm import topological_order
from truckassist.controller import ControllerParameters
from truckassist.driver import DriverParameters
from truckassist.inattention import InattentionParameters
from truckassist.model import DEFAULT_STEP
from truckassist.tracks import BUILTIN_TRACKS, resolve_track, track_lane_width
from truckassist.vehicle import TruckParameters

from .components import COMPONENTS, component

__all__ = ["CONNECTIONS", "EVALUATION_ORDER", "SystemConfig", "Scenario", "SCENARIOS", "PAPER_SEED",
           "track_values", "simulate_system"]

# (source component, output, destination component, input): Fig. 1
CONNECTIONS = (
    ("TruckKinematics", "x_rear", "Driver", "x_rear"),
    ("TruckKinematics", "y_rear", "Driver", "y_rear"),
    ("TruckKinematics", "theta", "Driver", "theta"),
    ("TruckKinematics", "u", "Driver", "u"),
    ("Driver", "head_yaw", "Inattention", "head_yaw"),
    ("TruckKinematics", "x_rear", "Inattention", "x_rear"),
    ("TruckKinematics", "y_rear", "Inattention", "y_rear"),
    ("TruckKinematics", "theta", "Inattention", "theta"),
    ("TruckKinematics", "u", "Inattention", "u"),
    ("TruckKinematics", "x", "AssistController", "x"),
    ("TruckKinematics", "y", "AssistController", "y"),
    ("TruckKinematics", "theta", "AssistController", "theta"),
    ("Inattention", "i_p", "AssistController", "i_p"),
    ("Driver", "u_h", "AssistController", "u_h"),
    ("Driver", "omega_h", "AssistController", "omega_h"),
    ("AssistController", "u_ref", "TruckKinematics", "u_cmd"),
    ("AssistController", "omega_ref", "TruckKinematics", "omega_cmd"),
    ("TruckKinematics", "u", "SteeringFeedback", "u"),
    ("TruckKinematics", "omega", "SteeringFeedback", "omega"),
    ("TruckKinematics", "steering_wheel_angle", "SteeringFeedback", "assisted_wheel_angle"),
    ("Inattention", "i_p", "SteeringFeedback", "i_p"),
    ("Inattention", "warning", "SteeringFeedback", "warning"),
    ("Driver", "steering_wheel_angle", "SteeringFeedback", "driver_wheel_angle"),
)



def _evaluation_order() -> tuple[str, ...]:
    """Components ordered so that every output with direct feedthrough is computed from inputs already known."""
    names = [c.name for c in COMPONENTS]
    feeds = {(names.index(src), names.index(dst)) for src, _, dst, inp in CONNECTIONS
             if any(inp in inputs for inputs in component(dst).model.feedthrough.values())}
    return tuple(names[i] for i in topological_order(len(names), feeds, names))


EVALUATION_ORDER = _evaluation_order()


class SystemConfig:
    """The parameters of every component of the closed loop, by the components' keys
    (``config.truck``, ``config.controller``, ...); defaults where none are given."""

    __slots__ = ("_by_name",)

    def __init__(self, **by_key: Any):
        keys = {c.key: c for c in COMPONENTS}
        unknown = set(by_key) - set(keys)
        if unknown:
            raise TypeError(f"SystemConfig: unknown component key(s) {', '.join(sorted(unknown))}")
        for key, params in by_key.items():
            if not isinstance(params, keys[key].model.Parameters):
                raise TypeError(f"SystemConfig: {key} must be {keys[key].model.Parameters.__name__}")
        self._by_name = {c.name: by_key.get(c.key) or c.model.Parameters() for c in COMPONENTS}

    def __getattr__(self, key: str):
        for c in COMPONENTS:
            if c.key == key:
                return self._by_name[c.name]
        raise AttributeError(key)

    def of(self, component_name: str):
        """The parameters of a component by its name in the system."""
        return self._by_name[component_name]

    def replace(self, **by_key: Any) -> "SystemConfig":
        """A copy with the parameters of some components replaced."""
        return SystemConfig(**{c.key: by_key.get(c.key, self._by_name[c.name]) for c in COMPONENTS})

    def __eq__(self, other) -> bool:
        return isinstance(other, SystemConfig) and self._by_name == other._by_name

    def __hash__(self) -> int:
        return hash(tuple(self._by_name.values()))

    def __repr__(self) -> str:
        return f"SystemConfig({', '.join(f'{c.key}={self._by_name[c.name]!r}' for c in COMPONENTS)})"


@dataclass(frozen=True)
class Scenario:
    """One run of the paper: a configuration, how long to drive, and which scene and variant it is
    (the names its parameter files are told apart by)."""

    config: SystemConfig
    stop_time: float
    step: float = DEFAULT_STEP
    description: str = ""
    scene: str = ""
    variant: str = ""


# The paper's runs use the glance schedule of seed 25: like most, its glances are short,
# but one (4.2 s at t = 85 s) is long enough to raise the warning of Fig. 15. Studies
# over many seeds are for sweeps.
PAPER_SEED = 25


def _scene(track: str, visibility: float, assist: bool) -> SystemConfig:
    # the truck starts at the start of the road at the driver's initial speed
    return SystemConfig(
        truck=TruckParameters(u0=DriverParameters().initial_speed),
        driver=DriverParameters(track=track, seed=PAPER_SEED),
        inattention=InattentionParameters(track=track, visibility=visibility),
        controller=ControllerParameters(track=track, assist_enabled=assist),
    )


SCENARIOS = {
    "day_assisted": Scenario(_scene("day", 150.0, True), 120.0, description="Day scene, assistant on (Fig. 10b)",
                             scene="day", variant="assisted"),
    "day_unassisted": Scenario(_scene("day", 150.0, False), 120.0, description="Day scene, assistant off (Fig. 10a)",
                               scene="day", variant="unassisted"),
    "night_assisted": Scenario(_scene("night", 60.0, True), 100.0, description="Night scene, assistant on",
                               scene="night", variant="assisted"),
}


def track_values(track: str) -> dict[str, str]:
    """The ``Component.variable`` values that put the closed loop on another road.

    Every component that reads the path gets ``track`` (a file as an absolute path, so
    that workers elsewhere find it too) and, on an OpenDRIVE road, ``lane_width`` (the
    narrowest width of its lane), and the truck starts with its rear axle on the road's
    first point, heading along it, as on the built-in roads.

    Raises
    ------
    InputError
        When ``track`` is neither a built-in track nor a readable CSV or OpenDRIVE file.
    """
    path = resolve_track(track)
    spec = track if track in BUILTIN_TRACKS else os.path.abspath(track)
    lane_width = track_lane_width(track)
    start = path.point_at(0.0)
    values = {}
    for c in COMPONENTS:
        fields = {f.name for f in dataclasses.fields(c.model.Parameters)}
        if "track" in fields:
            values[f"{c.name}.track"] = spec
        if "lane_width" in fields and lane_width is not None:
            values[f"{c.name}.lane_width"] = repr(lane_width)
    values.update({"TruckKinematics.x0": repr(start.x), "TruckKinematics.y0": repr(start.y),
                   "TruckKinematics.theta0": repr(start.heading)})
    return values


def _columns(prefix: str, outputs_type: type) -> list[tuple[str, str]]:
    kinds = {bool: "?", int: "i8"}
    return [(f"{prefix}.{f.name}", kinds.get(type(f.default), "f8")) for f in dataclasses.fields(outputs_type)]


def simulate_system(config: SystemConfig, stop_time: float, step: float, start_time: float = 0.0,
                    forced: dict[str, float] | None = None) -> np.ndarray:
    """Run the closed loop from ``start_time`` to ``stop_time`` at macro step ``step``.

    ``forced`` maps ``Component.input`` to a constant that replaces its connection (as an
    unconnected input at a start value in the co-simulation).

    Returns
    -------
    numpy structured array
        Column ``time`` and ``<Component>.<output>`` for every output of every
        component, one row per communication point, t = start_time + k * step.
    """
    models = {name: component(name).model(config.of(name)) for name in EVALUATION_ORDER}
    states = {name: m.initial_state() for name, m in models.items()}
    forced = forced or {}
    inbound = {name: [(src, out, inp) for src, out, dst, inp in CONNECTIONS
                      if dst == name and f"{dst}.{inp}" not in forced] for name in models}
    constants = {name: {k.split(".", 1)[1]: v for k, v in forced.items() if k.split(".", 1)[0] == name}
                 for name in models}
    n_steps = int(round((stop_time - start_time) / step))
    dtype = [("time", "f8")] + [c for name, m in models.items() for c in _columns(name, m.Outputs)]
    values_of = {name: operator.attrgetter(*(f.name for f in dataclasses.fields(m.Outputs))) for name, m in models.items()}
    rows = []

    def inputs_of(name, outputs):
        return models[name].Inputs(**{inp: getattr(outputs[src], out) for src, out, inp in inbound[name]},
                                   **constants[name])

    for k in range(n_steps + 1):
        t = start_time + k * step
        outputs = {}
        for name in EVALUATION_ORDER:  # sources of feedthrough come first
            if models[name].feedthrough:
                outputs[name] = models[name].outputs(states[name], inputs_of(name, outputs))
            else:
                outputs[name] = models[name].outputs(states[name], None)
        rows.append((t,) + sum((values_of[name](out) for name, out in outputs.items()), ()))
        if k == n_steps:
            break
        t_next = start_time + (k + 1) * step
        for name, m in models.items():
            states[name] = m.step(states[name], inputs_of(name, outputs), t, t_next - t)
    result = np.array(rows, dtype=dtype)
    return result
