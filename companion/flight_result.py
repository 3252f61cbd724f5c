"""A flight's result: the metrics of its steps against truth (or the estimate) and the run's facts.

Metrics (``companion.flight_metrics``): against the SITL's true state when we started the SITL
(its recording's truth channel, recorded even with ``--log none`` into our temporary directory)
or when the caller hands us the runner's truth (``FlightOptions.truth``, in process); against
the FC's estimate for a foreign autopilot (``--connect``). The estimate's errors stand beside.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from companion.errors import CompanionError
from mavlink_defs.timebase import US_PER_S

__all__ = ["FlightResult", "read_truth_for", "build_result", "step_metrics", "MAX_TRACKING_ERROR_M"]

MAX_TRACKING_ERROR_M = 1.0   # m: above this (over the metrics phase) a flight did not fly its trajectory


@dataclass
class FlightResult:
    scenario: str
    controller: str
    mode: str
    completed: bool
    sim_s: float
    wall_s: float
    log: str | None
    metrics: dict                       # = truth when available, else estimate (per axis)
    steady: dict                        # the primary source over the steady window; {} when not covered
    extra: dict = field(default_factory=dict)
    metrics_source: str = "estimate"    # the contract (companion.flight_metrics): "truth" | "estimate"
    truth: dict | None = None
    truth_settled: dict | None = None
    settled_from_s: float | None = None
    estimate: dict = field(default_factory=dict)
    estimate_settled: dict | None = None
    attitude_raw: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        d = {"scenario": self.scenario, "controller": self.controller, "mode": self.mode,
             "completed": self.completed, "sim_s": self.sim_s, "wall_s": self.wall_s,
             "log": self.log, "metrics": self.metrics, "steady": self.steady}
        from companion.flight_metrics import CONTRACT_KEYS
        d.update({k: getattr(self, k) for k in CONTRACT_KEYS})
        d.update(self.extra)
        return d

    def metrics_text(self) -> str:
        """The per-axis table (truth, estimate beside it) and the steady-window line, as printed by ``fly``."""
        from companion.flight_metrics import CONTRACT_KEYS, metrics_text
        return metrics_text({k: getattr(self, k) for k in CONTRACT_KEYS}, self.steady, self.extra)


def read_truth_for(truth_records, sitl_log: str | None):
    """(truth or None, note): the in-process SITL's truth records (or the ``TruthLog`` its tap
    kept), or the bundled SITL's file, streamed into a ``companion.truth_log.TruthLog`` (on disk:
    ``TruthSeries.at``'s values)."""
    from companion.truth_log import TruthLog, read_truth_log, truth_log_from_records
    if truth_records is not None:
        records = truth_records()
        return (records if isinstance(records, TruthLog) else truth_log_from_records(records)), None
    if sitl_log is None:
        return None, None            # a foreign autopilot (--connect): no truth exists
    try:
        return read_truth_log(sitl_log), None
    except Exception as e:  # noqa: BLE001 - a SITL killed mid-flight leaves a file mcap cannot read
        return None, f"the SITL's recording could not be read ({type(e).__name__}: {e})"


def step_metrics(steps, truth, window_s, in_memory: bool = False):
    """(``flight_metrics.Summary``, {"median", "p99"} controller step time [µs]) of a ``StepLog``.

    Streamed over the log's chunks (``companion.flight_stream``, ``stream_stats``: memory that
    does not grow with the flight), or ``in_memory``: every column loaded and handed to
    ``summarize``, ``np.median`` and ``np.percentile`` (the values are the same bit for bit)."""
    n = len(steps)
    if in_memory:
        from companion.flight_metrics import summarize
        st = np.concatenate(list(steps.step_times())) * US_PER_S
        return (summarize(steps.series(), truth[0], window_s, truth[1]),
                {"median": float(np.median(st)), "p99": float(np.percentile(st, 99))})
    from companion.flight_stream import summarize_log
    from companion.stream_stats import median, percentile

    def st_us():
        return (c * US_PER_S for c in steps.step_times())     # [µs], a chunk at a time
    sm = summarize_log(steps, truth[0], window_s, truth[1])
    return sm, {"median": median(st_us, n), "p99": percentile(st_us, n, 99)}


def build_result(names: tuple[str, str, str], run, steps, truth, window_s, extra_facts: dict,
                 wall_s: float, log: str | None, in_memory: bool = False) -> FlightResult:
    """The ``FlightResult`` of a finished ``FlightRun`` whose steps ``steps`` (a ``StepLog``) kept;
    its metrics by ``step_metrics`` (``in_memory``: the arrays whole, same values)."""
    if not len(steps):
        raise CompanionError("the flight ended before any controller step")
    sm, step_us = step_metrics(steps, truth, window_s, in_memory)
    extra = sm.extra
    if steps.error:
        extra["metrics_notes"].append(steps.error)
    extra["controller_step_us"] = step_us
    extra["steps"] = len(steps)
    if run.payload is not None and run.payload.to_json() is not None:
        extra["payload_release"] = run.payload.to_json()
    extra.update(extra_facts)
    if run.fly_wall:
        extra["fly_wall_s"], extra["fly_sim_s"] = run.fly_wall, run.fly_sim   # the controller phase alone
    completed = run.completed
    # "completed" means the sequence finished *and* the vehicle flew the trajectory
    if completed and extra["max_position_error_m"] > MAX_TRACKING_ERROR_M:
        completed = False
        extra["reason"] = (f"position error reached {extra['max_position_error_m']:.2f} m "
                           f"(> {MAX_TRACKING_ERROR_M:g} m): the trajectory was not flown")
    result = FlightResult(scenario=names[0], controller=names[1], mode=names[2], completed=completed,
                          sim_s=float(run.t_fc), wall_s=wall_s, log=log,
                          metrics=sm.metrics, steady=sm.steady, extra=extra, **sm.contract)
    result.table = sm.table
    return result
