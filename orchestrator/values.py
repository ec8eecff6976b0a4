"""Values of FMI and SSP variables, from text or from typed parameter sets."""
from __future__ import annotations

from . import OrchestratorError

__all__ = ["convert_value"]


def convert_value(kind: str, value, where: str):
    """A value (text from the command line, or typed from an SSV) as the FMI type ``kind``."""
    if isinstance(value, str):
        try:
            if kind == "Real":
                return float(value)
            if kind in ("Integer", "Enumeration"):
                return int(value)
            if kind == "Boolean":
                if value.lower() not in ("true", "false", "1", "0"):
                    raise ValueError
                return value.lower() in ("true", "1")
            return value
        except ValueError:
            raise OrchestratorError(f"{where}: '{value}' is not a valid {kind}") from None
    if kind == "Real" and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if kind == "Integer" and isinstance(value, int) and not isinstance(value, bool):
        return value
    if kind == "Boolean" and isinstance(value, bool):
        return value
    if kind == "String" and isinstance(value, str):
        return value
    raise OrchestratorError(f"{where}: a {type(value).__name__} value cannot set a {kind} variable")
