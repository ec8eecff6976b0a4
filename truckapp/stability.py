"""Stability of section g made executable, and what the paper's argument leaves out.

The paper's model (eq. 12-13): with full inattention (i_p = 1) and the point h moving
by exactly T0 times the commanded velocity (the Euler model of eq. 7), the path error
obeys

    e(z) = (1 - z^-1) / (1 + z^-1 (W - 1)) xi(z)                         (eq. 13)

with one pole at z = 1 - W, inside the unit circle for 0 < W < 1 (and up to W < 2).
With the gain W(e) = w / (1 + |e|) of eq. 8 the pole moves with the error.

The full loop: the controller of eq. 10 and the truck as the project integrates it
(exact arcs), linearized about straight-line tracking at speed U. With the lateral
offset y of h and the heading theta as state, c = U T0 / a, and the command
omega = -(U theta + w y / T0) / a of eq. 10,

    y(k+1)     = (1 - w (1 + c/2)) y(k) - (U T0 c / 2) theta(k)
    theta(k+1) = -(w / a) y(k) + (1 - c) theta(k)

Its second pole, the heading's own dynamics, is what the paper's analysis leaves out;
it tends to 1 - c, so it nears the unit circle for small U T0 / a and leaves it for
U T0 / a > 2. With the Euler model of eq. 7 the matrix is triangular and the poles are
exactly 1 - w and 1 - c: the paper's pole plus the heading's.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import control
import numpy as np

from truckassist.controller import ControllerParameters
from truckassist.driver import DriverParameters
from truckassist.inattention import InattentionParameters
from truckassist.model import DEFAULT_STEP
from truckassist.vehicle import TruckParameters

from .system import SystemConfig, simulate_system

__all__ = ["paper_model", "error_dependent_pole", "full_loop", "LoopPoint", "StabilityReport", "report",
           "verification_config", "linear_prediction", "simulate_inattentive", "FULL_INATTENTION",
           "converges", "convergence_limits", "stability_figure", "write_figure"]


def paper_model(w: float, step: float) -> control.TransferFunction:
    """Eq. 13 as a discrete transfer function from xi to e: (z - 1) / (z + W - 1), dt = T0."""
    return control.tf([1.0, -1.0], [1.0, w - 1.0], step)


def error_dependent_pole(w: float, error):
    """The pole 1 - W(e) of eq. 13 with the gain W(e) = w / (1 + |e|) of eq. 8."""
    return 1.0 - w / (1.0 + np.abs(error))


@dataclass(frozen=True)
class LoopPoint:
    """Where the full loop is linearized: gain, step, speed, point of interest."""

    w: float = 0.5
    step: float = DEFAULT_STEP
    speed: float = 20.0
    a: float = TruckParameters().a


def full_loop(point: LoopPoint, euler: bool = False) -> control.StateSpace:
    """The linearized closed loop, state (y, theta), as a discrete state space with dt = T0.

    The output is the lateral offset y of h.
    """
    w, h, u, a = point.w, point.step, point.speed, point.a
    c = u * h / a
    if euler:
        A = np.array([[1.0 - w, 0.0], [-w / a, 1.0 - c]])
    else:
        A = np.array([[1.0 - w * (1.0 + 0.5 * c), -0.5 * u * h * c], [-w / a, 1.0 - c]])
    return control.ss(A, np.zeros((2, 1)), np.array([[1.0, 0.0]]), np.zeros((1, 1)), h)


@dataclass(frozen=True)
class StabilityReport:
    point: LoopPoint
    paper_poles: np.ndarray
    full_poles: np.ndarray
    euler_poles: np.ndarray
    paper_step: tuple[np.ndarray, np.ndarray]      # (k, e) of eq. 13 to a unit step of xi
    paper_impulse: tuple[np.ndarray, np.ndarray]   # to a unit pulse of xi at k = 0

    @property
    def paper_stable(self) -> bool:
        return bool(np.all(np.abs(self.paper_poles) < 1.0))

    @property
    def full_stable(self) -> bool:
        return bool(np.all(np.abs(self.full_poles) < 1.0))


def report(point: LoopPoint, steps: int = 30) -> StabilityReport:
    """Poles of the three models and the responses of eq. 13."""
    tf = paper_model(point.w, point.step)
    t = np.arange(steps) * point.step
    step = control.step_response(tf, T=t)
    impulse = control.impulse_response(tf, T=t)
    # python-control's discrete impulse has unit area (height 1/T0); report the unit pulse's response
    pulse = np.squeeze(impulse.outputs) * point.step
    return StabilityReport(point, np.asarray(control.poles(tf)), np.sort(np.real_if_close(control.poles(full_loop(point)))),
                           np.sort(np.real_if_close(control.poles(full_loop(point, euler=True)))),
                           (np.arange(steps), np.squeeze(step.outputs)), (np.arange(steps), pulse))


def verification_config(point: LoopPoint, offset: float, euler: bool, lag: bool = False,
                        lock: bool = False) -> SystemConfig:
    """The closed loop set up like the analysis: i_p = 1 (set by the caller), a straight road,
    an initial lateral offset, no speed lag and no steering lock unless asked for."""
    base = SystemConfig()
    truck = dataclasses.replace(base.truck, y0=offset, u0=point.speed, a=point.a, euler=euler,
                                speed_time_constant=base.truck.speed_time_constant if lag else 0.0,
                                max_wheel_angle=base.truck.max_wheel_angle if lock else math.radians(89.0),
                                max_speed=max(base.truck.max_speed, point.speed))
    controller = ControllerParameters(track="straight", a=point.a, v_max=point.speed, k1=0.0, k2=0.0,
                                      w_x=point.w, w_y=point.w, sample_time=point.step, limit_speed=False)
    driver = DriverParameters(track="straight", initial_speed=point.speed, max_wheel_angle=truck.max_wheel_angle)
    return SystemConfig(truck=truck, driver=driver, inattention=InattentionParameters(track="straight"),
                        controller=controller)


def linear_prediction(point: LoopPoint, offset: float, steps: int, euler: bool = False) -> np.ndarray:
    """y(k) of the linearized loop from (offset, 0), k = 0..steps."""
    response = control.initial_response(full_loop(point, euler), T=np.arange(steps + 1) * point.step, X0=[offset, 0.0])
    return np.squeeze(response.outputs)


FULL_INATTENTION = {"AssistController.i_p": 1.0}  # the analysis' case: the assistant alone


def simulate_inattentive(config: SystemConfig, stop: float, step: float) -> np.ndarray:
    """The plain loop with i_p forced to 1."""
    return simulate_system(config, stop, step, forced=FULL_INATTENTION)


def converges(point: LoopPoint, offset: float, duration: float) -> tuple[bool, float]:
    """Whether the truck, with speed lag and steering lock, settles within 1 % of ``offset``
    in ``duration`` without reaching the lock; and the largest wheel angle it used."""
    config = verification_config(point, offset, euler=False, lag=True, lock=True)
    r = simulate_inattentive(config, duration, point.step)
    lock = config.truck.max_wheel_angle
    hit = bool(np.any(np.abs(r["TruckKinematics.wheel_angle"]) >= lock * (1.0 - 1e-9)))
    settled = bool(abs(r["AssistController.lateral_error"][-1]) < 0.01 * offset)
    return settled and not hit, float(np.max(np.abs(r["TruckKinematics.wheel_angle"])))


def convergence_limits(offset: float = 0.5, speed: float = 20.0, duration: float = 10.0) -> dict[str, float]:
    """With speed lag and steering lock active: the largest w (at T0 = 0.02 s) and the smallest
    T0 (at w = 0.5) at which the truck converges from ``offset`` without hitting the lock, and
    the offset beyond which the linear prediction misses by more than 2 % of the offset."""
    ws = np.round(np.arange(0.05, 1.0, 0.05), 2)
    largest_w = max((w for w in ws if converges(LoopPoint(w=w, speed=speed), offset, duration)[0]), default=float("nan"))
    steps = [0.005, 0.01, 0.015, 0.02, 0.03, 0.05, 0.075, 0.1]
    smallest_step = min((h for h in steps if converges(LoopPoint(w=0.5, step=h, speed=speed), offset, duration)[0]),
                        default=float("nan"))
    point = LoopPoint(speed=speed)
    linear_up_to = float("nan")
    for e0 in (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 3.5):
        n = int(round(3.0 / point.step))
        r = simulate_inattentive(verification_config(point, e0, euler=False, lag=True, lock=True), n * point.step, point.step)
        miss = np.max(np.abs(r["AssistController.lateral_error"] - linear_prediction(point, e0, n)))
        if miss > 0.02 * e0:
            break
        linear_up_to = e0
    return {"largest_w": float(largest_w), "smallest_step": float(smallest_step), "linear_up_to": linear_up_to}


def stability_figure(point: LoopPoint, offset: float = 0.01):
    """Poles against w for both models, and predicted against simulated error decay from ``offset``
    (a matplotlib Figure, drawn without pyplot)."""
    from matplotlib.figure import Figure

    ws = np.linspace(0.01, 0.99, 99)
    full = np.array([np.sort(np.abs(control.poles(full_loop(dataclasses.replace(point, w=w))))) for w in ws])
    fig = Figure(figsize=(11, 4.2))
    left, right = fig.subplots(1, 2)
    left.plot(ws, 1.0 - ws, label="paper, eq. 13: 1 - w", color="C0")
    left.plot(ws, full[:, 0], label="full loop, |pole 1|", color="C3")
    left.plot(ws, full[:, 1], label="full loop, |pole 2| (heading)", color="C3", ls="--")
    left.axhline(1.0, color="0.5", lw=0.8)
    left.set_xlabel("w")
    left.set_ylabel("|pole|")
    left.set_title(f"poles at U = {point.speed:g} m/s, T0 = {point.step:g} s, a = {point.a:g} m", fontsize=10)
    left.legend(fontsize=8)
    left.grid(alpha=0.3)
    n = int(round(3.0 / point.step))
    simulated = simulate_inattentive(verification_config(point, offset, euler=False), n * point.step, point.step)[
        "AssistController.lateral_error"]
    k = np.arange(n + 1) * point.step
    shown = k <= 1.0
    right.semilogy(k[shown], 1e3 * offset * (1.0 - point.w) ** np.arange(n + 1)[shown], label="paper: (1 - w)^k",
                   color="C0")
    right.semilogy(k[shown], 1e3 * np.abs(linear_prediction(point, offset, n))[shown], label="full loop, linearized",
                   color="C3", ls="--")
    right.semilogy(k[shown], 1e3 * np.abs(simulated)[shown], label="simulated (exact arcs)", color="k", lw=0.8)
    right.set_xlabel("time [s]")
    right.set_ylabel("|lateral error| [mm]")
    right.set_title(f"error decay from {1e3 * offset:g} mm, w = {point.w:g}", fontsize=10)
    right.legend(fontsize=8)
    right.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def write_figure(point: LoopPoint, path) -> None:
    """:func:`stability_figure` (the decay from 10 mm) as a PNG."""
    stability_figure(point).savefig(path, dpi=110)
