"""A degraded link for in-process lockstep flights, in sim time: the tuner's robustness condition.

``companion fly --impair SPEC`` puts a UDP proxy (``mavlink_defs.impair``) between the SITL and the
companion, which only works in real time. ``SimLinkImpairment`` reproduces the same effect inside
the lockstep engine, deterministically, with the same seeded model (``mavlink_defs.impair.Impairment``):

* uplink (companion → FC): each setpoint (SET_ATTITUDE_TARGET, SET_ACTUATOR_CONTROL_TARGET,
  SET_POSITION_TARGET_LOCAL_NED) reaches the FC ``delay`` later or never (loss); the FC holds
  the last setpoint that arrived, as over a real link. The lockstep still counts the answer, so
  the clock does not stall.
* downlink (SITL → companion): the state the companion receives is the FC estimate from
  ``delay`` ago; one fate (delay or loss) is drawn per 10 ms of sim time (the fastest state
  stream, ATTITUDE at 100 Hz), and a lost slot repeats the state last delivered (the companion
  keeps its last state, as when a datagram is lost).

Each direction draws from its own stream, ``default_rng([seed, direction])`` as in the proxy.
"""

from __future__ import annotations

import bisect
import heapq
import itertools

import numpy as np

from mavlink_defs.impair import Impairment, parse_spec
from mavlink_defs.timebase import us_from_s

__all__ = ["ROBUSTNESS_SPEC", "SimLinkImpairment"]

# The condition the tuner flies besides the nominal one (README's impairment test uses the same)
ROBUSTNESS_SPEC = "loss=0.1,latency_ms=20,jitter_ms=10,seed=1"
DOWNLINK_SLOT_US = 10_000     # µs of sim time per downlink fate (ATTITUDE at 100 Hz)

_SETPOINT_HOOKS = ("on_attitude_setpoint", "on_actuator_setpoint", "on_position_setpoint")


class SimLinkImpairment:
    """Installs the impairment (module doc) on a ``sitl.runner.Runner`` before its loop starts."""

    def __init__(self, spec: str) -> None:
        s = parse_spec(spec)
        self.up = Impairment(s, np.random.default_rng([s.seed, 0]))
        self.down = Impairment(s, np.random.default_rng([s.seed, 1]))
        self._queue: list[tuple[float, int, str, tuple]] = []      # (arrival t [s], order, hook, args)
        self._order = itertools.count()
        self._hist_t: list[int] = []        # estimate history for the downlink delay [µs]
        self._hist_e: list = []
        self._last_sent = None
        self._slot = (-1, 0)          # (slot index, delay [µs] or -1 = lost)
        self.counts = {"up_lost": 0, "up_sent": 0, "down_lost": 0, "down_sent": 0}

    def install(self, runner) -> None:
        """Wrap the FC's setpoint entry points and update, and the telemetry builder's tick."""
        fc = runner.fc
        originals = {h: getattr(fc, h) for h in _SETPOINT_HOOKS}
        for h in _SETPOINT_HOOKS:
            setattr(fc, h, self._delayed(h))
        update = fc.update

        def update_after_arrivals(t: float, dt: float, est):
            while self._queue and self._queue[0][0] <= t + 1e-9:
                t_arr, _, hook, args = heapq.heappop(self._queue)
                originals[hook](t_arr, *args)
            return update(t, dt, est)

        fc.update = update_after_arrivals
        set_tick = runner.builder.set_tick
        runner.builder.set_tick = lambda t_us, est: set_tick(t_us, self._seen_estimate(t_us, est))

    def _delayed(self, hook: str):
        def on_setpoint(t: float, *args) -> bool:
            delays = self.up.delays_s()
            if not delays:
                self.counts["up_lost"] += 1
            for d in delays:
                self.counts["up_sent"] += 1
                heapq.heappush(self._queue, (t + d, next(self._order), hook, args))
            return True     # the answer counts for the lockstep; the FC sees it on arrival
        return on_setpoint

    def _seen_estimate(self, t_us: int, est):
        """The estimate the companion's state messages carry at ``t_us``."""
        if self._hist_t and self._hist_t[-1] == t_us:
            self._hist_e[-1] = est
        else:
            self._hist_t.append(t_us)
            self._hist_e.append(est)
            if len(self._hist_t) > 4096:
                del self._hist_t[:2048], self._hist_e[:2048]
        slot = t_us // DOWNLINK_SLOT_US
        if slot != self._slot[0]:
            delays = self.down.delays_s()
            self._slot = (slot, us_from_s(min(delays)) if delays else -1)
            self.counts["down_sent" if delays else "down_lost"] += 1
        if self._slot[1] < 0 and self._last_sent is not None:
            return self._last_sent
        i = bisect.bisect_right(self._hist_t, t_us - max(self._slot[1], 0)) - 1
        self._last_sent = self._hist_e[max(i, 0)]
        return self._last_sent
