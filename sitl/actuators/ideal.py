"""Ideal actuators (paper vehicle): each rotor makes exactly the thrust the FC commands, no lag.

The FC's allocation (``sitl.fc.allocation``, unbounded for ideal actuators) turns the commanded
wrench into rotor thrusts f_i = u_i · f_ref (f_ref = thrust_max / n); applying them through the
same geometry gives back the commanded wrench, so the commanded wrench is applied as is
(DESIGN §4), for any layout. Thrusts are not clipped (a rotor may "pull"): the paper's ideal
actuators have no limits. Each rotor's reaction torque is (b/k) f_i with the plant's true b/k.

Rotor speeds are still needed for the gyroscopic term and telemetry: Θ_i² = f_i / k clipped to
[0, omega_max²] (DESIGN §6, eqs. 2–5 inverted and clipped).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from mavlink_defs import geometry
from mavlink_defs.jit import layout, njit, pack_arrays, seg
from sitl.actuators.outputs import WrenchOutputs

__all__ = ["IdealActuators", "ideal_update", "N_SLOTS"]

# Slots of the packed buffers (``IdealActuators.owners_x``/``owners_p``): state X: wrench (T, tx, ty,
# tz [FRD], h_z), rotor speeds, motor commands; constants P: effectiveness rows (n, 4) per unit
# thrust, k, spins, (f_ref [N], I_r [kg·m²], ω_max² [rad²/s²]).
S_WRENCH, S_OMEGA, S_CMD, S_B, S_K, S_SPIN, S_PRM = range(7)
N_SLOTS = 7


@njit
def ideal_update(u: np.ndarray, armed: bool, X: np.ndarray, P: np.ndarray, L: np.ndarray) -> None:
    """Rotor thrust commands ``u`` (n,) [f_ref units] → applied wrench, rotor speeds (module doc)."""
    st, om, mc = seg(X, L, S_WRENCH), seg(X, L, S_OMEGA), seg(X, L, S_CMD)
    if not armed:
        st[:] = 0.0
        om[:] = 0.0
        mc[:] = 0.0
        return
    n = om.shape[0]
    B, k, spin, prm = seg(P, L, S_B).reshape((n, 4)), seg(P, L, S_K), seg(P, L, S_SPIN), seg(P, L, S_PRM)
    T = tx = ty = tz = h = 0.0
    for i in range(n):
        f = u[i] * prm[0]
        tx += B[i, 0] * f
        ty += B[i, 1] * f
        tz += B[i, 2] * f
        T += B[i, 3] * f
        a = f / k[i]
        a = 0.0 if 0.0 > a else a                 # Python's max(a, 0.0), min(a, ω_max²): same zeros
        a = prm[2] if prm[2] < a else a
        w = math.sqrt(a)
        om[i] = w
        h -= spin[i] * w                          # counter-clockwise spins about −z FRD
        c = u[i]
        c = 0.0 if 0.0 > c else c
        mc[i] = 1.0 if 1.0 < c else c
    st[0], st[1], st[2], st[3], st[4] = T, tx, ty, tz, prm[1] * h


class IdealActuators(WrenchOutputs):
    """Per-rotor thrust commands → SI wrench, applied as commanded.

    Parameters
    ----------
    rotors_true : sequence of ``Rotor``, the plant's rotors (true k, b).
    thrust_max : float [N], the vehicle's msg-139 thrust limit (f_ref = thrust_max / n).
    rotor_inertia : float [kg·m²] I_r.
    omega_max : float [rad/s], clip of the inverted rotor speeds (inf: none).

    Attributes (after ``update``)
    ----------
    thrust, tx, ty, tz : the applied wrench (FRD), h_rotor : rotor momentum along FRD z [N·m·s],
    rotor_omega : (n,) [rad/s], motor_cmd : (n,) each rotor's thrust / f_ref, clipped to 0..1.
    """

    saturated = False

    def __init__(self, *, rotors_true: Sequence, thrust_max: float, rotor_inertia: float,
                 omega_max: float = math.inf) -> None:
        n = self.n = len(rotors_true)
        self._B = np.ascontiguousarray(geometry.thrust_effectiveness(rotors_true).T, dtype=float)
        self._k = np.array([r.k for r in rotors_true], dtype=float)
        self._spin = np.array([geometry.spin_sign(r.spin) for r in rotors_true], dtype=float)
        self._prm = np.array([float(thrust_max) / n, float(rotor_inertia), float(omega_max) ** 2])
        self._wrench, self._om, self._mc = np.zeros(5), np.zeros(n), np.zeros(n)
        self.bind(*pack_arrays(self.owners_x()), *pack_arrays(self.owners_p()))

    def owners_x(self) -> list[tuple[object, str]]:
        """State arrays in slot order (``S_WRENCH`` … ``S_CMD``), as (object, attribute)."""
        return [(self, "_wrench"), (self, "_om"), (self, "_mc")]

    def owners_p(self) -> list[tuple[object, str]]:
        """Constant arrays in slot order (``S_B`` … ``S_PRM``), as (object, attribute)."""
        return [(self, "_B"), (self, "_k"), (self, "_spin"), (self, "_prm")]

    def bind(self, X: np.ndarray, rx: list, P: np.ndarray, rp: list) -> None:
        """Use buffers ``X``, ``P`` whose first rows are these slots (``EscMotorChain.bind``)."""
        self.X, self.P, self.L = X, P, layout(rx, rp, S_B, N_SLOTS - S_B)

    rotor_omega = property(lambda self: tuple(self._om.tolist()), doc="(n,) rotor speeds [rad/s].")
    motor_cmd = property(lambda self: tuple(self._mc.tolist()), doc="(n,) thrust / f_ref, clipped to 0..1.")

    def update(self, u: Sequence[float], armed: bool) -> None:
        """Apply rotor thrust commands u (n,) [f_ref units], finite, not clipped."""
        ideal_update(np.array([float(x) for x in u]), bool(armed), self.X, self.P, self.L)
