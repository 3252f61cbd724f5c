"""Benchmark: the companion's resident memory over one long flight (glue: processes, /proc).

    python -m companion.flight_memory --scenario paper --duration 600 [--log PATH]

Runs ``companion fly`` (which starts the bundled SITL) and samples the companion process's
VmRSS and the SITL's every ``--every`` s from /proc; prints one JSON line: peak and final RSS [MB]
of each, the companion's VmHWM (its true peak, read until it exits: the post-flight metrics are
inside), steps flown, and each one's RSS at 25/50/75 % of the wall time (flat memory: these stay
close). The SITL's samples are those while it ran (the companion stops it before its metrics).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["main", "measure", "rss_mb"]


def rss_mb(pid: int, field: str = "VmRSS") -> float | None:
    """VmRSS (or another /proc status ``field``, e.g. VmHWM, the peak) of ``pid`` [MB], None once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError):
        return None
    return None


def _children(pid: int) -> list[int]:
    try:
        return [int(k) for k in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _sample(proc: subprocess.Popen, every_s: float, hwm: list[float]) -> tuple[list[float], list[float]]:
    """RSS samples [MB] of the companion and its SITL until the companion exits; its last VmHWM
    reading (the peak, post-flight metrics included) is appended to ``hwm``."""
    comp, sitl = [], []
    while proc.poll() is None:
        r = rss_mb(proc.pid)
        if r is not None:
            comp.append(r)
        h = rss_mb(proc.pid, "VmHWM")
        if h is not None:
            hwm[:] = [h]
        kids = [rss_mb(k) for k in _children(proc.pid)]
        sitl.append(max([k for k in kids if k is not None], default=0.0))
        time.sleep(every_s)
    return comp, sitl


def _quartiles(x: list[float]) -> list[float]:
    """The samples at 25, 50 and 75 % of the wall time [MB] (flat memory: these stay close)."""
    return [round(x[int(f * (len(x) - 1))], 1) for f in (0.25, 0.5, 0.75)] if x else []


def measure(scenario: str = "paper", duration: float = 600.0, mode: str | None = None, log: str = "none",
            every: float = 0.1, extra_args: tuple[str, ...] = ()) -> dict:
    """One ``companion fly`` flight of ``duration`` s of sim time, its memory sampled (module doc);
    the JSON dict ``main`` prints, or {"error": ...} when the companion exited at once."""
    with tempfile.TemporaryDirectory(prefix="flight-memory-") as d:
        out = Path(d) / "r.json"
        cmd = [sys.executable, "-m", "companion", "fly", "--scenario", scenario, "--duration",
               str(duration), "--quiet", "--log", log, "--json", str(out), *extra_args]
        if mode:
            cmd += ["--mode", mode]
        t0 = time.monotonic()
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        hwm: list[float] = []
        comp, sitl = _sample(proc, every, hwm)
        err = proc.stderr.read().decode(errors="replace").strip()
        res = json.loads(out.read_text()) if out.exists() else {}
    if not comp:
        return {"error": f"the companion exited at once: {err[-300:]}"}
    sitl = [x for x in sitl if x > 0.0] or [0.0]         # the samples while the SITL ran
    return {"scenario": scenario, "duration_s": duration, "steps": res.get("steps"),
            "completed": res.get("completed"), "wall_s": round(time.monotonic() - t0, 1),
            "companion_rss_peak_mb": round(max(comp), 1),
            "companion_vmhwm_mb": round(hwm[0], 1) if hwm else None, "companion_rss_final_mb": round(comp[-1], 1),
            "companion_rss_quartiles_mb": _quartiles(comp),
            "sitl_rss_peak_mb": round(max(sitl), 1), "sitl_rss_final_mb": round(sitl[-1], 1),
            "sitl_rss_quartiles_mb": _quartiles(sitl), "exit": proc.returncode,
            "error": err.splitlines()[-1] if err else None}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m companion.flight_memory", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--mode", default=None)
    ap.add_argument("--duration", type=float, default=600.0, help="s of sim time of the flight")
    ap.add_argument("--log", default="none", help="recording path, or none")
    ap.add_argument("--every", type=float, default=0.1, help="wall s between RSS samples")
    args = ap.parse_args(argv)
    r = measure(args.scenario, args.duration, args.mode, args.log, args.every)
    if "steps" not in r:
        print(f"flight_memory: {r['error']}", file=sys.stderr)
        return 1
    print(json.dumps(r))
    return 0 if r["exit"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
