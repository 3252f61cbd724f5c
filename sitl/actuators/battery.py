"""Li-Po pack: state of charge, open-circuit voltage curve, internal resistance (sag).

V_oc = cells · (v_empty + (v_full − v_empty) · s(SoC)), s a typical Li-Po discharge shape
(table below, normalised: 0 at empty, 1 at full); V = V_oc − I R; SoC̊ = −I / capacity.
The loaded voltage is what the motors see (``MotorModel.step``: ω ≤ kv·V).
"""

from __future__ import annotations

import numpy as np

from mavlink_defs.jit import njit

__all__ = ["BatteryModel", "open_circuit_voltage", "battery_step", "battery_draw"]

# Typical Li-Po cell OCV [V] at SoC 0, 0.1, ..., 1.0 (3.27 V at 0 %, 4.20 V at 100 %), normalised.
_OCV = (3.27, 3.69, 3.73, 3.77, 3.80, 3.84, 3.87, 3.95, 4.02, 4.11, 4.20)
_SHAPE = np.array([(v - _OCV[0]) / (_OCV[-1] - _OCV[0]) for v in _OCV])


@njit
def open_circuit_voltage(soc: float, c: np.ndarray, shape: np.ndarray) -> float:
    """Pack V_oc [V] at state of charge ``soc``; ``c`` = (cells, v_empty, v_full [V/cell], R [Ω],
    capacity [A·s]); ``shape`` (11,) the normalised OCV curve at SoC 0, 0.1, …, 1."""
    s = 0.0 if soc < 0.0 else (1.0 if soc > 1.0 else soc)
    x = s * 10.0
    i = int(x)
    if i >= 10:
        sh = 1.0
    else:
        sh = shape[i] + (x - i) * (shape[i + 1] - shape[i])
    return c[0] * (c[1] + (c[2] - c[1]) * sh)


@njit
def battery_step(soc: float, soc_oc: float, v_oc: float, current: float, dt: float, c: np.ndarray,
                 shape: np.ndarray) -> tuple:
    """Draw ``current`` [A] for ``dt`` [s] (module doc): returns (SoC, SoC of V_oc, V_oc [V], V [V])."""
    soc = soc - current * dt / c[4]
    soc = soc if soc > 0.0 else 0.0
    if abs(soc - soc_oc) > 1e-5:     # OCV moves < 0.1 mV per 1e-5 SoC: refresh lazily
        v_oc = open_circuit_voltage(soc, c, shape)
        soc_oc = soc
    v = v_oc - current * c[3]
    return soc, soc_oc, v_oc, (v if v > 0.0 else 0.0)


@njit
def battery_draw(st: np.ndarray, current: float, dt: float, c: np.ndarray, shape: np.ndarray) -> None:
    """``battery_step`` on the state ``st`` = (SoC, SoC of V_oc, V_oc [V], V [V], I [A]) in place."""
    st[4] = current
    st[0], st[1], st[2], st[3] = battery_step(st[0], st[1], st[2], current, dt, c, shape)


class BatteryModel:
    """Parameters: cells, capacity_mah, v_full_cell, v_empty_cell, internal_resistance [Ω], soc0.

    Attributes
    ----------
    voltage : float [V] under load; current : float [A]; remaining : float SoC 0..1;
    v_oc : float [V] open circuit.
    """

    def __init__(self, *, cells: int, capacity_mah: float, v_full_cell: float, v_empty_cell: float,
                 internal_resistance: float, soc0: float = 1.0) -> None:
        self.cells = int(cells)
        self.capacity_as = capacity_mah * 3.6      # A·s
        self.v_full = float(v_full_cell)
        self.v_empty = float(v_empty_cell)
        self.r = float(internal_resistance)
        self._c = np.array([float(self.cells), self.v_empty, self.v_full, self.r, self.capacity_as])
        self.shape = _SHAPE.copy()
        v_oc = self.open_circuit(float(soc0))
        self.state = np.array([float(soc0), float(soc0), v_oc, v_oc, 0.0])   # ``battery_draw``

    remaining = property(lambda self: float(self.state[0]), doc="State of charge, 0..1.")
    v_oc = property(lambda self: float(self.state[2]), doc="Open-circuit voltage [V].")
    voltage = property(lambda self: float(self.state[3]), doc="Voltage under load [V].")
    current = property(lambda self: float(self.state[4]), doc="Current of the last step [A].")

    def open_circuit(self, soc: float) -> float:
        """Pack open-circuit voltage [V] at state of charge ``soc``."""
        return open_circuit_voltage(soc, self._c, _SHAPE)

    def step(self, current: float, dt: float) -> None:
        """Draw ``current`` [A] for ``dt`` [s]; updates SoC and the loaded voltage."""
        battery_draw(self.state, float(current), dt, self._c, self.shape)
