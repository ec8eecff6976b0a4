"""Build the FMI Reference FMUs from a checkout of modelica/Reference-FMUs and check each with the engine.

    python tools/reference_fmus.py SRC [--build DIR] [--fmi 2 3] [--strict]

For each FMI version asked for, the sources in ``SRC`` are configured and built with cmake
(``-DFMI_VERSION=N``, into ``DIR/fmiN``; with GCC 12's stringop-truncation warning, which
Resource's model.c trips, not an error under the project's ``-Werror``), and every co-simulation FMU built is checked with
:func:`orchestrator.compliance.check_fmu` against the ``<Model>_out.csv`` it ships. The script
prints one row per FMU (errors, warnings, notes, and the first error) and exits 1 when an FMU
has an error. The README's table of the Reference FMUs comes from it.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from orchestrator.compliance import check_fmu


def build(src: Path, build_dir: Path, fmi: int) -> list[Path]:
    """Configure and build the Reference FMUs of one FMI version; the .fmu files built."""
    build_dir.mkdir(parents=True, exist_ok=True)
    for command in (["cmake", "-S", str(src), "-B", str(build_dir), f"-DFMI_VERSION={fmi}", "-DCMAKE_BUILD_TYPE=Release",
                     "-DCMAKE_C_FLAGS=-Wno-error=stringop-truncation"],
                    ["cmake", "--build", str(build_dir), "--parallel", "2"]):
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode:
            sys.exit(f"{' '.join(command)} failed:\n{done.stdout[-2000:]}{done.stderr[-2000:]}")
    return sorted((build_dir / "fmus").glob("*.fmu"))


def row(fmu: Path, fmi: int, strict: bool) -> tuple[str, int, int, int, str]:
    findings = check_fmu(fmu, strict=strict)
    count = {s: sum(f.severity == s for f in findings) for s in ("error", "warning", "info")}
    first = next((str(f) for f in findings if f.severity == "error"), "")
    return f"{fmu.stem} (FMI {fmi}.0)", count["error"], count["warning"], count["info"], first


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("src", type=Path, help="a checkout of https://github.com/modelica/Reference-FMUs")
    p.add_argument("--build", type=Path, default=Path("build/reference-fmus"), help="where to build")
    p.add_argument("--fmi", type=int, nargs="+", choices=(2, 3), default=[2, 3])
    p.add_argument("--strict", action="store_true", help="also probe calls in a wrong state")
    args = p.parse_args(argv)
    rows = [row(fmu, fmi, args.strict) for fmi in args.fmi for fmu in build(args.src, args.build / f"fmi{fmi}", fmi)]
    print("| FMU | errors | warnings | notes | first error |\n|---|---|---|---|---|")
    for name, errors, warnings, notes, first in rows:
        print(f"| {name} | {errors} | {warnings} | {notes} | {first} |")
    return 1 if any(r[1] for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
