"""The live view: an SDL window with the road from above around the truck, drawn between steps.

What it draws, following the truck (north up): the road and its lane edges, the visible
road inside the gaze sector (the 1 m pieces of the lane ahead of the eye, over the scene's
visibility, whose centres lie in the sector), the sector's outline, the truck at its rear
axle with the point h, the closest point h_d; along the bottom, bars of i_p, of the speed
against v_d and of the device torque; a red frame while the warning of Fig. 15 is on. The
numbers are in the window's title. :meth:`LiveView.frame_cost` is what a frame took last,
which the pacing uses to draw only where a frame fits before the next step.
"""
from __future__ import annotations

import ctypes
import math
import time
from dataclasses import dataclass

import numpy as np

from truckassist.vehicle import point_ahead

from .devices import sdl
from .view import ViewScene, lane_edges

__all__ = ["Frame", "LiveView"]

ROAD, GRASS, LANE_EDGE, VISIBLE, TRUCK = (128, 128, 128), (190, 215, 170), (255, 255, 255), (60, 200, 90), (240, 160, 0)
SCALE = 6.0        # px per m
AHEAD = 25.0       # m the view's centre lies ahead of the eye


@dataclass
class Frame:
    """What one frame shows (values at a communication point)."""
    t: float
    x_rear: float
    y_rear: float
    theta: float
    x: float
    y: float
    x_d: float
    y_d: float
    head_yaw: float
    i_p: float
    warning: bool
    u: float
    v_d: float
    torque: float


_VERTEX = np.dtype([("x", "f4"), ("y", "f4"), ("r", "u1"), ("g", "u1"), ("b", "u1"), ("a", "u1"), ("u", "f4"),
                    ("v", "f4")])   # SDL_Vertex


class LiveView:
    def __init__(self, road, scene: ViewScene, size: tuple[int, int] = (900, 640), title: str = "orchestrator live"):
        self.sdl = sdl()
        self.size = size
        self.window = self.sdl.SDL_CreateWindow(title.encode(), self.sdl.SDL_WINDOWPOS_CENTERED,
                                                self.sdl.SDL_WINDOWPOS_CENTERED, size[0], size[1],
                                                self.sdl.SDL_WINDOW_SHOWN)
        if not self.window:
            raise RuntimeError(self.sdl.SDL_GetError().decode(errors="replace"))
        self.renderer = (self.sdl.SDL_CreateRenderer(self.window, -1, 0)
                         or self.sdl.SDL_CreateRenderer(self.window, -1, self.sdl.SDL_RENDERER_SOFTWARE))
        self.road, self.scene = road, scene
        self.edges = lane_edges(road, scene.lane_width)
        self.s_eye = None
        self.frame_cost = 0.0

    # -- drawing ---------------------------------------------------------------------
    def _screen(self, x, y, ox, oy):
        return self.size[0] / 2 + (x - ox) * SCALE, self.size[1] / 2 - (y - oy) * SCALE

    def _triangles(self, xy: np.ndarray, colours: np.ndarray) -> None:
        """Filled triangles: ``xy`` (3n, 2) in px, ``colours`` (3n, 3) or one colour."""
        if len(xy) == 0:
            return
        vertices = np.zeros(len(xy), _VERTEX)
        vertices["x"], vertices["y"] = xy[:, 0], xy[:, 1]
        colours = np.broadcast_to(np.asarray(colours, np.uint8), (len(xy), 3))
        vertices["r"], vertices["g"], vertices["b"], vertices["a"] = colours[:, 0], colours[:, 1], colours[:, 2], 255
        pointer = vertices.ctypes.data_as(ctypes.POINTER(self.sdl.SDL_Vertex))
        self.sdl.SDL_RenderGeometry(self.renderer, None, pointer, len(vertices), None, 0)

    def _quads(self, i: np.ndarray, ox: float, oy: float) -> np.ndarray:
        """Two triangles per lane piece from cross-section i to i + 1, in px."""
        e = self.edges
        lx, ly = self._screen(e["lx"], e["ly"], ox, oy)
        rx, ry = self._screen(e["rx"], e["ry"], ox, oy)
        a, b, c, d = (np.column_stack([px[j], py[j]]) for px, py, j in ((lx, ly, i), (rx, ry, i), (rx, ry, i + 1),
                                                                           (lx, ly, i + 1)))
        return np.stack([a, b, c, a, c, d], axis=1).reshape(-1, 2)

    def _colour(self, rgb) -> None:
        self.sdl.SDL_SetRenderDrawColor(self.renderer, *rgb, 255)

    def _rect(self, x, y, w, h, rgb) -> None:
        self._colour(rgb)
        self.sdl.SDL_RenderFillRect(self.renderer, self.sdl.SDL_Rect(int(x), int(y), int(w), int(h)))

    def render(self, f: Frame, capture: bool = False) -> np.ndarray | None:
        """Draw one frame; with ``capture``, return it as an (height, width, 3) RGB array, read before it is
        shown (after showing, the renderer's buffer is undefined)."""
        started = time.perf_counter()
        scene, e = self.scene, self.edges
        eye = point_ahead(f.x_rear, f.y_rear, f.theta, scene.eye_offset)
        self.s_eye = self.road.closest_point(eye[0], eye[1], self.s_eye).s
        ox, oy = eye[0] + AHEAD * math.cos(f.theta), eye[1] + AHEAD * math.sin(f.theta)
        self._colour(GRASS)
        self.sdl.SDL_RenderClear(self.renderer)
        reach = math.hypot(*self.size) / SCALE
        near = np.flatnonzero(np.abs(e["s"][:-1] - self.s_eye) < reach)
        if self.road.closed:
            near = near[near < len(e["s"]) - 1]
        self._triangles(self._quads(near, ox, oy), ROAD)
        # the visible road: pieces ahead of the eye within the visibility whose centres are in the sector
        ahead = near[(e["s"][near] >= self.s_eye) & (e["s"][near] <= self.s_eye + scene.visibility)]
        cx, cy = e["x"][ahead] - eye[0], e["y"][ahead] - eye[1]
        bearing = np.abs(np.angle(np.exp(1j * (np.arctan2(cy, cx) - f.theta - f.head_yaw))))
        seen = ahead[(bearing <= scene.sector_half_angle) & (np.hypot(cx, cy) <= scene.sector_range)]
        self._triangles(self._quads(seen, ox, oy), VISIBLE)
        self._colour(LANE_EDGE)
        for xs, ys in ((e["lx"], e["ly"]), (e["rx"], e["ry"])):
            px, py = self._screen(xs[near], ys[near], ox, oy)
            points = (self.sdl.SDL_FPoint * len(near))(*(self.sdl.SDL_FPoint(a, b) for a, b in zip(px, py)))
            self.sdl.SDL_RenderDrawLinesF(self.renderer, points, len(near))
        # the gaze sector's outline
        ex, ey = self._screen(eye[0], eye[1], ox, oy)
        self._colour((120, 120, 0))
        for side in (-1, 1):
            a = f.theta + f.head_yaw + side * scene.sector_half_angle
            tx, ty = self._screen(eye[0] + 300 * math.cos(a), eye[1] + 300 * math.sin(a), ox, oy)
            self.sdl.SDL_RenderDrawLineF(self.renderer, ex, ey, tx, ty)
        # the truck: its body around the rear axle, 1 m behind it to 1.4 m beyond the front axle
        c, s = math.cos(f.theta), math.sin(f.theta)
        w = scene.truck_width / 2
        corners = [(-1.0, -w), (scene.wheelbase + 1.4, -w), (scene.wheelbase + 1.4, w), (-1.0, w)]
        body = np.array([self._screen(f.x_rear + u * c - v * s, f.y_rear + u * s + v * c, ox, oy) for u, v in corners])
        self._triangles(body[[0, 1, 2, 0, 2, 3]], TRUCK)
        for (x, y), rgb in (((f.x_d, f.y_d), (0, 220, 255)), ((f.x, f.y), (0, 0, 0))):
            px, py = self._screen(x, y, ox, oy)
            self._rect(px - 2, py - 2, 5, 5, rgb)
        self._bars(f)
        if f.warning:
            self._colour((200, 0, 0))
            for inset in range(6):
                self.sdl.SDL_RenderDrawRect(self.renderer, self.sdl.SDL_Rect(inset, inset, self.size[0] - 2 * inset,
                                                                             self.size[1] - 2 * inset))
        self.sdl.SDL_SetWindowTitle(self.window, (
            f"t {f.t:6.1f} s | {f.u * 3.6:3.0f} km/h (v_d {f.v_d * 3.6:3.0f}) | i_p {f.i_p:.2f} | "
            f"torque {f.torque:+.2f} N m" + (" | EYES ON THE ROAD" if f.warning else "")).encode())
        shot = self._pixels() if capture else None
        self.sdl.SDL_RenderPresent(self.renderer)
        self.frame_cost = time.perf_counter() - started
        return shot

    def _bars(self, f: Frame) -> None:
        w, h = self.size
        y0, full = h - 30, 200
        self._rect(10, y0, full, 16, (255, 255, 255))
        self._rect(10, y0, full * min(max(f.i_p, 0.0), 1.0), 16, (200, 0, 0))            # i_p
        top = 30.0   # m/s at the bars' end
        self._rect(230, y0, full, 16, (255, 255, 255))
        self._rect(230, y0, full * min(f.u / top, 1.0), 8, (30, 30, 160))                # speed
        self._rect(230, y0 + 8, full * min(f.v_d / top, 1.0), 8, (120, 160, 255))        # v_d
        self._rect(450, y0, full, 16, (255, 255, 255))
        share = max(-1.0, min(1.0, f.torque / 3.0))
        self._rect(550 + min(share, 0.0) * 100, y0, abs(share) * 100, 16, (90, 90, 90))  # torque, left positive

    # -- the window ----------------------------------------------------------------------
    def wants_to_stop(self) -> bool:
        """Whether the window was closed or Escape pressed (events since the last call)."""
        event = self.sdl.SDL_Event()
        stop = False
        while self.sdl.SDL_PollEvent(ctypes.byref(event)):
            if event.type == self.sdl.SDL_QUIT:
                stop = True
            elif event.type == self.sdl.SDL_KEYDOWN and event.key.keysym.sym in (self.sdl.SDLK_ESCAPE, self.sdl.SDLK_q):
                stop = True
        return stop

    def _pixels(self) -> np.ndarray:
        w, h = self.size
        buffer = (ctypes.c_uint8 * (w * h * 4))()
        self.sdl.SDL_RenderReadPixels(self.renderer, None, self.sdl.SDL_PIXELFORMAT_RGBA32, buffer, w * 4)
        return np.frombuffer(buffer, np.uint8).reshape(h, w, 4)[:, :, :3].copy()

    def close(self) -> None:
        if self.renderer:
            self.sdl.SDL_DestroyRenderer(self.renderer)
            self.sdl.SDL_DestroyWindow(self.window)
            self.renderer = self.window = None
