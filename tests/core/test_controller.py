"""Desired speed (eq. 3) and shared control (eq. 8-10)."""

import numpy as np
import pytest

from truckassist.controller import (AssistController, ControllerInputs, ControllerParameters, desired_speed,
                                    shared_control)
from truckassist.vehicle import jacobian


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
