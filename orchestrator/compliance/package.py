"""The checks that read the FMU without running it: its archive and its model description."""
from __future__ import annotations

import zipfile
from pathlib import Path, PurePosixPath

from .findings import Finding, cite, error, info, warning

__all__ = ["check_package", "check_model_description", "runnable_binary", "FATAL_PACKAGE"]

# FMI 2.0 platform folder -> library extension; FMI 3.0 uses platform tuples <arch>-<os>
_FMI2_PLATFORMS = {"linux64": ".so", "linux32": ".so", "win64": ".dll", "win32": ".dll",
                   "darwin64": ".dylib", "darwin32": ".dylib"}
_FMI3_SYSTEMS = {"linux": ".so", "windows": ".dll", "darwin": ".dylib"}
THIS_PLATFORM = {"2": "linux64", "3": "x86_64-linux"}   # where the checks that run the FMU can run it

# the libraries of platforms whose file systems ignore case by default: a library named in another case loads there
_CASE_BLIND = {".dll": "Windows", ".dylib": "macOS by default"}

FATAL_PACKAGE = "not an FMU archive"   # the start of a finding after which nothing else can be checked


def _library_extension(platform: str, version: str) -> str | None:
    if version.startswith("3"):
        return _FMI3_SYSTEMS.get(platform.split("-", 1)[-1]) if "-" in platform else None
    return _FMI2_PLATFORMS.get(platform)


def check_package(path: Path) -> tuple[list[Finding], object | None]:
    """Findings about the archive, and its model description (fmpy's object) when it can be read."""
    import fmpy

    try:
        archive = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as e:
        return [error(f"{FATAL_PACKAGE}: not a zip archive ({e})", "FMI 2.0, 2.3; FMI 3.0, 2.5")], None
    findings = []
    with archive:
        names = archive.namelist()
        if "modelDescription.xml" not in names:
            return [error(f"{FATAL_PACKAGE}: no modelDescription.xml at the root of the archive",
                          "FMI 2.0, 2.3; FMI 3.0, 2.5.1")], None
        try:
            md = fmpy.read_model_description(str(path), validate=False)
        except Exception as e:
            return [error(f"{FATAL_PACKAGE}: the model description cannot be read ({e})", "FMI 2.0, 2.2; FMI 3.0, 2.4")], None
        version = md.fmiVersion
        for name in names:
            if name.startswith("/") or "\\" in name or ".." in PurePosixPath(name).parts or ":" in name.split("/")[0]:
                findings.append(error(f"unsafe path in the archive: '{name}' (absolute, with '..' or a backslash)",
                                      cite("distribution", version)))
        identifiers = [i.modelIdentifier for i in (md.coSimulation, md.modelExchange) if i is not None]
        platforms = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2
                            and n.split("/")[1]})
        lowered = {n.lower(): n for n in names}
        for platform in platforms:
            extension = _library_extension(platform, version)
            for identifier in identifiers if extension else ():
                library = f"binaries/{platform}/{identifier}{extension}"
                if library in names:
                    continue
                other = lowered.get(library.lower(), "").split("/")[-1]   # the name in another case
                if other and extension in _CASE_BLIND:
                    findings.append(warning(f"binaries/{platform}/ has {other}, not {identifier}{extension}: it loads "
                                            f"only where file names ignore case ({_CASE_BLIND[extension]})",
                                            cite("binaries", version)))
                else:
                    findings.append(error(f"binaries/{platform}/ has no {identifier}{extension}" +
                                          (f" (it has {other}: file names there tell case apart)" if other else ""),
                                          cite("binaries", version)))
        if not platforms and not any(n.startswith("sources/") for n in names):
            findings.append(error("neither binaries/ nor sources/: the FMU cannot be run anywhere", cite("binaries", version)))
    return findings, md


def runnable_binary(path: Path, md) -> bool:
    """Whether the FMU has a co-simulation binary for this machine (linux64, x86_64-linux)."""
    if md.coSimulation is None:
        return False
    platform = THIS_PLATFORM[md.fmiVersion[0]]
    with zipfile.ZipFile(path) as z:
        return f"binaries/{platform}/{md.coSimulation.modelIdentifier}.so" in z.namelist()


def _schema_findings(path: Path, version: str) -> list[Finding]:
    import fmpy
    from lxml import etree

    folder = "fmi3" if version.startswith("3") else "fmi2"
    schema_file = Path(fmpy.__file__).parent / "schema" / folder / f"{folder}ModelDescription.xsd"
    with zipfile.ZipFile(path) as z:
        document = etree.fromstring(z.read("modelDescription.xml"))
    schema = etree.XMLSchema(etree.parse(str(schema_file)))
    if schema.validate(document):
        return []
    return [error(f"modelDescription.xml, line {e.line}: not valid FMI {version} ({e.message})", cite("description", version))
            for e in list(schema.error_log)[:5]]


def _topic_of(problem: str) -> str:
    """The section a problem of fmpy's validation belongs to."""
    if "ModelStructure" in problem or "InitialUnknowns" in problem or "Outputs" in problem:
        return "structure"
    if "variable" in problem.lower() or "start" in problem:
        return "variables"
    return "description"


def check_model_description(path: Path, md) -> list[Finding]:
    """Findings about the model description: its schema and structure (as fmpy's validation sees
    them: errors), what it recommends (warnings), and what the checks will not do (notes)."""
    from fmpy.validation import validate_fmu

    version = md.fmiVersion
    findings = []
    if not version.startswith(("2.", "3.")):
        return [error(f"FMI {version}: only FMI 2.0 and 3.0 FMUs are checked", "")]
    findings += _schema_findings(path, version)
    if not findings:   # fmpy stops at the first schema problem; past the schema it checks names and structure
        findings += [error(p, cite(_topic_of(p), version)) for p in validate_fmu(str(path))]
    if md.coSimulation is None:
        findings.append(info("not a co-simulation FMU: only the archive and the model description are checked",
                             cite("model description", version)))
    experiment = md.defaultExperiment
    if experiment is None:
        findings.append(warning("no DefaultExperiment: importers must be told start, stop and step",
                                cite("default experiment", version)))
    elif experiment.stepSize is None:
        findings.append(info("the DefaultExperiment gives no stepSize: the checks step at 0.01 s",
                             cite("default experiment", version)))
    real_types = ("Real",) if version.startswith("2") else ("Float64", "Float32")
    unitless = [v.name for v in md.modelVariables if v.type in real_types and v.causality != "independent"
                and not (v.unit or (v.declaredType is not None and getattr(v.declaredType, "unit", None)))]
    if unitless:
        shown = ", ".join(f"'{n}'" for n in unitless[:5]) + (f" and {len(unitless) - 5} more" if len(unitless) > 5 else "")
        findings.append(warning(f"{len(unitless)} real variable(s) without a unit: {shown}", cite("units", version)))
    has_inputs = any(v.causality == "input" for v in md.modelVariables)
    undeclared = [o.variable.name for o in md.outputs if o.dependencies is None] if has_inputs else []
    if undeclared:
        shown = ", ".join(f"'{n}'" for n in undeclared[:5]) + (f" and {len(undeclared) - 5} more" if len(undeclared) > 5 else "")
        findings.append(warning(f"output(s) {shown} declare no dependencies: an importer must take each to depend on "
                                f"every input, which makes false algebraic loops", cite("structure", version)))
    return findings
