"""Payload gripper: MAV_CMD_DO_GRIPPER as PX4's payload_deliverer answers it (pure state machine).

PX4 main 02e73e3b, ``src/modules/payload_deliverer/payload_deliverer.cpp`` (module since v1.14):
param1 is the gripper instance (PX4 drives its one gripper whatever the instance), param2 the
action (GRIPPER_ACTION_RELEASE 0, GRIPPER_ACTION_GRAB 1). No gripper → FAILED; an action other
than those two → DENIED; an action already satisfied (release when released, grab when grabbed)
→ ACCEPTED with nothing done, so a retried command gets the same answer. Here the gripper holds
the vehicle's releasable payload (``payload_mass`` > 0); time ``t`` [s] is FC time.

Deviations, each because a simulation has no servo: the release is instantaneous, so the answer
is ACCEPTED at once (PX4 sends IN_PROGRESS, then ACCEPTED once the gripper's timeout
``PD_GRIPPER_TO`` has passed); and a dropped payload cannot be grabbed again (DENIED), where PX4
would close the empty gripper.
"""

from __future__ import annotations

import math
from typing import Sequence

from mavlink_defs.mav import mav

__all__ = ["Gripper"]

_RELEASE, _GRAB = mav.GRIPPER_ACTION_RELEASE, mav.GRIPPER_ACTION_GRAB


class Gripper:
    """One gripper holding the payload.

    Parameters
    ----------
    present : bool
        The vehicle carries a releasable payload on a gripper (else every command FAILS, as PX4
        answers when no gripper is configured).
    """

    __slots__ = ("present", "attached", "t_released", "_drop_pending")

    def __init__(self, present: bool) -> None:
        self.present = bool(present)
        self.attached = self.present
        self.t_released = math.nan        # FC time of the release [s]; NaN while attached
        self._drop_pending = False

    def handle(self, params: Sequence[float], t: float) -> tuple[int, str | None]:
        """DO_GRIPPER's 7 params at ``t`` [s] → (MAV_RESULT_*, STATUSTEXT or None)."""
        if not self.present:
            return mav.MAV_RESULT_FAILED, "Gripper: none on this vehicle"
        action = float(params[1]) if len(params) > 1 else math.nan
        if not math.isfinite(action) or round(action) not in (_RELEASE, _GRAB):
            return mav.MAV_RESULT_DENIED, "Gripper: unknown action"
        if round(action) == _GRAB:
            if self.attached:
                return mav.MAV_RESULT_ACCEPTED, None               # already grabbed
            return mav.MAV_RESULT_DENIED, "Gripper: payload dropped, nothing to grab"
        if not self.attached:
            return mav.MAV_RESULT_ACCEPTED, "Gripper: payload already released"
        self.attached = False
        self.t_released = float(t)
        self._drop_pending = True
        return mav.MAV_RESULT_ACCEPTED, "Payload released"

    def take_drop(self) -> bool:
        """True once after a release: the simulation drops the payload mass now."""
        drop, self._drop_pending = self._drop_pending, False
        return drop
