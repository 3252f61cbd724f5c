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

__all__ = [
    "AXES",
    "PAPER_TABLE3",
    "PAPER_TABLE3_PRINTED",
    "SETTLE_HOLD_S",
    "AxisStats",
    "FlightMetrics",
    "WindowNotCovered",
    "axis_error",
    "axis_stats",
    "check_span",
    "check_window",
    "compute_metrics",
    "error_axes",
    "first_settling",
    "format_table",
    "overshoot",
    "settling_time",
    "source_stats",
    "stats_json",
    "tracking_errors",
]

AXES = ("x", "y", "z", "roll", "pitch", "yaw")
BANDS = (0.02, 0.02, 0.02, 0.01, 0.01, 0.01)   # m, m, m, rad, rad, rad (DESIGN §8)
SETTLE_HOLD_S = 1.0   # s: "settled" = every position axis inside its BANDS band for this long

# Table 3 exactly as printed: (group, row label, axis, RFBL, NFTSMC, HGDO-NN-AFSMC) [m, rad]. DESIGN §6:
# the "Rotational"/"Attitude" group labels are swapped and "μ" is the yaw η.
PAPER_TABLE3_PRINTED = (
    ("Rotational", "ρd − ρ (rad)", "roll", 0.0013, 0.0012, 0.0005),
    ("Rotational", "χd − χ (rad)", "pitch", 0.0035, 0.0033, 0.0015),
    ("Rotational", "μd − μ (rad)", "yaw", 0.0575, 0.0516, 0.0298),
    ("Attitude", "xd − x (m)", "x", 0.0780, 0.0741, 0.0222),
    ("Attitude", "yd − y (m)", "y", 0.0034, 0.0033, 0.0016),
    ("Attitude", "zd − z (m)", "z", 0.2110, 0.1513, 0.0210),
)
# the same table by controller and axis (mean tracking error)
PAPER_TABLE3 = {c: {row[2]: row[3 + i] for row in PAPER_TABLE3_PRINTED}
                for i, c in enumerate(("rfbl", "nftsmc", "hgdo-nn-afsmc"))}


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


class WindowNotCovered(ValueError):
    """A metrics window that the flight's samples do not span."""


def check_window(t: ArrayLike, window: tuple[float, float]) -> None:
    """Raise ``WindowNotCovered`` (one line) unless the samples ``t`` [s] span ``window`` [s].

    Spanning allows one sample period of slack at either end (the last sample of a 30 s phase
    sampled at h is at 30 − h); an empty or reversed window is not covered either.
    """
    t = np.asarray(t, dtype=float)
    tol = 1.5 * float(np.median(np.diff(t))) if t.size > 1 else 0.0
    check_span(t.size, t[0] if t.size else None, t[-1] if t.size else None, tol, window)


def check_span(n: int, first: float | None, last: float | None, tol: float, window: tuple[float, float]) -> None:
    """``check_window`` from the samples' count ``n``, ``first`` and ``last`` times [s] and its
    slack ``tol`` [s] (1.5 × the median sample period; 0 for fewer than 2 samples)."""
    w0, w1 = float(window[0]), float(window[1])
    if n < 2 or not w0 < w1 or w0 < first - tol or w1 > last + tol:
        have = f"[{first:.2f}, {last:.2f}] s" if n else "no samples"
        raise WindowNotCovered(f"window [{w0:g}, {w1:g}] s is not covered by the flight's {have}")


def axis_error(i: int, p: ArrayLike, p_d: ArrayLike, euler: ArrayLike, euler_d: ArrayLike,
               rows: slice | np.ndarray = slice(None)) -> np.ndarray:
    """(m,) actual − desired of axis ``AXES[i]`` over ``rows`` (a slice or a bool mask): x, y, z [m]
    from ``p``/``p_d``, roll, pitch, yaw [rad] from ``euler``/``euler_d`` (each (n, 3)), the yaw
    wrapped to [−π, π). One column at a time: a whole flight's errors never exist all at once."""
    a, b = (p, p_d) if i < 3 else (euler, euler_d)
    k = i % 3
    e = np.asarray(a, float).reshape(-1, 3)[rows, k] - np.asarray(b, float).reshape(-1, 3)[rows, k]
    if i == 5:
        e = (e + np.pi) % (2 * np.pi) - np.pi
    return e


def tracking_errors(p: ArrayLike, p_d: ArrayLike, euler: ArrayLike, euler_d: ArrayLike) -> np.ndarray:
    """(n, 6) actual − desired: x, y, z [m] and roll, pitch, yaw [rad] (yaw wrapped to [−π, π))."""
    e = np.empty((np.asarray(p, float).reshape(-1, 3).shape[0], 6))
    for i in range(6):
        e[:, i] = axis_error(i, p, p_d, euler, euler_d)
    return e


def stats_json(stats: AxisStats) -> dict[str, float | None]:
    """{rmse, mae, max, mean} of one axis's statistics; NaN → None."""
    st = stats.to_json()
    return {k: (st[k] if np.isfinite(st[k]) else None) for k in ("rmse", "mae", "max", "mean")}


def _json_stats(e: np.ndarray) -> dict[str, float | None]:
    """{rmse, mae, max, mean} of one error column; NaN → None."""
    return stats_json(axis_stats(e))


def error_axes(e: ArrayLike, axes: tuple[str, ...] = AXES) -> dict[str, dict[str, float | None]]:
    """{axis: {rmse, mae, max, mean}} of error columns ``e`` (n, len(axes)); NaN → None."""
    e = np.asarray(e, dtype=float).reshape(-1, len(axes))
    return {a: _json_stats(e[:, i]) for i, a in enumerate(axes)}


def source_stats(cols: tuple, rows: slice | np.ndarray, after: np.ndarray | None = None,
                 axes: range = range(6)) -> tuple[dict, dict | None]:
    """({axis: {rmse, mae, max, mean}} over ``rows``, the same over those rows that are ``after``
    (bool (m,), or None: no such dict)) of the errors of ``cols`` = (p, p_d, euler, euler_d),
    for the axes ``AXES[i]``, i in ``axes``; one error column alive at a time."""
    whole: dict = {}
    later: dict | None = None if after is None else {}
    for i in axes:
        e = axis_error(i, *cols, rows=rows)
        whole[AXES[i]] = _json_stats(e)
        if later is not None:
            later[AXES[i]] = _json_stats(e[after])
    return whole, later


def first_settling(t: ArrayLike, e_p: ArrayLike, band: float = BANDS[0], hold_s: float = SETTLE_HOLD_S) -> float:
    """First time [s] from which every position error axis stays within ``band`` [m] for ``hold_s``.

    ``e_p`` (n, 3) [m] sampled at ``t`` (n,) [s]. The hold must lie inside the samples (a flight
    ending before ``t + hold_s`` has not shown it settled then). NaN if it never settles.
    """
    t = np.asarray(t, dtype=float)
    e_p = np.asarray(e_p, float).reshape(-1, 3)
    inside = np.abs(e_p[:, 0]) <= band          # axis by axis: no (n, 3) temporaries
    for k in (1, 2):
        inside &= np.abs(e_p[:, k]) <= band
    n = t.size
    idx = np.where(~inside, np.arange(n), n)
    next_out = np.minimum.accumulate(idx[::-1])[::-1]          # first outside sample at or after i
    t_out = np.where(next_out < n, t[np.minimum(next_out, n - 1)], np.inf)
    ok = inside & (t_out > t + hold_s) & (t[-1] >= t + hold_s) if n else inside
    return float(t[np.argmax(ok)]) if ok.any() else float("nan")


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
    window_covered: bool = True
    extras: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """Plain dict; NaN → None (JSON-safe)."""
        def c(x):
            if isinstance(x, float) and not np.isfinite(x):
                return None
            return x
        out: dict[str, Any] = {k: {kk: c(vv) for kk, vv in v.to_json().items()} for k, v in self.axes.items()}
        out["window"] = {"range_s": list(self.window), "covered": self.window_covered,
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


EFFORT_CHUNK = 16384    # rows of u per chunk of the effort's row sums (the values do not depend on it)


def _effort(t: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """(∫‖u‖² dt, Σ|Δu|) of commands ``u`` (n, k) at times ``t`` (n,) [s], the last step as long as
    the one before; in bounded temporaries, each sum in the order numpy gives the whole array."""
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2]))
    sq = np.empty(len(u))
    for lo in range(0, len(u), EFFORT_CHUNK):
        c = u[lo:lo + EFFORT_CHUNK]
        sq[lo:lo + EFFORT_CHUNK] = np.sum(c * c, axis=1)
    sq *= dt
    du = np.subtract(u[1:], u[:-1])           # = np.diff(u, axis=0)
    return float(np.sum(sq)), float(np.sum(np.abs(du, out=du)))


def compute_metrics(t: ArrayLike, p: ArrayLike, p_d: ArrayLike, euler: ArrayLike, euler_d: ArrayLike, *,
                    u: ArrayLike | None = None, saturated: ArrayLike | None = None,
                    d_hat: dict[str, ArrayLike] | None = None, d_true: dict[str, ArrayLike] | None = None,
                    window: tuple[float, float] | None = None, require_window: bool = False) -> FlightMetrics:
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
        [start, end] [s] of the steady window; the whole run if None. A window the samples do
        not span (``check_window``) gets NaN statistics and ``window_covered`` False.
    require_window : bool
        Raise ``WindowNotCovered`` instead for a window the samples do not span.
    """
    t = np.asarray(t, dtype=float)
    win = (float(t[0]), float(t[-1])) if window is None else (float(window[0]), float(window[1]))
    sel = (t >= win[0]) & (t <= win[1])
    covered = True
    if window is not None:
        try:
            check_window(t, win)
        except WindowNotCovered:
            if require_window:
                raise
            covered = False      # reported as not covered (NaN stats), never a one-sample statistic
    axes, waxes, st, ov = {}, {}, {}, {}
    for i, a in enumerate(AXES):     # one error column at a time (bounded temporaries)
        e = axis_error(i, p, p_d, euler, euler_d)
        axes[a] = axis_stats(e)
        waxes[a] = axis_stats(e[sel] if covered else ())
        st[a] = settling_time(t, e, BANDS[i])
        ov[a] = overshoot(e)
    effort = tv = pct = float("nan")
    if u is not None and t.size > 1:
        effort, tv = _effort(t, np.asarray(u, dtype=float))
    if saturated is not None:
        pct = float(100.0 * np.mean(np.asarray(saturated, dtype=bool)))
    hr: dict[str, float] = {}
    if d_hat is not None and d_true is not None:
        for k in d_hat:
            if k in d_true:
                dd = np.asarray(d_hat[k], float) - np.asarray(d_true[k], float)
                hr[k] = float(np.sqrt(np.mean(dd[sel] ** 2))) if covered and sel.any() else float("nan")
    return FlightMetrics(axes=axes, window_axes=waxes, window=win, settling_time=st, overshoot=ov,
                         effort=effort, total_variation=tv, pct_saturated=pct, hgdo_rmse=hr,
                         n_samples=int(t.size), window_covered=covered)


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
