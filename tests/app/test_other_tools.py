"""The FMUs in other FMI tools: libcosim on the flat export of the SSP systems, and a plain C host.

libcosim reads one level of an SSD (no system connectors, the first binding of each
component), so it runs ``write_flat_ssd`` of each project system, while the orchestrator
runs the hierarchical SSD itself: the comparison covers the flattening too.
"""
import os
import shutil
import subprocess
from pathlib import Path

import fmpy
import numpy as np
import pytest

from truckapp.systems import SSP_MODELS, pack_systems
from orchestrator.execution import RunConfig, simulate
from orchestrator.observer import Recorder
from orchestrator.single import SingleRun, simulate_single
from orchestrator.ssp import read_system
from orchestrator.ssp_writer import write_flat_ssd
from truckapp.system import SCENARIOS

pytestmark = pytest.mark.fmu

STEPS = 150


def libcosim_run(ssp_path, steps, step_ns=None):
    """Output values of every component after each of ``steps`` steps, by libcosim (at the SSD's step, or
    ``step_ns`` nanoseconds)."""
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(ssp_path=str(ssp_path), step_size=step_ns)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    wanted = {}
    for info in execution.slave_infos():
        wanted[info.name.decode()] = (info.index, [
            (v.name.decode(), v.reference) for v in execution.slave_variables(info.index)
            if v.type == CosimVariableType.REAL.value and v.causality == CosimVariableCausality.OUTPUT.value])
    columns = {f"{c}.{n}": [] for c, (_, variables) in wanted.items() for n, _ in variables}
    for _ in range(steps):
        execution.step(1)
        for component, (index, variables) in wanted.items():
            values = observer.last_real_values(index, [r for _, r in variables])
            for (name, _), value in zip(variables, values):
                columns[f"{component}.{name}"].append(value)
    return {name: np.array(values) for name, values in columns.items()}


@pytest.fixture(scope="module")
def flat(built_fmus, tmp_path_factory):
    """name -> the flat export of each project system, as libcosim reads it."""
    folder = tmp_path_factory.mktemp("flat")
    return {name: write_flat_ssd(read_system(SSP_MODELS / f"{name}.ssd"), folder / f"{name}.ssd") for name in SCENARIOS}


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_libcosim_gives_the_orchestrators_trajectories(flat, name):
    ssd = SSP_MODELS / f"{name}.ssd"
    theirs = libcosim_run(flat[name], STEPS)
    recorder = Recorder()
    simulate(read_system(ssd), RunConfig(stop_time=STEPS * 0.02, algorithm="jacobi-delayed"), [recorder])
    ours = recorder.result
    assert len(theirs) == 34
    for column, values in theirs.items():
        # libcosim counts time in integer nanoseconds and passes each step as the difference of two
        # times in double, e.g. 0.70 - 0.68 = 0.020000000000000018 s: last-bit differences, which the
        # maximum over head yaw of the areas (some 500 m2) turns into a few 1e-9 m2 (1e-11 relative)
        np.testing.assert_allclose(values, ours[column][1:].astype(float), rtol=1e-11, atol=1e-9, err_msg=column)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_libcosim_equals_the_orchestrator_bit_for_bit_on_a_binary_step(flat, name):
    # at T0 = 1/64 s, exact in binary and in nanoseconds, libcosim passes the same step sizes as we do
    ssd = SSP_MODELS / f"{name}.ssd"
    theirs = libcosim_run(flat[name], 192, step_ns=15_625_000)
    recorder = Recorder()
    simulate(read_system(ssd), RunConfig(stop_time=3.0, step=1 / 64, algorithm="jacobi-delayed"), [recorder])
    ours = recorder.result
    for column, values in theirs.items():
        np.testing.assert_array_equal(values, ours[column][1:].astype(float), err_msg=column)


def test_libcosim_runs_the_ssp_archive(flat, tmp_path):
    archive = pack_systems(tmp_path)["day_assisted.flat"]
    from_archive = libcosim_run(archive, 50)
    from_ssd = libcosim_run(flat["day_assisted"], 50)
    for column, values in from_ssd.items():
        np.testing.assert_array_equal(from_archive[column], values, err_msg=column)


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    source = Path(__file__).parent / "c_host" / "fmi_host.c"
    binary = tmp_path_factory.mktemp("c_host") / "fmi_host"
    subprocess.run([os.environ.get("CC", "cc"), "-O2", "-o", str(binary), str(source), "-ldl"], check=True)
    return binary


def unzip(fmu_path, tmp_path) -> Path:
    return Path(fmpy.extract(str(fmu_path), str(tmp_path / "fmu")))


def run_in_c_host(c_host, fmu_path, unzipped, steps):
    """The C host on an unzipped FMU for ``steps`` steps of 0.02 s, printing every Real output;
    returns (the finished process, those outputs)."""
    md = fmpy.read_model_description(str(fmu_path))
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    run = subprocess.run([str(c_host), str(unzipped), md.coSimulation.modelIdentifier, md.guid, str(steps), "0.02",
                          *(str(v.valueReference) for v in outputs)],
                         capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"})  # no Python, no LD_PRELOAD
    return run, outputs


def assert_c_host_equals_the_orchestrator(run, outputs, fmu_path, steps):
    assert run.returncode == 0, run.stderr
    printed = np.array([[float(x) for x in line.split(",")] for line in run.stdout.splitlines()])
    expected = simulate_single(fmu_path, SingleRun(stop_time=steps * 0.02, step=0.02))  # the orchestrator's run
    np.testing.assert_array_equal(printed[:, 0], expected["time"])
    for i, v in enumerate(outputs, start=1):
        np.testing.assert_array_equal(printed[:, i], expected[v.name], err_msg=v.name)


def test_a_c_host_runs_the_fmu_without_any_set_up(c_host, fmu_path, tmp_path):
    unzipped = unzip(fmu_path, tmp_path)
    run, outputs = run_in_c_host(c_host, fmu_path, unzipped, 100)
    assert_c_host_equals_the_orchestrator(run, outputs, fmu_path, 100)
    # a call in a wrong state is refused with fmi2Error (3), with a message
    assert "doStep after terminate: 0, 3" in run.stderr
    assert "fmi2DoStep is not allowed in state 'terminated'" in run.stderr
    shutil.rmtree(unzipped, ignore_errors=True)


def _on_the_loader_path(soname: str) -> bool:
    listing = subprocess.run(["/sbin/ldconfig", "-p"], capture_output=True, text=True).stdout
    return any(line.strip().startswith(soname + " ") for line in listing.splitlines())


def test_a_c_host_on_a_machine_without_the_builds_python(c_host, built_fmus, tmp_path):
    # python_host.txt names a libpython that is not here: the shim takes the same version from the
    # loader's path (this machine's system Python) and the build's packages for numpy
    fmu_path = built_fmus["TruckKinematics"]
    unzipped = unzip(fmu_path, tmp_path)
    host_file = unzipped / "resources" / "python_host.txt"
    recorded = dict(line.split("=", 1) for line in host_file.read_text().splitlines())
    soname = Path(recorded["libpython"]).name
    if not _on_the_loader_path(soname):
        pytest.skip(f"no {soname} on this machine's loader path")
    host_file.write_text(f"libpython=/nowhere/lib/{soname}\nhome=/nowhere\npath={recorded['path']}\n")
    run, outputs = run_in_c_host(c_host, fmu_path, unzipped, 50)
    assert_c_host_equals_the_orchestrator(run, outputs, fmu_path, 50)


def test_a_c_host_without_any_python_gets_the_reason(c_host, built_fmus, tmp_path):
    fmu_path = built_fmus["TruckKinematics"]
    unzipped = unzip(fmu_path, tmp_path)
    (unzipped / "resources" / "python_host.txt").write_text("libpython=/nowhere/libpython9.99.so\nhome=/nowhere\n")
    run, _ = run_in_c_host(c_host, fmu_path, unzipped, 5)
    assert run.returncode != 0
    assert "cannot load libpython: neither /nowhere/libpython9.99.so nor libpython9.99.so" in run.stderr
