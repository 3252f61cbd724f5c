"""MAVLink 2 message signing: the key (from a file or an environment variable) and its set-up.

The key is never taken from the command line (it would show in ``ps``): a command line names
a *file* (``--signing-key-file``) or relies on the environment variable ``MAVLINK_SIGNING_KEY``.
Either holds 64 hex digits (the 32-byte key itself) or any other text, which is a passphrase
hashed with SHA-256 into the key (MAVProxy's ``signing setup`` convention).

``enable`` turns signing on for one pymavlink ``MAVLink`` object: every outgoing frame is
signed; incoming frames are checked by a stricter verifier than pymavlink's own:

- the signature is checked *before* the timestamp is believed (pymavlink records a frame's
  timestamp before checking its signature, so one forged frame with a far-future timestamp
  would make every later genuine frame of that stream look replayed);
- a frame whose timestamp is not newer than the last accepted one of its stream (link id,
  system, component) is a replay; a new stream more than one minute behind us is one too;
- unsigned frames are rejected when signing is required.

Rejections land in the caller's counter as ``unsigned``, ``bad_signature`` or ``replayed``
(``mavlink_defs.wire.read_datagrams`` files the parser's BAD_DATA under the kind decided here).

The autopilot side follows PX4 main after PR #26894 (merged 2026-03-27, first released in
v1.18; ``src/modules/mavlink/mavlink_sign_control.cpp``): there is no ``MAV_SIGN_CFG``; a key
on the vehicle's storage makes signing active on every link; ``UNSIGNED_ALLOWED`` (HEARTBEAT,
RADIO_STATUS) is accepted unsigned on every link (ADSB_VEHICLE and COLLISION only on a traffic
link, which this project has none of); ``KeyStore`` keeps the key and its timestamp in PX4's
file format (32 key bytes, then the 64-bit timestamp, little-endian; PX4 still reads this
unversioned record). Verifying streams may be shared between links (``enable(streams=…)``) so a
frame accepted on one link cannot be replayed on another, as PX4's global signing streams do.
Glue: reads files, the environment and the wall clock (the signing timestamp is wall time).
"""

from __future__ import annotations

import hashlib
import hmac
import os
import struct
import time
import types
from pathlib import Path

from mavlink_defs.config import ConfigError
from mavlink_defs.timebase import TEN_US_PER_S

__all__ = ["KEY_ENV", "key_from_text", "load_key", "signing_timestamp", "enable", "disable", "SIGN_CFG_DISABLED",
           "SIGN_CFG_OFFBOARD", "SIGN_CFG_ALL", "sign_frame", "KeyStore", "UNSIGNED_ALLOWED", "KEY_FILE"]

KEY_ENV = "MAVLINK_SIGNING_KEY"
SIGN_CFG_DISABLED, SIGN_CFG_OFFBOARD, SIGN_CFG_ALL = 0, 1, 2   # MAV_SIGN_CFG-like: off / offboard link / all links
KEY_FILE = "mavlink/mavlink-signing-key.bin"   # under the state directory (PX4: on the SD card)
_KEY_LEN, _TS = 32, struct.Struct("<Q")


def _unsigned_allowed() -> frozenset[int]:
    from mavlink_defs.mav import mav
    return frozenset((mav.MAVLINK_MSG_ID_HEARTBEAT, mav.MAVLINK_MSG_ID_RADIO_STATUS))


UNSIGNED_ALLOWED = _unsigned_allowed()   # PX4 unsigned_messages[] (mavlink_sign_control.cpp, after #26894)
_EPOCH_2015 = 1420070400.0          # s   2015-01-01T00:00:00Z, the signing timestamp's epoch
_NEW_STREAM_SLACK = 6_000_000       # 10 µs units: a new stream may be up to 60 s behind us (MAVLink spec)


def key_from_text(text: str) -> bytes:
    """32-byte key: 64 hex digits as they are, any other (non-empty) text hashed with SHA-256."""
    t = text.strip()
    if not t:
        raise ValueError("empty signing key")
    if len(t) == 64:
        try:
            return bytes.fromhex(t)
        except ValueError:
            pass
    return hashlib.sha256(t.encode()).digest()


def load_key(path: str | os.PathLike | None = None, env: str = KEY_ENV) -> bytes | None:
    """The key from ``path`` if given, else from the environment variable ``env``; None if neither.

    Raises ``ConfigError`` (one line: file, what, why) for an unreadable or empty key file.
    """
    if path is not None:
        p = Path(path)
        try:
            text = p.read_text()
        except OSError as e:
            raise ConfigError(p, "signing key", "", f"a readable key file ({e.strerror})") from None
        try:
            return key_from_text(text)
        except ValueError:
            raise ConfigError(p, "signing key", "", "64 hex digits or a passphrase, not empty") from None
    text = os.environ.get(env)
    if text is None:
        return None
    try:
        return key_from_text(text)
    except ValueError:
        raise ConfigError(f"${env}", "signing key", "", "64 hex digits or a passphrase, not empty") from None


def signing_timestamp(now_s: float | None = None) -> int:
    """MAVLink signing timestamp: 10 µs units since 2015-01-01 UTC (wall clock when ``now_s`` is None)."""
    t = time.time() if now_s is None else now_s
    return max(0, int((t - _EPOCH_2015) * TEN_US_PER_S))


def _strict_check(self, msgbuf, srcSystem, srcComponent) -> bool:
    """Signature first, then the timestamp (see the module docstring); records why it refused."""
    sg = self.signing
    h = hashlib.sha256()
    h.update(sg.secret_key)
    h.update(msgbuf[:-6])
    if not hmac.compare_digest(h.digest()[:6], bytes(msgbuf[-6:])):
        sg.reject_kind, sg.failed_signed = "bad_signature", True
        return False
    tlow, thigh = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
    ts = tlow + (thigh << 32)
    key = (msgbuf[-13], srcSystem, srcComponent)
    last = sg.stream_timestamps.get(key)
    if (last is not None and ts <= last) or (last is None and ts + _NEW_STREAM_SLACK < sg.timestamp):
        sg.reject_kind, sg.failed_signed = "replayed", True
        return False
    sg.stream_timestamps[key] = ts
    sg.timestamp = max(sg.timestamp, ts)
    return True


def enable(mavobj, key: bytes, *, require: bool = True, link_id: int = 0, now_s: float | None = None,
           unsigned_ok: frozenset[int] = frozenset(), streams: dict | None = None) -> None:
    """Sign everything ``mavobj`` (a pymavlink ``MAVLink``) sends; verify what it parses.

    ``require``: unsigned frames are rejected (counted as ``unsigned``) except the message ids
    in ``unsigned_ok``; otherwise accepted. Wrongly signed and replayed frames are always
    rejected. ``streams``: a replay table shared with other links (default: this link's own).
    """
    if len(key) != 32:
        raise ValueError("a MAVLink signing key is 32 bytes")
    sg = mavobj.signing
    sg.secret_key = bytes(key)
    sg.sign_outgoing = True
    sg.link_id = int(link_id) & 0xFF
    sg.timestamp = signing_timestamp(now_s)
    if streams is not None:
        sg.stream_timestamps = streams
    sg.reject_kind = None
    sg.failed_signed = False
    mavobj.check_signature = types.MethodType(_strict_check, mavobj)

    def allow_unsigned(mav_, msg_id: int) -> bool:
        if sg.failed_signed:
            sg.failed_signed = False
            return False          # a signed frame that failed: not an unsigned one
        if msg_id in unsigned_ok:
            return True
        sg.reject_kind = "unsigned"
        return not require

    sg.allow_unsigned_callback = allow_unsigned


def disable(mavobj) -> None:
    """Stop signing and verifying on ``mavobj`` (every frame accepted, nothing signed)."""
    sg = mavobj.signing
    sg.secret_key = None
    sg.sign_outgoing = False
    sg.allow_unsigned_callback = None
    sg.reject_kind = None
    sg.failed_signed = False


class KeyStore:
    """The provisioned key in ``<state_dir>/KEY_FILE`` (PX4's 40-byte record), or in memory only.

    ``load()`` → (key, timestamp) or None (no file, or the all-zero record that means
    "disabled"); ``store(key, timestamp)`` writes atomically (temporary file, fsync, rename),
    mode 600. A blank key (32 zero bytes, timestamp 0) stores the disabled record.
    """

    def __init__(self, state_dir: str | os.PathLike | None) -> None:
        self.path = None if state_dir is None else Path(state_dir) / KEY_FILE
        self._mem: tuple[bytes, int] | None = None

    def load(self) -> tuple[bytes, int] | None:
        if self.path is None:
            rec = self._mem
        else:
            try:
                data = self.path.read_bytes()
            except FileNotFoundError:
                return None
            except OSError as e:
                raise ConfigError(self.path, "signing key", "", f"a readable key file ({e.strerror})") from None
            if len(data) != _KEY_LEN + _TS.size:
                raise ConfigError(self.path, "signing key", f"{len(data)} bytes", "a 40-byte PX4 key record")
            rec = (data[:_KEY_LEN], _TS.unpack(data[_KEY_LEN:])[0])
        if rec is None or (rec[1] == 0 and not any(rec[0])):
            return None
        return rec

    def store(self, key: bytes, timestamp: int) -> None:
        """Persist ``key`` (32 bytes) and ``timestamp`` [10 µs since 2015]; raises OSError on failure."""
        if len(key) != _KEY_LEN:
            raise ValueError("a MAVLink signing key is 32 bytes")
        self._mem = (bytes(key), int(timestamp))
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        tmp = self.path.with_suffix(".tmp")
        fd = os.open(tmp, os.O_CREAT | os.O_TRUNC | os.O_WRONLY, 0o600)
        try:
            os.write(fd, bytes(key) + _TS.pack(int(timestamp) & (2**64 - 1)))
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, self.path)


def sign_frame(frame: bytes, key: bytes, timestamp: int, link_id: int = 0) -> bytes:
    """An unsigned MAVLink 2 frame re-encoded signed with ``key`` at ``timestamp`` (tests, fuzzing)."""
    b = bytearray(frame)
    if b[0] != 0xFD:
        raise ValueError("not a MAVLink 2 frame")
    b[2] |= 0x01                      # MAVLINK_IFLAG_SIGNED; the CRC covers the header, so recompute it
    from mavlink_defs.mav import mav
    mid = b[7] | (b[8] << 8) | (b[9] << 16)
    n = b[1]
    crcbuf = bytearray(b[1:10 + n])
    crcbuf.append(mav.mavlink_map[mid].crc_extra)
    crc = mav.x25crc(crcbuf).crc
    body = bytes(b[:10 + n]) + struct.pack("<H", crc)
    ts = struct.pack("<Q", timestamp)[:6]
    head = body + bytes((link_id,)) + ts
    sig = hashlib.sha256(bytes(key) + head).digest()[:6]
    return head + sig
