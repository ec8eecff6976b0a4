"""Co-simulation algorithms: how instances exchange values and step at a fixed macro step.

The algorithms work on any object with the :class:`Slave` interface (FMU instances
in a run, fakes in the tests). Each slave keeps its connected inputs in
``in_values`` and the outputs it is read for in ``out_values`` (float arrays, one
slot per variable); a :class:`Link` copies one output slot into one input slot,
``factor * value + offset`` (SSP LinearTransformation).

- :class:`Jacobi` (default): at each communication point the outputs are read in the
  order of the direct-feedthrough graph, so that every input of that point comes
  from outputs of the same point, then all slaves step from t_k to t_k+1 together.
- :class:`DelayedJacobi`: all slaves step together, then every output is read once
  and copied to the inputs; an output with direct feedthrough is then the one
  computed before its inputs changed, one step late. This is what libcosim's
  fixed-step algorithm does, kept for comparing with it.
- :class:`GaussSeidel`: the slaves step one after the other in the order of the
  connection graph (cycles cut where the graph is entered), each taking the newest
  outputs of the ones before it.

Time is t_k = t_0 + k * T0 from an integer step counter, never accumulated.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from . import OrchestratorError

__all__ = ["Slave", "Link", "Wiring", "Jacobi", "DelayedJacobi", "GaussSeidel", "ALGORITHMS", "time_grid",
           "topological_order"]


class Slave(Protocol):
    name: str
    input_names: Sequence[str]      # one per slot of in_values
    output_names: Sequence[str]     # one per slot of out_values
    in_values: np.ndarray
    out_values: np.ndarray
    feedthrough: bool               # whether any output reacts at once to a connected input

    def set_inputs(self) -> None: ...          # send in_values
    def get_outputs(self) -> None: ...         # fill out_values
    def do_step(self, t: float, h: float) -> None: ...


@dataclass(frozen=True)
class Link:
    src: int          # index of the source slave
    src_slot: int
    dst: int
    dst_slot: int
    factor: float = 1.0
    offset: float = 0.0


def time_grid(start: float, stop: float, step: float) -> tuple[int, np.ndarray]:
    """Number of steps and the communication points t_k = start + k * step."""
    if not step > 0.0:
        raise OrchestratorError(f"step {step:g}: the macro step must be positive")
    if not stop > start:
        raise OrchestratorError(f"stop time {stop:g} s: must be after the start time {start:g} s")
    n = int(round((stop - start) / step))
    if abs(start + n * step - stop) > 1e-9 * max(1.0, abs(stop)):
        raise OrchestratorError(f"stop time {stop:g} s is not a whole number of steps of {step:g} s from {start:g} s")
    return n, start + np.arange(n + 1) * step


class Wiring:
    """The links of a system grouped by destination, with the orders the algorithms need.

    Parameters
    ----------
    slaves : sequence of Slave
    links : sequence of Link
    depends : callable (dst, dst_slot) -> bool
        Whether some output of slave ``dst`` reacts at once to its input ``dst_slot``.
    """

    def __init__(self, slaves, links, depends):
        self.slaves = list(slaves)
        n = len(self.slaves)
        self.links = list(links)
        self._into: list[list[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]] = [[] for _ in range(n)]
        groups: dict[tuple[int, int], list[Link]] = {}
        for link in self.links:
            groups.setdefault((link.dst, link.src), []).append(link)
        for (dst, src), group in groups.items():
            self._into[dst].append((src, np.array([g.src_slot for g in group]), np.array([g.dst_slot for g in group]),
                                    np.array([g.factor for g in group]), np.array([g.offset for g in group])))
        feed_edges = {(l.src, l.dst) for l in self.links if depends(l.dst, l.dst_slot)}
        self.feedthrough_order = topological_order(n, feed_edges, [s.name for s in self.slaves])
        position = {s: i for i, s in enumerate(self.feedthrough_order)}
        # set before reading outputs: slaves whose outputs react to their inputs
        self.set_early = [any(depends(i, l.dst_slot) for l in self.links if l.dst == i) for i in range(n)]
        # set (again) after all outputs are read: the others, and those fed by a later slave
        self.set_late = [not self.set_early[i] or any(position[l.src] > position[i] for l in self.links if l.dst == i)
                         for i in range(n)]
        self.connection_order = topological_order(n, {(l.src, l.dst) for l in self.links},
                                                  [s.name for s in self.slaves], cycles_allowed=True)

    def pull_inputs(self, dst: int) -> None:
        """Copy the connected outputs into ``in_values`` of slave ``dst``."""
        values = self.slaves[dst].in_values
        for src, src_slots, dst_slots, factor, offset in self._into[dst]:
            values[dst_slots] = self.slaves[src].out_values[src_slots] * factor + offset

    def exchange(self) -> None:
        """Make every input consistent with the outputs of this communication point."""
        for i in self.feedthrough_order:
            slave = self.slaves[i]
            if self.set_early[i]:
                self.pull_inputs(i)
                slave.set_inputs()
            slave.get_outputs()
        for i, slave in enumerate(self.slaves):
            if self.set_late[i]:
                self.pull_inputs(i)
                slave.set_inputs()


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


class Jacobi:
    """All slaves step together; inputs come from the outputs of the same communication point."""

    name = "jacobi"

    def initialize(self, wiring: Wiring) -> None:
        wiring.exchange()

    def step(self, wiring: Wiring, t: float, h: float) -> None:
        for slave in wiring.slaves:
            slave.do_step(t, h)
        wiring.exchange()


class DelayedJacobi(Jacobi):
    """All slaves step together; outputs are read once after the step (libcosim's way)."""

    name = "jacobi-delayed"

    def step(self, wiring: Wiring, t: float, h: float) -> None:
        for slave in wiring.slaves:
            slave.do_step(t, h)
        for slave in wiring.slaves:
            slave.get_outputs()
        for i, slave in enumerate(wiring.slaves):
            wiring.pull_inputs(i)
            slave.set_inputs()


class GaussSeidel(Jacobi):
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
