"""The SITL's ground truth as the companion reads it: the recording's ``/sitl/truth`` channel.

The bundled SITL records its true state at ``sitl.runner.TRUTH_RATE_HZ`` (50 Hz), stamped with
sim time (= FC time, the ``time_usec`` of its state messages). The controller steps at its own
rate (100–500 Hz), so truth is **interpolated** to each step's FC time, by cubic Hermite
interpolation between the two neighbouring truth samples using their recorded derivatives:
position with the true velocity, the attitude quaternion with q̇ = ½ q ⊗ (0, ω) from the true
body rates (then normalised). A step that coincides with a truth sample (every 10th at 500 Hz)
gets it exactly. Why the error is negligible: cubic Hermite errs by at most h⁴/384 · |p⁗| with
h = 20 ms (4·10⁻¹⁰ s⁴ per m/s⁴). Measured against truth recorded at every 1 ms tick: on the
paper scenario's violent start (roll 0.2 → 0.58 rad in 0.1 s) the per-axis RMSE changes by
≤ 2·10⁻⁵ and the max by ≤ 4·10⁻⁴ rad (0.06 %), after settling by ≤ 10⁻⁷; on the delivery mission
by ≤ 4·10⁻⁶ (``tests/integration/test_truth_metrics.py`` checks it). Linear interpolation was off
by 6 mrad in that transient's max roll error, which is why the recorded derivatives are used.
Frames: NED/FRD in
the truth record, ENU/FLU here, converted by ``mavlink_defs.frames`` as the state messages are.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from companion.errors import CompanionError
from mavlink_defs.frames import (
    enu_from_ned,
    euler_from_quat,
    flu_from_frd,
    q_enu_flu_from_ned_frd,
    quat_multiply,
)
from mavlink_defs.recording import topic_names
from mavlink_defs.timebase import s_from_us, us_from_ns

__all__ = ["TRUTH_TOPIC", "TruthSeries", "check_covered", "read_truth", "truth_from_records", "truth_row"]

TRUTH_TOPIC = topic_names.SITL_TRUTH
AT_CHUNK = 16384      # query times per chunk of ``TruthSeries.at`` (bounds its temporaries: ~5 MB)


class TruthNotCovered(CompanionError):
    """The truth channel does not span the times asked for."""


def _hermite(y0, d0, y1, d1, s, h):
    """Cubic Hermite between values y0, y1 with derivatives d0, d1 at fraction s (m, 1) of step h [s]."""
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * d0 + (3 * s2 - 2 * s3) * y1
            + (s3 - s2) * h * d1)


@dataclass(frozen=True)
class TruthSeries:
    """True state samples: ``t_us`` (n,) FC time [µs], ``p``/``v`` (n, 3) ENU [m, m/s],
    ``q`` (n, 4) FLU→ENU and its derivative ``q_dot`` (n, 4) [1/s]."""
    t_us: NDArray
    p: NDArray
    v: NDArray
    q: NDArray
    q_dot: NDArray

    def at(self, t_us: ArrayLike) -> tuple[NDArray, NDArray]:
        """(position (m, 3) ENU [m], Euler (m, 3) [rad]) interpolated at FC times ``t_us`` [µs].

        Raises ``TruthNotCovered`` for a time outside the recorded span (never extrapolates).
        Works through the times ``AT_CHUNK`` at a time, so its temporaries stay bounded
        whatever the flight's length (the values do not depend on the chunking).
        """
        tq = np.asarray(t_us, dtype=np.int64)
        check_covered(len(self.t_us), self.t_us[0] if len(self.t_us) else 0, self.t_us[-1] if len(self.t_us) else 0, tq)
        p = np.empty((tq.size, 3))
        eu = np.empty((tq.size, 3))
        for lo in range(0, tq.size, AT_CHUNK):
            p[lo:lo + AT_CHUNK], eu[lo:lo + AT_CHUNK] = self._at(tq[lo:lo + AT_CHUNK])
        return p, eu

    def _at(self, tq: NDArray) -> tuple[NDArray, NDArray]:
        """``at`` for one chunk of in-span times ``tq`` [µs]."""
        i = np.clip(np.searchsorted(self.t_us, tq, side="right") - 1, 0, len(self.t_us) - 2)
        h = s_from_us(self.t_us[i + 1] - self.t_us[i])[:, None]
        w = ((tq - self.t_us[i]) / (self.t_us[i + 1] - self.t_us[i]))[:, None]
        p = _hermite(self.p[i], self.v[i], self.p[i + 1], self.v[i + 1], w, h)
        q0 = self.q[i]
        flip = np.where(np.sum(q0 * self.q[i + 1], axis=1, keepdims=True) < 0.0, -1.0, 1.0)
        q = _hermite(q0, self.q_dot[i], flip * self.q[i + 1], flip * self.q_dot[i + 1], w, h)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        p = np.where(w == 0.0, self.p[i], p)
        q = np.where(w == 0.0, q0, q)           # on a truth sample: that sample, bit for bit
        return p, np.array([euler_from_quat(qq) for qq in q]).reshape(-1, 3)


def check_covered(n: int, first_us: int, last_us: int, tq: NDArray) -> None:
    """Raise ``TruthNotCovered`` unless ``n`` ≥ 2 truth samples spanning [``first_us``, ``last_us``]
    [µs] cover the times ``tq`` [µs]."""
    if n < 2 or tq.min() < first_us or tq.max() > last_us:
        span = f"[{s_from_us(first_us):.3f}, {s_from_us(last_us):.3f}] s" if n else "nothing"
        raise TruthNotCovered(f"the truth channel covers {span}, the metrics need "
                              f"[{s_from_us(tq.min()):.3f}, {s_from_us(tq.max()):.3f}] s")


def truth_row(t_ns: int, d: dict) -> tuple[int, NDArray, NDArray, NDArray, NDArray]:
    """(t_us [µs], p, v ENU [m, m/s], q FLU→ENU, q̇ [1/s]) of one ``/sitl/truth`` record (NED/FRD)."""
    qq = q_enu_flu_from_ned_frd(d["q"])
    return (us_from_ns(t_ns), enu_from_ned(d["p_ned"]), enu_from_ned(d["v_ned"]), qq,
            0.5 * quat_multiply(qq, (0.0, *flu_from_frd(d["omega_frd"]))))   # q̇ = ½ q ⊗ (0, ω_body)


def truth_from_records(records: Iterable[tuple[int, dict]]) -> TruthSeries:
    """TruthSeries from ``(log_time_ns, /sitl/truth dict)`` pairs (NED/FRD → ENU/FLU)."""
    t, p, v, q, qd = [], [], [], [], []
    for t_ns, d in records:
        for out, x in zip((t, p, v, q, qd), truth_row(t_ns, d)):
            out.append(x)
    order = np.argsort(np.asarray(t, dtype=np.int64), kind="stable")

    def a(x, width):
        return np.asarray(x, float).reshape(-1, width)[order]
    return TruthSeries(t_us=np.asarray(t, dtype=np.int64)[order], p=a(p, 3), v=a(v, 3), q=a(q, 4), q_dot=a(qd, 4))


def read_truth(path: str | Path) -> TruthSeries | None:
    """The truth channel of a recording, or None when it has none (a foreign autopilot's flight).

    Streamed: one decoded record at a time (a list of every record's dict cost ~5 KB a record,
    80 MB for a 300 s flight)."""
    from mavlink_defs.recording.reader import iter_json
    rows = ((t_ns, d) for t_ns, topic, d in iter_json(path, TRUTH_TOPIC) if topic == TRUTH_TOPIC)
    truth = truth_from_records(rows)
    return truth if len(truth.t_us) else None
