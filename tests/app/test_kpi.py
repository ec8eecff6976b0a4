"""The KPIs of a run, against values worked out by hand."""
import math
import re

import numpy as np
import pytest

from truckapp.kpi import REQUIRED_COLUMNS, kpi_metrics, kpi_table, run_kpis


def result(**columns):
    names = ["time", *REQUIRED_COLUMNS]
    data = np.zeros(len(columns["time"]), dtype=[(n, "?" if n.endswith(("out_of_lane", "warning")) else "f8")
                                                   for n in names])
    for name, values in columns.items():
        data[name] = values
    return data


HAND = result(**{"time": [0.0, 0.5, 1.0, 1.5], "AssistController.lateral_error": [0.0, 0.3, -0.4, 0.1],
                 "AssistController.out_of_lane": [False, True, True, False], "TruckKinematics.u": [10.0, 10.0, 20.0, 20.0],
                 "TruckKinematics.omega": [0.0, 0.1, -0.2, 0.0], "Inattention.i_p": [0.0, 0.5, 1.0, 0.5],
                 "Inattention.warning": [False, True, True, False]})


def test_kpis_of_a_run_worked_out_by_hand():
    k = run_kpis(HAND)
    assert k.rms_path_error == pytest.approx(math.sqrt((0.09 + 0.16 + 0.01) / 4), rel=1e-12)
    assert k.max_path_error == pytest.approx(0.4)
    assert k.time_out_of_lane == pytest.approx(1.0)          # two samples of 0.5 s
    assert k.max_lateral_acceleration == pytest.approx(4.0)  # |20 x -0.2|
    assert k.mean_inattention == pytest.approx(0.5)
    assert k.warnings == 1                                    # raised once, held for two samples


def test_a_sample_out_of_lane_counts_one_step_and_a_run_of_one_sample_none():
    two = result(**{**{n: HAND[n][:2] for n in HAND.dtype.names}, "AssistController.out_of_lane": [True, True]})
    assert run_kpis(two).time_out_of_lane == pytest.approx(1.0)   # two samples 0.5 s apart
    one = result(**{**{n: HAND[n][1:2] for n in HAND.dtype.names}})
    assert one["AssistController.out_of_lane"][0] and run_kpis(one).time_out_of_lane == 0.0


def test_a_warning_raised_twice_and_one_at_the_start_count_as_raised():
    k = run_kpis(result(**{**{n: HAND[n] for n in HAND.dtype.names},
                           "Inattention.warning": [True, False, True, False]}))
    assert k.warnings == 2


def test_kpis_of_another_system_are_none_and_say_what_is_missing():
    other = np.zeros(3, dtype=[("time", "f8"), ("clock.y", "f8")])
    assert kpi_metrics(other) == {}
    with pytest.raises(ValueError, match="the result lacks AssistController.lateral_error"):
        run_kpis(other)


def test_the_table_shows_each_kpi_of_each_run():
    lines = kpi_table({"hand": run_kpis(HAND)}).splitlines()
    assert re.split(r"\s{2,}", lines[0]) == ["run", "RMS path error [m]", "max path error [m]", "out of lane [s]",
                                             "max lat. acc. [m/s2]", "mean i_p", "warnings"]
    ends = [[m.end() for m in re.finditer(r"\S+(?: \S+)*", line)] for line in lines]
    assert ends[0][1:] == ends[1][1:]   # each value right-aligned under its head
    assert lines[1].split() == ["hand", "0.255", "0.400", "1.00", "4.00", "0.500", "1"]
