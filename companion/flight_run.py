"""The flight loop: link in, ``Sequencer`` actions out, one controller step per state (glue).

Per received state message (ODOMETRY) the phase transitions come first, and any command they
send goes out before the setpoint that answers this state, so the SITL has read it when it
moves on (UDP keeps the order of one socket): the run cannot depend on timing. The controller
stamps its setpoint with the state's FC time, so in lockstep the SITL advances only when it is
answered.

Watchdogs (every wait is bounded):

- the state stream: no state for ``state_timeout_s`` of wall time (``--state-timeout``; default 0.5 s; in lockstep the SITL's
  lockstep timeout, 1 s) aborts the flight; the lockstep exchange itself is the link's liveness.
  While the SITL we started is runnable (a loaded machine starves it of CPU) the limit stretches,
  up to ``STARVED_MAX_S``;
- state times that jump (backwards, or more than ``MAX_STATE_JUMP_US`` forwards) are rejected
  and counted (``rejected["state_time_jump"]``, ``["state_time_backwards"]``);
- the FC's mode and armed state while tracking (``companion.flight_sequence``).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from companion.errors import ControlLost
from companion.flight_sequence import Action, Phase, Sequencer, Tick
from companion.link.encode import neutral_setpoint
from companion.link.gripper import PayloadRelease
from mavlink_defs.mav import mav
from mavlink_defs.px4_modes import AutoSubMode, MainMode, mode_name, modes_from_custom
from mavlink_defs.timebase import NS_PER_US, US_PER_S

__all__ = ["FlightRun", "STATE_TIMEOUT_S", "LOCKSTEP_STATE_TIMEOUT_S", "MAX_STATE_JUMP_US"]

STATE_TIMEOUT_S = 0.5            # wall s without a state before the flight is stopped (real time)
LOCKSTEP_STATE_TIMEOUT_S = 1.0   # the same in lockstep: the SITL's lockstep timeout (sitl --lockstep-timeout)
STARVED_MAX_S = 5.0              # wall s: the most a starved (runnable) SITL may stay silent
FIRST_STATE_TIMEOUT_S = 10.0     # wall s from the stream request to the first state
MAX_STATE_JUMP_US = US_PER_S     # 1 s in µs: a state this far ahead of the last one is not believed
WATCH_S = 0.1                    # wall s: the longest the loop blocks between watchdog checks


class FlightRun:
    """One flight's loop over ``client`` (a ``MavlinkClient``) after the autopilot answered."""

    def __init__(self, client, loop, seq: Sequencer, recording, steps, *, sitl=None, lockstep: bool = True,
                 progress: bool = True, samples: list | None = None, state_timeout_s: float | None = None) -> None:
        self.client, self.loop, self.seq, self.rec, self.steps = client, loop, seq, recording, steps
        self.sitl = sitl
        self.progress = progress
        self.samples = samples            # every Sample, when the caller asked to keep them
        default = LOCKSTEP_STATE_TIMEOUT_S if lockstep else STATE_TIMEOUT_S
        self.state_timeout_s = default if state_timeout_s is None else state_timeout_s
        self.last_state_us = -1
        self.last_state_wall: float | None = None
        self.t_fc = 0.0
        self.pc = None                    # the sequencing command waiting for its ACK
        self.payload = None
        self.fly_wall0 = self.fly_sim0 = None
        self.fly_wall = self.fly_sim = None
        self.completed = False
        self.starved_checks = 0           # watchdog checks that found the SITL silent but runnable
        self._t_print = time.monotonic()
        self._wall0 = time.monotonic()

    # -- the loop ----------------------------------------------------------------------------
    def run(self) -> None:
        """Fly until the sequence is DONE; ``CompanionError`` (one line) otherwise."""
        t_request = self.client.clock()
        while self.seq.phase is not Phase.DONE:
            # read first, judge after: a companion that the machine starved for seconds finds the
            # states queued on its socket, and they count before any watchdog looks at the clock
            if self.client.wait_readable(WATCH_S):
                for m in self.client.poll():
                    if self._message(m):
                        break
            if self.seq.phase is Phase.DONE:
                break
            self.client.heartbeat_tick()
            self.client.service_commands()
            self._watch(t_request)
            if self.progress and time.monotonic() - self._t_print > 1.0:
                self._print_progress()

    def _watch(self, t_request: float) -> None:
        """The SITL process and the state stream; raise when either is gone."""
        if self.sitl is not None and not self.sitl.alive():
            raise self.sitl.exited()
        now = self.client.clock()
        if self.last_state_wall is None:
            if now - t_request > FIRST_STATE_TIMEOUT_S:
                self._lost(f"no state (ODOMETRY) within {FIRST_STATE_TIMEOUT_S:g} s of asking for it")
        elif now - self.last_state_wall > self.state_timeout_s:
            gap = now - self.last_state_wall
            if self.sitl is not None and gap < STARVED_MAX_S and self.sitl.runnable():
                self.starved_checks += 1
                return
            self._lost(f"state stream stopped: no state for {gap:.2f} s "
                       f"(limit {self.state_timeout_s:g} s) at t = {self.t_fc:.2f} s")

    def _lost(self, reason: str) -> None:
        self.seq.abort(reason)
        self.rec.event("control_lost", reason=reason, t=self.t_fc)
        raise ControlLost(reason)

    # -- messages ----------------------------------------------------------------------------
    def _message(self, m) -> bool:
        """Handle one message; True when the sequence is over (the rest of the batch is dropped)."""
        mid = m.get_msgId()
        if self.rec.on:
            self.rec.decoded(m)
            if mid == mav.MAVLINK_MSG_ID_STATUSTEXT:
                self.rec.log(m.severity, self.client.statustext[-1])
        if mid != mav.MAVLINK_MSG_ID_ODOMETRY:
            return False
        t_us = int(m.time_usec)
        if self.last_state_us >= 0 and t_us - self.last_state_us > MAX_STATE_JUMP_US:
            self.client.rejected["state_time_jump"] += 1      # not believed, not answered
            return False
        if t_us < self.last_state_us:
            self.client.rejected["state_time_backwards"] += 1   # answered below, but not a sign of life
        else:
            self.last_state_wall = self.client.clock()         # the exchange is the link's liveness
        if t_us <= self.last_state_us:
            # a repeat (the lockstep clock waiting at t = 0) or a reordered datagram: answer it so
            # the SITL is never left waiting, but step nothing
            self.client.send(self.loop.encode(self.loop.last_command, t_us) if self.seq.phase is Phase.TRACK
                             else neutral_setpoint(self.loop.mode, self.loop.limits, t_us))
            return False
        self.last_state_us = t_us
        self.rec.t_ns = t_us * NS_PER_US
        state = self.loop.state(m, self.client.landed_state)
        self.t_fc = state.t
        return self._state(state, t_us)

    def _tick(self, state) -> Tick:
        if self.pc is not None and self.client.take_result(self.pc) is not None:
            self.pc = None                # ACCEPTED (take_result raises when refused)
        hb = self.client.autopilot_hb
        armed = bool(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED) if hb is not None else False
        mode = mode_name(*modes_from_custom(hb.custom_mode)) if hb is not None else "UNKNOWN"
        return Tick(t=state.t, armed=armed, mode=mode, pending=self.pc is not None)

    def _state(self, state, t_us: int) -> bool:
        """Carry out the sequencer's actions for one new state, in order."""
        actions = self.seq.on_state(self._tick(state))
        if self.seq.phase is Phase.ABORT:
            self._lost(self.seq.reason)
        for a in actions:
            if a is Action.NEUTRAL:
                self.client.send(neutral_setpoint(self.loop.mode, self.loop.limits, t_us, state))
            elif a is Action.COMPLETE:
                self.completed = True
                self.client.send(neutral_setpoint(self.loop.mode, self.loop.limits, t_us, state))
                return True
            elif a is Action.STEP:
                self._step(state, t_us)
            else:
                self._act(a, state, t_us)
        return False

    def _act(self, a: Action, state, t_us: int) -> None:
        """The sequencing actions that send a command or start the flight."""
        c = self.client
        if a is Action.ARM:
            self.pc = c.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        elif a is Action.START:
            # the flight starts at this state: this state is answered with the controller's
            # first setpoint, after the OFFBOARD request (PX4 wants setpoints first)
            self.loop.start(state)
            self.payload = PayloadRelease(self.loop.traj.events)
            self.fly_wall0, self.fly_sim0 = time.monotonic(), state.t
            self.rec.event("fly_start", t=state.t, time_usec=t_us)
        elif a is Action.REQUEST_OFFBOARD:
            self.pc = c.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MainMode.OFFBOARD, 0)
        elif a is Action.LOST:
            reason = self.seq.losses[-1]
            self.rec.event("control_lost", reason=reason, t=state.t, resume=True)
            print(f"\ncompanion: {reason}; taking control back (--resume)", file=sys.stderr)

    def _step(self, state, t_us: int) -> None:
        """One controller step; its setpoint answers the state (after any command it causes)."""
        c0 = time.perf_counter()
        sp, smp = self.loop.step(state, t_us)
        dt_step = time.perf_counter() - c0
        if self.loop.done(state):
            a = self.seq.tracking_done(state.t)
            if a is Action.LAND:
                self.pc = self.client.command(mav.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
            else:
                self.pc = self.client.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                              MainMode.AUTO, AutoSubMode.LOITER)
            self.rec.event("fly_end", t=state.t)
            self.fly_wall = time.monotonic() - self.fly_wall0
            self.fly_sim = state.t - self.fly_sim0
        ev = self.payload.step(self.client, smp.t, state.t)     # DO_GRIPPER goes out before this setpoint
        if ev is not None:
            self.rec.event(ev, t=state.t, **self.payload.to_json())
        self.client.send(sp)              # the setpoint first, then the bookkeeping (issue 11)
        # the autopilot's next state can only come after this answer (lockstep): a companion that was
        # itself stalled before sending must not count its own stall against the link
        self.last_state_wall = self.client.clock()
        euler_cmd, u = self.steps.add(smp, dt_step)
        if self.samples is not None:
            self.samples.append(smp)
        self.rec.step(smp, euler_cmd, u)

    def _print_progress(self) -> None:
        self._t_print = time.monotonic()
        msg = f"\r{self.seq.phase.value:9s} t={self.t_fc:7.2f} s"
        last = self.steps.last
        if self.seq.phase is Phase.TRACK and last is not None:
            e = np.linalg.norm(last.state.p - last.ref.p)
            msg += f"  |e_p|={e:6.3f} m  rtf={self.t_fc / max(1e-9, time.monotonic() - self._wall0):5.1f}x"
        print(msg, end="", file=sys.stderr, flush=True)
