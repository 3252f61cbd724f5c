"""Merge several recordings (e.g. the SITL's and the companion's) into one, sorted by log time.

Schemas are deduplicated by (name, encoding, data) and channels by (topic, encoding, schema),
so the same topic with the same schema in two inputs becomes one channel. Metadata of every
input is kept; a name present in several inputs with *different* content is prefixed with the
input's role (``"<role>/<name>"``); identical records are written once.
"""

from __future__ import annotations

import heapq
import os
from pathlib import Path
from typing import Callable, Iterator, Sequence

from mcap.reader import SeekingReader
from mcap.writer import CompressionType, IndexType, Writer

from mavlink_defs.recording.errors import RecordingError
from mavlink_defs.recording.recorder import LIBRARY

__all__ = ["merge", "input_role"]


def _reader(f, path) -> SeekingReader:
    r = SeekingReader(f)
    try:
        s = r.get_summary()
    except Exception as exc:
        raise RecordingError(f"{path}: unfinished recording ({exc}); run recover() first") from exc
    if s is None:
        raise RecordingError(f"{path}: recording has no summary; run recover() first")
    return r


def input_role(path: str | os.PathLike, metadata: dict[str, dict[str, str]]) -> str:
    """Role of an input: metadata ``recording.role`` if present, else the file's stem."""
    role = metadata.get("recording", {}).get("role", "")
    return role or Path(path).stem


def _write_metadata(w: Writer, metas: list, roles: Sequence[str], paths: list[Path]) -> None:
    """Every input's metadata: identical records once, differing same-name records prefixed by role."""
    by_name: dict[str, list[tuple[int, dict]]] = {}
    for i, md in enumerate(metas):
        for name, data in md:
            by_name.setdefault(name, []).append((i, data))
    for name, items in by_name.items():
        owners = {i for i, _ in items}
        distinct = []
        for _, d in items:
            if d not in distinct:
                distinct.append(d)
        if len(owners) > 1 and len(distinct) > 1:
            for i, d in items:
                w.add_metadata(f"{roles[i]}/{name}", d)
        else:
            for d in distinct:
                w.add_metadata(name, d)
    w.add_metadata("merge", {"inputs": ",".join(str(p) for p in paths), "roles": ",".join(roles)})


def _channel_map(w: Writer) -> Callable[[int, object, object], int]:
    """``out_channel(input, schema, channel)``: the output channel id, registering schema and channel once."""
    schema_ids: dict[tuple, int] = {}
    channel_ids: dict[tuple, int] = {}
    cache: dict[tuple[int, int], int] = {}  # (input, channel id) → output channel id

    def out_channel(i: int, schema, channel) -> int:
        key = (i, channel.id)
        cid = cache.get(key)
        if cid is not None:
            return cid
        sid = 0
        skey = None
        if schema is not None:
            skey = (schema.name, schema.encoding, bytes(schema.data))
            sid = schema_ids.get(skey)
            if sid is None:
                sid = schema_ids[skey] = w.register_schema(*skey)
        ckey = (channel.topic, channel.message_encoding, skey)
        cid = channel_ids.get(ckey)
        if cid is None:
            cid = channel_ids[ckey] = w.register_channel(
                channel.topic, channel.message_encoding, sid, dict(channel.metadata))
        cache[key] = cid
        return cid
    return out_channel


def _stream(i: int, r: SeekingReader) -> Iterator[tuple[int, int, object, object, object]]:
    for schema, channel, message in r.iter_messages(log_time_order=True):
        yield message.log_time, i, schema, channel, message


def merge(inputs: Sequence[str | os.PathLike], out_path: str | os.PathLike,
          roles: Sequence[str] | None = None) -> int:
    """Write every message of ``inputs`` to ``out_path`` in log-time order.

    Parameters
    ----------
    inputs : sequence of path
        Finished recordings (recover truncated ones first).
    out_path : path
        Output (overwritten); must not be one of the inputs.
    roles : sequence of str, optional
        Names of the inputs for metadata prefixes; default :func:`input_role`.

    Returns
    -------
    int
        Messages written. Equal log times keep input order (first input first).
    """
    paths = [Path(p) for p in inputs]
    out = Path(out_path)
    if not paths:
        raise RecordingError("merge: no inputs")
    for p in paths:
        if out.exists() and os.path.samefile(p, out):
            raise RecordingError(f"merge: output {out} is also an input")
    files = [open(p, "rb") for p in paths]
    try:
        readers = [_reader(f, p) for f, p in zip(files, paths)]
        metas = [[(m.name, dict(m.metadata)) for m in r.iter_metadata()] for r in readers]
        if roles is None:
            roles = [input_role(p, dict(md)) for p, md in zip(paths, metas)]
        if len(roles) != len(paths):
            raise RecordingError("merge: roles and inputs differ in length")
        profiles = {r.get_header().profile for r in readers}

        out.parent.mkdir(parents=True, exist_ok=True)
        n = 0
        with open(out, "wb") as fo:
            w = Writer(fo, compression=CompressionType.ZSTD, index_types=IndexType.ALL,
                       enable_crcs=True, enable_data_crcs=True)
            w.start(profile=profiles.pop() if len(profiles) == 1 else "", library=LIBRARY)
            _write_metadata(w, metas, roles, paths)
            out_channel = _channel_map(w)
            for _t, i, schema, channel, message in heapq.merge(
                    *(_stream(i, r) for i, r in enumerate(readers)), key=lambda e: (e[0], e[1])):
                w.add_message(out_channel(i, schema, channel), message.log_time, message.data,
                              message.publish_time, message.sequence)
                n += 1
            w.finish()
        return n
    finally:
        for f in files:
            f.close()
