"""Flight metrics on arrays (DESIGN §8), pure numpy.

Per axis x, y, z [m] (ENU) and roll, pitch, yaw [rad]: mean absolute error (the paper's "mean"),
RMSE, max |e|, signed mean, over the whole run and over a window; settling time into a band
(2 cm / 0.01 rad) and overshoot; control effort ∫‖u‖² dt and total variation Σ|Δu| (chattering);
percentage of samples saturated; HGDO estimation RMSE against truth when given.
Errors are actual − desired (the paper's Table 3 prints desired − actual: same magnitudes).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["AXES", "AxisStats", "FlightMetrics", "compute_metrics", "axis_stats", "settling_time",
           "overshoot", "format_table", "PAPER_TABLE3"]

AXES = ("x", "y", "z", "roll", "pitch", "yaw")
BANDS = (0.02, 0.02, 0.02, 0.01, 0.01, 0.01)   # m, m, m, rad, rad, rad (DESIGN §8)

# Table 3 of the paper (mean tracking error), rows relabelled per DESIGN §6 ("μ" is yaw).
PAPER_TABLE3 = {
    "rfbl": {"roll": 0.0013, "pitch": 0.0035, "yaw": 0.0575, "x": 0.0780, "y": 0.0034, "z": 0.2110},
    "nftsmc": {"roll": 0.0012, "pitch": 0.0033, "yaw": 0.0516, "x": 0.0741, "y": 0.0033, "z": 0.1513},
    "hgdo-nn-afsmc": {"roll": 0.0005, "pitch": 0.0015, "yaw": 0.0298, "x": 0.0222, "y": 0.0016, "z": 0.0210},
}


@dataclass(frozen=True)
class AxisStats:
    """Error statistics of one axis [m or rad]."""
    mae: float
    rmse: float
    max: float
    mean: float

    def to_json(self) -> dict[str, float]:
        return {"mae": self.mae, "rmse": self.rmse, "max": self.max, "mean": self.mean}


def axis_stats(e: ArrayLike) -> AxisStats:
    """Stats of an error series (n,); NaN stats for an empty series."""
    e = np.asarray(e, dtype=float)
    if e.size == 0:
        nan = float("nan")
        return AxisStats(nan, nan, nan, nan)
    return AxisStats(mae=float(np.mean(np.abs(e))), rmse=float(np.sqrt(np.mean(e * e))),
                     max=float(np.max(np.abs(e))), mean=float(np.mean(e)))


def settling_time(t: ArrayLike, e: ArrayLike, band: float) -> float:
    """First time [s] after which |e| stays ≤ band to the end; NaN if it never settles."""
    t = np.asarray(t, dtype=float)
    out = np.abs(np.asarray(e, dtype=float)) > band
    if not out.any():
        return float(t[0]) if t.size else float("nan")
    last = int(np.nonzero(out)[0][-1])
    return float(t[last + 1]) if last + 1 < t.size else float("nan")


def overshoot(e: ArrayLike) -> float:
    """Largest excursion past zero against the initial error's sign [m or rad] (≥ 0)."""
    e = np.asarray(e, dtype=float)
    if e.size == 0 or e[0] == 0.0:
        return 0.0
    return float(max(0.0, np.max(-np.sign(e[0]) * e)))


@dataclass(frozen=True)
class FlightMetrics:
    """Metrics of one flight; ``to_json()`` gives {axis: {mae, rmse, max, mean}} plus extras."""
    axes: dict[str, AxisStats]
    window_axes: dict[str, AxisStats]
    window: tuple[float, float]
    settling_time: dict[str, float]
    overshoot: dict[str, float]
    effort: float = float("nan")
    total_variation: float = float("nan")
    pct_saturated: float = float("nan")
    hgdo_rmse: dict[str, float] = field(default_factory=dict)
    n_samples: int = 0
    extras: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """Plain dict; NaN → None (JSON-safe)."""
        def c(x):
            if isinstance(x, float) and not np.isfinite(x):
                return None
            return x
        out: dict[str, Any] = {k: {kk: c(vv) for kk, vv in v.to_json().items()} for k, v in self.axes.items()}
        out["window"] = {"range_s": list(self.window),
                         **{k: {kk: c(vv) for kk, vv in v.to_json().items()} for k, v in self.window_axes.items()}}
        out["settling_time_s"] = {k: c(v) for k, v in self.settling_time.items()}
        out["overshoot"] = {k: c(v) for k, v in self.overshoot.items()}
        out["effort"] = c(self.effort)
        out["total_variation"] = c(self.total_variation)
        out["pct_saturated"] = c(self.pct_saturated)
        out["hgdo_rmse"] = {k: c(v) for k, v in self.hgdo_rmse.items()}
        out["n_samples"] = self.n_samples
        out.update(self.extras)
        return out

    def dumps(self) -> str:
        return json.dumps(self.to_json())


def compute_metrics(t: ArrayLike, p: ArrayLike, p_d: ArrayLike, euler: ArrayLike, euler_d: ArrayLike, *,
                    u: ArrayLike | None = None, saturated: ArrayLike | None = None,
                    d_hat: dict[str, ArrayLike] | None = None, d_true: dict[str, ArrayLike] | None = None,
                    window: tuple[float, float] | None = None) -> FlightMetrics:
    """Metrics of a flight sampled at times ``t`` (n,).

    Parameters
    ----------
    t : array_like
        (n,) [s].
    p, p_d : array_like
        (n, 3) actual and desired position ENU [m].
    euler, euler_d : array_like
        (n, 3) actual and desired (roll, pitch, yaw) [rad]; the yaw error is wrapped to [−π, π).
    u : array_like, optional
        (n, k) applied command (e.g. thrust [N], torque [N·m]) for effort and total variation.
    saturated : array_like, optional
        (n,) bool: any actuator at a limit.
    d_hat, d_true : dict of array_like, optional
        {"d1": (n, 3), "d2": (n, 3)} HGDO estimates and the true disturbances, same units.
    window : (float, float), optional
        [start, end] [s] of the steady window; the whole run if None.
    """
    t = np.asarray(t, dtype=float)
    e = np.concatenate([np.asarray(p, float) - np.asarray(p_d, float),
                        np.asarray(euler, float) - np.asarray(euler_d, float)], axis=1)
    e[:, 5] = (e[:, 5] + np.pi) % (2 * np.pi) - np.pi
    win = (float(t[0]), float(t[-1])) if window is None else (float(window[0]), float(window[1]))
    sel = (t >= win[0]) & (t <= win[1])
    axes = {a: axis_stats(e[:, i]) for i, a in enumerate(AXES)}
    waxes = {a: axis_stats(e[sel, i]) for i, a in enumerate(AXES)}
    st = {a: settling_time(t, e[:, i], BANDS[i]) for i, a in enumerate(AXES)}
    ov = {a: overshoot(e[:, i]) for i, a in enumerate(AXES)}
    effort = tv = pct = float("nan")
    if u is not None and t.size > 1:
        U = np.asarray(u, dtype=float)
        dt = np.diff(t, append=t[-1] + (t[-1] - t[-2]))
        effort = float(np.sum(np.sum(U * U, axis=1) * dt))
        tv = float(np.sum(np.abs(np.diff(U, axis=0))))
    if saturated is not None:
        pct = float(100.0 * np.mean(np.asarray(saturated, dtype=bool)))
    hr: dict[str, float] = {}
    if d_hat is not None and d_true is not None:
        for k in d_hat:
            if k in d_true:
                dd = np.asarray(d_hat[k], float) - np.asarray(d_true[k], float)
                hr[k] = float(np.sqrt(np.mean(dd[sel] ** 2)))
    return FlightMetrics(axes=axes, window_axes=waxes, window=win, settling_time=st, overshoot=ov,
                         effort=effort, total_variation=tv, pct_saturated=pct, hgdo_rmse=hr,
                         n_samples=int(t.size))


def format_table(metrics: FlightMetrics | dict[str, FlightMetrics], paper: dict | None = None) -> str:
    """Per-axis error table (mean abs, RMSE, max, signed mean; window MAE) as text.

    ``metrics`` may be one flight or {controller: flight}; ``paper`` (e.g. ``PAPER_TABLE3``)
    adds the paper's mean column per controller when given.
    """
    runs = metrics if isinstance(metrics, dict) else {"": metrics}
    lines = []
    for name, m in runs.items():
        if name:
            lines.append(f"== {name} ==")
        hdr = f"{'axis':<6} {'mae':>9} {'rmse':>9} {'max':>9} {'mean':>10} {'win mae':>9} {'settle s':>9}"
        pp = (paper or {}).get(name)
        if pp:
            hdr += f" {'paper':>8}"
        lines.append(hdr)
        for a in AXES:
            s, w = m.axes[a], m.window_axes[a]
            unit = "m" if a in ("x", "y", "z") else "rad"
            row = (f"{a:<6} {s.mae:9.4f} {s.rmse:9.4f} {s.max:9.4f} {s.mean:10.4f} {w.mae:9.4f} "
                   f"{m.settling_time[a]:9.2f}")
            if pp:
                row += f" {pp[a]:8.4f}"
            lines.append(row + f"  {unit}")
        if np.isfinite(m.effort):
            lines.append(f"effort ∫‖u‖²dt = {m.effort:.4g}, total variation = {m.total_variation:.4g}"
                         + (f", saturated {m.pct_saturated:.1f} %" if np.isfinite(m.pct_saturated) else ""))
        for k, v in m.hgdo_rmse.items():
            lines.append(f"HGDO {k} RMSE = {v:.4g}")
    return "\n".join(lines)
