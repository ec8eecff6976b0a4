"""Start time, stop time and macro step of a run: what the caller asks for, else the defaults.

One resolution for every kind of run (a system, one FMU, the compliance checks): each of
the three comes from the caller, else from the system's default experiment, else from
the FMUs' default experiments when they agree; the start time defaults to 0. What cannot
be resolved is said in one line naming what is missing, and :func:`resolve_experiment`
also answers without raising, for ``info``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from . import OrchestratorError

__all__ = ["Times", "Experiment", "fmu_times", "resolve_experiment"]


@dataclass(frozen=True)
class Times:
    """A default experiment, or what a caller asks for; None where it gives nothing."""

    start: float | None = None
    stop: float | None = None
    step: float | None = None


@dataclass(frozen=True)
class Experiment:
    """The times of a run, each with where it came from."""

    start: float
    stop: float | None
    step: float | None
    origin: Mapping[str, str]            # "start" / "stop" / "step" -> "the caller", "the SSD", "the FMUs", ...
    problems: tuple[str, ...] = ()       # what could not be resolved

    def require(self) -> "Experiment":
        """This experiment, or an OrchestratorError with the first problem."""
        if self.problems:
            raise OrchestratorError(self.problems[0])
        return self


def fmu_times(model_description) -> Times:
    """The default experiment of an FMU (fmpy model description)."""
    d = model_description.defaultExperiment

    def number(value):
        return float(value) if value not in (None, "") else None

    return Times(number(d.startTime), number(d.stopTime), number(d.stepSize)) if d is not None else Times()


def _agreed(values: Mapping[str, float | None]) -> tuple[float | None, str | None]:
    given = {name: v for name, v in values.items() if v is not None}
    if not given:
        return None, None
    distinct = sorted(set(given.values()))
    if len(distinct) > 1:
        return None, ", ".join(f"{name}: {v:g}" for name, v in given.items())
    return distinct[0], None


def resolve_experiment(asked: Times, system: Times, fmus: Mapping[str, Times], where: str,
                       one_fmu: bool = False) -> Experiment:
    """The times of a run of ``where`` (a file, for messages).

    Parameters
    ----------
    asked : Times
        What the caller gives.
    system : Times
        The system's default experiment (``Times()`` for a single FMU).
    fmus : mapping of str to Times
        Each FMU's default experiment, by component name.
    one_fmu : bool
        The run is of one FMU, not of a system: its messages speak of the FMU and its step, not of a
        system, its FMUs and their macro step.
    """
    step_noun, defaults = ("step", "the FMU's default experiment") if one_fmu else \
        ("macro step", "the FMUs' default experiments")
    values, origin, problems = {}, {}, []
    for field in ("start", "stop", "step"):
        if getattr(asked, field) is not None:
            values[field], origin[field] = float(getattr(asked, field)), "given"
            continue
        if getattr(system, field) is not None:
            values[field], origin[field] = float(getattr(system, field)), "the system's default experiment"
            continue
        agreed, disagreement = _agreed({name: getattr(t, field) for name, t in fmus.items()})
        if agreed is not None:
            values[field], origin[field] = agreed, defaults
        elif field == "start":
            values[field], origin[field] = 0.0, "default"
        else:
            what = {"stop": "stop time", "step": "step size"}[field]
            values[field], origin[field] = None, "missing"
            reason = (f"the FMUs' default experiments disagree ({disagreement})" if disagreement else
                      "the FMU has no default one" if one_fmu else "neither the system nor its FMUs have a default one")
            problems.append(f"{where}: no {what}: {reason}; give one")
    start, stop, step = values["start"], values["stop"], values["step"]
    if not math.isfinite(start):
        problems.append(f"{where}: start time {start:g} s: must be finite")
    if step is not None and not (step > 0.0 and math.isfinite(step)):
        problems.append(f"{where}: step {step:g} s: the {step_noun} must be positive and finite")
    if stop is not None and not math.isfinite(stop):
        problems.append(f"{where}: stop time {stop:g} s: must be finite")
    elif stop is not None and not stop > start:
        problems.append(f"{where}: stop time {stop:g} s: the stop time must be after the start time {start:g} s")
    return Experiment(start, stop, step, origin, tuple(problems))
