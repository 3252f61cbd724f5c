"""Yaw budget of a plant draw after the payload release: why actuator-mode campaign flights crash.

The delivery scenario's yaw disturbance (Remark 10's δb_z = 1.8 rad/s², read as an angular
acceleration × the true J_z) is a constant torque of about 0.07 N·m. Rotors make yaw torque
only through their drag, b/k × thrust, so the largest yaw torque at hover is (b/k)·W: the whole
hover thrust W on the rotors of one spin direction. After the release W drops by the payload's
weight, and a light, strong-motored draw (small mass, large k_thrust, small b_torque) is left
with little yaw margin:

    yaw load = mean δb_z / ((b/k)_true · W_after)        (0: no yaw disturbance, 1: no margin)

PX4's allocator gives yaw what roll and pitch leave (sequential desaturation), so torque activity
on roll and pitch eats the rest of the margin and the heading is lost long before load 1. The
load is computed from the SITL's own plant object for the draw (``sitl.vehicle.SimVehicle``):
the same masses, rotors, inertia and disturbance the flight had.
"""

from __future__ import annotations

import math

import numpy as np

from mavlink_defs.constants import STANDARD_GRAVITY

__all__ = ["LOAD_BINS", "load_table", "yaw_load"]

LOAD_BINS = (0.0, 0.5, 0.6, 0.65, 0.7, 0.8, math.inf)    # yaw-load bin edges of ``load_table``
_T_AVG = np.linspace(0.0, 2.0 * math.pi, 1441)[:-1]          # s: whole periods of every δ sinusoid


def yaw_load(scenario) -> float:
    """Mean yaw disturbance over the largest hover yaw torque, after the payload release (module doc).

    ``scenario`` : mavlink_defs.scenario.Scenario with the draw applied (``harness.sweep.scenario_with``).
    Without a payload, the loaded vehicle's hover thrust is used.
    """
    from sitl.vehicle import SimVehicle
    v = SimVehicle(scenario, rng=np.random.default_rng(0))
    d = np.array([v.disturbance.enu_flu(float(t)) for t in _T_AVG])
    lift_up = float(d[:, 2].mean())                               # N, δa_z: ENU up, helps the rotors
    w_after = (v.mass0 - v.payload_mass) * STANDARD_GRAVITY - lift_up
    km = {s: np.mean([r.b / r.k for r in v.rotors_true if r.spin == s]) for s in ("ccw", "cw")}
    authority = max(km.values()) * max(w_after, 1e-9)             # N·m
    return float(abs(d[:, 5].mean()) / authority)


def load_table(entries: list[dict], scenario_name: str, around: str = "nominal") -> dict:
    """Crashes per controller in yaw-load bins (``LOAD_BINS``) of campaign entries (``harness.sweep``).

    Returns ``{"bins": [[lo, hi], ...], "<controller>": [[crashed, runs], ...]}``; bins with no
    run are kept so rows line up.
    """
    from harness.sweep import scenario_with
    loads = {}
    for e in entries:
        if e["run"] not in loads:
            loads[e["run"]] = yaw_load(scenario_with(scenario_name, e["draw"], around))
    edges = list(zip(LOAD_BINS[:-1], LOAD_BINS[1:]))
    out: dict = {"bins": [[lo, hi] for lo, hi in edges]}
    for c in sorted({e["controller"] for e in entries}):
        cells = [[0, 0] for _ in edges]
        for e in (e for e in entries if e["controller"] == c):
            k = next(i for i, (lo, hi) in enumerate(edges) if lo <= loads[e["run"]] < hi)
            cells[k][0] += bool(e["crashed"])
            cells[k][1] += 1
        out[c] = cells
    return out


def format_table(table: dict) -> list[str]:
    """``load_table`` as text lines: one row per controller, ``crashed/runs`` per yaw-load bin."""
    head = " ".join(f"{f'[{lo:.2f},{hi:.2f})' if math.isfinite(hi) else f'≥{lo:.2f}':>12}"
                    for lo, hi in table["bins"])
    lines = [f"{'crashed / runs by yaw load':<26} {head}"]
    for c, cells in table.items():
        if c != "bins":
            lines.append(f"{c:<26} " + " ".join(f"{f'{n}/{m}':>12}" for n, m in cells))
    return lines
