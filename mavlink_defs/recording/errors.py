"""The recording package's one exception type."""

from __future__ import annotations

__all__ = ["RecordingError"]


class RecordingError(ValueError):
    """A recording is invalid, unreadable, or used wrongly (the message gives the facts)."""
