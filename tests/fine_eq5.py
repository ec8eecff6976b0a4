"""Eq. 5's areas evaluated slowly and independently of the core's closed form, for the tests of the core and of
the live mode: the road cut into small cells, summed by bearing from the eye."""
import math

import numpy as np

__all__ = ["road_areas", "inattention_index"]


def road_areas(monitor, eye, theta, s_eye, yaws, step=0.05, bins_per_degree=50):
    """Areas of the visible road within the sectors about ``theta + yaws``, independently of the
    polygon and of its closed form: the curved lane corridor ahead of the eye (along the path's
    normals, the path's own sampling) cut into cells of ``step`` x ``step`` m in road coordinates,
    each of area ds dn (1 - n curvature), summed into bins of bearing from the eye."""
    p = monitor.params
    w = 0.5 * p.lane_width
    path = monitor.path
    length = min(p.visibility, path.length - s_eye) if not path.closed else p.visibility
    s = s_eye + (np.arange(int(round(length / step))) + 0.5) * step
    n = -w + (np.arange(int(round(2 * w / step))) + 0.5) * (2 * w / round(2 * w / step))
    x, y, heading, _ = path.sample(s)
    curvature = np.gradient(np.unwrap(heading), s)
    px = x[:, None] - np.sin(heading)[:, None] * n
    py = y[:, None] + np.cos(heading)[:, None] * n
    cell = step * (2 * w / len(n)) * (1.0 - n[None, :] * curvature[:, None])
    dx, dy = px - eye[0], py - eye[1]
    cell = np.where(dx * dx + dy * dy <= p.sector_range ** 2, cell, 0.0)
    bearing = (np.arctan2(dy, dx) - theta + math.pi) % (2 * math.pi) - math.pi
    edges = np.radians(np.arange(-180.0, 180.0 + 1e-9, 1.0 / bins_per_degree))
    cumulative = np.concatenate([[0.0], np.cumsum(np.histogram(bearing, edges, weights=cell)[0])])

    def upto(phi):  # the cells' area at bearings below phi, phi in [-pi, pi]
        return np.interp(phi, edges, cumulative)

    lo, hi = yaws - p.sector_half_angle, yaws + p.sector_half_angle   # within [-3 pi/2, 3 pi/2]
    turn = 2 * math.pi
    return (upto(np.minimum(hi, math.pi)) - upto(np.maximum(lo, -math.pi))
            + np.where(hi > math.pi, upto(hi - turn), 0.0) + np.where(lo < -math.pi, cumulative[-1] - upto(lo + turn), 0.0))


def inattention_index(monitor, eye, theta, head_yaw, grid_step_deg=0.02):
    """i_p = 1 - A_i / A_max of eq. 5 from :func:`road_areas`, A_max over a fine grid of head yaws (and the yaw given)."""
    s_eye = monitor.path.closest_point(eye[0], eye[1]).s
    yaws = np.append(np.radians(np.arange(-90.0, 90.0 + 1e-9, grid_step_deg)), head_yaw)
    areas = road_areas(monitor, eye, theta, s_eye, yaws)
    return 1.0 - areas[-1] / areas.max()
