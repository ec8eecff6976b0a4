"""Steering-wheel force feedback (eq. 11) scaled for a real force-feedback wheel.

    M_v = M_r / (rd eta),   M_r = F r_w,   F = m_T u^2 kappa = m_T u omega      (eq. 11)

The paper writes F = m_T v_ref / Upsilon, which is not a force (kg m/s divided by a
curvature); the lateral force of a truck of mass m_T in a turn of curvature kappa at
speed u is m_T u^2 kappa, which we use. With a loaded truck that torque is hundreds
to thousands of N m, while a force-feedback wheel gives a few (Logitech G920: about
2.2 N m), so the device torque is the physical one scaled to the device (full scale
at a chosen lateral acceleration) and saturated, opposing the turn like an aligning
torque. A guidance torque pulls the wheel toward the assisted wheel angle, with a
gain that grows with i_p, and the haptic warning is a vibration intensity.
"""
from __future__ import annotations


from .model import Model, clamp, quantity, record
from .vehicle import steering_ratio_field

__all__ = ["FeedbackParameters", "SteeringFeedback", "steering_wheel_torque"]


def steering_wheel_torque(mass: float, speed: float, yaw_rate: float, wheel_radius: float,
                          steering_ratio: float, efficiency: float) -> float:
    """Eq. 11 with the lateral force m u omega: the torque at the steering wheel, N m."""
    lateral_force = mass * speed * yaw_rate
    return lateral_force * wheel_radius / (steering_ratio * efficiency)


@record
class FeedbackParameters:
    mass: float = quantity(40000.0, "kg", "Mass m_T of truck and load (EU 96/53/EC maximum)", low=0.0, low_open=True)
    wheel_radius: float = quantity(0.506, "m", "Wheel radius r_w (315/70 R22.5)", low=0.0, low_open=True)
    steering_ratio: float = steering_ratio_field()
    efficiency: float = quantity(0.85, "1", "Efficiency eta of the steering", low=0.0, high=1.0, low_open=True)
    device_max_torque: float = quantity(2.2, "N.m", "Largest torque of the wheel device (Logitech G920)", low=0.0, low_open=True)
    full_scale_lateral_acceleration: float = quantity(2.5, "m/s2", "Lateral acceleration at which the aligning torque reaches the device maximum", low=0.0, low_open=True)
    guidance_gain: float = quantity(1.5, "N.m/rad", "Guidance torque per rad of steering-wheel angle error at i_p = 1", low=0.0)
    vibration_level: float = quantity(1.0, "1", "Vibration intensity while the warning is raised", low=0.0, high=1.0)


@record
class FeedbackInputs:
    u: float = quantity(0.0, "m/s", "Speed of the truck")
    omega: float = quantity(0.0, "rad/s", "Yaw rate of the truck")
    i_p: float = quantity(0.0, "1", "Inattention index")
    warning: bool = quantity(False, None, "Distraction warning")
    assisted_wheel_angle: float = quantity(0.0, "rad", "Steering-wheel angle of the executed command v_ref")
    driver_wheel_angle: float = quantity(0.0, "rad", "Steering-wheel angle the driver holds")


@record
class FeedbackState:
    pass


@record
class FeedbackOutputs:
    torque_wheel: float = quantity(0.0, "N.m", "M_r: torque at the steered wheels (eq. 11)")
    torque_steering: float = quantity(0.0, "N.m", "M_v: physical torque at the steering wheel (eq. 11)")
    torque_aligning_device: float = quantity(0.0, "N.m", "Aligning torque scaled to the device")
    torque_guidance: float = quantity(0.0, "N.m", "Torque toward the assisted wheel angle")
    torque_device: float = quantity(0.0, "N.m", "Torque command of the device, saturated")
    vibration: float = quantity(0.0, "1", "Vibration intensity of the haptic warning")


class SteeringFeedback(Model):
    """Eq. 11 and the torques and vibration sent to the steering-wheel device."""

    Parameters = FeedbackParameters
    Inputs = FeedbackInputs
    Outputs = FeedbackOutputs
    State = FeedbackState
    feedthrough = {
        "torque_wheel": ("u", "omega"), "torque_steering": ("u", "omega"), "torque_aligning_device": ("u", "omega"),
        "torque_guidance": ("i_p", "assisted_wheel_angle", "driver_wheel_angle"),
        "torque_device": ("u", "omega", "i_p", "assisted_wheel_angle", "driver_wheel_angle"),
        "vibration": ("warning",),
    }

    def initial_state(self) -> FeedbackState:
        return FeedbackState()

    def outputs(self, state: FeedbackState, inputs: FeedbackInputs) -> FeedbackOutputs:
        p = self.params
        m_v = steering_wheel_torque(p.mass, inputs.u, inputs.omega, p.wheel_radius, p.steering_ratio, p.efficiency)
        m_r = m_v * p.steering_ratio * p.efficiency
        full_scale = steering_wheel_torque(p.mass, 1.0, p.full_scale_lateral_acceleration, p.wheel_radius,
                                           p.steering_ratio, p.efficiency)
        aligning = -p.device_max_torque * clamp(m_v / full_scale, -1.0, 1.0)
        guidance = p.guidance_gain * clamp(inputs.i_p, 0.0, 1.0) * (inputs.assisted_wheel_angle - inputs.driver_wheel_angle)
        device = clamp(aligning + guidance, -p.device_max_torque, p.device_max_torque)
        vibration = p.vibration_level if inputs.warning else 0.0
        return FeedbackOutputs(m_r, m_v, aligning, guidance, device, vibration)

    def step(self, state: FeedbackState, inputs: FeedbackInputs, t: float, dt: float) -> FeedbackState:
        return state
