"""The times of a run (``orchestrator.experiment``): each from the caller, else the system's default experiment,
else the FMUs' when they agree, with where it came from and one line for each that cannot be had.

The CLI and execution tests reach these rules through files and child processes; here each is checked
by itself, against the answers written out by hand.
"""
import math
from types import SimpleNamespace

import pytest

from orchestrator import OrchestratorError
from orchestrator.experiment import Times, fmu_times, resolve_experiment

GIVEN, SSD, FMUS, DEFAULT, MISSING = ("given", "the system's default experiment", "the FMUs' default experiments",
                                      "default", "missing")


@pytest.mark.parametrize("asked, system, fmus, expected, origin", [
    (Times(1, 5, 0.1), Times(2, 6, 0.2), {"A": Times(3, 7, 0.3)}, (1.0, 5.0, 0.1), (GIVEN, GIVEN, GIVEN)),
    (Times(), Times(2, 6, 0.2), {"A": Times(3, 7, 0.3)}, (2.0, 6.0, 0.2), (SSD, SSD, SSD)),
    (Times(), Times(), {"A": Times(3, 7, 0.3), "B": Times(3, 7, 0.3)}, (3.0, 7.0, 0.3), (FMUS, FMUS, FMUS)),
    (Times(None, 9), Times(None, None, 0.2), {"A": Times(None, 7), "B": Times()}, (0.0, 9.0, 0.2),
     (DEFAULT, GIVEN, SSD)),
    (Times(), Times(), {"A": Times(stop=4), "B": Times(step=0.5)}, (0.0, 4.0, 0.5), (DEFAULT, FMUS, FMUS)),
], ids=["the caller's", "the system's", "the FMUs'", "mixed", "an FMU each"])
def test_each_time_comes_from_the_first_that_gives_it(asked, system, fmus, expected, origin):
    experiment = resolve_experiment(asked, system, fmus, "S")
    assert (experiment.start, experiment.stop, experiment.step) == expected
    assert all(type(v) is float for v in expected)
    assert dict(experiment.origin) == dict(zip(("start", "stop", "step"), origin))
    assert experiment.problems == () and experiment.require() is experiment


@pytest.mark.parametrize("asked, fmus, step_noun, problems", [
    (Times(), {}, "macro step", [
        "S: no stop time: neither the system nor its FMUs have a default one; give one",
        "S: no step size: neither the system nor its FMUs have a default one; give one"]),
    (Times(), {"A.fmu": Times()}, "step", [
        "S: no stop time: the FMU has no default one; give one",
        "S: no step size: the FMU has no default one; give one"]),
    (Times(step=0.1), {"A": Times(stop=2), "B": Times(stop=3.5)}, "macro step", [
        "S: no stop time: the FMUs' default experiments disagree (A: 2, B: 3.5); give one"]),
    (Times(start=1, stop=1, step=0.1), {}, "macro step", [
        "S: stop time 1 s: the stop time must be after the start time 1 s"]),
    (Times(start=2, stop=1, step=0.1), {}, "macro step", [
        "S: stop time 1 s: the stop time must be after the start time 2 s"]),
    (Times(start=0, stop=1, step=0), {}, "step", ["S: step 0 s: the step must be positive and finite"]),
    (Times(start=0, stop=1, step=-0.1), {}, "macro step", ["S: step -0.1 s: the macro step must be positive and finite"]),
    (Times(start=0, stop=1, step=math.inf), {}, "macro step",
     ["S: step inf s: the macro step must be positive and finite"]),
    (Times(start=0, stop=1, step=math.nan), {}, "macro step",
     ["S: step nan s: the macro step must be positive and finite"]),
    (Times(start=0, stop=math.inf, step=0.1), {}, "macro step", ["S: stop time inf s: must be finite"]),
    (Times(start=-math.inf, stop=1, step=0.1), {}, "macro step", ["S: start time -inf s: must be finite"]),
    (Times(start=math.nan, stop=math.nan, step=math.nan), {}, "macro step", [
        "S: start time nan s: must be finite", "S: step nan s: the macro step must be positive and finite",
        "S: stop time nan s: must be finite"]),
], ids=["nothing", "one FMU without", "disagreeing FMUs", "stop at start", "stop before start", "zero step", "negative step",
        "infinite step", "nan step", "infinite stop", "infinite start", "all nan"])
def test_what_cannot_be_had_is_said_in_one_line_each(asked, fmus, step_noun, problems):
    # a system's step is its macro step unless the caller names it otherwise
    experiment = (resolve_experiment(asked, Times(), fmus, "S") if step_noun == "macro step" else
                  resolve_experiment(asked, Times(), fmus, "S", one_fmu=True))
    assert list(experiment.problems) == problems
    with pytest.raises(OrchestratorError) as first:
        experiment.require()
    assert str(first.value) == problems[0]


def test_one_fmus_times_come_from_its_default_experiment():
    experiment = resolve_experiment(Times(stop=2.0), Times(), {"A": Times(0.5, 9.0, 0.25)}, "A.fmu", one_fmu=True)
    assert (experiment.start, experiment.stop, experiment.step) == (0.5, 2.0, 0.25)
    assert dict(experiment.origin) == {"start": "the FMU's default experiment", "stop": GIVEN,
                                       "step": "the FMU's default experiment"}


def test_a_missing_time_is_none_and_said_missing():
    experiment = resolve_experiment(Times(), Times(), {"A": Times(step=0.1)}, "S")
    assert (experiment.start, experiment.stop, experiment.step) == (0.0, None, 0.1)
    assert experiment.origin["stop"] == MISSING


@pytest.mark.parametrize("default, times", [
    (None, Times()),
    (SimpleNamespace(startTime="0.5", stopTime="10", stepSize="1e-3"), Times(0.5, 10.0, 0.001)),
    (SimpleNamespace(startTime=None, stopTime="", stepSize="0.01"), Times(None, None, 0.01)),
])
def test_the_default_experiment_of_an_fmu(default, times):
    assert fmu_times(SimpleNamespace(defaultExperiment=default)) == times
