"""Values and units by themselves: the range of every FMI integer type, and unit scopes and conversions.

The engine's SSP and CLI tests reach these through files and child processes; here each rule is
checked at its edges, against numbers written out by hand.
"""
import pytest

from orchestrator import OrchestratorError
from orchestrator.units import IDENTITY, UnitDefinition, UnitTable
from orchestrator.values import convert_value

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


def test_other_values_are_not_range_checked():
    assert convert_value("Real", "1e300", "P") == 1e300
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
