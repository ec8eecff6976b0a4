"""The co-simulation algorithms on fake slaves (no FMUs): ordering, time grid, propagation."""
import numpy as np
import pytest

from orchestrator import OrchestratorError
from orchestrator.algorithm import GaussSeidel, Jacobi, Link, Wiring, time_grid


class Integrator:
    """x' = u, exact for u held; output x depends on no input."""

    feedthrough = False

    def __init__(self, name, x0=0.0):
        self.name, self.x = name, x0
        self.input_names, self.output_names = ["u"], ["x"]
        self.in_values, self.out_values = np.zeros(1), np.zeros(1)
        self.received, self.calls = 0.0, []

    def set_inputs(self):
        self.received = self.in_values[0]

    def get_outputs(self):
        self.out_values[0] = self.x

    def do_step(self, t, h):
        self.calls.append((self.name, t, h))
        self.x += h * self.received


class Gain:
    """y = k u, at once (direct feedthrough) or sampled at the steps (one step late)."""

    def __init__(self, name, k, feedthrough=True):
        self.name, self.k, self.feedthrough = name, k, feedthrough
        self.input_names, self.output_names = ["u"], ["y"]
        self.in_values, self.out_values = np.zeros(1), np.zeros(1)
        self.received = self.held = 0.0
        self.calls = []

    def set_inputs(self):
        self.received = self.in_values[0]

    def get_outputs(self):
        self.out_values[0] = self.k * (self.received if self.feedthrough else self.held)

    def do_step(self, t, h):
        self.calls.append((self.name, t, h))
        self.held = self.received


def wire(slaves, links):
    return Wiring(slaves, links, lambda dst, slot: slaves[dst].feedthrough)


def run(algorithm, slaves, links, steps, h):
    wiring = wire(slaves, links)
    algorithm.initialize(wiring)
    n, times = time_grid(0.0, steps * h, h)
    history = [[s.out_values.copy() for s in slaves]]
    for k in range(1, n + 1):
        algorithm.step(wiring, times[k - 1], times[k] - times[k - 1])
        history.append([s.out_values.copy() for s in slaves])
    return history


def test_feedthrough_loop_has_no_extra_delay():
    # x' = -x through a direct-feedthrough gain: x_k = (1 - h)^k x_0 with inputs of the same point
    x, g = Integrator("x", 1.0), Gain("g", -1.0)
    history = run(Jacobi(), [x, g], [Link(0, 0, 1, 0), Link(1, 0, 0, 0)], 20, 0.1)
    assert [h[0][0] for h in history] == pytest.approx([0.9 ** k for k in range(21)], rel=1e-12)


def test_gain_without_feedthrough_is_one_step_late():
    x, g = Integrator("x", 1.0), Gain("g", -1.0, feedthrough=False)
    history = run(Jacobi(), [x, g], [Link(0, 0, 1, 0), Link(1, 0, 0, 0)], 3, 0.1)
    # x1 = x0 + h*0 (g not yet sampled), x2 = x1 - h x0, ...
    assert [h[0][0] for h in history] == pytest.approx([1.0, 1.0, 0.9, 0.8])


def chain():
    # a -> b -> c, each output the input it held at its last step
    a = Integrator("a", 1.0)
    b, c = Gain("b", 1.0, feedthrough=False), Gain("c", 1.0, feedthrough=False)
    log = []
    for slave in (a, b, c):
        slave.calls = log  # one log of do_step calls, in the order they happen
    return [c, b, a], [Link(2, 0, 1, 0), Link(1, 0, 0, 0)]   # listed out of order on purpose


def test_jacobi_steps_all_with_the_values_of_the_last_point():
    slaves, links = chain()
    history = run(Jacobi(), slaves, links, 3, 1.0)
    assert [h[0][0] for h in history] == [0.0, 0.0, 1.0, 1.0]  # c sees a after two steps
    assert [name for name, _, _ in slaves[0].calls[:3]] == ["c", "b", "a"]


def test_gauss_seidel_steps_in_the_order_of_the_connections():
    slaves, links = chain()
    history = run(GaussSeidel(), slaves, links, 3, 1.0)
    assert [h[0][0] for h in history] == [0.0, 1.0, 1.0, 1.0]  # c sees a in the same step
    assert [name for name, _, _ in slaves[0].calls[:3]] == ["a", "b", "c"]
    assert wire(slaves, links).connection_order == [2, 1, 0]


def test_initialization_propagates_start_values():
    x, g = Integrator("x", 5.0), Gain("g", 3.0)
    wiring = wire([x, g], [Link(0, 0, 1, 0, factor=2.0, offset=1.0), Link(1, 0, 0, 0)])
    Jacobi().initialize(wiring)
    assert g.in_values[0] == 11.0 and g.out_values[0] == 33.0
    assert x.received == 33.0  # the integrator's input is set from the gain of the same point


def test_algebraic_loop_is_refused():
    a, b = Gain("a", 1.0), Gain("b", 2.0)
    with pytest.raises(OrchestratorError, match="algebraic loop: the outputs of a, b"):
        wire([a, b], [Link(0, 0, 1, 0), Link(1, 0, 0, 0)])


def test_time_is_counted_in_steps():
    n, times = time_grid(0.0, 10.0, 0.1)
    assert n == 100
    assert np.array_equal(times, np.arange(101) * 0.1)
    x = Integrator("x")
    run(Jacobi(), [x], [], 100, 0.1)
    assert [t for _, t, _ in x.calls] == list(times[:-1])
    accumulated = 0.0
    for _ in range(100):
        accumulated += 0.1
    assert times[-1] == 10.0 and accumulated != 10.0


@pytest.mark.parametrize("start, stop, step, message", [
    (0.0, 1.0, 0.0, "the macro step must be positive"),
    (0.0, 1.0, -0.1, "the macro step must be positive"),
    (1.0, 0.5, 0.1, "must be after the start time"),
    (0.0, 1.05, 0.1, "not a whole number of steps"),
])
def test_bad_time_grid(start, stop, step, message):
    with pytest.raises(OrchestratorError, match=message):
        time_grid(start, stop, step)
