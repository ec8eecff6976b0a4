"""Co-simulation algorithms: how instances exchange values and step at a fixed macro step.

The algorithms work on any object with the :class:`Slave` interface (FMU instances in a
run, fakes in the tests). Each slave keeps its connected inputs in ``in_values`` and the
outputs it is read for in ``out_values`` (float arrays: Reals, Integers, Booleans and
enumerations, one slot per variable), and String values in ``in_texts`` and
``out_texts``; a :class:`Link` copies one output slot into one input slot,
``factor * value + offset`` (unit conversion and SSP LinearTransformation), or through a
mapping table.

- :class:`Jacobi` (default): at each communication point the outputs are read in the
  order of the direct-feedthrough graph, so that every input of that point comes from
  outputs of the same point, then all slaves step from t_k to t_k+1 together. Slaves
  whose outputs depend on each other at once (an algebraic loop) are solved by
  fixed-point iteration of set and get before the step, until the loop's inputs change
  by less than the tolerance; a loop that does not converge fails naming its variables
  and the time.
- :class:`DelayedJacobi`: all slaves step together, then every output is read once and
  copied to the inputs; an output with direct feedthrough is then the one computed before
  its inputs changed, one step late. This is what libcosim's fixed-step algorithm does.
  It runs any cycle.
- :class:`GaussSeidel`: the slaves step one after the other in the order of the
  connection graph (cycles cut where the graph is entered), each taking the newest
  outputs of the ones before it. It runs any cycle.

Time is t_k = t_0 + k * T0 from an integer step counter, never accumulated.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol, Sequence

import numpy as np

from . import OrchestratorError

__all__ = ["Slave", "Link", "Wiring", "LoopSettings", "LoopError", "Jacobi", "DelayedJacobi", "GaussSeidel",
           "ALGORITHMS", "time_grid", "topological_order", "strongly_connected"]


class Slave(Protocol):
    name: str
    input_names: Sequence[str]      # one per slot of in_values
    output_names: Sequence[str]     # one per slot of out_values
    in_values: np.ndarray
    out_values: np.ndarray
    in_texts: list                  # String inputs and outputs, one per slot
    out_texts: list

    def set_inputs(self) -> None: ...          # send in_values and in_texts
    def get_outputs(self) -> None: ...         # fill out_values and out_texts
    def do_step(self, t: float, h: float) -> None: ...


@dataclass(frozen=True)
class Link:
    src: int          # index of the source slave
    src_slot: int
    dst: int
    dst_slot: int
    factor: float = 1.0
    offset: float = 0.0
    text: bool = False                         # a String link: slots of out_texts and in_texts
    mapping: Callable | None = None            # a table for Integer, Boolean and enumeration values


@dataclass(frozen=True)
class LoopSettings:
    """How algebraic loops are solved: until every input of the loop changes by at most
    ``tolerance * (1 + |value|)`` from one iteration to the next, at most ``max_iterations``."""

    tolerance: float = 1e-10
    max_iterations: int = 100


class LoopError(OrchestratorError):
    """An algebraic loop did not converge."""


MAX_STEPS = 10**10
"""Macro steps of one run at most (a stop time beyond is a typo more often than not)."""


class TimeGrid:
    """The communication points t_k = start + k * step, k = 0..n, computed when asked for (not stored)."""

    def __init__(self, start: float, step: float, n: int):
        self.start, self.step, self.n = start, step, n

    def __len__(self) -> int:
        return self.n + 1

    def __getitem__(self, k: int) -> float:
        if not 0 <= k <= self.n:
            raise IndexError(k)
        return self.start + k * self.step

    def __array__(self, dtype=None, copy=None):
        return self.start + np.arange(self.n + 1, dtype=float) * self.step


def time_grid(start: float, stop: float, step: float) -> tuple[int, TimeGrid]:
    """Number of steps and the communication points t_k = start + k * step."""
    if not step > 0.0:
        raise OrchestratorError(f"step {step:g}: the macro step must be positive")
    if not stop > start:
        raise OrchestratorError(f"stop time {stop:g} s: must be after the start time {start:g} s")
    n = int(round((stop - start) / step))
    if n > MAX_STEPS:
        raise OrchestratorError(f"stop time {stop:g} s at a step of {step:g} s would be {n:.3g} steps (at most "
                                f"{MAX_STEPS:.0e})")
    if abs(start + n * step - stop) > 1e-9 * max(1.0, abs(stop)):
        raise OrchestratorError(f"stop time {stop:g} s is not a whole number of steps of {step:g} s from {start:g} s")
    return n, TimeGrid(start, step, n)


def strongly_connected(n: int, edges: set[tuple[int, int]]) -> list[list[int]]:
    """The strongly connected components of 0..n-1, each sorted, in topological order (sources first)."""
    successors: list[list[int]] = [[] for _ in range(n)]
    for a, b in sorted(edges):
        successors[a].append(b)
    index, low, on_stack, stack, components = {}, {}, set(), [], []
    counter = [0]

    def visit(v: int) -> None:  # Tarjan's algorithm; the recursion is as deep as the longest chain of FMUs
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in successors[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            components.append(sorted(component))

    for v in range(n):
        if v not in index:
            visit(v)
    # Tarjan yields sinks first; order the condensation by Kahn, ties by lowest member
    position = {v: k for k, comp in enumerate(components) for v in comp}
    condensed = {(position[a], position[b]) for a, b in edges if position[a] != position[b]}
    order = topological_order(len(components), condensed, [str(c) for c in components])
    return [components[k] for k in order]


def topological_order(n: int, edges: set[tuple[int, int]], names: list[str], cycles_allowed: bool = False) -> list[int]:
    """Kahn's order of 0..n-1 by the edges (a, b): a before b, ties by index.

    A cycle is cut at its lowest index, or, without ``cycles_allowed``, is an error naming
    the ``names`` of the nodes left.
    """
    indegree = [0] * n
    successors: list[list[int]] = [[] for _ in range(n)]
    for a, b in sorted(edges):
        if a != b:
            successors[a].append(b)
            indegree[b] += 1
    order, done = [], [False] * n
    while len(order) < n:
        ready = [i for i in range(n) if not done[i] and indegree[i] == 0]
        if not ready:
            if not cycles_allowed:
                loop = [names[i] for i in range(n) if not done[i]]
                raise OrchestratorError(f"algebraic loop: the outputs of {', '.join(loop)} depend on each other at once")
            ready = [min(i for i in range(n) if not done[i])]
        i = ready[0]
        done[i] = True
        order.append(i)
        for j in successors[i]:
            indegree[j] -= 1
    return order


def _slots(slots) -> slice | np.ndarray:
    """Slots as a slice where they are consecutive (cheaper to copy through), else an index array."""
    slots = list(slots)
    if slots == list(range(slots[0], slots[0] + len(slots))):
        return slice(slots[0], slots[0] + len(slots))
    return np.array(slots)


class Wiring:
    """The links of a system grouped by destination, with the orders the algorithms need.

    Parameters
    ----------
    slaves : sequence of Slave
    links : sequence of Link
    depends : callable (dst, dst_slot) -> bool
        Whether some output of slave ``dst`` reacts at once to its numeric input ``dst_slot``
        (String inputs are taken to).
    loops : LoopSettings
    """

    def __init__(self, slaves, links, depends, loops: LoopSettings = LoopSettings()):
        self.slaves = list(slaves)
        n = len(self.slaves)
        self.links = list(links)
        self.loops = loops
        self._into: list[list] = [[] for _ in range(n)]
        self._slow: list[list[Link]] = [[] for _ in range(n)]   # String links and mapped values
        groups: dict[tuple[int, int], list[Link]] = {}
        for link in self.links:
            if link.text or link.mapping is not None:
                self._slow[link.dst].append(link)
            else:
                groups.setdefault((link.dst, link.src), []).append(link)
        for (dst, src), group in groups.items():
            identity = all(g.factor == 1.0 and g.offset == 0.0 for g in group)
            self._into[dst].append((src, _slots(g.src_slot for g in group), _slots(g.dst_slot for g in group),
                                    None if identity else np.array([g.factor for g in group]),
                                    None if identity else np.array([g.offset for g in group])))
        feeds = {(l.src, l.dst) for l in self.links if l.text or depends(l.dst, l.dst_slot)}
        self.groups = strongly_connected(n, feeds)   # evaluation order of Jacobi: single slaves and loops
        self.cycles = [g for g in self.groups if len(g) > 1 or (g[0], g[0]) in feeds]
        position = {s: k for k, g in enumerate(self.groups) for s in g}
        fed_at_once = {l.dst for l in self.links if l.text or depends(l.dst, l.dst_slot)}
        # set before reading outputs: slaves whose outputs react to their inputs
        self.set_early = [i in fed_at_once for i in range(n)]
        # set (again) after all outputs are read: the others, and those fed by a later slave
        self.set_late = [not self.set_early[i] or any(position[l.src] > position[i] for l in self.links if l.dst == i)
                         for i in range(n)]
        self.connection_order = topological_order(n, {(l.src, l.dst) for l in self.links},
                                                  [s.name for s in self.slaves], cycles_allowed=True)
        self.loop_solves = 0           # how often a loop was solved, and the iterations it took
        self.loop_iterations = 0
        self.loop_max_iterations = 0

    def pull_inputs(self, dst: int) -> None:
        """Copy the connected outputs into ``in_values`` and ``in_texts`` of slave ``dst``."""
        values = self.slaves[dst].in_values
        for src, src_slots, dst_slots, factor, offset in self._into[dst]:
            if factor is None:
                values[dst_slots] = self.slaves[src].out_values[src_slots]
            else:
                values[dst_slots] = self.slaves[src].out_values[src_slots] * factor + offset
        for link in self._slow[dst]:
            source = self.slaves[link.src]
            if link.text:
                self.slaves[dst].in_texts[link.dst_slot] = source.out_texts[link.src_slot]
            else:
                values[link.dst_slot] = link.mapping(source.out_values[link.src_slot])

    def _loop_inputs(self, group: list[int]) -> np.ndarray:
        inside = set(group)
        return np.concatenate([self.slaves[i].in_values[[l.dst_slot for l in self.links if l.dst == i and
                                                         l.src in inside and not l.text]] for i in group])

    def _solve_loop(self, group: list[int], t: float) -> None:
        previous, change = None, np.inf
        for iteration in range(1, self.loops.max_iterations + 1):
            for i in group:
                self.pull_inputs(i)
                self.slaves[i].set_inputs()
                self.slaves[i].get_outputs()
            values = self._loop_inputs(group)
            if not np.all(np.isfinite(values)):
                return  # nothing to converge to; the run reports the output that became NaN or infinite
            if previous is not None:
                change = np.abs(values - previous)
                if np.all(change <= self.loops.tolerance * (1.0 + np.abs(values))):
                    self.loop_solves += 1
                    self.loop_iterations += iteration
                    self.loop_max_iterations = max(self.loop_max_iterations, iteration)
                    return
            previous = values
        names = [f"{self.slaves[i].name}.{self.slaves[i].input_names[l.dst_slot]}" for i in group
                 for l in self.links if l.dst == i and l.src in group and not l.text]
        change = float(np.max(change))
        raise LoopError(f"the algebraic loop of {', '.join(self.slaves[i].name for i in group)} did not converge at "
                        f"t = {t:g} s: after {self.loops.max_iterations} iterations {', '.join(names)} still change "
                        f"by up to {change:.3g}")

    def exchange(self, t: float) -> None:
        """Make every input consistent with the outputs of this communication point."""
        for group in self.groups:
            if group in self.cycles:
                self._solve_loop(group, t)
                continue
            i = group[0]
            slave = self.slaves[i]
            if self.set_early[i]:
                self.pull_inputs(i)
                slave.set_inputs()
            slave.get_outputs()
        for i, slave in enumerate(self.slaves):
            if self.set_late[i]:
                self.pull_inputs(i)
                slave.set_inputs()


class Jacobi:
    """All slaves step together; inputs come from the outputs of the same communication point."""

    name = "jacobi"

    def initialize(self, wiring: Wiring, t: float) -> None:
        wiring.exchange(t)

    def step(self, wiring: Wiring, t: float, h: float) -> None:
        for slave in wiring.slaves:
            slave.do_step(t, h)
        wiring.exchange(t + h)


class DelayedJacobi(Jacobi):
    """All slaves step together; outputs are read once after the step (libcosim's way)."""

    name = "jacobi-delayed"

    def initialize(self, wiring: Wiring, t: float) -> None:
        try:  # consistent start values where the loops converge; the delay breaks those that do not
            wiring.exchange(t)
        except LoopError:
            self._read_then_set(wiring)

    def step(self, wiring: Wiring, t: float, h: float) -> None:
        for slave in wiring.slaves:
            slave.do_step(t, h)
        self._read_then_set(wiring)

    @staticmethod
    def _read_then_set(wiring: Wiring) -> None:
        for slave in wiring.slaves:
            slave.get_outputs()
        for i, slave in enumerate(wiring.slaves):
            wiring.pull_inputs(i)
            slave.set_inputs()


class GaussSeidel(DelayedJacobi):
    """Slaves step one after another in the order of the connection graph."""

    name = "gauss-seidel"

    def step(self, wiring: Wiring, t: float, h: float) -> None:
        for i in wiring.connection_order:
            wiring.pull_inputs(i)
            slave = wiring.slaves[i]
            slave.set_inputs()
            slave.do_step(t, h)
            slave.get_outputs()


ALGORITHMS = {"jacobi": Jacobi, "jacobi-delayed": DelayedJacobi, "gauss-seidel": GaussSeidel}
