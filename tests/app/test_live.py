"""Live mode without hardware: SDL's virtual joystick, UDP head yaw on the loopback address, dummy and Xvfb video."""
import math
import os
import shutil
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")   # before SDL starts in this process

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from orchestrator import RunFailed  # noqa: E402
from orchestrator.execution import RunConfig, simulate  # noqa: E402
from orchestrator.observer import Recorder  # noqa: E402
from orchestrator.ssp import read_system  # noqa: E402
from truckapp import AppError  # noqa: E402
from truckapp.cli import _one_step  # noqa: E402
from truckapp.systems import SSP_MODELS  # noqa: E402
from fine_eq5 import inattention_index  # noqa: E402
from truckassist.inattention import InattentionMonitor, InattentionParameters  # noqa: E402
from truckassist.vehicle import TruckParameters, point_ahead  # noqa: E402

pytest.importorskip("sdl2", reason="live mode needs pysdl2 (the test extra installs it)")

from truckapp.devices import (OPENTRACK_FORMAT, NoForceFeedback, OpenTrackReceiver, Wheel, effect_level,  # noqa: E402
                              sdl)
from truckapp.live import HeadConfig, LiveConfig, WheelConfig, drive, read_config  # noqa: E402

pytestmark = pytest.mark.fmu
T0 = 0.02


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ScriptedWheel(Wheel):
    """The virtual joystick, its axes set by ``script(t) -> (steering, throttle, brake)`` (raw, -32768..32767)
    before each read; read n happens at t = n T0. ``lose_at``: the device is unplugged at that read."""

    def __init__(self, script, lose_at=None):
        s = sdl()
        self.index = s.SDL_JoystickAttachVirtual(s.SDL_JOYSTICK_TYPE_WHEEL, 3, 0, 0)
        super().__init__(WheelConfig(device=str(self.index)))
        self.script, self.lose_at, self.reads = script, lose_at, 0

    def read(self):
        t = self.reads * T0
        if self.lose_at is not None and self.reads == self.lose_at:
            self.sdl.SDL_JoystickDetachVirtual(self.index)
        elif self.joystick:
            for axis, value in enumerate(self.script(t)):
                self.sdl.SDL_JoystickSetVirtualAxis(self.joystick, axis, int(value))
        self.reads += 1
        return super().read()

    def close(self):
        super().close()
        if self.sdl.SDL_JoystickIsVirtual(self.index):
            self.sdl.SDL_JoystickDetachVirtual(self.index)


class ScriptedHead(OpenTrackReceiver):
    """OpenTrack datagrams sent on the loopback address before each read: ``yaw_deg(t)``."""

    def __init__(self, yaw_deg):
        port = free_port()
        super().__init__("127.0.0.1", port)
        self.sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.port, self.yaw_deg, self.reads = port, yaw_deg, 0

    def read(self):
        yaw = self.yaw_deg(self.reads * T0)
        if yaw is not None:
            self.sender.sendto(struct.pack(OPENTRACK_FORMAT, 1.0, 2.0, 3.0, yaw, -4.0, 0.5), ("127.0.0.1", self.port))
        self.reads += 1
        return super().read()

    def close(self):
        super().close()
        self.sender.close()


class RecordingFeedback(NoForceFeedback):
    def __init__(self):
        self.torques = []

    def send(self, torque):
        self.torques.append(torque)


def live_drive(tmp_path, name="day_unassisted", wheel=None, head=None, feedback=None, view=None, stop_time=2.0,
               realtime=False, values=None):
    ssp = SSP_MODELS / f"{name}.ssd"
    values = _one_step(ssp, None, {"Driver.live": "true", **(values or {})}, False)
    devices = (wheel or ScriptedWheel(lambda t: (0, -32768, -32768)), head or ScriptedHead(lambda t: None),
               feedback or NoForceFeedback(), view)
    return drive(ssp, values, LiveConfig(), tmp_path, stop_time, devices=devices, realtime=realtime)


RELEASED = -32768   # a pedal at rest (calibration: -1 released, +1 pressed)


def test_a_step_of_the_wheel_reaches_the_truck_with_its_yaw_rate(built_fmus, tmp_path):
    raw = 6000
    started = time.perf_counter()
    done = live_drive(tmp_path, wheel=ScriptedWheel(lambda t: (raw if t >= 0.5 else 0, RELEASED, RELEASED)),
                      stop_time=1.5, realtime=True)
    elapsed = time.perf_counter() - started
    r = done.result
    phi = -raw / 32767.0 * math.radians(900.0) / 2.0   # right of the wheel's centre: a right turn, negative
    k = int(round(0.5 / T0))
    # sampled at t = 0.5 s, held over the next step: the Driver's output from t = 0.52 s on
    assert r["Driver.steering_wheel_angle"][k] == 0.0 and r["Driver.steering_wheel_angle"][k + 1] == pytest.approx(phi)
    truck = TruckParameters()
    later = r["time"] >= 1.0   # the truck's own lags have settled
    expected = r["TruckKinematics.u"][later] * np.tan(phi / truck.steering_ratio) / truck.wheelbase
    np.testing.assert_allclose(r["TruckKinematics.omega"][later], expected, rtol=1e-9)
    # paced: 75 steps of 20 ms take 1.5 s of wall time at least, every step's lateness measured
    assert elapsed >= 1.5 and len(done.pacing.lateness) == done.steps + 1 == 76
    assert "lateness median" in done.pacing.summary()


def test_head_yaw_sent_over_udp_raises_i_p_as_eq_5_says(built_fmus, tmp_path):
    done = live_drive(tmp_path, name="day_assisted", head=ScriptedHead(lambda t: 60.0 if t >= 1.0 else 0.0),
                      stop_time=2.0)
    r = done.result
    k = int(round(1.0 / T0)) + 1   # the datagram read at t = 1 s is the Driver's head yaw from the next step on
    assert r["Driver.head_yaw"][k - 1] == 0.0 and r["Driver.head_yaw"][k] == pytest.approx(math.radians(60.0))
    assert r["Inattention.i_p"][:k].max() < 0.1 and r["Inattention.i_p"][k:].min() > 0.5
    # i_p against eq. 5 evaluated independently (the road cut into 5 cm cells), from the recorded pose and head yaw
    monitor = InattentionMonitor(InattentionParameters())
    for j in (k - 1, k, k + 20, len(r) - 1):
        theta = float(r["TruckKinematics.theta"][j])
        eye = point_ahead(float(r["TruckKinematics.x_rear"][j]), float(r["TruckKinematics.y_rear"][j]), theta,
                          monitor.params.eye_offset)
        fine = inattention_index(monitor, eye, theta, float(r["Driver.head_yaw"][j]))
        assert r["Inattention.i_p"][j] == pytest.approx(fine, abs=0.01)


def test_the_recorded_trace_replays_to_the_same_trajectory(built_fmus, tmp_path):
    def wheel(t):
        return 4000 * math.sin(1.3 * t), (20000 if 0.5 < t < 1.5 else RELEASED), (30000 if t > 2.2 else RELEASED)
    feedback = RecordingFeedback()
    done = live_drive(tmp_path, name="day_assisted", wheel=ScriptedWheel(wheel), feedback=feedback,
                      head=ScriptedHead(lambda t: 40.0 * math.sin(2.0 * t)), stop_time=3.0)
    live = done.result
    assert live["Driver.u_h"].max() > live["Driver.u_h"][0] > live["Driver.u_h"][-1]   # throttle, then brake
    # the torque sent to the wheel each step is the device torque of that communication point
    np.testing.assert_array_equal(feedback.torques, live["SteeringFeedback.torque_device"])
    recorder = Recorder()
    with read_system(SSP_MODELS / "day_assisted.ssd") as system:
        simulate(system, RunConfig(stop_time=3.0, values={"Driver.replay_file": str(done.trace)}), [recorder])
    replay = recorder.result
    for column in ("TruckKinematics.x", "TruckKinematics.y", "TruckKinematics.theta", "Inattention.i_p",
                   "AssistController.u_ref", "Driver.omega_h"):
        np.testing.assert_array_equal(replay[column], live[column], err_msg=column)


def test_a_device_unplugged_midway_stops_cleanly_and_keeps_the_results(built_fmus, tmp_path):
    with pytest.raises(RunFailed) as caught:
        live_drive(tmp_path, wheel=ScriptedWheel(lambda t: (0, RELEASED, RELEASED), lose_at=50), stop_time=3.0)
    message = str(caught.value)
    assert message.startswith("the wheel 'Virtual Wheel' was disconnected at t = 1.00 s (results up to then in ")
    assert "\n" not in message
    partial = tmp_path / "live.partial.csv"
    assert str(partial) in message and not (tmp_path / "live.csv").exists()
    from orchestrator.results import read_csv

    rows = read_csv(partial)
    assert rows["time"][-1] == pytest.approx(1.0) and len(read_csv(tmp_path / "live_trace.csv")) == len(rows) == 51


def test_the_view_draws_road_and_truck(built_fmus, tmp_path):
    from truckapp.live_view import LiveView
    from truckapp.view import scene_of
    from truckassist.tracks import resolve_track

    view = LiveView(resolve_track("day"), scene_of("day"), (640, 480))
    live_drive(tmp_path, view=view, stop_time=0.2)   # closes the view
    view = LiveView(resolve_track("day"), scene_of("day"), (640, 480))
    pixels = view.render(sample_frame(), capture=True)
    view.close()
    assert_road_and_truck(pixels)


def sample_frame():
    """300 m down the day road, the head turned 25 deg left: road behind, road ahead in and out of the sector."""
    from truckapp.live_view import Frame
    from truckassist.tracks import resolve_track

    p = resolve_track("day").point_at(300.0)
    c, s = math.cos(p.heading), math.sin(p.heading)
    return Frame(12.0, p.x, p.y, p.heading, p.x + 1.5 * c, p.y + 1.5 * s, p.x + 1.5 * c, p.y + 1.5 * s,
                 math.radians(25.0), 0.6, True, 20.0, 18.0, 0.5)


def assert_road_and_truck(pixels):
    def share(rgb):
        return np.mean(np.all(np.abs(pixels.astype(int) - rgb) <= 2, axis=-1))
    assert share((128, 128, 128)) > 0.005          # road
    assert share((60, 200, 90)) > 0.005            # the visible road in the gaze sector
    assert 0.0005 < share((240, 160, 0)) < 0.05    # the truck
    assert np.all(pixels[2, 200] == (200, 0, 0))   # the warning's red frame


def test_the_window_under_xvfb_shows_road_and_truck(built_fmus, tmp_path):
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        if os.environ.get("REQUIRE_DISPLAY") == "1":
            pytest.fail("REQUIRE_DISPLAY=1 but no Xvfb (apt-get install xvfb)")
        pytest.skip("no Xvfb (apt-get install xvfb; .ci/run installs it)")
    display = f":{90 + os.getpid() % 9}"
    server = subprocess.Popen([xvfb, display, "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        socket_file = Path(f"/tmp/.X11-unix/X{display[1:]}")
        deadline = time.monotonic() + 30
        while not socket_file.exists() and server.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)   # the server listens once its socket is there
        assert socket_file.exists(), f"Xvfb {display} did not start (exit status {server.poll()})"
        script = (
            "import numpy as np\n"
            "from test_live import sample_frame\n"
            "from truckapp.live_view import LiveView\n"
            "from truckapp.view import scene_of\n"
            "from truckassist.tracks import resolve_track\n"
            "view = LiveView(resolve_track('day'), scene_of('day'), (640, 480))\n"
            "import sdl2; print(sdl2.SDL_GetCurrentVideoDriver().decode())\n"
            f"np.save({str(tmp_path / 'shot.npy')!r}, view.render(sample_frame(), capture=True))\n"
            "view.close()\n")
        env = {**os.environ, "DISPLAY": display, "SDL_VIDEODRIVER": "x11",
               "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent), str(Path(__file__).parents[1]),
                                              os.environ.get("PYTHONPATH", "")])}
        done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        assert done.stdout.strip() == "x11"
        assert_road_and_truck(np.load(tmp_path / "shot.npy"))
    finally:
        server.terminate()
        server.wait()


# ---- configuration ----

@pytest.mark.parametrize("text, message", [
    ("[wheel]\nsteering_axis = 'zero'\n", r"\[wheel\] steering_axis must be int, not 'zero'"),
    ("[wheel]\nsteer_axis = 0\n", r"\[wheel\] unknown key 'steer_axis' \(keys: device, steering_axis"),
    ("[pedals]\nx = 1\n", r"unknown table \[pedals\]"),
    ("[head]\nsource = 'mouse'\n", r"\[head\] source must be opentrack or keyboard, not 'mouse'"),
    ("[force_feedback]\nmax_torque = 0\n", r"\[force_feedback\] max_torque must be positive"),
    ("[wheel\n", r"not TOML"),
])
def test_a_bad_config_is_one_line_naming_file_table_and_key(tmp_path, text, message):
    path = tmp_path / "live.toml"
    path.write_text(text)
    with pytest.raises(AppError, match=message) as caught:
        read_config(path)
    assert "live.toml" in str(caught.value) and "\n" not in str(caught.value)


def test_the_written_default_config_reads_back_as_the_defaults(tmp_path):
    done = subprocess.run([sys.executable, "-m", "truckapp.cli", "live", "--write-config", str(tmp_path / "c.toml")],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert read_config(tmp_path / "c.toml") == LiveConfig()
    (tmp_path / "c.toml").write_text("[wheel]\ndevice = 'no such wheel'\n")
    done = subprocess.run([sys.executable, "-m", "truckapp.cli", "live", "--config", str(tmp_path / "c.toml"),
                           "--no-view", "--out", str(tmp_path)], capture_output=True, text=True,
                          env={**os.environ, "SDL_VIDEODRIVER": "dummy"})
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith("orchestrator: error: no wheel or joystick 'no such wheel'")


def test_a_config_that_cannot_be_written_is_one_line(tmp_path):
    target = tmp_path / "no such folder" / "c.toml"
    done = subprocess.run([sys.executable, "-m", "truckapp.cli", "live", "--write-config", str(target)],
                          capture_output=True, text=True)
    assert (done.returncode, done.stderr) == (2, f"orchestrator: error: --write-config {target}: cannot be written "
                                                 f"(No such file or directory)\n")


def test_a_system_without_a_driver_is_refused_with_one_line(tmp_path):
    from fmu_factory import chain_system

    ssd = chain_system(tmp_path)
    with pytest.raises(AppError, match=r"chain.ssd: no component 'Driver' to drive"):
        drive(ssd, {}, LiveConfig(), tmp_path, 1.0, devices=(None, None, None, None), step=0.125)


def test_the_force_feedback_level_is_clipped_to_the_device():
    assert effect_level(1.25, 2.5) == 16384 and effect_level(-2.5, 2.5) == -32767
    assert effect_level(9.0, 2.5) == 32767 and effect_level(-9.0, 2.5) == -32767


def test_opentrack_datagrams_give_the_latest_yaw_and_others_are_ignored():
    receiver = OpenTrackReceiver("127.0.0.1", free_port(), invert=True)
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            for yaw in (10.0, -20.0):
                sender.sendto(struct.pack(OPENTRACK_FORMAT, 0, 0, 0, yaw, 0, 0), ("127.0.0.1", receiver.socket.getsockname()[1]))
            sender.sendto(b"short", ("127.0.0.1", receiver.socket.getsockname()[1]))
        time.sleep(0.05)
        assert receiver.read() == pytest.approx(math.radians(20.0)) and receiver.datagrams == 2
    finally:
        receiver.close()
    assert HeadConfig().port == 4242
