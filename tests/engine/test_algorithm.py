"""The co-simulation algorithms on fake slaves (no FMUs): ordering, time grid, propagation."""
import numpy as np
import pytest

from orchestrator import OrchestratorError
from orchestrator.algorithm import (DelayedJacobi, GaussSeidel, Jacobi, Link, LoopError, LoopSettings, Wiring,
                                    strongly_connected, time_grid, topological_order)


class Integrator:
    """x' = u, exact for u held; output x depends on no input."""

    feedthrough = False

    def __init__(self, name, x0=0.0):
        self.name, self.x = name, x0
        self.input_names, self.output_names = ["u"], ["x"]
        self.in_values, self.out_values = np.zeros(1), np.zeros(1)
        self.in_texts, self.out_texts = [], []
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
        self.in_texts, self.out_texts = [], []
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


def run(algorithm, slaves, links, steps, h, wiring=None):
    wiring = wiring or wire(slaves, links)
    algorithm.initialize(wiring, 0.0)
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
    Jacobi().initialize(wiring, 0.0)
    assert g.in_values[0] == 11.0 and g.out_values[0] == 33.0
    assert x.received == 33.0  # the integrator's input is set from the gain of the same point


class Affine:
    """y = k u + c, at once (an algebraic loop when two are coupled both ways)."""

    feedthrough = True

    def __init__(self, name, k, c):
        self.name, self.k, self.c = name, k, c
        self.input_names, self.output_names = ["u"], ["y"]
        self.in_values, self.out_values = np.zeros(1), np.zeros(1)
        self.in_texts, self.out_texts = [], []
        self.received, self.gets = 0.0, 0

    def set_inputs(self):
        self.received = self.in_values[0]

    def get_outputs(self):
        self.gets += 1
        self.out_values[0] = self.k * self.received + self.c

    def do_step(self, t, h):
        pass


def test_an_algebraic_loop_is_solved_at_every_communication_point():
    # y1 = u1/2 + 1, y2 = u2/2, u1 = y2, u2 = y1: the fixed point y1 = 4/3, y2 = 2/3
    a, b = Affine("a", 0.5, 1.0), Affine("b", 0.5, 0.0)
    wiring = wire([a, b], [Link(0, 0, 1, 0), Link(1, 0, 0, 0)])
    assert wiring.cycles == [[0, 1]]
    history = run(Jacobi(), [a, b], [], 3, 0.5, wiring)
    for outputs in history:
        assert outputs[0][0] == pytest.approx(4.0 / 3.0, rel=1e-9)
        assert outputs[1][0] == pytest.approx(2.0 / 3.0, rel=1e-9)
    assert wiring.loop_solves == 1 + 3 and 2 <= wiring.loop_max_iterations <= 40  # initialization, 3 steps


def test_a_loop_that_diverges_fails_naming_its_variables_and_the_time():
    a, b = Affine("a", 2.0, 1.0), Affine("b", 1.5, 0.0)   # gain 3 around the loop
    wiring = Wiring([a, b], [Link(0, 0, 1, 0), Link(1, 0, 0, 0)], lambda dst, slot: True,
                    LoopSettings(tolerance=1e-10, max_iterations=30))
    with pytest.raises(LoopError, match=r"the algebraic loop of a, b did not converge at t = 0 s: after 30 "
                                        r"iterations a\.u, b\.u still change"):
        Jacobi().initialize(wiring, 0.0)


def test_delayed_algorithms_run_a_loop_that_jacobi_cannot_solve():
    # the delay of a step breaks the loop: y1(k) = 2 y2(k-1) + 1, y2(k) = 1.5 y1(k-1)
    for algorithm in (DelayedJacobi(), GaussSeidel()):
        a, b = Affine("a", 2.0, 1.0), Affine("b", 1.5, 0.0)
        wiring = Wiring([a, b], [Link(0, 0, 1, 0), Link(1, 0, 0, 0)], lambda dst, slot: True,
                        LoopSettings(max_iterations=5))
        history = run(algorithm, [a, b], [], 3, 1.0, wiring)
        assert np.all(np.isfinite([h[0][0] for h in history]))


def test_jacobi_sets_again_the_inputs_fed_by_a_later_slave():
    # S.x -> A.u1 (A's y reacts at once), A.y -> B.v (B's w reacts at once), B.w -> A.u2 (A integrates it):
    # at every point A must integrate the w of that point, not the one of the point before
    class Source:
        name, feedthrough = "S", False
        input_names, output_names = [], ["x"]

        def __init__(self):
            self.in_values, self.out_values, self.in_texts, self.out_texts, self.t = np.zeros(0), np.zeros(1), [], [], 0.0

        def set_inputs(self):
            pass

        def get_outputs(self):
            self.out_values[0] = 2.0 + 4.0 * self.t   # 2, 3, 4, 5 at t = 0, 0.25, 0.5, 0.75

        def do_step(self, t, h):
            self.t = t + h

    class Passer:
        name = "A"
        input_names, output_names = ["u1", "u2"], ["y", "z"]

        def __init__(self):
            self.in_values, self.out_values, self.in_texts, self.out_texts = np.zeros(2), np.zeros(2), [], []
            self.u1 = self.u2 = self.z = 0.0

        def set_inputs(self):
            self.u1, self.u2 = self.in_values

        def get_outputs(self):
            self.out_values[:] = (self.u1, self.z)

        def do_step(self, t, h):
            self.z += h * self.u2

    s, a, b = Source(), Passer(), Gain("B", 1.0)
    links = [Link(0, 0, 1, 0), Link(1, 0, 2, 0), Link(2, 0, 1, 1)]
    wiring = Wiring([s, a, b], links, lambda dst, slot: (dst, slot) in {(1, 0), (2, 0)})
    history = run(Jacobi(), [s, a, b], links, 4, 0.25, wiring)
    assert history[-1][1][1] == pytest.approx(0.25 * (2.0 + 3.0 + 4.0 + 5.0), abs=1e-12)   # 3.5, not 2.25


@pytest.mark.parametrize("n, edges, groups", [
    (5, {(0, 1), (1, 2), (2, 1), (2, 3)}, [[0], [1, 2], [3], [4]]),   # 0 -> (1 <-> 2) -> 3, and 4 alone
    (3, {(0, 1), (0, 2), (2, 1)}, [[0], [2], [1]]),       # 2 -> 1 reaches a group already closed: no loop
    (4, {(0, 1), (1, 0), (2, 3), (3, 2), (1, 2)}, [[0, 1], [2, 3]]),
    (3, {(2, 0), (0, 2), (1, 1)}, [[0, 2], [1]]),          # an edge to itself is a group of one
])
def test_strongly_connected_groups_come_in_the_order_of_the_data(n, edges, groups):
    assert strongly_connected(n, edges) == groups


def test_time_is_counted_in_steps():
    # the k-th step starts at exactly start + k * h (an integer counter), never at an accumulated sum
    start, h, n = 0.3, 0.1, 1000
    steps, times = time_grid(start, start + n * h, h)
    assert steps == n and len(times) == n + 1
    assert np.array_equal(np.asarray(times), start + np.arange(n + 1) * h)
    x = Integrator("x")
    wiring = wire([x], [])
    Jacobi().initialize(wiring, times[0])
    for k in range(1, steps + 1):
        Jacobi().step(wiring, times[k - 1], times[k] - times[k - 1])
    assert [t for _, t, _ in x.calls] == [start + k * h for k in range(n)]
    assert times[n] == start + n * h


@pytest.mark.parametrize("start, stop, step, message", [
    (0.0, 1.0, 0.0, "the macro step must be positive"),
    (0.0, 1.0, -0.1, "the macro step must be positive"),
    (1.0, 0.5, 0.1, "must be after the start time"),
    (0.0, 1.05, 0.1, "not a whole number of steps"),
])
def test_bad_time_grid(start, stop, step, message):
    with pytest.raises(OrchestratorError, match=message):
        time_grid(start, stop, step)


class Scripted:
    """Outputs that follow a script, one value per read (the last one held), whatever the inputs; it counts
    its reads and sets. After a step it follows ``after_step`` instead."""

    feedthrough = True

    def __init__(self, name, script, inputs=("u",), after_step=None):
        self.name, self.script, self.after_step = name, list(script), after_step
        self.input_names, self.output_names = list(inputs), ["y"]
        self.in_values, self.out_values = np.zeros(len(inputs)), np.zeros(1)
        self.in_texts, self.out_texts = [], []
        self.gets = self.sets = 0

    def set_inputs(self):
        self.sets += 1

    def get_outputs(self):
        self.out_values[0] = self.script[min(self.gets, len(self.script) - 1)]
        self.gets += 1

    def do_step(self, t, h):
        if self.after_step is not None:
            self.script, self.gets = self.after_step, 0


def self_loop(slave, **settings):
    return Wiring([slave], [Link(0, 0, 0, 0)], lambda dst, slot: True, LoopSettings(**settings))


# A loop's input u at iteration n is the output read at iteration n - 1 (0 at the first): a loop has converged
# at iteration n when |u_n - u_n-1| <= tolerance (1 + |u_n|)
@pytest.mark.parametrize("script, tolerance, max_iterations, iterations", [
    ([1.0, 1.15], 0.1, 3, 3),     # |1.15 - 1| = 0.15 <= 0.1 * 2.15
    ([1.0, 1.25], 0.1, 4, 4),     # 0.25 > 0.1 * 2.25: one more, then no change
    ([1.0, 1.0], 0.0, 3, 3),      # no change at all meets a tolerance of 0
    ([0.0], 0.0, 2, 2),
])
def test_a_loop_converges_at_the_iteration_its_tolerance_says(script, tolerance, max_iterations, iterations):
    slave = Scripted("s", script)
    wiring = self_loop(slave, tolerance=tolerance, max_iterations=max_iterations)
    Jacobi().initialize(wiring, 0.0)
    assert (wiring.loop_solves, wiring.loop_iterations, wiring.loop_max_iterations) == (1, iterations, iterations)
    assert slave.gets == slave.sets == iterations   # a loop's inputs are set once per iteration, not again after
    Jacobi().step(wiring, 0.0, 0.5)   # the script held: the next solve needs 2 iterations
    assert (wiring.loop_solves, wiring.loop_iterations, wiring.loop_max_iterations) == (2, iterations + 2, iterations)


def test_a_loop_that_keeps_changing_is_read_as_often_as_allowed_and_names_the_change():
    # a.y -> b.u, b.y -> a.from_b (slot 1 of a; a.ext is fed from nowhere): the outputs go 0, 1, 2, ...
    a = Scripted("a", range(100), inputs=("ext", "from_b"))
    b = Scripted("b", range(100))
    wiring = Wiring([a, b], [Link(0, 0, 1, 0), Link(1, 0, 0, 1)], lambda dst, slot: True,
                    LoopSettings(tolerance=1e-10, max_iterations=5))
    with pytest.raises(LoopError, match=r"^the algebraic loop of a, b did not converge at t = 0 s: after 5 iterations "
                                        r"a\.from_b, b\.u still change by up to 1$"):
        Jacobi().initialize(wiring, 0.0)
    assert a.gets == b.gets == 5


def test_a_loop_diverging_in_a_step_is_named_with_the_time_it_reached():
    slave = Scripted("s", [1.0], after_step=range(1000))
    wiring = self_loop(slave, max_iterations=10)
    Jacobi().initialize(wiring, 0.25)
    with pytest.raises(LoopError, match=r"did not converge at t = 0\.5 s"):
        Jacobi().step(wiring, 0.25, 0.25)


def test_the_slaves_after_a_loop_are_read_at_the_same_point():
    loop, gain = Scripted("s", [2.0]), Gain("g", 3.0)
    wiring = Wiring([loop, gain], [Link(0, 0, 0, 0), Link(0, 0, 1, 0)], lambda dst, slot: True)
    Jacobi().initialize(wiring, 0.0)
    assert wiring.cycles == [[0]] and gain.out_values[0] == 6.0


def test_a_system_without_loops_solves_none():
    slaves, links = chain()
    wiring = wire(slaves, links)
    run(Jacobi(), slaves, links, 3, 1.0, wiring)
    assert wiring.cycles == [] and (wiring.loop_solves, wiring.loop_iterations, wiring.loop_max_iterations) == (0, 0, 0)


def test_a_link_through_a_mapping_table_maps_the_value():
    source, gain = Scripted("n", [2.0], inputs=()), Gain("g", 1.0)
    table = {1.0: 10.0, 2.0: 20.0}
    wiring = Wiring([source, gain], [Link(0, 0, 1, 0, mapping=table.__getitem__)], lambda dst, slot: True)
    Jacobi().initialize(wiring, 0.0)
    assert gain.in_values[0] == 20.0 and gain.out_values[0] == 20.0


# -- the time grid and the order of the FMUs, each rule by itself ---------------------------------------------

def test_the_time_grid_holds_start_plus_k_steps_computed_when_asked_for():
    n, grid = time_grid(1.0, 2.0, 0.25)
    assert n == 4 and len(grid) == 5 and grid[0] == 1.0 and grid[4] == 2.0 and grid[3] == 1.75
    values = np.asarray(grid)
    assert values.dtype == np.float64 and values.tolist() == [1.0, 1.25, 1.5, 1.75, 2.0]
    for beyond in (-1, 5):
        with pytest.raises(IndexError) as refused:
            grid[beyond]
        assert refused.value.args == (beyond,)
    assert np.asarray(time_grid(0, 2, 1)[1]).tolist() == [0.0, 1.0, 2.0]   # times are doubles, also from integers
    assert np.asarray(time_grid(0, 2, 1)[1]).dtype == np.float64
    assert time_grid(0.0, 1e-3, 1e-4)[0] == 10   # a stop that is 10 steps to rounding
    assert time_grid(0.0, 100.0, 1.0 + 1e-12)[0] == 100   # off by 1e-10 s: within 1e-9 of the stop time


@pytest.mark.parametrize("start, stop, step, message", [
    (0.0, 1.0, 0.0, "step 0: the macro step must be positive"),
    (1.0, 1.0, 0.1, "stop time 1 s: must be after the start time 1 s"),
    (2.0, 1.0, 0.1, "stop time 1 s: must be after the start time 2 s"),
    (0.0, 1.0, 0.3, "stop time 1 s is not a whole number of steps of 0.3 s from 0 s"),
    (0.0, 2.0, 1.0 + 1e-8, "stop time 2 s is not a whole number of steps of 1 s from 0 s"),
    (0.0, 1.0, 0.1 * (1 + 1.5e-9), "stop time 1 s is not a whole number of steps of 0.1 s from 0 s"),   # 1.5e-9 s
    (0.0, 1e9, 0.05, "stop time 1e+09 s at a step of 0.05 s would be 2e+10 steps (at most 1e+10)"),
])
def test_a_time_grid_that_cannot_be_is_refused_saying_why(start, stop, step, message):
    with pytest.raises(OrchestratorError) as refused:
        time_grid(start, stop, step)
    assert str(refused.value) == message


def test_a_grid_of_exactly_the_most_steps_is_taken():
    assert time_grid(0.0, 1e10, 1.0)[0] == 10**10


@pytest.mark.parametrize("edges, order", [
    ({(2, 0), (0, 1)}, [2, 0, 1]),
    ({(1, 0), (2, 0)}, [1, 2, 0]),            # ties by index
    ({(0, 1), (0, 1), (1, 1)}, [0, 1]),       # an edge to itself orders nothing
    (set(), [0, 1, 2]),
])
def test_the_fmus_are_ordered_sources_first_ties_by_index(edges, order):
    n = max(order) + 1
    assert topological_order(n, edges, [f"F{i}" for i in range(n)]) == order


def test_a_cycle_is_cut_at_its_lowest_index_or_named_as_an_algebraic_loop():
    edges = {(0, 1), (1, 2), (2, 1), (3, 0)}
    assert topological_order(4, edges, ["A", "B", "C", "D"], cycles_allowed=True) == [3, 0, 1, 2]
    with pytest.raises(OrchestratorError) as refused:
        topological_order(4, edges, ["A", "B", "C", "D"])
    assert str(refused.value) == "algebraic loop: the outputs of B, C depend on each other at once"
