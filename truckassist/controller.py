"""Desired speed (eq. 3) and the shared control law of the assistant (eq. 8-10).

    v_d    = v_max / (1 + k1 |rho| + k2 |Upsilon|)                       (eq. 3)
             along the path tangent at h_d
    v_ref  = J(theta)^-1 (i_p v_d + W (h_d - h) / T0) + (1 - i_p) v_h      (eq. 10)
    W      = diag(w_m / (1 + |h~_m|)),  0 < w_m < 1                        (eq. 8, section g)

The assistant's share grows with the inattention index i_p and the driver's share
v_h = (u_h, omega_h) shrinks with it. When the commanded speed exceeds v_d, it is
brought down to v_d keeping the commanded curvature (Fig. 13). With the assistant
off, v_ref = v_h (Fig. 10a).

T0 is the controller's sample time, the step it is stepped with. A command is
computed at a communication point for the step that starts there, whose size the
controller learns only when the step is taken: the command at the start time uses
``sample_time``; from the first step on, T0 is the size of that first step, and stays
so (a discrete controller has one sample time; a last, shorter step to reach a stop
time does not change it). :meth:`AssistController.step_warning` tells when the first
step differs from ``sample_time``, which then made the first command pull too hard
or too weakly.
"""
from __future__ import annotations

import math

from .model import DEFAULT_STEP, Model, clamp, quantity, record
from .path import Path, TrackingErrors, tracking_errors
from .tracks import lane_margin, lane_width_field, resolve_track, track_field
from .vehicle import point_of_interest_field, speeds_for_velocity

__all__ = ["ControllerParameters", "AssistController", "desired_speed", "shared_control"]


def desired_speed(v_max: float, k1: float, k2: float, rho: float, curvature: float) -> float:
    """Eq. 3: the desired speed from the position error and the path curvature."""
    return v_max / (1.0 + k1 * abs(rho) + k2 * abs(curvature))


def shared_control(theta: float, a: float, i_p: float, v_d, error, weights: tuple[float, float], sample_time: float,
                   v_h) -> tuple[float, float]:
    """Eq. 10: (u, omega) from the assistant's and the driver's shares.

    Parameters
    ----------
    theta : float
        Heading of the truck, rad.
    a : float
        Distance of the point of interest ahead of the rear axle, m.
    i_p : float
        Inattention index in [0, 1].
    v_d : (float, float)
        Desired velocity of the point h (eq. 3 along the path tangent), m/s.
    error : (float, float)
        h_d - h, m.
    weights : (float, float)
        w_x, w_y of the error weight W, each in (0, 1).
    sample_time : float
        T0, s.
    v_h : (float, float)
        The driver's (u_h, omega_h).
    """
    (ex, ey), (wx, wy) = error, weights
    # b = i_p v_d + W e / T0, with W = diag(w_x / (1 + |e_x|), w_y / (1 + |e_y|))
    bx = i_p * v_d[0] + wx / (1.0 + abs(ex)) * ex / sample_time
    by = i_p * v_d[1] + wy / (1.0 + abs(ey)) * ey / sample_time
    u, omega = speeds_for_velocity(theta, a, bx, by)
    return u + (1.0 - i_p) * v_h[0], omega + (1.0 - i_p) * v_h[1]


@record
class ControllerParameters:
    track: str = track_field()
    lane_width: float = lane_width_field()
    truck_width: float = quantity(2.55, "m", "Width of the truck, for leaving the lane", low=0.5, high=5.0)
    a: float = point_of_interest_field()
    v_max: float = quantity(22.0, "m/s", "Largest desired speed on the path (eq. 3)", low=0.0, high=60.0, low_open=True)
    k1: float = quantity(0.5, "1/m", "Weight of the position error in eq. 3", low=0.0)
    k2: float = quantity(60.0, "m", "Weight of the path curvature in eq. 3", low=0.0)
    w_x: float = quantity(0.05, "1", "Error weight w_x of eq. 8", low=0.0, high=1.0, low_open=True, high_open=True)
    w_y: float = quantity(0.05, "1", "Error weight w_y of eq. 8", low=0.0, high=1.0, low_open=True, high_open=True)
    sample_time: float = quantity(DEFAULT_STEP, "s", "T0 of eq. 8-10 until the first step; then the size of the first "
                                  "communication step", low=0.0, high=10.0, low_open=True)
    limit_speed: bool = quantity(True, None, "Bring a speed above v_d down to v_d (Fig. 13)")
    assist_enabled: bool = quantity(True, None, "False: the assistant is off and v_ref = v_h (Fig. 10a)")


@record
class ControllerInputs:
    x: float = quantity(0.0, "m", "x of the point of interest h")
    y: float = quantity(0.0, "m", "y of the point of interest h")
    theta: float = quantity(0.0, "rad", "Heading of the truck")
    i_p: float = quantity(0.0, "1", "Inattention index")
    u_h: float = quantity(0.0, "m/s", "Driver's speed command")
    omega_h: float = quantity(0.0, "rad/s", "Driver's yaw-rate command")


@record
class ControllerState:
    s: float | None      # arc length of h_d at the last step
    sample_time: float   # T0 of eq. 8-10: the parameter until the first step, then that step's size
    stepped: bool        # whether a step has been taken


@record
class ControllerOutputs:
    u_ref: float = quantity(0.0, "m/s", "Speed of v_ref")
    omega_ref: float = quantity(0.0, "rad/s", "Yaw rate of v_ref")
    v_d: float = quantity(0.0, "m/s", "Desired speed of eq. 3")
    rho: float = quantity(0.0, "m", "Distance from h to h_d")
    theta_err: float = quantity(0.0, "rad", "Heading error theta~")
    curvature: float = quantity(0.0, "1/m", "Signed path curvature at h_d (eq. 4)")
    x_d: float = quantity(0.0, "m", "x of the closest path point h_d")
    y_d: float = quantity(0.0, "m", "y of the closest path point h_d")
    progress: float = quantity(0.0, "m", "Arc length of h_d along the path")
    lateral_error: float = quantity(0.0, "m", "Signed lateral offset of h from the path, left positive")
    out_of_lane: bool = quantity(False, None, "The truck's side is past a lane edge")


class AssistController(Model):
    """Eq. 3 and eq. 8-10 on one path."""

    Parameters = ControllerParameters
    Inputs = ControllerInputs
    Outputs = ControllerOutputs
    State = ControllerState
    feedthrough = {name: ("x", "y", "theta", "i_p", "u_h", "omega_h") for name in ("u_ref", "omega_ref")} | {
        name: ("x", "y", "theta") for name in ("v_d", "rho", "theta_err", "curvature", "x_d", "y_d",
                                                "progress", "lateral_error", "out_of_lane")}

    def __init__(self, params: ControllerParameters | None = None):
        super().__init__(params)
        self.path: Path = resolve_track(self.params.track)
        self._memo = (None, None)

    def initial_state(self) -> ControllerState:
        return ControllerState(None, self.params.sample_time, False)

    def errors(self, state: ControllerState, inputs: ControllerInputs) -> TrackingErrors:
        key = (inputs.x, inputs.y, inputs.theta, state.s)
        if self._memo[0] != key:
            self._memo = (key, tracking_errors(self.path, inputs.x, inputs.y, inputs.theta, state.s))
        return self._memo[1]

    def command(self, err: TrackingErrors, inputs: ControllerInputs, sample_time: float) -> tuple[float, float, float]:
        """(u_ref, omega_ref, v_d) for the errors of this step, with T0 = ``sample_time``."""
        p = self.params
        v_d = desired_speed(p.v_max, p.k1, p.k2, err.rho, err.closest.curvature)
        if not p.assist_enabled:
            return inputs.u_h, inputs.omega_h, v_d
        i_p = clamp(inputs.i_p, 0.0, 1.0)
        heading = err.closest.heading
        u, omega = shared_control(inputs.theta, p.a, i_p, (v_d * math.cos(heading), v_d * math.sin(heading)),
                                  (err.x_err, err.y_err), (p.w_x, p.w_y), sample_time, (inputs.u_h, inputs.omega_h))
        if p.limit_speed and u > v_d:
            omega *= v_d / u  # same curvature, lower speed
            u = v_d
        return u, omega, v_d

    def outputs(self, state: ControllerState, inputs: ControllerInputs) -> ControllerOutputs:
        err = self.errors(state, inputs)
        u, omega, v_d = self.command(err, inputs, state.sample_time)
        c = err.closest
        return ControllerOutputs(u, omega, v_d, err.rho, err.heading_err, c.curvature, c.x, c.y, c.s,
                                 err.lateral, abs(err.lateral) > lane_margin(self.params.lane_width,
                                                                            self.params.truck_width))

    def step(self, state: ControllerState, inputs: ControllerInputs, t: float, dt: float) -> ControllerState:
        sample_time = state.sample_time if state.stepped else dt
        return ControllerState(self.errors(state, inputs).closest.s, sample_time, True)

    def step_warning(self, state: ControllerState, dt: float) -> str | None:
        """A message when the first step, of size ``dt``, differs from the T0 its command was computed with."""
        if state.stepped or math.isclose(dt, state.sample_time, rel_tol=1e-9):
            return None
        return (f"the first step is {dt:g} s but the command at the start was computed with sample_time = "
                f"{state.sample_time:g} s; T0 of eq. 8-10 is {dt:g} s from now on (set sample_time to the step to "
                f"have it from the start)")
