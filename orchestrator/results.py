"""Results as numpy structured arrays, and CSV files in the FMI cross-check layout.

The CSV layout (FMI cross-check rules): comma separated, ``time`` first, header
names double-quoted exactly as in the model description, Booleans as 0/1, no
unit row. Reals are written with 17 significant digits, so a file reads back to
the same doubles.
"""
from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

__all__ = ["write_csv", "read_csv", "read_options", "write_options"]


def _format(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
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


def read_csv(path: str | os.PathLike) -> np.ndarray:
    """Read a cross-check CSV file into a structured array of float64 columns.

    Raises
    ------
    ValueError
        Naming the file and line, when it is not such a file.
    """
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except OSError as e:
        raise ValueError(f"{path}: {e.strerror}") from None
    if not rows or not rows[0]:
        raise ValueError(f"{path}: empty file, expected a header line")
    names = [n.strip() for n in rows[0]]
    if names[0] != "time":
        raise ValueError(f"{path}: the first column must be 'time', not '{names[0]}'")
    data = np.empty(len(rows) - 1, dtype=[(n, "f8") for n in names])
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(names):
            raise ValueError(f"{path}, line {i}: {len(row)} values for {len(names)} columns")
        try:
            data[i - 2] = tuple(float(v) for v in row)
        except ValueError:
            raise ValueError(f"{path}, line {i}: not a number in '{','.join(row)}'") from None
    if np.any(np.diff(data["time"]) < 0.0):
        raise ValueError(f"{path}: time must not decrease")
    return data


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
