"""In-process lockstep flights: the real SITL runner and the real companion flight loop in one
thread, joined by an in-memory datagram link (``mem:`` URLs) instead of UDP.

Both sides run exactly the code they run over the network: the companion's ``fly`` drives the
flight, and wherever it would block waiting for a datagram it advances the runner's main-loop
generator (``Runner.steps``) one step instead. MAVLink bytes pass between them as over UDP,
so an in-process run and the same run over UDP in lockstep are identical by construction
(``tests/integration/test_engines.py`` checks it) — without ports, subprocesses, interpreter
start-up or process wake-ups.

Truth: the runner records ``/sitl/truth`` into ``_TruthTap`` (a recorder that keeps only those
records), and ``fly`` computes its truth metrics from them exactly as it does from the bundled
SITL's recording over UDP, so both engines report identical numbers for the same seed. With a
recording (``log_path``) the tap keeps the records (they go into the file at the end); without
one it keeps only what the metrics read, in a ``companion.truth_log.TruthLog`` on disk, and with
``keep_samples=False`` no per-step ``Sample`` is kept either: the flight's memory is then flat
whatever its length (issue 14).
"""

from __future__ import annotations

import itertools
import math
import os

from companion.truth import TRUTH_TOPIC
from mavlink_defs import timebase
from mavlink_defs.scenario import Scenario, load_scenario

__all__ = ["fly_in_process"]

_counter = itertools.count()


class _TruthTap:
    """Stands in for the SITL runner's recorder: keeps ``/sitl/truth`` records, drops the rest.

    The runner calls ``json(topic, schema_name, schema, data, log_time_ns)`` for its truth; every
    other recorder call (transforms, logs, metadata, close) is accepted and ignored. ``records``:
    keep the records as they came (a list), else only a ``TruthLog`` of them (on disk).
    """

    def __init__(self, records: bool = True) -> None:
        from companion.truth_log import TruthLog
        self.records: list[tuple[int, dict]] | None = [] if records else None
        self._series = None if records else TruthLog()   # not "log": the runner calls recorder.log(...)

    def json(self, topic: str, schema_name: str, schema: dict, data: dict, log_time_ns: int) -> None:
        if topic == TRUTH_TOPIC:
            if self.records is not None:
                self.records.append((int(log_time_ns), data))
            else:
                self._series.add(int(log_time_ns), data)

    def truth(self):
        """What ``FlightOptions.truth`` hands the flight: the records, or their ``TruthLog``."""
        return self.records if self.records is not None else self._series

    def __getattr__(self, name: str):
        return lambda *args, **kwargs: None


def fly_in_process(scenario: "str | Scenario", controller: str | None = None, mode: str | None = None, *,
                   seed: int | None = None, duration: float | None = None, gains: str | None = None,
                   log_path: str = "", keep_samples: bool = True):
    """Fly one lockstep flight in this process; returns ``companion.flight.FlightResult``.

    ``keep_samples``: keep every step's ``Sample`` in ``result.samples`` (~4 KB a step)."""
    from companion.flight import FlightOptions, fly
    from sitl.link.telemetry import ONBOARD_RATES_HZ
    from sitl.runner import LinkSpec, Runner, RunnerOptions

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    seed = sc.run.seed if seed is None else seed
    name = f"engine-{os.getpid()}-{next(_counter)}"
    # one thread: neither side can stall the other, so no wall-clock time-out may fire (a loaded
    # machine must not change a flight): the SITL never free-runs, the companion judges liveness on sim time
    runner = Runner(sc, [LinkSpec(f"mem:{name}:a", "offboard", dict(ONBOARD_RATES_HZ))],
                    RunnerOptions(lockstep=True, seed=seed, spin_s=0.0, lockstep_timeout_s=math.inf))
    tap = _TruthTap(records=bool(log_path))
    runner.recorder = tap          # set after construction: no raw-frame tap, truth records only
    steps = runner.steps()

    def pump() -> None:
        next(steps)      # one step of the SITL's loop, up to its next wait for input

    try:
        return fly(FlightOptions(scenario=sc, controller=controller, mode=mode, duration=duration,
                                 connect=f"mem:{name}:b", lockstep=True, seed=seed, log_path=log_path,
                                 progress=False, gains=gains, spin_s=0.0, pump=pump,
                                 clock=lambda: timebase.s_from_us(runner.t_us),
                                 truth=tap.truth, keep_samples=keep_samples))
    finally:
        steps.close()
        runner.close()
