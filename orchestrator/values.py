"""Values of FMI and SSP variables: which variables can be given one, and values from text or typed sets."""
from __future__ import annotations

import math
import numbers
import sys

from . import OrchestratorError

__all__ = ["convert_value", "initial_of", "settable_problem", "with_article", "REAL_TYPES", "EXACT_INTEGER",
           "WIDE_INTEGERS"]

# the integers a double holds exactly: the engine's store of numbers and the tables read from CSV hold doubles, so
# an FMI 3.0 Int64 or UInt64 beyond this passes through them rounded
EXACT_INTEGER = 2 ** 53
WIDE_INTEGERS = ("Int64", "UInt64")

# FMI 2.0, 2.2.7: the default of ``initial`` by causality (and variability, for outputs and locals)
_DEFAULT_INITIAL = {"parameter": "exact", "calculatedParameter": "calculated", "input": None, "independent": None}


def initial_of(variable) -> str | None:
    """The ``initial`` attribute of an fmpy model variable, with the standard's default where it has none."""
    if variable.initial:
        return variable.initial
    if variable.causality in _DEFAULT_INITIAL:
        return _DEFAULT_INITIAL[variable.causality]
    return "exact" if variable.variability == "constant" else "calculated"


def settable_problem(variable) -> str | None:
    """Why a variable cannot be given a value before initialization, or None when it can.

    FMI 2.0 (3.2.3, 4.2.4) and 3.0 allow setting inputs, and variables that are not
    constant and whose ``initial`` is exact or approx: parameters and start values.
    """
    if variable.causality == "input":
        return None
    initial = initial_of(variable)
    if variable.variability != "constant" and initial in ("exact", "approx"):
        return None
    what = "a constant" if variable.variability == "constant" else with_article(variable.causality)
    return (f"is {what} with initial {initial or 'unset'}; only inputs and variables with initial exact or approx "
            f"can be set")


# the range of each FMI integer type (FMI 2.0's Integer and enumerations are 32-bit)
INTEGER_RANGES = {"Integer": 32, "Enumeration": 32, "Int8": 8, "Int16": 16, "Int32": 32, "Int64": 64,
                  "UInt8": -8, "UInt16": -16, "UInt32": -32, "UInt64": -64}


def _in_range(kind: str, value: int, where: str) -> int:
    bits = INTEGER_RANGES.get(kind)
    if bits is None:
        return value
    low, high = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if bits > 0 else (0, (1 << -bits) - 1)
    if not low <= value <= high:
        raise OrchestratorError(f"{where}: {value} is outside the range of an FMI {kind} ({low} to {high})")
    return value


REAL_TYPES = ("Real", "Float64", "Float32")   # FMI 2.0's, FMI 3.0's

# the largest finite value of each FMI real type, and where a double rounds to a float32's infinity (above
# the largest float32, so that its usual spelling 3.4028235e38 is taken)
REAL_LIMITS = {"Real": sys.float_info.max, "Float64": sys.float_info.max, "Float32": 2.0 ** 128 - 2.0 ** 104}
_FLOAT32_INFINITY = 2.0 ** 128 - 2.0 ** 103


def convert_value(kind: str, value, where: str):
    """A value (text, or typed from an SSV) as the FMI type ``kind``; an OrchestratorError naming ``where`` if it
    is none, or if it does not fit the type (an integer beyond 32 bits for an FMI 2.0 Integer, a number beyond
    the largest finite value of a real type: infinities are taken where they are written so, ``inf``)."""
    result = _convert(kind, value, where)
    if isinstance(result, int) and not isinstance(result, bool):
        return _in_range(kind, result, where)
    if kind in REAL_TYPES and not _an_infinity(value):   # then a float
        beyond = math.isinf(result) or (kind == "Float32" and abs(result) >= _FLOAT32_INFINITY)
        if beyond:
            shown = repr(value if isinstance(value, str) else float(value))   # not numpy's np.float64(...)
            raise OrchestratorError(f"{where}: {shown} is outside the range of an FMI {kind} "
                                    f"(-{REAL_LIMITS[kind]!r} to {REAL_LIMITS[kind]!r}; an infinity is written inf)")
    return result


def _an_infinity(value) -> bool:
    """Whether a value is an infinity as given: a number's, or the text float() reads as one (inf, -Infinity)."""
    if isinstance(value, str):
        return value.strip().lstrip("+-").lower() in ("inf", "infinity")
    return isinstance(value, numbers.Real) and math.isinf(value)


def _convert(kind: str, value, where: str):
    if isinstance(value, str):
        try:
            if kind in REAL_TYPES:
                return float(value)
            if _is_integer(kind):
                return int(value)
            if kind == "Boolean":
                if value.lower() not in ("true", "false", "1", "0"):
                    raise ValueError
                return value.lower() in ("true", "1")
            if kind == "Binary":   # hexadecimal, two digits a byte, as SSP's xs:hexBinary and the CSV files write it
                return bytes.fromhex(value)
            return value
        except ValueError:
            hint = " (hexadecimal digits, two a byte)" if kind == "Binary" else ""
            raise OrchestratorError(f"{where}: '{value}' is not a valid {kind}{hint}") from None
    # typed numbers from Python: the builtins and what registers as one (numpy's int64, float32, ...)
    if kind in REAL_TYPES and isinstance(value, numbers.Real) and not isinstance(value, bool):
        return float(value)
    if _is_integer(kind) and isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return int(value)
    if kind == "Boolean" and isinstance(value, bool):
        return value
    if kind == "Binary" and isinstance(value, (bytes, bytearray)):
        return bytes(value)
    raise OrchestratorError(f"{where}: {with_article(type(value).__name__)} value cannot set {with_article(kind)} "
                            f"variable")


def _is_integer(kind: str) -> bool:
    """FMI 2.0's Integer and Enumeration, FMI 3.0's Int8 to UInt64."""
    return kind == "Enumeration" or kind.startswith(("Int", "UInt"))


def with_article(word: str) -> str:
    """``word`` after its indefinite article: "an input", "a parameter", "an Integer", "a UInt8"."""
    return f"{'an' if word[:1].lower() in 'aeio' else 'a'} {word}"   # not u: "a UInt8", and no causality starts with u
