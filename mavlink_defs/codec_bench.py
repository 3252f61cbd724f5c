"""Micro-benchmark of the generated fast codec against pymavlink (a command that prints numbers).

Run: ``python -m mavlink_defs.codec_bench [--json PATH] [-n N]``. Per message of
:data:`mavlink_defs.fastgen.FAST_MESSAGES`: *pack* is building the message object and packing
it with a link's ids and sequence (what a sender does each step); *parse* is turning one frame
(a datagram) back into a message: ``MAVLink.parse_buffer`` for pymavlink (what
``mavlink_defs.wire.read_datagrams`` calls), ``fastcodec.try_decode`` for ours. Each number is
the best of ``repeats`` runs of ``n`` calls, in µs per call; no timed assertions anywhere.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable

import numpy as np

from mavlink_defs.fastgen import FAST_MESSAGES
from mavlink_defs.generated import fastcodec
from mavlink_defs.mav import mav
from mavlink_defs.recording.synthetic import random_message
from mavlink_defs.timebase import US_PER_S

__all__ = ["codec_breakdown_us", "codec_us", "main"]


def _best_us(fn: Callable[[], object], n: int, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, time.perf_counter() - t0)
    return best / n * US_PER_S


def _link():
    m = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    m.robust_parsing = True
    return m


def codec_breakdown_us(n: int = 2000, repeats: int = 5, seed: int = 0,
                       names: tuple[str, ...] = FAST_MESSAGES) -> dict[str, dict[str, dict[str, float]]]:
    """``{"<MSG>": {"pack": {"ours", "pymavlink"}, "parse": {"ours", "pymavlink"}}}`` [µs/call]."""
    rng = np.random.default_rng(seed)
    out = {}
    for name in names:
        mid = fastcodec.MSG_IDS[name]
        base, fast = mav.mavlink_map[mid], fastcodec.CLASSES[mid]
        sample = random_message(base, rng, nan_fraction=0.0, extreme_ints=False)
        args = [getattr(sample, f) for f in base.fieldnames]
        frame = bytes(base(*args).pack(_link()))
        if fastcodec.try_decode(frame) is None or not _link().parse_buffer(frame):
            raise RuntimeError(f"{name}: a benchmark frame does not decode")
        out[name] = _measure(fast, base, args, frame, n, repeats)
    return out


def _measure(fast: type, base: type, args: list, frame: bytes, n: int, repeats: int) -> dict:
    tx, rx = _link(), _link()
    return {"pack": {"ours": _best_us(lambda: fast(*args).pack(tx), n, repeats),
                     "pymavlink": _best_us(lambda: base(*args).pack(tx), n, repeats)},
            "parse": {"ours": _best_us(lambda: fastcodec.try_decode(frame), n, repeats),
                      "pymavlink": _best_us(lambda: rx.parse_buffer(frame), n, repeats)}}


def codec_us(n: int = 2000, repeats: int = 5, seed: int = 0,
             names: tuple[str, ...] = FAST_MESSAGES) -> dict[str, dict[str, float]]:
    """``{"<MSG>": {"ours": µs, "pymavlink": µs}}``: pack + parse of one message [µs].

    The ``codec_us`` key of ``companion bench``; :func:`codec_breakdown_us` has the two halves.
    """
    b = codec_breakdown_us(n, repeats, seed, names)
    return {k: {side: v["pack"][side] + v["parse"][side] for side in ("ours", "pymavlink")}
            for k, v in b.items()}


def main(argv: list[str] | None = None) -> int:
    """Print the table (and write ``--json``)."""
    ap = argparse.ArgumentParser(prog="python -m mavlink_defs.codec_bench", description=__doc__.split("\n")[0])
    ap.add_argument("-n", type=int, default=2000, help="calls per run (default 2000)")
    ap.add_argument("--json", dest="json_path", help="write the breakdown as JSON here")
    args = ap.parse_args(argv)
    if args.n < 1:
        print("error: -n must be >= 1", file=sys.stderr)
        return 2
    b = codec_breakdown_us(args.n)
    print(f"{'message':<28} {'pack ours':>10} {'pymavlink':>10} {'x':>5}   {'parse ours':>10} "
          f"{'pymavlink':>10} {'x':>5}   [µs per message, best of 5 × {args.n}]")
    for name, v in b.items():
        p, q = v["pack"], v["parse"]
        print(f"{name:<28} {p['ours']:10.2f} {p['pymavlink']:10.2f} {p['pymavlink'] / p['ours']:5.1f}   "
              f"{q['ours']:10.2f} {q['pymavlink']:10.2f} {q['pymavlink'] / q['ours']:5.1f}")
    if args.json_path:
        with open(args.json_path, "w") as f:
            json.dump(b, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
