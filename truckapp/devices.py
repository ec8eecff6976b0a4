"""What a person drives with: a wheel or joystick through SDL2, head yaw from OpenTrack or the keyboard, force feedback.

SDL2 comes from PyPI as pysdl2 with its binaries (pysdl2-dll): pysdl2 exposes the whole
SDL2 API (joysticks and game controllers, the haptic API with constant-force effects,
virtual joysticks for tests, the dummy video driver), where pygame wraps joysticks but
neither SDL's haptic effects nor its virtual joysticks. Only :mod:`truckapp.live` imports
this module, and only when a live run starts.

- :class:`Wheel`: a joystick by index or by a part of its name; the steering axis maps
  to the steering-wheel angle over the wheel's range (900 deg lock to lock by default),
  the pedal axes to 0..1 between their calibrated released and pressed values;
- :class:`OpenTrackReceiver`: OpenTrack's UDP output, six little-endian doubles per
  datagram (x, y, z in cm, yaw, pitch, roll in degrees), port 4242 by default; the latest
  datagram counts;
- :class:`KeyboardHead`: without a tracker, the left and right arrow keys (or A and D)
  turn the head by a set yaw while held;
- :class:`ConstantForce`: the device torque as an SDL constant-force effect, updated each
  step, clipped to the device's maximum (:func:`effect_level`).
"""
from __future__ import annotations

import ctypes
import math
import socket
import struct
import warnings

from orchestrator import RunFailed

from . import AppError

__all__ = ["sdl", "Wheel", "DeviceLost", "OpenTrackReceiver", "KeyboardHead", "ConstantForce", "NoForceFeedback",
           "effect_level", "OPENTRACK_FORMAT"]

OPENTRACK_FORMAT = "<6d"   # x, y, z (cm), yaw, pitch, roll (deg)
AXIS_MAX = 32767.0


class DeviceLost(RunFailed):
    """A device was unplugged (or stopped answering) during a run: the run fails midway (exit 1)."""


def sdl():
    """The SDL2 module, initialized for joysticks, haptics, events and video (once per process)."""
    try:
        with warnings.catch_warnings():   # pysdl2 says which binaries it took: pysdl2-dll's, as meant
            warnings.simplefilter("ignore", UserWarning)
            import sdl2
    except ImportError as e:   # pragma: no cover - the live extra not installed
        raise AppError(f"live mode needs SDL2 for Python: pip install pysdl2 pysdl2-dll ({e})") from None
    if not sdl2.SDL_WasInit(sdl2.SDL_INIT_JOYSTICK):
        flags = sdl2.SDL_INIT_JOYSTICK | sdl2.SDL_INIT_HAPTIC | sdl2.SDL_INIT_EVENTS | sdl2.SDL_INIT_VIDEO
        if sdl2.SDL_Init(flags) != 0:
            raise AppError(f"SDL could not start: {sdl2.SDL_GetError().decode(errors='replace')} "
                           f"(no display? set SDL_VIDEODRIVER=dummy, or run under Xvfb)")
    return sdl2


def _normalized(raw: int) -> float:
    return max(-1.0, min(1.0, raw / AXIS_MAX))


class Wheel:
    """A wheel (or joystick) and its pedals, read through SDL.

    Parameters
    ----------
    config : WheelConfig
        Which device, which axes, ranges and calibration (:class:`truckapp.live.WheelConfig`).
    """

    def __init__(self, config):
        self.sdl = sdl()
        self.config = config
        count = self.sdl.SDL_NumJoysticks()
        names = [(self.sdl.SDL_JoystickNameForIndex(i) or b"").decode(errors="replace") for i in range(count)]
        if str(config.device).isdigit():
            index = int(config.device)
        else:
            matches = [i for i, n in enumerate(names) if str(config.device).lower() in n.lower()]
            index = matches[0] if matches else -1
        if not 0 <= index < count:
            seen = ", ".join(f"{i}: {n}" for i, n in enumerate(names)) or "none"
            raise AppError(f"no wheel or joystick '{config.device}' (SDL sees {seen})")
        self.joystick = self.sdl.SDL_JoystickOpen(index)
        if not self.joystick:
            raise AppError(f"wheel '{names[index]}' cannot be opened: {self.sdl.SDL_GetError().decode(errors='replace')}")
        self.name = names[index]
        axes = self.sdl.SDL_JoystickNumAxes(self.joystick)
        for role, axis in (("steering", config.steering_axis), ("throttle", config.throttle_axis),
                           ("brake", config.brake_axis)):
            if axis is not None and not 0 <= axis < axes:
                raise AppError(f"wheel '{self.name}' has {axes} axes: no {role} axis {axis}")

    def _axis(self, axis: int) -> float:
        return _normalized(self.sdl.SDL_JoystickGetAxis(self.joystick, axis))

    def _pedal(self, axis: int | None) -> float:
        if axis is None:
            return 0.0
        c = self.config
        span = c.pedal_pressed - c.pedal_released
        return max(0.0, min(1.0, (self._axis(axis) - c.pedal_released) / span)) if span else 0.0

    def read(self) -> tuple[float, float]:
        """(steering-wheel angle in rad, left positive; pedal: throttle 0..1 minus brake 0..1) now.

        Raises
        ------
        DeviceLost
            When the device is no longer attached.
        """
        self.sdl.SDL_JoystickUpdate()
        if not self.sdl.SDL_JoystickGetAttached(self.joystick):
            raise DeviceLost(f"the wheel '{self.name}' was disconnected")
        c = self.config
        x = self._axis(c.steering_axis)
        if abs(x) < c.deadzone:
            x = 0.0
        # SDL's axis is positive to the right; the models' angles are positive to the left
        angle = (x if c.invert_steering else -x) * math.radians(c.steering_range) / 2.0
        return angle, self._pedal(c.throttle_axis) - self._pedal(c.brake_axis)

    def haptic(self):
        """The wheel's SDL haptic device, or None when it has none (a virtual joystick has none)."""
        if not self.sdl.SDL_JoystickIsHaptic(self.joystick):
            return None
        return self.sdl.SDL_HapticOpenFromJoystick(self.joystick) or None

    def close(self) -> None:
        if self.joystick:
            self.sdl.SDL_JoystickClose(self.joystick)
            self.joystick = None


class OpenTrackReceiver:
    """Head yaw from OpenTrack's "UDP over network" output on ``host:port``."""

    def __init__(self, host: str = "127.0.0.1", port: int = 4242, invert: bool = False):
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.socket.bind((host, port))
        except OSError as e:
            self.socket.close()
            raise AppError(f"head tracker: cannot listen on UDP {host}:{port}: {e.strerror}") from None
        self.socket.setblocking(False)
        self.sign = -1.0 if invert else 1.0
        self.yaw = 0.0
        self.datagrams = 0

    def read(self) -> float:
        """The head yaw in rad (left positive) of the latest datagram; the last one while none comes."""
        size = struct.calcsize(OPENTRACK_FORMAT)
        while True:
            try:
                data = self.socket.recv(256)
            except BlockingIOError:
                return self.yaw
            if len(data) >= size:   # shorter datagrams are not OpenTrack's: ignored
                yaw = struct.unpack_from(OPENTRACK_FORMAT, data)[3]
                if math.isfinite(yaw):
                    self.yaw, self.datagrams = self.sign * math.radians(yaw), self.datagrams + 1

    def close(self) -> None:
        self.socket.close()


class KeyboardHead:
    """Head yaw from the keyboard: left arrow or A turns the head left by ``yaw``, right arrow or D right."""

    def __init__(self, yaw_degrees: float = 35.0):
        self.sdl = sdl()
        self.yaw = math.radians(yaw_degrees)

    def read(self) -> float:
        count = ctypes.c_int()
        keys = self.sdl.SDL_GetKeyboardState(ctypes.byref(count))
        left = keys[self.sdl.SDL_SCANCODE_LEFT] or keys[self.sdl.SDL_SCANCODE_A]
        right = keys[self.sdl.SDL_SCANCODE_RIGHT] or keys[self.sdl.SDL_SCANCODE_D]
        return self.yaw * ((1 if left else 0) - (1 if right else 0))

    def close(self) -> None:
        pass


def effect_level(torque: float, max_torque: float) -> int:
    """The signed 16-bit level of a constant-force effect for ``torque`` (N m, left positive) on a device
    whose full effect is ``max_torque``: clipped to the device's range."""
    share = max(-1.0, min(1.0, torque / max_torque))
    return int(round(share * AXIS_MAX))


class NoForceFeedback:
    """Where the wheel has no force feedback, or it is off: the torques go nowhere."""

    def send(self, torque: float) -> None:
        pass

    def close(self) -> None:
        pass


class ConstantForce:
    """The device torque as an SDL constant-force effect along the wheel's axis, updated every step."""

    def __init__(self, haptic, max_torque: float):
        self.sdl = sdl()
        self.haptic, self.max_torque = haptic, max_torque
        if not self.sdl.SDL_HapticQuery(haptic) & self.sdl.SDL_HAPTIC_CONSTANT:
            raise AppError("the wheel's force feedback has no constant-force effect")
        self.effect = self.sdl.SDL_HapticEffect()
        self.effect.type = self.sdl.SDL_HAPTIC_CONSTANT
        self.effect.constant.direction.type = self.sdl.SDL_HAPTIC_CARTESIAN
        self.effect.constant.direction.dir[0] = 1
        self.effect.constant.length = self.sdl.SDL_HAPTIC_INFINITY
        self.id = self.sdl.SDL_HapticNewEffect(haptic, ctypes.byref(self.effect))
        if self.id < 0:
            raise AppError(f"force feedback: {self.sdl.SDL_GetError().decode(errors='replace')}")
        self.sdl.SDL_HapticRunEffect(haptic, self.id, 1)

    def send(self, torque: float) -> None:
        # the models' torque is positive to the left, SDL's x direction to the right
        self.effect.constant.level = -effect_level(torque, self.max_torque)
        self.sdl.SDL_HapticUpdateEffect(self.haptic, self.id, ctypes.byref(self.effect))

    def close(self) -> None:
        self.sdl.SDL_HapticStopEffect(self.haptic, self.id)
        self.sdl.SDL_HapticDestroyEffect(self.haptic, self.id)
        self.sdl.SDL_HapticClose(self.haptic)
