"""Mutation testing with mutmut: plant one-line bugs in the core and the engine, see which no test catches.

    python tools/mutation.py [core|engine|sweep|ssp|structure|writer|single|compliance|app ...] [--workers N] [--keep DIR] [--report | --again
        [--changed-only] [--timeouts] [--logic-only]] [--markdown FILE]

Groups (each module mutated against the tests of its own layer):

- ``core``:   ``truckassist/*`` against ``tests/core``;
- ``engine``: ``orchestrator/algorithm.py``, ``execution.py`` against ``tests/engine``;
- ``sweep``: ``orchestrator/sweep.py`` against ``tests/engine/test_sweep_store_and_workers.py`` (a
  native FMU whose statistics are worked out by hand; the worker's side also runs in the
  test's own process, since mutmut sees which tests reach a function in that process only);
- ``ssp``: the SSP reader (``orchestrator/ssp.py``) and the values and units it converts
  (``values.py``, ``units.py``) against the engine's tests that read systems in their own
  process (the SSP features on small native FMUs, the flattening's rules, the object model
  read whole, values and units, the reader's property tests, an execution, FMI 3.0); those
  through the CLI run children, which mutmut does not see;
- ``writer``: the SSP writer (``orchestrator/ssp_writer.py``: SSD, SSV, SSM, ``.ssp`` archives, the flat SSD)
  against the tests that read what it writes back into the object model, and the flattening's;
- ``single``: one FMU simulated alone with fmpy (``orchestrator/single.py``, the ``simulate`` command) against the
  tests that call it in their own process;
- ``compliance``: the checks of ``orchestrator check`` that run in its own process: the archive and the
  model description (``compliance/package.py``), the comparison with a reference result
  (``compliance/references.py``, ``crosscheck.py``), against the tests that call them there (the checks that
  run the FMU do so in child processes, which mutmut does not see);
- ``app``: the application's closed loop (``truckapp/system.py``: the wiring, the scenarios, the plain loop the
  co-simulation is checked against), its KPIs (``kpi.py``), the study's statistics (``study.py``), the
  stability analysis of section g (``stability.py``) and the figures (``figures.py`` and those of the study
  and the stability analysis, read back from their matplotlib Figures) against their tests and those that
  compare the co-simulation with the plain loop (``test_execution.py``, ``test_timing.py``);
- ``structure``: the flattening of a system (``orchestrator/structure.py``), its experiment
  (``experiment.py``), the recording observers (``observer.py``) and the result files
  (``results.py``) against the same kind of in-process tests, those of each of the last three
  by itself, and those of the algorithms, of FMI 3.0 and of the compliance checks.

The tracked files are copied into a scratch folder with a ``[tool.mutmut]`` section for the
group (mutmut reads its configuration from the folder it runs in), mutmut runs there, and
the script prints, per module, the mutants killed and alive, and every survivor on one line
with what it changed and why it stays. ``--markdown docs/mutation.md`` writes the same as
the page the README links to.

Each survivor is sorted by what it changed (:func:`kind`): ``text`` (only the wording of a
message or a description, or the place a message names, or only how a figure looks: its sizes,
colours, lines, fonts, layout and labels), ``import time`` (code that runs
while the modules are imported: the ``*_field`` and ``quantity`` declarations and the
``record`` decorator; mutmut's runner imports the code before it switches a mutant on, so
these mutants are never active, and what they declare is held by the application's tests of
the FMUs' model descriptions, READMEs and references), ``road data`` (the shape of a
built-in road), ``equivalent`` (explained by hand in ``tools/mutation-survivors.toml``: no
input tells it apart), or ``logic``: a test is missing, unless the same file gives a reason
it is left.

``--report`` (with ``--keep DIR``) prints the table again from a kept run, without running;
``--again`` brings a kept run up to date with the code and the tests as they are now: the
mutants of functions whose code changed are made and tested anew (mutmut keeps the outcome
of the others by each function's hash), and the mutants still alive run again against the
current tests (with ``--timeouts`` also those that ran into mutmut's timeout), in minutes
instead of the half hour of a whole group; ``--changed-only`` skips that second part (the
core's 500 import-time and road-data survivors would take most of an hour), and ``--logic-only``
runs only the survivors counted as logic in it.
"""
from __future__ import annotations

import argparse
import fnmatch
import importlib.util
import json
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXPLANATIONS = ROOT / "tools" / "mutation-survivors.toml"
GROUPS = {
    "core": (["truckassist/*"], ["tests/core"]),
    "engine": (["orchestrator/algorithm.py", "orchestrator/execution.py"], ["tests/engine"]),
    "sweep": (["orchestrator/sweep.py"], ["tests/engine/test_sweep_store_and_workers.py"]),
    "ssp": (["orchestrator/ssp.py", "orchestrator/values.py", "orchestrator/units.py"],
            [f"tests/engine/{name}.py" for name in (
                "test_systems", "test_flattening", "test_reader_object_model", "test_values_and_units",
                "test_engine_reader_properties", "test_an_execution", "test_fmi3")]),
    "structure": (["orchestrator/structure.py", "orchestrator/experiment.py", "orchestrator/observer.py",
                   "orchestrator/results.py"],
                  [f"tests/engine/{name}.py" for name in (
                      "test_systems", "test_flattening", "test_reader_object_model", "test_experiment", "test_results",
                      "test_recorder", "test_an_execution", "test_algorithm", "test_values_and_units",
                      "test_engine_reader_properties", "test_fmi3", "test_checks")]),
    "writer": (["orchestrator/ssp_writer.py"],
               [f"tests/engine/{name}.py" for name in (
                   "test_reader_object_model", "test_engine_reader_properties", "test_flattening")]),
    "single": (["orchestrator/single.py"], ["tests/engine/test_single.py", "tests/engine/test_fmi3.py"]),
    "compliance": (["orchestrator/compliance/package.py", "orchestrator/compliance/references.py",
                    "orchestrator/crosscheck.py"],
                   ["tests/engine/test_checks_static.py", "tests/engine/test_references.py"]),
    "app": (["truckapp/kpi.py", "truckapp/stability.py", "truckapp/system.py", "truckapp/study.py",
             "truckapp/figures.py"],
            [f"tests/app/{name}.py" for name in ("test_kpi", "test_stability", "test_system", "test_study",
                                                 "test_figures", "test_execution", "test_timing")]),
}


def config(only: list[str], tests: list[str]) -> str:
    def listed(items):
        return "[" + ", ".join(f'"{i}"' for i in items) + "]"
    return ("\n[tool.mutmut]\nsource_paths = [\"truckassist\", \"orchestrator\", \"truckapp\"]\n"
            f"only_mutate = {listed(only)}\npytest_add_cli_args_test_selection = {listed(tests)}\n"
            "pytest_add_cli_args = [\"-p\", \"no:cacheprovider\", \"-q\", \"-x\"]\nalso_copy = [\"tools\", \"fmus\", \"ssp_models\"]\n"
            # a mutant that loops for ever (a walk without its step) is ended after 5 x the tests' time,
            # not mutmut's default 30 x (hours, over a group)
            "timeout_multiplier = 5.0\n")


_STRING = re.compile(r"""[rbuf]*("[^"\\]*(?:\\.[^"\\]*)*"|'[^'\\]*(?:\\.[^'\\]*)*')""")
_ROAD_BUILDERS = re.compile(r"truckassist\.tracks\.x__(day|night|circuit|lane_change|curve_r100|straight|clothoid_curve)")


def function_of(mutant: str) -> str:
    """The function a mutant is in, as the code spells it: ``Path.closest_point``, ``wrap_angle``."""
    mangled = mutant.split("__mutmut")[0].rsplit(".", 1)[-1]
    if mangled.startswith("xǁ"):
        return ".".join(part for part in mangled[2:].split("ǁ") if part)
    return mangled[2:] if mangled.startswith("x_") else mangled


def change_of(diff: str) -> str:
    """A mutant's change on one line: the lines it removed ``=>`` the lines it added, stripped."""
    removed = [line[1:].strip() for line in diff.splitlines() if line.startswith("-") and not line.startswith("---")]
    added = [line[1:].strip() for line in diff.splitlines() if line.startswith("+") and not line.startswith("+++")]
    return " / ".join(removed) + " => " + " / ".join(added)


_PLACE = re.compile(r"\bself\._where\b|\bwhere\b|\bsystem\.where\(\)|(?<=\.variable\(qualified, )\"[^\"]*\"|"
                    r"f\"\{(where|at)\}[^\"]*\"")
_MESSAGE = re.compile(r"\braise\b|Error\(|\.fail\(|\b_loose\(|problems\.append\(|notes\.append\(|\bwarn\w*\(|"
                      r"\bprint\(|\"\"\"")


def _in_a_message(diff: str) -> bool:
    """Whether the first changed line is part of a message: a raise, an error (a reader's ``fail``), a warning or a
    problem appended, or a string that continues one begun on one of the three lines before it, or a docstring."""
    lines = [line for line in diff.splitlines() if not line.startswith(("---", "+++", "@@"))]
    first = next((k for k, line in enumerate(lines) if line.startswith("-")), 0)
    if _MESSAGE.search(lines[first]):
        return True
    continued = re.match(r"\s*f?[\"']", lines[first][1:])
    return bool(continued) and any(_MESSAGE.search(line) for line in lines[max(0, first - 3):first])


def _in_a_replacement_field(removed: list[str], added: list[str]) -> bool:
    """Whether a change inside a string is in an f-string's replacement field ``{...}``: code, not wording."""
    for before, after in zip(removed, added):
        start = next((k for k, (a, b) in enumerate(zip(before, after)) if a != b), min(len(before), len(after)))
        end = len(before) - next((k for k, (a, b) in enumerate(zip(before[::-1], after[::-1])) if a != b),
                                 min(len(before), len(after)))
        if any(m.start() < max(end, start + 1) and start < m.end() for m in re.finditer(r"\{[^{}]*\}", before)):
            return True
    return False


def _names_a_place(removed: str, added: str) -> bool:
    """Whether ``added`` is ``removed`` with the place for messages (``where``, or a string naming what is looked
    up) replaced by None, or with only the wording of such a string changed."""
    for m in _PLACE.finditer(removed):
        before, after = removed[:m.start()], removed[m.end():]
        if before + "None" + after == added:
            return True
        if m.group().endswith('"') and added.startswith(before) and added.endswith(after) and \
                len(added) > len(before) + len(after) and added[len(before)] in "f\"":
            return True
    return False


def _only_a_separator(removed: list[str], added: list[str]) -> bool:
    """Whether the change is only in the separator string of a ``.join`` (the wording of a list in a message)."""
    join = re.compile(r"""(['"])[^'"]*\1\.join\(""")
    return len(removed) == len(added) == 1 and join.sub("J(", removed[0]) == join.sub("J(", added[0])


# the functions that draw figures, and what in them is only how a figure looks: the keywords of size, colour,
# line and font, and the calls that lay it out or label it (its data are tested by reading the Figure back)
_DRAWERS = re.compile(r"truckapp\.(figures\.|study\.x_(write_)?study_figure|stability\.x_(stability_figure|write_figure))")
_LOOKS = re.compile(r"\b(figsize|color|ls|lw|fontsize|alpha|capsize|dpi|labelsize|loc|fmt|adjustable|showfliers|"
                    r"tick_labels|sharex|axis)\s*=\s*(\[?\"\"\s*if\b.*?\belse\s*\"\"[^,\])]*\]?|\([^()]*\)|[^,()]+)\s*,?\s*")
_LAYOUT = re.compile(r"^\s*(\w+\s*(,\s*\w+)*\s*=\s*)?\w+\.(subplots|inset_axes|set_xlim|set_ylim|set_xlabel|set_ylabel|"
                     r"suptitle|tick_params|legend|grid)\(")


def _only_looks(removed: list[str], added: list[str]) -> bool:
    """Whether a change in a figure's drawing is only in how it looks (see :data:`_LOOKS`, :data:`_LAYOUT`)."""
    def plain(line: str) -> str:
        line = _LOOKS.sub("", _STRING.sub('""', line))
        return re.sub(r",\s*\)", ")", re.sub(r"\bNone\b", '""', line)).replace(" ", "")
    if len(removed) == len(added) and all(_LAYOUT.match(r) for r in removed):
        return True
    return plain(" ".join(removed)) == plain(" ".join(added))   # lines joined: a call may wrap


def load_explanations(path: Path = EXPLANATIONS) -> list[dict]:
    """The survivors explained by hand: ``function`` (``*``: any), ``change`` (a regular expression searched
    in :func:`change_of`; ``A => B`` where the lines removed hold A and those added hold B), ``why``, and
    ``kind`` when not ``equivalent``."""
    with open(path, "rb") as f:
        return tomllib.load(f)["survivor"]


def kind(mutant: str, diff: str, explanations: list[dict] = ()) -> tuple[str, str]:
    """What a surviving mutant changed and why it stays: (kind, why); see the module docstring."""
    if _ROAD_BUILDERS.match(mutant):
        return "road data", "the shape of a built-in road: held by the main job's reference KPIs"
    function = function_of(mutant)
    if function.endswith("_field") or function.startswith(("quantity", "_range_text", "_plain", "record")):
        return "import time", "runs while the modules are imported: mutmut never switches it on"
    removed = [line[1:] for line in diff.splitlines() if line.startswith("-") and not line.startswith("---")]
    added = [line[1:] for line in diff.splitlines() if line.startswith("+") and not line.startswith("+++")]
    text = "only the wording of a message or a description"
    if _in_a_message(diff):
        blank = [_STRING.sub('""', line) for line in removed], [_STRING.sub('""', line) for line in added]
        if blank[0] == blank[1] and (not _in_a_replacement_field(removed, added) or _only_a_separator(removed, added)):
            return "text", text
        # a message replaced by None: raise InputError(None), problems.append(None)
        if len(removed) == len(added) == 1 and re.search(r"\((None)\)", added[0]) and _STRING.search(removed[0]):
            return "text", text
    if _DRAWERS.match(mutant) and removed and _only_looks(removed, added):
        return "text", "only how the figure looks (sizes, colours, lines, fonts, layout, labels)"
    if len(removed) == len(added) == 1 and _names_a_place(removed[0], added[0]):
        return "text", "only the place a message names (an argument for messages replaced by None)"
    change = change_of(diff)
    for e in explanations:   # "A => B": the lines removed hold A, those added hold B
        if e["function"] in (function, "*") and re.search(e["change"].replace(" => ", ".* => .*"), change):
            return e.get("kind", "equivalent"), e["why"]
    return "logic", ""


def run_group(name: str, workers: int, keep: Path | None, how: str = "run", timeouts: bool = False,
              changed_only: bool = False, logic_only: bool = False) -> dict:
    """Mutate and test a group (``how``: "run"), only report a kept run ("report"), or bring a kept run up to
    date with the code and tests as they are now ("again"; ``timeouts``: its timeouts run again too;
    ``logic_only``: of the survivors, only those counted as logic)."""
    only, tests = GROUPS[name]
    work = Path(keep) / name if keep else Path(tempfile.mkdtemp(prefix=f"mutation_{name}_"))
    mutmut = [sys.executable, "-m", "mutmut"]
    if how == "run":
        _run(work, only, tests, workers, mutmut)
    elif how == "again":
        _again(work, only, tests, workers, mutmut, timeouts, changed_only, logic_only)
    return _collect(work, mutmut, keep)


def _again(work: Path, only, tests, workers: int, mutmut: list[str], timeouts: bool = False,
           changed_only: bool = False, logic_only: bool = False) -> None:
    """Bring a kept run up to date: the tracked files copied in as they are now; mutmut mutates the
    functions whose code changed again and tests their mutants (the others keep their outcome, mutmut
    compares each function's hash); then the mutants still alive run again against the current tests, and
    with ``timeouts`` those that ran into mutmut's timeout too (perhaps only because the machine was busy;
    a mutant that loops for ever costs the whole timeout again). ``changed_only``: the changed functions'
    mutants alone (the others' survivors stay as they were, which can only overstate what is alive).
    ``logic_only``: of the mutants still alive, those :func:`kind` counts as logic alone (the core's
    import-time and road-data survivors, which no test can kill, take most of its hour)."""
    if not (work / "mutants").is_dir():
        raise SystemExit(f"{work}: no kept run of this group to bring up to date")
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    mutated = [f for f in files if any(fnmatch.fnmatch(f, pattern) for pattern in only)]
    for f in files:
        for target in [work / f] + ([] if f in mutated else [work / "mutants" / f]):
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, target)
    _add_config(work, only, tests)   # the group's tests as they are listed now
    (work / "mutants" / "mutmut-stats.json").unlink(missing_ok=True)   # which tests run which code: anew
    for names in ([],) if changed_only else ([], None):   # the changed functions' mutants; then those alive
        if names is None:
            listing = subprocess.run([*mutmut, "results"], cwd=work, capture_output=True, text=True).stdout
            names = [line.strip().split(": ")[0] for line in listing.splitlines()
                     if line.strip().endswith((": survived", ": no tests") + ((": timeout",) if timeouts else ()))]
            if logic_only:
                explanations, diffs = load_explanations(), _diffs(work, names)
                names = [n for n in names if kind(n, diffs[n], explanations)[0] == "logic"]
            if not names:
                break
        done = subprocess.run([*mutmut, "run", "--max-children", str(workers), *names], cwd=work,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if done.returncode != 0:
            raise SystemExit(f"mutmut run failed in {work}:\n{done.stderr[-2000:]}")


def _add_config(work: Path, only, tests) -> None:
    """The group's ``[tool.mutmut]`` after the project's pyproject.toml (mutmut reads it in ``work``)."""
    (work / "pyproject.toml").write_text((ROOT / "pyproject.toml").read_text() + config(only, tests))


def _run(work: Path, only, tests, workers: int, mutmut: list[str]) -> None:
    if work.exists():
        shutil.rmtree(work)
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        target = work / f
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, target)
    _add_config(work, only, tests)
    done = subprocess.run([*mutmut, "run", "--max-children", str(workers)], cwd=work, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, text=True)
    if done.returncode != 0:   # else an empty table, as if nothing had been there to mutate
        raise SystemExit(f"mutmut run failed in {work}:\n{done.stderr[-2000:]}")


def _collect(work: Path, mutmut: list[str], keep: Path | None) -> dict:
    listing = subprocess.run([*mutmut, "results", "--all", "true"], cwd=work, capture_output=True, text=True).stdout
    outcomes: dict[str, Counter] = {}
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
    if keep is None:
        shutil.rmtree(work, ignore_errors=True)
    return {"outcomes": outcomes, "alive": [(module, mutant, outcome, diffs[mutant]) for module, mutant, outcome in alive]}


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


KINDS = ("text", "import time", "road data", "equivalent", "logic")


def report(results: list[dict], explanations: list[dict]) -> str:
    """The table per module and every survivor with its kind and why it stays, as Markdown."""
    lines = ["| module | mutants | killed | alive | of which " + " / ".join(KINDS) + " | logic share | not run |",
             "|---|---|---|---|---|---|---|"]
    survivors = []
    for result in results:
        kinds: dict[str, Counter] = {}
        for module, mutant, outcome, diff in result["alive"]:
            what, why = kind(mutant, diff, explanations)
            kinds.setdefault(module, Counter())[what] += 1
            survivors.append((module, mutant, outcome, diff, what, why))
        for module, c in sorted(result["outcomes"].items()):
            total = sum(c.values())
            k = kinds.get(module, Counter())
            lines.append(f"| {module} | {total} | {c['killed'] + c['timeout']} | {c['survived'] + c['no tests']} | "
                         f"{' / '.join(str(k[name]) for name in KINDS)} | {100.0 * k['logic'] / max(total, 1):.1f} % | "
                         f"{c['not checked']} |")
    lines += ["", f"{len(survivors)} mutants alive (\"no tests\": no test of the group runs the code; *not run*: "
              f"the run was stopped before it came to them).", ""]
    for module, mutant, outcome, diff, what, why in survivors:
        number = mutant.rsplit("_", 1)[-1]
        change = change_of(diff).replace("|", "\\|")
        lines.append(f"- `{module}` `{function_of(mutant)}` #{number} ({outcome}, **{what}**"
                     f"{': ' + why if why else ''}): `{change}`")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("groups", nargs="*", default=list(GROUPS), choices=list(GROUPS))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--keep", type=Path, help="keep the scratch folders here (to look at mutants again)")
    parser.add_argument("--report", action="store_true", help="with --keep: the table of the kept run, not a new run")
    parser.add_argument("--again", action="store_true",
                        help="with --keep: bring the kept run up to date (changed functions mutated anew, survivors "
                             "run again against the tests as they are now)")
    parser.add_argument("--changed-only", action="store_true",
                        help="with --again: only the mutants of functions whose code changed")
    parser.add_argument("--timeouts", action="store_true",
                        help="with --again: also the mutants that ran into mutmut's timeout")
    parser.add_argument("--logic-only", action="store_true",
                        help="with --again: of the survivors, run again only those counted as logic")
    parser.add_argument("--markdown", type=Path, help="also write the report to this file (docs/mutation.md)")
    args = parser.parse_args(argv)
    if (args.report or args.again) and not args.keep:
        parser.error("--report and --again need --keep DIR")
    if (args.changed_only or args.timeouts or args.logic_only) and not args.again:
        parser.error("--changed-only, --timeouts and --logic-only go with --again")
    if importlib.util.find_spec("mutmut") is None:
        parser.error("mutmut is not installed in this environment (the extra 'mutation': ./dev python -m pip "
                     "install -c constraints.txt -e '.[mutation]')")
    how = "report" if args.report else "again" if args.again else "run"
    results = [run_group(group, args.workers, args.keep, how, args.timeouts, args.changed_only, args.logic_only)
               for group in args.groups]
    text = report(results, load_explanations())
    print(text, end="")
    if args.markdown:
        args.markdown.write_text(MARKDOWN_HEAD + text)
    return 0


MARKDOWN_HEAD = """# Mutation testing: the mutants no test kills, and why they stay

Written by `python tools/mutation.py core engine sweep ssp structure --markdown docs/mutation.md` (mutmut; see the
tool's docstring for the groups and kinds). Kinds: **text** changes only the wording of a message;
**import time** is code that runs while the modules are imported, which mutmut never switches on;
**road data** is the shape of a built-in road; **equivalent** is explained by hand in
`tools/mutation-survivors.toml` (no input tells it apart); **logic** is what is left: a test is
missing, unless the same file gives the reason it is left (shown after the kind).

"""


if __name__ == "__main__":
    sys.exit(main())
