"""One in-process flight reduced to what the tuner, sweeps and ``compare`` need: truth metrics.

``fly_truth`` flies ``harness.engine.fly_in_process`` and returns a plain dict (JSON-able):
``truth`` and ``estimate`` per axis (x, y, z [m] ENU; roll, pitch, yaw [rad]) with
``{"rmse", "mae", "max", "mean"}`` over the metrics phase (the spiral on missions, else the run),
``rmse_3d`` (truth, [m]), ``effort`` (mean ‖τ/τ_max‖² in actuator mode; mean (Δθ/0.03 rad)² of the
attitude setpoint's step-to-step rotation in attitude mode; over the metrics phase),
``completed``, ``crashed``, ``reason``. Truth is the SITL's true state (shared contract); when the
engine's result carries ``truth`` (branch h/truthmetrics) it is used as is, otherwise it is taken
here from the in-process SITL at each state message the companion answered (same definition:
true state vs reference; attitude vs the filtered command the attitude loop tracks).
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from mavlink_defs.timebase import US_PER_S, us_from_s

__all__ = ["AXES", "fly_truth", "rmse_3d"]

AXES = ("x", "y", "z", "roll", "pitch", "yaw")
RMSE_CAP_M = 5.0     # m: a flight that left the trajectory counts this much, not inf/NaN


def rmse_3d(axes: dict) -> float:
    """3-D position RMSE [m] from per-axis stats (√(Σ rmse²) over x, y, z), capped at RMSE_CAP_M."""
    v = math.sqrt(sum(float(axes[a]["rmse"]) ** 2 for a in ("x", "y", "z")))
    return v if math.isfinite(v) and v < RMSE_CAP_M else RMSE_CAP_M


def _fly_recording_truth(sc, controller, mode, seed, duration, gains, payload_drop_s=None, impair=None):
    """``fly_in_process`` with the true state sampled at every state message (fallback path), an
    optional payload drop at sim time ``payload_drop_s`` [s] the companion is not told of, and an
    optional sim-time link impairment ``impair`` (spec string, ``harness.impaired``)."""
    from harness import engine
    from sitl.runner import Runner
    truth: dict[int, tuple] = {}
    drop_us = None if payload_drop_s is None else int(payload_drop_s * US_PER_S)

    class _TruthRunner(Runner):
        def steps(self):
            dropped = False
            if impair is not None:
                from harness.impaired import SimLinkImpairment
                SimLinkImpairment(impair).install(self)
            for w in super().steps():
                if drop_us is not None and not dropped and self.t_us >= drop_us:
                    dropped = self.veh.release_payload() or True
                tr = self.veh.truth()
                truth[self.t_us] = (tr["p_ned"], tr["q"])
                yield w

    import sitl.runner as sr
    saved = sr.Runner
    sr.Runner = _TruthRunner        # the engine imports Runner from sitl.runner at call time
    try:
        r = engine.fly_in_process(sc, controller, mode, seed=seed, duration=duration, gains=gains)
    finally:
        sr.Runner = saved
    return r, truth


def _truth_axes(r, truth: dict[int, tuple]) -> dict:
    from companion.metrics import axis_stats
    from mavlink_defs.frames import enu_from_ned, euler_from_quat, q_enu_flu_from_ned_frd
    smp = _metric_samples(r)
    p, pd, eu, eud = [], [], [], []
    for s in smp:
        tr = truth.get(us_from_s(s.state.t))
        if tr is None:
            continue
        p.append(enu_from_ned(tr[0]))
        eu.append(euler_from_quat(q_enu_flu_from_ned_frd(tr[1])))
        pd.append(s.ref.p)
        eud.append(s.internals.get("euler_d_filt", s.internals.get("euler_d", (0.0, 0.0, s.ref.yaw))))
    if not p:
        raise RuntimeError("no true state matched the companion's samples")
    e = np.concatenate([np.asarray(p) - np.asarray(pd), np.asarray(eu) - np.asarray(eud, float)], axis=1)
    e[:, 5] = (e[:, 5] + np.pi) % (2 * np.pi) - np.pi
    return {a: axis_stats(e[:, i]).to_json() for i, a in enumerate(AXES)}


def _metric_samples(r) -> list:
    sp = [s for s in r.samples if s.phase == "spiral"]
    return sp if sp else list(r.samples)


ATT_STEP_REF_RAD = 0.03    # [rad] attitude-setpoint change per step that costs as much as a full torque


def _effort(r, sc, mode: str) -> float:
    """Effort / chattering over the metrics phase, the same weight for every controller.

    Actuator mode: mean ‖τ/τ_max‖². Attitude mode: mean (Δθ/0.03 rad)², Δθ the rotation between
    consecutive attitude setpoints (the FC sees a chattering setpoint as a demand it cannot follow).
    """
    smp = _metric_samples(r)
    if mode != "actuator":
        q = np.array([s.command.q_d for s in smp], float)
        if len(q) < 2:
            return 0.0
        dot = np.clip(np.abs(np.sum(q[1:] * q[:-1], axis=1)), 0.0, 1.0)
        return float(np.mean((2.0 * np.arccos(dot) / ATT_STEP_REF_RAD) ** 2))
    from companion.control_loop import command_vector
    tq = np.asarray(sc.vehicle.limits.torque_max, float)
    u = np.array([command_vector(s.command)[1:4] for s in smp])
    return float(np.mean(np.sum((u / tq) ** 2, axis=1))) if u.size else 0.0


def fly_truth(scenario, controller: str, mode: str, *, seed: int | None = None,
              duration: float | None = None, gains: str | None = None,
              payload_drop_s: float | None = None, impair: str | None = None) -> dict[str, Any]:
    """Fly once in-process; truth/estimate metrics as a plain dict (module doc).

    Parameters
    ----------
    scenario : str or mavlink_defs.scenario.Scenario
        Scenario (bundled name, path or loaded).
    controller, mode : str
        Registry name; "actuator" or "attitude".
    seed : int, optional
        Noise/turbulence seed (default: the scenario's run.seed).
    duration : float, optional
        Spiral length override [s].
    gains : str, optional
        Gains file (name or path); default the scenario's.
    payload_drop_s : float, optional
        Sim time [s] at which the SITL drops the payload, unannounced (an unmodelled mass change).
    impair : str, optional
        Link impairment spec (``mavlink_defs.impair`` syntax) applied in sim time (``harness.impaired``).
    """
    from mavlink_defs.scenario import Scenario, load_scenario
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    out: dict[str, Any] = {"controller": controller, "mode": mode}
    try:
        r, truth = _fly_recording_truth(sc, controller, mode, seed, duration, gains, payload_drop_s, impair)
        axes = r.truth if isinstance(getattr(r, "truth", None), dict) else _truth_axes(r, truth)
    except Exception as e:  # noqa: BLE001 — a gain set that breaks the flight is a result, not an error
        out.update(completed=False, crashed=True, reason=f"{type(e).__name__}: {e}"[:300], truth=None,
                   estimate=None, rmse_3d=RMSE_CAP_M, effort=0.0)
        return out
    est = getattr(r, "estimate", None)
    est = est if isinstance(est, dict) else r.metrics
    out.update(completed=bool(r.completed), crashed=False, reason=r.extra.get("reason", ""),
               truth={a: dict(axes[a]) for a in AXES}, estimate={a: dict(est[a]) for a in AXES},
               rmse_3d=rmse_3d(axes), effort=_effort(r, sc, mode),
               metrics_source="truth", pid=os.getpid())
    return out
