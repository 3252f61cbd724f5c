"""Plant contract and the float-only frame helpers the hot paths use.

Every plant holds its own state and exposes it at its edge in the wire convention: world NED,
body FRD, quaternion (w, x, y, z) FRD→NED (see ``mavlink_defs.frames``; the helpers below are
plain-float equivalents of its numpy functions, cross-checked in ``tests/sitl/test_plant.py``).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from mavlink_defs.frames import quat_multiply_f

__all__ = [
    "Plant", "PackedState", "q_ned_frd_from_enu_flu_f", "q_from_euler_f", "euler_from_q_f",
    "rotate_f", "rotate_inv_f",
]

_S = math.sqrt(0.5)


class Plant(Protocol):
    """A rigid-body plant advanced by a body wrench held over one step.

    ``step(t, h, thrust, tx, ty, tz, h_rotor, wind_n, wind_e, wind_d)``: thrust [N] along body −z
    (FRD), torque (tx, ty, tz) [N·m] FRD, ``h_rotor`` [N·m·s] the rotors' angular momentum
    along body z FRD (gyroscopic term), wind NED [m/s]. ``ned_frd()`` returns
    (p_ned, v_ned, q FRD→NED, omega_frd) as tuples of floats.
    """
    on_ground: bool
    mass: float

    def step(self, t: float, h: float, thrust: float, tx: float, ty: float, tz: float,
             h_rotor: float, wind_n: float, wind_e: float, wind_d: float) -> None: ...

    def ned_frd(self) -> tuple[tuple, tuple, tuple, tuple]: ...

    def set_mass(self, mass: float) -> None: ...


class PackedState:
    """Mixin of the plants: ``on_ground`` kept in ``flags[0]`` and constants set in place, so a
    vehicle's packed buffers (``mavlink_defs.jit.pack_arrays``) may hold views of ``x``, ``flags``
    and ``_params``."""

    flags: np.ndarray

    @property
    def on_ground(self) -> bool:
        """In contact with the ground (last step's contact)."""
        return bool(self.flags[0])

    @on_ground.setter
    def on_ground(self, value: bool) -> None:
        self.flags[0] = 1.0 if value else 0.0

    def _set_params(self, c: np.ndarray) -> None:
        """The kernels' constants vector, in place once it exists."""
        if hasattr(self, "_params"):
            self._params[:] = c
        else:
            self._params = c


def q_from_euler_f(r: float, p: float, y: float) -> tuple[float, float, float, float]:
    """(roll, pitch, yaw) [rad] intrinsic Z-Y-X → unit (w, x, y, z)."""
    cr, sr = math.cos(0.5 * r), math.sin(0.5 * r)
    cp, sp = math.cos(0.5 * p), math.sin(0.5 * p)
    cy, sy = math.cos(0.5 * y), math.sin(0.5 * y)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def euler_from_q_f(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """Unit (w, x, y, z) → (roll, pitch, yaw) [rad], intrinsic Z-Y-X."""
    return (math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)),
            math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x)))),
            math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def q_ned_frd_from_enu_flu_f(w: float, x: float, y: float, z: float) -> tuple[float, float, float, float]:
    """Attitude FLU→ENU → FRD→NED: conj(q_enu_ned) ⊗ q ⊗ conj(q_frd_flu), canonical w ≥ 0."""
    a = quat_multiply_f(0.0, -_S, -_S, 0.0, w, x, y, z)
    q = quat_multiply_f(a[0], a[1], a[2], a[3], 0.0, -1.0, 0.0, 0.0)
    if q[0] < 0.0:
        return (-q[0], -q[1], -q[2], -q[3])
    return q


def rotate_f(w: float, x: float, y: float, z: float, vx: float, vy: float, vz: float) -> tuple[float, float, float]:
    """R(q) v for a unit (w, x, y, z) quaternion (body → world)."""
    return ((1 - 2 * (y * y + z * z)) * vx + 2 * (x * y - w * z) * vy + 2 * (x * z + w * y) * vz,
            2 * (x * y + w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z - w * x) * vz,
            2 * (x * z - w * y) * vx + 2 * (y * z + w * x) * vy + (1 - 2 * (x * x + y * y)) * vz)


def rotate_inv_f(w: float, x: float, y: float, z: float, vx: float, vy: float, vz: float) -> tuple[float, float, float]:
    """R(q)ᵀ v (world → body)."""
    return rotate_f(w, -x, -y, -z, vx, vy, vz)
