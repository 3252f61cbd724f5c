"""Aerodynamic and rotor terms, as reference functions (the plants inline the same formulas in
their hot right-hand sides; ``tests/sitl/test_plant.py`` checks they agree).

- Drag against the air-relative velocity v_a = v − wind: linear per world axis (Table 2's Φ,
  eq. 1 with the DESIGN §6 velocity reading), plus quadratic parasitic drag in *body* axes,
  F = −Φ ⊙ v_a − R (c ⊙ (‖v_a‖ v_b)), v_b = Rᵀ v_a (issue 12 item 7: the former per-world-axis
  |v| v made 1.25 N heading north and 0.88 N heading north-east at 5 m/s; this is
  heading-invariant, as a symmetric airframe is).
- Rotational damping: τ = −Φ_rot ⊙ ω (body).
- Rotor gyroscopic torque: τ = −ω × h_r, h_r = (0, 0, h_z) along body z; in FRD a
  counter-clockwise rotor (seen from above) spins about −z: h_z = −I_r Σ s_i Θ_i, s_i = +1 ccw.
"""

from __future__ import annotations

import math
from typing import Sequence

from sitl.plant.base import rotate_f, rotate_inv_f

__all__ = ["drag_force", "rotational_damping", "gyro_torque_frd", "rotor_momentum_frd"]


def drag_force(v_air: Sequence[float], linear: Sequence[float], quadratic: Sequence[float],
               q: Sequence[float] = (1.0, 0.0, 0.0, 0.0)) -> tuple:
    """Drag force [N], world NED, from air-relative velocity [m/s] NED and attitude q FRD→NED.

    ``linear`` per world axis [N·s/m]; ``quadratic`` per body FRD axis [N·s²/m²].
    """
    vb = rotate_inv_f(*q, *v_air)
    s = math.sqrt(sum(v * v for v in v_air))
    fb = tuple(-c * s * v for c, v in zip(quadratic, vb))
    fq = rotate_f(*q, *fb)
    return tuple(-l * v + f for v, l, f in zip(v_air, linear, fq))


def rotational_damping(omega: Sequence[float], rotational: Sequence[float]) -> tuple:
    """Damping torque [N·m] −Φ_rot ⊙ ω."""
    return tuple(-c * w for w, c in zip(omega, rotational))


def rotor_momentum_frd(omegas: Sequence[float], rotor_inertia: float,
                       spins: Sequence[float] = (1.0, -1.0, 1.0, -1.0)) -> float:
    """Rotors' angular momentum along body z FRD [N·m·s]; ``spins`` +1 counter-clockwise
    (default: the "+" layout, 1 and 3 counter-clockwise)."""
    return -rotor_inertia * sum(s * w for s, w in zip(spins, omegas))


def gyro_torque_frd(omega_frd: Sequence[float], h_z: float) -> tuple[float, float, float]:
    """−ω × (0, 0, h_z) [N·m], body FRD."""
    p, q, _ = omega_frd
    return (-q * h_z, p * h_z, 0.0)
