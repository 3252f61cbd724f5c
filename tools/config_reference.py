"""Writes docs/CONFIG.md from the loaders' dataclasses (types, defaults, ranges, unit comments) and
sitl/data/fc_params.toml. Run from the repository root: ``python tools/config_reference.py``."""
import dataclasses
import inspect
import re
import sys
import tomllib
import typing
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent.parent))
import mavlink_defs.vehicle as V
import mavlink_defs.scenario as S
import companion.config as C
import sitl.config as SC

HEAD = """# Configuration reference: every TOML key

Vehicles, scenarios, gains and flight-controller parameters are TOML files loaded into frozen
dataclasses (`mavlink_defs.config`). Loading rejects unknown keys, missing required keys, wrong
types (`radius = "big"`) and out-of-range values with one line naming the file, the key, the
value and what is allowed. Units are SI unless the key has a suffix (`_s`, `_ms`, `_us`, `_hz`,
`_deg`, `_norm`); the unit column repeats the comment beside the field in the loader's source.
Frames: vehicle geometry is body FRD; scenario positions and angles say their frame in the key
(`position_enu`, `euler_enu`).

This page is generated from the loaders (the dataclass fields, their types, defaults, ranges and
unit comments) and `sitl/data/fc_params.toml`; regenerate it with `python tools/config_reference.py` when a loader changes.
"""


def comments(cls):
    src = inspect.getsource(cls)
    out = {}
    for line in src.splitlines():
        m = re.match(r"\s+(\w+)\s*:\s*[^=#]+(?:=.*?)?(?:#\s*(.*))?$", line)
        if m and m.group(2):
            out[m.group(1)] = m.group(2).strip()
    return out

def tname(tp):
    s = str(tp).replace("typing.", "")
    s = re.sub(r"<class '(?:[\w.]+\.)?(\w+)'>", r"\1", s)
    return s.replace("|", "or").replace("mavlink_defs.vehicle.", "").replace("sitl.config.", "").replace("companion.config.", "")

def table(cls, key, skip=()):
    hints = typing.get_type_hints(cls)
    com = comments(cls)
    rows = [f"### `{key}` ({cls.__module__}.{cls.__name__})", ""]
    doc = (cls.__doc__ or "").strip().splitlines()
    if doc and not doc[0].startswith(cls.__name__ + "("):
        rows += [doc[0], ""]
    rows += ["| key | type | default | allowed | unit and meaning |", "|---|---|---|---|---|"]
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        d = "required" if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING else (
            repr(f.default) if f.default is not dataclasses.MISSING else "(table)")
        md = f.metadata
        allowed = (f"[{md['range'][0]}, {md['range'][1]}]" if "range" in md else
                   ", ".join(map(str, md["choices"])) if "choices" in md else "")
        c = com.get(f.name, "").replace("|", "\\|")
        rows.append(f"| `{f.name}` | {tname(hints[f.name])} | {d} | {allowed} | {c} |")
    return "\n".join(rows) + "\n"

parts = []
parts.append(HEAD)
parts.append("## Vehicles: `mavlink_defs/data/vehicles/<name>.toml`\n")
for cls, key in ((V.Vehicle, "(top level)"), (V.Drag, "[drag]"), (V.Limits, "[limits]"), (V.Motor, "[motor], [motors.<name>]"),
                 (V.Esc, "[esc], [escs.<name>]"), (V.Battery, "[battery]"), (V.Rotor, "[[rotor]]"), (V.CaRotor, "[[ca_rotor]]"),
                 (V.Allocation, "[allocation]")):
    parts.append(table(cls, key))
parts.append("## Scenarios: `mavlink_defs/data/scenarios/<name>.toml`\n\nTop level: `name` (string), `vehicle` (a bundled vehicle name or a path, relative to the scenario file), and the tables below. Unknown keys are errors.\n")
parts.append(table(S.Run, "[run]"))
for cls, key in ((SC.SitlConfig, "[sitl]"), (SC.Initial, "[sitl.initial]"), (SC.Uncertainty, "[sitl.uncertainty]"),
                 (SC.Disturbance, "[sitl.disturbance]"), (SC.Wind, "[sitl.wind]"), (SC.Sensors, "[sitl.sensors]"),
                 (SC.GroundContact, "[sitl.ground_contact]"), (SC.FcTiming, "[sitl.fc_timing]"),
                 (SC.Events, "[sitl.events]")):
    parts.append(table(cls, key))
for cls in (C.CompanionConfig, C.TrajectoryConfig):
    parts.append(table(cls, "[companion]" if cls is C.CompanionConfig else "[companion.trajectory]"))
parts.append("## Gains: `companion/data/gains/<scenario>.toml`\n\nOne table per controller, written by `python -m harness.tune` (never hand-edited).\n")
for cls, key in ((C.AFSMCGains, "[hgdo-nn-afsmc]"), (C.RFBLGains, "[rfbl]"), (C.NFTSMCGains, "[nftsmc]")):
    parts.append(table(cls, key))
fc = tomllib.load(open("sitl/data/fc_params.toml", "rb"))
rows = ["## FC parameters: `sitl/data/fc_params.toml` (PX4 names; a scenario overrides them in `[sitl.fc]`)", "",
        "| parameter | type | default | min | max | unit | meaning |", "|---|---|---|---|---|---|---|"]
for k, v in fc.items():
    rows.append(f"| `{k}` | {v.get('type')} | {v.get('default')} | {v.get('min')} | {v.get('max')} | {v.get('unit', '')} | {v.get('description', '').replace('|', '/')} |")
parts.append("\n".join(rows) + "\n")
open("docs/CONFIG.md", "w").write("\n".join(parts))
