"""ASAM OpenDRIVE 1.4-1.8 roads as tracks: the plan view's reference line and one driving lane.

A track ``road.xodr`` (optionally ``road.xodr#road=ID``, ``#roads=A,B,C``, ``&lane=N``) is the
centre line of one lane along a chain of roads:

- **the chain**: from road ``ID`` (default: the first road of the file), on along the road
  links (``<successor>``, or ``<predecessor>`` on a road driven against its reference line,
  with the contact point saying which way the next road is driven) until a link ends, leads
  into a junction, or returns to the first road (the track is then closed); or exactly the
  roads ``A,B,C``, each linked to the one before;
- **the lane**: ``N`` on the first road (default -1, the first lane right of the reference
  line, where traffic keeps right; +1 on a road whose ``rule`` is ``LHT``); on a road driven
  against its reference line the lane on the same side of the truck, ``-N``;
- **the geometry**: every ``<geometry>`` of the plan view (line, arc, spiral, poly3,
  paramPoly3), evaluated at most 0.5 m apart, moved sideways by ``<laneOffset>`` and the
  widths of the lanes between the reference line and the lane's centre (``<width>`` records
  of each ``<laneSection>``). Elevation, superelevation and lane borders (``<border>``) are
  not read: the models are planar.

The points are resampled 1 m apart, as the built-in roads are; :attr:`OpenDriveTrack.lane_width`
is the narrowest width of the lane along the chain, which the project's ``--track`` gives the
components as their ``lane_width``.

Positions on a spiral (curvature linear in s) are integrated with 8-point Gauss-Legendre per
interval, on poly3 and paramPoly3 the arc length likewise; lines and arcs are closed forms.
Only the standard library and numpy are used: this module runs inside the FMUs.
"""
from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from .model import InputError
from .path import Path, beside

__all__ = ["OpenDriveTrack", "load_track_xodr", "read_roads", "Road", "reference_line", "split_spec"]

MAX_GAP = 0.1           # m between the end of a geometry or road and the start of the next, at most
SAMPLE_STEP = 0.5       # m between evaluated points of a geometry, at most
TRACK_SPACING = 1.0     # m between the track's points
CLOSING_GAP = 0.05      # m: a chain that ends this close to where it began is closed
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(8)


@dataclass(frozen=True)
class Geometry:
    """One ``<geometry>`` of a plan view: its start (s, x, y, hdg), length, kind and coefficients."""
    s: float
    x: float
    y: float
    hdg: float
    length: float
    kind: str
    values: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Polynomial:
    """``a + b ds + c ds^2 + d ds^3`` from ``start`` on (an absolute s of its road)."""
    start: float
    a: float
    b: float
    c: float
    d: float

    def __call__(self, s):
        ds = s - self.start
        return self.a + ds * (self.b + ds * (self.c + ds * self.d))


@dataclass(frozen=True)
class Link:
    element_type: str
    element_id: str
    contact_point: str | None


@dataclass
class Road:
    """What a track needs of one ``<road>``."""
    id: str
    length: float
    rule: str
    geometries: list[Geometry]
    lane_offsets: list[Polynomial]
    sections: list[tuple[float, dict[int, list[Polynomial]], dict[int, tuple[int | None, int | None]]]]
    # (s, lane id -> width records, lane id -> the ids of its predecessor and successor lanes)
    predecessor: Link | None
    successor: Link | None


@dataclass(frozen=True)
class OpenDriveTrack:
    path: Path
    lane_width: float
    roads: tuple[str, ...]
    lane: int


def split_spec(spec: str) -> tuple[str, dict[str, str]]:
    """``file.xodr#road=1&lane=-1`` -> (``file.xodr``, {'road': '1', 'lane': '-1'})."""
    filename, _, fragment = spec.partition("#")
    options = {}
    for item in filter(None, fragment.split("&")):
        key, sep, value = item.partition("=")
        if not sep or key not in ("road", "roads", "lane"):
            raise InputError(f"track '{spec}': unknown option '{item}' (road=ID, roads=A,B,C, lane=N)")
        options[key] = value
    if "road" in options and "roads" in options:
        raise InputError(f"track '{spec}': give road= or roads=, not both")
    return filename, options


# ---- reading ----

def _number(element, name: str, where: str, default: float | None = None) -> float:
    text = element.get(name)
    if text is None:
        if default is not None:
            return default
        raise InputError(f"{where}: <{element.tag}> has no attribute '{name}'")
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{where}: <{element.tag}> {name}='{text}' is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{where}: <{element.tag}> {name}='{text}' is not finite")
    return value


def _polynomials(elements, where: str, start: float = 0.0, offset_name: str = "sOffset") -> list[Polynomial]:
    found = [Polynomial(start + _number(e, offset_name, where, 0.0 if offset_name == "sOffset" else None),
                        *(_number(e, k, where, 0.0) for k in "abcd")) for e in elements]
    return sorted(found, key=lambda p: p.start)


def _geometry(element, where: str) -> Geometry:
    start = tuple(_number(element, k, where) for k in ("s", "x", "y", "hdg", "length"))
    children = [c for c in element if c.tag != "userData"]
    if len(children) != 1:
        raise InputError(f"{where}: <geometry s='{element.get('s')}'> needs one of line, arc, spiral, poly3, paramPoly3")
    kind = children[0]
    where = f"{where}, <geometry s='{element.get('s')}'>"
    names = {"line": (), "arc": ("curvature",), "spiral": ("curvStart", "curvEnd"), "poly3": tuple("abcd"),
             "paramPoly3": ("aU", "bU", "cU", "dU", "aV", "bV", "cV", "dV")}
    if kind.tag not in names:
        raise InputError(f"{where}: unsupported geometry <{kind.tag}> (line, arc, spiral, poly3, paramPoly3)")
    values = {k: _number(kind, k, where) for k in names[kind.tag]}
    if kind.tag == "paramPoly3":
        p_range = kind.get("pRange", "normalized")
        if p_range not in ("normalized", "arcLength"):
            raise InputError(f"{where}: <paramPoly3> pRange='{p_range}' (normalized or arcLength)")
        values["pRange"] = p_range
    if start[4] <= 0.0:
        raise InputError(f"{where}: length must be positive")
    return Geometry(*start, kind=kind.tag, values=values)


def _lane_id(text: str | None, where: str) -> int:
    try:
        return int(text)
    except (TypeError, ValueError):
        raise InputError(f"{where}: lane id '{text}' is not an integer") from None


def _link(element, tag: str) -> Link | None:
    found = element.find(f"link/{tag}")
    if found is None:
        return None
    return Link(found.get("elementType", "road"), found.get("elementId", ""), found.get("contactPoint"))


def _road(element, where: str) -> Road:
    road_id = element.get("id")
    if road_id is None:
        raise InputError(f"{where}: a <road> has no id")
    where = f"{where}: road '{road_id}'"
    geometries = [_geometry(g, where) for g in element.findall("planView/geometry")]
    if not geometries:
        raise InputError(f"{where}: no <planView> geometry")
    lanes = element.find("lanes")
    sections, offsets = [], []
    if lanes is not None:
        offsets = _polynomials(lanes.findall("laneOffset"), where, offset_name="s")
        for section in lanes.findall("laneSection"):
            s0 = _number(section, "s", where)
            widths, links = {}, {}
            for lane in section.iterfind("*/lane"):
                lane_id = _lane_id(lane.get("id"), f"{where}, laneSection s='{section.get('s')}'")
                if lane_id == 0:
                    continue
                links[lane_id] = tuple(_lane_id(e.get("id"), f"{where}, lane {lane_id}") if e is not None else None
                                       for e in (lane.find("link/predecessor"), lane.find("link/successor")))
                if lane.find("border") is not None and lane.find("width") is None:
                    raise InputError(f"{where}, laneSection s='{section.get('s')}', lane {lane_id}: lanes given by "
                                     f"<border> are not supported (only <width>)")
                widths[lane_id] = _polynomials(lane.findall("width"), where, start=s0)
            sections.append((s0, widths, links))
    sections.sort(key=lambda item: item[0])
    return Road(road_id, _number(element, "length", where), element.get("rule", "RHT"), geometries, offsets, sections,
                _link(element, "predecessor"), _link(element, "successor"))


def read_roads(filename: str) -> dict[str, Road]:
    """The roads of an OpenDRIVE file by id (junctions' connecting roads included)."""
    try:
        root = ET.parse(filename).getroot()
    except OSError as e:
        raise InputError(f"track file '{filename}': {e.strerror}") from None
    except ET.ParseError as e:
        raise InputError(f"track file '{filename}': not XML ({e})") from None
    if root.tag != "OpenDRIVE":
        raise InputError(f"track file '{filename}': the root element is <{root.tag}>, not <OpenDRIVE>")
    roads = {}
    for element in root.findall("road"):
        road = _road(element, f"track file '{filename}'")
        roads[road.id] = road
    if not roads:
        raise InputError(f"track file '{filename}': no <road>")
    return roads


# ---- the reference line ----

def _gauss(f, edges: np.ndarray) -> np.ndarray:
    """Integrals of f over the intervals between ``edges`` (8-point Gauss-Legendre each)."""
    lo, hi = edges[:-1, None], edges[1:, None]
    nodes = 0.5 * (hi - lo) * _GAUSS_X + 0.5 * (hi + lo)
    return (f(nodes) * _GAUSS_W).sum(axis=1) * 0.5 * (hi - lo)[:, 0]


def _local_curve(g: Geometry, s: np.ndarray):
    """(u, v, local heading) at arc lengths ``s`` within the geometry, in its own frame."""
    v = g.values
    if g.kind == "line":
        return s, 0.0 * s, 0.0 * s
    if g.kind == "arc":
        k = v["curvature"]
        if k == 0.0:
            return s, 0.0 * s, 0.0 * s
        return np.sin(k * s) / k, (1.0 - np.cos(k * s)) / k, k * s
    if g.kind == "spiral":
        k0, rate = v["curvStart"], (v["curvEnd"] - v["curvStart"]) / g.length
        heading = lambda t: k0 * t + 0.5 * rate * t * t   # noqa: E731
        u = np.concatenate([[0.0], np.cumsum(_gauss(lambda t: np.cos(heading(t)), s))])
        w = np.concatenate([[0.0], np.cumsum(_gauss(lambda t: np.sin(heading(t)), s))])
        return u, w, heading(s)
    # poly3 and paramPoly3: polynomials of a parameter p; s is their arc length
    if g.kind == "poly3":
        coefficients = (np.array([0.0, 1.0, 0.0, 0.0]), np.array([v["a"], v["b"], v["c"], v["d"]]))
    else:
        coefficients = (np.array([v["aU"], v["bU"], v["cU"], v["dU"]]), np.array([v["aV"], v["bV"], v["cV"], v["dV"]]))
    du, dv = (np.polynomial.polynomial.polyder(c) for c in coefficients)
    speed = lambda p: np.hypot(np.polynomial.polynomial.polyval(p, du), np.polynomial.polynomial.polyval(p, dv))  # noqa: E731
    if g.kind == "paramPoly3" and g.values["pRange"] == "normalized":
        p_end = 1.0
    else:   # poly3 over u, or paramPoly3 over its arc length: the parameter reaching the geometry's length
        p_end = _parameter_at_length(speed, g.length)
    grid = np.linspace(0.0, p_end, 4 * len(s) + 1)
    arc = np.concatenate([[0.0], np.cumsum(_gauss(speed, grid))])
    p = np.interp(s, arc * (g.length / arc[-1]), grid)   # the file's length is the reference
    u, w = (np.polynomial.polynomial.polyval(p, c) for c in coefficients)
    return u, w, np.arctan2(np.polynomial.polynomial.polyval(p, dv), np.polynomial.polynomial.polyval(p, du))


def _parameter_at_length(speed, length: float) -> float:
    """The parameter p at which the curve from 0 has ``length`` (the speed being |dr/dp|)."""
    lo, hi = 0.0, length / max(float(speed(np.array([0.0]))[0]), 1e-9)
    while _gauss(speed, np.array([0.0, hi]))[0] < length:
        lo, hi = hi, 2.0 * hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        pieces = np.linspace(0.0, mid, 33)
        if _gauss(speed, pieces).sum() < length:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def reference_line(road: Road, step: float = SAMPLE_STEP, where: str | None = None):
    """Points of the road's reference line: arrays (s, x, y, heading), at most ``step`` apart, each
    geometry from its start to its end (the end of one and the start of the next are both given).

    With ``where`` (for the message), a geometry that starts more than :data:`MAX_GAP` away from
    where the one before it ends is an error."""
    parts = []
    for g in road.geometries:
        s = np.linspace(0.0, g.length, max(int(math.ceil(g.length / step)), 1) + 1)
        u, v, h = _local_curve(g, s)
        c, sn = math.cos(g.hdg), math.sin(g.hdg)
        part = (g.s + s, g.x + c * u - sn * v, g.y + sn * u + c * v, g.hdg + h)
        if where and parts:
            gap = math.hypot(part[1][0] - parts[-1][1][-1], part[2][0] - parts[-1][2][-1])
            if gap > MAX_GAP:
                raise InputError(f"{where}, <geometry s='{g.s:g}'>: starts {gap:.3g} m away from where the geometry "
                                 f"before it ends")
        parts.append(part)
    return tuple(np.concatenate(column) for column in zip(*parts))


# ---- lanes and chains ----

def _at(polynomials: list[Polynomial], s: np.ndarray) -> np.ndarray:
    """The piecewise polynomial of the records (each valid from its start to the next) at ``s``."""
    out = np.zeros_like(s)
    for i, p in enumerate(polynomials):
        end = polynomials[i + 1].start if i + 1 < len(polynomials) else math.inf
        inside = (s >= p.start) & (s < end) if i else (s < end)
        out[inside] = p(s[inside])
    return out


def lanes_along(road: Road, entry: int, forward: bool) -> list[int]:
    """The lane's id in each lane section (in the road's order), entering the road with lane ``entry``
    at its start (``forward``) or at its end, and following the lane links from section to section
    (a link given on either side; the same id where there is none)."""
    n = len(road.sections)
    ids = [entry] * n
    for i in (range(1, n) if forward else range(n - 2, -1, -1)):
        came_from = i - 1 if forward else i + 1
        predecessor, successor = road.sections[came_from][2].get(ids[came_from], (None, None))
        linked = successor if forward else predecessor
        if not linked:   # the link may be written on the section entered instead
            back = [lane for lane, (p, q) in road.sections[i][2].items() if (p if forward else q) == ids[came_from]]
            linked = back[0] if back else None
        ids[i] = linked or ids[came_from]
    return ids


def lane_centre(road: Road, lanes: list[int], s: np.ndarray, where: str):
    """(lateral offset of the lane's centre from the reference line, lane width), left positive, at ``s``;
    ``lanes`` the lane's id in each lane section."""
    offset, width = _at(road.lane_offsets, s), np.zeros_like(s)
    if not road.sections:
        raise InputError(f"{where}: no <laneSection>")
    starts = [section[0] for section in road.sections]
    which = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(starts) - 1)
    for i, ((section_s, widths, _), lane) in enumerate(zip(road.sections, lanes)):
        inside = which == i
        if not inside.any():
            continue
        if lane not in widths:
            raise InputError(f"{where}, laneSection s='{section_s:g}': no lane {lane} "
                             f"(lanes: {', '.join(map(str, sorted(widths)))}; name another with &lane=N)")
        side, ss = (1 if lane > 0 else -1), s[inside]
        inner = sum((_at(widths[side * k], ss) for k in range(1, abs(lane)) if side * k in widths), np.zeros_like(ss))
        own = _at(widths[lane], ss)
        offset[inside] += side * (inner + 0.5 * own)
        width[inside] = own
    return offset, width


def _next_lane(road: Road, lanes: list[int], forward: bool, next_forward: bool) -> int:
    """The lane's id on the next road of the chain: by the lane link at the end it leaves, else the lane
    on the same side of the truck."""
    exit_lane = lanes[-1] if forward else lanes[0]
    predecessor, successor = road.sections[-1 if forward else 0][2].get(exit_lane, (None, None))
    linked = successor if forward else predecessor
    if linked:
        return linked
    return exit_lane if forward == next_forward else -exit_lane


def _follow(roads: dict[str, Road], link: Link | None) -> tuple[str, bool] | None:
    """The road a link leads to and whether it is driven along its reference line."""
    if link is None or link.element_type != "road" or link.element_id not in roads:
        return None
    return link.element_id, link.contact_point != "end"


def _chain(roads: dict[str, Road], options: dict[str, str], where: str) -> list[tuple[str, bool]]:
    if "roads" in options:
        ids = [r.strip() for r in options["roads"].split(",") if r.strip()]
        for r in ids:
            if r not in roads:
                raise InputError(f"{where}: no road with id '{r}' (roads: {', '.join(roads)})")
        chain = [(ids[0], True)]
        for previous, r in zip(ids, ids[1:]):
            road, forward = roads[previous], chain[-1][1]
            step = _follow(roads, road.successor if forward else road.predecessor)
            if step is None or step[0] != r:
                raise InputError(f"{where}: road '{r}' does not follow road '{previous}' along its links")
            chain.append(step)
        return chain
    first = options.get("road", next(iter(roads)))
    if first not in roads:
        raise InputError(f"{where}: no road with id '{first}' (roads: {', '.join(roads)})")
    chain, seen = [(first, True)], {first}
    while True:
        road_id, forward = chain[-1]
        road = roads[road_id]
        step = _follow(roads, road.successor if forward else road.predecessor)
        if step is None or step[0] in seen:
            return chain
        chain.append(step)
        seen.add(step[0])


def load_track_xodr(spec: str) -> OpenDriveTrack:
    """The track of an OpenDRIVE spec (see the module's docstring)."""
    filename, options = split_spec(spec)
    where = f"track file '{filename}'"
    roads = read_roads(filename)
    chain = _chain(roads, options, where)
    first = roads[chain[0][0]]
    try:
        lane = int(options.get("lane", "1" if first.rule == "LHT" else "-1"))
    except ValueError:
        raise InputError(f"track '{spec}': lane='{options['lane']}' is not a lane id") from None
    if lane == 0:
        raise InputError(f"track '{spec}': lane 0 is the reference line, not a lane")
    xs, ys, widths = [], [], []
    entry = lane
    for n, (road_id, forward) in enumerate(chain):
        road, at = roads[road_id], f"{where}, road '{road_id}'"
        if not road.sections:
            raise InputError(f"{at}: no <laneSection>")
        s, x, y, heading = reference_line(road, where=at)
        lanes = lanes_along(road, entry, forward)
        offset, width = lane_centre(road, lanes, s, at)
        own_lane = lanes[0] if forward else lanes[-1]
        px, py = beside(x, y, heading, offset)
        if not forward:
            px, py = px[::-1], py[::-1]
        if xs and math.hypot(px[0] - xs[-1][-1], py[0] - ys[-1][-1]) > MAX_GAP:
            raise InputError(f"{at}: its lane {own_lane} starts "
                             f"{math.hypot(px[0] - xs[-1][-1], py[0] - ys[-1][-1]):.3g} m away from where the road "
                             f"before it ends (the link's contact point, or the lane, does not match)")
        xs.append(px)
        ys.append(py)
        widths.append(width)
        if n + 1 < len(chain):
            entry = _next_lane(road, lanes, forward, chain[n + 1][1])
    points = np.column_stack([np.concatenate(xs), np.concatenate(ys)])
    keep = np.concatenate([[True], np.hypot(*np.diff(points, axis=0).T) > 1e-6])   # joints given twice
    points = points[keep]
    closed = bool(np.hypot(*(points[-1] - points[0])) < CLOSING_GAP) and len(points) > 3
    if closed:
        points = points[:-1]
    from .tracks import resample

    name = os.path.basename(filename) + (f"#{spec.partition('#')[2]}" if "#" in spec else "")
    path = Path(resample(points, TRACK_SPACING, closed), closed=closed, name=name)
    narrowest = float(np.concatenate(widths).min())
    if narrowest <= 0.0:
        raise InputError(f"{where}: lane {lane} has no width somewhere along roads {', '.join(r for r, _ in chain)}")
    return OpenDriveTrack(path, narrowest, tuple(r for r, _ in chain), lane)
