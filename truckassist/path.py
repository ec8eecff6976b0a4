"""A path given as an ordered list of points (paper section b, Fig. 6, eq. 4).

:class:`Path` holds the points, their arc length, the tangent heading and the
curvature of eq. 4 at every point, and finds the closest point ``h_d`` to the truck.
The search follows progress along the path: it looks only in a window around the
arc length found at the previous step, so it stays on the right branch of a closed
track or of a road that passes near itself.
"""
from __future__ import annotations

import bisect
import functools
import math

import numpy as np

from .model import InputError, record

__all__ = ["Path", "Corridor", "PathPoint", "TrackingErrors", "curvature_eq4", "wrap_angle", "tracking_errors", "beside"]

MAX_COORDINATE = 1e9  # m: beyond, the squares and cubes of eq. 4 leave the range of doubles

# Window of the progress-following search, in metres of arc length around the last hit.
SEARCH_BEHIND = 10.0
SEARCH_AHEAD = 40.0

_TWO_PI = 2.0 * math.pi


def wrap_angle(angle):
    """Angle (or array of angles) wrapped into [-pi, pi); a float stays a float."""
    if isinstance(angle, float):
        return (angle + math.pi) % _TWO_PI - math.pi
    return (np.asarray(angle) + math.pi) % _TWO_PI - math.pi


def beside(x, y, heading, lateral):
    """The point ``lateral`` metres left (negative: right) of (x, y) across the heading: lane edges and lane
    centres beside a reference line (arrays; the corridor keeps its own complex form for speed)."""
    return x - lateral * np.sin(heading), y + lateral * np.cos(heading)


def curvature_eq4(points: np.ndarray, closed: bool = False) -> np.ndarray:
    """Signed curvature at every point by eq. 4 with the paper's central differences.

    Upsilon(k) = |P'(k) x P''(k)| / |P'(k)|^3 with P'(k) = (P(k+1) - P(k-1)) / (2 Ts) and
    P''(k) = (P(k+1) - 2 P(k) + P(k-1)) / Ts^2. The sampling interval Ts cancels, so only
    the points matter; they should be about evenly spaced. The sign (left turn
    positive) is kept; eq. 4 is its absolute value. The end points of an open path
    take the value of their neighbour.
    """
    p = np.asarray(points, dtype=float)
    if closed:
        prev, nxt = np.roll(p, 1, axis=0), np.roll(p, -1, axis=0)
    else:
        prev, nxt = p[:-2], p[2:]
        p = p[1:-1]
    d1 = 0.5 * (nxt - prev)
    d2 = nxt - 2.0 * p + prev
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    kappa = cross / np.maximum(np.hypot(d1[:, 0], d1[:, 1]), 1e-12) ** 3
    if not closed:
        kappa = np.concatenate([kappa[:1], kappa, kappa[-1:]])
    return kappa


@record
class PathPoint:
    """A point on the path: arc length, position, tangent heading and curvature."""

    s: float
    x: float
    y: float
    heading: float
    curvature: float


@record
class TrackingErrors:
    """The errors of Fig. 6 between the truck's point h and the closest point h_d."""

    closest: PathPoint
    x_err: float        # x~ = x_p(s_d) - x
    y_err: float        # y~ = y_p(s_d) - y
    rho: float          # distance |h_d - h| (the paper's rho~ = -rho)
    heading_err: float  # theta~ = theta_p(s_d) - theta, wrapped
    lateral: float      # signed offset of h from the path, left positive


class Path:
    """An ordered list of points in the plane, open or closed.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        The points, in order of travel, about evenly spaced. For a closed path the
        last point must not repeat the first.
    closed : bool
        Whether the path runs from the last point back to the first.
    name : str
        For messages.
    """

    def __init__(self, points, closed: bool = False, name: str = "path"):
        p = np.array(points, dtype=float)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
            raise InputError(f"track '{name}': needs at least 3 points given as x, y")
        if not np.all(np.isfinite(p)):
            raise InputError(f"track '{name}': points must be finite numbers")
        if np.any(np.abs(p) > MAX_COORDINATE):
            raise InputError(f"track '{name}': coordinates beyond {MAX_COORDINATE:g} m (roads lie within a few "
                             f"thousand kilometres of their origin)")
        seg = (np.roll(p, -1, axis=0) - p) if closed else np.diff(p, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        if np.any(seg_len <= 0.0):
            i = int(np.argmax(seg_len <= 0.0))
            raise InputError(f"track '{name}': points {i} and {(i + 1) % len(p)} coincide")
        self.name = name
        self.closed = closed
        self.points = p
        self._seg = seg
        self._seg_len = seg_len
        self.s = np.concatenate([[0.0], np.cumsum(seg_len)])  # arc length at each point (and at the closing point)
        self.length = float(self.s[-1])
        if closed:
            tangent = np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)
        else:
            tangent = np.gradient(p, axis=0)
        heading = np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]))
        self.curvature = curvature_eq4(p, closed)
        if closed:  # repeat the first point's values at the closing point, one turn further
            heading = np.concatenate([heading, [heading[0] + 2.0 * math.pi * round((heading[-1] - heading[0]) / (2.0 * math.pi))]])
            curvature = np.concatenate([self.curvature, self.curvature[:1]])
            vertices = np.vstack([p, p[:1]])
        else:
            curvature, vertices = self.curvature, p
        self._heading = heading
        self._curv_ext = curvature
        self._vertices = vertices
        for array in (self.points, self.s, self.curvature, self._heading, self._seg, self._seg_len):
            array.setflags(write=False)
        # the same as plain floats, for the work of one step on one point: indexing numpy
        # arrays element by element costs more than the arithmetic done with the elements
        self._xs, self._ys = vertices[:, 0].tolist(), vertices[:, 1].tolist()
        self._dxs, self._dys = seg[:, 0].tolist(), seg[:, 1].tolist()
        self._lengths, self._squared_lengths = seg_len.tolist(), (seg_len ** 2).tolist()
        self._arcs, self._headings, self._curvatures = self.s.tolist(), heading.tolist(), curvature.tolist()
        self._last_segment = len(seg) - 1

    @property
    def n_segments(self) -> int:
        return len(self._seg)

    def __repr__(self) -> str:
        kind = "closed" if self.closed else "open"
        return f"Path({self.name!r}, {len(self.points)} points, {kind}, {self.length:.1f} m)"

    def _wrap_s(self, s):
        if isinstance(s, float):
            return s % self.length if self.closed else min(max(s, 0.0), self.length)
        return np.mod(s, self.length) if self.closed else np.clip(s, 0.0, self.length)

    def sample(self, s):
        """Position, tangent heading and curvature at arc lengths ``s`` (scalars or arrays).

        Values are interpolated linearly between points. On an open path ``s`` is
        clipped to [0, length]; on a closed one it wraps.
        """
        s = self._wrap_s(np.asarray(s, dtype=float))
        i = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, self.n_segments - 1)
        t = (s - self.s[i]) / self._seg_len[i]
        x = self._vertices[i, 0] + t * self._seg[i, 0]
        y = self._vertices[i, 1] + t * self._seg[i, 1]
        heading = self._heading[i] + t * (self._heading[i + 1] - self._heading[i])
        curvature = self._curv_ext[i] + t * (self._curv_ext[i + 1] - self._curv_ext[i])
        return x, y, heading, curvature

    def segment_at(self, s: float) -> int:
        """Index of the segment that arc length ``s`` (wrapped or clipped onto the path) lies on."""
        return self._segment_of(self._wrap_s(float(s)))

    def _segment_of(self, s: float) -> int:
        """:meth:`segment_at` of an arc length already on the path."""
        return min(max(bisect.bisect_right(self._arcs, s) - 1, 0), self._last_segment)

    def point_at(self, s: float) -> PathPoint:
        """The :class:`PathPoint` at arc length ``s`` (wrapped or clipped as in :meth:`sample`)."""
        s = self._wrap_s(float(s))
        i = self._segment_of(s)
        return self._point_on(i, (s - self._arcs[i]) / self._lengths[i])

    def _point_on(self, i: int, t: float) -> PathPoint:
        """The point at parameter ``t`` in [0, 1] of segment ``i``."""
        s = self._arcs[i] + t * self._lengths[i]
        heading, curvature = self._headings, self._curvatures
        return PathPoint(s if s < self.length or not self.closed else s - self.length,
                         self._xs[i] + t * self._dxs[i], self._ys[i] + t * self._dys[i],
                         (heading[i] + t * (heading[i + 1] - heading[i]) + math.pi) % _TWO_PI - math.pi,
                         curvature[i] + t * (curvature[i + 1] - curvature[i]))

    def closest_point(self, x: float, y: float, s_hint: float | None = None) -> PathPoint:
        """The point of the path closest to (x, y).

        With ``s_hint`` (the arc length found at the previous step) the search follows
        progress: from the segment at ``s_hint`` it walks along the path, forward or
        back, as long as the nearest point is the segment's end, but not beyond ``SEARCH_BEHIND``
        metres before it and ``SEARCH_AHEAD`` metres after it. Without it, the whole
        path is searched.
        """
        if s_hint is None:
            return self._closest_of_all(x, y)
        n, lengths = self._last_segment + 1, self._lengths
        s_hint = self._wrap_s(float(s_hint))
        i = self._segment_of(s_hint)
        project = self._project
        t = project(i, x, y)
        if t >= 1.0:
            reach = self._arcs[i + 1] - s_hint   # from the hint to the start of the next segment
            # at t = 1 the point is nearest the next segment's start, so the next segment is never farther
            while reach < SEARCH_AHEAD and (i + 1 < n or self.closed):
                i = i + 1 if i + 1 < n else 0
                t = project(i, x, y)
                reach += lengths[i]
                if t < 1.0:
                    break
        elif t <= 0.0:
            reach = s_hint - self._arcs[i]       # from the end of the previous segment to the hint
            while reach < SEARCH_BEHIND and (i > 0 or self.closed):
                i = i - 1 if i > 0 else n - 1
                t = project(i, x, y)
                reach += lengths[i]
                if t > 0.0:
                    break
        return self._point_on(i, t)

    def _project(self, i: int, x: float, y: float) -> float:
        """The parameter in [0, 1] of the point of segment ``i`` closest to (x, y)."""
        t = ((x - self._xs[i]) * self._dxs[i] + (y - self._ys[i]) * self._dys[i]) / self._squared_lengths[i]
        return 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)

    def _closest_of_all(self, x: float, y: float) -> PathPoint:
        px = x - self._vertices[:-1, 0]
        py = y - self._vertices[:-1, 1]
        dx, dy = self._seg[:, 0], self._seg[:, 1]
        t = np.clip((px * dx + py * dy) / (self._seg_len ** 2), 0.0, 1.0)
        k = int(np.argmin((px - t * dx) ** 2 + (py - t * dy) ** 2))
        return self._point_on(k, float(t[k]))

    def headings(self) -> np.ndarray:
        """Tangent heading at every point (and, for a closed path, at the closing point), unwrapped."""
        return self._heading


class Corridor:
    """The lane corridor of a path: polygons of its edges between two arc lengths.

    The lane's edges run ``half_width`` left and right of the path. A polygon's vertices
    are the edges' points at its two ends and at points of the path between (knots),
    chosen once, each as far from the one before as it can be while the chords of both
    edges stay within ``deviation`` of the edges at every point of the path and half way
    between (:func:`_knots`); on a straight there are none.

    Parameters
    ----------
    path : Path
    half_width : float
        Half the lane width, m.
    deviation : float
        Largest distance between a chord and the edge it stands for, m.
    """

    def __init__(self, path: Path, half_width: float, deviation: float = 0.01):
        self.path = path
        self.half_width = half_width
        heading = path.headings()
        points = np.vstack([path.points, path.points[:1]]) if path.closed else path.points
        centre = points[:, 0] + 1j * points[:, 1]
        # the edges at every point and half way between (the headings there interpolated as in sample())
        half_way = 0.5 * (centre[:-1] + centre[1:])
        fine_centre = np.empty(2 * len(centre) - 1, dtype=complex)
        fine_centre[0::2], fine_centre[1::2] = centre, half_way
        fine_heading = np.interp(np.arange(len(fine_centre)) / 2.0, np.arange(len(heading)), heading)
        fine_normal = 1j * half_width * np.exp(1j * fine_heading)
        left, right = fine_centre + fine_normal, fine_centre - fine_normal
        knots = _knots([left, right], deviation)[1:-1]
        s, at = path.s[knots], 2 * knots          # the knots' arc lengths, and where they are in the edges
        if path.closed:  # two turns, for corridors across the closing point (the first point again)
            s, at = np.concatenate([s, [path.length], s + path.length]), np.concatenate([at, [0], at])
        self._knots = s.tolist()
        self._left = left[at]
        self._right = right[at][::-1]
        for array in (self._left, self._right):
            array.setflags(write=False)   # shared (:meth:`shared`): nobody may change it

    @staticmethod
    @functools.lru_cache(maxsize=32)
    def shared(path: Path, half_width: float, deviation: float = 0.01) -> "Corridor":
        """The corridor of these arguments, made once per process: finding the knots of a long road takes
        tens of milliseconds, which every run of a sweep (every reset of an FMU) would pay again."""
        return Corridor(path, half_width, deviation)

    def ring(self, start: "float | PathPoint", length: float, apex: complex | None = None) -> np.ndarray:
        """The corridor from ``start`` over ``length`` metres of path (at most to the end of an open
        path, at most one turn of a closed one) as complex vertices x + iy: the left edge forward,
        the right edge backward, ``apex`` if given (a point on the start's cross-section, such as
        the eye whose closest point is ``start``), and the first vertex again. ``start`` is an arc
        length, or the path's point there (as :meth:`Path.closest_point` gives it: not evaluated again)."""
        path = self.path
        start_point = start if isinstance(start, PathPoint) else None
        s_start = start_point.s if start_point is not None else float(start)
        if path.closed:
            s_start = s_start % path.length
            s_end = s_start + min(length, path.length * (1.0 - 1e-9))
        else:
            s_start = min(max(s_start, 0.0), path.length)
            s_end = min(s_start + max(length, 0.0), path.length)
        first = bisect.bisect_right(self._knots, s_start)
        last = bisect.bisect_left(self._knots, s_end)
        left_start, right_start = self._edge_points(start_point or path.point_at(s_start))
        left_end, right_end = self._edge_points(path.point_at(s_end))
        n = len(self._knots)
        closing = (right_start, left_start) if apex is None else (right_start, apex, left_start)
        return np.concatenate([(left_start,), self._left[first:last], (left_end, right_end),
                               self._right[n - last:n - first], closing])

    def polygon(self, s_start: float, length: float) -> np.ndarray:
        """The vertices of :meth:`ring` as an array of shape (m, 2), without the repeated first one."""
        ring = self.ring(s_start, length)[:-1]
        return np.column_stack([ring.real, ring.imag])

    def _edge_points(self, p: PathPoint) -> tuple[complex, complex]:
        centre = complex(p.x, p.y)
        normal = 1j * self.half_width * complex(math.cos(p.heading), math.sin(p.heading))
        return centre + normal, centre - normal


def _knots(edges: list[np.ndarray], deviation: float) -> np.ndarray:
    """The points (indices k into ``edges[e][2 k]``; the odd entries lie half way between) where the chords of
    every edge start and end: the first and the last point, and each other one as far from the one before as
    the chords' distance from the edge points they pass stays within ``deviation`` (found by doubling, then
    bisection)."""
    n = (len(edges[0]) + 1) // 2

    def fits(a: int, b: int) -> bool:
        for edge in edges:
            start, chord = edge[2 * a], edge[2 * b] - edge[2 * a]
            between = edge[2 * a + 1:2 * b]
            if np.abs(((between - start) * chord.conjugate()).imag).max(initial=0.0) > deviation * abs(chord):
                return False
        return True

    knots = [0]
    while knots[-1] < n - 1:
        a, step = knots[-1], 1
        while a + 2 * step <= n - 1 and fits(a, a + 2 * step):
            step *= 2
        good, bad = a + step, min(a + 2 * step, n)      # good fits (a chord to the next point always does)
        while bad - good > 1:
            middle = (good + bad) // 2
            good, bad = (middle, bad) if fits(a, middle) else (good, middle)
        knots.append(good)
    return np.array(knots)


def tracking_errors(path: Path, x: float, y: float, theta: float, s_hint: float | None = None) -> TrackingErrors:
    """The errors of Fig. 6 for the point h = (x, y) with heading ``theta``."""
    c = path.closest_point(x, y, s_hint)
    x_err, y_err = c.x - x, c.y - y
    lateral = math.cos(c.heading) * (-y_err) - math.sin(c.heading) * (-x_err)
    return TrackingErrors(c, x_err, y_err, math.hypot(x_err, y_err),
                          float(wrap_angle(c.heading - theta)), lateral)
