"""Flight-result metrics by source: truth and the FC estimate, side by side (DESIGN §8).

The shared result contract (``FlightResult.to_json()``, ``companion report --json``): per axis
x, y, z [m] and roll, pitch, yaw [rad] ``{"rmse", "mae", "max", "mean"}`` over the metrics
phase (the spiral on missions, else the run), under the keys

- ``metrics_source``: "truth" when the SITL's true state was available, else "estimate";
- ``truth`` / ``estimate``: true state / the FC's estimate (what the companion saw) against the
  reference; attitude against the command the attitude loop tracks (``tracked_attitude``);
- ``truth_settled`` / ``estimate_settled``: the same from ``settled_from_s`` on, the first
  settling: the first time every position axis of the primary source's error stays inside its
  DESIGN §8 band (2 cm) for ``SETTLE_HOLD_S`` (1 s) — None if it never settles in the phase;
- ``attitude_raw``: the primary source's attitude against the raw (unfiltered eq. 50) command.

Times are flight time [s] (since the controller took over), the clock of ``steady_window_s``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from companion.metrics import (
    AXES,
    FlightMetrics,
    WindowNotCovered,
    axis_error,
    check_window,
    compute_metrics,
    first_settling,
    source_stats,
)
from companion.truth import TruthNotCovered, TruthSeries
from mavlink_defs.timebase import us_from_s

__all__ = [
    "CONTRACT_KEYS",
    "Sourced",
    "StepSeries",
    "Summary",
    "assemble",
    "make_contract",
    "evaluate",
    "format_sources",
    "metrics_phase",
    "metrics_text",
    "series_from_samples",
    "summarize",
    "tracked_attitude",
]

CONTRACT_KEYS = ("metrics_source", "truth", "truth_settled", "settled_from_s", "estimate", "estimate_settled",
                 "attitude_raw")


@dataclass(frozen=True)
class StepSeries:
    """Per controller step: flight time ``t`` [s], FC time ``t_us`` [µs], ``phase``, reference
    ``p_d`` ENU [m], estimate ``p_est`` [m] / ``euler_est`` [rad], tracked and raw attitude
    commands ``euler_cmd`` / ``euler_raw`` [rad], applied command ``u`` (n, 4)."""
    t: NDArray
    t_us: NDArray
    phase: NDArray
    p_d: NDArray
    p_est: NDArray
    euler_est: NDArray
    euler_cmd: NDArray
    euler_raw: NDArray
    u: NDArray


def tracked_attitude(mode: str, command, internals: dict) -> NDArray:
    """(roll, pitch, yaw) [rad] the attitude loop tracks.

    Actuator mode: the companion's own attitude law tracks the command filter's output
    (``euler_d_filt``); attitude mode: the FC's attitude loop is given the setpoint quaternion.
    """
    if mode == "attitude" and getattr(command, "q_d", None) is not None:
        from mavlink_defs.frames import euler_from_quat
        return euler_from_quat(command.q_d)
    return np.asarray(internals.get("euler_d_filt", internals.get("euler_d")), dtype=float)


def raw_attitude(internals: dict, ref_yaw: float) -> NDArray:
    """The raw eq. 50 command (roll, pitch, yaw) [rad] a step logged."""
    return np.asarray(internals.get("euler_d", (0.0, 0.0, ref_yaw)), dtype=float)


def series_from_samples(samples: list, mode: str) -> StepSeries:
    """StepSeries from ``companion.control_loop.Sample`` objects."""
    from companion.control_loop import command_vector

    def arr(f, width):
        return np.array([f(s) for s in samples], dtype=float).reshape(-1, width)
    return StepSeries(
        t=np.array([s.t for s in samples], dtype=float),
        t_us=np.array([us_from_s(s.state.t) for s in samples], dtype=np.int64),
        phase=np.array([s.phase for s in samples]),
        p_d=arr(lambda s: s.ref.p, 3), p_est=arr(lambda s: s.state.p, 3), euler_est=arr(lambda s: s.state.euler, 3),
        euler_cmd=arr(lambda s: tracked_attitude(mode, s.command, s.internals), 3),
        euler_raw=arr(lambda s: raw_attitude(s.internals, s.ref.yaw), 3),
        u=arr(lambda s: command_vector(s.command), 4))


def _rows(sel: NDArray) -> NDArray | slice:
    """An index for the rows ``sel`` (bool mask): a slice of every row when it selects all, so
    indexing gives a view instead of a copy of a whole flight's columns (same values)."""
    return slice(None) if sel.all() else sel


def _max_distance(p: NDArray, p_d: NDArray, rows: NDArray | slice, chunk: int = 16384) -> float:
    """max ‖p − p_d‖ [m] over ``rows`` (a slice of every row or a bool mask) of (n, 3) positions,
    ``chunk`` rows at a time (no (n, 3) temporaries)."""
    mask = rows if isinstance(rows, np.ndarray) else None
    best = []
    for lo in range(0, len(p), chunk):
        a, b = p[lo:lo + chunk], p_d[lo:lo + chunk]
        if mask is not None:
            a, b = a[mask[lo:lo + chunk]], b[mask[lo:lo + chunk]]
        if len(a):
            best.append(np.linalg.norm(a - b, axis=1).max())
    return float(np.max(np.array(best)))     # NaN-propagating, whatever the chunks (Python's max is not)


def metrics_phase(phase: NDArray) -> tuple[NDArray, str]:
    """(mask, name) of the metrics phase: the spiral on missions (they take off first), else all."""
    spiral = phase == "spiral"
    if spiral.any() and (phase == "takeoff").any():     # no list of every step's phase
        return spiral, "spiral"
    return np.ones(len(phase), dtype=bool), "whole"


@dataclass(frozen=True)
class Sourced:
    """The primary source's state at every step and the contract dict over the metrics phase."""
    source: str
    p: NDArray                # (n, 3) ENU [m] truth (or estimate)
    euler: NDArray            # (n, 3) [rad]
    contract: dict
    notes: list[str] = field(default_factory=list)


def evaluate(s: StepSeries, truth: TruthSeries | None, sel: NDArray) -> Sourced:
    """Truth (when given and covering the steps) and estimate metrics over the steps ``sel``.

    One error column at a time (``source_stats``), the steps' columns read in place."""
    notes: list[str] = []
    p_true = eu_true = None
    if truth is not None:
        try:
            p_true, eu_true = truth.at(s.t_us)
        except TruthNotCovered as e:
            notes.append(f"truth not used: {e}")
    source = "truth" if p_true is not None else "estimate"
    p, eu = (p_true, eu_true) if p_true is not None else (s.p_est, s.euler_est)
    rows = _rows(sel)
    t = s.t[rows]
    prim = (p, s.p_d, eu, s.euler_cmd)
    e_pos = np.empty((t.size, 3))
    for i in range(3):
        e_pos[:, i] = axis_error(i, *prim, rows=rows)
    ts = first_settling(t, e_pos) if t.size else float("nan")
    del e_pos
    settled_from = float(ts) if np.isfinite(ts) else None
    after = None if settled_from is None else t >= settled_from
    est = source_stats((s.p_est, s.p_d, s.euler_est, s.euler_cmd), rows, after)
    true = source_stats(prim, rows, after) if p_true is not None else None
    raw = source_stats((p, s.p_d, eu, s.euler_raw), rows, axes=range(3, 6))[0]
    return Sourced(source=source, p=p, euler=eu, contract=make_contract(source, settled_from, est, true, raw), notes=notes)


def make_contract(source: str, settled_from: float | None, est: tuple[dict, dict | None],
             true: tuple[dict, dict | None] | None, raw: dict) -> dict:
    """The contract dict (``CONTRACT_KEYS``) from the (whole, settled) per-axis dicts of the
    estimate and of truth (None: no truth), and the raw command's attitude dict."""
    c: dict = {"metrics_source": source, "truth": None, "truth_settled": None, "settled_from_s": settled_from,
               "estimate": est[0], "estimate_settled": est[1]}
    if true is not None:
        c["truth"], c["truth_settled"] = true
    c["attitude_raw"] = raw
    return c


def _cell(d: dict | None, axis: str, key: str) -> str:
    v = None if d is None else d.get(axis, {}).get(key)
    return f"{v:9.4f}" if v is not None else f"{'—':>9}"


def format_sources(c: dict) -> str:
    """Text table of a contract dict: primary (truth) RMSE/MAE/max, settled RMSE, estimate, raw command."""
    prim = c.get(c["metrics_source"]) or c.get("estimate")
    sett = c.get(f"{c['metrics_source']}_settled")
    lab = c["metrics_source"]
    sf = c.get("settled_from_s")
    head = ("truth = the SITL's true state, est = the FC estimate the companion flew on" if lab == "truth"
            else "errors against the FC estimate (no truth available)")
    sett_txt = (f"settled = from t = {sf:.2f} s (first 1 s with every position axis inside 2 cm)" if sf is not None
                else "never settled (every position axis inside 2 cm for 1 s): no settled statistics")
    lines = [f"{head}; raw-cmd = attitude vs the unfiltered eq. 50 command", sett_txt,
             (f"{'axis':<6} {lab + ' rmse':>11} {'mae':>9} {'max':>9} {'settled':>9} {'est rmse':>9} "
              f"{'est mae':>9} {'raw-cmd':>9}")]
    for a in AXES:
        unit = "m" if a in ("x", "y", "z") else "rad"
        raw = _cell(c.get("attitude_raw"), a, "rmse") if unit == "rad" else f"{'':>9}"
        lines.append(f"{a:<6}   {_cell(prim, a, 'rmse')} {_cell(prim, a, 'mae')} {_cell(prim, a, 'max')} "
                     f"{_cell(sett, a, 'rmse')} {_cell(c.get('estimate'), a, 'rmse')} "
                     f"{_cell(c.get('estimate'), a, 'mae')} {raw}  {unit}")
    r3 = [rmse_3d(d) for d in (prim, sett, c.get("estimate"))]
    lines.append(f"3-D position RMSE: {lab} {r3[0]:.4f} m" + (f" (settled {r3[1]:.4f} m)" if sett else "")
                 + (f", estimate {r3[2]:.4f} m" if lab == "truth" else ""))
    return "\n".join(lines)


def rmse_3d(axes: dict | None) -> float:
    """√(rmse_x² + rmse_y² + rmse_z²) [m] of a per-axis dict (NaN when absent)."""
    if not axes or any(axes.get(a, {}).get("rmse") is None for a in ("x", "y", "z")):
        return float("nan")
    return float(np.sqrt(sum(axes[a]["rmse"] ** 2 for a in ("x", "y", "z"))))


@dataclass(frozen=True)
class Summary:
    """A flight's metrics: ``table`` (primary source, DESIGN §8 extras), ``metrics`` and ``steady``
    (per axis, primary source; ``steady`` is {} for a window the flight does not cover), ``extra``
    (details, whole flight, window, notes) and ``contract`` (the ``CONTRACT_KEYS``)."""
    table: FlightMetrics
    metrics: dict
    steady: dict
    extra: dict
    contract: dict


def summarize(s: StepSeries, truth: TruthSeries | None, window_s: tuple[float, float],
              note: str | None = None, require_window: bool = False) -> Summary:
    """Metrics of a flight's steps; the steady window ``window_s`` [s] counts from the spiral start
    on missions. Truth is the primary source when it covers the steps, else the estimate. A window
    the steps do not span is reported as not covered, or raises ``WindowNotCovered`` when
    ``require_window``."""
    mask, phase_name = metrics_phase(s.phase)
    src = evaluate(s, truth, mask)
    sel = _rows(mask)
    window = window_s
    whole = None
    if phase_name == "spiral":
        t_sp = s.t[sel][0]
        window = (t_sp + window[0], t_sp + window[1])
        whole = compute_metrics(s.t, src.p, s.p_d, src.euler, s.euler_cmd).to_json()
    m = compute_metrics(s.t[sel], src.p[sel], s.p_d[sel], src.euler[sel], s.euler_cmd[sel], u=s.u[sel],
                        window=window, require_window=require_window)
    return assemble(m, src.contract, ([note] if note else []) + src.notes, phase_name, whole,
                    lambda: check_window(s.t[sel], window), _max_distance(src.p, s.p_d, sel))


def assemble(m: FlightMetrics, contract: dict, notes: list[str], phase_name: str, whole: dict | None,
             check, max_error: float) -> Summary:
    """The ``Summary`` from the metrics phase's ``m``, the contract dict, the notes, the whole
    flight's metrics JSON (None: the phase is the flight), ``check`` (raises ``WindowNotCovered``
    saying why the steady window is not covered) and the max position error [m]."""
    extra: dict = {"metrics_notes": notes}
    if whole is not None:
        extra["whole_flight"] = whole
    mj = m.to_json()
    steady = mj.pop("window")
    extra["steady_window_s"] = steady.pop("range_s")
    if not steady.pop("covered"):
        try:
            check()
        except WindowNotCovered as e:
            extra["steady_window_note"] = str(e)
        steady = {}
    # "metrics" and "steady" hold the per-axis errors only (issue 3's shape); the rest goes beside
    extra["details"] = {k: v for k, v in mj.items() if k not in AXES}
    extra["phase_metrics"] = phase_name
    extra["max_position_error_m"] = max_error
    return Summary(table=m, metrics={a: mj[a] for a in AXES}, steady=steady, extra=extra,
                   contract={k: contract[k] for k in CONTRACT_KEYS})


def metrics_text(contract: dict, steady: dict, extra: dict) -> str:
    """What ``companion fly`` and ``companion report`` print: the source table, the steady window, notes."""
    ph = "spiral phase" if extra.get("phase_metrics") == "spiral" else "whole flight"
    w = extra.get("steady_window_s")
    if steady:
        win = f"steady window {w} s: {contract['metrics_source']} MAE " + ", ".join(
            f"{a} {steady[a]['mae']:.4f}" for a in AXES)
    else:
        win = f"steady window {w} s: {extra.get('steady_window_note', 'not covered')}"
    lines = [f"errors over the {ph} (m, rad)", format_sources(contract), win]
    return "\n".join(lines + [f"note: {n}" for n in extra.get("metrics_notes", [])])
