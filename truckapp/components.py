"""The registry of the closed loop's components: each FMU once, with everything that belongs to it.

One :class:`ComponentSpec` per component says

- ``name``: the component's name in the SSP systems, and the FMU's model name and file;
- ``model``: the core model (``truckassist``) the FMU wraps;
- ``folder``: ``fmus/<folder>/`` holds the FMU script ``<folder>_fmu.py``, its README and its
  reference files;
- ``key``: a short name, the :class:`~truckapp.system.SystemConfig` attribute and the stem of
  its parameter files;
- ``reference``: how its reference result is made (stop time, input signals, outputs kept).

The build list (:mod:`truckapp.build`), the SSP writer (:mod:`truckapp.systems`), the
reference writer (:mod:`truckapp.reference`), the README tables (:mod:`truckapp.docs`),
``SystemConfig`` and the plain loop's evaluation order (:mod:`truckapp.system`) all derive
from :data:`COMPONENTS`. Adding a component is one entry here, its core model, its FMU folder
and its connections in :data:`truckapp.system.CONNECTIONS` (README, "Development").
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable

import numpy as np

from truckassist.controller import AssistController
from truckassist.driver import Driver
from truckassist.feedback import SteeringFeedback
from truckassist.inattention import InattentionMonitor
from truckassist.model import Model
from truckassist.path import beside
from truckassist.tracks import resolve_track
from truckassist.vehicle import Truck, TruckParameters, point_ahead

__all__ = ["Reference", "ComponentSpec", "COMPONENTS", "component", "shared_parameters"]


@dataclass(frozen=True)
class Reference:
    """A component's reference experiment: stop time, input signals of time, outputs kept."""

    stop_time: float
    inputs: Callable[[np.ndarray], dict[str, np.ndarray]]
    outputs: tuple[str, ...]


@dataclass(frozen=True)
class ComponentSpec:
    name: str
    model: type[Model]
    folder: str
    key: str
    reference: Reference

    @property
    def script_name(self) -> str:
        return f"{self.folder}_fmu.py"


# -- the input signals of the reference experiments ---------------------------------------

def _along_path(t: np.ndarray, speed: float, lateral=None, yaw_offset=None):
    """Rear-axle pose of a truck driving along the day track at ``speed``."""
    x, y, heading, _ = resolve_track("day").sample(speed * t)
    if lateral is not None:
        x, y = beside(x, y, heading, lateral)
    if yaw_offset is not None:
        heading = heading + yaw_offset
    return x, y, heading


def _truck_inputs(t):
    u = np.minimum(3.0 * t, 15.0)
    omega = 0.25 * np.sin(0.5 * t)  # beyond the lock at low speed, within it at 15 m/s
    return {"u_cmd": u, "omega_cmd": omega}


def _controller_inputs(t):
    x_rear, y_rear, theta = _along_path(t, 18.0, lateral=0.5 * np.sin(0.4 * t), yaw_offset=0.02 * np.sin(0.3 * t))
    x, y = point_ahead(x_rear, y_rear, theta, TruckParameters().a)
    return {"x": x, "y": y, "theta": theta, "i_p": 0.5 + 0.5 * np.sin(0.7 * t), "u_h": np.full_like(t, 20.0),
            "omega_h": 0.01 * np.cos(0.2 * t)}


def _inattention_inputs(t):
    x, y, theta = _along_path(t, 20.0)
    # on the road, a 5 s glance to the right (raises the warning at 20 m/s), then a sweep
    yaw = np.where(t < 4.0, 0.0, np.where(t < 9.0, 1.0, 1.2 * np.sin(0.8 * (t - 9.0))))
    return {"head_yaw": yaw, "x_rear": x, "y_rear": y, "theta": theta, "u": np.full_like(t, 20.0)}


def _feedback_inputs(t):
    return {"u": np.minimum(2.0 * t, 20.0), "omega": 0.1 * np.sin(0.5 * t), "i_p": t / t[-1],
            "warning": (t > 3.01) & (t < 6.01), "assisted_wheel_angle": 0.5 * np.sin(0.4 * t),
            "driver_wheel_angle": 0.3 * np.sin(0.6 * t)}


def _driver_inputs(t):
    x, y, theta = _along_path(t, 20.0)
    return {"x_rear": x, "y_rear": y, "theta": theta, "u": np.full_like(t, 20.0)}


COMPONENTS: tuple[ComponentSpec, ...] = (
    ComponentSpec("Driver", Driver, "driver", "driver", Reference(
        20.0, _driver_inputs, ("u_h", "omega_h", "steering_wheel_angle", "head_yaw", "eyes_on_road"))),
    ComponentSpec("Inattention", InattentionMonitor, "inattention", "inattention", Reference(
        20.0, _inattention_inputs, ("i_p", "area", "area_max", "attentive_yaw", "eyes_off_road_time", "warning"))),
    ComponentSpec("AssistController", AssistController, "assist_controller", "controller", Reference(
        20.0, _controller_inputs, ("u_ref", "omega_ref", "v_d", "rho", "theta_err", "curvature", "progress",
                                   "lateral_error"))),
    ComponentSpec("SteeringFeedback", SteeringFeedback, "steering_feedback", "feedback", Reference(
        10.0, _feedback_inputs, ("torque_wheel", "torque_steering", "torque_aligning_device", "torque_guidance",
                                 "torque_device", "vibration"))),
    ComponentSpec("TruckKinematics", Truck, "truck_kinematics", "truck", Reference(
        20.0, _truck_inputs, ("x", "y", "theta", "u", "omega", "wheel_angle", "steering_wheel_angle"))),
)


def component(name: str) -> ComponentSpec:
    """The registry entry of a component by its name."""
    for spec in COMPONENTS:
        if spec.name == name:
            return spec
    raise KeyError(name)


def shared_parameters() -> dict[str, tuple[str, ...]]:
    """Parameters that several components declare (the road, the vehicle's geometry): name -> components.

    These are one fact each: the SSP systems declare them once, as parameters of the system,
    connected to every component that reads them. A name counts only where every component
    declares the same quantity (default, unit, description, range: the core's shared field
    functions); the driver's ``speed_time_constant`` (of its command) and the truck's (of its
    speed lag) are two facts.
    """
    owners: dict[str, list[str]] = {}
    declarations: dict[str, set] = {}
    for spec in COMPONENTS:
        for f in dataclasses.fields(spec.model.Parameters):
            owners.setdefault(f.name, []).append(spec.name)
            declarations.setdefault(f.name, set()).add((f.default, tuple(sorted(f.metadata.items()))))
    return {name: tuple(components) for name, components in owners.items()
            if len(components) > 1 and len(declarations[name]) == 1}
