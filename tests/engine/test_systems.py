"""What the SSP standard allows, on small native FMUs: hierarchy, parameters, units, types, loops, stopping, files.

Every system here is an SSD written out in full, as a tool would write it, around FMUs
compiled from C in the tests (``cfmu``); each expectation is worked out by hand.
"""
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cfmu import CModel, Var, build
from orchestrator import OrchestratorError
from orchestrator.execution import Execution, RunConfig, simulate
from orchestrator.observer import Recorder
from orchestrator.ssp import read_system
from ssd_text import EXPERIMENT, HEAD, TAIL, component, connection, connectors, ssd, values

def run(path, **config):
    recorder = Recorder()
    with read_system(path) as system:
        simulate(system, RunConfig(**config), [recorder])
    return recorder.result


# -- the FMUs --------------------------------------------------------------------------------

GAIN = CModel("Gain", [Var("u", causality="input", start=0.0), Var("k", causality="parameter", start=1.0),
                       Var("y", causality="output")], outputs="V(y) = V(k) * V(u);", dependencies={"y": ["u"]})
CLOCK = CModel("Clock", [Var("y", causality="output")], outputs="V(y) = t;", dependencies={})
INTEGRATOR = CModel("Integrator", [Var("u", causality="input", start=0.0), Var("x", causality="output", initial="exact",
                                                                                   start=0.0)],
                    step="V(x) += h * V(u);", dependencies={"x": []})
# y = u/2 + c at once: two of them coupled both ways are an algebraic loop
HALF = CModel("Half", [Var("u", causality="input", start=0.0), Var("c", causality="parameter", start=0.0),
                       Var("y", causality="output")], outputs="V(y) = 0.5 * V(u) + V(c);", dependencies={"y": ["u"]})
# the same, declaring no dependencies: FMI 2.0 then says y depends on every input
HALF_UNDECLARED = CModel("HalfUndeclared", HALF.variables, outputs=HALF.outputs)
# temperatures: an output in degC, an input in K
THERMOMETER = CModel("Thermometer", [Var("celsius", causality="output", unit="degC")], outputs="V(celsius) = 20.0;",
                     dependencies={}, units={"degC": {"K": 1, "offset": 273.15}})
KELVIN = CModel("Kelvin", [Var("kelvin", causality="input", start=0.0, unit="K"), Var("seen", causality="output", unit="K")],
                outputs="V(seen) = V(kelvin);", dependencies={"seen": ["kelvin"]}, units={"K": {"K": 1}})
# a speed parameter in m/s, and a length input through a declared type in mm
VEHICLE = CModel("Vehicle", [Var("speed", causality="parameter", start=1.0, unit="m/s"),
                             Var("gap", causality="input", start=0.0, declared_type="Length"),
                             Var("v", causality="output", unit="m/s"), Var("g", causality="output")],
                 outputs="V(v) = V(speed); V(g) = V(gap);", dependencies={"v": [], "g": ["gap"]},
                 units={"m/s": {"m": 1, "s": -1}, "mm": {"m": 1, "factor": 0.001}},
                 types={"Length": {"unit": "mm"}})
LABEL = CModel("Label", [Var("n", "Integer", "output", initial="exact", start=0), Var("text", "String", "output")],
               outputs='snprintf(V(text), 256, "step %d", V(n));', step="V(n) += 1;", dependencies={"n": [], "text": []})
ECHO = CModel("Echo", [Var("text_in", "String", "input", start="none"), Var("length", "Integer", "output")],
              outputs="V(length) = (int)strlen(V(text_in));", dependencies={"length": ["text_in"]})
GEAR = CModel("Gear", [Var("mode", "Enumeration", "parameter", start=1, declared_type="Mode"),
                       Var("gear", "Enumeration", "output", declared_type="Mode")],
              outputs="V(gear) = V(mode);", dependencies={"gear": []}, types={"Mode": {"slow": 1, "fast": 2}})
STAIR = CModel("Stair", [Var("counter", "Integer", "output", initial="exact", start=1)],
               step="if (t + h > 0.55) { m->v.terminated = 1; return fmi2Discard; }\n    V(counter) += 1;",
               dependencies={"counter": []})
FAILING = CModel("Failing", [Var("y", causality="output")], outputs="V(y) = 1.0;",
                 step="if (t + h > 0.25) return fmi2Discard;", dependencies={"y": []})
STATEFUL = CModel("Stateful", [Var("x", causality="local", initial="exact", start=1.0), Var("y", causality="output")],
                  outputs="V(y) = V(x);", dependencies={"y": []})


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fmus")
    models = (GAIN, CLOCK, INTEGRATOR, HALF, HALF_UNDECLARED, THERMOMETER, KELVIN, VEHICLE, LABEL, ECHO, GEAR, STAIR,
              FAILING, STATEFUL)
    return {m.name: build(m, folder) for m in models}


@pytest.fixture
def folder(tmp_path, fmus):
    for path in fmus.values():
        shutil.copy(path, tmp_path / path.name)
    return tmp_path


# -- hierarchy and parameters --------------------------------------------------------------------

def nested(folder):
    # Root: a parameter connector "gain" = 3 bound here, fed into Sub's parameter connector "k", which sets
    # Sub.G.k; Clock.y -> Sub.in -> Sub.G.u; Sub.G.y -> Sub.out -> root output "result"
    inner = f'''
      <ssd:System name="Sub">
        {connectors(("k", "parameter", "Real", ""), ("in", "input", "Real", ""), ("out", "output", "Real", ""))}
        <ssd:Elements>{component("G", "Gain")}</ssd:Elements>
        <ssd:Connections>
          {connection("k", "G.k")}{connection("in", "G.u")}{connection("G.y", "out")}
        </ssd:Connections>
      </ssd:System>'''
    return ssd(folder, f'''
    <ssd:System name="Root">
      {connectors(("gain", "parameter", "Real", ""), ("result", "output", "Real", ""))}
      {values(("gain", "Real", "3.0", ""))}
      <ssd:Elements>{component("Clock", "Clock")}{inner}</ssd:Elements>
      <ssd:Connections>
        {connection("gain", "Sub.k")}{connection("Clock.y", "Sub.in")}{connection("Sub.out", "result")}
      </ssd:Connections>
    </ssd:System>
    <ssd:DefaultExperiment startTime="0" stopTime="1"/>''')


def test_nested_system_with_parameter_connectors(folder):
    result = run(nested(folder), step=0.25)
    t = np.arange(5) * 0.25
    np.testing.assert_array_equal(result["Sub.G.y"], 3.0 * t)      # qualified names in the results
    np.testing.assert_array_equal(result["result"], 3.0 * t)       # the root's output connector


def test_values_set_by_qualified_name_and_system_parameter(folder):
    path = nested(folder)
    assert run(path, step=0.25, values={"gain": "5"})["result"][-1] == 5.0          # the system's parameter
    assert run(path, step=0.25, values={"Sub.G.k": "7"})["result"][-1] == 7.0       # the FMU's, over everything


def test_bindings_of_a_higher_level_win(folder):
    # the component binds k = 2, the root binds Sub.G.k = 4 by its hierarchical name: the root wins (SSP 5.6.1)
    path = ssd(folder, f'''
    <ssd:System name="Root">
      {values(("Sub.G.k", "Real", "4.0", ""))}
      <ssd:Elements>{component("Clock", "Clock")}
        <ssd:System name="Sub">
          {connectors(("in", "input", "Real", ""))}
          <ssd:Elements>{component("G", "Gain", bindings=values(("k", "Real", "2.0", "")))}</ssd:Elements>
          <ssd:Connections>{connection("in", "G.u")}</ssd:Connections>
        </ssd:System>
      </ssd:Elements>
      <ssd:Connections>{connection("Clock.y", "Sub.in")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    assert run(path, step=0.5)["Sub.G.y"][-1] == 4.0


def test_a_parameter_mapping_with_a_transformation(folder):
    # the set says "gain_percent" = 250; the mapping renames it to k and scales it by 0.01
    (folder / "p.ssv").write_text(
        '<?xml version="1.0"?><ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
        ' version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="gain_percent"><ssv:Real value="250"/>'
        '</ssv:Parameter><ssv:Parameter name="unused"><ssv:Real value="1"/></ssv:Parameter></ssv:Parameters>'
        '</ssv:ParameterSet>')
    (folder / "m.ssm").write_text(
        '<?xml version="1.0"?><ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameter'
        'Mapping" xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0"><ssm:MappingEntry '
        'source="gain_percent" target="k"><ssc:LinearTransformation factor="0.01" offset="0"/></ssm:MappingEntry>'
        '</ssm:ParameterMapping>')
    bindings = ('<ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv"><ssd:ParameterMapping source="m.ssm"/>'
                '</ssd:ParameterBinding></ssd:ParameterBindings>')
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("Clock", "Clock")}{component("G", "Gain", bindings=bindings)}</ssd:Elements>
      <ssd:Connections>{connection("Clock.y", "G.u")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    assert run(path, step=0.5)["G.y"][-1] == pytest.approx(2.5)  # only mapped values apply: "unused" is no error


def test_a_prefix_applies_a_components_set_at_the_systems_level(folder):
    binding = ('<ssd:ParameterBindings><ssd:ParameterBinding prefix="G."><ssd:ParameterValues><ssv:ParameterSet '
               'version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="k"><ssv:Real value="6"/></ssv:Parameter>'
               '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>')
    path = ssd(folder, f'''
    <ssd:System name="Root">{binding}
      <ssd:Elements>{component("Clock", "Clock")}{component("G", "Gain")}</ssd:Elements>
      <ssd:Connections>{connection("Clock.y", "G.u")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    assert run(path, step=0.5)["G.y"][-1] == 6.0


# -- units --------------------------------------------------------------------------------------

def test_a_connection_converts_between_units_with_an_offset(folder):
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("T", "Thermometer")}{component("K", "Kelvin")}</ssd:Elements>
      <ssd:Connections>{connection("T.celsius", "K.kelvin")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    assert run(path, step=0.5)["K.seen"][-1] == pytest.approx(293.15, abs=1e-12)


def test_suppress_unit_conversion_passes_the_value_as_it_is(folder):
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("T", "Thermometer")}{component("K", "Kelvin")}</ssd:Elements>
      <ssd:Connections><ssd:Connection startElement="T" startConnector="celsius" endElement="K" endConnector="kelvin"
        suppressUnitConversion="true"/></ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    assert run(path, step=0.5)["K.seen"][-1] == 20.0


def test_a_binding_in_km_per_h_and_an_input_declared_in_mm(folder):
    units = ('<ssv:Units><ssc:Unit name="km/h"><ssc:BaseUnit m="1" s="-1" factor="0.2777777777777778"/></ssc:Unit>'
             '</ssv:Units>')
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("C", "Clock")}{component("V", "Vehicle", bindings=values(("speed", "Real", "36", ' unit="km/h"'), units=units))}</ssd:Elements>
      <ssd:Connections>{connection("C.y", "V.gap", '<ssc:LinearTransformation factor="1000"/>')}</ssd:Connections>
    </ssd:System>
    <ssd:Units><ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit></ssd:Units>{EXPERIMENT}''')
    result = run(path, step=0.5)
    assert result["V.v"][-1] == pytest.approx(10.0)   # 36 km/h
    assert result["V.g"][1] == pytest.approx(500.0)  # the clock's 0.5 (no unit) times 1000, into an input in mm


def test_incompatible_units_are_an_error_naming_both(folder):
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("T", "Thermometer")}{component("V", "Vehicle")}</ssd:Elements>
      <ssd:Connections>{connection("T.celsius", "V.gap")}</ssd:Connections>
    </ssd:System>
    <ssd:Units><ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit></ssd:Units>{EXPERIMENT}''')
    with pytest.raises(OrchestratorError, match=r"system.ssd, line \d+: connection T.celsius -> V.gap: unit 'degC' "
                                                r"\(K\) cannot be converted to 'mm' \(m\)"):
        run(path, step=0.5)


# -- types -------------------------------------------------------------------------------------------

def test_strings_are_exchanged_and_recorded(folder, tmp_path):
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("L", "Label")}{component("E", "Echo")}</ssd:Elements>
      <ssd:Connections>{connection("L.text", "E.text_in")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    csv = tmp_path / "strings.csv"
    recorder = Recorder(None, csv)
    with read_system(path) as system:
        simulate(system, RunConfig(step=0.25), [recorder])
    assert list(recorder.result["L.text"]) == [f"step {k}" for k in range(5)]
    assert list(recorder.result["E.length"]) == [6] * 5
    assert csv.read_text().splitlines()[1] == '0.0,0,"step 0",6'


# -- loops ------------------------------------------------------------------------------------------

def loop(folder, fmu):
    return ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("A", fmu, bindings=values(("c", "Real", "1.0", "")))}{component("B", fmu)}</ssd:Elements>
      <ssd:Connections>{connection("A.y", "B.u")}{connection("B.y", "A.u")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')


def test_a_true_algebraic_loop_is_solved_to_its_fixed_point(folder):
    # y1 = u1/2 + 1, y2 = u2/2, u1 = y2, u2 = y1: y1 = 4/3, y2 = 2/3 at every communication point
    result = run(loop(folder, "Half"), step=0.25)
    np.testing.assert_allclose(result["A.y"], 4.0 / 3.0, rtol=1e-9)
    np.testing.assert_allclose(result["B.y"], 2.0 / 3.0, rtol=1e-9)


@pytest.mark.parametrize("algorithm", ["jacobi", "jacobi-delayed", "gauss-seidel"])
def test_fmus_without_declared_dependencies_coupled_both_ways_run(folder, algorithm):
    result = run(loop(folder, "HalfUndeclared"), step=0.25, algorithm=algorithm)
    assert len(result) == 5 and np.all(np.isfinite(result["A.y"]))
    if algorithm == "jacobi":  # the loop is real (the outputs are computed at once): the same fixed point
        np.testing.assert_allclose(result["A.y"], 4.0 / 3.0, rtol=1e-9)


def test_info_lists_the_loop_and_how_it_is_run(folder):
    with read_system(loop(folder, "Half")) as system:
        execution = Execution(system, RunConfig(), times_required=False)
        assert execution.cycles == [["A", "B"]]
        execution.close()


# -- stopping -------------------------------------------------------------------------------------

def test_a_discard_asking_to_terminate_ends_the_run_normally(folder):
    path = ssd(folder, f'''
    <ssd:System name="Root"><ssd:Elements>{component("S", "Stair")}</ssd:Elements></ssd:System>{EXPERIMENT}''')
    recorder = Recorder()
    with read_system(path) as system:
        execution = Execution(system, RunConfig(step=0.1))
        steps = execution.run([recorder])
        execution.close()
    assert steps == 5 and execution.terminated.instance == "S"       # the step 0.5 -> 0.6 was discarded
    assert execution.terminated.time == pytest.approx(0.5)
    assert list(recorder.result["S.counter"]) == [1, 2, 3, 4, 5, 6]


def test_a_discard_without_terminate_is_a_failure_naming_instance_and_time(folder):
    path = ssd(folder, f'''
    <ssd:System name="Root"><ssd:Elements>{component("F", "Failing")}</ssd:Elements></ssd:System>{EXPERIMENT}''')
    with pytest.raises(OrchestratorError, match=r"F: fmi2DoStep returned discard at t = 0.2 s"):
        run(path, step=0.1)


# -- what can be set --------------------------------------------------------------------------------

def test_a_local_with_initial_exact_can_be_set(folder):
    path = ssd(folder, f'''
    <ssd:System name="Root"><ssd:Elements>{component("S", "Stateful")}</ssd:Elements></ssd:System>{EXPERIMENT}''')
    assert run(path, step=0.5, values={"S.x": "3"})["S.y"][-1] == 3.0
    with pytest.raises(OrchestratorError, match=r"'S.y' is an output with initial calculated; only inputs and "
                                                r"variables with initial exact or approx can be set"):
        run(path, step=0.5, values={"S.y": "3"})


# -- what a connection is -----------------------------------------------------------------------------

@pytest.mark.parametrize("bindings, gained", [
    ("", [0.0, 0.5, 1.0]),
    (values(("k", "Real", "2.0", "")), [0.0, 1.0, 2.0]),
])
def test_data_flows_by_the_connectors_kinds_not_by_start_and_end(folder, bindings, gained):
    # written from the input to the output: the input is fed
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("Clock", "Clock")}{component("G", "Gain", bindings=bindings)}</ssd:Elements>
      <ssd:Connections>{connection("G.u", "Clock.y")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    assert list(run(path, step=0.5)["G.y"]) == gained


@pytest.mark.parametrize("declared, message", [
    (("u", "input", "Integer", ""), "connector 'G.u' is declared Integer, but the FMU (Gain.fmu) has a Real"),
    (("u", "output", "Real", ""), "connector 'G.u' is declared output, but the FMU (Gain.fmu) has it as input"),
    (("w", "input", "Real", ""), "component 'G' (Gain.fmu) has no variable 'w' for its connector"),
])
def test_connectors_are_checked_against_the_fmu(folder, declared, message):
    path = ssd(folder, f'''
    <ssd:System name="Root"><ssd:Elements>{component("G", "Gain", connectors(declared))}</ssd:Elements></ssd:System>
    {EXPERIMENT}''')
    with pytest.raises(OrchestratorError, match=r"system.ssd, line \d+: " + message.replace("(", r"\(").replace(")", r"\)")):
        run(path, step=0.5)


@pytest.mark.parametrize("version", ["1.0", "2.0"])
def test_connectors_that_declare_no_type_take_the_type_of_what_they_join(folder, version):
    # the schemas make the type optional: an FMU's connector has its variable's, a system's that of the connectors
    # it is joined to; here every connector declares none, and the Real that Sub.in carries takes a transformation
    # (x 2 + 1), which needs Real connectors; "spare" is joined to nothing and stays without a type
    untyped = [(name, kind, None, "") for name, kind in (("k", "parameter"), ("in", "input"), ("out", "output"))]
    inner = f'''
      <ssd:System name="Sub">
        {connectors(*untyped)}
        <ssd:Elements>{component("G", "Gain", connectors(("u", "input", None, ""), ("y", "output", None, "")))}</ssd:Elements>
        <ssd:Connections>{connection("k", "G.k")}{connection("in", "G.u")}{connection("G.y", "out")}</ssd:Connections>
      </ssd:System>'''
    path = ssd(folder, f'''
    <ssd:System name="Root">
      {connectors(("gain", "parameter", None, ""), ("result", "output", None, ""), ("spare", "input", None, ""))}
      {values(("gain", "Real", "3.0", ""), version=version)}
      <ssd:Elements>{component("Clock", "Clock")}{inner}</ssd:Elements>
      <ssd:Connections>
        {connection("gain", "Sub.k")}{connection("Sub.out", "result")}
        {connection("Clock.y", "Sub.in", '<ssc:LinearTransformation factor="2" offset="1"/>')}
      </ssd:Connections>
    </ssd:System>{EXPERIMENT}''', version=version)
    result = run(path, step=0.25)
    np.testing.assert_array_equal(result["result"], 3.0 * (2.0 * np.arange(5) * 0.25 + 1.0))


def test_a_connector_without_a_type_joined_to_two_types_is_refused_naming_it(folder):
    path = ssd(folder, f'''
    <ssd:System name="Root">
      {connectors(("p", "parameter", None, ""))}
      <ssd:Elements>{component("G", "Gain")}{component("Gear", "Gear")}</ssd:Elements>
      <ssd:Connections>{connection("p", "G.k")}{connection("p", "Gear.mode")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    with pytest.raises(OrchestratorError, match="^" + re.escape(f"{path}, line 5: connector 'p' declares no type, and "
                                                                "the connectors it is joined to have several "
                                                                "(Enumeration, Real): declare its type") + "$"):
        run(path, step=0.5)


def test_an_input_fed_twice_is_an_error(folder):
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("A", "Clock")}{component("B", "Clock")}{component("G", "Gain")}</ssd:Elements>
      <ssd:Connections>{connection("A.y", "G.u")}{connection("B.y", "G.u")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    with pytest.raises(OrchestratorError, match=r"connection B.y -> G.u: 'G.u' is fed twice \(also by 'A.y'\)"):
        run(path, step=0.5)


def test_geometry_graphics_and_unknown_annotations_are_ignored(folder):
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>
        <ssd:Component name="Clock" source="Clock.fmu"><ssd:ElementGeometry x1="0" y1="0" x2="1" y2="1"/></ssd:Component>
        {component("G", "Gain")}
      </ssd:Elements>
      <ssd:Connections>
        <ssd:Connection startElement="Clock" startConnector="y" endElement="G" endConnector="u">
          <ssd:ConnectionGeometry pointsX="0 1" pointsY="0 1"/>
        </ssd:Connection>
      </ssd:Connections>
      <ssd:Annotations><ssc:Annotation type="com.example.layout"><anything xmlns="urn:x"/></ssc:Annotation></ssd:Annotations>
    </ssd:System>{EXPERIMENT}''')
    assert run(path, step=0.5)["G.y"][-1] == 1.0


# -- defaults -------------------------------------------------------------------------------------------

def test_start_and_stop_from_the_fmus_default_experiment(folder):
    # no DefaultExperiment in the SSD: the FMUs' own (stop 1 s, step 0.1 s)
    path = ssd(folder, f'<ssd:System name="Root"><ssd:Elements>{component("C", "Clock")}</ssd:Elements></ssd:System>')
    result = run(path)
    assert len(result) == 11 and result["time"][-1] == pytest.approx(1.0)


# -- files -----------------------------------------------------------------------------------------------

def test_sources_are_uris(folder):
    (folder / "with space").mkdir()
    shutil.copy(folder / "Clock.fmu", folder / "with space" / "Clock.fmu")
    absolute = (folder / "Gain.fmu").resolve().as_uri()
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements><ssd:Component name="C" source="with%20space/Clock.fmu"/><ssd:Component name="G" source="{absolute}"/></ssd:Elements>
      <ssd:Connections>{connection("C.y", "G.u")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    assert run(path, step=0.5)["G.y"][-1] == 1.0


def test_an_unsupported_uri_scheme_is_named(folder):
    path = ssd(folder, f'''
    <ssd:System name="Root"><ssd:Elements><ssd:Component name="C" source="proxyfmu://localhost?file=Clock.fmu"/>
    </ssd:Elements></ssd:System>{EXPERIMENT}''')
    with pytest.raises(OrchestratorError, match=r"the URI scheme 'proxyfmu' is not supported"):
        run(path, step=0.5)


def test_an_error_inside_an_ssp_names_the_archive_and_member_and_no_copy_stays(folder, tmp_path):
    path = ssd(folder, f'''
    <ssd:System name="Root"><ssd:Elements>{component("C", "resources/Clock")}{component("G", "resources/Gain")}
    </ssd:Elements><ssd:Connections>{connection("C.y", "G.missing")}</ssd:Connections></ssd:System>{EXPERIMENT}''')
    archive = tmp_path / "bad.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        z.write(path, "SystemStructure.ssd")
        z.write(folder / "Clock.fmu", "resources/Clock.fmu")
        z.write(folder / "Gain.fmu", "resources/Gain.fmu")
    before = set(Path(tempfile_dir()).glob("ssp_*"))
    with pytest.raises(OrchestratorError, match=r"bad.ssp:SystemStructure.ssd, line \d+: connection C.y -> G.missing: "
                                                r"component 'G' \(Gain.fmu\) has no variable 'missing'"):
        run(archive, step=0.5)
    assert set(Path(tempfile_dir()).glob("ssp_*")) == before


def test_an_ssp_may_hold_a_referenced_ssd_and_an_error_there_names_its_member(folder, tmp_path):
    root = referencing(folder)
    archive = tmp_path / "nested.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        for name in ("Clock.fmu", "Gain.fmu", "inner.ssd", "p.ssv"):
            z.write(folder / name, name)
        z.write(root, "SystemStructure.ssd")
    assert list(run(archive, step=0.5)["Sub.G.y"]) == [0.0, 1.0, 2.0]
    with zipfile.ZipFile(tmp_path / "broken.ssp", "w") as z:
        with zipfile.ZipFile(archive) as good:
            for member in good.namelist():
                data = good.read(member)
                z.writestr(member, data.replace(b'source="Gain.fmu"', b'source="Gain.fmu" implementation="ModelExchange"')
                           if member == "inner.ssd" else data)
    with pytest.raises(OrchestratorError, match=rf"^{re.escape(str(tmp_path / 'broken.ssp'))}:inner.ssd, line 6: "
                                                r"component 'G': implementation 'ModelExchange' is not supported"):
        read_system(tmp_path / "broken.ssp")


def test_an_extraction_removed_by_someone_else_closes_without_an_error(folder, tmp_path):
    archive = tmp_path / "a.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        z.write(ssd(folder, f'''<ssd:System name="Root"><ssd:Elements>{component("C", "Clock")}</ssd:Elements>
                </ssd:System>'''), "SystemStructure.ssd")
        z.write(folder / "Clock.fmu", "Clock.fmu")
    system = read_system(archive)
    shutil.rmtree(system.extraction.folder)
    system.close()
    assert not system.extraction.folder.exists()


def tempfile_dir():
    import tempfile

    return tempfile.gettempdir()


def test_a_system_referencing_another_ssd_runs_it_as_a_sub_system(folder):
    inner = ssd(folder, f'''
    <ssd:System name="Inner">
      {connectors(("in", "input", "Real", ""), ("out", "output", "Real", ""))}
      <ssd:Elements>{component("G", "Gain", bindings=values(("k", "Real", "2.0", "")))}</ssd:Elements>
      <ssd:Connections>{connection("in", "G.u")}{connection("G.y", "out")}</ssd:Connections>
    </ssd:System>''', file="inner.ssd")
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("C", "Clock")}
        <ssd:Component name="Sub" type="application/x-ssp-definition" source="{inner.name}"/></ssd:Elements>
      <ssd:Connections>{connection("C.y", "Sub.in")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    assert list(run(path, step=0.5)["Sub.G.y"]) == [0.0, 1.0, 2.0]


def test_a_referenced_ssd_takes_the_bindings_of_the_component_that_references_it(folder):
    # Inner binds G.k = 2 on its component; the referencing component binds G.k = 5 a level higher: it wins
    inner = ssd(folder, f'''
    <ssd:System name="Inner">
      {connectors(("in", "input", "Real", ""))}
      <ssd:Elements>{component("G", "Gain", bindings=values(("k", "Real", "2.0", "")))}</ssd:Elements>
      <ssd:Connections>{connection("in", "G.u")}</ssd:Connections>
    </ssd:System>''', file="inner.ssd")
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("C", "Clock")}
        <ssd:Component name="Sub" type="application/x-ssp-definition" source="{inner.name}">
          {values(("G.k", "Real", "5.0", ""))}</ssd:Component></ssd:Elements>
      <ssd:Connections>{connection("C.y", "Sub.in")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    assert list(run(path, step=0.5)["Sub.G.y"]) == [0.0, 2.5, 5.0]


def test_a_system_binding_that_names_nothing_is_said_or_with_strict_refused(folder):
    # Root has the connectors gain and result; "gian" is neither, nor an element's variable
    path = nested(folder)
    path.write_text(path.read_text().replace(values(("gain", "Real", "3.0", "")),
                                             values(("gain", "Real", "3.0", ""), ("gian", "Real", "9.0", ""))))
    with pytest.raises(OrchestratorError, match="system 'Root' has no connector or element variable 'gian'$"):
        run(path, step=0.25, strict=True)
    with read_system(path) as system:
        execution = Execution(system, RunConfig(step=0.25))
        try:
            assert [n for n in execution.flat.notes if "'gian'" in n] == [
                f"{path}, line 6: parameter 'gian': system 'Root' has no connector or element variable 'gian'; ignored "
                f"(SSP 5.6.1)"]
            recorder = Recorder()
            execution.run([recorder])
        finally:
            execution.close()
    assert recorder.result["result"][-1] == 3.0


def referencing(folder) -> Path:
    """Root: Clock C and Sub, a component that references inner.ssd (G, a Gain, bound by p.ssv)."""
    (folder / "p.ssv").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/'
        'SystemStructureParameterValues" version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="k">'
        '<ssv:Real value="2.0"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>\n')
    ssd(folder, f'''
    <ssd:System name="Inner">
      {connectors(("in", "input", "Real", ""))}
      <ssd:Elements>{component("G", "Gain", connectors(("u", "input", "Real", ""), ("y", "output", "Real", "")),
                               '<ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv"/></ssd:ParameterBindings>')}
      </ssd:Elements>
      <ssd:Connections>{connection("in", "G.u")}</ssd:Connections>
    </ssd:System>''', file="inner.ssd")
    return ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("C", "Clock")}
        <ssd:Component name="Sub" type="application/x-ssp-definition" source="inner.ssd"/></ssd:Elements>
      <ssd:Connections>{connection("C.y", "Sub.in")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')


def test_components_are_found_by_qualified_name_at_every_level(folder):
    with read_system(referencing(folder)) as system:
        assert system.component("C").source == "Clock.fmu" and system.component("Sub.G").source == "Gain.fmu"
        assert system.component("Sub.G").connector("y").kind == "output" and system.component("Sub.G").connector("k") is None
        for missing in ("G", "Sub", "Sub.C", "Sub.G.u"):
            with pytest.raises(KeyError):
                system.component(missing)
        assert [p.name for p in system.fmu_files()] == ["Clock.fmu", "Gain.fmu"]
        changed = system.with_root(connections=())
        assert changed.connections == () and changed.system.elements == system.system.elements
        assert changed.default_experiment == system.default_experiment and system.connections != ()


def test_the_digest_of_a_system_covers_every_file_it_reads_and_not_where_they_are(folder, tmp_path_factory):
    path = referencing(folder)

    def digest(of=path):
        with read_system(of) as system:
            return system.digest()

    before = digest()
    assert digest() == before
    copy = tmp_path_factory.mktemp("elsewhere")
    for f in folder.iterdir():
        shutil.copy(f, copy / f.name)
    assert digest(copy / path.name) == before           # the same files in another folder: the same runs
    for name in ("system.ssd", "inner.ssd", "p.ssv", "Clock.fmu", "Gain.fmu"):   # each file the run depends on
        changed = copy / name
        original = changed.read_bytes()
        changed.write_bytes(original.replace(b"2.0", b"3.0") if name.endswith(".ssv") else original + b" ")
        assert digest(copy / path.name) != before, name
        changed.write_bytes(original)
    assert digest(copy / path.name) == before
    (copy / "Half.fmu").write_bytes(b"not read")   # a file the system does not name changes nothing
    assert digest(copy / path.name) == before
    (copy / "Gain.fmu").unlink()                   # a missing file is part of what a run depends on, too
    assert digest(copy / path.name) != before


def test_ssp_2_files_are_read(folder):
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("C", "Clock", connectors(("y", "output", "Float64", "")))}{component("G", "Gain")}</ssd:Elements>
      <ssd:Connections>{connection("C.y", "G.u")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''', version="2.0")
    assert run(path, step=0.5)["G.y"][-1] == 1.0


@pytest.mark.parametrize("body, message", [
    ("<ssd:System", "not well-formed XML"),
    ('<ssd:System><ssd:Elements/></ssd:System>', "not valid SSP 1.0"),
    ('<ssd:System name="s"><ssd:Elements><ssd:Component name="A" source="a.xyz" type="text/plain"/></ssd:Elements>'
     '</ssd:System>', "component 'A' of type 'text/plain' is not supported"),
    ('<ssd:System name="s"><ssd:Elements><ssd:Component name="A" source="a.fmu"><ssd:ParameterBindings>'
     '<ssd:ParameterBinding source="missing.ssv"/></ssd:ParameterBindings></ssd:Component></ssd:Elements></ssd:System>',
     "parameter file 'missing.ssv' not found"),
    ('<ssd:System name="s"><ssd:ParameterBindings><ssd:ParameterBinding source="#p"/></ssd:ParameterBindings>'
     '</ssd:System>', "references into the SSD ('#p') are not supported"),
    ('<ssd:System name="s"><ssd:Elements><ssd:Component name="A" source="#fmu"/></ssd:Elements></ssd:System>',
     "component 'A': references into the SSD ('#fmu') are not supported"),
    ('<ssd:System name="s"><ssd:Elements><ssd:Component name="A" source="bad.ssd" '
     'type="application/x-ssp-package"/></ssd:Elements></ssd:System>',
     "component 'A': an .ssp inside an SSP is not supported (reference its SystemStructure.ssd)"),
    ('<ssd:System name="s"><ssd:Elements><ssd:Component name="A" source="a.fmu" implementation="ModelExchange"/>'
     '</ssd:Elements></ssd:System>', "implementation 'ModelExchange' is not supported"),
    ('<ssd:System name="s"><ssd:SignalDictionaries><ssd:SignalDictionary name="d"/></ssd:SignalDictionaries>'
     '</ssd:System>', "SignalDictionaries is not supported"),
    ('<ssd:System name="s"><ssd:Elements><ssd:SignalDictionaryReference name="r" dictionary="d"/></ssd:Elements>'
     '</ssd:System>', "SignalDictionaryReference is not supported"),
    ('<ssd:System name="s"><ssd:ParameterBindings><ssd:ParameterBinding type="application/json" source="p.json"/>'
     '</ssd:ParameterBindings></ssd:System>',
     "parameter binding of type 'application/json' is not supported (only application/x-ssp-parameter-set)"),
    ('<ssd:System name="s"><ssd:ParameterBindings><ssd:ParameterBinding sourceBase="component" source="p.ssv"/>'
     '</ssd:ParameterBindings></ssd:System>',
     "sourceBase='component' (a parameter file inside an FMU) is not supported"),
    ('<ssd:System name="s"><ssd:ParameterBindings><ssd:ParameterBinding/></ssd:ParameterBindings></ssd:System>',
     "a ParameterBinding needs a source or ParameterValues"),
    ('<ssd:System name="s"><ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv"><ssd:ParameterMapping '
     'type="text/csv" source="m.csv"/></ssd:ParameterBinding></ssd:ParameterBindings></ssd:System>',
     "parameter mapping of type 'text/csv' is not supported (only application/x-ssp-parameter-mapping)"),
    ('<ssd:System name="s"><ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv"><ssd:ParameterMapping/>'
     '</ssd:ParameterBinding></ssd:ParameterBindings></ssd:System>',
     "a ParameterMapping needs a source or an inline ssm:ParameterMapping"),
    ('<ssd:System name="s"><ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv"><ssd:ParameterMapping '
     'source="missing.ssm"/></ssd:ParameterBinding></ssd:ParameterBindings></ssd:System>',
     "parameter mapping 'missing.ssm' not found"),
    ('<ssd:System name="s"><ssd:Elements><ssd:Component name="A" source="a.fmu">' +
     connectors(("x", "input", "Real", ""), ("x", "output", "Real", "")) + '</ssd:Component></ssd:Elements></ssd:System>',
     "component 'A' has two connectors named 'x'"),
    ('<ssd:System name="s">' + connectors(("x", "input", "Real", ""), ("x", "output", None, "")) + '</ssd:System>',
     "system 's' has two connectors named 'x'"),
    ('<ssd:System name="s"><ssd:Elements><ssd:Component name="A" source="a.fmu"/><ssd:System name="A"/>'
     '</ssd:Elements></ssd:System>', "system 's' has two elements named 'A'"),
])
def test_broken_or_unsupported_content_is_named_with_its_place(tmp_path, body, message):
    path = tmp_path / "bad.ssd"
    path.write_text(HEAD.format(name="t", version="1.0") + body + TAIL)
    (tmp_path / "p.ssv").write_text('<?xml version="1.0"?><ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/'
                                    'SystemStructureParameterValues" version="1.0" name="p"><ssv:Parameters/>'
                                    '</ssv:ParameterSet>')
    with pytest.raises(OrchestratorError, match=f"^{re.escape(str(path))}, line [23]: .*{re.escape(message)}"):
        read_system(path)


# read without a schema, so the reader's own checks are all there is
@pytest.mark.parametrize("body, message", [
    ('<ssd:System name="s"><ssd:Elements><ssd:Component name="A" source="a.fmu">'
     + values(("k", "Real", "1", ""), version="2.0")
     .replace(' value="1"', '') + '</ssd:Component></ssd:Elements></ssd:System>', "line 3: parameter 'k': no value"),
    ('<ssd:System name="s"><ssd:Elements><ssd:Component name="A" source="a.fmu">'
     + values(("k", "Real", "1", ""), version="2.0")
     .replace('<ssv:Real value="1"/>', '') + '</ssd:Component></ssd:Elements></ssd:System>',
     "line 3: parameter 'k' has no type"),
])
def test_broken_content_of_ssp_2_files_is_named_with_its_place(tmp_path, body, message):
    path = ssd(tmp_path, body, version="2.0")
    with pytest.raises(OrchestratorError, match=f"^{re.escape(str(path))}, {re.escape(message)}$"):
        read_system(path)


@pytest.mark.parametrize("name, members, message", [
    ("model.ssp", {"SystemStructure.ssd": "<x/>", "../evil.txt": ""}, "unsafe path '../evil.txt' in the archive"),
    ("model.ssp", {"SystemStructure.ssd": "<x/>", "/etc/evil": ""}, "unsafe path '/etc/evil' in the archive"),
    ("model.ssp", {"SystemStructure.ssd": "<x/>", "resources\\evil": ""}, "unsafe path 'resources\\evil' in the archive"),
    ("model.ssp", {"resources/a.fmu": ""}, "no SystemStructure.ssd at the root of the archive"),
    ("model.ssd", {"modelDescription.xml": "<x/>"}, "an FMU, not an SSP system (.ssd or .ssp); simulate and check take "
                                                    "FMUs"),
    ("model.ssd", {"SystemStructure.ssd": "<x/>"}, "a zip archive; an SSP archive is named .ssp"),
])
def test_an_archive_that_is_not_a_system_or_not_safe_is_refused_naming_why(tmp_path, name, members, message):
    path = tmp_path / name
    with zipfile.ZipFile(path, "w") as z:
        for member, text in members.items():
            z.writestr(member, text)
    with pytest.raises(OrchestratorError, match=f"^{re.escape(str(path))}: {re.escape(message)}$"):
        read_system(path)


def test_another_ssp_document_given_as_the_ssd_is_named_for_what_it_is(tmp_path):
    path = tmp_path / "model.ssd"
    path.write_text('<?xml version="1.0"?>\n<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/'
                    'SystemStructureParameterValues" version="1.0" name="p"/>')
    with pytest.raises(OrchestratorError, match=f"^{re.escape(str(path))}, line 2: expected a "
                                                f"SystemStructureDescription element, found ParameterSet$"):
        read_system(path)


@pytest.mark.parametrize("component", ['<ssd:Component name="A"/>',
                                       '<ssd:Component name="A" type="application/x-ssp-definition"/>'],
                         ids=["an FMU", "a system"])
def test_a_component_without_a_source_is_named_in_ssp_2_files_too(tmp_path, component):
    # SSP 1.0's schema requires the attribute; SSP 2.0 files are read without a schema
    path = ssd(tmp_path, f'<ssd:System name="s"><ssd:Elements>{component}</ssd:Elements></ssd:System>', version="2.0")
    with pytest.raises(OrchestratorError, match=f"^{re.escape(str(path))}, line 3: component 'A' has no source$"):
        read_system(path)


def test_an_unknown_ssp_version_is_named(tmp_path):
    path = ssd(tmp_path, '<ssd:System name="s"/>', version="3.0")
    with pytest.raises(OrchestratorError, match=r"SSP version '3.0' is not supported \(1.0 and 2.0 are\)"):
        read_system(path)


# -- inputs set between steps (a person, a device) -----------------------------------------------

def test_an_observer_sets_free_inputs_between_steps_for_the_steps_that_follow(folder):
    # Integrator.u is fed by nobody: set to k at the k-th communication point, x gains h k over the next step
    from orchestrator.observer import Observer

    path = ssd(folder, f'''
    <ssd:System name="root"><ssd:Elements>
      {component("I", "Integrator", connectors(("u", "input", "Real", ""), ("x", "output", "Real", "")))}
    </ssd:Elements></ssd:System>
    {EXPERIMENT}''')

    class Hand(Observer):
        def prepare(self, execution):
            self.execution = execution

        def observed(self, k, t):
            self.execution.set_inputs({"I.u": float(k)})
            if k == 10 and stop_early:
                self.execution.stop()
    stop_early = False
    recorder = Recorder()
    with read_system(path) as system:
        execution = Execution(system, RunConfig(step=0.1))
        execution.run([recorder, Hand()])
        with pytest.raises(OrchestratorError, match=r"'I.x' is not an input that no connection feeds"):
            execution.set_inputs({"I.x": 1.0})
    np.testing.assert_allclose(recorder.result["I.x"], 0.1 * np.cumsum(np.arange(11)) - 0.1 * np.arange(11), atol=1e-12)
    # an observer may end the run, normally, after a communication point
    stop_early, recorder = True, Recorder(csv_path=folder / "early.csv")
    with read_system(path) as system:
        assert Execution(system, RunConfig(step=0.05)).run([recorder, Hand()]) == 10
    assert len(recorder.result) == 11 and (folder / "early.csv").exists()


# -- a binding's parameters, mapped: each rule by itself ----------------------------------------------------------

def test_a_mapping_renames_transforms_and_drops_units_as_its_entries_say():
    from orchestrator.ssp import (LinearTransformation, MappingEntry, MappingTransformation, Parameter,
                                  ParameterBinding, ParameterMapping, ParameterSet)
    from orchestrator.structure import _bound

    speed = Parameter("speed", "Real", 36.0, "km/h", "p.ssv, line 3")
    gear = Parameter("gear", "Integer", 2, None, "p.ssv, line 4")
    mode = Parameter("mode", "Enumeration", "fast", None, "p.ssv, line 5")
    on = Parameter("on", "Boolean", True, None, "p.ssv, line 6")
    mapping = ParameterMapping((
        MappingEntry("speed", "v", LinearTransformation(2.0, -1.0)),                       # 2 * 36 - 1, still km/h
        MappingEntry("speed", "v_raw", None, suppress_unit_conversion=True),               # the number, no unit
        MappingEntry("gear", "g", MappingTransformation("Integer", ((1, 10), (2, 20)))),
        MappingEntry("mode", "m", MappingTransformation("Enumeration", (("fast", "slow"),))),
        MappingEntry("on", "off", MappingTransformation("Boolean", ((True, False),))),
        MappingEntry("nothing", "x"),                                                      # names no parameter
        MappingEntry("gear", "g_same"),
    ), "m.ssm")
    pairs, unmatched = _bound(ParameterBinding(ParameterSet("p", (speed, gear, mode, on)), "p.ssv", "C.", mapping))
    assert pairs == [
        (Parameter("speed", "Real", 71.0, "km/h"), "C.v"), (Parameter("speed", "Real", 36.0, None), "C.v_raw"),
        (Parameter("gear", "Integer", 20, None), "C.g"), (Parameter("mode", "Enumeration", "slow"), "C.m"),
        (Parameter("on", "Boolean", False), "C.off"), (gear, "C.g_same")]
    assert [p.where for p, _ in pairs] == [speed.where, speed.where, gear.where, mode.where, on.where, gear.where]
    assert unmatched == [mapping.entries[5]]
    # without a mapping every parameter applies, under the prefix
    assert _bound(ParameterBinding(ParameterSet("p", (speed, gear)), None, "Sub.")) == (
        [(speed, "Sub.speed"), (gear, "Sub.gear")], [])


def test_a_linear_transformation_of_a_parameter_that_is_not_real_is_refused_naming_the_mapping():
    from orchestrator.ssp import (LinearTransformation, MappingEntry, Parameter, ParameterBinding, ParameterMapping,
                                  ParameterSet)
    from orchestrator.structure import _bound

    binding = ParameterBinding(ParameterSet("p", (Parameter("gear", "Integer", 2),)), None, "",
                               ParameterMapping((MappingEntry("gear", "g", LinearTransformation(2.0)),), "m.ssm"))
    with pytest.raises(OrchestratorError) as refused:
        _bound(binding)
    assert str(refused.value) == "m.ssm: mapping entry 'gear': a LinearTransformation needs a Real parameter"


# -- what connections cannot join ---------------------------------------------------------------------------------

@pytest.mark.parametrize("start, end, message", [
    ("C.y", "G.y", "connection C.y -> G.y: connects two sources of data (output and output)"),
    ("G.u", "H.u", "connection G.u -> H.u: connects two destinations of data (input and input)"),
])
def test_a_connection_between_two_sources_or_two_destinations_is_refused(folder, start, end, message):
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("C", "Clock")}{component("G", "Gain")}{component("H", "Gain")}</ssd:Elements>
      <ssd:Connections>{connection(start, end)}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    with pytest.raises(OrchestratorError, match=rf"^{re.escape(str(path))}, line \d+: {re.escape(message)}$"):
        run(path, step=0.5)


# -- which binding gives a value: bindings at every level, in order -------------------------------------------

def gain_with(folder, own_bindings: str, system_bindings: str = ""):
    return ssd(folder, f'''
    <ssd:System name="Root">{system_bindings}
      <ssd:Elements>{component("C", "Clock")}{component("G", "Gain", bindings=own_bindings)}</ssd:Elements>
      <ssd:Connections>{connection("C.y", "G.u")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')


def parameter_set(*pairs, prefix=""):
    items = "".join(f'<ssv:Parameter name="{n}"><ssv:Real value="{v}"/></ssv:Parameter>' for n, v in pairs)
    return (f'<ssd:ParameterBinding prefix="{prefix}"><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="p">'
            f'<ssv:Parameters>{items}</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>')


@pytest.mark.parametrize("own, system, gain", [
    ([("k", 3)], [], 3.0),
    ([("k", 3)], [("G.k", 6)], 6.0),                       # the enclosing system's binding over the component's own
    ([("k", 2), ("k", 5)], [], 5.0),                       # of one level, the later binding
    ([], [("G.k", 4), ("G.k", 7)], 7.0),
], ids=["own", "system over own", "later own", "later system"])
def test_the_binding_of_the_outermost_level_and_then_the_later_one_gives_the_value(folder, own, system, gain):
    own_bindings = ("<ssd:ParameterBindings>" + "".join(parameter_set(p) for p in own) + "</ssd:ParameterBindings>"
                    if own else "")
    system_bindings = ("<ssd:ParameterBindings>" + "".join(parameter_set(p) for p in system) +
                       "</ssd:ParameterBindings>" if system else "")
    result = run(gain_with(folder, own_bindings, system_bindings), step=0.5)
    assert result["G.y"][-1] == pytest.approx(gain * 1.0)
    assert run(gain_with(folder, own_bindings, system_bindings), step=0.5, values={"G.k": 10})["G.y"][-1] == 10.0


@pytest.mark.parametrize("item, gear", [("fast", 2), ("slow", 1), ("2", 2)])
def test_an_enumeration_is_set_by_the_name_or_the_number_of_its_item(folder, item, gear):
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("G", "Gear", bindings=values(("mode", "Enumeration", item, "")))}</ssd:Elements>
    </ssd:System>{EXPERIMENT}''')
    assert list(run(path, step=0.5)["G.gear"]) == [gear] * 3


def test_an_enumeration_item_that_the_type_does_not_have_is_refused_naming_its_items(folder):
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Elements>{component("G", "Gear", bindings=values(("mode", "Enumeration", "medium", "")))}</ssd:Elements>
    </ssd:System>{EXPERIMENT}''')
    with pytest.raises(OrchestratorError, match=r"line \d+: parameter 'mode': 'medium' is not an item of Mode "
                                                r"\(slow, fast\)$"):
        run(path, step=0.5)


def test_a_system_parameter_has_the_value_of_its_binding(folder):
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Connectors><ssd:Connector name="gain" kind="parameter"><ssc:Real/></ssd:Connector></ssd:Connectors>
      <ssd:ParameterBindings>{parameter_set(("gain", 1.5))}{parameter_set(("gain", 2.5))}</ssd:ParameterBindings>
      <ssd:Elements>{component("C", "Clock")}{component("G", "Gain")}</ssd:Elements>
      <ssd:Connections>{connection("C.y", "G.u")}{connection("gain", "G.k")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    with read_system(path) as system:
        execution = Execution(system, RunConfig(step=0.5))
        try:
            assert execution.flat.system_parameters() == {"gain": 2.5}
        finally:
            execution.close()
    assert run(path, step=0.5)["G.y"][-1] == pytest.approx(2.5)


@pytest.mark.parametrize("entries, said", [
    ('<ssm:MappingEntry source="gain" target="k"/><ssm:MappingEntry source="bias" target="c"/>',
     "2 mapping entries name no parameter"),
    ('<ssm:MappingEntry source="bias" target="c"/>', "1 mapping entry names no parameter"),
])
def test_mapping_entries_that_name_no_parameter_are_said_or_with_strict_refused(folder, entries, said):
    (folder / "p.ssv").write_text(
        '<?xml version="1.0"?><ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
        ' version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="k"><ssv:Real value="3"/></ssv:Parameter>'
        '</ssv:Parameters></ssv:ParameterSet>')
    (folder / "m.ssm").write_text(
        '<?xml version="1.0"?><ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameter'
        f'Mapping" version="1.0"><ssm:MappingEntry source="k" target="k"/>{entries}</ssm:ParameterMapping>')
    bindings = ('<ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv"><ssd:ParameterMapping source="m.ssm"/>'
                '</ssd:ParameterBinding></ssd:ParameterBindings>')
    path = gain_with(folder, bindings)
    first = re.search(r'source="(\w+)" target="(\w+)"', entries).groups()
    problem = f"{folder / 'm.ssm'}: {said} of {folder / 'p.ssv'} (first: '{first[0]}' -> '{first[1]}')"
    with read_system(path) as system:
        execution = Execution(system, RunConfig(step=0.5))
        try:
            assert f"{problem}; ignored" in execution.flat.notes
        finally:
            execution.close()
    assert run(path, step=0.5)["G.y"][-1] == pytest.approx(3.0)
    with pytest.raises(OrchestratorError) as refused:
        run(path, step=0.5, strict=True)
    assert str(refused.value) == problem


@pytest.mark.parametrize("name, message", [
    ("G.gain", "value G.gain = 2: component 'G' (Gain.fmu) has no variable 'gain'"),
    ("Nobody.k", "value Nobody.k = 2: no component or system connector 'Nobody.k' in {path}"),
])
def test_a_run_value_for_a_name_that_is_nowhere_is_refused_naming_it(folder, name, message):
    path = gain_with(folder, "")
    with pytest.raises(OrchestratorError) as refused:
        run(path, step=0.5, values={name: 2})
    assert str(refused.value) == message.format(path=path)


@pytest.mark.parametrize("bound, transformation, gain", [
    (["gain", "G.k=4"], "", 4.0),                   # the later binding of one level, whichever way it reaches G.k
    (["G.k=4", "gain"], "", 2.5),
    (["G.k=4", "gain", "G.k=5"], "", 5.0),          # an earlier one through a connection did win here
    (["G.k=4", "gain"], '<ssc:LinearTransformation factor="2" offset="0.5"/>', 5.5),
], ids=["connector first", "target first", "target last", "transformed"])
def test_a_parameter_given_directly_and_through_a_system_parameter_takes_the_later_binding_of_a_level(
        folder, bound, transformation, gain):
    sets = {"gain": parameter_set(("gain", 2.5)), "G.k=4": parameter_set(("k", 4.0), prefix="G."),
            "G.k=5": parameter_set(("k", 5.0), prefix="G.")}
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Connectors><ssd:Connector name="gain" kind="parameter"><ssc:Real/></ssd:Connector></ssd:Connectors>
      <ssd:ParameterBindings>{"".join(sets[b] for b in bound)}</ssd:ParameterBindings>
      <ssd:Elements>{component("C", "Clock")}{component("G", "Gain")}</ssd:Elements>
      <ssd:Connections>{connection("C.y", "G.u")}{connection("gain", "G.k", transformation)}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    assert run(path, step=0.5)["G.y"][-1] == pytest.approx(gain)
    # the caller's value is over every binding
    assert run(path, step=0.5, values={"gain": 1.0, "G.k": 3.0})["G.y"][-1] == pytest.approx(3.0)


def test_an_inout_connector_of_a_system_passes_a_signal_either_way(folder):
    path = ssd(folder, f'''
    <ssd:System name="Root">
      <ssd:Connectors><ssd:Connector name="bus" kind="inout"><ssc:Real/></ssd:Connector></ssd:Connectors>
      <ssd:Elements>{component("C", "Clock")}{component("G", "Gain")}</ssd:Elements>
      <ssd:Connections>{connection("C.y", "bus")}{connection("bus", "G.u")}</ssd:Connections>
    </ssd:System>{EXPERIMENT}''')
    assert list(run(path, step=0.5)["G.y"]) == [0.0, 0.5, 1.0]
