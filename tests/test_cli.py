"""The orchestrator command: exit codes and one-line errors."""
import math

import pytest

from orchestrator.cli import main

pytestmark = pytest.mark.fmu


def run(capsys, *argv):
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_build_lists_the_five_fmus(capsys, built_fmus):
    code, out, _ = run(capsys, "build")
    assert code == 0
    assert [line.rsplit("/", 1)[-1] for line in out.split()] == [f"{m}.fmu" for m in built_fmus]


def test_simulate_writes_the_result(capsys, built_fmus, tmp_path):
    out_csv = tmp_path / "truck.csv"
    code, out, _ = run(capsys, "simulate", str(built_fmus["TruckKinematics"]), "--set", "u0=10",
                       "--stop-time", "1", "--out", str(out_csv))
    assert code == 0 and "50 steps" in out
    header, first, second = out_csv.read_text().splitlines()[:3]
    assert header.startswith('"time","x","y"')
    x_after_one_step = 1.5 + 10.0 * 2.0 * (1.0 - math.exp(-0.02 / 2.0))  # speed lag of 2 s from 10 m/s to 0
    assert float(second.split(",")[1]) == pytest.approx(x_after_one_step, rel=1e-12)


@pytest.mark.parametrize("argv, message", [
    (["simulate", "missing.fmu"], "missing.fmu: no such FMU file"),
    (["simulate", "{TruckKinematics}", "--set", "nope=1"], "no variable 'nope'"),
    (["simulate", "{TruckKinematics}", "--set", "x=1"], "variable 'x' is an output"),
    (["simulate", "{TruckKinematics}", "--set", "u0"], "--set 'u0': expected NAME=VALUE"),
    (["simulate", "{TruckKinematics}", "--set", "u0=fast"], "'fast' is not a valid Real for 'u0'"),
    (["simulate", "{TruckKinematics}", "--step", "0"], "the step must be positive"),
    (["simulate", "{TruckKinematics}", "--stop-time", "-1"], "the stop time must be after the start time"),
    (["simulate", "{TruckKinematics}", "--set", "max_speed=-3"], "parameter 'max_speed' = -3 m/s is outside"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, built_fmus, argv, message):
    argv = [a.format(**{m: str(p) for m, p in built_fmus.items()}) for a in argv]
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("orchestrator: error: ")
    assert message in err
