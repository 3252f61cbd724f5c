"""JSON Schema (draft 2020-12) for the MAVLink messages of the project dialect.

Generated from the pymavlink bindings (``mav.MAVLink_<name>_message``: ``fieldnames``,
``fieldtypes``, ``ordered_fieldnames``, ``array_lengths``, ``fieldunits_by_name``,
``fieldenums_by_name``). Pure: no I/O.

The JSON shape is the one :mod:`mavlink_defs.recording.jsonify` writes:

- every field by its name; ``_sysid`` and ``_compid`` (the frame's sender ids) added;
- ``float``/``double`` → ``["number", "null"]`` (MAVLink's NaN "unused" is written as null,
  so is ±Inf, which JSON cannot carry either);
- integers → ``"integer"`` with the type's minimum and maximum;
- ``char[n]`` → ``"string"`` (NUL-terminated text, decoded);
- other arrays → ``"array"`` of exactly ``n`` items of the element schema.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass

from mavlink_defs.mav import mav

__all__ = [
    "SCHEMA_DIALECT", "FieldSpec", "field_specs", "message_class", "message_schema",
    "message_schema_bytes", "schema_name",
]

SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"

_INT_RANGE: dict[str, tuple[int, int]] = {
    "uint8_t": (0, 2**8 - 1), "int8_t": (-(2**7), 2**7 - 1),
    "uint16_t": (0, 2**16 - 1), "int16_t": (-(2**15), 2**15 - 1),
    "uint32_t": (0, 2**32 - 1), "int32_t": (-(2**31), 2**31 - 1),
    "uint64_t": (0, 2**64 - 1), "int64_t": (-(2**63), 2**63 - 1),
}
_FLOAT_TYPES = frozenset(("float", "double"))


@dataclass(frozen=True)
class FieldSpec:
    """One field of a MAVLink message, in ``fieldnames`` (XML) order.

    Attributes
    ----------
    name : str
        Field name as in the XML / binding attribute.
    kind : str
        ``"float"``, ``"int"`` or ``"char"`` (the element kind; char arrays are strings).
    mav_type : str
        The C type from the XML (``"uint16_t"``, ``"float"``, ``"char"`` …).
    array_length : int
        0 for a scalar, else the fixed array length.
    units : str
        Units from the XML, or ``""``.
    enum : str
        Enum name from the XML, or ``""``.
    """

    name: str
    kind: str
    mav_type: str
    array_length: int
    units: str
    enum: str


def _kind(mav_type: str) -> str:
    if mav_type in _FLOAT_TYPES:
        return "float"
    if mav_type == "char":
        return "char"
    if mav_type.startswith("uint8_t"):  # e.g. "uint8_t_mavlink_version" in some generators
        return "int"
    if mav_type in _INT_RANGE:
        return "int"
    raise ValueError(f"unknown MAVLink field type {mav_type!r}")


@functools.cache
def field_specs(cls: type) -> tuple[FieldSpec, ...]:
    """Field specifications of a generated message class, in ``fieldnames`` order.

    ``fieldtypes`` is in ``fieldnames`` order, ``array_lengths`` in wire
    (``ordered_fieldnames``) order; this is the one place that reconciles the two.
    """
    wire_index = {n: i for i, n in enumerate(cls.ordered_fieldnames)}
    units = getattr(cls, "fieldunits_by_name", {}) or {}
    enums = getattr(cls, "fieldenums_by_name", {}) or {}
    out = []
    for name, mav_type in zip(cls.fieldnames, cls.fieldtypes):
        out.append(FieldSpec(name=name, kind=_kind(mav_type), mav_type=mav_type,
                             array_length=int(cls.array_lengths[wire_index[name]]),
                             units=units.get(name, ""), enum=enums.get(name, "")))
    return tuple(out)


def message_class(msg_name: str) -> type:
    """Generated class for a message name (``"ATTITUDE"``); ``KeyError`` if not in the dialect."""
    return _classes_by_name()[msg_name.upper()]


@functools.cache
def _classes_by_name() -> dict[str, type]:
    return {c.msgname: c for c in mav.mavlink_map.values()}


def schema_name(msg_name: str) -> str:
    """MCAP schema name of a decoded MAVLink message: ``"mavlink.<MSG_NAME>"``."""
    return f"mavlink.{msg_name}"


def _scalar_schema(spec: FieldSpec) -> dict:
    if spec.kind == "float":
        return {"type": ["number", "null"]}
    if spec.kind == "char":
        return {"type": "string"}
    lo, hi = _INT_RANGE.get(spec.mav_type, _INT_RANGE["uint8_t"])
    return {"type": "integer", "minimum": lo, "maximum": hi}


def _field_schema(spec: FieldSpec) -> dict:
    if spec.kind == "char":
        s: dict = {"type": "string"}
        desc = f"char[{spec.array_length}]" if spec.array_length else "char"
    elif spec.array_length:
        s = {"type": "array", "items": _scalar_schema(spec),
             "minItems": spec.array_length, "maxItems": spec.array_length}
        desc = f"{spec.mav_type}[{spec.array_length}]"
    else:
        s = _scalar_schema(spec)
        desc = spec.mav_type
    if spec.units:
        desc += f" [{spec.units}]"
    if spec.enum:
        desc += f" ({spec.enum})"
    s["description"] = desc
    return s


@functools.cache
def _message_schema_cached(cls: type) -> str:
    props: dict[str, dict] = {
        "_sysid": {"type": "integer", "minimum": 0, "maximum": 255,
                   "description": "sender system id (frame header)"},
        "_compid": {"type": "integer", "minimum": 0, "maximum": 255,
                    "description": "sender component id (frame header)"},
    }
    for spec in field_specs(cls):
        props[spec.name] = _field_schema(spec)
    doc = (cls.__doc__ or "").strip()
    schema = {
        "$schema": SCHEMA_DIALECT,
        "title": schema_name(cls.msgname),
        "description": " ".join(doc.split()) + f" (MAVLink msg id {cls.id})",
        "type": "object",
        "properties": props,
        "required": list(props),
        "additionalProperties": False,
    }
    return json.dumps(schema, separators=(",", ":"), sort_keys=False)


def message_schema(msg: type | str | object) -> dict:
    """JSON Schema (draft 2020-12) of one dialect message.

    Parameters
    ----------
    msg : type or str or MAVLink_message
        A generated message class, a message name (``"ATTITUDE"``), or a message instance.

    Returns
    -------
    dict
        A fresh schema dict (safe to mutate).
    """
    return json.loads(_message_schema_cached(_resolve(msg)))


def message_schema_bytes(msg: type | str | object) -> bytes:
    """The schema of :func:`message_schema` as compact UTF-8 JSON (what goes into MCAP)."""
    return _message_schema_cached(_resolve(msg)).encode()


def _resolve(msg: type | str | object) -> type:
    if isinstance(msg, str):
        return message_class(msg)
    if isinstance(msg, type):
        return msg
    return type(msg)
