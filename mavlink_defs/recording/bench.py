"""Micro-benchmark of the recorder on flight-like traffic (a command that prints numbers).

Run: ``python -m mavlink_defs.recording.bench``. No timed assertions anywhere; quote medians.

``caller_us_per_msg`` (time inside the recorder's methods on the caller's thread, the critical
path) against ``us_per_msg`` (everything, ``close`` included; equal now that the recorder writes
inline), and :func:`bench_step_cost`: the caller's recording time per 500 Hz control step when,
as in lockstep, it then waits on a socket. (A writer thread was tried and measured slower in
real lockstep flights on 2 cores: paper actuator with recording 2.6-3.0x real time against 4.3x
inline, the GIL and four busy threads between two processes.)
"""

from __future__ import annotations

import os
import select
import socket
import statistics
import tempfile
import time

import numpy as np

from mavlink_defs.recording.jsonify import dumps_message, jsonify
from mavlink_defs.recording.recorder import Recorder
from mavlink_defs.recording.synthetic import flight_like_frames, link, random_message
from mavlink_defs.timebase import MS_PER_S, NS_PER_MS, NS_PER_S, NS_PER_US, US_PER_S, s_from_us
from mavlink_defs.mav import mav

__all__ = ["bench_recorder", "bench_step_cost", "main"]

_CTRL_SCHEMA = {"type": "object"}


def _controller_state(rng: np.random.Generator) -> dict:
    # shape of a companion controller-internals record: ~40 numbers, a few NaN
    return {"e": rng.normal(size=6).tolist(), "s": rng.normal(size=6).tolist(),
            "beta_hat": rng.normal(size=6).tolist(), "d_hat": rng.normal(size=6).tolist(),
            "wrench_raw": rng.normal(size=4).tolist(), "wrench_sat": rng.normal(size=4).tolist(),
            "t": float(rng.random()), "saturated": bool(rng.random() < 0.1)}


def bench_recorder(duration_s: float = 5.0, repeats: int = 5, seed: int = 0,
                   verbose: bool = True) -> dict:
    """Time the recorder on a flight-like mix; print and return the numbers.

    The mix per simulated second: the ~850 msgs/s SITL telemetry of
    :func:`~mavlink_defs.recording.synthetic.flight_like_frames`, each recorded raw (tx) and
    decoded; the companion's 250 Hz SET_ATTITUDE_TARGET recorded raw (rx) and decoded;
    250 Hz controller internals (JSON) and a 50 Hz ``/tf``. Traffic is generated before the
    clock starts; only recorder calls are timed (including ``close``).

    Returns
    -------
    dict
        ``messages``, ``median_s``, ``msgs_per_s`` (median run), ``us_per_msg``, ``caller_us_per_msg``,
        ``bytes`` (file size), ``bytes_per_msg``, ``jsonify_us``, ``dumps_us``.
    """
    rng = np.random.default_rng(seed)
    telem, ops = _flight_ops(rng, duration_s)
    n_msgs = sum(2 if k in (0, 1) else 1 for _, k, _ in ops)

    times, caller, size = [], [], 0
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "bench.mcap")
        for _ in range(repeats):
            t0 = time.perf_counter()
            r = Recorder(path)
            _replay(r, ops)
            caller.append(time.perf_counter() - t0)
            r.close()
            times.append(time.perf_counter() - t0)
            size = os.path.getsize(path)

    # jsonify / dumps per message on decoded telemetry
    packer = link()
    sample = [packer.decode(bytearray(f)) for _, _, f in telem[:2000]]
    sample += [random_message(type(m), rng) for m in sample[:200]]
    t0 = time.perf_counter()
    for m in sample:
        jsonify(m)
    t1 = time.perf_counter()
    for m in sample:
        dumps_message(m)
    t2 = time.perf_counter()

    med = statistics.median(times)
    cmed = statistics.median(caller)
    out = {"messages": n_msgs, "median_s": med, "msgs_per_s": n_msgs / med,
           "us_per_msg": med / n_msgs * US_PER_S, "caller_us_per_msg": cmed / n_msgs * US_PER_S,
           "bytes": size, "bytes_per_msg": size / n_msgs,
           "jsonify_us": (t1 - t0) / len(sample) * US_PER_S, "dumps_us": (t2 - t1) / len(sample) * US_PER_S,
           "runs_s": times}
    if verbose:
        print(f"recorder: {n_msgs} msgs ({duration_s:.0f} s of flight-like traffic), "
              f"median {med * MS_PER_S:.1f} ms over {repeats} runs → {out['msgs_per_s']:.0f} msgs/s, "
              f"{out['us_per_msg']:.2f} µs/msg in all, {out['caller_us_per_msg']:.2f} µs/msg on the "
              f"caller's thread, {out['bytes_per_msg']:.1f} B/msg on disk")
        print(f"jsonify {out['jsonify_us']:.2f} µs/msg, jsonify+dumps {out['dumps_us']:.2f} µs/msg")
    return out


def _flight_ops(rng: np.random.Generator, duration_s: float) -> tuple[list, list]:
    """(telemetry, ops): the flight-like mix as time-sorted (t_ns, kind, payload) records."""
    telem = list(flight_like_frames(rng, duration_s))
    p = link(255, 190)
    cmds = []
    for k in range(int(duration_s * 250)):
        t = k * 4 * NS_PER_MS
        m = mav.MAVLink_set_attitude_target_message(k * 4, 1, 1, 0, [1.0, 0.0, 0.0, 0.0],
                                                    0.0, 0.0, 0.0, 0.5)
        cmds.append((t, m, bytes(m.pack(p))))
    ctrl = [(k * 4 * NS_PER_MS, _controller_state(rng)) for k in range(int(duration_s * 250))]
    ops = []  # (time, kind, payload)
    ops += [(t, 0, (m, f)) for t, m, f in telem]
    ops += [(t + NS_PER_US, 1, (m, f)) for t, m, f in cmds]
    ops += [(t + 2 * NS_PER_US, 2, d) for t, d in ctrl]
    ops += [(k * 20 * NS_PER_MS, 3, None) for k in range(int(duration_s * 50))]
    ops.sort(key=lambda o: o[0])
    return telem, ops


def _replay(r: Recorder, ops: list) -> None:
    raw, dec, js, tf = r.raw, r.decoded, r.json, r.frame_transform
    for t, kind, payload in ops:
        if kind == 0:
            raw("sitl.tx", t, payload[1])
            dec("sitl.tx", payload[0], t)
        elif kind == 1:
            raw("sitl.rx", t, payload[1])
            dec("sitl.rx", payload[0], t)
        elif kind == 2:
            js("/companion/controller", "hgdo.ControllerState", _CTRL_SCHEMA, payload, t)
        else:
            tf(t, "world", "base_link", (1.0, 2.0, -3.0), (1.0, 0.0, 0.0, 0.0))


def bench_step_cost(duration_s: float = 5.0, step_hz: float = 500.0, wait_us: float = 400.0,
                    seed: int = 0, verbose: bool = True, recorder_factory=Recorder) -> dict:
    """Caller-thread recording time per control step [µs] when each step then blocks on a socket.

    The flight-like mix of :func:`bench_recorder` cut into ``step_hz`` steps; after a step's
    recorder calls the caller waits ``wait_us`` in ``select`` (as a lockstep process waits for
    its peer), which is when the writer thread can work. Returns ``caller_us_per_step``
    (median over steps), ``caller_us_per_step_mean``, ``steps`` and ``close_s`` (drain + finish).
    ``recorder_factory(path)`` makes the recorder (another implementation, to compare).
    """
    rng = np.random.default_rng(seed)
    _, ops = _flight_ops(rng, duration_s)
    step_ns = int(NS_PER_S / step_hz)
    steps: list[list] = [[] for _ in range(int(duration_s * step_hz) + 1)]
    for op in ops:
        steps[min(op[0] // step_ns, len(steps) - 1)].append(op)
    a, b = socket.socketpair()
    per_step = []
    with tempfile.TemporaryDirectory() as d:
        r = recorder_factory(os.path.join(d, "steps.mcap"))
        for chunk in steps:
            t0 = time.perf_counter()
            _replay(r, chunk)
            per_step.append(time.perf_counter() - t0)
            select.select([a], [], [], s_from_us(wait_us))
        t0 = time.perf_counter()
        r.close()
        close_s = time.perf_counter() - t0
    a.close()
    b.close()
    out = {"steps": len(steps), "caller_us_per_step": statistics.median(per_step) * US_PER_S,
           "caller_us_per_step_mean": statistics.fmean(per_step) * US_PER_S, "close_s": close_s}
    if verbose:
        print(f"recording per {step_hz:.0f} Hz step (then {wait_us:.0f} µs blocked on a socket): "
              f"median {out['caller_us_per_step']:.1f} µs, mean {out['caller_us_per_step_mean']:.1f} µs "
              f"on the caller's thread; close {close_s * MS_PER_S:.0f} ms")
    return out


def main() -> None:
    """Entry point: print the benchmark."""
    bench_recorder()
    bench_step_cost()


if __name__ == "__main__":
    main()
