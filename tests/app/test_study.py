"""The study's statistics: Wilson intervals, t intervals and the grouping of sweep rows."""
import math
from dataclasses import asdict

import numpy as np
import pytest

from truckapp.kpi import RunKpis
from truckapp.study import mean_interval, study_table, summarize, t_quantile, wilson_interval


@pytest.mark.parametrize("k, n, low, high", [
    (0, 100, 0.0, 0.0370),      # the rule of three's neighbour: 3.7 % at 95 %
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
