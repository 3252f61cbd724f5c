"""Read and check recordings written by :class:`~mavlink_defs.recording.recorder.Recorder`.

All functions take a path and open/close the file themselves. Iteration is in log-time
order (ties in file order) and needs a finished file (summary + indexes); for a truncated file
run :func:`~mavlink_defs.recording.recover.recover` first.
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from dataclasses import dataclass
from typing import Iterable, Iterator

from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Chunk, DataEnd, Footer, Message, Metadata, Schema, Channel, Statistics
from mcap.stream_reader import StreamReader, breakup_chunk

from mavlink_defs.recording.errors import RecordingError
from mavlink_defs.recording.recorder import RAW_TOPIC_PREFIX

__all__ = ["iter_raw", "iter_json", "iter_messages", "read_metadata", "summary_counts", "topics",
           "validate", "ValidationReport"]

_FOOTER_LEN = 1 + 8 + 8 + 8 + 4
_MAGIC_LEN = 8


_MCAP_MAGIC = b"\x89MCAP0\r\n"


def _open_reader(f) -> SeekingReader:
    name = getattr(f, "name", f)
    head = f.read(_MAGIC_LEN)
    f.seek(0)
    if head != _MCAP_MAGIC:
        raise RecordingError(f"{name}: not an MCAP file ({'empty' if not head else 'no MCAP magic at the start'})")
    try:
        reader = SeekingReader(f)
        summary = reader.get_summary()
    except Exception as exc:  # truncated / not finished: no footer at the end
        raise RecordingError(f"{getattr(f, 'name', f)}: no readable summary/footer ({exc}); "
                             f"is the file truncated? run recover() first") from exc
    if summary is None:
        raise RecordingError(f"{getattr(f, 'name', f)}: file has no summary section")
    return reader


def topics(path: str | os.PathLike) -> dict[str, str]:
    """Topics of a recording → their schema name (``""`` for schemaless raw channels)."""
    with open(path, "rb") as f:
        summary = _open_reader(f).get_summary()
        return {c.topic: (summary.schemas[c.schema_id].name if c.schema_id else "")
                for c in summary.channels.values()}


def iter_messages(path: str | os.PathLike, topics_: Iterable[str] | None = None
                  ) -> Iterator[tuple[int, str, bytes]]:
    """Every message (or those of ``topics_``) as ``(log_time_ns, topic, data)`` in time order."""
    with open(path, "rb") as f:
        reader = _open_reader(f)
        wanted = None if topics_ is None else list(topics_)
        if wanted is not None and not wanted:
            return
        for _schema, channel, message in reader.iter_messages(topics=wanted, log_time_order=True):
            yield message.log_time, channel.topic, message.data


def iter_raw(path: str | os.PathLike, direction: str | Iterable[str] | None = None
             ) -> Iterator[tuple[int, str, bytes]]:
    """Raw frames as ``(log_time_ns, direction, frame_bytes)`` in log-time order.

    Parameters
    ----------
    path : path
        Recording.
    direction : str or iterable of str, optional
        ``"sitl.tx"`` etc.; one, several, or None for every raw channel.
    """
    with open(path, "rb") as f:
        reader = _open_reader(f)
        summary = reader.get_summary()
        raw = [c.topic for c in summary.channels.values()
               if c.topic.startswith(RAW_TOPIC_PREFIX) and c.message_encoding == "mavlink"]
        if direction is not None:
            dirs = {direction} if isinstance(direction, str) else set(direction)
            raw = [t for t in raw if t[len(RAW_TOPIC_PREFIX):] in dirs]
        if not raw:
            return
        n = len(RAW_TOPIC_PREFIX)
        for _schema, channel, message in reader.iter_messages(topics=raw, log_time_order=True):
            yield message.log_time, channel.topic[n:], message.data


def iter_json(path: str | os.PathLike, topic_prefix: str = "/"
              ) -> Iterator[tuple[int, str, dict]]:
    """JSON messages of topics starting with ``topic_prefix`` as ``(log_time_ns, topic, dict)``.

    ``topic_prefix`` is a plain string prefix (``"/mavlink/sitl.tx/"``, ``"/tf"``,
    ``"/mavlink/companion.rx/ATTITUDE"`` …), in log-time order.
    """
    with open(path, "rb") as f:
        reader = _open_reader(f)
        summary = reader.get_summary()
        wanted = [c.topic for c in summary.channels.values()
                  if c.topic.startswith(topic_prefix) and c.message_encoding == "json"]
        if not wanted:
            return
        loads = json.loads
        for _schema, channel, message in reader.iter_messages(topics=wanted, log_time_order=True):
            yield message.log_time, channel.topic, loads(message.data)


def read_metadata(path: str | os.PathLike) -> dict[str, dict[str, str]]:
    """All metadata records: name → string map (a repeated name: the last record wins)."""
    with open(path, "rb") as f:
        reader = _open_reader(f)
        return {m.name: dict(m.metadata) for m in reader.iter_metadata()}


def summary_counts(path: str | os.PathLike) -> dict[str, int]:
    """Message count per topic from the summary statistics (no message is read)."""
    with open(path, "rb") as f:
        summary = _open_reader(f).get_summary()
        if summary.statistics is None:
            raise RecordingError(f"{path}: no statistics record in the summary")
        out = {c.topic: 0 for c in summary.channels.values()}
        for cid, n in summary.statistics.channel_message_counts.items():
            out[summary.channels[cid].topic] += n
        return out


@dataclass(frozen=True)
class ValidationReport:
    """What :func:`validate` checked.

    Attributes
    ----------
    messages, chunks, schemas, channels, metadata : int
        Records found in the data section.
    data_crc_checked : bool
        The data section carried a CRC (non-zero) and it matched.
    summary_crc_checked : bool
        The footer carried a summary CRC and it matched.
    """

    messages: int
    chunks: int
    schemas: int
    channels: int
    metadata: int
    data_crc_checked: bool
    summary_crc_checked: bool


class _Tally:
    """What the sequential pass of :func:`validate` counts; summary-section copies of schemas and
    channels (after DataEnd) are not counted again."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.messages = self.chunks = self.schemas = self.metadata = 0
        self.channel_ids: set[int] = set()
        self.per_channel: dict[int, int] = {}
        self.data_end: DataEnd | None = None
        self.footer: Footer | None = None

    def inner(self, record) -> None:
        """A record inside a chunk."""
        if isinstance(record, Message):
            self.messages += 1
            self.per_channel[record.channel_id] = self.per_channel.get(record.channel_id, 0) + 1
        elif isinstance(record, Channel):
            self.channel_ids.add(record.id)
        elif isinstance(record, Schema):
            self.schemas += 1

    def add(self, record) -> None:
        """A top-level record, in file order."""
        if isinstance(record, Chunk):
            self.chunks += 1
            for inner in breakup_chunk(record, validate_crc=True):
                self.inner(inner)
        elif isinstance(record, (Message, Channel, Schema)):
            if isinstance(record, Message) or self.data_end is None:
                self.inner(record)
        elif isinstance(record, Metadata):
            self.metadata += 1
        elif isinstance(record, DataEnd):
            self.data_end = record
        elif isinstance(record, Statistics):
            self.check(record)
        elif isinstance(record, Footer):
            self.footer = record

    def check(self, stats: Statistics) -> None:
        """Raise unless ``stats`` agrees with the data section read so far."""
        path, messages, chunks = self.path, self.messages, self.chunks
        if stats.message_count != messages:
            raise RecordingError(f"{path}: statistics say {stats.message_count} messages, "
                                 f"data section has {messages}")
        if stats.chunk_count != chunks:
            raise RecordingError(f"{path}: statistics say {stats.chunk_count} chunks, "
                                 f"data section has {chunks}")
        for cid, n in stats.channel_message_counts.items():
            if self.per_channel.get(cid, 0) != n:
                raise RecordingError(f"{path}: channel {cid}: statistics {n} messages, "
                                     f"data section {self.per_channel.get(cid, 0)}")


def _sequential_pass(path: str) -> _Tally:
    """Every record read in order with CRC validation; statistics checked on the way."""
    tally = _Tally(path)
    try:
        with open(path, "rb") as f:
            for record in StreamReader(f, emit_chunks=True, validate_crcs=True).records:
                tally.add(record)
    except RecordingError:
        raise
    except Exception as exc:  # CRCValidationError, EndOfFile, InvalidMagic, struct.error …
        raise RecordingError(f"{path}: invalid MCAP: {type(exc).__name__}: {exc}") from exc
    if tally.data_end is None or tally.footer is None:
        raise RecordingError(f"{path}: no DataEnd/Footer record (unfinished file)")
    return tally


def _summary_crc_checked(path: str, footer: Footer) -> bool:
    """Check the footer's summary CRC if it has one (True then); raise on a mismatch or no summary."""
    checked = False
    with open(path, "rb") as f:
        blob = f.read()
    if footer.summary_crc != 0:
        footer_start = len(blob) - _MAGIC_LEN - _FOOTER_LEN
        if blob[footer_start] != Opcode.FOOTER:
            raise RecordingError(f"{path}: footer not where expected")
        start = footer.summary_start if footer.summary_start else footer_start
        crc = zlib.crc32(blob[start:footer_start + 1 + 8 + 8 + 8])
        if crc != footer.summary_crc:
            raise RecordingError(f"{path}: summary CRC mismatch: footer {footer.summary_crc}, "
                                 f"computed {crc}")
        checked = True
    if footer.summary_start == 0:
        raise RecordingError(f"{path}: no summary section (no indexes)")
    return checked


def _indexed_messages(path: str, chunks: int) -> int:
    """Messages the index-based reader returns."""
    try:
        with open(path, "rb") as f:
            reader = SeekingReader(f, validate_crcs=True)
            summary = reader.get_summary()
            if not summary.chunk_indexes and chunks:
                raise RecordingError(f"{path}: {chunks} chunks but no chunk index")
            return sum(1 for _ in reader.iter_messages(log_time_order=False))
    except RecordingError:
        raise
    except (McapError, ValueError, struct.error) as exc:
        raise RecordingError(f"{path}: index-based read failed: {exc}") from exc


def validate(path: str | os.PathLike) -> ValidationReport:
    """Read the whole file with CRC validation and cross-check the summary; raise on any error.

    Checks: magic at both ends; every record parses; every chunk decompresses and its CRC
    matches; the data-section CRC (in DataEnd) matches; the summary CRC (in the footer)
    matches; statistics (message/chunk/channel counts) agree with what was read; and the
    index-based reader returns as many messages as the sequential pass.

    Raises
    ------
    RecordingError
        With the first problem found.
    """
    path = os.fspath(path)
    t = _sequential_pass(path)
    summary_crc_checked = _summary_crc_checked(path, t.footer)
    indexed = _indexed_messages(path, t.chunks)
    if indexed != t.messages:
        raise RecordingError(f"{path}: indexes reach {indexed} messages, data section has {t.messages}")
    return ValidationReport(messages=t.messages, chunks=t.chunks, schemas=t.schemas,
                            channels=len(t.channel_ids), metadata=t.metadata,
                            data_crc_checked=t.data_end.data_section_crc != 0,
                            summary_crc_checked=summary_crc_checked)
