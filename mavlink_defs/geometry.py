"""Rotor geometry → effectiveness matrices and the msg-139 limits derived from them.

Body frame FRD. A rotor at r = (x, y, z) with thrust f along body −z makes the torque
r × (0, 0, −f) = (−y f, x f, 0); its reaction torque is +(b/k) f about FRD z when it spins
counter-clockwise seen from above (the air pushes it clockwise), −(b/k) f when clockwise.
Rows of every matrix here are [roll τx, pitch τy, yaw τz (FRD), collective thrust T]; columns
are rotors in ``[[rotor]]`` order. This is PX4's ``ActuatorEffectivenessRotors`` (moment
ct (r × a) − ct km a, a = (0, 0, −1)) and RotorPy's ``rotor_pos`` / ``rotor_directions`` map.

For the paper's "+" layout (DESIGN §6, eqs. 2–5: rotors 1, 3 on the roll axis and
counter-clockwise) the matrix reproduces eqs. 2–5 exactly (``tests/sitl/test_allocation.py``).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["spin_sign", "thrust_effectiveness", "speed_effectiveness", "rotor_max_thrust",
           "derived_limits", "ca_effectiveness", "px4_normalized_mix"]


def spin_sign(spin: str) -> float:
    """+1 for counter-clockwise seen from above (reaction torque +z FRD), −1 for clockwise."""
    return 1.0 if spin == "ccw" else -1.0


def thrust_effectiveness(rotors: Sequence) -> NDArray:
    """(4, n) wrench [N·m, N·m, N·m, N] per newton of each rotor's thrust."""
    cols = [(-r.position[1], r.position[0], spin_sign(r.spin) * r.b / r.k, 1.0) for r in rotors]
    return np.array(cols, dtype=float).T


def speed_effectiveness(rotors: Sequence) -> NDArray:
    """(4, n) wrench per unit ω_i² [rad²/s²]: ``thrust_effectiveness`` × k_i (eqs. 2–5 in FRD)."""
    return thrust_effectiveness(rotors) * np.array([r.k for r in rotors])


def rotor_max_thrust(vehicle) -> NDArray:
    """(n,) [N] k_i ω_max,i² at full battery (ω_max of each rotor's motor)."""
    return np.array([r.k * vehicle.rotor_motor(i).omega_max ** 2 for i, r in enumerate(vehicle.rotor)])


def ca_effectiveness(ca_rotors: Sequence) -> NDArray:
    """(4, n) PX4 ``ActuatorEffectivenessRotors`` from CA_ROTORn_{PX,PY,CT,KM}, per unit output."""
    cols = [(-c.ct * c.position[1], c.ct * c.position[0], c.ct * c.km, c.ct) for c in ca_rotors]
    return np.array(cols, dtype=float).T


def px4_normalized_mix(effectiveness: NDArray) -> NDArray:
    """(n, 4) pseudo-inverse with PX4 ``ControlAllocationPseudoInverse`` normalisation.

    Roll and pitch columns share one scale √(‖col‖² / (n_nonzero / 2)) (the larger of the two),
    yaw is scaled by its largest entry, thrust by the mean of its non-zero magnitudes; entries
    below 1e-3 are zeroed (``normalizeControlAllocationMatrix``).
    """
    mix = np.linalg.pinv(effectiveness)
    scale = np.ones(4)
    rp = []
    for j in (0, 1):
        nz = int(np.sum(np.abs(mix[:, j]) > 1e-3))
        rp.append(np.sqrt(np.sum(mix[:, j] ** 2) / (nz / 2.0)) if nz > 0 else 1.0)
    scale[0] = scale[1] = max(rp)
    scale[2] = float(np.max(mix[:, 2]))
    nz = np.abs(mix[:, 3]) > np.finfo(np.float32).eps
    scale[3] = float(np.sum(np.abs(mix[:, 3])) / np.sum(nz)) if np.any(nz) else 1.0
    for j in range(4):
        if scale[j] > np.finfo(np.float32).eps:
            mix[:, j] = mix[:, j] / scale[j]
    mix[np.abs(mix) < 1e-3] = 0.0
    return mix


def derived_limits(vehicle) -> tuple[float, tuple[float, float, float]]:
    """msg-139 limits (thrust_max [N], torque_max (3,) [N·m]) from the rotors at full battery.

    Without an ``[allocation]`` override: thrust_max = Σ f_max,i and, per torque axis, the
    largest torque the rotors can make, Σ max(row_i f_max,i, 0) (for "+": 4 k ω², l k ω², 2 b ω²).
    With PX4 CA geometry: the physical wrench one unit of normalised control makes through the
    FC's PX4-normalised mix on the (nominal) plant rotors — the meaning PX4 gives its
    normalised torque and thrust setpoints.
    """
    fmax = rotor_max_thrust(vehicle)
    B = thrust_effectiveness(vehicle.rotor) * fmax
    if vehicle.allocation is not None:
        W = B @ px4_normalized_mix(ca_effectiveness(vehicle.allocation.rotor))
        d = np.abs(np.diag(W))
        return float(d[3]), (float(d[0]), float(d[1]), float(d[2]))
    tq = np.sum(np.clip(B[0:3], 0.0, None), axis=1)
    return float(np.sum(fmax)), (float(tq[0]), float(tq[1]), float(tq[2]))
