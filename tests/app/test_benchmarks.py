"""The benchmark scripts run, at the smallest sizes they take, and what each prints adds up: every ratio is the
quotient of the numbers printed beside it, every count is the run's. Nothing here is timed. (``step_cost.py``'s way
of freezing the core is tested in ``test_step_cost.py``, ``study_time.py`` in ``tests/engine/test_study_time.py``.)
"""
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BENCHMARKS = ROOT / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))
import sweep_throughput  # noqa: E402

pytestmark = pytest.mark.fmu
NUMBER = r"(-?[0-9.]+|n/a)"


def run_script(name: str, *args: str, timeout: float = 300) -> str:
    done = subprocess.run([sys.executable, str(BENCHMARKS / name), *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)
    assert done.returncode == 0, done.stderr
    return done.stdout


def number(text: str) -> float:
    return math.nan if text == "n/a" else float(text)


def test_step_cost_prints_ratios_to_the_plain_loop_and_per_fmu_totals_that_add_up(built_fmus):
    out = run_script("step_cost.py", "--repeats", "1", "--stop-time", "0.2", "--sweep-runs", "1")
    rows = re.findall(r"^\| (plain loop over the core|co-simulation, [^|]+) \| ([0-9]+) \| ([0-9.]+) \|$", out, re.M)
    assert [r[0].split(",")[0] for r in rows] == ["plain loop over the core"] + ["co-simulation"] * 4
    loop = int(rows[0][1])
    for _, us, ratio in rows:   # the microseconds are printed rounded to one
        assert float(ratio) == pytest.approx(int(us) / loop, abs=0.006 + 0.5 * (1 + int(us) / loop) / loop)
    fmus = re.findall(r"^\| ([A-Za-z]+) \| ([0-9]+) us \| ([0-9]+) us \| ([0-9]+) us \| ([0-9]+) us \| ([0-9]+) us \|$",
                      out, re.M)
    assert sorted(f[0] for f in fmus) == ["AssistController", "Driver", "Inattention", "SteeringFeedback",
                                          "TruckKinematics"]
    for _, do_step, get, set_, total, _ in fmus:
        assert abs(int(do_step) + int(get) + int(set_) - int(total)) <= 2
    whole_1, whole_2, times = map(float, re.search(r"([0-9.]+) runs per minute with 1 worker, ([0-9.]+) with 2 "
                                                   r"\(([0-9.]+) times\)", out).groups())
    assert times == pytest.approx(whole_2 / whole_1, abs=0.006 + 0.05 * (1 + whole_2 / whole_1) / whole_1)
    assert re.search(r"^main job \(day_assisted, 120 s, results written\): [0-9]+ times real time for the whole "
                     r"process, [0-9]+ times for the run itself; peak RSS [0-9]+ MB$", out, re.M)


def test_sweep_throughput_prints_rates_whose_quotients_are_its_speed_ups(built_fmus):
    out = run_script("sweep_throughput.py", "--runs", "1", "--repeats", "1", "--stop-time", "0.1")
    rows = {int(w): (number(a), number(b)) for w, a, b in re.findall(rf"^\| ([12]) \| {NUMBER} \| {NUMBER} \|$", out,
                                                                      re.M)}
    speed_ups = [number(x) for x in re.findall(rf"^speed-up with 2 workers, .*: {NUMBER} \(goal >= 1.8\)$", out, re.M)]
    assert sorted(rows) == [1, 2] and len(speed_ups) == 2
    for i, speed_up in enumerate(speed_ups):   # the printed rates are rounded to 0.1 run per minute
        one, two = rows[1][i], rows[2][i]
        if math.isnan(one) or math.isnan(two):
            assert math.isnan(speed_up)
        else:
            assert speed_up == pytest.approx(two / one, abs=0.006 + 0.05 * (1 + two / one) / one)
    reset, fresh, saved = map(float, re.search(r"a run of 0.1 s simulated: ([0-9.]+) ms with instances reset, "
                                               r"([0-9.]+) ms instantiated anew \(median of 6\): reset saves "
                                               r"(-?[0-9.]+) ms per run", out).groups())
    assert saved == pytest.approx(fresh - reset, abs=0.11)
    assert len(re.findall(r"[0-9.]+ s forked, [0-9.]+ s spawned", out)) == 2   # 1 and 2 workers


@pytest.mark.parametrize("short, long, rates", [
    (2.0, 3.0, (60.0 * 4 / 3.0, 60.0 * 2 / 1.0)),
    (2.0, 2.0, (60.0 * 4 / 2.0, math.nan)),     # the longer sweep took no longer: nothing to tell
    (2.0, 1.5, (60.0 * 4 / 1.5, math.nan)),
])
def test_a_sweeps_rate_without_its_start_up_is_the_second_halfs(monkeypatch, short, long, rates):
    times = iter([short, long])
    monkeypatch.setattr(sweep_throughput, "sweep_seconds", lambda runs, workers, stop: next(times))
    whole, marginal = sweep_throughput.sweep_rates(2, 1, 20.0)
    assert whole == pytest.approx(rates[0]) and (marginal == pytest.approx(rates[1]) if not math.isnan(rates[1])
                                                  else math.isnan(marginal))


def test_the_median_of_rates_leaves_out_those_that_tell_nothing():
    assert sweep_throughput.median([3.0, math.nan, 1.0]) == 2.0 and math.isnan(sweep_throughput.median([math.nan]))
    assert (sweep_throughput.shown(math.nan, 1), sweep_throughput.shown(2.345, 2)) == ("n/a", "2.35")


def test_compare_trees_prints_this_checkout_over_the_other(built_fmus):
    out = run_script("compare_trees.py", str(ROOT), "--rounds", "1", "--stop-time", "0.1")
    rows = re.findall(r"^\| ([a-z ,-]+) \| ([0-9]+) \| ([0-9]+) \| ([0-9.]+) \|$", out, re.M)
    assert [r[0] for r in rows] == ["plain loop", "co-simulation, no recording", "co-simulation, every output recorded",
                                    "co-simulation, core models frozen"]
    for _, other, this, ratio in rows:   # the microseconds are printed rounded to one
        assert float(ratio) == pytest.approx(int(this) / int(other), abs=0.006 + (0.5 + 0.5 * int(this) / int(other))
                                             / int(other))
    assert f"other: {ROOT}" in out


def test_compare_trees_refuses_a_folder_that_is_not_a_checkout(tmp_path):
    done = subprocess.run([sys.executable, str(BENCHMARKS / "compare_trees.py"), str(tmp_path)], capture_output=True,
                          text=True)
    assert (done.returncode, done.stderr.strip()) == (
        1, f"{tmp_path}: not a checkout of this project (no benchmarks/step_cost.py)")


@pytest.mark.parametrize("view", [False, True], ids=["no view", "view"])
def test_live_pacing_counts_the_steps_of_the_drive_and_its_frames(built_fmus, view):
    pytest.importorskip("sdl2", reason="live mode needs pysdl2 (the test extra installs it)")
    out = run_script("live_pacing.py", "--seconds", "0.5", *(() if view else ("--no-view",)))
    found = re.search(r"over ([0-9]+) steps: lateness median ([0-9.]+) ms, p99 ([0-9.]+) ms, max ([0-9.]+) ms; "
                      r"([0-9]+) step\(s\) took longer than T0; ([0-9]+) frames drawn, ([0-9]+) left out", out)
    steps, median, p99, largest, slow, drawn, left = found.groups()
    assert int(steps) == 26 and float(median) <= float(p99) <= float(largest) and int(slow) <= 26
    assert int(drawn) + int(left) == (26 if view else 0)


def test_view_open_times_the_page_of_both_runs(built_fmus, chromium):
    out = run_script("view_open.py", "--repeats", "2", "--stop-time", "1", "--chromium", chromium)
    assert re.search(r"^page: 2 runs x 51 steps, [0-9.]+ MB", out, re.M)
    for line, unit, rounding in (("open to ready", "s", 0.001), ("one frame \\(setTime\\)", "ms", 0.1)):
        found = re.search(rf"^{line}: median ([0-9.]+) {unit}  \(all: ([0-9.]+), ([0-9.]+)\)$", out, re.M)
        median, a, b = map(float, found.groups())
        assert median == pytest.approx((a + b) / 2, abs=1.1 * rounding)   # the median of two, as printed
