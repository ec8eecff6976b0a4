"""SSD files written out in full in the tests, as a tool would write them: the document's head and tail and
its elements as text."""
import textwrap
from pathlib import Path

from lxml import etree

from orchestrator import ssp

__all__ = ["HEAD", "TAIL", "ssd", "component", "connectors", "connection", "values", "EXPERIMENT", "schema_problems"]

HEAD = ('<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
        'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" version="{version}" name="{name}">\n')
TAIL = '</ssd:SystemStructureDescription>\n'


def ssd(folder: Path, body: str, name: str = "t", version: str = "1.0", file: str = "system.ssd") -> Path:
    path = folder / file
    path.write_text(HEAD.format(name=name, version=version) + textwrap.dedent(body) + TAIL)
    return path


def component(name, fmu, connectors="", bindings=""):
    return f'<ssd:Component name="{name}" source="{fmu}.fmu">{connectors}{bindings}</ssd:Component>'


def connectors(*items):
    """(name, kind, type, attributes of the type's element) each; a type of None declares none."""
    return "<ssd:Connectors>" + "".join(f'<ssd:Connector name="{n}" kind="{k}">' + (f"<ssc:{t}{attrs}/>" if t else "")
                                        + "</ssd:Connector>" for n, k, t, attrs in items) + "</ssd:Connectors>"


def connection(start, end, inner=""):
    def ends(x, side):
        element, _, connector = x.rpartition(".")
        return (f'{side}Element="{element}" ' if element else "") + f'{side}Connector="{connector}"'
    return f"<ssd:Connection {ends(start, 'start')} {ends(end, 'end')}>{inner}</ssd:Connection>"


def values(*params, units="", version="1.0"):
    """An inline parameter set of ``params`` (name, type, value, further attributes) of SSP ``version``."""
    items = "".join(f'<ssv:Parameter name="{n}"><ssv:{t} value="{v}"{a}/></ssv:Parameter>' for n, t, v, a in params)
    return (f'<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="{version}" '
            f'name="p"><ssv:Parameters>{items}</ssv:Parameters>{units}</ssv:ParameterSet></ssd:ParameterValues>'
            f'</ssd:ParameterBinding></ssd:ParameterBindings>')


EXPERIMENT = '<ssd:DefaultExperiment startTime="0" stopTime="1"/>'


def schema_problems(path: Path) -> list[str]:
    """What the SSP 1.0 schemas find wrong with a written SSD, its inline parameter sets and mappings included
    (the SSD's schema takes those as any element)."""
    document = etree.parse(str(path))
    problems = [] if ssp._schema("SystemStructureDescription.xsd").validate(document) else \
        [str(e) for e in ssp._schema("SystemStructureDescription.xsd").error_log]
    for tag, schema in (("ssv:ParameterSet", "SystemStructureParameterValues.xsd"),
                        ("ssm:ParameterMapping", "SystemStructureParameterMapping.xsd")):
        for inline in document.getroot().iterfind(f".//{tag}", ssp.NS):
            if not ssp._schema(schema).validate(etree.ElementTree(inline)):
                problems += [str(e) for e in ssp._schema(schema).error_log]
    return problems
