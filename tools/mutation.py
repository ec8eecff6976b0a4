"""Mutation testing with mutmut: plant one-line bugs in the core and the engine, see which no test catches.

    python tools/mutation.py [core|engine ...] [--workers N] [--keep DIR]

Groups (each module mutated against the tests of its own layer):

- ``core``:   ``truckassist/*`` against ``tests/core``;
- ``engine``: ``orchestrator/algorithm.py``, ``execution.py``, ``sweep.py`` against ``tests/engine``.

The tracked files are copied into a scratch folder with a ``[tool.mutmut]`` section for the
group (mutmut reads its configuration from the folder it runs in), mutmut runs there, and
the script prints, per module, the mutants killed, surviving and not covered by any test,
the share surviving, and the diff of every survivor. The README's table comes from it.
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GROUPS = {
    "core": (["truckassist/*"], ["tests/core"]),
    "engine": (["orchestrator/algorithm.py", "orchestrator/execution.py", "orchestrator/sweep.py"], ["tests/engine"]),
}


def config(only: list[str], tests: list[str]) -> str:
    def listed(items):
        return "[" + ", ".join(f'"{i}"' for i in items) + "]"
    return ("\n[tool.mutmut]\nsource_paths = [\"truckassist\", \"orchestrator\"]\n"
            f"only_mutate = {listed(only)}\npytest_add_cli_args_test_selection = {listed(tests)}\n"
            "pytest_add_cli_args = [\"-p\", \"no:cacheprovider\", \"-q\", \"-x\"]\nalso_copy = [\"tools\", \"fmus\"]\n")


def run_group(name: str, workers: int, keep: Path | None) -> dict:
    only, tests = GROUPS[name]
    work = Path(keep) / name if keep else Path(tempfile.mkdtemp(prefix=f"mutation_{name}_"))
    if work.exists():
        shutil.rmtree(work)
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        target = work / f
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, target)
    with open(work / "pyproject.toml", "a") as f:
        f.write(config(only, tests))
    mutmut = [sys.executable, "-m", "mutmut"]
    subprocess.run([*mutmut, "run", "--max-children", str(workers)], cwd=work, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    listing = subprocess.run([*mutmut, "results", "--all", "true"], cwd=work, capture_output=True, text=True).stdout
    outcomes: dict[str, Counter] = {}
    survivors = []
    for line in listing.splitlines():
        match = re.match(r"\s*(\S+)__mutmut_\d+: (.+)$", line)
        if not match:
            continue
        mutant, outcome = line.strip().split(": ")[0], match.group(2).strip()
        module = ".".join(p for p in mutant.split(".")[:2])
        outcomes.setdefault(module, Counter())[outcome] += 1
        if outcome in ("survived", "no tests"):
            diff = subprocess.run([*mutmut, "show", mutant], cwd=work, capture_output=True, text=True).stdout
            survivors.append((mutant, outcome, diff))
    if keep is None:
        shutil.rmtree(work, ignore_errors=True)
    return {"outcomes": outcomes, "survivors": survivors}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("groups", nargs="*", default=list(GROUPS), choices=list(GROUPS))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--keep", type=Path, help="keep the scratch folders here (to look at mutants again)")
    args = parser.parse_args(argv)
    print("| module | mutants | killed | survived | no test | surviving share |")
    print("|---|---|---|---|---|---|")
    survivors = []
    for group in args.groups:
        result = run_group(group, args.workers, args.keep)
        for module, c in sorted(result["outcomes"].items()):
            total = sum(c.values())
            alive = c["survived"] + c["no tests"]
            print(f"| {module} | {total} | {c['killed'] + c['timeout']} | {c['survived']} | {c['no tests']} | "
                  f"{100.0 * alive / max(total, 1):.1f} % |", flush=True)
        survivors += result["survivors"]
    print(f"\n{len(survivors)} mutants alive:")
    for mutant, outcome, diff in survivors:
        print(f"\n## {mutant} ({outcome})\n{diff}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
