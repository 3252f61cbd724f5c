"""The MAVLink hop as a setpoint delay: a setpoint takes effect ``delay`` s of FC time after arrival.

A lockstep SITL applies a client's setpoint at the FC time of the state it answers; a real-time
PX4 gets it later (link, scheduling, the SIH tick it lands in). ``SetpointDelay`` holds each
setpoint until its effect time and hands them back in arrival order; with ``delay = 0`` it is
not used (the FC applies setpoints at once, as before). Pure: times are passed in, float s.
"""

from __future__ import annotations

from collections import deque
from typing import Generic, TypeVar

__all__ = ["SetpointDelay"]

T = TypeVar("T")

_TIME_TOL = 1e-9   # s  float sums of µs-grid times: t_arrival + delay may land 1 ulp past the step


class SetpointDelay(Generic[T]):
    """FIFO of setpoints waiting for their effect time ``t_arrival + delay``.

    Parameters
    ----------
    delay : float
        Hop [s] of FC time, >= 0.
    """

    def __init__(self, delay: float) -> None:
        if not delay >= 0.0:
            raise ValueError(f"setpoint delay must be >= 0 s, got {delay!r}")
        self.delay = float(delay)
        self._queue: deque[tuple[float, T]] = deque()

    def effect_time(self, t_arrival: float) -> float:
        """FC time [s] at which a setpoint arriving at ``t_arrival`` [s] takes effect."""
        return t_arrival + self.delay

    def push(self, t_arrival: float, item: T) -> None:
        """Queue ``item`` that arrived at FC time ``t_arrival`` [s]."""
        self._queue.append((self.effect_time(t_arrival), item))

    def due(self, t: float) -> list[T]:
        """Every queued item whose effect time is <= ``t`` [s], oldest first (removed from the queue)."""
        q = self._queue
        out = []
        while q and q[0][0] <= t + _TIME_TOL:
            out.append(q.popleft()[1])
        return out

    def __len__(self) -> int:
        return len(self._queue)
