"""Vehicle parameter sets (``data/vehicles/*.toml``) as frozen dataclasses.

Both processes load the same file: the SITL builds its plant from it (after applying the
scenario's uncertainty), the companion takes it as its nominal model and for the msg-139
normalisation limits. SI units; body frame FRD on the SITL side, FLU for the controllers
(inertia is diagonal, so it is the same in both).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mavlink_defs.config import field, from_mapping, load_toml

__all__ = ["Vehicle", "Drag", "Limits", "Motor", "Esc", "Battery", "load_vehicle", "VEHICLE_DIR"]

VEHICLE_DIR = Path(__file__).parent / "data" / "vehicles"


@dataclass(frozen=True, slots=True, kw_only=True)
class Drag:
    linear: tuple[float, float, float] = field(range=(0.0, 10.0))        # N·s/m, body-ish per axis (eq. 1 Φx,Φy,Φz)
    rotational: tuple[float, float, float] = field(range=(0.0, 10.0))    # N·m·s/rad (eq. 1 Φρ,Φχ,Φη)
    quadratic: tuple[float, float, float] = field((0.0, 0.0, 0.0), range=(0.0, 10.0))  # N·s²/m², world axes


@dataclass(frozen=True, slots=True, kw_only=True)
class Limits:
    """Normalisation limits of SET_ACTUATOR_CONTROL_TARGET group 0 (and controller saturation)."""
    thrust_max: float = field(range=(1.0, 1e4))                          # N     throttle 1.0
    torque_max: tuple[float, float, float] = field(range=(1e-3, 1e4))    # N·m   control ±1.0 (roll, pitch, yaw)


@dataclass(frozen=True, slots=True, kw_only=True)
class Motor:
    omega_max: float = field(range=(10.0, 1e4))      # rad/s  at full battery voltage
    omega_idle: float = field(range=(0.0, 1e4))      # rad/s  armed idle (spin-min)
    tau_up_s: float = field(range=(1e-4, 1.0))       # s      first-order time constant, spinning up
    tau_down_s: float = field(range=(1e-4, 1.0))     # s      spinning down
    kv_rad_per_volt: float = field(range=(1.0, 1e4)) # rad/s/V  no-load speed per volt: caps ω by battery
    efficiency: float = field(0.7, range=(0.05, 1.0))  # shaft power / electrical power (motor × ESC)


@dataclass(frozen=True, slots=True, kw_only=True)
class Esc:
    protocol: str = field("pwm", choices=("pwm", "dshot600"))
    pwm_min_us: int = field(1000, range=(500, 2500))
    pwm_max_us: int = field(2000, range=(500, 2500))
    rate_hz: float = field(400.0, range=(50.0, 8000.0))
    spin_min: float = field(0.1, range=(0.0, 0.5))        # normalised output at armed idle (PWM_MAIN_MIN-like)
    thrust_curve: float = field(0.3, range=(0.0, 1.0))    # PX4 THR_MDL_FAC: 0 linear thrust, 1 quadratic


@dataclass(frozen=True, slots=True, kw_only=True)
class Battery:
    cells: int = field(range=(1, 14))
    capacity_mah: float = field(range=(100.0, 1e5))
    v_full_cell: float = field(4.2, range=(3.0, 5.0))
    v_empty_cell: float = field(3.5, range=(2.5, 4.0))
    internal_resistance: float = field(range=(0.0, 1.0))   # Ω, whole pack
    soc0: float = field(1.0, range=(0.0, 1.0))             # initial state of charge
    v_critical_cell: float = field(3.6, range=(2.5, 4.2))  # FC lands below this (BAT_CRIT_THR-like)
    avionics_current: float = field(0.5, range=(0.0, 50.0))  # A, FC + companion + receivers, always drawn


@dataclass(frozen=True, slots=True, kw_only=True)
class Vehicle:
    """One vehicle parameter set; see the TOML files for the reason behind each value."""
    name: str
    model: str = field(choices=("euler", "quaternion"))     # paper eq. 1 | 6-DoF quaternion body
    actuators: str = field(choices=("ideal", "esc_motor"))   # wrench applied directly | mixer→ESC→motor
    mass: float = field(range=(0.05, 100.0))                 # kg
    payload_mass: float = field(0.0, range=(0.0, 50.0))      # kg, part of mass, releasable
    arm_length: float = field(range=(0.01, 5.0))             # m      l in eqs. 2–5
    k_thrust: float = field(range=(1e-9, 1e-2))              # N·s²   k
    b_torque: float = field(range=(1e-12, 1e-3))             # N·m·s² b
    inertia: tuple[float, float, float] = field(range=(1e-5, 100.0))  # kg·m² diag(Ix, Iy, Iz)
    rotor_inertia: float = field(range=(0.0, 1e-2))          # kg·m²  I_r (paper gives none)
    drag: Drag
    limits: Limits
    motor: Motor | None = None
    esc: Esc | None = None
    battery: Battery | None = None


def load_vehicle(name_or_path: str | Path) -> Vehicle:
    """Load ``data/vehicles/<name>.toml`` or a path; raises ``ConfigError`` on any bad value."""
    p = Path(name_or_path)
    if not p.suffix:
        p = VEHICLE_DIR / f"{name_or_path}.toml"
    v = from_mapping(Vehicle, load_toml(p), file=p)
    if v.actuators == "esc_motor" and (v.motor is None or v.esc is None or v.battery is None):
        from mavlink_defs.config import ConfigError
        raise ConfigError(p, "actuators", v.actuators, "esc_motor needs [motor], [esc] and [battery]")
    return v
