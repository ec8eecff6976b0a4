"""Write the generated parts of the FMU READMEs: the variable tables and the builds.

Each ``fmus/<folder>/README.md`` has a hand-written part (what the FMU computes,
with the equations), a table of its variables between the markers below, which
``python -m truckapp.docs`` writes again from the same dataclass fields the FMU
declares, and the table of its builds and what each needs of a host (the same for every
FMU, written here once); a test fails while a README is out of date.
"""
from __future__ import annotations

import dataclasses
import math
import sys

from .build import folder_of
from .components import COMPONENTS, component

BEGIN, END = "<!-- variables: written by python -m truckapp.docs -->", "<!-- /variables -->"
BUILDS_BEGIN, BUILDS_END = "<!-- builds: written by python -m truckapp.docs -->", "<!-- /builds -->"

__all__ = ["variable_table", "builds_table", "readme_path", "update_readme"]


def _default(value, unit) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return f'"{value}"'
    if unit == "rad" and value:
        return f"{value:.6g} ({math.degrees(value):.4g} deg)"
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def variable_table(model: str) -> str:
    """The Markdown table of a model's parameters, inputs and outputs."""
    cls = component(model).model
    lines = ["| variable | causality | unit | default | description |", "|---|---|---|---|---|"]
    for causality, fields_of in (("parameter", cls.Parameters), ("input", cls.Inputs), ("output", cls.Outputs)):
        for f in dataclasses.fields(fields_of):
            unit = f.metadata.get("unit") or ""
            default = _default(f.default, unit) if causality != "output" else ""
            depends = cls.feedthrough.get(f.name)
            note = f" (direct feedthrough from {', '.join(depends)})" if depends else ""
            lines.append(f"| `{f.name}` | {causality} | {unit} | {default} | {f.metadata['description']}{note} |")
    return "\n".join(lines)


def builds_table(model: str) -> str:
    """The builds of a model's FMU and what each needs of the host that loads it."""
    return "\n".join([
        "| build | file | what the host needs |",
        "|---|---|---|",
        f"| FMI 2.0, pythonfmu 0.7.0 behind the project's host shim | `build/fmus/{model}.fmu` (`orchestrator build`) | "
        "any FMI 2.0 co-simulation host. A Python host (fmpy, libcosimpy, the orchestrator) needs numpy; a host "
        "without Python gets the libpython and site-packages named in `resources/python_host.txt` (the build's), "
        "or the same Python version from the loader's path |",
        f"| FMI 3.0, pythonfmu3 0.3.4 | `build/fmus3/{model}.fmu` (`orchestrator build --fmi 3`) | a host that is a "
        "Python 3.11 program with numpy (fmpy, the orchestrator): pythonfmu3's binary takes the Python C API from the "
        "host process, and has no shim; it does not check the FMI state of a call (`check --strict` warns of two "
        "calls in a wrong state that it answers with OK) |",
    ])


def readme_path(model: str):
    return folder_of(model) / "README.md"


def _replace(text: str, begin: str, end: str, body: str, path) -> str:
    head, found, rest = text.partition(begin)
    if not found:
        raise ValueError(f"{path}: no '{begin}' marker")
    _, found, tail = rest.partition(end)
    if not found:
        raise ValueError(f"{path}: no '{end}' marker")
    return f"{head}{begin}\n{body}\n{end}{tail}"


def update_readme(model: str, write: bool = True) -> bool:
    """Put the current tables into the README; returns whether it was already current."""
    path = readme_path(model)
    text = path.read_text()
    new = _replace(text, BEGIN, END, variable_table(model), path)
    new = _replace(new, BUILDS_BEGIN, BUILDS_END, builds_table(model), path)
    if write and new != text:
        path.write_text(new)
    return new == text


def main(argv=None) -> int:
    for model in (argv or [c.name for c in COMPONENTS]):
        print(readme_path(model), "current" if update_readme(model) else "written")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
