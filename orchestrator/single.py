"""Simulate one FMU alone with fmpy, at a fixed communication step."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import fmpy
import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.model_description import ModelDescription

from . import OrchestratorError
from .experiment import Times, fmu_times, resolve_experiment
from .messages import MessageLog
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


def simulate_single(fmu: str | Path, run: SingleRun) -> np.ndarray:
    """Simulate ``fmu`` as ``run`` says; results as a structured array, one row per step."""
    fmu = Path(fmu)
    if not fmu.is_file():
        raise OrchestratorError(f"{fmu}: no such FMU file")
    try:
        md = fmpy.read_model_description(str(fmu))
    except Exception as e:  # fmpy raises plain exceptions for broken archives
        raise OrchestratorError(f"{fmu}: not a readable FMU ({e})") from None
    times = resolve_experiment(Times(None, run.stop_time, run.step), Times(), {md.modelName: fmu_times(md)},
                               str(fmu), step_noun="step").require()
    start, stop, step = times.start, times.stop, times.step
    start_values = convert_start_values(md, run.start_values, str(fmu))
    log = MessageLog()
    try:
        return fmpy.simulate_fmu(str(fmu), start_time=start, stop_time=stop, step_size=step, output_interval=step,
                                 start_values=start_values, input=run.inputs, logger=log, debug_logging=True,
                                 output=list(run.outputs) if run.outputs else None)
    except FMICallException as e:
        reason = log.last_problem() or "no message"
        raise OrchestratorError(f"{fmu}: {e.function} failed ({reason})") from None
