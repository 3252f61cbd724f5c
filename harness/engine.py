"""In-process lockstep flights: the real SITL runner and the real companion flight loop in one
thread, joined by an in-memory datagram link (``mem:`` URLs) instead of UDP.

Both sides run exactly the code they run over the network: the companion's ``fly`` drives the
flight, and wherever it would block waiting for a datagram it advances the runner's main-loop
generator (``Runner.steps``) one step instead. MAVLink bytes pass between them as over UDP,
so an in-process run and the same run over UDP in lockstep are identical by construction
(``tests/integration/test_engines.py`` checks it) — without ports, subprocesses, interpreter
start-up or process wake-ups.
"""

from __future__ import annotations

import itertools
import os

from mavlink_defs.scenario import Scenario, load_scenario

__all__ = ["fly_in_process"]

_counter = itertools.count()


def fly_in_process(scenario: "str | Scenario", controller: str | None = None, mode: str | None = None, *,
                   seed: int | None = None, duration: float | None = None, gains: str | None = None,
                   log_path: str = ""):
    """Fly one lockstep flight in this process; returns ``companion.flight.FlightResult``."""
    from companion.flight import FlightOptions, fly
    from sitl.link.telemetry import ONBOARD_RATES_HZ
    from sitl.runner import LinkSpec, Runner, RunnerOptions

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    seed = sc.run.seed if seed is None else seed
    name = f"engine-{os.getpid()}-{next(_counter)}"
    runner = Runner(sc, [LinkSpec(f"mem:{name}:a", "offboard", dict(ONBOARD_RATES_HZ))],
                    RunnerOptions(lockstep=True, seed=seed, spin_s=0.0))
    steps = runner.steps()

    def pump() -> None:
        next(steps)      # one step of the SITL's loop, up to its next wait for input

    try:
        return fly(FlightOptions(scenario=sc, controller=controller, mode=mode, duration=duration,
                                 connect=f"mem:{name}:b", lockstep=True, seed=seed, log_path=log_path,
                                 progress=False, gains=gains, spin_s=0.0, pump=pump))
    finally:
        steps.close()
        runner.close()
