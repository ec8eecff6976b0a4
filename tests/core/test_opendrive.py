"""OpenDRIVE tracks: the geometries against closed forms and the files' own coordinates, lanes, chains, bad files."""
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.special import fresnel

from truckassist.model import InputError
from truckassist.opendrive import Geometry, load_track_xodr, read_roads, reference_line, split_spec
from truckassist.tracks import resolve_track, track_lane_width

SAMPLES = Path(__file__).resolve().parents[1] / "data" / "opendrive"


def xodr(tmp_path, roads: str, name="road.xodr") -> str:
    path = tmp_path / name
    path.write_text(f'<?xml version="1.0"?>\n<OpenDRIVE><header revMajor="1" revMinor="8"/>{roads}</OpenDRIVE>')
    return str(path)


def road(geometries: str, road_id="1", lanes=None, link="", length=100.0) -> str:
    lanes = lanes or '<right><lane id="-1" type="driving"><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane></right>'
    return (f'<road id="{road_id}" length="{length}" junction="-1">{link}<planView>{geometries}</planView>'
            f'<lanes><laneSection s="0">{lanes}</laneSection></lanes></road>')


def one_geometry(g: Geometry):
    """(x, y, heading) at the end of one geometry, as the reader evaluates it."""
    from truckassist.opendrive import Road

    _, x, y, h = reference_line(Road("r", g.length, "RHT", [g], [], [], None, None))
    return x, y, h


# ---- against closed forms ----

def clothoid(x0, y0, hdg, k0, k1, length, s):
    """A clothoid through Fresnel integrals: heading hdg + k0 s + c s^2 / 2, c = (k1 - k0) / length."""
    c = (k1 - k0) / length
    scale = math.sqrt(math.pi / abs(c))
    shift = k0 / c
    phase = hdg - 0.5 * c * shift * shift   # heading = phase + c/2 (s + shift)^2
    sign = math.copysign(1.0, c)

    def integral(t):   # int_0^t of exp(i (phase + c/2 (s + shift)^2)) ds
        fs, fc = fresnel((t + shift) / scale)
        fs0, fc0 = fresnel(shift / scale)
        z = scale * ((fc - fc0) + 1j * sign * (fs - fs0))
        return np.exp(1j * phase) * z
    z = integral(np.asarray(s))
    return x0 + z.real, y0 + z.imag


@pytest.mark.parametrize("k0, k1, hdg", [(0.0, 0.01, 0.0), (0.007, 0.0, 1.7457), (0.0, -0.01, 1.861),
                                         (-0.01, 0.004, -0.874), (0.02, 0.021, 3.0)])
def test_a_spiral_follows_the_fresnel_integrals(k0, k1, hdg):
    g = Geometry(0.0, 12.0, -7.0, hdg, 120.0, "spiral", {"curvStart": k0, "curvEnd": k1})
    x, y, h = one_geometry(g)
    s = np.linspace(0.0, 120.0, len(x))
    fx, fy = clothoid(12.0, -7.0, hdg, k0, k1, 120.0, s)
    assert np.abs(np.hypot(x - fx, y - fy)).max() < 1e-6
    np.testing.assert_allclose(h, hdg + k0 * s + 0.5 * (k1 - k0) / 120.0 * s * s, atol=1e-12)


def test_an_arc_keeps_its_radius_and_a_line_its_heading():
    x, y, h = one_geometry(Geometry(0.0, 5.0, 5.0, 0.3, 200.0, "arc", {"curvature": -0.02}))
    centre = (5.0 + 50.0 * math.sin(0.3), 5.0 - 50.0 * math.cos(0.3))   # right of the start, R = 50 m
    np.testing.assert_allclose(np.hypot(x - centre[0], y - centre[1]), 50.0, atol=1e-9)
    assert math.hypot(x[-1] - x[0], y[-1] - y[0]) == pytest.approx(2 * 50.0 * math.sin(200.0 / 100.0), abs=1e-9)
    x, y, h = one_geometry(Geometry(0.0, 1.0, 2.0, 2.0, 30.0, "line"))
    assert (x[-1], y[-1]) == pytest.approx((1.0 + 30.0 * math.cos(2.0), 2.0 + 30.0 * math.sin(2.0)))


def brute_force(u_of_p, v_of_p, p_end, s):
    """Points at arc lengths s along (u(p), v(p)), by a polyline of a million points."""
    p = np.linspace(0.0, p_end, 1_000_001)
    u, v = u_of_p(p), v_of_p(p)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(u), np.diff(v)))])
    return np.interp(s, arc, u), np.interp(s, arc, v), arc[-1]


def test_poly3_and_parampoly3_put_their_points_at_their_arc_length():
    # poly3: v = 0.5 + 0.02 u^2 - 1e-4 u^3 over u in [0, 80]: its length, then the reader's points at it
    poly = np.polynomial.Polynomial([0.5, 0.0, 0.02, -1e-4])
    _, _, length = brute_force(lambda p: p, poly, 80.0, [0.0])
    x, y, _ = one_geometry(Geometry(0.0, 0.0, 0.0, 0.0, length, "poly3", {"a": 0.5, "b": 0.0, "c": 0.02, "d": -1e-4}))
    bu, bv, _ = brute_force(lambda p: p, poly, 80.0, np.linspace(0.0, length, len(x)))
    assert np.hypot(x - bu, y - bv).max() < 0.01
    assert x[-1] == pytest.approx(80.0, abs=0.01)
    # paramPoly3, normalized: p in [0, 1], the points evenly along the arc
    cu, cv = [0.0, 60.0, 10.0, -5.0], [0.0, 0.0, 20.0, -8.0]
    u_of, v_of = np.polynomial.Polynomial(cu), np.polynomial.Polynomial(cv)
    _, _, length = brute_force(u_of, v_of, 1.0, [0.0])
    values = dict(zip(["aU", "bU", "cU", "dU", "aV", "bV", "cV", "dV"], cu + cv), pRange="normalized")
    x, y, _ = one_geometry(Geometry(0.0, 0.0, 0.0, 0.0, length, "paramPoly3", values))
    bu, bv, _ = brute_force(u_of, v_of, 1.0, np.linspace(0.0, length, len(x)))
    assert np.hypot(x - bu, y - bv).max() < 0.01
    # arcLength: the same curve over p in [0, length]
    scaled = [c / length ** k for k, c in enumerate(cu)], [c / length ** k for k, c in enumerate(cv)]
    values = dict(zip(["aU", "bU", "cU", "dU", "aV", "bV", "cV", "dV"], scaled[0] + scaled[1]), pRange="arcLength")
    x2, y2, _ = one_geometry(Geometry(0.0, 0.0, 0.0, 0.0, length, "paramPoly3", values))
    assert np.hypot(x2 - bu, y2 - bv).max() < 0.01


def test_a_normalized_parampoly3_ends_at_p_1_whatever_length_the_file_gives():
    # files round their lengths: the curve still runs from p = 0 to p = 1
    values = dict(zip(["aU", "bU", "cU", "dU", "aV", "bV", "cV", "dV"], [0, 60, 10, -5, 0, 0, 20, -8]), pRange="normalized")
    true_length = brute_force(np.polynomial.Polynomial([0, 60, 10, -5]), np.polynomial.Polynomial([0, 0, 20, -8]), 1.0,
                              [0.0])[2]
    for declared in (0.99 * true_length, 1.01 * true_length):
        x, y, _ = one_geometry(Geometry(0.0, 0.0, 0.0, 0.0, declared, "paramPoly3", values))
        assert (x[-1], y[-1]) == pytest.approx((65.0, 12.0), abs=1e-9)


# ---- against the coordinates the sample files state ----

SAMPLE_FILES = sorted(p.name for p in SAMPLES.glob("*.xodr"))


@pytest.mark.parametrize("name", SAMPLE_FILES)
def test_each_geometry_ends_where_the_file_starts_the_next(name):
    checked = 0
    for r in read_roads(str(SAMPLES / name)).values():
        for g, following in zip(r.geometries, r.geometries[1:]):
            x, y, h = one_geometry(g)
            assert math.hypot(x[-1] - following.x, y[-1] - following.y) < 0.01, (r.id, g.s)
            assert math.remainder(h[-1] - following.hdg, 2 * math.pi) == pytest.approx(0.0, abs=1e-3), (r.id, g.s)
            checked += 1
    assert checked >= (0 if name == "curve_road_mixed.xodr" else 10)


def test_the_sampled_track_is_the_lane_centre_of_the_file():
    track = load_track_xodr(str(SAMPLES / "curves.xodr"))
    assert track.roads == ("1",) and track.lane == -1 and track.lane_width == pytest.approx(3.07)
    _, x, y, _ = reference_line(read_roads(str(SAMPLES / "curves.xodr"))["1"], step=0.05)
    points = track.path.points
    # every track point lies half a lane (1.535 m) right of the reference line
    distance = np.array([np.hypot(x - px, y - py).min() for px, py in points[::25]])
    np.testing.assert_allclose(distance, 1.535, atol=0.01)
    steps = np.hypot(*np.diff(points, axis=0).T)
    assert steps.max() - steps.min() < 1e-4 and abs(steps.mean() - 1.0) < 0.01   # evenly spaced, as eq. 4 needs


def test_a_chain_follows_the_links_and_drives_a_road_linked_by_its_end_backwards():
    track = load_track_xodr(str(SAMPLES / "curve_road_mixed.xodr"))
    assert track.roads == ("0", "1", "2")
    points = track.path.points
    assert np.hypot(*np.diff(points, axis=0).T).max() < 1.01   # no jump at the joints
    roads = read_roads(str(SAMPLES / "curve_road_mixed.xodr"))
    for road_id in ("0", "1", "2"):
        _, x, y, _ = reference_line(roads[road_id], step=0.05)
        near = np.array([np.hypot(x - px, y - py).min() for px, py in points[::5]])
        assert np.any(np.abs(near - 1.5) < 0.01), road_id   # half a 3 m lane from each road's reference line
    # all of it keeps to the right: the heading turns left along road 0 (curvature > 0) and the track's
    # start is right of road 0's reference line
    assert points[0][1] == pytest.approx(-1.5, abs=1e-6)
    only_first = load_track_xodr(str(SAMPLES / "curve_road_mixed.xodr") + "#roads=0")
    assert only_first.roads == ("0",) and only_first.path.length < 101.0


def test_without_lane_links_the_lane_on_the_same_side_of_the_truck_goes_on(tmp_path):
    # road 2 runs from (100, 0) back to (50, 0) and is linked by its end: driven backwards, its lane 1 is on
    # the truck's right; no lane links say so
    both = ('<left><lane id="1" type="driving"><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane></left>'
            '<right><lane id="-1" type="driving"><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane></right>')
    first = road('<geometry s="0" x="0" y="0" hdg="0" length="50"><line/></geometry>', lanes=both, length=50,
                 link='<link><successor elementType="road" elementId="2" contactPoint="end"/></link>')
    second = road(f'<geometry s="0" x="100" y="0" hdg="{math.pi}" length="50"><line/></geometry>', road_id="2",
                  lanes=both, length=50)
    track = load_track_xodr(xodr(tmp_path, first + second))
    assert track.roads == ("1", "2")
    np.testing.assert_allclose(track.path.points[:, 1], -1.75, atol=1e-9)
    assert track.path.points[-1, 0] == pytest.approx(100.0)


def test_lanes_offsets_and_the_rule_place_the_centre_line(tmp_path):
    lanes = ('<left><lane id="1" type="driving"><width sOffset="0" a="3.0" b="0" c="0" d="0"/></lane></left>'
             '<right><lane id="-1" type="driving"><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane>'
             '<lane id="-2" type="driving"><width sOffset="0" a="3.0" b="0" c="0" d="0"/></lane></right>')
    offset = '<laneOffset s="0" a="0.25" b="0" c="0" d="0"/>'
    text = road('<geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry>', lanes=lanes)
    path = xodr(tmp_path, text.replace("<lanes>", f"<lanes>{offset}"))
    assert load_track_xodr(path).path.points[:, 1] == pytest.approx(0.25 - 1.75)
    assert load_track_xodr(path + "#lane=-2").path.points[:, 1] == pytest.approx(0.25 - 3.5 - 1.5)
    assert load_track_xodr(path + "#lane=1").path.points[:, 1] == pytest.approx(0.25 + 1.5)
    assert track_lane_width(path + "#lane=-2") == 3.0
    lht = xodr(tmp_path, text.replace('junction="-1"', 'junction="-1" rule="LHT"'), "lht.xodr")
    assert load_track_xodr(lht).lane == 1


def test_a_closed_chain_is_a_closed_track(tmp_path):
    circle = road('<geometry s="0" x="0" y="0" hdg="0" length="628.3185307179587"><arc curvature="0.01"/></geometry>',
                  link='<link><successor elementType="road" elementId="1" contactPoint="start"/></link>',
                  length=628.3185307179587)
    track = load_track_xodr(xodr(tmp_path, circle))
    assert track.path.closed
    # lane -1 (right of the reference line) of a left turn runs outside: radius 100 + 1.75
    assert track.path.length == pytest.approx(2 * math.pi * 101.75, rel=1e-4)


def test_the_track_parameter_names_opendrive_roads(tmp_path):
    path = xodr(tmp_path, road('<geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry>'))
    assert resolve_track(path).length == pytest.approx(100.0)
    assert resolve_track(path) is resolve_track(path)   # cached like the other tracks
    assert track_lane_width("day") is None
    assert split_spec("a b.xodr#road=7&lane=2") == ("a b.xodr", {"road": "7", "lane": "2"})


# ---- bad files: one line naming the file and the element ----

BAD = [
    ("<OpenDRIVE><road", None, r"not XML"),
    ("<Foo/>", None, r"the root element is <Foo>"),
    (road('<geometry s="0" x="0" y="0" hdg="0" length="100"><spline/></geometry>'), None,
     r"road '1', <geometry s='0'>: unsupported geometry <spline>"),
    (road('<geometry s="0" x="0" y="zero" hdg="0" length="100"><line/></geometry>'), None,
     r"road '1': <geometry> y='zero' is not a number"),
    (road('<geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry>'), "#road=9",
     r"no road with id '9' \(roads: 1\)"),
    (road('<geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry>'), "#lane=-3",
     r"road '1', laneSection s='0': no lane -3 \(lanes: -1; name another with &lane=N\)"),
    (road('<geometry s="0" x="0" y="0" hdg="0" length="50"><line/></geometry>'
          '<geometry s="50" x="80" y="0" hdg="0" length="50"><line/></geometry>'), None,
     r"road '1', <geometry s='50'>: starts 30 m away"),
    (road('<geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry>'), "#speed=3", r"unknown option 'speed=3'"),
    (road('<geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry>'), "#road=1&roads=1",
     r"give road= or roads=, not both$"),
    (road('<geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry>'), "#lane=left",
     r"lane='left' is not a lane id$"),
    # a lane missing from the first of two sections is named there, not followed into the second
    (road('<geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry>',
          lanes='<right><lane id="-1" type="driving"><width sOffset="0" a="3.5"/></lane></right></laneSection>'
                '<laneSection s="50"><right><lane id="-1" type="driving"><width sOffset="0" a="3.5"/></lane></right>'),
     "#lane=-3", r"road '1', laneSection s='0': no lane -3 \(lanes: -1; name another with &lane=N\)"),
    (road('<geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry>',
          lanes='<right><lane id="-1" type="driving"><border sOffset="0" a="3" b="0" c="0" d="0"/></lane></right>'),
     None, r"lane -1: lanes given by <border> are not supported"),
]


@pytest.mark.parametrize("content, option, message", BAD)
def test_a_bad_file_is_one_line_naming_the_file_and_element(tmp_path, content, option, message):
    path = tmp_path / "bad.xodr"
    path.write_text(content if content.startswith("<OpenDRIVE") or content.startswith("<Foo") else
                    f"<OpenDRIVE><header/>{content}</OpenDRIVE>")
    with pytest.raises(InputError, match=message) as caught:
        load_track_xodr(str(path) + (option or ""))
    assert "bad.xodr" in str(caught.value) and "\n" not in str(caught.value)


def test_widths_and_offsets_that_vary_along_the_road_by_their_polynomials(tmp_path):
    # a straight road in two geometries (0-50 m, 50-100 m); the lane offset 0.2 + 0.01 s; lane -1 in the first
    # section (s < 60) 3.0 + 0.01 ds over its first 20 m, then 3.2 + 0.002 ds^2 - 1e-5 ds^3 (ds from s = 20),
    # in the second section (from s = 60) 3.6 m; records given out of order
    lanes = ('<laneOffset s="0" a="0.2" b="0.01" c="0" d="0"/>'
             '<laneSection s="60"><right><lane id="-1" type="driving">'
             '<width sOffset="0" a="3.6" b="0" c="0" d="0"/></lane></right></laneSection>'
             '<laneSection s="0"><right><lane id="-1" type="driving">'
             '<width sOffset="20" a="3.2" b="0" c="0.002" d="-1e-5"/>'
             '<width sOffset="0" a="3.0" b="0.01" c="0" d="0"/></lane></right></laneSection>')
    text = ('<road id="1" length="100" junction="-1"><planView>'
            '<geometry s="0" x="0" y="0" hdg="0" length="50"><line/></geometry>'
            '<geometry s="50" x="50" y="0" hdg="0" length="50"><arc curvature="0"/></geometry>'
            f'</planView><lanes>{lanes}</lanes></road>')
    track = load_track_xodr(xodr(tmp_path, text))
    x, y = track.path.points[:, 0], track.path.points[:, 1]

    def width(s):
        if s >= 60.0:
            return 3.6
        if s >= 20.0:
            ds = s - 20.0
            return 3.2 + 0.002 * ds ** 2 - 1e-5 * ds ** 3
        return 3.0 + 0.01 * s
    for s in (0.0, 10.0, 19.0, 25.0, 40.0, 55.0, 63.0, 80.0, 99.0):   # not next to the jump at s = 60
        assert np.interp(s, x, y) == pytest.approx(0.2 + 0.01 * s - 0.5 * width(s), abs=1e-3), s
    assert track.lane_width == pytest.approx(3.0)


def test_lane_ids_change_along_the_links_between_sections(tmp_path):
    # lane -2 of the first section continues as lane -1 of the second (the inner lane ends at s = 50)
    lanes = ('<laneSection s="0"><right>'
             '<lane id="-1" type="driving"><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane>'
             '<lane id="-2" type="driving"><link><successor id="-1"/></link>'
             '<width sOffset="0" a="3.0" b="0" c="0" d="0"/></lane></right></laneSection>'
             '<laneSection s="50"><right><lane id="-1" type="driving"><link><predecessor id="-2"/></link>'
             '<width sOffset="0" a="3.0" b="0" c="0" d="0"/></lane></right></laneSection>')
    text = ('<road id="1" length="100" junction="-1"><planView>'
            '<geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry>'
            f'</planView><lanes>{lanes}</lanes></road>')
    path = xodr(tmp_path, text)
    track = load_track_xodr(path + "#lane=-2")
    x, y = track.path.points[:, 0], track.path.points[:, 1]
    assert np.interp(20.0, x, y) == pytest.approx(-3.5 - 1.5) and np.interp(80.0, x, y) == pytest.approx(-1.5)
    # the link written on either side is enough
    only_predecessor = xodr(tmp_path, text.replace('<link><successor id="-1"/></link>', ''), "predecessor.xodr")
    assert load_track_xodr(only_predecessor + "#lane=-2").path.points[-1, 1] == pytest.approx(-1.5)
    unlinked = xodr(tmp_path, text.replace('<link><successor id="-1"/></link>', '')
                    .replace('<link><predecessor id="-2"/></link>', ''), "unlinked.xodr")
    with pytest.raises(InputError, match=r"laneSection s='50': no lane -2"):
        load_track_xodr(unlinked + "#lane=-2")


def test_small_geometries_a_lane_with_border_and_width_and_gaps_sideways(tmp_path):
    # a poly3 of 0.5 m: its parameter found below 1
    tiny = road('<geometry s="0" x="0" y="0" hdg="0" length="0.5"><poly3 a="0" b="0.1" c="0" d="0"/></geometry>'
                '<geometry s="0.5" x="0.4975" y="0.04975" hdg="0.0997" length="99.5"><line/></geometry>')
    _, x, y, _ = reference_line(read_roads(xodr(tmp_path, tiny))["1"])
    u_end = 0.5 / math.hypot(1.0, 0.1)
    assert (x[1], y[1]) == pytest.approx((u_end, 0.1 * u_end), abs=1e-9)
    # a lane with a border record and width records is read by its widths
    both = road('<geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry>',
                lanes='<right><lane id="-1" type="driving"><border sOffset="0" a="3" b="0" c="0" d="0"/>'
                      '<width sOffset="0" a="3.2" b="0" c="0" d="0"/></lane></right>')
    assert load_track_xodr(xodr(tmp_path, both, "both.xodr")).lane_width == 3.2
    # a geometry that starts beside the end of the one before (y only) is found too
    sideways = road('<geometry s="0" x="0" y="0" hdg="0" length="50"><line/></geometry>'
                    '<geometry s="50" x="50" y="2" hdg="0" length="50"><line/></geometry>')
    with pytest.raises(InputError, match=r"<geometry s='50'>: starts 2 m away"):
        load_track_xodr(xodr(tmp_path, sideways, "sideways.xodr"))
    for length in ("0", "-3"):
        bad = road(f'<geometry s="0" x="0" y="0" hdg="0" length="{length}"><line/></geometry>')
        with pytest.raises(InputError, match=r"<geometry s='0'>: length must be positive"):
            read_roads(xodr(tmp_path, bad, "zero.xodr"))


def lane(lane_id, width=3.5, predecessor=None, successor=None):
    links = "".join(f'<{kind} id="{value}"/>' for kind, value in (("predecessor", predecessor), ("successor", successor))
                    if value is not None)
    return (f'<lane id="{lane_id}" type="driving">{f"<link>{links}</link>" if links else ""}'
            f'<width sOffset="0" a="{width}" b="0" c="0" d="0"/></lane>')


def three_roads(tmp_path):
    """Road 1 from (0, 0) to (100, 0); road 2 drawn from (200, 0) back to (100, 0), its end linked to road 1's
    end; road 3 from (200, 0) to (300, 0), linked to road 2's start. Road 2 has three lane sections, where
    the truck's lane is lane 2, 3 and 1 (beside lanes of no width), linked from the middle section's lane
    to those either side; road 3's lane -3 goes on from road 2's lane 2 (beside lanes of no width). The lane
    links say which lane goes on, and none of them is the lane on the same side of the truck by number."""
    first = ('<road id="1" length="100" junction="-1"><link><successor elementType="road" elementId="2" '
             'contactPoint="end"/></link><planView><geometry s="0" x="0" y="0" hdg="0" length="100"><line/>'
             f'</geometry></planView><lanes><laneSection s="0"><left>{lane(1)}</left><right>{lane(-1, successor=1)}'
             '</right></laneSection></lanes></road>')
    second = ('<road id="2" length="100" junction="-1"><link>'
              '<predecessor elementType="road" elementId="3" contactPoint="start"/>'
              '<successor elementType="road" elementId="1" contactPoint="end"/></link><planView>'
              f'<geometry s="0" x="200" y="0" hdg="{math.pi}" length="100"><line/></geometry></planView><lanes>'
              f'<laneSection s="0"><left>{lane(1, width=0.0)}{lane(2, predecessor=-3)}</left>'
              f'<right>{lane(-1)}</right></laneSection>'
              f'<laneSection s="33"><left>{lane(1, width=0.0)}{lane(2, width=0.0)}{lane(3, predecessor=2, successor=1)}'
              f'</left><right>{lane(-1)}</right></laneSection>'
              f'<laneSection s="66"><left>{lane(1)}</left><right>{lane(-1)}</right></laneSection>'
              '</lanes></road>')
    third = ('<road id="3" length="100" junction="-1"><link><predecessor elementType="road" elementId="2" '
             'contactPoint="start"/></link><planView><geometry s="0" x="200" y="0" hdg="0" length="100"><line/>'
             f'</geometry></planView><lanes><laneSection s="0"><left>{lane(1)}</left><right>{lane(-1, width=0.0)}'
             f'{lane(-2, width=0.0)}{lane(-3)}</right></laneSection></lanes></road>')
    return xodr(tmp_path, first + second + third)


@pytest.mark.parametrize("option", ["", "#road=1", "#roads=1,2,3", "#roads=1, 2 ,3&lane=-1"])
def test_a_chain_through_a_road_driven_backwards_keeps_to_its_lane_by_the_lane_links(tmp_path, option):
    track = load_track_xodr(three_roads(tmp_path) + option)
    assert track.roads == ("1", "2", "3") and track.lane == -1 and track.lane_width == 3.5
    x, y = track.path.points.T
    np.testing.assert_allclose(y, -1.75, atol=1e-9)
    assert (x[0], x[-1]) == pytest.approx((0.0, 300.0)) and np.all(np.diff(x) > 0.0)
    assert track.path.length == pytest.approx(300.0) and not track.path.closed
    assert track.path.name == "road.xodr" + option


def test_a_chain_that_starts_on_the_road_driven_backwards_above_goes_forwards_along_it(tmp_path):
    # road 2 from its start, lane 2, 3 (by the link written on the second section) and 1, on to road 1's end
    # and along road 1 backwards, where no lane link says which lane: the one on the same side of the truck
    track = load_track_xodr(three_roads(tmp_path) + "#road=2&lane=2")
    assert track.roads == ("2", "1")
    x, y = track.path.points.T
    np.testing.assert_allclose(y, -1.75, atol=1e-9)
    assert (x[0], x[-1]) == pytest.approx((200.0, 0.0)) and np.all(np.diff(x) < 0.0)
    only = load_track_xodr(three_roads(tmp_path) + "#road=3&lane=-3")
    assert only.roads == ("3",) and only.path.points[0] == pytest.approx((200.0, -1.75))


def test_a_road_linked_by_the_wrong_end_is_named_with_the_lane_and_the_gap(tmp_path):
    wrong = Path(three_roads(tmp_path)).read_text().replace('elementId="2" contactPoint="end"',
                                                            'elementId="2" contactPoint="start"')
    with pytest.raises(InputError, match=r"road '2': its lane 1 starts 100 m away from where the road before it "
                                         r"ends \(the link's contact point, or the lane, does not match\)$"):
        load_track_xodr(xodr(tmp_path, wrong[wrong.index("<road "):wrong.rindex("</OpenDRIVE>")], "wrong.xodr"))


@pytest.mark.parametrize("dx, dy", [(0.5, 0.0), (0.0, 0.5), (0.3, 0.4)])
def test_a_lane_that_starts_away_from_the_end_of_the_one_before_is_named_with_the_distance(tmp_path, dx, dy):
    # road 2's lane -1 starts (dx, dy) from where road 1's ends, 0.5 m away in all three cases; road 1 heads
    # 0.1 rad to the right, road 2 0.2 rad to the left
    h1, h2 = -0.1, 0.2
    end = (100.0 * math.cos(h1) + 1.75 * math.sin(h1), 100.0 * math.sin(h1) - 1.75 * math.cos(h1))
    x0, y0 = end[0] + dx - 1.75 * math.sin(h2), end[1] + dy + 1.75 * math.cos(h2)
    first = road(f'<geometry s="0" x="0" y="0" hdg="{h1}" length="100"><line/></geometry>',
                 link='<link><successor elementType="road" elementId="2" contactPoint="start"/></link>')
    second = road(f'<geometry s="0" x="{x0!r}" y="{y0!r}" hdg="{h2}" length="100"><line/></geometry>',
                  road_id="2", lanes=f'<right>{lane(-1, successor=-2)}</right></laneSection><laneSection s="50">'
                                     f'<right>{lane(-1, width=0.0)}{lane(-2)}</right>')   # lane -2 from s = 50
    with pytest.raises(InputError, match=r"road '2': its lane -1 starts 0.5 m away from where the road before it ends"):
        load_track_xodr(xodr(tmp_path, first + second))


def test_the_lane_named_at_a_gap_on_a_road_driven_backwards_is_the_one_at_its_end(tmp_path):
    # road 2 drawn from (200.5, 0): driven backwards it starts 0.5 m beyond road 1's end, in its lane 1 there
    # (lane 2 at its own start)
    moved = Path(three_roads(tmp_path)).read_text().replace(f'x="200" y="0" hdg="{math.pi}"',
                                                            f'x="200.5" y="0" hdg="{math.pi}"')
    with pytest.raises(InputError, match=r"road '2': its lane 1 starts 0.5 m away"):
        load_track_xodr(xodr(tmp_path, moved[moved.index("<road "):moved.rindex("</OpenDRIVE>")], "moved.xodr"))


def test_without_lane_links_each_road_of_a_chain_keeps_the_lane_on_the_truck_s_side_by_its_own_direction(tmp_path):
    # road 1 forwards, road 2 (drawn from (200, 0) to (100, 0)) backwards, road 3 forwards: lane -1, 1, -1
    both = f'<left>{lane(1)}</left><right>{lane(-1)}</right>'
    first = road('<geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry>', lanes=both,
                 link='<link><successor elementType="road" elementId="2" contactPoint="end"/></link>')
    second = road(f'<geometry s="0" x="200" y="0" hdg="{math.pi}" length="100"><line/></geometry>', road_id="2",
                  lanes=both, link='<link><predecessor elementType="road" elementId="3" contactPoint="start"/></link>')
    third = road('<geometry s="0" x="200" y="0" hdg="0" length="100"><line/></geometry>', road_id="3", lanes=both)
    track = load_track_xodr(xodr(tmp_path, first + second + third))
    assert track.roads == ("1", "2", "3")
    np.testing.assert_allclose(track.path.points[:, 1], -1.75, atol=1e-9)
    assert track.path.points[-1, 0] == pytest.approx(300.0)


def test_the_lane_link_that_leads_on_is_the_one_of_the_last_section_of_a_road_driven_forwards(tmp_path):
    # road 1's lane -1 has no link in its first section and leads to road 2's lane -2 in its second
    lanes = (f'<right>{lane(-1)}{lane(-2)}</right></laneSection><laneSection s="50">'
             f'<right>{lane(-1, successor=-2)}{lane(-2)}</right>')
    first = road('<geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry>', lanes=lanes,
                 link='<link><successor elementType="road" elementId="2" contactPoint="start"/></link>')
    second = road('<geometry s="0" x="100" y="3.5" hdg="0" length="100"><line/></geometry>', road_id="2",
                  lanes=f'<right>{lane(-1)}{lane(-2)}</right>')
    x, y = load_track_xodr(xodr(tmp_path, first + second)).path.points.T
    np.testing.assert_allclose(y, -1.75, atol=1e-9)   # road 2's lane -2 is where road 1's lane -1 is
    assert x[-1] == pytest.approx(200.0)


def test_a_road_id_with_a_hash_sign_names_the_track_after_the_whole_spec(tmp_path):
    path = xodr(tmp_path, road('<geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry>', road_id="a#b"))
    assert load_track_xodr(path + "#road=a#b").path.name == "road.xodr#road=a#b"


def test_without_lane_links_two_roads_driven_forwards_keep_the_lane_of_the_same_number(tmp_path):
    both = f'<left>{lane(1)}</left><right>{lane(-1)}</right>'
    first = road('<geometry s="0" x="0" y="0" hdg="0" length="50"><line/></geometry>', lanes=both, length=50,
                 link='<link><successor elementType="road" elementId="2" contactPoint="start"/></link>')
    second = road('<geometry s="0" x="50" y="0" hdg="0" length="50"><line/></geometry>', road_id="2", lanes=both,
                  length=50)
    track = load_track_xodr(xodr(tmp_path, first + second) + "#lane=1")
    assert track.roads == ("1", "2")
    np.testing.assert_allclose(track.path.points[:, 1], 1.75, atol=1e-9)


@pytest.mark.parametrize("option, message", [
    ("#roads=1,3", r"road '3' does not follow road '1' along its links"),
    ("#roads=2,1,3", r"road '3' does not follow road '1' along its links"),
    ("#roads=1,2,4", r"no road with id '4' \(roads: 1, 2, 3\)"),
])
def test_a_chain_of_roads_that_do_not_follow_each_other_is_refused(tmp_path, option, message):
    with pytest.raises(InputError, match=message):
        load_track_xodr(three_roads(tmp_path) + option)


def straight_road(lanes, road_id="1", link="", length=100.0, x=0.0, extra=""):
    return (f'<road id="{road_id}" length="{length}" junction="-1">{link}<planView><geometry s="0" x="{x}" y="0" '
            f'hdg="0" length="{length}"><line/></geometry></planView><lanes>{extra}{lanes}</lanes></road>')


def test_optional_attributes_take_their_defaults_and_required_ones_are_named(tmp_path):
    # no sOffset (0), only a (b, c and d 0); a width record starting late still covers the section's start
    lanes = ('<laneSection s="0"><right><lane id="-1" type="driving"><width a="3.5"/></lane>'
             '<lane id="-2" type="driving"><width sOffset="10" a="3.0"/></lane>'
             '<lane id="-3" type="driving"><width a="2.0" b="0.01"/></lane></right></laneSection>')
    path = xodr(tmp_path, straight_road(lanes).replace("<line/>", '<userData code="tool"/><line/>'))   # beside it
    assert load_track_xodr(path).path.points[:, 1] == pytest.approx(-1.75)
    assert load_track_xodr(path + "#lane=-2").path.points[:, 1] == pytest.approx(-3.5 - 1.5)
    x, y = load_track_xodr(path + "#lane=-3").path.points.T
    np.testing.assert_allclose(y, -(3.5 + 3.0 + 0.5 * (2.0 + 0.01 * x)), atol=1e-9)   # widths from s = 0
    no_s = xodr(tmp_path, straight_road(lanes, extra='<laneOffset a="1"/>'), "offset.xodr")
    with pytest.raises(InputError, match=r"road '1': <laneOffset> has no attribute 's'$"):
        load_track_xodr(no_s)
    no_length = xodr(tmp_path, straight_road(lanes).replace(' length="100.0"><line/>', '><line/>'), "length.xodr")
    with pytest.raises(InputError, match=r"road '1': <geometry> has no attribute 'length'$"):
        load_track_xodr(no_length)


def test_lane_offsets_and_widths_of_later_sections_start_at_their_own_s(tmp_path):
    # the lane offset 0 up to s = 40, then 0.5 + 0.01 (s - 40), from s = 80 0.9; lane -1 3.5 m wide, from s = 60
    # 3.0 + 0.02 (s - 60)
    sections = ('<laneSection s="0"><right><lane id="-1" type="driving"><width sOffset="0" a="3.5"/></lane></right>'
                '</laneSection><laneSection s="60"><right><lane id="-1" type="driving"><link><predecessor id="-1"/>'
                '</link><width sOffset="0" a="3.0" b="0.02"/></lane></right></laneSection>')
    offsets = '<laneOffset s="0" a="0"/><laneOffset s="40" a="0.5" b="0.01"/><laneOffset s="80" a="0.9"/>'
    x, y = load_track_xodr(xodr(tmp_path, straight_road(sections, extra=offsets))).path.points.T
    offset = np.where(x < 40.0, 0.0, np.where(x < 80.0, 0.5 + 0.01 * (x - 40.0), 0.9))
    width = np.where(x < 60.0, 3.5, 3.0 + 0.02 * (x - 60.0))
    away = (np.abs(x - 40.0) > 1.0) & (np.abs(x - 60.0) > 1.0) & (np.abs(x - 80.0) > 1.0)   # across the steps
    np.testing.assert_allclose(y[away], (offset - 0.5 * width)[away], atol=1e-9)


def test_a_lane_section_too_short_to_hold_a_sample_does_not_end_the_lanes(tmp_path):
    right = '<right><lane id="-1" type="driving"><width sOffset="0" a="3.5"/></lane></right>'
    sections = "".join(f'<laneSection s="{s}">{right}</laneSection>' for s in (0, 50.1, 50.2))   # samples 0.5 m apart
    track = load_track_xodr(xodr(tmp_path, straight_road(sections)))
    np.testing.assert_allclose(track.path.points[:, 1], -1.75, atol=1e-9)


@pytest.mark.parametrize("lane_id, centre", [(-1, -1.75), (-2, -3.5 - 1.5), (-3, -3.5 - 3.0 - 1.25)])
def test_a_lane_lies_beyond_every_lane_between_it_and_the_reference_line(tmp_path, lane_id, centre):
    right = "".join(f'<lane id="-{k}" type="driving"><width sOffset="0" a="{w}"/></lane>'
                    for k, w in ((1, 3.5), (2, 3.0), (3, 2.5)))
    path = xodr(tmp_path, straight_road(f'<laneSection s="0"><right>{right}</right></laneSection>'))
    assert load_track_xodr(f"{path}#lane={lane_id}").path.points[:, 1] == pytest.approx(centre)


@pytest.mark.parametrize("width, loads", [(0.9, True), (0.0, False)])
def test_a_narrow_lane_loads_and_a_lane_of_no_width_is_refused(tmp_path, width, loads):
    lanes = f'<laneSection s="0"><right><lane id="-1" type="driving"><width sOffset="0" a="{width}"/></lane></right></laneSection>'
    path = xodr(tmp_path, straight_road(lanes))
    if loads:
        assert load_track_xodr(path).lane_width == pytest.approx(0.9)
    else:
        with pytest.raises(InputError, match=r"lane -1 has no width somewhere along roads 1$"):
            load_track_xodr(path)


def test_links_to_a_junction_end_the_chain_and_a_link_without_a_type_is_to_a_road(tmp_path):
    lanes = '<laneSection s="0"><right><lane id="-1" type="driving"><width sOffset="0" a="3.5"/></lane></right></laneSection>'
    second = straight_road(lanes, road_id="2", x=100.0)
    to_junction = straight_road(lanes, link='<link><successor elementType="junction" elementId="2"/></link>')
    assert load_track_xodr(xodr(tmp_path, to_junction + second, "junction.xodr")).roads == ("1",)
    untyped = straight_road(lanes, link='<link><successor elementId="2" contactPoint="start"/></link>')
    assert load_track_xodr(xodr(tmp_path, untyped + second, "untyped.xodr")).roads == ("1", "2")


def test_two_roads_linked_in_a_loop_are_one_closed_track_followed_once(tmp_path):
    lanes = '<laneSection s="0"><right><lane id="-1" type="driving"><width sOffset="0" a="3.5"/></lane></right></laneSection>'
    half = math.pi * 100.0

    def arc(road_id, x, y, hdg, other):
        return (f'<road id="{road_id}" length="{half}" junction="-1"><link><successor elementType="road" '
                f'elementId="{other}" contactPoint="start"/></link><planView><geometry s="0" x="{x}" y="{y}" '
                f'hdg="{hdg}" length="{half}"><arc curvature="0.01"/></geometry></planView><lanes>{lanes}</lanes></road>')
    track = load_track_xodr(xodr(tmp_path, arc("1", 0, 0, 0, "2") + arc("2", 0, 200, math.pi, "1")))
    assert track.roads == ("1", "2") and track.path.closed
    # a straight into that loop: the loop followed once, and the track open
    lead_in = straight_road(lanes, road_id="0", x=-100.0,
                            link='<link><successor elementType="road" elementId="1" contactPoint="start"/></link>')
    lollipop = load_track_xodr(xodr(tmp_path, lead_in + arc("1", 0, 0, 0, "2") + arc("2", 0, 200, math.pi, "1"),
                                    "lollipop.xodr") + "#road=0")
    assert lollipop.roads == ("0", "1", "2") and not lollipop.path.closed
    assert track.path.length == pytest.approx(2 * math.pi * 101.75, rel=1e-4)
    steps = np.hypot(*np.diff(np.vstack([track.path.points, track.path.points[:1]]), axis=0).T)
    assert np.ptp(steps) < 1e-3 * steps.mean()   # evenly spaced, the closing segment too


def test_a_normalized_paramPoly3_read_from_a_file_ends_at_p_1_whatever_length_the_file_gives(tmp_path):
    # a straight 100 m long, given as 60 m: normalized, it still ends at u(1) = 100
    curve = ('<geometry s="0" x="0" y="0" hdg="0" length="60"><paramPoly3 aU="0" bU="100" cU="0" dU="0" '
             'aV="0" bV="0" cV="0" dV="0"{p_range}/></geometry>')
    for p_range, end in (("", 100.0), (' pRange="normalized"', 100.0), (' pRange="arcLength"', 60.0)):
        path = xodr(tmp_path, road(curve.format(p_range=p_range), length=60.0))
        assert load_track_xodr(path).path.points[-1] == pytest.approx((end, -1.75)), p_range


def test_an_arc_of_no_curvature_is_a_line(tmp_path):
    straight = load_track_xodr(xodr(tmp_path, road('<geometry s="0" x="3" y="4" hdg="0.5" length="100"><line/>'
                                                   '</geometry>'), "line.xodr"))
    arc = load_track_xodr(xodr(tmp_path, road('<geometry s="0" x="3" y="4" hdg="0.5" length="100">'
                                              '<arc curvature="0"/></geometry>'), "arc.xodr"))
    np.testing.assert_allclose(arc.path.points, straight.path.points, atol=1e-12)
    assert np.isfinite(arc.path.curvature).all() and np.abs(arc.path.curvature).max() < 1e-9


def test_a_paramPoly3_without_pRange_is_normalized_and_options_are_split_at_their_first_equals_sign(tmp_path):
    curve = ('<geometry s="0" x="0" y="0" hdg="0" length="{length}"><paramPoly3 aU="0" bU="100" cU="0" dU="0" '
             'aV="0" bV="0" cV="20" dV="0"{p_range}/></geometry>')
    length = 107.0   # about the curve's arc length
    default = xodr(tmp_path, road(curve.format(length=length, p_range="")), "default.xodr")
    normalized = xodr(tmp_path, road(curve.format(length=length, p_range=' pRange="normalized"')), "normalized.xodr")
    assert np.allclose(load_track_xodr(default).path.points, load_track_xodr(normalized).path.points)
    assert split_spec("a.xodr#road=x=y") == ("a.xodr", {"road": "x=y"})
