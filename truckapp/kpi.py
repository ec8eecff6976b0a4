"""Key performance indicators of a closed-loop run, from its recorded results.

The results are a numpy structured array with a ``time`` column and columns named
``<Component>.<variable>`` as the co-simulation records them (and as
:func:`truckapp.system.simulate_system` returns them).
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

__all__ = ["RunKpis", "run_kpis", "kpi_metrics", "kpi_table", "REQUIRED_COLUMNS"]

REQUIRED_COLUMNS = ("AssistController.lateral_error", "AssistController.out_of_lane", "TruckKinematics.u",
                    "TruckKinematics.omega", "Inattention.i_p", "Inattention.warning")


@dataclass(frozen=True)
class RunKpis:
    rms_path_error: float           # m, lateral offset of h from the path
    max_path_error: float           # m
    time_out_of_lane: float         # s
    max_lateral_acceleration: float  # m/s2, |u omega|
    mean_inattention: float         # 1
    warnings: int                   # times the distraction warning was raised


_HEADERS = {"rms_path_error": ("RMS path error", "m", "{:.3f}"), "max_path_error": ("max path error", "m", "{:.3f}"),
            "time_out_of_lane": ("out of lane", "s", "{:.2f}"),
            "max_lateral_acceleration": ("max lat. acc.", "m/s2", "{:.2f}"),
            "mean_inattention": ("mean i_p", "", "{:.3f}"), "warnings": ("warnings", "", "{:d}")}


def run_kpis(result: np.ndarray) -> RunKpis:
    """The KPIs of one run.

    Raises
    ------
    ValueError
        Naming the missing columns when the result is not of the truck system.
    """
    missing = [c for c in REQUIRED_COLUMNS if c not in result.dtype.names]
    if missing:
        raise ValueError(f"the result lacks {', '.join(missing)}")
    time = result["time"]
    step = float(np.median(np.diff(time))) if len(time) > 1 else 0.0
    lateral = result["AssistController.lateral_error"].astype(float)
    warning = result["Inattention.warning"].astype(bool)
    raised = int(np.count_nonzero(warning[1:] & ~warning[:-1]) + (1 if len(warning) and warning[0] else 0))
    return RunKpis(
        rms_path_error=float(np.sqrt(np.mean(lateral ** 2))),
        max_path_error=float(np.max(np.abs(lateral))),
        time_out_of_lane=float(np.count_nonzero(result["AssistController.out_of_lane"]) * step),
        max_lateral_acceleration=float(np.max(np.abs(result["TruckKinematics.u"] * result["TruckKinematics.omega"]))),
        mean_inattention=float(np.mean(result["Inattention.i_p"])),
        warnings=raised,
    )


def kpi_table(rows: dict[str, RunKpis]) -> str:
    """A fixed-width table, one line per run."""
    names = [f.name for f in fields(RunKpis)]
    heads = [f"{_HEADERS[n][0]}" + (f" [{_HEADERS[n][1]}]" if _HEADERS[n][1] else "") for n in names]
    width = max(len(r) for r in list(rows) + ["run"])
    lines = ["  ".join([f"{'run':<{width}}"] + [f"{h:>{max(len(h), 8)}}" for h in heads])]
    for run, k in rows.items():
        cells = [_HEADERS[n][2].format(getattr(k, n)) for n in names]
        lines.append("  ".join([f"{run:<{width}}"] + [f"{c:>{max(len(h), 8)}}" for c, h in zip(cells, heads)]))
    return "\n".join(lines)


def kpi_metrics(result: np.ndarray) -> dict:
    """The KPIs of a run as a flat dict (for sweeps); empty when the result is not of the truck system.

    A sweep records only the columns it names in its attribute ``variables`` (:data:`REQUIRED_COLUMNS`).
    """
    from dataclasses import asdict

    try:
        return asdict(run_kpis(result))
    except ValueError:
        return {}


kpi_metrics.variables = REQUIRED_COLUMNS   # what a sweep records for it (orchestrator.sweep)
