"""Kinematics of the car-like truck (paper eq. 1-2, Fig. 5) and its actuator limits.

The point of interest ``h`` lies a distance ``a`` ahead of the rear axle:

    x_h' = u cos(theta) - a omega sin(theta)
    y_h' = u sin(theta) + a omega cos(theta)          (eq. 1),  h' = J(theta) v  (eq. 2)
    theta' = omega = u tan(delta) / L

Integration is exact for a command held over the step: the rear axle runs along an
arc of constant curvature ``kappa = tan(delta)/L``, so a constant command draws the
same circle whatever the step. With a first-order speed response the speed changes
within the step but the curvature does not, so the arc length is still known in
closed form and the integration stays exact.
"""
from __future__ import annotations

import math

import numpy as np

from .model import Model, clamp, quantity, record

__all__ = ["TruckParameters", "Truck", "jacobian", "jacobian_inverse", "advance_on_arc", "point_ahead",
           "curvature_of_wheel_angle", "wheel_angle_of_curvature", "wheelbase_field", "point_of_interest_field",
           "lock_angle_field", "steering_ratio_field", "eye_offset_field"]

# Defaults of a 4x2 tractor unit with a loaded semi-trailer:
# - wheelbase 3.70 m: Volvo FH 4x2 tractor (FH-42T), Mercedes-Benz Actros 1845 LS 4x2, both 3700 mm;
# - lock angle 30 deg and steering ratio 15:1: the paper, section 4;
# - mass 40 t: EU Directive 96/53/EC maximum for a 5-axle articulated vehicle;
# - wheel radius 0.506 m: 315/70 R22.5 tyre, (22.5 in * 25.4 + 2 * 0.70 * 315 mm) / 2;
# - width 2.55 m: EU Directive 96/53/EC maximum;
# - top speed 25 m/s = 90 km/h: EU speed limiters for N3 vehicles (Directive 92/6/EEC).


# Fields that several components declare, written once; each call makes a new field.
def wheelbase_field():
    return quantity(3.70, "m", "Wheelbase L", low=0.5, high=15.0)


def point_of_interest_field():
    return quantity(1.5, "m", "Distance a of the point of interest h ahead of the rear axle", low=0.0, high=15.0, low_open=True)


def lock_angle_field():
    return quantity(math.radians(30.0), "rad", "Road-wheel lock angle", low=0.0, high=math.radians(89.0), low_open=True)


def steering_ratio_field():
    return quantity(15.0, "1", "Steering ratio rd: steering-wheel angle per road-wheel angle", low=1.0, high=40.0)


def eye_offset_field():
    return quantity(4.0, "m", "Driver's eye ahead of the rear axle (cab-over tractor)", low=-5.0, high=20.0)


@record
class TruckParameters:
    wheelbase: float = wheelbase_field()
    a: float = point_of_interest_field()
    max_wheel_angle: float = lock_angle_field()
    steering_ratio: float = steering_ratio_field()
    max_speed: float = quantity(25.0, "m/s", "Largest speed the truck can reach", low=0.0, high=60.0, low_open=True)
    speed_time_constant: float = quantity(2.0, "s", "Time constant of the first-order speed response (0 = ideal)", low=0.0, high=60.0)
    euler: bool = quantity(False, None, "Integrate h by the Euler model of eq. 7 instead of the exact arc")
    x0: float = quantity(0.0, "m", "Initial x of the rear axle")
    y0: float = quantity(0.0, "m", "Initial y of the rear axle")
    theta0: float = quantity(0.0, "rad", "Initial heading")
    u0: float = quantity(0.0, "m/s", "Initial speed", low=0.0)


def jacobian(theta: float, a: float) -> np.ndarray:
    """J(theta) of eq. 2: maps (u, omega) to the velocity of the point h."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -a * s], [s, a * c]])


def speeds_for_velocity(theta: float, a: float, vx: float, vy: float) -> tuple[float, float]:
    """(u, omega) = J(theta)^-1 (vx, vy): the speeds that move h with velocity (vx, vy).

    J^-1 exists for every a > 0 (det J = a). Plain floats: the controller calls this every step.
    """
    c, s = math.cos(theta), math.sin(theta)
    return c * vx + s * vy, (c * vy - s * vx) / a


def jacobian_inverse(theta: float, a: float) -> np.ndarray:
    """J(theta)^-1 as a matrix: its columns are :func:`speeds_for_velocity` of the unit velocities."""
    return np.column_stack([speeds_for_velocity(theta, a, 1.0, 0.0), speeds_for_velocity(theta, a, 0.0, 1.0)])


def point_ahead(x_rear: float, y_rear: float, theta: float, distance: float) -> tuple[float, float]:
    """The point ``distance`` ahead of the rear axle along the heading: h (distance a) or the driver's eye.

    Scalars (as the models step) or arrays (for whole trajectories).
    """
    if isinstance(theta, float):
        return x_rear + distance * math.cos(theta), y_rear + distance * math.sin(theta)
    return x_rear + distance * np.cos(theta), y_rear + distance * np.sin(theta)


def curvature_of_wheel_angle(wheel_angle: float, wheelbase: float) -> float:
    """Curvature kappa = tan(delta) / L of the rear axle's path (eq. 1: omega = u kappa)."""
    return math.tan(wheel_angle) / wheelbase


def wheel_angle_of_curvature(curvature: float, wheelbase: float) -> float:
    """Road-wheel angle delta = atan(kappa L) that drives a path of curvature kappa."""
    return math.atan(curvature * wheelbase)


def advance_on_arc(x: float, y: float, theta: float, distance: float, curvature: float) -> tuple[float, float, float]:
    """Pose after driving ``distance`` along an arc of constant ``curvature``.

    The chord has length ``distance * sinc(distance*curvature/2)`` and points along the
    mean heading, which is exact and has no singularity at zero curvature.
    """
    turn = distance * curvature
    half = 0.5 * turn
    chord = distance * (math.sin(half) / half if abs(half) > 1e-9 else 1.0 - half * half / 6.0)
    mean = theta + half
    return x + chord * math.cos(mean), y + chord * math.sin(mean), theta + turn


@record
class TruckInputs:
    u_cmd: float = quantity(0.0, "m/s", "Commanded speed u of v_ref")
    omega_cmd: float = quantity(0.0, "rad/s", "Commanded yaw rate omega of v_ref")


@record
class TruckState:
    x_rear: float
    y_rear: float
    theta: float
    u: float
    curvature: float


@record
class TruckOutputs:
    x: float = quantity(0.0, "m", "x of the point of interest h")
    y: float = quantity(0.0, "m", "y of the point of interest h")
    theta: float = quantity(0.0, "rad", "Heading")
    x_rear: float = quantity(0.0, "m", "x of the rear-axle centre")
    y_rear: float = quantity(0.0, "m", "y of the rear-axle centre")
    u: float = quantity(0.0, "m/s", "Speed")
    omega: float = quantity(0.0, "rad/s", "Yaw rate")
    wheel_angle: float = quantity(0.0, "rad", "Road-wheel angle delta = atan(omega L / u)")
    steering_wheel_angle: float = quantity(0.0, "rad", "Steering-wheel angle rd * delta")


class Truck(Model):
    """The truck of eq. 1-2 with the lock angle, the speed range and a speed lag."""

    Parameters = TruckParameters
    Inputs = TruckInputs
    Outputs = TruckOutputs
    State = TruckState
    feedthrough = {}

    @property
    def max_curvature(self) -> float:
        p = self.params
        return curvature_of_wheel_angle(p.max_wheel_angle, p.wheelbase)

    def initial_state(self) -> TruckState:
        p = self.params
        return TruckState(p.x0, p.y0, p.theta0, min(p.u0, p.max_speed), 0.0)

    def command_curvature(self, u_cmd: float, omega_cmd: float, previous: float) -> float:
        """Curvature the wheels are set to for a command (u, omega), within the lock.

        A car-like truck cannot turn on the spot: at standstill the wheels keep their
        angle unless the command asks for a turn, which then sets them to the lock.
        """
        k_max = self.max_curvature
        if abs(u_cmd) > 1e-6:
            return clamp(omega_cmd / u_cmd, -k_max, k_max)
        if omega_cmd != 0.0:
            return math.copysign(k_max, omega_cmd)
        return previous

    def step(self, state: TruckState, inputs: TruckInputs, t: float, dt: float) -> TruckState:
        p = self.params
        u_cmd = clamp(inputs.u_cmd, 0.0, p.max_speed)
        curvature = self.command_curvature(u_cmd, inputs.omega_cmd, state.curvature)
        tau = p.speed_time_constant
        if tau > 0.0:
            decay = math.exp(-dt / tau)
            u_end = u_cmd + (state.u - u_cmd) * decay
            distance = u_cmd * dt + (state.u - u_cmd) * tau * (1.0 - decay)
        else:
            u_end, distance = u_cmd, u_cmd * dt
        if p.euler:
            # eq. 7: h(k) = h(k-1) + T0 J(theta) v, theta(k) = theta(k-1) + T0 omega
            u_mean = distance / dt
            omega = u_mean * curvature
            hx, hy = point_ahead(state.x_rear, state.y_rear, state.theta, p.a)
            dh = jacobian(state.theta, p.a) @ (u_mean, omega)
            theta = state.theta + dt * omega
            x_rear, y_rear = point_ahead(hx + dt * dh[0], hy + dt * dh[1], theta, -p.a)
        else:
            x_rear, y_rear, theta = advance_on_arc(state.x_rear, state.y_rear, state.theta, distance, curvature)
        return TruckState(x_rear, y_rear, theta, u_end, curvature)

    def outputs(self, state: TruckState, inputs: TruckInputs | None = None) -> TruckOutputs:
        p = self.params
        x, y = point_ahead(state.x_rear, state.y_rear, state.theta, p.a)
        wheel_angle = wheel_angle_of_curvature(state.curvature, p.wheelbase)
        return TruckOutputs(x, y, state.theta, state.x_rear, state.y_rear, state.u,
                            state.u * state.curvature, wheel_angle, p.steering_ratio * wheel_angle)
