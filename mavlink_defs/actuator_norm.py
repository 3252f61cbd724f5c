"""Wrench ↔ SET_ACTUATOR_CONTROL_TARGET group-0 normalisation (PX4 ≤ v1.13 semantics).

controls[0..2] = roll, pitch, yaw torque (body FRD) / torque_max ∈ [−1, 1];
controls[3] = collective thrust / thrust_max ∈ [0, 1]; controls[4..7] unused (0).
The limits are ``vehicle.limits``: derived from the rotors (``mavlink_defs.geometry.derived_limits``), or
declared in ``[limits]`` for ideal actuators (paper).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavlink_defs.vehicle import Limits

__all__ = ["controls_from_wrench", "wrench_from_controls"]


def controls_from_wrench(thrust: float, torque_frd: ArrayLike, limits: Limits) -> NDArray:
    """(thrust [N], torque FRD [N·m] (3,)) → msg-139 controls (8,), clipped to range."""
    tq = np.asarray(torque_frd, dtype=float) / np.asarray(limits.torque_max)
    out = np.zeros(8)
    out[0:3] = np.clip(tq, -1.0, 1.0)
    out[3] = min(max(thrust / limits.thrust_max, 0.0), 1.0)
    return out


def wrench_from_controls(controls: ArrayLike, limits: Limits) -> tuple[float, NDArray]:
    """msg-139 controls (≥ 4,) → (thrust [N], torque FRD [N·m] (3,))."""
    c = np.asarray(controls, dtype=float)
    return float(c[3]) * limits.thrust_max, c[0:3] * np.asarray(limits.torque_max)
