"""Inattention index of eq. 5 (Fig. 7) and the distraction warning of Fig. 15.

    i_p = 1 - A_i / A_max,      A_max = max A_i over head yaw in [-pi/2, pi/2]

``A_i`` is the area where the driver's vision sector (apex at the eye, direction =
heading + head yaw, a half-angle and a range) overlaps the visible road: the lane
corridor along the path ahead of the eye, up to the visibility range.

How the areas are computed, and how exact they are
---------------------------------------------------
The visible road is a polygon whose edges are chords of the two lane edges, between
knots placed so that no chord departs from its edge by more than 1 cm
(:class:`~truckassist.path.Corridor`); the eye, which lies on the corridor's first
cross-section, is one of its vertices. Seen from the eye, the polygon's area within
bearings up to phi, G(phi), is known in closed form edge by edge, and so is its
derivative g(phi) (:class:`AreaProfile`); a sector [c - h, c + h] holds
G(c + h) - G(c - h), exactly for the polygon. ``A_max`` is found from a grid of gaze
directions 5 deg apart (at most a sixth of the half-angle), all evaluated in one call
(for the paper's 30 deg the sectors' edges fall on one lattice of 49 bearings), and a
cubic through the values and slopes (g(c + h) - g(c - h)) on both sides of the best grid
point, whose peak is then evaluated exactly (:class:`GazeSearch`). Against an
independent evaluation of the curved corridor on a 5 cm grid in road coordinates,
summed by bearing (``tests/core/test_inattention.py``), A_i and A_max agree within
0.25 % of A_max on every built-in track, day and night (the chords' departure makes most
of it: it shrinks with the departure allowed), and the peak found is within 0.1 % of the
best of a 0.01 deg grid of the same closed form, for half-angles from 5 to 90 deg (a
millionth on most poses; 0.3 % with the truck heading 70-85 deg off its road, where the
best gaze is near the end of the yaw range): well within the 1 % required.

The warning follows the EU rule for advanced driver distraction warning
(Regulation (EU) 2023/2590): eyes off the road for more than 3.5 s above 50 km/h, or
more than 6 s between 20 and 50 km/h. The eyes are off the road while i_p exceeds a
threshold; the warning clears as soon as the gaze returns.
"""
from __future__ import annotations

import math
import operator

import numpy as np

from .model import Model, clamp, quantity, record
from .path import Corridor, Path, wrap_angle
from .tracks import lane_width_field, resolve_track, track_field
from .vehicle import eye_offset_field, point_ahead

__all__ = ["sector_area", "AreaProfile", "ProfileValues", "polygon_ring", "GazeSearch", "InattentionParameters",
           "InattentionMonitor", "distraction_time_limit"]

GRID_STEP = math.radians(5.0)       # at most, between the gaze directions searched for A_max
GRID_STEPS_PER_HALF_ANGLE = 6       # at least: a narrower sector is searched on a finer grid
_TIME_TOLERANCE = 1e-9               # s: a time this close to a limit counts as at the limit
CORRIDOR_DEVIATION = 0.01           # m: largest gap between the visible-road polygon and the lane's edges
_HALF_TURNS = np.array([-math.pi, math.pi])
_ON_CROSS_SECTION = 0.01             # m: an eye this close to the start's cross-section is taken to be on it
_TWO_PI = 2.0 * math.pi


class AreaProfile:
    """How much of one polygon one eye sees within bearings up to phi.

    Bearings are measured from ``reference`` (the truck's heading) and lie in
    [-pi, pi]. :meth:`cumulative` gives G(phi), the polygon's area between the rays at
    -pi and phi and within ``radius`` of the eye (up to a constant), and its density
    g(phi) = dG/dphi; :meth:`sectors` the areas within sectors and their slopes.

    Parameters
    ----------
    ring : ndarray of complex, shape (m + 1,)
        The polygon's vertices as x + iy, the first repeated at the end; either
        orientation.
    eye : complex
    radius : float
    reference : float

    Notes
    -----
    Each edge (p, q) adds, with the sign of its sweep seen from the eye, the part of
    triangle (eye, p, q) within the bearings. On a ray at angle phi the triangle
    reaches r(phi) = d / cos(u), u = phi - beta, with d and beta the distance and
    direction of the edge's line, so its area up to phi is the integral of
    min(r, R)^2 / 2, whose antiderivative is d^2/2 tan(u) where r < R, that is
    |u| < gamma = arccos(d / R), and R^2/2 u beyond; the density is
    d^2/2 (1 + tan^2 u) with u limited to +-gamma, which is R^2/2 beyond. Where the
    whole polygon is within range, the limits are left out (and tan, of period pi,
    needs no u wrapped into (-pi/2, pi/2)). An edge whose sweep crosses the direction
    opposite to ``reference`` is split there once, so that no bearing wraps within an
    edge. An edge on a line through the eye has d = 0 and adds nothing.
    """

    def __init__(self, ring: np.ndarray, eye: complex, radius: float, reference: float = 0.0):
        z = (ring - eye) * complex(math.cos(reference), -math.sin(reference))   # the reference along +x
        angle = np.arctan2(z.imag, z.real)
        p, q = z[:-1], z[1:]
        cross = (p.conjugate() * q).imag         # p x q
        edge = q - p
        length = np.maximum(np.abs(edge), 1e-150)   # a zero-length edge (cross = 0) adds nothing; its square stays > 0
        side = np.sign(cross)                    # the eye sees the edge turn left (+1) or right
        beta = np.arctan2(edge.imag, edge.real) - side * (0.5 * math.pi)   # the foot of the line
        # an edge spans the bearings between its ends', which its neighbours share to the last bit; spans are
        # half-open, ending one ulp short, so that at a vertex's bearing one edge adds to the density, not two
        start, end = np.minimum(angle[:-1], angle[1:]), np.maximum(angle[:-1], angle[1:])
        orientation = 1.0 if cross.sum() >= 0.0 else -1.0
        half_d2 = 0.5 * orientation * cross * np.abs(cross) / (length * length)   # d^2 / 2, signed
        if np.subtract(end, start).max() > math.pi:   # seen across the bearing pi: from its end to pi, then on
            over = end - start > math.pi                # from -pi to its start
            start, end = (np.concatenate([np.where(over, end, start), np.full(np.count_nonzero(over), -math.pi)]),
                          np.concatenate([np.where(over, math.pi, np.nextafter(end, -math.inf)),
                                          np.nextafter(start[over], -math.inf)]))   # closed at pi: nothing beyond
            beta, half_d2 = np.concatenate([beta, beta[over] - 2.0 * math.pi]), np.concatenate([half_d2, half_d2[over]])
        else:
            end = np.nextafter(end, -math.inf)
        self._start, self._end, self._beta, self._signed_half_d2 = start, end, beta, half_d2
        self._in_range = float(np.abs(z).max()) <= radius
        if not self._in_range:
            d = np.sqrt(2.0 * np.abs(half_d2))
            self._gamma = np.arccos(np.minimum(d / radius, 1.0))
            self._signed_half_r2 = 0.5 * radius * radius * np.sign(half_d2)
            # a line beyond the range (gamma = 0) has the density R^2/2 everywhere, and d^2/2 tan(0) = 0 anyway
            self._signed_half_d2 = np.where(d < radius, half_d2, self._signed_half_r2)

    def _spans(self, bearings: np.ndarray):
        """Per bearing and edge: the bearing limited to the edge's span, the part of u beyond the
        range (None where all is within it), and tan u (u limited to the range)."""
        within = np.maximum(bearings[:, None], self._start)
        np.minimum(within, self._end, out=within)
        if self._in_range:
            tan = np.subtract(within, self._beta)
            return within, None, np.tan(tan, out=tan)
        u = wrap_angle(within - self._beta)   # in (-pi/2, pi/2) where the edge covers area
        v = np.minimum(np.maximum(u, -self._gamma), self._gamma)
        return within, u - v, np.tan(v)

    def cumulative(self, bearings: np.ndarray) -> np.ndarray:
        """G at ``bearings`` (an array in [-pi, pi], from the reference), in m2, up to a constant
        common to all bearings: its differences are areas."""
        return self.at(bearings).area

    def density(self, bearings: np.ndarray) -> np.ndarray:
        """g = dG/dphi at ``bearings`` (an array in [-pi, pi], from the reference), m2/rad."""
        return self.at(bearings).density()

    def at(self, bearings: np.ndarray) -> "ProfileValues":
        """G at ``bearings`` (an array in [-pi, pi], from the reference), and g at any of them on demand."""
        return ProfileValues(self, bearings, *self._spans(bearings))

    def sectors(self, directions, half_angle: float, slopes: bool = True):
        """Areas within sectors of ``half_angle`` (at most pi/2) about ``directions`` (from the
        reference), and unless ``slopes`` is False their derivatives with respect to the direction."""
        c = np.asarray(directions, dtype=float)
        n = len(c)
        lo, hi = wrap_angle(c - half_angle), wrap_angle(c + half_angle)
        evaluated = self.at(np.concatenate([lo, hi, _HALF_TURNS]))
        area = evaluated.area
        behind = (area[-1] - area[-2]) * (lo > hi)   # a sector across the bearing pi holds G(pi) - G(-pi) more
        inside = area[n:2 * n] - area[:n] + behind
        if not slopes:
            return inside
        density = evaluated.density(np.arange(2 * n))   # the same evaluation's spans, at the sectors' edges
        return inside, density[n:] - density[:n]


class ProfileValues:
    """One evaluation of an :class:`AreaProfile` at an array of bearings: ``area`` holds G there, and
    :meth:`density` gives g at some of them from the same per-edge spans, without evaluating them again.
    """

    __slots__ = ("area", "_profile", "_bearings", "_within", "_tan")

    def __init__(self, profile: AreaProfile, bearings: np.ndarray, within, beyond, tan):
        self._profile, self._bearings, self._within, self._tan = profile, bearings, within, tan
        area = tan @ profile._signed_half_d2
        self.area = area if beyond is None else area + beyond @ profile._signed_half_r2

    def density(self, rows: np.ndarray | None = None) -> np.ndarray:
        """g at the bearings ``rows`` (indices into the bearings evaluated; all of them by default), m2/rad."""
        tan, within, bearings = self._tan, self._within, self._bearings
        if rows is not None:
            tan, within, bearings = tan.take(rows, axis=0), within.take(rows, axis=0), bearings.take(rows)
        g = np.multiply(tan, tan, out=tan if rows is not None else None)   # a taken copy is ours to overwrite
        g += 1.0
        # an edge adds to the density only where the bearing is inside its span (not limited to it)
        g *= within == bearings[:, None]
        return g @ self._profile._signed_half_d2


def polygon_ring(polygon) -> np.ndarray:
    """The vertices of a polygon, shape (m, 2), as the complex ring :class:`AreaProfile` takes."""
    xy = np.asarray(polygon, dtype=float)
    ring = xy[:, 0] + 1j * xy[:, 1]
    return np.concatenate([ring, ring[:1]])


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
    profile = AreaProfile(polygon_ring(polygon), complex(eye[0], eye[1]), radius)
    return profile.sectors(np.atleast_1d(directions), half_angle, slopes=False)


class GazeSearch:
    """The gaze of one sector half-angle that sees most of a polygon: A_max of eq. 5.

    The sectors about a grid of directions in [-pi/2, pi/2] at most ``grid_step``
    apart (by default 5 deg, and at most a sixth of the half-angle: a sector narrower than
    the paper's 30 deg would otherwise slip between grid points), and the sector of the
    driver's gaze, are evaluated in one call of :meth:`AreaProfile.at`, with the slopes
    of their areas (g at the far edge less g at the near edge) at the best grid point and
    its neighbours. The cubic through the
    values and slopes on both sides of the best grid point peaks at the best direction,
    where the area is evaluated exactly.

    When the half-angle is a whole number k of grid steps (30 deg on the 5 deg grid),
    the sectors' edges fall on one lattice of bearings, k steps beyond the grid on
    either side: sector j spans lattice points j to j + 2k, and the grid's 2(n + 1)
    edges take n + 2k + 1 bearings (49 instead of 74 for the default).
    """

    def __init__(self, half_angle: float, grid_step: float | None = None):
        if grid_step is None:
            grid_step = min(GRID_STEP, half_angle / GRID_STEPS_PER_HALF_ANGLE)
        n = int(math.ceil(math.pi / grid_step * (1.0 - 1e-12)))   # a step of pi / n exactly is not split again
        self.half_angle = half_angle
        self.grid = np.linspace(-0.5 * math.pi, 0.5 * math.pi, n + 1)
        self._grid = self.grid.tolist()
        self._step = step = self._grid[1] - self._grid[0]
        m = n + 1
        k = round(half_angle / step)
        if k >= 1 and abs(k * step - half_angle) <= 1e-12 * half_angle:
            beyond = step * np.arange(1, k + 1)
            self._bearings = np.concatenate([self.grid[0] - beyond[::-1], self.grid, self.grid[-1] + beyond])
            self._near, self._far = slice(0, m), slice(2 * k, 2 * k + m)
        else:
            self._bearings = np.concatenate([self.grid - half_angle, self.grid + half_angle])   # within [-pi, pi]
            self._near, self._far = slice(0, m), slice(m, 2 * m)
        # the bearings of the near and far edges of grid points j - 1, j and j + 1, less j
        self._edges_about = np.array([-1, 0, 1, -1, 0, 1]) + np.repeat([self._near.start, self._far.start], 3)
        self._tail = len(self._bearings)   # where the gaze's sector edges and -pi, pi follow

    def __call__(self, profile: AreaProfile, gaze: float) -> tuple[float, float, float]:
        """(direction of A_max, A_max, area of the sector about ``gaze``), directions from the reference."""
        m, h, tail = len(self._grid), self.half_angle, self._tail
        gaze = (gaze + math.pi) % _TWO_PI - math.pi
        lo, hi = (gaze - h + math.pi) % _TWO_PI - math.pi, (gaze + h + math.pi) % _TWO_PI - math.pi
        evaluated = profile.at(np.concatenate([self._bearings, (lo, hi, -math.pi, math.pi)]))
        area = evaluated.area
        seen = float(area[tail + 1] - area[tail]) + (float(area[tail + 3] - area[tail + 2]) if lo > hi else 0.0)
        values = area[self._far] - area[self._near]
        best = int(values.argmax())
        found = self._grid[best], float(values[best]), seen
        # the slopes at the best grid point and its neighbours: g at the far edge less g at the near edge
        j = min(max(best, 1), m - 2)
        density = evaluated.density(self._edges_about + j)
        slopes = (density[3:] - density[:3]).tolist()   # at grid points j - 1, j, j + 1
        left = best if slopes[best - j + 1] > 0.0 else best - 1   # the interval on the rising side of the peak
        if not 0 <= left < m - 1:
            return found
        step = self._step
        tau = _cubic_peak(float(values[left]), float(values[left + 1]), step * slopes[left - j + 1],
                          step * slopes[left - j + 2])
        if tau is None:
            return found
        direction = self._grid[left] + tau * step
        ends = profile.cumulative(np.array([direction - h, direction + h]))
        peak = float(ends[1] - ends[0])
        return (direction, peak, seen) if peak > found[1] else found


def _cubic_peak(f0: float, f1: float, m0: float, m1: float) -> float | None:
    """Where in [0, 1] the cubic with values f0, f1 and slopes m0 > 0 > m1 (per unit interval) at 0 and 1
    peaks; None when the slopes do not bracket a peak."""
    if not (m0 > 0.0 > m1):
        return None
    # its derivative a t^2 + b t + c has c = m0 > 0 and a + b + c = m1 < 0: one root in (0, 1)
    a = 6.0 * (f0 - f1) + 3.0 * (m0 + m1)
    b = 6.0 * (f1 - f0) - 4.0 * m0 - 2.0 * m1
    c = m0
    if abs(a) <= 1e-12 * (abs(b) + abs(c)):
        return -c / b
    q = -0.5 * (b + math.copysign(math.sqrt(max(b * b - 4.0 * a * c, 0.0)), b))
    roots = [r for r in (q / a, c / q if q != 0.0 else -1.0) if 0.0 <= r <= 1.0]
    return roots[0] if roots else None


def distraction_time_limit(speed: float, params: "InattentionParameters") -> float:
    """Longest allowed eyes-off-road time at a speed (inf below the lower speed)."""
    if speed > params.speed_fast:
        return params.warn_time_fast
    if speed >= params.speed_slow:
        return params.warn_time_slow
    return math.inf


@record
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


@record
class InattentionInputs:
    head_yaw: float = quantity(0.0, "rad", "Head yaw relative to the truck, left positive")
    x_rear: float = quantity(0.0, "m", "x of the rear-axle centre")
    y_rear: float = quantity(0.0, "m", "y of the rear-axle centre")
    theta: float = quantity(0.0, "rad", "Heading of the truck")
    u: float = quantity(0.0, "m/s", "Speed of the truck")


@record
class InattentionState:
    s: float | None        # arc length of the eye's closest point at the last step
    eyes_off_since: float | None  # time the gaze left the road, None while on it
    eyes_off_time: float
    warning: bool
    warning_count: int


@record
class InattentionOutputs:
    i_p: float = quantity(0.0, "1", "Inattention index of eq. 5")
    area: float = quantity(0.0, "m2", "A_i: visible road inside the vision sector")
    area_max: float = quantity(0.0, "m2", "A_max: largest A_i over head yaw in [-pi/2, pi/2]")
    attentive_yaw: float = quantity(0.0, "rad", "Head yaw that sees A_max")
    eyes_off_road_time: float = quantity(0.0, "s", "Time the eyes have been off the road")
    warning: bool = quantity(False, None, "Distraction warning (Fig. 15)")
    warning_count: int = quantity(0, None, "Warnings raised so far")


_SIGHT_FIELDS = ("head_yaw", "x_rear", "y_rear", "theta")
_sight_of = operator.attrgetter(*_SIGHT_FIELDS)   # what the areas depend on, besides the last arc length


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
        self.corridor = Corridor.shared(self.path, 0.5 * self.params.lane_width, CORRIDOR_DEVIATION)
        self.gaze_search = GazeSearch(self.params.sector_half_angle)
        self._memo = (None, None)

    def validate(self) -> list[str]:
        problems = super().validate()
        if self.params.speed_slow > self.params.speed_fast:
            problems.append("parameter 'speed_slow' must not exceed 'speed_fast'")
        return problems

    def initial_state(self) -> InattentionState:
        return InattentionState(None, None, 0.0, False, 0)

    def visible_road(self, eye, s_hint: float | None) -> tuple[np.ndarray, float]:
        """The corridor ahead of the eye as a complex ring (:meth:`Corridor.ring`), and the arc length
        where it starts.

        The ring starts at the cross-section through the eye's closest point, which the eye lies on
        (unless it is before the start or beyond the end of the road): the eye is then made a vertex
        of that side, so that its two edges there, on lines through the eye, add nothing and span no
        bearing (not even the one behind the truck, which would need splitting)."""
        closest = self.path.closest_point(eye[0], eye[1], s_hint)
        along = (eye[0] - closest.x) * math.cos(closest.heading) + (eye[1] - closest.y) * math.sin(closest.heading)
        apex = complex(eye[0], eye[1]) if abs(along) < _ON_CROSS_SECTION else None
        return self.corridor.ring(closest, self.params.visibility, apex), closest.s

    def areas(self, eye, theta: float, head_yaw: float, s_hint: float | None = None):
        """(A_i, A_max, yaw of A_max, arc length of the eye) for one gaze."""
        p = self.params
        ring, s_eye = self.visible_road(eye, s_hint)
        profile = AreaProfile(ring, complex(eye[0], eye[1]), p.sector_range, theta)
        best_yaw, a_max, a_i = self.gaze_search(profile, head_yaw)
        return a_i, max(a_max, a_i), best_yaw, s_eye

    def _sight(self, state: InattentionState, inputs: InattentionInputs):
        key = (_sight_of(inputs), state.s)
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
