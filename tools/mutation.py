"""Mutation testing with mutmut: plant one-line bugs in the core and the engine, see which no test catches.

    python tools/mutation.py [core|engine ...] [--workers N] [--keep DIR] [--report]

Groups (each module mutated against the tests of its own layer):

- ``core``:   ``truckassist/*`` against ``tests/core``;
- ``engine``: ``orchestrator/algorithm.py``, ``execution.py`` against ``tests/engine``;
- ``sweep``: ``orchestrator/sweep.py`` against the sweeps of ``tests/app/test_sweep.py`` (its
  tests run the project's systems; the engine's tests do not sweep).

The tracked files are copied into a scratch folder with a ``[tool.mutmut]`` section for the
group (mutmut reads its configuration from the folder it runs in), mutmut runs there, and
the script prints, per module, the mutants killed, surviving and not covered by any test,
the share surviving, and the diff of every survivor. The README's table comes from it.

Each survivor is sorted by what it changed (:func:`kind`): ``text`` (only the wording of a
message or a description), ``import time`` (code that runs while the modules are imported:
the ``*_field`` and ``quantity`` declarations and the ``record`` decorator; mutmut's runner
imports the code before it switches a mutant on, so these mutants are never active, and what
they declare is held by the application's tests of the FMUs' model descriptions, READMEs and
references), ``road data`` (the shape of a built-in road, held by the main job's reference
KPIs), or ``logic``: the survivors to look at, equivalent or not.

``--report`` (with ``--keep DIR``) prints the table again from a kept run, without running.
"""
from __future__ import annotations

import argparse
import json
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
    "engine": (["orchestrator/algorithm.py", "orchestrator/execution.py"], ["tests/engine"]),
    "sweep": (["orchestrator/sweep.py"], ["tests/app/test_sweep.py"]),
}


def config(only: list[str], tests: list[str]) -> str:
    def listed(items):
        return "[" + ", ".join(f'"{i}"' for i in items) + "]"
    return ("\n[tool.mutmut]\nsource_paths = [\"truckassist\", \"orchestrator\"]\n"
            f"only_mutate = {listed(only)}\npytest_add_cli_args_test_selection = {listed(tests)}\n"
            "pytest_add_cli_args = [\"-p\", \"no:cacheprovider\", \"-q\", \"-x\"]\nalso_copy = [\"tools\", \"fmus\"]\n")


_STRING = re.compile(r"""[rbuf]*("[^"\\]*(?:\\.[^"\\]*)*"|'[^'\\]*(?:\\.[^'\\]*)*')""")
_ROAD_BUILDERS = re.compile(r"truckassist\.tracks\.x__(day|night|circuit|lane_change|curve_r100|straight|clothoid_curve)")


def kind(mutant: str, diff: str) -> str:
    """What a surviving mutant changed: text, import time, road data or logic (see the module docstring)."""
    if _ROAD_BUILDERS.match(mutant):
        return "road data"
    function = mutant.split("__mutmut")[0].rsplit(".", 1)[-1]
    if function.endswith("_field") or function.startswith(("x_quantity", "x__range_text", "x__plain", "x_record")):
        return "import time"
    removed = [line[1:] for line in diff.splitlines() if line.startswith("-") and not line.startswith("---")]
    added = [line[1:] for line in diff.splitlines() if line.startswith("+") and not line.startswith("+++")]
    blank = [_STRING.sub('""', line) for line in removed], [_STRING.sub('""', line) for line in added]
    if blank[0] == blank[1]:
        return "text"
    # a message replaced by None: raise InputError(None), problems.append(None)
    if len(removed) == len(added) == 1 and re.search(r"\((None)\)", added[0]) and _STRING.search(removed[0]):
        return "text"
    return "logic"


def run_group(name: str, workers: int, keep: Path | None, report_only: bool = False) -> dict:
    only, tests = GROUPS[name]
    work = Path(keep) / name if keep else Path(tempfile.mkdtemp(prefix=f"mutation_{name}_"))
    mutmut = [sys.executable, "-m", "mutmut"]
    if not report_only:
        _run(work, only, tests, workers, mutmut)
    return _collect(work, mutmut, keep)


def _run(work: Path, only, tests, workers: int, mutmut: list[str]) -> None:
    if work.exists():
        shutil.rmtree(work)
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        target = work / f
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, target)
    with open(work / "pyproject.toml", "a") as f:
        f.write(config(only, tests))
    subprocess.run([*mutmut, "run", "--max-children", str(workers)], cwd=work, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)


def _collect(work: Path, mutmut: list[str], keep: Path | None) -> dict:
    listing = subprocess.run([*mutmut, "results", "--all", "true"], cwd=work, capture_output=True, text=True).stdout
    outcomes: dict[str, Counter] = {}
    kinds: dict[str, Counter] = {}
    alive = []
    for line in listing.splitlines():
        match = re.match(r"\s*(\S+)__mutmut_\d+: (.+)$", line)
        if not match:
            continue
        mutant, outcome = line.strip().split(": ")[0], match.group(2).strip()
        parts = mutant.split(".")
        module = ".".join(parts[:next(i for i, p in enumerate(parts) if "__mutmut" in p)])   # a package's own: its name
        outcomes.setdefault(module, Counter())[outcome] += 1
        if outcome in ("survived", "no tests"):
            alive.append((module, mutant, outcome))
    diffs = _diffs(work, [mutant for _, mutant, _ in alive])
    survivors = []
    for module, mutant, outcome in alive:
        survivors.append((mutant, outcome, diffs[mutant]))
        kinds.setdefault(module, Counter())[kind(mutant, diffs[mutant])] += 1
    if keep is None:
        shutil.rmtree(work, ignore_errors=True)
    return {"outcomes": outcomes, "kinds": kinds, "survivors": survivors}


_DIFFS = """
import json, sys
from mutmut.mutation.diff_apply import get_diff_for_mutant
print(json.dumps({name: get_diff_for_mutant(name) for name in json.load(sys.stdin)}))
"""


def _diffs(work: Path, mutants: list[str]) -> dict[str, str]:
    """The diff of each mutant, all from one process (``mutmut show`` costs half a second a mutant)."""
    done = subprocess.run([sys.executable, "-c", _DIFFS], cwd=work, input=json.dumps(mutants),
                          capture_output=True, text=True)
    if done.returncode == 0:
        return json.loads(done.stdout)
    return {m: subprocess.run([sys.executable, "-m", "mutmut", "show", m], cwd=work, capture_output=True,
                              text=True).stdout for m in mutants}   # another mutmut version: its command


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("groups", nargs="*", default=list(GROUPS), choices=list(GROUPS))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--keep", type=Path, help="keep the scratch folders here (to look at mutants again)")
    parser.add_argument("--report", action="store_true", help="with --keep: the table of the kept run, not a new run")
    args = parser.parse_args(argv)
    if args.report and not args.keep:
        parser.error("--report needs --keep DIR")
    print("| module | mutants | killed | survived | no test | surviving share | of which text / import time / "
          "road data / logic | logic share |")
    print("|---|---|---|---|---|---|---|---|")
    survivors = []
    for group in args.groups:
        result = run_group(group, args.workers, args.keep, args.report)
        for module, c in sorted(result["outcomes"].items()):
            total = sum(c.values())
            alive = c["survived"] + c["no tests"]
            k = result["kinds"].get(module, Counter())
            kinds = " / ".join(str(k[name]) for name in ("text", "import time", "road data", "logic"))
            print(f"| {module} | {total} | {c['killed'] + c['timeout']} | {c['survived']} | {c['no tests']} | "
                  f"{100.0 * alive / max(total, 1):.1f} % | {kinds} | {100.0 * k['logic'] / max(total, 1):.1f} % |",
                  flush=True)
        survivors += result["survivors"]
    print(f"\n{len(survivors)} mutants alive:")
    for mutant, outcome, diff in survivors:
        print(f"\n## {mutant} ({outcome}, {kind(mutant, diff)})\n{diff}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
