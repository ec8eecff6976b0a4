"""The shape every subsystem of the core shares, and the helpers that describe it.

A subsystem (the truck, the controller, ...) is a :class:`Model`: frozen dataclasses
(:func:`record`) for its ``Parameters``, ``Inputs``, ``Outputs`` and ``State``, and three pure methods

- ``initial_state()``                 the state at the start time,
- ``outputs(state, inputs)``          the outputs at a communication point,
- ``step(state, inputs, t, dt)``      the state at ``t + dt`` from the state at ``t``,
                                        inputs held over the step,

and, optionally, ``step_warning(state, dt)``: what is wrong with the first step's size,
for a wrapper to report (the controller's T0 is the one case).

Fields carry their unit, description and valid range as dataclass metadata
(:func:`quantity`), so that every wrapper (the FMUs, a plain Python loop, a sweep)
reads one description. ``feedthrough`` names, for every output that reacts to an
input at the same instant, the inputs it depends on; all other outputs depend on
the state only.

The unit table (:data:`UNITS`) says what every unit symbol a field may carry means in
SI base units, and which display units tools may offer; :data:`DEFAULT_STEP` is the T0
of the paper's runs, written once.

Nothing here knows about FMI.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar, Mapping

__all__ = [
    "Model",
    "record",
    "InputError",
    "quantity",
    "value_kind",
    "clamp",
    "validate_parameters",
    "state_to_plain",
    "state_from_plain",
    "UNITS",
    "DEFAULT_STEP",
]

DEFAULT_STEP = 0.02
"""T0 of the paper's runs, s: the macro step of the SSP systems and the FMUs' default experiment."""

# unit symbol -> (SI base-unit exponents, display units {name: factor from the unit to the display unit})
UNITS: dict[str, tuple[dict[str, int], dict[str, float]]] = {
    "1": ({}, {}),
    "m": ({"m": 1}, {}),
    "m2": ({"m": 2}, {}),
    "1/m": ({"m": -1}, {}),
    "s": ({"s": 1}, {}),
    "1/s": ({"s": -1}, {}),
    "m/s": ({"m": 1, "s": -1}, {"km/h": 3.6}),
    "m/s2": ({"m": 1, "s": -2}, {}),
    "rad": ({"rad": 1}, {"deg": 180.0 / math.pi}),
    "rad/s": ({"rad": 1, "s": -1}, {"deg/s": 180.0 / math.pi}),
    "kg": ({"kg": 1}, {}),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, {}),
    "N.m/rad": ({"kg": 1, "m": 2, "s": -2, "rad": -1}, {}),
}

_KINDS = {bool: "Boolean", int: "Integer", float: "Real", str: "String"}


class InputError(ValueError):
    """A parameter value, track or trace file that the models cannot use; the message names it."""


def record(cls: type) -> type:
    """``dataclass(frozen=True)`` with a constructor as cheap as a plain class's.

    A frozen dataclass sets every field through ``object.__setattr__``, which makes
    building one four times slower than building a plain object; the inputs, outputs
    and states of the models are built several times per macro step, so a record's
    ``__init__`` fills the instance's ``__dict__`` at once instead. Everything else
    (immutability, equality, hashing, ``dataclasses.fields``) is the dataclass's own.
    """
    cls = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)
    if any(f.default_factory is not dataclasses.MISSING for f in fields):
        raise TypeError(f"{cls.__name__}: a record's fields take plain defaults, not default_factory")
    defaults = {f"_default_{f.name}": f.default for f in fields if f.default is not dataclasses.MISSING}
    arguments = ", ".join(f"{f.name}=_default_{f.name}" if f"_default_{f.name}" in defaults else f.name
                          for f in fields)
    body = "".join(f"    d[{f.name!r}] = {f.name}\n" for f in fields)
    namespace = dict(defaults)
    exec(f"def __init__(self, {arguments}):\n    d = self.__dict__\n{body}", namespace)
    namespace["__init__"].__qualname__ = f"{cls.__qualname__}.__init__"
    cls.__init__ = namespace["__init__"]
    return cls


def value_kind(value: Any) -> str:
    """The kind of a field's value: "Real", "Integer", "Boolean" or "String"."""
    return _KINDS[type(value)]


def clamp(value: float, low: float, high: float) -> float:
    """``value`` limited to [low, high]."""
    return min(max(value, low), high)


def quantity(default: Any, unit: str | None = None, description: str = "", *,
             low: float | None = None, high: float | None = None,
             low_open: bool = False, high_open: bool = False) -> Any:
    """A dataclass field with a unit, a description and an optional valid range.

    Parameters
    ----------
    default : float, int, bool or str
        Default value.
    unit : str, optional
        Unit symbol, a key of :data:`UNITS` (``"m"``, ``"m/s"``, ``"rad"``, ``"1"``).
        ``None`` for Booleans, strings and counts.
    description : str
        One line, shown in tools.
    low, high : float, optional
        Bounds of the valid range.
    low_open, high_open : bool
        Whether the bound itself is excluded.
    """
    if unit is not None and unit not in UNITS:
        raise ValueError(f"unit '{unit}' is not in truckassist.model.UNITS")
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
            raise InputError("; ".join(problems))

    def validate(self) -> list[str]:
        """Problems with ``self.params``; subclasses add checks that span several fields."""
        return validate_parameters(self.params)

    def initial_state(self) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def outputs(self, state: Any, inputs: Any) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def step(self, state: Any, inputs: Any, t: float, dt: float) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def step_warning(self, state: Any, dt: float) -> str | None:
        """A message when the first step, of size ``dt``, is not what the model assumed; None when it is."""
        return None
