"""Payload release on the wire: MAV_CMD_DO_GRIPPER (release) at the mission's ``payload_release`` event.

PX4 semantics (main 02e73e3b, ``src/modules/payload_deliverer``, since v1.14): param1 the
gripper instance, param2 GRIPPER_ACTION_RELEASE (0). PX4 answers IN_PROGRESS and then ACCEPTED
once its gripper has opened (after ``PD_GRIPPER_TO``, 1 s by default), FAILED when no gripper is
configured (``PD_GRIPPER_TYPE`` −1), and ACCEPTED again for a release already done. The bundled
SITL answers ACCEPTED at once and drops the payload mass at that instant. A refused or unanswered
release does not end the flight (the delivery failed, the flight did not): the outcome is recorded
as events and in the result.
"""

from __future__ import annotations

from companion.link.client import result_name
from mavlink_defs.mav import mav

__all__ = ["PayloadRelease", "GRIPPER_INSTANCE"]

GRIPPER_INSTANCE = 1.0     # param1: the first gripper (PX4 drives its one gripper whatever the instance)


class PayloadRelease:
    """Sends the release once, when the trajectory time reaches the event, and collects its ACK.

    Parameters
    ----------
    events : sequence of (float, str)
        The trajectory's ``events`` [s, trajectory time]; no ``"payload_release"``: nothing is sent.
    """

    def __init__(self, events) -> None:
        self.t_event = next((float(t) for t, name in events if name == "payload_release"), None)
        self.t_sent: float | None = None     # FC time of the state the release went out with [s]
        self.result: int | None = None       # MAV_RESULT_* of the final ACK
        self.timed_out = False
        self._pc = None

    def step(self, client, t_traj: float, t_fc: float) -> str | None:
        """Per state: send when due (before this state's setpoint), take the ACK when it came.

        Returns the name of an event to record ("payload_release_sent", "payload_release_ack",
        "payload_release_no_ack") or None.
        """
        if self.t_event is None:
            return None
        if self.t_sent is None:
            if t_traj < self.t_event:
                return None
            self._pc = client.command(mav.MAV_CMD_DO_GRIPPER, GRIPPER_INSTANCE, mav.GRIPPER_ACTION_RELEASE,
                                      optional=True)
            self.t_sent = float(t_fc)
            return "payload_release_sent"
        if self._pc is None:
            return None
        r = client.take_result(self._pc, must_accept=False)
        if r is not None:
            self.result, self._pc = r, None
            return "payload_release_ack"
        if self._pc.timed_out:
            self.timed_out, self._pc = True, None
            return "payload_release_no_ack"
        return None

    def to_json(self) -> dict | None:
        """{"t_event_s" (trajectory time), "t_fc_s" (FC time sent), "result", "released"}; None without an event."""
        if self.t_event is None:
            return None
        name = result_name(self.result) if self.result is not None else ("NO_ACK" if self.timed_out else None)
        return {"t_event_s": self.t_event, "t_fc_s": self.t_sent, "result": name,
                "released": self.result == mav.MAV_RESULT_ACCEPTED}
