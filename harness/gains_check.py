"""Gain sets side by side on held-out seeds: did a retune help on flights it was not tuned on?

    python -m harness.gains_check --scenario px4_sih --mode attitude --gains delivery,px4_sih --seeds 2-9

Each gain set flies the scenario (full length, ``harness.flights.fly_truth``: the in-process
engine) on every seed; prints per seed and per gain set the spiral's 3-D position RMSE [m] on the
true state and against the FC's estimate (what the companion sees), then the medians and on how
many seeds each set was best. The tuner flies the scenario's own seed (``run.seed``), so seeds
other than that one are held out.
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

__all__ = ["fly_seed", "main", "parse_seeds"]


def parse_seeds(text: str) -> list[int]:
    """``"2-9"`` or ``"2,5,7"`` (or both, comma-separated) → seeds; ``ValueError`` names the bad part."""
    out: list[int] = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        lo, _, hi = part.partition("-")
        if not lo.isdigit() or (hi and not hi.isdigit()) or (hi and int(hi) < int(lo)):
            raise ValueError(f"--seeds: {part!r} is not N or N-M (0 <= N <= M)")
        out += list(range(int(lo), int(hi or lo) + 1))
    if not out:
        raise ValueError("--seeds: no seed given")
    return out


def fly_seed(job: tuple) -> dict:
    """One flight ``(scenario, controller, mode, gains, seed)`` → {gains, seed, truth_m, estimate_m, completed}."""
    from harness.flights import fly_truth, rmse_3d
    scenario, controller, mode, gains, seed = job
    r = fly_truth(scenario, controller, mode, seed=seed, gains=gains)
    est = r["estimate"]
    return {"gains": gains, "seed": seed, "truth_m": r["rmse_3d"], "completed": r["completed"],
            "estimate_m": rmse_3d(est) if est else math.nan}


def _table(rows: list[dict], sets: list[str], seeds: list[int]) -> list[str]:
    by = {(r["gains"], r["seed"]): r for r in rows}
    head = f"{'seed':>6}  " + "  ".join(f"{g[-22:]:>24}" for g in sets) + "   (3-D RMSE truth / estimate, m)"
    lines = [head]
    for s in seeds:
        lines.append(f"{s:>6}  " + "  ".join(f"{by[g, s]['truth_m']:11.4f} / {by[g, s]['estimate_m']:.4f}"
                                            for g in sets))
    med = {g: (np.median([by[g, s]["truth_m"] for s in seeds]), np.median([by[g, s]["estimate_m"] for s in seeds]))
           for g in sets}
    lines.append(f"{'median':>6}  " + "  ".join(f"{med[g][0]:11.4f} / {med[g][1]:.4f}" for g in sets))
    for key, what in (("truth_m", "truth"), ("estimate_m", "estimate")):
        best = [min(sets, key=lambda g, s=s: by[g, s][key]) for s in seeds]
        lines.append(f"best on {what}: " + ", ".join(f"{g} {best.count(g)}/{len(seeds)}" for g in sets))
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harness.gains_check", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="px4_sih")
    ap.add_argument("--controller", default="hgdo-nn-afsmc")
    ap.add_argument("--mode", choices=("actuator", "attitude"), default="attitude")
    ap.add_argument("--gains", required=True, help="comma-separated gains names or paths (two or more)")
    ap.add_argument("--seeds", default="2-9", help="N-M and/or N,M,... (default: %(default)s)")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    sets = [g.strip() for g in a.gains.split(",") if g.strip()]
    try:
        seeds = parse_seeds(a.seeds)
        from companion.config import load_gains
        [load_gains(g) for g in sets]           # a bad name or file fails here, before any flight
    except (ValueError, OSError) as e:
        print(f"harness.gains_check: {e}", file=sys.stderr)
        return 2
    jobs = [(a.scenario, a.controller, a.mode, g, s) for s in seeds for g in sets]
    with ProcessPoolExecutor(max_workers=max(1, a.jobs)) as ex:
        rows = list(ex.map(fly_seed, jobs))
    print(f"{a.scenario} / {a.controller} / {a.mode}, seeds {seeds[0]}..{seeds[-1]} ({len(seeds)}):")
    print("\n".join(_table(rows, sets, seeds)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
