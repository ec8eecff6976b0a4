"""Results as numpy structured arrays, and CSV files in the FMI cross-check layout.

The CSV layout (FMI cross-check rules): comma separated, ``time`` first, header
names double-quoted exactly as in the model description, Booleans as 0/1, no
unit row. Reals are written with 17 significant digits, so a file reads back to
the same doubles; Strings are written double-quoted (CSV quoting).

:func:`read_csv` reads such files, and those of other tools: Booleans also as
true/false, String columns (a column that is not all numbers) as text.
"""
from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

__all__ = ["write_csv", "read_csv", "read_options", "write_options", "RESULT_DTYPES"]

RESULT_DTYPES = {"Boolean": "?", "Integer": "i8", "Enumeration": "i8", "String": "O"}
"""numpy dtype of a recorded column by FMI type (Reals and the rest: float64)."""


def _format(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, str):
        return '"' + value.replace('"', '""') + '"'
    return repr(float(value))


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
