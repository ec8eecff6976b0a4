"""Path geometry (Fig. 6, eq. 4) and tracks."""
import math
import os
import warnings

import numpy as np
import pytest

from truckassist.model import InputError
from truckassist.path import Path, curvature_eq4, tracking_errors
from truckassist.tracks import BUILTIN_TRACKS, lane_margin, load_track_csv, resolve_track


def circle_points(radius, n, closed=True):
    phi = np.arange(n) * 2.0 * math.pi / n
    return np.column_stack([radius * np.cos(phi), radius * np.sin(phi)])


@pytest.mark.parametrize("radius, n", [(100.0, 628), (25.0, 200), (500.0, 1000)])
def test_eq4_curvature_of_a_sampled_circle(radius, n):
    kappa = curvature_eq4(circle_points(radius, n), closed=True)
    assert np.all(np.abs(kappa * radius - 1.0) < 0.005)


def test_eq4_sign_follows_the_turn():
    clockwise = circle_points(50.0, 400)[::-1]
    assert np.all(curvature_eq4(clockwise, closed=True) < 0.0)


def test_arc_length_of_a_circle():
    path = Path(circle_points(100.0, 628), closed=True)
    chord = 2.0 * 100.0 * math.sin(math.pi / 628)
    assert path.length == pytest.approx(628 * chord, rel=1e-12)


def test_tracking_errors_on_a_straight():
    path = resolve_track("straight")
    err = tracking_errors(path, 100.3, -1.2, 0.1)
    assert err.closest.s == pytest.approx(100.3, abs=1e-12)
    assert (err.x_err, err.y_err) == pytest.approx((0.0, 1.2), abs=1e-12)
    assert err.rho == pytest.approx(1.2, abs=1e-12)
    assert err.lateral == pytest.approx(-1.2, abs=1e-12)  # right of the path
    assert err.heading_err == pytest.approx(-0.1, abs=1e-12)


def test_search_follows_progress_where_the_road_passes_near_itself():
    # a hairpin: out along y = 0, a half circle of radius 3 m, back along y = 6
    out = np.column_stack([np.arange(0.0, 100.0, 1.0), np.zeros(100)])
    phi = np.linspace(-math.pi / 2, math.pi / 2, 12)[1:-1]
    bend = np.column_stack([100.0 + 3.0 * np.cos(phi), 3.0 + 3.0 * np.sin(phi)])
    back = np.column_stack([np.arange(100.0, 0.0, -1.0), np.full(100, 6.0)])
    path = Path(np.vstack([out, bend, back]))
    point = (50.0, 3.5)  # nearer to the return leg
    assert path.closest_point(*point).y == pytest.approx(6.0)
    outward = path.closest_point(*point, s_hint=48.0)
    assert outward.y == pytest.approx(0.0) and outward.s == pytest.approx(50.0)


def test_search_wraps_on_a_closed_track():
    path = resolve_track("circuit")
    near_end = path.length - 0.5
    x, y, _, _ = path.sample(near_end)
    found = path.closest_point(float(x), float(y), s_hint=path.length - 3.0)
    assert found.s == pytest.approx(near_end, abs=1e-9)
    x, y, _, _ = path.sample(2.0)
    assert path.closest_point(float(x), float(y), s_hint=path.length - 1.0).s == pytest.approx(2.0, abs=1e-9)


@pytest.mark.parametrize("name", list(BUILTIN_TRACKS))
def test_builtin_tracks_are_evenly_sampled_and_smooth(name):
    path = resolve_track(name)
    steps = np.hypot(*np.diff(path.points, axis=0).T)
    assert np.all(np.abs(steps - 1.0) < 0.03)
    assert np.max(np.abs(path.curvature)) < 0.011  # no radius below about 90 m


def test_csv_track_resampled_and_closed(tmp_path):
    pts = circle_points(40.0, 90)
    f = tmp_path / "ring.csv"
    f.write_text("x,y\n" + "\n".join(f"{x},{y}" for x, y in np.vstack([pts, pts[:1]])) + "\n")
    path = load_track_csv(str(f))
    assert path.closed and path.name == "ring.csv"   # the name its messages give
    assert np.all(np.abs(path.curvature * 40.0 - 1.0) < 0.01)


@pytest.mark.parametrize("content", ["999999990,0\n999999995,0\n1e9,0\n", "0,-999999990\n0,-999999995\n0,-1e9\n"])
def test_a_csv_track_may_reach_the_largest_coordinate_itself(tmp_path, content):
    f = tmp_path / "far.csv"
    f.write_text(content)
    assert load_track_csv(str(f)).length == pytest.approx(10.0, abs=1e-6)


@pytest.mark.parametrize("content, message", [
    ("x,y\n0,0\n1,1\n", "needs at least 3 points"),
    ("x,y\n0,0\n1,oops\n2,2\n", "line 3: expected two numbers"),
    ("0,0\n1,0\n1,0\n2,0\n", "coincide"),
    ("x,y\n0,0\n1,inf\n2,0\n", "line 3: x,y must be finite numbers"),
    ("x,y\n0,0\n1,0\n-1.7e308,0\n", "line 4: coordinates beyond 1e\\+09 m, got '-1.7e308,0'"),
    ("x,y\n0,0\n1,0\n2,1.5e9\n", "line 4: coordinates beyond 1e\\+09 m, got '2,1.5e9'"),
    ("x,y\n0,0\n1,0\nx,y\n2,0\n", "line 4: expected two numbers x,y, got 'x,y'"),   # a header only on line 1
    ("x,y\nfoo\n0,0\n1,0\n2,0\n", "line 2: expected two numbers x,y, got 'foo'"),
])
def test_bad_csv_track_names_the_file(tmp_path, content, message):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    with pytest.raises(ValueError, match=message) as info, warnings.catch_warnings():
        warnings.simplefilter("error")   # refused before any arithmetic overflows
        resolve_track(str(f))
    assert str(f) in str(info.value)


def test_a_csv_track_of_three_points_is_open_unless_it_returns_within_a_millimetre(tmp_path):
    f = tmp_path / "three.csv"
    f.write_text("0,0\n1,0\n2,0.5\n")
    assert not load_track_csv(str(f)).closed
    f.write_text("0,0\n10,0\n10,10\n0,10\n0.5,0\n")   # ends 0.5 m from its start: open
    assert not load_track_csv(str(f)).closed
    f.write_text("0,0\n10,0\n10,10\n0,10\n0.0005,0\n")
    assert load_track_csv(str(f)).closed


def test_unknown_track():
    with pytest.raises(ValueError, match="neither a built-in track"):
        resolve_track("moon")


@pytest.mark.parametrize("lane, width, margin", [(3.5, 2.55, 0.475), (3.75, 2.5, 0.625), (2.55, 2.55, 0.0)])
def test_lane_margin_is_half_the_room_beside_the_vehicle(lane, width, margin):
    assert lane_margin(lane, width) == pytest.approx(margin, abs=1e-12)


def circle(radius, n, closed):
    phi = np.arange(n) * 2.0 * math.pi / n if closed else np.linspace(0.0, 1.5 * math.pi, n)
    return np.column_stack([radius * np.sin(phi), radius - radius * np.cos(phi)]), phi


@pytest.mark.parametrize("closed", [True, False], ids=["closed", "open"])
def test_headings_and_curvature_of_a_circle_at_every_point_and_between(closed):
    points, phi = circle(120.0, 400, closed)
    path = Path(points, closed=closed)
    # every point's heading is the circle's tangent there (up to the half step of a chord's direction)
    np.testing.assert_allclose(np.cos(path.headings()[:len(phi)] - phi), 1.0, atol=1e-4)
    np.testing.assert_allclose(path.curvature, 1.0 / 120.0, rtol=1e-3)   # at both ends too
    s = np.linspace(0.0, path.length, 997)
    x, y, heading, kappa = path.sample(s)
    np.testing.assert_allclose(np.hypot(x, y - 120.0), 120.0, atol=0.01)
    np.testing.assert_allclose(np.cos(heading - s / 120.0), 1.0, atol=1e-4)
    assert path.s[0] == 0.0 and path.length == pytest.approx(120.0 * phi[-1] + (2 * math.pi / 400 * 120.0 if closed
                                                                                 else 0.0), rel=1e-4)
    if closed:   # at the closing point, the heading of the start (one turn on) and the same curvature
        end = path.point_at(path.length - 1e-9)
        assert math.remainder(end.heading, 2.0 * math.pi) == pytest.approx(0.0, abs=2e-3)
        assert end.curvature == pytest.approx(1 / 120.0, rel=1e-3)


def test_a_path_of_three_points_is_the_least_and_the_messages_name_what_is_wrong():
    assert Path([[0, 0], [1, 0], [2, 0]], name="three").length == 2.0
    cases = [([[0, 0], [1, 0]], r"track 'p': needs at least 3 points given as x, y"),
             ([[0, 0, 0], [1, 0, 0], [2, 0, 0]], r"track 'p': needs at least 3 points given as x, y"),
             ([[0, 0], [1, float("nan")], [2, 0]], r"track 'p': points must be finite numbers"),
             ([[0, 0], [1, 0], [2e9, 0]], r"track 'p': coordinates beyond 1e\+09 m"),
             ([[0, 0], [1, 0], [2, 0], [2, 0], [3, 0]], r"track 'p': points 2 and 3 coincide")]
    for points, message in cases:
        with pytest.raises(InputError, match=message):
            Path(points, name="p")
    with pytest.raises(InputError, match=r"track 'p': points 3 and 0 coincide"):   # the closing segment
        Path([[0, 0], [1, 0], [1, 1], [0, 0]], closed=True, name="p")
    assert Path([[0, 0], [1, 0], [2, 0]]).name == "path"


def test_eq4_where_the_curvature_varies_at_the_ends_of_open_and_closed_paths():
    # an ellipse (closed), starting at t = pi / 4, where its curvature changes fast
    a, b, n = 200.0, 100.0, 2000
    t = math.pi / 4 + np.arange(n) * 2 * math.pi / n
    ellipse = np.column_stack([a * np.cos(t), b * np.sin(t)])
    exact = a * b / (a * a * np.sin(t) ** 2 + b * b * np.cos(t) ** 2) ** 1.5
    for kappa in (curvature_eq4(ellipse, closed=True), Path(ellipse, closed=True).curvature):
        assert len(kappa) == n
        np.testing.assert_allclose(kappa[[0, 1, -2, -1]], exact[[0, 1, -2, -1]], rtol=2e-4)
    # a clothoid (open), curvature 0.002 to 0.01 over 300 m: the ends take their neighbour's value
    from truckassist.tracks import track_from_curvature

    points = track_from_curvature([(300.0, 0.002, 0.01)], spacing=1.0)
    kappa = curvature_eq4(points, closed=False)
    s = np.arange(len(points)) * 1.0
    assert len(kappa) == len(points)
    np.testing.assert_allclose(kappa[1:-1], 0.002 + 0.008 * s[1:-1] / 300.0, atol=2e-5)
    assert (kappa[0], kappa[-1]) == (kappa[1], kappa[-2])


def wavy(closed):
    """A closed ring of radius 150 m with a ripple, or an open S of two 120 m arcs: curves of 60 m radius at least."""
    if closed:
        phi = np.arange(1500) * 2 * math.pi / 1500
        r = 150.0 + 6.0 * np.sin(5 * phi)
        return np.column_stack([r * np.cos(phi), r * np.sin(phi)])
    from truckassist.tracks import track_from_curvature

    return track_from_curvature([(80.0, 0.0, 0.0), (190.0, 1 / 120, 1 / 120), (190.0, -1 / 120, -1 / 120),
                                 (80.0, 0.0, 0.0)], spacing=0.5)


@pytest.mark.parametrize("closed", [False, True], ids=["open", "closed"])
def test_the_walk_from_a_hint_finds_what_a_brute_force_search_finds(closed):
    path = Path(wavy(closed), closed=closed)
    a = path.points
    b = np.roll(a, -1, axis=0) if closed else a[1:]
    a = a if closed else a[:-1]

    def brute_force(x, y):   # every segment's nearest point, written here: (distance, arc length)
        d = b - a
        t = np.clip(((x - a[:, 0]) * d[:, 0] + (y - a[:, 1]) * d[:, 1]) / (d ** 2).sum(axis=1), 0.0, 1.0)
        gap = np.hypot(a[:, 0] + t * d[:, 0] - x, a[:, 1] + t * d[:, 1] - y)
        k = int(np.argmin(gap))
        return gap[k], path.s[k] + t[k] * math.hypot(*d[k])
    rng = np.random.default_rng(5)
    L = path.length
    # about the closing point of the ring: the walk across it, forward and back, with fixed hints
    seam = [(L - 2.3, 0.5), (L - 0.1, 3.0), (1.7, L - 3.0), (0.2, L - 30.0)] if closed else []
    cases = [(s, None) for s in [rng.uniform(15.0, L - 45.0) for _ in range(250)]] + seam
    for s_true, fixed_hint in cases:
        p = path.point_at(s_true)
        offset = rng.uniform(-2.0, 2.0)
        x, y = p.x - offset * math.sin(p.heading), p.y + offset * math.cos(p.heading)
        # the walk goes up to 40 m ahead of the hint and 10 m back
        hint = fixed_hint if fixed_hint is not None else s_true - rng.uniform(-9.0, 38.0)
        found = path.closest_point(x, y, hint)
        distance, s_nearest = brute_force(x, y)
        # on the inner side of a bend two neighbouring chords can both hold a nearest point, microns apart
        # in distance: the walk keeps the one it reaches first
        assert math.hypot(found.x - x, found.y - y) == pytest.approx(distance, abs=1e-4)
        assert found.s == pytest.approx(s_nearest, abs=1e-6 if math.hypot(found.x - x, found.y - y) - distance < 1e-9
                                        else 1.0)
        everywhere = path.closest_point(x, y)   # the global search agrees, to the same microns
        assert math.hypot(everywhere.x - x, everywhere.y - y) == pytest.approx(distance, abs=1e-9)
        x_s, y_s, h_s, k_s = path.sample(found.s)
        assert (found.x, found.y) == pytest.approx((float(x_s), float(y_s)), abs=1e-9)
        assert math.cos(found.heading - float(h_s)) == pytest.approx(1.0) and found.curvature == pytest.approx(float(k_s))


def test_arc_lengths_beyond_the_ends_are_clipped_on_an_open_path_and_wrap_on_a_closed_one():
    open_path, closed_path = Path(wavy(False)), Path(wavy(True), closed=True)
    for s, same in ((-5.0, 0.0), (open_path.length + 7.0, open_path.length)):
        assert np.allclose(open_path.sample(s), open_path.sample(same))
        assert open_path.point_at(s).s == pytest.approx(same)
    L = closed_path.length
    for s in (L + 12.5, -3.0, 2 * L + 0.25):
        assert np.allclose(closed_path.sample(s), closed_path.sample(s % L))
        assert closed_path.point_at(s).s == pytest.approx(s % L)
        assert closed_path.segment_at(s % L) == int(np.searchsorted(closed_path.s, s % L, side="right")) - 1
    assert open_path.segment_at(open_path.length) == open_path.n_segments - 1 and open_path.segment_at(-1.0) == 0


def straight_path(length=100, spacing=1.0):
    x = np.arange(0.0, length + spacing / 2, spacing)
    return Path(np.column_stack([x, 0.0 * x]))


@pytest.mark.parametrize("hint, x, expected", [
    (10.5, 80.0, 51.0),    # ahead: to the first segment end at or beyond 40 m from the hint
    (10.0, 80.0, 50.0),    # a window that ends on a point ends there
    (60.5, 5.0, 50.0),     # behind: to the first segment start at or before 10 m from the hint
    (60.0, 5.0, 50.0),
    (95.5, 130.0, 100.0),  # not beyond the ends of an open path
    (4.5, -30.0, 0.0),
])
def test_the_walk_from_a_hint_stays_within_its_window(hint, x, expected):
    assert straight_path().closest_point(x, 0.5, hint).s == expected


def open_ring():
    """A ring of radius 150 m left open: its last point 0.63 m short of its first."""
    phi = np.arange(1500) * 2 * math.pi / 1500
    return Path(np.column_stack([150.0 * np.cos(phi), 150.0 * np.sin(phi)]))


def test_the_walk_does_not_run_from_one_end_of_an_open_path_onto_its_other_end():
    path = open_ring()
    near_start = (150.0 * math.cos(0.001), 150.0 * math.sin(0.001))   # 15 cm after the start
    assert path.closest_point(*near_start, s_hint=path.length - 3.0).s == pytest.approx(path.length)
    near_end = (150.0 * math.cos(-0.008), 150.0 * math.sin(-0.008))   # beyond the end, before the start
    assert path.closest_point(*near_end, s_hint=2.0).s == 0.0


def test_a_point_found_at_the_closing_point_of_a_closed_path_is_at_arc_length_0():
    points, _ = circle(120.0, 400, closed=True)
    path = Path(points, closed=True)
    outside = 1.01 * points[0] - 0.01 * np.array([0.0, 120.0])   # radially out from the first point
    for hint in (0.2, path.length - 0.2):
        found = path.closest_point(*outside, s_hint=hint)
        assert found.s == pytest.approx(0.0, abs=1e-9) and 0.0 <= found.s < path.length
        assert (found.x, found.y) == pytest.approx(tuple(points[0]), abs=1e-9)


def mid_segment_headings(path):
    """At the middle of every segment (the closing one too), the heading and the direction half way between
    the tangents at its two ends (worked out here from the points: central differences, as eq. 4's P')."""
    p = path.points
    n = len(p)
    tangent = np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)
    u = tangent / np.hypot(*tangent.T)[:, None]
    between = u + np.roll(u, -1, axis=0)
    expected = np.arctan2(between[:, 1], between[:, 0])
    middles = path.s[:-1] + 0.5 * np.diff(path.s)
    found = np.array([path.point_at(float(s)).heading for s in middles])
    return found[:n], expected[:n]


@pytest.mark.parametrize("shape", ["triangle", "clockwise", "figure_eight", "twice_around"])
def test_headings_between_the_points_of_a_closed_path_turn_the_short_way(shape):
    phi = np.arange(300) * 2 * math.pi / 300
    points = {
        "triangle": np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 8.0]]),
        "clockwise": np.column_stack([50.0 * np.cos(-phi), 50.0 * np.sin(-phi)]),
        "figure_eight": np.column_stack([60.0 * np.sin(phi), 30.0 * np.sin(2.0 * phi)]),   # no net turn
        # a limacon with an inner loop: winds twice around its inner point
        "twice_around": np.column_stack([(20.0 + 40.0 * np.cos(phi)) * np.cos(phi),
                                         (20.0 + 40.0 * np.cos(phi)) * np.sin(phi)]),
    }[shape]
    found, expected = mid_segment_headings(Path(points, closed=True))
    assert np.all(np.cos(found - expected) > 1.0 - 1e-9)
    assert np.all((-math.pi <= found) & (found < math.pi))


def test_between_points_the_curvature_is_interpolated_linearly():
    # a parabola y = x^2 / 200: eq. 4's curvature varies from point to point
    x = np.arange(0.0, 60.0, 1.0)
    path = Path(np.column_stack([x, x * x / 200.0]))
    k = path.curvature
    middles = path.s[:-1] + 0.3 * np.diff(path.s)
    expected = k[:-1] + 0.3 * np.diff(k)
    assert [path.point_at(float(s)).curvature for s in middles] == pytest.approx(list(expected), rel=1e-12)
    assert list(path.sample(middles)[3]) == pytest.approx(list(expected), rel=1e-12)
    assert (path.sample(0.4)[3], path.point_at(0.4).curvature) == pytest.approx((k[0], k[0]))


def test_a_path_samples_the_same_from_a_scalar_and_an_array_and_steps_of_any_length():
    path = Path([[0.0, 0.0], [2.0, 0.0], [4.0, 1.0], [7.0, 1.0]])   # segments of 2, 2.24 and 3 m
    for s in (0.5, 1.0, 2.9, 5.5):
        p = path.point_at(s)
        assert [float(v[0]) for v in path.sample(np.array([s]))] == pytest.approx([p.x, p.y, p.heading, p.curvature])
    # the nearest point of a segment longer than a metre
    assert path.closest_point(5.5, 3.0, s_hint=4.7).x == pytest.approx(5.5)
    assert path.closest_point(1.5, -1.0, s_hint=0.2).s == pytest.approx(1.5)


def test_the_arrays_of_a_path_cannot_be_changed_by_its_users():
    path = straight_path(10)
    for array in (path.points, path.s, path.curvature, path.headings()):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0


def test_coordinates_up_to_the_limit_are_accepted_and_named_in_repr():
    path = Path([[0.0, 0.0], [1e9, 0.0], [1e9, 1.0]], name="far")
    assert repr(path) == "Path('far', 3 points, open, 1000000001.0 m)"
    assert repr(Path([[0, 0], [3, 0], [0, 4]], closed=True, name="t")) == "Path('t', 3 points, closed, 12.0 m)"


def test_eq4_takes_a_path_as_open_unless_told():
    points = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.5], [3.0, 1.5]])
    assert list(curvature_eq4(points)) == list(curvature_eq4(points, closed=False))
    assert list(curvature_eq4(points)) != list(curvature_eq4(points, closed=True))


def distance_to_boundary(points, ring):
    """The distance of each point to the closed polyline ``ring`` (complex, first vertex repeated at the end)."""
    a, b = ring[:-1], ring[1:]
    d = b - a
    z = points[:, None]
    t = np.clip(((z - a) * d.conjugate()).real / np.maximum(np.abs(d) ** 2, 1e-300), 0.0, 1.0)
    return np.abs(z - (a + t * d)).min(axis=1)


def ring_area(ring):
    return 0.5 * abs(float((ring[:-1].conjugate() * ring[1:]).imag.sum()))


@pytest.mark.parametrize("track, s_start, length", [("night", 150.0, 300.0), ("circuit", 1300.0, 200.0),
                                                    ("day", 0.0, 400.0)])
def test_the_corridor_keeps_within_a_centimetre_of_the_lane_edges_with_no_more_chords_than_that_needs(
        track, s_start, length):
    from truckassist.path import Corridor

    path, half_width, deviation = resolve_track(track), 1.75, 0.01
    corridor = Corridor(path, half_width)
    ring = corridor.ring(s_start, length)
    # the true edges, every 5 cm, written here from the path's points and headings
    s = s_start + np.linspace(0.0, length, int(length / 0.05) + 1)
    x, y, heading, _ = path.sample(s)
    centre, normal = x + 1j * y, 1j * half_width * np.exp(1j * heading)
    gap = distance_to_boundary(np.concatenate([centre + normal, centre - normal]), ring)
    assert gap.max() < deviation + 2e-4
    # the vertices lie on the edges: half a lane width across the heading at a point, which is a few
    # micrometres more than from the path's chords in a curve
    vertices = ring[:-1]
    to_path = np.array([math.hypot(v.real - p.x, v.imag - p.y) for v in vertices
                        for p in [path.closest_point(v.real, v.imag)]])
    assert np.abs(to_path - half_width).max() < 5e-5
    # as few chords as a sagitta of 1 cm allows: one per sqrt(8 deviation / k) of edge
    k = np.abs(path.sample(s)[3])
    needed = 2.0 * float(np.sum(np.sqrt(k / (8.0 * deviation)) * 0.05))
    assert len(vertices) <= needed * 1.25 + 8
    if k.max() > 1e-3:
        assert gap.max() > 0.5 * deviation   # no chords needlessly short
    # its area is the strip's, 2 w L, less the chords' segments
    assert 0.0 < 2.0 * half_width * length - ring_area(ring) < 2.0 * deviation * length


def spiral_edges(straight_from=None, bump=0.0, length=400.0):
    """The two edges of a road whose curvature grows from 0 to 1/50 m over 400 m (straight on from
    ``straight_from`` metres), ``length`` long, points every 0.5 m (the even ones; the odd ones half way
    between); the left edge's first point half way moved ``bump`` metres to the left."""
    s = np.arange(0.0, length + 0.125, 0.25)
    turning = np.minimum(s, straight_from or s[-1])
    heading = 0.5 * (turning / 400.0) * turning / 50.0
    centre = np.concatenate([[0.0], np.cumsum(0.25 * np.exp(0.5j * (heading[1:] + heading[:-1])))])
    left, right = (centre + side * 1.75j * np.exp(1j * heading) for side in (1.0, -1.0))
    left[1] += bump * 1j * np.exp(1j * heading[1])
    return [left, right]


@pytest.mark.parametrize("edges", [spiral_edges(), spiral_edges(straight_from=250.0), spiral_edges(bump=0.05),
                                   spiral_edges(straight_from=0.0, length=128.0)],
                         ids=["spiral", "spiral then straight", "a bump at the first point half way",
                              "a straight of 2^8 chords"])
@pytest.mark.parametrize("deviation", [0.01, 0.002])
def test_the_knots_make_each_chord_as_long_as_the_deviation_allows(edges, deviation):
    from truckassist.path import _knots

    def gap(edge, a, b):   # the farthest point between from the segment of the chord
        p, q, between = edge[2 * a], edge[2 * b], edge[2 * a + 1:2 * b]
        t = np.clip(((between - p) * (q - p).conjugate()).real / abs(q - p) ** 2, 0.0, 1.0)
        return np.abs(between - (p + t * (q - p))).max(initial=0.0)

    n = (len(edges[0]) + 1) // 2
    knots = _knots(edges, deviation).tolist()
    assert knots[0] == 0 and knots[-1] == n - 1
    for a, b in zip(knots, knots[1:]):
        assert b == a + 1 or max(gap(edge, a, b) for edge in edges) <= deviation   # a chord to the next point
        assert b == n - 1 or max(gap(edge, a, b + 1) for edge in edges) > deviation   # one point more is too far


def test_a_corridor_of_an_open_path_has_no_knot_at_its_ends():
    from truckassist.path import Corridor

    path = resolve_track("night")   # open
    corridor = Corridor(path, 1.75)
    ring = corridor.ring(0.0, path.length)
    assert 0.0 < min(corridor._knots) and max(corridor._knots) < path.length
    assert np.abs(np.diff(ring)).min() > 1e-6   # no vertex given twice


def test_a_corridor_of_a_closed_path_goes_across_the_closing_point_once_at_most():
    from truckassist.path import Corridor

    path = resolve_track("circuit")
    corridor = Corridor(path, 1.75)
    whole = corridor.ring(100.0, 10.0 * path.length)            # one turn at most
    assert ring_area(whole) == pytest.approx(ring_area(corridor.ring(100.0, path.length - 1e-6)), rel=1e-6)
    seam = corridor.ring(path.length - 20.0, 50.0)
    assert ring_area(seam) == pytest.approx(2.0 * 1.75 * 50.0, rel=1e-3)   # across the seam, as a 50 m strip
    # the closing point is a knot: the lane edges there, across its heading, are vertices
    start = path.point_at(0.0)
    across = 1j * 1.75 * complex(math.cos(start.heading), math.sin(start.heading))
    for edge in (complex(start.x, start.y) + across, complex(start.x, start.y) - across):
        assert np.abs(seam - edge).min() < 1e-9


def test_a_corridor_of_an_open_path_starts_and_ends_where_asked_within_the_path():
    from truckassist.path import Corridor

    corridor = Corridor(straight_path(100), 1.75)
    for s_start, length, expected in ((0.3, 50.0, 50.0), (10.0, 0.5, 0.5), (-5.0, 20.0, 20.0), (90.0, 30.0, 10.0)):
        assert ring_area(corridor.ring(s_start, length)) == pytest.approx(3.5 * expected, rel=1e-12)
    eye = complex(10.0, 0.3)
    with_apex = corridor.ring(10.0, 20.0, apex=eye)
    assert eye in with_apex and len(with_apex) == len(corridor.ring(10.0, 20.0)) + 1
    polygon = corridor.polygon(10.0, 20.0)
    ring = corridor.ring(10.0, 20.0)
    assert np.array_equal(polygon[:, 0] + 1j * polygon[:, 1], ring[:-1])


def test_a_corridor_is_made_once_per_path_width_and_deviation_and_cannot_be_changed(tmp_path):
    from truckassist.path import Corridor

    day = resolve_track("day")
    shared = Corridor.shared(day, 1.75, 0.01)
    assert Corridor.shared(day, 1.75, 0.01) is shared
    assert Corridor.shared(day, 1.5, 0.01) is not shared and Corridor.shared(day, 1.75, 0.02) is not shared
    np.testing.assert_array_equal(shared.ring(300.0, 150.0), Corridor(day, 1.75, 0.01).ring(300.0, 150.0))
    for corridor in (shared, Corridor(day, 1.5, 0.01)):   # also one made anew (not from the cache)
        for edge in (corridor._left, corridor._right):
            with pytest.raises(ValueError, match="read-only"):
                edge[0] = 0.0
    # a track file read again after it changed is another path, with its own corridor
    track = tmp_path / "track.csv"
    track.write_text("x,y\n" + "".join(f"{x},0\n" for x in range(0, 200, 5)))
    first = Corridor.shared(resolve_track(str(track)), 1.75)
    track.write_text("x,y\n" + "".join(f"{x},{0.001 * x * x}\n" for x in range(0, 200, 5)))
    os.utime(track, (1e9, 1e9))   # another modification time, however fast the two writes
    assert Corridor.shared(resolve_track(str(track)), 1.75) is not first
