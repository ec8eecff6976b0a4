"""FMI 2.0 co-simulation compliance checks for any FMU, returning their problems.

:func:`check_fmu` runs, for one FMU file,

- package: a zip with no absolute, ``..`` or backslash paths, ``modelDescription.xml``
  at the root, the binary of every platform folder it has;
- model description: valid against the FMI 2.0 schema, no problem from
  ``fmpy.validation.validate_fmu``, a DefaultExperiment, a unit on every Real;
- API: the whole life cycle, a second run after fmi2Reset equal to the first, two
  instances that keep separate state, load, free and load again, and calls in a
  wrong state answered with an error status;
- state: get/set FMU state continues bit-identically, and so does a serialized state
  restored into a fresh instance;
- numerics: a rerun is bit-identical, and the result passes the FMI cross-check
  criterion against ``<Model>_ref.csv`` (with ``<Model>_in.csv`` and
  ``<Model>_ref.opt``) when a reference folder is given.

The checks that load the FMU run in a child process, so an FMU that crashes is
reported as a problem instead of ending the checker. Each problem is one line.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path, PurePosixPath

import numpy as np

__all__ = ["check_fmu", "check_package", "check_model_description"]

_MARK = "@@compliance "  # prefix of the child's report lines
_PLATFORM_EXTENSIONS = {"linux64": ".so", "linux32": ".so", "win64": ".dll", "win32": ".dll",
                        "darwin64": ".dylib", "darwin32": ".dylib", "aarch64-darwin": ".dylib"}


def check_package(path: Path) -> list[str]:
    """Problems of the FMU's zip archive itself."""
    try:
        archive = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as e:
        return [f"not a zip archive ({e})"]
    problems = []
    with archive:
        names = archive.namelist()
        for name in names:
            if name.startswith("/") or "\\" in name or ".." in PurePosixPath(name).parts or ":" in name.split("/")[0]:
                problems.append(f"unsafe path in the archive: '{name}'")
        if "modelDescription.xml" not in names:
            problems.append("no modelDescription.xml at the root of the archive")
            return problems
        try:
            import fmpy

            identifier = fmpy.read_model_description(str(path), validate=False).coSimulation.modelIdentifier
        except Exception as e:
            return problems + [f"model description cannot be read ({e})"]
        platforms = {n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[1]}
        for platform in sorted(platforms):
            extension = _PLATFORM_EXTENSIONS.get(platform)
            if extension and f"binaries/{platform}/{identifier}{extension}" not in names:
                problems.append(f"binaries/{platform}/ has no {identifier}{extension}")
        if not platforms:
            problems.append("no binaries/ folder")
    return problems


def check_model_description(path: Path) -> list[str]:
    """Problems of the model description: schema, fmpy's validation, experiment, units."""
    import fmpy
    from fmpy.validation import validate_fmu
    from lxml import etree

    problems = []
    schema_file = Path(fmpy.__file__).parent / "schema" / "fmi2" / "fmi2ModelDescription.xsd"
    with zipfile.ZipFile(path) as z:
        document = etree.fromstring(z.read("modelDescription.xml"))
    schema = etree.XMLSchema(etree.parse(str(schema_file)))
    if not schema.validate(document):
        for error in list(schema.error_log)[:5]:
            problems.append(f"modelDescription.xml, line {error.line}: not valid FMI 2.0 ({error.message})")
    problems += [f"validate_fmu: {p}" for p in validate_fmu(str(path))]
    md = fmpy.read_model_description(str(path), validate=False)
    if md.coSimulation is None:
        problems.append("not a co-simulation FMU")
    experiment = md.defaultExperiment
    if experiment is None or experiment.stopTime is None or experiment.stepSize is None:
        problems.append("no DefaultExperiment with stopTime and stepSize")
    for v in md.modelVariables:
        if v.type == "Real" and not (v.unit or (v.declaredType is not None and v.declaredType.unit)):
            problems.append(f"variable '{v.name}' is a Real without a unit")
    return problems


# -- the checks that load the FMU, run in a child process --------------------------------

CHECK_STEP = 0.01  # s: the step of the API checks when the FMU's default experiment gives none


def check_step(md) -> float:
    """The communication step of the API checks: the FMU's default experiment's, else :data:`CHECK_STEP`."""
    from .experiment import Times, fmu_times, resolve_experiment

    step = resolve_experiment(Times(), Times(), {md.modelName: fmu_times(md)}, md.modelName).step
    return step if step is not None else CHECK_STEP

class _Slave:
    """A minimal fmpy-driven instance for the checks."""

    def __init__(self, path: Path, name: str, unzip_dir: str):
        import fmpy
        from fmpy.fmi2 import FMU2Slave

        self.md = fmpy.read_model_description(str(path), validate=False)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzip_dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.outputs = [v.valueReference for v in self.md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.inputs = [v.valueReference for v in self.md.modelVariables if v.causality == "input" and v.type == "Real"]
        self.step = check_step(self.md)
        self.k = 0

    def start(self):
        self.fmu.instantiate()
        self.initialize()

    def initialize(self):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.k = 0

    def run(self, steps: int) -> np.ndarray:
        rows = []
        for _ in range(steps):
            t, t_next = self.k * self.step, (self.k + 1) * self.step
            if self.inputs:  # smooth, deterministic inputs
                self.fmu.setReal(self.inputs, [0.1 * np.sin(0.7 * t + i) for i in range(len(self.inputs))])
            self.fmu.doStep(t, t_next - t)
            self.k += 1
            rows.append(self.fmu.getReal(self.outputs) if self.outputs else [])
        return np.array(rows, dtype=float)


def _differs(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape != b.shape or not np.array_equal(a, b, equal_nan=True)


def _api_checks(path: Path, unzip_dir: str, report, step_note) -> None:
    from fmpy.fmi1 import FMICallException

    steps = 50
    step_note("life cycle")
    a = _Slave(path, "a", unzip_dir)
    a.start()
    first = a.run(steps)
    step_note("rerun")
    a.fmu.terminate()
    a.fmu.freeInstance()
    again = _Slave(path, "a", unzip_dir)
    again.start()
    if _differs(first, again.run(steps)):
        report("a rerun in a fresh instance differs from the first run")

    step_note("reset")
    again.fmu.reset()
    again.initialize()
    if _differs(first, again.run(steps)):
        report("the run after fmi2Reset differs from the first run")

    step_note("two instances")
    b = _Slave(path, "b", unzip_dir)
    b.start()
    b.run(17)  # b is ahead; a fresh third instance must not notice
    c = _Slave(path, "c", unzip_dir)
    c.start()
    if _differs(first, c.run(steps)):
        report("two instances in one process do not keep separate state")

    step_note("get/set state")
    if a.md.coSimulation.canGetAndSetFMUstate:
        c.fmu.reset()
        c.initialize()
        c.run(20)
        state, k = c.fmu.getFMUstate(), c.k
        ahead = c.run(30)
        c.fmu.setFMUstate(state)
        c.k = k
        if _differs(ahead, c.run(30)):
            report("after fmi2SetFMUstate the run does not continue bit-identically")
        if a.md.coSimulation.canSerializeFMUstate:
            step_note("serialized state")
            blob = c.fmu.serializeFMUstate(state)
            d = _Slave(path, "d", unzip_dir)
            d.start()
            restored = d.fmu.deSerializeFMUstate(blob)
            d.fmu.setFMUstate(restored)
            d.k = k
            if _differs(ahead, d.run(30)):
                report("a serialized state restored in a fresh instance does not continue bit-identically")
            d.fmu.freeFMUstate(restored)
            d.fmu.terminate()
            d.fmu.freeInstance()
        c.fmu.freeFMUstate(state)

    step_note("wrong state")
    e = _Slave(path, "e", unzip_dir)
    e.fmu.instantiate()
    for call, args in (("doStep", (0.0, e.step)), ("exitInitializationMode", ())):
        try:
            getattr(e.fmu, call)(*args)
            report(f"fmi2{call[0].upper()}{call[1:]} before initialization returned OK, not an error")
        except FMICallException as ex:
            if ex.status < 3:
                report(f"fmi2{call[0].upper()}{call[1:]} before initialization returned status {ex.status}, not an error")
    step_note("load, free and load again")
    for slave in (again, b, c, e):
        try:
            slave.fmu.terminate()
        except FMICallException:
            pass
        slave.fmu.freeInstance()
    f = _Slave(path, "f", unzip_dir)
    f.start()
    if _differs(first, f.run(steps)):
        report("after load, free and load again the run differs")
    f.fmu.terminate()
    f.fmu.freeInstance()


def _reference_check(path: Path, reference_dir: Path, report, step_note) -> None:
    import fmpy

    from .crosscheck import compare_to_reference
    from .results import read_csv, read_options

    md = fmpy.read_model_description(str(path), validate=False)
    name = md.modelName
    ref_csv, in_csv, opt = (reference_dir / f"{name}_ref.csv", reference_dir / f"{name}_in.csv",
                            reference_dir / f"{name}_ref.opt")
    if not ref_csv.is_file():
        report(f"no reference result {ref_csv}")
        return
    options = read_options(opt) if opt.is_file() else {}
    reference = read_csv(ref_csv)
    stop = options.get("StopTime", float(reference["time"][-1]))
    step = options.get("StepSize", float(np.median(np.diff(reference["time"]))))
    inputs = read_csv(in_csv) if in_csv.is_file() else None
    step_note("reference result")
    runs = [fmpy.simulate_fmu(str(path), start_time=options.get("StartTime", 0.0), stop_time=stop, step_size=step,
                              output_interval=step, input=inputs) for _ in range(2)]
    if any(_differs(runs[0][n].astype(float), runs[1][n].astype(float)) for n in runs[0].dtype.names):
        report("two runs of the reference experiment are not bit-identical")
    for problem in compare_to_reference(runs[0], reference):
        report(f"against {ref_csv.name}: {problem}")


def _child(path: str, reference_dir: str | None) -> int:
    """Run the loading checks and print each problem as a JSON line."""
    import fmpy

    def report(problem):
        print(_MARK + json.dumps(problem), flush=True)

    def step_note(what):
        print(_MARK + json.dumps({"step": what}), flush=True)

    unzip_dir = fmpy.extract(path)
    try:
        _api_checks(Path(path), unzip_dir, report, step_note)
        if reference_dir:
            _reference_check(Path(path), Path(reference_dir), report, step_note)
    except Exception as e:  # an FMI call failing where it must not is a finding, not a crash of the checker
        report(f"{type(e).__name__}: {e}")
    finally:
        shutil.rmtree(unzip_dir, ignore_errors=True)
    return 0


def check_fmu(path: str | Path, reference_dir: str | Path | None = None) -> list[str]:
    """Every problem of one FMU; an empty list when it passes all checks."""
    path = Path(path)
    if not path.is_file():
        return [f"{path}: no such file"]
    problems = check_package(path)
    if any(p.startswith(("not a zip", "no modelDescription", "model description cannot")) for p in problems):
        return problems
    problems += check_model_description(path)
    child = subprocess.run([sys.executable, "-m", "orchestrator.compliance", str(path),
                            str(reference_dir) if reference_dir else ""], capture_output=True, text=True)
    last_step = "start"
    for line in child.stdout.splitlines():
        if not line.startswith(_MARK):
            continue  # what the FMU or fmpy printed
        item = json.loads(line[len(_MARK):])
        if isinstance(item, dict):
            last_step = item["step"]
        else:
            problems.append(item)
    if child.returncode != 0:
        problems.append(f"the FMU ended the checking process (exit status {child.returncode}) during: {last_step}")
    return problems


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 and sys.argv[2] else None))
