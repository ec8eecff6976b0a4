"""Write the variable tables of the FMU READMEs from the core models' fields.

Each ``fmus/<folder>/README.md`` has a hand-written part (what the FMU computes,
with the equations) and a table of its variables between the markers below, which
``python -m truckapp.docs`` writes again from the same dataclass fields the FMU
declares; a test fails while a table is out of date.
"""
from __future__ import annotations

import dataclasses
import math
import sys

from .build import folder_of
from .components import COMPONENTS, component

BEGIN, END = "<!-- variables: written by python -m truckapp.docs -->", "<!-- /variables -->"

__all__ = ["variable_table", "readme_path", "update_readme"]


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


def readme_path(model: str):
    return folder_of(model) / "README.md"


def update_readme(model: str, write: bool = True) -> bool:
    """Put the current table into the README; returns whether it was already current."""
    path = readme_path(model)
    text = path.read_text()
    head, found, rest = text.partition(BEGIN)
    if not found:
        raise ValueError(f"{path}: no '{BEGIN}' marker")
    _, found, tail = rest.partition(END)
    if not found:
        raise ValueError(f"{path}: no '{END}' marker")
    new = f"{head}{BEGIN}\n{variable_table(model)}\n{END}{tail}"
    if write and new != text:
        path.write_text(new)
    return new == text


def main(argv=None) -> int:
    for model in (argv or [c.name for c in COMPONENTS]):
        print(readme_path(model), "current" if update_readme(model) else "written")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
