"""MAVLink 2 signing without processes: what ``mavlink_defs.signing.enable`` accepts and refuses."""

from __future__ import annotations

from mavlink_defs import signing
from mavlink_defs.mav import mav

KEY = signing.key_from_text("unit test passphrase")


def _receiver(require: bool = True):
    rx = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    rx.robust_parsing = True
    signing.enable(rx, KEY, require=require)
    return rx


def _frame(key: bytes | None, seq_cmd: int = mav.MAV_CMD_REQUEST_MESSAGE) -> bytes:
    tx = mav.MAVLink(None, srcSystem=1, srcComponent=mav.MAV_COMP_ID_ONBOARD_COMPUTER)
    if key is not None:
        signing.enable(tx, key, require=False)
    return mav.MAVLink_command_long_message(1, 1, seq_cmd, 0, 148, 0, 0, 0, 0, 0, 0).pack(tx)


def _parsed(rx, frame: bytes) -> list:
    return [m for m in (rx.parse_buffer(bytearray(frame)) or []) if m.get_type() != "BAD_DATA"]


def test_right_key_accepted_wrong_key_and_tampered_signature_refused():
    rx = _receiver()
    assert [m.get_type() for m in _parsed(rx, _frame(KEY))] == ["COMMAND_LONG"]
    assert not _parsed(rx, _frame(signing.key_from_text("not the key")))
    assert rx.signing.reject_kind == "bad_signature"
    good = bytearray(_frame(KEY))
    good[-1] ^= 0x01                                     # one bit of the signature
    assert not _parsed(rx, bytes(good))
    assert rx.signing.reject_kind == "bad_signature"


def test_unsigned_refused_when_required_and_replay_refused():
    rx = _receiver(require=True)
    assert not _parsed(rx, _frame(None))
    assert rx.signing.reject_kind == "unsigned"
    f = _frame(KEY)
    assert len(_parsed(rx, f)) == 1
    assert not _parsed(rx, f)                            # the same signed frame again: a replay
    assert rx.signing.reject_kind == "replayed"
    assert len(_parsed(_receiver(require=False), _frame(None))) == 1
