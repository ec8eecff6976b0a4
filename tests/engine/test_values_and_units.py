"""Values and units by themselves: values from text or typed sets, the range of every FMI integer type, which
variables can be set, and unit scopes and conversions.

The engine's SSP and CLI tests reach these through files and child processes; here each rule is
checked at its edges, against numbers written out by hand.
"""
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

from orchestrator import OrchestratorError
from orchestrator.units import IDENTITY, Affine, UnitDefinition, UnitTable, fmu_units
from orchestrator.values import convert_value, initial_of, settable_problem

# the smallest and largest value of each FMI integer type (FMI 2.0's Integer and enumerations are 32-bit)
INTEGER_LIMITS = {
    "Integer": (-2147483648, 2147483647), "Enumeration": (-2147483648, 2147483647),
    "Int8": (-128, 127), "Int16": (-32768, 32767), "Int32": (-2147483648, 2147483647),
    "Int64": (-9223372036854775808, 9223372036854775807),
    "UInt8": (0, 255), "UInt16": (0, 65535), "UInt32": (0, 4294967295), "UInt64": (0, 18446744073709551615),
}


@pytest.mark.parametrize("kind, limits", INTEGER_LIMITS.items(), ids=list(INTEGER_LIMITS))
def test_an_integer_is_taken_up_to_the_limits_of_its_type_and_refused_beyond(kind, limits):
    low, high = limits
    assert convert_value(kind, str(low), "P") == low and convert_value(kind, high, "P") == high
    for beyond in (low - 1, high + 1):
        with pytest.raises(OrchestratorError) as refused:
            convert_value(kind, beyond, "C.n")
        assert str(refused.value) == f"C.n: {beyond} is outside the range of an FMI {kind} ({low} to {high})"


REAL_LIMITS = {"Real": 1.7976931348623157e308, "Float64": 1.7976931348623157e308, "Float32": 3.4028234663852886e38}


@pytest.mark.parametrize("kind, largest, beyond, shown", [
    ("Real", "1.7976931348623157e308", "1.8e308", "'1.8e308'"),
    ("Float64", "-1.7976931348623157e308", "-1e400", "'-1e400'"),
    ("Float32", "3.4028235e38", "3.40282357e38", "'3.40282357e38'"),
    ("Float32", "-3.4028234663852886e38", "-1e39", "'-1e39'"),
    ("Float32", 3.4028235e38, 1e39, "1e+39"), ("Float32", np.float64(3.4028235e38), np.float64(-1e39), "-1e+39"),
    ("Float32", "3.4028235677973362e38", "3.4028235677973366e38", "'3.4028235677973366e38'")])
def test_a_real_is_taken_up_to_the_largest_finite_value_of_its_type_and_refused_beyond(kind, largest, beyond, shown):
    # 3.4028235e38, the largest float32 as it is usually written, is a little more, and rounds to it; of the
    # last pair, the first is the last double that does (ctypes.c_float), the second half way to 2^128, inf
    assert convert_value(kind, largest, "P") == float(largest)
    with pytest.raises(OrchestratorError) as refused:
        convert_value(kind, beyond, "C.x")
    limit = REAL_LIMITS[kind]
    assert str(refused.value) == (f"C.x: {shown} is outside the range of an FMI {kind} (-{limit!r} to {limit!r}; an "
                                  f"infinity is written inf)")


@pytest.mark.parametrize("kind", ["Real", "Float32"])
@pytest.mark.parametrize("value, expected", [("inf", math.inf), ("-Infinity", -math.inf), (" +INF ", math.inf),
                                             (-math.inf, -math.inf), (np.float32("inf"), math.inf)])
def test_an_infinity_is_taken_where_it_is_written_so(kind, value, expected):
    assert convert_value(kind, value, "P") == expected


def test_other_values_are_not_range_checked():
    assert convert_value("Real", "1e300", "P") == 1e300
    assert math.isnan(convert_value("Float32", "nan", "P"))
    assert convert_value("Boolean", "1", "P") is True   # a bool is an int to Python, not an FMI integer
    assert convert_value("String", "12345678901234567890", "P") == "12345678901234567890"


KM = UnitDefinition("km", (0, 1, 0, 0, 0, 0, 0, 0), factor=1000.0)
M = UnitDefinition("m", (0, 1, 0, 0, 0, 0, 0, 0))
ACCELERATION = UnitDefinition("m/s2", (0, 1, -2, 0, 0, 0, 0, 0))
DEG_C = UnitDefinition("degC", (0, 0, 0, 0, 1, 0, 0, 0), offset=273.15)
RATIO = UnitDefinition("1")


@pytest.mark.parametrize("base, exponents, factor, offset", [
    ({"m": "1"}, (0, 1, 0, 0, 0, 0, 0, 0), 1.0, 0.0),                         # factor and offset by default
    ({"m": 1, "s": "-1", "factor": "0.2777777777777778"}, (0, 1, -1, 0, 0, 0, 0, 0), 0.2777777777777778, 0.0),
    ({"K": 1, "offset": "273.15"}, (0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15),
    ({"kg": "", "rad": 1, "factor": "", "offset": ""}, (0, 0, 0, 0, 0, 0, 0, 1), 1.0, 0.0),   # empty attributes
])
def test_a_unit_is_read_from_its_base_unit_attributes(base, exponents, factor, offset):
    unit = UnitDefinition.from_base("u", base)
    assert (unit.exponents, unit.factor, unit.offset) == (exponents, factor, offset)


@pytest.mark.parametrize("other, same", [
    (UnitDefinition("metre", (0, 1, 0, 0, 0, 0, 0, 0)), True),        # another name for the metre
    (KM, False),                                                      # a factor
    (UnitDefinition("m+", (0, 1, 0, 0, 0, 0, 0, 0), offset=1.0), False),   # an offset
    (ACCELERATION, False),                                            # other exponents
])
def test_two_units_are_one_by_their_definitions_not_their_names(other, same):
    assert M.means_the_same_as(other) is same and other.means_the_same_as(M) is same


@pytest.mark.parametrize("unit, text", [(M, "m"), (ACCELERATION, "m*s^-2"), (DEG_C, "K"), (RATIO, "1"),
                                        (UnitDefinition("N", (1, 1, -2, 0, 0, 0, 0, 0)), "kg*m*s^-2")])
def test_a_unit_is_written_by_its_base_units(unit, text):
    assert unit.base_text() == text


def test_units_resolve_from_the_innermost_scope_outwards():
    outer = UnitTable([M, KM])
    inner = UnitTable([UnitDefinition("km", KM.exponents, factor=1609.344)], parent=outer)   # a mile, named km
    assert inner.get("km").factor == 1609.344 and inner.get("m") is M
    assert inner.get("ft") is None and outer.get("ft") is None
    assert inner.conversion("km", "m", "B").factor == 1609.344 and outer.conversion("km", "m", "B").factor == 1000.0


def test_a_conversion_is_affine_and_refused_between_other_dimensions():
    table = UnitTable([M, KM, DEG_C, UnitDefinition("K", DEG_C.exponents), ACCELERATION])
    to_kelvin = table.conversion("degC", "K", "B")
    assert (to_kelvin.factor, to_kelvin.offset) == (1.0, 273.15)
    assert table.conversion("m", "m", "B") is IDENTITY and table.conversion(None, "m", "B") is IDENTITY
    with pytest.raises(OrchestratorError, match=r"^B: unit 'm/s2' \(m\*s\^-2\) cannot be converted to 'K' \(K\)$"):
        table.conversion("m/s2", "K", "B")


def test_a_unit_without_a_definition_is_an_error_or_passed_unconverted_and_said():
    with pytest.raises(OrchestratorError, match="^B: units 'ft' and 'm' differ and 'ft' has no definition"):
        UnitTable([M]).conversion("ft", "m", "B")
    said: list[str] = []
    inner = UnitTable([], parent=UnitTable([M], undefined=said))
    assert inner.conversion("m", "ft", "B") is IDENTITY
    assert said == ["B: units 'm' and 'ft' differ and 'ft' has no definition to convert by; the value is passed "
                    "unconverted"]


@pytest.mark.parametrize("kind, value, expected", [
    ("Real", "2.5", 2.5), ("Float64", "2.5", 2.5), ("Float32", "-1e3", -1000.0),
    ("Real", 3, 3.0), ("Float64", 3, 3.0), ("Float32", 0.5, 0.5),
    ("Integer", "7", 7), ("Enumeration", "2", 2), ("Int16", "-7", -7), ("UInt8", 9, 9), ("Integer", -3, -3),
    ("Boolean", "true", True), ("Boolean", "FALSE", False), ("Boolean", "1", True), ("Boolean", "0", False),
    ("Boolean", True, True), ("Boolean", False, False),
    ("String", "a text", "a text"), ("String", "", ""),
    ("Integer", np.int64(7), 7), ("UInt8", np.uint8(9), 9), ("Float32", np.float32(0.5), 0.5),
    ("Real", np.int32(3), 3.0),   # numbers from Python that are not the builtins: numpy's
])
def test_a_value_is_taken_as_its_type_from_text_or_a_typed_value(kind, value, expected):
    converted = convert_value(kind, value, "C.v")
    assert converted == expected and type(converted) is type(expected)


@pytest.mark.parametrize("kind, value, message", [
    ("Real", "fast", "C.v: 'fast' is not a valid Real"),
    ("Float32", "1,5", "C.v: '1,5' is not a valid Float32"),
    ("Int8", "1.5", "C.v: '1.5' is not a valid Int8"),
    ("Boolean", "yes", "C.v: 'yes' is not a valid Boolean"),
    ("Boolean", "2", "C.v: '2' is not a valid Boolean"),
    ("Real", True, "C.v: a bool value cannot set a Real variable"),
    ("Float64", False, "C.v: a bool value cannot set a Float64 variable"),
    ("Integer", 1.5, "C.v: a float value cannot set an Integer variable"),
    ("Enumeration", True, "C.v: a bool value cannot set an Enumeration variable"),
    ("UInt16", 2.0, "C.v: a float value cannot set a UInt16 variable"),
    ("Boolean", 1, "C.v: an int value cannot set a Boolean variable"),
    ("String", 1.0, "C.v: a float value cannot set a String variable"),
    ("Int64", np.float64(2.0), "C.v: a float64 value cannot set an Int64 variable"),
    ("Boolean", np.int8(1), "C.v: an int8 value cannot set a Boolean variable"),
])
def test_a_value_that_is_not_of_its_type_is_refused_naming_it(kind, value, message):
    with pytest.raises(OrchestratorError) as refused:
        convert_value(kind, value, "C.v")
    assert str(refused.value) == message


def variable(causality, variability="continuous", initial=None):
    return SimpleNamespace(causality=causality, variability=variability, initial=initial)


# FMI 2.0, 2.2.7 and FMI 3.0, 2.4.7.5: the default initial, and whether a value may be set before initialization
@pytest.mark.parametrize("var, initial, problem", [
    (variable("parameter", "fixed"), "exact", None),
    (variable("parameter", "tunable", "approx"), "approx", None),
    (variable("calculatedParameter", "fixed"), "calculated",
     "is a calculatedParameter with initial calculated"),
    (variable("input"), None, None),
    (variable("input", "discrete", "exact"), "exact", None),
    (variable("independent"), None, "is an independent with initial unset"),
    (variable("output"), "calculated", "is an output with initial calculated"),
    (variable("output", "discrete", "exact"), "exact", None),
    (variable("output", "constant"), "exact", "is a constant with initial exact"),
    (variable("local"), "calculated", "is a local with initial calculated"),
    (variable("local", "continuous", "exact"), "exact", None),
    (variable("local", "constant"), "exact", "is a constant with initial exact"),
], ids=lambda v: v if isinstance(v, str) or v is None else f"{v.causality}-{v.variability}-{v.initial}")
def test_the_initial_of_a_variable_and_whether_it_can_be_set(var, initial, problem):
    assert initial_of(var) == initial
    expected = None if problem is None else f"{problem}; only inputs and variables with initial exact or approx can be set"
    assert settable_problem(var) == expected


DEG_F = UnitDefinition("degF", DEG_C.exponents, factor=5.0 / 9.0, offset=273.15 - 32.0 * 5.0 / 9.0)
MM = UnitDefinition("mm", M.exponents, factor=0.001)


@pytest.mark.parametrize("source, target, pairs", [
    ("degF", "degC", [(212.0, 100.0), (32.0, 0.0), (-40.0, -40.0)]),
    ("degC", "degF", [(100.0, 212.0), (0.0, 32.0)]),
    ("km", "mm", [(1.5, 1.5e6)]),
    ("mm", "km", [(2.0e6, 2.0)]),
    ("degF", "K", [(32.0, 273.15)]),
])
def test_a_conversion_maps_values_between_units_that_both_have_a_factor_or_an_offset(source, target, pairs):
    convert = UnitTable([M, KM, MM, DEG_C, DEG_F, UnitDefinition("K", DEG_C.exponents)]).conversion(source, target, "B")
    for value, expected in pairs:
        assert convert(value) == pytest.approx(expected, rel=1e-12, abs=1e-9)


def test_a_conversion_followed_by_a_linear_transformation_is_one_affine_map():
    to_celsius = UnitTable([DEG_C, DEG_F]).conversion("degF", "degC", "B")
    doubled_plus_one = to_celsius.then(Affine(2.0, 1.0))
    for value in (212.0, 32.0, 50.0):
        assert doubled_plus_one(value) == pytest.approx(2.0 * to_celsius(value) + 1.0, rel=1e-12)
    assert doubled_plus_one(212.0) == pytest.approx(201.0, rel=1e-12)


def test_the_units_of_a_model_description_are_read_with_factor_and_offset():
    from fmpy.model_description import BaseUnit, Unit

    fahrenheit = Unit("degF")
    fahrenheit.baseUnit = BaseUnit()
    fahrenheit.baseUnit.K, fahrenheit.baseUnit.factor, fahrenheit.baseUnit.offset = 1, DEG_F.factor, DEG_F.offset
    partial = Unit("rpm")   # an object carrying only some attributes takes the defaults for the others
    partial.baseUnit = SimpleNamespace(rad=1, s=-1, factor=0.10471975511965977)
    plain = Unit("1")
    table = fmu_units(SimpleNamespace(unitDefinitions=[fahrenheit, partial, plain]))
    assert table.get("degF") == DEG_F
    assert table.get("rpm") == UnitDefinition("rpm", (0, 0, -1, 0, 0, 0, 0, 1), 0.10471975511965977, 0.0)
    assert table.get("1") == RATIO
    assert table.conversion("degF", "degF", "B") is IDENTITY


@pytest.mark.parametrize("value, expected", [("cafe01", b"\xca\xfe\x01"), ("CA FE", b"\xca\xfe"), ("", b""),
                                             (b"\x00\xff", b"\x00\xff"), (bytearray(b"\x01"), b"\x01")])
def test_a_binary_is_given_in_hexadecimal_as_ssp_writes_it_or_as_bytes(value, expected):
    assert convert_value("Binary", value, "P") == expected


@pytest.mark.parametrize("value, message", [
    ("caf", "P: 'caf' is not a valid Binary (hexadecimal digits, two a byte)"),
    ("zz", "P: 'zz' is not a valid Binary (hexadecimal digits, two a byte)"),
    (12, "P: an int value cannot set a Binary variable"),
])
def test_a_binary_that_is_no_hexadecimal_is_refused_naming_it(value, message):
    with pytest.raises(OrchestratorError, match=f"^{re.escape(message)}$"):
        convert_value("Binary", value, "P")
