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
from truckapp.stability import (FULL_INATTENTION, LoopPoint, converges, error_dependent_pole, full_loop,
                                   linear_prediction, report, verification_config)
from truckapp.system import Scenario
from truckassist.vehicle import Truck, TruckInputs


@pytest.mark.parametrize("w", [0.1, 0.5, 0.9, 1.5])
def test_paper_model_pole_and_responses(w):
    r = report(LoopPoint(w=w), steps=8)
    assert r.paper_poles == pytest.approx([1.0 - w])
    assert r.paper_stable == (abs(1.0 - w) < 1.0)
    # e = (z - 1)/(z + w - 1) xi: to a unit step e(k) = (1 - w)^k, to a unit pulse 1 then -w (1 - w)^(k-1)
    assert r.paper_step[1] == pytest.approx((1.0 - w) ** np.arange(8), abs=1e-12)
    assert r.paper_impulse[1] == pytest.approx([1.0] + [-w * (1.0 - w) ** (k - 1) for k in range(1, 8)], abs=1e-12)


def test_unstable_beyond_two():
    assert not report(LoopPoint(w=2.5)).paper_stable


def test_error_dependent_pole():
    assert error_dependent_pole(0.5, np.array([0.0, 1.0, -3.0])) == pytest.approx([0.5, 0.75, 0.875])


def step_of_the_core(point, y, theta):
    """(y, theta) one step later, by the core controller and truck at i_p = 1 (straight road)."""
    config = verification_config(point, 0.0, euler=False)
    controller, truck = AssistController(config.controller), Truck(config.truck)
    state = dataclasses.replace(truck.initial_state(), y_rear=y - point.a * math.sin(theta), theta=theta)
    out = truck.outputs(state)
    command = controller.outputs(controller.initial_state(), ControllerInputs(out.x, out.y, out.theta, 1.0, 0.0, 0.0))
    after = truck.outputs(truck.step(state, TruckInputs(command.u_ref, command.omega_ref), 0.0, point.step))
    return np.array([after.y, after.theta])


@pytest.mark.parametrize("point", [LoopPoint(), LoopPoint(w=0.2, step=0.05, speed=10.0), LoopPoint(w=0.8, speed=30.0)])
def test_full_loop_matches_a_numerical_linearization_of_the_core(point):
    eps = 1e-7
    jacobian = np.column_stack([(step_of_the_core(point, eps, 0.0) - step_of_the_core(point, -eps, 0.0)) / (2 * eps),
                                (step_of_the_core(point, 0.0, eps) - step_of_the_core(point, 0.0, -eps)) / (2 * eps)])
    assert full_loop(point).A == pytest.approx(jacobian, abs=1e-6)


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


def test_with_lag_and_lock_a_large_gain_hits_the_lock():
    assert converges(LoopPoint(w=0.2), 0.5, 10.0)[0]
    settled, widest = converges(LoopPoint(w=0.6), 0.5, 10.0)
    assert not settled and widest == pytest.approx(math.radians(30.0))
