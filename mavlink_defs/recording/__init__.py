"""MCAP recording of MAVLink traffic and of the processes' internals (DESIGN.md §7).

- :class:`Recorder` — write a recording (raw frames, decoded JSON, internals, Foxglove topics).
- :mod:`.reader` — iterate, read metadata/counts, :func:`validate` (CRC + index checks).
- :func:`export_tlog`, :func:`recover`, :func:`merge` — the offline tools' library halves.
- :mod:`.schema`, :mod:`.jsonify`, :mod:`.foxglove` — JSON schemas and the message → JSON step.
"""

from __future__ import annotations

from mavlink_defs.recording.errors import RecordingError
from mavlink_defs.recording.merge import merge
from mavlink_defs.recording.reader import (
    ValidationReport, iter_json, iter_messages, iter_raw, read_metadata, summary_counts, topics,
    validate,
)
from mavlink_defs.recording.recorder import Recorder, decoded_topic, raw_topic
from mavlink_defs.recording.recover import RecoverReport, recover
from mavlink_defs.recording.tlog import export_tlog

__all__ = [
    "Recorder", "RecordingError", "raw_topic", "decoded_topic",
    "iter_raw", "iter_json", "iter_messages", "read_metadata", "summary_counts", "topics",
    "validate", "ValidationReport",
    "export_tlog", "recover", "RecoverReport", "merge",
]
