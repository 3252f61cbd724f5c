"""Monte Carlo robustness campaign (``companion sweep`` / ``python -m harness.sweep``).

Each run draws, from its own ``SeedSequence`` child, the plant's parameters within ±20 % of
nominal (mass, inertia, k, b, drag), the disturbance phase and the sensor-noise / turbulence
seed; every controller flies the same draws. Runs execute in-process (``harness.engine``: the
real SITL loop and the real companion loop, no sockets), on a local process pool or as Ray
tasks. Each run entry holds only what the seed determines (the draw, the controller, its
metrics), so two engines give byte-identical ``runs``.

``companion sweep`` becomes this process (``os.execv``), so signals reach the campaign itself. Pool
workers die with it, even when it is SIGKILLed (``PR_SET_PDEATHSIG``); SIGTERM or SIGINT
terminates them, closes the checkpoint and exits 128 + the signal's number with one line.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time

import numpy as np

__all__ = ["draw", "run_one", "make_specs", "summarize", "main"]

UNCERTAIN = ("mass", "inertia", "k_thrust", "b_torque", "drag")
FLY_AWAY_M = 5.0           # m of position error that counts as a fly-away


def draw(seed: int, index: int, spread: float = 0.2) -> dict:
    """The plant draw of run ``index`` of a campaign seeded with ``seed`` (plain floats/ints)."""
    child = np.random.SeedSequence(seed).spawn(index + 1)[index]
    rng = np.random.default_rng(child)
    d = {k: float(rng.uniform(1.0 - spread, 1.0 + spread)) for k in UNCERTAIN}
    d["disturbance_phase_s"] = float(rng.uniform(0.0, 2.0 * math.pi))
    d["noise_seed"] = int(rng.integers(0, 2**31 - 1))
    return d


def scenario_with(scenario_name: str, d: dict, around: str = "nominal"):
    """The scenario with draw ``d`` applied: plant factors = the draw (``around="nominal"``, ±20 %
    about the vehicle file) or the scenario's declared factors × the draw (``"scenario"``: e.g. the
    paper's +50 % inertia, +25 % drag kept, spread about them); disturbance phase from the draw."""
    from mavlink_defs.scenario import load_scenario
    sc = load_scenario(scenario_name)
    sitl = json.loads(json.dumps(sc.sitl))           # deep copy of the raw [sitl] table
    base = sitl.get("uncertainty", {}) if around == "scenario" else {}
    sitl["uncertainty"] = {k: float(base.get(k, 1.0)) * d[k] for k in UNCERTAIN}
    sitl.setdefault("disturbance", {})["phase_s"] = d["disturbance_phase_s"]
    return dataclasses.replace(sc, sitl=sitl)


def run_one(spec: dict) -> dict:
    """One (draw, controller) flight in-process; returns the seed-determined result entry.

    ``metrics`` and ``spiral_rmse`` are truth (the SITL's true state); ``estimate`` beside them.
    A flight that raised counts ``spiral_rmse`` = ``harness.flights.RMSE_CAP_M``.
    """
    from harness.flights import fly_truth
    sc = scenario_with(spec["scenario"], spec["draw"], spec.get("around", "nominal"))
    entry = {"run": spec["run"], "controller": spec["controller"], "mode": spec["mode"], "draw": spec["draw"]}
    r = fly_truth(sc, spec["controller"], spec["mode"], seed=spec["draw"]["noise_seed"],
                  duration=spec.get("duration"), gains=spec.get("gains"),
                  payload_drop_s=spec.get("payload_drop_s"))
    m = r["truth"]
    e_max = max(m[a]["max"] for a in ("x", "y", "z")) if m else math.inf
    entry.update(completed=r["completed"], crashed=r["crashed"] or not r["completed"],
                 fly_away=bool(e_max > FLY_AWAY_M), reason=r["reason"], metrics=m, estimate=r["estimate"],
                 metrics_source="truth", spiral_rmse=r["rmse_3d"])
    return entry


def make_specs(scenario: str, runs: int, seed: int, controllers, mode: str, duration,
               around: str = "nominal") -> list[dict]:
    """One spec per (draw, controller): every controller flies the same ``runs`` draws."""
    return [{"scenario": scenario, "run": i, "controller": c, "mode": mode, "draw": draw(seed, i),
             "duration": duration, "around": around} for i in range(runs) for c in controllers]


def summarize(entries: list[dict]) -> dict:
    """Per controller: runs, crashed, fly-aways, and median / p95 / worst spiral 3-D RMSE (truth, m)."""
    from harness.paired import spread_stats
    out = {}
    for c in sorted({e["controller"] for e in entries}):
        es = [e for e in entries if e["controller"] == c]
        st = spread_stats([e["spiral_rmse"] for e in es])
        out[c] = {"runs": len(es), "crashed": sum(e["crashed"] for e in es),
                  "fly_away": sum(e["fly_away"] for e in es),
                  "spiral_rmse_m": {k: st[k] for k in ("median", "p95", "worst")}}
    return out


def paired(entries: list[dict], ours: str = "hgdo-nn-afsmc") -> dict:
    """``{"<baseline>": {"improvement_pct": {"median", "ci95", "n"}}}``: per-draw 100·(b − ours)/b of
    the spiral 3-D RMSE (truth), every baseline against ``ours`` on the same draws."""
    from harness.paired import improvement_pct
    by = {(e["controller"], e["run"]): e["spiral_rmse"] for e in entries}
    runs = sorted({e["run"] for e in entries})
    out = {}
    for c in sorted({e["controller"] for e in entries} - {ours}):
        both = [r for r in runs if (ours, r) in by and (c, r) in by]
        out[c] = {"improvement_pct": improvement_pct([by[(ours, r)] for r in both], [by[(c, r)] for r in both])}
    return out


def _progress(total: int):
    from companion.progress import Progress     # n/N and ETA; plain lines when stderr is not a TTY
    return Progress(total, "sweep", "runs")


def _worker_init(parent: int) -> None:
    """Pool worker start: die with the campaign process (even a SIGKILLed one) instead of flying
    its current run to the end, and leave Ctrl-C to the campaign (it terminates the pool)."""
    import signal
    from mavlink_defs.proc import die_with_parent
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)


def run_local(specs: list[dict], workers: int | None = None, fn=None, on_result=None) -> list[dict]:
    """``fn`` (default ``run_one``) of every spec on a local process pool (all cores by default),
    results in spec order; ``on_result(spec, entry)`` is called as each one arrives. The workers
    die with this process; an exception here (``Stopped`` on SIGTERM) terminates them."""
    import multiprocessing as mp
    bar = _progress(len(specs))
    out = []
    ctx = mp.get_context("spawn")     # clean interpreters: no inherited sockets or threads
    with ctx.Pool(processes=workers or os.cpu_count() or 1, initializer=_worker_init,
                  initargs=(os.getpid(),)) as pool:
        for sp, e in zip(specs, pool.imap(fn or run_one, specs)):
            out.append(e)
            if on_result is not None:
                on_result(sp, e)
            bar.advance(1)
    bar.close()
    return out


def run_ray(specs: list[dict], address: str | None = None, on_result=None) -> list[dict]:
    """Every spec as a Ray task on the cluster at ``address`` (a local instance when None);
    ``on_result(spec, entry)`` is called as each one finishes."""
    import ray
    started = False
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        task = ray.remote(run_one)
        refs = [task.remote(s) for s in specs]
        bar = _progress(len(refs))
        pending = list(refs)
        spec_of = dict(zip(refs, specs))
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            if on_result is not None:
                for ref in done:
                    on_result(spec_of[ref], ray.get(ref))
            bar.advance(len(done))
        bar.close()
        return ray.get(refs)
    finally:
        if started:
            ray.shutdown()


def _run_campaign(specs: list[dict], a) -> tuple[list[dict], int]:
    """Every spec's entry (spec order) and how many were flown now; with ``--checkpoint`` only the
    specs the file lacks are flown, each appended as it finishes."""
    from harness.checkpoint import Checkpoint
    ck = Checkpoint(a.checkpoint) if a.checkpoint else None
    todo = ck.pending(specs) if ck else specs
    if ck:
        print(f"checkpoint {a.checkpoint}: {len(specs) - len(todo)} of {len(specs)} runs held, "
              f"{len(todo)} to fly" + (f"; {ck.stale} stale (made by other code), not reused" if ck.stale else "")
              + (f"; {ck.skipped_lines} unreadable lines skipped" if ck.skipped_lines else ""),
              file=sys.stderr)
    try:
        run = run_local if a.engine == "local" else run_ray
        kw = {"workers": a.workers} if a.engine == "local" else {"address": a.address}
        new = run(todo, on_result=ck.add if ck else None, **kw) if todo else []
    finally:
        if ck:
            ck.close()
    return (ck.entries(specs) if ck else new), len(todo)


def main(argv: list[str] | None = None) -> int:
    """``companion sweep``: the campaign; SIGTERM / SIGINT stop it (workers terminated, checkpoint
    closed) with a one-line message and exit code 128 + the signal's number."""
    from mavlink_defs.proc import Stopped, stop_on_signals
    stop_on_signals()
    try:
        return _main(argv)
    except Stopped as e:
        return _stopped(e)


def _stopped(e, checkpoint: str | None = None) -> int:
    """The one-line report of a campaign stopped by a signal; its exit code."""
    kept = f"; {checkpoint} holds the finished runs, the same command resumes" if checkpoint else ""
    print(f"companion sweep: stopped by {e.name}{kept}", file=sys.stderr)
    return e.exit_code


def _parser():
    from mavlink_defs import cliargs
    ap = cliargs.ArgumentParser(prog="companion sweep", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="delivery", help="bundled scenario name or TOML path (default: %(default)s)")
    ap.add_argument("--runs", type=int, default=20, help="paired draws; every controller flies each (default: %(default)s)")
    ap.add_argument("--engine", choices=("local", "ray"), default="local",
                    help="local process pool or Ray tasks; same runs either way (default: %(default)s)")
    ap.add_argument("--address", default=None, help="Ray cluster address (default: start a local Ray)")
    ap.add_argument("--controllers", default="hgdo-nn-afsmc,rfbl,nftsmc",
                    help="comma-separated names or package.module:Class (default: %(default)s)")
    ap.add_argument("--mode", choices=("actuator", "attitude"), default="actuator", help="control mode (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=1, help="campaign seed, every draw derives from it (default: %(default)s)")
    ap.add_argument("--duration", type=float, default=None, help="spiral length override [s] (default: the trajectory's)")
    ap.add_argument("--workers", type=int, default=None, help="local engine: processes (default: all cores)")
    ap.add_argument("--around", choices=("nominal", "scenario"), default="nominal",
                    help="plant spread about the vehicle file (nominal) or the scenario's declared factors "
                         "(default: %(default)s)")
    ap.add_argument("--json", dest="json_path", default=None, metavar="PATH",
                    help="write runs, summary and paired improvements as JSON (default: none)")
    ap.add_argument("--checkpoint", default=None, metavar="PATH",
                    help="JSON-lines file of finished runs: appended as each run ends, and runs it "
                         "already holds are not flown again (resume a campaign, or grow it with a "
                         "larger --runs) (default: none)")
    return ap


def _check_args(a) -> list[str]:
    """The controllers to fly; a ``ValueError`` names what is wrong before any flight."""
    if a.runs < 1:
        raise ValueError("--runs must be at least 1")
    controllers = [c.strip() for c in a.controllers.split(",") if c.strip()]
    from companion.control.registry import spec
    [spec(c) for c in controllers]     # built-in, package.module:Class or entry point
    if a.json_path:
        from companion.errors import CompanionError
        from companion.flight_record import check_output_path
        try:
            check_output_path(a.json_path, "--json")        # before the campaign, not after it
        except CompanionError as e:
            raise ValueError(str(e)) from None
    return controllers


def _print_results(summary: dict, pair: dict, yaw: dict) -> None:
    """The campaign tables: spiral RMSE per controller, paired improvements, the yaw-load table."""
    print(f"{'controller':<24} {'median':>8} {'p95':>8} {'worst':>8}  crashed  fly-away   (spiral 3-D RMSE, truth, m)")
    for c, s in summary.items():
        r = s["spiral_rmse_m"]
        f = (lambda x: f"{x:8.4f}" if x is not None else f"{'-':>8}")
        print(f"{c:<24} {f(r['median'])} {f(r['p95'])} {f(r['worst'])}  {s['crashed']:7d}  {s['fly_away']:8d}")
    from harness.paired import fmt_ci
    for c, v in pair.items():
        print(f"hgdo-nn-afsmc vs {c:<12} improvement {fmt_ci(v['improvement_pct'], unit=' %')} "
              f"(median, bootstrap 95 % CI, {v['improvement_pct']['n']} paired draws)")
    from harness.yaw_budget import format_table
    print("\n".join(format_table(yaw)) + "   (harness.yaw_budget: post-release yaw load)")


def _main(argv: list[str] | None) -> int:
    from mavlink_defs.proc import Stopped
    a = _parser().parse_args(argv)
    try:
        controllers = _check_args(a)
    except ValueError as e:
        print(f"companion sweep: {e}", file=sys.stderr)
        return 2
    specs = make_specs(a.scenario, a.runs, a.seed, controllers, a.mode, a.duration, a.around)
    t0 = time.monotonic()
    try:
        runs, flown = _run_campaign(specs, a)
    except Stopped as e:
        return _stopped(e, a.checkpoint)
    except OSError as e:
        print(f"companion sweep: {e.filename or a.checkpoint}: {e.strerror or e}", file=sys.stderr)
        return 2
    wall = time.monotonic() - t0
    runs.sort(key=lambda e: (e["run"], e["controller"]))
    summary = summarize(runs)
    pair = paired(runs) if "hgdo-nn-afsmc" in controllers else {}
    from harness.yaw_budget import load_table
    yaw = load_table(runs, a.scenario, a.around)
    print(f"{a.runs} draws x {len(controllers)} controllers, {a.scenario} / {a.mode}, engine {a.engine}: "
          f"{flown} flights in {wall:.1f} s ({flown / max(wall, 1e-9):.2f} flights/s)"
          + (f", {len(specs) - flown} from the checkpoint" if flown < len(specs) else ""))
    _print_results(summary, pair, yaw)
    if a.json_path:
        from mavlink_defs.cliargs import write_json
        write_json(a.json_path, {
            "runs": runs, "summary": summary, "paired": pair, "metrics_source": "truth", "yaw_load": yaw,
            "scenario": a.scenario, "mode": a.mode, "seed": a.seed, "n_draws": a.runs, "duration": a.duration,
            "timing": {"engine": a.engine, "wall_s": wall, "flights": flown,
                       "flights_per_s": flown / max(wall, 1e-9), "from_checkpoint": len(specs) - flown}})
    return 0


if __name__ == "__main__":
    sys.exit(main())
