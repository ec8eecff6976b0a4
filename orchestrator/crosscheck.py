"""The FMI cross-check pass criterion for one real signal.

A real signal passes against its reference when at most 10 % of the reference's samples
fall outside a band of 10 % of the reference signal's range around it (the result taken at
the reference's times). A reference made by the same code as the FMU is held to more: every
sample within a relative tolerance.
"""
from __future__ import annotations

import numpy as np

__all__ = ["band_problem", "BAND", "OUTSIDE"]

BAND = 0.10       # band half-width as a fraction of the reference signal's range
OUTSIDE = 0.10    # largest fraction of samples allowed outside the band


def band_problem(values: np.ndarray, reference: np.ndarray, tolerance: float | None = None) -> str | None:
    """Why ``values`` fail against ``reference`` (same times), or None when they pass.

    ``tolerance`` None: the cross-check band; a number: every sample within
    ``tolerance * (1 + |reference|)``.
    """
    if tolerance is not None:
        off = np.abs(values - reference) > tolerance * (1.0 + np.abs(reference))
        off |= np.isnan(values) != np.isnan(reference)
        if off.any():
            worst = int(np.nanargmax(np.where(off, np.abs(values - reference), -np.inf)))
            return (f"{int(off.sum())} of {len(off)} samples differ by more than {tolerance:g} (relative), "
                    f"the most by {abs(values[worst] - reference[worst]):.3g}")
        return None
    span = float(np.max(reference) - np.min(reference))
    width = BAND * (span if span > 0.0 else max(abs(float(reference[0])), 1e-12))
    outside = float(np.mean(~(np.abs(values - reference) <= width)))
    if outside > OUTSIDE:
        return (f"{100 * outside:.1f} % of samples outside the band of +-{width:.3g} around the reference "
                f"(at most {100 * OUTSIDE:.0f} % allowed)")
    return None
