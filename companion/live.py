"""``companion fly --foxglove [PORT]``: the flight live in Foxglove (glue; needs the ``[live]`` extra).

One WebSocket server (``mavlink_defs.recording.live.LiveServer``) carries

* every JSON message the companion records (``Recorder.add_listener``): ``/companion/sample``,
  ``/companion/internals``, ``/companion/reference``, decoded MAVLink ``/mavlink/sitl/*`` …;
* the bundled SITL's ``/sitl/truth``, ``/tf`` (world ENU → base_link FLU, true pose) and
  ``/live/fix`` (``foxglove.LocationFix`` of the true position), relayed from its process;
* views in **one frame and unit per quantity**, one scalar field per axis, for the Plot panel:

  - ``/live/truth``: x, y, z [m] ENU; roll, pitch, yaw [rad] (Z-Y-X, FLU → ENU); d1_x, d1_y, d1_z
    [m/s²] ENU (δa/m); d2_x, d2_y, d2_z [rad/s²] FLU (J⁻¹δb, the plant's true inertia);
  - ``/live/estimate``: the same position and attitude fields as the controller saw them (the FC
    estimate), plus x_ref, y_ref, z_ref [m] ENU;
  - ``/live/disturbance``: d1_x … d2_z, the controller's d̂1 [m/s²] ENU and d̂2 [rad/s²] FLU
    (absent for a controller without an observer);
  - ``/live/scene`` (``foxglove.SceneUpdate``): the vehicle (a body and two arms in base_link),
    its estimated path and the reference path (world).

``companion/data/foxglove_layout.json`` (``python -m companion.live --write-layout``) arranges a
3D panel, a Map panel and truth-vs-estimate and d̂-vs-d plots.
"""

from __future__ import annotations

import argparse
import math
from collections import deque
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from mavlink_defs.frames import enu_from_ned, euler_from_quat, flu_from_frd, q_enu_flu_from_ned_frd
from mavlink_defs.recording.live import SITL_TOPICS, LiveServer, RelayReceiver
from mavlink_defs.recording import topic_names
from mavlink_defs.timebase import sec_nsec_from_ns

__all__ = ["FlightLive", "LAYOUT_PATH", "layout_json", "truth_view"]

LAYOUT_PATH = Path(__file__).parent / "data" / "foxglove_layout.json"
SCENE_PERIOD_NS = 50_000_000  # 20 Hz of FC time: the scene and path update rate
PATH_POINTS = 2000  # last 100 s of path at 20 Hz
AXES3 = ("x", "y", "z")
EULER = ("roll", "pitch", "yaw")
LIVE_TOPICS = ("/live/truth", "/live/estimate", "/live/disturbance")
SCENE_TOPIC = topic_names.LIVE_SCENE


def _fields(prefix: str, v) -> dict[str, float]:
    return {f"{prefix}_{a}": float(x) for a, x in zip(AXES3, v, strict=True)}


def truth_view(d: Mapping[str, Any], inertia: np.ndarray) -> dict[str, float]:
    """``/live/truth`` from a ``/sitl/truth`` record (NED/FRD) and the true inertia (3,) [kg·m²]."""
    p = enu_from_ned(d["p_ned"])
    eu = euler_from_quat(q_enu_flu_from_ned_frd(d["q"]))
    out = {**dict(zip(AXES3, map(float, p), strict=True)), **dict(zip(EULER, map(float, eu), strict=True))}
    out.update(_fields("d1", enu_from_ned(d["force_dist_ned"]) / float(d["mass"])))
    out.update(_fields("d2", flu_from_frd(d["torque_dist_frd"]) / inertia))
    return out


class FlightLive:
    """The live server of one flight: the companion's recorder and the SITL's relay feed it."""

    def __init__(self, port: int, scenario) -> None:
        from companion.api import true_inertia

        self.server = LiveServer(
            port,
            json_topics=(
                *SITL_TOPICS,
                *LIVE_TOPICS,
                topic_names.COMPANION_SAMPLE,
                topic_names.COMPANION_INTERNALS,
                topic_names.COMPANION_EVENTS,
            ),
            scene_topics=(SCENE_TOPIC,),
        )
        self.port = self.server.port
        self.inertia = true_inertia(scenario)
        self._path: deque = deque(maxlen=PATH_POINTS)
        self._ref: deque = deque(maxlen=PATH_POINTS)
        self._next_scene_ns = 0
        self.relay = RelayReceiver(self._from_sitl)
        import sys

        print(f"companion: Foxglove live view on ws://127.0.0.1:{self.port}", file=sys.stderr, flush=True)

    def sitl_args(self) -> list[str]:
        """Command-line arguments that make the bundled SITL relay its truth here."""
        return ["--live-relay", f"127.0.0.1:{self.relay.port}"]

    def _from_sitl(self, topic: str, t_ns: int, d: Mapping[str, Any]) -> None:
        self.server.listener(topic, t_ns, d)
        if topic == topic_names.SITL_TRUTH:
            self.server.json("/live/truth", t_ns, truth_view(d, self.inertia))

    def listener(self, topic: str, t_ns: int, d: Mapping[str, Any]) -> None:
        """``Recorder.add_listener`` callback of the companion's recorder."""
        self.server.listener(topic, t_ns, d)
        if topic == topic_names.COMPANION_SAMPLE:
            est = {
                **dict(zip(AXES3, map(float, d["p"]), strict=True)),
                **dict(zip(EULER, map(float, d["euler"]), strict=True)),
                **{f"{a}_ref": float(x) for a, x in zip(AXES3, d["p_d"], strict=True)},
            }
            self.server.json("/live/estimate", t_ns, est)
            if t_ns >= self._next_scene_ns:
                self._next_scene_ns = t_ns + SCENE_PERIOD_NS
                self._path.append(tuple(map(float, d["p"])))
                self._ref.append(tuple(map(float, d["p_d"])))
                self.server.scene(SCENE_TOPIC, t_ns, self._scene(t_ns))
        elif topic == topic_names.COMPANION_INTERNALS and "d_hat1" in d:
            self.server.json(
                "/live/disturbance", t_ns, {**_fields("d1", d["d_hat1"]), **_fields("d2", d["d_hat2"])}
            )

    def _scene(self, t_ns: int):
        from foxglove import messages as m

        sec, nsec = sec_nsec_from_ns(t_ns)
        ts = m.Timestamp(sec=sec, nsec=nsec)
        unit = m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)

        def pose(x=0.0, y=0.0, z=0.0, yaw=0.0):
            return m.Pose(
                position=m.Vector3(x=x, y=y, z=z),
                orientation=m.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
            )

        def colour(r, g, b):
            return m.Color(r=r, g=g, b=b, a=1.0)

        arm = m.Vector3(x=0.5, y=0.04, z=0.02)  # m, a 0.25 m arm either side
        body = m.CubePrimitive(
            pose=pose(), size=m.Vector3(x=0.15, y=0.15, z=0.06), color=colour(0.2, 0.2, 0.2)
        )
        arms = [
            m.CubePrimitive(pose=pose(yaw=a), size=arm, color=colour(0.9, 0.3, 0.1))
            for a in (0.0, math.pi / 2)
        ]
        nose = m.ArrowPrimitive(
            pose=pose(),
            shaft_length=0.25,
            shaft_diameter=0.02,
            head_length=0.06,
            head_diameter=0.05,
            color=colour(0.1, 0.6, 0.9),
        )
        vehicle = m.SceneEntity(
            timestamp=ts, frame_id="base_link", id="vehicle", cubes=[body, *arms], arrows=[nose]
        )

        def strip(pts, c):
            return m.LinePrimitive(
                type=m.LinePrimitiveLineType.LineStrip,
                pose=m.Pose(position=m.Vector3(x=0, y=0, z=0), orientation=unit),
                thickness=2.0,
                scale_invariant=True,
                points=[m.Point3(x=x, y=y, z=z) for x, y, z in pts],
                color=c,
            )

        paths = m.SceneEntity(
            timestamp=ts,
            frame_id="world",
            id="paths",
            lines=[strip(self._path, colour(0.1, 0.8, 0.2)), strip(self._ref, colour(0.6, 0.6, 0.6))],
        )
        return m.SceneUpdate(entities=[vehicle, paths])

    def close(self) -> None:
        """Stop the relay and the server."""
        self.relay.close()
        self.server.close()


def layout_json() -> str:
    """The Foxglove layout of ``LAYOUT_PATH`` (built with ``foxglove.layouts``)."""
    import foxglove.layouts as fl

    def plot(title: str, series: list[tuple[str, str]], unit: str):
        return fl.PlotPanel(
            title=title,
            config=fl.PlotConfig(
                paths=[
                    fl.PlotSeries(value=v, label=lab, timestamp_method="receiveTime") for v, lab in series
                ],
                y_axis_label=unit,
            ),
        )

    pos = plot(
        "position: truth vs estimate vs reference (ENU)",
        [(f"/live/{src}.{a}", f"{a} {src}") for a in AXES3 for src in ("truth", "estimate")]
        + [(f"/live/estimate.{a}_ref", f"{a} reference") for a in AXES3],
        "m",
    )
    att = plot(
        "attitude: truth vs estimate",
        [(f"/live/{src}.{a}", f"{a} {src}") for a in EULER for src in ("truth", "estimate")],
        "rad",
    )
    def disturbance(k: str, title: str, unit: str):
        pairs = (("disturbance", "estimate"), ("truth", "true"))
        return plot(title, [(f"/live/{src}.{k}_{a}", f"{k} {a} {lab}") for a in AXES3 for src, lab in pairs], unit)

    d1 = disturbance("d1", "d̂1 vs true δa/m (ENU)", "m/s²")
    d2 = disturbance("d2", "d̂2 vs true J⁻¹δb (FLU)", "rad/s²")
    three = fl.ThreeDeePanel(
        title="vehicle, path and reference",
        config=fl.ThreeDeeConfig(
            follow_tf="base_link",
            fixed_frame="world",
            follow_mode="follow-position",
            layers={"grid": fl.BaseRendererGridLayerSettings()},
        ),
    )
    view = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(proportion=2, content=three),
            fl.SplitItem(content=fl.MapPanel(title="location fix")),
        ],
    )
    plots = fl.SplitContainer(direction="column", items=[fl.SplitItem(content=p) for p in (pos, att, d1, d2)])
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row", items=[fl.SplitItem(content=view), fl.SplitItem(content=plots)]
        )
    ).to_json()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m companion.live", description="write the Foxglove layout file"
    )
    ap.add_argument("--write-layout", default=str(LAYOUT_PATH), metavar="PATH", help="output path")
    a = ap.parse_args(argv)
    Path(a.write_layout).write_text(layout_json() + "\n")
    print(f"wrote {a.write_layout}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
