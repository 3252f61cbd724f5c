"""Attitude step response of the FC's attitude + rate loops in OFFBOARD attitude mode (pure, no I/O).

The FC flies a ``RigidBodyDouble`` (rigid body, first-order actuator lag) airborne at hover; the
estimate is the body's true state, sampled at ``imu_rate_hz`` and held in between (SIH's IMU);
SET_ATTITUDE_TARGET streams at 100 Hz with hover thrust; after 1 s of hover one Euler angle steps.
Metrics as the issue-13 fidelity report names them: rise time 10–90 %, overshoot, 2 % settling.

Example: ``python -m sitl.fc.step_response --scenario px4_sih --axis roll --step 0.2``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass

import numpy as np

from sitl.fc.flight_controller import FlightController
from sitl.fc.testing import DoubleEstimate, RigidBodyDouble

__all__ = ["StepMetrics", "attitude_step", "step_metrics"]

_DT = 0.001            # s, physics step
_SP_PERIOD = 10        # steps between setpoints (100 Hz, the companion's attitude rate)


@dataclass(frozen=True, slots=True)
class StepMetrics:
    """Unit-normalised step metrics of one axis."""
    rise_s: float        # 10 % → 90 % of the step [s]
    overshoot: float     # (peak − step) / step [-], ≥ 0
    settling_s: float    # last time outside ±2 % of the step, from the step [s]
    t50_s: float         # time to 50 % [s] (latency)


def step_metrics(t, y, step: float) -> StepMetrics:
    """Metrics of response ``y`` (1-D) at times ``t`` [s] from the step instant, to a step of size ``step``."""
    t, x = np.asarray(t, float), np.asarray(y, float) / step
    def first(level):
        i = np.flatnonzero(x >= level)
        return float(t[i[0]]) if i.size else math.nan
    out = np.flatnonzero(np.abs(x - 1.0) > 0.02)
    settle = float(t[out[-1]]) if out.size else 0.0
    return StepMetrics(first(0.9) - first(0.1), max(float(x.max()) - 1.0, 0.0), settle, first(0.5))


def _euler_to_q(r: float, p: float, y: float) -> tuple[float, float, float, float]:
    cr, sr, cp, sp, cy, sy = (math.cos(r / 2), math.sin(r / 2), math.cos(p / 2), math.sin(p / 2),
                              math.cos(y / 2), math.sin(y / 2))
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def _euler(q) -> tuple[float, float, float]:
    w, x, y, z = q
    return (math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
            math.asin(min(max(2 * (w * y - z * x), -1.0), 1.0)),
            math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def attitude_step(vehicle, overrides=None, *, axis: str = "roll", step: float = 0.2, imu_rate_hz: float = 250.0,
                  tau: float = 0.05, duration: float = 2.0, rate_sp_handoff: bool = False,
                  setpoint_delay: float = 0.0) -> tuple[StepMetrics, np.ndarray]:
    """Step ``axis`` (roll | pitch | yaw) by ``step`` [rad]; returns metrics and the (N, 2) trace (t [s], angle [rad]).

    ``tau`` [s] is the actuator lag (SIH_T_TAU default 0.05); ``overrides`` are FC parameters by PX4 name;
    ``rate_sp_handoff`` and ``setpoint_delay`` [s] are the FC's PX4 timings (``FlightController``).
    """
    k_axis = ("roll", "pitch", "yaw").index(axis)
    fc = FlightController(vehicle, overrides, initially_armed=True, rate_sp_handoff=rate_sp_handoff,
                          setpoint_delay=setpoint_delay)
    body = RigidBodyDouble(vehicle, tau=tau, p=(0.0, 0.0, -10.0), ground=False, drag=0.0)
    thrust = fc.params["MPC_THR_HOVER"]
    every = max(1, round(1.0 / (imu_rate_hz * _DT)))
    sp = [0.0, 0.0, 0.0]
    est: DoubleEstimate | None = None
    rows = []
    n_hover, n = int(1.0 / _DT), int((1.0 + duration) / _DT)
    for k in range(n):
        t = (k + 1) * _DT
        if k == n_hover:
            sp[k_axis] = step
        if k % _SP_PERIOD == 0:
            fc.on_attitude_setpoint(t, 0b111, _euler_to_q(*sp), (0.0, 0.0, 0.0), thrust)
        if k == 200:       # after 0.2 s of setpoints, as clients do before switching
            fc.handle_command(176, (1, 6, 0, 0, 0, 0, math.nan), t)     # DO_SET_MODE OFFBOARD
        if est is None or k % every == 0:
            est = body.estimate()
        body.step(_DT, fc.update(t, _DT, est))
        if k >= n_hover:
            rows.append((t - (n_hover + 1) * _DT, _euler(body.q)[k_axis]))
    trace = np.array(rows)
    return step_metrics(trace[:, 0], trace[:, 1], step), trace


def main(argv=None) -> int:
    """CLI: print step metrics (JSON) of the scenario's vehicle and FC parameters."""
    from mavlink_defs.config import ConfigError
    from mavlink_defs.scenario import load_scenario
    from sitl.config import load_sitl_config
    ap = argparse.ArgumentParser(prog="python -m sitl.fc.step_response", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="px4_sih")
    ap.add_argument("--axis", choices=("roll", "pitch", "yaw"), default="roll")
    ap.add_argument("--step", type=float, default=0.2, help="rad")
    ap.add_argument("--imu-rate", type=float, default=None, help="Hz (default: the scenario's sensors)")
    ap.add_argument("--tau", type=float, default=None, help="actuator lag [s] (default: the vehicle's motor tau_up)")
    a = ap.parse_args(argv)
    try:
        sc = load_scenario(a.scenario)
        cfg = load_sitl_config(sc)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    sens = cfg.sensors
    imu = a.imu_rate if a.imu_rate else (sens.imu_rate_hz if sens.model == "ekf2_sih" else 1000.0)
    motor = getattr(sc.vehicle, "motor", None)
    tau = a.tau if a.tau is not None else (motor.tau_up_s if motor is not None else 0.0)
    m, _ = attitude_step(sc.vehicle, cfg.fc, axis=a.axis, step=a.step, imu_rate_hz=imu, tau=tau,
                         rate_sp_handoff=cfg.fc_timing.rate_sp_handoff, setpoint_delay=cfg.fc_timing.setpoint_delay_s)
    print(json.dumps({"scenario": sc.name, "axis": a.axis, "step_rad": a.step, "imu_rate_hz": imu, "tau_s": tau,
                      **asdict(m)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
