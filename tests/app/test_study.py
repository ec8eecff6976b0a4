"""The study's statistics: Wilson intervals, t intervals and the grouping of sweep rows."""
import math
from dataclasses import asdict

import numpy as np
import pytest

from truckapp.kpi import RunKpis
from truckapp.study import mean_interval, scene_of, study_table, summarize, t_quantile, wilson_interval


@pytest.mark.parametrize("k, n, low, high", [
    (0, 100, 0.0, 0.0370),      # the rule of three's neighbour: 3.7 % at 95 %
    (100, 100, 0.9630, 1.0),
    (50, 100, 0.4038, 0.5962),
    (10, 20, 0.2993, 0.7007),
])
def test_wilson_interval(k, n, low, high):
    assert wilson_interval(k, n) == pytest.approx((low, high), abs=1e-4)


def test_mean_interval_of_a_known_sample():
    values = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    mean, low, high = mean_interval(values)
    half = 2.7764 * math.sqrt(2.5) / math.sqrt(5)  # t(0.975, 4) * s / sqrt(n), t from a printed table
    assert (mean, low, high) == pytest.approx((3.0, 3.0 - half, 3.0 + half), rel=1e-4)


def test_a_mean_interval_of_two_values():
    mean, low, high = mean_interval(np.array([1.0, 3.0]))
    half = 12.7062 * math.sqrt(2.0) / math.sqrt(2)   # t(0.975, 1) from a printed table, s = sqrt(2)
    assert (mean, low, high) == pytest.approx((2.0, 2.0 - half, 2.0 + half), rel=1e-5)


def t_cdf(x, dof, n=200_000):
    """Student's t CDF by Simpson's rule over its density: independent of the quantile function under test."""
    c = math.exp(math.lgamma((dof + 1) / 2) - math.lgamma(dof / 2)) / math.sqrt(dof * math.pi)
    xs = np.linspace(0.0, x, n + 1)
    f = c * (1.0 + xs ** 2 / dof) ** (-(dof + 1) / 2)
    return 0.5 + x / n / 3.0 * (f[0] + f[-1] + 4.0 * f[1:-1:2].sum() + 2.0 * f[2:-1:2].sum())


@pytest.mark.parametrize("dof", [1, 7, 13, 99, 400])
def test_the_t_quantiles_are_exact_between_the_tabulated_ones(dof):
    # 7, 13, 99 and 400 fall between the rows a short table holds; a table's next row was too narrow
    assert t_cdf(t_quantile(0.975, dof), dof) == pytest.approx(0.975, abs=1e-9)


def test_a_mean_interval_of_a_hundred_runs_uses_t_of_99():
    values = np.linspace(0.0, 1.0, 100)
    mean, low, high = mean_interval(values)
    quantile = (high - mean) / (np.std(values, ddof=1) / 10.0)
    assert t_cdf(quantile, 99) == pytest.approx(0.975, abs=1e-9) and quantile == pytest.approx(1.9842, abs=1e-4)


def kpis(time_out_of_lane, max_path_error):
    return asdict(RunKpis(rms_path_error=0.1, max_path_error=max_path_error, time_out_of_lane=time_out_of_lane,
                          max_lateral_acceleration=1.0, mean_inattention=0.2, warnings=0))


def test_summarize_groups_by_scene_and_assistant():
    rows = []
    for seed in range(1, 11):
        for assist in ("false", "true"):
            rows.append({"scene": "day", "AssistController.assist_enabled": assist, "Driver.seed": str(seed),
                         "status": "ok", **kpis(1.0 if assist == "false" and seed <= 4 else 0.0,
                                                0.5 if assist == "false" else 0.05)})
    rows.append({"scene": "night", "AssistController.assist_enabled": "true",
                 "Driver.seed": "1", "status": "failed", "error": "x"})
    rows.append({"scene": "day", "AssistController.assist_enabled": "false",
                 "Driver.seed": "11", "status": "failed", "error": "x"})
    groups = {(g.scene, g.assistant): g for g in summarize(rows)}
    off, on, night = groups[("day", "off")], groups[("day", "on")], groups[("night", "on")]
    assert (off.runs, off.left_lane, off.p_leave) == (10, 4, 0.4)
    assert (on.left_lane, on.max_error_mean, on.max_error_max) == (0, 0.05, 0.05)
    assert (night.runs, night.failed) == (0, 1)
    assert "| day | off | 10 (1 failed) | 4 | 0.400" in study_table([off])
    assert study_table([night]).splitlines()[-1] == "| night | on | 0 (1 failed) | - | - | - | - | - | - |"
    assert "| 0.500 m [0.500, 0.500] |" in study_table([off])   # ten equal errors: an interval of no width


def test_a_group_of_one_run_has_no_interval_of_its_mean():
    row = {"scene": "day", "AssistController.assist_enabled": "true", "Driver.seed": "1", "status": "ok",
           **kpis(0.0, 0.25)}
    (one,) = summarize([row])
    assert study_table([one]).splitlines()[-1] == \
        "| day | on | 1 | 0 | 0.000 [0.000, 0.793] | 0.250 m [-] | 0.250 m | 0.250 m | 0.250 m |"


def row(scene, assist, seed, max_path_error=0.1, status="ok"):
    return {"scene": scene, "AssistController.assist_enabled": assist, "Driver.seed": str(seed), "status": status,
            **(kpis(0.0, max_path_error) if status == "ok" else {"error": "x"})}


def test_groups_come_day_first_then_the_other_scenes_by_name_the_assistant_off_before_on():
    rows = [row(scene, assist, 1) for scene in ("night", "circuit", "day") for assist in ("1", "false", "True")]
    order = [(g.scene, g.assistant, g.runs) for g in summarize(rows)]
    assert order == [("day", "off", 1), ("day", "on", 2), ("circuit", "off", 1), ("circuit", "on", 2),
                     ("night", "off", 1), ("night", "on", 2)]


def test_the_spread_of_the_max_path_error_over_a_group():
    errors = 0.01 * np.arange(1, 21)   # 0.01 .. 0.20 m, given in another order
    rows = [row("day", "true", k, e) for k, e in enumerate(np.roll(errors, 7))] + [row("day", "true", 99, status="failed")]
    (g,) = summarize(rows)
    # order statistics: median between the 10th and 11th, the 95th percentile 0.05 of the way from the 19th to the 20th
    assert (g.runs, g.failed) == (20, 1)
    assert (g.max_error_mean, g.max_error_median, g.max_error_p95, g.max_error_max) == pytest.approx(
        (0.105, 0.105, 0.19 + 0.05 * 0.01, 0.20), rel=1e-12)
    assert study_table([g]).splitlines()[-1].endswith("| 0.105 m | 0.191 m | 0.200 m |")


def test_the_study_table_is_one_markdown_table_also_after_a_group_without_runs():
    groups = summarize([row("day", "false", 1, status="failed"), row("day", "true", 1, 0.25)])
    lines = study_table(groups).splitlines()
    assert len(lines) == 4 and lines[2].startswith("| day | off | 0 (1 failed) |") and lines[3].startswith("| day | on | 1 |")
    assert all(line.startswith("| ") or line.startswith("|---") for line in lines) and all(l.endswith("|") for l in lines)
    cells = [line.count("|") for line in lines]
    assert cells == [cells[0]] * 4 and lines[1] == "|---" * (cells[0] - 1) + "|"
    assert [c.strip() for c in lines[0].split("|")[1:-1]] == [
        "scene", "assistant", "runs", "left the lane", "P(leave lane) [95 % CI]", "max path error: mean [95 % CI]",
        "median", "p95", "max"]


@pytest.mark.parametrize("system, scene", [("day_assisted", "day"), ("night_assisted", "night")])
def test_the_scene_of_a_system_is_the_road_it_is_bound_to(system, scene):
    from orchestrator.ssp import read_system
    from truckapp.systems import SSP_MODELS

    with read_system(SSP_MODELS / f"{system}.ssd") as structure:
        assert scene_of(structure) == scene


def test_the_scene_of_a_system_bound_only_in_a_component_and_of_one_not_bound():
    import dataclasses

    from truckapp.system import SCENARIOS
    from truckapp.systems import structure_for

    structure = structure_for("night_assisted", SCENARIOS["night_assisted"])   # the track: a system parameter
    unbound = dataclasses.replace(structure, system=dataclasses.replace(structure.system, bindings=()))
    assert scene_of(structure) == "night" and scene_of(unbound) == "day"   # the components' default track
    shared = structure.system.bindings[0]
    track = dataclasses.replace(shared, parameter_set=dataclasses.replace(
        shared.parameter_set, parameters=tuple(p for p in shared.parameter_set.parameters if p.name == "track")))
    first, *others = unbound.system.elements
    in_a_component = dataclasses.replace(unbound, system=dataclasses.replace(unbound.system, elements=(
        dataclasses.replace(first, bindings=(*first.bindings, track)), *others)))   # as SSP files of other writers
    assert scene_of(in_a_component) == "night"


def test_the_study_figure_shows_each_groups_probability_interval_and_spread(tmp_path):
    from truckapp.study import study_figure, write_study_figure

    spreads = (np.linspace(0.1, 1.0, 101), np.linspace(0.01, 0.1, 101))   # the 95th and 96th percentile runs differ
    rows = [{**row("day", assist, k), **kpis(1.0 if assist == "false" and k < 30 else 0.0, error)}
            for assist, errors in zip(("false", "true"), spreads) for k, error in enumerate(errors)]
    groups = summarize(rows)
    bars, boxes = study_figure(rows, groups).axes
    assert [bar.get_height() for bar in bars.patches] == [30 / 101, 0.0]   # 30 and none of 101 left the lane
    (interval,) = bars.collections
    assert np.array([segment[:, 1] for segment in interval.get_segments()]) == pytest.approx(
        np.array([wilson_interval(30, 101), wilson_interval(0, 101)]))
    assert [t.get_text() for t in bars.get_xticklabels()] == ["day\nassistant off", "day\nassistant on"]
    lines = boxes.get_lines()   # per box: the box, two whiskers, two caps, the median, the points beyond
    for k, errors in enumerate(spreads):
        box, _, _, low_cap, high_cap, median, beyond = lines[7 * k: 7 * k + 7]
        assert median.get_ydata()[0] == pytest.approx(np.median(errors))
        p5, p95 = np.percentile(errors, [5, 95])   # the whiskers end at the runs farthest out within these
        assert low_cap.get_ydata()[0] == errors[errors >= p5].min()
        assert high_cap.get_ydata()[0] == errors[errors <= p95].max()
        assert (box.get_ydata().min(), box.get_ydata().max()) == pytest.approx(tuple(np.percentile(errors, [25, 75])))
        assert sorted(beyond.get_ydata()) == pytest.approx(list(errors[(errors < p5) | (errors > p95)]))
    path = write_study_figure(rows, groups, tmp_path / "study.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
