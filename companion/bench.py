"""``companion bench``: the speed figures of DESIGN §9, measured side by side in one run.

- controller step time per controller, median and p99, beside the paper's Table 4, compiled and
  interpreted (``HGDO_NO_JIT=1``), with the kernels' share and the first step (compile or cache load);
- plant step time (delivery model, 1 kHz), measured by the SITL's own benchmark command, likewise;
- lockstep real-time factor of full flights over UDP (paper actuator 500 Hz, delivery
  actuator 500 Hz, delivery attitude 100 Hz), each with recording on and off, compiled and
  interpreted (JSON ``lockstep``);
- the same flights in process (``harness.engine``: both sides in one thread, no sockets), recording
  off and on, run as ``python -m harness.bench_inprocess`` (JSON ``inprocess``, shaped like ``lockstep``);
- MCAP messages per second for flight-like traffic;
- the link floor: pack + UDP round trip + parse between two Python processes, and the ratio
  of our lockstep step time to it.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

from mavlink_defs.timebase import US_PER_MS, US_PER_S

__all__ = ["main", "link_floor_us", "lockstep_rtf", "inprocess_rtf", "rtf_entry", "step_benchmarks"]

_ECHO = r"""
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1], flush=True)
while True:
    data, addr = s.recvfrom(65535)
    if data == b"quit":
        break
    s.sendto(data, addr)
"""


def link_floor_us(n: int = 3000) -> float:
    """Median µs of: pack an ODOMETRY, UDP round trip through an echo process, parse it."""
    import socket
    from mavlink_defs.mav import mav
    echo = subprocess.Popen([sys.executable, "-c", _ECHO], stdout=subprocess.PIPE, text=True)
    try:
        port = int(echo.stdout.readline())
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.settimeout(2.0)
        link = mav.MAVLink(None, srcSystem=1, srcComponent=1)
        parser = mav.MAVLink(None)
        nan = float("nan")
        out = []
        for i in range(n):
            t0 = time.perf_counter()
            buf = mav.MAVLink_odometry_message(i, 1, 1, 0.1, 0.2, 0.3, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0,
                                               [nan] * 21, [nan] * 21, 0, 0, 100).pack(link)
            s.sendto(buf, ("127.0.0.1", port))
            data = s.recv(65535)
            parser.parse_buffer(bytearray(data))
            out.append(time.perf_counter() - t0)
        s.sendto(b"quit", ("127.0.0.1", port))
        return statistics.median(out[100:]) * US_PER_S
    finally:
        echo.wait(timeout=5)


def _env(compiled: bool) -> dict:
    """This process's environment, with the kernels compiled or interpreted (``HGDO_NO_JIT``)."""
    env = dict(os.environ)
    env.pop("HGDO_NO_JIT", None)
    if not compiled:
        env["HGDO_NO_JIT"] = "1"
    return env


def _json_of(cmd: list[str], compiled: bool, timeout: float = 1200.0) -> dict:
    """Run ``cmd --json PATH`` (compiled or interpreted) and load what it wrote."""
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "r.json")
        p = subprocess.run(cmd + ["--json", out], capture_output=True, text=True, timeout=timeout, env=_env(compiled))
        if p.returncode != 0 or not os.path.exists(out):
            raise RuntimeError(f"{' '.join(cmd[2:4])} failed: {p.stderr.strip()[-300:]}")
        with open(out) as f:
            return json.load(f)


def step_benchmarks(n: int = 5000) -> dict:
    """Controller (actuator mode) and plant step figures, each compiled and interpreted, in
    fresh processes (``companion.bench_control``, ``sitl.bench_plant``)."""
    res: dict = {}
    for compiled in (True, False):
        key = "compiled" if compiled else "interpreted"
        res[key] = {
            "control": _json_of([sys.executable, "-m", "companion.bench_control", "-n", str(n), "--mode", "actuator"],
                                compiled),
            "plant": _json_of([sys.executable, "-m", "sitl.bench_plant", "--seconds", "10", "--repeats", "3"],
                              compiled)}
    return res


def lockstep_rtf(scenario: str, mode: str, record: bool, duration: float, compiled: bool = True) -> dict:
    """Fly ``companion fly`` (lockstep, bundled SITL) and return its real-time factor."""
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "r.json")
        cmd = [sys.executable, "-m", "companion", "fly", "--scenario", scenario, "--mode", mode,
               "--duration", str(duration), "--quiet", "--json", out,
               "--log", os.path.join(d, "f.mcap") if record else "none"]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, env=_env(compiled))
        if not os.path.exists(out):
            raise RuntimeError(f"flight failed: {p.stderr.strip()[-300:]}")
        r = json.load(open(out))
    return rtf_entry(scenario, mode, record, compiled, r)


def rtf_entry(scenario: str, mode: str, record: bool, compiled: bool, r: dict) -> dict:
    """One ``lockstep``/``inprocess`` entry from a flight's ``--json`` result ``r``: real-time factor
    (FC s per wall s of the flown trajectory) and wall µs per control step."""
    fly_wall = r.get("fly_wall_s") or r["wall_s"]
    fly_sim = r.get("fly_sim_s") or r["sim_s"]
    return {"scenario": scenario, "mode": mode, "rate_hz": 500.0 if mode == "actuator" else 100.0,
            "record": record, "compiled": compiled, "rtf": fly_sim / fly_wall, "sim_s": fly_sim, "wall_s": fly_wall,
            "step_wall_us": fly_wall / max(1, r["steps"]) * US_PER_S}


def inprocess_rtf(scenario: str, mode: str, duration: float, compiled: bool = True) -> list[dict]:
    """In-process lockstep flights (``harness.engine``), recording off and on: ``python -m
    harness.bench_inprocess`` by its command line (harness imports sitl; companion never does)."""
    return _json_of([sys.executable, "-m", "harness.bench_inprocess", "--scenario", scenario, "--mode", mode,
                     "--duration", str(duration)], compiled, timeout=1800)


def main(argv: list[str] | None = None) -> int:
    import argparse
    ap = argparse.ArgumentParser(prog="companion bench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", dest="json_path", default=None, metavar="PATH")
    ap.add_argument("--duration", type=float, default=10.0, help="s of flight per lockstep measurement")
    ap.add_argument("--flights-only", action="store_true",
                    help="only the link floor and the lockstep and in-process flights (no step, MCAP or codec figures)")
    args = ap.parse_args(argv)
    from mavlink_defs import jit
    res: dict = {"compiled": jit.COMPILED, "controller_step_us": {}}
    if not args.flights_only:
        _steps_and_codec(res)
    floor = link_floor_us()
    res["link_floor_us"] = floor
    print(f"link floor (pack + UDP round trip + parse, two processes): {floor:.1f} us")
    _flights(args.duration, floor, res)
    if args.json_path:
        from mavlink_defs.cliargs import write_json
        write_json(args.json_path, res)
    return 0


def _steps_and_codec(res: dict) -> None:
    """Controller and plant steps, MCAP messages per second and the codec, into ``res``."""
    _report_steps(step_benchmarks(), res)
    from mavlink_defs.recording.bench import bench_recorder
    rb = bench_recorder(duration_s=3.0, repeats=3)
    res["mcap_msgs_per_s"] = rb["msgs_per_s"] if isinstance(rb, dict) and "msgs_per_s" in rb else rb
    print(f"MCAP recording, flight-like traffic: {res['mcap_msgs_per_s']:.0f} messages/s")
    from mavlink_defs.codec_bench import codec_us
    res["codec_us"] = codec_us(n=1000, names=("ODOMETRY", "SET_ACTUATOR_CONTROL_TARGET", "SET_ATTITUDE_TARGET",
                                              "HEARTBEAT"))
    print("codec, pack + parse [µs per message], generated vs pymavlink:")
    for name, c in res["codec_us"].items():
        print(f"  {name:<28} {c['ours']:6.1f} vs {c['pymavlink']:6.1f}  ({c['pymavlink'] / c['ours']:.1f}x)")


COMBOS = (("paper", "actuator"), ("delivery", "actuator"), ("delivery", "attitude"))


def _flights(duration: float, floor: float, res: dict) -> None:
    """``res["lockstep"]`` (over UDP) and ``res["inprocess"]``: each combo, recording off and on,
    compiled and interpreted; printed with the cost of recording."""
    from companion.progress import Progress
    from mavlink_defs import jit
    res["lockstep"], res["inprocess"] = [], []
    engines = (True, False) if jit.COMPILED else (False,)
    bar = Progress(3 * len(COMBOS) * len(engines), "bench", "flights")
    print(f"lockstep flights ({duration:g} s each), over UDP and in process:")
    for compiled in engines:
        for sc, mode in COMBOS:
            pair = [lockstep_rtf(sc, mode, record, duration, compiled) for record in (False, True)]
            bar.advance(2, f"{sc} {mode} over UDP")
            res["lockstep"] += pair
            inproc = inprocess_rtf(sc, mode, duration, compiled)
            bar.advance(1, f"{sc} {mode} in process")
            res["inprocess"] += inproc
            for engine, (off, on) in (("UDP", pair), ("in-process", inproc)):
                for r in (off, on):
                    print(f"  {'compiled   ' if compiled else 'interpreted'} {engine:<10} {sc:<9} {mode:<9} "
                          f"{r['rate_hz']:4.0f} Hz  record {'on ' if r['record'] else 'off'}  {r['rtf']:5.1f}x real "
                          f"time  {r['step_wall_us']:6.0f} us per control step "
                          f"({r['step_wall_us'] / floor:.1f}x the link floor)")
                print(f"  {'':<11} {engine:<10} recording costs {100 * (1.0 - on['rtf'] / off['rtf']):.0f}% of "
                      "lockstep throughput")
    bar.close()


def _report_steps(steps: dict, res: dict) -> None:
    """Print and record the controller and plant step figures of ``step_benchmarks``."""
    from companion.bench_control import paper_ms
    comp, interp = steps["compiled"], steps["interpreted"]
    res["compiled"] = bool(comp["control"]["compiled"])
    print(f"controller step (actuator mode, 500 Hz; compiled kernels: {res['compiled']}), vs the paper's Table 4 "
          "(MATLAB, i7-8700):")
    for name, by_mode in comp["control"]["controllers"].items():
        c, i = by_mode["actuator"], interp["control"]["controllers"][name]["actuator"]
        pm = paper_ms(name)
        res["controller_step_us"][name] = {
            "median": c["median_us"], "p99": c["p99_us"], "kernel": c["kernel_us"], "first_step_s": c["first_step_s"],
            "interpreted_median": i["median_us"], "interpreted_kernel": i["kernel_us"], "paper_ms": pm,
            "paper_over_ours": pm * US_PER_MS / c["median_us"] if pm is not None else None}
        vs = f"paper {pm:.2f} ms ({pm * US_PER_MS / c['median_us']:.0f}x faster)" if pm is not None else "paper —"
        print(f"  {name:<24} median {c['median_us']:6.1f} us (kernels {c['kernel_us']:5.2f})  p99 {c['p99_us']:6.1f} us"
              f"  interpreted {i['median_us']:6.1f} us   {vs}")
    pc, pi = comp["plant"]["delivery"], interp["plant"]["delivery"]
    res["plant_step_us"] = {"median": pc["median_us"], "p99": pc["p99_us"], "kernel": pc["kernel_us"],
                            "first_step_s": pc["first_step_s"], "interpreted_median": pi["median_us"],
                            "interpreted_kernel": pi["kernel_us"]}
    res["compile_s"] = {"controller_first_step": comp["control"]["controllers"]["hgdo-nn-afsmc"]["actuator"]
                        ["first_step_s"], "plant_first_step": pc["first_step_s"]}
    print(f"plant step (delivery, 1 kHz): median {pc['median_us']:.1f} us (kernels {pc['kernel_us']:.2f}), "
          f"p99 {pc['p99_us']:.1f} us, interpreted {pi['median_us']:.1f} us")
    print(f"first step (kernel compile or cache load): controller {res['compile_s']['controller_first_step']:.3f} s, "
          f"plant {res['compile_s']['plant_first_step']:.3f} s")


if __name__ == "__main__":
    sys.exit(main())
