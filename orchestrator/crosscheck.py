"""The FMI cross-check pass criterion, as a check that returns its problems.

A result passes against a reference when it covers the reference's whole time
range, has every reference variable, and for each variable at most 10 % of the
reference samples fall outside a band of 10 % of the signal's range around the
reference (after the result is resampled at the reference's times).
"""
from __future__ import annotations

import numpy as np

__all__ = ["compare_to_reference"]

BAND = 0.10       # band half-width as a fraction of the reference signal's range
OUTSIDE = 0.10    # largest fraction of samples allowed outside the band


def compare_to_reference(result: np.ndarray, reference: np.ndarray, band: float = BAND,
                         allowed_outside: float = OUTSIDE) -> list[str]:
    """Problems of ``result`` against ``reference`` (both structured arrays with ``time``).

    Returns an empty list when the result passes.
    """
    problems = []
    t_ref, t = reference["time"], result["time"]
    tol = 1e-9 * max(1.0, abs(t_ref[-1]))
    if t[0] > t_ref[0] + tol or t[-1] < t_ref[-1] - tol:
        problems.append(f"result covers [{t[0]:g}, {t[-1]:g}] s, the reference [{t_ref[0]:g}, {t_ref[-1]:g}] s")
    for name in reference.dtype.names[1:]:
        if name not in result.dtype.names:
            problems.append(f"variable '{name}' of the reference is missing from the result")
            continue
        ref = reference[name].astype(float)
        values = np.interp(t_ref, t, result[name].astype(float))
        span = float(np.max(ref) - np.min(ref))
        width = band * (span if span > 0.0 else max(abs(float(ref[0])), 1e-12))
        outside = float(np.mean(np.abs(values - ref) > width))
        if outside > allowed_outside:
            problems.append(f"variable '{name}': {100 * outside:.1f} % of samples outside the band of "
                            f"+-{width:.3g} around the reference (at most {100 * allowed_outside:.0f} % allowed)")
    return problems
