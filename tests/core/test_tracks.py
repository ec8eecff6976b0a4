"""The built-in roads against their drawings, integrated here independently of the tracks module.

Each road is written down as it was designed (straights; curves of a radius entered and left
along clothoids; a half-cosine lane change; a stadium), the heading integrated in closed form
and the position with Simpson's rule on a 1 cm grid; the tracks module integrates the midpoint
rule on 5 cm steps, so the two agree to well below a millimetre where both are right.
"""
import math

import numpy as np
import pytest

from truckassist.tracks import BUILTIN_TRACKS, resolve_track


def straight(length):
    return [(length, 0.0, 0.0)]


def curve(radius, arc, transition):
    """A curve of ``radius`` (negative: to the right) over ``arc``, with clothoids of ``transition`` either side."""
    k = 1.0 / radius
    return [(transition, 0.0, k), (arc, k, k), (transition, k, 0.0)]


DRAWINGS = {
    # rural road with sweeping curves, radii 250-450 m
    "day": [*straight(150), *curve(400, 220, 70), *straight(180), *curve(-300, 260, 70), *straight(120),
            *curve(250, 230, 60), *straight(200), *curve(-450, 300, 80), *straight(160), *curve(300, 200, 60),
            *straight(550)],
    # tighter road, radii 120-200 m
    "night": [*straight(100), *curve(150, 160, 50), *straight(80), *curve(-120, 180, 45), *straight(60),
              *curve(200, 200, 50), *straight(90), *curve(-140, 220, 45), *straight(70), *curve(160, 150, 50),
              *straight(400)],
    "straight": straight(1000),
    "curve_r100": [*straight(100), (0.5 * math.pi * 100.0, 0.01, 0.01), *straight(150)],
}


def integrated(pieces, ds=0.01):
    """(s, x, y) every ``ds`` along pieces of linearly varying curvature, from the origin heading along +x."""
    s_all, heading_all, s0, heading0 = [], [], 0.0, 0.0
    for length, k0, k1 in pieces:
        u = np.linspace(0.0, length, int(round(length / ds)) + 1)
        heading_all.append(heading0 + k0 * u + 0.5 * (k1 - k0) / length * u * u)   # the integral of the curvature
        s_all.append(s0 + u)
        s0, heading0 = s0 + length, heading_all[-1][-1]
    s, heading = np.concatenate(s_all), np.concatenate(heading_all)
    keep = np.concatenate([[True], np.diff(s) > 0.0])          # the pieces' joints once
    s, heading = s[keep], heading[keep]
    x, y = (np.concatenate([[0.0], np.cumsum(_simpson_pairs(f(heading), s))]) for f in (np.cos, np.sin))
    return s[::2], x, y


def _simpson_pairs(values, s):
    """Simpson's rule over each pair of intervals (s[0], s[2]), (s[2], s[4]), ..."""
    n = (len(s) - 1) // 2 * 2
    h = s[2:n + 1:2] - s[0:n - 1:2]
    return h / 6.0 * (values[0:n - 1:2] + 4.0 * values[1:n:2] + values[2:n + 1:2])


# the track module integrates whole 5 cm steps: curve_r100's quarter circle of 157.08 m is built 157.10 m long,
# turning 0.012 deg more, which puts the end of the straight after it 3.1 cm aside; every other piece of every
# road is a whole number of steps
OFF_ITS_DRAWING = {"curve_r100": 0.032}


@pytest.mark.parametrize("name", sorted(DRAWINGS))
def test_a_road_drawn_from_curvature_follows_its_drawing(name):
    path = resolve_track(name)
    s, x, y = integrated(DRAWINGS[name])
    drawn = sum(p[0] for p in DRAWINGS[name])
    assert drawn - 1.0 < path.length <= drawn + 0.05     # the points are whole metres apart: the last part is cut
    metres = np.arange(len(path.points), dtype=float)    # a point every metre from the start
    gap = np.hypot(path.points[:, 0] - np.interp(metres, s, x), path.points[:, 1] - np.interp(metres, s, y))
    assert gap.max() < OFF_ITS_DRAWING.get(name, 1e-3), f"{name}: {gap.max():.2e} m off its drawing at {gap.argmax()} m"


def test_the_lane_change_shifts_3_5_m_to_the_left_along_a_half_cosine():
    path = resolve_track("lane_change")
    x, y = path.points.T
    shift = np.clip((x - 200.0) / 80.0, 0.0, 1.0)
    assert np.abs(y - 1.75 * (1.0 - np.cos(math.pi * shift))).max() < 1e-3
    assert x[0] == 0.0 and x[-1] == pytest.approx(500.0, abs=1e-9)
    steps = np.hypot(*np.diff(path.points, axis=0).T)
    assert np.ptp(steps) < 1e-6 and steps[0] == pytest.approx(1.0, abs=0.01)


def test_the_circuit_is_a_closed_stadium_of_300_m_straights_and_120_m_half_circles():
    path = resolve_track("circuit")
    # the chords of the half circles are 2 mm shorter in all than their arcs
    assert path.closed and path.length == pytest.approx(2.0 * (300.0 + math.pi * 120.0), abs=3e-3)
    x, y = path.points.T
    on_straight = (x >= 0.0) & (x <= 300.0) & ((np.abs(y) < 1e-9) | (np.abs(y - 240.0) < 1e-9))
    centre_x = np.where(x > 150.0, 300.0, 0.0)
    on_arc = np.abs(np.hypot(x - centre_x, y - 120.0) - 120.0) < 1e-9
    assert np.all(on_straight | on_arc)
    assert abs(np.count_nonzero(on_arc & (x > 300.0)) - np.count_nonzero(on_arc & (x < 0.0))) <= 1
    assert np.count_nonzero(on_arc) > 2 * 370     # two half circles of 377 m
    steps = np.hypot(*np.diff(path.points, axis=0).T)
    assert np.all(np.abs(steps - 1.0) < 1e-3)


def test_every_built_in_road_is_drawn_here():
    assert set(BUILTIN_TRACKS) == set(DRAWINGS) | {"lane_change", "circuit"}


def test_coincident_points_of_a_csv_track_are_named_by_their_lines_in_the_file(tmp_path):
    from truckassist.model import InputError

    track = tmp_path / "t.csv"
    track.write_text("x,y\n0,0\n\n1,0\n1,0\n2,0\n")
    with pytest.raises(InputError, match=r"^track file '.*t\.csv': points on lines 4 and 5 coincide$"):
        resolve_track(str(track))


def test_a_csv_track_of_very_unevenly_spaced_points_is_refused_before_resampling(tmp_path):
    from truckassist.model import InputError

    track = tmp_path / "uneven.csv"
    x = np.concatenate([np.arange(0.0, 1.0, 1e-3), [1e5]])   # a median spacing of 1 mm, then 100 km
    np.savetxt(track, np.column_stack([x, 0.0 * x]), delimiter=",")
    with pytest.raises(InputError, match=r"median spacing of 0\.001 m the track would be 1e\+08 points \(at most 2000000\)"):
        resolve_track(str(track))


def test_a_closed_csv_track_is_resampled_evenly_across_its_closing_point(tmp_path):
    track = tmp_path / "square.csv"
    side = np.arange(0.0, 40.0, 2.0)
    square = np.vstack([np.column_stack([side, 0 * side]), np.column_stack([0 * side + 40, side]),
                        np.column_stack([40 - side, 0 * side + 40]), np.column_stack([0 * side, 40 - side])[:-1],
                        [[0, 0]]])   # the last side's last point left out: 4 m from the first point
    np.savetxt(track, square, delimiter=",")
    path = resolve_track(str(track))
    assert path.closed and path.length == pytest.approx(160.0)
    steps = np.hypot(*np.diff(np.vstack([path.points, path.points[:1]]), axis=0).T)
    assert len(path.points) == 80 and np.allclose(steps, 2.0, atol=1e-9)


def test_a_csv_track_is_read_again_when_the_file_changes(tmp_path):
    import os

    track = tmp_path / "changing.csv"
    np.savetxt(track, [[0, 0], [1, 0], [2, 0], [3, 0]], delimiter=",")
    assert resolve_track(str(track)).length == pytest.approx(3.0)
    np.savetxt(track, [[0, 0], [1, 0], [2, 0], [3, 0], [4, 0], [5, 0]], delimiter=",")
    os.utime(track, ns=(os.stat(track).st_atime_ns, os.stat(track).st_mtime_ns + 10**9))   # a later time for sure
    assert resolve_track(str(track)).length == pytest.approx(5.0)


@pytest.mark.parametrize("text", [
    "x,y\n0,0\n1.5,0.25\n3,0.5\n4.5,0.75\n",
    "x;y\n0;0\n1,5;0,25\n3;0,5\n4,5;0,75\n",       # a spreadsheet's decimal comma
    "x;y\n0;0\n1.5;0.25\n3;0.5\n4.5;0.75\n",
])
def test_a_csv_track_separated_by_commas_or_by_semicolons_with_decimal_commas_is_the_same(tmp_path, text):
    track = tmp_path / "t.csv"
    track.write_text(text)
    path = resolve_track(str(track))
    assert path.points[[0, -1]] == pytest.approx(np.array([[0.0, 0.0], [4.5, 0.75]]))
    assert path.length == pytest.approx(math.hypot(4.5, 0.75))


def test_a_csv_track_in_utf_8_is_read_the_same_where_the_locale_is_not_utf_8(tmp_path):
    import os
    import subprocess
    import sys

    track = tmp_path / "t.csv"
    track.write_text("x (m),y (m) \u2013 Stra\u00dfe\n0,0\n1,0\n2,0\n", encoding="utf-8")
    # the C locale without Python's UTF-8 mode: ASCII, as Windows' cp1252 would not read the header either
    assert resolve_track(str(track)).length == 2.0   # here (and so mutmut sees this test reach the reader)
    env = {**os.environ, "LC_ALL": "C", "PYTHONUTF8": "0", "PYTHONCOERCECLOCALE": "0"}
    done = subprocess.run([sys.executable, "-c", "import locale, sys; from truckassist.tracks import load_track_csv; "
                           "print(locale.getpreferredencoding(False), load_track_csv(sys.argv[1]).length)", str(track)],
                          env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    encoding, length = done.stdout.split()
    assert "utf" not in encoding.lower() and length == "2.0"
