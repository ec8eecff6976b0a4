"""A replay of runs in the browser: one self-contained HTML file per call, no server, nothing from the network.

:func:`write_view` takes one or two results of the project's system (structured arrays with
the columns of :data:`COLUMNS`) and the road they ran on, and writes ``view.html``: the road
and its lane edges from above around the truck, the truck at its rear axle with the point h,
the closest point h_d, the gaze sector and the visible road inside it (the road ahead of the
eye over the scene's visibility, clipped to the sector: the A_i of eq. 5), a timeline with
play, pause and scrubbing, and linked plots of i_p with the warnings, the path error against
the lane margin, speed against v_d and the device torque. Two runs play side by side in sync.

The page is plain canvas (``view.html`` beside this module, its script inline): the plots
are four time series and a cursor, which a charting library would not make shorter, and
nothing has to be vendored. The data go in as JSON, rounded to what a screen shows
(0.1 mm, 1e-5 rad). The page exposes its state as ``window.replay`` (``setTime(t)``,
``drawn``: what each view drew last, in world and canvas coordinates), which the tests read.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orchestrator.results import read_csv
from truckassist.path import beside
from truckassist.tracks import lane_margin, resolve_track, track_lane_width
from truckassist.vehicle import point_ahead

from . import AppError

__all__ = ["COLUMNS", "ViewScene", "scene_of", "write_view", "read_runs", "lane_edges"]

TEMPLATE = Path(__file__).with_name("view.html")

COLUMNS = {   # name in the page -> column of a result of the project's system
    "x_rear": "TruckKinematics.x_rear", "y_rear": "TruckKinematics.y_rear", "theta": "TruckKinematics.theta",
    "x": "TruckKinematics.x", "y": "TruckKinematics.y", "u": "TruckKinematics.u",
    "x_d": "AssistController.x_d", "y_d": "AssistController.y_d", "v_d": "AssistController.v_d",
    "lateral_error": "AssistController.lateral_error", "head_yaw": "Driver.head_yaw",
    "i_p": "Inattention.i_p", "warning": "Inattention.warning", "torque": "SteeringFeedback.torque_device",
}
ROAD_SPACING = 1.0   # m between the road's drawn points


@dataclass(frozen=True)
class ViewScene:
    """What the page needs besides the results: the road and the sizes of what it draws."""
    track: str
    lane_width: float
    truck_width: float
    eye_offset: float
    visibility: float
    sector_half_angle: float
    sector_range: float
    wheelbase: float

    @property
    def lane_margin(self) -> float:
        return lane_margin(self.lane_width, self.truck_width)


def scene_of(track: str | None = None) -> ViewScene:
    """The scene of the project's system on ``track`` (default: the day scene's): the parameters of the
    scenario on that track, else the day scenario's (with an OpenDRIVE lane's width)."""
    from .system import SCENARIOS

    scenarios = [s for s in SCENARIOS.values() if track is None or s.config.controller.track == track]
    config = (scenarios or [SCENARIOS["day_assisted"]])[0].config
    track = track or config.controller.track
    lane_width = track_lane_width(track) or config.controller.lane_width
    return ViewScene(track, lane_width, config.controller.truck_width,
                     config.inattention.eye_offset, config.inattention.visibility,
                     config.inattention.sector_half_angle, config.inattention.sector_range, config.truck.wheelbase)


def read_runs(paths) -> dict[str, np.ndarray]:
    """Results by name (the file's stem) from CSV files, each checked for the columns the page draws."""
    runs = {}
    for path in map(Path, paths):
        try:
            result = read_csv(path)
        except ValueError as e:   # it names the file, and the line where there is one
            raise AppError(str(e)) from None
        missing = [c for c in COLUMNS.values() if c not in result.dtype.names]
        if missing:
            raise AppError(f"{path}: no column {missing[0]!r} (a replay needs the results of the project's system)")
        runs[path.stem if path.stem not in runs else f"{path.stem} ({len(runs) + 1})"] = result
    return runs


def _rounded(values, digits: int) -> list:
    return np.round(np.asarray(values, dtype=float), digits).tolist()


def lane_edges(road, lane_width: float, spacing: float = ROAD_SPACING) -> dict[str, np.ndarray]:
    """The road's centre line and lane edges every ``spacing`` metres: arrays s, x, y, lx, ly (left edge),
    rx, ry (right edge); what the replay page and the live view draw."""
    s = np.arange(0.0, road.length + spacing / 2, spacing)
    s[-1] = min(s[-1], road.length)
    x, y, heading, _ = road.sample(s)
    (lx, ly), (rx, ry) = beside(x, y, heading, lane_width / 2), beside(x, y, heading, -lane_width / 2)
    return {"s": s, "x": x, "y": y, "lx": lx, "ly": ly, "rx": rx, "ry": ry}


def _road(road, scene: ViewScene) -> dict:
    edges = lane_edges(road, scene.lane_width)
    return {**{k: _rounded(v, 3 if k == "s" else 4) for k, v in edges.items()}, "closed": road.closed}


def _run(name: str, result: np.ndarray, road, scene: ViewScene, where: str) -> dict:
    data = {key: _rounded(result[column], 5 if key in ("theta", "head_yaw", "i_p") else 4) for key, column in COLUMNS.items()}
    data["warning"] = [int(bool(w)) for w in result[COLUMNS["warning"]]]
    # where the visible road starts: the eye's closest point, as the Inattention FMU finds it
    s_eye, hint = [], None
    off_road = 0.0
    for xr, yr, th, xd, yd in zip(result[COLUMNS["x_rear"]], result[COLUMNS["y_rear"]], result[COLUMNS["theta"]],
                                  result[COLUMNS["x_d"]], result[COLUMNS["y_d"]]):
        eye = point_ahead(float(xr), float(yr), float(th), scene.eye_offset)
        hint = road.closest_point(eye[0], eye[1], hint).s
        s_eye.append(hint)
        on_road = road.closest_point(float(xd), float(yd), hint)
        off_road = max(off_road, math.hypot(xd - on_road.x, yd - on_road.y))
    if off_road > 0.5:
        raise AppError(f"{where}: its desired path (AssistController.x_d, y_d) leaves track {scene.track!r} by "
                       f"{off_road:.1f} m: give the track it ran on (--track)")
    data["s_eye"] = _rounded(s_eye, 3)
    data["time"] = _rounded(result["time"], 6)
    data["name"] = name
    return data


def view_data(runs: dict[str, np.ndarray], scene: ViewScene) -> dict:
    """The JSON document the page reads."""
    if not 1 <= len(runs) <= 2:
        raise AppError(f"a replay shows one or two runs, not {len(runs)}")
    road = resolve_track(scene.track)
    return {"road": _road(road, scene), "scene": {**scene.__dict__, "lane_margin": scene.lane_margin},
            "runs": [_run(name, result, road, scene, f"run '{name}'") for name, result in runs.items()]}


def write_view(runs: dict[str, np.ndarray], scene: ViewScene, path: str | Path) -> Path:
    """Write the replay of ``runs`` (name -> result, one or two, played side by side) on ``scene`` to ``path``."""
    document = json.dumps(view_data(runs, scene), separators=(",", ":"), allow_nan=False)
    html = TEMPLATE.read_text(encoding="utf-8").replace("/*REPLAY_DATA*/null", document.replace("</", "<\\/"))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html, encoding="utf-8")
    return path
