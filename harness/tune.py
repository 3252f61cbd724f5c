"""Repeatable gain tuning (DESIGN §4, issue 15 item 1): one procedure, budget and cost for every
controller on every scenario (``paper``, ``delivery``) and both modes.

Procedure (per controller and scenario, identical for all):
  * parameters: a fixed list of gains per controller (``TUNED``, the same on every scenario),
    searched in log space from a fixed start point: ``START`` in this file for delivery, the
    hand-written ``companion/data/gains/paper_as_printed.toml`` for paper (the paper's printed
    HGDO-NN-AFSMC gains; hand-set baselines);
  * search: seeded coordinate search — each evaluation perturbs one randomly chosen log-gain by
    ±σ (σ0 = 0.5, ×0.7 after 2·d consecutive rejections, ×1.2 on acceptance, capped at 1.0),
    keeping the change if the cost drops by > 0.1 %; the start point is evaluation 1 of the budget;
  * flights: ``harness.engine.fly_in_process`` (the one in-process engine: real SITL and companion
    loops over an in-memory MAVLink link), plant seed = the scenario's run.seed;
  * cost of a gain set = mean over three flights (``CONDITIONS``): actuator mode, attitude mode,
    and attitude mode over a degraded link (``harness.impaired.ROBUSTNESS_SPEC``: 10 % loss,
    20 ± 10 ms each way, seeded, in sim time), of
        3-D position RMSE of the *true* state over the metrics phase (spiral) [m], capped at 5
      + 0.02 · mean ‖τ/τ_max‖² over that phase (actuator mode), or 0.02 · mean (Δθ/0.03 rad)² of the
        attitude setpoint's step-to-step rotation (attitude mode): the effort / chattering penalty
      + 2 if the flight did not complete (sequence unfinished or error > the flight's limit)
      + 15 if the flight raised (numerical break-down, landing never finished).
    The degraded flight is what makes gains that only fly on a perfect link (high-gain
    observers differentiating a delayed, chattering loop) lose; every controller flies it alike.
  * ``--draws N`` adds N actuator-mode flights on plant draws of the campaign's distribution
    (``harness.sweep.draw``: ±20 % mass, inertia, k, b, drag; disturbance phase; noise seed),
    drawn from ``TUNE_DRAW_SEED``, not from any campaign's seed, so a campaign is never flown on the
    plants its gains were tuned on. Actuator mode only: that is where the campaign's crashes are
    (``harness.yaw_budget``); in attitude mode PX4's own rate loop flies the plant.
``python -m harness.tune --scenario S [--budget N] [--seed S] [--jobs J] [--duration T] [--draws N]``
writes ``companion/data/gains/<S>.toml`` with a header giving command, seed, budget, duration and cost.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from companion.config import GAINS_DIR
from companion.control.registry import builtin_names, spec
from harness.flights import fly_truth
from harness.impaired import ROBUSTNESS_SPEC

__all__ = ["CONDITIONS", "DRAW_MODE", "TUNE_DRAW_SEED", "TUNED", "START", "flights", "tuning_draws", "AS_PRINTED", "start_point", "cost_of", "tune_controller", "write_gains", "main"]

AS_PRINTED = GAINS_DIR / "paper_as_printed.toml"     # the paper's printed gains (hand-written)

# the flights one evaluation makes: label → (mode, link impairment spec or None)
CONDITIONS = {"actuator": ("actuator", None), "attitude": ("attitude", None),
              "attitude-impaired": ("attitude", ROBUSTNESS_SPEC)}

TUNE_DRAW_SEED = 1001    # --draws: harness.sweep.draw(TUNE_DRAW_SEED, i); campaigns use their own --seed (1)
DRAW_MODE = "actuator"   # the mode a --draws flight flies (module doc)

TUNED = {n: spec(n).tuned for n in builtin_names() if spec(n).tuned}   # the registry's tuned gains

_COMMON = dict(filter_wn=20.0, filter_zeta=0.9, tilt_max=0.6, thrust_max_frac=0.85)
START = {
    "hgdo-nn-afsmc": dict(eps1=0.3, eps2=0.05, k1=5.0, k1_xy=5.0, k2=0.3, g1=0.2, g2=0.2, mu1=0.7, mu2=0.7,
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


def start_point(scenario: str, name: str) -> dict:
    """The fixed start gains of ``name`` on ``scenario`` (module doc), with every TUNED key present."""
    if scenario.startswith("paper"):
        import tomllib
        g = dict(tomllib.loads(AS_PRINTED.read_text())[name])
        for k, same_as in (("krob_z", "krob_pos"), ("kreach_z", "kreach_pos")):   # same TUNED list everywhere
            if k in TUNED[name] and k not in g:
                g[k] = g[same_as]
        return g
    return dict(START[name])


def write_table(path: Path, name: str, g: dict) -> None:
    """One-table gains file for ``name``'s family (what ``fly_in_process(gains=...)`` reads)."""
    path.write_text(f"[{name}]\n" + "".join(f"{k} = {_fmt(v)}\n" for k, v in g.items()))


def tuning_draws(n: int) -> list[dict]:
    """The ``--draws`` plant draws (module doc): ``harness.sweep.draw(TUNE_DRAW_SEED, i)``, i < n."""
    from harness.sweep import draw
    return [draw(TUNE_DRAW_SEED, i) for i in range(n)]


def flights(scenario: str, modes=tuple(CONDITIONS), draws=(), seed=None) -> list[tuple]:
    """The flights of one evaluation: (label, scenario, mode, plant seed, link impairment or None)."""
    from harness.sweep import scenario_with
    out = [(label, scenario, CONDITIONS[label][0], seed, CONDITIONS[label][1]) for label in modes]
    out += [(f"draw{i}-{DRAW_MODE}", scenario_with(scenario, d), DRAW_MODE, d["noise_seed"], None)
            for i, d in enumerate(draws)]
    return out


def cost_of(scenario: str, name: str, gains_dict: dict, modes=tuple(CONDITIONS), seed=None,
            duration: float | None = None, draws=()) -> dict:
    """Cost (module doc) of one gain set over the ``CONDITIONS`` labelled ``modes`` and the plant
    ``draws``; returns {"cost", "modes": {label: flight record}}."""
    import os
    import tempfile
    fam = spec(name).family
    spec(name).gains_class(**gains_dict)         # a gain set outside its declared ranges fails here, loudly
    out: dict = {"modes": {}}
    total = 0.0
    plan = flights(scenario, modes, draws, seed)
    with tempfile.TemporaryDirectory(prefix="tune-") as d:
        path = Path(d) / "gains.toml"
        write_table(path, fam, gains_dict)
        for label, sc, mode, s, impair in plan:
            r = fly_truth(sc, name, mode, seed=s, duration=duration, gains=str(path), impair=impair)
            c = 15.0 if r["crashed"] else r["rmse_3d"] + 0.02 * r["effort"] + (0.0 if r["completed"] else 2.0)
            out["modes"][label] = {"rmse": r["rmse_3d"], "effort": r["effort"], "completed": r["completed"],
                                  "cost": c, **({"crashed": r["reason"]} if r["crashed"] else {})}
            total += c
    out["cost"] = total / len(plan)
    out["pid"] = os.getpid()
    return out


def tune_controller(scenario: str, name: str, budget: int, seed: int, log=print,
                    duration: float | None = None, draws=(), modes=tuple(CONDITIONS)) -> tuple[dict, dict]:
    """Seeded coordinate search (module doc); returns (best gains dict, best cost record)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[list(TUNED).index(name)])
    keys = TUNED[name]
    x = start_point(scenario, name)
    cache: dict[tuple, dict] = {}       # evaluations are deterministic: a repeated proposal is not re-flown

    def evaluate(g):
        key = tuple(round(g[k], 12) for k in keys)
        if key not in cache:
            cache[key] = cost_of(scenario, name, g, modes=modes, duration=duration, draws=draws)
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


def write_gains(path: Path, results: dict, header: list[str], scenario: str = "delivery") -> None:
    """Write the gains file: header comments, then one table per controller with its cost."""
    fixed = "fixed: as in paper_as_printed.toml (reason there)" if scenario.startswith("paper") else None
    lines = [f"# {h}" for h in header]
    for name, (g, rec) in results.items():
        lines.append("")
        modes = ", ".join(f"{m}: " + (f"rmse {v['rmse']:.4f} m" if "rmse" in v else str(v.get("crashed", v)))
                          for m, v in rec["modes"].items())
        lines.append(f"# {name}: cost {rec['cost']:.4f} ({modes})")
        lines.append(f"[{name}]")
        for k, v in g.items():
            note = "tuned" if k in TUNED[name] else (fixed or _NOTES.get(k, "fixed start value (harness/tune.py START)"))
            lines.append(f"{k} = {_fmt(v)}    # {note}")
    path.write_text("\n".join(lines) + "\n")


def _job(args):
    scenario, name, budget, seed, duration, n_draws, modes = args
    t0 = time.time()
    g, rec = tune_controller(scenario, name, budget, seed, log=lambda s: print(s, flush=True),
                             duration=duration, draws=tuning_draws(n_draws), modes=modes)
    return name, g, rec, time.time() - t0


_FLIGHT_TEXT = {"actuator": "actuator mode", "attitude": "attitude mode",
                "attitude-impaired": f"attitude mode over a degraded link ({ROBUSTNESS_SPEC}, sim time, harness.impaired)"}


def _header(a, modes: tuple, wall_s: float) -> list[str]:
    """The gains file's header: the command that regenerates it, the procedure, cost and start."""
    opts = ("" if a.duration is None else f" --duration {a.duration:g}") + (f" --draws {a.draws}" if a.draws else "") \
        + ("" if modes == tuple(CONDITIONS) else f" --modes {','.join(modes)}")
    return [f"Gains for the {a.scenario} scenario, generated — do not hand-edit; regenerate with:",
            f"  nice -n 10 python -m harness.tune --scenario {a.scenario} --budget {a.budget} --seed {a.seed}{opts}",
            "procedure: harness/tune.py (seeded coordinate search over log-gains from fixed start values,",
            f"  {a.budget} evaluations per controller, each = flights in {', '.join(_FLIGHT_TEXT[m] for m in modes)},",
            *([f"  and {DRAW_MODE} mode on {a.draws} spread plant draws (harness.sweep.draw, seed {TUNE_DRAW_SEED}),"]
              if a.draws else []),
            "  in-process engine harness.engine.fly_in_process"
            + (f", spiral shortened to {a.duration:g} s" if a.duration else "") + ")",
            "cost: mean over those flights of 3-D RMSE of the TRUE position over the metrics phase [m] (cap 5)",
            "  + 0.02·mean‖τ/τmax‖² (actuator) or 0.02·mean(Δθ/0.03 rad)² of the attitude setpoint (attitude)",
            "  + 2 (not completed) + 15 (flight raised)",
            f"start: {'paper_as_printed.toml' if a.scenario.startswith('paper') else 'harness/tune.py START'}; "
            f"plant seed: the scenario's run.seed; search seed {a.seed}; wall time {wall_s:.0f} s"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harness.tune")
    ap.add_argument("--scenario", default="delivery")
    ap.add_argument("--budget", type=int, default=24, help="evaluations per controller (each = the --modes flights)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--controllers", default="hgdo-nn-afsmc,rfbl,nftsmc")
    ap.add_argument("--duration", type=float, default=None, help="spiral length override for the search [s]")
    ap.add_argument("--draws", type=int, default=0,
                    help=f"also fly N {DRAW_MODE}-mode flights on spread plant draws (seed {TUNE_DRAW_SEED})")
    ap.add_argument("--modes", default=",".join(CONDITIONS),
                    help="comma-separated flights of an evaluation, of: %(default)s (e.g. attitude,attitude-impaired "
                         "for an autopilot that takes no actuator setpoints, such as PX4 >= v1.14)")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    modes = tuple(m.strip() for m in a.modes.split(",") if m.strip())
    names = a.controllers.split(",")
    bad = [n for n in names if n not in TUNED]
    if bad:
        print(f"harness.tune: unknown controller {bad[0]!r}; valid: {', '.join(TUNED)}", file=sys.stderr)
        return 2
    if not modes or any(m not in CONDITIONS for m in modes):
        print(f"harness.tune: --modes takes {', '.join(CONDITIONS)}", file=sys.stderr)
        return 2
    if a.draws < 0:
        print("harness.tune: --draws must be >= 0", file=sys.stderr)
        return 2
    jobs = [(a.scenario, n, a.budget, a.seed, a.duration, a.draws, modes) for n in names]
    results = {}
    t0 = time.time()
    with ProcessPoolExecutor(max_workers=a.jobs) as ex:
        for name, g, rec, dt in ex.map(_job, jobs):
            results[name] = (g, rec)
            print(f"[{name}] done in {dt:.0f} s: cost {rec['cost']:.4f}", flush=True)
    results = {n: results[n] for n in names}
    out = Path(a.out) if a.out else GAINS_DIR / f"{a.scenario}.toml"
    header = _header(a, modes, time.time() - t0)
    write_gains(out, results, header, a.scenario)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
