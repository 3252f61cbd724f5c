"""Rebuild a valid recording from a truncated one (process killed, disk full, power cut).

Reads the input's records one by one — framing checked by hand (opcode + length must fit in
the file), each record parsed with the mcap stream reader, each chunk decompressed and
CRC-checked — and stops at the first incomplete or broken record. Every complete chunk is
kept; schemas, channels, messages and metadata are rewritten into a new, finished, indexed
file. A chunk is all-or-nothing (a chunk with a bad CRC is dropped with everything after it).
"""

from __future__ import annotations

import io
import os
import struct
from dataclasses import dataclass
from pathlib import Path

from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, IndexType, Writer

from mavlink_defs.recording.errors import RecordingError

__all__ = ["recover", "RecoverReport"]

_MAGIC = bytes((137, 77, 67, 65, 80, 48, 13, 10))
_REC_HEAD = struct.Struct("<BQ")


@dataclass(frozen=True)
class RecoverReport:
    """Outcome of :func:`recover`.

    Attributes
    ----------
    messages : int
        Messages written to the output.
    chunks : int
        Complete input chunks kept.
    lost_bytes : int
        Bytes of the input after the last complete, valid record (0 for a finished file,
        whose summary section is rebuilt rather than copied).
    complete : bool
        The input was in fact a finished file (DataEnd found).
    reason : str
        Why reading stopped (``"end of file"``, ``"truncated record"``, ``"bad chunk: …"``,
        ``"data end"``).
    """

    messages: int
    chunks: int
    lost_bytes: int
    complete: bool = False
    reason: str = ""


def _parse_one(blob: bytes):
    return next(StreamReader(io.BytesIO(blob), skip_magic=True, emit_chunks=True).records)


def recover(truncated_path: str | os.PathLike, out_path: str | os.PathLike) -> RecoverReport:
    """Write to ``out_path`` every message of ``truncated_path`` up to the first broken record.

    Raises
    ------
    RecordingError
        If the input does not start with the MCAP magic and a Header record, or if input and
        output are the same file.
    """
    src, dst = Path(truncated_path), Path(out_path)
    if dst.exists() and src.exists() and os.path.samefile(src, dst):
        raise RecordingError("recover: out_path must differ from truncated_path")
    blob = src.read_bytes()
    n = len(blob)
    if blob[:8] != _MAGIC:
        raise RecordingError(f"{src}: not an MCAP file (bad magic)")
    pos = 8
    header: Header | None = None
    pending: list = []  # records in file order, kept only once their container is complete
    chunks = 0
    complete = False
    reason = "end of file"
    good_end = pos
    while True:
        if pos + _REC_HEAD.size > n:
            reason = "end of file" if pos == n else "truncated record"
            break
        opcode, length = _REC_HEAD.unpack_from(blob, pos)
        end = pos + _REC_HEAD.size + length
        if end > n:
            reason = "truncated record"
            break
        try:
            record = _parse_one(blob[pos:end])
        except Exception as exc:  # garbage where a record should be
            reason = f"bad record at {pos}: {type(exc).__name__}: {exc}"
            break
        if isinstance(record, Chunk):
            try:
                inner = breakup_chunk(record, validate_crc=True)
            except Exception as exc:
                reason = f"bad chunk at {pos}: {type(exc).__name__}: {exc}"
                break
            pending.extend(inner)
            chunks += 1
        elif isinstance(record, Header):
            header = record
        elif isinstance(record, (Schema, Channel, Message, Metadata)):
            pending.append(record)
        elif isinstance(record, (DataEnd, Footer)) or opcode == Opcode.DATA_END:
            complete = True
            reason = "data end"
            good_end = n  # a finished file: the summary after DataEnd is rebuilt, not lost
            break
        pos = end
        good_end = end
    if header is None:
        raise RecordingError(f"{src}: no complete Header record")

    dst.parent.mkdir(parents=True, exist_ok=True)
    messages = 0
    with open(dst, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD, index_types=IndexType.ALL,
                   enable_crcs=True, enable_data_crcs=True)
        w.start(profile=header.profile, library=header.library)
        schema_ids: dict[int, int] = {0: 0}
        channel_ids: dict[int, int] = {}
        for rec in pending:
            if isinstance(rec, Schema):
                if rec.id not in schema_ids:
                    schema_ids[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel):
                if rec.id not in channel_ids:
                    channel_ids[rec.id] = w.register_channel(
                        rec.topic, rec.message_encoding, schema_ids.get(rec.schema_id, 0),
                        dict(rec.metadata))
            elif isinstance(rec, Message):
                cid = channel_ids.get(rec.channel_id)
                if cid is None:  # channel record lost: cannot happen with our writer
                    continue
                w.add_message(cid, rec.log_time, rec.data, rec.publish_time, rec.sequence)
                messages += 1
            elif isinstance(rec, Metadata):
                w.add_metadata(rec.name, dict(rec.metadata))
        w.add_metadata("recover", {"source": str(src), "lost_bytes": str(n - good_end),
                                   "chunks": str(chunks), "reason": reason})
        w.finish()
    return RecoverReport(messages=messages, chunks=chunks, lost_bytes=n - good_end,
                         complete=complete, reason=reason)
