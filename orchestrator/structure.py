"""A system structure flattened for a run: FMU components, routes between their variables, and start values.

An SSD is a tree of systems. For a run it becomes one flat list of FMU components named by
their qualified names (``Sub.Component``, relative to the root system, as SSP names them),
the :class:`Route` by which each FMU input is fed from an FMU output, and the start value
of every variable a parameter binding, a system parameter or the caller sets. Everything
the standard says about the way is applied here, once:

- Data flows by the kinds of the connectors, whatever the start and end of a connection
  (SSP 5.3.4): outputs and calculated parameters of elements, and inputs and parameters
  of the enclosing system, are sources. A route follows connections through system
  connectors at any level.
- Along every connection values are converted from the unit of its start to that of its
  end (unless ``suppressUnitConversion``), then its transformation is applied; a connector
  without a unit takes its FMU variable's, an FMU variable without one its connector's (where
  both are given and are not one unit by their definitions, the FMU's is used, with a
  warning). Incompatible units are an error naming both ends.
- Parameter bindings apply at every level, names resolved hierarchically (``Sub.C.p`` in a
  binding of the root system, ``C.p`` in one of ``Sub``, ``p`` in one of ``C``), with
  prefixes and parameter mappings; bindings of a higher level win over lower ones, later
  bindings over earlier ones at the same level, and values set by the caller over all.
  Values of system parameter connectors flow through their connections to the FMU
  parameters and inputs they are connected to. Every value is converted from its unit to
  its target's.
- A connector declared unlike its FMU variable (missing, another type, another kind), a
  variable that cannot be set, or an input connected twice is an error naming the file and
  line. A name in a parameter binding that matches nothing is ignored, as SSP says (5.6.1),
  with a warning in :attr:`FlatSystem.notes`, as are a unit without a definition and a
  connector's unit unlike its FMU variable's; with ``strict`` each is an error.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Union

from . import OrchestratorError
from .ssp import (Component, Connection, Connector, LinearTransformation, MappingTransformation, Parameter,
                  ParameterBinding, System, SystemStructure)
from .units import IDENTITY, Affine, UnitTable, fmu_units, fmu_variable_unit
from .values import convert_value, settable_problem, with_article

__all__ = ["Route", "FlatComponent", "FlatSystem", "flatten", "fmu_type"]

# FMI types (2.0 and 3.0) as the SSP types connectors declare
_SSP_OF_FMI = {"Real": "Real", "Float64": "Real", "Float32": "Real", "Integer": "Integer", "Int8": "Integer",
               "Int16": "Integer", "Int32": "Integer", "Int64": "Integer", "UInt8": "Integer", "UInt16": "Integer",
               "UInt32": "Integer", "UInt64": "Integer", "Boolean": "Boolean", "String": "String",
               "Enumeration": "Enumeration", "Binary": "Binary"}
_NUMBERED = {"Integer", "Enumeration"}   # an enumeration is exchanged as its number
_SOURCE_KINDS = {"output", "calculatedParameter", "local", "constant", "independent"}
_SINK_KINDS = {"input", "parameter", "structuralParameter"}


def fmu_type(variable) -> str:
    """The SSP type of an FMU variable."""
    return _SSP_OF_FMI.get(variable.type, variable.type)


def _compatible(a: str, b: str) -> bool:
    return a == b or (a in _NUMBERED and b in _NUMBERED)


@dataclass(frozen=True)
class FlatComponent:
    """One FMU instance of the run: its qualified name, its model and the SSD element."""

    name: str
    model: object          # orchestrator.instance.FmuModel
    element: Component


@dataclass(frozen=True)
class Route:
    """An FMU input fed by an FMU output, with what the way converts: ``affine`` for Reals, ``mapping`` else."""

    src: str               # component
    src_variable: str
    dst: str
    dst_variable: str
    type: str              # SSP type of the route
    affine: Affine = IDENTITY
    mapping: MappingTransformation | None = None
    where: str = ""

    @property
    def start(self) -> str:
        return f"{self.src}.{self.src_variable}"

    @property
    def end(self) -> str:
        return f"{self.dst}.{self.dst_variable}"


@dataclass
class _Node:
    """A connector in the flattened graph: an FMU variable or a system's own connector."""

    name: str                           # qualified
    type: str
    unit: str | None
    kind: str
    component: str | None = None        # an FMU variable: its component and variable
    variable: object = None
    inbound: list = field(default_factory=list)    # (source node name, connection, system prefix)
    declared_type: object = None        # the FMU variable's (an enumeration's gives values by name)
    value_type: str | None = None       # the FMI type its values are set as (UInt8, ...; an FMI 3.0 enumeration: Int64)
    where: str = ""                     # a system connector's file and line


@dataclass(frozen=True)
class _Assignment:
    value: object
    unit: str | None
    level: int          # 0 the root system, 1 its elements, ...; -1 the caller's own values
    order: int
    where: str
    units: tuple = ()   # the unit definitions of the parameter set it comes from

    @property
    def precedence(self) -> tuple[int, int]:
        """Lower wins: the outer level over the inner, then the later over the earlier."""
        return self.level, -self.order


class FlatSystem:
    """The flattened system; see the module docstring. Built by :func:`flatten`."""

    def __init__(self, structure: SystemStructure, components: dict[str, FlatComponent], nodes: dict[str, _Node],
                 units: UnitTable, assignments: dict[str, list[_Assignment]], notes: list[str]):
        self.structure = structure
        self.notes = notes   # what was ignored, as warnings
        self.components = components
        self._nodes = nodes
        self._units = units
        self._assignments = assignments
        self.routes: list[Route] = []
        self.outputs: dict[str, tuple[str, str, Affine]] = {}   # root output connector -> (component, variable, map)
        self._parameter_flows: dict[str, list[tuple[str, Affine, MappingTransformation | None, str]]] = {}
        self._trace_all()

    # -- names -------------------------------------------------------------------------
    def node(self, qualified: str, where: str) -> _Node:
        if qualified in self._nodes:
            return self._nodes[qualified]
        component = self.component_of(qualified)
        if component is None:
            raise OrchestratorError(f"{where}: no component or system connector '{qualified}' in "
                                    f"{self.structure.where()}")
        name = qualified[len(component) + 1:]
        raise OrchestratorError(f"{where}: component '{component}' ({self.components[component].model.path.name}) "
                                f"has no variable '{name}'")

    def component_of(self, qualified: str) -> str | None:
        """The component a qualified variable name belongs to (the longest matching component name)."""
        best = None
        for name in self.components:
            if qualified.startswith(name + ".") and (best is None or len(name) > len(best)):
                best = name
        return best

    def variable(self, qualified: str, where: str):
        """(component, fmpy variable) of ``Component.variable``."""
        node = self.node(qualified, where)
        if node.component is None:
            raise OrchestratorError(f"{where}: '{qualified}' is a connector of a system, not an FMU variable")
        return node.component, node.variable

    # -- routes --------------------------------------------------------------------------
    def _edge_map(self, src: _Node, dst: _Node, connection: Connection, unit: str | None, where: str):
        """The map of one connection, from the value's current unit; returns (affine, mapping, new unit)."""
        affine, mapping = IDENTITY, None
        if not _compatible(src.type, dst.type):
            raise OrchestratorError(f"{where}: connects {with_article(src.type)} to {with_article(dst.type)}")
        target_unit = dst.unit if dst.unit else unit
        if src.type == "Real" and not connection.suppress_unit_conversion:
            affine = self._units.conversion(unit, target_unit, where)
        t = connection.transformation
        if isinstance(t, LinearTransformation):
            if src.type != "Real":
                raise OrchestratorError(f"{where}: a LinearTransformation needs Real connectors")
            affine = affine.then(Affine(t.factor, t.offset))
        elif isinstance(t, MappingTransformation):
            if not _compatible(t.kind, src.type):
                raise OrchestratorError(f"{where}: {with_article(t.kind + 'MappingTransformation')} on "
                                        f"{with_article(src.type)} connection")
            mapping = t
        return affine, mapping, target_unit

    def _trace(self, node: _Node):
        """Follow the data flow upstream from ``node`` (one that is fed) to where it starts: (source node, affine,
        mapping, where)."""
        path = []
        current = node
        seen = {node.name}
        while current.inbound:
            source_name, connection, _ = current.inbound[0]
            path.append((self._nodes[source_name], current, connection))
            current = self._nodes[source_name]
            if current.name in seen:
                raise OrchestratorError(f"{connection.where}: the connections through '{current.name}' form a cycle")
            seen.add(current.name)
        affine, mapping, unit = IDENTITY, None, current.unit
        for src, dst, connection in reversed(path):
            where = f"{connection.where}: connection {connection.start} -> {connection.end}"
            a, m, unit = self._edge_map(src, dst, connection, unit, where)
            affine = affine.then(a)
            mapping = m or mapping
        return current, affine, mapping, path[-1][2].where   # where the way leaves its source

    def _trace_all(self) -> None:
        for node in self._nodes.values():
            if not node.inbound:
                continue
            source, affine, mapping, where = self._trace(node)
            if node.component is not None:
                if source.component is not None:
                    if node.kind != "input":
                        raise OrchestratorError(f"{where}: '{node.name}' is an FMU {node.kind}; only inputs can be fed "
                                                f"by '{source.name}' during the run")
                    self.routes.append(Route(source.component, source.variable.name, node.component,
                                             node.variable.name, source.type, affine, mapping, where))
                else:  # fed by a parameter or input connector of a system: a start value
                    self._parameter_flows.setdefault(source.name, []).append((node.name, affine, mapping, where))
            elif "." not in node.name and node.kind in ("output", "calculatedParameter") and source.component is not None:
                self.outputs[node.name] = (source.component, source.variable.name, affine)

    # -- start values --------------------------------------------------------------------
    def start_values(self, run_values: dict[str, object] | None = None) -> dict[str, dict[str, object]]:
        """The start value of every variable that gets one, by component: bindings, system parameters and
        ``run_values`` (``name -> value``, names relative to the root system, over everything else)."""
        assignments = {name: list(values) for name, values in self._assignments.items()}
        for order, (name, value) in enumerate((run_values or {}).items()):
            node = self.node(name, f"value {name} = {value}")
            assignments.setdefault(node.name, []).append(_Assignment(value, None, -1, order, f"value {name} = {value}"))
        chosen: dict[str, tuple[_Assignment, Affine, MappingTransformation | None, _Node]] = {}
        for name, candidates in assignments.items():
            best = min(candidates, key=lambda a: a.precedence)
            node = self._nodes[name]
            targets = [(name, IDENTITY, None, best.where)] if node.component is not None else []
            targets += self._parameter_flows.get(name, [])
            for target, affine, mapping, _ in targets:
                previous = chosen.get(target)   # given directly, or through a connection: the rule is the same
                if previous is None or best.precedence < previous[0].precedence:
                    chosen[target] = (best, affine, mapping, node)
        values: dict[str, dict[str, object]] = {c: {} for c in self.components}
        for target, (assignment, affine, mapping, origin) in chosen.items():
            node = self._nodes[target]
            where = assignment.where
            problem = settable_problem(node.variable)
            if problem:
                raise OrchestratorError(f"{where}: '{target}' {problem}")
            value = self._typed(assignment, origin, node, where)
            if node.type == "Real":
                value = affine(value)
            if mapping is not None:
                value = mapping(value)
            values[node.component][node.variable.name] = value
        return values

    def _typed(self, assignment: _Assignment, origin: _Node, target: _Node, where: str):
        """An assigned value as the target's type, in the unit of the node it was assigned to."""
        value = assignment.value
        kind = target.type
        enumeration = target.declared_type
        if kind == "Enumeration" and isinstance(value, str) and enumeration is not None:
            items = {item.name: int(item.value) for item in enumeration.items}
            if value in items:
                return items[value]
            try:
                int(value)
            except ValueError:
                raise OrchestratorError(f"{where}: '{value}' is not an item of {enumeration.name} "
                                        f"({', '.join(items)})") from None
        value = convert_value(target.value_type, value, where)   # in the range of the FMU's own type
        if kind == "Real" and assignment.unit:   # into the unit of the node it was given to, else of the target's
            value = UnitTable(assignment.units, self._units).conversion(assignment.unit, origin.unit or target.unit,
                                                                         where)(value)
        return value

    # -- what info shows ----------------------------------------------------------------
    def unconnected_inputs(self) -> list[str]:
        """Qualified names of FMU inputs that nothing feeds during the run."""
        fed = {r.end for r in self.routes}
        return [n.name for n in self._nodes.values() if n.component is not None and n.kind == "input"
                and n.name not in fed]

    def system_parameters(self) -> dict[str, object]:
        """The value of every system parameter or input connector that has one (after bindings)."""
        out = {}
        for name, candidates in self._assignments.items():
            node = self._nodes[name]
            if node.component is None:
                out[name] = min(candidates, key=lambda a: a.precedence).value
        return out


# -- building the graph -------------------------------------------------------------------------

def _walk(system: System, prefix: str = "", depth: int = 0) -> Iterable[tuple[Union[Component, System], str, int]]:
    """(element, qualified prefix of its parent, depth of the element) for every element, the root first."""
    yield system, prefix, depth
    inner = prefix + system.name + "." if depth > 0 else ""
    for element in system.elements:
        if isinstance(element, System):
            yield from _walk(element, inner, depth + 1)
        else:
            yield element, inner, depth + 1


_KIND_MATCH = {"input": {"input"}, "output": {"output"}, "parameter": {"parameter", "input"},
               "calculatedParameter": {"calculatedParameter", "output"}, "inout": {"input", "output"}}


def _check_declared(connector: Connector, variable, component: str, path: Path) -> None:
    where = connector.where
    if connector.type is not None and not _compatible(connector.type, fmu_type(variable)):
        raise OrchestratorError(f"{where}: connector '{component}.{connector.name}' is declared {connector.type}, "
                                f"but the FMU ({path.name}) has {with_article(variable.type)}")
    allowed = _KIND_MATCH.get(connector.kind)
    if allowed is None:
        raise OrchestratorError(f"{where}: connector '{component}.{connector.name}': unknown kind '{connector.kind}'")
    if variable.causality not in allowed and not (connector.kind in ("parameter", "input") and
                                                  settable_problem(variable) is None):
        raise OrchestratorError(f"{where}: connector '{component}.{connector.name}' is declared {connector.kind}, "
                                f"but the FMU ({path.name}) has it as {variable.causality}")


def flatten(structure: SystemStructure, load: Callable[[Path], object], strict: bool = False) -> FlatSystem:
    """The flat system of ``structure``; ``load(path)`` gives the FmuModel of an FMU file that exists.

    With ``strict``, what SSP lets a run go on with (a binding's name that matches nothing, a unit without a
    definition or unlike its FMU variable's) is an error instead of a warning in :attr:`FlatSystem.notes`.
    """
    components: dict[str, FlatComponent] = {}
    nodes: dict[str, _Node] = {}
    systems: list[tuple[System, str, int]] = []
    notes: list[str] = []
    loose = None if strict else notes
    other_units = []   # (connector, component, FMU file, the FMU's unit) where a connector declares another name
    for element, prefix, depth in _walk(structure.system):
        if isinstance(element, System):
            own = prefix + element.name + "." if depth > 0 else ""
            systems.append((element, own, depth))
            for k in element.connectors:
                nodes[own + k.name] = _Node(own + k.name, k.type, k.unit, k.kind, where=k.where)
            continue
        qualified = prefix + element.name
        path = structure.resolve_component(element)
        if not path.is_file():
            raise OrchestratorError(f"{element.where or structure.where()}: component '{qualified}': FMU "
                                    f"'{element.source}' not found ({structure.display(path)})")
        model = load(path)
        components[qualified] = FlatComponent(qualified, model, element)
        fmi3 = model.description.fmiVersion.startswith("3")
        for v in model.description.modelVariables:
            nodes[f"{qualified}.{v.name}"] = _Node(f"{qualified}.{v.name}", fmu_type(v), fmu_variable_unit(v),
                                                   v.causality, qualified, v, declared_type=v.declaredType,
                                                   value_type=_value_type(v, fmi3))
        for k in element.connectors:
            node = nodes.get(f"{qualified}.{k.name}")
            if node is None:
                raise OrchestratorError(f"{k.where}: component '{qualified}' ({path.name}) has no variable "
                                        f"'{k.name}' for its connector")
            _check_declared(k, node.variable, qualified, path)
            if node.unit is None:
                node.unit = k.unit
            elif k.unit and k.unit != node.unit:
                other_units.append((k, qualified, path, node.unit))
    units = _unit_table(structure, components.values(), loose)
    for k, qualified, path, fmu_unit in other_units:   # by their definitions: "m/s" and "m.s-1" may be one unit
        declared, fmus = units.get(k.unit), units.get(fmu_unit)
        if declared is None or fmus is None or not declared.means_the_same_as(fmus):
            _loose(loose, f"{k.where}: connector '{qualified}.{k.name}' declares unit '{k.unit}', but the FMU "
                          f"({path.name}) has the variable in '{fmu_unit}'", "the FMU's unit is used")
    for system, own, _ in systems:
        for connection in system.connections:
            _connect(system, own, connection, nodes, components)
    _type_undeclared(nodes)
    assignments = _assignments(structure, systems, components, nodes, loose)
    return FlatSystem(structure, components, nodes, units, assignments, notes)


def _value_type(variable, fmi3: bool) -> str:
    """The FMI type a variable's values are set as: its own (FMI 3.0's Int8 ... UInt64 each with its range), and
    an FMI 3.0 enumeration as an Int64 (FMI 2.0's are 32-bit)."""
    return "Int64" if fmi3 and variable.type == "Enumeration" else variable.type


def _loose(notes: list[str] | None, problem: str, consequence: str) -> None:
    """A problem SSP lets a run go on with: a warning in ``notes``, saying what follows from it, or an error when
    ``notes`` is None (strict)."""
    if notes is None:
        raise OrchestratorError(problem)
    notes.append(f"{problem}; {consequence}")


def _unit_table(structure: SystemStructure, components, notes: list[str] | None) -> UnitTable:
    table = UnitTable((), None, notes)
    for c in components:  # the FMUs' definitions, the SSD's over them
        table = UnitTable(fmu_units(c.model.description).definitions(), table)
    return UnitTable(structure.units, table)


def _end_node(system: System, own: str, element: str | None, connector: str, connection: Connection,
              nodes: dict[str, _Node], components) -> tuple[_Node, bool]:
    """The node of one end of a connection, and whether it is a connector of the enclosing system itself."""
    where = f"{connection.where}: connection {connection.start} -> {connection.end}"
    if element is None:
        node = nodes.get(own + connector)
        if node is None or node.component is not None:
            raise OrchestratorError(f"{where}: system '{system.name}' has no connector '{connector}'")
        return node, True
    target = system.element(element)
    if target is None:
        raise OrchestratorError(f"{where}: connection to unknown element '{element}'")
    node = nodes.get(own + element + "." + connector)
    if node is None:
        if isinstance(target, System):
            raise OrchestratorError(f"{where}: system '{element}' has no connector '{connector}'")
        component = own + element
        raise OrchestratorError(f"{where}: component '{component}' ({components[component].model.path.name}) "
                                f"has no variable '{connector}'")
    return node, False


def _role(node: _Node, own: bool) -> str:
    kind = node.kind
    if kind == "inout":
        return "either"
    if own:
        return "source" if kind in _SINK_KINDS else "sink"
    return "source" if kind in _SOURCE_KINDS else "sink"


def _connect(system: System, own: str, connection: Connection, nodes, components) -> None:
    start, start_own = _end_node(system, own, connection.start_element, connection.start_connector, connection, nodes,
                                 components)
    end, end_own = _end_node(system, own, connection.end_element, connection.end_connector, connection, nodes,
                             components)
    a, b = _role(start, start_own), _role(end, end_own)
    where = f"{connection.where}: connection {connection.start} -> {connection.end}"
    if a == b and a != "either":
        both = "sources" if a == "source" else "destinations"
        raise OrchestratorError(f"{where}: connects two {both} of data ({start.kind} and {end.kind})")
    src, dst = (end, start) if (a == "sink" or b == "source") else (start, end)
    if dst.inbound:
        raise OrchestratorError(f"{where}: '{dst.name}' is fed twice (also by '{dst.inbound[0][0]}')")
    dst.inbound.append((src.name, connection, own))


def _type_undeclared(nodes: dict[str, _Node]) -> None:
    """Give the system connectors that declare no type the type of the connectors they are joined to.

    SSP lets a connector leave its type out (the schemas' ``GTypeChoice`` with ``minOccurs="0"``): an FMU's then
    has its variable's (which is what its node holds already), a system's "the types of connected underlying
    connectors ... if unambiguous". Connected untyped connectors are taken together; Integer and Enumeration
    count as one (they may be connected), and a group joined to nothing typed keeps no type."""
    joined: dict[str, set[str]] = {}
    for node in nodes.values():
        for source, _, _ in node.inbound:
            joined.setdefault(node.name, set()).add(source)
            joined.setdefault(source, set()).add(node.name)
    done: set[str] = set()
    for node in nodes.values():
        if node.type is not None or node.name in done:
            continue
        group, types, todo = [], set(), [node.name]
        while todo:
            name = todo.pop()
            if name not in done:
                done.add(name)
                group.append(nodes[name])
                for other in joined.get(name, ()):
                    if nodes[other].type is None:
                        todo.append(other)
                    else:
                        types.add(nodes[other].type)
        if len(types) > 1 and not types <= _NUMBERED:
            raise OrchestratorError(f"{node.where}: connector '{node.name}' declares no type, and the connectors it is "
                                    f"joined to have several ({', '.join(sorted(types))}): declare its type")
        if types:
            kind = next(iter(types)) if len(types) == 1 else "Integer"   # an Integer joined to an Enumeration
            for untyped in group:
                untyped.type = kind


def _assignments(structure: SystemStructure, systems, components, nodes,
                 notes: list[str] | None) -> dict[str, list[_Assignment]]:
    """Every value the bindings give, by the node it is given to; names that match nothing go to ``notes``
    (an error when it is None)."""
    out: dict[str, list[_Assignment]] = {}
    order = 0

    def put(node_name: str, parameter: Parameter, level: int, where: str, units: tuple):
        nonlocal order
        out.setdefault(node_name, []).append(_Assignment(parameter.value, parameter.unit, level, order, where, units))
        order += 1

    def resolve(system: System, own: str, name: str) -> list[str]:
        found = [own + name] if system.connector(name) is not None else []
        for element in system.elements:
            if not name.startswith(element.name + "."):
                continue
            rest = name[len(element.name) + 1:]
            if isinstance(element, System):
                found += resolve(element, own + element.name + ".", rest)
            elif f"{own}{element.name}.{rest}" in nodes:
                found.append(f"{own}{element.name}.{rest}")
        return found

    def apply(binding: ParameterBinding, level: int, targets: Callable[[str], list[str]], owner: str, what: str):
        pairs, unmatched = _bound(binding)
        if unmatched:
            entries = "1 mapping entry names" if len(unmatched) == 1 else f"{len(unmatched)} mapping entries name"
            problem = (f"{binding.mapping.source}: {entries} no parameter of "
                       f"{binding.parameter_set.source or binding.parameter_set.name} (first: "
                       f"'{unmatched[0].source}' -> '{unmatched[0].target}')")
            _loose(notes, problem, "ignored")
        for parameter, name in pairs:
            where = f"{parameter.where or binding.parameter_set.source or structure.where()}: parameter '{name}'"
            matches = targets(name)
            if not matches:
                _loose(notes, f"{where}: {owner} has no {what} '{name}'", "ignored (SSP 5.6.1)")
            for match in matches:
                put(match, parameter, level, where, binding.parameter_set.units)

    for system, own, depth in systems:
        label = f"system '{system.name}'"
        for binding in system.bindings:
            apply(binding, depth, lambda n, s=system, o=own: resolve(s, o, n), label, "connector or element variable")
        for component in system.components:
            qualified = own + component.name
            label = f"component '{qualified}' ({components[qualified].model.path.name})"
            for binding in component.bindings:
                apply(binding, depth + 1, lambda n, q=qualified: [f"{q}.{n}"] if f"{q}.{n}" in nodes else [], label,
                      "variable")
    return out


def _bound(binding: ParameterBinding) -> tuple[list[tuple[Parameter, str]], list]:
    """(parameter, name it applies to) of a binding: its prefix, then its mapping (only mapped ones then);
    and the mapping's entries whose source names no parameter of the set."""
    if binding.mapping is None:
        return [(p, binding.prefix + p.name) for p in binding.parameter_set.parameters], []
    by_name = {p.name: p for p in binding.parameter_set.parameters}
    pairs, unmatched = [], []
    for entry in binding.mapping.entries:
        p = by_name.get(entry.source)
        if p is None:
            unmatched.append(entry)
            continue
        t = entry.transformation
        if isinstance(t, LinearTransformation):
            if p.type != "Real":
                raise OrchestratorError(f"{binding.mapping.source}: mapping entry '{entry.source}': a "
                                        f"LinearTransformation needs a Real parameter")
            p = Parameter(p.name, p.type, t.factor * float(p.value) + t.offset, p.unit, p.where)
        elif isinstance(t, MappingTransformation):
            p = Parameter(p.name, p.type, t(p.value), p.unit, p.where)
        if entry.suppress_unit_conversion:
            p = Parameter(p.name, p.type, p.value, None, p.where)
        pairs.append((p, binding.prefix + entry.target))
    return pairs, unmatched
