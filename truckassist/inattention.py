"""Inattention index of eq. 5 (Fig. 7) and the distraction warning of Fig. 15.

    i_p = 1 - A_i / A_max,      A_max = max A_i over head yaw in [-pi/2, pi/2]

``A_i`` is the area where the driver's vision sector (apex at the eye, direction =
heading + head yaw, a half-angle and a range) overlaps the visible road: the lane
corridor along the path ahead of the eye, up to the visibility range.

How the areas are computed, and how exact they are
---------------------------------------------------
The visible road is a polygon whose edges are chords of the two lane edges, 5 m
apart along the path. The area of polygon and sector is exact for that polygon: a
signed sum over the edges of the area of triangle (eye, edge) within the sector, in
closed form (:func:`sector_area`). Between two chords the polygon holds
sin(dphi)/dphi of the curved corridor's area, dphi = 5 m / R: 0.17 % short on a
road of radius R = 50 m, 0.04 % at 100 m. ``A_max`` is the best of a 5 deg grid of
head yaws, refined by three nested grids to 0.005 deg around the best point;
against a brute-force search on a 0.01 deg grid it agrees within 0.1 % of A_max on
every built-in track (``tests/test_inattention.py``). Together the error of i_p is
below 0.3 % of A_max, within the 1 % required.

The warning follows the EU rule for advanced driver distraction warning
(Regulation (EU) 2023/2590): eyes off the road for more than 3.5 s above 50 km/h, or
more than 6 s between 20 and 50 km/h. The eyes are off the road while i_p exceeds a
threshold; the warning clears as soon as the gaze returns.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .model import Model, clamp, quantity
from .path import Path, wrap_angle
from .tracks import lane_width_field, resolve_track, track_field
from .vehicle import eye_offset_field, point_ahead

__all__ = ["sector_area", "SectorAreas", "InattentionParameters", "InattentionMonitor", "distraction_time_limit"]

_GRID_STEP = math.radians(5.0)      # first search grid of head yaw for A_max
_REFINE_POINTS = 20                  # points of each finer grid around the best so far
_REFINE_LEVELS = 3                   # 5 deg -> 0.5 deg -> 0.05 deg -> 0.005 deg
_TIME_TOLERANCE = 1e-9               # s: a time this close to a limit counts as at the limit
_CORRIDOR_SPACING = 5.0              # m between the chords of the visible-road polygon


def sector_area(polygon: np.ndarray, eye, directions, half_angle: float, radius: float) -> np.ndarray:
    """Area of a simple polygon inside circular sectors with apex ``eye``.

    Parameters
    ----------
    polygon : ndarray, shape (m, 2)
        Vertices of a simple polygon, either orientation.
    eye : (float, float)
        Apex of the sectors.
    directions : array_like, shape (w,)
        Direction of each sector's axis, rad.
    half_angle : float
        Half-angle of the sectors, in (0, pi/2].
    radius : float
        Range of the sectors.

    Returns
    -------
    ndarray, shape (w,)
        The areas, exact for the polygon.
    """
    directions = np.atleast_1d(np.asarray(directions, dtype=float))
    return np.array([SectorAreas(polygon, eye, half_angle, radius, c)([c])[0] for c in directions])


class SectorAreas:
    """The area of one polygon inside sectors of one apex, as a function of direction.

    Everything that does not depend on the sector's direction is computed once here,
    so that many directions cost little. Angles are measured from ``reference``;
    every sector asked for must lie within ``reference +- pi`` (a gaze within
    +-pi/2 of the heading, with a half-angle up to pi/2, always does).

    Notes
    -----
    Each edge (p, q) adds, with the sign of its sweep seen from the eye, the area of
    triangle (eye, p, q) inside the sector. On a ray at angle phi that triangle
    reaches r(phi) = d / cos(phi - beta), d and beta the distance and direction of
    the edge's line, so the area is the integral of min(r, R)^2 / 2 over the rays in
    both the edge's sweep and the sector, whose antiderivative is
    d^2/2 tan(u) where r < R and R^2/2 u beyond, u = phi - beta. A sweep across the
    direction opposite to ``reference`` is split there once, so that no angle wraps
    when the sectors are evaluated.
    """

    def __init__(self, polygon: np.ndarray, eye, half_angle: float, radius: float, reference: float = 0.0):
        p = np.asarray(polygon, dtype=float) - np.asarray(eye, dtype=float)
        q = np.roll(p, -1, axis=0)
        e = q - p
        cross = p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]
        angle_p = np.arctan2(p[:, 1], p[:, 0])
        sweep = wrap_angle(np.arctan2(q[:, 1], q[:, 0]) - angle_p)
        length2 = np.maximum(np.einsum("ij,ij->i", e, e), 1e-300)
        foot = p - (np.einsum("ij,ij->i", p, e) / length2)[:, None] * e
        d = np.abs(cross) / np.sqrt(length2)
        # an edge on a line through the eye covers no area (and its sweep of +-pi is ambiguous)
        sign = np.where(d > 1e-9 * (1.0 + np.sqrt(length2)), np.sign(sweep), 0.0)
        sign = sign * (1.0 if np.sum(cross) >= 0.0 else -1.0)
        start = wrap_angle(np.where(sweep >= 0.0, angle_p, angle_p + sweep) - reference)  # in [-pi, pi)
        width = np.abs(sweep)
        beta = np.arctan2(foot[:, 1], foot[:, 0]) - reference
        u_start = wrap_angle(start - beta)  # in (-pi/2, pi/2) for every edge that covers area
        over = start + width > math.pi  # split these at +pi; the rest restarts at -pi
        self._start = np.concatenate([start, np.full(over.sum(), -math.pi)])
        self._end = np.concatenate([np.minimum(start + width, math.pi), (start + width - 2.0 * math.pi)[over]])
        self._u_start = np.concatenate([u_start, (u_start + (math.pi - start))[over]])
        gamma = np.arccos(np.minimum(d / radius, 1.0))  # |u| beyond which the edge is out of range
        self._gamma = np.concatenate([gamma, gamma[over]])
        self._half_d2 = 0.5 * np.concatenate([d, d[over]]) ** 2
        self._sign = np.concatenate([sign, sign[over]])
        self._half_r2 = 0.5 * radius * radius
        self._half_angle = half_angle
        self._reference = reference

    def _antiderivative(self, u):
        clipped = np.minimum(np.maximum(u, -self._gamma), self._gamma)
        return self._half_d2 * np.tan(clipped) + self._half_r2 * (u - clipped)

    def __call__(self, directions) -> np.ndarray:
        c = wrap_angle(np.asarray(directions, dtype=float).reshape(-1, 1) - self._reference)
        lo = np.maximum(self._start, c - self._half_angle)
        hi = np.minimum(self._end, c + self._half_angle)
        width = np.maximum(hi - lo, 0.0)
        u_lo = self._u_start + (lo - self._start)
        return ((self._antiderivative(u_lo + width) - self._antiderivative(u_lo)) * self._sign).sum(axis=1)


def _refine_maximum(f, grid: np.ndarray, values: np.ndarray):
    """Maximum of ``f`` near the best of ``values = f(grid)``, by nested finer grids.

    Each level evaluates ``_REFINE_POINTS`` + 1 points in one vectorized call over the
    interval between the neighbours of the best point so far.
    """
    best = int(np.argmax(values))
    x, fx = float(grid[best]), float(values[best])
    step = float(grid[1] - grid[0])
    lo_bound, hi_bound = float(grid[0]), float(grid[-1])
    for _ in range(_REFINE_LEVELS):
        fine = np.linspace(max(x - step, lo_bound), min(x + step, hi_bound), _REFINE_POINTS + 1)
        fine_values = f(fine)
        k = int(np.argmax(fine_values))
        if fine_values[k] > fx:
            x, fx = float(fine[k]), float(fine_values[k])
        step = 2.0 * step / _REFINE_POINTS
    return x, fx, step


def distraction_time_limit(speed: float, params: "InattentionParameters") -> float:
    """Longest allowed eyes-off-road time at a speed (inf below the lower speed)."""
    if speed > params.speed_fast:
        return params.warn_time_fast
    if speed >= params.speed_slow:
        return params.warn_time_slow
    return math.inf


@dataclass(frozen=True)
class InattentionParameters:
    track: str = track_field()
    lane_width: float = lane_width_field()
    visibility: float = quantity(150.0, "m", "Visible length of road ahead (day 150 m, night 60 m)", low=1.0, high=1000.0)
    sector_half_angle: float = quantity(math.radians(30.0), "rad", "Half-angle of the vision sector", low=0.0, high=math.pi / 2, low_open=True)
    sector_range: float = quantity(200.0, "m", "Range of the vision sector", low=0.0, high=2000.0, low_open=True)
    eye_offset: float = eye_offset_field()
    off_road_threshold: float = quantity(0.5, "1", "i_p above which the eyes count as off the road", low=0.0, high=1.0, low_open=True, high_open=True)
    warn_time_fast: float = quantity(3.5, "s", "Eyes-off-road time that raises the warning above speed_fast", low=0.0, low_open=True)
    warn_time_slow: float = quantity(6.0, "s", "Eyes-off-road time that raises the warning between the speeds", low=0.0, low_open=True)
    speed_fast: float = quantity(50.0 / 3.6, "m/s", "Upper speed band threshold (50 km/h)", low=0.0)
    speed_slow: float = quantity(20.0 / 3.6, "m/s", "Speed below which no warning is raised (20 km/h)", low=0.0)


@dataclass(frozen=True)
class InattentionInputs:
    head_yaw: float = quantity(0.0, "rad", "Head yaw relative to the truck, left positive")
    x_rear: float = quantity(0.0, "m", "x of the rear-axle centre")
    y_rear: float = quantity(0.0, "m", "y of the rear-axle centre")
    theta: float = quantity(0.0, "rad", "Heading of the truck")
    u: float = quantity(0.0, "m/s", "Speed of the truck")


@dataclass(frozen=True)
class InattentionState:
    s: float | None        # arc length of the eye's closest point at the last step
    eyes_off_since: float | None  # time the gaze left the road, None while on it
    eyes_off_time: float
    warning: bool
    warning_count: int


@dataclass(frozen=True)
class InattentionOutputs:
    i_p: float = quantity(0.0, "1", "Inattention index of eq. 5")
    area: float = quantity(0.0, "m2", "A_i: visible road inside the vision sector")
    area_max: float = quantity(0.0, "m2", "A_max: largest A_i over head yaw in [-pi/2, pi/2]")
    attentive_yaw: float = quantity(0.0, "rad", "Head yaw that sees A_max")
    eyes_off_road_time: float = quantity(0.0, "s", "Time the eyes have been off the road")
    warning: bool = quantity(False, None, "Distraction warning (Fig. 15)")
    warning_count: int = quantity(0, None, "Warnings raised so far")


_SIGHT_FIELDS = ("head_yaw", "x_rear", "y_rear", "theta")


class InattentionMonitor(Model):
    """Eq. 5 from the head yaw and the truck pose, and the distraction warning."""

    Parameters = InattentionParameters
    Inputs = InattentionInputs
    Outputs = InattentionOutputs
    State = InattentionState
    feedthrough = {name: _SIGHT_FIELDS for name in ("i_p", "area", "area_max", "attentive_yaw")}

    def __init__(self, params: InattentionParameters | None = None):
        super().__init__(params)
        self.path: Path = resolve_track(self.params.track)
        self._memo = (None, None)
        n = int(round(math.pi / _GRID_STEP))
        self._yaw_grid = np.linspace(-math.pi / 2, math.pi / 2, n + 1)

    def validate(self) -> list[str]:
        problems = super().validate()
        if self.params.speed_slow > self.params.speed_fast:
            problems.append("parameter 'speed_slow' must not exceed 'speed_fast'")
        return problems

    def initial_state(self) -> InattentionState:
        return InattentionState(None, None, 0.0, False, 0)

    def visible_road(self, eye, s_hint: float | None) -> tuple[np.ndarray, float]:
        """The corridor polygon ahead of the eye, and the arc length where it starts."""
        p = self.params
        s_eye = self.path.closest_point(eye[0], eye[1], s_hint).s
        return self.path.corridor(s_eye, p.visibility, 0.5 * p.lane_width, _CORRIDOR_SPACING), s_eye

    def areas(self, eye, theta: float, head_yaw: float, s_hint: float | None = None):
        """(A_i, A_max, yaw of A_max, arc length of the eye) for one gaze."""
        p = self.params
        polygon, s_eye = self.visible_road(eye, s_hint)

        sector = SectorAreas(polygon, eye, p.sector_half_angle, p.sector_range, theta)

        def area(yaws):
            return sector(theta + np.asarray(yaws))

        values = area(np.append(self._yaw_grid, head_yaw))
        a_i, values = float(values[-1]), values[:-1]
        best_yaw, a_max, _ = _refine_maximum(area, self._yaw_grid, values)
        return a_i, max(a_max, a_i), best_yaw, s_eye

    def _sight(self, state: InattentionState, inputs: InattentionInputs):
        key = tuple(getattr(inputs, n) for n in _SIGHT_FIELDS) + (state.s,)
        if self._memo[0] != key:
            eye = point_ahead(inputs.x_rear, inputs.y_rear, inputs.theta, self.params.eye_offset)
            self._memo = (key, self.areas(eye, inputs.theta, inputs.head_yaw, state.s))
        return self._memo[1]

    def inattention_index(self, state: InattentionState, inputs: InattentionInputs) -> float:
        a_i, a_max, _, _ = self._sight(state, inputs)
        return clamp(1.0 - a_i / a_max, 0.0, 1.0) if a_max > 0.0 else 1.0

    def outputs(self, state: InattentionState, inputs: InattentionInputs) -> InattentionOutputs:
        a_i, a_max, best_yaw, _ = self._sight(state, inputs)
        return InattentionOutputs(self.inattention_index(state, inputs), a_i, a_max, best_yaw,
                                  state.eyes_off_time, state.warning, state.warning_count)

    def step(self, state: InattentionState, inputs: InattentionInputs, t: float, dt: float) -> InattentionState:
        s_eye = self._sight(state, inputs)[3]
        off_road = self.inattention_index(state, inputs) > self.params.off_road_threshold
        # measured from the time the gaze left, not summed step by step, so that it
        # reaches a limit at the same step whatever rounding the step sizes carry
        since = (t if state.eyes_off_since is None else state.eyes_off_since) if off_road else None
        eyes_off = (t + dt) - since if off_road else 0.0
        warning = off_road and eyes_off > distraction_time_limit(inputs.u, self.params) + _TIME_TOLERANCE
        count = state.warning_count + int(warning and not state.warning)
        return InattentionState(s_eye, since, eyes_off, warning, count)
