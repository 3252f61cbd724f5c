"""Vehicle parameter sets (``data/vehicles/*.toml``) as frozen dataclasses.

Both processes load the same file: the SITL builds its plant from it (after applying the
scenario's uncertainty), the companion takes it as its nominal model and for the msg-139
normalisation limits. SI units; body frame FRD on the SITL side, FLU for the controllers
(inertia is diagonal, so it is the same in both).

Geometry is data: each ``[[rotor]]`` gives its position (body FRD [m]), spin seen from above,
thrust coefficient k [N·s²] (f = k ω²) and torque coefficient b [N·m·s²] (|τ| = b ω²), and
optionally the name of its ``[motors.<name>]`` / ``[escs.<name>]`` table (default: the
vehicle's ``[motor]`` / ``[esc]``). The msg-139 limits are *derived* from the rotors
(``mavlink_defs.geometry``) unless the vehicle has ideal actuators and declares ``[limits]``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from mavlink_defs.config import ConfigError, field, from_mapping, load_toml

__all__ = ["Vehicle", "Drag", "Limits", "Motor", "Esc", "Battery", "Rotor", "CaRotor", "Allocation",
           "load_vehicle", "VEHICLE_DIR"]

VEHICLE_DIR = Path(__file__).parent / "data" / "vehicles"


@dataclass(frozen=True, slots=True, kw_only=True)
class Drag:
    linear: tuple[float, float, float] = field(range=(0.0, 10.0))        # N·s/m, per world axis (eq. 1 Φx,Φy,Φz)
    rotational: tuple[float, float, float] = field(range=(0.0, 10.0))    # N·m·s/rad (eq. 1 Φρ,Φχ,Φη)
    quadratic: tuple[float, float, float] = field((0.0, 0.0, 0.0), range=(0.0, 10.0))  # N·s²/m², body FRD axes


@dataclass(frozen=True, slots=True, kw_only=True)
class Limits:
    """Normalisation limits of SET_ACTUATOR_CONTROL_TARGET group 0 (and controller saturation)."""
    thrust_max: float = field(range=(1e-3, 1e4))                         # N     throttle 1.0
    torque_max: tuple[float, float, float] = field(range=(1e-4, 1e4))    # N·m   control ±1.0 (roll, pitch, yaw)


@dataclass(frozen=True, slots=True, kw_only=True)
class Motor:
    omega_max: float = field(range=(10.0, 1e4))      # rad/s  at full battery voltage
    omega_idle: float = field(range=(0.0, 1e4))      # rad/s  armed idle (spin-min)
    tau_up_s: float = field(range=(1e-4, 1.0))       # s      first-order time constant, spinning up
    tau_down_s: float = field(range=(1e-4, 1.0))     # s      spinning down
    kv_rad_per_volt: float = field(range=(1.0, 1e5)) # rad/s/V  no-load speed per volt: caps ω by battery
    efficiency: float = field(0.7, range=(0.05, 1.0))  # shaft power / electrical power (motor × ESC)
    lag: str = field("speed", choices=("speed", "thrust"))  # first-order lag on ω, or on ω² (PX4 SIH)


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
class Rotor:
    """One rotor: thrust k ω² along body −z at ``position``, reaction torque b ω² about body z."""
    position: tuple[float, float, float] = field(range=(-10.0, 10.0))   # m      body FRD
    spin: str = field(choices=("ccw", "cw"))                             #        seen from above
    k: float = field(range=(1e-9, 1e-2))                                 # N·s²   f = k ω²
    b: float = field(range=(1e-12, 1e-3))                                # N·m·s² |τ_z| = b ω²
    motor: str = ""                                                      #        [motors.<name>]; "" = [motor]
    esc: str = ""                                                        #        [escs.<name>]; "" = [esc]


@dataclass(frozen=True, slots=True, kw_only=True)
class CaRotor:
    """One rotor of the FC's allocation geometry, PX4 ``CA_ROTORn_*`` (PX, PY, PZ, CT, KM)."""
    position: tuple[float, float, float] = field(range=(-10.0, 10.0))   # m   CA_ROTORn_PX/PY/PZ, FRD
    ct: float = field(6.5, range=(1e-3, 1e3))                            # N   CA_ROTORn_CT, thrust at u = 1
    km: float = field(0.05, range=(-1.0, 1.0))                           # m   CA_ROTORn_KM, > 0 counter-clockwise


@dataclass(frozen=True, slots=True, kw_only=True)
class Allocation:
    """The FC's own allocation geometry when it differs from the plant's rotors (PX4 CA_ params)."""
    normalization: str = field("px4", choices=("px4",))   # PX4 ControlAllocationPseudoInverse scaling
    rotor: tuple[CaRotor, ...] = ()


@dataclass(frozen=True, slots=True, kw_only=True)
class Vehicle:
    """One vehicle parameter set; see the TOML files for the reason behind each value."""
    name: str
    model: str = field(choices=("euler", "quaternion"))     # paper eq. 1 | 6-DoF quaternion body
    actuators: str = field(choices=("ideal", "esc_motor"))   # thrust per rotor as commanded | ESC→motor
    mass: float = field(range=(0.05, 100.0))                 # kg
    payload_mass: float = field(0.0, range=(0.0, 50.0))      # kg, part of mass, releasable
    inertia: tuple[float, float, float] = field(range=(1e-5, 100.0))  # kg·m² diag(Ix, Iy, Iz)
    rotor_inertia: float = field(range=(0.0, 1e-2))          # kg·m²  I_r (paper gives none)
    drag: Drag
    rotor: tuple[Rotor, ...]
    limits: Limits | None = None                             # derived from the rotors unless declared (ideal)
    allocation: Allocation | None = None                     # None: the FC allocates with the rotors above
    motor: Motor | None = None
    esc: Esc | None = None
    battery: Battery | None = None
    motors: dict[str, Motor] = field(default_factory=dict)
    escs: dict[str, Esc] = field(default_factory=dict)

    @property
    def rotor_count(self) -> int:
        return len(self.rotor)

    def rotor_motor(self, i: int) -> Motor | None:
        """The motor table of rotor ``i`` (0-based)."""
        r = self.rotor[i]
        return self.motors[r.motor] if r.motor else self.motor

    def rotor_esc(self, i: int) -> Esc | None:
        """The ESC table of rotor ``i`` (0-based)."""
        r = self.rotor[i]
        return self.escs[r.esc] if r.esc else self.esc


def _check(v: Vehicle, p: Path) -> None:
    """Cross-key checks the field ranges cannot express."""
    if not 1 <= len(v.rotor) <= 12:
        raise ConfigError(p, "rotor", len(v.rotor), "needs 1..12 [[rotor]] entries")
    for i, r in enumerate(v.rotor):
        if r.motor and r.motor not in v.motors:
            raise ConfigError(p, f"rotor[{i}].motor", r.motor, f"no [motors.{r.motor}] table")
        if r.esc and r.esc not in v.escs:
            raise ConfigError(p, f"rotor[{i}].esc", r.esc, f"no [escs.{r.esc}] table")
    if v.actuators == "esc_motor":
        if v.esc is None or v.battery is None or any(v.rotor_motor(i) is None for i in range(len(v.rotor))):
            raise ConfigError(p, "actuators", v.actuators, "esc_motor needs [motor], [esc] and [battery]")
        if v.limits is not None:
            raise ConfigError(p, "limits", "(table)", "esc_motor limits are derived from the rotors; remove [limits]")
    elif v.limits is None:
        raise ConfigError(p, "limits", None, "ideal actuators need declared [limits]")
    if v.allocation is not None and len(v.allocation.rotor) != len(v.rotor):
        raise ConfigError(p, "allocation.rotor", len(v.allocation.rotor),
                          f"must list as many rotors as [[rotor]] ({len(v.rotor)})")


def load_vehicle(name_or_path: str | Path) -> Vehicle:
    """Load ``data/vehicles/<name>.toml`` or a path; raises ``ConfigError`` on any bad value."""
    p = Path(name_or_path)
    if not p.suffix:
        p = VEHICLE_DIR / f"{name_or_path}.toml"
    v = from_mapping(Vehicle, load_toml(p), file=p)
    _check(v, p)
    if v.limits is None:
        from mavlink_defs.geometry import derived_limits
        thrust_max, torque_max = derived_limits(v)
        v = dataclasses.replace(v, limits=Limits(thrust_max=thrust_max, torque_max=torque_max))
    return v
