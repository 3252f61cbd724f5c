"""The SITL main loop: links, FC, vehicle, clock and recorder wired together (glue).

One tick = one physics step ``dt``: read every pending datagram and dispatch it; send the
telemetry that is due; in lockstep, wait for the setpoint answering a state message just
sent; run the FC (which returns the normalised wrench); step the vehicle; record.

Over a lossy link (``lockstep_resend_s`` > 0) a state left unanswered that long is sent again,
so one lost datagram costs one re-send interval, not a lockstep time-out and a free-running
clock (which re-engages only once an answer beats the next state: never for a slow client).

Only the OFFBOARD owner's link drives lockstep: a state message (ODOMETRY) counts as "sent"
only on that link (before anyone owns OFFBOARD: the first link, the offboard one), so a GCS
streaming ODOMETRY on its own link never makes the clock wait. With ``parent_pid`` the SITL
stops (finishing its recording) within ``PARENT_CHECK_S`` of that process's death; on Linux,
when it is the direct parent, PR_SET_PDEATHSIG delivers SIGTERM at once.
"""

from __future__ import annotations

import logging
import math
import os
import select
import signal
import time
from dataclasses import dataclass, field

import numpy as np

from mavlink_defs import timebase
from mavlink_defs.frames import enu_from_ned, q_enu_flu_from_ned_frd
from mavlink_defs.mav import mav
from mavlink_defs.proc import parent_death_signal
from mavlink_defs.recording.channels import TRUTH_SCHEMA, truth_record
from mavlink_defs.scenario import Scenario
from mavlink_defs.recording import topic_names
from sitl.clock import ClockMode, Pacer
from sitl.link.endpoint import Endpoint
from sitl.link.handlers import Handler
from sitl.link.messages import Builder
from sitl.link.telemetry import ONBOARD_RATES_HZ, StreamScheduler

__all__ = ["LinkSpec", "Runner", "RunnerOptions"]

log = logging.getLogger("sitl")

TRUTH_RATE_HZ = 50.0
EVENT_SCHEMA = {"type": "object", "properties": {"event": {"type": "string"}, "t": {"type": "number"}},
                "required": ["event", "t"]}
REJECT_REPORT_S = 1.0    # s of sim time between STATUSTEXT reports of rejected input (rate limit)
SPIN_S = 500e-6          # wall s of busy polling for a lockstep answer before blocking in select()
PARENT_CHECK_S = 0.05    # wall s between checks that the parent process is alive (and the longest select())


@dataclass(frozen=True)
class LinkSpec:
    url: str
    name: str                       # "offboard" | "gcs"
    rates: dict = field(default_factory=lambda: dict(ONBOARD_RATES_HZ))


@dataclass(frozen=True)
class RunnerOptions:
    lockstep: bool = False
    seed: int = 0
    lockstep_timeout_s: float = 1.0     # wall s to wait for an answering setpoint before free-running
    lockstep_hold_s: float = 30.0       # wall s the lockstep clock waits at t = 0 for a client
    lockstep_resend_s: float = 0.0      # wall s between re-sends of an unanswered state (0: never; lossy links)
    duration_s: float | None = None     # stop after this much sim time (None: run until signalled)
    record: str | None = None           # MCAP path
    spin_s: float = SPIN_S              # busy-poll before blocking (0 when sharing a process and its GIL)
    signing_key: bytes | None = None    # MAVLink 2 key provisioned at start-up (sitl.link.signing_control)
    sign_cfg: int = 0                   # kept for callers; PX4 (≥ #26894) has no MAV_SIGN_CFG: ignored
    state_dir: str | None = None        # where the signing key persists (None: in memory only)
    parent_pid: int | None = None       # stop when this process dies


class Runner:
    """Owns the SITL's parts; ``run()`` loops until SIGINT/SIGTERM or ``duration_s``."""

    def __init__(self, scenario: Scenario, links: list[LinkSpec], opts: RunnerOptions) -> None:
        from sitl.config import load_sitl_config
        from sitl.fc import FlightController
        from sitl.vehicle import SimVehicle, warm_kernels

        self.scenario = scenario
        self.opts = opts
        self.cfg = load_sitl_config(scenario)
        warm_kernels(scenario, self.cfg)      # compile before the links open (see warm_kernels)
        self.veh = SimVehicle(scenario, self.cfg, rng=np.random.default_rng(opts.seed))
        overrides = dict(scenario.sitl.get("fc", {}) or {})
        from sitl.link.messages import HOME_ALT_M
        timing = self.cfg.fc_timing
        self.fc = FlightController(scenario.vehicle, overrides, initially_armed=self.cfg.initial.armed,
                                   origin_alt_amsl=HOME_ALT_M, rate_sp_handoff=timing.rate_sp_handoff,
                                   setpoint_delay=timing.setpoint_delay_s)
        self.builder = Builder(self.veh, self.fc, scenario.vehicle)
        self.handler = Handler(self.fc, self.builder)
        self.recorder = None
        if opts.record:
            from sitl.recording import open_recorder
            self.recorder = open_recorder(opts.record, scenario, opts.seed, opts.lockstep, self.fc.params)
        self._recording_reported = False
        tap = self._tap if self.recorder is not None else None
        self.endpoints: list[Endpoint] = []
        for spec in links:
            ep = Endpoint(spec.url, spec.name, tap=tap)
            ep.scheduler = StreamScheduler(spec.rates)
            self.endpoints.append(ep)
        from mavlink_defs.signing import KeyStore
        from sitl.link.signing_control import SignControl
        self.handler.signctl = SignControl(KeyStore(opts.state_dir), self.endpoints, opts.signing_key)
        self._reported_rejects: dict[str, int] = {}
        self._next_reject_report_us = 0
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._fds = [ep.fd for ep in self.endpoints] + [self._wake_r]
        self.mode = ClockMode.FROZEN if opts.lockstep else ClockMode.FREE
        self.pacer = Pacer()
        self.stop = False
        self.t_us = 0
        self.lockstep_timeouts = 0
        self.lockstep_resends = 0       # unanswered states sent again (``lockstep_resend_s``)
        self._timed_out_us = -1         # the state whose answer timed out last
        self.hold_until_offboard = bool(self.cfg.initial.armed)   # airborne start: paused until OFFBOARD
        if self.hold_until_offboard:
            self.veh.hold(True)
        self._last_state_us = -1        # time of the last ODOMETRY sent (what a setpoint answers)
        self._wall_sched_us0 = Pacer.now_us()
        self._parent = _ParentWatch(opts.parent_pid)

    # -- recording -------------------------------------------------------------------------
    def _tap(self, direction: str, data: bytes) -> None:
        self.recorder.raw("sitl." + direction, timebase.ns_from_us(self.t_us), data)

    def _check_recording(self) -> None:
        """Once the recording has stopped (disk full), say so on every link, once."""
        rec = self.recorder
        if rec is not None and not getattr(rec, "ok", True) and not self._recording_reported:
            self._recording_reported = True
            self._status("recording stopped: disk full or write error", mav.MAV_SEVERITY_ERROR)

    # -- loop ------------------------------------------------------------------------------
    def _poll(self) -> None:
        h = self.handler
        t_us = self.t_us
        for ep in self.endpoints:
            for m in ep.poll():
                h.handle(ep, m, t_us)
        h.service(self.endpoints)
        if h.alerts:
            for text in h.alerts:
                self._status(text, mav.MAV_SEVERITY_WARNING)
            h.alerts.clear()

    def _state_ep(self) -> Endpoint:
        """The link whose state messages drive lockstep: the OFFBOARD owner's, else the first."""
        owner = self.handler.offboard_owner
        if owner is not None:
            for ep in self.endpoints:
                if ep.name == owner[0]:
                    return ep
        return self.endpoints[0]

    def _broadcast_fc_text(self) -> None:
        mode = (self.fc.mode_name, self.fc.armed)
        if mode != getattr(self, "_logged_mode", None):     # -v: every mode and arming change
            log.info("t=%.3f s: mode %s, %s", timebase.s_from_us(self.t_us), mode[0], "armed" if mode[1] else "disarmed")
            self._logged_mode = mode
        for sev, text in self.fc.drain_statustext():
            log.info("FC: %s", text)
            for ep in self.endpoints:
                self.handler.statustext(ep, sev, text)
            if self.recorder is not None:
                self.recorder.log(timebase.ns_from_us(self.t_us), sev, text, "sitl.fc")

    def _status(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        log.info(text)
        for ep in self.endpoints:
            self.handler.statustext(ep, severity, text)

    def rejected(self) -> dict[str, int]:
        """Every rejected input so far, by kind (link parse errors + handler refusals)."""
        total: dict[str, int] = {}
        for c in [ep.rejected for ep in self.endpoints] + [self.handler.rejected]:
            for k, v in c.items():
                total[k] = total.get(k, 0) + v
        return total

    def _report_rejects(self) -> None:
        """At most one STATUSTEXT per REJECT_REPORT_S of sim time: what was rejected since the last."""
        self._next_reject_report_us = self.t_us + timebase.us_from_s(REJECT_REPORT_S)
        now = self.rejected()
        prev = self._reported_rejects
        new = {k: v - prev.get(k, 0) for k, v in now.items() if v > prev.get(k, 0)}
        if not new:
            return
        self._reported_rejects = now
        kinds = sorted(new.items(), key=lambda kv: -kv[1])
        text = f"rejected {sum(new.values())}: " + " ".join(f"{k}={v}" for k, v in kinds)
        self._status(text, mav.MAV_SEVERITY_WARNING)

    def _answered(self, t_state_us: int) -> bool:
        """Has the setpoint answering the state message stamped ``t_state_us`` arrived?

        Exact match only, so a client that stamps setpoints with its own clock never drives
        the lockstep by accident. SET_ATTITUDE_TARGET carries ms: it answers its millisecond.
        """
        last = self.handler.last_setpoint_time_us
        if last is None or t_state_us < 0:
            return False
        return last == t_state_us or (last % timebase.US_PER_MS == 0 and last == timebase.us_from_ms(timebase.ms_from_us(t_state_us)))

    def _answers_again(self) -> bool:
        """Free-running after a lockstep time-out: has the client answered a state since?

        Any state sent after the one that timed out will do: a client slower than real time
        (a loaded machine) answers the free-running states late, and would never answer the
        latest one before the next goes out; the next state sent then waits for its answer.
        """
        last = self.handler.last_setpoint_time_us
        return self._answered(self._last_state_us) or (last is not None and last > self._timed_out_us >= 0)

    def _await_answer(self, t_state_us: int):
        """Generator: returns once the answer to the state stamped ``t_state_us`` is in, or the
        lockstep timed out (then the clock free-runs); yields how long the driver may block."""
        # Spin briefly on non-blocking reads first: the answer usually comes within ~100 µs,
        # and a sleep/wake cycle through select() costs about as much again.
        spin_until = time.perf_counter() + self.opts.spin_s
        while time.perf_counter() < spin_until:
            self._poll()
            if self._answered(t_state_us):
                return
        now = time.monotonic()
        deadline = now + self.opts.lockstep_timeout_s
        resend = self.opts.lockstep_resend_s
        next_resend = now + resend if resend > 0 else math.inf
        self._poll()
        while not self._answered(t_state_us) and not self.stop:
            now = time.monotonic()
            if now >= deadline:
                self.lockstep_timeouts += 1
                self._timed_out_us = t_state_us
                self.mode = ClockMode.FREE
                self.pacer.rebase(self.t_us)
                self._status(f"lockstep: no setpoint for t={t_state_us} us within "
                             f"{self.opts.lockstep_timeout_s:g} s, free-running", mav.MAV_SEVERITY_WARNING)
                return
            if now >= next_resend:
                # the state or its answer was lost (or is late): the same state again, which the
                # client answers (a repeat: with the setpoint it already sent), so the clock never
                # runs free over one lost datagram
                self._state_ep().send(self.builder.build(mav.MAVLINK_MSG_ID_ODOMETRY))
                self.lockstep_resends += 1
                next_resend = now + resend
            yield min(deadline, next_resend) - now
            self._poll()

    def _send_telemetry(self, sched_us: int) -> bool:
        """Send what is due; True if a state message (ODOMETRY) went out on the lockstep link."""
        sent_state = False
        b = self.builder
        state_ep = self._state_ep()
        for ep in self.endpoints:
            for mid in ep.scheduler.due(sched_us):
                for m in b.build_all(mid):
                    ep.send(m)
                if mid == mav.MAVLINK_MSG_ID_ODOMETRY and ep is state_ep:
                    sent_state = True
        return sent_state

    def _record_truth(self) -> None:
        rec = self.recorder
        t_ns = timebase.ns_from_us(self.t_us)
        truth = self.veh.truth()
        rec.json(topic_names.SITL_TRUTH, "sitl.Truth", TRUTH_SCHEMA, truth_record(truth), t_ns)
        p_enu = enu_from_ned(truth["p_ned"])
        q_enu = q_enu_flu_from_ned_frd(truth["q"])
        rec.frame_transform(t_ns, "world", "base_link", p_enu, q_enu)

    def _drop_payload(self) -> None:
        """The gripper opened (DO_GRIPPER release): the payload leaves the plant at this instant."""
        mass_before = self.veh.mass
        self.veh.release_payload()
        log.info("payload released at t=%.3f s: %.3f -> %.3f kg", timebase.s_from_us(self.t_us), mass_before, self.veh.mass)
        if self.recorder is not None:
            self.recorder.json(topic_names.SITL_EVENTS, "sitl.Event", EVENT_SCHEMA,
                               {"event": "payload_release", "t": timebase.s_from_us(self.t_us), "mass_before_kg": mass_before,
                                "mass_after_kg": self.veh.mass}, timebase.ns_from_us(self.t_us))

    def run(self) -> int:
        """Loop until stopped (blocking on the links between steps); returns the exit code."""
        try:
            for wait_s in self.steps():
                if self._parent.died():
                    log.warning("sitl: parent process %s died: stopping", self.opts.parent_pid)
                    break
                if wait_s > 0:
                    select.select(self._fds, [], [], min(wait_s, PARENT_CHECK_S))
        finally:
            self.close()
        return 0

    def steps(self):
        """The main loop as a generator: it yields whenever it has nothing to do until input
        arrives, with the longest time [s] the driver may block. ``run`` blocks in select();
        an in-process driver (``harness.engine``) runs the companion instead."""
        veh = self.veh
        dt_us = timebase.us_from_s(veh.dt)
        end_us = None if self.opts.duration_s is None else timebase.us_from_s(self.opts.duration_s)
        frozen_deadline = time.monotonic() + self.opts.lockstep_hold_s
        self._cells = self.scenario.vehicle.battery.cells if self.scenario.vehicle.battery else 3
        tick = 0
        est = None
        self.fc.set_battery(veh.battery_voltage / self._cells, veh.battery_remaining)
        self.pacer.rebase(0)
        while not self.stop:
            if self.mode is not ClockMode.ENGAGED:
                self._poll()     # when engaged, input is read while waiting for each answer
            if self.mode is not ClockMode.FROZEN or est is None:
                # one estimate per tick of sim time: while frozen no noise is drawn, so
                # the wall time spent waiting for a client cannot change the run
                est = veh.estimate()
            self.builder.set_tick(self.t_us, est)
            if self.mode is ClockMode.FROZEN:
                wait = self._frozen_tick(frozen_deadline)
                if wait:
                    yield wait
                self._broadcast_fc_text()
                continue
            yield from self._exchange()
            self._advance(est, dt_us)
            tick += 1
            self._after_step(tick)
            if end_us is not None and self.t_us >= end_us:
                break
            if self.mode is ClockMode.FREE:
                w = self.pacer.wait_s(self.t_us)
                if w > 0.0005:
                    yield w

    def _frozen_tick(self, frozen_deadline: float) -> float:
        """Lockstep at t = 0: stream by wall clock until a client answers; the wait [s] or 0."""
        sched_us = Pacer.now_us() - self._wall_sched_us0
        if self._send_telemetry(sched_us):
            self._last_state_us = 0
        if self.handler.last_setpoint_time_us == 0:
            self.mode = ClockMode.ENGAGED
            for ep in self.endpoints:
                ep.scheduler.rebase(0)
            log.info("lockstep engaged")
        elif self.handler.setpoints_accepted > 0 or time.monotonic() > frozen_deadline:
            self.mode = ClockMode.FREE
            self.pacer.rebase(0)
            self._status("lockstep: client does not answer state messages, free-running")
        else:
            return 0.002
        return 0.0

    def _exchange(self):
        """Generator: send what is due; in lockstep, wait for the answer to a state just sent."""
        sent_state = self._send_telemetry(self.t_us)
        if sent_state:
            self._last_state_us = self.t_us
        if self.mode is ClockMode.ENGAGED and sent_state:
            yield from self._await_answer(self.t_us)
        elif self.mode is ClockMode.FREE and self.opts.lockstep and self._answers_again():
            self.mode = ClockMode.ENGAGED     # a client answers again: back to lockstep
            self._status("lockstep: re-engaged")

    def _advance(self, est, dt_us: int) -> None:
        """One physics step: payload drop, OFFBOARD hold release, FC, vehicle, clock."""
        fc, veh = self.fc, self.veh
        if fc.gripper.take_drop():
            self._drop_payload()        # before this step: the command arrived before its answer
        if self.hold_until_offboard and fc.offboard_active:
            self.hold_until_offboard = False
            veh.hold(False)
        fc.update(timebase.s_from_us(self.t_us), veh.dt, est)
        veh.step(fc.motor_cmd, fc.armed)
        self.t_us += dt_us

    def _after_step(self, tick: int) -> None:
        """Per-step bookkeeping: battery (10 Hz), FC texts, reject reports, truth (50 Hz)."""
        veh, dt = self.veh, self.veh.dt
        if tick % max(1, int(round(0.1 / dt))) == 0:
            self.fc.set_battery(veh.battery_voltage / self._cells, veh.battery_remaining)
        self._broadcast_fc_text()
        if self.t_us >= self._next_reject_report_us:
            self._report_rejects()
            self._check_recording()
        if self.recorder is not None and tick % max(1, int(round(1.0 / (TRUTH_RATE_HZ * dt)))) == 0:
            self._record_truth()

    def close(self) -> None:
        rej = self.rejected()
        if self.lockstep_resends:
            log.info("lockstep: %d unanswered states re-sent", self.lockstep_resends)
        if rej:
            import json
            log.warning("rejected input %s", json.dumps(dict(sorted(rej.items()))))
        if self.recorder is not None:
            try:
                # frames counted at the sockets, independently of the recorder, for checking the file
                counts = {}
                for ep in self.endpoints:
                    counts[f"sitl.{ep.name}.rx"] = str(ep.rx_frames)
                    counts[f"sitl.{ep.name}.tx"] = str(ep.tx_frames)
                    counts[f"sitl.{ep.name}.junk"] = str(ep.rx_junk)
                for k, v in rej.items():
                    counts[f"sitl.rejected.{k}"] = str(v)
                self.recorder.metadata("sitl_link_counts", counts)
                self.recorder.close()
            finally:
                self.recorder = None
        for ep in self.endpoints:
            ep.close()

    def request_stop(self) -> None:
        """Stop the loop from another thread; the wake-up pipe breaks any select() wait."""
        self.stop = True
        try:
            os.write(self._wake_w, b"x")
        except OSError:
            pass

    def install_signal_handlers(self) -> None:
        """SIGINT/SIGTERM stop the loop at once (the wake-up pipe breaks any select() wait)."""
        signal.set_wakeup_fd(self._wake_w)

        def _stop(signum, frame):
            self.stop = True
        signal.signal(signal.SIGINT, _stop)
        signal.signal(signal.SIGTERM, _stop)
        if hasattr(signal, "SIGXFSZ"):
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # a file-size limit: EFBIG, handled by the recorder
        self._parent.arm_pdeathsig()


class _ParentWatch:
    """Has the process ``pid`` died? (checked at most every PARENT_CHECK_S of wall time)"""

    def __init__(self, pid: int | None) -> None:
        self.pid = pid
        self._direct = pid is not None and pid == os.getppid()
        self._next = 0.0

    def arm_pdeathsig(self) -> None:
        """Linux: SIGTERM when the direct parent dies (prctl PR_SET_PDEATHSIG); a no-op elsewhere."""
        if self._direct:
            parent_death_signal(signal.SIGTERM)

    def died(self) -> bool:
        if self.pid is None:
            return False
        now = time.monotonic()
        if now < self._next:
            return False
        self._next = now + PARENT_CHECK_S
        if self._direct and os.getppid() != self.pid:
            return True                               # re-parented: the parent is gone
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:
            pass                                      # alive, someone else's
        return False
