"""Observers: they see every communication point of an execution; recording is one.

An observer says which variables it reads (``wants(execution)``, so that they are
fetched every step), then gets ``started(execution, times)``, ``observed(k, t)`` after
the values of communication point k are exchanged, and ``finished(k_last, error)``,
always called once it has started, also when the run fails (``error`` is then the
exception).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .results import RESULT_DTYPES, write_csv

__all__ = ["Observer", "Recorder"]


class Observer:
    """Base class: an observer that does nothing."""

    def wants(self, execution) -> list[str]:
        return []

    def started(self, execution, times: np.ndarray) -> None:
        pass

    def observed(self, k: int, t: float) -> None:
        pass

    def finished(self, k_last: int, error: Exception | None) -> None:
        pass


class Recorder(Observer):
    """Records variables into a numpy structured array, and a CSV file when given a path.

    Parameters
    ----------
    variables : list of str, optional
        ``Component.variable`` names; by default every output of every component.
    csv_path : path, optional
        Written when the run ends, also when it fails (rows up to the last good step).
    """

    def __init__(self, variables: list[str] | None = None, csv_path: str | Path | None = None):
        self.variables = variables
        self.csv_path = Path(csv_path) if csv_path else None
        self.result: np.ndarray | None = None
        self._sources: list = []
        self._rows = 0

    def wants(self, execution) -> list[str]:
        return list(self.variables) if self.variables is not None else execution.output_variables()

    def started(self, execution, times) -> None:
        names = self.wants(execution)
        self._sources = [execution.value_source(name) for name in names]
        kinds = [execution.variable_type(name) for name in names]
        self.result = np.zeros(len(times), dtype=[("time", "f8")] + [(n, RESULT_DTYPES.get(k, "f8"))
                                                                     for n, k in zip(names, kinds)])
        self.result["time"] = times
        self._columns = [self.result[n] for n in names]

    def observed(self, k: int, t: float) -> None:
        for column, (container, slot, scale) in zip(self._columns, self._sources):
            column[k] = container[slot] if scale is None else scale(container[slot])
        self._rows = k + 1

    def finished(self, k_last: int, error) -> None:
        self.result = self.result[: self._rows]
        if self.csv_path is not None:
            write_csv(self.csv_path, self.result)
