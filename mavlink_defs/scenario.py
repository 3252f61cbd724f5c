"""Scenario files (``data/scenarios/*.toml``): the shared part, and each side's raw table.

A scenario names its ``vehicle`` and has ``[run]`` (seed, duration, steady window) read here,
``[sitl]`` read by ``sitl.config`` and ``[companion]`` read by ``companion.config``; each side
validates its own table strictly. ``load_scenario`` accepts a bundled name (``paper``,
``delivery``) or a path to a user's file of the same shape.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mavlink_defs.config import ConfigError, data_file, field, from_mapping, load_toml
from mavlink_defs.vehicle import Vehicle, load_vehicle

__all__ = ["Run", "Scenario", "load_scenario", "SCENARIO_DIR", "scenario_path"]

SCENARIO_DIR = Path(__file__).parent / "data" / "scenarios"


@dataclass(frozen=True, slots=True, kw_only=True)
class Run:
    seed: int = field(0, range=(0, 2**32 - 1))
    duration_s: float = field(range=(0.1, 36000.0))            # s of flight (trajectory time)
    steady_window_s: tuple[float, float] = field(range=(0.0, 36000.0))  # s, [start, end] of the metrics window


@dataclass(frozen=True, slots=True, kw_only=True)
class Scenario:
    name: str
    path: Path
    vehicle: Vehicle
    run: Run
    sitl: dict[str, Any]        # raw [sitl] table, validated by sitl.config
    companion: dict[str, Any]   # raw [companion] table, validated by companion.config
    sha256: str                 # of the scenario file's bytes, for recordings


def scenario_path(name_or_path: str | Path) -> Path:
    """Bundled scenario name → its file; anything with a suffix or a slash is a path."""
    return data_file(name_or_path, SCENARIO_DIR)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and check the shared part of a scenario; raises ``ConfigError`` naming file and key."""
    p = scenario_path(name_or_path)
    if not p.exists():
        bundled = ", ".join(sorted(x.stem for x in SCENARIO_DIR.glob("*.toml")))
        raise ConfigError(p, "(file)", str(name_or_path), f"no such scenario file; bundled: {bundled}")
    data = load_toml(p)
    allowed = {"name", "vehicle", "run", "sitl", "companion"}
    for k in data:
        if k not in allowed:
            raise ConfigError(p, k, data[k], f"unknown key; allowed: {', '.join(sorted(allowed))}")
    for k in ("name", "vehicle", "run"):
        if k not in data:
            raise ConfigError(p, k, None, "missing required key")
    if not isinstance(data["name"], str):
        raise ConfigError(p, "name", data["name"], "must be a string")
    vname = data["vehicle"]
    if not isinstance(vname, str):
        raise ConfigError(p, "vehicle", vname, "must be a vehicle name or a path")
    vpath = Path(vname)
    if vpath.suffix and not vpath.is_absolute():
        vpath = p.parent / vpath
    vehicle = load_vehicle(vpath if vpath.suffix else vname)
    run = from_mapping(Run, data["run"], file=p, prefix="run.")
    if run.steady_window_s[0] >= run.steady_window_s[1]:
        raise ConfigError(p, "run.steady_window_s", list(run.steady_window_s), "start must be before end")
    for k in ("sitl", "companion"):
        if not isinstance(data.get(k, {}), dict):
            raise ConfigError(p, k, data[k], "must be a table")
    return Scenario(name=data["name"], path=p, vehicle=vehicle, run=run,
                    sitl=data.get("sitl", {}), companion=data.get("companion", {}),
                    sha256=hashlib.sha256(p.read_bytes()).hexdigest())
