"""A path given as an ordered list of points (paper section b, Fig. 6, eq. 4).

:class:`Path` holds the points, their arc length, the tangent heading and the
curvature of eq. 4 at every point, and finds the closest point ``h_d`` to the truck.
The search follows progress along the path: it looks only in a window around the
arc length found at the previous step, so it stays on the right branch of a closed
track or of a road that passes near itself.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .model import InputError

__all__ = ["Path", "PathPoint", "TrackingErrors", "curvature_eq4", "wrap_angle", "tracking_errors"]

MAX_COORDINATE = 1e9  # m: beyond, the squares and cubes of eq. 4 leave the range of doubles

# Window of the progress-following search, in metres of arc length around the last hit.
SEARCH_BEHIND = 10.0
SEARCH_AHEAD = 40.0


def wrap_angle(angle):
    """Angle (or array of angles) wrapped into [-pi, pi)."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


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


@dataclass(frozen=True)
class PathPoint:
    """A point on the path: arc length, position, tangent heading and curvature."""

    s: float
    x: float
    y: float
    heading: float
    curvature: float


@dataclass(frozen=True)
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
        self._s_two_turns = np.concatenate([self.s, self.s[1:] + self.length]) if closed else self.s
        for array in (self.points, self.s, self.curvature, self._heading, self._seg, self._seg_len):
            array.setflags(write=False)

    @property
    def n_segments(self) -> int:
        return len(self._seg)

    def __repr__(self) -> str:
        kind = "closed" if self.closed else "open"
        return f"Path({self.name!r}, {len(self.points)} points, {kind}, {self.length:.1f} m)"

    def _wrap_s(self, s):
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

    def point_at(self, s: float) -> PathPoint:
        """The :class:`PathPoint` at arc length ``s``."""
        x, y, heading, curvature = self.sample(s)
        return PathPoint(float(self._wrap_s(s)), float(x), float(y), float(wrap_angle(heading)), float(curvature))

    def _candidate_segments(self, s_hint: float | None) -> np.ndarray:
        if s_hint is None:
            return np.arange(self.n_segments)
        lo, span = s_hint - SEARCH_BEHIND, SEARCH_BEHIND + SEARCH_AHEAD
        if self.closed:
            if span >= self.length:
                return np.arange(self.n_segments)
            lo = lo % self.length
            i0 = int(np.searchsorted(self._s_two_turns, lo, side="right")) - 1
            i1 = int(np.searchsorted(self._s_two_turns, lo + span, side="left"))
            return np.arange(i0, i1) % self.n_segments
        i0 = max(int(np.searchsorted(self.s, lo, side="right")) - 1, 0)
        i1 = min(int(np.searchsorted(self.s, lo + span, side="left")), self.n_segments)
        return np.arange(min(i0, i1 - 1), i1)

    def closest_point(self, x: float, y: float, s_hint: float | None = None) -> PathPoint:
        """The point of the path closest to (x, y).

        With ``s_hint`` (the arc length found at the previous step) only the segments
        from ``SEARCH_BEHIND`` metres before it to ``SEARCH_AHEAD`` metres after it are
        searched; without it, the whole path.
        """
        idx = self._candidate_segments(s_hint)
        px = x - self._vertices[idx, 0]
        py = y - self._vertices[idx, 1]
        dx, dy = self._seg[idx, 0], self._seg[idx, 1]
        t = np.clip((px * dx + py * dy) / (self._seg_len[idx] ** 2), 0.0, 1.0)
        dist2 = (px - t * dx) ** 2 + (py - t * dy) ** 2
        k = int(np.argmin(dist2))
        i, tk = int(idx[k]), float(t[k])
        s = float(self.s[i] + tk * self._seg_len[i])
        heading = self._heading[i] + tk * (self._heading[i + 1] - self._heading[i])
        curvature = self._curv_ext[i] + tk * (self._curv_ext[i + 1] - self._curv_ext[i])
        return PathPoint(s if s < self.length or not self.closed else s - self.length,
                         float(self._vertices[i, 0] + tk * dx[k]), float(self._vertices[i, 1] + tk * dy[k]),
                         float(wrap_angle(heading)), float(curvature))

    def corridor(self, s_start: float, length: float, half_width: float, spacing: float = 1.0) -> np.ndarray:
        """Outline of the lane corridor from ``s_start`` over ``length`` metres of path.

        Returns the polygon vertices, shape (m, 2), counter-clockwise: the left edge
        forward, then the right edge backward. Edges are chords of the lane edges at
        about ``spacing`` metres.
        """
        if not self.closed:
            length = min(length, self.length - s_start)
        n = max(int(math.ceil(length / spacing)), 1) + 1
        s = s_start + np.linspace(0.0, max(length, 1e-6), n)
        x, y, heading, _ = self.sample(s)
        nx, ny = -np.sin(heading) * half_width, np.cos(heading) * half_width
        left = np.column_stack([x + nx, y + ny])
        right = np.column_stack([x - nx, y - ny])
        return np.vstack([left, right[::-1]])


def tracking_errors(path: Path, x: float, y: float, theta: float, s_hint: float | None = None) -> TrackingErrors:
    """The errors of Fig. 6 for the point h = (x, y) with heading ``theta``."""
    c = path.closest_point(x, y, s_hint)
    x_err, y_err = c.x - x, c.y - y
    lateral = math.cos(c.heading) * (-y_err) - math.sin(c.heading) * (-x_err)
    return TrackingErrors(c, x_err, y_err, math.hypot(x_err, y_err),
                          float(wrap_angle(c.heading - theta)), lateral)
