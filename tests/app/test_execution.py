"""Co-simulation of the project's SSP systems: against the plain loop, the main job's claims, failures."""
import dataclasses
import re

import numpy as np
import pytest

from truckapp.systems import SSP_MODELS
from orchestrator import OrchestratorError
from orchestrator.execution import Execution, RunConfig, simulate
from orchestrator.instance import FmuInstance, FmuModel, SlaveError
from orchestrator.observer import Recorder
from orchestrator.results import read_csv
from orchestrator.ssp import LinearTransformation, Parameter, read_system
from truckapp.kpi import run_kpis
from truckapp.components import COMPONENTS
from truckapp.system import CONNECTIONS, EVALUATION_ORDER, SCENARIOS, simulate_system

pytestmark = pytest.mark.fmu


def cosimulate(name, stop_time=None, **config):
    recorder = Recorder()
    simulate(read_system(SSP_MODELS / f"{name}.ssd"), RunConfig(stop_time=stop_time, **config), [recorder])
    return recorder.result


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_cosimulation_equals_the_plain_loop(built_fmus, name):
    result = cosimulate(name, stop_time=8.0)
    reference = simulate_system(SCENARIOS[name].config, 8.0, SCENARIOS[name].step)
    assert set(result.dtype.names) == set(reference.dtype.names)
    for column in reference.dtype.names:
        np.testing.assert_allclose(result[column].astype(float), reference[column].astype(float),
                                   rtol=1e-9, atol=1e-9, err_msg=column)


def test_cosimulation_from_a_start_time_equals_the_plain_loop_from_it(built_fmus):
    scenario = SCENARIOS["day_assisted"]   # every model starts from its initial state at 30 s, in both
    result = cosimulate("day_assisted", stop_time=32.0, start_time=30.0)
    reference = simulate_system(scenario.config, 32.0, scenario.step, start_time=30.0)
    assert reference["time"] == pytest.approx(30.0 + scenario.step * np.arange(101), abs=1e-12)
    for column in reference.dtype.names:
        np.testing.assert_allclose(result[column].astype(float), reference[column].astype(float),
                                   rtol=1e-9, atol=1e-9, err_msg=column)


def test_set_values_override_the_bindings(built_fmus):
    result = cosimulate("day_assisted", stop_time=2.0, values={"Driver.seed": "3", "AssistController.w_y": "0.2"})
    scenario = SCENARIOS["day_assisted"]
    config = scenario.config.replace(driver=dataclasses.replace(scenario.config.driver, seed=3),
                                     controller=dataclasses.replace(scenario.config.controller, w_y=0.2))
    reference = simulate_system(config, 2.0, scenario.step)
    np.testing.assert_allclose(result["TruckKinematics.y"], reference["TruckKinematics.y"], atol=1e-9)


def gauss_seidel_core(config, stop, step, order):
    """Gauss-Seidel written out over the core models, apart from the engine: at every step each component in
    ``order`` takes the newest outputs of the others, steps, and gives its outputs."""
    models = {c.name: c.model(config.of(c.name)) for c in COMPONENTS}
    states = {name: m.initial_state() for name, m in models.items()}
    inbound = {name: [(src, out, inp) for src, out, dst, inp in CONNECTIONS if dst == name] for name in models}

    def inputs_of(name, outputs):
        return models[name].Inputs(**{inp: getattr(outputs[src], out) for src, out, inp in inbound[name]})

    outputs = {}
    for name in EVALUATION_ORDER:  # consistent start values, as every algorithm initializes
        outputs[name] = models[name].outputs(states[name], inputs_of(name, outputs) if models[name].feedthrough
                                             else None)
    rows = [{n: getattr(outputs["TruckKinematics"], n) for n in ("x", "y")}]
    for k in range(int(round(stop / step))):
        t = k * step
        for name in order:
            inputs = inputs_of(name, outputs)
            states[name] = models[name].step(states[name], inputs, t, (k + 1) * step - t)
            outputs[name] = models[name].outputs(states[name], inputs)
        rows.append({n: getattr(outputs["TruckKinematics"], n) for n in ("x", "y")})
    return rows


def test_gauss_seidel_steps_the_components_one_after_another_on_the_newest_outputs(built_fmus):
    seidel = cosimulate("day_assisted", stop_time=5.0, algorithm="gauss-seidel")
    # the engine's connection order of this system (cycles cut at the first component listed)
    order = ["Driver", "Inattention", "AssistController", "TruckKinematics", "SteeringFeedback"]
    expected = gauss_seidel_core(SCENARIOS["day_assisted"].config, 5.0, 0.02, order)
    np.testing.assert_allclose(seidel["TruckKinematics.x"], [r["x"] for r in expected], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(seidel["TruckKinematics.y"], [r["y"] for r in expected], rtol=1e-9, atol=1e-9)
    jacobi = cosimulate("day_assisted", stop_time=5.0)
    assert np.max(np.abs(jacobi["TruckKinematics.x"] - seidel["TruckKinematics.x"])) > 1e-3  # another algorithm


@pytest.fixture(scope="module")
def paper_runs(built_fmus):
    return {name: run_kpis(cosimulate(name)) for name in ("day_unassisted", "day_assisted")}


def test_assistant_cuts_the_path_error_fivefold_and_keeps_the_lane(paper_runs):
    off, on = paper_runs["day_unassisted"], paper_runs["day_assisted"]
    assert off.rms_path_error >= 5.0 * on.rms_path_error
    assert on.time_out_of_lane == 0.0 and off.time_out_of_lane > 0.0


def test_assisted_lateral_acceleration_within_un_r79(paper_runs):
    assert paper_runs["day_assisted"].max_lateral_acceleration <= 2.5


def test_failure_midway_stops_the_run_and_keeps_the_results(built_fmus, tmp_path, monkeypatch):
    original = FmuInstance.do_step

    def failing(self, t, h):
        if self.name == "Inattention" and t >= 0.1 - 1e-12:
            self.time = t
            raise SlaveError(f"{self.name}: fmi2DoStep returned error at t = {t:g} s (test)")
        original(self, t, h)

    monkeypatch.setattr(FmuInstance, "do_step", failing)
    csv = tmp_path / "failing.csv"
    recorder = Recorder(["TruckKinematics.x", "Inattention.i_p"], csv)
    with pytest.raises(SlaveError, match=r"Inattention: fmi2DoStep returned error at t = 0.1 s"):
        simulate(read_system(SSP_MODELS / "day_assisted.ssd"), RunConfig(stop_time=1.0), [recorder])
    assert not csv.exists() and recorder.written == tmp_path / "failing.partial.csv"
    saved = read_csv(recorder.written)
    assert list(saved.dtype.names) == ["time", "TruckKinematics.x", "Inattention.i_p"]
    assert saved["time"][-1] == pytest.approx(0.1)  # the point the failing step started from


def test_non_finite_output_stops_the_run(built_fmus, tmp_path):
    system = read_system(SSP_MODELS / "day_assisted.ssd")
    huge = LinearTransformation(factor=1e308)  # x overflows to inf once the truck has moved
    connections = tuple(dataclasses.replace(k, transformation=huge)
                        if (k.start, k.end) == ("TruckKinematics.x", "AssistController.x") else k
                        for k in system.connections)
    system = system.with_root(connections=connections)
    recorder = Recorder(["AssistController.u_ref"], tmp_path / "nan.csv")
    with pytest.raises(SlaveError, match=r"AssistController\.\w+ became (nan|inf|-inf) at t = 0.02 s"):
        simulate(system, RunConfig(stop_time=1.0), [recorder])
    assert len(read_csv(tmp_path / "nan.partial.csv")) == 1


@pytest.mark.parametrize("values, message", [
    ({"Driver.nope": "1"}, "component 'Driver' (Driver.fmu) has no variable 'nope'"),
    ({"Nobody.seed": "1"}, "no component or system connector 'Nobody.seed'"),
    ({"Driver.u_h": "1"}, "'Driver.u_h' is an output with initial calculated; only inputs and variables with "
                          "initial exact or approx can be set"),
    ({"Driver.seed": "two"}, "'two' is not a valid Integer"),
])
def test_bad_set_values(built_fmus, values, message):
    with pytest.raises(OrchestratorError, match=re.escape(message)):
        Execution(read_system(SSP_MODELS / "day_assisted.ssd"), RunConfig(values=values)).close()


@pytest.mark.parametrize("config, message", [
    (RunConfig(step=0.0), "the macro step must be positive"),
    (RunConfig(step=-0.02), "the macro step must be positive"),
    (RunConfig(stop_time=-1.0), "must be after the start time"),
    (RunConfig(algorithm="newton"), "unknown algorithm 'newton'"),
])
def test_bad_run_config(built_fmus, config, message):
    with pytest.raises(OrchestratorError, match=message):
        Execution(read_system(SSP_MODELS / "day_assisted.ssd"), config).close()


def day_system():
    return read_system(SSP_MODELS / "day_assisted.ssd")


def with_connection(system, old_end, **changes):
    return system.with_root(connections=tuple(
        dataclasses.replace(k, **changes) if k.end == old_end else k for k in system.connections))


def test_missing_fmu(built_fmus):
    system = day_system()
    components = tuple(dataclasses.replace(c, source="../build/fmus/Gone.fmu") if c.name == "Driver" else c
                       for c in system.components)
    with pytest.raises(OrchestratorError, match=r"day_assisted.ssd, line \d+: component 'Driver': FMU "
                                                r"'../build/fmus/Gone.fmu' not found"):
        Execution(system.with_root(elements=components))


@pytest.mark.parametrize("end, changes, message", [
    ("Driver.u", dict(start_connector="speed"), "connection TruckKinematics.speed -> Driver.u: component "
                                                "'TruckKinematics' (TruckKinematics.fmu) has no variable 'speed'"),
    ("SteeringFeedback.warning", dict(start_element="Inattention", start_connector="i_p"),
     "connection Inattention.i_p -> SteeringFeedback.warning: connects a Real to a Boolean"),
    ("Driver.u", dict(end_connector="u_h", end_element="Driver"),
     "connection TruckKinematics.u -> Driver.u_h: connects two sources of data (output and output)"),
])
def test_bad_connections(built_fmus, end, changes, message):
    with pytest.raises(OrchestratorError, match=re.escape(message)):
        Execution(with_connection(day_system(), end, **changes))


def test_unconnected_input_without_start_value(built_fmus, monkeypatch):
    system = day_system()
    system = system.with_root(connections=tuple(k for k in system.connections if k.end != "Driver.u"))
    original = FmuModel.__init__

    def no_start(self, *args):
        original(self, *args)
        for v in self.description.modelVariables:
            if v.name == "u" and self.description.modelName == "Driver":
                v.start = None

    monkeypatch.setattr(FmuModel, "__init__", no_start)
    with pytest.raises(OrchestratorError, match=r"input 'Driver.u' is not connected and has no start value"):
        Execution(system)


def test_unknown_parameter_in_a_parameter_file(built_fmus, tmp_path):
    system = day_system()
    driver = system.component("Driver")
    binding = driver.bindings[0]
    bad = dataclasses.replace(binding, parameter_set=dataclasses.replace(
        binding.parameter_set, parameters=binding.parameter_set.parameters + (Parameter("agility", "Real", 1.0),)))
    components = tuple(dataclasses.replace(c, bindings=(bad,)) if c.name == "Driver" else c for c in system.components)
    message = r"driver.ssv: parameter 'agility': component 'Driver' \(Driver.fmu\) has no variable 'agility'"
    with pytest.raises(OrchestratorError, match=message):  # strict, as the project runs its own systems
        Execution(system.with_root(elements=components), RunConfig(strict=True))
    lenient = Execution(system.with_root(elements=components))  # SSP 5.6.1: ignored, and said
    assert [re.search(message, text) is not None and text.endswith("ignored (SSP 5.6.1)")
            for who, text in lenient.warnings()] == [True]
    lenient.close()
