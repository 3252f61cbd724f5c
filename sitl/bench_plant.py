"""Plant benchmark: ``python -m sitl.bench_plant`` prints the cost of ``SimVehicle.step``.

The delivery vehicle hovers 2 m up for ≥ 10 s of sim time at 1 kHz with the scenario's noise,
wind (steady + Dryden) and disturbances on, held by a small PD loop written here and the FC's allocation (neither timed).
Each ``step`` is timed on its own (``perf_counter_ns``); medians and p99 are quoted per repeat,
then the median over repeats, since these machines are shared. Also printed: ``estimate()`` and
``truth()`` costs, the real-time factor of ``step`` alone and of ``step`` + ``estimate`` (what the
SITL runner calls every tick), and the paper vehicle's step for comparison.

``kernel`` is the compiled kernels alone per tick (``mavlink_defs.jit.replay_kernel_calls``:
``vehicle.vehicle_tick`` — actuators, rigid body, battery in one call — and the sensor kernels,
with the arguments of a real tick, replayed, dispatch included), i.e. the tick without the Python
glue of ``SimVehicle``; ``first`` the very first
step in this process (kernel compilation or cache load). Run under ``HGDO_NO_JIT=1`` for the
interpreted figures; ``--json`` records ``compiled``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from mavlink_defs import jit
from mavlink_defs.scenario import load_scenario
from mavlink_defs.timebase import NS_PER_US, US_PER_S
from sitl.config import sitl_config_from_mapping
from sitl.fc.allocation import allocator_for_vehicle
from mavlink_defs.constants import STANDARD_GRAVITY as GRAVITY
from sitl.vehicle import SimVehicle

__all__ = ["main"]


def _vehicle(name: str, seed: int) -> SimVehicle:
    sc = load_scenario(name)
    data = dict(sc.sitl)
    ini = dict(data.get("initial", {}))
    ini.update(position_enu=[0.0, 0.0, 2.0], euler_enu=[0.0, 0.0, 0.0], armed=True)
    data["initial"] = ini
    return SimVehicle(sc, sitl_config_from_mapping(data), rng=np.random.default_rng(seed))


def _hover_controller(v: SimVehicle):
    """PD attitude + altitude hold on truth, normalised wrench out (plain floats)."""
    lim = v.vehicle.limits
    J = v.vehicle.inertia
    m = v.vehicle.mass
    wn, zeta = 12.0, 0.8
    qd = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))   # level, facing east (NED yaw π/2)

    def ctrl() -> list:
        p, vel, q, w = v.plant.ned_frd()
        # attitude error: q_d⁻¹ ⊗ q (rotation vector ≈ 2 · vector part)
        a0, a1, a2, a3 = qd[0], -qd[1], -qd[2], -qd[3]
        b0, b1, b2, b3 = q
        e0 = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3
        ex = a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2
        ey = a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1
        ez = a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0
        s = 2.0 if e0 >= 0 else -2.0
        tq = [J[i] * (-wn * wn * s * e - 2 * zeta * wn * w[i]) / lim.torque_max[i]
              for i, e in enumerate((ex, ey, ez))]
        thrust = m * (GRAVITY + 4.0 * (p[2] + 2.0) + 3.0 * vel[2])
        return [tq[0], tq[1], tq[2], thrust / lim.thrust_max]

    return ctrl


def _time_steps(v: SimVehicle, n: int) -> tuple[list, list]:
    ctrl = _hover_controller(v)
    alloc = allocator_for_vehicle(v.vehicle)        # the FC's allocation, not timed (as the controller)
    pc = time.perf_counter_ns
    t_step, t_est = [], []
    for _i in range(n):
        u = alloc.allocate(ctrl()).u
        t0 = pc()
        v.step(u, True)
        t1 = pc()
        v.estimate()
        t2 = pc()
        t_step.append(t1 - t0)
        t_est.append(t2 - t1)
    return t_step, t_est


def _time_kernels(name: str, seed: int) -> dict[str, float]:
    """Median µs per call of each kernel one tick of ``name`` calls (the 200th tick, replayed)."""
    import importlib
    mods = [importlib.import_module(m) for m in ("sitl.vehicle", "sitl.plant.rigid_body", "sitl.plant.paper_model",
                                                  "sitl.actuators.motor", "sitl.actuators.chain",
                                                  "sitl.actuators.battery", "sitl.sensors")]
    v = _vehicle(name, seed)
    _time_steps(v, 199)
    ctrl, alloc = _hover_controller(v), allocator_for_vehicle(v.vehicle)
    u = alloc.allocate(ctrl()).u

    def tick() -> None:
        v.step(u, True)
        v.estimate()
    return {k: x * US_PER_S for k, x in jit.replay_kernel_calls(tick, mods, time.perf_counter, 4000).items()}


def _pct(xs: list, p: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(p * len(s)))]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sitl.bench_plant", description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="sim time per repeat [s] (≥ 10)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", default=None, help="write {vehicle: {median_us, p99_us, rtf}} here")
    args = ap.parse_args(argv)
    rows, extra = [], {}
    for name in ("delivery", "paper"):
        t0 = time.perf_counter()
        first = _vehicle(name, args.seed)
        _time_steps(first, 1)
        extra[name] = {"first_step_s": time.perf_counter() - t0, "kernels_us": _time_kernels(name, args.seed)}
        med, p99, emed, mean = [], [], [], []
        for r in range(args.repeats):
            v = _vehicle(name, args.seed + r)
            n = int(round(args.seconds / v.dt))
            ts, te = _time_steps(v, n)
            med.append(statistics.median(ts) / NS_PER_US)
            p99.append(_pct(ts, 0.99) / NS_PER_US)
            emed.append(statistics.median(te) / NS_PER_US)
            mean.append(statistics.fmean(ts) / NS_PER_US)
            alt = -v.plant.ned_frd()[0][2]
        tr = _vehicle(name, args.seed)
        pc = time.perf_counter_ns
        tt = []
        for _ in range(2000):
            t0 = pc()
            tr.truth()
            tt.append(pc() - t0)
        dt_us = v.dt * US_PER_S
        m_step, m_est, m_mean = statistics.median(med), statistics.median(emed), statistics.median(mean)
        rows.append((name, m_step, statistics.median(p99), m_mean, m_est, statistics.median(tt) / NS_PER_US,
                     dt_us / m_mean, dt_us / (m_mean + m_est), alt))
    print(f"SimVehicle.step at 1 kHz, {args.seconds:g} s sim × {args.repeats} repeats "
          f"(hover, noise + wind + disturbances on; medians over repeats); compiled kernels: {jit.COMPILED}")
    print(f"{'vehicle':10s} {'step med':>9s} {'p99':>8s} {'mean':>8s} {'estimate':>9s} {'truth':>8s} "
          f"{'RTF step':>9s} {'RTF +est':>9s} {'alt end':>8s} {'kernels':>8s} {'first':>7s}")
    for name, a, b, c, d, e, f, g, h in rows:
        x = extra[name]
        print(f"{name:10s} {a:7.1f}µs {b:6.1f}µs {c:6.1f}µs {d:7.1f}µs {e:6.1f}µs {f:8.1f}× {g:8.1f}× {h:7.2f}m "
              f"{x['kernels_us']['total']:6.2f}µs {x['first_step_s']:6.3f}s")
    print("goal: delivery step ≤ 25 µs median (issue 11: ≤ 5 µs); SITL needs ≥ 40× real time overall")
    if args.json:
        import json
        with open(args.json, "w") as f:
            doc = {r[0]: {"median_us": r[1], "p99_us": r[2], "mean_us": r[3], "estimate_us": r[4], "rtf": r[6],
                          "kernel_us": extra[r[0]]["kernels_us"]["total"], **extra[r[0]]} for r in rows}
            json.dump({**doc, "compiled": jit.COMPILED}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
