"""One flight over MAVLink: client + sequence + trajectory + controller + recorder (glue).

The sequence is what a PX4 offboard user does: wait for the autopilot heartbeat, ask for the
state stream (ODOMETRY) at the control rate with SET_MESSAGE_INTERVAL, stream setpoints,
arm, request OFFBOARD, fly, then land and disarm (or hold, for the paper's airborne
scenario). The controller computes once per received state message and stamps its setpoint
with that message's FC time, so in lockstep the SITL advances only when it is answered.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from companion.errors import CompanionError, ScenarioError
from companion.link.client import MavlinkClient
from companion.link.encode import (actuator_setpoint, attitude_setpoint, neutral_setpoint,
                                   state_from_odometry)
from companion.types import AttitudeCommand
from mavlink_defs import timebase
from mavlink_defs.mav import mav
from mavlink_defs.px4_modes import AutoSubMode, MainMode
from mavlink_defs.scenario import Scenario, load_scenario

__all__ = ["FlightOptions", "FlightResult", "fly", "default_log_path"]

PRESTREAM_S = 0.5          # s of FC time of setpoints before arming/OFFBOARD (PX4 wants > 2 Hz)
LAND_TIMEOUT_S = 60.0      # s of FC time for landing + auto-disarm
SITL_START_TIMEOUT_S = 15.0
# Streams a companion that reads ODOMETRY does not need on its link; turned off as a MAVROS or
# MAVSDK user trims an onboard link, so the link carries what the control loop uses.
QUIET_STREAMS = (mav.MAVLINK_MSG_ID_ATTITUDE, mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                 mav.MAVLINK_MSG_ID_HIGHRES_IMU, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                 mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED)


@dataclass
class FlightOptions:
    scenario: str = "paper"
    controller: str | None = None
    mode: str | None = None
    duration: float | None = None
    connect: str | None = None
    lockstep: bool = True
    seed: int | None = None
    json_path: str | None = None
    log_path: str | None = None          # None: logs/<UTC>-<scenario>-<controller>.mcap; "" : no recording
    progress: bool = True


@dataclass
class FlightResult:
    scenario: str
    controller: str
    mode: str
    completed: bool
    sim_s: float
    wall_s: float
    log: str | None
    metrics: dict
    steady: dict
    extra: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        d = {"scenario": self.scenario, "controller": self.controller, "mode": self.mode,
             "completed": self.completed, "sim_s": self.sim_s, "wall_s": self.wall_s,
             "log": self.log, "metrics": self.metrics, "steady": self.steady}
        d.update(self.extra)
        return d


def default_log_path(scenario: str, controller: str, logs_dir: str | Path = "logs") -> Path:
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    return Path(logs_dir) / f"{stamp}-{scenario}-{controller}.mcap"


def _free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class _Sitl:
    """The bundled SITL as a subprocess (started by its command line, never imported)."""

    def __init__(self, scenario: Scenario, port: int, lockstep: bool, seed: int, record: str | None):
        self.stderr = tempfile.TemporaryFile()
        cmd = [sys.executable, "-m", "sitl", "--scenario", str(scenario.path),
               "--link", f"udpout:127.0.0.1:{port}", "--gcs", "none",
               "--lockstep" if lockstep else "--realtime", "--seed", str(seed)]
        if record:
            cmd += ["--record", record]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=self.stderr)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stderr_text(self) -> str:
        self.stderr.seek(0)
        return self.stderr.read().decode(errors="replace")[-2000:]

    def stop(self) -> int | None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode


class _Recording:
    """The companion's recorder, or nothing when recording is off."""

    def __init__(self, path: str | None, meta: dict):
        self.rec = None
        self.path = path
        self.t_ns = 0
        if path:
            from mavlink_defs.recording.recorder import Recorder
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            self.rec = Recorder(path, profile="companion", metadata=meta)

    def tap(self, direction: str, data: bytes) -> None:
        self.rec.raw(direction, self.t_ns, data)

    def close(self) -> None:
        if self.rec is not None:
            self.rec.close()
            self.rec = None


def _build(scenario: Scenario, opts: FlightOptions):
    from companion.config import load_companion_config
    from companion.control.registry import controller_from_scenario
    ccfg = load_companion_config(scenario)
    name = opts.controller or ccfg.controller
    mode = opts.mode or ccfg.mode
    if mode not in ("actuator", "attitude"):
        raise ScenarioError(f"unknown mode {mode!r}: use actuator or attitude")
    controller = controller_from_scenario(scenario, name, mode)
    return ccfg, name, mode, controller


def fly(opts: FlightOptions) -> FlightResult:
    """Fly one flight; raises ``CompanionError`` (or ``ConfigError``) with a one-line reason."""
    from companion.metrics import compute_metrics
    from companion.trajectories import make_trajectory

    scenario = load_scenario(opts.scenario)
    ccfg, ctrl_name, mode, controller = _build(scenario, opts)
    seed = scenario.run.seed if opts.seed is None else opts.seed
    rate_hz = float(controller.rate_hz)
    limits = scenario.vehicle.limits
    airborne = bool(scenario.sitl.get("initial", {}).get("armed", False))
    wall0 = time.monotonic()

    # Recording: the companion's own file; when we start the SITL, its file too, merged at the end.
    log_path = None
    if opts.log_path is None:
        log_path = str(default_log_path(scenario.name, ctrl_name))
    elif opts.log_path:
        log_path = opts.log_path
    tmpdir = tempfile.mkdtemp(prefix="companion-")
    own_log = os.path.join(tmpdir, "companion.mcap") if (log_path and opts.connect is None) else log_path
    sitl_log = os.path.join(tmpdir, "sitl.mcap") if (log_path and opts.connect is None) else None
    meta = {"recording": {"role": "companion"},
            "flight": {"scenario": scenario.name, "scenario_sha256": scenario.sha256,
                       "controller": ctrl_name, "mode": mode, "seed": str(seed),
                       "lockstep": str(opts.lockstep), "rate_hz": str(rate_hz)},
            "companion": {"json": json.dumps(scenario.companion)}}
    recording = _Recording(own_log, meta)

    sitl = None
    if opts.connect is None:
        port = _free_udp_port()
        url = f"udpin:127.0.0.1:{port}"
    else:
        url = opts.connect
    client = None
    samples: dict[str, list] = {k: [] for k in ("t", "p", "p_d", "euler", "euler_d", "u", "phase")}
    step_times: list[float] = []
    completed = False
    t_fc = 0.0
    try:
        client = MavlinkClient(url, tap=recording.tap if recording.rec is not None else None)
        if opts.connect is None:
            sitl = _Sitl(scenario, port, opts.lockstep, seed, sitl_log)
        try:
            client.wait_heartbeat(SITL_START_TIMEOUT_S if sitl else 10.0)
        except CompanionError:
            if sitl is not None and not sitl.alive():
                raise CompanionError(f"the SITL exited: {sitl.stderr_text().strip().splitlines()[-1:]}") from None
            raise
        client.command_blocking(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ODOMETRY, 1e6 / rate_hz)
        for mid in QUIET_STREAMS:   # high-rate streams the controller does not read (ODOMETRY has it all)
            client.command_blocking(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mid, -1)

        phase = "prestream"
        last_state_us = -1
        last_cmd = None

        def encode(cmd, t_us):
            if isinstance(cmd, AttitudeCommand):
                return attitude_setpoint(cmd, limits, t_us)
            return actuator_setpoint(cmd, limits, t_us)
        t_pre = None
        pc = None
        t0 = None
        traj = None
        duration = None
        ref = None
        last_print = time.monotonic()
        rec = recording.rec
        while True:
            client.heartbeat_tick()
            client.service_commands()
            if not client.wait_readable(0.5):
                if sitl is not None and not sitl.alive():
                    raise CompanionError("the SITL process exited during the flight")
                continue
            for m in client.poll():
                mid = m.get_msgId()
                if rec is not None and mid != mav.MAVLINK_MSG_ID_ODOMETRY:
                    rec.decoded("sitl", m, recording.t_ns)
                if mid == mav.MAVLINK_MSG_ID_STATUSTEXT and rec is not None:
                    rec.log(recording.t_ns, m.severity, client.statustext[-1], "sitl")
                if mid != mav.MAVLINK_MSG_ID_ODOMETRY:
                    continue
                t_us = int(m.time_usec)
                if t_us <= last_state_us:
                    # a repeat (the lockstep clock waiting at t = 0) or a reordered datagram:
                    # answer it so the SITL is never left waiting, but do not step anything
                    client.send(encode(last_cmd, t_us) if last_cmd is not None
                                else neutral_setpoint(mode, limits, t_us))
                    continue
                last_state_us = t_us
                state = state_from_odometry(m)
                t_fc = state.t
                recording.t_ns = t_us * 1000
                if rec is not None:
                    rec.decoded("sitl", m, recording.t_ns)
                hb = client.autopilot_hb
                armed = bool(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED) if hb is not None else False

                if phase in ("fly",):
                    tr = state.t - t0
                    ref = traj.sample(tr)
                    c0 = time.perf_counter()
                    res = controller.step(state.t, state, ref)
                    step_times.append(time.perf_counter() - c0)
                    cmd = last_cmd = res.command
                    u = (cmd.thrust, 0.0, 0.0, 0.0) if isinstance(cmd, AttitudeCommand) else (cmd.thrust, *cmd.torque)
                    client.send(encode(cmd, t_us))
                    it = res.internals
                    samples["t"].append(tr)
                    samples["p"].append(state.p)
                    samples["p_d"].append(ref.p)
                    samples["euler"].append(state.euler)
                    samples["euler_d"].append(np.asarray(it.get("euler_d", (0.0, 0.0, ref.yaw))))
                    samples["u"].append(u)
                    samples["phase"].append(traj.phase(tr))
                    if rec is not None:
                        rec.json("/companion/internals", "companion.Internals", {"type": "object"},
                                 {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in it.items()},
                                 recording.t_ns)
                        rec.pose_in_frame("/companion/reference", recording.t_ns, "world", ref.p,
                                          (1.0, 0.0, 0.0, 0.0))
                    if pc is not None and client.take_result(pc) is not None:
                        pc = None   # OFFBOARD accepted (take_result raises when refused)
                    if tr >= duration:
                        phase = "end"
                        last_cmd = None
                        if airborne:
                            pc = client.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                                MainMode.AUTO, AutoSubMode.LOITER)
                        else:
                            pc = client.command(mav.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
                        t_end = state.t
                    continue

                client.send(neutral_setpoint(mode, limits, t_us, state))
                if phase == "prestream":
                    t_pre = state.t if t_pre is None else t_pre
                    if state.t - t_pre >= PRESTREAM_S:
                        if armed:
                            phase = "offboard"
                        else:
                            pc = client.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
                            phase = "arming"
                elif phase == "arming":
                    if client.take_result(pc) is not None:
                        pc = None
                        phase = "offboard"
                elif phase == "end":
                    if pc is not None and client.take_result(pc) is not None:
                        pc = None
                        if airborne:
                            completed = True
                            phase = "done"
                    if not airborne and pc is None and not armed:
                        completed = True
                        phase = "done"
                    if state.t - t_end > LAND_TIMEOUT_S:
                        raise CompanionError(f"landing did not finish within {LAND_TIMEOUT_S:g} s")
                if phase == "offboard":
                    # Start the flight now: the setpoints OFFBOARD needs are the controller's own.
                    traj = make_trajectory(ccfg.trajectory, state.p, scenario.run.duration_s)
                    duration = opts.duration if opts.duration is not None else traj.duration
                    controller.reset(state)
                    t0 = state.t
                    pc = client.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                        MainMode.OFFBOARD, 0)
                    phase = "fly"
            if phase == "done":
                break
            if opts.progress and time.monotonic() - last_print > 1.0:
                last_print = time.monotonic()
                msg = f"\r{phase:9s} t={t_fc:7.2f} s"
                if phase == "fly" and samples["t"]:
                    e = np.linalg.norm(samples["p"][-1] - samples["p_d"][-1])
                    msg += f"  |e_p|={e:6.3f} m  rtf={t_fc / max(1e-9, time.monotonic() - wall0):5.1f}x"
                print(msg, end="", file=sys.stderr, flush=True)
    finally:
        if opts.progress:
            print(file=sys.stderr)
        if client is not None:
            client.close()
        if sitl is not None:
            sitl.stop()
        recording.close()
        final_log = None
        if log_path:
            if sitl_log is not None and os.path.exists(sitl_log) and own_log and os.path.exists(own_log):
                from mavlink_defs.recording.merge import merge
                Path(log_path).parent.mkdir(parents=True, exist_ok=True)
                merge([own_log, sitl_log], log_path)
                final_log = log_path
            elif own_log and os.path.exists(own_log):
                if own_log != log_path:
                    shutil.move(own_log, log_path)
                final_log = log_path
        shutil.rmtree(tmpdir, ignore_errors=True)

    arr = {k: np.asarray(v) for k, v in samples.items() if k != "phase"}
    if not len(arr["t"]):
        raise CompanionError("the flight ended before any controller step")
    window = scenario.run.steady_window_s
    phases = np.asarray(samples["phase"])
    extra: dict = {}
    sel = np.ones(len(arr["t"]), dtype=bool)
    if "spiral" in set(samples["phase"]) and "takeoff" in set(samples["phase"]):
        # a mission: the metrics are the spiral phase's, its window counted from the spiral start
        sel = phases == "spiral"
        t_sp = arr["t"][sel][0]
        window = (t_sp + window[0], t_sp + window[1])
        extra["whole_flight"] = compute_metrics(arr["t"], arr["p"], arr["p_d"], arr["euler"],
                                                arr["euler_d"]).to_json()
    m = compute_metrics(arr["t"][sel], arr["p"][sel], arr["p_d"][sel], arr["euler"][sel],
                        arr["euler_d"][sel], u=arr["u"][sel], window=window)
    mj = m.to_json()
    steady = mj.pop("window")
    if step_times:
        st = np.asarray(step_times) * 1e6
        extra["controller_step_us"] = {"median": float(np.median(st)), "p99": float(np.percentile(st, 99))}
    extra["steps"] = len(step_times)
    extra["phase_metrics"] = "spiral" if "whole_flight" in extra else "whole"
    result = FlightResult(scenario=scenario.name, controller=ctrl_name, mode=mode, completed=completed,
                          sim_s=float(t_fc), wall_s=float(time.monotonic() - wall0), log=final_log,
                          metrics=mj, steady=steady, extra=extra)
    result.table = m
    return result
