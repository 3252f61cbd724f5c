"""`companion fly`'s memory does not grow with the flight's length (issue 14: "RSS is bounded").

Two lockstep paper flights with the bundled SITL, 60 s and 180 s of sim time, the companion's
VmHWM (its peak resident memory, post-flight metrics included) read from /proc until it exits
(``companion.flight_memory``). Before issue 14's streaming log the 180 s flight peaked ~22 MB
higher (184 B a step kept in memory, then ~0.8 x that again for the metrics); now the step log
and the truth are on disk and the metrics are streamed, so the two peaks are within a few MB.

Slow (240 s of sim time: over a minute of wall time, several under load), so the normal suite
skips it; ``COMPANION_MEMORY_TEST=1 python -m pytest tests/integration/test_companion_memory.py``
runs it.
"""

from __future__ import annotations

import os

import pytest

from companion.flight_memory import measure

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(os.environ.get("COMPANION_MEMORY_TEST") != "1",
                                 reason="slow (240 s of sim time): set COMPANION_MEMORY_TEST=1"),
              pytest.mark.timeout(1800)]

D_S = 60.0              # s of sim time of the short flight; the long one flies 3 x as long
MAX_GROWTH_MB = 6.0     # the old code: +22 MB; the streamed log: the peaks differ by noise (< 3 MB measured)


def test_companion_peak_memory_does_not_grow_with_flight_length():
    short = measure("paper", D_S, every=0.2)
    long = measure("paper", 3 * D_S, every=0.2)
    for r in (short, long):
        assert r.get("exit") == 0 and r["completed"], r
    growth = long["companion_vmhwm_mb"] - short["companion_vmhwm_mb"]
    print(f"VmHWM {short['companion_vmhwm_mb']} MB ({D_S:g} s) -> {long['companion_vmhwm_mb']} MB "
          f"({3 * D_S:g} s): {growth:+.1f} MB")
    assert growth < MAX_GROWTH_MB, (short, long)
