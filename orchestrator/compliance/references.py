"""Reference results: where to find them, and the comparison of a simulation with one.

A reference is found, in this order,

- at the path given (``--reference``): a CSV file, or a folder holding one;
- in the FMU's own folder;
- inside the FMU (the Reference FMUs ship theirs under ``extra/org.fmi-standard.fmi-ls-ref/``);

by the names of the FMI cross-check rules, ``<model>_ref.csv`` (with ``<model>_in.csv`` as
inputs and ``<model>_ref.opt`` as the experiment), and of the Reference FMUs,
``<model>_out.csv`` (the output of the default experiment, without inputs), ``<model>`` being
the model name or the model identifier.

The simulation (fmpy's, on the FMU's default experiment unless the options say otherwise) is
compared at the reference's times: Reals within the cross-check band (or within a relative
tolerance, for references made by the same code), every other type exactly, through the
value held at that time.
"""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from .findings import Finding, error, info, warning

__all__ = ["find_reference", "compare_with_reference", "REFERENCE_RULES"]

REFERENCE_RULES = "FMI cross-check rules"
_REAL = {"Real", "Float64", "Float32"}
_TEXT = {"String", "Binary"}   # the types whose inputs a table gives as text


def _candidates(md) -> list[tuple[str, str]]:
    """(file name, kind) in the order they are looked for."""
    stems = list(dict.fromkeys([md.modelName, md.coSimulation.modelIdentifier if md.coSimulation else md.modelName]))
    return [(f"{s}_ref.csv", "ref") for s in stems] + [(f"{s}_out.csv", "out") for s in stems]


def _companions(result: Path, kind: str) -> dict:
    if kind != "ref":
        return {}
    stem = result.name[:-len("_ref.csv")]
    found = {}
    for key, name in (("inputs", f"{stem}_in.csv"), ("options", f"{stem}_ref.opt")):
        if (result.parent / name).is_file():
            found[key] = str(result.parent / name)
    return found


def find_reference(path: Path, md, given: str | Path | None = None, tolerance: float | None = None) -> dict | None:
    """The reference of ``path`` as the child process takes it (JSON-able), or None."""
    places = []
    if given is not None:
        given = Path(given)
        if given.is_file():
            kind = "ref" if given.name.endswith("_ref.csv") else "out"
            return {"result": str(given), **_companions(given, kind), "kind": kind, "tolerance": tolerance}
        places.append(given)
    places.append(path.parent)
    for place in places:
        for name, kind in _candidates(md):
            if (place / name).is_file():
                return {"result": str(place / name), **_companions(place / name, kind), "kind": kind,
                        "tolerance": tolerance}
    with zipfile.ZipFile(path) as z:
        members = z.namelist()
    for name, kind in _candidates(md):
        inside = [m for m in members if m.rsplit("/", 1)[-1] == name]
        if inside:
            return {"member": inside[0], "kind": kind, "tolerance": tolerance}
    return None


def _held(times: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The values held at times ``at``: those of the last sample at or before each (within 1e-9)."""
    tol = 1e-9 * max(1.0, float(np.max(np.abs(times))) if len(times) else 1.0)
    index = np.clip(np.searchsorted(times, at + tol, side="right") - 1, 0, len(times) - 1)
    return values[index]


def _exactly(values: np.ndarray, expected: np.ndarray, kind: str) -> np.ndarray:
    """Where a discrete result differs from its reference."""
    if kind == "String":
        return np.array([str(a) != str(b) for a, b in zip(values, expected)], dtype=bool)
    if kind == "Boolean":
        return values.astype(bool) != expected.astype(bool)
    return values.astype(float) != expected.astype(float)


def _shown(value, kind: str) -> str:
    """A value of a discrete column as Python writes it: numpy's scalars as the Python values they hold, and a
    whole number of an integer variable (a reference's numbers are read as floats) as an integer."""
    value = value.item() if isinstance(value, np.generic) else value
    if kind == "Boolean":
        value = bool(value)
    elif kind not in ("String", "Binary") and isinstance(value, float) and value.is_integer():
        value = int(value)
    return repr(value)


def compare(result: dict, reference: np.ndarray, types: dict[str, str], tolerance: float | None,
            where: str) -> list[Finding]:
    """Findings of ``result`` (``time`` and columns by name) against ``reference`` (a structured array)."""
    from ..crosscheck import band_problem

    findings = []
    t_ref, t = reference["time"].astype(float), np.asarray(result["time"], dtype=float)
    tol = 1e-9 * max(1.0, abs(float(t_ref[-1])))
    if t[0] > t_ref[0] + tol or t[-1] < t_ref[-1] - tol:
        findings.append(error(f"{where}: the result covers [{t[0]:g}, {t[-1]:g}] s, the reference "
                              f"[{t_ref[0]:g}, {t_ref[-1]:g}] s", REFERENCE_RULES))
    for name in reference.dtype.names[1:]:
        kind = types.get(name)
        if kind is None:
            findings.append(warning(f"{where}: the reference has '{name}', which the FMU does not have: not compared",
                                    REFERENCE_RULES))
            continue
        if name not in result:
            findings.append(info(f"{where}: '{name}' ({kind}) is not compared: it is not recorded"))
            continue
        ref, values = reference[name], np.asarray(result[name], dtype=object)
        if values.ndim == 2:   # an array: its elements, space-separated in the reference's cells
            findings += _compare_array(name, kind, t, values, t_ref, ref, tolerance, where)
            continue
        if kind in _REAL:
            problem = band_problem(np.interp(t_ref, t, values.astype(float)), ref.astype(float), tolerance)
            if problem:
                findings.append(error(f"{where}: '{name}': {problem}", REFERENCE_RULES))
            continue
        held = _held(t, values, t_ref)
        wrong = _exactly(held, ref, "String" if kind in ("String", "Binary") else
                         "Boolean" if kind == "Boolean" else "number")
        if wrong.any():
            first = int(np.argmax(wrong))
            findings.append(error(f"{where}: '{name}' ({kind}) differs at {int(wrong.sum())} of {len(wrong)} samples, "
                                  f"first at t = {t_ref[first]:g} s: {_shown(held[first], kind)} instead of "
                                  f"{_shown(ref[first], kind)}", REFERENCE_RULES))
    return findings


def _compare_array(name, kind, t, values, t_ref, ref, tolerance, where) -> list[Finding]:
    from ..crosscheck import band_problem

    try:
        expected = np.array([[float(x) for x in str(cell).split()] for cell in ref])
    except ValueError:
        return [error(f"{where}: '{name}': the reference's cells are not space-separated numbers", REFERENCE_RULES)]
    if expected.shape[1:] != values.shape[1:]:
        return [error(f"{where}: '{name}' has {values.shape[1]} elements, the reference {expected.shape[1]}",
                      REFERENCE_RULES)]
    findings = []
    for j in range(values.shape[1]):
        if kind in _REAL:
            problem = band_problem(np.interp(t_ref, t, values[:, j].astype(float)), expected[:, j], tolerance)
        else:
            wrong = _held(t, values[:, j], t_ref).astype(float) != expected[:, j]
            problem = f"differs at {int(wrong.sum())} of {len(wrong)} samples" if wrong.any() else None
        if problem:
            findings.append(error(f"{where}: '{name}[{j + 1}]': {problem}", REFERENCE_RULES))
    return findings


def _input_values(inputs: np.ndarray | None, types: dict[str, str], t: float) -> dict:
    """The inputs at ``t`` as the cross-check rules feed them: Reals interpolated, the rest held."""
    if inputs is None:
        return {}
    times = inputs["time"].astype(float)
    values = {}
    for name in inputs.dtype.names[1:]:
        if types.get(name) in _REAL:
            values[name] = float(np.interp(t, times, inputs[name].astype(float)))
        elif name in types:
            values[name] = _held(times, inputs[name], np.array([t]))[0]
    return values


def simulate_reference(slave, names: list[str], start: float, stop: float, step: float,
                       inputs: np.ndarray | None) -> dict:
    """Run ``slave`` (a fresh :class:`~.slaves.CheckedSlave`) from ``start`` to ``stop``: inputs set at each
    communication point, then the outputs ``names`` read; a step the FMU ends the simulation at ends it."""
    from .slaves import Terminated

    types = {v.name: v.type for v in slave.md.modelVariables}
    slave.start_time, slave.step = start, step
    slave.instantiate()
    given = _input_values(inputs, types, start)
    if given:
        slave.set_values(given)   # before initialization, like start values
    slave.initialize()
    result = {"time": [start], **{n: [v] for n, v in slave.read(names).items()}}
    n_steps = int(round((stop - start) / step))
    for k in range(n_steps):
        t = slave.time(k)
        given = _input_values(inputs, types, t)
        if given:
            slave.set_values(given)
        try:
            slave.do_step(t, slave.time(k + 1) - t)
        except Terminated as stop:   # the outputs are those of the time the FMU got to
            result["time"].append(stop.args[0])
            for n, v in slave.read(names).items():
                result[n].append(v)
            break
        result["time"].append(slave.time(k + 1))
        for n, v in slave.read(names).items():
            result[n].append(v)
    slave.terminate()
    slave.free()
    return result


def compare_with_reference(path: Path, md, reference: dict, unzip_dir: str, new_slave) -> list[Finding]:
    """Simulate the FMU on the reference's experiment (twice) and compare with the reference;
    ``new_slave()`` gives a fresh :class:`~.slaves.CheckedSlave`."""
    from ..results import read_csv, read_options

    result_file = Path(reference["result"]) if "result" in reference else Path(unzip_dir) / reference["member"]
    where = f"against {reference.get('member', result_file.name)}"
    try:
        expected = read_csv(result_file)
        options = read_options(reference["options"]) if reference.get("options") else {}
        inputs = read_csv(reference["inputs"]) if reference.get("inputs") else None
    except ValueError as e:
        return [error(f"the reference cannot be read: {e}", REFERENCE_RULES)]
    if len(expected) == 0:
        return [error(f"{where}: the reference has no rows", REFERENCE_RULES)]
    findings = []
    if inputs is not None:
        from ..results import inexact_integer, not_a_number
        from ..single import unknown_inputs
        from ..values import WIDE_INTEGERS

        variables = {v.name: v for v in md.modelVariables}
        for name in inputs.dtype.names[1:]:
            kind = variables[name].type if name in variables else None
            if kind is None or kind in _TEXT:   # a column naming no input: said below; text is fed as it is
                continue
            text = not_a_number(inputs, name) or (inexact_integer(inputs, name) if kind in WIDE_INTEGERS else None)
            if text:
                return [error(f"the reference cannot be read: {Path(reference['inputs']).name}: input column "
                              f"'{name}': {text}", REFERENCE_RULES)]
        stray = unknown_inputs(md, inputs.dtype.names)
        if stray:   # the cross-check rules feed inputs by name; a column of another name feeds nothing
            findings.append(warning(f"{where}: the inputs' column(s) {', '.join(repr(n) for n in stray)} name no "
                                    f"input of the FMU: not fed", REFERENCE_RULES))
    times = expected["time"].astype(float)
    experiment = md.defaultExperiment
    start = options.get("StartTime", float(times[0]))
    stop = options.get("StopTime", float(times[-1]))
    step = options.get("StepSize") or (float(experiment.stepSize) if experiment is not None and experiment.stepSize
                                       else None)
    if not step:
        step = float(np.median(np.diff(times))) if len(times) > 1 else (stop - start) or 1.0
    variables = {v.name: v for v in md.modelVariables}
    names = [n for n in expected.dtype.names[1:] if n in variables]
    runs = []
    for _ in range(2):
        try:
            runs.append(simulate_reference(new_slave(), names, start, stop, step, inputs))
        except Exception as e:
            return [error(f"{where}: the simulation of the reference experiment failed ({e})", REFERENCE_RULES)]
    if any(runs[0][n] != runs[1][n] and not _all_nan_equal(runs[0][n], runs[1][n]) for n in runs[0]):
        findings.append(warning("two simulations of the reference experiment differ: the FMU is not deterministic"))
    return findings + compare(runs[0], expected, {n: v.type for n, v in variables.items()}, reference.get("tolerance"),
                              where)


def _all_nan_equal(a: list, b: list) -> bool:
    return len(a) == len(b) and all(x == y or (x != x and y != y) for x, y in zip(a, b))
