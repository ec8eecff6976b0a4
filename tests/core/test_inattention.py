"""Inattention index (eq. 5) and the distraction warning."""
import math

import numpy as np
import pytest

from truckassist.inattention import (AreaProfile, GazeSearch, InattentionInputs, InattentionMonitor,
                                     InattentionParameters, polygon_ring, sector_area)
from truckassist.tracks import BUILTIN_TRACKS
from truckassist.vehicle import point_ahead

from fine_eq5 import road_areas
from roads import hairpin_csv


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


@pytest.mark.parametrize("turn_deg", [0.0, 30.0, 7.0])   # a vertex right behind the eye; an edge across it
def test_the_density_is_half_the_square_of_the_distance_to_the_edge_at_every_bearing_at_vertices_too(turn_deg):
    # a hexagon around the eye, off its centre: r(phi) by intersecting each ray with the edges' lines
    corners = np.radians(turn_deg + 60.0 * np.arange(6))
    hexagon = np.column_stack([5.0 * np.cos(corners), 5.0 * np.sin(corners)]) + (0.7, -0.4)
    normals = np.roll(hexagon, -1, axis=0) - hexagon
    normals = np.column_stack([normals[:, 1], -normals[:, 0]])   # outward, for vertices turning left
    offsets = np.einsum("ij,ij->i", normals, hexagon)
    vertex_bearings = np.arctan2(hexagon[:, 1], hexagon[:, 0])
    bearings = np.concatenate([np.linspace(-math.pi, math.pi, 181), vertex_bearings])
    rays = np.column_stack([np.cos(bearings), np.sin(bearings)])
    along = rays @ normals.T
    r = np.where(along > 0.0, offsets / np.where(along > 0.0, along, 1.0), np.inf).min(axis=1)
    density = AreaProfile(polygon_ring(hexagon), 0j, 100.0).density(bearings)
    np.testing.assert_allclose(density, 0.5 * r * r, rtol=1e-9)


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
    # a small cubic term (|a| < |b| + |c| of the slope a t^2 + b t + c) and a discriminant below 1
    (lambda t: 0.1 * (t - 0.75 * t * t - 0.4 / 3.0 * t ** 3), lambda t: 0.1 * (1.0 - 1.5 * t - 0.4 * t * t),
     (-1.5 + math.sqrt(1.5 ** 2 + 1.6)) / 0.8),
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


def gaze_search_shortfall(track, where, heading_off, visibility, half_angle=math.radians(30.0)):
    """(1 - the peak found / the best of a 0.01 deg grid of the same closed form, the direction found)."""
    monitor = InattentionMonitor(InattentionParameters(track=track, visibility=visibility,
                                                       sector_half_angle=half_angle))
    x, y, theta = pose_on(monitor, where * monitor.path.length)
    theta += heading_off
    eye = point_ahead(x, y, theta, monitor.params.eye_offset)
    profile = AreaProfile(monitor.visible_road(eye, None)[0], complex(*eye), monitor.params.sector_range, theta)
    direction, peak, _ = monitor.gaze_search(profile, 0.0)
    fine = profile.sectors(np.radians(np.arange(-90.0, 90.0 + 1e-9, 0.01)), monitor.params.sector_half_angle,
                           slopes=False)
    assert profile.sectors([direction], monitor.params.sector_half_angle, slopes=False)[0] == pytest.approx(peak)
    grid = profile.sectors(monitor.gaze_search.grid, monitor.params.sector_half_angle, slopes=False)
    assert peak >= grid.max()   # a refinement that comes out lower is not taken
    return 1.0 - peak / fine.max(), direction


ALONG_THE_ROAD = [(track, where, heading_off, visibility) for track in BUILTIN_TRACKS for where in (0.2, 0.5, 0.7)
                  for heading_off in (0.0, -0.2, 0.3) for visibility in (60.0, 150.0)]


@pytest.mark.parametrize("track, where, heading_off, visibility", ALONG_THE_ROAD)
def test_the_gaze_search_finds_the_best_of_a_fine_grid(track, where, heading_off, visibility):
    shortfall, _ = gaze_search_shortfall(track, where, heading_off, visibility)
    assert -1e-6 <= shortfall <= 1e-3   # a continuous search may beat the grid a little


def test_the_gaze_search_refines_the_grid_to_a_fraction_of_a_millionth_on_most_poses():
    # the 5 deg grid alone falls short by 6e-5 (median) and 2e-4 (90th percentile) of these poses
    shortfalls = [gaze_search_shortfall(*pose)[0] for pose in ALONG_THE_ROAD]
    assert np.median(shortfalls) < 1e-6 and np.percentile(shortfalls, 90) < 2e-6


@pytest.mark.parametrize("track, heading_off", [("curve_r100", 1.45), ("night", 1.2), ("day", -1.45),
                                                ("circuit", 1.2)])
def test_with_the_road_at_the_side_the_gaze_search_still_finds_the_best_within_0_3_percent(track, heading_off):
    # the truck heading 70-85 deg off its road: the best gaze near the end of the yaw range, and the area of
    # the sectors there less smooth than the cubic between two grid points assumes
    shortfall, direction = gaze_search_shortfall(track, 0.5, heading_off, 150.0)
    assert -1e-6 <= shortfall <= 3e-3 and abs(direction) > math.radians(60.0)


@pytest.mark.parametrize("half_angle_deg", [5.0, 22.5, 30.0, 47.0, 90.0])
@pytest.mark.parametrize("track, where, heading_off", [("curve_r100", 0.5, 0.3), ("day", 0.7, -0.2),
                                                       ("circuit", 0.2, 0.0)])
def test_the_gaze_search_finds_the_best_for_half_angles_on_and_off_the_grid(half_angle_deg, track, where,
                                                                             heading_off):
    # the grid is at most a sixth of the half-angle: a 5 deg sector on the 5 deg grid fell 4.5 % short here
    shortfall, _ = gaze_search_shortfall(track, where, heading_off, 150.0, math.radians(half_angle_deg))
    assert -1e-5 <= shortfall <= 1e-3   # between the 0.01 deg grid's points a narrow sector may see 1e-6 more


@pytest.mark.parametrize("half_angle_deg, grid_step_deg, grid, bearings", [
    (30.0, None, 37, 37 + 12), (5.0, None, 217, 217 + 12), (22.5, None, 49, 49 + 12), (90.0, None, 37, 37 + 36),
    (30.0, 30.0, 7, 7 + 2), (30.5, None, 37, 2 * 37), (47.0, None, 37, 2 * 37)])
def test_sectors_whose_edges_fall_on_the_grid_share_their_bearings(half_angle_deg, grid_step_deg, grid, bearings):
    search = GazeSearch(math.radians(half_angle_deg), grid_step_deg and math.radians(grid_step_deg))
    h, directions = search.half_angle, search.grid
    assert (len(directions), len(search._bearings)) == (grid, bearings)
    near, far = search._bearings[search._near], search._bearings[search._far]
    assert np.allclose(near, directions - h, rtol=0, atol=1e-14)
    assert np.allclose(far, directions + h, rtol=0, atol=1e-14)
    # the slopes' bearings about grid point j: the near edges of j - 1, j, j + 1, then their far edges
    for j in range(1, len(directions) - 1):
        about = directions[j - 1:j + 2]
        np.testing.assert_allclose(search._bearings[search._edges_about + j], np.concatenate([about - h, about + h]),
                                   rtol=0, atol=1e-14)


def test_the_density_of_one_evaluation_can_be_asked_for_again():
    monitor = InattentionMonitor(InattentionParameters(track="curve_r100"))
    x, y, theta = pose_on(monitor, 120.0)
    eye = point_ahead(x, y, theta, monitor.params.eye_offset)
    profile = AreaProfile(monitor.visible_road(eye, None)[0], complex(*eye), monitor.params.sector_range, theta)
    bearings = np.radians(np.arange(-60.0, 61.0, 7.5))
    evaluated = profile.at(bearings)
    first, rows = evaluated.density(), evaluated.density(np.array([2, 5, 9]))
    np.testing.assert_array_equal(evaluated.density(), first)
    np.testing.assert_array_equal(rows, first[[2, 5, 9]])
    np.testing.assert_array_equal(evaluated.area, profile.cumulative(bearings))
    # and it is the slope of the area: central differences of G, computed apart
    step = 1e-6
    slope = (profile.cumulative(bearings + step) - profile.cumulative(bearings - step)) / (2.0 * step)
    np.testing.assert_allclose(first, slope, rtol=1e-5, atol=1e-6 * np.abs(slope).max())


@pytest.mark.parametrize("peak_deg", [87.5, -87.5, 2.5, -42.5])
def test_the_gaze_search_refines_between_any_two_grid_points_the_last_ones_too(peak_deg):
    # a lobe of road about one bearing, symmetric about it: the sectors see most about that bearing, between
    # two grid points (the last two, or the first two, at +-87.5 deg)
    phi0 = math.radians(peak_deg)
    phi = phi0 + np.radians(np.linspace(-40.0, 40.0, 161))
    r = 20.0 + 60.0 * np.exp(-((phi - phi0) / math.radians(15.0)) ** 2)
    ring = polygon_ring(np.vstack([[0.0, 0.0], np.column_stack([r * np.cos(phi), r * np.sin(phi)])]))
    profile = AreaProfile(ring, 0j, 200.0)
    search = GazeSearch(math.radians(30.0))
    direction, a_max, _ = search(profile, 0.0)
    assert math.degrees(direction) == pytest.approx(peak_deg, abs=0.02)
    assert a_max == pytest.approx(profile.sectors([phi0], math.radians(30.0), slopes=False)[0], rel=1e-9)


def test_the_gaze_search_grid_is_5_degrees_from_minus_to_plus_90():
    grid = GazeSearch(math.radians(30.0)).grid
    assert len(grid) == 37 and (grid[0], grid[-1]) == (-0.5 * math.pi, 0.5 * math.pi)
    assert np.allclose(np.diff(grid), math.radians(5.0), rtol=1e-12)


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
    dt, attentive = 0.02, 50                         # the first glance away at t = 1 s
    off_steps = int(round((limit + 1.0) / dt))
    yaws = [0.0] * attentive + [1.2] * off_steps + [0.0] * 10 + [1.2] * off_steps
    warnings, times, count = run_gaze(monitor, yaws, speed_kmh / 3.6, dt)
    assert not warnings[:attentive].any() and np.all(times[:attentive] == 0.0)
    assert times[attentive] == pytest.approx(dt, abs=1e-12)          # eyes off since the glance began
    first = int(np.argmax(warnings))
    assert times[first] == pytest.approx(limit + dt, abs=1e-9)       # first step beyond the limit
    assert first == attentive + int(round(limit / dt))
    end = attentive + off_steps
    assert warnings[end - 1] and not warnings[end] and times[end] == 0.0   # cleared when the gaze returns
    assert times[end + 10] == pytest.approx(dt, abs=1e-12)           # and counted afresh from the next glance
    assert count == 2  # raised again by the second long glance


@pytest.mark.parametrize("speed, limit", [(50.0 / 3.6, 6.0), (50.0 / 3.6 + 1e-9, 3.5), (20.0 / 3.6, 6.0),
                                          (20.0 / 3.6 - 1e-9, math.inf), (0.0, math.inf)])
def test_the_eyes_off_road_limits_at_the_speeds_between_them(speed, limit):
    from truckassist.inattention import distraction_time_limit

    params = InattentionParameters()
    assert (params.speed_fast, params.speed_slow) == pytest.approx((50.0 / 3.6, 20.0 / 3.6))
    assert distraction_time_limit(speed, params) == limit


def test_the_speeds_of_the_limits_are_checked_and_a_monitor_starts_attentive():
    from truckassist.model import InputError

    assert InattentionMonitor(InattentionParameters(speed_slow=10.0, speed_fast=10.0)).validate() == []
    with pytest.raises(InputError, match=r"^parameter 'speed_slow' must not exceed 'speed_fast'$"):
        InattentionMonitor(InattentionParameters(speed_slow=12.0, speed_fast=10.0))
    with pytest.raises(InputError, match=r"lane_width.*; parameter 'speed_slow' must not exceed 'speed_fast'$"):
        InattentionMonitor(InattentionParameters(lane_width=0.5, speed_slow=12.0, speed_fast=10.0))
    monitor = InattentionMonitor(InattentionParameters(track="straight"))
    x, y, theta = pose_on(monitor, 50.0)
    out = monitor.outputs(monitor.initial_state(), InattentionInputs(0.0, x, y, theta, 20.0))
    assert (out.eyes_off_road_time, out.warning, out.warning_count) == (0.0, False, 0)
    assert out.warning is False


def test_the_eye_keeps_to_its_branch_where_the_road_passes_near_itself(tmp_path):
    # a hairpin: out along y = 0, a half circle of radius 3 m, back along y = 6; the eye drifts from the
    # outward lane towards the return one: the visible road stays the outward one
    track = hairpin_csv(tmp_path, radius=3.0)
    monitor = InattentionMonitor(InattentionParameters(track=str(track), lane_width=3.0, visibility=60.0))
    state, offset = monitor.initial_state(), monitor.params.eye_offset
    for k, lateral in enumerate(np.linspace(0.0, 3.4, 30)):   # 3.4 m: nearer the return lane than its own
        x = 100.0 + k - offset
        inputs = InattentionInputs(0.0, x, lateral, 0.0, 20.0)
        state = monitor.step(state, inputs, 0.02 * k, 0.02)
        assert state.s == pytest.approx(x + offset, abs=1e-9)
    a_i, a_max, _, s_eye = monitor.areas((x + offset, lateral), 0.0, 0.0, state.s)
    fine = road_areas(monitor, (x + offset, lateral), 0.0, s_eye, np.array([0.0]))
    assert s_eye == pytest.approx(x + offset) and a_i == pytest.approx(fine[0], rel=3e-3)


def test_an_eye_before_the_start_of_an_open_road_sees_the_road_ahead_of_it():
    monitor = InattentionMonitor(InattentionParameters(track="straight"))
    eye = (-4.0, 0.5)                        # not on the start's cross-section: not a vertex of the road
    yaws = np.array([0.0, 0.4, -0.3])
    areas = [monitor.areas(eye, 0.0, yaw)[0] for yaw in yaws]
    s_eye = monitor.areas(eye, 0.0, 0.0)[3]
    assert s_eye == 0.0
    assert areas == pytest.approx(list(road_areas(monitor, eye, 0.0, 0.0, yaws)), rel=3e-3)


def test_a_small_polygon_has_its_area_in_a_sector_that_holds_it():
    small = PENTAGON * 0.05                 # 2 x 0.0075 m2 < 1 m2: the orientation from the sign alone
    area = 0.5 * abs(np.sum(small[:, 0] * np.roll(small[:, 1], -1) - np.roll(small[:, 0], -1) * small[:, 1]))
    for polygon in (small, small[::-1]):
        assert sector_area(polygon, (-1.0, 0.2), [0.0], math.radians(60.0), 10.0)[0] == pytest.approx(area, rel=1e-12)


def test_on_a_tight_roundabout_the_road_is_seen_over_the_shoulder(tmp_path):
    # a closed circle of 20 m radius, 150 m visible: the road ahead comes round behind the eye
    phi = np.arange(127) * 2 * math.pi / 126           # the first point again at the end: a closed track
    track = tmp_path / "roundabout.csv"
    np.savetxt(track, np.column_stack([20.0 * np.sin(phi), 20.0 - 20.0 * np.cos(phi)]), delimiter=",",
               header="x,y", comments="")
    monitor = InattentionMonitor(InattentionParameters(track=str(track), visibility=150.0))
    assert monitor.path.closed
    x, y, theta = pose_on(monitor, 10.0)
    eye = point_ahead(x, y, theta, monitor.params.eye_offset)
    for yaw in (math.pi, 2.8, -2.9):
        a_i, _, _, s_eye = monitor.areas(eye, theta, yaw)
        fine = road_areas(monitor, eye, theta, s_eye, np.array([yaw]))[0]
        assert fine > 5.0 and a_i == pytest.approx(fine, rel=5e-3)


def test_no_warning_below_20_kmh():
    monitor = InattentionMonitor(InattentionParameters(track="straight"))
    warnings, _, _ = run_gaze(monitor, [1.2] * 600, 15.0 / 3.6)
    assert not warnings.any()
