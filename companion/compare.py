"""``companion compare``: every controller on one scenario, seed and link, beside the paper.

Flies HGDO-NN-AFSMC, its literal eq. 34 variant, its spread-centre variant, RFBL and NFTSMC
with the tuned gains (the scenario's gains file, ``python -m harness.tune``), and HGDO-NN-AFSMC
with the paper's gains as printed (``gains/paper_as_printed.toml``), over MAVLink (the bundled
SITL in lockstep), in one mode or both (``--mode both``). Prints the paper's Table 3 layout with
the paper's printed values beside ours, the tuned-vs-as-printed table (per-axis RMSE of the true
state), then RMSE, max, settling time, control effort and % time saturated; runs the HGDO ε sweep
of the paper's Fig. 2 (ε = 0.01, 0.05, 0.1, 0.5) with the estimation RMSE against the SITL's
truth; ``--out`` writes a Markdown report with figures. ``--ablation`` adds the paired Monte Carlo
ablation (``python -m harness.ablation``, in-process, started by its command line).
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np

from companion.control.registry import names, spec
from companion.errors import CompanionError
from companion.metrics import PAPER_TABLE3_PRINTED
from companion.progress import Progress
from mavlink_defs import cliargs
from mavlink_defs.recording import topic_names
from mavlink_defs.timebase import s_from_ns, s_from_us

__all__ = ["main", "CONTROLLERS", "EPS_SWEEP", "PAPER_TABLE3_PRINTED"]

CONTROLLERS = names()      # the registry's: built-ins, then installed plug-ins (entry points)
AS_PRINTED = "paper_as_printed"      # companion/data/gains/paper_as_printed.toml (the paper's gains)
AS_PRINTED_ROW = "hgdo-nn-afsmc (as printed)"
# registry name → (controller, variant) of the JSON rows
ROW_OF = {"hgdo-nn-afsmc": ("hgdo-nn-afsmc", "full"), "hgdo-nn-afsmc-literal": ("hgdo-nn-afsmc", "literal-eq34"),
          "hgdo-nn-afsmc-spread": ("hgdo-nn-afsmc", "spread-centres"), "rfbl": ("rfbl", "full"),
          "nftsmc": ("nftsmc", "full"), AS_PRINTED_ROW: ("hgdo-nn-afsmc", "full")}
EPS_SWEEP = (0.01, 0.05, 0.1, 0.5)
AXES = ("x", "y", "z", "roll", "pitch", "yaw")


def _fly(scenario, controller, mode, duration, seed, log, gains=None):
    from companion.flight import FlightOptions, fly
    return fly(FlightOptions(scenario=scenario, controller=controller, mode=mode, duration=duration,
                             seed=seed, log_path=log, progress=False, gains=gains))


def _internals(log):
    from mavlink_defs.recording.reader import iter_json
    t, d1, d2, sat = [], [], [], []
    for t_ns, _, d in iter_json(log, topic_names.COMPANION_INTERNALS):
        t.append(s_from_ns(t_ns))
        d1.append(d.get("d_hat1", [0, 0, 0]))
        d2.append(d.get("d_hat2", [0, 0, 0]))
        ur, us = np.asarray(d.get("u_raw", [0] * 4)), np.asarray(d.get("u_sat", [0] * 4))
        sat.append(bool(np.any(np.abs(ur - us) > 1e-9)))
    return np.array(t), np.array(d1), np.array(d2), np.array(sat)


def _truth(log):
    """(t, d1 true [m/s², ENU], d2 true [rad/s², FLU]) from the SITL's truth and its metadata."""
    from mavlink_defs.frames import enu_from_ned, flu_from_frd
    from mavlink_defs.recording.reader import iter_json, read_metadata
    meta = read_metadata(log)
    veh = json.loads(meta.get("vehicle", {}).get("json", "{}") or "{}")
    sitl = json.loads(meta.get("sitl", {}).get("json", "{}") or "{}")
    J = np.asarray(veh.get("inertia", [1, 1, 1]), float) * float(sitl.get("uncertainty", {}).get("inertia", 1.0))
    t, d1, d2 = [], [], []
    for t_ns, _, d in iter_json(log, topic_names.SITL_TRUTH):
        t.append(s_from_ns(t_ns))
        d1.append(enu_from_ned(d["force_dist_ned"]) / float(d["mass"]))
        d2.append(flu_from_frd(d["torque_dist_frd"]) / J)
    return np.array(t), np.array(d1), np.array(d2)


def truth_axes_from_log(log, r) -> dict:
    """Per-axis error stats of the SITL's true state (the recording's /sitl/truth, 50 Hz, linearly
    interpolated to the controller's samples) against the reference over the metrics phase;
    attitude against the filtered command the attitude loop tracks (shared metrics contract)."""
    from companion.metrics import AXES as MAXES, axis_stats
    from mavlink_defs.frames import enu_from_ned, euler_from_quat, q_enu_flu_from_ned_frd
    from mavlink_defs.recording.reader import iter_json
    tt, pt, qt = [], [], []
    for t_ns, _, d in iter_json(log, topic_names.SITL_TRUTH):
        tt.append(s_from_ns(t_ns))
        pt.append(enu_from_ned(d["p_ned"]))
        qt.append(q_enu_flu_from_ned_frd(d["q"]))
    smp = [s for s in r.samples if s.phase == "spiral"] or list(r.samples)
    ts = np.array([s.state.t for s in smp])
    if len(tt) < 2 or not ts.size:
        raise ValueError(f"{log}: no truth channel to compute truth metrics from")
    tt, pt = np.asarray(tt), np.asarray(pt)
    p = np.stack([np.interp(ts, tt, pt[:, i]) for i in range(3)], axis=1)
    iq = np.clip(np.searchsorted(tt, ts), 0, len(tt) - 1)
    eu = np.array([euler_from_quat(qt[i]) for i in iq])
    pd = np.array([s.ref.p for s in smp])
    eud = np.array([s.internals.get("euler_d_filt", s.internals.get("euler_d", (0.0, 0.0, s.ref.yaw)))
                    for s in smp], float)
    e = np.concatenate([p - pd, eu - eud], axis=1)
    e[:, 5] = (e[:, 5] + np.pi) % (2 * np.pi) - np.pi
    return {ax: axis_stats(e[:, i]).to_json() for i, ax in enumerate(MAXES)}


def _truth_of(r, log) -> dict:
    t = getattr(r, "truth", None)          # the shared contract's FlightResult.truth, when present
    return t if isinstance(t, dict) and t else truth_axes_from_log(log, r)


def _metric_span(r) -> tuple[float, float]:
    """FC-time span the flight's metrics cover (the spiral for a mission), less its first second."""
    ts = [s.state.t for s in r.samples if s.phase == "spiral"] or [s.state.t for s in r.samples]
    return ts[0] + 1.0, ts[-1]


def hgdo_rmse(log, span: tuple[float, float]) -> dict:
    """RMSE of the HGDO estimates d̂1, d̂2 against the true δa/m and J⁻¹δb over ``span`` [s]."""
    te, d1h, d2h, _ = _internals(log)
    tt, d1, d2 = _truth(log)
    if not len(tt) or not len(te):
        return {"d1": None, "d2": None}
    idx = np.clip(np.searchsorted(te, tt) - 1, 0, len(te) - 1)   # latest estimate at each truth time
    sel = (tt >= span[0]) & (tt <= span[1])
    return {"d1": float(np.sqrt(np.mean((d1h[idx][sel] - d1[sel]) ** 2))),
            "d2": float(np.sqrt(np.mean((d2h[idx][sel] - d2[sel]) ** 2)))}


def _eps_gains(base_gains: str, eps: float, d: str) -> str:
    from companion.config import gains_path
    data = tomllib.loads(gains_path(base_gains).read_text())
    lines = []
    for table, kv in data.items():
        lines.append(f"[{table}]")
        for k, v in kv.items():
            if table == "hgdo-nn-afsmc" and k in ("eps1", "eps2"):
                v = eps
            lines.append(f"{k} = {json.dumps(v)}")
    p = os.path.join(d, f"gains-eps-{eps:g}.toml")
    Path(p).write_text("\n".join(lines) + "\n")
    return p


def run_compare(scenario: str, mode: str | None, duration: float | None, seed: int | None,
                logs_dir: str, eps_sweep: bool = True, bar: Progress | None = None,
                extra: tuple[str, ...] = ()) -> dict:
    """Every controller (and the ε sweep) on ``scenario``; ``bar`` counts flights (default: its own).

    ``extra``: more controllers to fly beside the registry's (``package.module:Class`` or
    entry-point names, docs/CONTROLLERS.md); they get rows in every table but Table 3's."""
    from companion.config import load_companion_config
    from mavlink_defs.scenario import load_scenario
    sc = load_scenario(scenario)
    cc = load_companion_config(sc)
    bar = bar or Progress(compare_flights(eps_sweep, len(extra)), "compare", "flights")
    res = {"scenario": sc.name, "mode": mode or cc.mode, "controllers": {}, "eps_sweep": []}
    for c in (*CONTROLLERS, *(e for e in extra if e not in CONTROLLERS), AS_PRINTED_ROW):
        stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", c.split()[0])
        log = os.path.join(logs_dir, f"{sc.name}-{mode or cc.mode}-{stem}{'-printed' if c == AS_PRINTED_ROW else ''}.mcap")
        printed = c == AS_PRINTED_ROW
        try:
            r = _fly(scenario, "hgdo-nn-afsmc" if printed else c, mode, duration, seed, log,
                     gains=AS_PRINTED if printed else None)
        except CompanionError as e:
            if not printed:
                raise
            # the paper's gains need not fly every vehicle (delivery: k2 = 270 against a 30 ms motor lag)
            res["controllers"][c] = {"completed": False, "reason": str(e), "tuning": "as printed", "log": None,
                                     "truth": None, "estimate": None, "metrics": None}
            bar.advance(1, f"{c} failed: {e}")
            continue
        _, _, _, sat = _internals(log)
        det = r.extra["details"]
        res["controllers"][c] = {
            "completed": r.completed, "reason": r.extra.get("reason", ""), "log": log,
            "max_position_error_m": r.extra.get("max_position_error_m"),
            "metrics": r.metrics, "steady": r.steady, "truth": _truth_of(r, log),
            "estimate": r.estimate if isinstance(getattr(r, "estimate", None), dict) else r.metrics,
            "tuning": "as printed" if printed else ("tuned" if spec(c).builtin else "plug-in"),
            "settling_time_s": det["settling_time_s"], "effort": det["effort"],
            "total_variation": det["total_variation"], "pct_saturated": float(100 * sat.mean()) if sat.size else None,
            "controller_step_us": r.extra.get("controller_step_us"), "t_start": r.samples[0].state.t,
            "hgdo_rmse": hgdo_rmse(log, _metric_span(r)) if spec(c.split()[0]).has_observer else None}
        if printed:
            res["as_printed_gains"] = str(r.extra.get("gains", AS_PRINTED))
        bar.advance(1, f"{c} {'completed' if r.completed else 'NOT completed'}")
    if eps_sweep:
        for eps in EPS_SWEEP:
            log = os.path.join(logs_dir, f"{sc.name}-eps-{eps:g}.mcap")
            g = _eps_gains(cc.gains, eps, logs_dir)
            r = _fly(scenario, "hgdo-nn-afsmc", mode, duration, seed, log, gains=g)
            e = hgdo_rmse(log, _metric_span(r))
            res["eps_sweep"].append({"eps": eps, "completed": r.completed, "log": log,
                                     "d1_rmse": e["d1"], "d2_rmse": e["d2"],
                                     "position_mae": {a: r.metrics[a]["mae"] for a in ("x", "y", "z")}})
            bar.advance(1, f"ε = {eps:g} s")
    return res


def compare_flights(eps_sweep: bool = True, n_extra: int = 0) -> int:
    """Flights one ``run_compare`` makes: every controller (``n_extra`` plug-ins included), the
    as-printed gains, the ε sweep."""
    return len(CONTROLLERS) + n_extra + 1 + (len(EPS_SWEEP) if eps_sweep else 0)


def _flown(C: dict) -> list[str]:
    """The tuned controllers a result holds (registry's, then plug-ins), the as-printed row aside."""
    return [c for c in C if c != AS_PRINTED_ROW]


def format_tables(res: dict) -> str:
    C = res["controllers"]
    w = max(24, *(len(c) + 2 for c in C))   # name column width
    out = [f"Table 3 layout — mean absolute tracking error, {res['scenario']} scenario, {res['mode']} mode "
           f"(paper's values as printed; its group labels are swapped and μ is the yaw η, DESIGN §6)", ""]
    hdr = (f"{'':<12}{'row (as printed)':<16}{'RFBL':>9}{'ours':>9}{'NFTSMC':>9}{'ours':>9}"
           f"{'HGDO-NN':>9}{'ours':>9}{'literal':>9}{'spread':>9}")
    out += [hdr, f"{'':<12}{'':<16}{'paper':>9}{'':>9}{'paper':>9}{'':>9}{'paper':>9}{'':>9}{'ours':>9}{'ours':>9}"]
    for group, label, ax, rf, nf, hg in PAPER_TABLE3_PRINTED:
        m = {c: C[c]["metrics"][ax]["mae"] for c in CONTROLLERS}
        out.append(f"{group:<12}{label:<16}{rf:9.4f}{m['rfbl']:9.4f}{nf:9.4f}{m['nftsmc']:9.4f}"
                   f"{hg:9.4f}{m['hgdo-nn-afsmc']:9.4f}{m['hgdo-nn-afsmc-literal']:9.4f}{m['hgdo-nn-afsmc-spread']:9.4f}")
    out += ["", "Ours in full (RMSE / max over the run; settling time to 2 cm / 0.01 rad):", ""]
    out.append(f"{'controller':<{w}}" + "".join(f"{a + ' rmse':>11}" for a in AXES))
    for c in _flown(C):
        out.append(f"{c:<{w}}" + "".join(f"{C[c]['metrics'][a]['rmse']:11.4f}" for a in AXES))
    out.append(f"{'controller':<{w}}" + "".join(f"{a + ' max':>11}" for a in AXES))
    for c in _flown(C):
        out.append(f"{c:<{w}}" + "".join(f"{C[c]['metrics'][a]['max']:11.4f}" for a in AXES))
    out.append(f"{'controller':<{w}}" + "".join(f"{a + ' ts s':>11}" for a in AXES))
    for c in _flown(C):
        st = C[c]["settling_time_s"]
        out.append(f"{c:<{w}}" + "".join(f"{(st[a] if st[a] is not None else math.nan):11.2f}" for a in AXES))
    out += ["", f"{'controller':<{w}}{'effort ∫‖u‖²dt':>16}{'total var.':>12}{'% saturated':>13}{'loop µs':>9}"
            f"{'paper ms':>9}{'completed':>11}"]
    for c in _flown(C):
        r = C[c]
        st = (r["controller_step_us"] or {}).get("median", math.nan)
        sat = math.nan if r["pct_saturated"] is None else r["pct_saturated"]
        out.append(f"{c:<{w}}{r['effort']:16.4g}{r['total_variation']:12.4g}{sat:13.1f}"
                   f"{st:9.1f}{spec(c).paper_step_ms or math.nan:9.2f}{str(r['completed']):>11}")
    out += ["", "What each controller did:"]
    for c in C:
        r = C[c]
        err = r.get("max_position_error_m")
        out.append(f"  {c:<{w}} " + ("flew the trajectory and completed the sequence" if r["completed"]
                                    else f"did not complete: {r['reason'] or 'sequence not finished'}")
                   + (f" (max position error {err:.2f} m)" if err is not None else ""))
    if res["eps_sweep"]:
        out += ["", "HGDO ε sweep (paper Fig. 2): estimation RMSE of d̂ against the SITL's true δa/m and J⁻¹δb "
                "(the HGDO estimates the lumped disturbance, model error included), over the metrics phase "
                "less its first second",
                f"{'ε [s]':>8}{'d1 RMSE m/s²':>15}{'d2 RMSE rad/s²':>17}{'x mae':>9}{'y mae':>9}{'z mae':>9}"]
        for e in res["eps_sweep"]:
            pm = e["position_mae"]
            out.append(f"{e['eps']:8g}{e['d1_rmse']:15.4f}{e['d2_rmse']:17.4f}{pm['x']:9.4f}{pm['y']:9.4f}{pm['z']:9.4f}"
                       + ("" if e["completed"] else "   not completed"))
    return "\n".join(out)


def rows_json(results: list[dict]) -> list[dict]:
    """The contract's ``rows``: one per (mode, controller, variant, tuning), truth and estimate axes."""
    keep = ("rmse", "mae", "max", "mean")
    rows = []
    for res in results:
        for c, r in res["controllers"].items():
            ctrl, variant = ROW_OF.get(c, (c, "full"))
            rows.append({"controller": ctrl, "variant": variant, "tuning": r["tuning"], "mode": res["mode"],
                         "completed": r["completed"],
                         "truth": r["truth"] and {a: {k: r["truth"][a][k] for k in keep} for a in AXES},
                         "estimate": r["estimate"] and {a: {k: r["estimate"][a][k] for k in keep} for a in AXES}})
    return rows


def format_rows(results: list[dict]) -> str:
    """Tuned vs as printed: per-axis RMSE of the TRUE state (FC estimate's 3-D RMSE beside it)."""
    w = max(22, *(len(row["controller"]) + 2 for row in rows_json(results)))   # name column width
    out = ["Tuned (harness/tune.py, same tuner, budget and cost for every controller) vs the paper's gains as "
           "printed — RMSE over the metrics phase, TRUE state [m, rad]; est 3-D = the FC estimate's 3-D RMSE", "",
           f"{'mode':<9}{'controller':<{w}}{'variant':<16}{'tuning':<11}" + "".join(f"{a:>8}" for a in AXES)
           + f"{'3-D':>8}{'est 3-D':>9}  completed"]
    for row in rows_json(results):
        t, e = row["truth"], row["estimate"]
        if t is None:
            out.append(f"{row['mode']:<9}{row['controller']:<{w}}{row['variant']:<16}{row['tuning']:<11}"
                       "  flight failed (see 'What each controller did')")
            continue
        r3 = math.sqrt(sum(t[a]["rmse"] ** 2 for a in ("x", "y", "z")))
        e3 = math.sqrt(sum(e[a]["rmse"] ** 2 for a in ("x", "y", "z")))
        out.append(f"{row['mode']:<9}{row['controller']:<{w}}{row['variant']:<16}{row['tuning']:<11}"
                   + "".join(f"{t[a]['rmse']:8.4f}" for a in AXES) + f"{r3:8.4f}{e3:9.4f}  {row['completed']}")
    return "\n".join(out)


def run_ablation_subprocess(scenario: str, runs: int, duration: float | None, workers: int | None,
                            seed: int) -> dict:
    """``python -m harness.ablation`` by its command line (harness imports sitl; companion never does)."""
    import subprocess
    with tempfile.TemporaryDirectory(prefix="ablation-") as d:
        path = os.path.join(d, "ablation.json")
        cmd = [sys.executable, "-m", "harness.ablation", "--scenario", scenario, "--runs", str(runs),
               "--seed", str(seed), "--json", path]
        cmd += ["--duration", f"{duration:g}"] if duration else []
        cmd += ["--workers", str(workers)] if workers else []
        rc = subprocess.call(cmd, stdout=subprocess.DEVNULL)
        if rc != 0 or not os.path.exists(path):
            raise RuntimeError(f"harness.ablation exited with {rc}")
        with open(path) as fh:
            return json.load(fh)


def _figures(res: dict, out: Path, opts) -> list[str]:
    """The comparison figures in ``out``: error vs time, position/attitude, 3-D path, ε sweep."""
    from companion import plots
    from companion.report import load_samples, tracking_errors
    plt = plots.pyplot()
    title = f"{res['scenario']} scenario, {res['mode']} mode"
    main3 = list({spec(c).family: c for c in reversed(_flown(res["controllers"]))}.values())[::-1]  # one per family
    figs = [plots.error_vs_time({c: tracking_errors(res["controllers"][c]["log"]) for c in main3}, title, out, opts)]
    S = {c: load_samples(res["controllers"][c]["log"]) for c in main3}
    for stem, key, ref, off, what in (("fig4_position_compare", "p", "p_d", 0, "position (FC estimate)"),
                                      ("fig5_attitude_compare", "euler", "euler_d", 3, "attitude (FC estimate)")):
        fig, axs = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
        r0 = S["hgdo-nn-afsmc"]
        for i in range(3):
            axs[i].plot(s_from_us(r0["t_us"]), r0[ref][:, i], "k--", lw=1, label="reference")
            for c in main3:
                axs[i].plot(s_from_us(S[c]["t_us"]), S[c][key][:, i], lw=1, label=c)
            axs[i].set_ylabel(plots.AXIS_LABELS[off + i])
        axs[0].legend(fontsize=8)
        axs[-1].set_xlabel(plots.TIME_LABEL)
        figs.append(plots.save(fig, out, stem, f"{title}: {what}", opts))
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*S["hgdo-nn-afsmc"]["p_d"].T, "k--", lw=1, label="reference")
    for c in main3:
        ax.plot(*S[c]["p"].T, lw=1, label=c)
    ax.set_xlabel("x, east [m]")
    ax.set_ylabel("y, north [m]")
    ax.set_zlabel("z, up [m]")
    ax.legend(fontsize=8)
    figs.append(plots.save(fig, out, "fig6_path_compare", f"{title}: 3-D path (world ENU)", opts))
    if res["eps_sweep"]:
        tt, d1, d2 = _truth(res["eps_sweep"][0]["log"])
        runs = [(e["eps"], *_internals(e["log"])[:3]) for e in res["eps_sweep"]]
        figs.append(plots.eps_sweep(tt, d1, d2, runs, title, out, opts))
    return [f.name for f in figs]


def table3_rows(res: dict) -> list[dict]:
    """Table 3 as printed beside ours (mean absolute error of the true state): one dict per row."""
    C = res["controllers"]
    rows = []
    for group, label, ax, rf, nf, hg in PAPER_TABLE3_PRINTED:
        m = {c: (C[c]["metrics"] or {}).get(ax, {}).get("mae") for c in CONTROLLERS}
        rows.append({"group": group, "row": label, "axis": ax, "unit": "rad" if ax in AXES[3:] else "m",
                     "rfbl_paper": rf, "rfbl_ours": m["rfbl"], "nftsmc_paper": nf, "nftsmc_ours": m["nftsmc"],
                     "hgdo_paper": hg, "hgdo_ours": m["hgdo-nn-afsmc"], "hgdo_literal_ours": m["hgdo-nn-afsmc-literal"],
                     "hgdo_spread_ours": m["hgdo-nn-afsmc-spread"]})
    return rows


def table3_csv(rows: list[dict]) -> str:
    """Table 3 rows as CSV (header line first; empty cell for a controller that did not fly)."""
    import csv
    import io
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows([{k: ("" if v is None else v) for k, v in r.items()} for r in rows])
    return buf.getvalue()


def table3_latex(rows: list[dict], caption: str) -> str:
    """Table 3 rows as a LaTeX ``tabular`` (booktabs), paper's value beside ours, 4 decimals."""
    def f(v):
        return "--" if v is None else f"{v:.4f}"
    esc = {"ρ": r"$\rho$", "χ": r"$\chi$", "μ": r"$\mu$", "−": "$-$"}
    out = [r"\begin{table}", r"\centering", f"\\caption{{{caption}}}", r"\begin{tabular}{llrrrrrr}",
           r"\toprule", r" & & \multicolumn{2}{c}{RFBL} & \multicolumn{2}{c}{NFTSMC} & \multicolumn{2}{c}{HGDO-NN-AFSMC} \\",
           r"group & row & paper & ours & paper & ours & paper & ours \\", r"\midrule"]
    for r in rows:
        label = "".join(esc.get(ch, ch) for ch in r["row"])
        out.append(f"{r['group']} & {label} & {f(r['rfbl_paper'])} & {f(r['rfbl_ours'])} & {f(r['nftsmc_paper'])} & "
                   f"{f(r['nftsmc_ours'])} & {f(r['hgdo_paper'])} & {f(r['hgdo_ours'])} \\\\")
    out += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(out) + "\n"


def _assumptions(scenario: str) -> list[str]:
    from companion.config import gains_path, load_companion_config
    from mavlink_defs.scenario import load_scenario
    sc = load_scenario(scenario)
    cc = load_companion_config(sc)
    g = tomllib.loads(gains_path(cc.gains).read_text())["hgdo-nn-afsmc"]
    return [f"- run length: {sc.run.duration_s:g} s; steady window {list(sc.run.steady_window_s)} s",
            f"- v1 = {g.get('v1')}, v2 = {g.get('v2')}, λ = {g.get('lam')} (not given by the paper)",
            f"- ε1 = {g.get('eps1')} s, ε2 = {g.get('eps2')} s; k1 = {g.get('k1')} (horizontal k1_xy = {g.get('k1_xy', g.get('k1'))}), "
            f"k2 = {g.get('k2')}, g1 = {g.get('g1')}, g2 = {g.get('g2')}, μ1 = {g.get('mu1')}, μ2 = {g.get('mu2')}",
            f"- RBF: {g.get('n_neurons')} neurons, centre {g.get('centre')}, width {g.get('width')}",
            f"- fractional operator: Oustaloup order {g.get('frac_order', 4)} on [{g.get('frac_wb')}, {g.get('frac_wh')}] rad/s, Tustin",
            f"- command filter: ωn = {g.get('filter_wn')} rad/s, ζ = {g.get('filter_zeta')}",
            f"- I_r = {sc.vehicle.rotor_inertia:g} kg·m² (the paper gives none)",
            "- units of δ: δa in N (d1 = δa/m); δb in N·m (paper) or rad/s² × true J (delivery), DESIGN §4/§6",
            f"- plant uncertainty: {sc.sitl.get('uncertainty')}"]


DIFFERENCES = """\
- The paper's Table 3 has x and y errors that differ by a factor of 20 on a symmetric spiral
  (x = 0.0222 m, y = 0.0016 m); our x and y errors are of the same order, as the symmetry says
  they must be. Its group labels are swapped (DESIGN §6); the values are compared by symbol.
- Eq. 34 cancels the lumped uncertainty H̄, which the paper calls unknown; our main controller
  is the implementable form (DESIGN §6), the literal variant is shown beside it.
- The horizontal position gain is k1 = 25, not 250: with 250 the position loop outruns the
  torque-limited attitude loop and the cascade limit-cycles (afsmc.py Notes).
- v1, v2, λ, the fractional band and the command filter are ours (not in the paper).
- The baselines are tuned by us on these scenarios (the paper does not give their gains).
- Controller step times are Python on this 2-core machine against MATLAB on an i7-8700.
- Our errors include the initial transient from the paper's initial condition; the paper does
  not say whether its means do."""


def _report_md(a, results: list[dict], text: str, out: Path) -> None:
    from companion.plots import FigureOptions
    figs = _figures(results[0], out, FigureOptions(a.fig_format, a.dpi, a.log_scale))
    for r in results:
        rows = table3_rows(r)
        (out / f"table3_{r['mode']}.csv").write_text(table3_csv(rows))
        (out / f"table3_{r['mode']}.tex").write_text(table3_latex(
            rows, f"Mean absolute tracking error of the true state, {r['scenario']} scenario, {r['mode']} mode, "
                  f"beside the paper's Table 3 as printed"))
    md = [f"# {results[0]['scenario']} scenario, {', '.join(r['mode'] for r in results)} mode: ours beside the paper",
          "", f"Produced by `companion compare --scenario {a.scenario}"
          + (f" --mode {a.mode}" if a.mode else "") + (f" --duration {a.duration:g}" if a.duration else "")
          + (f" --ablation --ablation-runs {a.ablation_runs}" if a.ablation else "")
          + (f" --ablation-duration {a.ablation_duration:g}" if a.ablation and a.ablation_duration else "")
          + f" --out {a.out}`. Recordings in `logs/`.", "",
          "```text", text, "```", "", "## Declared assumptions", "", *_assumptions(a.scenario), "",
          "## Where our numbers differ from the paper's, and why", "", DIFFERENCES, "", "## Figures", ""]
    md += [f"![{f}]({f})" for f in figs]
    (out / "report.md").write_text("\n".join(md) + "\n")
    print(f"report: {out / 'report.md'}", file=sys.stderr if a.json_path == "-" else sys.stdout)


def _write_json(path: str, results: list[dict], ablation: dict | None) -> None:
    out_json = {"scenario": results[0]["scenario"], "metrics_source": "truth", "rows": rows_json(results),
                "ablation": [] if ablation is None else ablation["ablation"], "per_mode": results,
                "paper_table3": [{"group": g, "row": r, "axis": ax, "rfbl": rf, "nftsmc": nf, "hgdo-nn-afsmc": hg}
                                 for g, r, ax, rf, nf, hg in PAPER_TABLE3_PRINTED]}
    if ablation is not None:
        out_json["ablation_setup"] = {k: ablation[k] for k in ("n_draws", "seed", "modes", "duration", "around",
                                                               "gains", "condition", "metrics_source")}
    cliargs.write_json(path, out_json)


def _parser():
    """The ``companion compare`` argument parser."""
    import argparse
    ap = cliargs.ArgumentParser(prog="companion compare", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"%(prog)s {cliargs.package_version()}")
    ap.add_argument("--scenario", default="paper",
                    help="a bundled scenario name or a path to a scenario TOML (default: %(default)s)")
    ap.add_argument("--mode", choices=("actuator", "attitude", "both"), default=None,
                    help="control mode to compare in (default: the scenario's)")
    ap.add_argument("--duration", type=cliargs.duration_s, default=None, metavar="S",
                    help="flight length override [s] (default: the trajectory's)")
    ap.add_argument("--seed", type=cliargs.seed, default=None, help="seed (default: the scenario's run.seed)")
    ap.add_argument("--no-eps-sweep", action="store_true", help="skip the HGDO ε sweep")
    ap.add_argument("--controller", dest="extra", action="append", default=[], metavar="REF",
                    help="also fly this controller beside the built-ins: package.module:Class or an "
                         "entry-point name (docs/CONTROLLERS.md); repeatable")
    ap.add_argument("--ablation", action="store_true",
                    help="paired Monte Carlo ablation: full / −NN / −HGDO / −fractional / literal eq. 34 / "
                         "spread centres, both modes (python -m harness.ablation)")
    ap.add_argument("--ablation-runs", type=int, default=10,
                    help="paired draws per mode for --ablation (default: %(default)s)")
    ap.add_argument("--ablation-duration", type=cliargs.duration_s, default=None, metavar="S",
                    help="--ablation: spiral length override [s] (default: --duration)")
    ap.add_argument("--workers", type=int, default=None, help="--ablation: local processes (default: every core)")
    ap.add_argument("--json", dest="json_path", default=None, metavar="PATH",
                    help="write the rows and per-mode results as JSON ('-': standard output, the tables then "
                         "go to stderr)")
    ap.add_argument("--out", default=None, metavar="DIR",
                    help="write report.md, figures, Table 3 (CSV, LaTeX) and the recordings here")
    ap.add_argument("--format", dest="fig_format", choices=("png", "pdf", "svg"), default="png",
                    help="figure file format for --out (default: %(default)s)")
    ap.add_argument("--dpi", type=cliargs.positive_float, default=150.0,
                    help="figure resolution [dots per inch] (default: %(default)s)")
    ap.add_argument("--log-scale", action="store_true", help="error-vs-time figures on a log scale")
    ap.add_argument("--quiet", action="store_true", help="no progress display")
    return ap


def main(argv: list[str] | None = None) -> int:
    a = _parser().parse_args(argv)
    if a.ablation_runs < 1:
        print("companion compare: --ablation-runs must be at least 1", file=sys.stderr)
        return 2
    try:
        extra = tuple(spec(ref).name for ref in a.extra)
    except ValueError as e:
        print(f"companion compare: {e}", file=sys.stderr)
        return 2
    modes = ("actuator", "attitude") if a.mode == "both" else (a.mode,)
    tmp = None
    if a.out:
        out = Path(a.out)
        (out / "logs").mkdir(parents=True, exist_ok=True)
        logs = str(out / "logs")
    else:
        tmp = tempfile.TemporaryDirectory(prefix="compare-")
        logs = tmp.name
    try:
        bar = Progress(len(modes) * compare_flights(not a.no_eps_sweep, len(extra)), "compare", "flights",
                       enabled=not a.quiet)
        results = [run_compare(a.scenario, m, a.duration, a.seed, logs, not a.no_eps_sweep, bar, extra)
                   for m in modes]
        bar.close()
        text = "\n\n".join([*(format_tables(r) for r in results), format_rows(results)])
        ablation = None
        if a.ablation:
            ablation = run_ablation_subprocess(a.scenario, a.ablation_runs, a.ablation_duration or a.duration,
                                               a.workers,
                                               1 if a.seed is None else a.seed)
            text += "\n\n" + ablation.get("table", "")
        print(text, file=sys.stderr if a.json_path == "-" else sys.stdout)
        if a.out:
            _report_md(a, results, text, out)
        if a.json_path:
            _write_json(a.json_path, results, ablation)
    finally:
        if tmp is not None:
            tmp.cleanup()
    tuned = [c for r in results for c in r["controllers"].values() if c["tuning"] == "tuned"]
    return 0 if all(c["completed"] for c in tuned) else 1


if __name__ == "__main__":
    sys.exit(main())
