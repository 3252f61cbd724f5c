"""The attitude step and thrust probe flown in OFFBOARD attitude mode on any PX4-like FC (glue).

A small flight, the same on PX4 SIH and on the bundled SITL: arm, OFFBOARD, climb to
``PLAN.altitude_m`` under a gentle position hold (a PD on position → tilt, a PI on height →
thrust), then, with the hold off on the stepped axis, a roll doublet, a pitch doublet, a yaw
step pair, and thrust steps around the learned hover thrust. It answers every ODOMETRY with one
SET_ATTITUDE_TARGET stamped with that state's time, so a lockstep SITL advances with it and a
real-time PX4 gets 100 Hz setpoints.

Frames: everything here is the wire's NED world / FRD body (roll, pitch, yaw ZYX), SI, thrust
normalised 0..1. Samples are plain dicts of lists (:func:`fly_probe` returns them).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from companion.control.base import GRAVITY as G  # m/s²; only scales the hold loop's tilt and thrust
from companion.errors import CompanionError
from companion.link.client import MavlinkClient
from mavlink_defs.frames import euler_from_quat, quat_from_euler
from mavlink_defs.mav import mav
from mavlink_defs.px4_modes import MainMode
from mavlink_defs.timebase import US_PER_S, ms_from_us, s_from_us

__all__ = ["PLAN", "ProbePlan", "fly_probe", "schedule"]


@dataclass(frozen=True)
class ProbePlan:
    """Timeline and amplitudes of the probe [s of FC time from OFFBOARD, rad, normalised thrust]."""
    rate_hz: float = 100.0        # ODOMETRY (and setpoint) rate
    altitude_m: float = 2.0       # hover height
    climb_s: float = 8.0          # climb + settle before the first step
    step_s: float = 1.0           # each half of a doublet / each yaw step
    hold_s: float = 3.0           # position hold between steps
    roll_step: float = 0.15       # rad
    pitch_step: float = 0.15      # rad
    yaw_step: float = 0.3         # rad
    thrust_steps: tuple = (0.08, -0.08, 0.15, -0.15)   # Δ thrust around hover
    thrust_s: float = 0.5         # s per thrust step
    hover_guess: float = 0.5      # initial hover thrust
    max_tilt: float = 0.3         # rad, position hold's tilt limit
    kp_xy: float = 1.2            # 1/s²   position hold
    kd_xy: float = 1.8            # 1/s
    kp_z: float = 2.0             # 1/s²   height hold
    kd_z: float = 2.5             # 1/s
    ki_z: float = 0.06            # thrust per (m·s), hover-thrust integrator


PLAN = ProbePlan()


def schedule(plan: ProbePlan = PLAN) -> list[dict]:
    """The probe's events: ``{"name", "axis", "t0", "t1", "amp"}`` in s from OFFBOARD."""
    ev, t = [], plan.climb_s
    for axis, amp in (("roll", plan.roll_step), ("pitch", plan.pitch_step)):
        ev.append({"name": f"{axis}_step", "axis": axis, "t0": t, "t1": t + plan.step_s, "amp": amp})
        ev.append({"name": f"{axis}_back", "axis": axis, "t0": t + plan.step_s, "t1": t + 2 * plan.step_s,
                   "amp": -amp})
        t += 2 * plan.step_s + plan.hold_s
    ev.append({"name": "yaw_step", "axis": "yaw", "t0": t, "t1": t + 2 * plan.step_s, "amp": plan.yaw_step})
    ev.append({"name": "yaw_back", "axis": "yaw", "t0": t + 2 * plan.step_s, "t1": t + 4 * plan.step_s,
               "amp": -plan.yaw_step})
    t += 4 * plan.step_s + plan.hold_s
    for i, d in enumerate(plan.thrust_steps):
        ev.append({"name": f"thrust_{i}", "axis": "thrust", "t0": t, "t1": t + plan.thrust_s, "amp": d})
        t += plan.thrust_s + plan.hold_s
    return ev


class _Hold:
    """Position hold: NED PD → tilt, PI on height → thrust (the integrator learns hover thrust)."""

    def __init__(self, plan: ProbePlan):
        self.plan = plan
        self.hover = plan.hover_guess
        self.last_t: float | None = None

    def __call__(self, t: float, p, v, yaw: float, z_ref: float, lateral: bool) -> tuple[float, float, float]:
        pl = self.plan
        dt = 0.0 if self.last_t is None else min(max(t - self.last_t, 0.0), 0.1)
        self.last_t = t
        ez = p[2] - z_ref                       # NED: positive when too low
        self.hover = min(max(self.hover + pl.ki_z * ez * dt, 0.1), 0.9)
        a_up = pl.kp_z * ez + pl.kd_z * v[2]
        roll = pitch = 0.0
        if lateral:
            an = -pl.kp_xy * p[0] - pl.kd_xy * v[0]
            ae = -pl.kp_xy * p[1] - pl.kd_xy * v[1]
            fwd = math.cos(yaw) * an + math.sin(yaw) * ae
            right = -math.sin(yaw) * an + math.cos(yaw) * ae
            pitch = max(-pl.max_tilt, min(pl.max_tilt, -math.atan2(fwd, G)))
            roll = max(-pl.max_tilt, min(pl.max_tilt, math.atan2(right, G)))
        thrust = self.hover * (1.0 + a_up / G) / max(math.cos(roll) * math.cos(pitch), 0.5)
        return roll, pitch, min(max(thrust, 0.0), 1.0)


def _command(plan: ProbePlan, events: list[dict], hold: _Hold, tf: float, st: dict, z_ref: float
             ) -> tuple[str, tuple, float]:
    """(phase, (roll, pitch, yaw) command, thrust) at ``tf`` s after OFFBOARD."""
    active = next((e for e in events if e["t0"] <= tf < e["t1"]), None)
    axis = None if active is None else active["axis"]
    roll, pitch, thrust = hold(tf, st["p"], st["v"], st["yaw0"], z_ref, lateral=axis not in ("roll", "pitch"))
    cmd = [roll, pitch, st["yaw0"]]
    if axis in ("roll", "pitch"):
        cmd[0 if axis == "roll" else 1] = active["amp"]
    elif axis == "yaw":
        cmd[2] = st["yaw0"] + (active["amp"] if active["name"] == "yaw_step" else 0.0)
    elif axis == "thrust":
        thrust = min(max(st["hover_frozen"] + active["amp"], 0.0), 1.0)
    if axis != "thrust":
        st["hover_frozen"] = hold.hover
    phase = "climb" if tf < plan.climb_s and active is None else (active["name"] if active else "hold")
    return phase, tuple(cmd), thrust


def _setpoint(t_us: int, rpy: tuple, thrust: float, target) -> object:
    q = quat_from_euler(rpy)
    return mav.MAVLink_set_attitude_target_message(ms_from_us(t_us) & 0xFFFFFFFF, target[0], target[1],
                                                   0b0000_0111, [float(x) for x in q], 0.0, 0.0, 0.0,
                                                   float(thrust))


class _Rows:
    """Column store of the probe's samples (lists; numpy arrays at the end)."""

    def __init__(self) -> None:
        self.probe: dict[str, list] = {k: [] for k in ("t", "phase", "p", "v", "euler", "cmd", "thrust")}
        self.truth: dict[str, list] = {k: [] for k in ("t", "euler", "lat", "lon", "alt")}
        self.origin: tuple | None = None

    def truth_msg(self, m, t_fc: float) -> None:
        """HIL_STATE_QUATERNION: PX4 SIH's ground truth (lat/lon 1e-7 deg, alt mm) at FC time ``t_fc``."""
        self.truth["t"].append(t_fc)
        self.truth["euler"].append([float(x) for x in euler_from_quat(m.attitude_quaternion)])
        self.truth["lat"].append(m.lat * 1e-7)
        self.truth["lon"].append(m.lon * 1e-7)
        self.truth["alt"].append(m.alt * 1e-3)


def _state(m) -> dict:
    eul = euler_from_quat(m.q)
    return {"t": s_from_us(m.time_usec), "p": (m.x, m.y, m.z), "v": (m.vx, m.vy, m.vz),
            "euler": [float(x) for x in eul]}


def _handshake(client: MavlinkClient, t: float, hs: dict) -> bool:
    """Prestream 0.5 s, then arm, then OFFBOARD (each ACK awaited without blocking); True when flying."""
    if hs.get("t_start") is None:
        hs["t_start"] = t
    if "arm" not in hs and t - hs["t_start"] >= 0.5:
        hs["arm"] = client.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    if "arm" in hs and "off" not in hs and client.take_result(hs["arm"]) is not None:
        hs["off"] = client.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                   int(MainMode.OFFBOARD), 0)
    return "off" in hs and client.take_result(hs["off"]) is not None


def fly_probe(client: MavlinkClient, plan: ProbePlan = PLAN, wall_timeout_s: float = 150.0) -> dict:
    """Fly the probe on a connected FC; returns ``{"probe": {...}, "truth": {...}, "origin", "events"}``.

    ``probe`` times are FC seconds from OFFBOARD; ``truth`` (PX4's HIL_STATE_QUATERNION, if it
    streams it) uses the same clock. Raises CompanionError on refusal, silence or timeout.
    """
    client.wait_heartbeat(20.0)
    client.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ODOMETRY, US_PER_S / plan.rate_hz)
    events, rows, hs, hold = schedule(plan), _Rows(), {}, _Hold(plan)
    t_end = events[-1]["t1"] + plan.hold_s
    st: dict = {}
    t_off = None
    wall_end = time.monotonic() + wall_timeout_s
    last_state = time.monotonic()
    while True:
        now = time.monotonic()
        if now > wall_end or now - last_state > 5.0:
            raise CompanionError(f"probe: {'timed out' if now > wall_end else 'no ODOMETRY for 5 s'} "
                                 f"({client.statustext[-1] if client.statustext else 'no status text'})")
        client.heartbeat_tick()
        client.service_commands()
        if not client.wait_readable(0.05):
            continue
        for m in client.poll():
            mid = m.get_msgId()
            if mid == mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION and "t_fc" in st:
                # PX4 leaves time_usec at 0: FC time of the last state + wall time since it arrived
                rows.truth_msg(m, st["t_fc"] + time.monotonic() - st["wall"])
            elif mid == mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
                rows.origin = (m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3)
            elif mid == mav.MAVLINK_MSG_ID_ODOMETRY:
                last_state = time.monotonic()
                s = _state(m)
                st.update(p=s["p"], v=s["v"], t_fc=s["t"], wall=last_state)
                if t_off is None:
                    st["yaw0"], st["p0"], st["hover_frozen"] = s["euler"][2], s["p"], plan.hover_guess
                    if _handshake(client, s["t"], hs):
                        t_off = s["t"]
                    client.send(_setpoint(m.time_usec, (0.0, 0.0, st["yaw0"]), 0.0, client.target))
                    continue
                tf = s["t"] - t_off
                if tf > t_end:
                    return _result(rows, t_off, events, plan)
                z_ref = st["p0"][2] - plan.altitude_m * min(tf / 4.0, 1.0)
                rel = {"p": [s["p"][i] - st["p0"][i] for i in range(3)], "v": s["v"], "yaw0": st["yaw0"],
                       "hover_frozen": st["hover_frozen"]}
                phase, cmd, thrust = _command(plan, events, hold, tf, rel, z_ref)
                st["hover_frozen"] = rel["hover_frozen"]
                client.send(_setpoint(m.time_usec, cmd, thrust, client.target))
                for k, val in (("t", tf), ("phase", phase), ("p", rel["p"]), ("v", list(s["v"])),
                               ("euler", s["euler"]), ("cmd", list(cmd)), ("thrust", thrust)):
                    rows.probe[k].append(val)


def _result(rows: _Rows, t_off: float, events: list[dict], plan: ProbePlan) -> dict:
    truth = dict(rows.truth)
    truth["t"] = [t - t_off for t in truth["t"]]
    return {"probe": rows.probe, "truth": truth, "origin": rows.origin, "events": events, "t_off": t_off,
            "plan": {k: getattr(plan, k) for k in plan.__dataclass_fields__}}
