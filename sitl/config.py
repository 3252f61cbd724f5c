"""The scenario's ``[sitl]`` table → frozen dataclasses (strict: unknown or bad keys raise).

Shape of the table (every key but ``physics_rate_hz`` has a default; see the dataclasses)::

    [sitl]
    physics_rate_hz = 1000.0      # Hz, fixed-step RK4 (≥ 1 kHz)
    ground = true                 # flat ground at the initial altitude (z_ned = 0 plane)
    [sitl.initial]                # position_enu, euler_enu, velocity_enu, armed
    [sitl.uncertainty]            # plant = nominal × factor: mass, inertia, drag, k_thrust, b_torque
    [sitl.disturbance]            # enabled, torque_is_acceleration, scale
    [sitl.wind]                   # steady_enu, turbulence ("none" | "dryden"), turbulence_intensity, …
    [sitl.sensors]                # noiseless, position_std, velocity_std, attitude_std_deg, gyro_std, accel_std
                                  # model ("white" | "ekf2_sih"), imu_*, gps_*, ekf_* (sitl/ekf_output.py)
    [sitl.ground_contact]         # friction
    [sitl.fc]                     # PX4 parameter overrides {name: value}, read by the FC
    [sitl.fc_timing]              # rate_sp_handoff, setpoint_delay_s: PX4 timings the FC can model
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from mavlink_defs.config import ConfigError, field, from_mapping

__all__ = [
    "SitlConfig", "Initial", "Uncertainty", "Disturbance", "Wind", "Sensors", "GroundContact", "FcTiming",
    "load_sitl_config", "sitl_config_from_mapping",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class Initial:
    """Initial state, in the controllers' ENU/FLU convention (converted at the plant's edge)."""
    position_enu: tuple[float, float, float] = field((0.0, 0.0, 0.0), range=(-1e5, 1e5))   # m
    euler_enu: tuple[float, float, float] = field((0.0, 0.0, 0.0), range=(-7.0, 7.0))      # rad (ρ, χ, η) of FLU→ENU
    velocity_enu: tuple[float, float, float] = field((0.0, 0.0, 0.0), range=(-100.0, 100.0))  # m/s
    armed: bool = False            # the FC starts armed (airborne paper start)


@dataclass(frozen=True, slots=True, kw_only=True)
class Uncertainty:
    """Plant parameter = nominal vehicle parameter × factor (the controller keeps the nominal)."""
    mass: float = field(1.0, range=(0.5, 2.0))
    inertia: float = field(1.0, range=(0.5, 2.0))
    drag: float = field(1.0, range=(0.0, 3.0))       # all drag coefficients (linear, rotational, quadratic)
    k_thrust: float = field(1.0, range=(0.5, 2.0))
    b_torque: float = field(1.0, range=(0.5, 2.0))


@dataclass(frozen=True, slots=True, kw_only=True)
class Disturbance:
    """The paper's δa (N, world z-up) and δb (body) of Remark 10."""
    enabled: bool = False
    torque_is_acceleration: bool = False   # True: δb read as rad/s² and multiplied by the true J
    scale: float = field(1.0, range=(0.0, 10.0))   # multiplies δa and δb (1 = the paper's values)
    phase_s: float = field(0.0, range=(-1e4, 1e4))  # s, time offset of every sinusoid (Monte Carlo draws)


@dataclass(frozen=True, slots=True, kw_only=True)
class Wind:
    steady_enu: tuple[float, float, float] = field((0.0, 0.0, 0.0), range=(-50.0, 50.0))  # m/s
    turbulence: str = field("none", choices=("none", "dryden"))
    turbulence_intensity: float = field(0.0, range=(0.0, 10.0))    # m/s σ_u (longitudinal) at the ref. altitude
    turbulence_altitude: float = field(6.0, range=(1.0, 300.0))    # m, altitude the Dryden scales are taken at
    min_airspeed: float = field(1.0, range=(0.1, 50.0))            # m/s, V floor of the Dryden filters (hover)


@dataclass(frozen=True, slots=True, kw_only=True)
class Sensors:
    """White noise on the EKF-like output (``noiseless = true`` reports truth)."""
    noiseless: bool = False
    position_std: float = field(0.015, range=(0.0, 10.0))      # m
    velocity_std: float = field(0.02, range=(0.0, 10.0))       # m/s
    attitude_std_deg: float = field(0.2, range=(0.0, 20.0))    # deg, per axis (small rotation)
    gyro_std: float = field(0.003, range=(0.0, 1.0))           # rad/s
    accel_std: float = field(0.05, range=(0.0, 10.0))          # m/s², specific force
    # model = "ekf2_sih": SIH's IMU/GNSS noise and an EKF2-like filter (sitl/ekf_output.py); the
    # white-noise keys above then give only the attitude noise (attitude_std_deg)
    model: str = field("white", choices=("white", "ekf2_sih"))
    imu_rate_hz: float = field(250.0, range=(50.0, 2000.0))    # Hz, IMU sampling / estimate update
    imu_gyro_std_frd: tuple[float, float, float] = field((0.14, 0.07, 0.03), range=(0.0, 10.0))    # rad/s
    imu_accel_std_frd: tuple[float, float, float] = field((0.5, 1.7, 1.4), range=(0.0, 50.0))     # m/s²
    gps_rate_hz: float = field(8.0, range=(0.1, 100.0))        # Hz
    gps_position_std_ned: tuple[float, float, float] = field((0.2, 0.2, 0.5), range=(0.0, 100.0))   # m
    gps_velocity_std_ned: tuple[float, float, float] = field((0.06, 0.077, 0.158), range=(0.0, 10.0))  # m/s
    gps_accuracy: tuple[float, float, float] = field((0.9, 1.78, 0.4), range=(0.0, 100.0))  # h_acc m, v_acc m, s_acc m/s
    ekf_acc_noise: float = field(0.35, range=(0.01, 10.0))     # m/s², EKF2_ACC_NOISE
    ekf_gps_p_noise: float = field(0.5, range=(0.01, 10.0))    # m, EKF2_GPS_P_NOISE
    ekf_gps_v_noise: float = field(0.3, range=(0.01, 5.0))     # m/s, EKF2_GPS_V_NOISE
    ekf_gyr_noise: float = field(0.015, range=(0.0001, 1.0))   # rad/s, EKF2_GYR_NOISE
    ekf_gyr_bias_init: float = field(0.0, range=(0.0, 1.0))    # rad/s, EKF2_GBIAS_INIT (0: no gyro-bias states)
    ekf_gyr_bias_noise: float = field(0.001, range=(0.0, 1.0))  # rad/s², EKF2_GYR_B_NOISE
    ekf_gyr_bias_lim: float = field(0.15, range=(0.0, 1.0))    # rad/s, EKF2_GYR_B_LIM
    ekf_preflight_s: float = field(0.0, range=(0.0, 600.0))    # s, EKF2 at rest before the first sample (covariance warm-up)
    ekf_tau_vel: float = field(0.25, range=(0.0, 10.0))        # s, EKF2_TAU_VEL (output predictor)
    ekf_tau_pos: float = field(0.25, range=(0.0, 10.0))        # s, EKF2_TAU_POS (output predictor)
    baro_rate_hz: float = field(0.0, range=(0.0, 200.0))       # Hz, baro fused into the height (0: no baro)
    baro_std: float = field(0.087, range=(0.0, 10.0))          # m, baro height noise σ
    ekf_baro_noise: float = field(3.5, range=(0.01, 15.0))     # m, EKF2_BARO_NOISE
    ekf_baro_bias_nsd: float = field(0.13, range=(0.0, 10.0))  # m/s/√Hz, EKF2 baro_bias_nsd (EKF/common.h)
    ekf_heading_std: float = field(0.0, range=(0.0, 1.0))      # rad, σ of the heading error (0: none)
    ekf_heading_tau: float = field(5.0, range=(0.01, 1000.0))  # s, its wander's correlation time (sitl/ekf_output.py)
    ekf_heading_smooth_s: float = field(0.0, range=(0.0, 1000.0))  # s, its smoothing time constant


@dataclass(frozen=True, slots=True, kw_only=True)
class GroundContact:
    friction: float = field(0.8, range=(0.0, 5.0))   # Coulomb μ of the landing gear on the pad


@dataclass(frozen=True, slots=True, kw_only=True)
class FcTiming:
    """When the FC's loops see their inputs (``sitl.fc.FlightController``; PX4 sources there).

    Off by default: the published Monte Carlo, tables and acceptance bounds were flown without them.
    """
    rate_sp_handoff: bool = False   # rate loop on the previous attitude cycle's rate/thrust setpoint (PX4)
    setpoint_delay_s: float = field(0.0, range=(0.0, 0.5))   # s, offboard setpoint takes effect this long after arrival


@dataclass(frozen=True, slots=True, kw_only=True)
class Events:
    """Scenario events (issue 6): one motor's thrust to zero at a set sim time."""
    motor_failure_s: float = field(-1.0, range=(-1.0, 1e5))   # s of sim time; negative: never
    motor_failure_index: int = field(1, range=(1, 12))        # rotor 1..n in the vehicle's [[rotor]] order


@dataclass(frozen=True, slots=True, kw_only=True)
class SitlConfig:
    physics_rate_hz: float = field(range=(1000.0, 100000.0))   # Hz, fixed-step RK4
    ground: bool = True
    initial: Initial = field(default_factory=Initial)
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    disturbance: Disturbance = field(default_factory=Disturbance)
    wind: Wind = field(default_factory=Wind)
    sensors: Sensors = field(default_factory=Sensors)
    ground_contact: GroundContact = field(default_factory=GroundContact)
    fc: dict[str, float] = field(default_factory=dict)        # PX4 parameter overrides for the FC
    fc_timing: FcTiming = field(default_factory=FcTiming)
    events: Events = field(default_factory=Events)


def sitl_config_from_mapping(data: dict[str, Any], *, file: str = "<data>") -> SitlConfig:
    """Validate a raw ``[sitl]`` mapping; raises ``ConfigError`` naming file and key."""
    if not isinstance(data, dict):
        raise ConfigError(file, "sitl", data, "must be a table")
    return from_mapping(SitlConfig, data, file=file, prefix="sitl.")


def load_sitl_config(scenario) -> SitlConfig:
    """``[sitl]`` of a ``mavlink_defs.scenario.Scenario`` → ``SitlConfig``; raises ``ConfigError``."""
    return sitl_config_from_mapping(scenario.sitl, file=str(scenario.path))
