"""The SITL's ground truth as the companion reads it: the recording's ``/sitl/truth`` channel.

The bundled SITL records its true state at ``sitl.runner.TRUTH_RATE_HZ`` (50 Hz), stamped with
sim time (= FC time, the ``time_usec`` of its state messages). The controller steps at its own
rate (100–500 Hz), so truth is **linearly interpolated** to each step's FC time: position
component-wise, attitude by normalised linear quaternion interpolation (nlerp, sign-aligned).
Every 10th (actuator) or 2nd (attitude) step coincides with a truth sample and gets it exactly.
Why the interpolation error is negligible: it is bounded by |p̈| h²/8 with h = 20 ms, i.e.
0.05 mm per m/s² of acceleration (the spiral needs < 0.1 m/s²) and 0.05 mrad per rad/s² of
angular acceleration — two orders below the cm / 0.01 rad errors measured (the measured figure
is in ``tests/companion/test_truth.py``). Frames: NED/FRD on the wire and in the truth record,
ENU/FLU here, converted by ``mavlink_defs.frames`` exactly as the state messages are.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from companion.errors import CompanionError
from mavlink_defs.frames import enu_from_ned, euler_from_quat, q_enu_flu_from_ned_frd

__all__ = ["TRUTH_TOPIC", "TruthSeries", "read_truth", "truth_from_records"]

TRUTH_TOPIC = "/sitl/truth"


class TruthNotCovered(CompanionError):
    """The truth channel does not span the times asked for."""


@dataclass(frozen=True)
class TruthSeries:
    """True state samples: ``t_us`` (n,) FC time [µs], ``p`` (n, 3) ENU [m], ``q`` (n, 4) FLU→ENU."""
    t_us: NDArray
    p: NDArray
    q: NDArray

    def at(self, t_us: ArrayLike) -> tuple[NDArray, NDArray]:
        """(position (m, 3) ENU [m], Euler (m, 3) [rad]) interpolated at FC times ``t_us`` [µs].

        Raises ``TruthNotCovered`` for a time outside the recorded span (never extrapolates).
        """
        tq = np.asarray(t_us, dtype=np.int64)
        if len(self.t_us) < 2 or tq.min() < self.t_us[0] or tq.max() > self.t_us[-1]:
            span = (f"[{self.t_us[0] * 1e-6:.3f}, {self.t_us[-1] * 1e-6:.3f}] s" if len(self.t_us)
                    else "nothing")
            raise TruthNotCovered(f"the truth channel covers {span}, the metrics need "
                                  f"[{tq.min() * 1e-6:.3f}, {tq.max() * 1e-6:.3f}] s")
        i = np.clip(np.searchsorted(self.t_us, tq, side="right") - 1, 0, len(self.t_us) - 2)
        w = ((tq - self.t_us[i]) / (self.t_us[i + 1] - self.t_us[i]))[:, None]
        p = (1.0 - w) * self.p[i] + w * self.p[i + 1]
        q0, q1 = self.q[i], self.q[i + 1]
        q1 = np.where(np.sum(q0 * q1, axis=1, keepdims=True) < 0.0, -q1, q1)
        q = (1.0 - w) * q0 + w * q1
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        q = np.where(w == 0.0, q0, q)           # on a truth sample: that sample, bit for bit
        return p, np.array([euler_from_quat(qq) for qq in q]).reshape(-1, 3)


def truth_from_records(records: Iterable[tuple[int, dict]]) -> TruthSeries:
    """TruthSeries from ``(log_time_ns, /sitl/truth dict)`` pairs (NED/FRD → ENU/FLU)."""
    t, p, q = [], [], []
    for t_ns, d in records:
        t.append(round(t_ns / 1000))
        p.append(enu_from_ned(d["p_ned"]))
        q.append(q_enu_flu_from_ned_frd(d["q"]))
    order = np.argsort(np.asarray(t, dtype=np.int64), kind="stable")
    return TruthSeries(t_us=np.asarray(t, dtype=np.int64)[order], p=np.asarray(p, float).reshape(-1, 3)[order],
                       q=np.asarray(q, float).reshape(-1, 4)[order])


def read_truth(path: str | Path) -> TruthSeries | None:
    """The truth channel of a recording, or None when it has none (a foreign autopilot's flight)."""
    from mavlink_defs.recording.reader import iter_json
    rows = [(t_ns, d) for t_ns, topic, d in iter_json(path, TRUTH_TOPIC) if topic == TRUTH_TOPIC]
    return truth_from_records(rows) if rows else None
