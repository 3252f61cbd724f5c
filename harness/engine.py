"""In-process lockstep flights: the real SITL runner and the real companion flight loop in one
process, joined by an in-memory datagram link (``mem:`` URLs) instead of UDP.

Both sides run exactly the code they run over the network — the runner in a thread, the
companion's ``fly`` in the caller's thread, MAVLink bytes between them — so an in-process run
and the same run over UDP in lockstep are identical by construction (``tests/integration/
test_engines.py`` checks it), without ports, subprocesses or interpreter start-up. Busy-polling
is off (both threads share one GIL).
"""

from __future__ import annotations

import itertools
import os
import threading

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
                    RunnerOptions(lockstep=True, seed=seed, spin_s=0.0, lockstep_timeout_s=5.0))
    errors: list[BaseException] = []

    def _run():
        try:
            runner.run()
        except BaseException as e:    # surfaced in the caller's thread below
            errors.append(e)

    th = threading.Thread(target=_run, name=f"sitl-{name}", daemon=True)
    th.start()
    try:
        res = fly(FlightOptions(scenario=sc, controller=controller, mode=mode, duration=duration,
                                connect=f"mem:{name}:b", lockstep=True, seed=seed, log_path=log_path,
                                progress=False, gains=gains, spin_s=0.0))
    finally:
        runner.request_stop()
        th.join(timeout=30)
    if errors:
        raise errors[0]
    return res
