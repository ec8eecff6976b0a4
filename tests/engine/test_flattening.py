"""The flattening of a system, each rule by itself: which end of a connection is the source (by the kinds of
its connectors, whatever the order it is written in), the units along a way and of the values given, the
types of values, and what a loose file gives (a warning, or with ``strict`` an error).

Each system is an SSD written out in full around small native FMUs (``cfmu``); each expectation is worked
out by hand.
"""
import math
import shutil

import pytest

from cfmu import CModel, Var, build
from orchestrator import OrchestratorError
from orchestrator.instance import FmuModel
from orchestrator.ssp import DefaultExperiment, read_system
from orchestrator.ssp_writer import write_flat_ssd
from orchestrator.structure import flatten
from ssd_text import EXPERIMENT, component, connection, connectors, schema_problems, ssd, values

CLOCK = CModel("Clock", [Var("y", causality="output")], outputs="V(y) = t;", dependencies={})
GAIN = CModel("Gain", [Var("u", causality="input", start=0.0), Var("k", causality="parameter", start=1.0),
                       Var("y", causality="output")], outputs="V(y) = V(k) * V(u);", dependencies={"y": ["u"]})
# a speed in km/h; a plant whose parameter and input are in m/s
SPEEDO = CModel("Speedo", [Var("v", causality="output", unit="km/h")], outputs="V(v) = 36.0;", dependencies={},
                units={"km/h": {"m": 1, "s": -1, "factor": 1 / 3.6}})
PLANT = CModel("Plant", [Var("speed", causality="parameter", start=1.0, unit="m/s"),
                         Var("vin", causality="input", start=0.0, unit="m/s"), Var("seen", causality="output")],
               outputs="V(seen) = V(speed) + V(vin);", dependencies={"seen": ["vin"]}, units={"m/s": {"m": 1, "s": -1}})
COUNT = CModel("Count", [Var("i", "Integer", "input", start=0), Var("y", causality="output")], outputs="V(y) = V(i);",
               dependencies={"y": ["i"]})
GEAR = CModel("Gear", [Var("mode", "Enumeration", "parameter", start=1, declared_type="Mode"),
                       Var("gear", "Enumeration", "output", declared_type="Mode")],
              outputs="V(gear) = V(mode);", dependencies={"gear": []}, types={"Mode": {"slow": 1, "fast": 2}})
# a local variable with a start value, which FMI 2.0 lets be set before the run
# (and a parameter of a declared Real type)
TUNABLE = CModel("Tunable", [Var("u", causality="input", start=0.0), Var("w", causality="local", initial="exact",
                                                                         start=2.0), Var("y", causality="output"),
                             Var("gap", causality="parameter", start=0.0, declared_type="Length")],
                 outputs="V(y) = V(w) * V(u) + V(gap);", dependencies={"y": ["u"]}, units={"m": {"m": 1}},
                 types={"Length": {"unit": "m"}})
# FMI 3.0 integers of three widths and an enumeration (64-bit in FMI 3.0)
WIDE = CModel("Wide", [Var("big", "Int64", "parameter", start=0), Var("small", "Int8", "parameter", start=0),
                       Var("byte", "UInt8", "parameter", start=0),
                       Var("mode", "Enumeration", "parameter", start=1, declared_type="Mode"),
                       Var("y", "Float64", causality="output"), Var("ratio", "Float32", "parameter", start=1.0)],
              outputs="V(y) = (double)V(big);", dependencies={"y": []}, types={"Mode": {"slow": 1, "fast": 2}},
              fmi_version=3)
TICKING = CModel("Ticking", [Var("tick", "Clock", causality="output")], dependencies={"tick": []}, fmi_version=3)
UNITS = ('<ssd:Units><ssc:Unit name="km/h"><ssc:BaseUnit m="1" s="-1" factor="0.2777777777777778"/></ssc:Unit>'
         '<ssc:Unit name="m/s"><ssc:BaseUnit m="1" s="-1"/></ssc:Unit></ssd:Units>')


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fmus")
    return [build(m, folder) for m in (CLOCK, GAIN, SPEEDO, PLANT, COUNT, GEAR, TUNABLE, WIDE, TICKING)]


@pytest.fixture
def folder(tmp_path, fmus):
    for path in fmus:
        shutil.copy(path, tmp_path / path.name)
    return tmp_path


def flat_of(folder, body, strict=False):
    """The flat system of an SSD of ``body`` (the root system and what follows it)."""
    return flatten(read_system(ssd(folder, body)), FmuModel, strict)


def root(elements, connections, own="", bindings="", after=""):
    return f'''
    <ssd:System name="Root">{own}{bindings}
      <ssd:Elements>{elements}</ssd:Elements>
      {f"<ssd:Connections>{connections}</ssd:Connections>" if connections else ""}
    </ssd:System>{after}{EXPERIMENT}'''


def sub(name, elements, inside):
    """A sub-system with one inout connector ``io``."""
    return (f'<ssd:System name="{name}">{connectors(("io", "inout", "Real", ""))}<ssd:Elements>{elements}'
            f'</ssd:Elements><ssd:Connections>{inside}</ssd:Connections></ssd:System>')


def line_of(path, text):
    """The number of the first line of ``path`` that holds ``text``."""
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if text in line)


def routes(flat):
    return [(r.start, r.end) for r in flat.routes]


# -- which end is the source -------------------------------------------------------------------------------

C, G = component("C", "Clock"), component("G", "Gain")
OWN = connectors(("in", "input", "Real", ""), ("par", "parameter", "Real", ""), ("out", "output", "Real", ""),
                 ("calc", "calculatedParameter", "Real", ""))
FED_BY_C = sub("S", C, connection("C.y", "io"))      # S.io gives S.C.y
FEEDS_G = sub("S", G, connection("io", "G.u"))       # S.io feeds S.G.u


@pytest.mark.parametrize("elements, start, end, outcome", [
    (C + G, "C.y", "G.u", ("routes", [("C.y", "G.u")])),
    (C + G, "G.u", "C.y", ("routes", [("C.y", "G.u")])),                 # written from the input to the output
    (C + G, "in", "G.u", ("value of in", 3.0)),                          # the system's input flows in
    (C + G, "G.u", "in", ("value of in", 3.0)),
    (C + G, "G.y", "out", ("output", ("out", "G", "y"))),                # into the system's output
    (C + G, "out", "G.y", ("output", ("out", "G", "y"))),
    (C + G, "in", "par", ("error", "connects two sources of data (input and parameter)")),
    (C + G, "out", "calc", ("error", "connects two destinations of data (output and calculatedParameter)")),
    (C + G, "C.y", "G.y", ("error", "connects two sources of data (output and output)")),
    (C + G, "G.u", "G.k", ("error", "connects two destinations of data (input and parameter)")),
    # an inout connector of a sub-system is whichever end the other is not
    (FED_BY_C.replace('"S"', '"S1"') + FEEDS_G.replace('"S"', '"S2"'), "S1.io", "S2.io",
     ("routes", [("S1.C.y", "S2.G.u")])),
    (FED_BY_C + G, "G.u", "S.io", ("routes", [("S.C.y", "G.u")])),
    (FEEDS_G + C, "S.io", "C.y", ("routes", [("C.y", "S.G.u")])),
    (FED_BY_C, "out", "S.io", ("output", ("out", "S.C", "y"))),
    (C + G, "G.y", "calc", ("output", ("calc", "G", "y"))),              # a calculated parameter is one too
    (C + G, "in", "out", ("outputs", {})),                               # the system's input to its output: no FMU
])
def test_the_source_of_a_connection_is_told_by_the_kinds_of_its_ends(folder, elements, start, end, outcome):
    body = root(elements, connection(start, end), own=OWN)
    what, expected = outcome
    if what == "error":
        with pytest.raises(OrchestratorError) as refused:
            flat_of(folder, body)
        assert str(refused.value).endswith(f": connection {start} -> {end}: {expected}")
        return
    flat = flat_of(folder, body)
    if what == "routes":
        assert routes(flat) == expected and flat.outputs == {}
    elif what == "output":
        name, component_name, variable = expected
        assert routes(flat) == [] and {k: v[:2] for k, v in flat.outputs.items()} == {name: (component_name, variable)}
    elif what == "outputs":
        assert routes(flat) == [] and flat.outputs == expected
    else:
        assert routes(flat) == [] and flat.start_values({"in": 3.0})["G"] == {"u": expected}


def test_a_clock_connected_to_a_real_is_refused_naming_both_types(folder):
    with pytest.raises(OrchestratorError, match=r"connection T\.tick -> G\.u: connects a Clock to a Real$"):
        flat_of(folder, root(component("T", "Ticking") + G, connection("T.tick", "G.u")))


@pytest.mark.parametrize("source, message", [
    ("C.y", "connects a Real to an Integer"),
])
def test_numbers_of_different_kinds_are_not_connected(folder, source, message):
    with pytest.raises(OrchestratorError, match=rf"connection {source} -> N\.i: {message}$"):
        flat_of(folder, root(C + component("N", "Count"), connection(source, "N.i")))


def test_a_system_connector_of_a_declared_type_is_held_to_it(folder):
    inner = (f'<ssd:System name="S">{connectors(("x", "input", "Integer", ""))}<ssd:Elements>{G}</ssd:Elements>'
             f'<ssd:Connections>{connection("x", "G.u")}</ssd:Connections></ssd:System>')
    with pytest.raises(OrchestratorError, match=r"connection C\.y -> S\.x: connects a Real to an Integer$"):
        flat_of(folder, root(C + inner, connection("C.y", "S.x")))


def test_a_connector_without_a_type_joined_to_an_integer_and_an_enumeration_carries_their_number(folder):
    # Integer and Enumeration may be connected, so a connector joined to both is no ambiguity
    own = connectors(("p", "parameter", None, "")) + values(("p", "Integer", "2", ""))
    flat = flat_of(folder, root(component("N", "Count") + component("R", "Gear"),
                                connection("p", "N.i") + connection("p", "R.mode"), own=own))
    values_set = flat.start_values()
    assert (values_set["N"], values_set["R"]) == ({"i": 2}, {"mode": 2})


# -- units along the way, and of the values given ---------------------------------------------------------

def test_a_way_through_a_connector_without_a_unit_converts_from_its_start_to_its_end(folder):
    # Speedo.v (km/h) -> S.x (no unit) -> S.P.vin (m/s)
    inner = (f'<ssd:System name="S">{connectors(("x", "input", "Real", ""))}<ssd:Elements>'
             f'{component("P", "Plant")}</ssd:Elements><ssd:Connections>{connection("x", "P.vin")}'
             f'</ssd:Connections></ssd:System>')
    flat = flat_of(folder, root(component("V", "Speedo") + inner, connection("V.v", "S.x"), after=UNITS))
    assert routes(flat) == [("V.v", "S.P.vin")]
    assert flat.routes[0].affine.factor == pytest.approx(1 / 3.6, rel=1e-15) and flat.routes[0].affine.offset == 0.0


@pytest.mark.parametrize("binding, speed", [
    ("", 10.0),                                          # 36 km/h given by the run, 10 m/s at the FMU
    (values(("speed", "Real", "10", ' unit="m/s"')), 10.0),   # 10 m/s is 36 km/h at the connector, 10 m/s again
    (values(("speed", "Real", "36", "")), 10.0),          # a value without a unit is in the connector's
])
def test_a_value_reaches_the_fmu_in_its_unit_through_a_connector_with_another(folder, binding, speed):
    own = connectors(("speed", "parameter", "Real", ' unit="km/h"'))
    flat = flat_of(folder, root(component("P", "Plant"), connection("speed", "P.speed"), own=own, bindings=binding,
                                after=UNITS))
    run_values = {} if binding else {"speed": 36.0}
    assert flat.start_values(run_values)["P"]["speed"] == pytest.approx(speed, rel=1e-15)


def test_a_value_with_a_unit_for_a_connector_without_one_is_converted_to_the_unit_of_what_it_feeds(folder):
    own = connectors(("speed", "parameter", "Real", ""))
    flat = flat_of(folder, root(component("P", "Plant"), connection("speed", "P.speed"), own=own,
                                bindings=values(("speed", "Real", "36", ' unit="km/h"')), after=UNITS))
    assert flat.start_values()["P"]["speed"] == pytest.approx(10.0, rel=1e-15)


def test_a_value_with_a_unit_for_a_variable_without_one_is_taken_as_it_is(folder):
    flat = flat_of(folder, root(component("G", "Gain", bindings=values(("k", "Real", "36", ' unit="km/h"'))), "",
                                after=UNITS))
    assert flat.start_values()["G"] == {"k": 36.0}


def test_a_connector_gives_its_unit_to_an_fmu_variable_without_one(folder):
    # Speedo.v in km/h -> G.u, which has no unit in the FMU and m/s in its connector
    gain = component("G", "Gain", connectors=connectors(("u", "input", "Real", ' unit="m/s"')))
    flat = flat_of(folder, root(component("V", "Speedo") + gain, connection("V.v", "G.u"), after=UNITS))
    assert flat.routes[0].affine.factor == pytest.approx(1 / 3.6, rel=1e-15) and flat.notes == []


def test_a_connector_unit_unlike_the_fmus_is_a_warning_and_the_fmus_is_used_or_with_strict_an_error(folder):
    # Speedo.v in km/h -> P.vin, in m/s in the FMU, declared km/h in the SSD: converted to the FMU's m/s
    plant = component("P", "Plant", connectors=connectors(("vin", "input", "Real", ' unit="km/h"')))
    body = root(component("V", "Speedo") + plant, connection("V.v", "P.vin"), after=UNITS)
    flat = flat_of(folder, body)
    assert flat.routes[0].affine.factor == pytest.approx(1 / 3.6, rel=1e-15)
    message = ("connector 'P.vin' declares unit 'km/h', but the FMU (Plant.fmu) has the variable in 'm/s'")
    assert len(flat.notes) == 1 and flat.notes[0].endswith(f"{message}; the FMU's unit is used")
    with pytest.raises(OrchestratorError) as refused:
        flat_of(folder, body, strict=True)
    assert str(refused.value).endswith(message)


@pytest.mark.parametrize("declared, warned", [
    ("m.s-1", False),        # another name, defined as the same unit
    ("km/h", True),
    ("ft/s", True),          # defined nowhere
])
def test_a_connector_unit_of_another_name_is_warned_about_unless_it_is_the_same_unit(folder, declared, warned):
    plant = component("P", "Plant", connectors=connectors(("vin", "input", "Real", f' unit="{declared}"')))
    units = UNITS.replace("</ssd:Units>", '<ssc:Unit name="m.s-1"><ssc:BaseUnit m="1" s="-1"/></ssc:Unit></ssd:Units>')
    flat = flat_of(folder, root(component("V", "Speedo") + plant, connection("V.v", "P.vin"), after=units))
    assert flat.routes[0].affine.factor == pytest.approx(1 / 3.6, rel=1e-15)   # to the FMU's m/s
    assert [n for n in flat.notes if "declares unit" in n] == ([
        f"{flat.structure.path}, line {line_of(flat.structure.path, '<ssd:Connector ')}: connector 'P.vin' declares "
        f"unit '{declared}', but the FMU (Plant.fmu) has the variable in 'm/s'; the FMU's unit is used"] if warned else [])


@pytest.mark.parametrize("strict", [False, True])
def test_a_conversion_between_units_without_definitions_passes_the_value_or_with_strict_is_an_error(folder, strict):
    # Speedo.v in km/h (defined by the FMU) -> P.vin in "mph", which nothing defines
    plant = component("P", "Plant", connectors=connectors(("vin", "input", "Real", "")))
    gain = component("G", "Gain", connectors=connectors(("u", "input", "Real", ' unit="mph"')))
    body = root(component("V", "Speedo") + plant + gain, connection("V.v", "G.u"))
    message = "units 'km/h' and 'mph' differ and 'mph' has no definition to convert by"
    if strict:
        with pytest.raises(OrchestratorError, match=f"{message}$"):
            flat_of(folder, body, strict=True)
    else:
        flat = flat_of(folder, body)
        assert flat.routes[0].affine.factor == 1.0
        assert len(flat.notes) == 1 and flat.notes[0].endswith(f"{message}; the value is passed unconverted")


# -- the types of the values given ------------------------------------------------------------------------

@pytest.mark.parametrize("binding, mode", [
    (values(("mode", "Enumeration", "fast", "")), 2),      # by the name of its item
    (values(("mode", "Integer", "2", "")), 2),             # by its number
    (values(("mode", "Enumeration", "1", "")), 1),         # a name that is a number
])
def test_an_enumeration_is_given_by_the_name_or_the_number_of_its_item(folder, binding, mode):
    flat = flat_of(folder, root(component("E", "Gear", bindings=binding), ""))
    value = flat.start_values()["E"]["mode"]
    assert value == mode and type(value) is int


@pytest.mark.parametrize("given, message", [
    ("gear", "'gear' is not an item of Mode (slow, fast)"),
    (2.0, "a float value cannot set an Enumeration variable"),
    (1 << 31, "2147483648 is outside the range of an FMI Enumeration (-2147483648 to 2147483647)"),
])
def test_an_enumeration_value_that_is_no_item_is_refused_naming_it(folder, given, message):
    flat = flat_of(folder, root(component("E", "Gear"), ""))
    with pytest.raises(OrchestratorError) as refused:
        flat.start_values({"E.mode": given})
    assert str(refused.value) == f"value E.mode = {given}: {message}"


@pytest.mark.parametrize("fmu, declared, refused", [
    ("Gain", ("k", "input", "Real", ""), None),               # a parameter may be declared an input
    ("Gain", ("u", "parameter", "Real", ""), None),           # and an input a parameter
    ("Gain", ("y", "calculatedParameter", "Real", ""), None),
    ("Gain", ("u", "inout", "Real", ""), None),
    ("Gain", ("y", "inout", "Real", ""), None),
    ("Tunable", ("w", "parameter", "Real", ""), None),        # a local variable FMI 2.0 lets be set
    ("Tunable", ("w", "input", "Real", ""), None),
    ("Gain", ("y", "input", "Real", ""), "connector 'X.y' is declared input, but the FMU (Gain.fmu) has it as output"),
    ("Gain", ("y", "parameter", "Real", ""), "connector 'X.y' is declared parameter, but the FMU (Gain.fmu) has it as "
                                             "output"),
    ("Tunable", ("w", "output", "Real", ""), "connector 'X.w' is declared output, but the FMU (Tunable.fmu) has it as "
                                             "local"),
    ("Count", ("i", "input", "Real", ""), "connector 'X.i' is declared Real, but the FMU (Count.fmu) has an Integer"),
])
def test_a_connector_of_a_component_is_declared_as_its_fmu_variable_allows(folder, fmu, declared, refused):
    path = ssd(folder, root(component("X", fmu, connectors=connectors(declared)), ""))
    line = line_of(path, "<ssd:Connector ")
    if refused is None:
        assert flatten(read_system(path), FmuModel).notes == []
    else:
        with pytest.raises(OrchestratorError) as error:
            flatten(read_system(path), FmuModel)
        assert str(error.value) == f"{path}, line {line}: {refused}"


def test_a_connector_kind_that_ssp_does_not_have_is_named_in_an_ssp_2_file_which_has_no_schema(folder):
    path = ssd(folder, root(component("X", "Gain", connectors=connectors(("u", "sideways", "Real", ""))), ""),
               version="2.0")
    with pytest.raises(OrchestratorError) as error:
        flatten(read_system(path), FmuModel)
    assert str(error.value) == f"{path}, line {line_of(path, '<ssd:Connector ')}: connector 'X.u': unknown kind 'sideways'"


# -- where a value comes from ---------------------------------------------------------------------------

def test_of_the_bindings_of_one_level_the_last_wins(folder):
    three = values(("k", "Real", "1", ""), ("k", "Real", "2", ""), ("k", "Real", "3", ""))
    assert flat_of(folder, root(component("G", "Gain", bindings=three), "")).start_values()["G"] == {"k": 3.0}


def test_a_system_parameter_flows_through_the_mapping_of_its_connection(folder):
    own = connectors(("n", "parameter", "Integer", ""))
    mapping = ('<ssc:IntegerMappingTransformation><ssc:MapEntry source="1" target="10"/><ssc:MapEntry source="2" '
               'target="20"/></ssc:IntegerMappingTransformation>')
    flat = flat_of(folder, root(component("N", "Count"), connection("n", "N.i", mapping), own=own,
                                bindings=values(("n", "Integer", "2", ""))))
    assert flat.start_values()["N"] == {"i": 20} and flat.start_values({"n": 1})["N"] == {"i": 10}


FROM_C = 'startElement="C"'


def test_a_route_is_placed_at_the_connection_that_leaves_its_source(folder):
    # C.y -> S.x at the root, S.x -> S.G.u inside S
    inner = (f'<ssd:System name="S">{connectors(("x", "input", "Real", ""))}<ssd:Elements>{G}</ssd:Elements>'
             f'<ssd:Connections>\n{connection("x", "G.u")}\n</ssd:Connections></ssd:System>')
    path = ssd(folder, root(C + inner, "\n" + connection("C.y", "S.x") + "\n"))
    flat = flatten(read_system(path), FmuModel)
    assert routes(flat) == [("C.y", "S.G.u")]
    assert flat.routes[0].where == f"{path}, line {line_of(path, FROM_C)}"


def test_an_fmu_parameter_fed_by_an_output_during_the_run_is_refused_at_its_connection(folder):
    path = ssd(folder, root(C + G, "\n" + connection("C.y", "G.k") + "\n"))
    with pytest.raises(OrchestratorError) as refused:
        flatten(read_system(path), FmuModel)
    assert str(refused.value) == (f"{path}, line {line_of(path, FROM_C)}: 'G.k' is an FMU parameter; "
                                  f"only inputs can be fed by 'C.y' during the run")


@pytest.mark.parametrize("elements, fed", [
    ("S", ""),
    ("G S", connection("S.y", "G.u")),   # G.u, traced first, is fed from the cycle without being part of it
])
def test_connections_through_connectors_that_form_a_cycle_are_refused(folder, elements, fed):
    # inside S its input x feeds its output y; at the root S.y feeds S.x
    inner = (f'<ssd:System name="S">{connectors(("x", "input", "Real", ""), ("y", "output", "Real", ""))}'
             f'<ssd:Elements>{component("H", "Gain")}</ssd:Elements><ssd:Connections>{connection("x", "y")}'
             f'</ssd:Connections></ssd:System>')
    body = root("".join({"G": G, "S": inner}[e] for e in elements.split()), connection("S.y", "S.x") + fed)
    with pytest.raises(OrchestratorError, match=r"the connections through 'S\.[xy]' form a cycle$"):
        flat_of(folder, body)


def test_only_the_root_systems_outputs_are_the_systems_outputs(folder):
    inner = (f'<ssd:System name="S">{connectors(("y", "output", "Real", ""))}<ssd:Elements>{G}</ssd:Elements>'
             f'<ssd:Connections>{connection("G.y", "y")}</ssd:Connections></ssd:System>')
    flat = flat_of(folder, root(inner, connection("S.y", "out"), own=OWN))
    assert {k: v[:2] for k, v in flat.outputs.items()} == {"out": ("S.G", "y")}


def test_a_connection_without_an_element_names_a_connector_of_its_own_system_not_an_fmu_variable(folder):
    # startConnector="C.y" without a startElement is a connector of Root named "C.y", which it has not
    body = root(C + G, '<ssd:Connection startConnector="C.y" endElement="G" endConnector="u"/>')
    with pytest.raises(OrchestratorError, match=r"connection C\.y -> G\.u: system 'Root' has no connector 'C\.y'$"):
        flat_of(folder, body)


# -- what is loose: a warning, or with strict an error ----------------------------------------------------

def test_a_component_binding_naming_no_variable_is_a_warning_or_with_strict_an_error(folder):
    path = ssd(folder, root(component("G", "Gain", bindings=values(("kk", "Real", "2", ""))), ""))
    line = line_of(path, 'name="kk"')
    problem = f"{path}, line {line}: parameter 'kk': component 'G' (Gain.fmu) has no variable 'kk'"
    assert flatten(read_system(path), FmuModel).notes == [f"{problem}; ignored (SSP 5.6.1)"]
    with pytest.raises(OrchestratorError) as refused:
        flatten(read_system(path), FmuModel, strict=True)
    assert str(refused.value) == problem


def test_the_flat_ssd_written_says_what_it_left_out_or_with_strict_refuses_it(folder, tmp_path):
    path = ssd(folder, root(component("G", "Gain", bindings=values(("k", "Real", "2", ""), ("kk", "Real", "3", ""))),
                            ""))
    notes = []
    flat_path = write_flat_ssd(read_system(path), tmp_path / "flat.ssd", notes=notes)
    assert len(notes) == 1 and "component 'G' (Gain.fmu) has no variable 'kk'; ignored" in notes[0]
    assert flatten(read_system(flat_path), FmuModel).start_values()["G"] == {"k": 2.0}
    with pytest.raises(OrchestratorError, match="has no variable 'kk'$"):
        write_flat_ssd(read_system(path), tmp_path / "strict.ssd", strict=True)


def test_the_flat_ssd_flattens_into_the_same_flat_system(folder, tmp_path):
    # a way through a sub-system's connector with a unit conversion, a connection's own linear transformation, one
    # that converts nothing, a bound enumeration, a binding of the sub-system: the flat SSD (one level, its FMUs by
    # their qualified names) holds all of it
    inner = (f'<ssd:System name="S">{connectors(("x", "input", "Real", ""))}'
             f'{values(("P.speed", "Real", "5", ""))}<ssd:Elements>{component("P", "Plant")}</ssd:Elements>'
             f'<ssd:Connections>{connection("x", "P.vin")}</ssd:Connections></ssd:System>')
    gear = component("R", "Gear", bindings=values(("mode", "Enumeration", "fast", "")))
    scaled = connection("C.y", "G.u", '<ssc:LinearTransformation factor="2" offset="1"/>')
    body = root(component("V", "Speedo") + C + G + inner + gear + component("H", "Gain"),
                connection("V.v", "S.x") + scaled + connection("C.y", "H.u"), after=UNITS)
    path = ssd(folder, body.replace('<ssd:System name="Root">', '<ssd:System name="Root" description="a test">', 1))
    flat_path = write_flat_ssd(read_system(path), tmp_path / "out" / "flat.ssd")
    assert schema_problems(flat_path) == []
    before, after = flatten(read_system(path), FmuModel), flatten(read_system(flat_path), FmuModel)
    assert list(after.components) == ["V", "C", "G", "S.P", "R", "H"] == list(before.components)
    assert [after.components[n].model.path for n in after.components] == \
        [before.components[n].model.path for n in before.components]
    assert [(r.start, r.end, r.affine.factor, r.affine.offset) for r in after.routes] == \
        [(r.start, r.end, r.affine.factor, r.affine.offset) for r in before.routes] == [
            ("C.y", "G.u", 2.0, 1.0), ("V.v", "S.P.vin", pytest.approx(1 / 3.6, rel=1e-15), 0.0),
            ("C.y", "H.u", 1.0, 0.0)]
    assert after.start_values() == before.start_values() and before.start_values()["S.P"] == {"speed": 5.0}
    assert before.start_values()["R"] == {"mode": 2}
    with read_system(flat_path) as flat:
        elements = {e.name: e for e in flat.system.elements}
        assert [(k.name, k.kind, k.type) for k in elements["V"].connectors] == [("v", "output", "Real")]
        assert [(k.name, k.kind, k.type) for k in elements["S.P"].connectors] == [("vin", "input", "Real")]
        assert [(b.parameter_set.parameters[0].name, b.parameter_set.parameters[0].type) for b in elements["R"].bindings] \
            == [("mode", "Integer")]   # an enumeration's start value as its number
        assert [(k.start_element, k.end_element, k.transformation is not None, k.suppress_unit_conversion)
                for k in flat.system.connections] == [("C", "G", True, True), ("V", "S.P", True, True),
                                                      ("C", "H", False, False)]
        assert elements["V"].source == "../Speedo.fmu" and elements["V"].bindings == ()   # no start value, no binding
        assert (flat.system.name, flat.system.description) == ("Root", "a test")
        assert flat.default_experiment == DefaultExperiment(0.0, 1.0)


# -- what the flat system is made of, and what it refuses ---------------------------------------------------

def test_each_component_is_named_by_its_qualified_name_with_its_element(folder):
    inner = f'<ssd:System name="S"><ssd:Elements>{G}</ssd:Elements></ssd:System>'
    flat = flat_of(folder, root(C + inner, ""))
    assert list(flat.components) == ["C", "S.G"]
    c, g = flat.components["C"], flat.components["S.G"]
    assert (c.name, c.element.name, c.element.source, c.model.path.name) == ("C", "C", "Clock.fmu", "Clock.fmu")
    assert (g.name, g.element.name, g.element.source, g.model.path.name) == ("S.G", "G", "Gain.fmu", "Gain.fmu")


def test_a_component_whose_fmu_is_missing_is_named_with_its_line(folder):
    path = ssd(folder, root(component("M", "Missing"), ""))
    line = line_of(path, 'name="M"')
    with pytest.raises(OrchestratorError) as refused:
        flatten(read_system(path), FmuModel)
    missing = folder / "Missing.fmu"
    assert str(refused.value) == f"{path}, line {line}: component 'M': FMU 'Missing.fmu' not found ({missing})"


BOOLEAN_MAP = ('<ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/>'
               '</ssc:BooleanMappingTransformation>')
INTEGER_MAP = ('<ssc:IntegerMappingTransformation><ssc:MapEntry source="1" target="2"/>'
               '</ssc:IntegerMappingTransformation>')


@pytest.mark.parametrize("start, end, inner, message", [
    ("C.missing", "G.u", "", "component 'C' (Clock.fmu) has no variable 'missing'"),
    ("C.y", "G.missing", "", "component 'G' (Gain.fmu) has no variable 'missing'"),
    ("C.y", "Nobody.u", "", "connection to unknown element 'Nobody'"),
    ("C.y", "G.u", BOOLEAN_MAP, "a BooleanMappingTransformation on a Real connection"),
    ("C.y", "G.u", INTEGER_MAP, "an IntegerMappingTransformation on a Real connection"),
    ("C.y", "G.u", '<ssc:LinearTransformation factor="2"/>', None),
])
def test_a_connection_is_refused_naming_what_it_cannot_be(folder, start, end, inner, message):
    body = root(C + G, connection(start, end, inner))
    if message is None:
        assert flat_of(folder, body).routes[0].affine.factor == 2.0
        return
    with pytest.raises(OrchestratorError) as refused:
        flat_of(folder, body)
    assert str(refused.value).endswith(f": connection {start} -> {end}: {message}")


@pytest.mark.parametrize("fmu, name, declared, given, outcome", [
    ("Wide", "big", "Int64", str(1 << 40), 1 << 40),      # SSP 1.0's Integer is 32-bit, SSP 2.0's Int64 is not
    ("Wide", "byte", "UInt8", "255", 255),
    ("Wide", "byte", "UInt8", "300", "parameter 'byte': 300 is outside the range of an FMI UInt8 (0 to 255)"),
    ("Wide", "byte", "Int64", "300", "parameter 'byte': 300 is outside the range of an FMI UInt8 (0 to 255)"),
    ("Count", "i", "Int64", str(1 << 40), "parameter 'i': 1099511627776 is outside the range of an FMI Integer "
                                          "(-2147483648 to 2147483647)"),
])
def test_an_ssp_2_integer_value_is_read_by_its_own_width_and_set_by_its_variable_s(folder, fmu, name, declared, given,
                                                                                    outcome):
    path = ssd(folder, root(component("X", fmu, bindings=values((name, declared, given, ""), version="2.0")), ""),
               version="2.0")
    if isinstance(outcome, str):
        with pytest.raises(OrchestratorError) as refused:
            flatten(read_system(path), FmuModel).start_values()
        assert str(refused.value).endswith(outcome)
    else:
        assert flatten(read_system(path), FmuModel).start_values()["X"] == {name: outcome}


@pytest.mark.parametrize("source", ["values.ssv", ""])
def test_a_binding_built_in_code_is_named_by_its_set_s_file_or_else_the_system_s(folder, source):
    import dataclasses

    from orchestrator.ssp import Parameter, ParameterBinding, ParameterSet

    structure = read_system(ssd(folder, root(component("G", "Gain"), "")))
    values_in_code = ParameterSet("p", (Parameter("gain", "Real", 2.0),), source=source)   # no place of its own
    gain = dataclasses.replace(structure.system.components[0], bindings=(ParameterBinding(values_in_code),))
    flat = flatten(structure.with_root(elements=(gain,)), FmuModel)
    where = source or str(folder / "system.ssd")
    assert flat.notes == [f"{where}: parameter 'gain': component 'G' (Gain.fmu) has no variable 'gain'; ignored "
                          f"(SSP 5.6.1)"]


def test_a_value_for_a_variable_of_a_declared_real_type_is_a_real(folder):
    flat = flat_of(folder, root(component("T", "Tunable"), ""))
    assert flat.start_values({"T.gap": "2.5"})["T"] == {"gap": 2.5}


@pytest.mark.parametrize("name, given, outcome", [
    ("big", str(1 << 40), 1 << 40),                     # beyond 32 bits: an FMI 3.0 Int64 takes it
    ("big", str(1 << 63), "9223372036854775808 is outside the range of an FMI Int64 (-9223372036854775808 to "
                          "9223372036854775807)"),
    ("small", "-128", -128),
    ("small", "128", "128 is outside the range of an FMI Int8 (-128 to 127)"),
    ("byte", "255", 255),
    ("byte", "300", "300 is outside the range of an FMI UInt8 (0 to 255)"),   # not wrapped to 44
    ("byte", "-1", "-1 is outside the range of an FMI UInt8 (0 to 255)"),
    ("mode", "fast", 2),
    ("mode", str(1 << 40), 1 << 40),                    # an FMI 3.0 enumeration is 64-bit
    ("ratio", "3.4028235e38", 3.4028235e38),            # the largest float32, as it is written
    ("ratio", "-1e39", "'-1e39' is outside the range of an FMI Float32 (-3.4028234663852886e+38 to "
                       "3.4028234663852886e+38; an infinity is written inf)"),   # not set as -inf
    ("ratio", "-inf", -math.inf),
])
def test_a_value_is_in_the_range_of_the_fmi_type_of_its_variable(folder, name, given, outcome):
    flat = flat_of(folder, root(component("W", "Wide"), ""))
    if isinstance(outcome, str):
        with pytest.raises(OrchestratorError) as refused:
            flat.start_values({f"W.{name}": given})
        assert str(refused.value) == f"value W.{name} = {given}: {outcome}"
    else:
        assert flat.start_values({f"W.{name}": given})["W"] == {name: outcome}
