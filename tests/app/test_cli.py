"""The orchestrator command: exit codes and one-line errors."""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fmu_factory import chain_system
from truckapp.cli import main
from orchestrator.results import read_csv

pytestmark = pytest.mark.fmu


def run(capsys, *argv):
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_build_lists_the_fmus_and_the_ssp_archives(capsys, built_fmus):
    code, out, _ = run(capsys, "build")
    assert code == 0
    files = [line.rsplit("/", 1)[-1] for line in out.split()]
    systems = ["day_assisted", "day_unassisted", "night_assisted"]
    assert files == [f"{m}.fmu" for m in built_fmus] + [f"{s}{flat}.ssp" for s in systems for flat in ("", ".flat")]


def test_run_an_ssp_records_what_is_asked(capsys, built_fmus, tmp_path):
    code, out, _ = run(capsys, "run", "ssp_models/night_assisted.ssd", "--stop-time", "1", "--record",
                       "TruckKinematics.x", "--record", "Inattention.i_p", "--out", str(tmp_path))
    assert code == 0 and "night_assisted: 50 steps to t = 1 s" in out
    assert (tmp_path / "night_assisted.csv").read_text().splitlines()[0] == '"time","TruckKinematics.x","Inattention.i_p"'


def test_run_an_ssp_archive(capsys, built_fmus, tmp_path):
    from truckapp.systems import pack_systems

    archive = pack_systems(tmp_path)["day_unassisted"]
    code, out, _ = run(capsys, "run", str(archive), "--stop-time", "0.5", "--out", str(tmp_path))
    assert code == 0 and "RMS path error" in out  # the truck system: a KPI table


def test_info(capsys, built_fmus):
    code, out, _ = run(capsys, "info", "ssp_models/day_unassisted.ssd")
    assert code == 0
    assert "AssistController.assist_enabled = False" in out
    assert "TruckKinematics.u -> Driver.u" in out
    assert "experiment: start 0 s, stop 120 s, step 0.02 s" in out


def test_info_into_a_closed_pipe_is_no_error(built_fmus):
    # `orchestrator info SSP | head -1`: the reader leaves before the listing is written
    child = subprocess.Popen([sys.executable, "-m", "truckapp.cli", "info", "ssp_models/day_unassisted.ssd"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    child.stdout.close()
    assert child.wait(timeout=60) == 0
    assert child.stderr.read() == b""


def test_simulate_writes_the_result(capsys, built_fmus, tmp_path):
    out_csv = tmp_path / "truck.csv"
    code, out, _ = run(capsys, "simulate", str(built_fmus["TruckKinematics"]), "--set", "u0=10",
                       "--stop-time", "1", "--out", str(out_csv))
    assert code == 0 and "50 steps" in out
    header, first, second = out_csv.read_text().splitlines()[:3]
    assert header.startswith('"time","x","y"')
    x_after_one_step = 1.5 + 10.0 * 2.0 * (1.0 - math.exp(-0.02 / 2.0))  # speed lag of 2 s from 10 m/s to 0
    assert float(second.split(",")[1]) == pytest.approx(x_after_one_step, rel=1e-12)


def test_run_on_a_track_of_ones_own(capsys, built_fmus, tmp_path):
    # a straight road that starts far from the origin, heading 30 deg: the truck starts on it and stays
    heading = math.radians(30.0)
    points = [(100.0 + s * math.cos(heading), -40.0 + s * math.sin(heading)) for s in range(0, 600, 2)]
    road = tmp_path / "road.csv"
    road.write_text("x,y\n" + "".join(f"{x!r},{y!r}\n" for x, y in points))
    code, out, _ = run(capsys, "run", "ssp_models/day_assisted.ssd", "--track", str(road), "--stop-time", "5",
                       "--out", str(tmp_path))
    assert code == 0
    result = read_csv(tmp_path / "day_assisted.csv")
    assert (result["TruckKinematics.x_rear"][0], result["TruckKinematics.y_rear"][0]) == pytest.approx((100.0, -40.0))
    assert result["TruckKinematics.theta"][0] == pytest.approx(heading, abs=1e-12)
    assert np.max(np.abs(result["AssistController.lateral_error"])) < 1e-9
    driven = np.trapezoid(result["TruckKinematics.u"], result["time"])
    assert result["AssistController.progress"][-1] == pytest.approx(1.5 + driven, rel=1e-4)  # h is 1.5 m ahead


@pytest.mark.parametrize("argv, message", [
    (["simulate", "missing.fmu"], "missing.fmu: no such FMU file"),
    (["simulate", "{TruckKinematics}", "--set", "nope=1"], "no variable 'nope'"),
    (["simulate", "{TruckKinematics}", "--set", "x=1"], "variable 'x' is an output"),
    (["simulate", "{TruckKinematics}", "--set", "u0"], "--set 'u0': expected NAME=VALUE"),
    (["simulate", "{TruckKinematics}", "--set", "u0=fast"], "'u0': 'fast' is not a valid Real"),
    (["simulate", "{TruckKinematics}", "--set", "u0=1e400"], "'u0': '1e400' is outside the range of an FMI Real"),
    (["simulate", "{TruckKinematics}", "--set", "u0=1", "--set", "u0=2"], "u0 is given a value twice (1 first)"),
    (["simulate", "{TruckKinematics}", "--step", "0"], "the step must be positive"),
    (["simulate", "{TruckKinematics}", "--stop-time", "-1"], "the stop time must be after the start time"),
    (["simulate", "{TruckKinematics}", "--set", "max_speed=-3"], "parameter 'max_speed' = -3 m/s is outside"),
    (["run", "missing.ssd"], "missing.ssd: no such file"),
    (["run", "ssp_models/day_assisted.ssd", "--set", "Driver.nope=1"], "has no variable 'nope'"),
    (["run", "ssp_models/day_assisted.ssd", "--step", "0"], "the macro step must be positive"),
    (["run", "ssp_models/day_assisted.ssd", "--track", "nope.csv"], "--track: track 'nope.csv' is neither a built-in"),
    (["run", "ssp_models/day_assisted.ssd", "--stop-time", "-5"], "must be after the start time"),
    (["run", "ssp_models/day_assisted.ssd", "--set", "AssistController.w_y=2", "--stop-time", "1"],
     "initialization failed: AssistController: fmi2GetReal returned fatal at t = 0 s (parameter 'w_y' = 2 is outside"),
])
def test_bad_input_is_one_line_and_exit_2(built_fmus, argv, message, tmp_path):
    # in a child process: an FMU that refused its parameters failed fatally, and pythonfmu
    # leaves a process that instantiates it again unsafe; in a folder of its own, where the
    # partial results of the runs that fail are written (out/ by default)
    root = Path(__file__).resolve().parents[2]
    argv = [str(root / a) if a.startswith("ssp_models/") else a.format(**{m: str(p) for m, p in built_fmus.items()})
            for a in argv]
    earlier = {name: tmp_path / "out" / name for name in ("day_assisted.csv", "TruckKinematics.csv")}
    for path in earlier.values():   # the results of earlier runs, which bad input must not cost
        path.parent.mkdir(exist_ok=True)
        path.write_text("an earlier run")
    child = subprocess.run([sys.executable, "-m", "truckapp.cli", *argv], capture_output=True, text=True, cwd=tmp_path)
    assert child.returncode == 2, child.stderr
    assert child.stderr.count("\n") == 1 and child.stderr.startswith("orchestrator: error: ")
    assert message in child.stderr
    assert all(path.read_text() == "an earlier run" for path in earlier.values())


def broken_ssd(tmp_path, change):
    """ssp_models/day_assisted.ssd with one change, written next to a link to its parameter files."""
    import dataclasses

    from truckapp.systems import SSP_MODELS
    from orchestrator.ssp import LinearTransformation, read_system
    from orchestrator.ssp_writer import write_ssd

    system = read_system(SSP_MODELS / "day_assisted.ssd")
    fmus = (SSP_MODELS.parent / "build" / "fmus").resolve()
    components = tuple(dataclasses.replace(c, source=str(fmus / Path(c.source).name)) for c in system.components)
    system = system.with_root(elements=components)
    if change == "missing fmu":
        system = system.with_root(elements=tuple(
            dataclasses.replace(c, source=str(fmus / "Gone.fmu")) if c.name == "Driver" else c for c in components))
    elif change == "type mismatch":
        system = system.with_root(connections=tuple(
            dataclasses.replace(k, start_element="Inattention", start_connector="i_p")
            if k.end == "SteeringFeedback.warning" else k for k in system.connections))
    elif change == "overflow":
        system = system.with_root(connections=tuple(
            dataclasses.replace(k, transformation=LinearTransformation(factor=1e308))
            if k.end == "AssistController.x" else k for k in system.connections))
    (tmp_path / "parameters").symlink_to(SSP_MODELS / "parameters")
    return write_ssd(system, tmp_path / f"{change.replace(' ', '_')}.ssd")


def child(*argv):
    return subprocess.run([sys.executable, "-m", "truckapp.cli", *argv], capture_output=True, text=True,
                          cwd=Path(__file__).resolve().parents[2])


@pytest.mark.parametrize("change, message", [
    ("missing fmu", "component 'Driver': FMU"),
    ("type mismatch", "connection Inattention.i_p -> SteeringFeedback.warning: connects a Real to a Boolean"),
])
def test_bad_system_is_one_line_and_exit_2(built_fmus, tmp_path, change, message):
    result = child("run", str(broken_ssd(tmp_path, change)), "--stop-time", "1", "--out", str(tmp_path))
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and message in result.stderr


@pytest.mark.parametrize("option, value, message", [
    ("--w", "2", "--w 2: must lie in (0, 2)"),
    ("--w", "nan", "--w nan: must lie in (0, 2)"),
    ("--step", "0", "--step 0: must be positive and finite"),
    ("--step", "inf", "--step inf: must be positive and finite"),
    ("--speed", "-1", "--speed -1: must be positive and finite"),
])
def test_stability_names_the_option_at_fault(capsys, tmp_path, option, value, message):
    code, out, err = run(capsys, "stability", option, value, "--out", str(tmp_path))
    assert (code, out, err) == (2, "", f"orchestrator: error: {message}\n")


def test_the_projects_command_has_every_command_of_the_engine():
    from orchestrator.cli import ENGINE_COMMANDS
    from truckapp.cli import COMMANDS

    ours = [c.name for c in COMMANDS]
    assert [c.name for c in ENGINE_COMMANDS if c.name not in ours] == []   # flatten was missing
    assert len(set(ours)) == len(ours)


def test_flatten_through_the_projects_command(built_fmus, tmp_path):
    from orchestrator.ssp import read_system
    from truckapp.systems import SSP_MODELS

    result = child("flatten", "ssp_models/day_assisted.ssd", "--out", str(tmp_path / "flat.ssd"))
    assert result.returncode == 0, result.stderr
    with read_system(tmp_path / "flat.ssd") as flat, read_system(SSP_MODELS / "day_assisted.ssd") as system:
        assert sorted(c.name for c in flat.components) == sorted(c.name for c in system.components)
        names = {c.name for c in system.components}

        def between_fmus(structure):
            return {(k.start_element, k.start_connector, k.end_element, k.end_connector) for k in structure.connections
                    if k.start_element in names and k.end_element in names}
        assert between_fmus(flat) == between_fmus(system) and len(between_fmus(flat)) == len(flat.connections) == 23


@pytest.mark.parametrize("seeds", ["0", "-3"])
def test_a_study_without_seeds_is_refused(tmp_path, seeds):
    result = child("study", "--seeds", seeds, "--out", str(tmp_path))
    assert (result.returncode, result.stderr) == (2, f"orchestrator: error: --seeds {seeds}: a study needs at least "
                                                     f"one driver seed\n")
    assert not list(tmp_path.iterdir())   # refused before anything ran


def test_failing_run_is_one_line_exit_1_and_keeps_its_results(built_fmus, tmp_path):
    result = child("run", str(broken_ssd(tmp_path, "overflow")), "--stop-time", "1", "--out", str(tmp_path))
    assert result.returncode == 1 and result.stderr.count("\n") == 1
    assert "became" in result.stderr and "at t = 0.02 s" in result.stderr
    assert "day_assisted.partial.csv" in result.stderr
    assert not (tmp_path / "day_assisted.csv").exists()   # only a complete run has the result's own name
    assert (tmp_path / "day_assisted.partial.csv").read_text().count("\n") == 2  # header and t = 0


def test_run_a_system_of_someone_elses_fmus(tmp_path):
    # plain pythonfmu builds, none of this project's glue: the master is generic
    chain_system(tmp_path)
    result = child("run", str(tmp_path / "chain.ssd"), "--step", "0.125", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert "foreign: 8 steps to t = 1 s" in result.stdout and "RMS path error" not in result.stdout
    run_result = read_csv(tmp_path / "foreign.csv")
    t = np.arange(9) * 0.125
    np.testing.assert_array_equal(run_result["time"], t)
    np.testing.assert_array_equal(run_result["clock.y"], t)
    # the FMU declares no output dependencies, so y may depend on u: the master reads clock first,
    # and the doubler's y (computed in do_step) is 2 u of the step before
    np.testing.assert_array_equal(run_result["gain.y"], np.concatenate([[0.0], 2.0 * t[:-1]]))


def test_set_wins_over_track(built_fmus, tmp_path, capsys):
    code, _, _ = run(capsys, "run", "ssp_models/day_assisted.ssd", "--track", "straight", "--set",
                     "TruckKinematics.y0=2.0", "--stop-time", "0.1", "--record", "TruckKinematics.y_rear",
                     "--out", str(tmp_path))
    assert code == 0
    assert read_csv(tmp_path / "day_assisted.csv")["TruckKinematics.y_rear"][0] == 2.0   # the track says 0


def test_the_main_job_at_small_size_writes_results_kpis_and_figures(built_fmus, tmp_path, capsys):
    code, out, _ = run(capsys, "run", "--stop-time", "2", "--out", str(tmp_path))
    assert code == 0
    assert "day_unassisted: 100 steps to t = 2 s" in out and "day_assisted: 100 steps to t = 2 s" in out
    assert [line.split()[0] for line in out.splitlines() if line.startswith("day_")][-2:] == ["day_unassisted",
                                                                                          "day_assisted"]
    figures = sorted(p.name for p in (tmp_path / "figures").glob("*.png"))
    assert figures == ["fig10_paths.png", "fig11_inattention.png", "fig12_steering_wheel.png", "fig13_speed.png",
                       "fig14_path_error.png", "steering_torque.png"]
    assert f"replay: {tmp_path / 'view.html'}" in out
    page = (tmp_path / "view.html").read_text()
    assert '"name":"day_unassisted"' in page and '"name":"day_assisted"' in page


def test_the_main_job_on_an_opendrive_road_keeps_the_truck_in_its_lane(built_fmus, tmp_path, capsys):
    from truckassist.tracks import lane_margin

    road = Path(__file__).resolve().parents[1] / "data" / "opendrive" / "curves.xodr"   # clothoids, R 100-200 m
    code, out, _ = run(capsys, "run", "--track", str(road), "--stop-time", "50", "--out", str(tmp_path))
    assert code == 0
    assisted, unassisted = read_csv(tmp_path / "day_assisted.csv"), read_csv(tmp_path / "day_unassisted.csv")
    margin = lane_margin(3.07, 2.55)   # the file's lane, the truck's width
    assert not assisted["AssistController.out_of_lane"].any()
    assert np.abs(assisted["AssistController.lateral_error"]).max() < margin
    # the file's lane width reached the controller: out of lane exactly where the error passes its margin
    np.testing.assert_array_equal(unassisted["AssistController.out_of_lane"],
                                  np.abs(unassisted["AssistController.lateral_error"]) > margin)
    assert unassisted["AssistController.out_of_lane"].any()
    assert assisted["AssistController.progress"][-1] > 700.0   # over its curves: most of its 1150 m driven


def test_the_study_at_small_size(built_fmus, tmp_path):
    result = child("study", "--seeds", "2", "--stop-time", "2", "--workers", "2", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    table = (tmp_path / "study.md").read_text().splitlines()
    assert [line.split("|")[1:4] for line in table[2:]] == [[" day ", " off ", " 2 "], [" day ", " on ", " 2 "],
                                                             [" night ", " off ", " 2 "], [" night ", " on ", " 2 "]]
    assert (tmp_path / "study.png").stat().st_size > 10_000


def test_an_fmu_next_to_another_copy_of_the_core_refuses_to_run(built_fmus, tmp_path):
    # a Driver.fmu whose fingerprint says it bundles another truckassist than the one this process imported
    import zipfile

    fmu = tmp_path / "Driver.fmu"
    with zipfile.ZipFile(built_fmus["Driver"]) as source, zipfile.ZipFile(fmu, "w") as target:
        for info in source.infolist():
            data = source.read(info)
            if info.filename == "resources/fingerprint.txt":
                data = b"truckassist=0000\n" + b"".join(line + b"\n" for line in data.splitlines()[1:])
            target.writestr(info, data)
    code = ("import truckassist, sys\n"
            "from orchestrator.single import SingleRun, simulate_single\n"
            f"simulate_single({str(fmu)!r}, SingleRun(stop_time=0.1))\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert "OrchestratorError" in result.stderr and "fmi2Instantiate failed" in result.stderr
    assert "this FMU bundles another version of truckassist/truckfmu than the one already imported" in result.stderr
