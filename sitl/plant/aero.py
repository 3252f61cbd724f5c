"""Aerodynamic and rotor terms, as reference functions (the plants inline the same formulas in
their hot right-hand sides; ``tests/sitl/test_plant.py`` checks they agree).

- Drag: linear (Table 2's Φ, eq. 1 with the DESIGN §6 velocity reading) plus quadratic parasitic
  drag, both per world axis against the air-relative velocity v_a = v − wind:
  F = −Φ ⊙ v_a − c ⊙ |v_a| ⊙ v_a.
- Rotational damping: τ = −Φ_rot ⊙ ω (body).
- Rotor gyroscopic torque: τ = −ω × h_r, h_r = (0, 0, I_r Σ s_i Θ_i) along body z; in FRD the
  counter-clockwise rotors (1, 3, seen from above) spin about −z, so h_z = I_r (−Θ1 + Θ2 − Θ3 + Θ4).
"""

from __future__ import annotations

from typing import Sequence

__all__ = ["drag_force", "rotational_damping", "gyro_torque_frd", "rotor_momentum_frd"]


def drag_force(v_air: Sequence[float], linear: Sequence[float], quadratic: Sequence[float]) -> tuple:
    """Drag force [N] per world axis from air-relative velocity [m/s]."""
    return tuple(-l * v - c * abs(v) * v for v, l, c in zip(v_air, linear, quadratic))


def rotational_damping(omega: Sequence[float], rotational: Sequence[float]) -> tuple:
    """Damping torque [N·m] −Φ_rot ⊙ ω."""
    return tuple(-c * w for w, c in zip(omega, rotational))


def rotor_momentum_frd(omegas: Sequence[float], rotor_inertia: float) -> float:
    """Rotors' angular momentum along body z FRD [N·m·s] ("+" layout, 1 and 3 counter-clockwise)."""
    w1, w2, w3, w4 = omegas
    return rotor_inertia * (-w1 + w2 - w3 + w4)


def gyro_torque_frd(omega_frd: Sequence[float], h_z: float) -> tuple[float, float, float]:
    """−ω × (0, 0, h_z) [N·m], body FRD."""
    p, q, _ = omega_frd
    return (-q * h_z, p * h_z, 0.0)
