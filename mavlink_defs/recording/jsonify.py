"""MAVLink message → JSON-able dict, fast (hot path: thousands of messages/s per process).

For each message class one small converter function is generated (once, then cached) from
the class's field list (:func:`mavlink_defs.recording.schema.field_specs`), so a conversion is
a single dict display with no per-field dispatch. Output matches
:func:`mavlink_defs.recording.schema.message_schema`:

- ``_sysid``, ``_compid`` from the frame header (0 for a message never packed or parsed);
- float fields as Python floats, NaN/±Inf → ``None`` (JSON null; MAVLink's NaN = "unused");
- integer fields as Python ints (numpy scalars are converted);
- ``char[n]`` as ``str`` (NUL-terminated; bytes are decoded, undecodable bytes escaped);
- arrays as lists.

Pure: no I/O. :func:`jsonable` sanitises free-form dicts (controller internals, truth) the
same way.
"""

from __future__ import annotations

import json
import math
from typing import Any, Callable

from mavlink_defs.recording.schema import field_specs

__all__ = ["jsonify", "dumps_message", "converter_for", "jsonable", "dumps_jsonable"]

_CONVERTERS: dict[type, Callable[[Any], dict]] = {}
_dumps = json.JSONEncoder(allow_nan=False, separators=(",", ":"), ensure_ascii=False).encode


def _str(v: Any) -> str:
    if isinstance(v, str):
        return v.split("\x00", 1)[0]
    if isinstance(v, (bytes, bytearray)):
        return bytes(v).split(b"\x00", 1)[0].decode("utf-8", errors="backslashreplace")
    return str(v)


def _build(cls: type) -> Callable[[Any], dict]:
    parts = ['"_sysid": h.srcSystem', '"_compid": h.srcComponent']
    for spec in field_specs(cls):
        a = f"m.{spec.name}"
        key = repr(spec.name)
        if spec.kind == "char":
            expr = f"_str({a})"
        elif spec.array_length == 0 and spec.kind == "float":
            # x - x == 0.0 is False exactly for NaN and ±Inf
            expr = f"(x if (x := _float({a})) - x == 0.0 else None)"
        elif spec.array_length == 0:
            expr = f"_int({a})"
        elif spec.kind == "float":
            expr = f"[v if v - v == 0.0 else None for v in map(_float, {a})]"
        else:
            expr = f"list(map(_int, {a}))"
        parts.append(f"{key}: {expr}")
    src = "def _convert(m):\n    h = m._header\n    return {" + ", ".join(parts) + "}\n"
    ns: dict[str, Any] = {"_str": _str, "_float": float, "_int": int}
    exec(compile(src, f"<jsonify {cls.__name__}>", "exec"), ns)  # noqa: S102 - generated from field names
    fn = ns["_convert"]
    fn.__doc__ = f"Convert a {cls.__name__} to a JSON-able dict."
    return fn


def converter_for(cls: type) -> Callable[[Any], dict]:
    """The cached converter function of a generated message class."""
    fn = _CONVERTERS.get(cls)
    if fn is None:
        if not getattr(cls, "fieldtypes", None) and not getattr(cls, "fieldnames", None):
            raise TypeError(f"{cls.__name__} is not a dialect message class")
        fn = _CONVERTERS[cls] = _build(cls)
    return fn


def jsonify(msg: Any) -> dict:
    """A MAVLink message → dict of JSON-able values (see module docstring).

    Raises
    ------
    TypeError
        For ``BAD_DATA``/``UNKNOWN_*`` and other objects that are not dialect messages.
    """
    fn = _CONVERTERS.get(msg.__class__)
    if fn is None:
        fn = converter_for(msg.__class__)
    return fn(msg)


def dumps_message(msg: Any) -> bytes:
    """:func:`jsonify` then compact UTF-8 JSON bytes (never contains NaN/Infinity)."""
    fn = _CONVERTERS.get(msg.__class__)
    if fn is None:
        fn = converter_for(msg.__class__)
    return _dumps(fn(msg)).encode()


def jsonable(obj: Any) -> Any:
    """Recursively convert ``obj`` to JSON-able values.

    dicts (keys → str), lists/tuples, numpy arrays and scalars, bools, ints, floats (NaN/±Inf →
    None), str, None. Anything else → ``str(obj)``.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    tolist = getattr(obj, "tolist", None)  # numpy arrays and scalars
    if tolist is not None:
        return jsonable(tolist())
    if isinstance(obj, (bytes, bytearray)):
        return _str(obj)
    return str(obj)


def dumps_jsonable(data: Any) -> bytes:
    """Compact UTF-8 JSON of ``data``; fast when ``data`` is already plain JSON-able.

    Tries the C encoder directly (``allow_nan=False``) and only on failure (NaN, numpy values…)
    falls back to :func:`jsonable`.
    """
    try:
        return _dumps(data).encode()
    except (ValueError, TypeError):
        return _dumps(jsonable(data)).encode()
