"""The companion's flight recording and output files (glue: files, the wall clock).

- ``check_output_path``: ``--log`` / ``--json`` are checked *before* the flight starts (a
  directory, a path under /proc, an unwritable place: a one-line ``CompanionError``).
- ``FlightRecording``: the companion's MCAP file (raw frames, decoded SITL messages, the
  per-step sample and internals, events). A write that fails (full disk, ``ulimit -f``) stops the
  recording cleanly: the file is cut back to its last complete flush (≤ 1 s of wall time ago)
  and finished with a DataEnd and a summary-less footer, so it stays a valid MCAP file; the
  flight goes on and ``error`` says what happened (one line).
- ``finish_log``: the companion's file, merged with the bundled SITL's, moved to ``--log``.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np

from companion.errors import CompanionError
from mavlink_defs.recording.channels import EVENT_SCHEMA, INTERNALS_SCHEMA, SAMPLE_SCHEMA, internals_record
from mavlink_defs.recording.foxglove import POSE_IN_FRAME_NAME, pose_in_frame_record, pose_in_frame_schema
from mavlink_defs.scenario import Scenario
from mavlink_defs.timebase import s_from_ns
from mavlink_defs.recording import topic_names

__all__ = ["check_output_path", "FlightRecording", "flight_metadata", "finish_log", "EVENT_SCHEMA",
           "INTERNALS_SCHEMA", "SAMPLE_SCHEMA"]

CHUNK_BYTES = 256 * 1024   # uncompressed bytes per MCAP chunk of the companion's recording
FLUSH_S = 1.0      # wall s between flushes: the most a full disk can cost of the recording
# Decoded messages and per-step channels deferred to close (FlightRecording ``inline=False``)? Off:
# deferring takes ~40 of ~80 us per step off the flight but adds ~95 us per step at close (the same
# JSON, encoded later), so the whole run is no faster, and a stopped flight (link lost, Ctrl-C) exits
# later by the rewrite of its file (~5 % of the flight's length at 500 Hz). Issue 11 measurements.
DEFER = False


def check_output_path(path: str, what: str) -> None:
    """Raise ``CompanionError`` (one line) unless a file can be written at ``path``.

    Creates missing parent directories; leaves an existing file untouched (opened for append,
    nothing written) and removes the empty file it created to check."""
    p = Path(path)
    if p.is_dir():
        raise CompanionError(f"{what} {path}: is a directory, not a file")
    existed = p.exists()
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        with open(p, "ab"):
            pass
    except OSError as e:
        raise CompanionError(f"{what} {path}: cannot be written ({e.strerror or e})") from None
    if not existed:
        p.unlink(missing_ok=True)


def _versions() -> dict:
    from importlib import metadata
    out = {}
    for pkg in ("hgdo-flight", "pymavlink", "numpy", "scipy", "mcap"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    from mavlink_defs.codegen import HASH_FILE
    out["dialect_sha256"] = HASH_FILE.read_text().strip() if HASH_FILE.exists() else "unknown"
    return out


def flight_metadata(scenario: Scenario, loop, seed: int, lockstep: bool, duration: float | None) -> dict:
    """The metadata records of a companion recording (``replay --check`` rebuilds the flight from them)."""
    return {"recording": {"role": "companion"},
            "flight": {"scenario": scenario.name, "scenario_path": str(scenario.path),
                       "scenario_sha256": scenario.sha256, "controller": loop.name, "mode": loop.mode,
                       "seed": str(seed), "lockstep": str(lockstep), "rate_hz": str(loop.rate_hz),
                       "duration": "" if duration is None else repr(duration), "gains": loop.gains_path},
            "companion": {"json": json.dumps(scenario.companion)},
            "versions": _versions(),
            "wall_clock": {"utc_start_ns": str(time.time_ns()),
                           "note": "UTC [ns since 1970] when the flight started (log time 0 ≈ this)"}}


class FlightRecording:
    """The companion's recorder (or nothing when ``path`` is None); see the module docstring.

    ``t_ns`` is the log time of what is written now: the FC time of the current state [ns].
    ``inline``: write the decoded messages and per-step channels as JSON at once (default: ``not
    DEFER``) instead of packing them and building their JSON at close (``Recorder.defer``)."""

    def __init__(self, path: str | None, meta: dict, vehicle=None, inline: bool | None = None) -> None:
        self.rec = None
        self.inline = (not DEFER) if inline is None else inline
        # the nominal mass [kg] and diagonal inertia [kg·m²] that turn d̂ into force/torque channels
        self.nominal = (vehicle.mass, vehicle.inertia) if vehicle is not None else (float("nan"), (float("nan"),) * 3)
        self.path = path
        self.t_ns = 0
        self.error: str | None = None
        self._last_flush = time.monotonic()
        if path:
            from mavlink_defs.recording.recorder import Recorder
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            try:
                # 256 KiB chunks: a full disk costs at most one chunk (with the default 1 MiB the
                # first chunk alone could exceed what is left, leaving a file with no messages)
                self.rec = Recorder(path, profile="companion", metadata=meta, flush_interval_s=1e9,
                                    chunk_size=CHUNK_BYTES)
                self.rec.flush()
            except OSError as e:
                self._failed(e)

    @property
    def on(self) -> bool:
        return self.rec is not None

    def _call(self, name: str, *args) -> None:
        if self.rec is None:
            return
        try:
            getattr(self.rec, name)(*args)
            if time.monotonic() - self._last_flush >= FLUSH_S:
                self.rec.flush()
                self._last_flush = time.monotonic()
        except OSError as e:
            self._failed(e)

    def _failed(self, e: OSError) -> None:
        """Stop recording after a failed write: cut back to the last complete record, finish the file."""
        rec, self.rec = self.rec, None
        if rec is not None:
            try:
                rec.close()
            except Exception:   # noqa: BLE001 - the disk is full: finishing fails too, the file is closed
                pass
        why = "disk full" if e.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT) else (e.strerror or str(e))
        self.error = f"recording stopped at t = {s_from_ns(self.t_ns):.2f} s: {why}; {self.path} holds the flight up to then"
        self.error += _finish_cut(self.path)

    def tap(self, direction: str, data: bytes) -> None:
        self._call("raw", direction, self.t_ns, data)

    def decoded(self, msg) -> None:
        """A message from the SITL (parsed from a ``companion.rx`` frame): decoded at close."""
        if self.inline:
            self._call("decoded", "sitl", msg, self.t_ns)
        else:
            self._call("defer_decoded", "sitl", "companion.rx", msg, self.t_ns)

    def log(self, severity: int, text: str) -> None:
        self._call("log", self.t_ns, severity, text, "sitl")

    def event(self, name: str, **data) -> None:
        self._call("json", topic_names.COMPANION_EVENTS, "companion.Event", EVENT_SCHEMA, {"event": name, **data}, self.t_ns)

    def json(self, topic: str, schema_name: str, schema: dict, data: dict, t_ns: int) -> None:
        self._call("json", topic, schema_name, schema, data, t_ns)

    def metadata(self, name: str, data: dict) -> None:
        self._call("metadata", name, data)

    def step(self, smp, euler_cmd, u) -> None:
        """The per-step channels: internals, sample, reference pose (ENU [m], [rad]); packed now and
        written as JSON at close (``Recorder.defer``), or as JSON now when ``inline``."""
        if self.rec is None:
            return
        t_ns = self.t_ns
        lists = self.inline          # JSON now wants lists; the packer takes numpy arrays whole (same values)
        conv = (lambda a: a.tolist()) if lists else (lambda a: a)
        euler_d = smp.internals.get("euler_d", (0.0, 0.0, smp.ref.yaw))
        records = ((topic_names.COMPANION_INTERNALS, "companion.Internals", INTERNALS_SCHEMA,
                    internals_record(smp.internals, *self.nominal, as_lists=lists)),
                   (topic_names.COMPANION_SAMPLE, "companion.Sample", SAMPLE_SCHEMA,
                    {"t": smp.t, "phase": smp.phase, "p": conv(smp.state.p), "p_d": conv(smp.ref.p),
                     "euler": conv(smp.state.euler),
                     "euler_d": euler_d if not lists and type(euler_d) is np.ndarray else list(euler_d),
                     "euler_cmd": conv(euler_cmd), "u": conv(u)}),
                   ("/companion/reference", POSE_IN_FRAME_NAME, pose_in_frame_schema,
                    pose_in_frame_record(t_ns, "world", smp.ref.p, (1.0, 0.0, 0.0, 0.0))))
        if self.inline:
            for topic, name, schema, data in records:
                self._call("json", topic, name, schema, data, t_ns)
        else:
            self._call("defer", t_ns, records)

    def close(self) -> None:
        if self.rec is not None:
            try:
                self.rec.close()
            except OSError as e:
                self._failed(e)
            self.rec = None


def _finish_cut(path: str) -> str:
    """Cut ``path`` back to its last complete record and make it a finished file again, rebuilt with
    its indexes (``recover``). Where the copy finds no room (the disk is full) the cut goes back
    further, to 3/4 and 1/2 of the data, before the file is sealed in place without indexes (still
    valid MCAP). Returns "" or a note for the error line."""
    from mavlink_defs.recording.recover import recover
    from mavlink_defs.recording.seal import last_complete_record, seal_truncated
    tmp = f"{path}.recover{os.getpid()}"
    try:
        end = last_complete_record(path)
        for budget in (end, end * 3 // 4, end // 2):
            with open(path, "r+b") as f:
                f.truncate(last_complete_record(path, budget))     # frees what the partial record held
            try:
                recover(path, tmp)
                os.replace(tmp, path)
                return ""
            except Exception:  # noqa: BLE001 - no room for the copy: cut further back
                Path(tmp).unlink(missing_ok=True)
        seal_truncated(path)
        return " (no indexes: `companion recover` rebuilds them)"
    except OSError as e:
        return f" (could not be finished: {e.strerror or e})"


def finish_log(log_path: str | None, own_log: str | None, sitl_log: str | None) -> tuple[str | None, str | None]:
    """(final path or None, error or None): our file merged with the SITL's (if any) at ``log_path``."""
    if not log_path or not own_log or not os.path.exists(own_log):
        return None, None
    try:
        if sitl_log is not None and os.path.exists(sitl_log):
            from mavlink_defs.recording.merge import merge
            Path(log_path).parent.mkdir(parents=True, exist_ok=True)
            merge([own_log, sitl_log], log_path)
        elif own_log != log_path:
            shutil.move(own_log, log_path)
    except Exception as e:  # noqa: BLE001 - a full disk or a SITL file cut short: report, keep the result
        try:
            if own_log != log_path:
                shutil.move(own_log, log_path)     # our own (valid) file at least
            return log_path, f"the recordings could not be merged ({type(e).__name__}: {e}); {log_path} is ours alone"
        except OSError:
            return None, f"the recording could not be written to {log_path} ({type(e).__name__}: {e})"
    return log_path, None
