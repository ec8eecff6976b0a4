"""The shape every subsystem of the core shares, and the helpers that describe it.

A subsystem (the truck, the controller, ...) is a :class:`Model`: frozen dataclasses
for its ``Parameters``, ``Inputs``, ``Outputs`` and ``State``, and three pure methods

- ``initial_state()``                 the state at the start time,
- ``outputs(state, inputs)``          the outputs at a communication point,
- ``step(state, inputs, t, dt)``      the state at ``t + dt`` from the state at ``t``,
                                        inputs held over the step.

Fields carry their unit, description and valid range as dataclass metadata
(:func:`quantity`), so that every wrapper (the FMUs, a plain Python loop, a sweep)
reads one description. ``feedthrough`` names, for every output that reacts to an
input at the same instant, the inputs it depends on; all other outputs depend on
the state only.

Nothing here knows about FMI.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar, Mapping

__all__ = [
    "Model",
    "quantity",
    "validate_parameters",
    "state_to_plain",
    "state_from_plain",
]


def quantity(default: Any, unit: str | None = None, description: str = "", *,
             low: float | None = None, high: float | None = None,
             low_open: bool = False, high_open: bool = False) -> Any:
    """A dataclass field with a unit, a description and an optional valid range.

    Parameters
    ----------
    default : float, int, bool or str
        Default value.
    unit : str, optional
        Unit symbol in FMI notation (``"m"``, ``"m/s"``, ``"rad"``, ``"1"``).
        ``None`` for Booleans, strings and counts.
    description : str
        One line, shown in tools.
    low, high : float, optional
        Bounds of the valid range.
    low_open, high_open : bool
        Whether the bound itself is excluded.
    """
    return dataclasses.field(default=default, metadata=dict(
        unit=unit, description=description, low=low, high=high,
        low_open=low_open, high_open=high_open))


def _range_text(meta: Mapping[str, Any]) -> str:
    lo = "-inf" if meta["low"] is None else f"{meta['low']:g}"
    hi = "inf" if meta["high"] is None else f"{meta['high']:g}"
    left = "(" if meta["low_open"] or meta["low"] is None else "["
    right = ")" if meta["high_open"] or meta["high"] is None else "]"
    return f"{left}{lo}, {hi}{right}"


def validate_parameters(params: Any) -> list[str]:
    """Problems with a parameter dataclass: one line per value outside its range.

    Returns an empty list when every value is valid. Each line names the parameter,
    its value and unit, and the valid range.
    """
    problems = []
    for f in dataclasses.fields(params):
        meta, value = f.metadata, getattr(params, f.name)
        if not meta or (meta.get("low") is None and meta.get("high") is None):
            continue
        x = float(value)
        too_low = meta["low"] is not None and (x < meta["low"] or (meta["low_open"] and x == meta["low"]))
        too_high = meta["high"] is not None and (x > meta["high"] or (meta["high_open"] and x == meta["high"]))
        if too_low or too_high or math.isnan(x):
            unit = f" {meta['unit']}" if meta.get("unit") not in (None, "1") else ""
            problems.append(f"parameter '{f.name}' = {value:g}{unit} is outside its valid range {_range_text(meta)}")
    return problems


def state_to_plain(state: Any) -> dict:
    """A state dataclass as a dict of JSON types (floats round-trip exactly through ``repr``)."""
    return {f.name: _plain(getattr(state, f.name)) for f in dataclasses.fields(state)}


def state_from_plain(cls: type, plain: Mapping[str, Any]) -> Any:
    """The inverse of :func:`state_to_plain` (lists come back as tuples)."""
    return cls(**{k: _tuples(v) for k, v in plain.items()})


def _plain(value: Any) -> Any:
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):  # numpy scalar or array
        return value.tolist()
    return value


def _tuples(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


class Model:
    """Base of the core subsystems; see the module docstring for the contract."""

    Parameters: ClassVar[type]
    Inputs: ClassVar[type]
    Outputs: ClassVar[type]
    State: ClassVar[type]
    feedthrough: ClassVar[Mapping[str, tuple[str, ...]]] = {}

    def __init__(self, params: Any = None):
        self.params = self.Parameters() if params is None else params
        problems = self.validate()
        if problems:
            raise ValueError("; ".join(problems))

    def validate(self) -> list[str]:
        """Problems with ``self.params``; subclasses add checks that span several fields."""
        return validate_parameters(self.params)

    def initial_state(self) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def outputs(self, state: Any, inputs: Any) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def step(self, state: Any, inputs: Any, t: float, dt: float) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError
