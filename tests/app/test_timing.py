"""T0 is one fact: eq. 8-10 use the step the controller is stepped with, in the project's runs and in any tool."""
import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestrator.execution import RunConfig, simulate
from orchestrator.observer import Recorder
from orchestrator.results import read_csv
from truckapp.cli import main
from truckapp.stability import FULL_INATTENTION, LoopPoint, verification_config
from truckapp.system import SCENARIOS, Scenario, simulate_system
from truckapp.systems import structure_for
from truckassist.controller import AssistController, ControllerInputs
from truckassist.model import DEFAULT_STEP
from truckassist.path import tracking_errors

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[2]
DAY = ROOT / "ssp_models" / "day_assisted.ssd"


def assert_equal_runs(result, reference):
    assert len(result) == len(reference)
    for column in reference.dtype.names:
        np.testing.assert_allclose(result[column].astype(float), reference[column].astype(float), rtol=1e-9,
                                   atol=1e-9, err_msg=column)


def with_sample_time(config, sample_time):
    return config.replace(controller=dataclasses.replace(config.controller, sample_time=sample_time))


def test_a_run_at_another_step_uses_that_step_as_t0(built_fmus, tmp_path, capsys):
    assert main(["run", str(DAY), "--step", "0.05", "--stop-time", "8", "--out", str(tmp_path)]) == 0
    assert "warning" not in capsys.readouterr().err  # the application passed T0 to the controller
    reference = simulate_system(with_sample_time(SCENARIOS["day_assisted"].config, 0.05), 8.0, 0.05)
    assert_equal_runs(read_csv(tmp_path / "day_assisted.csv"), reference)


def test_any_tool_stepping_at_another_step_gets_a_warning_and_t0_from_the_first_step(built_fmus, tmp_path):
    # the engine alone knows nothing of sample_time: the FMU says what it did through the FMI logger
    child = subprocess.run([sys.executable, "-m", "orchestrator", "run", str(DAY), "--step", "0.05", "--stop-time",
                            "4", "--out", str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert child.returncode == 0, child.stderr
    warnings = [line for line in child.stderr.splitlines() if line.startswith("orchestrator: warning: ")]
    assert warnings == ["orchestrator: warning: AssistController: the first step is 0.05 s but the command at the "
                        "start was computed with sample_time = 0.02 s; T0 of eq. 8-10 is 0.05 s from now on (set "
                        "sample_time to the step to have it from the start)"]
    result = read_csv(tmp_path / "day_assisted.csv")
    assert_equal_runs(result, simulate_system(SCENARIOS["day_assisted"].config, 4.0, 0.05))
    # the truck starts on the path, so the first command does not depend on T0 either: the run equals one told
    # T0 = 0.05 s from the start (a controller that kept 0.02 s would pull 2.5 times harder from the first error on)
    told = simulate_system(with_sample_time(SCENARIOS["day_assisted"].config, 0.05), 4.0, 0.05)
    assert result["AssistController.lateral_error"][0] == 0.0
    assert_equal_runs(result, told)


def test_an_fmu_left_at_the_default_sample_time_computes_the_second_command_with_the_step(built_fmus, tmp_path):
    # an initial offset, so that every command depends on T0
    child = subprocess.run([sys.executable, "-m", "orchestrator", "run", str(DAY), "--step", "0.05", "--stop-time",
                            "1", "--set", "TruckKinematics.y0=0.3", "--out", str(tmp_path)], capture_output=True,
                           text=True, cwd=ROOT)
    assert child.returncode == 0, child.stderr
    r = read_csv(tmp_path / "day_assisted.csv")
    controller = AssistController(SCENARIOS["day_assisted"].config.controller)

    def command(k, sample_time):
        inputs = ControllerInputs(*(float(r[f"TruckKinematics.{n}"][k]) for n in ("x", "y", "theta")),
                                  float(r["Inattention.i_p"][k]), float(r["Driver.u_h"][k]), float(r["Driver.omega_h"][k]))
        errors = tracking_errors(controller.path, inputs.x, inputs.y, inputs.theta)
        return controller.command(errors, inputs, sample_time)[1]

    assert r["AssistController.omega_ref"][0] == pytest.approx(command(0, 0.02), abs=1e-12)   # sample_time
    assert r["AssistController.omega_ref"][1] == pytest.approx(command(1, 0.05), abs=1e-12)   # the step
    assert abs(command(1, 0.02) - command(1, 0.05)) > 1e-3


def test_a_sample_time_other_than_the_step_is_refused_unless_asked_for(built_fmus, tmp_path):
    argv = ["run", str(DAY), "--step", "0.05", "--stop-time", "1", "--set", "AssistController.sample_time=0.02",
            "--out", str(tmp_path)]
    refused = subprocess.run([sys.executable, "-m", "truckapp.cli", *argv], capture_output=True, text=True, cwd=ROOT)
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1
    assert ("AssistController.sample_time = 0.02 s differs from the macro step 0.05 s" in refused.stderr
            and "--allow-step-mismatch" in refused.stderr)
    asked = subprocess.run([sys.executable, "-m", "truckapp.cli", *argv, "--allow-step-mismatch"], capture_output=True,
                           text=True, cwd=ROOT)
    assert asked.returncode == 0, asked.stderr
    assert "warning: AssistController: the first step is 0.05 s" in asked.stderr


def test_stability_and_a_cosimulation_at_another_step_agree_on_the_decay(built_fmus, tmp_path, capsys):
    point = LoopPoint(w=0.1, step=0.05, speed=20.0)
    assert main(["stability", "--w", "0.1", "--step", "0.05", "--speed", "20", "--out", str(tmp_path)]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("full loop, exact arcs"))
    dominant = max(float(p) for p in re.findall(r"-?\d\.\d{4}", line))
    # the controller left at the FMU's default sample_time: it takes T0 from the step it is stepped with
    config = verification_config(point, 0.01, euler=False)
    config = with_sample_time(config, DEFAULT_STEP)
    recorder = Recorder(["AssistController.lateral_error"])
    simulate(structure_for("stability", Scenario(config, 3.0, point.step), FULL_INATTENTION), RunConfig(), [recorder])
    e = recorder.result["AssistController.lateral_error"]
    ratio = e[21:31] / e[20:30]  # the faster pole (0.29 per step) has died out by then
    assert ratio == pytest.approx(dominant, rel=2e-3)
    assert dominant == pytest.approx(0.9055, abs=1e-4)
