"""Decoded MAVLink message → FC call, reply messages back to the sender's link.

What the link itself answers (as PX4's mavlink module does): SET_MESSAGE_INTERVAL,
GET_MESSAGE_INTERVAL, REQUEST_MESSAGE, REQUEST_AUTOPILOT_CAPABILITIES, REQUEST_PROTOCOL_VERSION,
the PARAM protocol (INT32 values bytewise-encoded, as PX4 does), the (empty) mission protocol,
MAVLink FTP (no files: NAKs), TIMESYNC and PING. Every other command goes
to ``fc.handle_command``. Every COMMAND_LONG/COMMAND_INT for us gets one COMMAND_ACK to its
sender, whatever goes wrong inside. Messages aimed at another system are ignored and counted;
invalid setpoints are rejected by the FC and counted here.

Ownership: the OFFBOARD owner is the (link, sysid, compid) that took OFFBOARD. In OFFBOARD,
setpoints from anyone else are ignored and counted (``not_owner``); setpoints *and* commands
that carry the owner's ids on another link are a second controller impersonating the owner:
refused (commands get MAV_RESULT_DENIED), counted (``owner_ids_other_link``) and reported by
STATUSTEXT on every link (at most once per ``IMPOSTOR_REPORT_S``).

Amplification: PARAM_REQUEST_LIST starts the parameter stream of its link, sent
``PARAM_BURST`` values per ``PARAM_PERIOD_S`` (PX4 ``MavlinkParametersManager::send``: at most
20 per mavlink loop over UDP, whose receiver polls every 10 ms); a request while the list is
being sent restarts it (PX4: ``_send_all_index = 0``), so a storm never adds streams. Every
request that makes the SITL answer (parameters, REQUEST_MESSAGE, intervals, capabilities,
mission list, FTP) is limited per sender (link, sysid, compid) to ``REQUEST_RATE_HZ`` with a
burst of ``REQUEST_BURST``; the excess is dropped and counted (``rate_limited``), a command
among it answered MAV_RESULT_TEMPORARILY_REJECTED. Counts are reported by the runner as
rate-limited STATUSTEXT, never one text per rejected message.
"""

from __future__ import annotations

import collections
import math
import struct
import time

from mavlink_defs.mav import mav
from mavlink_defs.timebase import NS_PER_US, S_PER_US, US_PER_MS

__all__ = ["Handler", "SETPOINT_IDS"]

SETPOINT_IDS = (mav.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET, mav.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
                mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED)

_STATUSTEXT_LEN = 50
_MSGID_MAX = (1 << 24) - 1        # MAVLink 2 message ids are 24 bits

PARAM_BURST = 20                  # PARAM_VALUEs per PARAM_PERIOD_S per link (PX4 max_num_to_send over UDP)
PARAM_PERIOD_S = 0.010            # wall s (PX4 mavlink receiver poll timeout: the param manager's update period)
REQUEST_RATE_HZ = 50.0            # answered requests per wall s per sender, sustained
REQUEST_BURST = 100               # answered requests per sender in a burst
IMPOSTOR_REPORT_S = 1.0           # wall s between STATUSTEXT reports of an impersonated owner

# commands the link answers with data (amplifying: rate limited per sender)
_REQUEST_COMMANDS = frozenset((mav.MAV_CMD_GET_MESSAGE_INTERVAL, mav.MAV_CMD_REQUEST_MESSAGE,
                               mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, mav.MAV_CMD_REQUEST_PROTOCOL_VERSION))

# MAVLink FTP (https://mavlink.io/en/services/ftp.html): opcodes and NAK error codes used here.
_FTP_TERMINATE_SESSION, _FTP_RESET_SESSIONS = 1, 2
_FTP_SESSION_OPS = frozenset((5, 7, 15))                          # ReadFile, WriteFile, BurstReadFile
_FTP_PATH_OPS = frozenset((3, 4, 6, 8, 9, 10, 11, 12, 13, 14, 16))  # List, Open*, Create*, Remove*, …
_FTP_ACK, _FTP_NAK = 128, 129
_FTP_ERR_INVALID_SESSION, _FTP_ERR_UNKNOWN_COMMAND, _FTP_ERR_FILE_NOT_FOUND = 4, 7, 10


def _is_msgid(x: float) -> bool:
    """Is ``x`` (a command parameter) a MAVLink 2 message id?"""
    return math.isfinite(x) and 0 <= x <= _MSGID_MAX and x == int(x)


def _param_id(name: str) -> str:
    return name[:16]


_INT_PARAM_TYPES = frozenset((mav.MAV_PARAM_TYPE_UINT8, mav.MAV_PARAM_TYPE_INT8, mav.MAV_PARAM_TYPE_UINT16,
                              mav.MAV_PARAM_TYPE_INT16, mav.MAV_PARAM_TYPE_UINT32, mav.MAV_PARAM_TYPE_INT32))


def _wire_from_int32(value: float) -> float:
    """INT32 parameter → param_value float carrying the int's bytes (PX4's bytewise encoding)."""
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


def _int32_from_wire(value: float) -> int:
    """param_value float carrying an int's bytes → the int (inverse of ``_wire_from_int32``)."""
    return struct.unpack("<i", struct.pack("<f", value))[0]


class _Bucket:
    """Token bucket on the wall clock: ``take()`` is True while the sender is within its rate."""

    __slots__ = ("t", "tokens")

    def __init__(self, now: float) -> None:
        self.tokens = float(REQUEST_BURST)
        self.t = now

    def take(self, now: float) -> bool:
        self.tokens = min(float(REQUEST_BURST), self.tokens + (now - self.t) * REQUEST_RATE_HZ)
        self.t = now
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True


class Handler:
    """Dispatch for one SITL: knows the FC, the links' schedulers and the message builder."""

    def __init__(self, fc, builder, *, sysid: int = 1, compid: int = 1) -> None:
        self.fc = fc
        self.builder = builder
        self.sysid = sysid
        self.compid = compid
        self.rejected: collections.Counter[str] = collections.Counter()
        self.last_setpoint_time_us: int | None = None   # timestamp carried by the last accepted setpoint
        self.setpoints_accepted = 0
        self.offboard_owner: tuple[str, int, int] | None = None   # (link name, sysid, compid) that took OFFBOARD
        self.signctl = None               # sitl.link.signing_control.SignControl, set by the runner
        self._buckets: dict[tuple[str, int, int], _Bucket] = {}
        self._param_next: dict[str, int] = {}          # link name → next parameter index of its list stream
        self._param_last = 0.0
        self._impostor_reported = -math.inf
        self.alerts: list[str] = []       # warnings for every link (drained by the runner)

    # -- entry -----------------------------------------------------------------------------
    def handle(self, ep, msg, t_us: int) -> None:
        mid = msg.get_msgId()
        fn = self._dispatch.get(mid)
        if fn is None:
            return
        try:
            fn(self, ep, msg, t_us)
        except Exception:  # a handler must never take the SITL down
            self.rejected["handler_error"] += 1   # reported with the other rejections, rate-limited

    def _from_owner(self, ep, msg) -> bool:
        """In OFFBOARD, only the (link, sysid, compid) that took OFFBOARD controls; others are counted."""
        if not self.fc.offboard_active:
            self.offboard_owner = None
            return True
        src = (ep.name, msg.get_srcSystem(), msg.get_srcComponent())
        if self.offboard_owner is None:
            self.offboard_owner = src     # OFFBOARD entered some other way (failsafe exit, param)
        if src == self.offboard_owner:
            return True
        if src[1:] == self.offboard_owner[1:]:
            self._impostor(ep)
        else:
            self.rejected["not_owner"] += 1
        return False

    def _impostor(self, ep) -> None:
        """The owner's ids arrived on another link: count, and report (rate-limited) on every link."""
        self.rejected["owner_ids_other_link"] += 1
        now = time.monotonic()
        if now - self._impostor_reported >= IMPOSTOR_REPORT_S:
            self._impostor_reported = now
            o = self.offboard_owner
            self.alerts.append(f"second controller: ids {o[1]}/{o[2]} on {ep.name} link, owner on {o[0]}: refused")

    def _impersonates_owner(self, ep, msg) -> bool:
        o = self.offboard_owner
        return (o is not None and self.fc.offboard_active and o[0] != ep.name
                and (msg.get_srcSystem(), msg.get_srcComponent()) == o[1:])

    def _allowed(self, ep, msg) -> bool:
        """Within the sender's request rate? (counted ``rate_limited`` when not)"""
        key = (ep.name, msg.get_srcSystem(), msg.get_srcComponent())
        now = time.monotonic()
        b = self._buckets.get(key)
        if b is None:
            if len(self._buckets) > 4096:      # a spoofer cycling ids cannot grow this without bound
                self._buckets.clear()
            b = self._buckets[key] = _Bucket(now)
        if b.take(now):
            return True
        self.rejected["rate_limited"] += 1
        return False

    def _for_us(self, msg) -> bool:
        ts = getattr(msg, "target_system", 0)
        if ts not in (0, self.sysid):
            self.rejected["wrong_target"] += 1
            return False
        tc = getattr(msg, "target_component", 0)
        if tc not in (0, self.compid, mav.MAV_COMP_ID_ALL):
            self.rejected["wrong_target"] += 1
            return False
        return True

    def statustext(self, ep, severity: int, text: str) -> None:
        ep.send(mav.MAVLink_statustext_message(severity, text[:_STATUSTEXT_LEN].encode()))

    # -- handlers --------------------------------------------------------------------------
    def _heartbeat(self, ep, msg, t_us):
        ep.peers[(msg.get_srcSystem(), msg.get_srcComponent())] = t_us * S_PER_US

    def _command(self, ep, msg, t_us):
        if not self._for_us(msg):
            return
        cmd = msg.command
        if msg.get_msgId() == mav.MAVLINK_MSG_ID_COMMAND_INT:
            params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
        else:
            params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        try:
            result, text = self._decide(ep, msg, cmd, params, t_us)
        except Exception:  # noqa: BLE001  never an unanswered command: a failure is still ACKed
            self.rejected["handler_error"] += 1
            result, text = mav.MAV_RESULT_FAILED, None
        ep.send(mav.MAVLink_command_ack_message(cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        if text:
            sev = mav.MAV_SEVERITY_INFO if result == mav.MAV_RESULT_ACCEPTED else mav.MAV_SEVERITY_WARNING
            self.statustext(ep, sev, text)

    def _decide(self, ep, msg, cmd, params, t_us):
        """(MAV_RESULT, STATUSTEXT or None) for one command: impostor, rate, link, then the FC."""
        if self._impersonates_owner(ep, msg):
            self._impostor(ep)
            return mav.MAV_RESULT_DENIED, None
        if cmd in _REQUEST_COMMANDS and not self._allowed(ep, msg):
            return mav.MAV_RESULT_TEMPORARILY_REJECTED, None
        result, text = self._link_command(ep, cmd, params, t_us)
        if result is None:
            was_offboard = self.fc.offboard_active
            r = self.fc.handle_command(cmd, params, t_us * S_PER_US)
            result, text = r.result, r.text
            if self.fc.offboard_active and not was_offboard:
                self.offboard_owner = (ep.name, msg.get_srcSystem(), msg.get_srcComponent())
        return result, text

    def _link_command(self, ep, cmd, p, t_us):
        """Commands the link answers itself; (None, None) hands the command to the FC."""
        if cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not all(math.isfinite(x) for x in p[:2]) or not _is_msgid(p[0]):
                return mav.MAV_RESULT_DENIED, "SET_MESSAGE_INTERVAL: invalid parameter"
            ok = ep.scheduler.set_interval(int(p[0]), p[1], t_us) and self.builder.can_build(int(p[0]))
            return (mav.MAV_RESULT_ACCEPTED, None) if ok else (mav.MAV_RESULT_DENIED, None)
        if cmd == mav.MAV_CMD_GET_MESSAGE_INTERVAL:
            if not _is_msgid(p[0]):
                return mav.MAV_RESULT_DENIED, None
            mid = int(p[0])
            ep.send(mav.MAVLink_message_interval_message(mid, ep.scheduler.interval_us(mid)))
            return mav.MAV_RESULT_ACCEPTED, None
        if cmd == mav.MAV_CMD_REQUEST_MESSAGE:
            if not _is_msgid(p[0]) or (int(p[0]) == mav.MAVLINK_MSG_ID_MESSAGE_INTERVAL and not _is_msgid(p[1])):
                return mav.MAV_RESULT_DENIED, None
            mid = int(p[0])
            if mid == mav.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
                ep.send(mav.MAVLink_message_interval_message(int(p[1]), ep.scheduler.interval_us(int(p[1]))))
                return mav.MAV_RESULT_ACCEPTED, None
            if not self.builder.can_build(mid) or self.builder.est is None:
                return mav.MAV_RESULT_UNSUPPORTED if not self.builder.can_build(mid) else mav.MAV_RESULT_TEMPORARILY_REJECTED, None
            ep.send(self.builder.build(mid))
            return mav.MAV_RESULT_ACCEPTED, None
        if cmd == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            ep.send(self.builder.autopilot_version())
            return mav.MAV_RESULT_ACCEPTED, None
        if cmd == mav.MAV_CMD_REQUEST_PROTOCOL_VERSION:
            ep.send(self.builder.protocol_version())
            return mav.MAV_RESULT_ACCEPTED, None
        return None, None

    def _actuator_setpoint(self, ep, msg, t_us):
        if not self._for_us(msg) or not self._from_owner(ep, msg):
            return
        if msg.group_mlx != 0:
            self.rejected["actuator_group"] += 1
            return
        self._count_setpoint(self.fc.on_actuator_setpoint(t_us * S_PER_US, msg.controls), int(msg.time_usec))

    def _count_setpoint(self, ok: bool, time_us: int) -> None:
        """Book-keep one setpoint: accepted (its timestamp [µs] answers a lockstep state) or invalid."""
        if ok:
            self.setpoints_accepted += 1
            self.last_setpoint_time_us = time_us
        else:
            self.rejected["invalid_setpoint"] += 1

    def _attitude_setpoint(self, ep, msg, t_us):
        if not self._for_us(msg) or not self._from_owner(ep, msg):
            return
        ok = self.fc.on_attitude_setpoint(t_us * S_PER_US, msg.type_mask, msg.q,
                                          (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate),
                                          msg.thrust)
        self._count_setpoint(ok, int(msg.time_boot_ms) * US_PER_MS)

    def _position_setpoint(self, ep, msg, t_us):
        if not self._for_us(msg) or not self._from_owner(ep, msg):
            return
        ok = self.fc.on_position_setpoint(t_us * S_PER_US, msg.coordinate_frame, msg.type_mask, (msg.x, msg.y, msg.z),
                                          (msg.vx, msg.vy, msg.vz), (msg.afx, msg.afy, msg.afz), msg.yaw,
                                          msg.yaw_rate)
        self._count_setpoint(ok, int(msg.time_boot_ms) * US_PER_MS)

    # -- parameters ------------------------------------------------------------------------
    def _param_value(self, name: str):
        pt = self.fc.params
        ptype = pt.type_of(name)
        value = float(pt.get(name))
        if ptype == mav.MAV_PARAM_TYPE_INT32:
            value = _wire_from_int32(value)   # PX4 sends INT32 bytewise (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)
        return mav.MAVLink_param_value_message(
            _param_id(name).encode(), value, ptype, len(pt.names()), pt.index(name))

    def _param_request_list(self, ep, msg, t_us):
        if not self._for_us(msg) or not self._allowed(ep, msg):
            return
        self._param_next[ep.name] = 0     # start, or restart, this link's list stream (never a second one)

    def service(self, endpoints) -> None:
        """Send the parameter streams that are due: ``PARAM_BURST`` per ``PARAM_PERIOD_S`` per link."""
        if not self._param_next:
            return
        now = time.monotonic()
        if now - self._param_last < PARAM_PERIOD_S:
            return
        self._param_last = now
        names = self.fc.params.names()
        for ep in endpoints:
            i = self._param_next.get(ep.name)
            if i is None:
                continue
            for name in names[i:i + PARAM_BURST]:
                ep.send(self._param_value(name))
            if i + PARAM_BURST >= len(names):
                del self._param_next[ep.name]
            else:
                self._param_next[ep.name] = i + PARAM_BURST

    def _param_request_read(self, ep, msg, t_us):
        if not self._for_us(msg) or not self._allowed(ep, msg):
            return
        names = self.fc.params.names()
        pid = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else msg.param_id.decode().rstrip("\x00")
        if msg.param_index >= 0:
            if msg.param_index >= len(names):
                self.rejected["param_unknown"] += 1
                return
            name = names[msg.param_index]
        else:
            name = next((n for n in names if _param_id(n) == pid), None)
            if name is None:
                self.rejected["param_unknown"] += 1
                return
        ep.send(self._param_value(name))

    def _param_set(self, ep, msg, t_us):
        if not self._for_us(msg) or not self._allowed(ep, msg):
            return
        pid = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else msg.param_id.decode().rstrip("\x00")
        name = next((n for n in self.fc.params.names() if _param_id(n) == pid), None)
        if name is None:
            self.rejected["param_unknown"] += 1
            self.statustext(ep, mav.MAV_SEVERITY_WARNING, f"param {pid} unknown")
            return
        value = msg.param_value
        # INT32: bytewise, as PX4 reads it, when the sender declares an integer type (MAVSDK, QGC,
        # MAVProxy with PX4). Deviation: a sender declaring REAL32 with an integral value is read as a
        # C cast, where PX4 would reinterpret the bytes; nothing valid is lost by being lenient.
        cast = msg.param_type not in _INT_PARAM_TYPES and math.isfinite(value) and value == int(value)
        if self.fc.params.type_of(name) == mav.MAV_PARAM_TYPE_INT32 and not cast:
            value = float(_int32_from_wire(value))
        if not self.fc.params.set(name, value):
            self.rejected["param_range"] += 1
            self.statustext(ep, mav.MAV_SEVERITY_WARNING, f"param {name}: {msg.param_value} rejected")
        ep.send(self._param_value(name))   # echo the value now in force (PX4 does the same)

    # -- mission (empty), time -------------------------------------------------------------
    def _mission_request_list(self, ep, msg, t_us):
        if not self._for_us(msg) or not self._allowed(ep, msg):
            return
        ep.send(mav.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(), 0,
                                                  getattr(msg, "mission_type", 0)))

    def _mission_clear_or_count(self, ep, msg, t_us):
        if not self._for_us(msg):
            return
        # Missions are not supported: answer with an ACK that says so rather than hanging the client.
        ep.send(mav.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                mav.MAV_MISSION_ACCEPTED if msg.get_msgId() == mav.MAVLINK_MSG_ID_MISSION_CLEAR_ALL
                                                else mav.MAV_MISSION_UNSUPPORTED,
                                                getattr(msg, "mission_type", 0)))

    def _timesync(self, ep, msg, t_us):
        # the reply is addressed to the requester (TIMESYNC's target fields, as PX4's Timesync.cpp does)
        if msg.tc1 == 0:
            ep.send(mav.MAVLink_timesync_message(t_us * NS_PER_US, msg.ts1, msg.get_srcSystem(), msg.get_srcComponent()))

    def _ftp(self, ep, msg, t_us):
        """MAVLink FTP with no file system: sessions ACK, every path NAKs FileNotFound.

        PX4 runs a real FTP server; this FC has no files to offer, and says so at once so that
        clients which try FTP first (MAVProxy's parameter download, QGC's metadata) fall back to
        the message protocols instead of waiting for their timeouts. MAV_PROTOCOL_CAPABILITY_FTP
        is not advertised.
        """
        if not self._for_us(msg) or not self._allowed(ep, msg):
            return
        req = bytes(msg.payload)
        seq = req[0] | (req[1] << 8)
        session, opcode = req[2], req[3]
        if opcode in (_FTP_TERMINATE_SESSION, _FTP_RESET_SESSIONS):
            reply_op, data = _FTP_ACK, b""
        elif opcode in _FTP_SESSION_OPS:
            reply_op, data = _FTP_NAK, bytes((_FTP_ERR_INVALID_SESSION,))
        elif opcode in _FTP_PATH_OPS:
            reply_op, data = _FTP_NAK, bytes((_FTP_ERR_FILE_NOT_FOUND,))
        else:
            reply_op, data = _FTP_NAK, bytes((_FTP_ERR_UNKNOWN_COMMAND,))
        nseq = (seq + 1) & 0xFFFF
        out = bytes((nseq & 0xFF, nseq >> 8, session, reply_op, len(data), opcode, 0, 0, 0, 0, 0, 0)) + data
        ep.send(mav.MAVLink_file_transfer_protocol_message(
            0, msg.get_srcSystem(), msg.get_srcComponent(), list(out.ljust(251, b"\x00"))))

    def _ping(self, ep, msg, t_us):
        if msg.target_system == 0 and msg.target_component == 0:
            ep.send(mav.MAVLink_ping_message(t_us, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()))

    def _setup_signing(self, ep, msg, t_us):
        if not self._for_us(msg) or self.signctl is None:
            return
        self.statustext(ep, mav.MAV_SEVERITY_INFO, self.signctl.setup_signing(msg, self.fc.armed))

    _dispatch = {
        mav.MAVLINK_MSG_ID_SETUP_SIGNING: _setup_signing,
        mav.MAVLINK_MSG_ID_HEARTBEAT: _heartbeat,
        mav.MAVLINK_MSG_ID_COMMAND_LONG: _command,
        mav.MAVLINK_MSG_ID_COMMAND_INT: _command,
        mav.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: _actuator_setpoint,
        mav.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: _attitude_setpoint,
        mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: _position_setpoint,
        mav.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: _param_request_list,
        mav.MAVLINK_MSG_ID_PARAM_REQUEST_READ: _param_request_read,
        mav.MAVLINK_MSG_ID_PARAM_SET: _param_set,
        mav.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: _mission_request_list,
        mav.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: _mission_clear_or_count,
        mav.MAVLINK_MSG_ID_MISSION_COUNT: _mission_clear_or_count,
        mav.MAVLINK_MSG_ID_TIMESYNC: _timesync,
        mav.MAVLINK_MSG_ID_PING: _ping,
        mav.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL: _ftp,
    }
