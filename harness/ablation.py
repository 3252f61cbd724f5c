"""Ablation of HGDO-NN-AFSMC on paired Monte Carlo draws (``companion compare --ablation``).

Variants (gains keys of the "hgdo-nn-afsmc" table, read once at construction, afsmc.py):
``full`` (the tuned controller), ``-nn`` (use_nn = false), ``-hgdo`` (use_hgdo = false),
``-fractional`` (use_fractional = false), ``literal-eq34`` (literal = true), ``spread-centres``
(spread_centres = true); ``nn-error-input`` (nn_input = "error", a declared deviation) and
``nn-error-gain-x100`` (also 𝔤1, 𝔤2 × 100) and ``nn-error-g1-x100`` (𝔤1 × 100 only) are offered for
issue 15 item 3. Every variant flies the same draws
(``harness.sweep.draw``: plant spread, disturbance phase, noise seed) in each mode; per draw the
3-D position RMSE of the true state over the metrics phase is taken, and each variant's paired
difference from ``full`` is reported as median and bootstrap 95 % interval (``harness.paired``).

Conditions (issue 15 item 3) change the flight, not the controller: ``eps10`` (both HGDO time
constants ×10: a detuned, noise-limited observer), ``payload-drop`` (the SITL drops the payload
8 s into the spiral, unannounced), ``motor-failure`` (scenario ``delivery_motor_failure``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import tomllib
from pathlib import Path

__all__ = ["VARIANTS", "EXTRA_VARIANTS", "CONDITIONS", "variant_gains", "run_ablation", "main"]

VARIANTS = {
    "full": {},
    "-nn": {"use_nn": False},
    "-hgdo": {"use_hgdo": False},
    "-fractional": {"use_fractional": False},
    "literal-eq34": {"literal": True},
    "spread-centres": {"spread_centres": True},
}
EXTRA_VARIANTS = {
    "nn-error-input": {"nn_input": "error"},
    "nn-error-gain-x100": {"nn_input": "error", "g1": "x100", "g2": "x100"},
    "nn-error-g1-x100": {"nn_input": "error", "g1": "x100"},
}
CONDITIONS = ("none", "eps10", "payload-drop", "motor-failure")
PAYLOAD_DROP_INTO_SPIRAL_S = 8.0     # s after the spiral starts (0.5 s pre-stream + take-off before it)


def variant_gains(base: str, overrides: dict, directory: str, tag: str, eps_scale: float = 1.0) -> str:
    """A gains file: ``base`` (name or path) with the hgdo-nn-afsmc table overridden; returns its path.

    An override value "x<k>" multiplies the base value by k.
    """
    from companion.config import gains_path
    from harness.tune import _fmt
    data = tomllib.loads(gains_path(base).read_text())
    t = dict(data["hgdo-nn-afsmc"])
    for k, v in overrides.items():
        t[k] = t[k] * float(v[1:]) if isinstance(v, str) and v.startswith("x") else v
    if eps_scale != 1.0:
        t["eps1"], t["eps2"] = t["eps1"] * eps_scale, t["eps2"] * eps_scale
    data["hgdo-nn-afsmc"] = t
    lines = []
    for name, tab in data.items():
        lines.append(f"[{name}]")
        lines += [f"{k} = {_fmt(v)}" for k, v in tab.items()]
    p = os.path.join(directory, f"gains-{tag}.toml")
    Path(p).write_text("\n".join(lines) + "\n")
    return p


def _specs(scenario, variants, modes, runs, seed, duration, around, gdir, base_gains, condition):
    from harness.sweep import draw
    from mavlink_defs.scenario import load_scenario
    sc_name = "delivery_motor_failure" if condition == "motor-failure" else scenario
    drop = None
    if condition == "payload-drop":
        from companion.config import load_companion_config
        tr = load_companion_config(load_scenario(sc_name)).trajectory
        drop = 0.5 + tr.takeoff_time_s + PAYLOAD_DROP_INTO_SPIRAL_S
    eps = 10.0 if condition == "eps10" else 1.0
    allv = {**VARIANTS, **EXTRA_VARIANTS}
    files = {v: variant_gains(base_gains, allv[v], gdir, v.strip("-"), eps) for v in variants}
    return [{"scenario": sc_name, "run": i, "controller": "hgdo-nn-afsmc", "variant": v, "mode": m,
             "draw": draw(seed, i), "duration": duration, "around": around, "gains": files[v],
             "payload_drop_s": drop}
            for m in modes for i in range(runs) for v in variants]


def _run(spec: dict) -> dict:
    from harness.sweep import run_one
    e = run_one(spec)
    e["variant"] = spec["variant"]
    return e


def summarize_ablation(entries: list[dict], variants, modes) -> list[dict]:
    """Per (mode, variant): spread of the 3-D RMSE and the paired difference from ``full`` [m]."""
    from harness.paired import paired_diff, spread_stats
    out = []
    for m in modes:
        by = {(e["variant"], e["run"]): e["spiral_rmse"] for e in entries if e["mode"] == m}
        runs = sorted({r for (_, r) in by})
        for v in variants:
            xs = [by[(v, r)] for r in runs if (v, r) in by and ("full", r) in by]
            ref = [by[("full", r)] for r in runs if (v, r) in by and ("full", r) in by]
            crashed = sum(1 for e in entries if e["mode"] == m and e["variant"] == v and e["crashed"])
            out.append({"variant": v, "mode": m, "rmse_3d": spread_stats(xs), "crashed": crashed,
                        "paired_diff_rmse_3d": paired_diff(xs, ref)})
    return out


def run_ablation(scenario: str, runs: int, seed: int, modes, duration, around: str, variants,
                 condition: str = "none", gains: str | None = None, workers: int | None = None) -> dict:
    """Fly every variant on the same ``runs`` draws in each mode; returns the ablation record."""
    from companion.config import load_companion_config
    from harness.sweep import run_local
    from mavlink_defs.scenario import load_scenario
    base = gains or load_companion_config(load_scenario(scenario)).gains
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="ablation-") as d:
        specs = _specs(scenario, variants, modes, runs, seed, duration, around, d, base, condition)
        entries = run_local(specs, workers, fn=_run)
    return {"scenario": scenario, "condition": condition, "n_draws": runs, "seed": seed, "modes": list(modes),
            "duration": duration, "around": around, "gains": base, "metrics_source": "truth",
            "wall_s": time.monotonic() - t0, "ablation": summarize_ablation(entries, variants, modes),
            "runs": entries}


def format_ablation(res: dict) -> str:
    """Table: per mode and variant, median / p95 3-D RMSE and the paired difference from full."""
    from harness.paired import fmt_ci
    out = [f"Ablation, {res['scenario']} (condition {res['condition']}), {res['n_draws']} paired draws per mode, "
           f"flight {res['duration'] or 'as declared'} s; 3-D position RMSE of the TRUE state [cm]; "
           "Δ = variant − full, median [bootstrap 95 % CI] [cm]",
           f"{'mode':<9}{'variant':<20}{'median':>8}{'p95':>8}{'crashed':>8}   Δ vs full"]
    for a in res["ablation"]:
        s = a["rmse_3d"]
        f = (lambda x: f"{100 * x:8.2f}" if x is not None else f"{'-':>8}")
        out.append(f"{a['mode']:<9}{a['variant']:<20}{f(s['median'])}{f(s['p95'])}{a['crashed']:8d}   "
                   f"{fmt_ci(a['paired_diff_rmse_3d'], 100.0)}")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harness.ablation", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="delivery")
    ap.add_argument("--runs", type=int, default=10, help="paired draws per mode")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--modes", default="actuator,attitude")
    ap.add_argument("--duration", type=float, default=None, help="spiral length override [s]")
    ap.add_argument("--around", choices=("nominal", "scenario"), default=None,
                    help="plant spread about the vehicle file or the scenario's factors (default: "
                         "scenario for paper, nominal otherwise)")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--condition", choices=CONDITIONS, default="none")
    ap.add_argument("--gains", default=None, help="base gains file (default: the scenario's)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--json", dest="json_path", default=None)
    a = ap.parse_args(argv)
    variants = [v.strip() for v in a.variants.split(",") if v.strip()]
    bad = [v for v in variants if v not in {**VARIANTS, **EXTRA_VARIANTS}]
    if bad or "full" not in variants or a.runs < 1:
        print(f"harness.ablation: variants must include 'full' and be among "
              f"{', '.join({**VARIANTS, **EXTRA_VARIANTS})}; --runs ≥ 1", file=sys.stderr)
        return 2
    modes = [m.strip() for m in a.modes.split(",") if m.strip()]
    around = a.around or ("scenario" if a.scenario.startswith("paper") else "nominal")
    res = run_ablation(a.scenario, a.runs, a.seed, modes, a.duration, around, variants, a.condition,
                       a.gains, a.workers)
    res["table"] = format_ablation(res)
    print(res["table"])
    if a.json_path:
        tmp = f"{a.json_path}.tmp{os.getpid()}"
        with open(tmp, "w") as fh:
            json.dump(res, fh, indent=1)
        os.replace(tmp, a.json_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
