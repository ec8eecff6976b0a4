"""Simulate one FMU alone with fmpy, at a fixed communication step."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import fmpy
import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.model_description import ModelDescription

from . import OrchestratorError, RunFailed
from .experiment import Times, fmu_times, resolve_experiment
from .instance import FmuModel
from .messages import MessageLog
from .results import ResultFile
from .values import convert_value, settable_problem

__all__ = ["SingleRun", "simulate_single", "convert_start_values"]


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
        converted[name] = convert_value(v.type, text, f"{where}: '{name}'")
    return converted


def simulate_single(fmu: str | Path, run: SingleRun, csv_path: str | Path | None = None) -> np.ndarray:
    """Simulate ``fmu`` as ``run`` says; results as a structured array, one row per step.

    With ``csv_path`` the rows are also written as the run goes
    (:class:`~orchestrator.results.ResultFile`): the file when it ends normally, its
    ``.partial.csv`` with the rows up to then when it fails or is interrupted. The FMU is
    unpacked into a temporary folder that is removed whatever happens.
    """
    fmu = Path(fmu)
    if not fmu.is_file():
        raise OrchestratorError(f"{fmu}: no such FMU file" if not fmu.exists() else f"{fmu}: a folder, not an FMU file")
    model = FmuModel(fmu)  # a readable FMI 2.0 co-simulation FMU with a binary for this platform
    md = model.description
    times = resolve_experiment(Times(None, run.stop_time, run.step), Times(), {md.modelName: fmu_times(md)},
                               str(fmu), step_noun="step").require()
    start, stop, step = times.start, times.stop, times.step
    start_values = convert_start_values(md, run.start_values, str(fmu))
    log = MessageLog()
    seen = {"recorder": None, "written": 0}
    result_file = None

    def stream(time, recorder):
        seen["recorder"] = recorder
        if result_file is not None:
            for row in recorder.rows[seen["written"]:]:
                result_file.write(row)
            seen["written"] = len(recorder.rows)
        return True

    try:
        if csv_path is not None:
            outputs = list(run.outputs) if run.outputs else [v.name for v in md.modelVariables if v.causality == "output"]
            result_file = ResultFile(csv_path, ["time", *outputs])
        result = fmpy.simulate_fmu(model.unzip_dir, start_time=start, stop_time=stop, step_size=step,
                                   output_interval=step, start_values=start_values, input=run.inputs, logger=log,
                                   debug_logging=True, output=list(run.outputs) if run.outputs else None,
                                   step_finished=stream)
        if result_file is not None:
            if seen["recorder"] is not None:
                stream(None, seen["recorder"])
            result_file.complete()
        return result
    except FMICallException as e:
        reason = log.last_problem() or "no message"
        if seen["recorder"] is None:  # before the first step: the FMU refused what it was given
            raise OrchestratorError(f"{fmu}: {e.function} failed ({reason})") from None
        raise RunFailed(f"{fmu}: {e.function} failed ({reason})"
                        + (f" (results up to then in {result_file.partial})" if result_file else "")) from None
    except Exception as e:  # fmpy raises a plain Exception when fmi2Instantiate returns no instance
        if seen["recorder"] is not None or "instantiate" not in str(e):
            raise
        raise OrchestratorError(f"{fmu}: fmi2Instantiate failed ({log.last_problem() or e})") from None
    finally:
        if result_file is not None and not result_file.path.exists():
            if seen["recorder"] is not None:
                try:
                    stream(None, seen["recorder"])
                except Exception:
                    pass
            result_file.abandon()
        model.close()
