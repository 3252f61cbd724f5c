"""Repeatable gain tuning for the delivery scenario (DESIGN §4): one procedure, same budget and cost.

Procedure (per controller, identical for all three):
  * parameters: a fixed list of gains per controller (``TUNED``), searched in log space from a
    fixed start point (``START``, hand-picked stable gains, in this file — not the output file);
  * search: seeded coordinate search — each evaluation perturbs one randomly chosen log-gain by
    ±σ (σ0 = 0.5, ×0.7 after 2·d consecutive rejections, ×1.2 on acceptance, capped at 1.0),
    keeping the change if the cost drops by > 0.1 %; the start point is evaluation 1 of the budget;
  * cost of a gain set = mean over both modes (actuator 500 Hz, attitude 100 Hz through the FC) of
        spiral-phase 3-D position RMSE of the true state [m]
      + 0.02 · mean ‖τ/τ_max‖² over the spiral (effort / chattering penalty; 0 in attitude mode)
      + 2 if the mission did not complete (landing > 0.5 m from the pad)
      + 10 + 5·(1 − t_crash/t_end) if it crashed (position error > 5 m or tilt > 80°).
``python -m harness.tune --scenario delivery [--budget N] [--seed S] [--jobs J]`` writes
``companion/data/gains/delivery.toml`` with a header giving command, seed, budget and cost.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from companion.config import GAINS_CLASS, GAINS_DIR
from mavlink_defs.scenario import load_scenario

__all__ = ["TUNED", "START", "cost_of", "tune_controller", "write_gains", "main"]

TUNED = {
    "hgdo-nn-afsmc": ("k1", "v1", "k2", "v2", "eps1"),
    "rfbl": ("kp_pos", "kd_pos", "krob_z", "kp_att", "kd_att"),
    "nftsmc": ("beta_pos", "klin_pos", "kreach_pos", "kreach_z", "klin_att"),
}

_COMMON = dict(filter_wn=20.0, filter_zeta=0.9, tilt_max=0.6, thrust_max_frac=0.85)
START = {
    "hgdo-nn-afsmc": dict(eps1=0.3, eps2=0.05, k1=5.0, k2=0.3, g1=0.2, g2=0.2, mu1=0.7, mu2=0.7,
                          n_neurons=40, width=4.0, centre=0.0, spread=10.0, beta_hat0=0.0, v1=0.8, v2=6.0,
                          lam=0.7, frac_wh=100.0, frac_wlp=10.0, **_COMMON),
    "rfbl": dict(kp_pos=2.0, kd_pos=2.5, krob_pos=0.5, krob_z=3.0, phi_pos=0.2, kp_att=100.0, kd_att=15.0,
                 krob_att=2.0, phi_att=0.5, **_COMMON),
    "nftsmc": dict(alpha_pos=1.0, beta_pos=0.5, gamma_pos=2.0, pq_pos=1.5, kreach_pos=0.5, kreach_z=3.0, klin_pos=0.5,
                   phi_pos=0.1, alpha_att=1.0, beta_att=10.0, gamma_att=2.0, pq_att=1.5, kreach_att=10.0,
                   klin_att=10.0, phi_att=0.05, **_COMMON),
}
# reasons for the fixed (untuned) values, written into the gains file
_NOTES = {
    "eps2": "s      rotational HGDO time constant (gyro noise 0.003 rad/s → d̂2 noise ≈ 0.2 rad/s²)",
    "frac_wlp": "rad/s  low-pass on D^(λ−1) e: bounds D^λ's noise gain (1.5 cm position noise)",
    "filter_wn": "rad/s  command filter, below the 30 ms motor lag's corner",
    "thrust_max_frac": "       15 % collective headroom so the mixer keeps yaw authority",
    "tilt_max": "rad    cascade tilt limit (34°)",
}


def cost_of(scenario: str, name: str, gains_dict: dict, modes=("actuator", "attitude"), seed=None) -> dict:
    """Cost (module doc) of one gain set; returns {"cost", per-mode details}."""
    from harness.inprocess import fly_inprocess
    fam = "hgdo-nn-afsmc" if name.startswith("hgdo") else name
    g = GAINS_CLASS[fam](**gains_dict)
    out = {"modes": {}}
    total = 0.0
    scn = load_scenario(scenario)
    tq = np.asarray(scn.vehicle.limits.torque_max)
    for mode in modes:
        try:
            r = fly_inprocess(scn, name, mode, seed=seed, plant="sitl", gains=g)
        except Exception as e:  # a gain set that breaks the loop numerically is a crash
            out["modes"][mode] = {"error": repr(e)}
            total += 15.0
            continue
        if r.crashed or r.metrics is None:
            t_crash = float(r.t[-1]) if r.t.size else 0.0
            c = 10.0 + 5.0 * (1.0 - t_crash / max(r.extras.get("t_end", 1.0), 1.0))
            out["modes"][mode] = {"crashed": r.reason, "cost": c}
            total += c
            continue
        sp = np.array([p == "spiral" for p in r.phase])
        rmse = r.spiral_rmse()
        eff = float(np.mean(np.sum((r.u[sp, 1:4] / tq) ** 2, axis=1))) if mode == "actuator" else 0.0
        c = rmse + 0.02 * eff + (0.0 if r.completed else 2.0)
        out["modes"][mode] = {"rmse": rmse, "effort": eff, "completed": r.completed, "cost": c}
        total += c
    out["cost"] = total / len(modes)
    return out


def tune_controller(scenario: str, name: str, budget: int, seed: int, log=print) -> tuple[dict, dict]:
    """Seeded coordinate search (module doc); returns (best gains dict, best cost record)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[list(TUNED).index(name)])
    keys = TUNED[name]
    x = dict(START[name])
    cache: dict[tuple, dict] = {}       # evaluations are deterministic: a repeated proposal is not re-flown

    def evaluate(g):
        key = tuple(round(g[k], 12) for k in keys)
        if key not in cache:
            cache[key] = cost_of(scenario, name, g)
        return cache[key]

    best = evaluate(x)
    log(f"[{name}] eval 1/{budget}: cost {best['cost']:.4f} (start)")
    sigma, fails, d = 0.5, 0, len(keys)
    for i in range(2, budget + 1):
        j = int(rng.integers(d))
        step = sigma * (1.0 if rng.random() < 0.5 else -1.0)
        cand = dict(x)
        cand[keys[j]] = float(x[keys[j]] * math.exp(step))
        rec = evaluate(cand)
        ok = rec["cost"] < best["cost"] * (1.0 - 1e-3)      # 0.1 % improvement: no drift on plateaus
        log(f"[{name}] eval {i}/{budget}: {keys[j]} {x[keys[j]]:.4g}→{cand[keys[j]]:.4g} cost "
            f"{rec['cost']:.4f} {'accept' if ok else 'reject'} (best {min(best['cost'], rec['cost']):.4f})")
        if ok:
            x, best, fails = cand, rec, 0
            sigma = min(1.0, sigma * 1.2)
        else:
            fails += 1
            if fails >= 2 * d:
                sigma, fails = sigma * 0.7, 0
    return x, best


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(round(v, 6))
    return repr(v)


def write_gains(path: Path, results: dict, header: list[str]) -> None:
    """Write the gains file: header comments, then one table per controller with its cost."""
    lines = [f"# {h}" for h in header]
    for name, (g, rec) in results.items():
        lines.append("")
        modes = ", ".join(f"{m}: " + (f"rmse {v['rmse']:.4f} m" if "rmse" in v else str(v.get("crashed", v)))
                          for m, v in rec["modes"].items())
        lines.append(f"# {name}: cost {rec['cost']:.4f} ({modes})")
        lines.append(f"[{name}]")
        for k, v in g.items():
            note = "tuned" if k in TUNED[name] else _NOTES.get(k, "fixed start value (harness/tune.py START)")
            lines.append(f"{k} = {_fmt(v)}    # {note}")
    path.write_text("\n".join(lines) + "\n")


def _job(args):
    scenario, name, budget, seed = args
    t0 = time.time()
    g, rec = tune_controller(scenario, name, budget, seed, log=lambda s: print(s, flush=True))
    return name, g, rec, time.time() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harness.tune")
    ap.add_argument("--scenario", default="delivery")
    ap.add_argument("--budget", type=int, default=24, help="evaluations per controller (each = both modes)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--controllers", default="hgdo-nn-afsmc,rfbl,nftsmc")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    names = a.controllers.split(",")
    jobs = [(a.scenario, n, a.budget, a.seed) for n in names]
    results = {}
    t0 = time.time()
    with ProcessPoolExecutor(max_workers=a.jobs) as ex:
        for name, g, rec, dt in ex.map(_job, jobs):
            results[name] = (g, rec)
            print(f"[{name}] done in {dt:.0f} s: cost {rec['cost']:.4f}", flush=True)
    results = {n: results[n] for n in names}
    out = Path(a.out) if a.out else GAINS_DIR / f"{a.scenario}.toml"
    header = [f"Gains for the {a.scenario} scenario, generated — do not hand-edit; regenerate with:",
              f"  python -m harness.tune --scenario {a.scenario} --budget {a.budget} --seed {a.seed}",
              "procedure: harness/tune.py (seeded coordinate search over log-gains from fixed START values,",
              f"  {a.budget} evaluations per controller, each = one mission in actuator mode + one in attitude mode)",
              "cost: mean over modes of spiral 3-D RMSE of the true position [m] + 0.02·mean‖τ/τmax‖²",
              "  + 2 (mission not completed) + 10 + 5·(1 − t_crash/t_end) (crash)",
              f"plant seed: the scenario's run.seed; search seed {a.seed}; wall time {time.time() - t0:.0f} s"]
    write_gains(out, results, header)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
