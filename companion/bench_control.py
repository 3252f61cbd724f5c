"""Controller step-time benchmark (DESIGN §9): ``python -m companion.bench_control``.

Prints each controller's step time (median and p99 over ≥ 5000 steps, both modes) on the paper
scenario's nominal model and a spiral reference, beside the paper's Table 4 (MATLAB, i7-8700):
HGDO-NN-AFSMC 1.85 ms, RFBL 1.10 ms, NFTSMC 2.45 ms, as a ratio. A command, not a test.

Also: the time of the very first step in this process (numba compiles the kernels or loads them
from its cache then), and ``kernel_us``, the compiled step kernel alone (``control.step.cascade_step``,
the one call a step makes, with the arguments of a real step, replayed, dispatch included), i.e.
the step without the Python glue around it.
``--json`` writes it all with ``compiled`` (``mavlink_defs.jit.COMPILED``); run it under
``HGDO_NO_JIT=1`` for the interpreted figures.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from companion.config import load_gains
from companion.control.base import NominalModel
from companion.control.registry import builtin_names, make_controller, names, spec
from companion.trajectories.spiral import Spiral
from companion.types import State
from mavlink_defs import jit
from mavlink_defs.frames import quat_from_euler
from mavlink_defs.timebase import US_PER_MS, US_PER_S
from mavlink_defs.vehicle import load_vehicle

__all__ = ["main", "time_controller", "time_kernels", "paper_ms", "PAPER_TABLE4_MS"]

PAPER_TABLE4_MS = {n: spec(n).paper_step_ms for n in builtin_names()}   # [ms] or None

def paper_ms(name: str) -> float | None:
    """Table 4's step time [ms] of ``name`` (its registry spec); None if the paper has none."""
    return spec(name).paper_step_ms


def _flight(name: str, mode: str, n: int, vehicle: str, gains: str):
    """(controller, [(t, State, Reference)] × n) of a synthetic spiral flight, seeded."""
    veh = load_vehicle(vehicle)
    rate = 500.0 if mode == "actuator" else 100.0
    ctrl = make_controller(name, NominalModel.from_vehicle(veh), load_gains(gains), None, mode, rate, vehicle=veh)
    traj = Spiral()
    rng = np.random.default_rng(0)
    states = []
    for k in range(n):
        t = k / rate
        r = traj.sample(t)
        eu = np.array([0.01 * np.sin(t), 0.01 * np.cos(t), 0.0]) + 1e-3 * rng.standard_normal(3)
        states.append((t, State(t=t, p=r.p + 0.01 * rng.standard_normal(3), v=r.v + 0.01 * rng.standard_normal(3),
                                q=quat_from_euler(eu), omega=0.01 * rng.standard_normal(3), euler=eu), r))
    return ctrl, states


def time_controller(name: str, mode: str, n: int = 5000, vehicle: str = "paper", gains: str = "paper"):
    """(median, p99, first) step time [s] of ``name`` in ``mode`` over ``n`` steps of a synthetic
    flight; ``first`` is the first step (kernel compilation or cache load when it is this process's
    first use)."""
    ctrl, states = _flight(name, mode, n, vehicle, gains)
    ctrl.reset(states[0][1])
    dts = np.empty(n)
    pc = time.perf_counter
    for i, (t, s, r) in enumerate(states):
        t0 = pc()
        ctrl.step(t, s, r)
        dts[i] = pc() - t0
    return float(np.median(dts[1:])), float(np.percentile(dts[1:], 99)), float(dts[0])


def time_kernels(name: str, mode: str, n: int = 3000, vehicle: str = "paper", gains: str = "paper"
                 ) -> dict[str, float]:
    """Median µs per call of each kernel a ``step`` of ``name`` calls (``jit.replay_kernel_calls``:
    the arguments of step 100 replayed); key ``"total"`` sums them."""
    ctrl, states = _flight(name, mode, 101, vehicle, gains)

    def run() -> None:
        ctrl.reset(states[0][1])
        for t, s, r in states:
            ctrl.step(t, s, r)
    # the step's one kernel call is through the instance attribute ``_step_kernel``
    return {k: v * US_PER_S for k, v in jit.replay_kernel_calls(run, [ctrl], time.perf_counter, n).items()}


def measure(n: int, controllers: tuple[str, ...] | None = None, modes=("actuator", "attitude")) -> dict:
    """Every controller × mode: median, p99 and first step [µs], kernels alone [µs], Table 4 [ms]."""
    res: dict = {"compiled": jit.COMPILED, "controllers": {}}
    for name in controllers or names():
        for mode in (m for m in modes if m in spec(name).modes):
            med, p99, first = time_controller(name, mode, n)
            k = time_kernels(name, mode, n)
            res["controllers"].setdefault(name, {})[mode] = {
                "median_us": med * US_PER_S, "p99_us": p99 * US_PER_S, "first_step_s": first, "kernel_us": k["total"],
                "kernels_us": k, "paper_ms": paper_ms(name)}
    res["compile_stats"] = jit.compile_stats()
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m companion.bench_control")
    ap.add_argument("-n", type=int, default=5000)
    ap.add_argument("--mode", choices=("actuator", "attitude"), default=None, help="one mode only")
    ap.add_argument("--json", default=None, metavar="PATH", help="write the figures as JSON")
    a = ap.parse_args(argv)
    res = measure(a.n, modes=(a.mode,) if a.mode else ("actuator", "attitude"))
    print(f"compiled kernels: {res['compiled']}")
    print(f"{'controller':<24} {'mode':<9} {'median µs':>10} {'p99 µs':>8} {'kernels µs':>10} {'first s':>8} "
          f"{'paper ms':>9} {'paper/ours':>10}")
    for name, by_mode in res["controllers"].items():
        for mode, r in by_mode.items():
            pm = r["paper_ms"]
            ratio = f"{pm * US_PER_MS / r['median_us']:9.0f}×" if pm is not None else f"{'—':>10}"
            pms = f"{pm:9.2f}" if pm is not None else f"{'—':>9}"
            print(f"{name:<24} {mode:<9} {r['median_us']:10.1f} {r['p99_us']:8.1f} {r['kernel_us']:10.2f} "
                  f"{r['first_step_s']:8.3f} {pms} {ratio}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
