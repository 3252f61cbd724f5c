"""Fuzz the SITL's and the companion's MAVLink inputs while a flight is in progress.

``python -m harness.fuzz`` (or ``companion fuzz``) starts the SITL and the companion by their
command lines, in lockstep, with a relay (``mavlink_defs.impair.Proxy``, no impairment)
between them, and while the vehicle is in OFFBOARD throws frames at both inputs from the
relay's sockets at ``--rate`` frames/s until ``--frames`` have gone:

- ``random_bytes``   random datagrams, 1–280 bytes
- ``truncated``      a valid frame cut short
- ``bad_crc``        a valid frame with its checksum flipped
- ``wrong_length``   a valid frame whose length byte lies
- ``bad_values``     valid frames from the peer's own ids with NaN, ±Inf, ±3.4e38, −1e6 or −1 in
                     every float field and the extremes of every integer field (setpoints and
                     commands to the SITL; states, ACKs, texts to the companion)
- ``wrong_target``   plausible setpoints and commands (disarm, mode changes) aimed at another system
- ``foreign_source`` any message of the dialect, bad values, from a system that is not the peer
- ``unknown_msgid``  well-formed frames with a message id the dialect does not have

A reference flight (same scenario, seed and relay, nothing injected) runs first: lockstep is
deterministic, so "unchanged accuracy" is checked exactly. The output is the frames sent by
kind and target, the rejections each process counted by kind, and the two flights' errors.
Spoofing the peer's exact ids with *valid* values is what MAVLink signing is for
(``tests/integration/test_security.py``); the fuzzer's valid frames from the peer's ids
always carry values the receiver must refuse.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import struct
import sys
import tempfile
import time
from collections import Counter

import numpy as np

from harness.pair import flight_timeouts, start_pair
from harness.sched import run_queue_wait_s
from mavlink_defs.impair import ImpairSpec, Proxy
from mavlink_defs.mav import mav

__all__ = ["FrameFuzzer", "KINDS", "run_flight", "main"]

KINDS = ("random_bytes", "truncated", "bad_crc", "wrong_length", "bad_values", "wrong_target",
         "foreign_source", "unknown_msgid")
_BAD_FLOATS = (math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, -1e6, -1.0)
_INT_RANGES = {"uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 65535), "int16_t": (-32768, 32767),
               "uint32_t": (0, 2**32 - 1), "int32_t": (-2**31, 2**31 - 1), "uint64_t": (0, 2**64 - 1),
               "int64_t": (-2**63, 2**63 - 1), "uint8_t_mavlink_version": (0, 255)}
_TARGET_FIELDS = ("target_system", "target_component")

# what reaches each side's logic: (message class, ...) sent with the peer's ids and bad values
TO_SITL = (mav.MAVLink_set_attitude_target_message, mav.MAVLink_set_actuator_control_target_message,
           mav.MAVLink_command_long_message, mav.MAVLink_command_int_message, mav.MAVLink_param_set_message,
           mav.MAVLink_param_request_read_message, mav.MAVLink_mission_request_list_message,
           mav.MAVLink_timesync_message, mav.MAVLink_ping_message, mav.MAVLink_heartbeat_message,
           mav.MAVLink_set_position_target_local_ned_message, mav.MAVLink_manual_control_message,
           mav.MAVLink_file_transfer_protocol_message)
TO_COMPANION = (mav.MAVLink_odometry_message, mav.MAVLink_command_ack_message, mav.MAVLink_statustext_message,
                mav.MAVLink_param_value_message, mav.MAVLink_timesync_message, mav.MAVLink_attitude_message,
                mav.MAVLink_sys_status_message, mav.MAVLink_battery_status_message)
_ALL = tuple(mav.mavlink_map[k] for k in sorted(mav.mavlink_map))
_UNKNOWN_IDS = [i for i in range(1, 1 << 16) if i not in mav.mavlink_map]


class FrameFuzzer:
    """Seeded frames of each kind for one receiver (``"sitl"`` or ``"companion"``)."""

    def __init__(self, rng: np.random.Generator, to: str) -> None:
        self.rng = rng
        self.to = to
        if to == "sitl":      # the receiver's ids; the peer's (the controlling companion's) ids
            self.me, self.peer, self.types = (1, 1), (1, mav.MAV_COMP_ID_ONBOARD_COMPUTER), TO_SITL
        else:
            self.me, self.peer, self.types = (1, mav.MAV_COMP_ID_ONBOARD_COMPUTER), (1, 1), TO_COMPANION
        self._packers: dict[tuple[int, int], object] = {}

    def _packer(self, ids):
        p = self._packers.get(ids)
        if p is None:
            p = self._packers[ids] = mav.MAVLink(None, srcSystem=ids[0], srcComponent=ids[1])
        p.seq = int(self.rng.integers(256))
        return p

    def _bad_value(self, ftype: str):
        r = self.rng
        if ftype in ("float", "double"):
            return _BAD_FLOATS[int(r.integers(len(_BAD_FLOATS)))]
        if ftype == "char":
            return None
        lo, hi = _INT_RANGES[ftype]
        return hi if r.random() < 0.5 else lo

    def bad_message(self, cls, target=None):
        """An instance of ``cls`` with a bad value in every field (targets set to ``target``)."""
        arr = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
        vals = []
        for name, ftype in zip(cls.fieldnames, cls.fieldtypes):
            n = arr.get(name, 0)
            if target is not None and name in _TARGET_FIELDS:
                vals.append(target[_TARGET_FIELDS.index(name)])
            elif ftype == "char":
                vals.append(bytes(self.rng.integers(1, 256, size=max(n, 1), dtype=np.uint8)))
            elif n:
                vals.append([self._bad_value(ftype) for _ in range(n)])
            else:
                vals.append(self._bad_value(ftype))
        return cls(*vals)

    def valid_frame(self) -> bytes:
        return self.bad_message(self.types[int(self.rng.integers(len(self.types)))], self.me).pack(
            self._packer(self.peer))

    def _wrong_target_message(self):
        r = self.rng
        other = int(r.integers(2, 255))
        if self.to == "sitl":
            k = int(r.integers(3))
            if k == 0:     # a plausible full-thrust attitude setpoint for someone else
                return mav.MAVLink_set_attitude_target_message(0, other, 1, 0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 1.0)
            if k == 1:     # a plausible actuator setpoint: full roll torque
                return mav.MAVLink_set_actuator_control_target_message(0, 0, other, 1, [1.0, 0.0, 0.0, 1.0, 0, 0, 0, 0])
            cmd, p = ((mav.MAV_CMD_COMPONENT_ARM_DISARM, (0, 21196)) if r.random() < 0.5 else
                      (mav.MAV_CMD_DO_SET_MODE, (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 6)))
            p = tuple(p) + (0.0,) * (7 - len(p))
            return mav.MAVLink_command_long_message(other, 1, cmd, 0, *p)
        # to the companion: an ACK refusing OFFBOARD, addressed to another system
        return mav.MAVLink_command_ack_message(mav.MAV_CMD_DO_SET_MODE, mav.MAV_RESULT_DENIED, 0, 0, other, 0)

    def frame(self, kind: str) -> bytes:
        r = self.rng
        if kind == "random_bytes":
            return bytes(r.integers(0, 256, size=int(r.integers(1, 281)), dtype=np.uint8))
        if kind == "truncated":
            f = self.valid_frame()
            return f[:int(r.integers(1, len(f)))]
        if kind == "bad_crc":
            f = bytearray(self.valid_frame())
            f[-1] ^= int(r.integers(1, 256))
            return bytes(f)
        if kind == "wrong_length":
            f = bytearray(self.valid_frame())
            n = f[1]
            f[1] = (n + int(r.integers(1, 255))) & 0xFF
            return bytes(f)
        if kind == "bad_values":
            return self.valid_frame()
        if kind == "wrong_target":
            return self._wrong_target_message().pack(self._packer(self.peer))
        if kind == "foreign_source":
            ids = (int(r.integers(2, 255)), int(r.integers(0, 256)))
            cls = _ALL[int(r.integers(len(_ALL)))]
            return self.bad_message(cls).pack(self._packer(ids))
        if kind == "unknown_msgid":
            mid = _UNKNOWN_IDS[int(r.integers(len(_UNKNOWN_IDS)))]
            n = int(r.integers(0, 256))
            head = struct.pack("<BBBBBBB", 0xFD, n, 0, 0, int(r.integers(256)), self.peer[0], self.peer[1])
            head += bytes((mid & 0xFF, (mid >> 8) & 0xFF, mid >> 16))
            return head + bytes(r.integers(0, 256, size=n + 2, dtype=np.uint8))
        raise ValueError(kind)


def _offboard_heartbeat(data: bytes) -> bool | None:
    """From a SITL datagram: True/False for a v2 HEARTBEAT of (1, 1) in / not in OFFBOARD, else None."""
    if len(data) < 14 or data[0] != 0xFD or data[7] or data[8] or data[9] or data[5] != 1 or data[6] != 1:
        return None
    custom_mode = int.from_bytes(data[10:14], "little")
    return (custom_mode >> 16) & 0xFF == 6


from mavlink_defs.proc import Stopped, stop_on_signals, stop_process  # noqa: E402
from mavlink_defs.proc import free_udp_port as _free_port  # noqa: E402


class _Injector:
    """The relay's hooks: follows OFFBOARD in the SITL's heartbeats, injects fuzz frames meanwhile."""

    def __init__(self, frames: int, rate: float, fuzz_seed: int) -> None:
        self.frames, self.rate = frames, rate
        self.state = {"offboard": False, "seen_offboard": False, "t0": None, "n": 0}
        self.sent = {"sitl": Counter(), "companion": Counter()}
        self.fz = {"sitl": FrameFuzzer(np.random.default_rng([fuzz_seed, 0]), "sitl"),
                   "companion": FrameFuzzer(np.random.default_rng([fuzz_seed, 1]), "companion")}
        self.krng = np.random.default_rng([fuzz_seed, 2])

    @property
    def busy(self) -> bool:
        """In OFFBOARD with frames still to send (the relay then steps fast)."""
        return self.state["offboard"] and self.state["n"] < self.frames

    def on_a(self, data: bytes) -> None:
        state = self.state
        if len(data) > 12 and data[0] == 0xFD and data[7] == 253 and data[8] == 0 and b"rejected" in data:
            state["reports"] = state.get("reports", 0) + 1    # the SITL's rate-limited STATUSTEXT
        ob = _offboard_heartbeat(data)
        if ob is not None:
            state["offboard"] = ob
            state["seen_offboard"] |= ob

    def inject(self, px: Proxy, now: float) -> None:
        state = self.state
        if not state["offboard"] or state["n"] >= self.frames or px.a_addr is None:
            return
        if state["t0"] is None:
            state["t0"], state["cpu_wait0"] = now, run_queue_wait_s()
        due = min(self.frames, int((now - state["t0"]) * self.rate) + 1) - state["n"]
        for _ in range(min(due, 200)):
            to = "sitl" if state["n"] % 2 == 0 else "companion"
            kind = KINDS[int(self.krng.integers(len(KINDS)))]
            data = self.fz[to].frame(kind)
            (px.send_to_a if to == "sitl" else px.send_to_b)(data)
            self.sent[to][kind] += 1
            state["n"] += 1
        state["t_last"] = now
        if state["n"] >= self.frames:
            state["cpu_wait1"] = run_queue_wait_s()


def _relay_until_done(comp, sitl, proxy: Proxy, inj: _Injector, timeout_s: float, sitl_err) -> None:
    """Step the relay until the companion exits; RuntimeError on a timeout or an early SITL exit."""
    deadline = time.monotonic() + timeout_s
    try:
        while comp.poll() is None:
            if time.monotonic() > deadline:
                raise RuntimeError(f"flight did not finish within {timeout_s:g} s")
            proxy.step(0.0005 if inj.busy else 0.02)
            if sitl.poll() is not None:
                sitl_err.seek(0)
                raise RuntimeError(f"the SITL exited ({sitl.returncode}): {sitl_err.read().decode()[-800:]}")
    finally:
        stop_process(sitl, 15.0)
        if comp.poll() is None:
            comp.kill()
            comp.wait()
        proxy.close()


def run_flight(scenario: str, duration: float, seed: int, *, frames: int = 0, rate: float = 10000.0,
               fuzz_seed: int = 1, timeout_s: float = 900.0) -> dict:
    """One lockstep flight through a relay; with ``frames`` > 0, fuzz both inputs while in OFFBOARD.

    Returns {"companion": result JSON, "sitl_rejected": {...}, "sent": {kind: n} per target,
    "fuzz_wall_s", "fuzz_cpu_wait_s" (of that wall time, s the relay's thread waited for a CPU:
    a loaded machine's share), "flight_ended_first"}; raises RuntimeError if a process failed.
    """
    cport = _free_port()
    proxy = Proxy(("127.0.0.1", 0), ("127.0.0.1", cport), ImpairSpec())
    jpath = os.path.join(tempfile.mkdtemp(prefix="fuzz-"), "result.json")
    comp_err, sitl_err = tempfile.TemporaryFile(), tempfile.TemporaryFile()
    comp, sitl = start_pair(scenario, duration, seed, companion_port=cport, relay_port=proxy.listen_addr[1],
                            json_path=jpath, errs=(comp_err, sitl_err))
    inj = _Injector(frames, rate, fuzz_seed)
    proxy.on_a = inj.on_a
    if frames > 0:
        proxy.inject = inj.inject
    _relay_until_done(comp, sitl, proxy, inj, timeout_s, sitl_err)
    comp_err.seek(0)
    sitl_err.seek(0)
    cerr, serr = comp_err.read().decode(errors="replace"), sitl_err.read().decode(errors="replace")
    if comp.returncode != 0 or not os.path.exists(jpath):
        notes = [ln for ln in serr.splitlines() if "lockstep" in ln or "Failsafe" in ln][-5:]
        raise RuntimeError(f"the companion failed ({comp.returncode}): {cerr.strip()[-400:]}; SITL: {notes}")
    sitl_rej: dict = {}
    for line in serr.splitlines():
        if line.startswith("sitl: rejected input "):
            sitl_rej = json.loads(line[len("sitl: rejected input "):])
    with open(jpath) as f:
        res = json.load(f)
    state = inj.state
    fuzz_wall = (state.get("t_last", 0.0) - state["t0"]) if state["t0"] is not None else 0.0
    w0, w1 = state.get("cpu_wait0"), state.get("cpu_wait1")
    return {"companion": res, "sitl_rejected": sitl_rej, "sitl_exit": sitl.returncode,
            "sent": {k: dict(v) for k, v in inj.sent.items()}, "frames_sent": state["n"],
            "fuzz_wall_s": fuzz_wall, "fuzz_cpu_wait_s": w1 - w0 if w0 is not None and w1 is not None else 0.0,
            "offboard_seen": state["seen_offboard"],
            "offboard_at_end": state["offboard"], "proxy": dict(proxy.counts),
            "reject_reports": state.get("reports", 0),
            "lockstep_timeouts": flight_timeouts(serr, res)}


def accuracy_difference(a: dict, b: dict) -> float:
    """Largest |difference| between two results' per-axis errors (mae, rmse, max, mean)."""
    d = 0.0
    for axis, m in a["metrics"].items():
        for k, v in m.items():
            d = max(d, abs(float(v) - float(b["metrics"][axis][k])))
    return d


def main(argv: list[str] | None = None) -> int:
    """``companion fuzz``. SIGTERM / SIGINT stop both sides (one-line message, exit 128 + signal)."""
    stop_on_signals()
    try:
        return _main(argv)
    except Stopped as e:
        print(f"companion fuzz: stopped by {e.name}", file=sys.stderr)
        return e.exit_code


def _main(argv: list[str] | None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harness.fuzz", description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=1_000_000, help="frames to throw (half at each side)")
    ap.add_argument("--rate", type=float, default=10_000.0, help="frames per second (wall)")
    ap.add_argument("--scenario", default="paper", help="scenario to fly (airborne start: OFFBOARD at once)")
    ap.add_argument("--duration", type=float, default=None, metavar="S",
                    help="flight length in s of FC time (default: long enough for the fuzzing, measured)")
    ap.add_argument("--seed", type=int, default=1, help="flight seed")
    ap.add_argument("--fuzz-seed", type=int, default=1, help="fuzzer seed")
    ap.add_argument("--json", dest="json_path", default=None, metavar="PATH")
    args = ap.parse_args(argv)

    duration = args.duration
    if duration is None:
        # calibrate: the fuzzed flight must outlast frames/rate of wall time (and is slower than a clean one)
        cal = run_flight(args.scenario, 5.0, args.seed)
        fly_wall = cal["companion"].get("fly_wall_s") or cal["companion"]["wall_s"]
        rtf = cal["companion"].get("fly_sim_s", 5.0) / max(fly_wall, 1e-3)
        duration = max(5.0, math.ceil(1.3 * rtf * args.frames / args.rate + 2.0))
        print(f"fuzz: clean lockstep flight runs {rtf:.2f}x real time: flying {duration:g} s", file=sys.stderr)
    ref = run_flight(args.scenario, duration, args.seed)
    fz = run_flight(args.scenario, duration, args.seed, frames=args.frames, rate=args.rate,
                    fuzz_seed=args.fuzz_seed)
    diff = accuracy_difference(ref["companion"], fz["companion"])
    comp_rej = fz["companion"].get("rejected", {})
    out = {"frames_sent": fz["frames_sent"], "frames_requested": args.frames, "fuzz_wall_s": fz["fuzz_wall_s"],
           "fuzz_cpu_wait_s": fz["fuzz_cpu_wait_s"], "rate_achieved": fz["frames_sent"] / max(fz["fuzz_wall_s"], 1e-9), "sent": fz["sent"],
           "sitl_rejected": fz["sitl_rejected"], "companion_rejected": comp_rej,
           "completed": fz["companion"]["completed"], "reference_completed": ref["companion"]["completed"],
           "accuracy_max_difference": diff, "metrics": fz["companion"]["metrics"],
           "reference_metrics": ref["companion"]["metrics"], "sitl_exit": fz["sitl_exit"],
           "lockstep_timeouts": {"reference": ref["lockstep_timeouts"], "fuzzed": fz["lockstep_timeouts"]}}
    print(f"fuzz: {fz['frames_sent']} frames in {fz['fuzz_wall_s']:.1f} s ({out['rate_achieved']:.0f}/s) "
          f"while flying {args.scenario} in OFFBOARD")
    for to in ("sitl", "companion"):
        s = fz["sent"][to]
        print(f"  sent to the {to:9s}: {sum(s.values()):8d}  " + " ".join(f"{k}={s.get(k, 0)}" for k in KINDS))
    print("  SITL rejected     : " + " ".join(f"{k}={v}" for k, v in sorted(fz["sitl_rejected"].items())))
    print("  companion rejected: " + " ".join(f"{k}={v}" for k, v in sorted(comp_rej.items())))
    print(f"  flight completed: {fz['companion']['completed']} (reference: {ref['companion']['completed']}); "
          f"largest error difference from the clean flight: {diff:.3g}; lockstep time-outs "
          f"{fz['lockstep_timeouts']} (reference {ref['lockstep_timeouts']})")
    if args.json_path:
        with open(args.json_path, "w") as f:
            json.dump(out, f, indent=2)
    ok = (fz["frames_sent"] >= args.frames and fz["companion"]["completed"] and diff == 0.0)
    if fz["frames_sent"] < args.frames:
        print(f"fuzz: the flight ended after {fz['frames_sent']} of {args.frames} frames; raise --duration",
              file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
