"""benchmarks/study_time.py, which the README's account of a study's time comes from: on the store of a real sweep
of a native ramp FMU, each number worked out again here from the store's rows."""
import json
import sqlite3
import statistics
import subprocess
import sys
from pathlib import Path

import pytest

from cfmu import CModel, Var, build
from orchestrator.cli import parse_grid
from orchestrator.sweep import SweepSpec, SweepStore, run_sweep
from ssd_text import component, ssd

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from study_time import main, most_at_once, report  # noqa: E402

RAMP = CModel("Ramp", [Var("gain", causality="parameter", start=1.0), Var("seed", "Integer", "parameter", start=0),
                       Var("offset", causality="parameter", start=0.0), Var("y", causality="output")],
              outputs="V(y) = V(offset) + V(seed) + V(gain) * t;", dependencies={"y": []}, stop_time=2.0,
              step_size=0.5)


@pytest.mark.parametrize("intervals, most", [
    ([], 0),
    ([(0.0, 1.0)], 1),
    ([(0.0, 1.0), (1.0, 2.0)], 1),                  # back to back: one after the other
    ([(0.0, 2.0), (1.0, 3.0)], 2),
    ([(0.0, 10.0), (1.0, 2.0), (3.0, 4.0)], 2),     # two short ones inside a long one, one after the other
    ([(0.0, 5.0), (1.0, 4.0), (2.0, 3.0), (3.0, 6.0)], 3),
])
def test_the_most_runs_at_once(intervals, most):
    assert most_at_once(intervals) == most


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A folder with the store of a sweep of 2 gains x 3 seeds (offset 5 in every run), 1 worker, 4 steps a run."""
    folder = tmp_path_factory.mktemp("study")
    build(RAMP, folder)
    system = ssd(folder, f'<ssd:System name="Root"><ssd:Elements>{component("C", "Ramp")}</ssd:Elements></ssd:System>',
                 name="ramp")
    spec = SweepSpec(ssp=str(system), grid=parse_grid(["C.gain=2,3"]), seeds=3, seed_variable="C.seed",
                     fixed=(("C.offset", "5"),), stop_time=1.0, step=0.25, stats=("C.y",))
    store = SweepStore(folder / "ramp.sweep.sqlite")
    summary = run_sweep(spec, store, workers=1, progress=False)
    assert summary.ok == 6
    store.close()
    folder.joinpath("wall").write_text(repr(summary.wall))   # the sweep's own clock, to bound the span by
    return folder


def stored_runs(store: Path) -> list[tuple[dict, float, float]]:
    with sqlite3.connect(store) as db:
        rows = db.execute("SELECT params, wall, finished FROM runs WHERE status = 'ok'").fetchall()
    return [(json.loads(params), wall, finished) for params, wall, finished in rows]


def test_a_stores_span_workers_share_and_groups_are_those_of_its_runs(study):
    runs = stored_runs(study / "ramp.sweep.sqlite")
    span = max(f for _, _, f in runs) - min(f - w for _, w, f in runs)
    in_runs = sum(w for _, w, _ in runs)
    assert 0 < in_runs <= span <= float((study / "wall").read_text())   # one worker: its runs one after another
    first, *groups = report(study / "ramp.sweep.sqlite", "C.seed")
    assert first == (f"ramp.sweep.sqlite: 6 runs in {span:.1f} s, at most 1 at once; the runs took {in_runs:.1f} s, "
                     f"{in_runs / span:.1%} of 1 x the span, {1e6 * in_runs / 24:.0f} us per macro step on average")
    expected = []
    for gain in ("2", "3"):   # the seeds and the offset, the same in every run, name no group
        walls = [w for params, w, _ in runs if params["C.gain"] == gain]
        expected.append(f"  C.gain={gain}: 3 runs, median {statistics.median(walls):.2f} s per run, "
                        f"{1e6 * statistics.median(walls) / 4:.0f} us per macro step")
    assert groups == expected


def test_with_the_seeds_not_named_as_such_each_seed_is_a_group(study):
    lines = report(study / "ramp.sweep.sqlite", "Other.seed")
    assert [line.split(":")[0].strip() for line in lines[1:]] == [
        f"C.gain={g}, C.seed={s}" for g in ("2", "3") for s in ("1", "2", "3")]


def test_a_file_that_is_no_store_is_one_line_and_the_others_are_still_reported(study, tmp_path, monkeypatch, capsys):
    (tmp_path / "ramp.sweep.sqlite").write_bytes((study / "ramp.sweep.sqlite").read_bytes())
    (tmp_path / "broken.sweep.sqlite").write_text("not a database")
    monkeypatch.setattr(sys, "argv", ["study_time.py", str(tmp_path), "--seed-variable", "C.seed"])
    assert main() == 2
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and err.startswith(f"{tmp_path / 'broken.sweep.sqlite'}: ")
    assert out.startswith("ramp.sweep.sqlite: 6 runs in ")


def test_into_a_closed_pipe_is_no_error(study):
    # `study_time.py OUT | head -1`: the reader leaves before the report is written
    script = Path(__file__).resolve().parents[2] / "benchmarks" / "study_time.py"
    child = subprocess.Popen([sys.executable, str(script), str(study), "--seed-variable", "C.seed"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    child.stdout.close()
    assert child.wait(timeout=60) == 0
    assert child.stderr.read() == b""
