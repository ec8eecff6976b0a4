"""What a check finds: a :class:`Finding` with a severity and the section of the standard it rests on."""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass

__all__ = ["Finding", "SEVERITIES", "error", "warning", "info", "cite", "exit_status", "as_text", "as_json"]

SEVERITIES = ("error", "warning", "info")
"""error: a "shall" of the standard is violated (or a capability the FMU claims fails); warning: a
recommendation is not met, or behaviour the standard leaves undefined is not robust; info: a check
was skipped, and why."""


@dataclass(frozen=True)
class Finding:
    severity: str
    message: str
    section: str = ""     # "FMI 2.0, 2.1.6": where the standard says what the finding rests on

    def __str__(self) -> str:
        return f"{self.severity}: {self.message}" + (f" [{self.section}]" if self.section else "")


def error(message: str, section: str = "") -> Finding:
    return Finding("error", message, section)


def warning(message: str, section: str = "") -> Finding:
    return Finding("warning", message, section)


def info(message: str, section: str = "") -> Finding:
    return Finding("info", message, section)


# Where each standard says it: (FMI 2.0.4 section, FMI 3.0.2 section). Section numbers of the
# documents published by the Modelica Association (fmi-standard.org).
_SECTIONS = {
    "status": ("2.1.3", "2.2.4"),
    "exports": ("2.1.1", "2.2.2"),
    "instantiate": ("2.1.5", "2.3.1"),
    "initialize": ("2.1.6", "2.3.2"),
    "reset": ("2.1.6", "2.3.1"),
    "values": ("2.1.7", "2.2.7.2"),
    "state": ("2.1.8", "2.2.7.4"),
    "description": ("2.2", "2.4"),
    "model description": ("2.2.1", "2.4.1"),
    "capabilities": ("4.3.1", "2.4.2"),
    "units": ("2.2.2", "2.4.3"),
    "default experiment": ("2.2.5", "2.4.6"),
    "variables": ("2.2.7", "2.4.7"),
    "structure": ("2.2.8", "2.4.8"),
    "distribution": ("2.3", "2.5"),
    "binaries": ("2.3", "2.5.1.4"),
    "do step": ("4.2.2", "4.2.1"),
    "terminate request": ("4.2.3", "4.2.1"),
    "state machine": ("4.2.4", "2.3"),
}


def cite(topic: str, version: str) -> str:
    """The section of FMI ``version`` ("2.0" or "3.0") on ``topic`` (a key of the table above)."""
    fmi2, fmi3 = _SECTIONS[topic]
    return f"FMI {version}, {fmi3 if version.startswith('3') else fmi2}"


def exit_status(findings: list[Finding], strict: bool = False) -> int:
    """1 when there is an error, or with ``strict`` a warning; else 0."""
    severe = ("error", "warning") if strict else ("error",)
    return 1 if any(f.severity in severe for f in findings) else 0


def as_text(fmu: str, findings: list[Finding]) -> list[str]:
    """One line per finding, named by the FMU; ``ok`` when there are none but notes."""
    lines = [f"{fmu}: {f}" for f in findings]
    if not any(f.severity != "info" for f in findings):
        lines.append(f"{fmu}: ok")
    return lines


def as_json(results: dict[str, list[Finding]]) -> str:
    """The findings of every FMU checked, as JSON for other projects' CI."""
    return json.dumps([{"fmu": fmu, "errors": sum(f.severity == "error" for f in findings),
                        "warnings": sum(f.severity == "warning" for f in findings),
                        "findings": [asdict(f) for f in findings]} for fmu, findings in results.items()], indent=2)
