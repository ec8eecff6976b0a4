"""The closed loop of Fig. 1 as a plain Python loop over the core models.

This is the reference the co-simulation is checked against: the same five models,
wired as the SSP system wires the FMUs, stepped at T0 with every input of a
communication point taken from the outputs of that same point (the outputs that
react to inputs at once are evaluated in the order of their dependencies: truck
and driver, then inattention, then controller and feedback), then all models
stepped with those inputs held.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .controller import AssistController, ControllerInputs, ControllerParameters
from .driver import Driver, DriverInputs, DriverParameters
from .feedback import FeedbackInputs, FeedbackParameters, SteeringFeedback
from .inattention import InattentionInputs, InattentionMonitor, InattentionParameters
from .vehicle import Truck, TruckInputs, TruckParameters

__all__ = ["SystemConfig", "simulate_system", "COMPONENTS"]

# component name in the SSP system -> model class
COMPONENTS = {
    "Driver": Driver,
    "Inattention": InattentionMonitor,
    "AssistController": AssistController,
    "SteeringFeedback": SteeringFeedback,
    "TruckKinematics": Truck,
}


@dataclass(frozen=True)
class SystemConfig:
    """Parameters of the five components of the closed loop."""

    truck: TruckParameters = field(default_factory=TruckParameters)
    driver: DriverParameters = field(default_factory=DriverParameters)
    inattention: InattentionParameters = field(default_factory=InattentionParameters)
    controller: ControllerParameters = field(default_factory=ControllerParameters)
    feedback: FeedbackParameters = field(default_factory=FeedbackParameters)


def _columns(prefix: str, outputs_type: type) -> list[tuple[str, str]]:
    kinds = {bool: "?", int: "i8"}
    return [(f"{prefix}.{f.name}", kinds.get(type(f.default), "f8")) for f in dataclasses.fields(outputs_type)]


def simulate_system(config: SystemConfig, stop_time: float, step: float, start_time: float = 0.0) -> np.ndarray:
    """Run the closed loop from ``start_time`` to ``stop_time`` at macro step ``step``.

    Returns
    -------
    numpy structured array
        Column ``time`` and ``<Component>.<output>`` for every output of every
        component, one row per communication point (t = start_time + k * step).
    """
    truck, driver = Truck(config.truck), Driver(config.driver)
    inattention, controller = InattentionMonitor(config.inattention), AssistController(config.controller)
    feedback = SteeringFeedback(config.feedback)
    models = {"Driver": driver, "Inattention": inattention, "AssistController": controller,
              "SteeringFeedback": feedback, "TruckKinematics": truck}
    states = {name: m.initial_state() for name, m in models.items()}
    n_steps = int(round((stop_time - start_time) / step))
    dtype = [("time", "f8")] + [c for name, m in models.items() for c in _columns(name, m.Outputs)]
    result = np.zeros(n_steps + 1, dtype=dtype)

    for k in range(n_steps + 1):
        t = start_time + k * step
        o_truck = truck.outputs(states["TruckKinematics"])
        o_driver = driver.outputs(states["Driver"])
        inputs = {"Driver": DriverInputs(o_truck.x_rear, o_truck.y_rear, o_truck.theta, o_truck.u)}
        inputs["Inattention"] = InattentionInputs(o_driver.head_yaw, o_truck.x_rear, o_truck.y_rear, o_truck.theta, o_truck.u)
        o_inattention = inattention.outputs(states["Inattention"], inputs["Inattention"])
        inputs["AssistController"] = ControllerInputs(o_truck.x, o_truck.y, o_truck.theta, o_inattention.i_p,
                                                      o_driver.u_h, o_driver.omega_h)
        o_controller = controller.outputs(states["AssistController"], inputs["AssistController"])
        inputs["TruckKinematics"] = TruckInputs(o_controller.u_ref, o_controller.omega_ref)
        inputs["SteeringFeedback"] = FeedbackInputs(o_truck.u, o_truck.omega, o_inattention.i_p, o_inattention.warning,
                                                    o_truck.steering_wheel_angle, o_driver.steering_wheel_angle)
        o_feedback = feedback.outputs(states["SteeringFeedback"], inputs["SteeringFeedback"])

        row = result[k]
        row["time"] = t
        for name, out in (("Driver", o_driver), ("Inattention", o_inattention), ("AssistController", o_controller),
                          ("SteeringFeedback", o_feedback), ("TruckKinematics", o_truck)):
            for f in dataclasses.fields(out):
                row[f"{name}.{f.name}"] = getattr(out, f.name)
        if k == n_steps:
            break
        for name, m in models.items():
            states[name] = m.step(states[name], inputs[name], t, step)
    return result
