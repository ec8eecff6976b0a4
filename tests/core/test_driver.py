"""The synthetic driver: glance schedule, two-point steering, replay."""
import dataclasses
import math

import numpy as np
import pytest

from truckassist.driver import GLANCE_TARGETS, Driver, DriverInputs, DriverParameters, glance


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


@pytest.mark.parametrize("speed", [10.0, 25.0])
def test_corrections_stay_within_the_lateral_acceleration_the_truck_holds(speed):
    # eyes always on the road, truck held 3 m right of a straight road: the model keeps steering left
    p = DriverParameters(track="straight", gap_min=1e4, gap_mean=1e4)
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
    assert capped.max() == pytest.approx(3.5, rel=1e-12) and capped.min() >= 0.0
    assert lateral_accelerations(dataclasses.replace(p, max_lateral_acceleration=100.0)).max() > 4.0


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
    from truckassist.model import InputError

    with pytest.raises(InputError, match="parameters 'live' and 'replay_file' exclude each other"):
        Driver(DriverParameters(live=True, replay_file="x.csv"))
