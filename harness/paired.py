"""Paired comparisons on Monte Carlo draws: bootstrap 95 % intervals (DESIGN §8, issue 15 items 2, 5).

Every controller or variant flies the *same* draws (plant spread, disturbance phase, noise seed), so
a comparison is made draw by draw and only the per-draw differences are resampled. The interval is
the percentile bootstrap of the median (``N_BOOT`` resamples, seeded: the same input gives the same
interval).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["N_BOOT", "bootstrap_median", "paired_diff", "improvement_pct", "spread_stats"]

N_BOOT = 4000
BOOT_SEED = 20240615       # fixed: intervals are reproducible


def bootstrap_median(x, n_boot: int = N_BOOT, seed: int = BOOT_SEED) -> dict:
    """Median of ``x`` and its percentile-bootstrap 95 % interval.

    Parameters
    ----------
    x : array_like
        (n,) paired statistics (NaNs dropped).

    Returns
    -------
    dict
        ``{"median", "ci95": [lo, hi], "n"}``; None values when no finite sample remains.
    """
    a = np.asarray(x, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {"median": None, "ci95": [None, None], "n": 0}
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, a.size, size=(n_boot, a.size))
    meds = np.median(a[idx], axis=1)
    lo, hi = np.percentile(meds, [2.5, 97.5])
    return {"median": float(np.median(a)), "ci95": [float(lo), float(hi)], "n": int(a.size)}


def paired_diff(variant, reference) -> dict:
    """Per-draw ``variant − reference`` (e.g. RMSE [m]) → median and bootstrap 95 % interval."""
    v, r = np.asarray(variant, float), np.asarray(reference, float)
    if v.shape != r.shape:
        raise ValueError(f"paired samples differ in length: {v.shape} vs {r.shape}")
    return bootstrap_median(v - r)


def improvement_pct(ours, baseline) -> dict:
    """Per-draw improvement of ``ours`` over ``baseline``, 100·(baseline − ours)/baseline [%]."""
    o, b = np.asarray(ours, float), np.asarray(baseline, float)
    if o.shape != b.shape:
        raise ValueError(f"paired samples differ in length: {o.shape} vs {b.shape}")
    with np.errstate(divide="ignore", invalid="ignore"):
        pct = 100.0 * (b - o) / b
    return bootstrap_median(pct)


def spread_stats(x) -> dict:
    """``{"median", "p95", "worst", "n"}`` of a per-draw metric (NaNs dropped; None when empty)."""
    a = np.asarray(x, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {"median": None, "p95": None, "worst": None, "n": 0}
    return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "worst": float(a.max()),
            "n": int(a.size)}


def fmt_ci(d: dict, scale: float = 1.0, unit: str = "") -> str:
    """'median [lo, hi]unit' for a ``bootstrap_median`` result."""
    if d["median"] is None:
        return "-"
    lo, hi = d["ci95"]
    f = (lambda v: f"{v * scale:+.2f}" if not math.isnan(v) else "nan")
    return f"{f(d['median'])} [{f(lo)}, {f(hi)}]{unit}"


__all__.append("fmt_ci")
