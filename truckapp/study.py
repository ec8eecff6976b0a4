"""The study behind the paper's question: does the assistant keep distracted drivers in lane?

Runs (from a sweep: one row per run, with its KPIs and its ``scene``, the road the system
is bound to, see :func:`scene_of`) are grouped by scene (day, night) and assistant (off,
on). For each group: the probability of leaving the lane (a run leaves it when
its time out of lane is positive) with a 95 % Wilson score interval, and the
distribution of the max path error (mean with a 95 % t interval, median, 95th
percentile, max).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from .kpi import RunKpis

__all__ = ["GroupResult", "wilson_interval", "mean_interval", "t_quantile", "summarize", "study_table", "study_figure",
           "write_study_figure", "scene_of"]


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def t_quantile(p: float, dof: int) -> float:
    """The p quantile of Student's t distribution with ``dof`` degrees of freedom."""
    from scipy.stats import t

    return float(t.ppf(p, dof))


def mean_interval(values: np.ndarray) -> tuple[float, float, float]:
    """Mean and its 95 % t interval."""
    n = len(values)
    mean = float(np.mean(values))
    if n < 2:
        return mean, math.nan, math.nan
    half = t_quantile(0.975, n - 1) * float(np.std(values, ddof=1)) / math.sqrt(n)
    return mean, mean - half, mean + half


@dataclass(frozen=True)
class GroupResult:
    scene: str
    assistant: str
    runs: int
    failed: int
    left_lane: int
    p_leave: float
    p_low: float
    p_high: float
    max_error_mean: float
    max_error_low: float
    max_error_high: float
    max_error_median: float
    max_error_p95: float
    max_error_max: float


def scene_of(system) -> str:
    """The scene of an SSP system of the closed loop: the track it is bound to (a system parameter, or a
    component's parameter in SSP files written without system parameters)."""
    owners = [system.system, *system.components]
    for owner in owners:
        for b in owner.bindings:
            for p in b.parameter_set.parameters:
                if p.name == "track":
                    return str(p.value)
    return "day"  # the components' default track


def _assistant(row: dict) -> str:
    return "on" if str(row["AssistController.assist_enabled"]).lower() in ("true", "1") else "off"


def _kpis(row: dict) -> RunKpis:
    return RunKpis(**{f.name: row[f.name] for f in fields(RunKpis)})


def summarize(rows: list[dict]) -> list[GroupResult]:
    """One result per (scene, assistant) group of sweep rows (each with a ``scene``), day and off first."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        groups.setdefault((row["scene"], _assistant(row)), []).append(row)
    results = []
    for (scene, assistant) in sorted(groups, key=lambda g: (g[0] != "day", g[0], g[1] != "off")):
        members = groups[(scene, assistant)]
        ok = [_kpis(r) for r in members if r["status"] == "ok"]
        left = sum(1 for k in ok if k.time_out_of_lane > 0.0)
        errors = np.array([k.max_path_error for k in ok])
        low, high = wilson_interval(left, len(ok))
        mean, m_low, m_high = mean_interval(errors) if len(errors) else (math.nan,) * 3
        results.append(GroupResult(scene, assistant, len(ok), len(members) - len(ok), left,
                                   left / len(ok) if ok else math.nan, low, high, mean, m_low, m_high,
                                   float(np.median(errors)) if len(errors) else math.nan,
                                   float(np.percentile(errors, 95)) if len(errors) else math.nan,
                                   float(errors.max()) if len(errors) else math.nan))
    return results


def study_table(results: list[GroupResult]) -> str:
    lines = ["| scene | assistant | runs | left the lane | P(leave lane) [95 % CI] | max path error: mean [95 % CI] | median | p95 | max |",
             "|---|---|---|---|---|---|---|---|---|"]
    for g in results:
        runs = f"{g.runs}" + (f" ({g.failed} failed)" if g.failed else "")
        if not g.runs:   # nothing to estimate from: say so rather than print nan
            lines.append(f"| {g.scene} | {g.assistant} | {runs} | - | - | - | - | - | - |")
            continue
        # mean_interval gives none (NaN) for a single run
        mean_interval_text = "-" if math.isnan(g.max_error_low) else f"{g.max_error_low:.3f}, {g.max_error_high:.3f}"
        lines.append(f"| {g.scene} | {g.assistant} | {runs} | {g.left_lane} | {g.p_leave:.3f} [{g.p_low:.3f}, {g.p_high:.3f}] "
                     f"| {g.max_error_mean:.3f} m [{mean_interval_text}] | "
                     f"{g.max_error_median:.3f} m | {g.max_error_p95:.3f} m | {g.max_error_max:.3f} m |")
    return "\n".join(lines)


def study_figure(rows: list[dict], results: list[GroupResult]):
    """The probability of leaving the lane per group with its interval, and the distribution of the max path
    error per group (a matplotlib Figure, drawn without pyplot)."""
    from matplotlib.figure import Figure

    labels = [f"{g.scene}\nassistant {g.assistant}" for g in results]
    fig = Figure(figsize=(11, 4.2))
    left, right = fig.subplots(1, 2)
    x = np.arange(len(results))
    p = np.array([g.p_leave for g in results])
    err = np.array([[g.p_leave - g.p_low for g in results], [g.p_high - g.p_leave for g in results]])
    left.bar(x, p, color=["C3" if g.assistant == "off" else "C0" for g in results])
    left.errorbar(x, p, yerr=err, fmt="none", color="k", capsize=4)
    left.set_xticks(x, labels, fontsize=8)
    left.set_ylabel("P(leave the lane)")
    left.set_ylim(0, 1)
    left.set_title("probability of leaving the lane (95 % Wilson CI)", fontsize=10)
    data = []
    for g in results:
        data.append([_kpis(r).max_path_error for r in rows if r["status"] == "ok"
                     and r["scene"] == g.scene and _assistant(r) == g.assistant])
    right.boxplot(data, tick_labels=labels, whis=(5, 95), showfliers=True)
    right.set_yscale("log")
    right.set_ylabel("max path error [m]")
    right.set_title("distribution of the max path error (whiskers 5-95 %)", fontsize=10)
    right.tick_params(axis="x", labelsize=8)
    fig.tight_layout()
    return fig


def write_study_figure(rows: list[dict], results: list[GroupResult], path) -> Path:
    """:func:`study_figure` as a PNG."""
    study_figure(rows, results).savefig(path, dpi=110)
    return Path(path)
