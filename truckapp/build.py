"""Build the project's FMUs with pythonfmu (FMI 2.0) or pythonfmu3 (FMI 3.0), each bundling the core and the glue.

Every FMU bundles what runs inside it and nothing else: the core package
``truckassist/`` (numpy only) and the glue ``fmus/truckfmu.py``. The linux64 binary of an
FMI 2.0 FMU is then the project's host shim (``fmus/host/``, compiled with the system C
compiler) in front of pythonfmu's, so that hosts without Python can load it and calls in a
wrong FMI state get an error status. An FMI 3.0 FMU keeps pythonfmu3's binary as it is: it
runs in hosts that are Python programs (fmpy, this project), which provide the Python it
needs. Its script is the FMI 2.0 one on ``CoreModelSlave3``, written at build time as
``<folder>_fmu3.py`` (a module name of its own).

``build_fmus()`` writes ``build/fmus/<Model>.fmu`` (``build/fmus3/`` for FMI 3.0) for every component of the registry
(:data:`truckapp.components.COMPONENTS`) whose sources changed since its last build (the
digest of its sources is stored in the FMU's ``resources/fingerprint.txt``). The builds
run in a child process: pythonfmu imports each script to write its model description,
and those modules must not stay behind in the caller's ``sys.modules``.

Run as ``python -m truckapp.build [--out DIR] [--force] [MODEL ...]``.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from .components import COMPONENTS, component

ROOT = Path(__file__).resolve().parent.parent
FMU_SOURCES = ROOT / "fmus"
CORE = ROOT / "truckassist"
GLUE = FMU_SOURCES / "truckfmu.py"
HOST_SHIM = FMU_SOURCES / "host" / "fmu_host_shim.c"
HOST_GUARD = FMU_SOURCES / "host" / "fmu_host_guard.c"
DEFAULT_OUT = ROOT / "build" / "fmus"
DEFAULT_OUT3 = ROOT / "build" / "fmus3"

# model name (the FMU's file and modelIdentifier) -> folder under fmus/
FMUS = {c.name: c.folder for c in COMPONENTS}

BUILD_OPTIONS = {
    2: dict(needsExecutionTool=False, canHandleVariableCommunicationStepSize=True, canGetAndSetFMUstate=True,
            canSerializeFMUstate=True),
    3: dict(needsExecutionTool=False, canHandleVariableCommunicationStepSize=True, canGetAndSetFMUState=True,
            canSerializeFMUState=True),
}


def folder_of(model: str) -> Path:
    """The source folder of a model's FMU: ``fmus/<folder>/``."""
    return FMU_SOURCES / component(model).folder


def script_of(model: str) -> Path:
    """The pythonfmu script of a model: ``fmus/<folder>/<folder>_fmu.py``."""
    return folder_of(model) / component(model).script_name


def _digest(paths) -> str:
    h = hashlib.sha256()
    for p in paths:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def digested_files(model: str) -> list[Path]:
    """Every file whose content goes into one FMU or into the way it is built: its script, the glue,
    the core, the host shim and this module. Nothing else of the application (an FMU is rebuilt
    only when one of these changes)."""
    return [script_of(model), GLUE, HOST_SHIM, HOST_GUARD, Path(__file__).resolve(), *sorted(CORE.glob("*.py"))]


def source_digest(model: str, fmi: int = 2) -> str:
    """Digest of everything that goes into one FMU, and of the way it is built."""
    if fmi == 3:
        import pythonfmu3

        return _digest(digested_files(model)) + f" pythonfmu3={pythonfmu3.__version__}"
    import pythonfmu

    return _digest(digested_files(model)) + f" pythonfmu={pythonfmu.__version__}"


def fingerprint_text(model: str, fmi: int = 2) -> str:
    """What ``resources/fingerprint.txt`` of a fresh build of ``model`` holds."""
    sys.path.insert(0, str(FMU_SOURCES))
    try:
        import truckfmu
    finally:
        sys.path.remove(str(FMU_SOURCES))
    return truckfmu._core_fingerprint() + f"build={source_digest(model, fmi)}\n"


def built_fingerprint(fmu: Path) -> str | None:
    """The fingerprint stored in a built FMU, or None if there is none."""
    try:
        with zipfile.ZipFile(fmu) as z:
            return z.read("resources/fingerprint.txt").decode()
    except (OSError, KeyError, zipfile.BadZipFile):
        return None


def is_current(model: str, out_dir: Path = DEFAULT_OUT, fmi: int = 2) -> bool:
    fmu = Path(out_dir) / f"{model}.fmu"
    stored = built_fingerprint(fmu)
    return stored is not None and stored.endswith(f"build={source_digest(model, fmi)}\n")


def build_fmus(models=None, out_dir: Path | None = None, force: bool = False, fmi: int = 2) -> dict[str, Path]:
    """Build the FMUs (FMI ``fmi``: 2 or 3) whose sources changed (all with ``force``); returns model -> .fmu path.

    Raises
    ------
    RuntimeError
        With pythonfmu's message when a build fails.
    """
    models = list(FMUS) if models is None else list(models)
    unknown = [m for m in models if m not in FMUS]
    if unknown:
        raise ValueError(f"unknown FMU(s) {', '.join(unknown)}; the project builds {', '.join(FMUS)}")
    if fmi not in BUILD_OPTIONS:
        raise ValueError(f"FMI {fmi}: the project builds FMI 2.0 and 3.0 FMUs (2 or 3)")
    out_dir = Path(out_dir) if out_dir is not None else (DEFAULT_OUT3 if fmi == 3 else DEFAULT_OUT)
    stale = [m for m in models if force or not is_current(m, out_dir, fmi)]
    if stale:
        out_dir.mkdir(parents=True, exist_ok=True)
        run = subprocess.run([sys.executable, "-m", "truckapp.build", "--child", "--fmi", str(fmi), "--out",
                              str(out_dir), *stale], cwd=ROOT, capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError(f"building {', '.join(stale)} failed:\n{run.stderr.strip() or run.stdout.strip()}")
    return {m: out_dir / f"{m}.fmu" for m in models}


def python_host_text() -> str:
    """``resources/python_host.txt``: the Python a host without one should load for the FMU."""
    import sysconfig

    import numpy

    library = Path(sysconfig.get_config_var("LIBDIR") or "") / (sysconfig.get_config_var("INSTSONAME") or "")
    packages = Path(numpy.__file__).resolve().parent.parent
    return f"libpython={library}\nhome={sys.base_prefix}\npath={packages}\n"


def compile_host_library(source: Path, target: Path) -> Path:
    """Compile one of fmus/host/*.c into a shared library with the system C compiler."""
    compiler = os.environ.get("CC", "cc")
    run = subprocess.run([compiler, "-shared", "-fPIC", "-O2", "-Wall", "-o", str(target), str(source), "-ldl"],
                         capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(f"compiling {source} with {compiler} failed:\n{run.stderr.strip()}")
    return target


def _put_host_shim(fmu: Path, model: str, shim: Path, guard: Path) -> None:
    """Put the shim in front of pythonfmu's linux64 binary, with its guard and the Python to load."""
    real = f"binaries/linux64/{model}.so"
    entries = []
    with zipfile.ZipFile(fmu) as z:
        for info in z.infolist():
            entries.append((info, z.read(info)))
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        for info, data in entries:
            name = f"binaries/linux64/{model}_pythonfmu.so" if info.filename == real else info.filename
            z.writestr(name, data)
        z.write(shim, real)
        z.write(guard, f"binaries/linux64/{model}_guard.so")
        z.writestr("resources/python_host.txt", python_host_text())


def _build_in_this_process(model: str, out_dir: Path, shim: Path, guard: Path) -> Path:
    from pythonfmu.builder import FmuBuilder

    with tempfile.TemporaryDirectory(prefix="fingerprint_") as tmp:
        fingerprint = Path(tmp) / "fingerprint.txt"
        fingerprint.write_text(fingerprint_text(model))
        fmu = FmuBuilder.build_FMU(script_of(model), dest=out_dir / f"{model}.fmu",
                                   project_files=[CORE, GLUE, fingerprint], **BUILD_OPTIONS[2])
    _put_host_shim(Path(fmu), model, shim, guard)
    return fmu


def _build3_in_this_process(model: str, out_dir: Path) -> Path:
    from pythonfmu3.builder import FmuBuilder

    script = script_of(model)
    with tempfile.TemporaryDirectory(prefix="fmi3_") as tmp:
        fingerprint = Path(tmp) / "fingerprint.txt"
        fingerprint.write_text(fingerprint_text(model, 3))
        script3 = Path(tmp) / f"{script.stem}3.py"
        # pythonfmu3 (its builder, and its binary when the FMU loads) finds the slave class by the text
        # "class Name(...Fmi3Slave...):" in the script, so the glue's class goes by that name here
        text = script.read_text().replace(" FMU:", " FMU (FMI 3.0):", 1)
        text = text.replace("from truckfmu import CoreModelSlave", "from truckfmu import CoreModelSlave3 as Fmi3Slave")
        script3.write_text(text.replace("(CoreModelSlave)", "(Fmi3Slave)"))
        sys.path.insert(0, str(FMU_SOURCES))   # the builder imports the script, which imports the glue
        try:
            return FmuBuilder.build_FMU(script3, dest=out_dir, project_files=[CORE, GLUE, fingerprint],
                                        **BUILD_OPTIONS[3])
        finally:
            sys.path.remove(str(FMU_SOURCES))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m truckapp.build", description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="*", help=f"models to build (default all: {', '.join(FMUS)})")
    parser.add_argument("--out", help="output folder (default build/fmus, build/fmus3 for FMI 3.0)")
    parser.add_argument("--force", action="store_true", help="rebuild even if up to date")
    parser.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child and args.fmi == 3:
        for model in args.models:
            _build3_in_this_process(model, Path(args.out))
        return 0
    if args.child:
        with tempfile.TemporaryDirectory(prefix="shim_") as tmp:
            shim = compile_host_library(HOST_SHIM, Path(tmp) / "fmu_host_shim.so")
            guard = compile_host_library(HOST_GUARD, Path(tmp) / "fmu_host_guard.so")
            for model in args.models:
                _build_in_this_process(model, Path(args.out), shim, guard)
        return 0
    for model, path in build_fmus(args.models or None, Path(args.out) if args.out else None, args.force,
                                  args.fmi).items():
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
