"""Foxglove well-known JSON schemas used by the recorder (as plain dicts).

The schemas follow ``foxglove/schemas`` (``schemas/jsonschema/*.json``): ``FrameTransform``
with top-level ``translation``/``rotation``, ``PoseInFrame``, and ``Log``. Foxglove's 3D panel
recognises them by schema *name* (``foxglove.FrameTransform`` …) on a ``json`` channel.
Quaternions are (x, y, z, w) in these schemas; the project's (w, x, y, z) order is converted
by the recorder.
"""

from __future__ import annotations

import copy
from typing import Any, Sequence

from mavlink_defs.timebase import sec_nsec_from_ns

__all__ = [
    "FRAME_TRANSFORM_NAME", "POSE_IN_FRAME_NAME", "LOG_NAME",
    "frame_transform_schema", "pose_in_frame_schema", "log_schema",
    "LOG_LEVEL_FROM_MAV_SEVERITY", "time_from_ns", "frame_transform_record", "pose_in_frame_record",
]

FRAME_TRANSFORM_NAME = "foxglove.FrameTransform"
POSE_IN_FRAME_NAME = "foxglove.PoseInFrame"
LOG_NAME = "foxglove.Log"

_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}


def _vector3(description: str) -> dict:
    return {
        "title": "foxglove.Vector3",
        "description": description,
        "type": "object",
        "properties": {
            "x": {"type": "number", "description": "x coordinate length"},
            "y": {"type": "number", "description": "y coordinate length"},
            "z": {"type": "number", "description": "z coordinate length"},
        },
    }


def _quaternion(description: str) -> dict:
    return {
        "title": "foxglove.Quaternion",
        "description": description,
        "type": "object",
        "properties": {
            "x": {"type": "number", "description": "x value"},
            "y": {"type": "number", "description": "y value"},
            "z": {"type": "number", "description": "z value"},
            "w": {"type": "number", "description": "w value"},
        },
    }


def _time(description: str) -> dict:
    t = copy.deepcopy(_TIME)
    t["description"] = description
    return t


def frame_transform_schema() -> dict:
    """JSON schema of ``foxglove.FrameTransform`` (a fresh dict each call)."""
    return {
        "title": FRAME_TRANSFORM_NAME,
        "description": "A transform between two reference frames in 3D space",
        "type": "object",
        "properties": {
            "timestamp": _time("Timestamp of transform"),
            "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
            "child_frame_id": {"type": "string", "description": "Name of the child frame"},
            "translation": _vector3("Translation component of the transform"),
            "rotation": _quaternion("Rotation component of the transform"),
        },
    }


def pose_in_frame_schema() -> dict:
    """JSON schema of ``foxglove.PoseInFrame`` (a fresh dict each call)."""
    return {
        "title": POSE_IN_FRAME_NAME,
        "description": "A timestamped pose for an object or reference frame in 3D space",
        "type": "object",
        "properties": {
            "timestamp": _time("Timestamp of pose"),
            "frame_id": {"type": "string",
                         "description": "Frame of reference for pose position and orientation"},
            "pose": {
                "title": "foxglove.Pose",
                "description": "Pose in 3D space",
                "type": "object",
                "properties": {
                    "position": _vector3("Point denoting position in 3D space"),
                    "orientation": _quaternion("Quaternion denoting orientation in 3D space"),
                },
            },
        },
    }


def log_schema() -> dict:
    """JSON schema of ``foxglove.Log`` (a fresh dict each call)."""
    return {
        "title": LOG_NAME,
        "description": "A log message",
        "type": "object",
        "properties": {
            "timestamp": _time("Timestamp of log message"),
            "level": {
                "title": "foxglove.LogLevel",
                "description": "Log level",
                "oneOf": [
                    {"title": "UNKNOWN", "const": 0},
                    {"title": "DEBUG", "const": 1},
                    {"title": "INFO", "const": 2},
                    {"title": "WARNING", "const": 3},
                    {"title": "ERROR", "const": 4},
                    {"title": "FATAL", "const": 5},
                ],
            },
            "message": {"type": "string", "description": "Log message"},
            "name": {"type": "string", "description": "Process or node name"},
            "file": {"type": "string", "description": "Filename"},
            "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
        },
    }


#: MAV_SEVERITY (0 EMERGENCY … 7 DEBUG, RFC-5424) → foxglove.LogLevel (1 DEBUG … 5 FATAL).
#: EMERGENCY/ALERT/CRITICAL all map to FATAL and NOTICE/INFO to INFO (Foxglove has 5 levels).
LOG_LEVEL_FROM_MAV_SEVERITY: dict[int, int] = {0: 5, 1: 5, 2: 5, 3: 4, 4: 3, 5: 2, 6: 2, 7: 1}


def time_from_ns(t_ns: int) -> dict[str, int]:
    """Integer nanoseconds → Foxglove ``{"sec", "nsec"}`` time (both non-negative)."""
    sec, nsec = sec_nsec_from_ns(t_ns)
    return {"sec": sec, "nsec": nsec}


def frame_transform_record(log_time_ns: int, parent: str, child: str, translation: Sequence[float],
                           rotation_wxyz: Sequence[float]) -> dict[str, Any]:
    """A ``foxglove.FrameTransform`` message: ``translation`` [m] of ``child`` in ``parent``,
    ``rotation_wxyz`` (w, x, y, z) parent ← child; timestamp ``log_time_ns`` [ns]."""
    tx, ty, tz = translation
    w, x, y, z = rotation_wxyz
    return {"timestamp": time_from_ns(log_time_ns), "parent_frame_id": parent, "child_frame_id": child,
            "translation": {"x": float(tx), "y": float(ty), "z": float(tz)},
            "rotation": {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}}


def pose_in_frame_record(log_time_ns: int, frame_id: str, position: Sequence[float],
                         orientation_wxyz: Sequence[float]) -> dict[str, Any]:
    """A ``foxglove.PoseInFrame`` message: ``position`` [m] and ``orientation_wxyz`` (w, x, y, z)
    in ``frame_id``; timestamp ``log_time_ns`` [ns]."""
    px, py, pz = position
    w, x, y, z = orientation_wxyz
    return {"timestamp": time_from_ns(log_time_ns), "frame_id": frame_id,
            "pose": {"position": {"x": float(px), "y": float(py), "z": float(pz)},
                     "orientation": {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}}}
