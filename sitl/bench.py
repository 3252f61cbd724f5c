"""``python -m sitl.bench``: the SITL's speed, printed (issue 2 "Speed").

1. The delivery plant's cost per 1 kHz step (``sitl.bench_plant``).
2. Lockstep throughput of the whole SITL process against a minimal echo client that answers
   every ODOMETRY (requested at 500 Hz) with a zero SET_ACTUATOR_CONTROL_TARGET stamped with
   the state's time: sim seconds per wall second, and the wall µs per answered state.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

from mavlink_defs.mav import connect, mav
from mavlink_defs.proc import stop_process
from mavlink_defs.timebase import US_PER_S, s_from_us

__all__ = ["lockstep_echo", "main"]


def lockstep_echo(scenario: str = "delivery", sim_s: float = 10.0, rate_hz: float = 500.0,
                  quiet: tuple[int, ...] = ()) -> dict:
    """Run ``sitl --lockstep`` against an echo client for ``sim_s`` of sim time; return figures."""
    cli = connect("udpin:127.0.0.1:0", source_system=1, source_component=mav.MAV_COMP_ID_ONBOARD_COMPUTER)
    port = cli.port.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "sitl", "--scenario", scenario, "--lockstep",
                             "--link", f"udpout:127.0.0.1:{port}", "--gcs", "none",
                             "--duration", str(sim_s + 1.0)],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    parser = cli.mav
    try:
        deadline = time.monotonic() + 15
        while True:
            m = cli.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
            if m is not None:
                break
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError("SITL did not start")
        parser.command_long_send(1, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                 mav.MAVLINK_MSG_ID_ODOMETRY, US_PER_S / rate_hz, 0, 0, 0, 0, 0)
        for mid in quiet:
            parser.command_long_send(1, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0, mid, -1, 0, 0, 0, 0, 0)
        zeros = [0.0] * 8
        n = 0
        t_first = None
        w_first = None
        last_t = 0
        while last_t < sim_s * US_PER_S:
            if not cli.select(2.0):
                raise RuntimeError("SITL stopped answering")
            data = cli.recv()
            if not data:
                continue
            for m in parser.parse_buffer(data) or []:
                if m.get_msgId() == mav.MAVLINK_MSG_ID_ODOMETRY:
                    parser.set_actuator_control_target_send(m.time_usec, 0, 1, 1, zeros)
                    last_t = m.time_usec
                    if t_first is None and last_t > 0:
                        t_first, w_first = last_t, time.perf_counter()
                    n += 1
        wall = time.perf_counter() - w_first
        sim = s_from_us(last_t - t_first)
        return {"scenario": scenario, "rate_hz": rate_hz, "sim_s": sim, "wall_s": wall,
                "rtf": sim / wall, "us_per_state": wall / max(1, n - 1) * US_PER_S}
    finally:
        stop_process(proc)
        cli.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sitl.bench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sim-s", type=float, default=10.0, help="sim seconds per measurement")
    ap.add_argument("--json", default=None, help="write the figures as JSON")
    args = ap.parse_args(argv)
    out = {}
    from sitl import bench_plant
    bench_plant.main(["--seconds", str(max(10.0, args.sim_s)), "--repeats", "3"])
    for sc, rate in (("delivery", 500.0), ("paper", 500.0), ("delivery", 100.0)):
        r = lockstep_echo(sc, args.sim_s, rate)
        out.setdefault("lockstep_echo", []).append(r)
        print(f"lockstep vs echo client, {sc} @ {rate:.0f} Hz: {r['rtf']:.1f}x real time, "
              f"{r['us_per_state']:.0f} us per answered state")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
