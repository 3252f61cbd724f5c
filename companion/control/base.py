"""Controller contract: the ``Controller`` protocol, ``StepResult``, ``Limits``, ``NominalModel``.

World frame ENU, body frame FLU (REP-103), SI units, quaternions (w, x, y, z) body → world.
Euler angles are intrinsic Z-Y-X (roll ρ, pitch χ, yaw η), the paper's ``p = [ρ, χ, η]``.

Every controller is built with a nominal model (the vehicle file's values, never the true plant),
its gains and ``Limits``; it saturates its own output, feeds the *applied* value to its HGDO and
reports raw and saturated commands in ``StepResult.internals`` (plain floats / small arrays).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator, Mapping, Protocol, runtime_checkable

from numpy.typing import NDArray

from companion.types import AttitudeCommand, Reference, State, WrenchCommand
from mavlink_defs.constants import STANDARD_GRAVITY
from mavlink_defs.jit import njit, pack_arrays, seg

__all__ = ["Controller", "StepResult", "Limits", "NominalModel", "GRAVITY", "MODES",
           "euler_rates_from_body_rates", "body_rates_from_euler_rates", "wrap_pi", "Internals",
           "pack_arrays", "seg"]   # pack_arrays, seg: re-exported from mavlink_defs.jit

GRAVITY = STANDARD_GRAVITY   # [m/s²] model g; Table 2 prints 9.81 (0.03 % more)
MODES = ("actuator", "attitude")


@dataclass(frozen=True, slots=True)
class Limits:
    """Saturation limits of the controller output (the vehicle's msg-139 normalisation limits).

    Parameters
    ----------
    thrust_max : float
        Collective thrust maximum [N] (throttle 1.0).
    torque_max : tuple of float
        (3,) |torque| maximum per FLU axis [N·m] (control ±1.0).
    thrust_min : float
        Collective thrust minimum [N]; 0 by default.
    tilt_max : float
        Largest commanded tilt of the thrust vector from world +z [rad] (cascade, eqs. 49–51).
    """
    thrust_max: float
    torque_max: tuple[float, float, float]
    thrust_min: float = 0.0
    tilt_max: float = 0.7

    @staticmethod
    def from_vehicle(vehicle, tilt_max: float = 0.7, thrust_max_frac: float = 1.0) -> "Limits":
        """Limits from a ``mavlink_defs.vehicle.Vehicle`` (its ``[limits]`` table).

        ``thrust_max_frac`` < 1 keeps collective headroom so the FC mixer can still make yaw
        torque (yaw gives way first when motors saturate).
        """
        lim = vehicle.limits
        return Limits(thrust_max=float(lim.thrust_max) * float(thrust_max_frac),
                      torque_max=tuple(float(x) for x in lim.torque_max),  # type: ignore[arg-type]
                      thrust_min=0.0, tilt_max=float(tilt_max))


@dataclass(frozen=True, slots=True)
class NominalModel:
    """The controller's nominal model of the vehicle (eq. 1 parameters, ζ1…ζ15 of eq. 6–7).

    Parameters
    ----------
    mass : float
        m0 [kg].
    inertia : tuple of float
        (Ix, Iy, Iz) [kg·m²], diagonal J0.
    drag_linear : tuple of float
        (Φx, Φy, Φz) [N·s/m].
    drag_rotational : tuple of float
        (Φρ, Φχ, Φη) [N·m·s/rad].
    g : float
        Gravity [m/s²].
    """
    mass: float
    inertia: tuple[float, float, float]
    drag_linear: tuple[float, float, float] = (0.0, 0.0, 0.0)
    drag_rotational: tuple[float, float, float] = (0.0, 0.0, 0.0)
    g: float = GRAVITY

    @staticmethod
    def from_vehicle(vehicle) -> "NominalModel":
        """Nominal model from a ``mavlink_defs.vehicle.Vehicle`` (the file's values)."""
        return NominalModel(mass=float(vehicle.mass),
                            inertia=tuple(float(x) for x in vehicle.inertia),  # type: ignore[arg-type]
                            drag_linear=tuple(float(x) for x in vehicle.drag.linear),  # type: ignore[arg-type]
                            drag_rotational=tuple(float(x) for x in vehicle.drag.rotational),  # type: ignore[arg-type]
                            g=GRAVITY)


@dataclass(frozen=True)
class StepResult:
    """One controller step's output.

    Parameters
    ----------
    command : WrenchCommand or AttitudeCommand
        Already saturated to ``Limits``.
    internals : Mapping
        Floats and small arrays (``.tolist()``-able): e_p, e_eta, s1, s2, beta_hat1, beta_hat2,
        d_hat1, d_hat2, u_raw, u_sat, p_d, euler_d, ...
    """
    command: WrenchCommand | AttitudeCommand
    internals: Mapping[str, float | NDArray]


@runtime_checkable
class Controller(Protocol):
    """State and reference in, saturated command out (DESIGN §2, STYLE interface shapes)."""
    name: str
    mode: str
    rate_hz: float

    def reset(self, state: State) -> None:
        """Initialise every internal state from the first state (HGDO: d̂(0) = 0)."""
        ...

    def step(self, t: float, state: State, ref: Reference) -> StepResult:
        """One control step at time ``t`` [s]; the previous command was applied since the last step."""
        ...


@njit
def wrap_pi(a: float) -> float:
    """Angle wrapped to [−π, π) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit
def euler_rates_from_body_rates(roll: float, pitch: float, p: float, q: float, r: float
                                ) -> tuple[float, float, float]:
    """(ρ̇, χ̇, η̇) [rad/s] of intrinsic Z-Y-X Euler angles from FLU body rates (p, q, r) [rad/s].

    Notes
    -----
    Kinematics η̇ = W(η)⁻¹ ω; singular at pitch ±π/2 (Remark 1 keeps |χ| < π/2; cos χ is
    clamped at 1e-6).
    """
    sr, cr = math.sin(roll), math.cos(roll)
    cp = math.cos(pitch)
    if abs(cp) < 1e-6:
        cp = 1e-6 if cp >= 0.0 else -1e-6
    tp = math.sin(pitch) / cp
    return (p + (sr * q + cr * r) * tp,
            cr * q - sr * r,
            (sr * q + cr * r) / cp)


@njit
def body_rates_from_euler_rates(roll: float, pitch: float, roll_dot: float, pitch_dot: float,
                                yaw_dot: float) -> tuple[float, float, float]:
    """FLU body rates (p, q, r) [rad/s] from Z-Y-X Euler rates: ω = W(η) η̇."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    return (roll_dot - sp * yaw_dot,
            cr * pitch_dot + sr * cp * yaw_dot,
            -sr * pitch_dot + cr * cp * yaw_dot)


class Internals(Mapping):
    """``StepResult.internals`` as views of one step's output buffer (no per-key copies).

    ``keys`` maps each name to (start, stop) in ``buf``; stop 0 marks a scalar (returned as a
    float). The buffer is new every step, so the values never change after the step returned.
    """

    __slots__ = ("_buf", "_keys")

    def __init__(self, buf: NDArray, keys: Mapping[str, tuple[int, int]]) -> None:
        self._buf, self._keys = buf, keys

    def __getitem__(self, key: str) -> float | NDArray:
        a, b = self._keys[key]
        return self._buf[a:b] if b else float(self._buf[a])

    def __iter__(self) -> Iterator[str]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)

    def __reduce__(self):          # pickles as the plain dict it stands for
        return dict, (dict(self.items()),)
