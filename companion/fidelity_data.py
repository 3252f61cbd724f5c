"""One side of a fidelity comparison as data: spiral and probe columns, from recordings or MCAP (glue).

A *side* is ``{"spiral": {...}, "probe": {...}, "events": [...], "meta": {...}}``:

- ``spiral``: the companion's spiral phase, ENU/FLU, s, m, rad: ``t``, ``p``, ``p_d``, ``euler``,
  ``euler_d`` (what the companion saw: the FC's estimate), ``p_true``, ``euler_true`` (ground
  truth: the bundled SITL's ``/sitl/truth``, or PX4 SIH's HIL_STATE_QUATERNION; NaN if none);
- ``probe``: :mod:`companion.fidelity_probe`'s columns, NED/FRD, plus ``euler_true``.

:func:`save_side` / :func:`load_side` keep a side in a small MCAP (the recorded PX4 reference).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from companion.errors import CompanionError
from mavlink_defs.frames import enu_from_ned, euler_from_quat, q_enu_flu_from_ned_frd
from mavlink_defs.recording import topic_names
from mavlink_defs.timebase import ns_from_s, s_from_ns

__all__ = [
    "attach_truth",
    "load_side",
    "ned_from_geodetic",
    "save_side",
    "spiral_from_recording",
    "truth_from_sitl_recording",
]

EARTH_RADIUS_M = 6371000.0      # PX4's CONSTANTS_RADIUS_OF_EARTH (lib/geo)
SPIRAL_KEYS = ("t", "p", "p_d", "euler", "euler_d", "p_true", "euler_true")
PROBE_KEYS = ("t", "phase", "p", "v", "euler", "euler_true", "cmd", "thrust")


def ned_from_geodetic(lat: np.ndarray, lon: np.ndarray, alt: np.ndarray, origin: tuple) -> np.ndarray:
    """Local NED [m] about ``origin`` (lat, lon deg, alt m); equirectangular, < 1 mm error over 100 m."""
    lat0, lon0, alt0 = origin
    n = np.radians(np.asarray(lat) - lat0) * EARTH_RADIUS_M
    e = np.radians(np.asarray(lon) - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    return np.column_stack([n, e, -(np.asarray(alt) - alt0)])


def _interp(t: np.ndarray, tt: np.ndarray, y: np.ndarray, angles: bool = False) -> np.ndarray:
    """Columns of ``y`` sampled at ``tt`` linearly interpolated at ``t`` (NaN outside)."""
    if len(tt) < 2:
        return np.full((len(t), y.shape[1] if y.ndim > 1 else 3), np.nan)
    y = np.unwrap(y, axis=0) if angles else y
    out = np.column_stack([np.interp(t, tt, y[:, i], left=np.nan, right=np.nan) for i in range(y.shape[1])])
    return (out + np.pi) % (2 * np.pi) - np.pi if angles else out


def truth_from_sitl_recording(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t [s], p ENU [m], euler ENU/FLU [rad]) from a recording's ``/sitl/truth``."""
    from mavlink_defs.recording.reader import iter_json
    t, p, e = [], [], []
    for t_ns, _, d in iter_json(path, topic_names.SITL_TRUTH):
        t.append(s_from_ns(t_ns))
        p.append(enu_from_ned(d["p_ned"]))
        e.append(euler_from_quat(q_enu_flu_from_ned_frd(d["q"])))
    return np.array(t), np.array(p).reshape(-1, 3), np.array(e).reshape(-1, 3)


def _truth_from_hil(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, p ENU, euler ENU/FLU) from PX4's HIL_STATE_QUATERNION in a companion recording.

    PX4 leaves its ``time_usec`` at 0: the time is the log time (the FC time of the last state the
    companion had, ≤ one state period early). Position: geodetic truth projected about the last
    HOME_POSITION's geodetic point and shifted by its local x, y, z, i.e. into EKF2's local frame.
    """
    from mavlink_defs.recording.reader import iter_json
    home = None
    for _, _, d in iter_json(path, "/mavlink/sitl/HOME_POSITION"):
        home = d
    rows = [(t_ns, d) for t_ns, _, d in iter_json(path, "/mavlink/sitl/HIL_STATE_QUATERNION")]
    if home is None or not rows:
        return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
    t = np.array([s_from_ns(t_ns) for t_ns, _ in rows])
    origin = (home["latitude"] * 1e-7, home["longitude"] * 1e-7, home["altitude"] * 1e-3)
    ned = ned_from_geodetic(np.array([r["lat"] * 1e-7 for _, r in rows]),
                            np.array([r["lon"] * 1e-7 for _, r in rows]),
                            np.array([r["alt"] * 1e-3 for _, r in rows]), origin)
    ned = ned + np.array([home["x"], home["y"], home["z"]])
    p = np.array([enu_from_ned(v) for v in ned])
    e = np.array([euler_from_quat(q_enu_flu_from_ned_frd(r["attitude_quaternion"])) for _, r in rows])
    return t, p, e


def spiral_from_recording(path: str | Path, truth_path: str | Path | None = None) -> dict:
    """The spiral phase of a companion flight recording, with ground truth where there is one.

    Truth: ``/sitl/truth`` of ``truth_path`` (the bundled SITL's recording) or of ``path``, else
    PX4's HIL_STATE_QUATERNION in ``path``. ``t`` is the companion's flight time; truth is
    matched on the samples' log time (FC time).
    """
    from mavlink_defs.recording.reader import iter_json, topics
    rows = [(t_ns, d) for t_ns, _, d in iter_json(path, topic_names.COMPANION_SAMPLE) if d["phase"] == "spiral"]
    if not rows:
        raise CompanionError(f"{path}: no spiral phase in /companion/sample (not a mission flight recording)")
    out = {k: np.array([d[k] for _, d in rows], dtype=float) for k in ("t", "p", "p_d", "euler", "euler_d")}
    t_fc = np.array([s_from_ns(t_ns) for t_ns, _ in rows])
    tp_path = truth_path or path
    tt, tp, te = (truth_from_sitl_recording(tp_path) if topic_names.SITL_TRUTH in topics(tp_path) else _truth_from_hil(path))
    out["p_true"] = _interp(t_fc, tt, tp)
    out["euler_true"] = _interp(t_fc, tt, te, angles=True)
    return out


def attach_truth(probe: dict, t_truth: np.ndarray, euler_truth: np.ndarray) -> dict:
    """``probe`` with ``euler_true`` (NED/FRD, rad) interpolated at its times; arrays throughout."""
    out = {k: (np.asarray(v) if k != "phase" else list(v)) for k, v in probe.items()}
    out["euler_true"] = _interp(out["t"], np.asarray(t_truth, dtype=float),
                                np.asarray(euler_truth, dtype=float).reshape(-1, 3), angles=True)
    return out


def _rows(cols: dict, keys: tuple) -> list[dict]:
    n = len(cols["t"])
    return [{k: (cols[k][i].tolist() if hasattr(cols[k][i], "tolist") else cols[k][i]) for k in keys}
            for i in range(n)]


def save_side(path: str | Path, side: dict) -> Path:
    """Write a side as MCAP: ``/fidelity/spiral`` and ``/fidelity/probe`` rows, events in metadata."""
    from mavlink_defs.recording.recorder import Recorder
    path = Path(path)
    meta = {"fidelity": {"events": json.dumps(side["events"]), "meta": json.dumps(side.get("meta", {}))}}
    with Recorder(path, profile="fidelity", metadata=meta) as rec:
        for topic, keys in (("spiral", SPIRAL_KEYS), ("probe", PROBE_KEYS)):
            for r in _rows(side[topic], keys):
                rec.json(f"/fidelity/{topic}", f"fidelity.{topic}", {"type": "object"}, r,
                         ns_from_s(r["t"] + 1000.0))     # +1000 s: log times stay positive
    return path


def load_side(path: str | Path) -> dict:
    """A side written by :func:`save_side` (nulls come back as NaN)."""
    import struct

    from mcap.exceptions import McapError

    from mavlink_defs.recording.errors import RecordingError
    from mavlink_defs.recording.reader import iter_json, read_metadata
    try:
        meta = read_metadata(path)["fidelity"]
    except KeyError:
        raise CompanionError(f"{path}: not a fidelity reference (no 'fidelity' metadata)") from None
    except (OSError, ValueError, struct.error, McapError, RecordingError) as e:
        raise CompanionError(f"{path}: not a readable MCAP ({type(e).__name__}: {e})") from None
    side: dict = {"events": json.loads(meta["events"]), "meta": json.loads(meta["meta"])}
    for topic, keys in (("spiral", SPIRAL_KEYS), ("probe", PROBE_KEYS)):
        rows = [d for _, _, d in iter_json(path, f"/fidelity/{topic}")]
        side[topic] = {k: (np.array([r[k] for r in rows], dtype=float) if k != "phase"
                           else [r[k] for r in rows]) for k in keys}
    return side
