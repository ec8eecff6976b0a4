"""Truck kinematics (eq. 1-2) against closed-form motions."""
import math

import numpy as np
import pytest

from truckassist.vehicle import Truck, TruckInputs, TruckParameters, jacobian, jacobian_inverse


def drive(truck, inputs, duration, dt):
    state = truck.initial_state()
    n = int(round(duration / dt))
    for k in range(n):
        state = truck.step(state, inputs, k * dt, dt)
    return state


def test_straight_line_motion():
    truck = Truck(TruckParameters(speed_time_constant=0.0, theta0=0.3, x0=1.0, y0=2.0))
    state = drive(truck, TruckInputs(10.0, 0.0), 5.0, 0.02)
    out = truck.outputs(state)
    assert out.x_rear == pytest.approx(1.0 + 50.0 * math.cos(0.3), abs=1e-9)
    assert out.y_rear == pytest.approx(2.0 + 50.0 * math.sin(0.3), abs=1e-9)
    assert out.x == pytest.approx(out.x_rear + 1.5 * math.cos(0.3), abs=1e-12)
    assert out.theta == 0.3 and out.wheel_angle == 0.0


@pytest.mark.parametrize("delta_deg", [5.0, 15.0, 30.0])
def test_circle_closes_after_one_lap(delta_deg):
    p = TruckParameters(speed_time_constant=0.0)
    truck = Truck(p)
    radius = p.wheelbase / math.tan(math.radians(delta_deg))
    u = 10.0
    omega = u / radius
    lap = 2.0 * math.pi / omega
    dt = 0.05
    n = round(lap / dt)
    state = truck.initial_state()
    for k in range(n):
        state = truck.step(state, TruckInputs(u, omega), k * dt, dt)
    state = truck.step(state, TruckInputs(u, omega), n * dt, lap - n * dt)  # the remainder of the lap
    assert math.hypot(state.x_rear, state.y_rear) < 0.01
    out = truck.outputs(state)
    assert out.wheel_angle == pytest.approx(math.radians(delta_deg), rel=1e-12)
    assert out.steering_wheel_angle == pytest.approx(15.0 * math.radians(delta_deg), rel=1e-12)


def test_same_circle_whatever_the_step():
    truck = Truck(TruckParameters(speed_time_constant=0.0))
    command = TruckInputs(12.0, 0.2)
    a = drive(truck, command, 10.0, 0.001)
    b = drive(truck, command, 10.0, 0.5)
    assert (a.x_rear, a.y_rear, a.theta) == pytest.approx((b.x_rear, b.y_rear, b.theta), abs=1e-9)
    # and on the analytic circle of radius u/omega about (0, u/omega)
    r = 12.0 / 0.2
    assert math.hypot(a.x_rear, a.y_rear - r) == pytest.approx(r, abs=1e-9)


def test_first_order_speed_response_is_exact():
    tau = 2.0
    truck = Truck(TruckParameters(speed_time_constant=tau))
    state = drive(truck, TruckInputs(20.0, 0.0), 3.0, 0.1)
    assert state.u == pytest.approx(20.0 * (1.0 - math.exp(-3.0 / tau)), rel=1e-12)
    distance = 20.0 * (3.0 - tau * (1.0 - math.exp(-3.0 / tau)))
    assert state.x_rear == pytest.approx(distance, rel=1e-12)


def test_actuator_limits():
    p = TruckParameters(speed_time_constant=0.0)
    truck = Truck(p)
    state = truck.step(truck.initial_state(), TruckInputs(40.0, 5.0), 0.0, 0.02)
    assert state.u == p.max_speed
    out = truck.outputs(state)
    assert out.wheel_angle == pytest.approx(math.radians(30.0), rel=1e-12)
    assert abs(out.omega) == pytest.approx(p.max_speed * math.tan(math.radians(30.0)) / p.wheelbase, rel=1e-12)
    state = truck.step(state, TruckInputs(-5.0, 0.0), 0.02, 0.02)
    assert state.u == 0.0


def test_euler_option_follows_eq7():
    p = TruckParameters(speed_time_constant=0.0, euler=True, theta0=0.4)
    truck = Truck(p)
    s0 = truck.initial_state()
    h0 = truck.outputs(s0)
    v = np.array([8.0, 0.3])
    s1 = truck.step(s0, TruckInputs(*v), 0.0, 0.1)
    h1 = truck.outputs(s1)
    expected = np.array([h0.x, h0.y]) + 0.1 * jacobian(0.4, p.a) @ v
    assert (h1.x, h1.y) == pytest.approx(tuple(expected), abs=1e-12)
    assert h1.theta == pytest.approx(0.4 + 0.1 * 0.3, abs=1e-15)


@pytest.mark.parametrize("theta", [0.0, 0.7, -2.5, math.pi])
def test_jacobian_inverse(theta):
    assert jacobian_inverse(theta, 1.5) @ jacobian(theta, 1.5) == pytest.approx(np.eye(2), abs=1e-15)


def test_at_standstill_the_wheels_keep_their_angle_unless_a_turn_is_asked():
    truck = Truck(TruckParameters(speed_time_constant=0.0))
    k_max = math.tan(truck.params.max_wheel_angle) / truck.params.wheelbase
    assert truck.command_curvature(0.0, 0.3, previous=0.01) == k_max
    assert truck.command_curvature(0.0, -0.3, previous=0.01) == -k_max
    assert truck.command_curvature(0.0, 0.0, previous=0.01) == 0.01
    assert truck.command_curvature(5e-7, 0.0, previous=0.02) == 0.02   # below 1 um/s: standstill
    assert truck.command_curvature(0.5, 0.01, previous=0.0) == pytest.approx(0.02)   # slow, not standing
    state = truck.initial_state()
    assert (state.u, state.curvature) == (min(truck.params.u0, truck.params.max_speed), 0.0)


def test_a_speed_lag_below_a_second_lags_and_every_output_is_the_state(delta_deg=4.0):
    tau = 0.4
    truck = Truck(TruckParameters(speed_time_constant=tau, u0=0.0))
    state = drive(truck, TruckInputs(10.0, 0.0), 0.2, 0.02)
    assert state.u == pytest.approx(10.0 * (1.0 - math.exp(-0.2 / tau)), rel=1e-12)
    state = truck.step(state, TruckInputs(10.0, 10.0 * math.tan(math.radians(delta_deg)) / truck.params.wheelbase),
                       0.2, 0.02)
    out = truck.outputs(state)
    a, L = truck.params.a, truck.params.wheelbase
    assert (out.x, out.y) == pytest.approx((state.x_rear + a * math.cos(state.theta),
                                            state.y_rear + a * math.sin(state.theta)), rel=1e-12)
    assert (out.x_rear, out.y_rear, out.theta, out.u) == (state.x_rear, state.y_rear, state.theta, state.u)
    assert out.omega == pytest.approx(state.u * math.tan(math.radians(delta_deg)) / L, rel=1e-12)
    assert out.wheel_angle == pytest.approx(math.radians(delta_deg), rel=1e-12)
    assert out.steering_wheel_angle == pytest.approx(truck.params.steering_ratio * math.radians(delta_deg), rel=1e-12)


def test_the_point_ahead_of_the_rear_axle_lies_along_the_heading():
    from truckassist.vehicle import point_ahead

    assert point_ahead(1.0, 2.0, math.pi / 3, 4.0) == pytest.approx((1.0 + 2.0, 2.0 + 4.0 * math.sqrt(3.0) / 2))
    assert point_ahead(-3.0, 0.5, -2.5, 1.5) == pytest.approx((-3.0 + 1.5 * math.cos(-2.5), 0.5 + 1.5 * math.sin(-2.5)))
    x, y = point_ahead(np.array([1.0, -3.0]), np.array([2.0, 0.5]), np.array([math.pi / 3, -2.5]), 4.0)   # arrays
    assert list(x) == pytest.approx([3.0, -3.0 + 4.0 * math.cos(-2.5)]) and \
        list(y) == pytest.approx([2.0 + 2.0 * math.sqrt(3.0), 0.5 + 4.0 * math.sin(-2.5)])
