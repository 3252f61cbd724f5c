"""Live view: a recording's channels served over the Foxglove WebSocket protocol (glue).

``LiveServer`` wraps ``foxglove-sdk`` (the optional ``[live]`` extra): feed it with
``Recorder.add_listener(server.listener)`` and every JSON message recorded is also published
live on the same topic. ``/tf`` (``foxglove.FrameTransform``) and ``/live/fix``
(``foxglove.LocationFix``) go out as typed Foxglove messages, so the 3D and Map panels read them;
everything else as JSON. Times are the recording's log times [ns] (sim/FC time, lockstep-safe).

A process that records but does not serve (the bundled SITL under ``companion fly --foxglove``)
forwards a few topics to the serving process with ``RelaySender``: one JSON datagram
``[topic, log_time_ns, message]`` per message over loopback UDP, received by ``RelayReceiver``.
A lost datagram is a lost live sample, never a change to the flight or its recording.
"""

from __future__ import annotations

import json
import math
import socket
import threading
from typing import Any, Callable, Mapping

from mavlink_defs.recording.errors import RecordingError
from mavlink_defs.recording.jsonify import dumps_jsonable
from mavlink_defs.timebase import sec_nsec_from_ns
from mavlink_defs.recording import topic_names

__all__ = [
    "LiveServer",
    "LiveUnavailable",
    "RelaySender",
    "RelayReceiver",
    "require_foxglove",
    "with_location_fix",
    "DEFAULT_PORT",
    "TF_TOPIC",
    "FIX_TOPIC",
    "RELAYED_TOPICS",
    "SITL_TOPICS",
]

DEFAULT_PORT = 8765  # Foxglove's default WebSocket port
TF_TOPIC = topic_names.TF
FIX_TOPIC = topic_names.LIVE_FIX
SITL_TOPICS = (topic_names.SITL_TRUTH, topic_names.SITL_EVENTS)  # the SITL's JSON channels
RELAYED_TOPICS = (*SITL_TOPICS, TF_TOPIC, FIX_TOPIC)
_R_EARTH = 6378137.0  # m, WGS-84 equatorial radius (flat-earth offset from home)

Listener = Callable[[str, int, Mapping[str, Any]], None]


class LiveUnavailable(RecordingError):
    """``foxglove-sdk`` is not installed."""


def require_foxglove():
    """The ``foxglove`` module, or ``LiveUnavailable`` with a one-line install hint."""
    try:
        import foxglove
    except ImportError:
        raise LiveUnavailable(
            "--foxglove needs the foxglove-sdk package: pip install 'hgdo-flight[live]'"
        ) from None
    return foxglove


def _stamp(m, t_ns: int):
    sec, nsec = sec_nsec_from_ns(t_ns)
    return m.Timestamp(sec=sec, nsec=nsec)


class LiveServer:
    """A Foxglove WebSocket server on ``host:port`` (``port`` 0: a free one, see ``.port``).

    ``json_topics``, ``scene_topics`` (SceneUpdate), ``/tf`` and ``/live/fix`` get their channels
    before the server starts: a channel created while a client is still connecting can be
    advertised to it and then refused
    ("Unknown channel ID") by foxglove-sdk 0.30, so the channels known in advance never are.
    Other topics get theirs on first use.
    """

    def __init__(
        self,
        port: int = DEFAULT_PORT,
        host: str = "127.0.0.1",
        name: str = "hgdo-flight",
        json_topics: tuple[str, ...] = (),
        scene_topics: tuple[str, ...] = (),
    ) -> None:
        fg = require_foxglove()
        from foxglove import channels, messages

        self._m, self._ch = messages, channels
        self._ctx = fg.Context()
        self._json: dict[str, Any] = {t: self._json_channel(t) for t in json_topics}
        self._typed: dict[str, Any] = {
            TF_TOPIC: channels.FrameTransformChannel(TF_TOPIC, context=self._ctx),
            FIX_TOPIC: channels.LocationFixChannel(FIX_TOPIC, context=self._ctx),
            **{t: channels.SceneUpdateChannel(t, context=self._ctx) for t in scene_topics},
        }
        self._lock = threading.Lock()
        try:
            self._server = fg.start_server(name=name, host=host, port=int(port), context=self._ctx)
        except Exception as e:  # noqa: BLE001 - the SDK raises its own error types for a busy port
            raise LiveUnavailable(f"--foxglove: cannot serve on {host}:{port} ({e})") from None
        self.port = int(self._server.port)

    def _json_channel(self, topic: str) -> Any:
        return require_foxglove().Channel(topic, schema={"type": "object"}, context=self._ctx)

    def _channel(self, topic: str, factory: Callable[[], Any], table: dict) -> Any:
        with self._lock:
            c = table.get(topic)
            if c is None:
                c = table[topic] = factory()
            return c

    def json(self, topic: str, log_time_ns: int, data: Mapping[str, Any]) -> None:
        """Publish ``data`` (JSON-able, numpy allowed) on JSON channel ``topic``."""
        c = self._channel(topic, lambda: self._json_channel(topic), self._json)
        c.log(dumps_jsonable(data), log_time=int(log_time_ns))

    def tf(self, log_time_ns: int, d: Mapping[str, Any]) -> None:
        """Publish a ``foxglove.FrameTransform`` given as the recorder writes it (dict)."""
        m = self._m
        tr, q = d["translation"], d["rotation"]
        msg = m.FrameTransform(
            timestamp=_stamp(m, log_time_ns),
            parent_frame_id=d["parent_frame_id"],
            child_frame_id=d["child_frame_id"],
            translation=m.Vector3(**tr),
            rotation=m.Quaternion(**q),
        )
        self._channel(
            TF_TOPIC, lambda: self._ch.FrameTransformChannel(TF_TOPIC, context=self._ctx), self._typed
        ).log(msg, log_time=int(log_time_ns))

    def fix(self, log_time_ns: int, d: Mapping[str, Any]) -> None:
        """Publish a ``foxglove.LocationFix`` from {latitude, longitude [deg], altitude [m]}."""
        m = self._m
        msg = m.LocationFix(
            timestamp=_stamp(m, log_time_ns),
            frame_id="world",
            latitude=float(d["latitude"]),
            longitude=float(d["longitude"]),
            altitude=float(d["altitude"]),
        )
        self._channel(
            FIX_TOPIC, lambda: self._ch.LocationFixChannel(FIX_TOPIC, context=self._ctx), self._typed
        ).log(msg, log_time=int(log_time_ns))

    def scene(self, topic: str, log_time_ns: int, update: Any) -> None:
        """Publish a ``foxglove.messages.SceneUpdate`` on ``topic``."""
        self._channel(topic, lambda: self._ch.SceneUpdateChannel(topic, context=self._ctx), self._typed).log(
            update, log_time=int(log_time_ns)
        )

    def listener(self, topic: str, log_time_ns: int, data: Mapping[str, Any]) -> None:
        """``Recorder.add_listener`` callback: ``/tf`` and ``/live/fix`` typed, the rest JSON."""
        if topic == TF_TOPIC:
            self.tf(log_time_ns, data)
        elif topic == FIX_TOPIC:
            self.fix(log_time_ns, data)
        else:
            self.json(topic, log_time_ns, data)

    def close(self) -> None:
        """Stop serving (idempotent)."""
        if self._server is not None:
            self._server.stop()
            self._server = None


def with_location_fix(fn: Listener, home_deg_m: tuple[float, float, float]) -> Listener:
    """A listener that passes everything to ``fn`` and adds ``/live/fix`` for each ``/sitl/truth``.

    ``home_deg_m`` = (latitude [deg], longitude [deg], altitude AMSL [m]) of the NED origin; the
    fix is the true position offset from it on a flat earth (as the SITL's GLOBAL_POSITION_INT).
    """
    lat0, lon0, alt0 = home_deg_m

    def listener(topic: str, t_ns: int, d: Mapping[str, Any]) -> None:
        fn(topic, t_ns, d)
        if topic == topic_names.SITL_TRUTH:
            n, e, down = d["p_ned"]
            fn(
                FIX_TOPIC,
                t_ns,
                {
                    "latitude": lat0 + math.degrees(n / _R_EARTH),
                    "longitude": lon0 + math.degrees(e / (_R_EARTH * math.cos(math.radians(lat0)))),
                    "altitude": alt0 - down,
                },
            )

    return listener


class RelaySender:
    """A listener that forwards ``topics`` to ``host:port`` as JSON datagrams (module doc)."""

    def __init__(self, address: str, topics: tuple[str, ...] = RELAYED_TOPICS) -> None:
        host, _, port = address.rpartition(":")
        try:
            self.addr = (host or "127.0.0.1", int(port))
        except ValueError:
            raise RecordingError(f"--live-relay wants HOST:PORT, got {address!r}") from None
        self.topics = frozenset(topics)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def __call__(self, topic: str, log_time_ns: int, data: Mapping[str, Any]) -> None:
        if topic in self.topics:
            pkt = (
                b'["'
                + topic.encode()
                + b'",'
                + str(int(log_time_ns)).encode()
                + b","
                + dumps_jsonable(data)
                + b"]"
            )
            try:
                self.sock.sendto(pkt, self.addr)
            except OSError:
                pass  # nobody listening (yet): a live sample lost, the flight goes on

    def close(self) -> None:
        self.sock.close()


class RelayReceiver:
    """Receives ``RelaySender`` datagrams on a free loopback port (``.port``) and calls ``fn``."""

    def __init__(self, fn: Listener) -> None:
        self.fn = fn
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="live-relay", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                pkt = self.sock.recv(65536)
            except (socket.timeout, OSError):
                continue
            try:
                topic, t_ns, data = json.loads(pkt)
                self.fn(topic, int(t_ns), data)
            except Exception:  # noqa: BLE001 - a malformed or unserveable sample is dropped, not fatal
                continue

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.sock.close()
