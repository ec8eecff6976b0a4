"""The synthetic driver: glance schedule, two-point steering, replay."""
import dataclasses
import math

import numpy as np
import pytest

from truckassist.driver import GLANCE_TARGETS, Driver, DriverInputs, DriverParameters, glance

from roads import hairpin_csv


def test_schedule_is_reproducible_from_the_seed():
    p = DriverParameters(seed=7)
    assert [glance(p, i) for i in range(20)] == [glance(DriverParameters(seed=7), i) for i in range(20)]
    assert [glance(p, i) for i in range(20)] != [glance(DriverParameters(seed=8), i) for i in range(20)]


def test_glance_durations_follow_the_published_distribution():
    p = DriverParameters()
    durations = np.array([glance(p, i).duration for i in range(5000)])
    assert np.median(durations) == pytest.approx(1.1, rel=0.05)
    assert np.mean(durations <= 2.0) >= 0.85          # NHTSA: 85 % of glances at most 2 s
    assert durations.max() <= 4.6 and np.any(durations > 3.0)  # a tail, cut at 4.6 s
    targets = {g.yaw for g in (glance(p, i) for i in range(200))}
    assert targets == {yaw for yaw, _ in GLANCE_TARGETS}


def drive_along(driver, duration, dt, speed=20.0):
    """Step the driver with a truck that follows the path exactly; outputs per step."""
    path = driver.path
    state = driver.initial_state()
    rows = []
    for k in range(int(round(duration / dt))):
        t = k * dt
        p = path.point_at(speed * t)
        inputs = DriverInputs(p.x, p.y, p.heading, speed)
        state = driver.step(state, inputs, t, dt)
        rows.append((t + dt, driver.outputs(state)))
    return rows


def transitions(rows):
    on = [out.eyes_on_road for _, out in rows]
    return [rows[i][0] for i in range(1, len(rows)) if on[i] != on[i - 1]]


def test_schedule_does_not_depend_on_the_step():
    driver = Driver(DriverParameters(track="straight"))
    fine, coarse = transitions(drive_along(driver, 40.0, 0.005)), transitions(drive_along(driver, 40.0, 0.02))
    assert len(fine) == len(coarse) > 4
    assert np.max(np.abs(np.array(fine) - np.array(coarse))) <= 0.02


def test_wheel_is_held_while_the_eyes_are_off_the_road():
    driver = Driver(DriverParameters(track="day", gap_mean=3.0, gap_min=1.0))
    rows = drive_along(driver, 40.0, 0.02)
    held = [(a.steering_wheel_angle, b.steering_wheel_angle)
            for (_, a), (_, b) in zip(rows, rows[1:]) if not a.eyes_on_road and not b.eyes_on_road]
    assert len(held) > 100
    assert all(x == y for x, y in held)
    assert np.ptp([out.steering_wheel_angle for _, out in rows]) > 0.05  # it does steer on the road


def test_head_turns_to_the_glance_target():
    p = DriverParameters(track="straight")
    driver = Driver(p)
    rows = drive_along(driver, 30.0, 0.02)
    first_glance = glance(p, 0)
    t_end = first_glance.gap + first_glance.duration
    yaw_at_end = [out.head_yaw for t, out in rows if t <= t_end - 0.02][-1]
    assert first_glance.duration > 0.6  # long enough for the head to get there
    assert yaw_at_end == pytest.approx(first_glance.yaw, abs=0.01)


def test_driver_commands_the_yaw_rate_of_its_wheel():
    driver = Driver(DriverParameters(track="curve_r100"))
    rows = drive_along(driver, 12.0, 0.02, speed=15.0)
    out = rows[-1][1]
    delta = out.steering_wheel_angle / 15.0
    assert out.omega_h == pytest.approx(out.u_h * math.tan(delta) / 3.7, rel=1e-12)


def test_replay_of_a_recorded_trace(tmp_path):
    trace = tmp_path / "session.csv"
    trace.write_text("time,head_yaw,steering_wheel_angle,speed\n0,0,0,10\n1,0.5,0.3,12\n2,-0.5,0.6,14\n")
    driver = Driver(DriverParameters(replay_file=str(trace)))
    state = driver.initial_state()
    for k in range(75):
        state = driver.step(state, DriverInputs(), k * 0.02, 0.02)
    out = driver.outputs(state)  # at t = 1.5 s
    assert (out.head_yaw, out.steering_wheel_angle, out.u_h) == pytest.approx((0.0, 0.45, 13.0), abs=1e-12)
    assert out.omega_h == pytest.approx(13.0 * math.tan(0.45 / 15.0) / 3.7, rel=1e-12)


def test_replay_file_without_the_columns(tmp_path):
    trace = tmp_path / "bad.csv"
    trace.write_text("time,yaw\n0,0\n")
    with pytest.raises(ValueError, match="missing column"):
        Driver(DriverParameters(replay_file=str(trace)))


@pytest.mark.parametrize("speed, cap", [(10.0, 3.5), (25.0, 3.5), (0.8, 0.05)])   # the last below 1 m/s
def test_corrections_stay_within_the_lateral_acceleration_the_truck_holds(speed, cap):
    # eyes always on the road, truck held 3 m right of a straight road: the model keeps steering left
    p = DriverParameters(track="straight", gap_min=1e4, gap_mean=1e4, max_lateral_acceleration=cap)
    inputs = DriverInputs(x_rear=0.0, y_rear=-3.0, theta=0.0, u=speed)

    def lateral_accelerations(params):
        driver = Driver(params)
        state, out = driver.initial_state(), []
        for k in range(1500):
            state = driver.step(state, dataclasses.replace(inputs, x_rear=speed * k * 0.02), k * 0.02, 0.02)
            wheel = driver.outputs(state).steering_wheel_angle
            out.append(speed ** 2 * math.tan(wheel / params.steering_ratio) / params.wheelbase)
        return np.array(out)

    capped = lateral_accelerations(p)
    assert capped.max() == pytest.approx(cap, rel=1e-12) and capped.min() >= 0.0
    assert lateral_accelerations(dataclasses.replace(p, max_lateral_acceleration=100.0)).max() > 1.1 * cap


@pytest.mark.parametrize("reaction_time", [0.0, 0.3, 0.76])
def test_the_hands_answer_what_the_eyes_saw_one_reaction_time_earlier(reaction_time):
    # eyes always on a straight road, the truck on it until t = 2 s, then 1 m right of it
    dt, jump = 0.02, 2.0
    driver = Driver(DriverParameters(track="straight", gap_min=1e4, gap_mean=1e4, reaction_time=reaction_time))
    state, wheel = driver.initial_state(), {}
    for k in range(200):
        t = k * dt
        inputs = DriverInputs(x_rear=20.0 * t, y_rear=-1.0 if t >= jump - 1e-9 else 0.0, theta=0.0, u=20.0)
        state = driver.step(state, inputs, t, dt)
        wheel[k] = driver.outputs(state).steering_wheel_angle
    first = next(k for k, w in wheel.items() if w != 0.0)
    assert first * dt == pytest.approx(jump + reaction_time, abs=1e-9)
    assert wheel[first] > 0.0  # to the left, toward the road


def test_live_mode_holds_the_persons_inputs_over_a_step_and_integrates_the_pedal():
    from truckassist.driver import Driver, DriverInputs, DriverParameters

    driver = Driver(DriverParameters(live=True, initial_speed=10.0))
    state, lock = driver.initial_state(), driver.params.steering_ratio * driver.params.max_wheel_angle
    person = DriverInputs(live_head_yaw=0.7, live_steering_wheel_angle=5.0 * lock, live_pedal=0.5)
    for k in range(50):   # 1 s of half throttle, the wheel beyond its lock
        state = driver.step(state, person, k * 0.02, 0.02)
    out = driver.outputs(state)
    assert (out.head_yaw, out.steering_wheel_angle) == (0.7, lock)
    assert out.u_h == pytest.approx(10.0 + 0.5 * 1.0)
    for k in range(50, 250):   # 4 s of full brake at 3 m/s2: down to standstill, not below
        state = driver.step(state, DriverInputs(live_pedal=-1.0), k * 0.02, 0.02)
    assert driver.outputs(state).u_h == 0.0
    state = driver.step(driver.initial_state(), DriverInputs(live_pedal=-0.25), 0.0, 0.02)
    assert driver.outputs(state).u_h == pytest.approx(10.0 - 3.0 * 0.25 * 0.02)
    # pedals beyond their travel count as full throttle and full brake; the wheel turns to its lock either way
    for pedal, speed in ((-3.0, 10.0 - 3.0 * 0.02), (2.5, 10.0 + 1.0 * 0.02), (0.0, 10.0)):
        person = DriverInputs(live_pedal=pedal, live_steering_wheel_angle=-5.0 * lock, live_head_yaw=-0.3)
        state = driver.step(driver.initial_state(), person, 1.0, 0.02)
        out = driver.outputs(state)
        assert out.u_h == pytest.approx(speed, rel=1e-12) and out.steering_wheel_angle == -lock
        assert (out.head_yaw, out.eyes_on_road, state.time) == (-0.3, True, 1.02)
    from truckassist.model import InputError

    with pytest.raises(InputError, match="parameters 'live' and 'replay_file' exclude each other"):
        Driver(DriverParameters(live=True, replay_file="x.csv"))


# ---- the two-point model, the speed and the head against hand computations ----

def straight_driver(**overrides):
    return Driver(DriverParameters(track="straight", gap_mean=1e6, gap_min=1e6, **overrides))   # no glance for ages


@pytest.mark.parametrize("offset, heading, speed", [(0.8, 0.0, 20.0), (-1.2, 0.05, 12.0), (0.0, -0.1, 25.0)])
def test_the_near_and_far_angles_are_those_of_the_two_points_on_the_road(offset, heading, speed):
    driver = straight_driver()
    p = driver.params
    x_rear = 100.0
    inputs = DriverInputs(x_rear, offset, heading, speed)
    near, far, curvature, s_eye = driver.percept(inputs, None)
    ex, ey = x_rear + p.eye_offset * math.cos(heading), offset + p.eye_offset * math.sin(heading)
    assert s_eye == pytest.approx(ex)
    far_distance = max(p.far_time * speed, p.far_min_distance)
    assert near == pytest.approx(math.atan2(-ey, p.near_distance) - heading)
    assert far == pytest.approx(math.atan2(-ey, far_distance) - heading)
    assert curvature == 0.0


def test_on_a_straight_the_wheel_integrates_the_near_angle_after_the_reaction_delay():
    # the truck held still 0.5 m right of the road's centre: both angles constant, so only k_I theta_near dt acts
    driver = straight_driver(reaction_time=0.1)
    p, dt = driver.params, 0.02
    inputs = DriverInputs(50.0, -0.5, 0.0, 20.0)
    near = driver.percept(inputs, None)[0]
    state = driver.initial_state()
    targets = []
    for k in range(40):
        state = driver.step(state, inputs, k * dt, dt)
        targets.append(state.wheel_target)
    # the first percept is due at t = 0.1 s (step 6) and only sets the reference; from step 7 on each adds
    added = np.arange(1, 40 - 5) * p.k_integral * near * dt
    np.testing.assert_allclose(targets[:6], 0.0)
    np.testing.assert_allclose(targets[6:], added, rtol=1e-9)
    assert state.wheel == pytest.approx(targets[-1])   # slow enough for the hands


def test_the_hands_turn_the_wheel_at_their_rate_at_most():
    driver = straight_driver(reaction_time=0.0, k_integral=200.0, max_lateral_acceleration=50.0)
    dt, p = 0.02, driver.params
    inputs = DriverInputs(50.0, -3.0, 0.0, 5.0)   # far off: the model asks for a large angle at once
    state = driver.initial_state()
    wheels = []
    for k in range(6):
        state = driver.step(state, inputs, k * dt, dt)
        wheels.append(state.wheel)
    steps = np.diff([0.0] + wheels)
    assert steps[0] == 0.0 and steps[1:] == pytest.approx(p.max_wheel_rate * dt)


def test_the_speed_command_approaches_the_preferred_speed_and_eases_in_curves(tmp_path):
    driver = straight_driver(initial_speed=15.0, preferred_speed=24.0, speed_time_constant=4.0)
    state, dt = driver.initial_state(), 0.02
    for k in range(100):
        state = driver.step(state, DriverInputs(50.0 + k * 0.3, 0.0, 0.0, 20.0), k * dt, dt)
    assert state.u_cmd == pytest.approx(24.0 + (15.0 - 24.0) * math.exp(-2.0 / 4.0), rel=1e-12)
    # on a circle of 150 m the comfortable speed is sqrt(a / kappa)
    radius = 150.0
    phi = np.linspace(0.0, 1.5 * np.pi, 2000)
    track = tmp_path / "circle.csv"
    np.savetxt(track, np.column_stack([radius * np.sin(phi), radius - radius * np.cos(phi)]), delimiter=",")
    curve = Driver(DriverParameters(track=str(track), initial_speed=24.0, preferred_speed=30.0))
    state = curve.initial_state()
    p = curve.path.point_at(50.0)
    state = curve.step(state, DriverInputs(p.x, p.y, p.heading, 20.0), 0.0, dt)
    wanted = math.sqrt(curve.params.comfort_lateral_acceleration * radius)
    assert state.u_cmd == pytest.approx(wanted + (24.0 - wanted) * math.exp(-dt / 4.0), rel=2e-3)


def test_the_head_follows_the_far_point_with_its_time_constant():
    driver = straight_driver(head_time_constant=0.12)
    inputs = DriverInputs(50.0, 1.0, 0.0, 20.0)
    far = driver.percept(inputs, None)[1]
    state = driver.initial_state()
    assert driver.outputs(state).head_yaw == 0.0 and driver.outputs(state).eyes_on_road is True
    for k in range(9):   # an odd number of steps: a lag of the wrong sign would agree after an even one
        state = driver.step(state, inputs, k * 0.02, 0.02)
    assert state.head_yaw == pytest.approx(far * (1.0 - math.exp(-0.18 / 0.12)), rel=1e-12)


def test_the_eyes_leave_and_return_on_the_glance_schedule():
    driver = Driver(DriverParameters(track="straight", seed=11))
    schedule, t = [], 0.0
    for i in range(6):   # gap, then glance, in turn
        g = glance(driver.params, i)
        schedule.append((t + g.gap, t + g.gap + g.duration, g.yaw))
        t += g.gap + g.duration
    dt, state = 0.01, driver.initial_state()
    off = []
    for k in range(int(schedule[-1][1] / dt) - 5):
        p = driver.path.point_at(20.0 * k * dt)
        state = driver.step(state, DriverInputs(p.x, p.y, p.heading, 20.0), k * dt, dt)
        off.append(not driver.outputs(state).eyes_on_road)
    times = (np.arange(len(off)) + 1) * dt
    expected = np.zeros(len(off), bool)
    for start, end, _ in schedule:
        expected |= (times >= start - 1e-9) & (times < end - 1e-9)
    np.testing.assert_array_equal(off, expected)


@pytest.mark.parametrize("eyes_on_road", [True, False])
def test_a_glance_that_begins_or_ends_exactly_at_the_end_of_a_step_has_done_so_by_then(eyes_on_road):
    driver = straight_driver()
    state = dataclasses.replace(driver.initial_state(), eyes_on_road=eyes_on_road, phase_end=1.0)
    inputs = DriverInputs(50.0, 0.0, 0.0, 20.0)
    before = driver.step(state, inputs, 0.5, 0.25)   # ends at 0.75: the phase goes on
    assert (before.eyes_on_road, before.glance_index, before.phase_end) == (eyes_on_road, 0, 1.0)
    after = driver.step(before, inputs, 0.75, 0.25)   # ends at 1.0 exactly (0.75 + 0.25 in doubles too)
    assert after.eyes_on_road is not eyes_on_road
    assert after.glance_index == (1 if not eyes_on_road else 0)
    g = driver.glance(after.glance_index)
    assert after.phase_end == 1.0 + (g.gap if not eyes_on_road else g.duration)


def test_the_driver_keeps_to_its_branch_of_a_road_that_passes_close_to_itself(tmp_path):
    # a hairpin: out along y = 0, a half circle of 2 m radius, back along y = 4; the eye 2.5 m left of the
    # way out is nearer the way back, where a search of the whole road would put it
    track = hairpin_csv(tmp_path, radius=2.0, leg=100.0)
    driver = Driver(DriverParameters(track=str(track), gap_min=1e4, gap_mean=1e4))
    inputs = DriverInputs(50.0 - driver.params.eye_offset, 2.5, 0.0, 10.0)   # the eye at (50, 2.5)
    assert driver.percept(inputs, None)[3] > 150.0   # on the way back
    state = dataclasses.replace(driver.initial_state(), s=49.0)   # the last step's, on the way out
    near, far, _, s_eye = driver.percept(inputs, state.s)
    assert s_eye == pytest.approx(50.0, abs=0.1)
    assert -0.5 * math.pi < near < far < 0.0   # ahead on the right, on the way out
    for k in range(3):
        state = driver.step(state, inputs, k * 0.02, 0.02)
        assert state.s == pytest.approx(50.0, abs=0.1)
        assert state.percepts[-1][1:] == pytest.approx((near, far))


def test_more_than_one_percept_comes_due_in_a_long_step():
    driver = straight_driver(reaction_time=0.1)
    inputs = DriverInputs(50.0, -0.5, 0.0, 20.0)
    state = driver.initial_state()
    for k in range(20):
        state = driver.step(state, inputs, k * 0.01, 0.01)
    state = driver.step(state, inputs, 0.2, 0.3)   # due: every percept seen before 0.2 - 0.1 s, ten of them at once
    assert [round(t, 6) for t, _, _ in state.percepts] == [round(0.11 + 0.01 * i, 6) for i in range(10)]
    state = driver.step(state, inputs, 0.5, 0.01)   # now those ten are due at once, and the one of 0.2 s
    assert [round(t, 6) for t, _, _ in state.percepts] == [0.5]


def test_a_replayed_trace_is_read_again_when_it_changes(tmp_path):
    import os

    trace = tmp_path / "trace.csv"
    trace.write_text("time,head_yaw,steering_wheel_angle,speed\n0,0.1,0.2,10\n10,0.1,0.2,10\n")
    first = Driver(DriverParameters(replay_file=str(trace)))
    assert first.outputs(first.initial_state()).u_h == 10.0 and first.outputs(first.initial_state()).eyes_on_road
    trace.write_text("time,head_yaw,steering_wheel_angle,speed\n0,0.1,0.2,12\n10,0.1,0.2,12\n")
    os.utime(trace, (1e9, 1e9))   # a new modification time, whatever the clock's resolution
    second = Driver(DriverParameters(replay_file=str(trace)))
    assert second.outputs(second.initial_state()).u_h == 12.0


def test_a_schedule_with_gaps_below_their_least_is_refused_by_name():
    from truckassist.model import InputError

    with pytest.raises(InputError, match=r"parameter 'gap_min' must not exceed 'gap_mean'"):
        Driver(DriverParameters(gap_min=8.0, gap_mean=6.0))
