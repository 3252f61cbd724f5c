"""The applied-wrench attributes both actuator paths expose (``ideal``, ``chain``), read from the
(5,) array ``_wrench`` = (T [N] along body −z, tx, ty, tz [N·m] FRD, h_z [N·m·s] rotor momentum
along FRD z) that their kernels write."""

from __future__ import annotations

import numpy as np

__all__ = ["WrenchOutputs"]


class WrenchOutputs:
    """Mixin: ``thrust``, ``tx``, ``ty``, ``tz``, ``h_rotor`` as floats of ``_wrench``."""

    _wrench: np.ndarray

    thrust = property(lambda self: float(self._wrench[0]), doc="Collective thrust [N] along body −z (FRD).")
    tx = property(lambda self: float(self._wrench[1]), doc="Roll torque [N·m] FRD.")
    ty = property(lambda self: float(self._wrench[2]), doc="Pitch torque [N·m] FRD.")
    tz = property(lambda self: float(self._wrench[3]), doc="Yaw torque [N·m] FRD.")
    h_rotor = property(lambda self: float(self._wrench[4]), doc="Rotor angular momentum along FRD z [N·m·s].")
