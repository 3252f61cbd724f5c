"""MavlinkClient: the companion's side of the link (glue).

Connects to any pymavlink connection string as an onboard computer (sysid 1, compid
MAV_COMP_ID_ONBOARD_COMPUTER, MAV_TYPE_ONBOARD_CONTROLLER heartbeat at 1 Hz), tracks the
autopilot's heartbeat, and sends commands with retry and ACK matching. Every datagram in
and out is handed byte-exact to ``tap(direction, bytes)`` for the recorder.
"""

from __future__ import annotations

import collections
import math
import select
import time

from companion.errors import CommandFailed, CommandTimeout, HeartbeatLost, NoHeartbeat
from mavlink_defs.mav import connect, mav
from mavlink_defs.wire import read_datagrams

__all__ = ["MavlinkClient", "PendingCommand", "command_name", "result_name"]

HEARTBEAT_LOSS_S = 3.0
_MAX_POS_M, _MAX_VEL_MS, _MAX_RATE = 1e5, 1e3, 1e3   # beyond these an ODOMETRY is not a vehicle's state


def plausible_odometry(m) -> bool:
    """A state the controller may use: finite, unit quaternion, positions/velocities/rates in bounds."""
    try:
        q = m.q
        n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        if not abs(n - 1.0) < 0.1:
            return False
        for v, lim in ((m.x, _MAX_POS_M), (m.y, _MAX_POS_M), (m.z, _MAX_POS_M), (m.vx, _MAX_VEL_MS),
                       (m.vy, _MAX_VEL_MS), (m.vz, _MAX_VEL_MS), (m.rollspeed, _MAX_RATE),
                       (m.pitchspeed, _MAX_RATE), (m.yawspeed, _MAX_RATE)):
            if not abs(v) < lim:          # also False for NaN
                return False
        return m.time_usec < (1 << 62)
    except (TypeError, AttributeError, IndexError):
        return False
SPIN_S = 500e-6      # wall s of busy polling before blocking (see wait_readable)


def command_name(cmd: int) -> str:
    e = mav.enums["MAV_CMD"].get(cmd)
    return e.name if e is not None else f"MAV_CMD {cmd}"


def result_name(res: int) -> str:
    e = mav.enums["MAV_RESULT"].get(res)
    return e.name if e is not None else f"MAV_RESULT {res}"


class PendingCommand:
    __slots__ = ("cmd", "params", "sent_at", "attempts", "result", "text", "optional", "timed_out", "in_progress")

    def __init__(self, cmd: int, params: tuple, optional: bool = False) -> None:
        self.cmd, self.params = cmd, params
        self.optional = optional      # an unanswered optional command is dropped, not an error
        self.timed_out = False
        self.in_progress = False      # ACK IN_PROGRESS came: the final answer follows, no retries (MAVLink spec)
        self.sent_at = 0.0
        self.attempts = 0
        self.result: int | None = None
        self.text: str | None = None


class MavlinkClient:
    """Non-blocking MAVLink client; ``poll()`` returns new messages, commands are tracked."""

    def __init__(self, url: str, *, sysid: int = 1, compid: int = mav.MAV_COMP_ID_ONBOARD_COMPUTER,
                 target=(1, 1), tap=None, ack_timeout_s: float = 0.5, retries: int = 3,
                 spin_s: float | None = None, pump=None, signing_key: bytes | None = None) -> None:
        self.url = url
        self.spin_s = SPIN_S if spin_s is None else spin_s
        self.pump = pump     # in-process: advances the peer instead of blocking (harness.engine)
        self.conn = connect(url, source_system=sysid, source_component=compid)
        self.mav = self.conn.mav
        self.fd = self.conn.fd
        self.target = target
        self.sysid, self.compid = sysid, compid
        self.tap = tap
        self.ack_timeout_s = ack_timeout_s
        self.retries = retries
        self.last_hb_wall: float | None = None
        self.autopilot_hb = None
        self.landed_state = mav.MAV_LANDED_STATE_UNDEFINED
        self.pending: dict[int, PendingCommand] = {}
        self.statustext: collections.deque[str] = collections.deque(maxlen=50)
        self._next_own_hb = 0.0
        self.rx_frames = 0
        self.tx_frames = 0
        self.rejected: collections.Counter[str] = collections.Counter()
        self.log_time_ns = 0   # set by the flight loop: FC time of the current state (lockstep clock)
        if signing_key is not None:
            from mavlink_defs import signing
            signing.enable(self.mav, signing_key, require=True)   # the autopilot's frames must be signed too

    # -- I/O -------------------------------------------------------------------------------
    def send(self, msg) -> None:
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.conn.write(buf)
        self.tx_frames += 1
        if self.tap is not None:
            self.tap("companion.tx", bytes(buf))

    def wait_readable(self, timeout_s: float) -> bool:
        """True when a datagram is waiting. Spins for up to ``SPIN_S`` first: in lockstep the
        next state usually comes within ~100 µs, and waking a process blocked in select()
        costs several times that on a virtual machine."""
        fds = [self.fd]
        if self.pump is not None:
            deadline = time.monotonic() + timeout_s
            while True:
                r, _, _ = select.select(fds, [], [], 0.0)
                if r:
                    return True
                if time.monotonic() >= deadline:
                    return False
                self.pump()
        spin = min(self.spin_s, timeout_s)
        spin_until = time.perf_counter() + spin
        while True:
            r, _, _ = select.select(fds, [], [], 0.0)
            if r:
                return True
            if time.perf_counter() >= spin_until:
                break
        r, _, _ = select.select(fds, [], [], max(0.0, timeout_s - spin))
        return bool(r)

    def poll(self) -> list:
        """Every pending message from the autopilot's system, in order (others counted, dropped)."""
        msgs, n = read_datagrams(self.conn, self.mav, self.rejected, tap=self._rx_tap)
        self.rx_frames += n
        out = []
        for m in msgs:
            if m.get_srcSystem() != self.target[0]:
                self.rejected["other_system"] += 1
                continue
            mid = m.get_msgId()
            if mid == mav.MAVLINK_MSG_ID_HEARTBEAT and m.get_srcComponent() == self.target[1]:
                self.last_hb_wall = time.monotonic()
                self.autopilot_hb = m
            elif mid == mav.MAVLINK_MSG_ID_COMMAND_ACK:
                if m.target_system not in (0, self.sysid) or m.target_component not in (0, self.compid):
                    self.rejected["wrong_target"] += 1      # an ACK for someone else's command
                    continue
                p = self.pending.get(m.command)
                if p is not None and m.result == mav.MAV_RESULT_IN_PROGRESS:
                    p.in_progress = True
                elif p is not None:
                    p.result = m.result
            elif mid == mav.MAVLINK_MSG_ID_ODOMETRY:
                if m.get_srcComponent() != self.target[1] or not plausible_odometry(m):
                    self.rejected["invalid_state"] += 1
                    continue
                # a streaming state is as good a sign of life as a heartbeat: in lockstep a slowed
                # simulation may space its 1 Hz (sim time) heartbeats more than 3 s of wall time apart
                if self.autopilot_hb is not None:
                    self.last_hb_wall = time.monotonic()
            elif mid == mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
                self.landed_state = m.landed_state
            elif mid == mav.MAVLINK_MSG_ID_STATUSTEXT:
                txt = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
                self.statustext.append(txt.rstrip("\x00"))
            out.append(m)
        return out

    def _rx_tap(self, data: bytes) -> None:
        if self.tap is not None:
            self.tap("companion.rx", data)

    # -- heartbeat -------------------------------------------------------------------------
    def heartbeat_tick(self) -> None:
        """Send our 1 Hz heartbeat when due; raise HeartbeatLost after 3 s of autopilot silence."""
        now = time.monotonic()
        if now >= self._next_own_hb:
            self._next_own_hb = now + 1.0
            self.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID,
                                                    0, 0, mav.MAV_STATE_ACTIVE, 3))
        if self.last_hb_wall is not None and now - self.last_hb_wall > HEARTBEAT_LOSS_S:
            raise HeartbeatLost(now - self.last_hb_wall)

    def wait_heartbeat(self, timeout_s: float = 10.0) -> None:
        deadline = time.monotonic() + timeout_s
        while self.autopilot_hb is None:
            self.heartbeat_tick()
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise NoHeartbeat(self.url, timeout_s)
            if self.wait_readable(min(remaining, 0.2)):
                self.poll()

    # -- commands --------------------------------------------------------------------------
    def command(self, cmd: int, *params: float, optional: bool = False) -> PendingCommand:
        """Send COMMAND_LONG now and track it; retried by ``service_commands``.

        ``optional``: when the retries go unanswered, mark it ``timed_out`` instead of raising."""
        p7 = tuple(float(x) for x in params) + (0.0,) * (7 - len(params))
        pc = PendingCommand(cmd, p7, optional)
        self.pending[cmd] = pc
        self._send_command(pc)
        return pc

    def _send_command(self, pc: PendingCommand) -> None:
        pc.attempts += 1
        pc.sent_at = time.monotonic()
        self.send(mav.MAVLink_command_long_message(self.target[0], self.target[1], pc.cmd,
                                                   pc.attempts - 1, *pc.params))

    def service_commands(self) -> None:
        """Retry commands whose ACK is late; raise CommandTimeout when retries are used up."""
        now = time.monotonic()
        for pc in list(self.pending.values()):
            if pc.result is None and not pc.in_progress and now - pc.sent_at > self.ack_timeout_s:
                if pc.attempts > self.retries:
                    del self.pending[pc.cmd]
                    if pc.optional:
                        pc.timed_out = True
                        continue
                    raise CommandTimeout(command_name(pc.cmd), pc.attempts, self.ack_timeout_s)
                self._send_command(pc)

    def take_result(self, pc: PendingCommand, *, must_accept: bool = True) -> int | None:
        """The command's result once ACKed (and forget it); CommandFailed when refused."""
        if pc.result is None:
            return None
        self.pending.pop(pc.cmd, None)
        if must_accept and pc.result != mav.MAV_RESULT_ACCEPTED:
            text = self.statustext[-1] if self.statustext else None
            raise CommandFailed(command_name(pc.cmd), result_name(pc.result), text)
        return pc.result

    def command_blocking(self, cmd: int, *params: float, timeout_s: float = 5.0) -> int:
        """Send and wait for ACCEPTED (raises otherwise). For set-up, before states stream."""
        pc = self.command(cmd, *params)
        while True:
            self.heartbeat_tick()
            self.service_commands()
            if self.wait_readable(0.05):
                self.poll()
            r = self.take_result(pc)
            if r is not None:
                return r

    def close(self) -> None:
        try:
            self.conn.close()
        except OSError:
            pass
