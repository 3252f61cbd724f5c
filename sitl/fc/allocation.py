"""Control allocation: normalised wrench → per-motor commands, PX4 sequential desaturation.

One effectiveness matrix E (4, n) maps motor commands u (n,) to the normalised wrench
c = [roll, pitch, yaw torque FRD (−1..1), thrust (0..1)] (``mavlink_defs.actuator_norm``
semantics): c = E u + c0, c0 the wrench at u = 0 (armed idle). The mix M = pinv(E) gives
u = M (c − c0) — PX4's ``actuator_sp = trim + mix (control_sp − control_trim)``
(``ControlAllocationPseudoInverse``). Where the FC's geometry is PX4 CA_ parameters, M is
PX4's normalised mix instead and c0 = 0 (``mavlink_defs.geometry.px4_normalized_mix``).

Desaturation follows PX4 ``ControlAllocationSequentialDesaturation`` (main 02e73e3b) for any
layout, selected by MC_AIRMODE:

- 0 (disabled): mix roll, pitch and thrust; desaturate along thrust, reducing only; then along
  roll and pitch; add yaw, desaturate along yaw with a 15 % headroom above u_max
  (``MINIMUM_YAW_MARGIN``); reduce thrust once more. Yaw gives way first.
- 1 (roll/pitch): as 0, but thrust may also increase and roll/pitch are never reduced.
- 2 (roll/pitch/yaw): mix everything, desaturate along thrust (both ways), then along yaw.

Each desaturation applies the best gain, then half of the remaining one
(``desaturateActuators``); motors whose entry is below 0.2 in magnitude are not used to
compute a gain (``computeDesaturationGain``). Ideal actuators (paper vehicle) are allocated
without bounds or desaturation: the commanded wrench is applied as is (DESIGN §4).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from mavlink_defs import geometry

__all__ = ["ControlAllocator", "AllocationResult", "allocator_for_vehicle"]

_WEAK = 0.2           # PX4: ignore weak actuators when computing a desaturation gain
_YAW_MARGIN = 0.15    # PX4 MINIMUM_YAW_MARGIN


@dataclass(frozen=True, slots=True)
class AllocationResult:
    """u (n,) motor commands; unallocated (4,) demanded − achieved normalised wrench."""
    u: tuple[float, ...]
    unallocated: tuple[float, float, float, float]
    saturated: bool


def _gain(vec: list, u: list, umin: float, umax: float) -> float:
    """PX4 ``computeDesaturationGain``: the shift along ``vec`` that best unsaturates ``u``."""
    k_min = 0.0
    k_max = 0.0
    for v, x in zip(vec, u):
        if -_WEAK < v < _WEAK:
            continue
        if x < umin:
            k = (umin - x) / v
            k_min = min(k_min, k)
            k_max = max(k_max, k)
        if x > umax:
            k = (umax - x) / v
            k_min = min(k_min, k)
            k_max = max(k_max, k)
    return k_min + k_max


def _desaturate(u: list, vec: list, umin: float, umax: float, reduce_only: bool = False) -> None:
    """PX4 ``desaturateActuators`` in place. ``reduce_only``: ``vec`` may only be subtracted
    (PX4's ``increase_only`` on its negative thrust-z column)."""
    g = _gain(vec, u, umin, umax)
    if reduce_only and g > 0.0:
        return
    for i, v in enumerate(vec):
        u[i] += g * v
    g = 0.5 * _gain(vec, u, umin, umax)
    for i, v in enumerate(vec):
        u[i] += g * v


class ControlAllocator:
    """Normalised wrench → motor commands (see module docstring).

    Parameters
    ----------
    effectiveness : (4, n) array, c per unit u (rows roll, pitch, yaw, thrust)
    c0 : (4,) normalised wrench at u = 0
    mix : (n, 4) array or None, the allocation matrix; None: pinv(effectiveness)
    bounded : bool, u ∈ [0, 1] with desaturation; False: unbounded pseudo-inverse (ideal)
    airmode : int, MC_AIRMODE 0, 1 or 2
    """

    def __init__(self, effectiveness, c0: Sequence[float] = (0.0, 0.0, 0.0, 0.0), *, mix=None,
                 bounded: bool = True, airmode: int = 0) -> None:
        E = np.asarray(effectiveness, dtype=float)
        M = np.linalg.pinv(E) if mix is None else np.array(mix, dtype=float)
        M[np.abs(M) < 1e-12 * np.max(np.abs(M))] = 0.0     # pinv round-off, e.g. 1e-17 off-axis terms
        self.n = E.shape[1]
        self._E = E.tolist()
        self._c0 = [float(x) for x in c0]
        self._cols = [M[:, j].tolist() for j in range(4)]
        self.bounded = bool(bounded)
        self.airmode = int(airmode)

    def wrench(self, u: Sequence[float]) -> list:
        """Normalised wrench (4,) the (FC's model of the) vehicle makes with commands ``u``."""
        return [c0 + sum(e * x for e, x in zip(row, u)) for row, c0 in zip(self._E, self._c0)]

    def _mix(self, c: Sequence[float], axes: Sequence[int]) -> list:
        u = [0.0] * self.n
        for j in axes:
            d = c[j] - self._c0[j]
            if d != 0.0:
                for i, m in enumerate(self._cols[j]):
                    u[i] += m * d
        return u

    def allocate(self, c: Sequence[float]) -> AllocationResult:
        """Allocate normalised [roll, pitch, yaw (−1..1), thrust (0..1)] → u (n,)."""
        if not self.bounded:
            return AllocationResult(tuple(self._mix(c, (0, 1, 2, 3))), (0.0, 0.0, 0.0, 0.0), False)
        u = self._mix(c, (0, 1, 3) if self.airmode < 2 else (0, 1, 2, 3))
        if self.airmode < 2:
            yaw = self._cols[2]
            dy = c[2] - self._c0[2]
            full = [x + m * dy for x, m in zip(u, yaw)]
            if all(0.0 <= x <= 1.0 for x in u) and all(0.0 <= x <= 1.0 for x in full):
                return AllocationResult(tuple(full), (0.0, 0.0, 0.0, 0.0), False)
            self._desaturate_rpt(u)
            for i, m in enumerate(yaw):                 # PX4 mixYaw
                u[i] += m * dy
            _desaturate(u, yaw, 0.0, 1.0 + _YAW_MARGIN)
            _desaturate(u, self._cols[3], 0.0, 1.0, reduce_only=True)
        elif not all(0.0 <= x <= 1.0 for x in u):
            _desaturate(u, self._cols[3], 0.0, 1.0)
            _desaturate(u, self._cols[2], 0.0, 1.0)
        uc = tuple(0.0 if x < 0.0 else (1.0 if x > 1.0 else x) for x in u)
        a = self.wrench(uc)
        un = (c[0] - a[0], c[1] - a[1], c[2] - a[2], c[3] - a[3])
        return AllocationResult(uc, un, any(abs(x) > 1e-6 for x in un))

    def _desaturate_rpt(self, u: list) -> None:
        """Roll, pitch and thrust stage: PX4 ``mixAirmodeDisabled`` (0) or ``mixAirmodeRP`` (1)."""
        if self.airmode == 1:
            _desaturate(u, self._cols[3], 0.0, 1.0)
            return
        _desaturate(u, self._cols[3], 0.0, 1.0, reduce_only=True)
        _desaturate(u, self._cols[0], 0.0, 1.0)
        _desaturate(u, self._cols[1], 0.0, 1.0)


def allocator_for_vehicle(vehicle, airmode: int = 0) -> ControlAllocator:
    """The FC's allocator for a nominal ``mavlink_defs.vehicle.Vehicle``.

    esc_motor: u_i is rotor i's thrust fraction between armed idle and full speed at full
    battery, f_i = f_idle,i + (f_max,i − f_idle,i) u_i (the ESC linearises THR_MDL_FAC).
    With ``[allocation]`` (PX4 CA_ geometry): PX4's normalised mix of that geometry, c0 = 0.
    Ideal actuators: u_i = f_i / (thrust_max / n), unbounded.
    """
    lim = vehicle.limits
    scale = 1.0 / np.array([*lim.torque_max, lim.thrust_max])
    B = geometry.thrust_effectiveness(vehicle.rotor)
    n = vehicle.rotor_count
    if vehicle.actuators == "ideal":
        return ControlAllocator(scale[:, None] * B * (lim.thrust_max / n), bounded=False)
    fmax = geometry.rotor_max_thrust(vehicle)
    fidle = np.array([r.k * vehicle.rotor_motor(i).omega_idle ** 2 for i, r in enumerate(vehicle.rotor)])
    E = scale[:, None] * B * (fmax - fidle)
    c0 = scale * (B @ fidle)
    if vehicle.allocation is not None:
        Eca = geometry.ca_effectiveness(vehicle.allocation.rotor)
        mix = geometry.px4_normalized_mix(Eca)
        return ControlAllocator(np.linalg.pinv(mix), (0.0, 0.0, 0.0, 0.0), mix=mix, airmode=airmode)
    return ControlAllocator(E, c0, airmode=airmode)
