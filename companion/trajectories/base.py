"""Trajectory contract: ``sample(t) -> Reference``, ``duration``, ``phase(t)``, ``events``.

World frame ENU, SI; t in seconds of controller time since the trajectory started.
Phases: "takeoff", "spiral", "land", "done" (a plain spiral is "spiral" then "done").
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from companion.types import Reference

__all__ = ["Trajectory", "PHASES"]

PHASES = ("takeoff", "spiral", "land", "done")


@runtime_checkable
class Trajectory(Protocol):
    """A desired flat-output trajectory (position, velocity, acceleration ENU, yaw)."""
    duration: float                          # [s] end of the last flown phase
    events: tuple[tuple[float, str], ...]    # (t [s], name): phase starts and "payload_release"

    def sample(self, t: float) -> Reference:
        """Reference at time ``t`` [s] (held at the final point after ``duration``)."""
        ...

    def phase(self, t: float) -> str:
        """Phase name at time ``t`` [s], one of ``PHASES``."""
        ...
