"""benchmarks/step_cost.py's way of measuring what the FMI layer, the glue and the engine cost alone (the README's
"frozen" row, and issue 12's account of where a step's time goes): with every core model's ``outputs`` and ``step``
frozen at their first answers, the FMUs of a co-simulation in this process answer the same at every step, each
instance its own; and the models are given back their methods however the block ends."""
import sys
from pathlib import Path

import numpy as np
import pytest

from truckapp.components import COMPONENTS

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from step_cost import CoSimulation, core_methods_replaced, first_answer  # noqa: E402

pytestmark = pytest.mark.fmu

ORIGINALS = {(spec.name, method): getattr(spec.model, method) for spec in COMPONENTS for method in ("outputs", "step")}


def test_frozen_core_models_make_every_output_of_the_co_simulation_constant(built_fmus):
    from orchestrator.observer import Recorder

    simulation = CoSimulation(stop=0.2)
    try:
        live, frozen = Recorder(), Recorder()
        simulation.execution.run([live], keep=True)
        with core_methods_replaced(first_answer):
            simulation.execution.run([frozen], keep=True)
    finally:
        simulation.close()
    changing = [n for n in live.result.dtype.names[1:] if np.ptp(live.result[n].astype(float)) > 0]
    assert len(changing) > 10 and {"TruckKinematics.x", "Inattention.area_max"} <= set(changing)   # they do move
    still = [n for n in changing if np.ptp(frozen.result[n][1:].astype(float)) > 0]
    assert still == []   # after the start, which the frozen answers may differ from


def test_the_models_get_their_methods_back_even_when_the_block_fails():
    with pytest.raises(RuntimeError), core_methods_replaced(lambda original, name, method: f"{name}.{method}"):
        assert COMPONENTS[0].model.step == f"{COMPONENTS[0].name}.step"
        raise RuntimeError("a measurement failed")
    assert {(spec.name, m): getattr(spec.model, m) for spec in COMPONENTS for m in ("outputs", "step")} == ORIGINALS


def test_a_frozen_method_answers_each_model_instance_with_its_own_first_answer():
    calls = []

    def outputs(model, state, inputs):
        calls.append((model, state))
        return (model.name, state)

    frozen = first_answer(outputs, "M", "outputs")
    a, b = type("Model", (), {"name": "a"})(), type("Model", (), {"name": "b"})()
    assert [frozen(a, 1, None), frozen(a, 2, None), frozen(b, 3, None), frozen(b, 4, None)] == [
        ("a", 1), ("a", 1), ("b", 3), ("b", 3)]
    assert calls == [(a, 1), (b, 3)]
