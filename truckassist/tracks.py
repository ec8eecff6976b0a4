"""Named built-in tracks, and tracks read from CSV files of points or from OpenDRIVE files.

Every component that needs the path selects it the same way, with one string:
a built-in name from :data:`BUILTIN_TRACKS`, the path of a CSV file of x,y points, or an
OpenDRIVE file ``road.xodr[#road=ID|#roads=A,B,C][&lane=N]`` (:mod:`.opendrive`)
(:func:`resolve_track`; :func:`track_lane_width` is the width of an OpenDRIVE lane). Built-in roads are drawn like real ones, from straights,
clothoids and arcs, and sampled every metre.
"""
from __future__ import annotations

import functools
import math
import os

import numpy as np

from .model import InputError, quantity
from .path import MAX_COORDINATE, Path

__all__ = ["BUILTIN_TRACKS", "resolve_track", "track_field", "lane_width_field", "lane_margin", "track_from_curvature",
           "load_track_csv", "resample", "track_lane_width", "is_opendrive"]

SPACING = 1.0  # m between the points of the built-in tracks
MAX_POINTS = 2_000_000  # points of a track after resampling at most (2000 km at 1 m)


def track_field():
    """The ``track`` parameter every component on a path declares."""
    return quantity("day", None, "Built-in track (day, night, straight, curve_r100, lane_change, circuit), CSV file of "
                                 "x,y points, or OpenDRIVE file road.xodr[#road=ID|#roads=A,B,C][&lane=N]")


def lane_width_field():
    return quantity(3.5, "m", "Lane width", low=1.0, high=10.0)


def lane_margin(lane_width: float, vehicle_width: float) -> float:
    """How far the centre of a vehicle may move off the lane's centre line before its side leaves the lane."""
    return 0.5 * (lane_width - vehicle_width)


def track_from_curvature(pieces, spacing: float = SPACING, substeps: int = 20) -> np.ndarray:
    """Points of a road made of pieces ``(length, curvature_start, curvature_end)``.

    Curvature varies linearly along each piece (a straight, an arc or a clothoid).
    Heading is integrated exactly, position with the midpoint rule on ``substeps``
    sub-intervals per point, and the road starts at the origin heading along +x.
    """
    ds = spacing / substeps
    kappa = []
    for length, k0, k1 in pieces:
        n = int(round(length / ds))
        kappa.append(k0 + (k1 - k0) * (np.arange(n) + 0.5) / n)
    kappa = np.concatenate(kappa)
    heading_edges = np.concatenate([[0.0], np.cumsum(kappa * ds)])
    heading_mid = 0.5 * (heading_edges[:-1] + heading_edges[1:])
    xy = np.column_stack([np.cumsum(np.cos(heading_mid) * ds), np.cumsum(np.sin(heading_mid) * ds)])
    xy = np.vstack([[0.0, 0.0], xy])
    return xy[::substeps]


def resample(points: np.ndarray, spacing: float, closed: bool = False) -> np.ndarray:
    """Points at even arc-length ``spacing`` along the polyline through ``points``."""
    p = np.vstack([points, points[:1]]) if closed else np.asarray(points, dtype=float)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    n = max(int(round(s[-1] / spacing)), 2)
    s_new = np.linspace(0.0, s[-1], n + 1)
    if closed:
        s_new = s_new[:-1]
    return np.column_stack([np.interp(s_new, s, p[:, 0]), np.interp(s_new, s, p[:, 1])])


def _straight() -> Path:
    return Path(track_from_curvature([(1000.0, 0.0, 0.0)]), name="straight")


def _curve_r100() -> Path:
    quarter = 0.5 * math.pi * 100.0
    return Path(track_from_curvature([(100.0, 0.0, 0.0), (quarter, 0.01, 0.01), (150.0, 0.0, 0.0)]), name="curve_r100")


def _lane_change() -> Path:
    # a 3.5 m shift to the left over 80 m with a half-cosine profile, between straights
    x = np.arange(0.0, 500.0 + 0.05, 0.1)
    shift = np.clip((x - 200.0) / 80.0, 0.0, 1.0)
    y = 3.5 * 0.5 * (1.0 - np.cos(math.pi * shift))
    return Path(resample(np.column_stack([x, y]), SPACING), name="lane_change")


def _circuit() -> Path:
    # a closed stadium: two 300 m straights joined by half circles of 120 m radius,
    # sampled analytically so that it closes exactly
    r, straight = 120.0, 300.0
    arc = math.pi * r
    length = 2.0 * (straight + arc)
    s = np.arange(0.0, length, SPACING)
    x, y = np.empty_like(s), np.empty_like(s)
    for lo, hi, fn in [
        (0.0, straight, lambda t: (t, 0.0 * t)),
        (straight, straight + arc, lambda t: (straight + r * np.sin(t / r), r - r * np.cos(t / r))),
        (straight + arc, 2 * straight + arc, lambda t: (straight - t, 2.0 * r + 0.0 * t)),
        (2 * straight + arc, length, lambda t: (-r * np.sin(t / r), r + r * np.cos(t / r))),
    ]:
        m = (s >= lo) & (s < hi)
        x[m], y[m] = fn(s[m] - lo)
    return Path(np.column_stack([x, y]), closed=True, name="circuit")


def _clothoid_curve(radius: float, arc: float, transition: float):
    k = 1.0 / radius
    return [(transition, 0.0, k), (arc, k, k), (transition, k, 0.0)]


def _day() -> Path:
    # rural road with sweeping curves (radii 250-450 m), about 3.2 km
    pieces = [(150.0, 0.0, 0.0), *_clothoid_curve(400.0, 220.0, 70.0), (180.0, 0.0, 0.0),
              *_clothoid_curve(-300.0, 260.0, 70.0), (120.0, 0.0, 0.0),
              *_clothoid_curve(250.0, 230.0, 60.0), (200.0, 0.0, 0.0),
              *_clothoid_curve(-450.0, 300.0, 80.0), (160.0, 0.0, 0.0),
              *_clothoid_curve(300.0, 200.0, 60.0), (550.0, 0.0, 0.0)]
    return Path(track_from_curvature(pieces), name="day")


def _night() -> Path:
    # tighter road (radii 120-200 m) with short straights, about 2.2 km
    pieces = [(100.0, 0.0, 0.0), *_clothoid_curve(150.0, 160.0, 50.0), (80.0, 0.0, 0.0),
              *_clothoid_curve(-120.0, 180.0, 45.0), (60.0, 0.0, 0.0),
              *_clothoid_curve(200.0, 200.0, 50.0), (90.0, 0.0, 0.0),
              *_clothoid_curve(-140.0, 220.0, 45.0), (70.0, 0.0, 0.0),
              *_clothoid_curve(160.0, 150.0, 50.0), (400.0, 0.0, 0.0)]
    return Path(track_from_curvature(pieces), name="night")


BUILTIN_TRACKS = {
    "day": _day,
    "night": _night,
    "straight": _straight,
    "curve_r100": _curve_r100,
    "lane_change": _lane_change,
    "circuit": _circuit,
}


def load_track_csv(filename: str) -> Path:
    """A track from a CSV file of x,y points in metres, one point per line.

    The two numbers are separated by a comma, or by a semicolon, as spreadsheets with a
    decimal comma write them (``1,5;2,25``: their commas are then read as decimal points).
    A header line is allowed. The track is closed when its last point repeats the
    first (within 1 mm). Points are resampled at even spacing (their median spacing)
    because eq. 4 assumes evenly spaced points.
    """
    try:
        with open(filename, encoding="utf-8") as f:
            lines = [(number, line.strip()) for number, line in enumerate(f, start=1) if line.strip()]
    except OSError as e:
        raise InputError(f"track file '{filename}': {e.strerror}") from None
    except UnicodeDecodeError:
        raise InputError(f"track file '{filename}': not a text file of x,y points") from None
    rows, numbers = [], []     # the points, and the lines of the file they are on
    for k, (number, line) in enumerate(lines):
        fields = line.replace(",", ".").split(";") if ";" in line else line.split(",")
        try:
            x, y = float(fields[0]), float(fields[1])
        except (ValueError, IndexError):
            if k == 0:
                continue  # header
            raise InputError(f"track file '{filename}', line {number}: expected two numbers x,y, got '{line}'") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise InputError(f"track file '{filename}', line {number}: x,y must be finite numbers, got '{line}'")
        if abs(x) > MAX_COORDINATE or abs(y) > MAX_COORDINATE:   # before their differences overflow
            raise InputError(f"track file '{filename}', line {number}: coordinates beyond {MAX_COORDINATE:g} m, "
                             f"got '{line}'")
        rows.append([x, y])
        numbers.append(number)
    points = np.array(rows)
    if len(points) < 3:
        raise InputError(f"track file '{filename}': needs at least 3 points, has {len(points)}")
    closed = bool(np.hypot(*(points[-1] - points[0])) < 1e-3)
    if closed:
        points = points[:-1]
    steps = np.hypot(*np.diff(points, axis=0).T)
    if np.any(steps <= 0.0):
        i = int(np.argmax(steps <= 0.0))
        raise InputError(f"track file '{filename}': points on lines {numbers[i]} and {numbers[i + 1]} coincide")
    spacing = float(np.median(steps))
    total = float(np.sum(steps)) + (float(np.hypot(*(points[0] - points[-1]))) if closed else 0.0)
    if not math.isfinite(total) or total / spacing > MAX_POINTS:
        raise InputError(f"track file '{filename}': resampled at its median spacing of {spacing:g} m the track would "
                         f"be {total / spacing:.3g} points (at most {MAX_POINTS}); its points are too unevenly spaced")
    return Path(resample(points, spacing, closed), closed=closed, name=os.path.basename(filename))


def is_opendrive(spec: str) -> bool:
    return spec.partition("#")[0].lower().endswith(".xodr")


@functools.lru_cache(maxsize=32)
def _cached(spec: str, mtime: float):
    if spec in BUILTIN_TRACKS:
        return BUILTIN_TRACKS[spec]()
    if is_opendrive(spec):
        from .opendrive import load_track_xodr

        return load_track_xodr(spec)
    return load_track_csv(spec)


def _load(spec: str):
    if spec in BUILTIN_TRACKS:
        return _cached(spec, 0.0)
    filename = spec.partition("#")[0] if is_opendrive(spec) else spec
    try:
        mtime = os.path.getmtime(filename)
    except OSError:
        names = ", ".join(BUILTIN_TRACKS)
        raise InputError(f"track '{spec}' is neither a built-in track ({names}) nor a readable CSV or OpenDRIVE "
                         f"file") from None
    return _cached(spec, mtime)


def resolve_track(spec: str) -> Path:
    """The track named by ``spec``: a built-in name, else an OpenDRIVE (``.xodr``) or CSV file path.

    Paths are cached per process (all FMUs of a process share them); a file is read
    again when it changes.
    """
    loaded = _load(spec)
    return loaded.path if is_opendrive(spec) else loaded


def track_lane_width(spec: str) -> float | None:
    """The narrowest width of the lane an OpenDRIVE track follows; None for other tracks (they have none)."""
    return _load(spec).lane_width if is_opendrive(spec) else None
