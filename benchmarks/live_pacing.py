"""Benchmark: how well ``orchestrator live`` keeps the pace of T0 = 20 ms (50 Hz) against the wall clock.

Run with ``./dev python benchmarks/live_pacing.py [--seconds 20] [--no-view]``.

A drive of day_assisted, paced in real time, with SDL's virtual joystick turned by a
scripted sine, head yaw sent as OpenTrack datagrams on the loopback address, and the live
view drawn with SDL's dummy video driver (a software renderer: what the window costs
without a display), or not at all with ``--no-view``. Prints the lateness of the steps
against the wall clock (median, p99, largest), the steps that took longer than T0, and the
frames drawn and left out.
"""
from __future__ import annotations

import argparse
import math
import os
import socket
import struct
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

from truckapp.build import build_fmus  # noqa: E402
from truckapp.cli import _one_step  # noqa: E402
from truckapp.devices import OPENTRACK_FORMAT, NoForceFeedback, OpenTrackReceiver, Wheel, sdl  # noqa: E402
from truckapp.live import LiveConfig, WheelConfig, drive  # noqa: E402
from truckapp.live_view import LiveView  # noqa: E402
from truckapp.systems import SSP_MODELS  # noqa: E402
from truckapp.view import scene_of  # noqa: E402
from truckassist.tracks import resolve_track  # noqa: E402


class SineWheel(Wheel):
    def __init__(self):
        s = sdl()
        self.index = s.SDL_JoystickAttachVirtual(s.SDL_JOYSTICK_TYPE_WHEEL, 3, 0, 0)
        super().__init__(WheelConfig(device=str(self.index)))
        self.reads = 0

    def read(self):
        t = self.reads * 0.02
        self.sdl.SDL_JoystickSetVirtualAxis(self.joystick, 0, int(1500 * math.sin(0.7 * t)))
        self.sdl.SDL_JoystickSetVirtualAxis(self.joystick, 1, -32768)
        self.sdl.SDL_JoystickSetVirtualAxis(self.joystick, 2, -32768)
        self.reads += 1
        return super().read()


class LoopbackHead(OpenTrackReceiver):
    def __init__(self):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        super().__init__("127.0.0.1", port)
        self.sender, self.port, self.reads = socket.socket(socket.AF_INET, socket.SOCK_DGRAM), port, 0

    def read(self):
        yaw = 40.0 if int(self.reads * 0.02) % 6 == 5 else 0.0   # a glance of one second in six
        self.sender.sendto(struct.pack(OPENTRACK_FORMAT, 0, 0, 0, yaw, 0, 0), ("127.0.0.1", self.port))
        self.reads += 1
        return super().read()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--no-view", action="store_true")
    args = p.parse_args(argv)
    build_fmus()
    ssp = SSP_MODELS / "day_assisted.ssd"
    values = _one_step(ssp, None, {"Driver.live": "true"}, False)
    view = None if args.no_view else LiveView(resolve_track("day"), scene_of("day"))
    with tempfile.TemporaryDirectory() as out:
        done = drive(ssp, values, LiveConfig(), Path(out), args.seconds,
                     devices=(SineWheel(), LoopbackHead(), NoForceFeedback(), view))
    print(f"day_assisted live, {args.seconds:g} s, view {'off' if args.no_view else 'on (dummy video driver)'}")
    print(done.pacing.summary())
    return 0


if __name__ == "__main__":
    sys.exit(main())
