"""Acceptance flights over UDP and their measured bounds (issue 15, item 6).

``python -m harness.acceptance --measure [--only NAME] [--bounds PATH]`` flies each acceptance
flight as a user would (``companion fly`` starting the bundled SITL, lockstep, fixed seed,
recorded), prints what it measured and writes the bounds file the acceptance tests
(tests/acceptance/) read: every quantity must lie within [measured / FACTOR, FACTOR × measured].
The upper side catches a controller or observer that got worse; the lower side catches physics
that went missing (no disturbance, no wind, no battery sag make the flight *too* good or the
observer see too little). Re-run it after a deliberate physics or controller change; never edit
the file by hand.

Quantities (metrics phase: the spiral on missions, else the flight), all from truth:
- ``truth.<axis>.mae|rmse``: the result's ``truth`` block (shared contract), or, when the
  result has none yet, the recording's truth channel against the reference / filtered command;
- ``steady.<axis>.mae|rmse``: the recording's truth from STEADY_SKIP_S into the phase on
  (the paper's whole-run numbers are dominated by the initial 0.5 m transient);
- ``hgdo.d1_rmse``: HGDO d̂1 vs δa/m_true (paper scenario: Remark 10's lumped disturbance);
- ``dhat1.<x|y|z>.rms``: RMS of d̂1 per axis (what the observer sees: disturbance, wind, mismatch);
- ``dhat1_resid.<x|y>.mean`` (delivery): mean of d̂1 − δa/m_true, the wind's drag the observer sees;
- ``beta_hat1.max|min``: largest and smallest β̂1 (eq. 35); ``battery.sag_v``: first minus lowest pack
  voltage; ``battery.r_fit_ohm``: the pack resistance the flight's voltage and current imply.
"""

from __future__ import annotations

from mavlink_defs.recording import topic_names
import argparse
import datetime as _dt
import json
import subprocess
import sys
import tempfile
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mavlink_defs.timebase import NS_PER_S

__all__ = [
    "BOUNDS",
    "FACTOR",
    "FLIGHTS",
    "Flight",
    "analyse",
    "check_bounds",
    "fly",
    "load_bounds",
    "main",
    "recording_truth",
]

FACTOR = 1.5
BOUNDS = Path(__file__).resolve().parents[1] / "tests" / "data" / "acceptance_bounds.toml"
AXES = ("x", "y", "z", "roll", "pitch", "yaw")
SEED = 1
FLY_TIMEOUT_S = 900.0
# measured and printed, not banded: β̂ ≥ 0 is asserted as a property; lockstep timeouts (the SITL
# free-ran because a setpoint took > 1 s of wall time, a heavily loaded machine) explain a run that
# differs from the measured one
UNBANDED = ("beta_hat1.min", "lockstep_timeouts")
STEADY_SKIP_S = 5.0        # s of the metrics phase left out of the ``steady.*`` quantities


@dataclass(frozen=True)
class Flight:
    """One acceptance flight: scenario, mode, spiral duration [s] (None: the scenario's)."""
    name: str
    scenario: str
    mode: str
    duration: float | None = None


FLIGHTS = {f.name: f for f in (
    Flight("paper", "paper", "actuator", 20.0),
    Flight("delivery-actuator", "delivery", "actuator"),
    Flight("delivery-attitude", "delivery", "attitude"),
)}


def fly(f: Flight, workdir: Path, seed: int = SEED) -> tuple[dict, Path]:
    """Fly ``f`` with ``companion fly`` over loopback UDP (lockstep, recorded); (result JSON, log)."""
    out, log = workdir / f"{f.name}.json", workdir / f"{f.name}.mcap"
    cmd = [sys.executable, "-m", "companion", "fly", "--scenario", f.scenario, "--mode", f.mode,
           "--seed", str(seed), "--quiet", "--json", str(out), "--log", str(log)]
    if f.duration is not None:
        cmd += ["--duration", repr(f.duration)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=FLY_TIMEOUT_S)
    if p.returncode != 0 or not out.exists():
        raise RuntimeError(f"{f.name}: companion fly exited {p.returncode}: {p.stderr.strip()[-800:]}")
    return json.loads(out.read_text()), log


def _series(log: Path) -> dict:
    """Arrays from the recording, keyed by FC time [ns]: truth (50 Hz), samples and internals (per step)."""
    from mavlink_defs.frames import enu_from_ned, euler_from_quat, q_enu_flu_from_ned_frd
    from mavlink_defs.recording.reader import iter_json
    tr = [(t, d) for t, _, d in iter_json(log, topic_names.SITL_TRUTH)]
    sm = [(t, d) for t, _, d in iter_json(log, topic_names.COMPANION_SAMPLE)]
    ix = [d for _, _, d in iter_json(log, topic_names.COMPANION_INTERNALS)]
    if not tr or not sm or len(ix) != len(sm):
        raise RuntimeError(f"{log}: no truth channel or samples/internals do not pair up")
    return {
        "t_tr": np.array([t for t, _ in tr]), "t_sm": np.array([t for t, _ in sm]),
        "p": np.array([enu_from_ned(d["p_ned"]) for _, d in tr]),
        "eu": np.array([euler_from_quat(q_enu_flu_from_ned_frd(d["q"])) for _, d in tr]),
        "d1": np.array([enu_from_ned(d["force_dist_ned"]) / d["mass"] for _, d in tr]),
        "vbat": np.array([d["battery_v"] for _, d in tr]),
        "ibat": np.array([d["battery_a"] for _, d in tr]),
        "soc": np.array([d["battery_soc"] for _, d in tr]),
        "phase": np.array([d["phase"] for _, d in sm]),
        "p_d": np.array([d["p_d"] for _, d in sm]),
        # the attitude command the attitude loop tracks (recorded as euler_cmd; older files: the filter's)
        "eu_d": np.array([d.get("euler_cmd", x.get("euler_d_filt", x["euler_d"])) for (_, d), x in zip(sm, ix)]),
        "dhat1": np.array([x["d_hat1"] for x in ix]),
        "beta1": np.array([x["beta_hat1"] for x in ix]),
    }


def _metrics_phase(s: dict) -> np.ndarray:
    ph = s["phase"]
    return ph == "spiral" if ("takeoff" in set(ph) and "spiral" in set(ph)) else np.ones(len(ph), bool)


def recording_truth(s: dict, skip_s: float = 0.0) -> tuple[dict, np.ndarray, np.ndarray]:
    """Truth errors per axis over the metrics phase at the truth rate; (axes, truth rows, sample rows).

    Each truth row is paired with the controller step that answered that state (zero-order hold:
    the latest sample at or before it); attitude against the filtered command. ``skip_s``: leave
    out the first seconds of the phase (the initial transient)."""
    sel = _metrics_phase(s)
    t0, t1 = s["t_sm"][sel][0] + int(skip_s * NS_PER_S), s["t_sm"][sel][-1]
    rows = np.nonzero((s["t_tr"] >= t0) & (s["t_tr"] <= t1))[0]
    k = np.searchsorted(s["t_sm"], s["t_tr"][rows], side="right") - 1
    keep = sel[k]
    rows, k = rows[keep], k[keep]
    e = np.hstack([s["p"][rows] - s["p_d"][k], s["eu"][rows] - s["eu_d"][k]])
    e[:, 5] = (e[:, 5] + np.pi) % (2 * np.pi) - np.pi
    axes = {a: {"mae": float(np.mean(np.abs(e[:, i]))), "rmse": float(np.sqrt(np.mean(e[:, i] ** 2)))}
            for i, a in enumerate(AXES)}
    return axes, rows, k


def analyse(f: Flight, result: dict, log: Path) -> dict[str, float]:
    """The measured quantities of one flight (see the module docstring), flat ``name → value``."""
    s = _series(log)
    rec, rows, k = recording_truth(s)
    truth = result.get("truth") or rec
    out: dict[str, float] = {}
    for a in AXES:
        for q in ("mae", "rmse"):
            out[f"truth.{a}.{q}"] = float(truth[a][q])
    steady, _, _ = recording_truth(s, STEADY_SKIP_S)
    for a in AXES:
        for q in ("mae", "rmse"):
            out[f"steady.{a}.{q}"] = steady[a][q]
    sel = _metrics_phase(s)
    for i, a in enumerate(("x", "y", "z")):
        out[f"dhat1.{a}.rms"] = float(np.sqrt(np.mean(s["dhat1"][sel, i] ** 2)))
    out["beta_hat1.max"] = float(np.max(s["beta1"]))
    out["beta_hat1.min"] = float(np.min(s["beta1"]))     # eq. 35 from β̂(0) = 0 keeps β̂ ≥ 0
    out["lockstep_timeouts"] = float(lockstep_timeouts(log))
    if f.scenario == "paper":
        out["hgdo.d1_rmse"] = float(np.sqrt(np.mean(np.sum((s["dhat1"][k] - s["d1"][rows]) ** 2, axis=1))))
    if f.scenario == "delivery":
        # what the observer sees beyond the scheduled δa/m: wind drag (and model mismatch), signed mean
        resid = s["dhat1"][k] - s["d1"][rows]
        out["dhat1_resid.x.mean"], out["dhat1_resid.y.mean"] = (float(x) for x in resid[:, :2].mean(axis=0))
        out["battery.sag_v"] = float(s["vbat"][0] - np.min(s["vbat"]))
        out["battery.r_fit_ohm"] = battery_resistance(s["vbat"], s["ibat"], s["soc"])
    return out


def lockstep_timeouts(log: Path) -> int:
    """How often the SITL stopped waiting for an answering setpoint (its STATUSTEXT warnings)."""
    from mavlink_defs.recording.reader import iter_json
    n = 0
    for _, _, d in iter_json(log, "/mavlink/sitl/STATUSTEXT"):
        if "free-running" in str(d.get("text", "")):
            n += 1
    return n


def battery_resistance(v, i, soc) -> float:
    """Pack resistance [Ω] seen in the flight: least squares v = a + b·soc − R·i (the open-circuit
    curve is close to linear over the few % of charge one flight uses); 0 for a pack that does not sag."""
    a = np.column_stack([np.ones_like(v), soc, -np.asarray(i)])
    coef, *_ = np.linalg.lstsq(a, np.asarray(v), rcond=None)
    return float(coef[2])


def recording_cross_check(result: dict, log: Path) -> dict[str, tuple[float, float]]:
    """(result, recording) truth RMSE per axis where they differ by > 10 % + 1 mm/mrad (empty: agree)."""
    if not result.get("truth"):
        return {}
    rec, _, _ = recording_truth(_series(log))
    bad = {}
    for a in AXES:
        x, y = float(result["truth"][a]["rmse"]), rec[a]["rmse"]
        if abs(x - y) > 0.1 * y + 1e-3:
            bad[a] = (x, y)
    return bad


def load_bounds(path: Path = BOUNDS) -> dict:
    """The bounds file: ``{flight: {"measured": {...}, "lower": {...}, "upper": {...}}}`` plus ``meta``."""
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def check_bounds(name: str, got: dict[str, float], bounds: dict) -> list[str]:
    """One line per quantity of flight ``name`` outside its bounds (or missing)."""
    b = bounds["flights"][name]
    bad = []
    for q, lo in b["lower"].items():
        hi = b["upper"][q]
        v = got.get(q)
        if v is None or not (lo <= v <= hi):
            bad.append(f"{name}: {q} = {v} outside [{lo:.6g}, {hi:.6g}] (measured {b['measured'][q]:.6g})")
    if bad and got.get("lockstep_timeouts"):
        bad.append(f"{name}: note: {got['lockstep_timeouts']:.0f} lockstep timeouts (overloaded machine)")
    return bad


def _toml_table(name: str, d: dict[str, float]) -> list[str]:
    return [f"[{name}]"] + [f'"{k}" = {v!r}' for k, v in d.items()] + [""]


def write_bounds(measured: dict[str, dict[str, float]], path: Path, command: str,
                 flown_on: dict[str, str] | None = None) -> None:
    """Write the bounds file (header: command, seed, date, factor; per flight the date it was flown,
    ``flown_on[name]`` for flights kept from an earlier file, else now)."""
    date = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    flown_on = flown_on or {}
    lines = ["# Acceptance bounds, measured. Written by the command below; regenerate, never edit by hand.",
             f"# Every quantity must lie within [measured / {FACTOR:g}, {FACTOR:g} × measured] (swapped if < 0).", "",
             "[meta]", f"command = {command!r}", f"seed = {SEED}", f'date = "{date}"', f"factor = {FACTOR!r}", ""]
    for name, got in measured.items():
        f = FLIGHTS[name]
        got = {k: v for k, v in got.items() if k not in UNBANDED}
        lines += [f"[flights.{name}]", f'scenario = "{f.scenario}"', f'mode = "{f.mode}"',
                  f'flown_on = "{flown_on.get(name, date)}"',
                  f"duration = {f.duration!r}" if f.duration is not None else "# duration: the scenario's", ""]
        lines += _toml_table(f"flights.{name}.measured", got)
        lines += _toml_table(f"flights.{name}.lower", {k: min(v / FACTOR, v * FACTOR) for k, v in got.items()})
        lines += _toml_table(f"flights.{name}.upper", {k: max(v / FACTOR, v * FACTOR) for k, v in got.items()})
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines), encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    """``--measure``: fly, print the measured quantities, write the bounds file."""
    ap = argparse.ArgumentParser(prog="python -m harness.acceptance")
    ap.add_argument("--measure", action="store_true", help="fly and write the bounds file")
    ap.add_argument("--only", action="append", choices=sorted(FLIGHTS), help="this flight only (repeatable)")
    ap.add_argument("--bounds", default=str(BOUNDS), help="bounds file to write")
    a = ap.parse_args(argv)
    if not a.measure:
        ap.print_help()
        return 2
    names = a.only or list(FLIGHTS)
    path = Path(a.bounds)
    measured: dict[str, dict[str, float]] = {}
    flown_on: dict[str, str] = {}
    if a.only and path.exists():        # keep the other flights' measured values (and when they flew)
        old = load_bounds(path)
        for n, b in old["flights"].items():
            if n in FLIGHTS and n not in names:
                measured[n] = dict(b["measured"])
                flown_on[n] = b.get("flown_on", old["meta"]["date"])
    with tempfile.TemporaryDirectory(prefix="acceptance-") as tmp:
        for n in names:
            try:
                result, log = fly(FLIGHTS[n], Path(tmp))
                measured[n] = analyse(FLIGHTS[n], result, log)
            except (RuntimeError, subprocess.TimeoutExpired) as e:
                print(f"error: {e}", file=sys.stderr)
                return 1
            src = "truth (result)" if result.get("truth") else "truth (recording's /sitl/truth)"
            print(f"{n} [{src}]: completed={result['completed']}")
            for q, v in measured[n].items():
                print(f"  {q:22s} {v:.6g}")
    measured = {n: measured[n] for n in FLIGHTS if n in measured}
    cmd = "python -m harness.acceptance --measure" + "".join(f" --only {n}" for n in (a.only or []))
    write_bounds(measured, path, cmd, flown_on)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
