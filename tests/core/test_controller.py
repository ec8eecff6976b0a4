"""Desired speed (eq. 3) and shared control (eq. 8-10)."""

import numpy as np
import pytest

from truckassist.controller import (AssistController, ControllerInputs, ControllerParameters, desired_speed,
                                    shared_control)
from truckassist.vehicle import jacobian

from roads import hairpin_csv


def test_desired_speed_eq3():
    assert desired_speed(22.0, 0.5, 60.0, 0.0, 0.0) == 22.0
    assert desired_speed(22.0, 0.5, 60.0, -2.0, 0.01) == pytest.approx(22.0 / (1.0 + 1.0 + 0.6))


@pytest.mark.parametrize("turn", [1.0, -1.0], ids=["left", "right"])
def test_a_right_hand_curve_slows_like_a_left_hand_one(tmp_path, turn):
    # a circle of radius 150 m, turning left or right; on it, eq. 3 with rho = 0: v_max / (1 + k2 / R)
    radius, k2, v_max = 150.0, 60.0, 22.0
    angle = np.linspace(0.0, 1.5 * np.pi, 800)
    track = tmp_path / "circle.csv"
    np.savetxt(track, np.column_stack([radius * np.sin(angle), turn * radius * (1.0 - np.cos(angle))]),
               delimiter=",", header="x,y", comments="")
    ctrl = AssistController(ControllerParameters(track=str(track), k2=k2, v_max=v_max))
    p = ctrl.path.point_at(100.0)
    out = ctrl.outputs(ctrl.initial_state(), ControllerInputs(p.x, p.y, p.heading, 0.0, 20.0, 0.0))
    assert out.curvature == pytest.approx(turn / radius, rel=2e-3)
    assert out.v_d == pytest.approx(v_max / (1.0 + k2 / radius), rel=1e-3)


@pytest.mark.parametrize("i_p", [0.0, 0.3, 1.0])
@pytest.mark.parametrize("theta", [0.0, 0.8, -2.0])
def test_shared_control_solves_eq9(i_p, theta):
    a, T0, w = 1.5, 0.02, (0.3, 0.6)
    v_d, error, v_h = np.array([15.0, 2.0]), np.array([0.4, -1.5]), np.array([18.0, 0.05])
    v_ref = shared_control(theta, a, i_p, v_d, error, w, T0, v_h)
    v1 = v_ref - (1.0 - i_p) * v_h
    weights = np.array([w[0] / (1 + 0.4), w[1] / (1 + 1.5)])
    assert jacobian(theta, a) @ v1 == pytest.approx(i_p * v_d + weights * error / T0, abs=1e-12)


def on_straight(**kw):
    return AssistController(ControllerParameters(track="straight", **kw))


def test_attentive_driver_on_the_path_keeps_control():
    ctrl = on_straight(v_max=30.0)
    out = ctrl.outputs(ctrl.initial_state(), ControllerInputs(50.0, 0.0, 0.0, 0.0, 20.0, 0.01))
    assert (out.u_ref, out.omega_ref) == pytest.approx((20.0, 0.01), abs=1e-12)
    assert out.v_d == 30.0 and out.rho == 0.0 and not out.out_of_lane


def test_inattentive_driver_the_assistant_steers_back():
    ctrl = on_straight(v_max=20.0, w_y=0.1)
    out = ctrl.outputs(ctrl.initial_state(), ControllerInputs(50.0, -0.3, 0.0, 1.0, 25.0, -0.2))
    v_d = 20.0 / (1.0 + 0.5 * 0.3)
    assert out.v_d == pytest.approx(v_d)
    assert out.u_ref == pytest.approx(v_d)                                 # along the path at v_d
    assert out.omega_ref == pytest.approx((0.1 / 1.3) * 0.3 / 0.02 / 1.5)  # toward it: left
    assert out.lateral_error == pytest.approx(-0.3) and not out.out_of_lane  # 0.3 < (3.5 - 2.55) / 2


@pytest.mark.parametrize("lateral, out_of_lane", [(0.47, False), (0.48, True), (-0.47, False), (-0.48, True)])
def test_out_of_lane_when_the_side_of_the_truck_crosses_the_lane_edge(lateral, out_of_lane):
    # lane 3.5 m, truck 2.55 m: its side leaves the lane 0.475 m off the centre line
    ctrl = on_straight(lane_width=3.5, truck_width=2.55)
    out = ctrl.outputs(ctrl.initial_state(), ControllerInputs(50.0, lateral, 0.0, 0.0, 20.0, 0.0))
    assert out.lateral_error == pytest.approx(lateral, abs=1e-12)
    assert out.out_of_lane is out_of_lane


def test_speed_above_v_d_is_brought_down_keeping_the_curvature():
    ctrl = on_straight(v_max=15.0)
    out = ctrl.outputs(ctrl.initial_state(), ControllerInputs(50.0, 0.0, 0.0, 0.0, 25.0, 0.05))
    assert out.u_ref == pytest.approx(15.0)
    assert out.omega_ref / out.u_ref == pytest.approx(0.05 / 25.0)


def test_assistant_off_passes_the_driver_through():
    ctrl = on_straight(assist_enabled=False)
    out = ctrl.outputs(ctrl.initial_state(), ControllerInputs(50.0, -3.0, 0.3, 1.0, 25.0, -0.2))
    assert (out.u_ref, out.omega_ref) == (25.0, -0.2)
    assert out.out_of_lane  # 3 m off a 3.5 m lane


def test_progress_is_followed_from_step_to_step():
    ctrl = AssistController(ControllerParameters(track="circuit"))
    state = ctrl.initial_state()
    for s in np.arange(0.0, 60.0, 0.4):
        p = ctrl.path.point_at(float(s))
        inputs = ControllerInputs(p.x, p.y, p.heading, 0.0, 20.0, 0.0)
        assert ctrl.outputs(state, inputs).progress == pytest.approx(s, abs=1e-9)
        state = ctrl.step(state, inputs, 0.0, 0.02)


@pytest.mark.parametrize("name", ["w_x", "w_y"])
@pytest.mark.parametrize("value", [0.0, 1.0, 1.5])
def test_weights_must_lie_in_the_open_unit_interval(name, value):
    with pytest.raises(ValueError, match=f"'{name}'"):
        AssistController(ControllerParameters(**{name: value}))


def test_t0_is_the_parameter_until_the_first_step_then_that_steps_size():
    ctrl = AssistController(ControllerParameters(track="straight", sample_time=0.02, w_x=0.5, w_y=0.5, v_max=20.0))
    inputs = ControllerInputs(10.0, 0.3, 0.0, 1.0, 20.0, 0.0)   # 0.3 m left of the path, fully inattentive
    state = ctrl.initial_state()
    assert state.stepped is False and ctrl.step_warning(state, 0.05) is not None
    # eq. 9 with i_p = 1 on a straight: the lateral speed of h is W e_y / T0 = -0.5 / (1 + 0.3) * 0.3 / T0
    def lateral_speed(st):
        out = ctrl.outputs(st, inputs)
        return out.u_ref * np.sin(0.0) + 1.5 * out.omega_ref   # y-velocity of h (a = 1.5 m, theta = 0)
    assert lateral_speed(state) == pytest.approx(-0.5 / 1.3 * 0.3 / 0.02)
    state = ctrl.step(state, inputs, 0.0, 0.05)
    assert (state.sample_time, state.stepped) == (0.05, True)
    assert lateral_speed(state) == pytest.approx(-0.5 / 1.3 * 0.3 / 0.05)
    state = ctrl.step(state, inputs, 0.05, 0.02)   # later steps of another size do not change T0
    assert state.sample_time == 0.05 and ctrl.step_warning(state, 0.02) is None


def test_an_inattention_index_beyond_one_counts_as_one():
    ctrl = AssistController(ControllerParameters(track="straight"))
    inputs = ControllerInputs(10.0, 0.3, 0.05, 1.0, 18.0, 0.1)
    beyond = ControllerInputs(10.0, 0.3, 0.05, 1.7, 18.0, 0.1)
    assert ctrl.outputs(ctrl.initial_state(), beyond) == ctrl.outputs(ctrl.initial_state(), inputs)


def test_every_output_against_hand_values_on_a_circle(tmp_path):
    # a circle of radius 200 m about (0, 200), run anticlockwise from the origin; h at 40 deg, 0.5 m outside it
    radius, angle = 200.0, np.radians(40.0)
    phi = np.linspace(0.0, 1.8 * np.pi, 4000)
    track = tmp_path / "circle.csv"
    np.savetxt(track, np.column_stack([radius * np.sin(phi), radius - radius * np.cos(phi)]), delimiter=",")
    p = ControllerParameters(track=str(track), w_x=0.2, w_y=0.3, v_max=22.0, k1=0.5, k2=60.0, lane_width=3.5,
                             truck_width=2.55, limit_speed=False)
    ctrl = AssistController(p)
    x, y = float((radius + 0.5) * np.sin(angle)), float(radius - (radius + 0.5) * np.cos(angle))
    theta = float(angle) + 0.1   # heading 0.1 rad left of the tangent
    out = ctrl.outputs(ctrl.initial_state(), ControllerInputs(x, y, theta, 1.0, 20.0, 0.0))
    xd, yd = radius * np.sin(angle), radius - radius * np.cos(angle)
    assert (out.x_d, out.y_d) == pytest.approx((xd, yd), abs=2e-3)
    assert out.rho == pytest.approx(0.5, abs=2e-3) and out.lateral_error == pytest.approx(-0.5, abs=2e-3)
    assert out.theta_err == pytest.approx(-0.1, abs=2e-3)   # the path's heading minus the truck's
    assert out.progress == pytest.approx(radius * angle, rel=1e-3)
    assert out.curvature == pytest.approx(1.0 / radius, rel=2e-3)
    v_d = 22.0 / (1.0 + 0.5 * out.rho + 60.0 / radius)
    assert out.v_d == pytest.approx(v_d, rel=1e-3)
    # i_p = 1: J(theta) v_ref = v_d (cos, sin)(tangent) + W e / T0, solved by hand
    w = np.array([0.2 / (1 + abs(xd - x)), 0.3 / (1 + abs(yd - y))])
    target = v_d * np.array([np.cos(angle), np.sin(angle)]) + w * np.array([xd - x, yd - y]) / 0.02
    a = p.a
    u = target[0] * np.cos(theta) + target[1] * np.sin(theta)
    omega = (-target[0] * np.sin(theta) + target[1] * np.cos(theta)) / a
    assert (out.u_ref, out.omega_ref) == pytest.approx((u, omega), rel=5e-3, abs=5e-3)
    assert out.out_of_lane is True   # 0.5 m off, the margin is (3.5 - 2.55) / 2 = 0.475 m


def test_the_closest_point_follows_the_road_where_another_part_of_it_is_nearer(tmp_path):
    # out along y = 0 for 300 m, a half turn of 4 m radius, back along y = 8: a truck on the way back that has
    # drifted 4.5 m toward the first leg is nearer to it (3.5 m), but still on the leg it drives
    track = hairpin_csv(tmp_path, radius=4.0, spacing=0.5, bend_points=30)
    ctrl = AssistController(ControllerParameters(track=str(track)))
    state = ctrl.initial_state()
    length_to_back = 300.0 + np.pi * 4.0
    for k, drift in enumerate(np.linspace(0.0, 4.5, 30)):   # along the way back, drifting toward y = 0
        x = 250.0 - k * 1.0
        inputs = ControllerInputs(x, 8.0 - drift, np.pi, 0.0, 20.0, 0.0)
        out = ctrl.outputs(state, inputs)
        state = ctrl.step(state, inputs, k * 0.02, 0.02)
    assert out.y_d == pytest.approx(8.0, abs=0.05)
    assert out.progress == pytest.approx(length_to_back + (300.0 - x), rel=0.02)
