"""Inattention index (eq. 5) and the distraction warning."""
import math

import numpy as np
import pytest

from truckassist.inattention import (AreaProfile, InattentionInputs, InattentionMonitor,
                                     InattentionParameters, polygon_ring, sector_area)
from truckassist.tracks import BUILTIN_TRACKS
from truckassist.vehicle import point_ahead

from fine_eq5 import road_areas


def raster_area(polygon, eye, direction, half_angle, radius, n=1200):
    """Area of polygon and sector by counting the centres of an n x n grid (independent check)."""
    lo, hi = polygon.min(axis=0), polygon.max(axis=0)
    xs = lo[0] + (np.arange(n) + 0.5) * (hi[0] - lo[0]) / n
    ys = lo[1] + (np.arange(n) + 0.5) * (hi[1] - lo[1]) / n
    px, py = (a.ravel() for a in np.meshgrid(xs, ys))
    inside = np.zeros(px.shape, bool)
    for (x1, y1), (x2, y2) in zip(polygon, np.roll(polygon, -1, axis=0)):
        crosses = (y1 > py) != (y2 > py)
        inside ^= crosses & (px < (x2 - x1) * (py - y1) / np.where(crosses, y2 - y1, 1.0) + x1)
    dx, dy = px - eye[0], py - eye[1]
    off_axis = np.abs((np.arctan2(dy, dx) - direction + math.pi) % (2 * math.pi) - math.pi)
    in_sector = (off_axis <= half_angle) & (dx * dx + dy * dy <= radius * radius)
    cell = (hi[0] - lo[0]) * (hi[1] - lo[1]) / n**2
    return np.count_nonzero(inside & in_sector) * cell


PENTAGON = np.array([[0, 0], [10, 0], [10, 3], [5, 8], [0, 3]], float)


@pytest.mark.parametrize("eye", [(2.0, 1.0), (-5.0, 2.0), (12.0, 10.0), (5.0, 0.0)])
@pytest.mark.parametrize("direction", [0.3, 2.0, -1.0, 3.1])
def test_sector_area_matches_raster_count(eye, direction):
    exact = sector_area(PENTAGON, eye, [direction], 0.6, 7.0)[0]
    assert exact == pytest.approx(raster_area(PENTAGON, eye, direction, 0.6, 7.0), abs=0.05)


def test_sector_areas_of_several_directions_at_once_are_those_of_each():
    directions = [0.3, 3.1, -3.0, 2.0, -1.0]
    together = sector_area(PENTAGON, (2.0, 1.0), directions, math.radians(30.0), 100.0)
    alone = [sector_area(PENTAGON, (2.0, 1.0), [d], math.radians(30.0), 100.0)[0] for d in directions]
    np.testing.assert_allclose(together, alone, rtol=1e-12, atol=1e-12)


def test_sector_area_of_a_polygon_inside_the_sector_is_its_area():
    square = np.array([[5, -1], [7, -1], [7, 1], [5, 1]], float)
    assert sector_area(square, (0.0, 0.0), [0.0], 0.5, 100.0)[0] == pytest.approx(4.0, rel=1e-12)
    assert sector_area(square[::-1], (0.0, 0.0), [0.0], 0.5, 100.0)[0] == pytest.approx(4.0, rel=1e-12)


@pytest.mark.parametrize("direction", [0.0, 1.0, -2.0, math.pi - 0.1])
def test_sector_area_of_a_disk_sector(direction):
    big = np.array([[-300, -300], [300, -300], [300, 300], [-300, 300]], float)
    area = sector_area(big, (0.0, 0.0), [direction], math.radians(30.0), 50.0)
    assert area == pytest.approx([50.0**2 * math.radians(30.0)], rel=1e-12)


@pytest.mark.parametrize("direction", [0.3, 2.0, -1.0, 3.1])
def test_area_slopes_are_the_derivative_of_the_areas(direction):
    profile = AreaProfile(polygon_ring(PENTAGON), complex(2.0, 1.0), 7.0)
    area, slope = profile.sectors([direction], 0.6)
    h = 1e-6
    ahead, behind = (profile.sectors([direction + d], 0.6, slopes=False)[0] for d in (h, -h))
    assert slope[0] == pytest.approx((ahead - behind) / (2 * h), rel=1e-6, abs=1e-9)


def pose_on(monitor, s):
    """Rear-axle pose that puts the eye on the path at arc length s, heading along it."""
    p = monitor.path.point_at(s)
    off = monitor.params.eye_offset
    return p.x - off * math.cos(p.heading), p.y - off * math.sin(p.heading), p.heading


def index(monitor, s, yaw):
    x, y, theta = pose_on(monitor, s)
    return monitor.outputs(monitor.initial_state(), InattentionInputs(yaw, x, y, theta, 20.0)).i_p


def test_attentive_on_a_straight_road():
    monitor = InattentionMonitor(InattentionParameters(track="straight"))
    assert index(monitor, 100.0, 0.0) <= 0.02


@pytest.mark.parametrize("beyond", [-0.5, 0.0, 3.0])
def test_at_the_end_of_an_open_road_nothing_is_visible_and_nothing_is_nan(beyond):
    # the eye at (or past) the last point: the visible road is a cross-section, with edges of no length
    monitor = InattentionMonitor(InattentionParameters(track="straight"))
    eye_s = monitor.path.length + beyond
    x, y, theta = eye_s - monitor.params.eye_offset, 0.0, 0.0
    outputs = monitor.outputs(monitor.initial_state(), InattentionInputs(0.0, x, y, theta, 20.0))
    if beyond >= 0.0:
        assert (outputs.area, outputs.area_max, outputs.i_p) == (0.0, 0.0, 1.0)
    else:   # half a metre of road, 3.5 m wide: looking sideways sees more of it than ahead
        assert 0.0 < outputs.area <= outputs.area_max <= 0.5 * 3.5 and 0.0 < outputs.i_p < 1.0


@pytest.mark.parametrize("f, m, peak", [
    (lambda t: -(t - 0.3) ** 2, lambda t: -2.0 * (t - 0.3), 0.3),               # a parabola is a cubic too
    (lambda t: t - t ** 3, lambda t: 1.0 - 3.0 * t * t, 1.0 / math.sqrt(3.0)),
    (lambda t: 0.2 * t + 0.9 * t * t - t ** 3, lambda t: 0.2 + 1.8 * t - 3.0 * t * t, (1.8 + math.sqrt(1.8 ** 2 + 2.4)) / 6.0),
])
def test_the_cubic_peak_is_where_the_cubic_through_values_and_slopes_peaks(f, m, peak):
    from truckassist.inattention import _cubic_peak

    assert _cubic_peak(f(0.0), f(1.0), m(0.0), m(1.0)) == pytest.approx(peak, abs=1e-12)


def test_no_cubic_peak_without_slopes_that_bracket_one():
    from truckassist.inattention import _cubic_peak

    assert _cubic_peak(0.0, -1.0, 0.0, -2.0) is None and _cubic_peak(0.0, 1.0, 2.0, 0.0) is None
    assert _cubic_peak(0.0, 1.0, 2.0, 1.0) is None and _cubic_peak(0.0, 0.0, 0.5, -0.5) == pytest.approx(0.5)


def test_index_rises_monotonically_to_one_as_the_gaze_turns_away():
    monitor = InattentionMonitor(InattentionParameters(track="straight"))
    for sign in (1.0, -1.0):
        values = [index(monitor, 100.0, sign * math.radians(d)) for d in range(0, 91, 3)]
        assert np.all(np.diff(values) >= -1e-9)
        assert values[-1] >= 0.99


def test_in_a_curve_the_attentive_gaze_is_into_the_curve():
    monitor = InattentionMonitor(InattentionParameters(track="curve_r100"))
    s = 130.0  # in the left-hand curve
    x, y, theta = pose_on(monitor, s)
    out = monitor.outputs(monitor.initial_state(), InattentionInputs(0.0, x, y, theta, 20.0))
    assert out.i_p > 0.02
    assert out.attentive_yaw > 0.0  # into the (left) curve
    # the gaze it names sees more road than gazes 10 deg to either side, by an independent raster count
    eye = point_ahead(x, y, theta, monitor.params.eye_offset)
    polygon = monitor.corridor.polygon(monitor.visible_road(eye, None)[1], monitor.params.visibility)
    half, reach = monitor.params.sector_half_angle, monitor.params.sector_range
    seen = {d: raster_area(polygon, eye, theta + out.attentive_yaw + math.radians(d), half, reach) for d in (-10, 0, 10)}
    assert seen[0] > seen[-10] and seen[0] > seen[10]


POSES = [(track, where, yaw, visibility) for track in BUILTIN_TRACKS for where in (0.1, 0.45, 0.8)
         for yaw, visibility in ((0.0, 150.0), (0.6, 60.0), (-1.2, 150.0))]
# looking back over a shoulder: the sector across the bearing pi behind the truck
POSES += [(track, 0.45, yaw, 150.0) for track in ("day", "night", "circuit") for yaw in (2.9, -2.75, math.pi)]


@pytest.mark.parametrize("track, where, yaw, visibility", POSES)
def test_areas_against_an_independent_fine_evaluation_of_the_road(track, where, yaw, visibility):
    monitor = InattentionMonitor(InattentionParameters(track=track, visibility=visibility))
    x, y, theta = pose_on(monitor, where * monitor.path.length)
    theta += 0.05   # not exactly along the road
    eye = point_ahead(x, y, theta, monitor.params.eye_offset)
    a_i, a_max, best_yaw, s_eye = monitor.areas(eye, theta, yaw)
    yaws = np.radians(np.arange(-90.0, 90.0 + 1e-9, 0.02))
    fine = road_areas(monitor, eye, theta, s_eye, np.append(yaws, yaw))
    assert a_max == pytest.approx(fine[:-1].max(), abs=2.5e-3 * fine.max())    # 0.25 % of A_max, of the 1 % stated
    assert a_i == pytest.approx(fine[-1], abs=2.5e-3 * fine.max())
    assert road_areas(monitor, eye, theta, s_eye, np.array([best_yaw]))[0] == pytest.approx(a_max, abs=2.5e-3 * a_max)


@pytest.mark.parametrize("track", list(BUILTIN_TRACKS))
@pytest.mark.parametrize("where", [0.2, 0.5, 0.7])
@pytest.mark.parametrize("heading_off", [0.0, -0.2, 0.3])
@pytest.mark.parametrize("visibility", [60.0, 150.0])
def test_the_gaze_search_finds_the_best_of_a_fine_grid(track, where, heading_off, visibility):
    monitor = InattentionMonitor(InattentionParameters(track=track, visibility=visibility))
    x, y, theta = pose_on(monitor, where * monitor.path.length)
    theta += heading_off
    eye = point_ahead(x, y, theta, monitor.params.eye_offset)
    profile = AreaProfile(monitor.visible_road(eye, None)[0], complex(*eye), monitor.params.sector_range, theta)
    direction, peak, _ = monitor.gaze_search(profile, 0.0)
    fine = profile.sectors(np.radians(np.arange(-90.0, 90.0 + 1e-9, 0.01)), monitor.params.sector_half_angle,
                           slopes=False)
    assert 0.999 * fine.max() <= peak <= (1 + 1e-6) * fine.max()   # a continuous search may beat the grid a little
    assert profile.sectors([direction], monitor.params.sector_half_angle, slopes=False)[0] == pytest.approx(peak)


def run_gaze(monitor, yaws, speed, dt=0.02):
    """Step the monitor with a head-yaw sequence: warnings and eyes-off times per step, warnings raised."""
    x, y, theta = pose_on(monitor, 50.0)
    state = monitor.initial_state()
    warnings, times = [], []
    for k, yaw in enumerate(yaws):
        inputs = InattentionInputs(yaw, x, y, theta, speed)
        state = monitor.step(state, inputs, k * dt, dt)
        out = monitor.outputs(state, inputs)
        warnings.append(out.warning)
        times.append(out.eyes_off_road_time)
    return np.array(warnings), np.array(times), out.warning_count


@pytest.mark.parametrize("speed_kmh, limit", [(80.0, 3.5), (30.0, 6.0)])
def test_warning_after_the_eu_eyes_off_road_time(speed_kmh, limit):
    monitor = InattentionMonitor(InattentionParameters(track="straight"))
    dt = 0.02
    off_steps = int(round((limit + 1.0) / dt))
    yaws = [1.2] * off_steps + [0.0] * 10
    warnings, times, count = run_gaze(monitor, yaws + [1.2] * off_steps, speed_kmh / 3.6, dt)
    first = int(np.argmax(warnings))
    assert times[first] == pytest.approx(limit + dt, abs=1e-9)   # first step beyond the limit
    assert warnings[off_steps - 1] and not warnings[off_steps]     # cleared when the gaze returns
    assert count == 2  # raised again by the second long glance


def test_no_warning_below_20_kmh():
    monitor = InattentionMonitor(InattentionParameters(track="straight"))
    warnings, _, _ = run_gaze(monitor, [1.2] * 600, 15.0 / 3.6)
    assert not warnings.any()
