"""The paper's external disturbances δa, δb (Remark 10), pure functions of time.

δa = [0.8 sin t, 0.2 cos t + 0.4 sin t, 2.1] N, world z-up axes (ENU; DESIGN §6: d1 = δa/m).
δb = [0.4 + 0.3 sin 8t, 0.75, 1.8 + 0.35 cos 40t] about the paper's body axes (ρ, χ, η), FLU:
in N·m (paper scenario, d2 = J⁻¹ δb), or read as an angular acceleration [rad/s²] and
multiplied by the *true* J when ``torque_is_acceleration`` (delivery: 1.8 N·m in yaw is
infeasible for four rotors with b/k = 0.012 m, DESIGN §4).
"""

from __future__ import annotations

import math
from typing import Sequence

__all__ = ["PaperDisturbance"]


class PaperDisturbance:
    """δa, δb of Remark 10.

    Parameters
    ----------
    enabled : bool
        False: every method returns zeros.
    inertia : sequence of 3 float [kg·m²]
        The plant's true diag(J); used only when ``torque_is_acceleration``.
    torque_is_acceleration : bool
        δb read as rad/s² × true J (True) or as N·m (False).
    scale : float
        Multiplies δa and δb (1 = the paper's values).
    """

    __slots__ = ("enabled", "_sa", "_sb", "_t", "_v", "_te", "_ve", "_ph")

    def __init__(self, *, enabled: bool, inertia: Sequence[float], torque_is_acceleration: bool,
                 scale: float = 1.0, phase_s: float = 0.0) -> None:
        self.enabled = bool(enabled)
        self._ph = float(phase_s)   # time offset of every sinusoid [s] (Monte Carlo draws)
        self._sa = float(scale)
        if torque_is_acceleration:
            self._sb = tuple(scale * float(j) for j in inertia)
        else:
            self._sb = (float(scale),) * 3
        self._t = None      # one-entry cache of ned_frd: RK4 evaluates t + h/2 twice
        self._v = None
        self._te = None
        self._ve = None

    def force_enu(self, t: float) -> tuple[float, float, float]:
        """δa(t) [N], world ENU (z up)."""
        if not self.enabled:
            return (0.0, 0.0, 0.0)
        tp = t + self._ph
        s, c = math.sin(tp), math.cos(tp)
        a = self._sa
        return (a * 0.8 * s, a * (0.2 * c + 0.4 * s), a * 2.1)

    def torque_flu(self, t: float) -> tuple[float, float, float]:
        """δb(t) as a torque [N·m] about body FLU (ρ, χ, η) axes."""
        if not self.enabled:
            return (0.0, 0.0, 0.0)
        bx, by, bz = self._sb
        tp = t + self._ph
        return (bx * (0.4 + 0.3 * math.sin(8.0 * tp)), by * 0.75, bz * (1.8 + 0.35 * math.cos(40.0 * tp)))

    def enu_flu(self, t: float) -> tuple[float, float, float, float, float, float]:
        """(δa ENU [N], δb FLU [N·m]) at t, one call for the Euler plant's hot path."""
        if t == self._te:
            return self._ve
        if not self.enabled:
            return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        tp = t + self._ph
        s, c = math.sin(tp), math.cos(tp)
        a = self._sa
        bx, by, bz = self._sb
        self._te = t
        self._ve = v = (a * 0.8 * s, a * (0.2 * c + 0.4 * s), a * 2.1,
                bx * (0.4 + 0.3 * math.sin(8.0 * tp)), by * 0.75, bz * (1.8 + 0.35 * math.cos(40.0 * tp)))
        return v

    def ned_frd(self, t: float) -> tuple[float, float, float, float, float, float]:
        """(δa NED [N], δb FRD [N·m]) at t: ``enu_flu`` through the frame maps of
        ``mavlink_defs.frames`` (ENU→NED swaps x/y and negates z; FLU→FRD negates y, z), written
        out on the tuple because the quaternion plant calls this at every RK4 stage."""
        if t == self._t:
            return self._v
        ax, ay, az, bx, by, bz = self.enu_flu(t)
        self._t = t
        self._v = v = (ay, ax, -az, bx, -by, -bz)
        return v
