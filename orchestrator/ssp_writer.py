"""Writing the SSP object model back as files: SSD, SSV, SSM, and ``.ssp`` archives.

:func:`write_ssd` writes a :class:`~orchestrator.ssp.SystemStructure` as SSP 1.0, valid
against the schema (the element order of the standard: a system's connectors and
parameter bindings before its elements). The default experiment's step, which SSP 1.0
has no attribute for, goes into both annotations that tools read: the OSP one (libcosim)
and OMSimulator's. :func:`pack_ssp` packs an SSD with the FMUs, parameter sets and
mappings it references. :func:`write_flat_ssd` writes what a run of a system amounts to
as one level (FMU components, FMU-to-FMU connections with their conversions, one inline
binding of start values per component), for tools that read no more (libcosim).
"""
from __future__ import annotations

import os
import tempfile
import urllib.parse
import zipfile
from dataclasses import replace
from pathlib import Path

from lxml import etree

from . import OrchestratorError
from .ssp import (FMU_TYPE, NS, OMS_ANNOTATION, OSP_ANNOTATION, Component, Connection, Connector, LinearTransformation,
                  MappingTransformation, Parameter, ParameterBinding, ParameterMapping, ParameterSet, System,
                  SystemStructure, read_ssd)
from .units import BASE_UNITS

__all__ = ["write_ssd", "write_ssv", "write_ssm", "pack_ssp", "write_flat_ssd"]


def _q(prefix: str, name: str) -> str:
    return f"{{{NS[prefix]}}}{name}"


def _text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, bytes):   # xs:hexBinary
        return value.hex()
    return str(value)


def _write_units(parent, prefix: str, units) -> None:
    if not units:
        return
    node = etree.SubElement(parent, _q(prefix, "Units"))
    for u in units:
        unit = etree.SubElement(node, _q("ssc", "Unit"), name=u.name)
        attributes = {b: str(e) for b, e in zip(BASE_UNITS, u.exponents) if e}
        if u.factor != 1.0:
            attributes["factor"] = repr(u.factor)
        if u.offset != 0.0:
            attributes["offset"] = repr(u.offset)
        etree.SubElement(unit, _q("ssc", "BaseUnit"), attributes)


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


def _write(root, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    etree.ElementTree(root).write(str(path), xml_declaration=True, encoding="UTF-8", pretty_print=True)
    return path


def write_ssv(parameter_set: ParameterSet, path: str | os.PathLike) -> Path:
    """Write a parameter set as an ``.ssv`` file."""
    return _write(_write_parameter_set(None, parameter_set), path)


def _write_transformation(parent, transformation) -> None:
    if isinstance(transformation, LinearTransformation):
        etree.SubElement(parent, _q("ssc", "LinearTransformation"), factor=repr(transformation.factor),
                         offset=repr(transformation.offset))
    elif isinstance(transformation, MappingTransformation):
        node = etree.SubElement(parent, _q("ssc", f"{transformation.kind}MappingTransformation"))
        for source, target in transformation.table:
            etree.SubElement(node, _q("ssc", "MapEntry"), source=_text(source), target=_text(target))


def _write_mapping(parent, mapping: ParameterMapping):
    if parent is None:
        node = etree.Element(_q("ssm", "ParameterMapping"), nsmap={"ssm": NS["ssm"], "ssc": NS["ssc"]}, version="1.0")
    else:
        node = etree.SubElement(parent, _q("ssm", "ParameterMapping"), version="1.0")
    for entry in mapping.entries:
        attrs = {"source": entry.source, "target": entry.target}
        if entry.suppress_unit_conversion:
            attrs["suppressUnitConversion"] = "true"
        e = etree.SubElement(node, _q("ssm", "MappingEntry"), attrs)
        _write_transformation(e, entry.transformation)
    return node


def write_ssm(mapping: ParameterMapping, path: str | os.PathLike) -> Path:
    """Write a parameter mapping as an ``.ssm`` file."""
    return _write(_write_mapping(None, mapping), path)


def _write_connectors(parent, connectors) -> None:
    if not connectors:
        return
    node = etree.SubElement(parent, _q("ssd", "Connectors"))
    for k in connectors:
        connector = etree.SubElement(node, _q("ssd", "Connector"), name=k.name, kind=k.kind)
        if k.type is None:   # declared without a type, written without one
            continue
        attrs = {"unit": k.unit} if k.unit and k.type == "Real" else {}
        if k.type == "Enumeration":
            attrs = {"name": k.enumeration or ""}
        etree.SubElement(connector, _q("ssc", k.type), attrs)


def _write_bindings(parent, bindings: tuple[ParameterBinding, ...]) -> None:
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
        if b.mapping is not None:
            mapping = etree.SubElement(binding, _q("ssd", "ParameterMapping"),
                                       {"source": b.mapping_source} if b.mapping_source else {})
            if not b.mapping_source:
                _write_mapping(mapping, b.mapping)


def _write_system(parent, system: System, step: float | None) -> None:
    node = etree.SubElement(parent, _q("ssd", "System"), name=system.name)
    if system.description:
        node.set("description", system.description)
    _write_connectors(node, system.connectors)
    _write_bindings(node, system.bindings)
    if system.elements:
        elements = etree.SubElement(node, _q("ssd", "Elements"))
        for element in system.elements:
            if isinstance(element, System):
                _write_system(elements, element, None)
                continue
            comp = etree.SubElement(elements, _q("ssd", "Component"), name=element.name, type=FMU_TYPE,
                                    source=element.source)
            _write_connectors(comp, element.connectors)
            _write_bindings(comp, element.bindings)
    if system.connections:
        connections = etree.SubElement(node, _q("ssd", "Connections"))
        for k in system.connections:
            attrs = {}
            if k.start_element:
                attrs["startElement"] = k.start_element
            attrs["startConnector"] = k.start_connector
            if k.end_element:
                attrs["endElement"] = k.end_element
            attrs["endConnector"] = k.end_connector
            if k.suppress_unit_conversion:
                attrs["suppressUnitConversion"] = "true"
            connection = etree.SubElement(connections, _q("ssd", "Connection"), attrs)
            _write_transformation(connection, k.transformation)
    if step is not None:  # OMSimulator reads the step from its own annotation of the root system
        annotations = etree.SubElement(node, _q("ssd", "Annotations"))
        annotation = etree.SubElement(annotations, _q("ssc", "Annotation"), type=OMS_ANNOTATION)
        oms = etree.SubElement(annotation, _q("oms", "Annotations"))
        information = etree.SubElement(oms, _q("oms", "SimulationInformation"))
        etree.SubElement(information, _q("oms", "FixedStepMaster"), description="oms-ma", stepSize=repr(step),
                         absoluteTolerance="0.0001", relativeTolerance="0.0001")


def write_ssd(structure: SystemStructure, path: str | os.PathLike) -> Path:
    """Write a system structure as an ``.ssd`` file (bound ``.ssv`` and ``.ssm`` files are written separately)."""
    root = etree.Element(_q("ssd", "SystemStructureDescription"),
                         nsmap={k: NS[k] for k in ("ssd", "ssc", "ssv", "ssm", "osp", "oms")}, version="1.0",
                         name=structure.name)
    d = structure.default_experiment
    _write_system(root, structure.system, d.step_size)
    if structure.enumerations:
        node = etree.SubElement(root, _q("ssd", "Enumerations"))
        for e in structure.enumerations:
            enumeration = etree.SubElement(node, _q("ssc", "Enumeration"), name=e.name)
            for name, value in e.items:
                etree.SubElement(enumeration, _q("ssc", "Item"), name=name, value=str(value))
    _write_units(root, "ssd", structure.units)
    attrs = {}
    if d.start_time is not None:
        attrs["startTime"] = repr(d.start_time)
    if d.stop_time is not None:
        attrs["stopTime"] = repr(d.stop_time)
    if attrs or d.step_size is not None:
        experiment = etree.SubElement(root, _q("ssd", "DefaultExperiment"), attrs)
        if d.step_size is not None:  # libcosim reads the step from the OSP annotation of the experiment
            annotations = etree.SubElement(experiment, _q("ssd", "Annotations"))
            annotation = etree.SubElement(annotations, _q("ssc", "Annotation"), type=OSP_ANNOTATION)
            algorithm = etree.SubElement(annotation, _q("osp", "Algorithm"))
            etree.SubElement(algorithm, _q("osp", "FixedStepAlgorithm"), baseStepSize=repr(d.step_size))
    return _write(root, path)


def pack_ssp(ssd: str | os.PathLike, target: str | os.PathLike) -> Path:
    """Pack an SSD with the FMUs, parameter sets and mappings it references into an ``.ssp`` archive.

    In the archive the SSD is ``SystemStructure.ssd`` and every referenced file lies under
    ``resources/``, with the references rewritten to match.
    """
    structure = read_ssd(ssd)
    files: dict[str, Path] = {}

    def relocate(uri: str, base: Path | None = None) -> str:
        """The URI of a referenced file in the archive, where it is the member ``resources/<its name>``."""
        source = structure.resolve(uri, base)
        arcname = f"resources/{source.name}"
        if files.setdefault(arcname, source) != source:
            raise OrchestratorError(f"{ssd}: two different files are both named '{source.name}'")
        return "resources/" + _escaped(source.name)

    def bindings(bs, base):
        return tuple(replace(b, source=relocate(b.source, base) if b.source else None,
                             mapping_source=relocate(b.mapping_source, base) if b.mapping_source else None) for b in bs)

    def system(s: System) -> System:
        elements = tuple(system(e) if isinstance(e, System) else
                         replace(e, source=relocate(e.source, e.base), bindings=bindings(e.bindings, e.base))
                         for e in s.elements)
        return replace(s, elements=elements, bindings=bindings(s.bindings, s.base))

    packed = replace(structure, system=system(structure.system), path=None)
    target = Path(target)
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


def _escaped(name: str) -> str:
    """A file name as the last segment of a URI reference that names it: '%', '#' and '?' escaped, which would
    make a URI name another file; the rest kept as it is, since OMSimulator takes a component's source as a path
    and does not decode it (libcosim and this reader decode what is escaped)."""
    return name.replace("%", "%25").replace("#", "%23").replace("?", "%3F")


def write_flat_ssd(structure: SystemStructure, path: str | os.PathLike, strict: bool = False,
                   notes: list[str] | None = None) -> Path:
    """Write ``structure`` flattened: its FMUs (named by their qualified names) in one system, connected
    FMU to FMU with the conversions of the way folded into a LinearTransformation, and every start value
    (bindings of every level, system parameters) in one inline binding per component, in the FMUs' units.

    What the flattening leaves out as SSP lets it (a binding's name that matches nothing, a unit without a
    definition) is appended to ``notes``; with ``strict`` it is an error instead."""
    from .instance import FmuModel
    from .structure import flatten

    models = []

    def load(p):
        model = FmuModel(p, structure.display(p))
        models.append(model)
        return model

    target = Path(path).resolve()
    try:
        flat = flatten(structure, load, strict)
        if notes is not None:
            notes.extend(flat.notes)
        values = flat.start_values()
        used: dict[str, dict[str, tuple[str, str]]] = {c: {} for c in flat.components}
        for r in flat.routes:
            src_var = flat.components[r.src].model.variables[r.src_variable]
            dst_var = flat.components[r.dst].model.variables[r.dst_variable]
            used[r.src][r.src_variable] = ("output", _ssp_type(src_var))
            used[r.dst][r.dst_variable] = ("input", _ssp_type(dst_var))
        elements = []
        for name, c in flat.components.items():
            variables = c.model.variables
            parameters = tuple(Parameter(v, _ssp_type(variables[v]), value) for v, value in values[name].items())
            connectors = tuple(Connector(v, kind, kind_type) for v, (kind, kind_type) in used[name].items())
            source = Path(os.path.relpath(c.model.path, target.parent)).as_posix()
            elements.append(Component(name, urllib.parse.quote(source), connectors,
                                      (ParameterBinding(ParameterSet(name, parameters)),) if parameters else ()))
        connections = tuple(Connection(r.src, r.src_variable, r.dst, r.dst_variable,
                                       None if r.affine.is_identity else LinearTransformation(r.affine.factor,
                                                                                              r.affine.offset),
                                       suppress_unit_conversion=not r.affine.is_identity)
                            for r in flat.routes)
        root = System(structure.system.name, tuple(elements), (), connections, (), structure.system.description)
        return write_ssd(SystemStructure(structure.name, root, structure.default_experiment), target)
    finally:
        for model in models:
            model.close()


def _ssp_type(variable) -> str:
    from .structure import fmu_type

    kind = fmu_type(variable)
    return "Integer" if kind == "Enumeration" else kind
