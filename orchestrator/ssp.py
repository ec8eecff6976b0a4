"""A typed object model of SSP 1.0 system structures: read, checked, and written.

:func:`read_system` reads an ``.ssd`` file, or an ``.ssp`` archive (its
``SystemStructure.ssd``), with the ``.ssv`` parameter sets it binds, validates
both against the SSP 1.0 schemas that fmpy ships, and returns a
:class:`SystemStructure`. What the orchestrator does not support is rejected with a
message naming the file, the line and the element, never silently dropped:
nested systems, components that are not FMUs, connections to the system's own
connectors, parameter mappings, signal dictionaries, Enumeration and Binary types.
Annotations are for the tools that know them (SSP); the one read here is the OSP
fixed-step algorithm's ``baseStepSize`` (the annotation libcosim reads), as the
step size of the default experiment.

:func:`write_ssd` and :func:`write_ssv` write the same model back as files.
"""
from __future__ import annotations

import os
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

from . import OrchestratorError
from .values import convert_value

__all__ = [
    "Unit", "Connector", "Parameter", "ParameterSet", "ParameterBinding", "Component", "LinearTransformation",
    "Connection", "DefaultExperiment", "SystemStructure", "read_system", "read_ssv", "write_ssd", "write_ssv",
    "pack_ssp",
]

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
OSP_ANNOTATION = "com.opensimulationplatform"
TYPES = ("Real", "Integer", "Boolean", "String")
FMU_TYPE = "application/x-fmu-sharedlibrary"


@dataclass(frozen=True)
class Unit:
    """A unit definition: its name and SI base-unit exponents, e.g. ("m/s", (("m", 1), ("s", -1)))."""

    name: str
    base: tuple[tuple[str, int], ...] = ()


@dataclass(frozen=True)
class Connector:
    name: str
    kind: str                    # input, output, parameter, calculatedParameter, inout
    type: str                    # Real, Integer, Boolean, String
    unit: str | None = None


@dataclass(frozen=True)
class Parameter:
    name: str
    type: str
    value: float | int | bool | str
    unit: str | None = None


@dataclass(frozen=True)
class ParameterSet:
    name: str
    parameters: tuple[Parameter, ...]
    source: str = ""             # the file it was read from, for messages
    units: tuple[Unit, ...] = ()


@dataclass(frozen=True)
class ParameterBinding:
    parameter_set: ParameterSet
    source: str | None = None    # the .ssv file, relative to the SSD; None for inline values
    prefix: str = ""


@dataclass(frozen=True)
class Component:
    name: str
    source: str                  # URI of the FMU, relative to the SSD
    connectors: tuple[Connector, ...] = ()
    bindings: tuple[ParameterBinding, ...] = ()


@dataclass(frozen=True)
class LinearTransformation:
    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    transformation: LinearTransformation | None = None

    @property
    def start(self) -> str:
        return f"{self.start_element}.{self.start_connector}"

    @property
    def end(self) -> str:
        return f"{self.end_element}.{self.end_connector}"


@dataclass(frozen=True)
class DefaultExperiment:
    start_time: float = 0.0
    stop_time: float | None = None
    step_size: float | None = None


@dataclass(frozen=True)
class SystemStructure:
    """One SSD: a system of FMU components, their connections and parameter bindings."""

    name: str
    system_name: str
    components: tuple[Component, ...]
    connections: tuple[Connection, ...] = ()
    bindings: tuple[ParameterBinding, ...] = ()   # on the system: names are Component.variable
    default_experiment: DefaultExperiment = field(default_factory=DefaultExperiment)
    path: Path | None = None                       # the .ssd file; sources resolve against its folder
    description: str | None = None
    units: tuple[Unit, ...] = ()

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(name)

    def resolve(self, uri: str) -> Path:
        """The file a relative URI of this SSD points to."""
        if uri.startswith("file:"):
            uri = uri[5:].lstrip("/") if not uri.startswith("file:///") else uri[7:]
        base = self.path.parent if self.path is not None else Path.cwd()
        return (base / uri).resolve()


# -- reading -------------------------------------------------------------------------

def _schema_dir() -> Path:
    import fmpy

    return Path(fmpy.__file__).parent / "ssp" / "schema"


_schemas: dict[str, etree.XMLSchema] = {}


def _schema(name: str) -> etree.XMLSchema:
    if name not in _schemas:
        _schemas[name] = etree.XMLSchema(etree.parse(str(_schema_dir() / name)))
    return _schemas[name]


def _parse(path: Path, schema: str) -> etree._Element:
    try:
        tree = etree.parse(str(path))
    except OSError:
        raise OrchestratorError(f"{path}: cannot be read") from None
    except etree.XMLSyntaxError as e:
        raise OrchestratorError(f"{path}: not well-formed XML ({e.msg}, line {e.lineno})") from None
    validator = _schema(schema)
    if not validator.validate(tree):
        error = validator.error_log.filter_from_errors()[0]
        raise OrchestratorError(f"{path}, line {error.line}: not valid SSP 1.0 ({error.message})")
    return tree.getroot()


def _where(path: Path, node: etree._Element) -> str:
    return f"{path}, line {node.sourceline}"


def _local(node: etree._Element) -> str:
    return etree.QName(node).localname


def _typed(path: Path, node: etree._Element, what: str) -> tuple[str, etree._Element]:
    """The type child (ssc:Real, ssv:Boolean, ...) of a connector or parameter."""
    for child in node:
        if not isinstance(child.tag, str):
            continue
        kind = _local(child)
        if kind in TYPES:
            return kind, child
        if kind in ("Enumeration", "Binary"):
            raise OrchestratorError(f"{_where(path, child)}: {what}: the type {kind} is not supported")
    raise OrchestratorError(f"{_where(path, node)}: {what} has no type")


def _value(kind: str, text: str | None, where: str):
    if text is None:
        raise OrchestratorError(f"{where}: no value")
    return convert_value(kind, text, where)


def _units(node: etree._Element | None) -> tuple[Unit, ...]:
    if node is None:
        return ()
    units = []
    for u in node.findall("ssc:Unit", NS):
        base = u.find("ssc:BaseUnit", NS)
        exponents = tuple((k, int(v)) for k, v in sorted(base.attrib.items()) if k not in ("factor", "offset")) \
            if base is not None else ()
        units.append(Unit(u.get("name"), exponents))
    return tuple(units)


def _parameter_set(path: Path, node: etree._Element) -> ParameterSet:
    parameters = []
    seen = set()
    for p in node.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        kind, typed = _typed(path, p, f"parameter '{name}'")
        if name in seen:
            raise OrchestratorError(f"{_where(path, p)}: parameter '{name}' is given twice")
        seen.add(name)
        parameters.append(Parameter(name, kind, _value(kind, typed.get("value"), f"{_where(path, typed)}: parameter '{name}'"),
                                    typed.get("unit")))
    return ParameterSet(node.get("name"), tuple(parameters), str(path), _units(node.find("ssv:Units", NS)))


def read_ssv(path: str | os.PathLike) -> ParameterSet:
    """Read and validate an ``.ssv`` parameter set."""
    path = Path(path)
    return _parameter_set(path, _parse(path, "SystemStructureParameterValues.xsd"))


def _bindings(path: Path, owner: etree._Element) -> tuple[ParameterBinding, ...]:
    bindings = []
    for b in owner.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        if b.find("ssd:ParameterMapping", NS) is not None:
            raise OrchestratorError(f"{_where(path, b)}: ssd:ParameterMapping is not supported")
        source = b.get("source")
        kind = b.get("type", "application/x-ssp-parameter-set")
        if kind != "application/x-ssp-parameter-set":
            raise OrchestratorError(f"{_where(path, b)}: parameter binding of type '{kind}' is not supported")
        if source is not None:
            if source.startswith("#"):
                raise OrchestratorError(f"{_where(path, b)}: references into the SSD ('{source}') are not supported")
            ssv = (path.parent / source).resolve()
            if not ssv.is_file():
                raise OrchestratorError(f"{_where(path, b)}: parameter file '{source}' not found ({ssv})")
            parameter_set = read_ssv(ssv)
        else:
            values = b.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            if values is None:
                raise OrchestratorError(f"{_where(path, b)}: a ParameterBinding needs a source or ParameterValues")
            parameter_set = _parameter_set(path, values)
        bindings.append(ParameterBinding(parameter_set, source, b.get("prefix", "")))
    return tuple(bindings)


def _step_size(path: Path, experiment: etree._Element) -> float | None:
    for annotation in experiment.findall("ssd:Annotations/ssc:Annotation", NS):
        if annotation.get("type") != OSP_ANNOTATION:
            continue
        fixed = annotation.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
        if fixed is None:
            raise OrchestratorError(f"{_where(path, annotation)}: only osp:FixedStepAlgorithm is supported")
        return _value("Real", fixed.get("baseStepSize", ""), f"{_where(path, fixed)}: baseStepSize")
    return None


def read_ssd(path: str | os.PathLike) -> SystemStructure:
    """Read and validate an ``.ssd`` file and the parameter files it binds."""
    path = Path(path).resolve()
    root = _parse(path, "SystemStructureDescription.xsd")
    system = root.find("ssd:System", NS)
    if system.find("ssd:Connectors", NS) is not None:
        raise OrchestratorError(f"{_where(path, system)}: connectors of the system itself are not supported")
    for unsupported in ("ssd:SignalDictionaries", "ssd:Elements/ssd:SignalDictionaryReference", "ssd:Elements/ssd:System"):
        node = system.find(unsupported, NS)
        if node is not None:
            raise OrchestratorError(f"{_where(path, node)}: {unsupported.split('/')[-1]} is not supported")

    components = []
    for c in system.findall("ssd:Elements/ssd:Component", NS):
        name = c.get("name")
        kind = c.get("type", FMU_TYPE)
        if kind != FMU_TYPE:
            raise OrchestratorError(f"{_where(path, c)}: component '{name}' of type '{kind}' is not supported (FMUs only)")
        if c.get("implementation", "any") not in ("any", "CoSimulation"):
            raise OrchestratorError(f"{_where(path, c)}: component '{name}': only CoSimulation is supported")
        connectors = []
        for k in c.findall("ssd:Connectors/ssd:Connector", NS):
            kind_name, typed = _typed(path, k, f"connector '{name}.{k.get('name')}'")
            connectors.append(Connector(k.get("name"), k.get("kind"), kind_name, typed.get("unit")))
        components.append(Component(name, c.get("source"), tuple(connectors), _bindings(path, c)))
    names = [c.name for c in components]
    if len(set(names)) != len(names):
        raise OrchestratorError(f"{path}: two components share a name")

    connections = []
    by_name = {c.name: c for c in components}
    for k in system.findall("ssd:Connections/ssd:Connection", NS):
        ends = []
        for end in ("start", "end"):
            element, connector = k.get(f"{end}Element"), k.get(f"{end}Connector")
            if element is None:
                raise OrchestratorError(f"{_where(path, k)}: connections to the system's own connectors are not supported")
            if element not in by_name:
                raise OrchestratorError(f"{_where(path, k)}: connection to unknown component '{element}'")
            declared = {x.name for x in by_name[element].connectors}
            if declared and connector not in declared:
                raise OrchestratorError(f"{_where(path, k)}: component '{element}' has no connector '{connector}'")
            ends += [element, connector]
        transformation = None
        for child in k:
            if not isinstance(child.tag, str) or _local(child) == "Annotations":
                continue
            if _local(child) == "LinearTransformation":
                transformation = LinearTransformation(float(child.get("factor", "1")), float(child.get("offset", "0")))
            else:
                raise OrchestratorError(f"{_where(path, child)}: connection transformation {_local(child)} is not supported")
        connections.append(Connection(*ends, transformation))

    experiment = root.find("ssd:DefaultExperiment", NS)
    default = DefaultExperiment()
    if experiment is not None:
        stop = experiment.get("stopTime")
        default = DefaultExperiment(float(experiment.get("startTime", "0")), float(stop) if stop is not None else None,
                                    _step_size(path, experiment))
    return SystemStructure(root.get("name"), system.get("name"), tuple(components), tuple(connections),
                           _bindings(path, system), default, path, system.get("description"),
                           _units(root.find("ssd:Units", NS)))


def read_system(path: str | os.PathLike, work_dir: str | os.PathLike | None = None) -> SystemStructure:
    """Read an ``.ssd`` file, or an ``.ssp`` archive (extracted into ``work_dir`` or a temporary folder)."""
    path = Path(path)
    if not path.exists():
        raise OrchestratorError(f"{path}: no such file")
    if path.suffix.lower() != ".ssp":
        return read_ssd(path)
    try:
        archive = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise OrchestratorError(f"{path}: not a zip archive") from None
    with archive:
        if "SystemStructure.ssd" not in archive.namelist():
            raise OrchestratorError(f"{path}: no SystemStructure.ssd at the root of the archive")
        for member in archive.namelist():
            if member.startswith("/") or ".." in Path(member).parts or "\\" in member:
                raise OrchestratorError(f"{path}: unsafe path '{member}' in the archive")
        target = Path(work_dir) if work_dir else Path(tempfile.mkdtemp(prefix="ssp_"))
        archive.extractall(target)
    return read_ssd(target / "SystemStructure.ssd")


# -- writing -------------------------------------------------------------------------

def _q(prefix: str, name: str) -> str:
    return f"{{{NS[prefix]}}}{name}"


def _text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _write_units(parent, prefix: str, units: tuple[Unit, ...]) -> None:
    if not units:
        return
    node = etree.SubElement(parent, _q(prefix, "Units"))
    for u in units:
        unit = etree.SubElement(node, _q("ssc", "Unit"), name=u.name)
        etree.SubElement(unit, _q("ssc", "BaseUnit"), {k: str(v) for k, v in u.base})


def _write_parameter_set(parent, parameter_set: ParameterSet):
    """The ssv:ParameterSet element, under ``parent`` (or as a root when it is None)."""
    if parent is None:
        node = etree.Element(_q("ssv", "ParameterSet"), nsmap={"ssv": NS["ssv"], "ssc": NS["ssc"]}, version="1.0",
                             name=parameter_set.name)
    else:
        node = etree.SubElement(parent, _q("ssv", "ParameterSet"), version="1.0", name=parameter_set.name)
    params = etree.SubElement(node, _q("ssv", "Parameters"))
    for p in parameter_set.parameters:
        item = etree.SubElement(params, _q("ssv", "Parameter"), name=p.name)
        attrs = {"value": _text(p.value)}
        if p.unit and p.type == "Real":
            attrs["unit"] = p.unit
        etree.SubElement(item, _q("ssv", p.type), attrs)
    _write_units(node, "ssv", parameter_set.units)
    return node


def write_ssv(parameter_set: ParameterSet, path: str | os.PathLike) -> Path:
    """Write a parameter set as an ``.ssv`` file."""
    path = Path(path)
    root = _write_parameter_set(None, parameter_set)
    path.parent.mkdir(parents=True, exist_ok=True)
    etree.ElementTree(root).write(str(path), xml_declaration=True, encoding="UTF-8", pretty_print=True)
    return path


def _write_bindings(parent, bindings):
    if not bindings:
        return
    node = etree.SubElement(parent, _q("ssd", "ParameterBindings"))
    for b in bindings:
        attrs = {"source": b.source} if b.source else {}
        if b.prefix:
            attrs["prefix"] = b.prefix
        binding = etree.SubElement(node, _q("ssd", "ParameterBinding"), attrs)
        if not b.source:
            values = etree.SubElement(binding, _q("ssd", "ParameterValues"))
            _write_parameter_set(values, b.parameter_set)


def write_ssd(structure: SystemStructure, path: str | os.PathLike) -> Path:
    """Write a system structure as an ``.ssd`` file (bound ``.ssv`` files are written separately)."""
    path = Path(path)
    root = etree.Element(_q("ssd", "SystemStructureDescription"),
                         nsmap={k: NS[k] for k in ("ssd", "ssc", "ssv", "osp")}, version="1.0", name=structure.name)
    system = etree.SubElement(root, _q("ssd", "System"), name=structure.system_name)
    if structure.description:
        system.set("description", structure.description)
    elements = etree.SubElement(system, _q("ssd", "Elements"))
    for c in structure.components:
        comp = etree.SubElement(elements, _q("ssd", "Component"), name=c.name, type=FMU_TYPE, source=c.source)
        if c.connectors:
            connectors = etree.SubElement(comp, _q("ssd", "Connectors"))
            for k in c.connectors:
                connector = etree.SubElement(connectors, _q("ssd", "Connector"), name=k.name, kind=k.kind)
                etree.SubElement(connector, _q("ssc", k.type), {"unit": k.unit} if k.unit and k.type == "Real" else {})
        _write_bindings(comp, c.bindings)
    if structure.connections:
        connections = etree.SubElement(system, _q("ssd", "Connections"))
        for k in structure.connections:
            node = etree.SubElement(connections, _q("ssd", "Connection"), startElement=k.start_element,
                                    startConnector=k.start_connector, endElement=k.end_element, endConnector=k.end_connector)
            if k.transformation is not None:
                etree.SubElement(node, _q("ssc", "LinearTransformation"), factor=repr(k.transformation.factor),
                                 offset=repr(k.transformation.offset))
    _write_bindings(system, structure.bindings)
    _write_units(root, "ssd", structure.units)
    d = structure.default_experiment
    attrs = {"startTime": repr(d.start_time)}
    if d.stop_time is not None:
        attrs["stopTime"] = repr(d.stop_time)
    experiment = etree.SubElement(root, _q("ssd", "DefaultExperiment"), attrs)
    if d.step_size is not None:
        annotations = etree.SubElement(experiment, _q("ssd", "Annotations"))
        annotation = etree.SubElement(annotations, _q("ssc", "Annotation"), type=OSP_ANNOTATION)
        algorithm = etree.SubElement(annotation, _q("osp", "Algorithm"))
        etree.SubElement(algorithm, _q("osp", "FixedStepAlgorithm"), baseStepSize=repr(d.step_size))
    path.parent.mkdir(parents=True, exist_ok=True)
    etree.ElementTree(root).write(str(path), xml_declaration=True, encoding="UTF-8", pretty_print=True)
    return path


def pack_ssp(ssd: str | os.PathLike, target: str | os.PathLike) -> Path:
    """Pack an SSD with the FMUs and parameter files it references into an ``.ssp`` archive.

    In the archive the SSD is ``SystemStructure.ssd`` and every referenced file lies
    under ``resources/``, with the references rewritten to match.
    """
    structure = read_ssd(ssd)
    target = Path(target)
    files: dict[str, Path] = {}

    def relocate(uri: str, folder: str) -> str:
        source = structure.resolve(uri)
        arcname = f"resources/{folder}{source.name}"
        if files.setdefault(arcname, source) != source:
            raise OrchestratorError(f"{ssd}: two different files are both named '{source.name}'")
        return arcname

    components = tuple(
        Component(c.name, relocate(c.source, ""), c.connectors,
                  tuple(ParameterBinding(b.parameter_set, relocate(b.source, "") if b.source else None, b.prefix)
                        for b in c.bindings))
        for c in structure.components)
    system_bindings = tuple(ParameterBinding(b.parameter_set, relocate(b.source, "") if b.source else None, b.prefix)
                            for b in structure.bindings)
    packed = SystemStructure(structure.name, structure.system_name, components, structure.connections,
                             system_bindings, structure.default_experiment, None, structure.description,
                             structure.units)
    with tempfile.TemporaryDirectory() as tmp:
        ssd_file = write_ssd(packed, Path(tmp) / "SystemStructure.ssd")
        target.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(ssd_file, "SystemStructure.ssd")
            for arcname, source in sorted(files.items()):
                if not source.is_file():
                    raise OrchestratorError(f"{ssd}: referenced file '{source}' not found")
                z.write(source, arcname)
    return target
