"""Results as numpy structured arrays, and CSV files in the FMI cross-check layout.

The CSV layout (FMI cross-check rules): comma separated, ``time`` first, header
names double-quoted exactly as in the model description, Booleans as 0/1, no
unit row. Reals are written with 17 significant digits, so a file reads back to
the same doubles; Strings are written double-quoted (CSV quoting).

:func:`read_csv` reads such files, and those of other tools: Booleans also as
true/false, String columns (a column that is not all numbers) as text.

:class:`ResultFile` writes such a file as a run goes: rows go to ``<name>.partial.csv``,
flushed at least every second of wall time, and only a run that ends normally renames it
to ``<name>.csv`` (atomically). So a file named ``<name>.csv`` always holds a complete
run; a ``.partial.csv`` holds the rows of a run that failed, was interrupted or killed,
up to its last flush; and a run's first row removes the complete file of an earlier one, so
that it cannot look current, while a run refused before it has a row (bad input, found at
initialization) leaves it: nothing computed is lost.
"""
from __future__ import annotations

import csv
import os
import time
from pathlib import Path

import numpy as np

from .values import EXACT_INTEGER

__all__ = ["write_csv", "read_csv", "read_options", "write_options", "RESULT_DTYPES", "ResultFile", "partial_path",
           "not_a_number"]

RESULT_DTYPES = {"Boolean": "?", "Integer": "i8", "Enumeration": "i8", "String": "O"}
"""numpy dtype of a recorded column by FMI type (Reals and the rest: float64)."""


def _format(value) -> str:
    if isinstance(value, np.ndarray):   # an array variable: its elements, separated by spaces
        return " ".join(_format(v) for v in value.ravel().tolist())
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, str):
        return '"' + value.replace('"', '""') + '"'
    return repr(float(value))


def _formatted_column(column) -> list[str]:
    """The cells of one column as :func:`_format` writes them, a whole column at a time."""
    if isinstance(column, np.ndarray) and column.dtype.kind in "biu":
        return list(map(str, column.astype(np.int64).tolist()))
    if isinstance(column, np.ndarray) and column.dtype.kind == "f":
        return list(map(repr, column.tolist()))
    return [_format(v) for v in column]


def write_csv(path: str | os.PathLike, result: np.ndarray, columns: list[str] | None = None) -> Path:
    """Write a structured array (first column ``time``) as a cross-check CSV file."""
    names = list(result.dtype.names) if columns is None else ["time"] + [c for c in columns if c != "time"]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as f:
        f.write(",".join(f'"{n}"' for n in names) + "\n")
        for row in result:
            f.write(",".join(_format(row[n]) for n in names) + "\n")
    return path


def partial_path(path: str | os.PathLike) -> Path:
    """Where a result file is written until its run is complete: ``<name>.partial.csv``."""
    path = Path(path)
    return path.with_name((path.name[:-4] if path.name.endswith(".csv") else path.name) + ".partial.csv")


class ResultFile:
    """A cross-check CSV file written as a run goes; see the module docstring.

    Raises
    ------
    RunFailed
        From :meth:`write` or :meth:`complete`, naming the file, when it cannot be written
        (a full disk): the rows written until then stay in the partial file.
    OrchestratorError
        When the file cannot be created (a folder that is a file, no permission).
    """

    def __init__(self, path: str | os.PathLike, names: list[str], flush_seconds: float = 1.0):
        from . import OrchestratorError

        self.path = Path(path)
        self.partial = partial_path(self.path)
        self.names = list(names)
        self.rows = 0
        self._pending: list[str] = []
        self._pending_written = 0   # of the rows kept, those already written (while a flush goes)
        self._flush_seconds = flush_seconds
        self._earlier_removed = False   # an earlier run's complete file goes with the first row
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.partial, "wb", buffering=0)   # unbuffered: what failed is known to the byte
            self._write_all((",".join(f'"{n}"' for n in self.names) + "\n").encode())
        except OSError as e:
            raise OrchestratorError(f"{self.partial}: cannot be written ({e.strerror})") from None
        self._whole = self._file.tell()   # the file up to here holds whole rows
        self._last_flush = time.monotonic()

    @property
    def handed(self) -> int:
        """Rows handed to the file so far: written, or kept to be written. A writer that hands the rows
        from here on hands each row once, also when an interruption (Ctrl-C, SIGTERM) came midway."""
        return self.rows + len(self._pending) - self._pending_written

    def write(self, row) -> None:
        """Append one row (values in the order of the names)."""
        if not self._earlier_removed:
            self._remove_earlier()
        self._pending.append(",".join(_format(v) for v in row) + "\n")
        if self.due():
            self.flush()

    def write_columns(self, columns: list) -> None:
        """Append rows given as columns (numpy arrays of one dtype, or lists of strings) and flush."""
        if not self._earlier_removed:
            self._remove_earlier()
        cells = [_formatted_column(c) for c in columns]
        self._pending.extend([",".join(row) + "\n" for row in zip(*cells)])   # one step: all the rows or none
        self.flush()

    def _remove_earlier(self) -> None:
        """The run has its first row: an earlier run's result must not look like this one's."""
        from . import RunFailed

        try:
            self.path.unlink(missing_ok=True)
        except OSError as e:
            raise RunFailed(f"{self.path}: the earlier result cannot be removed ({e.strerror})") from None
        self._earlier_removed = True

    def due(self) -> bool:
        """Whether the rows kept should be written now (a second of wall time since the last flush)."""
        return time.monotonic() - self._last_flush >= self._flush_seconds

    def flush(self) -> None:
        """Write the rows kept so far, in chunks, so that a full disk costs at most the last chunk.

        The rows written and the rows kept change together once a chunk is on disk; an
        interruption midway through a chunk takes the file back to its whole rows and keeps
        the chunk, so that :meth:`abandon` writes it, once."""
        from . import RunFailed

        if self._file.closed:
            return
        while self._pending_written < len(self._pending):
            first = self._pending_written
            chunk = self._pending[first:first + 256]
            try:
                done, rows = first + len(chunk), self.rows + len(chunk)
                self._write_all("".join(chunk).encode())
                whole = self._file.tell()
                self._pending_written, self.rows, self._whole = done, rows, whole   # together, no call in between
            except OSError as e:
                self._back_to_whole()   # no half row at the end (shrinking needs no space)
                self._pending, self._pending_written = [], 0
                try:
                    self._file.close()
                except OSError:
                    pass
                raise RunFailed(f"{self.partial}: {e.strerror} after {self.rows} rows; those are kept") from None
            except BaseException:
                self._back_to_whole()
                raise
        self._pending, self._pending_written = [], 0
        self._last_flush = time.monotonic()

    def _back_to_whole(self) -> None:
        try:
            os.ftruncate(self._file.fileno(), self._whole)
            self._file.seek(self._whole)
        except OSError:
            pass

    def _write_all(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            view = view[self._file.write(view):]

    def complete(self) -> Path:
        """The run ended normally: the file gets its final name; returns it."""
        self.flush()
        self._file.close()
        os.replace(self.partial, self.path)
        return self.path

    def abandon(self) -> Path:
        """The run did not end normally: what was written stays in the partial file; returns it."""
        try:
            self.flush()
        except Exception:  # the disk may be full: keep what is there
            pass
        finally:
            self._file.close()
        return self.partial


_BOOLEANS = {"true": 1.0, "false": 0.0}


def _number(text: str) -> float:
    low = text.strip().lower()
    return _BOOLEANS[low] if low in _BOOLEANS else float(text)


def read_csv(path: str | os.PathLike) -> np.ndarray:
    """Read a cross-check CSV file into a structured array: float64 columns, and object columns of text
    where a column holds something else than numbers and Booleans.

    Raises
    ------
    ValueError
        Naming the file and line, when it is not such a file.
    """
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: {getattr(e, 'strerror', None) or e}") from None
    except csv.Error as e:
        raise ValueError(f"{path}: not a CSV file ({e})") from None
    if not rows or not rows[0]:
        raise ValueError(f"{path}: empty file, expected a header line")
    names = [n.strip() for n in rows[0]]
    if names[0] != "time":
        raise ValueError(f"{path}: the first column must be 'time', not '{names[0]}'")
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: a column name is given twice")
    if not all(names):
        raise ValueError(f"{path}: column {names.index('') + 1} of the header has no name")
    body = rows[1:]
    for i, row in enumerate(body, start=2):
        if len(row) != len(names):
            raise ValueError(f"{path}, line {i}: {len(row)} values for {len(names)} columns")
    numeric = []
    for j in range(len(names)):
        try:
            numeric.append([_number(row[j]) for row in body])
        except ValueError:
            if j == 0:
                line = next(i for i, row in enumerate(body, start=2) if not _is_number(row[0]))
                raise ValueError(f"{path}, line {line}: time '{body[line - 2][0]}' is not a number") from None
            numeric.append(None)
    data = np.empty(len(body), dtype=[(n, "f8" if values is not None else "O") for n, values in zip(names, numeric)])
    for j, name in enumerate(names):
        data[name] = numeric[j] if numeric[j] is not None else [row[j] for row in body]
    if not np.all(np.isfinite(data["time"])) or np.any(np.diff(data["time"]) < 0.0):
        raise ValueError(f"{path}: time must be finite and must not decrease")
    return data


def _is_number(text: str) -> bool:
    try:
        _number(text)
        return True
    except ValueError:
        return False


def not_a_number(table: np.ndarray, name: str) -> str | None:
    """Where column ``name`` of a :func:`read_csv` table holds text that is not a number, said in words
    ("'abc' at t = 1 s is not a number"); None when it holds numbers (and Booleans) only."""
    if table.dtype[name] != object:
        return None
    k = next((k for k, text in enumerate(table[name]) if not _is_number(str(text))), 0)
    return f"'{table[name][k]}' at t = {table['time'][k]:g} s is not a number"


def inexact_integer(table: np.ndarray, name: str) -> str | None:
    """Where a number column of a :func:`read_csv` table holds an integer of 2^53 or more in magnitude, said in
    words: its doubles hold such a number only rounded (9007199254740993 reads as 9007199254740992), so it cannot
    be fed to a 64-bit integer exactly. None when it holds none."""
    values = table[name]
    if values.dtype == object:
        return None
    beyond = np.abs(values) >= EXACT_INTEGER
    if not beyond.any():
        return None
    k = int(np.argmax(beyond))
    return (f"{values[k]:.17g} at t = {table['time'][k]:g} s is 2^53 or more in magnitude, which a table's numbers "
            f"(read as doubles) do not hold exactly")


def write_options(path: str | os.PathLike, start_time: float, stop_time: float, step_size: float,
                  rel_tol: float = 1e-4) -> Path:
    """Write a cross-check ``<Model>_ref.opt`` file."""
    path = Path(path)
    path.write_text(f"StartTime, {start_time!r}\nStopTime, {stop_time!r}\nStepSize, {step_size!r}\nRelTol, {rel_tol!r}\n")
    return path


def read_options(path: str | os.PathLike) -> dict[str, float]:
    """Read a cross-check ``.opt`` file into a dict (StartTime, StopTime, StepSize, RelTol)."""
    options = {}
    for number, line in enumerate(Path(path).read_text().splitlines(), start=1):
        if not line.strip():
            continue
        key, _, value = line.partition(",")
        try:
            options[key.strip()] = float(value)
        except ValueError:
            raise ValueError(f"{path}, line {number}: expected 'Key, number', got '{line}'") from None
    return options
