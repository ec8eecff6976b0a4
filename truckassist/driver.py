"""A synthetic distracted driver in place of the person in the headset, and replay of traces.

Gaze. The driver looks at the road (head toward the far point, that is into the
curve) and now and then glances away: at the navigation display, a phone, or a
mirror. Off-road glance durations are log-normal, median 1.1 s and log-sd 0.45, cut
at 4.6 s: most glances are under 2 s (NHTSA visual-manual distraction guidelines,
2013: 85 % of glances at most 2 s) with a tail to about 4.6 s as seen in the 100-Car
naturalistic study. On-road gaps between glances are exponential. Glance ``i`` is
drawn from a generator seeded by ``(seed, i)``, so a run is reproducible from
``seed`` alone and does not depend on the step size.

Steering. The two-point visual control model of Salvucci & Gray (2004, Perception
33:1233): the steering(-wheel) angle phi changes as

    dphi = k_far dtheta_far + k_near dtheta_near + k_I theta_near dt

with theta_near, theta_far the visual angles of a near point and a far point on
the road, perceived after a reaction delay; the hands follow the model's angle
at a limited rate. While the eyes are off the road the wheel is held and no
percept is taken; when they return, the model catches up with the change of the
angles during the glance. The model's angle is kept within the lock and within the
angle that, at the present speed, turns the truck at ``max_lateral_acceleration``: a
driver does not correct beyond what the truck holds (the static rollover threshold
of a loaded tractor semi-trailer is 0.3-0.4 g).

Speed. The driver's speed command moves toward a preferred speed (which may exceed
the limit) and eases off in curves to a comfortable lateral acceleration.

Replay. With ``replay_file`` set, head yaw, steering-wheel angle and speed come
from a recorded CSV trace (columns ``time, head_yaw, steering_wheel_angle, speed``
in s, rad, rad, m/s; others are ignored), interpolated linearly and held after its end.

Live. With ``live`` set, a person drives: the inputs ``live_head_yaw``,
``live_steering_wheel_angle`` and ``live_pedal`` (throttle 0..1, brake as -1..0) are
taken at the start of each step and are the outputs at its end (a sample and hold, as
an input device is read), the wheel within the lock; the pedal moves the speed command
at up to ``pedal_acceleration`` and ``pedal_deceleration``. Whoever sets the inputs (the
project's ``orchestrator live``, or any FMI tool) drives.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import os

import numpy as np

from .model import InputError, Model, clamp, quantity, record
from .path import wrap_angle
from .tracks import resolve_track, track_field
from .vehicle import (curvature_of_wheel_angle, eye_offset_field, lock_angle_field, point_ahead, steering_ratio_field,
                      wheel_angle_of_curvature, wheelbase_field)

__all__ = ["DriverParameters", "Driver", "Glance", "glance", "load_trace"]

# Where the eyes go when they leave the road: (yaw left-positive, rad; probability).
GLANCE_TARGETS = (
    (math.radians(35.0), 0.35),    # navigation display, centre console
    (math.radians(25.0), 0.25),    # phone held low and right
    (math.radians(-60.0), 0.25),   # left mirror (left-hand drive)
    (math.radians(65.0), 0.15),    # right mirror
)
_TARGET_YAWS = np.array([t[0] for t in GLANCE_TARGETS])
_TARGET_CDF = np.cumsum([t[1] for t in GLANCE_TARGETS])


@record
class Glance:
    """One off-road glance: the on-road gap before it, its duration and where it goes."""

    gap: float
    duration: float
    yaw: float


@record
class DriverParameters:
    track: str = track_field()
    replay_file: str = quantity("", None, "CSV trace (time, head_yaw, steering_wheel_angle, speed) to replay; empty: synthetic driver")
    live: bool = quantity(False, None, "A person drives through the live_* inputs (orchestrator live) instead of the synthetic driver")
    pedal_acceleration: float = quantity(1.0, "m/s2", "Live mode: rate of the speed command at full throttle", low=0.0)
    pedal_deceleration: float = quantity(3.0, "m/s2", "Live mode: rate of the speed command at full brake", low=0.0)
    seed: int = quantity(1, None, "Seed of the glance schedule", low=0, high=2**31 - 1)
    wheelbase: float = wheelbase_field()
    steering_ratio: float = steering_ratio_field()
    max_wheel_angle: float = lock_angle_field()
    eye_offset: float = eye_offset_field()
    preferred_speed: float = quantity(24.0, "m/s", "Speed the driver wants on a straight", low=0.0)
    initial_speed: float = quantity(20.0, "m/s", "Speed command at the start", low=0.0)
    speed_time_constant: float = quantity(4.0, "s", "Time constant of the speed command", low=0.0, low_open=True)
    comfort_lateral_acceleration: float = quantity(1.8, "m/s2", "Lateral acceleration the driver accepts in curves", low=0.0, low_open=True)
    reaction_time: float = quantity(0.3, "s", "Delay between what the eyes see and the hands", low=0.0, high=2.0)
    near_distance: float = quantity(8.0, "m", "Distance of the near point ahead of the eye", low=1.0)
    far_time: float = quantity(2.0, "s", "Time headway of the far point", low=0.1)
    far_min_distance: float = quantity(20.0, "m", "Least distance of the far point", low=1.0)
    k_far: float = quantity(2.0, "1", "Gain of the far-point angle change", low=0.0)
    k_near: float = quantity(0.8, "1", "Gain of the near-point angle change", low=0.0)
    k_integral: float = quantity(0.5, "1/s", "Gain of the near-point angle", low=0.0)
    max_wheel_rate: float = quantity(4.0, "rad/s", "Fastest the hands turn the steering wheel", low=0.0, low_open=True)
    max_lateral_acceleration: float = quantity(3.5, "m/s2", "Largest lateral acceleration the steering commands",
                                               low=0.0, low_open=True)
    gap_mean: float = quantity(6.0, "s", "Mean on-road time between glances (exponential)", low=0.0, low_open=True)
    gap_min: float = quantity(1.5, "s", "Least on-road time between glances", low=0.0)
    glance_median: float = quantity(1.1, "s", "Median off-road glance duration (log-normal)", low=0.0, low_open=True)
    glance_log_sd: float = quantity(0.45, "1", "Log-sd of the glance duration", low=0.0)
    glance_max: float = quantity(4.6, "s", "Longest glance", low=0.0, low_open=True)
    head_time_constant: float = quantity(0.12, "s", "Time constant of head turns", low=0.0, low_open=True)


@functools.lru_cache(maxsize=64)
def glance(params: DriverParameters, index: int) -> Glance:
    """Glance number ``index`` of the schedule of ``params.seed``."""
    rng = np.random.default_rng([params.seed, index])
    gap = params.gap_min + rng.exponential(params.gap_mean - min(params.gap_min, 0.5 * params.gap_mean))
    duration = min(params.glance_median * math.exp(params.glance_log_sd * rng.standard_normal()), params.glance_max)
    yaw = float(_TARGET_YAWS[int(np.searchsorted(_TARGET_CDF, rng.random() * _TARGET_CDF[-1]))])
    return Glance(float(gap), float(duration), yaw)


TRACE_COLUMNS = ("time", "head_yaw", "steering_wheel_angle", "speed")


@functools.lru_cache(maxsize=16)
def _cached_trace(filename: str, mtime: float) -> np.ndarray:
    import csv

    try:
        with open(filename, encoding="utf-8", newline="") as f:
            rows = list(csv.reader(f))
    except OSError as e:
        raise InputError(f"replay file '{filename}': {e.strerror}") from None
    except (UnicodeDecodeError, csv.Error):
        raise InputError(f"replay file '{filename}': not a CSV text file") from None
    if not rows:
        raise InputError(f"replay file '{filename}': empty, expected a header line")
    names = [n.strip().strip('"') for n in rows[0]]
    missing = [n for n in TRACE_COLUMNS if n not in names]
    if missing:
        raise InputError(f"replay file '{filename}': missing column(s) {', '.join(missing)} in the header")
    columns = [names.index(n) for n in TRACE_COLUMNS]
    values = []
    for number, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        try:
            picked = [float(row[j]) for j in columns]
        except (ValueError, IndexError):
            raise InputError(f"replay file '{filename}', line {number}: expected {len(names)} numbers, got "
                             f"'{','.join(row)}'") from None
        if not all(math.isfinite(v) for v in picked):
            raise InputError(f"replay file '{filename}', line {number}: the values must be finite")
        values.append(picked)
    if not values:
        raise InputError(f"replay file '{filename}': no rows after the header")
    trace = np.array(values)
    if np.any(np.diff(trace[:, 0]) < 0.0):
        raise InputError(f"replay file '{filename}': time must not decrease")
    trace.setflags(write=False)
    return trace


def load_trace(filename: str) -> np.ndarray:
    """A recorded trace, columns time, head_yaw, steering_wheel_angle, speed (cached per process)."""
    try:
        mtime = os.path.getmtime(filename)
    except OSError:
        raise InputError(f"replay file '{filename}' cannot be read") from None
    return _cached_trace(filename, mtime)


@record
class DriverInputs:
    x_rear: float = quantity(0.0, "m", "x of the rear-axle centre")
    y_rear: float = quantity(0.0, "m", "y of the rear-axle centre")
    theta: float = quantity(0.0, "rad", "Heading of the truck")
    u: float = quantity(0.0, "m/s", "Speed of the truck")
    live_head_yaw: float = quantity(0.0, "rad", "Live mode: the person's head yaw relative to the truck, left positive")
    live_steering_wheel_angle: float = quantity(0.0, "rad", "Live mode: the person's steering-wheel angle, left positive")
    live_pedal: float = quantity(0.0, "1", "Live mode: throttle (0..1) or brake (-1..0)")


@record
class DriverState:
    time: float                    # end of the last step
    s: float | None                # arc length of the eye's closest point
    head_yaw: float
    wheel: float                   # steering-wheel angle the hands hold
    wheel_target: float            # the angle the two-point model asks for
    u_cmd: float
    eyes_on_road: bool
    glance_index: int              # the glance now under way, or the next one
    phase_end: float               # time the current gap or glance ends
    percepts: tuple                # ((time, theta_near, theta_far), ...) not yet older than the delay
    last_near: float | None        # the percept the wheel last acted on
    last_far: float | None


@record
class DriverOutputs:
    u_h: float = quantity(0.0, "m/s", "Driver's speed command u_h")
    omega_h: float = quantity(0.0, "rad/s", "Driver's yaw-rate command omega_h = u_h tan(phi / rd) / L")
    steering_wheel_angle: float = quantity(0.0, "rad", "Steering-wheel angle phi the driver holds")
    head_yaw: float = quantity(0.0, "rad", "Head yaw relative to the truck, left positive")
    eyes_on_road: bool = quantity(True, None, "The driver is looking at the road")


class Driver(Model):
    """The synthetic driver (or the replay of a trace) of the module docstring."""

    Parameters = DriverParameters
    Inputs = DriverInputs
    Outputs = DriverOutputs
    State = DriverState
    feedthrough = {}

    def __init__(self, params: DriverParameters | None = None):
        super().__init__(params)
        self.path = resolve_track(self.params.track)
        self.trace = load_trace(self.params.replay_file) if self.params.replay_file else None
        self._glances: dict[int, Glance] = {}

    def validate(self) -> list[str]:
        problems = super().validate()
        if self.params.gap_min > self.params.gap_mean:
            problems.append("parameter 'gap_min' must not exceed 'gap_mean'")
        if self.params.live and self.params.replay_file:
            problems.append("parameters 'live' and 'replay_file' exclude each other")
        return problems

    def initial_state(self) -> DriverState:
        first = self.glance(0)
        return DriverState(0.0, None, 0.0, 0.0, 0.0, self.params.initial_speed, True, 0, first.gap, (), None, None)

    def glance(self, index: int) -> Glance:
        """Glance number ``index`` of this driver's schedule (:func:`glance`, kept: it is asked every step)."""
        if index not in self._glances:
            self._glances[index] = glance(self.params, index)
        return self._glances[index]

    # -- replay ------------------------------------------------------------------
    def _replay(self, time: float) -> tuple[float, float, float]:
        t = self.trace[:, 0]
        return tuple(float(np.interp(time, t, self.trace[:, j])) for j in (1, 2, 3))

    # -- a person --------------------------------------------------------------
    def _live_step(self, state: DriverState, inputs: DriverInputs, t_end: float, dt: float) -> DriverState:
        p = self.params
        lock = p.steering_ratio * p.max_wheel_angle
        pedal = clamp(inputs.live_pedal, -1.0, 1.0)
        rate = p.pedal_acceleration * pedal if pedal >= 0.0 else p.pedal_deceleration * pedal
        return dataclasses.replace(state, time=t_end, head_yaw=inputs.live_head_yaw,
                                   wheel=clamp(inputs.live_steering_wheel_angle, -lock, lock),
                                   u_cmd=max(state.u_cmd + rate * dt, 0.0), eyes_on_road=True)

    # -- perception --------------------------------------------------------------
    def percept(self, inputs: DriverInputs, s_hint: float | None) -> tuple[float, float, float, float]:
        """(theta_near, theta_far, curvature at the far point, arc length of the eye)."""
        p = self.params
        ex, ey = point_ahead(inputs.x_rear, inputs.y_rear, inputs.theta, p.eye_offset)
        s_eye = self.path.closest_point(ex, ey, s_hint).s
        near_point = self.path.point_at(s_eye + p.near_distance)
        far_point = self.path.point_at(s_eye + max(p.far_time * inputs.u, p.far_min_distance))
        near = wrap_angle(math.atan2(near_point.y - ey, near_point.x - ex) - inputs.theta)
        far = wrap_angle(math.atan2(far_point.y - ey, far_point.x - ex) - inputs.theta)
        return near, far, far_point.curvature, s_eye

    def outputs(self, state: DriverState, inputs: DriverInputs | None = None) -> DriverOutputs:
        p = self.params
        if self.trace is not None:
            head_yaw, wheel, u_cmd = self._replay(state.time)
            eyes_on = True
        else:
            head_yaw, wheel, u_cmd, eyes_on = state.head_yaw, state.wheel, state.u_cmd, state.eyes_on_road
        omega = u_cmd * curvature_of_wheel_angle(wheel / p.steering_ratio, p.wheelbase)
        return DriverOutputs(u_cmd, omega, wheel, head_yaw, eyes_on)

    def step(self, state: DriverState, inputs: DriverInputs, t: float, dt: float) -> DriverState:
        p = self.params
        t_end = t + dt
        if self.trace is not None:
            return dataclasses.replace(state, time=t_end)
        if p.live:
            return self._live_step(state, inputs, t_end, dt)
        near, far, far_curvature, s_eye = self.percept(inputs, state.s)

        # percepts reach the hands after the reaction delay
        percepts = state.percepts + ((t, near, far),)   # in the order of time: the due ones come first
        due, seen_before = 0, t - p.reaction_time + 1e-9
        while due < len(percepts) and percepts[due][0] <= seen_before:
            due += 1
        newest_due, percepts = (percepts[due - 1] if due else None), percepts[due:]
        wheel, target, last_near, last_far = state.wheel, state.wheel_target, state.last_near, state.last_far
        if newest_due is not None and state.eyes_on_road:
            _, seen_near, seen_far = newest_due
            if last_near is not None:
                target += (p.k_far * (seen_far - last_far) + p.k_near * (seen_near - last_near)
                           + p.k_integral * seen_near * dt)
            last_near, last_far = seen_near, seen_far
            # the lock, or the wheel angle that turns the truck at max_lateral_acceleration
            road_wheel = wheel_angle_of_curvature(p.max_lateral_acceleration / max(inputs.u, 1e-6) ** 2, p.wheelbase)
            limit = p.steering_ratio * min(p.max_wheel_angle, road_wheel)
            target = clamp(target, -limit, limit)
            reach = p.max_wheel_rate * dt  # the hands follow the model at a limited rate
            wheel = clamp(target, wheel - reach, wheel + reach)

        # speed: toward the preferred speed, eased in curves
        wanted = p.preferred_speed
        if abs(far_curvature) > 1e-9:
            wanted = min(wanted, math.sqrt(p.comfort_lateral_acceleration / abs(far_curvature)))
        u_cmd = wanted + (state.u_cmd - wanted) * math.exp(-dt / p.speed_time_constant)

        # gaze: the glance schedule, and the head following it
        eyes_on, index, phase_end = state.eyes_on_road, state.glance_index, state.phase_end
        while t_end >= phase_end:
            if eyes_on:
                eyes_on, phase_end = False, phase_end + self.glance(index).duration
            else:
                index += 1
                eyes_on, phase_end = True, phase_end + self.glance(index).gap
        gaze_target = far if eyes_on else self.glance(index).yaw
        head_yaw = gaze_target + (state.head_yaw - gaze_target) * math.exp(-dt / p.head_time_constant)
        return DriverState(t_end, s_eye, head_yaw, wheel, target, u_cmd, eyes_on, index, phase_end,
                           percepts, last_near, last_far)
