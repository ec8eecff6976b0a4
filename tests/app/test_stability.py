"""Section g: the paper's model, the full loop, and both checked against the running system."""
import dataclasses
import math

import control
import numpy as np
import pytest

from truckapp.systems import structure_for
from orchestrator.execution import RunConfig, simulate
from orchestrator.observer import Recorder
from truckassist.controller import AssistController, ControllerInputs
from truckapp.stability import (FULL_INATTENTION, LoopPoint, convergence_limits, converges, error_dependent_pole,
                                full_loop, linear_prediction, report, simulate_inattentive, stability_figure,
                                verification_config, write_figure)
from truckapp.system import Scenario
from truckassist.vehicle import Truck, TruckInputs, TruckParameters


@pytest.mark.parametrize("w", [0.1, 0.5, 0.9, 1.5])
def test_paper_model_pole_and_responses(w):
    r = report(LoopPoint(w=w), steps=8)
    assert r.paper_poles == pytest.approx([1.0 - w])
    assert r.paper_stable == (abs(1.0 - w) < 1.0)
    # e = (z - 1)/(z + w - 1) xi: to a unit step e(k) = (1 - w)^k, to a unit pulse 1 then -w (1 - w)^(k-1)
    assert r.paper_step[1] == pytest.approx((1.0 - w) ** np.arange(8), abs=1e-12)
    assert r.paper_impulse[1] == pytest.approx([1.0] + [-w * (1.0 - w) ** (k - 1) for k in range(1, 8)], abs=1e-12)
    assert r.point == LoopPoint(w=w)
    c = r.point.speed * r.point.step / r.point.a
    assert r.euler_poles == pytest.approx(sorted([1.0 - w, 1.0 - c]))
    # the full loop's: z^2 - trace z + det of the matrix in the module's docstring
    trace = (1.0 - w * (1.0 + c / 2)) + (1.0 - c)
    det = (1.0 - w * (1.0 + c / 2)) * (1.0 - c) - (r.point.speed * r.point.step * c / 2) * (w / r.point.a)
    assert r.full_poles == pytest.approx(np.sort(np.roots([1.0, -trace, det])))


def test_unstable_beyond_two():
    assert not report(LoopPoint(w=2.5)).paper_stable


def test_error_dependent_pole():
    assert error_dependent_pole(0.5, np.array([0.0, 1.0, -3.0])) == pytest.approx([0.5, 0.75, 0.875])


def step_of_the_core(point, y, theta, euler=False):
    """(y, theta) one step later, by the core controller and truck at i_p = 1 (straight road)."""
    config = verification_config(point, 0.0, euler=euler)
    controller, truck = AssistController(config.controller), Truck(config.truck)
    state = dataclasses.replace(truck.initial_state(), y_rear=y - point.a * math.sin(theta), theta=theta)
    out = truck.outputs(state)
    command = controller.outputs(controller.initial_state(), ControllerInputs(out.x, out.y, out.theta, 1.0, 0.0, 0.0))
    after = truck.outputs(truck.step(state, TruckInputs(command.u_ref, command.omega_ref), 0.0, point.step))
    return np.array([after.y, after.theta])


@pytest.mark.parametrize("euler", [False, True], ids=["exact", "euler"])
@pytest.mark.parametrize("point", [LoopPoint(), LoopPoint(w=0.2, step=0.05, speed=10.0), LoopPoint(w=0.8, speed=30.0),
                                   LoopPoint(w=0.5, speed=15.0, a=2.5)])
def test_full_loop_matches_a_numerical_linearization_of_the_core(point, euler):
    eps = 1e-7
    jacobian = np.column_stack([(step_of_the_core(point, eps, 0.0, euler) - step_of_the_core(point, -eps, 0.0, euler)),
                                (step_of_the_core(point, 0.0, eps, euler) - step_of_the_core(point, 0.0, -eps, euler))])
    assert full_loop(point, euler).A == pytest.approx(jacobian / (2 * eps), abs=1e-6)
    assert full_loop(point, euler).dt == point.step


def test_the_independent_example_of_the_issue():
    poles = np.sort(np.real(control.poles(full_loop(LoopPoint(w=0.5, step=0.02, speed=20.0, a=1.5)))))
    assert poles == pytest.approx([0.38, 0.78], abs=0.01)


def test_euler_poles_are_the_papers_and_the_headings():
    point = LoopPoint(w=0.3, step=0.02, speed=20.0)
    c = point.speed * point.step / point.a
    assert sorted(np.real(control.poles(full_loop(point, euler=True)))) == pytest.approx(sorted([1 - 0.3, 1 - c]))


OFFSET = 0.01
CASES = [LoopPoint(w=w, step=h, speed=u) for w in (0.1, 0.3, 0.5, 0.8) for h in (0.02, 0.05) for u in (10.0, 20.0)]


def cosimulate(point, euler, duration=3.0):
    config = verification_config(point, OFFSET, euler=euler)
    n = int(round(duration / point.step))
    scenario = Scenario(config, n * point.step, point.step)
    recorder = Recorder(["AssistController.lateral_error"])
    simulate(structure_for("stability", scenario, FULL_INATTENTION), RunConfig(), [recorder])
    return recorder.result["AssistController.lateral_error"]


@pytest.mark.fmu
@pytest.mark.parametrize("point", CASES, ids=lambda p: f"w{p.w}-T{p.step}-U{p.speed}")
def test_euler_truck_follows_the_papers_error_law(built_fmus, point):
    e = cosimulate(point, euler=True)
    k = int(np.argmax(np.abs(e) < 1e-3))  # until e < 1 mm
    assert k > 0
    ratio = e[1:k + 1] / e[:k]
    assert ratio == pytest.approx(error_dependent_pole(point.w, e[:k]), rel=0.02)


@pytest.mark.fmu
@pytest.mark.parametrize("point", CASES, ids=lambda p: f"w{p.w}-T{p.step}-U{p.speed}")
def test_exact_truck_follows_the_linearized_full_loop(built_fmus, point):
    e = cosimulate(point, euler=False)
    assert np.max(np.abs(e - linear_prediction(point, OFFSET, len(e) - 1))) <= 0.02 * OFFSET


@pytest.mark.parametrize("duration, settled", [(0.6, False), (1.4, True)])
def test_settled_means_within_one_percent_of_the_offset_at_the_end(duration, settled):
    point, offset = LoopPoint(w=0.1), 0.01   # small enough for the linear prediction, far from the lock
    predicted = abs(linear_prediction(point, offset, round(duration / point.step))[-1]) / offset
    assert predicted > 0.04 if not settled else predicted < 0.002   # clear of 1 % by more than the prediction misses
    assert converges(point, offset, duration)[0] is settled


def test_with_lag_and_lock_a_large_gain_hits_the_lock():
    assert converges(LoopPoint(w=0.2), 0.5, 10.0)[0]
    settled, widest = converges(LoopPoint(w=0.6), 0.5, 10.0)
    assert not settled and widest == pytest.approx(math.radians(30.0))


def test_the_verification_runs_at_the_analysis_speed_and_without_a_lock_unless_asked():
    point = LoopPoint(w=0.6, step=0.02, speed=15.0)   # from 0.5 m: far from the linear range
    locked = simulate_inattentive(verification_config(point, 0.5, euler=False, lag=True, lock=True), 4.0, point.step)
    # U throughout, as the linearization takes it (eq. 10's command of point h moves it by 0.13 % at most here)
    assert locked["TruckKinematics.u"] == pytest.approx(np.full(len(locked), point.speed), rel=2e-3)
    free = simulate_inattentive(verification_config(point, 0.5, euler=False), 4.0, point.step)
    lock = TruckParameters().max_wheel_angle
    assert np.max(np.abs(locked["TruckKinematics.wheel_angle"])) == pytest.approx(lock)
    assert np.max(np.abs(free["TruckKinematics.wheel_angle"])) > 1.5 * lock


def test_the_euler_models_prediction_is_the_papers_law():
    point = LoopPoint(w=0.3)   # the Euler loop is triangular: y(k) = (1 - w)^k y(0), whatever the heading does
    assert linear_prediction(point, 0.01, 20, euler=True) == pytest.approx(0.01 * 0.7 ** np.arange(21), rel=1e-12)


def test_the_convergence_limits_are_where_convergence_ends():
    limits = convergence_limits()   # from 0.5 m at 20 m/s over 10 s; each a boundary of the grid it searches
    w, step, linear_up_to = limits["largest_w"], limits["smallest_step"], limits["linear_up_to"]
    assert converges(LoopPoint(w=w), 0.5, 10.0)[0] and not converges(LoopPoint(w=round(w + 0.05, 2)), 0.5, 10.0)[0]
    steps = [0.005, 0.01, 0.015, 0.02, 0.03, 0.05, 0.075, 0.1]
    assert converges(LoopPoint(w=0.5, step=step), 0.5, 10.0)[0]
    assert not converges(LoopPoint(w=0.5, step=steps[steps.index(step) - 1]), 0.5, 10.0)[0]
    point, offsets = LoopPoint(), [0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 3.5]

    def miss(offset):   # of the linear prediction over 3 s, relative to the offset
        n = round(3.0 / point.step)
        run = simulate_inattentive(verification_config(point, offset, euler=False, lag=True, lock=True), n * point.step,
                                   point.step)
        return np.max(np.abs(run["AssistController.lateral_error"] - linear_prediction(point, offset, n))) / offset

    assert miss(linear_up_to) <= 0.02 < miss(offsets[offsets.index(linear_up_to) + 1])


def closed_form_loop(point, w):
    """The full loop's matrix as the module's docstring writes it (exact arcs)."""
    c = point.speed * point.step / point.a
    return np.array([[1.0 - w * (1.0 + c / 2), -point.speed * point.step * c / 2], [-w / point.a, 1.0 - c]])


def test_the_stability_figure_shows_both_models_poles_and_the_error_decays(tmp_path):
    point, offset = LoopPoint(w=0.3, step=0.05, speed=20.0), 0.01
    figure = stability_figure(point, offset)
    poles, decay = figure.axes
    curves = {line.get_label(): line.get_xydata() for axes in figure.axes for line in axes.get_lines()}
    ws = curves["paper, eq. 13: 1 - w"][:, 0]
    assert ws == pytest.approx(np.linspace(0.01, 0.99, 99))
    assert curves["paper, eq. 13: 1 - w"][:, 1] == pytest.approx(1 - ws)
    moduli = np.array([np.sort(np.abs(np.linalg.eigvals(closed_form_loop(point, w)))) for w in ws])
    assert curves["full loop, |pole 1|"] == pytest.approx(np.column_stack([ws, moduli[:, 0]]))
    assert curves["full loop, |pole 2| (heading)"] == pytest.approx(np.column_stack([ws, moduli[:, 1]]))
    assert [tuple(line.get_ydata()) for line in poles.get_lines() if line.get_label().startswith("_")] == [(1.0, 1.0)]
    k = np.arange(21)   # the first second at T0 = 0.05 s
    assert curves["paper: (1 - w)^k"] == pytest.approx(np.column_stack([k * point.step, 1e3 * offset * 0.7 ** k]))
    linear = [np.linalg.matrix_power(closed_form_loop(point, point.w), n) @ [offset, 0.0] for n in k]
    assert curves["full loop, linearized"] == pytest.approx(np.column_stack([k * point.step,
                                                                             1e3 * np.abs(np.array(linear)[:, 0])]))
    simulated = curves["simulated (exact arcs)"]   # the plain loop's run, within 2 % of the offset of the linear one
    run = simulate_inattentive(verification_config(point, offset, euler=False), 3.0, point.step)
    assert simulated == pytest.approx(np.column_stack([k * point.step,
                                                       1e3 * np.abs(run["AssistController.lateral_error"][:21])]))
    assert np.max(np.abs(simulated[:, 1] - 1e3 * np.abs(np.array(linear)[:, 0]))) <= 1e3 * 0.02 * offset
    assert decay.get_yscale() == "log" and "U = 20 m/s, T0 = 0.05 s, a = 1.5 m" in poles.get_title()
    assert "from 10 mm, w = 0.3" in decay.get_title()
    assert "error decay from 10 mm" in stability_figure(point).axes[1].get_title()   # what the command shows
    write_figure(point, tmp_path / "stability.png")
    assert (tmp_path / "stability.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
