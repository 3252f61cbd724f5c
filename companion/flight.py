"""One flight over MAVLink: options in, ``FlightResult`` out (glue).

``fly`` wires the parts, each in its own module:

- ``companion.flight_launch``: the bundled SITL and the impairment proxy as subprocesses, the
  wait for the autopilot's heartbeat;
- ``companion.flight_sequence``: the phases (CONNECT → STREAM → ARM → OFFBOARD → TRACK →
  LAND | HOLD → DONE, or ABORT with a reason), a pure state machine;
- ``companion.flight_run``: the loop: state in, sequencer actions and the controller's
  setpoint out, watchdogs on the state stream and the FC's mode;
- ``companion.flight_record``: the recording, output-path checks, merging with the SITL's file;
- ``companion.flight_steps`` / ``companion.flight_result``: the per-step metrics columns and
  the result (truth metrics from the SITL's recording or the in-process runner).

The sequence is what a PX4 offboard user does: wait for the autopilot heartbeat, ask for the
state stream (ODOMETRY) at the control rate with SET_MESSAGE_INTERVAL, stream setpoints, arm,
request OFFBOARD, fly, then land and disarm (or hold, for the paper's airborne scenario).
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from companion.control_loop import build_loop
from companion.errors import CompanionError
from companion.flight_launch import ImpairProxy, Sitl, make_tmpdir, wait_autopilot
from companion.flight_record import FlightRecording, check_output_path, finish_log, flight_metadata
from companion.flight_result import FlightResult, build_result, read_truth_for
from companion.flight_run import FlightRun
from companion.flight_sequence import Sequencer
from companion.flight_steps import StepLog
from companion.link.client import MavlinkClient
from mavlink_defs.mav import mav
from mavlink_defs.proc import free_udp_port
from mavlink_defs.recording.channels import TRUTH_SCHEMA, truth_record
from mavlink_defs.scenario import Scenario, load_scenario
from mavlink_defs.timebase import US_PER_S

__all__ = ["FlightOptions", "FlightResult", "fly", "default_log_path"]

PRESTREAM_S = 0.5          # s of FC time of setpoints before arming/OFFBOARD (PX4 wants > 2 Hz)
LAND_TIMEOUT_S = 60.0      # s of FC time for landing + auto-disarm
TRUTH_TAIL_S = 0.05        # s of FC time flown on after the last step, so the SITL's truth (50 Hz) spans it
# Streams a companion that reads ODOMETRY does not need on its link; turned off as a MAVROS or
# MAVSDK user trims an onboard link, so the link carries what the control loop uses.
QUIET_STREAMS = (mav.MAVLINK_MSG_ID_ATTITUDE, mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                 mav.MAVLINK_MSG_ID_HIGHRES_IMU, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                 mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED)


@dataclass
class FlightOptions:
    scenario: "str | Scenario" = "paper"   # bundled name, path, or an already loaded Scenario
    controller: str | None = None
    mode: str | None = None
    duration: float | None = None
    connect: str | None = None
    lockstep: bool = True
    seed: int | None = None
    json_path: str | None = None
    log_path: str | None = None          # None: logs/<UTC>-<scenario>-<controller>.mcap; "" : no recording
    progress: bool = True
    gains: str | None = None             # gains file (name or path); None: the scenario's
    spin_s: float | None = None          # link busy-poll before blocking; 0 when sharing a process
    pump: object = None                  # in-process: called instead of blocking (advances the SITL)
    clock: object = None                 # in-process: the SITL's sim clock [s] for liveness (default: wall)
    impair: str | None = None            # link impairment spec (mavlink_defs.impair) between the bundled SITL and us
    signing_key: bytes | None = None     # MAVLink 2 signing on both sides (the bundled SITL gets it by environment)
    truth: Callable[[], Iterable[tuple[int, dict]]] | None = None   # in-process: the SITL's /sitl/truth records
    resume: bool = False                 # OFFBOARD lost while tracking: take control back instead of stopping
    keep_samples: bool = True            # keep every step's Sample in ``result.samples`` (grows with the flight)
    gcs: str | None = None               # the bundled SITL's GCS link (QGC, MAVProxy); None: none
    foxglove: int | None = None          # serve the flight live to Foxglove on this port (companion.live)
    state_timeout_s: float | None = None  # wall s without a state before the flight stops (None: 0.5, lockstep 1.0)


def default_log_path(scenario: str, controller: str, logs_dir: str | Path = "logs") -> Path:
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    return Path(logs_dir) / f"{stamp}-{scenario}-{controller}.mcap"


@dataclass
class _Files:
    """Where the flight writes: the final ``log`` (None: no recording), our file, the SITL's."""
    log: str | None
    tmpdir: str
    own: str | None
    sitl: str | None


def _files(opts: FlightOptions, scenario: Scenario, ctrl_name: str) -> _Files:
    """Check the output paths (before anything flies) and plan the recording files."""
    log = str(default_log_path(scenario.name, ctrl_name)) if opts.log_path is None else (opts.log_path or None)
    for path, what in ((log, "--log"), (opts.json_path, "--json")):
        if path:
            check_output_path(path, what)
    tmpdir = make_tmpdir()
    own = os.path.join(tmpdir, "companion.mcap") if (log and opts.connect is None) else log
    if own is None and opts.foxglove is not None:    # the live view is fed by the recorder: record anyway
        own = os.path.join(tmpdir, "companion.mcap")
    # the bundled SITL always records (its truth channel is where the metrics come from); the file
    # is merged into the flight's recording, or deleted with tmpdir when there is none (--log none)
    sitl = os.path.join(tmpdir, "sitl.mcap") if opts.connect is None else None
    return _Files(log, tmpdir, own, sitl)


class _Links:
    """The client and what ``fly`` started for it (SITL, proxy); ``close`` stops them all."""

    def __init__(self, opts: FlightOptions, scenario: Scenario, seed: int, sitl_log: str | None, tap,
                 sitl_extra: Iterable[str] = ()) -> None:
        self.client = self.sitl = self.proxy = None
        self.lockstep = opts.lockstep
        if opts.impair is not None:
            if opts.connect is not None:
                raise CompanionError("--impair inserts a proxy in front of the bundled SITL; "
                                     "it cannot be used with --connect")
            self.lockstep = False    # latency and loss are wall-clock effects: a lost answer would stall lockstep
        port = free_udp_port() if opts.connect is None else None
        self.url = f"udpin:127.0.0.1:{port}" if port is not None else opts.connect
        try:
            if opts.impair is not None:
                self.proxy = ImpairProxy(opts.impair, port)
            self.client = MavlinkClient(self.url, tap=tap, spin_s=opts.spin_s, pump=opts.pump,
                                        signing_key=opts.signing_key, clock=opts.clock)
            if port is not None:
                self.sitl = Sitl(scenario, self.proxy.port if self.proxy is not None else port, self.lockstep,
                                 seed, sitl_log, opts.signing_key, opts.gcs, sitl_extra)
        except BaseException:
            self.close()
            raise

    def close(self) -> dict:
        """Close the link, stop the SITL and the proxy; the link's counts."""
        facts: dict = {}
        if self.client is not None:
            facts["link_frames"] = {"companion.rx": self.client.rx_frames, "companion.tx": self.client.tx_frames}
            facts["rejected"] = dict(sorted(self.client.rejected.items()))
            self.client.close()
        if self.sitl is not None:
            self.sitl.stop()
        if self.proxy is not None:
            facts["impairment"] = self.proxy.stop()
            self.proxy = None
        return facts


def _request_streams(client: MavlinkClient, rate_hz: float) -> None:
    """ODOMETRY at the control rate; the streams the controller does not read, off."""
    client.command_blocking(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ODOMETRY, US_PER_S / rate_hz)
    for mid in QUIET_STREAMS:   # high-rate streams the controller does not read (ODOMETRY has it all)
        client.command_blocking(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mid, -1)


def _fly_links(opts: FlightOptions, links: _Links, run: FlightRun) -> None:
    """Connect, ask for the streams, and run the sequence to its end."""
    wait_autopilot(links.client, links.sitl, links.url)
    run.seq.connected()
    _request_streams(links.client, run.loop.rate_hz)
    run.run()


def _finish(opts: FlightOptions, links: _Links | None, recording: FlightRecording, files: _Files,
            has_steps: bool) -> tuple[dict, str | None, tuple]:
    """Stop everything, finish the files; (facts, final log path, truth: read only when ``has_steps``)."""
    facts = {}
    if links is not None:
        counts = {"companion.rx": links.client.rx_frames, "companion.tx": links.client.tx_frames}
        recording.metadata("companion_link_counts", {k: str(v) for k, v in counts.items()})
        facts = links.close()
        if "impairment" in facts:
            facts["impairment"] = {"spec": opts.impair, **facts["impairment"]}
    if opts.signing_key is not None:
        facts["signing"] = True
    if opts.truth is not None and recording.on:
        from companion.truth import TRUTH_TOPIC
        for t_ns, d in opts.truth():     # in process: the runner's truth into our file, for ``report``
            recording.json(TRUTH_TOPIC, "sitl.Truth", TRUTH_SCHEMA, truth_record(d), t_ns)
    recording.close()
    truth = read_truth_for(opts.truth, files.sitl) if has_steps else (None, None)
    answered = links is not None and links.client.autopilot_hb is not None
    # no autopilot ever answered: nothing was flown, nothing is written
    final, err = finish_log(files.log, files.own, files.sitl) if answered else (None, None)
    shutil.rmtree(files.tmpdir, ignore_errors=True)
    for e in (recording.error, err):
        if e:
            facts.setdefault("recording_errors", []).append(e)
            print(f"companion: {e}", file=sys.stderr)
    return facts, final, truth


def fly(opts: FlightOptions) -> FlightResult:
    """Fly one flight; raises ``CompanionError`` (or ``ConfigError``) with a one-line reason."""
    scenario = opts.scenario if isinstance(opts.scenario, Scenario) else load_scenario(opts.scenario)
    loop = build_loop(scenario, opts.controller, opts.mode, opts.duration, opts.gains)
    seed = scenario.run.seed if opts.seed is None else opts.seed
    wall0 = time.monotonic()
    files = _files(opts, scenario, loop.name)
    lockstep_meta = opts.lockstep and opts.impair is None
    live = None
    if opts.foxglove is not None:      # live view: the recorder feeds it (_files records even with --log none)
        from companion.live import FlightLive
        live = FlightLive(opts.foxglove, scenario)
    recording = FlightRecording(files.own, flight_metadata(scenario, loop, seed, lockstep_meta, opts.duration),
                                scenario.vehicle)
    if live is not None and recording.rec is not None:
        recording.rec.add_listener(live.listener)
    steps = StepLog(loop.mode)           # rows go to an anonymous file a chunk at a time: no reserve
    samples: list | None = [] if opts.keep_samples else None
    links = run = None
    flown = False
    try:
        links = _Links(opts, scenario, seed, files.sitl, recording.tap if recording.on else None,
                       live.sitl_args() if live is not None else ())
        seq = Sequencer(lands_at_end=loop.lands_at_end, prestream_s=PRESTREAM_S, tail_s=TRUTH_TAIL_S,
                        land_timeout_s=LAND_TIMEOUT_S, resume=opts.resume)
        # with --connect, --lockstep / --realtime say how the autopilot's clock runs (the state watchdog's limit)
        run = FlightRun(links.client, loop, seq, recording, steps, sitl=links.sitl, lockstep=links.lockstep,
                        progress=opts.progress, samples=samples, state_timeout_s=opts.state_timeout_s)
        _fly_links(opts, links, run)
        flown = True
    finally:
        if opts.progress:
            print(file=sys.stderr)
        if live is not None:
            live.close()
        if links is None:
            shutil.rmtree(files.tmpdir, ignore_errors=True)
            recording.close()
        else:
            facts, final_log, truth = _finish(opts, links, recording, files, flown and len(steps) > 0)
    if run.seq.losses:
        facts["control_lost"] = list(run.seq.losses)
    if run.starved_checks:
        facts["sitl_starved_checks"] = run.starved_checks
    result = build_result((scenario.name, loop.name, loop.mode), run, steps, truth, scenario.run.steady_window_s,
                          facts, float(time.monotonic() - wall0), final_log)
    result.samples = samples if samples is not None else []   # the per-step samples (not in the JSON)
    return result
