"""FMI compliance checks of co-simulation FMUs, FMI 2.0 and 3.0, as findings with a severity.

:func:`check_fmu` returns a list of :class:`Finding` for one FMU file:

- **package** (:mod:`.package`): a zip with no absolute, ``..`` or backslash paths,
  ``modelDescription.xml`` at the root, the library of every platform folder it has;
- **model description**: valid against the FMI schema of its version, and as fmpy's
  validation sees it (names, structure, start values: errors); a DefaultExperiment, units
  and output dependencies (warnings where missing: the standard leaves them optional);
- **running it** (:mod:`.runtime`, in child processes, so that an FMU that crashes is a
  finding, and the checks after the one it crashed in still run): the life cycle; a second
  run, a run after reset, two instances, get/set and serialized FMU state, variable step
  sizes, load-free-load, each only where the FMU claims the capability (else a note); a
  step the FMU discards because it wants to stop ends the runs there;
- **numerics**: against a reference result (:mod:`.references`), every variable type;
- with ``strict``: calls in a wrong state (undefined behaviour in FMI 2.0 and 3.0), each in
  a child process of its own; an FMU that returns OK or crashes gets a warning.

Errors cite the section of the standard (or the cross-check rules) they rest on. Nothing
here prints; :func:`~.findings.as_text` and :func:`~.findings.as_json` format.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from .findings import SEVERITIES, Finding, as_json, as_text, error, exit_status, info, warning
from .package import FATAL_PACKAGE, THIS_PLATFORM, check_model_description, check_package, runnable_binary
from .references import find_reference
from .runtime import MARK, PROBES

__all__ = ["check_fmu", "Finding", "SEVERITIES", "exit_status", "as_text", "as_json", "check_package"]


def _child(path: Path, *arguments: str) -> tuple[list[Finding], str | None, int]:
    """Run the runtime checks in a child process: (findings, the check it was in when it ended
    without finishing or None, its exit status)."""
    child = subprocess.run([sys.executable, "-m", "orchestrator.compliance.runtime", str(path), *arguments],
                           capture_output=True, text=True)
    findings, step, done = [], None, False
    for line in child.stdout.splitlines():
        if not line.startswith(MARK):
            continue   # what the FMU or fmpy printed
        item = json.loads(line[len(MARK):])
        if "step" in item:
            step = item["step"]
        elif "finding" in item:
            findings.append(Finding(**item["finding"]))
        elif item.get("done"):
            done = True
    return findings, (None if done else step or "start"), child.returncode


def _signal(status: int) -> str:
    import signal

    if status < 0:
        try:
            return f"signal {signal.Signals(-status).name}"
        except ValueError:
            return f"signal {-status}"
    return f"exit status {status}"


def check_fmu(path: str | Path, reference: str | Path | None = None, strict: bool = False,
              tolerance: float | None = None) -> list[Finding]:
    """Every finding about one FMU file.

    Parameters
    ----------
    path : path of the .fmu
    reference : a reference CSV file or a folder holding one (see :mod:`.references`); by
        default the FMU's folder, then the FMU itself
    strict : also call functions in a wrong state (undefined behaviour), each in its own process
    tolerance : compare Reals with the reference within this relative tolerance instead of the
        cross-check band (for references made by the same code as the FMU)
    """
    path = Path(path)
    if not path.is_file():
        return [error(f"{FATAL_PACKAGE}: no such file" if not path.exists() else f"{FATAL_PACKAGE}: a folder, not a file")]
    findings, md = check_package(path)
    if md is None:
        return findings
    findings += check_model_description(path, md)
    version = md.fmiVersion
    if md.coSimulation is None or not version.startswith(("2.", "3.")):
        return findings
    if not runnable_binary(path, md):
        return findings + [info(f"no binaries/{THIS_PLATFORM[version[0]]}/{md.coSimulation.modelIdentifier}.so: the "
                                f"checks that run the FMU need one and are skipped")]
    ref = find_reference(path, md, reference, tolerance)
    if ref is None:
        findings.append(warning("no reference result (<model>_ref.csv or <model>_out.csv beside the FMU, inside it, "
                                "or given): the numerics are not checked"))
    arguments = ["--reference", json.dumps(ref)] if ref else []
    after = None
    while True:
        found, crashed_in, status = _child(path, *arguments, *(["--after", after] if after else []))
        findings += found
        if crashed_in is None:
            break
        findings.append(error(f"the FMU ended the checking process ({_signal(status)}) during: {crashed_in}",
                              f"FMI {version}, {'2.2.4' if version.startswith('3') else '2.1.3'}"))
        if crashed_in == after or crashed_in.startswith("life cycle (again"):
            findings.append(info("the checks after it are not run: the FMU crashes before reaching them"))
            break
        after = crashed_in
        if after == "reference result":
            break
    if strict:
        for probe in PROBES:
            found, crashed_in, status = _child(path, "--probe", probe)
            findings += found
            if crashed_in is not None:
                findings.append(warning(f"{probe}: the FMU crashed ({_signal(status)}); the standard leaves the call "
                                        f"undefined, but an importer that makes the mistake crashes too",
                                        f"FMI {version}, {'2.3' if version.startswith('3') else '4.2.4'}"))
    return findings
