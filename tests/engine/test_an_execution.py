"""An execution's life on small native FMUs: what observers are told, runs again, kept instances, values,
non-finite outputs, loop settings, and what an execution says before it ran.

Each expectation is worked out by hand from the C of the FMUs below.
"""
import math
import re
import shutil
import threading
import time
import warnings
import zipfile

import numpy as np
import pytest

from cfmu import CModel, Var, build, with_description
from orchestrator import OrchestratorError
from orchestrator.execution import Execution, RunConfig
from orchestrator.instance import FmuModel
from orchestrator.observer import Observer, Recorder
from orchestrator.ssp import read_system
from ssd_text import component, connection, connectors, ssd, values

CLOCK = CModel("Clock", [Var("y", causality="output")], outputs="V(y) = t;", dependencies={})
# y = k u + c at once
AFFINE = CModel("Affine", [Var("u", causality="input", start=0.0), Var("k", causality="parameter", start=1.0),
                           Var("c", causality="parameter", start=0.0), Var("y", causality="output")],
                outputs="V(y) = V(k) * V(u) + V(c);", dependencies={"y": ["u"]})
INTEGRATOR = CModel("Integrator", [Var("u", causality="input", start=1.0),
                                   Var("x", causality="output", initial="exact", start=0.0)],
                    step="V(x) += h * V(u);", dependencies={"x": []})
NAN_LATER = CModel("NanLater", [Var("ok", causality="output"), Var("y", causality="output")],
                   outputs="V(ok) = 1.0; V(y) = t > 0.25 ? NAN : 1.0;", dependencies={"ok": [], "y": []})
NAN_AT_ONCE = CModel("NanAtOnce", [Var("y", causality="output")], outputs="V(y) = INFINITY;", dependencies={})
HUGE = CModel("Huge", [Var("a", causality="output"), Var("b", causality="output")],
              outputs="V(a) = 1e308; V(b) = 1e308;", dependencies={"a": [], "b": []})
ENDING = CModel("Ending", [Var("n", "Integer", "output", initial="exact", start=0)],
                step="if (t + h > 0.35) { m->v.terminated = 1; return fmi2Discard; }\n    V(n) += 1;",
                dependencies={"n": []})
COUNTER = CModel("Counter", [Var("n", "Integer", "output", initial="exact", start=1)], step="V(n) += 1;",
                 dependencies={"n": []})
INT_COPY = CModel("IntCopy", [Var("i", "Integer", "input", start=0), Var("y", causality="output")],
                  outputs="V(y) = V(i);", dependencies={"y": ["i"]})
TIMELESS = CModel("Timeless", [Var("y", causality="output")], outputs="V(y) = 1.0;", dependencies={},
                  stop_time=None)
# logs a warning at its first step
CAREFUL = CModel("Careful", [Var("y", causality="output")], outputs="V(y) = 1.0;",
                 step='if (t == 0.0) say(m, fmi2Warning, "a first step");', dependencies={"y": []})
# a String output that depends on a Real input, and a String input that no output depends on
SPEAKER = CModel("Speaker", [Var("u", causality="input", start=0.0), Var("word", "String", "output")],
                 outputs='snprintf(V(word), 256, "%g", V(u));', dependencies={"word": ["u"]})
LISTENER = CModel("Listener", [Var("heard", "String", "input", start=""), Var("count", causality="output")],
                  outputs="V(count) = 2.0;", dependencies={"count": []})
# a String output in UTF-8 ("été"), then a byte that is no UTF-8
UTF8 = CModel("Utf8", [Var("word", "String", "output")], outputs='strcpy(V(word), "\\xc3\\xa9t\\xc3\\xa9 \\xff");',
              dependencies={"word": []})
# y = k u + c once initialized, y = c in initialization mode: a loop of two converges there and may diverge after
PHASED = CModel("Phased", AFFINE.variables, outputs="V(y) = (m->v.phase == STEPPING ? V(k) : 0.0) * V(u) + V(c);",
                dependencies={"y": ["u"]})
# the stop time the importer gave at setup (NAN if none)
STOP_SEEN = CModel("StopSeen", [Var("stop", causality="output")], outputs="V(stop) = m->v.stop;", dependencies={})
MODELS = (UTF8, PHASED, STOP_SEEN, CAREFUL, SPEAKER, LISTENER, CLOCK, AFFINE, INTEGRATOR, NAN_LATER, NAN_AT_ONCE, HUGE, ENDING, COUNTER, INT_COPY, TIMELESS)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fmus")
    return [build(m, folder) for m in MODELS]


@pytest.fixture
def folder(tmp_path, fmus):
    for path in fmus:
        shutil.copy(path, tmp_path / path.name)
    return tmp_path


def system(folder, elements, connections="", experiment='<ssd:DefaultExperiment startTime="0" stopTime="1"/>',
           system_connectors=""):
    return ssd(folder, f'''
    <ssd:System name="Root">{system_connectors}
      <ssd:Elements>{elements}</ssd:Elements>
      {f"<ssd:Connections>{connections}</ssd:Connections>" if connections else ""}
    </ssd:System>{experiment}''')


class Log(Observer):
    """What an observer is told: the points (k, t) and the end (k, error)."""

    def __init__(self):
        self.points, self.end = [], None

    def observed(self, k, t):
        self.points.append((k, t))

    def finished(self, k_last, error):
        self.end = (k_last, error)


@pytest.fixture
def prepared():
    """Execution(read_system(path), RunConfig(**config)), closed after the test."""
    made = []

    def prepare(path, times_required=True, **config):
        made.append(Execution(read_system(path), RunConfig(**config), times_required))
        return made[-1]
    yield prepare
    for execution in made:
        execution.close()


def chain(folder):
    # Clock.y -> A.u (k = 2), A.y -> B.u (k = 3), B.y -> C.u (k = 5)
    gains = "".join(component(n, "Affine", bindings=values(("k", "Real", k, ""))) for n, k in
                    (("A", 2), ("B", 3), ("C", 5)))
    return system(folder, component("Clock", "Clock") + gains,
                  connection("Clock.y", "A.u") + connection("A.y", "B.u") + connection("B.y", "C.u"))


def loop(folder, k_a=2.0, k_b=1.5):
    # A.y = k_a u + 1 -> B.u, B.y = k_b u -> A.u: the fixed point y_A = 1 / (1 - k_a k_b), diverging for k_a k_b > 1
    return system(folder, component("A", "Affine", bindings=values(("k", "Real", k_a, ""), ("c", "Real", 1, ""))) +
                  component("B", "Affine", bindings=values(("k", "Real", k_b, ""))),
                  connection("A.y", "B.u") + connection("B.y", "A.u"))


# -- what observers are told -------------------------------------------------------------------

def test_observers_are_told_every_point_at_its_time_and_the_last_step(folder, prepared):
    log = Log()
    execution = prepared(system(folder, component("Clock", "Clock")), start_time=0.5, stop_time=1.0, step=0.1)
    assert execution.run([log]) == 5
    assert [k for k, _ in log.points] == [0, 1, 2, 3, 4, 5]
    assert [t for _, t in log.points] == pytest.approx([0.5, 0.6, 0.7, 0.8, 0.9, 1.0], abs=1e-12)
    assert log.end == (5, None)


def test_an_observer_that_cannot_prepare_ends_the_ones_before_and_nothing_is_instantiated(folder, prepared):
    class Refusing(Observer):
        def prepare(self, execution):
            raise OrchestratorError("cannot")

    log, execution = Log(), prepared(system(folder, component("Clock", "Clock")))
    with pytest.raises(OrchestratorError, match="cannot") as raised:
        execution.run([log, Refusing()])
    assert log.end == (0, raised.value) and execution.instances == []


@pytest.fixture
def instances_made(monkeypatch):
    """The instances the executions of a test make, in order (they keep their FMUs' messages when freed)."""
    made, instantiate = [], FmuModel.instantiate
    monkeypatch.setattr(FmuModel, "instantiate", lambda model, name: made.append(instantiate(model, name)) or made[-1])
    return made


def errors_logged(instance) -> list[str]:
    return [text for _, status, text in instance.log.messages if status == "error"]


def test_an_output_not_finite_at_the_start_fails_the_initialization_at_the_start_time(folder, prepared):
    log = Log()
    execution = prepared(system(folder, component("N", "NanAtOnce")), start_time=0.5, stop_time=1.0, step=0.1)
    with pytest.raises(OrchestratorError, match=r": initialization failed: N\.y became inf at t = 0\.5 s$") as raised:
        execution.run([Recorder(), log])   # outputs that are read: those recorded and those connected
    assert log.points == [] and log.end == (0, raised.value)


def test_an_output_becoming_nan_is_named_with_the_time_and_the_observers_know_the_step(folder, prepared):
    log = Log()
    execution = prepared(system(folder, component("N", "NanLater")), step=0.1)
    with pytest.raises(OrchestratorError, match=r"^N\.y became nan at t = 0\.3 s$") as raised:
        execution.run([Recorder(), log])
    assert [k for k, _ in log.points] == [0, 1, 2] and log.end == (3, raised.value)


def test_finite_outputs_whose_sum_overflows_run_without_a_warning(folder, prepared):
    recorder = Recorder()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert prepared(system(folder, component("H", "Huge")), step=0.5).run([recorder]) == 2
    assert list(recorder.result["H.a"]) == [1e308] * 3


# -- runs again, and kept instances ----------------------------------------------------------------

def test_a_run_without_observers_runs(folder, prepared):
    assert prepared(chain(folder), step=0.25).run() == 4


def test_kept_instances_are_reset_for_the_next_run_not_made_again(folder, prepared):
    execution = prepared(system(folder, component("I", "Integrator")), step=0.25)
    first, second = Recorder(), Recorder()
    execution.run([first], keep=True)
    kept = list(execution.instances)
    execution.run([second], keep=True)
    assert execution.instances == kept and len(kept) == 1
    assert list(first.result["I.x"]) == list(second.result["I.x"]) == [0.0, 0.25, 0.5, 0.75, 1.0]
    execution.run([Recorder()])
    assert execution.instances == []   # not kept unless asked


def test_an_instance_reset_is_back_where_it_was_instantiated_and_is_freed_without_being_terminated(folder):
    model = FmuModel(folder / "Integrator.fmu")
    instance = model.instantiate("I")
    instance.setup(0.0, 1.0)
    instance.enter_initialization()
    instance.exit_initialization()
    instance.do_step(0.0, 0.5)
    instance.reset()
    assert (instance.state, instance.time) == ("instantiated", None)
    instance.free()   # fmi2Terminate is not allowed in the instantiated state: the C FMU would say so
    assert instance.state == "freed" and errors_logged(instance) == []
    model.close()


def test_kept_instances_serve_runs_that_record_otherwise_without_being_made_again(folder, prepared):
    execution = prepared(chain(folder), step=0.5)
    execution.run([], keep=True)
    kept = list(execution.instances)
    everything, one, none = Recorder(), Recorder(["B.y"]), Recorder([])
    for recorder in (everything, one, none, Recorder(["A.u", "C.y"])):
        execution.run([recorder], keep=True)
        assert execution.instances == kept
    t = np.array([0.0, 0.5, 1.0])
    assert list(everything.result["C.y"]) == list(30 * t) and list(everything.result["A.y"]) == list(2 * t)
    assert one.result.dtype.names == ("time", "B.y") and list(one.result["B.y"]) == list(6 * t)
    assert none.result.dtype.names == ("time",) and list(none.result["time"]) == list(t)
    execution.run([one, Recorder(["Clock.y"])], keep=True)   # two observers: what both want is read
    assert list(one.result["B.y"]) == list(6 * t) and execution.instances == kept


def test_instances_are_not_kept_after_a_failure_or_a_termination(folder, prepared):
    failing = prepared(system(folder, component("N", "NanLater")), step=0.1)
    with pytest.raises(OrchestratorError):
        failing.run([Recorder()], keep=True)
    assert failing.instances == []
    ending = prepared(system(folder, component("E", "Ending")), step=0.1)
    assert ending.run([Recorder()], keep=True) == 3
    assert ending.terminated is not None and ending.instances == []


def test_a_kept_run_after_a_terminated_one_is_not_terminated(folder, prepared):
    execution = prepared(system(folder, component("E", "Ending")), step=0.1)
    execution.run([Recorder()])
    assert execution.terminated is not None
    short = prepared(system(folder, component("E", "Ending")), step=0.1, stop_time=0.3)
    assert short.run([Recorder()], keep=True) == 3 and short.terminated is None and len(short.instances) == 1


def test_the_values_of_a_run_go_over_those_of_the_configuration(folder, prepared):
    execution = prepared(chain(folder), step=0.5, values={"A.k": 7.0})
    configured, given = Recorder(["C.y"]), Recorder(["C.y"])
    execution.run([configured])
    execution.run([given], values={"A.k": 11.0})
    assert list(configured.result["C.y"]) == pytest.approx([0.0, 52.5, 105.0])   # t * 7 * 3 * 5
    assert list(given.result["C.y"]) == pytest.approx([0.0, 82.5, 165.0])        # t * 11 * 3 * 5


# -- what is recorded --------------------------------------------------------------------------

def test_every_input_and_output_of_a_chain_is_recorded_where_it_is(folder, prepared):
    names = ["Clock.y", "A.u", "A.y", "B.u", "B.y", "C.u", "C.y"]
    recorder = Recorder(names)
    prepared(chain(folder), step=0.5).run([recorder])
    t = np.array([0.0, 0.5, 1.0])
    for name, expected in zip(names, (t, t, 2 * t, 2 * t, 6 * t, 6 * t, 30 * t)):
        assert list(recorder.result[name]) == pytest.approx(list(expected), abs=1e-12), name


def test_recording_one_output_still_reads_the_outputs_the_connections_need(folder, prepared):
    recorder = Recorder(["C.y"])
    prepared(chain(folder), step=0.5).run([recorder])
    assert list(recorder.result["C.y"]) == pytest.approx([0.0, 15.0, 30.0])


def test_a_variable_named_twice_is_recorded_once(folder, prepared, tmp_path):
    recorder = Recorder(["C.y", "A.y", "C.y"], csv_path=tmp_path / "r.csv")
    prepared(chain(folder), step=0.5).run([recorder])
    assert recorder.result.dtype.names == ("time", "C.y", "A.y")
    assert list(recorder.result["C.y"]) == pytest.approx([0.0, 15.0, 30.0])
    assert (tmp_path / "r.csv").read_text().splitlines()[0] == '"time","C.y","A.y"'


def test_a_root_output_is_recorded_through_the_transformation_of_its_connection(folder, prepared):
    path = system(folder, component("Clock", "Clock"),
                  connection("Clock.y", "shown", '<ssc:LinearTransformation factor="2" offset="1"/>'),
                  system_connectors=connectors(("shown", "output", "Real", "")))
    recorder = Recorder(["shown"])
    prepared(path, step=0.5).run([recorder])
    assert list(recorder.result["shown"]) == pytest.approx([1.0, 2.0, 3.0])


def test_an_integer_connection_through_a_mapping_table(folder, prepared):
    table = ('<ssc:IntegerMappingTransformation><ssc:MapEntry source="1" target="10"/>'
             '<ssc:MapEntry source="2" target="20"/><ssc:MapEntry source="3" target="30"/>'
             '</ssc:IntegerMappingTransformation>')
    path = system(folder, component("N", "Counter") + component("Copy", "IntCopy"), connection("N.n", "Copy.i", table))
    recorder = Recorder(["N.n", "Copy.y"])
    prepared(path, step=0.5).run([recorder])
    assert list(recorder.result["N.n"]) == [1, 2, 3]
    assert list(recorder.result["Copy.y"]) == [10.0, 20.0, 30.0]


def test_no_warning_of_unrecorded_outputs_when_every_output_can_be_recorded(folder, prepared):
    execution = prepared(chain(folder), step=0.5)
    execution.run([Recorder()])
    assert execution.warnings() == []


def test_a_recorded_variable_that_does_not_exist_is_named(folder, prepared):
    with pytest.raises(OrchestratorError, match=r"^recorded variable: component 'A' \(Affine\.fmu\) has no variable 'nothing'$"):
        prepared(chain(folder), step=0.5).run([Recorder(["A.nothing"])])


# -- before a run --------------------------------------------------------------------------------

def test_an_execution_that_has_not_run_has_no_statistics_warnings_or_termination(folder, prepared):
    execution = prepared(chain(folder), step=0.5)
    assert execution.loop_statistics == (0, 0, 0)
    assert execution.warnings() == [] and execution.terminated is None


def test_without_a_stop_time_an_execution_is_refused_unless_times_are_not_required(folder, prepared):
    path = system(folder, component("T", "Timeless"), experiment="")
    with pytest.raises(OrchestratorError, match="stop time"):
        prepared(path)
    execution = prepared(path, times_required=False)
    assert execution.experiment.problems
    with pytest.raises(OrchestratorError, match="stop time"):
        execution.run([Recorder()])


def test_the_times_of_the_configuration_go_over_the_defaults(folder, prepared):
    execution = prepared(system(folder, component("Clock", "Clock")), start_time=0.2, stop_time=0.6, step=0.2)
    assert (execution.start_time, execution.stop_time, execution.step, execution.n_steps) == (0.2, 0.6, 0.2, 2)


def test_a_binding_that_matches_nothing_is_a_warning_or_with_strict_an_error(folder, prepared):
    path = system(folder, component("A", "Affine", bindings=values(("nothing", "Real", 1, ""))))
    warnings_of_the_engine = prepared(path).warnings()
    assert len(warnings_of_the_engine) == 1 and warnings_of_the_engine[0][0] == ""   # who: the engine
    assert "'nothing'" in warnings_of_the_engine[0][1]
    with pytest.raises(OrchestratorError, match="nothing"):
        prepared(path, strict=True)


# -- algebraic loops ------------------------------------------------------------------------------

def test_a_loop_is_told_apart_from_a_cycle_through_a_state(folder, prepared):
    through_state = system(folder, component("I", "Integrator") + component("A", "Affine"),
                           connection("I.x", "A.u") + connection("A.y", "I.u"))
    assert prepared(through_state, step=0.5).cycles == []
    assert prepared(loop(folder), step=0.5).cycles == [["A", "B"]]


def test_the_loop_settings_of_the_configuration_are_used(folder, prepared):
    execution = prepared(loop(folder), start_time=0.5, stop_time=1.0, step=0.5, loop_iterations=3)
    with pytest.raises(OrchestratorError, match=r"did not converge at t = 0\.5 s: after 3 iterations A\.u, B\.u"):
        execution.run([Recorder()])


@pytest.mark.parametrize("settings, message", [
    (dict(loop_iterations=1), r"^loop_iterations = 1: at least 2 \(a loop has converged when two iterations agree\)$"),
    (dict(loop_iterations=0), r"^loop_iterations = 0: at least 2"),
    (dict(loop_iterations=2.5), r"^loop_iterations = 2.5: at least 2"),
    (dict(loop_tolerance=-1e-9), r"^loop_tolerance = -1e-09: must be finite and not negative$"),
    (dict(loop_tolerance=math.nan), r"^loop_tolerance = nan: must be finite and not negative$"),
    (dict(loop_tolerance=math.inf), r"^loop_tolerance = inf: must be finite and not negative$"),
])
def test_loop_settings_that_cannot_converge_are_refused(folder, prepared, settings, message):
    # with one iteration or none a loop could only ever fail, after the run had started
    with pytest.raises(OrchestratorError, match=message):
        prepared(loop(folder), step=0.5, **settings)


def test_the_least_loop_settings_that_can_converge_are_taken(folder, prepared):
    # with k_b = 0 the second iteration repeats the first exactly: two iterations and no tolerance suffice
    recorder = Recorder(["A.y", "B.u"])
    execution = prepared(loop(folder, 0.5, 0.0), step=0.5, loop_iterations=2, loop_tolerance=0.0)
    execution.run([recorder])
    assert list(recorder.result["A.y"]) == list(recorder.result["B.u"]) == [1.0, 1.0, 1.0]
    solves, iterations, most = execution.loop_statistics
    assert solves >= 3 and iterations == 2 * solves and most == 2   # every solve took the two iterations


def test_a_converging_loop_reaches_its_fixed_point_within_the_tolerance_asked_for(folder, prepared):
    # y_A = 1 / (1 - 0.25) = 4/3; each iteration shrinks the error by k_a k_b = 1/4
    loose, tight = Recorder(["A.y"]), Recorder(["A.y"])
    prepared(loop(folder, 0.5, 0.5), step=0.5, loop_tolerance=1e-2).run([loose])
    prepared(loop(folder, 0.5, 0.5), step=0.5, loop_tolerance=1e-12).run([tight])
    assert tight.result["A.y"][0] == pytest.approx(4.0 / 3.0, abs=1e-11)
    assert 1e-5 < abs(loose.result["A.y"][0] - 4.0 / 3.0) < 1e-1


def test_the_warnings_an_fmu_logs_are_told_with_its_name_after_the_engines(folder, prepared):
    path = system(folder, component("C", "Careful") + component("A", "Affine", bindings=values(("nothing", "Real", 1, ""))))
    execution = prepared(path, step=0.5)
    execution.run([Recorder()])
    who = [w for w, _ in execution.warnings()]
    assert who == ["", "C"] and execution.warnings()[1][1] == "a first step"


def test_a_string_connection_feeds_at_once_whatever_the_fmu_declares(folder, prepared):
    # Speaker.word depends on Speaker.u at once; Listener declares that nothing depends on its String input,
    # and a String input is taken to feed at once all the same: a loop of the two
    path = system(folder, component("Speaker", "Speaker") + component("Listener", "Listener"),
                  connection("Speaker.word", "Listener.heard") + connection("Listener.count", "Speaker.u"))
    execution = prepared(path, step=0.5)
    assert execution.cycles == [["Speaker", "Listener"]]
    recorder = Recorder(["Speaker.word", "Listener.count"])
    execution.run([recorder])
    assert list(recorder.result["Speaker.word"]) == ["2", "2", "2"]


def test_a_string_output_is_read_as_utf8_and_a_byte_that_is_none_as_the_replacement_character(folder, prepared):
    recorder = Recorder()
    prepared(system(folder, component("W", "Utf8")), step=0.5).run([recorder])
    assert list(recorder.result["W.word"]) == ["\u00e9t\u00e9 \ufffd"] * 3


# -- what an execution gives the FMUs, and what it asks of them ---------------------------------------------

def test_the_times_of_the_ssd_go_over_those_of_the_fmus(folder, prepared):
    # the FMU says 0 to 1 s at 0.1 s; the SSD 0.2 to 0.6 s at 0.2 s (the step in OSP's annotation)
    experiment = '''<ssd:DefaultExperiment startTime="0.2" stopTime="0.6"><ssd:Annotations>
        <ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm
          xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"><osp:FixedStepAlgorithm baseStepSize="0.2"/>
        </osp:Algorithm></ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment>'''
    execution = prepared(system(folder, component("Clock", "Clock"), experiment=experiment))
    assert (execution.start_time, execution.stop_time, execution.step, execution.n_steps) == (0.2, 0.6, 0.2, 2)


def test_every_fmu_is_given_the_stop_time_of_the_run(folder, prepared):
    recorder = Recorder()
    prepared(system(folder, component("S", "StopSeen")), stop_time=0.6, step=0.2).run([recorder])
    assert list(recorder.result["S.stop"]) == [0.6] * 4


def without_start(fmu, variable, into):
    """A copy of ``fmu`` whose model description gives ``variable`` no start value (as a careless exporter might)."""
    def edit(text):
        at = text.index(f'name="{variable}"')
        end = text.index("</ScalarVariable>", at)
        return text[:at] + re.sub(r' start="[^"]*"', "", text[at:end]) + text[end:]
    return with_description(fmu, edit, into / f"{fmu.stem}NoStart.fmu")


@pytest.mark.parametrize("bindings, outcome", [
    ("", "input 'A.u' is not connected and has no start value"),
    (values(("u", "Real", 3, "")), 3.0),   # y = k u + c = 3
])
def test_an_input_without_start_must_be_connected_or_given_a_value(folder, prepared, bindings, outcome):
    without_start(folder / "Affine.fmu", "u", folder)
    path = system(folder, component("A", "AffineNoStart", bindings=bindings))
    if isinstance(outcome, str):
        with pytest.raises(OrchestratorError) as refused:
            prepared(path, step=0.5)
        assert str(refused.value) == f"{path}: {outcome}"
    else:
        recorder = Recorder(["A.y"])
        prepared(path, step=0.5).run([recorder])
        assert list(recorder.result["A.y"]) == [outcome] * 3


def test_instances_left_in_initialization_mode_are_freed_without_being_terminated(folder, prepared, instances_made):
    # k_a k_b = 3 also in initialization mode: the exchange there diverges, before fmi2ExitInitializationMode
    with pytest.raises(OrchestratorError, match=r"did not converge at t = 0 s"):
        prepared(loop(folder), step=0.5).run()
    assert [i.state for i in instances_made] == ["freed", "freed"]
    assert [errors_logged(i) for i in instances_made] == [[], []]   # fmi2Terminate is not allowed there


def test_a_loop_that_diverges_once_initialized_fails_the_initialization_at_the_start_time(folder, prepared):
    # in initialization mode y_A = 1, y_B = 0 at once; after it k_a k_b = 3: the exchange before the first step diverges
    path = system(folder, component("A", "Phased", bindings=values(("k", "Real", 2, ""), ("c", "Real", 1, ""))) +
                  component("B", "Phased", bindings=values(("k", "Real", 1.5, ""))),
                  connection("A.y", "B.u") + connection("B.y", "A.u"))
    log = Log()
    with pytest.raises(OrchestratorError, match=r"did not converge at t = 0\.5 s: after \d+ iterations A\.u, B\.u"):
        prepared(path, start_time=0.5, stop_time=1.0, step=0.25).run([log])
    assert log.points == []


def test_an_fmu_that_is_not_one_is_named_as_the_archive_member_it_came_from(folder, tmp_path, prepared):
    path = system(folder, component("C", "resources/Clock") + component("B", "resources/Broken"))
    archive = tmp_path / "bad.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        z.write(path, "SystemStructure.ssd")
        z.write(folder / "Clock.fmu", "resources/Clock.fmu")
        z.writestr("resources/Broken.fmu", "not a zip archive")
    member = re.escape(f"{archive}:resources/Broken.fmu")
    with pytest.raises(OrchestratorError, match=rf"^{member}: not a readable FMU"):
        prepared(archive, step=0.5)


# -- other threads -------------------------------------------------------------------------------

@pytest.mark.parametrize("fmi_version, real", [(2, "Real"), (3, "Float64")])
def test_other_threads_run_while_a_native_fmu_steps(tmp_path, prepared, fmi_version, real):
    # each step sleeps 60 ms in C: a thread ticking every millisecond ticks about 60 times per step while the
    # step lets the interpreter go (more than 5 even if a busy machine wakes it only every 12 ms), and about once
    # per step if the engine's call held it (a pythonfmu FMU's may)
    sleeper = CModel("Sleeper", [Var("y", real, causality="output")], outputs="V(y) = t;",
                     step="extern int usleep(unsigned int); usleep(60000);", dependencies={"y": []},
                     fmi_version=fmi_version)
    build(sleeper, tmp_path)
    execution = prepared(system(tmp_path, component("S", "Sleeper")), stop_time=0.5, step=0.1)
    ticks, done = [0], threading.Event()

    def tick():
        while not done.is_set():
            ticks[0] += 1
            time.sleep(0.001)
    ticker = threading.Thread(target=tick)
    ticker.start()
    try:
        steps = execution.run()
    finally:
        done.set()
        ticker.join()
    assert steps == 5
    assert ticks[0] > 5 * steps


# -- an FMU that fails --------------------------------------------------------------------------

@pytest.mark.parametrize("fmi_version, real", [(2, "Real"), (3, "Float64")])
def test_an_input_the_fmu_discards_ends_the_run_naming_it(tmp_path, prepared, fmi_version, real):
    # FMI 2.0 2.1.3 allows fmi2Discard from fmi2SetReal: "the master has to decide if the simulation run can be
    # continued"; this master does not continue (an input the FMU did not take would be silently wrong)
    build(CLOCK, tmp_path)
    p = f"fmi{fmi_version}"
    fussy = CModel("Fussy", [Var("u", real, causality="input", start=0.0), Var("y", real, causality="output")],
                   outputs="V(y) = V(u);", dependencies={"y": ["u"]}, fmi_version=fmi_version,
                   set_check=f'if (V(u) > 0.3) {{ say(m, {p}Discard, "u above 0.3 is not taken"); return {p}Discard; }}')
    build(fussy, tmp_path)
    log = Log()
    with pytest.raises(OrchestratorError) as failed:
        prepared(system(tmp_path, component("C", "Clock") + component("F", "Fussy"), connection("C.y", "F.u")),
                 step=0.25).run([log])
    assert str(failed.value) == f"F: {p}Set{real} returned discard at t = 0.5 s (u above 0.3 is not taken)"
    assert [k for k, _ in log.points] == [0, 1]


@pytest.mark.parametrize("fmi_version, real", [(2, "Real"), (3, "Float64")])
def test_an_instance_that_answered_an_error_is_freed_without_being_terminated(tmp_path, prepared, instances_made,
                                                                             fmi_version, real):
    # after fmi2Error (fmi3Error) the instance may only be freed (or reset): the C FMU refuses anything else, with a
    # message; only after Fatal may nothing be called
    failing = CModel("Failing", [Var("y", real, causality="output")], outputs="V(y) = t;", dependencies={"y": []},
                     fmi_version=fmi_version, defects={"do-step-error"})
    build(failing, tmp_path)
    made = instances_made
    execution = prepared(system(tmp_path, component("F", "Failing")), stop_time=1.0, step=0.1)
    # the reason is the FMU's (FMI 2.0 allows asking fmi2Terminated only after fmi2Discard: the C FMU refuses)
    with pytest.raises(OrchestratorError, match=r"^F: fmi[23]DoStep returned error at t = 0.5 s \(the step is refused\)$"):
        execution.run()
    assert [i.state for i in made] == ["freed"] and execution.instances == []
    assert errors_logged(made[0]) == ["the step is refused"]


# -- what the steps promise ------------------------------------------------------------------------

@pytest.mark.parametrize("fmi_version", [2, 3])
def test_every_step_promises_that_no_earlier_state_will_be_set(tmp_path, prepared, fmi_version):
    # the engine never goes back, so each doStep says noSetFMUStatePriorToCurrentPoint: an FMU may then drop
    # the history it would keep for a rollback (the C FMU's output is the flag of its last step)
    promising = CModel("Promising", [Var("promised", "Boolean", "output", initial="exact", start=False)],
                       step="V(promised) = m->no_set_prior;", dependencies={"promised": []}, fmi_version=fmi_version)
    build(promising, tmp_path)
    recorder = Recorder()
    assert prepared(system(tmp_path, component("P", "Promising")), step=0.25).run([recorder]) == 4
    assert recorder.result["P.promised"].tolist() == [False, True, True, True, True]
