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
        self._raw: np.ndarray | None = None   # the numbers recorded, one row per communication point
        self._rows = 0
        self.file: ResultFile | None = None
        self.written: Path | None = None   # the file the run's rows are in, once it finished

    def wants(self, execution) -> list[str]:
        """The variables recorded, each once, in the order first named."""
        return list(dict.fromkeys(self.variables)) if self.variables is not None else execution.output_variables()

    def prepare(self, execution) -> None:
        names = self.wants(execution)
        count = (execution.n_steps + 1) * (len(names) + 1)
        if count > MAX_RECORDED_VALUES:
            raise OrchestratorError(f"recording {len(names)} variables over {execution.n_steps} steps would keep "
                                    f"{count:.3g} values in memory (at most {MAX_RECORDED_VALUES:.3g}); record fewer "
                                    f"variables, or run a shorter or coarser experiment")
        self._raw = None
        if self.csv_path is not None:
            self.file = ResultFile(self.csv_path, ["time", *names])

    def started(self, execution, times) -> None:
        self._names = self.wants(execution)
        self._kinds = [RESULT_DTYPES.get(execution.variable_type(name), "f8") for name in self._names]
        sources = [execution.value_source(name) for name in self._names]
        self._times = np.asarray(times)
        # numbers: one gather from the execution's store per step; Strings one by one
        self._numbers = [j for j, (position, _, _) in enumerate(sources) if position is not None]
        self._positions = np.array([sources[j][0] for j in self._numbers], dtype=np.intp)
        self._scales = [sources[j][2] for j in self._numbers]
        self._store = execution.values
        self._raw = np.zeros((len(times), len(self._numbers)))
        self._text_sources = [(j, texts) for j, (position, texts, _) in enumerate(sources) if position is None]
        self._texts = [[""] * len(times) for _ in self._text_sources]

    def observed(self, k: int, t: float) -> None:
        self._raw[k] = self._store[self._positions]
        for column, (_, (container, slot)) in zip(self._texts, self._text_sources):
            column[k] = container[slot]
        self._rows = k + 1
        if self.file is not None and self.file.due():
            self._write_rows()

    def _columns(self, first: int, last: int) -> list:
        """Rows first..last-1 as columns in the order of the names (time first), typed and scaled."""
        columns = [None] * len(self._names)
        for i, (j, scale) in enumerate(zip(self._numbers, self._scales)):
            values = self._raw[first:last, i]
            if scale is not None:
                values = scale.factor * values + scale.offset
            kind = self._kinds[j]
            columns[j] = values != 0.0 if kind == "?" else (np.rint(values).astype(kind) if kind == "i8" else values)
        for (j, _), texts in zip(self._text_sources, self._texts):
            columns[j] = np.array(texts[first:last], dtype=object)
        return [self._times[first:last], *columns]

    def _write_rows(self) -> None:
        handed = self.file.handed   # the file's count, not ours: right also after an interruption midway
        if handed < self._rows:
            self.file.write_columns(self._columns(handed, self._rows))

    def finished(self, k_last: int, error) -> None:
        if self._raw is None:   # never started
            if self.file is not None:
                self.written = self.file.abandon()
            return
        columns = self._columns(0, self._rows)
        self.result = np.zeros(self._rows, dtype=[("time", "f8")] + list(zip(self._names, self._kinds)))
        for name, column in zip(["time", *self._names], columns):
            self.result[name] = column
        if self.file is None:
            return
        if error is None:   # a full disk raises here; the partial file keeps the rows written until then
            self._write_rows()
            self.written = self.file.complete()
            return
        try:
            self._write_rows()
        except Exception:
            pass
        self.written = self.file.abandon()
