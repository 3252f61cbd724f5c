"""``python -m harness.soak``: a long lockstep flight under mixed hostile traffic, and what survived.

The companion flies through a seeded impairing relay (``mavlink_defs.impair``: loss, jitter)
to a lockstep SITL, while this process attacks the SITL:

- a flood of random datagrams (``--flood`` per s, from a separate process) at its offboard socket;
- oversize 64 KiB datagrams (``--oversize`` per s) at the same socket;
- a PARAM_REQUEST_LIST storm (``--param-storm`` per s) on its GCS link;
- a passive ground station on the GCS link that asks for ODOMETRY at ``--gcs-odometry`` Hz
  and never answers it.

The relay loses datagrams, so the SITL re-sends a state left unanswered for
``LOCKSTEP_RESEND_S`` (``sitl --lockstep-resend``): a lost state or setpoint costs 10 ms, not a
lockstep time-out and a stretch of free-running on late setpoints.

It prints: completed?, the flight's real-time factor (sim s per wall s of the flying phase),
lockstep time-outs (up to the companion's last state) and states re-sent, the max position
error, the SITL's rejected input by kind, replies the storm drew, the relay loop's stalls (this
process is the link: a starved machine shows here), the kernel's drops at the SITL's and the
companion's sockets (a flood overflows the SITL's receive buffer), and both processes' peak RSS. ``--flood-bench`` flies the same short flight twice, clean and flooded,
and prints the two real-time factors side by side. Glue (processes, sockets).

The companion and the SITL die with this process, even a SIGKILLed one (``PR_SET_PDEATHSIG``,
``mavlink_defs.proc``); SIGTERM or SIGINT stops both cleanly and prints what was measured so far,
then ``harness.soak: stopped by SIGTERM`` (exit code 128 + the signal's number).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

from harness.pair import flight_timeouts, start_pair
from mavlink_defs.impair import ImpairSpec, Proxy
from mavlink_defs.mav import mav
from mavlink_defs.proc import Stopped, free_udp_port, stop_on_signals, stop_process
from mavlink_defs.timebase import S_PER_US, US_PER_S

_RESENT = re.compile(r"lockstep: (\d+) unanswered states re-sent")

__all__ = ["Hostile", "flood_bench", "junk_cost_us", "main", "soak"]

OVERSIZE_BYTES = 65_000         # bytes  one oversize datagram (near the UDP maximum)
FLOOD_POOL = 4096               # pre-generated random datagrams the flooder cycles through
FLOOD_MAX_LEN = 280             # bytes  longest random datagram (one maximal MAVLink 2 frame)
GCS_IDS = (255, 190)            # sysid, compid of the hostile ground station (QGC's)
STALL_S = 0.1                   # wall s: a relay loop turn longer than this is a stall (a starved process)
LOCKSTEP_RESEND_S = 0.01        # wall s after which the SITL sends an unanswered state again (the relay loses)


@dataclass(frozen=True)
class Hostile:
    """What to throw at the SITL (rates per wall s; 0 turns a part off)."""
    flood_hz: float = 0.0
    oversize_hz: float = 0.0
    param_storm_hz: float = 0.0
    gcs_odometry_hz: float = 0.0
    impair: ImpairSpec = field(default_factory=ImpairSpec)


def _flood(addr: tuple[str, int], rate: float, seconds: float, seed: int) -> None:
    """Child process: send random datagrams to ``addr`` at ``rate`` per s for ``seconds``, or until
    the parent is gone. SIGTERM ends it at once; Ctrl-C is left to the parent (it stops us)."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)     # forked: not the parent's ``Stopped`` handler
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    rng = np.random.default_rng(seed)
    pool = [bytes(rng.integers(0, 256, size=int(rng.integers(1, FLOOD_MAX_LEN + 1)), dtype=np.uint8))
            for _ in range(FLOOD_POOL)]
    sk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sk.setblocking(False)
    t0 = time.monotonic()
    n = 0
    parent = os.getppid()
    while (now := time.monotonic()) - t0 < seconds and os.getppid() == parent:
        due = int((now - t0) * rate) - n
        for _ in range(min(due, 2000)):
            try:
                sk.sendto(pool[n % FLOOD_POOL], addr)
            except OSError:
                pass
            n += 1
        time.sleep(0.001)


class _Gcs:
    """The hostile ground station on the SITL's GCS link (a socket the SITL sends to)."""

    def __init__(self, hostile: Hostile) -> None:
        self.h = hostile
        self.sk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sk.bind(("127.0.0.1", 0))
        self.sk.setblocking(False)
        self.port = self.sk.getsockname()[1]
        self.sitl: tuple[str, int] | None = None
        self.mav = mav.MAVLink(None, srcSystem=GCS_IDS[0], srcComponent=GCS_IDS[1])
        self.counts = {"odometry": 0, "param_value": 0, "param_requests": 0, "oversize_sent": 0}
        self._t0: float | None = None
        self._asked = False

    def _send(self, msg) -> None:
        if self.sitl is not None:
            self.sk.sendto(msg.pack(self.mav), self.sitl)

    def drain(self) -> None:
        for _ in range(256):
            try:
                data, addr = self.sk.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                continue
            self.sitl = addr
            if len(data) > 9 and data[0] == 0xFD:
                mid = data[7] | (data[8] << 8) | (data[9] << 16)
                if mid == mav.MAVLINK_MSG_ID_ODOMETRY:
                    self.counts["odometry"] += 1
                elif mid == mav.MAVLINK_MSG_ID_PARAM_VALUE:
                    self.counts["param_value"] += 1

    def act(self, now: float, offboard_addr: tuple[str, int] | None) -> None:
        """Send what is due: the ODOMETRY request once, storm requests and oversize datagrams by rate."""
        if self.sitl is None:
            return
        if self._t0 is None:
            self._t0 = now
        if self.h.gcs_odometry_hz > 0 and not self._asked:
            self._asked = True
            self._send(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                        mav.MAVLINK_MSG_ID_ODOMETRY, US_PER_S / self.h.gcs_odometry_hz,
                                                        0, 0, 0, 0, 0))
        el = now - self._t0
        for _ in range(int(el * self.h.param_storm_hz) - self.counts["param_requests"]):
            self._send(mav.MAVLink_param_request_list_message(1, 1))
            self.counts["param_requests"] += 1
        if offboard_addr is not None:
            for _ in range(int(el * self.h.oversize_hz) - self.counts["oversize_sent"]):
                self.sk.sendto(os.urandom(OVERSIZE_BYTES), offboard_addr)
                self.counts["oversize_sent"] += 1

    def close(self) -> None:
        self.sk.close()


class _Stalls:
    """The relay loop's longest turn [s] and how many took longer than ``STALL_S``."""

    def __init__(self) -> None:
        self.max_s = 0.0
        self.n = 0

    def add(self, gap_s: float) -> None:
        self.max_s = max(self.max_s, gap_s)
        self.n += gap_s > STALL_S

    def to_json(self) -> dict:
        return {"max_s": round(self.max_s, 3), f"over_{STALL_S:g}_s": self.n}


def _rss_mb(pid: int) -> float:
    """Peak resident set size [MB] of process ``pid`` (VmHWM), NaN if unreadable."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def _udp_drops(port: int) -> int | None:
    """Datagrams the kernel dropped at the loopback UDP socket bound to ``port`` (receive buffer
    full), from /proc/net/udp; None when not found (not Linux, socket closed)."""
    try:
        with open("/proc/net/udp") as f:
            for line in f.readlines()[1:]:
                cols = line.split()
                if int(cols[1].split(":")[1], 16) == port:
                    return int(cols[-1])
    except (OSError, ValueError, IndexError):
        pass
    return None


def _read_peaks(rss: dict, kdrops: dict, pids: dict, socks: dict) -> None:
    """Update ``rss`` (peak RSS [MB] by process) and ``kdrops`` (kernel drops by socket) in place."""
    for k, pid in pids.items():
        v = _rss_mb(pid)              # VmHWM: already a peak
        if v == v:                    # NaN: it has just exited; keep the last reading
            rss[k] = v
    for k, addr in socks.items():
        d = None if addr is None else _udp_drops(addr[1])
        if d is not None or k not in kdrops:      # a closed socket: keep its last count
            kdrops[k] = d


def _start(scenario: str, sim_s: float, seed: int, relay_port: int, companion_port: int, gcs_port: int, tmp: str):
    """Start the pair (``harness.pair``), the SITL with the soak's GCS link and lockstep re-sends;
    returns (companion, SITL, their stderr files, result JSON path)."""
    jpath = os.path.join(tmp, "result.json")
    errs = (tempfile.TemporaryFile(), tempfile.TemporaryFile())  # noqa: SIM115  closed with the processes
    comp, sitl = start_pair(scenario, sim_s, seed, companion_port=companion_port, relay_port=relay_port,
                            json_path=jpath, errs=errs, gcs=f"udpout:127.0.0.1:{gcs_port}",
                            sitl_args=("--lockstep-resend", f"{LOCKSTEP_RESEND_S:g}"))
    return comp, sitl, errs, jpath


def _sitl_summary(stderr: str, res: dict) -> tuple[dict, int, int]:
    """(rejected input by kind, lockstep time-outs during the flight (``harness.pair.flight_timeouts``),
    states re-sent) from the SITL's stderr and the companion's result ``res``."""
    rej: dict = {}
    resent = 0
    for line in stderr.splitlines():
        if line.startswith("sitl: rejected input "):
            rej = json.loads(line[len("sitl: rejected input "):])
        elif m := _RESENT.search(line):
            resent = int(m.group(1))
    return rej, flight_timeouts(stderr, res), resent


def _stop_all(flooder, comp: subprocess.Popen, sitl: subprocess.Popen, asked: bool) -> None:
    """Stop the flooder, the companion (SIGTERM when we were ``asked`` to stop, so it finishes
    cleanly; SIGKILL when it overran the deadline) and the SITL."""
    if flooder is not None:
        flooder.terminate()
        flooder.join(5.0)
    if asked:
        stop_process(comp, 15.0)
    elif comp.poll() is None:
        comp.kill()
        comp.wait()
    stop_process(sitl, 15.0)


def soak(sim_s: float, hostile: Hostile, *, scenario: str = "paper", seed: int = 1, flood_seed: int = 1,
         timeout_s: float | None = None) -> dict:
    """Fly ``sim_s`` s of FC time under ``hostile``; returns what survived (see ``main``)."""
    cport = free_udp_port()
    proxy = Proxy(("127.0.0.1", 0), ("127.0.0.1", cport), hostile.impair)
    gcs = _Gcs(hostile)
    tmp = tempfile.mkdtemp(prefix="soak-")
    comp, sitl, errs, jpath = _start(scenario, sim_s, seed, proxy.listen_addr[1], cport, gcs.port, tmp)
    flooder = None
    rss = {"sitl": float("nan"), "companion": float("nan")}
    kdrops: dict = {}
    stalls = _Stalls()
    next_rss = 0.0
    deadline = time.monotonic() + (timeout_s if timeout_s is not None else 120.0 + 20.0 * sim_s)
    stopped: Stopped | None = None
    try:
        last = time.monotonic()
        while comp.poll() is None and sitl.poll() is None and time.monotonic() < deadline:
            proxy.step(0.002)
            gcs.drain()
            now = time.monotonic()
            stalls.add(now - last)       # this process is the relay: its stalls are the link's
            last = now
            gcs.act(now, proxy.a_addr)
            if flooder is None and hostile.flood_hz > 0 and proxy.a_addr is not None:
                flooder = multiprocessing.get_context("fork").Process(
                    target=_flood, args=(proxy.a_addr, hostile.flood_hz, 20.0 * sim_s + 120.0, flood_seed),
                    daemon=True)
                flooder.start()
            if now >= next_rss:
                next_rss = now + 1.0
                _read_peaks(rss, kdrops, {"sitl": sitl.pid, "companion": comp.pid},
                            {"sitl_offboard": proxy.a_addr, "companion": ("127.0.0.1", cport)})
    except Stopped as e:         # SIGTERM / SIGINT (``main``): stop both sides, report what we have
        stopped = e
    finally:
        timed_out = stopped is None and comp.poll() is None
        _stop_all(flooder, comp, sitl, stopped is not None)
        proxy.close()
        gcs.close()
    out = [(e.seek(0), e.read().decode(errors="replace"))[1] for e in errs]
    res: dict = {}
    if os.path.exists(jpath):
        with open(jpath) as f:
            res = json.load(f)
    shutil.rmtree(tmp, ignore_errors=True)       # nothing left in the temporary directory
    rej, timeouts, resent = _sitl_summary(out[1], res)
    fly_wall = res.get("fly_wall_s") or res.get("wall_s") or float("nan")
    return {"completed": bool(res.get("completed")), "timed_out": timed_out, "companion_exit": comp.returncode,
            "sitl_exit": sitl.returncode, "sim_s": res.get("fly_sim_s", sim_s),
            "rtf": res.get("fly_sim_s", sim_s) / fly_wall, "lockstep_timeouts": timeouts,
            "lockstep_resends": resent, "sitl_rejected": rej, "gcs": gcs.counts, "proxy": dict(proxy.counts),
            "rss_mb": rss, "kernel_drops": kdrops, "relay_stalls": stalls.to_json(), "reason": res.get("reason", ""), "max_position_error_m": res.get("max_position_error_m"),
            "companion_error": out[0].strip().splitlines()[-1:] if comp.returncode else [],
            "stopped_by": stopped.signum if stopped is not None else None}


def junk_cost_us(n: int = 50_000, seed: int = 1) -> float:
    """CPU time [µs] the SITL's link spends on one random datagram (thread CPU time, so load-independent).

    A real ``sitl.link.endpoint.Endpoint`` on a loopback socket is fed ``n`` random datagrams of
    1 to 280 bytes in batches of 500 and drained; only the draining thread's CPU time counts.
    At a flood of R datagrams/s the SITL loses at most R × this of each CPU second.
    """
    from sitl.link.endpoint import Endpoint
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    ep = Endpoint(f"udpout:127.0.0.1:{rx.getsockname()[1]}", "offboard")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        ep.conn.write(b"\x00")
        _, addr = rx.recvfrom(16)
        rng = np.random.default_rng(seed)
        pool = [bytes(rng.integers(0, 256, size=int(rng.integers(1, FLOOD_MAX_LEN + 1)), dtype=np.uint8))
                for _ in range(500)]
        cpu = 0.0
        for k in range(1, max(1, n // len(pool)) + 1):
            for d in pool:
                tx.sendto(d, addr)
            t0 = time.thread_time()
            for _ in range(10_000):           # bounded: a datagram lost in the kernel ends the batch
                ep.poll()
                if ep.rx_junk >= k * len(pool):
                    break
            cpu += time.thread_time() - t0
        return US_PER_S * cpu / max(1, ep.rx_junk)
    finally:
        ep.close()
        rx.close()
        tx.close()


def _not_stopped(r: dict) -> dict:
    """``r``, unless its soak was stopped by a signal: then ``Stopped`` again (a bench half-flown is no bench)."""
    if r["stopped_by"] is not None:
        raise Stopped(r["stopped_by"])
    return r


def flood_bench(rate: float, sim_s: float = 10.0, seed: int = 1) -> dict:
    """The same flight clean and under a flood of ``rate`` random datagrams/s: both RTFs and their ratio."""
    clean = _not_stopped(soak(sim_s, Hostile(), seed=seed))
    flooded = _not_stopped(soak(sim_s, Hostile(flood_hz=rate), seed=seed))
    cost = junk_cost_us()
    return {"rate": rate, "sim_s": sim_s, "rtf_clean": clean["rtf"], "rtf_flood": flooded["rtf"],
            "ratio": flooded["rtf"] / clean["rtf"], "completed": clean["completed"] and flooded["completed"],
            "completed_each": [clean["completed"], flooded["completed"]],
            "companion_error": clean["companion_error"] + flooded["companion_error"],
            "flood_rejected": flooded["sitl_rejected"], "junk_cost_us": cost,
            "cpu_share_at_rate": cost * S_PER_US * rate}


def _print_soak(r: dict, sim_s: float) -> None:
    print(f"soak: {sim_s:g} s of sim time: completed={r['completed']} (companion exit {r['companion_exit']}, "
          f"SITL exit {r['sitl_exit']}{', timed out' if r['timed_out'] else ''})")
    print(f"  real-time factor {r['rtf']:.2f}; lockstep time-outs {r['lockstep_timeouts']}, "
          f"states re-sent {r['lockstep_resends']}; max position error {r['max_position_error_m']} m")
    print("  SITL rejected: " + " ".join(f"{k}={v}" for k, v in sorted(r["sitl_rejected"].items())))
    print("  GCS: " + " ".join(f"{k}={v}" for k, v in r["gcs"].items()))
    print("  relay: " + " ".join(f"{k}={v}" for k, v in r["proxy"].items()))
    print("  relay (this process) stalls: " + " ".join(f"{k}={v}" for k, v in r["relay_stalls"].items()))
    print("  kernel drops (receive buffer full): " + " ".join(f"{k}={v}" for k, v in r["kernel_drops"].items()))
    print(f"  peak RSS: SITL {r['rss_mb']['sitl']:.0f} MB, companion {r['rss_mb']['companion']:.0f} MB")
    if r["reason"]:
        print(f"  not completed: {r['reason']}")
    if r["companion_error"]:
        print(f"  companion: {r['companion_error'][0]}")
    if r["stopped_by"] is not None:
        print(f"  stopped by {signal.Signals(r['stopped_by']).name}: the companion and the SITL were stopped")


def main(argv: list[str] | None = None) -> int:
    """``python -m harness.soak``. SIGTERM / SIGINT stop the companion and the SITL, print what
    was measured so far and a one-line message; exit code 128 + the signal's number."""
    stop_on_signals()
    try:
        return _main(argv)
    except Stopped as e:
        return _stopped(e)


def _stopped(e: Stopped) -> int:
    print(f"harness.soak: stopped by {e.name}", file=sys.stderr)
    return e.exit_code


def _main(argv: list[str] | None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harness.soak", description=__doc__.split("\n\n")[0])
    ap.add_argument("--sim-s", type=float, default=1800.0, help="flight length [s of FC time]")
    ap.add_argument("--flood", type=float, default=50_000.0, help="random datagrams per s at the SITL")
    ap.add_argument("--oversize", type=float, default=100.0, help="64 KiB datagrams per s at the SITL")
    ap.add_argument("--param-storm", type=float, default=760.0, help="PARAM_REQUEST_LIST per s on the GCS link")
    ap.add_argument("--gcs-odometry", type=float, default=40.0, help="ODOMETRY rate [Hz] the passive GCS asks for")
    ap.add_argument("--loss", type=float, default=0.002, help="relay loss probability per datagram")
    ap.add_argument("--jitter-ms", type=float, default=1.0, help="relay jitter half-width [ms]")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--flood-bench", action="store_true",
                    help="only fly a short flight clean and under --flood; print both real-time factors")
    ap.add_argument("--json", dest="json_path", default=None, metavar="PATH")
    args = ap.parse_args(argv)
    if not (args.sim_s > 0 and np.isfinite(args.sim_s)) or min(args.flood, args.oversize, args.param_storm) < 0:
        print("harness.soak: --sim-s must be a positive number and rates non-negative", file=sys.stderr)
        return 2
    if args.flood_bench:
        r = flood_bench(args.flood, min(args.sim_s, 10.0), args.seed)
        print(f"flood bench ({r['sim_s']:g} s lockstep flight): RTF clean {r['rtf_clean']:.2f}, "
              f"under {r['rate']:.0f} datagrams/s {r['rtf_flood']:.2f}: {100 * r['ratio']:.0f} % kept "
              f"(completed: clean {r['completed_each'][0]}, flooded {r['completed_each'][1]})")
        print(f"  SITL CPU per junk datagram {r['junk_cost_us']:.2f} us: {100 * r['cpu_share_at_rate']:.1f} % "
              f"of one core at {r['rate']:.0f}/s, i.e. at least {100 * (1 - r['cpu_share_at_rate']):.0f} % "
              f"of the sim speed when the flooder has a core of its own")
    else:
        h = Hostile(args.flood, args.oversize, args.param_storm, args.gcs_odometry,
                    ImpairSpec(loss=args.loss, jitter_ms=args.jitter_ms, seed=args.seed))
        r = soak(args.sim_s, h, seed=args.seed)
        _print_soak(r, args.sim_s)
    if args.json_path:
        with open(args.json_path, "w") as f:
            json.dump(r, f, indent=2)
    if r.get("stopped_by") is not None:
        return _stopped(Stopped(r["stopped_by"]))
    return 0 if r["completed"] else 1


if __name__ == "__main__":
    sys.exit(main())
