"""Units as SSP and FMI define them, and the conversion of values between compatible units.

Both standards define a unit by its exponents of the SI base units (kg, m, s, A, K, mol,
cd, rad), a factor and an offset: a value v in the unit is ``factor * v + offset`` in SI.
Two units are compatible when their exponents agree; converting from ``a`` to ``b`` is
then the affine map ``v_b = (factor_a * v_a + offset_a - offset_b) / factor_b`` (km/h to
m/s, degC to K). A :class:`UnitTable` resolves names against the definitions in scope:
those of an SSV file, of the SSD, or of an FMU's model description.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Mapping

from . import OrchestratorError

__all__ = ["BASE_UNITS", "UnitDefinition", "UnitTable", "Affine", "IDENTITY", "fmu_units", "fmu_variable_unit"]

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class UnitDefinition:
    """A unit: its name, SI base-unit exponents, factor and offset."""

    name: str
    exponents: tuple[int, ...] = (0,) * len(BASE_UNITS)
    factor: float = 1.0
    offset: float = 0.0

    @classmethod
    def from_base(cls, name: str, base: Mapping[str, object]) -> "UnitDefinition":
        """From the attributes of an SSP ``ssc:BaseUnit`` or FMI ``BaseUnit`` element."""
        return cls(name, tuple(int(base.get(b, 0) or 0) for b in BASE_UNITS), float(base.get("factor", 1.0) or 1.0),
                   float(base.get("offset", 0.0) or 0.0))

    def means_the_same_as(self, other: "UnitDefinition") -> bool:
        """Whether both name one unit (by their exponents, factor and offset, whatever their names)."""
        return (self.exponents, self.factor, self.offset) == (other.exponents, other.factor, other.offset)

    def base_text(self) -> str:
        parts = [f"{b}^{e}" if e != 1 else b for b, e in zip(BASE_UNITS, self.exponents) if e]
        return "*".join(parts) or "1"


@dataclass(frozen=True)
class Affine:
    """y = factor * x + offset."""

    factor: float = 1.0
    offset: float = 0.0

    def then(self, other: "Affine") -> "Affine":
        """This map followed by ``other``."""
        return Affine(other.factor * self.factor, other.factor * self.offset + other.offset)

    def __call__(self, x: float) -> float:
        return self.factor * x + self.offset

    @property
    def is_identity(self) -> bool:
        return self.factor == 1.0 and self.offset == 0.0


IDENTITY = Affine()


class UnitTable:
    """Unit definitions by name, resolved from the innermost scope outwards.

    Parameters
    ----------
    definitions : iterable of UnitDefinition
        This scope's definitions.
    parent : UnitTable, optional
        The enclosing scope (an SSV's units inside the SSD's).
    """

    def __init__(self, definitions: Iterable[UnitDefinition] = (), parent: "UnitTable | None" = None,
                 undefined: list[str] | None = None):
        self._units = {u.name: u for u in definitions}
        self._parent = parent
        # where unit names without a definition go (passed unconverted, said once); None: they are an error
        self.undefined = undefined if undefined is not None else (parent.undefined if parent is not None else None)

    def definitions(self) -> list[UnitDefinition]:
        """This scope's own definitions."""
        return list(self._units.values())

    def get(self, name: str) -> UnitDefinition | None:
        if name in self._units:
            return self._units[name]
        return self._parent.get(name) if self._parent is not None else None

    def conversion(self, source: str | None, target: str | None, where: str,
                   target_table: "UnitTable | None" = None) -> Affine:
        """The map from values in unit ``source`` to unit ``target``; identity when either is unknown or
        they are the same name.

        Raises
        ------
        OrchestratorError
            Naming both units and ``where`` when they are not compatible, or when two different
            names have no definition to compare them by.
        """
        if not source or not target or source == target:
            return IDENTITY
        a, b = self.get(source), (target_table or self).get(target)
        if a is None or b is None:
            missing = source if a is None else target
            problem = f"{where}: units '{source}' and '{target}' differ and '{missing}' has no definition to convert by"
            if self.undefined is None:
                raise OrchestratorError(problem)
            self.undefined.append(f"{problem}; the value is passed unconverted")
            return IDENTITY
        if a.exponents != b.exponents:
            raise OrchestratorError(f"{where}: unit '{source}' ({a.base_text()}) cannot be converted to '{target}' "
                                    f"({b.base_text()})")
        return Affine(a.factor / b.factor, (a.offset - b.offset) / b.factor)


def fmu_units(model_description) -> UnitTable:
    """The unit definitions of an FMU's model description (fmpy), FMI 2.0 or 3.0."""
    units = []
    for u in model_description.unitDefinitions:
        base = u.baseUnit
        values = {b: getattr(base, b, 0) for b in BASE_UNITS + ("factor", "offset")} if base is not None else {}
        units.append(UnitDefinition.from_base(u.name, values))
    return UnitTable(units)


def fmu_variable_unit(variable) -> str | None:
    """The unit of an fmpy model variable: its own, else that of its declared type."""
    if variable.unit:
        return variable.unit
    declared = variable.declaredType
    return declared.unit if declared is not None and declared.unit else None
