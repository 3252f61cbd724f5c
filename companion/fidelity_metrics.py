"""Fidelity figures of one side (pure): spiral RMSE per axis, step responses, hover thrust, thrust map.

Inputs are the column dicts of :mod:`companion.fidelity` (numpy arrays; spiral in ENU/FLU, probe
in NED/FRD, s, m, rad). Definitions (the same on both sides, so their ratio is meaningful):

- rise time: 10 % → 90 % of the step, s;
- overshoot: peak beyond the step's final value, as a fraction of the step;
- settling: from the step until the response stays within 5 % of the step of its final value;
- latency: from the setpoint change to the attitude having moved 5 % of the step, s;
- hover thrust: mean normalised thrust over the 2 s before the first step;
- thrust gain: least-squares slope of vertical acceleration (up, m/s²) on Δ thrust, over the
  thrust steps (acceleration: slope of a line fitted to v_up over each step after 0.1 s).
"""

from __future__ import annotations

import numpy as np

__all__ = ["AXES", "EULER", "probe_metrics", "spiral_rmse", "step_response", "wrap_pi"]

AXES = ("x", "y", "z")
EULER = ("roll", "pitch", "yaw")
RISE_LO, RISE_HI = 0.1, 0.9
SETTLE_BAND = 0.05
LATENCY_FRACTION = 0.05
ACCEL_SKIP_S = 0.1          # s: thrust-step transient left out of the acceleration fit
HOVER_WINDOW_S = 2.0


def wrap_pi(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (−π, π]."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _first_cross(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """First time y reaches ``level`` (y normalised to rise from 0 to 1), linear between samples."""
    idx = np.flatnonzero(y >= level)
    if not len(idx):
        return float("nan")
    i = idx[0]
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - y[i - 1]) * (t[i] - t[i - 1]) / max(y[i] - y[i - 1], 1e-12))


def step_response(t: np.ndarray, y: np.ndarray, t0: float, t1: float, amp: float) -> dict:
    """Rise time, overshoot, settling time and latency of ``y`` for a step of ``amp`` at ``t0``.

    Normalised: y before t0 (its mean over the last 50 ms) → 0, that + ``amp`` → 1.
    """
    sel = (t >= t0 - 0.05) & (t < t1)
    ts, ys = t[sel], y[sel]
    if len(ts) < 5:
        return {"rise_s": float("nan"), "overshoot": float("nan"), "settling_s": float("nan"),
                "latency_s": float("nan")}
    y0 = float(np.mean(ys[ts < t0])) if np.any(ts < t0) else float(ys[0])
    n = (ys - y0) / amp
    after = ts >= t0
    ta, na = ts[after], n[after]
    rise = _first_cross(ta, na, RISE_HI) - _first_cross(ta, na, RISE_LO)
    outside = np.flatnonzero(np.abs(na - 1.0) > SETTLE_BAND)
    settling = float(ta[outside[-1] + 1] - t0) if len(outside) and outside[-1] + 1 < len(ta) else (
        0.0 if not len(outside) else float("nan"))
    return {"rise_s": float(rise), "overshoot": float(max(np.max(na) - 1.0, 0.0)),
            "settling_s": settling, "latency_s": float(_first_cross(ta, na, LATENCY_FRACTION) - t0)}


def _thrust_map(t: np.ndarray, v_up: np.ndarray, events: list[dict], hover: float) -> dict:
    pts = []
    for e in events:
        if e["axis"] != "thrust":
            continue
        sel = (t >= e["t0"] + ACCEL_SKIP_S) & (t < e["t1"])
        if np.count_nonzero(sel) >= 5:
            pts.append((e["amp"], float(np.polyfit(t[sel], v_up[sel], 1)[0])))
    if len(pts) < 2:
        return {"thrust_gain": float("nan"), "points": pts}
    d, a = np.array(pts).T
    gain = float(np.dot(d, a) / np.dot(d, d))      # through the origin: Δthrust 0 hovers
    return {"thrust_gain": gain, "accel_per_hover": gain * hover, "points": [list(p) for p in pts]}


def _unwrap_yaw(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return np.column_stack([a[:, 0], a[:, 1], np.unwrap(a[:, 2])])


def step_windows(probe: dict, events: list[dict]) -> list[tuple[dict, int, float]]:
    """Per attitude step: (event, axis index, step asked for [rad]).

    The step asked for is the command during the step minus the *estimated* attitude over the
    50 ms before it (what the FC's attitude loop sees); truth is normalised by the same step,
    since truth and estimate differ by the estimator's bias.
    """
    t = np.asarray(probe["t"], dtype=float)
    est, cmd = _unwrap_yaw(probe["euler"]), _unwrap_yaw(probe["cmd"])
    out = []
    for e in events:
        if e["axis"] not in EULER or e["name"].endswith("_back"):
            continue
        i = EULER.index(e["axis"])
        during, before = (t >= e["t0"]) & (t < e["t1"]), (t >= e["t0"] - 0.05) & (t < e["t0"])
        if not np.any(during) or not np.any(before):
            continue
        target, y0 = float(np.median(cmd[during, i])), float(np.mean(est[before, i]))
        if i == 2:       # unwrapped yaw: bring the command onto the estimate's branch
            target += 2 * np.pi * np.round((y0 - target) / (2 * np.pi))
        out.append((e, i, target - y0))
    return out


def probe_metrics(probe: dict, events: list[dict], source: str = "euler") -> dict:
    """Step metrics per axis, hover thrust and thrust map from a probe run.

    ``source`` is ``"euler"`` (the FC's estimate) or ``"euler_true"`` (ground truth); steps are
    normalised as :func:`step_windows` says.
    """
    t = np.asarray(probe["t"], dtype=float)
    eul = _unwrap_yaw(probe[source])
    out: dict = {}
    for e, i, delta in step_windows(probe, events):
        out[e["axis"]] = step_response(t, eul[:, i], e["t0"], e["t1"], delta)
    first = min(e["t0"] for e in events)
    win = (t >= first - HOVER_WINDOW_S) & (t < first)
    hover = float(np.mean(np.asarray(probe["thrust"])[win]))
    out["hover_thrust"] = hover
    v_up = -np.asarray(probe["v"], dtype=float)[:, 2]
    out["thrust_map"] = _thrust_map(t, v_up, events, hover)
    return out


def spiral_rmse(spiral: dict, truth: bool) -> dict:
    """Per-axis RMSE over the spiral: position [m] vs reference, attitude [rad] vs the filtered command."""
    p = np.asarray(spiral["p_true" if truth else "p"], dtype=float)
    e = np.asarray(spiral["euler_true" if truth else "euler"], dtype=float)
    ep = p - np.asarray(spiral["p_d"], dtype=float)
    ee = wrap_pi(e - np.asarray(spiral["euler_d"], dtype=float))
    ok = np.all(np.isfinite(ep), axis=1) & np.all(np.isfinite(ee), axis=1)
    if not np.any(ok):
        return {}
    out = {a: float(np.sqrt(np.mean(ep[ok, i] ** 2))) for i, a in enumerate(AXES)}
    out.update({a: float(np.sqrt(np.mean(ee[ok, i] ** 2))) for i, a in enumerate(EULER)})
    out["xyz"] = float(np.sqrt(np.mean(np.sum(ep[ok] ** 2, axis=1))))
    return out
