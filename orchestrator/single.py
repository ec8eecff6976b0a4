"""Simulate one FMU alone (FMI 2.0 or 3.0) with fmpy, at a fixed communication step.

fmpy's simulation loop runs the FMU; its recorder reads numbers only, so the run gets
:class:`_Recorder`, which records the outputs asked for in that order and of every type:
Strings as text, FMI 3.0 Binaries as hex text, arrays as arrays (in the CSV, their elements
separated by spaces, as the Reference FMUs write them).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import fmpy
import fmpy.simulation
import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.model_description import ModelDescription

from . import OrchestratorError, RunFailed
from .experiment import Times, fmu_times, resolve_experiment
from .instance import FmuModel, SlaveError, left_by_python, python_failure
from .messages import MessageLog
from .results import ResultFile, inexact_integer, not_a_number
from .values import REAL_TYPES, WIDE_INTEGERS, convert_value, settable_problem

__all__ = ["SingleRun", "simulate_single", "convert_start_values", "recorded_outputs", "check_inputs",
           "unknown_inputs"]

_DTYPES = {"Real": np.float64, "Float64": np.float64, "Float32": np.float32, "Integer": np.int32, "Int8": np.int8,
           "UInt8": np.uint8, "Int16": np.int16, "UInt16": np.uint16, "Int32": np.int32, "UInt32": np.uint32,
           "Int64": np.int64, "UInt64": np.uint64, "Boolean": np.bool_, "String": object, "Binary": object}


class _Recorder(fmpy.simulation.Recorder):
    """fmpy's recorder, with its own columns: the variables asked for, in that order, of every type."""

    def __init__(self, fmu, modelDescription, variableNames=None, interval=None):
        super().__init__(fmu, modelDescription, variableNames, interval)
        md = modelDescription
        fmi3 = md.fmiVersion.startswith("3")
        variables = {v.name: v for v in md.modelVariables}
        names = recorded_outputs(md, None, "") if variableNames is None else variableNames
        self.order = [variables[n] for n in names]
        self.cols = [("time", np.float64)] + [
            (v.name, _DTYPES.get("Int64" if fmi3 and v.type == "Enumeration" else
                                 "Integer" if v.type == "Enumeration" else v.type, np.float64))
            + ((tuple(v.shape),) if getattr(v, "shape", None) else ()) for v in self.order]
        self._reads = []   # (getter suffix, value references, [(position, count, shape)])
        groups: dict[str, list] = {}
        for position, v in enumerate(self.order, start=1):
            suffix = ("Int64" if fmi3 else "Integer") if v.type == "Enumeration" else v.type
            count = int(np.prod(v.shape)) if getattr(v, "shape", None) else 1
            groups.setdefault(suffix, []).append((position, v.valueReference, count, getattr(v, "shape", None)))
        for suffix, members in groups.items():
            self._reads.append((getattr(fmu, f"get{suffix}"), [vr for _, vr, _, _ in members],
                                sum(c for _, _, c, _ in members), [(p, c, sh) for p, _, c, sh in members], suffix))
        self._fmi3 = fmi3

    def sample(self, time, force=False):
        row = [time] + [None] * len(self.order)
        for getter, vrs, total, places, suffix in self._reads:
            try:
                values = list(getter(vrs, total)) if self._fmi3 else list(getter(vrs))
            except SystemError as e:
                cause = left_by_python(e)
                if cause is None:
                    raise
                raise SlaveError(python_failure(f"fmi{'3' if self._fmi3 else '2'}Get{suffix}", time, cause)) from None
            if suffix == "Binary":
                values = [bytes(v).hex() for v in values]
            elif suffix == "String":
                values = [v.decode("utf-8", "replace") if isinstance(v, bytes) else v for v in values]
            at = 0
            for position, count, shape in places:
                row[position] = np.reshape(values[at:at + count], shape) if shape else values[at]
                at += count
        self.rows.append(tuple(row))


_MISSING_INPUT = "Warning: missing input for variable"   # what fmpy prints for each input a table leaves out


def _print_but_missing_inputs(*args, **kwargs):
    """print, but for fmpy's line per input a table leaves out (:func:`simulate_single` says that once)."""
    if not (args and isinstance(args[0], str) and args[0].startswith(_MISSING_INPUT)):
        print(*args, **kwargs)


class _Recording:
    """Within it, fmpy's simulation loop builds :class:`_Recorder` instead of its own (it builds its
    recorder by name) and prints no line for an input the table leaves out; outside, fmpy is as it was."""

    def __enter__(self):
        self._original = fmpy.simulation.Recorder
        fmpy.simulation.Recorder = _Recorder
        fmpy.simulation.print = _print_but_missing_inputs   # found before the builtin by fmpy's module

    def __exit__(self, *exc):
        fmpy.simulation.Recorder = self._original
        del fmpy.simulation.print
        return False


@dataclass(frozen=True)
class SingleRun:
    """What to simulate: times, start values, inputs and the variables to record.

    ``stop_time`` and ``step`` default to the FMU's DefaultExperiment.
    """

    stop_time: float | None = None
    step: float | None = None
    start_values: dict[str, str] = field(default_factory=dict)
    inputs: np.ndarray | None = None
    outputs: tuple[str, ...] | None = None


def convert_start_values(md: ModelDescription, values: dict[str, str], where: str) -> dict:
    """Start values converted to each variable's type; unknown or non-settable names are errors."""
    variables = {v.name: v for v in md.modelVariables}
    converted = {}
    for name, text in values.items():
        v = variables.get(name)
        if v is None:
            raise OrchestratorError(f"{where}: no variable '{name}'")
        problem = settable_problem(v)
        if problem:
            raise OrchestratorError(f"{where}: variable '{name}' {problem}")
        value = convert_value(v.type, text, f"{where}: '{name}'")
        converted[name] = value.hex() if isinstance(value, bytes) else value   # fmpy takes a Binary's start as hex
    return converted


def recorded_outputs(md: ModelDescription, asked: tuple[str, ...] | None, where: str) -> list[str]:
    """The variables a single run records besides the time: those ``asked`` for (FMI 3.0's independent variable
    is the time column), or every output that has a value (a clock has none: it ticks)."""
    variables = {v.name: v for v in md.modelVariables}
    if not asked:
        return [v.name for v in md.modelVariables if v.causality == "output" and v.type != "Clock"]
    for name in asked:
        if name not in variables:
            raise OrchestratorError(f"{where}: no variable '{name}' to record")
        if variables[name].type == "Clock":
            raise OrchestratorError(f"{where}: '{name}' is a clock: it ticks and has no value to record")
    return [name for name in asked if variables[name].causality != "independent"]


def unknown_inputs(md: ModelDescription, columns: tuple[str, ...]) -> list[str]:
    """The columns of a table of inputs, after its time, that name no input of the FMU."""
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    return [name for name in columns[1:] if name not in inputs]


def inputs_left_out(md: ModelDescription, columns: tuple[str, ...]) -> list[str]:
    """The FMU's inputs that a table of inputs has no column for: they keep their start values."""
    given = set(columns[1:])
    return [v.name for v in md.modelVariables if v.causality == "input" and v.name not in given]


_NOT_FROM_A_TABLE = {"String", "Binary", "Clock"}   # fmpy's table of inputs sets numbers and Booleans only


def check_inputs(md: ModelDescription, table: np.ndarray, where: str) -> None:
    """Refuse a table of inputs that fmpy would misread: its first column not time, another column naming no
    input of the FMU (fmpy would print a warning and leave the column out), an input it cannot set from a
    column (a String, Binary or clock, an array), a value in a column that is not a number, or one of 2^53 or more
    for a 64-bit integer (fmpy would pass it on rounded)."""
    columns = table.dtype.names
    if not columns or columns[0] != "time":
        raise OrchestratorError(f"{where}: inputs: the first column must be 'time'")
    unknown = unknown_inputs(md, columns)
    if unknown:
        inputs = sorted(v.name for v in md.modelVariables if v.causality == "input")
        raise OrchestratorError(f"{where}: input column '{unknown[0]}': the FMU has no input of that name"
                                + (f" (its inputs: {', '.join(inputs)})" if inputs else " (it has none)"))
    variables = {v.name: v for v in md.modelVariables}
    for name in columns[1:]:
        variable = variables[name]
        if variable.type in _NOT_FROM_A_TABLE:
            raise OrchestratorError(f"{where}: input column '{name}': a {variable.type} input cannot be fed from a "
                                    f"table of inputs (numbers and Booleans only); give it a start value instead")
        if getattr(variable, "dimensions", None):
            raise OrchestratorError(f"{where}: input column '{name}': an array input cannot be fed from a table of "
                                    f"inputs (one value per column)")
        text = not_a_number(table, name) or (inexact_integer(table, name) if variable.type in WIDE_INTEGERS else None)
        if text:
            raise OrchestratorError(f"{where}: input column '{name}': {text}")


def _call_of(error: BaseException) -> str:
    """The FMI function fmpy was calling when ``error`` came out of it (fmpy's ``_call(fname, ...)`` on the way),
    else "an FMI call"."""
    name, tb = None, error.__traceback__
    while tb is not None:
        if tb.tb_frame.f_code.co_name == "_call":
            name = tb.tb_frame.f_locals.get("fname") or name
        tb = tb.tb_next
    return name if isinstance(name, str) else "an FMI call"


def simulate_single(fmu: str | Path, run: SingleRun, csv_path: str | Path | None = None,
                    notes: list[str] | None = None) -> np.ndarray:
    """Simulate ``fmu`` as ``run`` says; results as a structured array, one row per step.

    What the run does that the caller may not expect (inputs a table of inputs leaves out keep their
    start values) is appended to ``notes``.

    With ``csv_path`` the rows are also written as the run goes
    (:class:`~orchestrator.results.ResultFile`): the file when it ends normally, its
    ``.partial.csv`` with the rows up to then when it fails or is interrupted. The FMU is
    unpacked into a temporary folder that is removed whatever happens.
    """
    fmu = Path(fmu)
    if not fmu.is_file():
        raise OrchestratorError(f"{fmu}: no such FMU file" if not fmu.exists() else f"{fmu}: a folder, not an FMU file")
    model = FmuModel(fmu)  # a readable FMI 2.0 or 3.0 co-simulation FMU with a binary for this platform
    md = model.description
    times = resolve_experiment(Times(None, run.stop_time, run.step), Times(), {md.modelName: fmu_times(md)},
                               str(fmu), one_fmu=True).require()
    start, stop, step = times.start, times.stop, times.step
    start_values = convert_start_values(md, run.start_values, str(fmu))
    log = MessageLog()
    fmi3 = md.fmiVersion.startswith("3")
    logger = log.fmi3_logger(md.coSimulation.modelIdentifier) if fmi3 else log   # fmpy's instance name
    seen = {"recorder": None, "checked": 0, "not finite": None}
    result_file = None
    outputs = recorded_outputs(md, run.outputs, str(fmu))
    if run.inputs is not None:
        check_inputs(md, run.inputs, str(fmu))
        left_out = inputs_left_out(md, run.inputs.dtype.names)
        if left_out and notes is not None:
            notes.append(f"{fmu}: inputs without a column in the table keep their start values: {', '.join(left_out)}")
    types = {v.name: v.type for v in md.modelVariables}
    real_columns = [(i, name) for i, name in enumerate(outputs, 1) if types[name] in REAL_TYPES]

    def stream(time, recorder):
        seen["recorder"] = recorder
        if result_file is not None:
            for row in recorder.rows[result_file.handed:]:   # each row once, also after an interruption
                result_file.write(row)
        for row in recorder.rows[seen["checked"]:]:   # a run ends at an output that is NaN or infinite, as a system's
            bad = next(((i, name) for i, name in real_columns if not np.all(np.isfinite(row[i]))), None)
            if bad is not None:
                seen["not finite"] = f"{bad[1]} became {row[bad[0]]} at t = {row[0]:g} s"
                return False   # fmpy's loop stops, and terminates and frees the FMU
        seen["checked"] = len(recorder.rows)
        return True

    try:
        if csv_path is not None:
            result_file = ResultFile(csv_path, ["time", *outputs])
        with _Recording():
            result = fmpy.simulate_fmu(model.unzip_dir, start_time=start, stop_time=stop, step_size=step,
                                       output_interval=step, start_values=start_values, input=run.inputs, logger=logger,
                                       debug_logging=True, output=outputs, step_finished=stream)
        if seen["recorder"] is not None:
            stream(None, seen["recorder"])
        if seen["not finite"] is not None:
            raise RunFailed(f"{fmu}: {seen['not finite']}"
                            + (f" (results up to then in {result_file.partial})" if result_file else ""))
        if result_file is not None:
            result_file.complete()
        return result
    except SlaveError as e:
        raise RunFailed(f"{fmu}: {e}" + (f" (results up to then in {result_file.partial})" if result_file else "")) \
            from None
    except SystemError as e:   # an FMU's Python code left an exception set in a call of fmpy's loop (its getters: above)
        cause = left_by_python(e)
        if cause is None:
            raise
        rows = seen["recorder"].rows if seen["recorder"] is not None else []
        raise RunFailed(f"{fmu}: {python_failure(_call_of(e), rows[-1][0] if rows else None, cause)}"
                        + (f" (results up to then in {result_file.partial})" if result_file else "")) from None
    except FMICallException as e:
        reason = log.last_problem() or "no message"
        if seen["recorder"] is None:  # before the first step: the FMU refused what it was given
            raise OrchestratorError(f"{fmu}: {e.function} failed ({reason})") from None
        raise RunFailed(f"{fmu}: {e.function} failed ({reason})"
                        + (f" (results up to then in {result_file.partial})" if result_file else "")) from None
    except Exception as e:  # fmpy raises a plain Exception when fmi2Instantiate returns no instance
        if seen["recorder"] is not None or "instantiate" not in str(e):
            raise
        instantiate = "fmi3InstantiateCoSimulation" if fmi3 else "fmi2Instantiate"
        raise OrchestratorError(f"{fmu}: {instantiate} failed ({log.last_problem() or e})") from None
    finally:
        if result_file is not None and not result_file.path.exists():
            if seen["recorder"] is not None:
                try:
                    stream(None, seen["recorder"])
                except Exception:
                    pass
            result_file.abandon()
        model.close()
