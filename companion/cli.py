"""``companion``: fly the HGDO-NN-AFSMC (or a baseline) over MAVLink; inspect recordings."""

from __future__ import annotations

import argparse
import builtins
import functools
import os
import sys

from mavlink_defs import cliargs

__all__ = ["build_parser", "main"]


def _add_fly(sub) -> None:
    p = sub.add_parser("fly", help="fly one flight over MAVLink (starts the bundled SITL unless --connect)")
    p.add_argument("--scenario", default="paper",
                   help="a bundled scenario name or a path to a scenario TOML (default: %(default)s)")
    p.add_argument("--controller", default=None,
                   help="hgdo-nn-afsmc, hgdo-nn-afsmc-literal, hgdo-nn-afsmc-spread, rfbl, nftsmc, "
                        "or a plug-in: package.module:Class or an hgdo_flight.controllers entry point "
                        "(docs/CONTROLLERS.md) (default: the scenario's)")
    p.add_argument("--mode", choices=("actuator", "attitude"), default=None,
                   help="actuator: full controller, SET_ACTUATOR_CONTROL_TARGET; attitude: position loop, "
                        "SET_ATTITUDE_TARGET (default: the scenario's)")
    p.add_argument("--duration", type=cliargs.duration_s, default=None, metavar="S",
                   help="flight length in s of FC time (default: the trajectory's)")
    p.add_argument("--connect", type=cliargs.connection_string, default=None, metavar="URL",
                   help="pymavlink connection string of an autopilot to fly (default: start the bundled SITL)")
    clock = p.add_mutually_exclusive_group()
    clock.add_argument("--lockstep", dest="lockstep", action="store_true", help="bundled SITL in lockstep (the default)")
    clock.add_argument("--realtime", dest="lockstep", action="store_false", help="bundled SITL paced by the wall clock")
    p.set_defaults(lockstep=True)
    p.add_argument("--seed", type=cliargs.seed, default=None, help="seed (default: the scenario's run.seed)")
    p.add_argument("--json", dest="json_path", default=None, metavar="PATH",
                   help="write the result as JSON ('-': standard output, the table then goes to stderr)")
    p.add_argument("--log", dest="log_path", default=None, metavar="PATH",
                   help="MCAP path (default: logs/<UTC>-<scenario>-<controller>.mcap); 'none' disables")
    p.add_argument("--gains", default=None, metavar="NAME|PATH",
                   help="gains file (default: the scenario's, in companion/data/gains/)")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument("--resume", action="store_true",
                   help="when the FC leaves OFFBOARD (mode change, disarm), take control back instead of stopping")
    p.add_argument("--impair", default=None, metavar="SPEC",
                   help='impair the link to the bundled SITL through a seeded proxy, e.g. '
                        '"loss=0.1,latency_ms=20,jitter_ms=10,seed=1" (keys: loss, latency_ms, jitter_ms, '
                        'reorder, dup, seed); implies --realtime')
    p.add_argument("--signing", action="store_true",
                   help="MAVLink 2 signing on both sides, key from $MAVLINK_SIGNING_KEY (or --signing-key-file)")
    p.add_argument("--signing-key-file", default=None, metavar="PATH",
                   help="file holding the signing key (64 hex digits or a passphrase); implies --signing")
    from mavlink_defs.recording.live import DEFAULT_PORT
    p.add_argument("--foxglove", nargs="?", type=int, const=DEFAULT_PORT, default=None, metavar="PORT",
                   help=f"serve the flight live to Foxglove on ws://127.0.0.1:PORT ({DEFAULT_PORT} if no PORT; needs "
                        "the [live] extra; layout: companion/data/foxglove_layout.json)")
    p.add_argument("--state-timeout", dest="state_timeout_s", type=cliargs.duration_s, default=None, metavar="S",
                   help="wall s without a state (ODOMETRY) before the flight stops (default: 0.5; 1.0 in lockstep, "
                        "the SITL's --lockstep-timeout)")
    p.add_argument("--gcs", default=None, metavar="URL",
                   help="forward the bundled SITL's GCS link to URL (e.g. udpout:127.0.0.1:14550) for QGC or MAVProxy")


def _add_tools(sub) -> None:
    p = sub.add_parser("report", help="metrics table and paper-style figures of a recording")
    p.add_argument("file", help="an MCAP recording of a flight")
    p.add_argument("--out", default=None, metavar="DIR", help="write the figures here (needs the [plot] extra)")
    p.add_argument("--format", dest="fig_format", choices=("png", "pdf", "svg"), default="png",
                   help="figure file format (default: %(default)s)")
    p.add_argument("--dpi", type=cliargs.positive_float, default=150.0,
                   help="figure resolution [dots per inch] (default: %(default)s)")
    p.add_argument("--log-scale", action="store_true", help="the error-vs-time figure on a log scale (|e|)")
    p.add_argument("--json", dest="json_path", default=None, metavar="PATH",
                   help="write the metrics as JSON ('-': standard output)")
    p.add_argument("--window", type=float, nargs=2, default=None, metavar=("START", "END"),
                   help="steady window [s of flight time, from the spiral start on missions] instead of the "
                        "scenario's; one the flight does not cover is an error")
    p = sub.add_parser("replay", help="re-send a recorded flight (--to) or re-check its controller (--check)")
    p.add_argument("file", help="an MCAP recording of a flight")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--to", type=cliargs.connection_string, default=None, metavar="URL",
                   help="pymavlink connection string to send the FC side to")
    g.add_argument("--check", action="store_true",
                   help="re-run the recorded controller on the recorded states; exit 0 only if identical")
    p.add_argument("--speed", type=cliargs.positive_float, default=1.0,
                   help="replay speed factor for --to (default: %(default)s)")
    p = sub.add_parser("export", help="export the raw MAVLink frames as a .tlog")
    p.add_argument("file", help="an MCAP recording of a flight")
    p.add_argument("--tlog", required=True, metavar="OUT",
                   help="the .tlog to write, one per link (UTC timestamps from the flight's start)")
    p = sub.add_parser("recover", help="a valid recording from a truncated one, keeping every complete chunk")
    p.add_argument("file", help="a truncated MCAP recording")
    p.add_argument("-o", "--out", required=True, metavar="OUT", help="the recovered MCAP file to write")


def build_parser() -> argparse.ArgumentParser:
    ap = cliargs.ArgumentParser(prog="companion", description=__doc__)
    ap.add_argument("--version", action="version", version=f"%(prog)s {cliargs.package_version()}")
    sub = ap.add_subparsers(dest="command", required=True)
    _add_fly(sub)
    _add_tools(sub)
    sub.add_parser("compare", help="every controller on one scenario beside the paper's Table 3; "
                   "companion compare --help for its options")
    sub.add_parser("fidelity", help="the same flights on PX4 SIH (live or recorded) and on our SITL, side by "
                   "side; companion fidelity --help for its options")
    sub.add_parser("sweep", help="Monte Carlo robustness campaign (in-process runs; local pool or Ray); "
                   "companion sweep --help for its options")
    p = sub.add_parser("bench", help="speed figures: controller, plant, lockstep, recording, link floor")
    p.add_argument("--json", dest="json_path", default=None, metavar="PATH", help="write the figures as JSON")
    p.add_argument("--duration", type=cliargs.duration_s, default=10.0,
                   help="s of flight per lockstep measurement (default: %(default)s)")
    p.add_argument("--flights-only", action="store_true",
                   help="only the lockstep and in-process flights (no step, codec or link timings)")
    return ap


def _fly(args) -> int:
    from companion.errors import CompanionError
    from companion.flight import FlightOptions, fly
    from mavlink_defs.config import ConfigError
    from mavlink_defs.proc import Stopped

    log_path = None if args.log_path is None else ("" if args.log_path.lower() == "none" else args.log_path)
    key = None
    if args.signing or args.signing_key_file:
        from mavlink_defs.signing import KEY_ENV, load_key
        try:
            key = load_key(args.signing_key_file)
        except ConfigError as e:
            print(f"companion: {e}", file=sys.stderr)
            return 1
        if key is None:
            print(f"companion: --signing needs ${KEY_ENV} or --signing-key-file", file=sys.stderr)
            return 1
    opts = FlightOptions(impair=args.impair, signing_key=key,scenario=args.scenario, controller=args.controller, mode=args.mode,
                         duration=args.duration, connect=args.connect, lockstep=args.lockstep,
                         seed=args.seed, json_path=args.json_path, log_path=log_path,
                         progress=not args.quiet, gains=args.gains, resume=args.resume, keep_samples=False,
                         gcs=args.gcs, foxglove=args.foxglove, state_timeout_s=args.state_timeout_s)
    try:
        if args.foxglove is not None:
            from mavlink_defs.recording.live import require_foxglove
            require_foxglove()         # a missing [live] extra is a one-line error before anything starts
        res = fly(opts)
    except (CompanionError, ConfigError, ValueError) as e:
        print(f"companion: {e}", file=sys.stderr)
        return 1
    except OSError as e:        # --connect: refused, unreachable, no such device; files
        print(f"companion: {args.connect or 'fly'}: {e.strerror or e}", file=sys.stderr)
        return 1
    except Stopped as e:        # files are finished on the way out (``fly`` unwinds like on Ctrl-C)
        print(f"companion: stopped by {e.name}", file=sys.stderr)
        return e.exit_code
    _print_flight(res, sys.stderr if args.json_path == "-" else sys.stdout)
    if args.json_path:
        cliargs.write_json(args.json_path, res.to_json())
    return 0 if res.completed else 1


def _print_flight(res, out) -> None:
    """The human-readable result of ``fly`` (``out``: stdout, or stderr under ``--json -``)."""
    print = functools.partial(builtins.print, file=out)     # noqa: A001  (every line below goes to ``out``)
    print(f"{res.scenario} / {res.controller} / {res.mode}: "
          f"{'completed' if res.completed else 'NOT completed'}, {res.sim_s:.1f} s flown in {res.wall_s:.1f} s "
          f"(×{res.sim_s / max(res.wall_s, 1e-9):.1f} real time)")
    print(res.metrics_text())
    imp = res.extra.get("impairment")
    if imp:
        print(f"link impaired ({imp['spec']}): {imp.get('a_to_b', 0)} datagrams SITL→companion, "
              f"{imp.get('b_to_a', 0)} back; {imp.get('dropped', 0)} dropped, {imp.get('duplicated', 0)} duplicated "
              f"— the errors above are the degraded accuracy")
    if res.extra.get("rejected"):
        print(f"rejected input: {res.extra['rejected']}")
    if res.extra.get("reason"):
        print(f"not completed: {res.extra['reason']}")
    if res.log:
        print(f"recording: {res.log}")


def _report(args) -> int:
    from companion.flight_metrics import metrics_text
    from companion.plots import FigureOptions
    from companion.report import report
    sm, js, figs = report(args.file, args.out, args.window, FigureOptions(args.fig_format, args.dpi, args.log_scale))
    out = sys.stderr if args.json_path == "-" else sys.stdout
    print(f"{js['scenario']} / {js['controller']} / {js['mode']}: {args.file}", file=out)
    print(metrics_text(sm.contract, sm.steady, sm.extra), file=out)
    for f in figs:
        print(f"figure: {f}", file=out)
    if args.json_path:
        cliargs.write_json(args.json_path, js)
    return 0


def _replay(args) -> int:
    from companion import replay
    if args.to:
        n = replay.replay_to(args.file, args.to, args.speed)
        print(f"replayed {n} frames to {args.to}")
        return 0
    r = replay.check(args.file)
    print(f"re-ran {r.compared} controller steps: largest difference from the recording {r.max_diff:.9g}"
          + (f" (first at t = {r.first_diff_t:.3f} s)" if r.first_diff_t is not None else ""))
    return 0 if r.exact else 1


def _export(args) -> int:
    from pathlib import Path

    from mavlink_defs.recording.reader import topics
    from mavlink_defs.recording.tlog import export_tlog, mdef_dir, utc_start_ns
    dirs = {t.rsplit("/", 1)[-1] for t in topics(args.file) if t.startswith("/mavlink/raw/")}
    # the SITL's side if recorded (one tlog per link, both directions), else the companion's
    side = sorted(d for d in dirs if d.startswith("sitl.")) or sorted(d for d in dirs if d.startswith("companion."))
    links = sorted({d.rsplit(".", 1)[0] for d in side}, key=lambda k: (not k.endswith("offboard"), k))
    t0 = utc_start_ns(args.file)
    out = Path(args.tlog)
    for i, link in enumerate(links):
        path = out if i == 0 else out.with_name(f"{out.stem}.{link.rsplit('.', 1)[-1]}{out.suffix or '.tlog'}")
        use = tuple(d for d in side if d.rsplit(".", 1)[0] == link)
        tmp = f"{path}.tmp{os.getpid()}"
        n = export_tlog(args.file, tmp, directions=use, start_ns=t0 or 0)
        os.replace(tmp, path)
        print(f"wrote {n} frames ({', '.join(use)}) to {path}")
    print("stock pymavlink tools decode every message (ESC_STATUS too) with the project dialect: "
          f"MAVLINK20=1 MDEF={mdef_dir()} mavlogdump.py --dialect project {args.tlog}")
    if t0 is None:
        print("note: the recording has no wall-clock start; tlog timestamps start at 1970", file=sys.stderr)
    return 0


def _recover(args) -> int:
    from mavlink_defs.recording.recover import recover
    r = recover(args.file, args.out)
    print(f"recovered {r.messages} messages in {r.chunks} chunks to {args.out}; "
          f"{r.lost_bytes} bytes lost ({r.reason or 'complete'})")
    return 0


def _become(module: str, args: list[str]) -> int:
    """Replace this process by ``python -m module args`` (``os.execv``): same pid, stdio and exit
    code, and signals reach it directly, so killing ``companion sweep`` ends the campaign rather
    than orphaning it. Where exec does not replace the process (Windows), run it as a child."""
    cmd = [sys.executable, "-m", module, *args]
    if os.name != "posix":
        import subprocess
        return subprocess.call(cmd)
    sys.stdout.flush()
    sys.stderr.flush()
    os.execv(sys.executable, cmd)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["compare"]:
        from companion.compare import main as compare_main
        return compare_main(argv[1:])
    if argv[:1] == ["fidelity"]:
        from companion.fidelity import main as fidelity_main
        return fidelity_main(argv[1:])
    if argv[:1] == ["sweep"]:
        # harness runs both sides in one process, so it imports sitl: run it by its command
        # line (companion never imports sitl) and pass every argument through
        return _become("harness.sweep", argv[1:])
    if argv[:1] == ["fuzz"]:
        # the fuzzer starts both sides by their command lines: pass every argument through
        return _become("harness.fuzz", argv[1:])
    args = build_parser().parse_args(argv)
    if args.command == "fly":
        from mavlink_defs.proc import stop_on_signals
        # SIGTERM ends the flight like Ctrl-C (files are finished), and SIGINT always does, even when
        # a script started us with SIGINT ignored (``cmd &`` in sh); a second signal is ignored
        stop_on_signals()
        return _fly(args)
    from companion.errors import CompanionError
    from mavlink_defs.recording.errors import RecordingError
    if args.command == "bench":
        from companion.bench import main as bench_main
        return bench_main((["--json", args.json_path] if args.json_path else []) + ["--duration", str(args.duration)]
                          + (["--flights-only"] if args.flights_only else []))
    handlers = {"report": _report, "replay": _replay, "export": _export, "recover": _recover}
    try:
        return handlers[args.command](args)
    except (CompanionError, RecordingError, OSError, ValueError) as e:
        print(f"companion {args.command}: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
