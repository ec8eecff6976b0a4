"""The main job's figures (Fig. 10-15) show the columns of the runs they are drawn from, in the units named."""
import numpy as np
import pytest

from truckapp.figures import (FIGURES, fig10_paths, fig11_inattention, fig12_steering, fig13_speed, fig14_path_error,
                              steering_torque, write_figures)
from truckapp.system import SCENARIOS, simulate_system
from truckassist.tracks import resolve_track


@pytest.fixture(scope="module")
def runs():
    """An unassisted and an assisted run's columns, each float column made distinct from every other (and the
    two runs from each other), so that a figure showing the wrong one, or the other run's, is seen."""
    template = simulate_system(SCENARIOS["day_unassisted"].config, 2.0, 0.02)
    made = []
    for run in (0, 1):
        result = template.copy()
        k = np.arange(len(result))
        for j, name in enumerate(result.dtype.names[1:]):
            if result.dtype[name].kind == "f":
                result[name] = 0.1 * (j + 1) + 0.01 * run + 1e-3 * np.sin(k / 7.0 + j)
        result["Inattention.warning"] = (k // 20) % 2 == run
        result["AssistController.progress"] = 3.0 * k * (1 + run)
        made.append(result)
    return tuple(made)


def curves(axes):
    return {line.get_label(): line.get_xydata() for line in axes.get_lines() if not line.get_label().startswith("_")}


def along_time(run, values):
    return np.column_stack([run["time"], values])


@pytest.mark.parametrize("draw, columns, scale", [
    (fig12_steering, {"driver": "Driver.steering_wheel_angle", "executed": "TruckKinematics.steering_wheel_angle"},
     180.0 / np.pi),
    (fig13_speed, {"driver's command u_h": "Driver.u_h", "truck u": "TruckKinematics.u",
                   "limit v_d": "AssistController.v_d"},
     3.6),
    (steering_torque, {"device torque": "SteeringFeedback.torque_device",
                       "guidance part": "SteeringFeedback.torque_guidance"}, 1.0),
    (fig11_inattention, {"i_p": "Inattention.i_p"}, 1.0),
], ids=["fig12", "fig13", "torque", "fig11"])
def test_a_figure_of_two_panels_shows_each_runs_columns(runs, draw, columns, scale):
    figure = draw(*runs)
    assert len(figure.axes) == 2 and [a.get_title(loc="left") for a in figure.axes] == ["assistant off", "assistant on"]
    for axes, run in zip(figure.axes, runs):
        shown = {line.get_label(): line.get_xydata() for line in axes.get_lines()}
        assert set(columns) <= set(shown)
        for label, column in columns.items():
            assert shown[label] == pytest.approx(along_time(run, scale * run[column]), rel=1e-12), label


def test_the_warnings_are_shaded_from_each_rise_to_the_next_sample_without_one(runs):
    figure = fig11_inattention(*runs)
    for axes, run in zip(figure.axes, runs):
        (shade,) = axes.collections
        assert shade.get_label() == "warning raised"
        # from 0 to 1, i_p's range
        assert all((p.vertices[:, 1].min(), p.vertices[:, 1].max()) == (0.0, 1.0) for p in shade.get_paths())
        spans = [(path.vertices[:, 0].min(), path.vertices[:, 0].max()) for path in shade.get_paths()]
        raised, t = run["Inattention.warning"], run["time"]
        rises = np.flatnonzero(raised & ~np.r_[False, raised[:-1]])
        falls = np.flatnonzero(~raised & np.r_[False, raised[:-1]])
        ends = [t[falls[falls > r][0]] if np.any(falls > r) else t[-1] for r in rises]
        assert np.array(spans) == pytest.approx(np.column_stack([t[rises], ends]))


def test_a_warning_of_one_sample_is_shaded_over_its_step():
    t = 0.5 * np.arange(8)
    run = np.zeros(8, dtype=[("time", "f8"), ("Inattention.i_p", "f8"), ("Inattention.warning", "?")])
    run["time"], run["Inattention.warning"] = t, [0, 0, 0, 1, 0, 0, 0, 0]
    (shade,) = fig11_inattention(run, run).axes[0].collections
    assert [(p.vertices[:, 0].min(), p.vertices[:, 0].max()) for p in shade.get_paths()] == [(1.5, 2.0)]


def test_the_path_error_figure_shows_both_runs_and_the_lane_margins(runs):
    off, on = runs
    figure = fig14_path_error(off, on, 0.6)
    (axes,) = figure.axes
    shown = curves(axes)
    assert shown["assistant off"] == pytest.approx(along_time(off, off["AssistController.lateral_error"]))
    assert shown["assistant on"] == pytest.approx(along_time(on, on["AssistController.lateral_error"]))
    margins = sorted(line.get_ydata()[0] for line in axes.get_lines() if line.get_label().startswith("_"))
    assert margins == [-0.6, 0.6]


def test_the_paths_figure_shows_the_road_ahead_and_each_executed_path_with_a_close_up(runs):
    off, on = runs
    figure = fig10_paths(off, on, "day")
    road = resolve_track("day")
    s = road.s[road.s <= max(off["AssistController.progress"].max(), on["AssistController.progress"].max()) + 20.0]
    x, y, _, _ = road.sample(s)
    k = int(np.argmax(np.abs(off["AssistController.lateral_error"])))   # where the unassisted run strays farthest
    panels = [a for a in figure.axes if a.get_title() in ("(a) assistant off", "(b) assistant on")]
    insets = [inset for a in panels for inset in a.child_axes]
    assert len(panels) == len(insets) == 2
    for axes, inset, run in zip(panels, insets, runs):
        shown = curves(axes)
        assert shown["desired path"] == pytest.approx(np.column_stack([x, y]))
        assert shown["executed (point h)"] == pytest.approx(np.column_stack([run["TruckKinematics.x"],
                                                                             run["TruckKinematics.y"]]))
        assert inset.get_xlim() == pytest.approx((off["TruckKinematics.x"][k] - 8.0, off["TruckKinematics.x"][k] + 8.0))
        assert inset.get_ylim() == pytest.approx((off["TruckKinematics.y"][k] - 8.0, off["TruckKinematics.y"][k] + 8.0))
        assert inset.get_title() == f"close-up at t = {off['time'][k]:.0f} s"
        road_near, executed_near = (line.get_xydata() for line in inset.get_lines())
        assert road_near == pytest.approx(shown["desired path"])
        assert executed_near == pytest.approx(shown["executed (point h)"])


def test_every_figure_is_written_under_its_name_into_a_new_folder_or_over_the_last(runs, tmp_path):
    write_figures(*runs, "day", tmp_path / "out" / "figures", 0.6)
    written = write_figures(*runs, "day", tmp_path / "out" / "figures", 0.6)   # a second main job, same folder
    assert [p.name for p in written] == list(FIGURES) and all(p.parent == tmp_path / "out" / "figures" for p in written)
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in written)
