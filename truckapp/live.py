"""``orchestrator live``: a person drives the co-simulation, paced to the wall clock at T0.

The Driver FMU runs in its live mode (``Driver.live``): its inputs ``live_steering_wheel_angle``,
``live_pedal`` and ``live_head_yaw`` are set between steps (:meth:`Execution.set_inputs
<orchestrator.execution.Execution.set_inputs>`) by :class:`LiveDrive`, an observer of the run
that, after each communication point t_k:

1. counts the step just made as an overrun when it took longer than T0 (and logs it);
2. reads the wheel and pedals (SDL), the head yaw (OpenTrack over UDP, or the keyboard)
   and sets the Driver's inputs for the next step;
3. sends the SteeringFeedback FMU's device torque to the wheel's force feedback;
4. draws a frame of the live view if one fits before the next step is due (a frame never
   delays a step; frames are dropped instead);
5. waits until the next step is due, at t_0 + k T0 on the wall clock, and measures how late
   it starts.

At the end it prints the median, p99 and largest lateness and the overruns. Every drive
is recorded: ``<out>/live.csv`` (the results), and ``<out>/live_trace.csv``, the Driver's
outputs as a trace its replay mode reads (``--set Driver.replay_file=...``), so that
``orchestrator run`` reruns the same drive with the assistant off and on; a replayed person
no longer reacts to the truck. Devices and their calibration come from a TOML file
(:func:`read_config`; ``orchestrator live --write-config FILE`` writes the defaults).
"""
from __future__ import annotations

import dataclasses
import statistics
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orchestrator import RunFailed
from orchestrator.execution import Execution, RunConfig
from orchestrator.observer import Observer, Recorder
from orchestrator.ssp import read_system

from . import AppError

__all__ = ["WheelConfig", "HeadConfig", "FeedbackConfig", "ViewConfig", "LiveConfig", "read_config", "LiveDrive",
           "Pacing", "write_trace", "DEFAULT_CONFIG"]

LIVE_INPUTS = ("Driver.live_steering_wheel_angle", "Driver.live_pedal", "Driver.live_head_yaw")
TRACE_OF = {"head_yaw": "Driver.head_yaw", "steering_wheel_angle": "Driver.steering_wheel_angle", "speed": "Driver.u_h"}


@dataclass(frozen=True)
class WheelConfig:
    device: str = "0"                # an index, or a part of the device's name
    steering_axis: int = 0
    steering_range: float = 900.0    # deg, lock to lock
    invert_steering: bool = False
    deadzone: float = 0.0            # of the axis, 0..1
    throttle_axis: int | None = 1    # none: no pedal
    brake_axis: int | None = 2
    pedal_released: float = -1.0     # the axis (-1..1) of a pedal at rest
    pedal_pressed: float = 1.0       # ... and pressed to the floor


@dataclass(frozen=True)
class HeadConfig:
    source: str = "opentrack"        # opentrack or keyboard
    host: str = "127.0.0.1"
    port: int = 4242
    invert_yaw: bool = False         # OpenTrack's yaw positive to the right: set true
    keyboard_yaw: float = 35.0       # deg the arrow keys turn the head


@dataclass(frozen=True)
class FeedbackConfig:
    enabled: bool = True
    max_torque: float = 2.5          # N m the wheel gives at full effect (a Logitech G920: about 2.3)


@dataclass(frozen=True)
class ViewConfig:
    enabled: bool = True
    width: int = 900
    height: int = 640


@dataclass(frozen=True)
class LiveConfig:
    wheel: WheelConfig = field(default_factory=WheelConfig)
    head: HeadConfig = field(default_factory=HeadConfig)
    force_feedback: FeedbackConfig = field(default_factory=FeedbackConfig)
    view: ViewConfig = field(default_factory=ViewConfig)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    return repr(value)


def default_config_text() -> str:
    """The defaults as a TOML file, with every key (``none`` written as a comment)."""
    lines = ["# orchestrator live: devices and calibration (every key optional)"]
    for table in dataclasses.fields(LiveConfig):
        lines.append(f"\n[{table.name}]")
        for f in dataclasses.fields(table.default_factory()):
            value = getattr(table.default_factory(), f.name)
            lines.append(f"{f.name} = {_toml_value(value)}" if value is not None else f"# {f.name} =   (none)")
    return "\n".join(lines) + "\n"


DEFAULT_CONFIG = LiveConfig()


def read_config(path: str | Path | None) -> LiveConfig:
    """The live configuration of a TOML file (tables wheel, head, force_feedback, view); defaults without one.

    Raises
    ------
    AppError
        One line naming the file, table and key: not TOML, an unknown table or key, a value of
        the wrong type, a head source other than opentrack or keyboard, a range that is not positive.
    """
    if path is None:
        return DEFAULT_CONFIG
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as e:
        raise AppError(f"live config '{path}': {e.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise AppError(f"live config '{path}': not TOML ({e})") from None
    tables = {f.name: f.default_factory for f in dataclasses.fields(LiveConfig)}
    built = {}
    for name, values in data.items():
        if name not in tables or not isinstance(values, dict):
            raise AppError(f"live config '{path}': unknown table [{name}] (tables: {', '.join(tables)})")
        kinds = {f.name: f.type for f in dataclasses.fields(tables[name]())}
        for key, value in values.items():
            if key not in kinds:
                raise AppError(f"live config '{path}': [{name}] unknown key '{key}' (keys: {', '.join(kinds)})")
            expected = kinds[key]
            ok = {"str": isinstance(value, (str, int)) and not isinstance(value, bool),
                  "int": isinstance(value, int) and not isinstance(value, bool),
                  "int | None": isinstance(value, int) and not isinstance(value, bool),
                  "float": isinstance(value, (int, float)) and not isinstance(value, bool),
                  "bool": isinstance(value, bool)}[expected]
            if not ok:
                raise AppError(f"live config '{path}': [{name}] {key} must be {expected.replace(' | None', '')}, "
                               f"not {value!r}")
        built[name] = tables[name](**{k: (str(v) if kinds[k] == "str" else v) for k, v in values.items()})
    config = LiveConfig(**built)
    if config.head.source not in ("opentrack", "keyboard"):
        raise AppError(f"live config '{path}': [head] source must be opentrack or keyboard, not '{config.head.source}'")
    for name, value in (("[wheel] steering_range", config.wheel.steering_range),
                        ("[force_feedback] max_torque", config.force_feedback.max_torque)):
        if not value > 0.0:
            raise AppError(f"live config '{path}': {name} must be positive, not {value!r}")
    return config


# ---- pacing -------------------------------------------------------------------------

@dataclass
class Pacing:
    """Lateness of every step against the wall clock, and the steps that took longer than T0."""
    step: float
    lateness: list[float] = field(default_factory=list)
    overruns: list[tuple[int, float, float]] = field(default_factory=list)   # (k, t, seconds it took)
    frames: int = 0
    frames_dropped: int = 0

    def summary(self) -> str:
        if not self.lateness:
            return "pacing: no step made"
        late = np.array(self.lateness) * 1000.0
        return (f"pacing at T0 = {self.step * 1000:g} ms over {len(late)} steps: lateness median "
                f"{statistics.median(late):.2f} ms, p99 {np.percentile(late, 99):.2f} ms, max {late.max():.2f} ms; "
                f"{len(self.overruns)} step(s) took longer than T0; {self.frames} frames drawn, "
                f"{self.frames_dropped} left out to keep the pace")


def wait_until(deadline: float) -> float:
    """Sleep, then spin for the last millisecond, until ``deadline`` (time.perf_counter); returns the time."""
    while True:
        now = time.perf_counter()
        remaining = deadline - now
        if remaining <= 0.0:
            return now
        if remaining > 0.0015:
            time.sleep(remaining - 0.001)


class LiveDrive(Observer):
    """The observer that paces a run and carries a person's inputs in and the torque out (module docstring).

    Parameters
    ----------
    wheel : object with ``read() -> (steering-wheel angle rad, pedal -1..1)``
    head : object with ``read() -> head yaw rad``
    feedback : object with ``send(torque N m)``
    view : :class:`~truckapp.live_view.LiveView` or None
    realtime : bool
        Pace to the wall clock (False: as fast as it goes, for tests and replays of scripts).
    log : file for the overrun lines (standard error)
    """

    VIEWED = ("TruckKinematics.x_rear", "TruckKinematics.y_rear", "TruckKinematics.theta", "TruckKinematics.x",
              "TruckKinematics.y", "AssistController.x_d", "AssistController.y_d", "Driver.head_yaw",
              "Inattention.i_p", "Inattention.warning", "TruckKinematics.u", "AssistController.v_d",
              "SteeringFeedback.torque_device")

    def __init__(self, wheel, head, feedback, view=None, realtime: bool = True, log=sys.stderr):
        self.wheel, self.head, self.feedback, self.view = wheel, head, feedback, view
        self.realtime, self.log = realtime, log
        self.pacing: Pacing | None = None

    def wants(self, execution) -> list[str]:
        return list(self.VIEWED)

    def prepare(self, execution) -> None:
        self.execution = execution

    def started(self, execution, times: np.ndarray) -> None:
        self.values = execution.values
        self.at = [execution.value_source(name)[0] for name in self.VIEWED]
        self.set_person = execution.inputs_setter(list(LIVE_INPUTS))
        self.pacing = Pacing(float(times[1] - times[0]) if len(times) > 1 else 0.0)
        self.origin = None

    def frame(self, t: float):
        from .live_view import Frame

        v = self.values[self.at]
        return Frame(t, *map(float, v[:9]), bool(v[9]), *map(float, v[10:]))

    def observed(self, k: int, t: float) -> None:
        now = time.perf_counter()
        pacing = self.pacing
        if self.origin is None:
            self.origin = now
        else:
            took = now - self.step_started
            if took > pacing.step:
                pacing.overruns.append((k, t, took))
                print(f"orchestrator: live: the step to t = {t:.2f} s took {took * 1000:.1f} ms, longer than "
                      f"T0 = {pacing.step * 1000:g} ms", file=self.log)
        try:
            angle, pedal = self.wheel.read()
        except RunFailed as e:   # a device lost
            raise type(e)(f"{e} at t = {t:.2f} s") from None
        self.set_person((angle, pedal, self.head.read()))
        self.feedback.send(float(self.values[self.at[-1]]))
        deadline = self.origin + k * pacing.step
        if self.view is not None:
            if self.view.wants_to_stop():
                self.execution.stop()
            if not self.realtime or k == 0 or deadline - time.perf_counter() > self.view.frame_cost + 0.001:
                self.view.render(self.frame(t))
                pacing.frames += 1
            else:
                pacing.frames_dropped += 1
        started = wait_until(deadline) if self.realtime else time.perf_counter()
        pacing.lateness.append(max(started - deadline, 0.0) if self.realtime else 0.0)
        self.step_started = started

    def finished(self, k_last: int, error) -> None:
        for device in (self.wheel, self.head, self.feedback, self.view):
            if device is not None and hasattr(device, "close"):
                device.close()


def write_trace(result: np.ndarray, path: Path) -> Path:
    """The Driver's outputs of a run as a trace its replay mode reads (time, head_yaw, steering_wheel_angle, speed)."""
    from orchestrator.results import write_csv

    trace = np.zeros(len(result), dtype=[("time", "f8")] + [(n, "f8") for n in TRACE_OF])
    trace["time"] = result["time"]
    for name, column in TRACE_OF.items():
        trace[name] = result[column]
    return write_csv(path, trace)


def open_devices(config: LiveConfig, with_view: bool, road, scene):
    """(wheel, head, feedback, view) as the config says."""
    from .devices import ConstantForce, KeyboardHead, NoForceFeedback, OpenTrackReceiver, Wheel

    opened = []
    try:
        wheel = Wheel(config.wheel)
        opened.append(wheel)
        if config.head.source == "opentrack":
            head = OpenTrackReceiver(config.head.host, config.head.port, config.head.invert_yaw)
        else:
            head = KeyboardHead(config.head.keyboard_yaw)
        opened.append(head)
        haptic = wheel.haptic() if config.force_feedback.enabled else None
        feedback = ConstantForce(haptic, config.force_feedback.max_torque) if haptic else NoForceFeedback()
        opened.append(feedback)
        view = None
        if with_view and config.view.enabled:
            from .live_view import LiveView

            view = LiveView(road, scene, (config.view.width, config.view.height))
        return wheel, head, feedback, view
    except BaseException:
        for device in opened:
            device.close()
        raise


@dataclass
class Drive:
    """What a live drive left: the results, the trace, the pacing."""
    result: np.ndarray
    csv: Path
    trace: Path
    pacing: Pacing
    steps: int


def drive(ssp: Path, values: dict[str, str], config: LiveConfig, out_dir: Path, stop_time: float | None = None,
          devices=None, realtime: bool = True, with_view: bool = True, step: float | None = None) -> Drive:
    """Drive the system ``ssp`` (its Driver in live mode: ``values`` must set ``Driver.live``), recording
    ``out_dir/live.csv`` and ``out_dir/live_trace.csv``.

    ``devices`` (wheel, head, feedback, view) replace those of ``config`` (tests script them).

    Raises
    ------
    RunFailed
        When a device is lost midway (or an FMU fails): the results up to then are in
        ``live.partial.csv`` and the trace is written; the message names both.
    """
    from .view import scene_of
    from truckassist.tracks import resolve_track

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv, trace_path = out_dir / "live.csv", out_dir / "live_trace.csv"
    with read_system(ssp) as system:
        execution = Execution(system, RunConfig(stop_time=stop_time, step=step, values=values))
        if "Driver" not in execution.start_values:
            raise AppError(f"{ssp}: no component 'Driver' to drive (live mode drives the project's Driver FMU)")
        track = str(execution.start_values["Driver"].get("track", "day"))
        if devices is None:
            devices = open_devices(config, with_view, resolve_track(track), scene_of(track))
        live = LiveDrive(*devices, realtime=realtime)
        recorder = Recorder(None, csv)
        try:
            steps = execution.run([recorder, live])
        except RunFailed as e:
            if getattr(recorder, "result", None) is None:
                raise
            write_trace(recorder.result, trace_path)
            raise RunFailed(f"{e} (results up to then in {recorder.written}, the drive's trace in "
                            f"{trace_path})") from None
        finally:
            execution.close()
    write_trace(recorder.result, trace_path)
    return Drive(recorder.result, csv, trace_path, live.pacing, steps)
