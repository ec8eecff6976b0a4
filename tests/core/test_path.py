"""Path geometry (Fig. 6, eq. 4) and tracks."""
import math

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
    assert path.closed
    assert np.all(np.abs(path.curvature * 40.0 - 1.0) < 0.01)


@pytest.mark.parametrize("content, message", [
    ("x,y\n0,0\n1,1\n", "needs at least 3 points"),
    ("x,y\n0,0\n1,oops\n2,2\n", "line 3: expected two numbers"),
    ("0,0\n1,0\n1,0\n2,0\n", "coincide"),
    ("x,y\n0,0\n1,inf\n2,0\n", "line 3: x,y must be finite numbers"),
    ("x,y\n0,0\n1,0\nx,y\n2,0\n", "line 4: expected two numbers x,y, got 'x,y'"),   # a header only on line 1
    ("x,y\nfoo\n0,0\n1,0\n2,0\n", "line 2: expected two numbers x,y, got 'foo'"),
])
def test_bad_csv_track_names_the_file(tmp_path, content, message):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    with pytest.raises(ValueError, match=message) as info:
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
