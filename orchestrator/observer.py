"""Observers: they see every communication point of an execution; recording is one.

An observer says which variables it reads (``wants(execution)``, so that they are
fetched every step), is told ``prepare(execution)`` before anything is instantiated (to
refuse what it cannot do, before the run), then gets ``started(execution, times)``,
``observed(k, t)`` after the values of communication point k are exchanged, and
``finished(k_last, error)``, always called once it has started, also when the run fails
or is interrupted (``error`` is then the exception).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import OrchestratorError
from .results import RESULT_DTYPES, ResultFile

__all__ = ["Observer", "Recorder", "MAX_RECORDED_VALUES"]

MAX_RECORDED_VALUES = 200_000_000
"""Values a Recorder keeps in memory at most (1.6 GB of doubles): a longer run records fewer variables."""


class Observer:
    """Base class: an observer that does nothing."""

    def wants(self, execution) -> list[str]:
        return []

    def prepare(self, execution) -> None:
        pass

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
        Written as the run goes (:class:`~orchestrator.results.ResultFile`): ``<name>.csv``
        when the run ends normally, ``<name>.partial.csv`` with the rows up to then when
        it fails or is interrupted.
    """

    def __init__(self, variables: list[str] | None = None, csv_path: str | Path | None = None):
        self.variables = variables
        self.csv_path = Path(csv_path) if csv_path else None
        self.result: np.ndarray | None = None
        self._sources: list = []
        self._rows = 0
        self.file: ResultFile | None = None
        self.written: Path | None = None   # the file the run's rows are in, once it finished

    def wants(self, execution) -> list[str]:
        return list(self.variables) if self.variables is not None else execution.output_variables()

    def prepare(self, execution) -> None:
        names = self.wants(execution)
        count = (execution.n_steps + 1) * (len(names) + 1)
        if count > MAX_RECORDED_VALUES:
            raise OrchestratorError(f"recording {len(names)} variables over {execution.n_steps} steps would keep "
                                    f"{count:.3g} values in memory (at most {MAX_RECORDED_VALUES:.3g}); record fewer "
                                    f"variables, or run a shorter or coarser experiment")
        if self.csv_path is not None:
            self.file = ResultFile(self.csv_path, ["time", *names])

    def started(self, execution, times) -> None:
        names = self.wants(execution)
        self._sources = [execution.value_source(name) for name in names]
        kinds = [execution.variable_type(name) for name in names]
        self.result = np.zeros(len(times), dtype=[("time", "f8")] + [(n, RESULT_DTYPES.get(k, "f8"))
                                                                     for n, k in zip(names, kinds)])
        self.result["time"] = np.asarray(times)
        self._columns = [self.result[n] for n in names]

    def observed(self, k: int, t: float) -> None:
        for column, (container, slot, scale) in zip(self._columns, self._sources):
            column[k] = container[slot] if scale is None else scale(container[slot])
        self._rows = k + 1
        if self.file is not None:
            self.file.write(self.result[k].tolist())

    def finished(self, k_last: int, error) -> None:
        if self.result is not None:
            self.result = self.result[: self._rows]
        if self.file is not None:
            self.written = self.file.complete() if error is None else self.file.abandon()
