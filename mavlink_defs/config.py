"""Strict TOML → frozen dataclass loading, shared by every data file of the project.

A dataclass field may carry ``metadata={"range": (lo, hi)}`` (inclusive) and
``metadata={"choices": (...)}``. Loading rejects unknown keys, missing keys without a default,
wrong types and out-of-range values with one ``ConfigError`` line naming the file, the key,
the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

__all__ = ["ConfigError", "field", "load_toml", "from_mapping", "to_mapping", "data_file"]

T = TypeVar("T")


class ConfigError(ValueError):
    """A data file is wrong; the message is one line: file, key, value, what is allowed."""

    def __init__(self, file: str | Path, key: str, value: Any, allowed: str) -> None:
        self.file, self.key, self.value, self.allowed = str(file), key, value, allowed
        super().__init__(f"{file}: {key} = {value!r}: {allowed}")


def field(default: Any = dataclasses.MISSING, *, range: tuple[float, float] | None = None,
          choices: tuple[Any, ...] | None = None, default_factory: Any = dataclasses.MISSING):
    """A dataclass field with an allowed range or choice list for the loader."""
    md: dict[str, Any] = {}
    if range is not None:
        md["range"] = range
    if choices is not None:
        md["choices"] = choices
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=md)
    return dataclasses.field(default=default, metadata=md)


def data_file(name_or_path: str | Path, directory: Path) -> Path:
    """A bundled data file's name → ``directory/<name>.toml``; anything with a ``.toml`` suffix
    or a slash is taken as a path."""
    s = str(name_or_path)
    if s.endswith(".toml") or "/" in s:
        return Path(s)
    return directory / f"{s}.toml"


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a missing or malformed file raises ``ConfigError``."""
    p = Path(path)
    try:
        with p.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(p, "(file)", str(p), "file not found") from None
    except IsADirectoryError:
        raise ConfigError(p, "(file)", str(p), "is a directory, not a TOML file") from None
    except UnicodeDecodeError as e:
        raise ConfigError(p, "(file)", str(p), f"not UTF-8 text (byte {e.start}): not a TOML file") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(p, "(file)", str(p), f"not valid TOML: {e}") from None
    except OSError as e:
        raise ConfigError(p, "(file)", str(p), f"cannot read: {e.strerror or e}") from None


def _fmt_range(r: tuple[float, float]) -> str:
    return f"allowed range [{r[0]}, {r[1]}]"


def _check_number(file, key, v, md):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(file, key, v, "must be a number" + (f", {_fmt_range(md['range'])}" if "range" in md else ""))
    if not math.isfinite(v):
        raise ConfigError(file, key, v, "must be finite")
    r = md.get("range")
    if r is not None and not (r[0] <= v <= r[1]):
        raise ConfigError(file, key, v, _fmt_range(r))
    return float(v)


def _check_int(file: str, key: str, v: Any, md: dict) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(file, key, v, "must be an integer" + (f", {_fmt_range(md['range'])}" if "range" in md else ""))
    r = md.get("range")
    if r is not None and not (r[0] <= v <= r[1]):
        raise ConfigError(file, key, v, _fmt_range(r))
    return v


def _check_str(file: str, key: str, v: Any, md: dict) -> str:
    if not isinstance(v, str):
        raise ConfigError(file, key, v, "must be a string")
    ch = md.get("choices")
    if ch is not None and v not in ch:
        raise ConfigError(file, key, v, f"must be one of {', '.join(map(str, ch))}")
    return v


def _convert_tuple(tp: Any, v: Any, file: str, key: str, md: dict) -> tuple:
    args = typing.get_args(tp)
    if not isinstance(v, list):
        raise ConfigError(file, key, v, "must be an array")
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(_convert(args[0], x, file, f"{key}[{i}]", md) for i, x in enumerate(v))
    if len(v) != len(args):
        raise ConfigError(file, key, v, f"must be an array of {len(args)} values")
    return tuple(_convert(a, x, file, f"{key}[{i}]", md) for i, (a, x) in enumerate(zip(args, v)))


def _convert(tp: Any, v: Any, file: str, key: str, md: dict) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if v is None:
            return None
        return _convert(args[0], v, file, key, md)
    if dataclasses.is_dataclass(tp):
        if not isinstance(v, dict):
            raise ConfigError(file, key, v, f"must be a table ({tp.__name__})")
        return from_mapping(tp, v, file=file, prefix=key + ".")
    if tp is float:
        return _check_number(file, key, v, md)
    if tp is int:
        return _check_int(file, key, v, md)
    if tp is bool:
        if not isinstance(v, bool):
            raise ConfigError(file, key, v, "must be true or false")
        return v
    if tp is str:
        return _check_str(file, key, v, md)
    if origin is tuple:
        return _convert_tuple(tp, v, file, key, md)
    if origin is dict:
        if not isinstance(v, dict):
            raise ConfigError(file, key, v, "must be a table")
        _, vt = typing.get_args(tp)
        return {k: _convert(vt, x, file, f"{key}.{k}", md) for k, x in v.items()}
    if tp is typing.Any:
        return v
    raise TypeError(f"unsupported field type {tp!r} for {key}")


def from_mapping(cls: type[T], data: dict[str, Any], *, file: str | Path = "<data>",
                 prefix: str = "") -> T:
    """Build frozen dataclass ``cls`` from ``data``, checking every key (see module doc)."""
    file = str(file)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    for k in data:
        if k not in fields:
            raise ConfigError(file, prefix + k, data[k], f"unknown key; allowed: {', '.join(fields)}")
    kwargs = {}
    for name, f in fields.items():
        key = prefix + name
        if name in data:
            kwargs[name] = _convert(hints[name], data[name], file, key, dict(f.metadata))
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:  # type: ignore[misc]
            raise ConfigError(file, key, None, "missing required key")
    return cls(**kwargs)


def to_mapping(obj: Any) -> Any:
    """Dataclass (nested) → plain dict/list, for metadata records and JSON."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_mapping(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (tuple, list)):
        return [to_mapping(x) for x in obj]
    if isinstance(obj, dict):
        return {k: to_mapping(v) for k, v in obj.items()}
    return obj
