"""Figures of the paper's experiment (Fig. 10-15) from an unassisted and an assisted run.

Each function takes the two results (structured arrays as in :mod:`truckapp.kpi`)
and draws one matplotlib Figure (without pyplot: no global state, nothing to close);
:func:`write_figures` writes them all as PNG files. matplotlib is imported here only, so
that the rest of the core (and every FMU) stays free of it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from truckassist.tracks import resolve_track

__all__ = ["FIGURES", "fig10_paths", "fig11_inattention", "fig12_steering", "fig13_speed", "fig14_path_error",
           "steering_torque", "write_figures"]


def _figure(**options):
    from matplotlib.figure import Figure

    return Figure(**options)


def _two(title, ylabel):
    fig = _figure(figsize=(9, 5.5))
    axes = fig.subplots(2, 1, sharex=True)
    fig.suptitle(title)
    for ax, label in zip(axes, ("assistant off", "assistant on")):
        ax.set_ylabel(ylabel)
        ax.set_title(label, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axes[1].set_xlabel("time [s]")
    return fig, axes


def fig10_paths(off, on, track: str):
    road = resolve_track(track)
    end = max(off["AssistController.progress"].max(), on["AssistController.progress"].max()) + 20.0
    s = road.s[road.s <= end]
    x, y, _, _ = road.sample(s)
    fig = _figure(figsize=(11, 4.5))
    axes = fig.subplots(1, 2)
    fig.suptitle("Fig. 10: desired path and executed path")
    for ax, result, label in zip(axes, (off, on), ("(a) assistant off", "(b) assistant on")):
        ax.plot(x, y, color="0.6", lw=3, label="desired path")
        ax.plot(result["TruckKinematics.x"], result["TruckKinematics.y"], lw=1, color="C3" if result is off else "C0",
                label="executed (point h)")
        ax.set_title(label, fontsize=10)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.legend(fontsize=8, loc="upper left")
        # a close-up where the unassisted run strays farthest, the same place in both
        k = int(np.argmax(np.abs(off["AssistController.lateral_error"])))
        cx, cy = off["TruckKinematics.x"][k], off["TruckKinematics.y"][k]
        inset = ax.inset_axes([0.55, 0.06, 0.42, 0.42])
        inset.plot(x, y, color="0.6", lw=3)
        inset.plot(result["TruckKinematics.x"], result["TruckKinematics.y"], lw=1,
                   color="C3" if result is off else "C0")
        inset.set_xlim(cx - 8.0, cx + 8.0)
        inset.set_ylim(cy - 8.0, cy + 8.0)
        inset.set_aspect("equal")
        inset.tick_params(labelsize=6)
        inset.set_title(f"close-up at t = {off['time'][k]:.0f} s", fontsize=7)
    fig.tight_layout()
    return fig


def fig11_inattention(off, on):
    fig, axes = _two("Fig. 11 and 15: inattention index and distraction warnings", "i_p")
    for ax, r in zip(axes, (off, on)):
        t = r["time"]
        ax.plot(t, r["Inattention.i_p"], lw=0.8, label="i_p")
        raised = r["Inattention.warning"].astype(bool)
        # a sample's warning holds until the next sample: fill_between fills between two samples only where both
        # are marked, so the sample after each marked one is marked too
        ax.fill_between(t, 0, 1, where=raised | np.r_[False, raised[:-1]], color="C3", alpha=0.25,
                        label="warning raised")
        ax.set_ylim(-0.02, 1.02)
        ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig


def fig12_steering(off, on):
    fig, axes = _two("Fig. 12: steering-wheel angle", "angle [deg]")
    for ax, r in zip(axes, (off, on)):
        ax.plot(r["time"], np.degrees(r["Driver.steering_wheel_angle"]), lw=0.8, label="driver")
        ax.plot(r["time"], np.degrees(r["TruckKinematics.steering_wheel_angle"]), lw=0.8, label="executed")
        ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig


def fig13_speed(off, on):
    fig, axes = _two("Fig. 13: speed and the desired speed v_d", "speed [km/h]")
    for ax, r in zip(axes, (off, on)):
        ax.plot(r["time"], 3.6 * r["Driver.u_h"], lw=0.8, label="driver's command u_h")
        ax.plot(r["time"], 3.6 * r["TruckKinematics.u"], lw=0.8, label="truck u")
        ax.plot(r["time"], 3.6 * r["AssistController.v_d"], lw=0.8, ls="--", label="limit v_d")
        ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig


def fig14_path_error(off, on, lane_margin: float):
    fig = _figure(figsize=(9, 3.8))
    ax = fig.subplots()
    ax.plot(off["time"], off["AssistController.lateral_error"], lw=0.8, color="C3", label="assistant off")
    ax.plot(on["time"], on["AssistController.lateral_error"], lw=0.8, color="C0", label="assistant on")
    for sign in (1, -1):
        ax.axhline(sign * lane_margin, color="0.5", ls=":", lw=0.8)
    ax.set_title("Fig. 14: path error (lateral offset of h; dotted: truck side at the lane edge)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("error [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def steering_torque(off, on):
    fig, axes = _two("Steering torque (eq. 11) sent to the force-feedback wheel", "torque [N m]")
    for ax, r in zip(axes, (off, on)):
        ax.plot(r["time"], r["SteeringFeedback.torque_device"], lw=0.8, label="device torque")
        ax.plot(r["time"], r["SteeringFeedback.torque_guidance"], lw=0.8, label="guidance part")
        ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig


# the file each figure is written to, and how it is drawn from (unassisted, assisted, track, lane margin)
FIGURES = {
    "fig10_paths.png": lambda off, on, track, margin: fig10_paths(off, on, track),
    "fig11_inattention.png": lambda off, on, track, margin: fig11_inattention(off, on),
    "fig12_steering_wheel.png": lambda off, on, track, margin: fig12_steering(off, on),
    "fig13_speed.png": lambda off, on, track, margin: fig13_speed(off, on),
    "fig14_path_error.png": lambda off, on, track, margin: fig14_path_error(off, on, margin),
    "steering_torque.png": lambda off, on, track, margin: steering_torque(off, on),
}


def write_figures(off: np.ndarray, on: np.ndarray, track: str, out_dir: str | Path, lane_margin: float) -> list[Path]:
    """Write the figures of an unassisted and an assisted run of the same driver."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, draw in FIGURES.items():
        draw(off, on, track, lane_margin).savefig(out / name, dpi=110)
        written.append(out / name)
    return written
