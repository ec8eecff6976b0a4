"""A typed object model of SSP system structures (SSD, SSV, SSM), and their reader.

:func:`read_system` reads an ``.ssd`` file, or an ``.ssp`` archive, with every parameter
set (``.ssv``) and parameter mapping (``.ssm``) it references, into a
:class:`SystemStructure`: a tree of :class:`System` elements holding :class:`Component`
elements (FMUs) and sub-systems, connectors of every kind, connections at every level,
parameter bindings with prefixes and mappings, units and enumerations. SSP 1.0 files are
validated against the SSP 1.0 schemas that fmpy ships; SSP 2.0 files are read by the same
reader without a schema (see the README), their new numeric types read as Real and
Integer.

What carries no semantics for a run (geometry, graphical elements, annotations other
than the step size) is skipped. What the engine does not run is rejected with one line
naming the file (the archive and member, inside an ``.ssp``), the line and the element:
signal dictionaries, model-exchange components, parameter sources of other types than
SSV and SSM. (Binary values are read, from xs:hexBinary; the engine sets them as start
values and exchanges none.)

References are RFC 3986 URIs: relative ones are percent-decoded and resolved against
the referencing file, ``file:`` URIs are absolute paths, other schemes are named as not
supported. An ``.ssp`` is extracted into a temporary folder that
:meth:`SystemStructure.close` (or leaving a ``with`` block) removes.

The step of the default experiment is read from the OSP annotation libcosim reads
(``osp:FixedStepAlgorithm baseStepSize``) or from OMSimulator's
(``oms:FixedStepMaster stepSize`` on the root system).
"""
from __future__ import annotations

import math
import os
import re
import shutil
import tempfile
import urllib.parse
import weakref
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path, PurePosixPath
from typing import Union

from lxml import etree

from . import OrchestratorError
from .units import BASE_UNITS, UnitDefinition
from .values import convert_value

__all__ = [
    "NS", "Unit", "Enumeration", "Connector", "Parameter", "ParameterSet", "LinearTransformation", "MappingTransformation",
    "MappingEntry", "ParameterMapping", "ParameterBinding", "Component", "Connection", "System", "DefaultExperiment",
    "SystemStructure", "read_system", "read_ssv", "read_ssm", "resolve_uri",
]

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
OSP_ANNOTATION = "com.opensimulationplatform"
OMS_ANNOTATION = "org.openmodelica"
FMU_TYPE = "application/x-fmu-sharedlibrary"
SSD_TYPE = "application/x-ssp-definition"
SSP_TYPE = "application/x-ssp-package"
SSV_TYPE = "application/x-ssp-parameter-set"
SSM_TYPE = "application/x-ssp-parameter-mapping"
# SSP 1.0 types, and SSP 2.0's read as the SSP 1.0 type they carry
TYPES = {"Real": "Real", "Float64": "Real", "Float32": "Real", "Integer": "Integer", "Int8": "Integer",
         "Int16": "Integer", "Int32": "Integer", "Int64": "Integer", "UInt8": "Integer", "UInt16": "Integer",
         "UInt32": "Integer", "UInt64": "Integer", "Boolean": "Boolean", "String": "String",
         "Enumeration": "Enumeration", "Binary": "Binary"}
KINDS = ("input", "output", "parameter", "calculatedParameter", "inout")


# -- the object model ------------------------------------------------------------------------

Unit = UnitDefinition


@dataclass(frozen=True)
class Enumeration:
    name: str
    items: tuple[tuple[str, int], ...]


@dataclass(frozen=True)
class Connector:
    name: str
    kind: str                    # input, output, parameter, calculatedParameter, inout
    # Real, Integer, Boolean, String, Enumeration, Binary; None where the SSD declares none: then the FMU
    # variable's, or for a system's connector the type of the connectors it is joined to (structure.flatten)
    type: str | None
    unit: str | None = None
    enumeration: str | None = None
    where: str = field(default="", compare=False)   # file and line, for messages


@dataclass(frozen=True)
class Parameter:
    name: str
    type: str
    value: Union[float, int, bool, str]
    unit: str | None = None
    where: str = field(default="", compare=False)


@dataclass(frozen=True)
class ParameterSet:
    name: str
    parameters: tuple[Parameter, ...]
    source: str = field(default="", compare=False)  # the file it was read from, for messages
    units: tuple[Unit, ...] = ()


@dataclass(frozen=True)
class LinearTransformation:
    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class MappingTransformation:
    """A Boolean, Integer or Enumeration mapping table: source value -> target value."""

    kind: str                    # Boolean, Integer, Enumeration
    table: tuple[tuple[object, object], ...]

    def __call__(self, value):
        for source, target in self.table:
            if source == value:
                return target
        return value


Transformation = Union[LinearTransformation, MappingTransformation]


@dataclass(frozen=True)
class MappingEntry:
    source: str
    target: str
    transformation: Transformation | None = None
    suppress_unit_conversion: bool = False


@dataclass(frozen=True)
class ParameterMapping:
    entries: tuple[MappingEntry, ...]
    source: str = ""             # the file, or the SSD for an inline mapping


@dataclass(frozen=True)
class ParameterBinding:
    parameter_set: ParameterSet
    source: str | None = None    # the .ssv URI as written, relative to the SSD; None for inline values
    prefix: str = ""
    mapping: ParameterMapping | None = None
    mapping_source: str | None = None   # the .ssm URI as written; None for an inline or no mapping


@dataclass(frozen=True)
class Component:
    name: str
    source: str                  # URI of the FMU, relative to the SSD
    connectors: tuple[Connector, ...] = ()
    bindings: tuple[ParameterBinding, ...] = ()
    where: str = field(default="", compare=False)
    base: Path | None = field(default=None, compare=False)  # folder the source resolves against (its SSD's)

    def connector(self, name: str) -> Connector | None:
        return next((k for k in self.connectors if k.name == name), None)


@dataclass(frozen=True)
class Connection:
    start_element: str | None    # None: a connector of the system itself
    start_connector: str
    end_element: str | None
    end_connector: str
    transformation: Transformation | None = None
    suppress_unit_conversion: bool = False
    where: str = field(default="", compare=False)

    @property
    def start(self) -> str:
        return f"{self.start_element}.{self.start_connector}" if self.start_element else self.start_connector

    @property
    def end(self) -> str:
        return f"{self.end_element}.{self.end_connector}" if self.end_element else self.end_connector


@dataclass(frozen=True)
class System:
    """A system: its connectors, elements (components and sub-systems), connections and bindings."""

    name: str
    elements: tuple[Union[Component, "System"], ...] = ()
    connectors: tuple[Connector, ...] = ()
    connections: tuple[Connection, ...] = ()
    bindings: tuple[ParameterBinding, ...] = ()
    description: str | None = None
    step_size: float | None = None    # OMSimulator's annotation
    where: str = field(default="", compare=False)
    base: Path | None = field(default=None, compare=False)  # folder its bindings' sources resolve against

    @property
    def components(self) -> tuple[Component, ...]:
        return tuple(e for e in self.elements if isinstance(e, Component))

    @property
    def systems(self) -> tuple["System", ...]:
        return tuple(e for e in self.elements if isinstance(e, System))

    def element(self, name: str) -> Union[Component, "System", None]:
        return next((e for e in self.elements if e.name == name), None)

    def connector(self, name: str) -> Connector | None:
        return next((k for k in self.connectors if k.name == name), None)


@dataclass(frozen=True)
class DefaultExperiment:
    start_time: float | None = None
    stop_time: float | None = None
    step_size: float | None = None


@dataclass(frozen=True)
class SystemStructure:
    """One SSD (or the SSD of an .ssp): the root system and what the document defines."""

    name: str
    system: System
    default_experiment: DefaultExperiment = field(default_factory=DefaultExperiment)
    path: Path | None = None                       # the .ssd file; sources resolve against its folder
    units: tuple[Unit, ...] = ()
    enumerations: tuple[Enumeration, ...] = ()
    version: str = "1.0"
    files: tuple[Path, ...] = field(default=(), compare=False)   # every file read: SSDs, SSVs, SSMs
    archive: Path | None = None                    # the .ssp it came from
    extraction: "_Extraction | None" = field(default=None, repr=False, compare=False)

    # the root system's parts, for callers that know only flat systems
    @property
    def components(self) -> tuple[Component, ...]:
        return self.system.components

    @property
    def connections(self) -> tuple[Connection, ...]:
        return self.system.connections

    @property
    def description(self) -> str | None:
        return self.system.description

    def component(self, qualified: str) -> Component:
        """A component by its name, or by its qualified name ``Sub.Component`` in a sub-system."""
        found = _find_component(self.system, qualified)
        if found is None:
            raise KeyError(qualified)
        return found

    def with_root(self, **changes) -> "SystemStructure":
        """A copy whose root system has ``changes`` (elements, connections, ...)."""
        return replace(self, system=replace(self.system, **changes))

    def where(self) -> str:
        """The file for messages: the archive and member, or the SSD's path."""
        if self.archive is not None:
            return f"{self.archive}:SystemStructure.ssd"
        return str(self.path) if self.path is not None else self.name

    def fmu_files(self) -> list[Path]:
        """The FMU file of every component, at every level."""
        def walk(system: System):
            for e in system.elements:
                if isinstance(e, System):
                    yield from walk(e)
                else:
                    yield self.resolve_component(e)
        return list(dict.fromkeys(walk(self.system)))

    def digest(self) -> str:
        """SHA-256 over everything that determines what a run of this system gives: the bytes of the
        archive, or of the SSD, every file it references and every FMU."""
        import hashlib

        h = hashlib.sha256()
        files = [self.archive] if self.archive is not None else [*self.files, *self.fmu_files()]
        for path in files:
            h.update(Path(path).name.encode())
            try:
                with open(path, "rb") as f:
                    for block in iter(lambda: f.read(1 << 20), b""):
                        h.update(block)
            except OSError:
                h.update(b"<missing>")
        return h.hexdigest()

    def resolve_component(self, component: Component) -> Path:
        """The FMU file of a component (sources of a referenced SSD resolve against that SSD's folder)."""
        return self.resolve(component.source, component.base)

    def resolve(self, uri: str, base: Path | None = None) -> Path:
        """The file a URI of this SSD points to (``base``: another folder than the SSD's)."""
        folder = base if base is not None else (self.path.parent if self.path is not None else Path.cwd())
        return resolve_uri(uri, folder, self.where())

    def display(self, path: Path) -> str:
        """A file inside an extracted .ssp as ``archive:member``; other paths as they are."""
        return self.extraction.display(path) if self.extraction is not None else str(path)

    def close(self) -> None:
        """Remove the extracted copy of an .ssp (nothing for an .ssd)."""
        if self.extraction is not None:
            self.extraction.remove()

    def __enter__(self) -> "SystemStructure":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _Extraction:
    """The temporary folder an .ssp is extracted into; removed by :meth:`remove`, or when no copy of the
    structure refers to it any more."""

    def __init__(self, archive: Path):
        self.archive = archive
        self.folder = Path(tempfile.mkdtemp(prefix="ssp_"))
        self._finalizer = weakref.finalize(self, shutil.rmtree, str(self.folder), True)

    def display(self, path) -> str:
        try:
            return f"{self.archive}:{Path(path).resolve().relative_to(self.folder.resolve()).as_posix()}"
        except ValueError:
            return str(path)

    def remove(self) -> None:
        self._finalizer()


def _find_component(system: System, qualified: str) -> Component | None:
    for element in system.elements:
        if isinstance(element, Component) and element.name == qualified:
            return element
        if isinstance(element, System) and qualified.startswith(element.name + "."):
            found = _find_component(element, qualified[len(element.name) + 1:])
            if found is not None:
                return found
    return None


# -- URIs -------------------------------------------------------------------------------------

def resolve_uri(uri: str, base: Path, where: str) -> Path:
    """The local file an RFC 3986 URI reference names, relative ones against ``base``.

    Raises
    ------
    OrchestratorError
        For a scheme other than ``file``, or a ``file:`` URI of another host.
    """
    parts = urllib.parse.urlsplit(uri)
    if parts.scheme and len(parts.scheme) > 1:  # a one-letter "scheme" is a Windows drive
        if parts.scheme.lower() != "file":
            raise OrchestratorError(f"{where}: '{uri}': the URI scheme '{parts.scheme}' is not supported "
                                    f"(only files: relative references and file: URIs)")
        if parts.netloc not in ("", "localhost"):
            raise OrchestratorError(f"{where}: '{uri}': a file on another host ({parts.netloc}) is not supported")
        from urllib.request import url2pathname   # "/C:/a%20b.fmu" is C:\a b.fmu on Windows (45 ms to import)

        return Path(url2pathname(parts.path)).resolve()
    return (Path(base) / urllib.parse.unquote(parts.path)).resolve()   # an absolute path replaces base


# -- reading ----------------------------------------------------------------------------------

def _schema_dir() -> Path:
    import fmpy

    return Path(fmpy.__file__).parent / "ssp" / "schema"


_schemas: dict[str, etree.XMLSchema] = {}


def _schema(name: str) -> etree.XMLSchema:
    if name not in _schemas:
        _schemas[name] = etree.XMLSchema(etree.parse(str(_schema_dir() / name)))
    return _schemas[name]


class _Reader:
    """Reads one document; ``shown`` is how the file is named in messages."""

    def __init__(self, path: Path, shown: str):
        self.path, self.shown = path, shown

    def where(self, node) -> str:
        return f"{self.shown}, line {node.sourceline}"

    def fail(self, node, text: str):
        raise OrchestratorError(f"{self.where(node)}: {text}")

    def parse(self, schema: str, root_name: str) -> etree._Element:
        try:
            tree = etree.parse(str(self.path))
        except OSError:
            raise OrchestratorError(f"{self.shown}: cannot be read") from None
        except etree.XMLSyntaxError as e:
            what = re.sub(r", line \d+, column \d+$", "", e.msg)   # libxml2's position, said before it like any other
            raise OrchestratorError(f"{self.shown}, line {e.lineno}: not well-formed XML ({what})") from None
        root = tree.getroot()
        if etree.QName(root).localname != root_name:
            raise OrchestratorError(f"{self.shown}, line {root.sourceline}: expected a {root_name} element, "
                                    f"found {etree.QName(root).localname}")
        version = root.get("version", "")
        if version.startswith("1."):
            validator = _schema(schema)
            if not validator.validate(tree):
                error = validator.error_log.filter_from_errors()[0]
                raise OrchestratorError(f"{self.shown}, line {error.line}: not valid SSP 1.0 ({error.message})")
        elif not version.startswith("2."):
            raise OrchestratorError(f"{self.shown}, line {root.sourceline}: SSP version '{version}' is not "
                                    f"supported (1.0 and 2.0 are)")
        return root


def _local(node) -> str:
    return etree.QName(node).localname


def _children(node):
    return [c for c in node if isinstance(c.tag, str)]


def _typed(reader: _Reader, node, what: str) -> tuple[str, etree._Element]:
    """The SSP type (Real, Integer, ...) of a parameter, and the element that carries it."""
    for child in _children(node):
        kind = TYPES.get(_local(child))
        if kind is not None:
            return kind, child
    reader.fail(node, f"{what} has no type")


def _value(reader: _Reader, kind: str, typed, what: str):
    where = f"{reader.where(typed)}: {what}"
    text = typed.get("value")
    if text is None:
        raise OrchestratorError(f"{where}: no value")
    if kind == "Enumeration":
        return text  # by the item's name; the FMU's type says its number
    return convert_value(_local(typed), text, where)   # an SSP 2.0 Int64 by its own width, not as SSP 1.0's Integer


def _number(reader: _Reader, node, attribute: str, kind: str = "Real"):
    """A number attribute of ``node`` read as the SSP type ``kind`` (libxml2's schema check lets some text
    through that is no number: 2E, 1e+); a Real must be finite (a factor, an offset). None when it is absent."""
    text = node.get(attribute)
    if text is None:
        return None
    where = f"{reader.where(node)}: {_local(node)} {attribute}"
    value = convert_value(kind, text, where)
    if kind == "Real" and not math.isfinite(value):
        raise OrchestratorError(f"{where}: '{text}' is not a finite number")
    return value


def _units(reader: _Reader, node) -> tuple[Unit, ...]:
    if node is None:
        return ()
    units = []
    for u in node.findall("ssc:Unit", NS):
        base = u.find("ssc:BaseUnit", NS)
        numbers = {} if base is None else {   # the exponents and the affine map (another attribute means nothing)
            name: _number(reader, base, name, "Real" if name in ("factor", "offset") else "Integer")
            for name in base.attrib if name in BASE_UNITS or name in ("factor", "offset")}
        units.append(UnitDefinition.from_base(u.get("name"), numbers))
    return tuple(units)


def _enumerations(reader: _Reader, node) -> tuple[Enumeration, ...]:
    if node is None:
        return ()
    def value(item):
        number = _number(reader, item, "value", "Integer")
        if number is None:   # SSP 2.0 files are read without the schema that requires it
            reader.fail(item, f"item '{item.get('name')}' has no value")
        return number

    return tuple(Enumeration(e.get("name"), tuple((i.get("name"), value(i)) for i in e.findall("ssc:Item", NS)))
                 for e in node.findall("ssc:Enumeration", NS))


def _parameter_set(reader: _Reader, node) -> ParameterSet:
    parameters = []
    for p in node.findall("ssv:Parameters/ssv:Parameter", NS):  # a name given twice: the later value applies
        name = p.get("name")
        kind, typed = _typed(reader, p, f"parameter '{name}'")
        parameters.append(Parameter(name, kind, _value(reader, kind, typed, f"parameter '{name}'"), typed.get("unit"),
                                    reader.where(p)))
    return ParameterSet(node.get("name"), tuple(parameters), reader.shown, _units(reader, node.find("ssv:Units", NS)))


def read_ssv(path: str | os.PathLike, shown: str | None = None) -> ParameterSet:
    """Read an ``.ssv`` parameter set (``shown``: its name in messages)."""
    reader = _Reader(Path(path), shown or str(path))
    return _parameter_set(reader, reader.parse("SystemStructureParameterValues.xsd", "ParameterSet"))


def _transformation(reader: _Reader, node) -> Transformation | None:
    for child in _children(node):
        name = _local(child)
        if name == "LinearTransformation":
            factor, offset = _number(reader, child, "factor"), _number(reader, child, "offset")
            return LinearTransformation(1.0 if factor is None else factor, 0.0 if offset is None else offset)
        if name in ("BooleanMappingTransformation", "IntegerMappingTransformation", "EnumerationMappingTransformation"):
            kind = name[:-len("MappingTransformation")]
            entries = [e for e in _children(child) if _local(e) == "MapEntry"]
            if kind == "Integer":
                table = tuple((_number(reader, e, "source", kind), _number(reader, e, "target", kind)) for e in entries)
            else:
                kind_of = {"Boolean": lambda v: v.lower() in ("true", "1"), "Enumeration": str}[kind]
                table = tuple((kind_of(e.get("source")), kind_of(e.get("target"))) for e in entries)
            return MappingTransformation(kind, table)
    return None


def _mapping(reader: _Reader, node) -> ParameterMapping:
    entries = []
    for e in node.findall("ssm:MappingEntry", NS):
        entries.append(MappingEntry(e.get("source"), e.get("target"), _transformation(reader, e),
                                    e.get("suppressUnitConversion") == "true"))
    return ParameterMapping(tuple(entries), reader.shown)


def read_ssm(path: str | os.PathLike, shown: str | None = None) -> ParameterMapping:
    """Read an ``.ssm`` parameter mapping (``shown``: its name in messages)."""
    reader = _Reader(Path(path), shown or str(path))
    return _mapping(reader, reader.parse("SystemStructureParameterMapping.xsd", "ParameterMapping"))


class _SsdReader(_Reader):
    def __init__(self, path: Path, shown, display):
        super().__init__(path, shown)
        self.display = display  # Path -> text, for files inside an archive
        self.files: list[Path] = [path]

    def referenced(self, node, uri: str, what: str) -> Path:
        if uri.startswith("#"):
            self.fail(node, f"references into the SSD ('{uri}') are not supported")
        path = resolve_uri(uri, self.path.parent, self.where(node))
        if not path.is_file():
            self.fail(node, f"{what} '{uri}' not found ({self.display(path)})")
        return path

    def bindings(self, owner) -> tuple[ParameterBinding, ...]:
        bindings = []
        for b in owner.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            kind = b.get("type", SSV_TYPE)
            if kind != SSV_TYPE:
                self.fail(b, f"parameter binding of type '{kind}' is not supported (only {SSV_TYPE})")
            if b.get("sourceBase", "SSD") != "SSD":
                self.fail(b, "sourceBase='component' (a parameter file inside an FMU) is not supported")
            source = b.get("source")
            if source is not None:
                path = self.referenced(b, source, "parameter file")
                self.files.append(path)
                parameter_set = read_ssv(path, self.display(path))
            else:
                values = b.find("ssd:ParameterValues/ssv:ParameterSet", NS)
                if values is None:
                    self.fail(b, "a ParameterBinding needs a source or ParameterValues")
                parameter_set = _parameter_set(self, values)
            mapping, mapping_source = None, None
            m = b.find("ssd:ParameterMapping", NS)
            if m is not None:
                if m.get("type", SSM_TYPE) != SSM_TYPE:
                    self.fail(m, f"parameter mapping of type '{m.get('type')}' is not supported (only {SSM_TYPE})")
                mapping_source = m.get("source")
                if mapping_source is not None:
                    path = self.referenced(m, mapping_source, "parameter mapping")
                    self.files.append(path)
                    mapping = read_ssm(path, self.display(path))
                else:
                    inline = m.find("ssm:ParameterMapping", NS)
                    if inline is None:
                        self.fail(m, "a ParameterMapping needs a source or an inline ssm:ParameterMapping")
                    mapping = _mapping(self, inline)
            bindings.append(ParameterBinding(parameter_set, source, b.get("prefix", ""), mapping, mapping_source))
        return tuple(bindings)

    def connectors(self, owner, owner_name: str) -> tuple[Connector, ...]:
        connectors, seen = [], set()
        for k in owner.findall("ssd:Connectors/ssd:Connector", NS):
            name = k.get("name")
            if name in seen:
                self.fail(k, f"{owner_name} has two connectors named '{name}'")
            seen.add(name)
            typed = next((child for child in _children(k) if _local(child) in TYPES), None)
            if typed is None:   # optional in SSP 1.0 and 2.0: the type of what the connector stands for
                connectors.append(Connector(name, k.get("kind"), None, where=self.where(k)))
                continue
            kind = TYPES[_local(typed)]
            connectors.append(Connector(name, k.get("kind"), kind, typed.get("unit"), typed.get("name") or None
                                        if kind == "Enumeration" else None, self.where(k)))   # "": no enumeration named
        return tuple(connectors)

    def component(self, c) -> Union[Component, System]:
        name = c.get("name")
        kind = c.get("type", FMU_TYPE)
        source = c.get("source")
        if not source:   # the SSP 1.0 schema requires it; SSP 2.0 files are read without one
            self.fail(c, f"component '{name}' has no source")
        if source.startswith("#"):
            self.fail(c, f"component '{name}': references into the SSD ('{source}') are not supported")
        if kind in (SSD_TYPE, SSP_TYPE):
            return self.referenced_system(c, name, kind, source)
        if kind != FMU_TYPE:
            self.fail(c, f"component '{name}' of type '{kind}' is not supported (FMUs, SSDs and SSPs are)")
        implementation = c.get("implementation", "any")
        if implementation not in ("any", "CoSimulation"):
            self.fail(c, f"component '{name}': implementation '{implementation}' is not supported (co-simulation only)")
        return Component(name, source, self.connectors(c, f"component '{name}'"), self.bindings(c),
                         self.where(c), self.path.parent)

    def referenced_system(self, c, name: str, kind: str, source: str) -> System:
        """A component that is another SSD or SSP: its root system in place of the component (SSP 5.6.1)."""
        path = self.referenced(c, source, "system")
        if kind == SSP_TYPE:
            raise OrchestratorError(f"{self.where(c)}: component '{name}': an .ssp inside an SSP is not supported "
                                    f"(reference its SystemStructure.ssd)")
        inner = read_ssd(path, self.display(path), self.display)
        self.files.extend(inner.files)
        root = inner.system
        return replace(root, name=name, bindings=root.bindings + self.bindings(c), where=self.where(c))

    def system(self, node) -> System:
        name = node.get("name")
        for unsupported in ("ssd:SignalDictionaries", "ssd:Elements/ssd:SignalDictionaryReference"):
            found = node.find(unsupported, NS)
            if found is not None:
                self.fail(found, f"{unsupported.split('/')[-1].split(':')[1]} is not supported")
        elements = []
        for e in node.findall("ssd:Elements/*", NS):
            local = _local(e)
            if local == "Component":
                elements.append(self.component(e))
            elif local == "System":
                elements.append(self.system(e))
        names = [e.name for e in elements]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            self.fail(node, f"system '{name}' has two elements named '{duplicates[0]}'")
        connections = []
        for k in node.findall("ssd:Connections/ssd:Connection", NS):
            # an empty element is the system itself, as a missing one (OMSimulator writes startElement="")
            connections.append(Connection(k.get("startElement") or None, k.get("startConnector"),
                                          k.get("endElement") or None, k.get("endConnector"), _transformation(self, k),
                                          k.get("suppressUnitConversion") == "true", self.where(k)))
        return System(name, tuple(elements), self.connectors(node, f"system '{name}'"), tuple(connections),
                      self.bindings(node), node.get("description"), self.oms_step(node), self.where(node),
                      self.path.parent)

    def oms_step(self, system) -> float | None:
        for annotation in system.findall("ssd:Annotations/ssc:Annotation", NS):
            if annotation.get("type") == OMS_ANNOTATION:
                master = annotation.find(".//oms:FixedStepMaster", NS)
                if master is not None and master.get("stepSize"):
                    return convert_value("Real", master.get("stepSize"), f"{self.where(master)}: stepSize")
        return None

    def experiment(self, root) -> DefaultExperiment:
        node = root.find("ssd:DefaultExperiment", NS)
        if node is None:
            return DefaultExperiment()
        step = None
        for annotation in node.findall("ssd:Annotations/ssc:Annotation", NS):
            if annotation.get("type") == OSP_ANNOTATION:
                fixed = annotation.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
                if fixed is not None:
                    step = convert_value("Real", fixed.get("baseStepSize", ""), f"{self.where(fixed)}: baseStepSize")

        def time(name):
            text = node.get(name)
            return convert_value("Real", text, f"{self.where(node)}: {name}") if text is not None else None

        return DefaultExperiment(time("startTime"), time("stopTime"), step)


def read_ssd(path: str | os.PathLike, shown: str | None = None, display=str) -> SystemStructure:
    """Read an ``.ssd`` file and the files it references."""
    path = Path(path).resolve()
    reader = _SsdReader(path, shown or str(path), display)
    root = reader.parse("SystemStructureDescription.xsd", "SystemStructureDescription")
    system = reader.system(root.find("ssd:System", NS))
    experiment = reader.experiment(root)
    if experiment.step_size is None and system.step_size is not None:
        experiment = replace(experiment, step_size=system.step_size)
    return SystemStructure(root.get("name"), system, experiment, path, _units(reader, root.find("ssd:Units", NS)),
                           _enumerations(reader, root.find("ssd:Enumerations", NS)), root.get("version"),
                           tuple(dict.fromkeys(reader.files)))


def read_system(path: str | os.PathLike) -> SystemStructure:
    """Read an ``.ssd`` file, or an ``.ssp`` archive (extracted into a temporary folder that
    :meth:`SystemStructure.close` removes; use ``with read_system(path) as system:``)."""
    path = Path(path)
    if not path.is_file():
        raise OrchestratorError(f"{path}: no such file")
    if path.suffix.lower() != ".ssp":
        if zipfile.is_zipfile(path):   # not XML: say what it is rather than how it fails to parse
            with zipfile.ZipFile(path) as archive:
                fmu = "modelDescription.xml" in archive.namelist()
            raise OrchestratorError(f"{path}: an FMU, not an SSP system (.ssd or .ssp); simulate and check take FMUs"
                                    if fmu else f"{path}: a zip archive; an SSP archive is named .ssp")
        return read_ssd(path)
    try:
        archive = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise OrchestratorError(f"{path}: not a zip archive") from None
    with archive:
        names = archive.namelist()
        for member in names:
            if member.startswith("/") or ".." in PurePosixPath(member).parts or "\\" in member:
                raise OrchestratorError(f"{path}: unsafe path '{member}' in the archive")
        if "SystemStructure.ssd" not in names:
            raise OrchestratorError(f"{path}: no SystemStructure.ssd at the root of the archive")
        extraction = _Extraction(path)
        try:
            archive.extractall(extraction.folder)
        except (OSError, zipfile.BadZipFile) as e:
            extraction.remove()
            raise OrchestratorError(f"{path}: cannot be extracted ({e})") from None
    try:
        structure = read_ssd(extraction.folder / "SystemStructure.ssd", f"{path}:SystemStructure.ssd",
                             extraction.display)
    except BaseException:
        extraction.remove()
        raise
    return replace(structure, archive=path, extraction=extraction)
