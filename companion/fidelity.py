"""``companion fidelity``: the same flights on PX4 SIH and on the bundled SITL, side by side (glue).

Each side flies (1) the companion's mission in attitude mode (``companion fly --mode attitude``,
spiral-phase RMSE per axis against the FC's estimate and against ground truth) and (2) the
OFFBOARD attitude probe of :mod:`companion.fidelity_probe` (roll/pitch/yaw steps, hover thrust,
thrust → acceleration, latency). PX4 runs in real time on its own clock (``tools/px4/px4sitl.py``,
in its own network namespace when root); the bundled SITL in lockstep. Without ``--peer`` the
PX4 side is the recorded reference ``companion/data/fidelity/px4_sih.mcap``.

JSON: ``{"peer": side, "sitl": side, "ratio": {...}}``; a side has ``rmse`` (``truth`` and
``estimate``, per axis), ``steps`` (per axis: rise_s, overshoot, settling_s, latency_s, from
truth when the side has it), ``steps_estimate``, ``hover_thrust``, ``thrust_gain``; ``ratio`` is
SITL / PX4 for each figure (``x`` … ``yaw``, ``xyz``, ``roll_rise``, ``roll_overshoot``, …);
``ratio_steps_estimate`` the same step ratios on the FC's estimate (a 0.15 rad step's overshoot
on truth moves by the estimator's tilt drift during the step: a few mrad are a few per cent).
"""

from __future__ import annotations

from mavlink_defs.recording import topic_names
import argparse
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from companion.errors import CompanionError
from mavlink_defs import cliargs
from mavlink_defs.proc import stop_process
from mavlink_defs.timebase import s_from_ns

__all__ = ["REFERENCE", "compare", "main", "side_metrics"]

REFERENCE = Path(__file__).parent / "data" / "fidelity" / "px4_sih.mcap"
REFERENCES = [REFERENCE] + sorted(set(REFERENCE.parent.glob("px4_sih-*.mcap")))  # recorded PX4 flights (default PX4 side)
SPREAD_KEYS = tuple(f"rmse.truth.{a}" for a in ("x", "y", "z", "xyz", "yaw")) + tuple(
    f"steps.{a}.{k}" for a in ("roll", "pitch", "yaw") for k in ("rise_s", "overshoot", "latency_s")) + ("hover_thrust",)
REPO = Path(__file__).resolve().parents[1]
STEP_KEYS = ("rise_s", "overshoot", "settling_s", "latency_s")
FLY_TIMEOUT_S = 600.0
SITL_START_TIMEOUT_S = 300.0    # s of wall time for the bundled SITL's first heartbeat
# wall s the companion waits for a state from our lockstep SITL (``fly --state-timeout``): the SITL is
# ours and waits for us (its lockstep timeout is 60 s), so a loaded machine that starves it for a
# second (1.07 s seen at load 10) must not end the comparison; a dead SITL still ends it
SITL_STATE_TIMEOUT_S = 10.0


def _fly_cmd(scenario: str, log: Path, js: Path, connect: str, realtime: bool, gains: str | None) -> list[str]:
    """``companion fly`` in attitude mode against ``connect`` (a lockstep SITL paces itself), with
    ``gains`` (name or path; None: the scenario's)."""
    cmd = [sys.executable, "-m", "companion", "fly", "--scenario", scenario, "--mode", "attitude",
           "--log", str(log), "--json", str(js), "--quiet", "--connect", connect]
    cmd += ["--gains", gains] if gains else []
    return cmd + (["--realtime"] if realtime else ["--state-timeout", f"{SITL_STATE_TIMEOUT_S:g}"])


def _run_fly(cmd: list[str], what: str) -> None:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])))
    with subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True, env=env) as p:
        try:
            out, err = p.communicate(timeout=FLY_TIMEOUT_S)
        except BaseException:       # a time-out or our own SIGTERM: SIGTERM it too, so it finishes its files
            stop_process(p)
            raise
    if p.returncode != 0:
        tail = (err.strip() or out.strip()).splitlines()[-3:]
        raise CompanionError(f"{what}: companion fly failed: {' | '.join(tail)}")


def _start_sitl(sc, seed: int | None, record: Path):
    """The bundled SITL in lockstep on a free port, once its heartbeat arrives (bounded, clear message).

    Started here rather than by ``companion fly`` so that a slow start (its kernels compile at
    import; minutes on a loaded machine) is waited for as long as ``SITL_START_TIMEOUT_S``.
    """
    import time

    from companion.flight_launch import Sitl as _Sitl
    from mavlink_defs.mav import connect, mav
    from mavlink_defs.proc import free_udp_port
    port = free_udp_port()
    conn = connect(f"udpin:127.0.0.1:{port}", source_system=1, source_component=mav.MAV_COMP_ID_ONBOARD_COMPUTER)
    sitl = _Sitl(sc, port, True, sc.run.seed if seed is None else seed, str(record))
    deadline = time.monotonic() + SITL_START_TIMEOUT_S
    try:
        while conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5) is None:
            if not sitl.alive() or time.monotonic() > deadline:
                sitl.stop()
                last = (sitl.stderr_text().strip().splitlines() or ["no heartbeat"])[-1]
                raise CompanionError(f"our SITL did not start within {SITL_START_TIMEOUT_S:.0f} s: {last}")
    finally:
        conn.close()
    return sitl, f"udpin:127.0.0.1:{port}"


def _sitl_side(scenario: str, seed: int | None, work: Path, gains: str | None = None) -> dict:
    """The bundled SITL in lockstep: the mission flight, then the probe (truth from its recordings)."""
    from companion.fidelity_data import attach_truth, spiral_from_recording
    from companion.fidelity_probe import fly_probe
    from companion.link.client import MavlinkClient
    from mavlink_defs.frames import euler_from_quat
    from mavlink_defs.recording.reader import iter_json
    from mavlink_defs.scenario import load_scenario
    sc = load_scenario(scenario)
    log, truth_log, probe_log = work / "sitl-mission.mcap", work / "sitl-mission-truth.mcap", work / "sitl-probe.mcap"
    sitl, url = _start_sitl(sc, seed, truth_log)
    try:
        _run_fly(_fly_cmd(scenario, log, work / "sitl-mission.json", url, False, gains), "our SITL")
    finally:
        sitl.stop()
    sitl, url = _start_sitl(sc, seed, probe_log)
    client = MavlinkClient(url)
    try:
        res = fly_probe(client)
    finally:
        client.close()
        sitl.stop()
    tt, qq = [], []
    for t_ns, _, d in iter_json(probe_log, topic_names.SITL_TRUTH):
        tt.append(s_from_ns(t_ns) - res["t_off"])
        qq.append(euler_from_quat(d["q"]))        # NED/FRD, as the probe
    probe = attach_truth(res["probe"], np.array(tt), np.array(qq))
    return {"spiral": spiral_from_recording(log, truth_log), "probe": probe, "events": res["events"],
            "meta": {"peer": "bundled SITL", "scenario": scenario, "clock": "lockstep", "gains": gains}}


def _px4_tools():
    sys.path.insert(0, str(REPO))
    try:
        from tools.px4 import px4sitl
    except ImportError as e:
        raise CompanionError(f"--peer px4 needs tools/px4/px4sitl.py from the repository ({e})") from None
    return px4sitl


def _px4_side(px4_bin: str, scenario: str, work: Path, gains: str | None = None) -> dict:
    """PX4 SIH in real time: the mission flight, then the probe on a fresh PX4 (truth: HIL_STATE_QUATERNION)."""
    from companion.fidelity_data import attach_truth, spiral_from_recording
    from companion.fidelity_probe import fly_probe
    from companion.link.client import MavlinkClient
    px = _px4_tools()
    ns = px.netns_available()
    log = work / "px4-mission.mcap"
    try:
        with px.Px4Sitl(px4_bin, netns=ns, params=dict(px.DELIVERY_SIH_PARAMS)) as p:
            px.prepare(p)
            _run_fly(p.wrap(_fly_cmd(scenario, log, work / "px4-mission.json", p.url, True, gains)), "PX4 SIH")
        with px.Px4Sitl(px4_bin, netns=ns, params=dict(px.DELIVERY_SIH_PARAMS)) as p:
            px.prepare(p)
            with px.in_netns(p.ns_name):
                client = MavlinkClient(p.url, target=(p.sysid, 1))
            try:
                res = fly_probe(client)
            finally:
                client.close()
    except px.Px4Error as e:
        raise CompanionError(str(e).splitlines()[0]) from None
    probe = attach_truth(res["probe"], res["truth"]["t"], res["truth"]["euler"])
    return {"spiral": spiral_from_recording(log), "probe": probe, "events": res["events"],
            "meta": {"peer": "PX4 SIH", "px4_bin": str(px4_bin), "scenario": scenario, "clock": "real time",
                     "gains": gains,
                     "sih_params": px.DELIVERY_SIH_PARAMS, "netns": ns}}


def _finite(x):
    return x if isinstance(x, (int, float)) and math.isfinite(x) else None


def side_metrics(side: dict) -> dict:
    """The figures of one side (see the module docstring); non-finite values are None."""
    from companion.fidelity_metrics import probe_metrics, spiral_rmse
    has_truth = bool(np.any(np.isfinite(np.asarray(side["probe"]["euler_true"], dtype=float))))
    est = probe_metrics(side["probe"], side["events"], "euler")
    tru = probe_metrics(side["probe"], side["events"], "euler_true") if has_truth else None
    steps = tru or est
    clean = lambda d: {ax: {k: _finite(v[k]) for k in STEP_KEYS} for ax, v in d.items() if ax in
                       ("roll", "pitch", "yaw")}
    rm_t, rm_e = spiral_rmse(side["spiral"], truth=True), spiral_rmse(side["spiral"], truth=False)
    return {"meta": side.get("meta", {}), "steps_source": "truth" if tru else "estimate",
            "rmse": {"truth": {k: _finite(v) for k, v in rm_t.items()},
                     "estimate": {k: _finite(v) for k, v in rm_e.items()}},
            "steps": clean(steps), "steps_estimate": clean(est),
            "hover_thrust": _finite(est["hover_thrust"]),
            "thrust_gain": _finite(est["thrust_map"]["thrust_gain"]),
            "thrust_points": est["thrust_map"]["points"]}


def _ratio(a, b):
    return a / b if a is not None and b not in (None, 0) else None


def compare(peer: dict, sitl: dict) -> dict:
    """``{"peer", "sitl", "ratio"}``: ratio = SITL / PX4 (truth RMSE when both sides have truth)."""
    ratio = {}
    src = "truth" if peer["rmse"]["truth"] and sitl["rmse"]["truth"] else "estimate"
    for k in ("x", "y", "z", "roll", "pitch", "yaw", "xyz"):
        ratio[k] = _ratio(sitl["rmse"][src].get(k), peer["rmse"][src].get(k))
    ratio.update(_step_ratios(peer["steps"], sitl["steps"]))
    for k in ("hover_thrust", "thrust_gain"):
        ratio[k] = _ratio(sitl[k], peer[k])
    return {"peer": peer, "sitl": sitl, "ratio": ratio, "rmse_source": src,
            "ratio_steps_estimate": _step_ratios(peer["steps_estimate"], sitl["steps_estimate"])}


def _step_ratios(peer: dict, sitl: dict) -> dict:
    """SITL / PX4 of each step figure, keyed ``roll_rise`` … ``yaw_latency``."""
    return {f"{ax}_{k.removesuffix('_s')}": _ratio(sitl[ax][k], peer[ax][k])
            for ax in ("roll", "pitch", "yaw") for k in STEP_KEYS}


def _fmt(v, unit: str = "") -> str:
    if v is None:
        return "—"
    return f"{v * 100:.1f} cm" if unit == "cm" else (f"{v:.3f}{unit}" if abs(v) < 100 else f"{v:.0f}{unit}")


def format_tables(res: dict) -> str:
    """Side-by-side text tables: spiral RMSE (truth and estimate), steps, thrust."""
    p, s, r = res["peer"], res["sitl"], res["ratio"]
    lines = [f"{'':24s} {'PX4 SIH':>12s} {'our SITL':>12s} {'SITL/PX4':>9s}"]
    for src in ("truth", "estimate"):
        lines.append(f"spiral RMSE vs reference, {src}")
        for k in ("x", "y", "z", "xyz", "roll", "pitch", "yaw"):
            u = "cm" if k in ("x", "y", "z", "xyz") else " rad"
            rr = _ratio(s["rmse"][src].get(k), p["rmse"][src].get(k))
            lines.append(f"  {k:22s} {_fmt(p['rmse'][src].get(k), u):>12s} {_fmt(s['rmse'][src].get(k), u):>12s} "
                         f"{_fmt(rr):>9s}")
    for title, steps, rr in ((f"attitude steps (PX4: {p['steps_source']}, SITL: {s['steps_source']})", "steps", r),
                             ("attitude steps, estimate (what the FC's loops see)", "steps_estimate",
                              res["ratio_steps_estimate"])):
        lines.append(title)
        for ax in ("roll", "pitch", "yaw"):
            for k in STEP_KEYS:
                key = f"{ax}_{k.removesuffix('_s')}"
                lines.append(f"  {key:22s} {_fmt(p[steps][ax][k]):>12s} {_fmt(s[steps][ax][k]):>12s} "
                             f"{_fmt(rr[key]):>9s}")
    lines.append("thrust")
    lines.append(f"  {'hover thrust [0..1]':22s} {_fmt(p['hover_thrust']):>12s} {_fmt(s['hover_thrust']):>12s} "
                 f"{_fmt(r['hover_thrust']):>9s}")
    lines.append(f"  {'d(a_up)/d(thrust) m/s²':22s} {_fmt(p['thrust_gain']):>12s} {_fmt(s['thrust_gain']):>12s} "
                 f"{_fmt(r['thrust_gain']):>9s}")
    return "\n".join(lines + _spread_lines(res))


def _spread_lines(res: dict) -> list[str]:
    """Min–max over each side's flights, when a side flew more than once (the figures above are medians)."""
    runs, sp = res.get("runs"), res.get("spread")
    if not runs or not sp or (runs["peer"] == 1 and len(runs["sitl_seeds"]) == 1):
        return []
    lines = [f"spread over flights (min – max; above: medians of {runs['peer']} PX4 flight(s), "
             f"{len(runs['sitl_seeds'])} SITL seed(s))"]
    for key in SPREAD_KEYS:
        u = "cm" if key.startswith("rmse") and not key.endswith("yaw") else ""
        cells = [f"{_fmt(sp[side][key][0], u)} – {_fmt(sp[side][key][1], u)}" for side in ("peer", "sitl")]
        lines.append(f"  {key:24s} {cells[0]:>22s} {cells[1]:>22s}")
    return lines


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="companion fidelity", description=__doc__.split("\n\n")[0])
    ap.add_argument("--peer", choices=("px4",), default=None,
                    help="fly PX4 SIH live (default: the recorded PX4 reference)")
    ap.add_argument("--px4-bin", default=os.environ.get("PX4_SITL_BIN"), metavar="PATH",
                    help="PX4 SITL binary for --peer px4 (default $PX4_SITL_BIN)")
    ap.add_argument("--scenario", default=None,
                    help="our side's scenario (default: px4_sih if bundled, else delivery)")
    ap.add_argument("--reference", action="append", default=None, metavar="MCAP",
                    help="a recorded PX4 flight; repeat for several (default: the bundled px4_sih*.mcap)")
    ap.add_argument("--save-reference", default=None, metavar="MCAP",
                    help="with --peer px4: write each PX4 flight as a reference (MCAP, MCAP-2 …)")
    ap.add_argument("--seed", type=cliargs.seed, default=None, help="our SITL's first seed (default: the scenario's)")
    ap.add_argument("--seeds", type=cliargs.positive_int, default=1, metavar="N",
                    help="flights per side: our SITL on N seeds, PX4 N times with --peer px4; "
                         "figures are medians (default: %(default)s)")
    ap.add_argument("--gains", default=None, metavar="NAME|PATH",
                    help="the companion's gains on both sides (default: the scenario's; the bundled "
                         "references were flown with those)")
    ap.add_argument("--json", dest="json_path", default=None, metavar="PATH",
                    help="write the comparison as JSON")
    ap.add_argument("--out", default=None, metavar="DIR", help="write PNG figures here")
    return ap


def _default_scenario() -> str:
    from mavlink_defs.config import ConfigError
    from mavlink_defs.scenario import load_scenario
    try:
        load_scenario("px4_sih")
        return "px4_sih"
    except (ConfigError, OSError, ValueError):
        return "delivery"


def _scenario_gains(scenario: str) -> str:
    """The gains name or path the scenario's ``[companion]`` table names."""
    from companion.config import load_companion_config
    from mavlink_defs.scenario import load_scenario
    return load_companion_config(load_scenario(scenario)).gains


def _seeds(scenario: str, seed: int | None, n: int) -> list[int]:
    """Our side's seeds: ``seed`` (default: the scenario's) and the next ``n - 1``."""
    from mavlink_defs.scenario import load_scenario
    base = load_scenario(scenario).run.seed if seed is None else seed
    return [base + i for i in range(n)]


def _peer_sides(args, scenario: str, work: Path) -> list[dict]:
    """The PX4 side: ``--seeds`` live flights (each saved with ``--save-reference``), or the references."""
    from companion.fidelity_data import load_side, save_side
    if args.peer != "px4":
        sides = [load_side(r) for r in (args.reference or REFERENCES)]
        default = _scenario_gains(scenario)
        flown = {s["meta"].get("gains") or default for s in sides}   # older files: the scenario's
        if flown != {args.gains}:
            raise CompanionError(f"the reference was flown with gains {', '.join(sorted(flown))}, not {args.gains}: "
                                 "fly PX4 live (--peer px4) with these gains")
        return sides
    if not args.px4_bin:
        raise CompanionError("--peer px4 needs --px4-bin PATH (or $PX4_SITL_BIN)")
    sides = []
    for i in range(args.seeds):
        (work / f"px4-{i}").mkdir()
        sides.append(_px4_side(args.px4_bin, scenario, work / f"px4-{i}", args.gains))
        if args.save_reference:
            save_side(_numbered(Path(args.save_reference), i), sides[-1])
    return sides


def _numbered(path: Path, i: int) -> Path:
    """``path`` for the first flight, ``stem-2.suffix`` … for the next."""
    return path if i == 0 else path.with_name(f"{path.stem}-{i + 1}{path.suffix}")


def run(args) -> dict:
    """Both sides, their figures and the comparison (see the module docstring); with several
    flights per side the figures are medians (``companion.fidelity_runs``)."""
    from companion.fidelity_runs import median_metrics, spread
    scenario = args.scenario or _default_scenario()
    args.gains = args.gains or _scenario_gains(scenario)
    seeds = _seeds(scenario, args.seed, args.seeds)
    with tempfile.TemporaryDirectory(prefix="fidelity-") as tmp:
        work = Path(tmp)
        peers = _peer_sides(args, scenario, work)
        sitls = []
        for s in seeds:
            (work / f"sitl-{s}").mkdir()
            sitls.append(_sitl_side(scenario, s, work / f"sitl-{s}", args.gains))
    runs = {"peer": [side_metrics(p) for p in peers], "sitl": [side_metrics(s) for s in sitls]}
    res = compare(median_metrics(runs["peer"]), median_metrics(runs["sitl"]))
    res["scenario"] = scenario
    res["gains"] = args.gains
    res["peer_source"] = "live" if args.peer else [str(r) for r in (args.reference or REFERENCES)]
    res["runs"] = {"peer": len(peers), "sitl_seeds": seeds}
    res["spread"] = {side: spread(v, SPREAD_KEYS) for side, v in runs.items()}
    if args.out:
        from companion.fidelity_plot import figures
        first = {"peer": runs["peer"][0], "sitl": runs["sitl"][0]}
        res["figures"] = [str(f) for f in figures({"peer": peers[0], "sitl": sitls[0]}, first, args.out)]
    return res


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from mavlink_defs.config import ConfigError
    from mavlink_defs.proc import Stopped, stop_on_signals
    from mavlink_defs.recording.errors import RecordingError
    stop_on_signals()               # SIGTERM unwinds like Ctrl-C: the peers are stopped on the way out
    try:
        res = run(args)
    except (CompanionError, ConfigError, RecordingError, OSError, ValueError, subprocess.TimeoutExpired) as e:
        print(f"companion fidelity: {e}", file=sys.stderr)
        return 1
    except Stopped as e:            # the peers were stopped on the way out (context managers, finally)
        print(f"companion fidelity: stopped by {e.name}", file=sys.stderr)
        return e.exit_code
    src = res["peer_source"] if isinstance(res["peer_source"], str) else ", ".join(map(str, res["peer_source"]))
    print(f"fidelity: {res['scenario']} on our SITL (lockstep, seeds {res['runs']['sitl_seeds']}) "
          f"vs PX4 SIH ({res['runs']['peer']} flight(s): {src})")
    print(format_tables(res))
    for f in res.get("figures", []):
        print(f"figure: {f}")
    if args.json_path:
        cliargs.write_json(args.json_path, res)
    return 0
