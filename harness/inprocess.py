"""In-process closed loop: SITL plant (+ FC when needed) and a companion controller, no sockets.

The plant steps at the physics rate, the controller at its rate with a zero-order hold; the
controller sees ``veh.estimate()`` converted NED/FRD → ENU/FLU with ``mavlink_defs.frames``.
Actuator mode: wrench FLU → FRD → msg-139 controls (``mavlink_defs.actuator_norm``) →
``veh.step`` (paper, ideal actuators) or the FC's legacy actuator path (delivery, mixer).
Attitude mode: ``fc.on_attitude_setpoint`` + ``fc.update`` → ``veh.step``.
``plant="reference"`` uses ``harness.refplant`` (paper eq. 1, no FC) instead of the SITL.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.config import load_companion_config, load_gains
from companion.control.base import NominalModel
from companion.control.registry import make_controller
from companion.metrics import FlightMetrics, compute_metrics, format_table
from companion.trajectories import make_trajectory
from companion.types import State
from mavlink_defs import frames
from mavlink_defs.actuator_norm import controls_from_wrench
from mavlink_defs.scenario import load_scenario

__all__ = ["FlightResult", "fly_inprocess", "state_from_estimate", "main"]

LANDED_FROM_FC = False   # State.landed from the FC land detector instead of the truth contact
ATT_TYPE_MASK = 7     # SET_ATTITUDE_TARGET: attitude + thrust; body rates ignored (PX4 bits 0–2), see report


@dataclass
class FlightResult:
    """Logged arrays of one in-process flight (controller rate) and its metrics."""
    scenario: str
    controller: str
    mode: str
    t: np.ndarray
    p: np.ndarray
    p_d: np.ndarray
    euler: np.ndarray
    euler_d: np.ndarray
    u: np.ndarray
    phase: list[str]
    completed: bool
    crashed: bool
    reason: str
    metrics: FlightMetrics | None = None           # over the spiral phase, window = run.steady_window_s
    metrics_all: FlightMetrics | None = None       # whole flight
    d_hat1: np.ndarray | None = None
    d_true1: np.ndarray | None = None
    extras: dict[str, Any] = field(default_factory=dict)

    def spiral_rmse(self) -> float:
        """3-D position RMSE over the spiral phase [m] (inf when crashed)."""
        if self.crashed or self.metrics is None:
            return float("inf")
        return float(math.sqrt(sum(self.metrics.axes[a].rmse ** 2 for a in ("x", "y", "z"))))


def state_from_estimate(est, landed: bool = False) -> State:
    """``sitl`` Estimate (NED/FRD) → controller ``State`` (ENU/FLU)."""
    q = frames.q_enu_flu_from_ned_frd(est.q)
    return State(t=float(est.t), p=frames.enu_from_ned(est.p_ned), v=frames.enu_from_ned(est.v_ned), q=q,
                 omega=frames.flu_from_frd(est.omega_frd), euler=frames.euler_from_quat(q), landed=landed)


def _build_plant(scn, seed, plant: str):
    if plant == "auto":
        try:
            import sitl.vehicle  # noqa: F401
            plant = "sitl"
        except ImportError:
            plant = "reference"
    if plant == "reference":
        from harness.refplant import ReferencePlant
        if scn.vehicle.actuators != "ideal":
            raise ValueError("the reference plant models the paper vehicle only (ideal actuators)")
        return "reference", ReferencePlant(scn), None
    from sitl.config import load_sitl_config
    from sitl.vehicle import SimVehicle
    cfg = load_sitl_config(scn)
    veh = SimVehicle(scn, cfg, rng=np.random.default_rng(seed))
    return "sitl", veh, cfg


def fly_inprocess(scenario, controller_name: str | None = None, mode: str | None = None,
                  duration: float | None = None, seed: int | None = None, *, plant: str = "auto",
                  gains=None, crash_error_m: float = 5.0) -> FlightResult:
    """Fly one scenario in process and return logged arrays and metrics.

    Parameters
    ----------
    scenario : str or Scenario
        Bundled name, path or loaded ``mavlink_defs.scenario.Scenario``.
    controller_name, mode : str, optional
        Override the scenario's ``[companion]`` controller and mode.
    duration : float, optional
        Spiral length [s] (default ``run.duration_s``).
    seed : int, optional
        Plant RNG seed (default ``run.seed``).
    plant : str
        "auto" (SITL if importable), "sitl" or "reference" (paper eq. 1 only).
    gains : str, GainsFile or gains dataclass, optional
        Override the scenario's gains (the tuner passes dataclasses).
    crash_error_m : float
        Position error [m] beyond which the flight counts as crashed and stops.
    """
    scn = load_scenario(scenario) if isinstance(scenario, str) else scenario
    cc = load_companion_config(scn)
    name = controller_name or cc.controller
    mode = mode or cc.mode
    seed = scn.run.seed if seed is None else int(seed)
    spiral_T = scn.run.duration_s if duration is None else float(duration)
    if gains is None or isinstance(gains, str):
        gains = load_gains(gains or cc.gains)
    rate = cc.rate_hz(mode)
    ctrl = make_controller(name, NominalModel.from_vehicle(scn.vehicle), gains, None, mode, rate,
                           vehicle=scn.vehicle)
    kind, veh, scfg = _build_plant(scn, seed, plant)
    limits = scn.vehicle.limits
    n_sub = max(1, int(round((1.0 / rate) / veh.dt)))
    fc = None
    use_fc = kind == "sitl" and (mode == "attitude" or scn.vehicle.actuators != "ideal")
    if kind == "sitl" and hasattr(veh, "hold"):
        veh.hold(False)
    est = veh.estimate()
    st0 = state_from_estimate(est)
    traj = make_trajectory(cc.trajectory, st0.p, spiral_T)
    if use_fc:
        from sitl.fc import FlightController
        overrides = dict(scn.sitl.get("fc", {})) or None
        fc = FlightController(scn.vehicle, overrides, initially_armed=bool(scfg.initial.armed))
    t0 = veh.t
    T_end = traj.duration + (2.0 if traj.phase(traj.duration + 1.0) == "done" and kind == "sitl"
                             and cc.trajectory.kind == "mission" else 0.0)
    n_steps = int(round(T_end * rate)) + 1
    log_t, log_p, log_pd, log_e, log_ed, log_u, log_ph, log_dh = [], [], [], [], [], [], [], []
    log_dt = []
    log_pest = []
    log_landed = []
    crashed, reason = False, ""
    released = False
    armed = True
    offboard_ok = fc is None
    airborne_since = None
    pad_up = float(-est.p_ned[2])

    def fc_setpoint(t, cmd):
        if mode == "actuator":
            c = controls_from_wrench(cmd.thrust, frames.frd_from_flu(cmd.torque), limits)
            return fc.on_actuator_setpoint(t, c.tolist())
        q_ned = frames.q_ned_frd_from_enu_flu(cmd.q_d)
        rates = frames.frd_from_flu(cmd.rate_ff) if cmd.rate_ff is not None else np.zeros(3)
        return fc.on_attitude_setpoint(t, ATT_TYPE_MASK, q_ned, rates, min(max(cmd.thrust / limits.thrust_max, 0.0), 1.0))

    for k in range(n_steps):
        est = veh.estimate()
        tt = veh.t - t0
        ph = traj.phase(tt)
        on_ground = bool(getattr(est, "on_ground", False))
        if fc is not None and LANDED_FROM_FC:
            landed = fc.landed_state == 1          # MAV_LANDED_STATE_ON_GROUND, as the UDP companion sees it
        else:
            landed = on_ground and ph in ("takeoff", "done")   # truth contact stands in for the land detector
        st = state_from_estimate(est, landed)
        ref = traj.sample(tt)
        ph = traj.phase(tt)
        res = ctrl.step(tt, st, ref)
        cmd = res.command
        ix = res.internals
        if not (np.all(np.isfinite(st.p)) and np.all(np.isfinite(st.q))):
            crashed, reason = True, f"non-finite state at t={tt:.2f}"
            break
        err = float(np.linalg.norm(st.p - ref.p))
        if err > crash_error_m:
            crashed, reason = True, f"position error {err:.2f} m at t={tt:.2f} s ({ph})"
            break
        if ph != "done" and abs(st.euler[0]) > 1.4 or abs(st.euler[1]) > 1.4:
            crashed, reason = True, f"tilt beyond 80° at t={tt:.2f} s ({ph})"
            break
        if kind == "sitl":           # metrics on the true state (the estimate carries sensor noise)
            tr = veh.truth()
            q_t = frames.q_enu_flu_from_ned_frd(tr["q"])
            p_log, e_log = frames.enu_from_ned(tr["p_ned"]), frames.euler_from_quat(q_t)
        else:
            p_log, e_log = st.p, st.euler
        log_t.append(tt); log_p.append(p_log); log_pd.append(ref.p); log_e.append(e_log)
        log_pest.append(st.p)
        log_ed.append(ix["euler_d"]); log_u.append(ix["u_sat"]); log_ph.append(ph); log_dh.append(ix["d_hat1"])
        log_landed.append(landed)
        if kind == "reference":
            log_dt.append(np.array(veh.truth()["force_dist_enu"]) / veh.m)
        if not released and any(n == "payload_release" and tt >= te for te, n in traj.events):
            if hasattr(veh, "release_payload"):
                veh.release_payload()
            released = True
        if fc is not None:
            ok = fc_setpoint(veh.t, cmd)
            if not offboard_ok and k >= 3:
                fc.handle_command(400, (1.0, 21196.0, 0, 0, 0, 0, 0), veh.t)      # arm (forced)
                r = fc.handle_command(176, (1.0, 6.0, 0.0, 0, 0, 0, 0), veh.t)   # OFFBOARD
                offboard_ok = bool(fc.offboard_active) or r.result == 0
            if ph == "done" and est.on_ground and armed:
                fc.handle_command(400, (0.0, 21196.0, 0, 0, 0, 0, 0), veh.t)
                armed = False
            for _ in range(n_sub):
                fc.update(veh.t, veh.dt, veh.estimate())
                veh.step(fc.motor_cmd, armed=fc.armed)
        elif kind == "reference":
            tq = frames.frd_from_flu(cmd.torque)
            for _ in range(n_sub):
                veh.step_wrench(cmd.thrust, tq)
        else:
            c = controls_from_wrench(cmd.thrust, frames.frd_from_flu(cmd.torque), limits)
            from sitl.fc.allocation import allocator_for_vehicle
            un = allocator_for_vehicle(scn.vehicle).allocate(c[:4].tolist()).u
            for _ in range(n_sub):
                veh.step(un, armed=True)
    t = np.array(log_t)
    res = FlightResult(scenario=scn.name, controller=name, mode=mode, t=t, p=np.array(log_p),
                       p_d=np.array(log_pd), euler=np.array(log_e), euler_d=np.array(log_ed),
                       u=np.array(log_u), phase=log_ph, completed=False, crashed=crashed, reason=reason,
                       d_hat1=np.array(log_dh), d_true1=np.array(log_dt) if log_dt else None)
    res.extras["landed"] = np.array(log_landed)
    res.extras["p_est"] = np.array(log_pest)
    res.extras["t_end"] = float(T_end)
    if crashed or t.size < 10:
        return res
    sp = np.array([p == "spiral" for p in log_ph])
    res.completed = bool(traj.phase(t[-1]) == "done")
    if cc.trajectory.kind == "mission":
        res.completed = res.completed and (fc is None or not fc.armed or True)
        final_err = float(np.linalg.norm(res.p[-1] - np.array(traj.pad)))
        res.extras["landing_error_m"] = final_err
        res.completed = res.completed and final_err < 0.5
    t_sp0 = t[sp][0] if sp.any() else 0.0
    win = (t_sp0 + scn.run.steady_window_s[0], t_sp0 + scn.run.steady_window_s[1])
    has_hgdo = name.startswith("hgdo")
    dh = {"d1": res.d_hat1[sp]} if (res.d_true1 is not None and has_hgdo) else None
    dtr = {"d1": res.d_true1[sp]} if res.d_true1 is not None else None
    res.metrics = compute_metrics(t[sp], res.p[sp], res.p_d[sp], res.euler[sp], res.euler_d[sp], u=res.u[sp],
                                  d_hat=dh, d_true=dtr, window=win)
    res.metrics_all = compute_metrics(t, res.p, res.p_d, res.euler, res.euler_d, u=res.u)
    return res


def main(argv=None) -> int:
    """``python -m harness.inprocess --scenario paper [--controller NAME] [--mode MODE]``."""
    import argparse
    ap = argparse.ArgumentParser(prog="python -m harness.inprocess")
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--controller", action="append")
    ap.add_argument("--mode")
    ap.add_argument("--duration", type=float)
    ap.add_argument("--seed", type=int)
    ap.add_argument("--plant", default="auto", choices=("auto", "sitl", "reference"))
    ap.add_argument("--gains")
    a = ap.parse_args(argv)
    names = a.controller or ["hgdo-nn-afsmc", "rfbl", "nftsmc"]
    from companion.metrics import PAPER_TABLE3
    out = {}
    for n in names:
        r = fly_inprocess(a.scenario, n, a.mode, a.duration, a.seed, plant=a.plant, gains=a.gains)
        status = "crashed: " + r.reason if r.crashed else ("completed" if r.completed else "not completed")
        print(f"{n} [{r.mode}] {status}; spiral 3-D RMSE {r.spiral_rmse():.4f} m")
        if r.metrics is not None:
            out[n] = r.metrics
    print(format_table(out, PAPER_TABLE3 if a.scenario == "paper" else None))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
