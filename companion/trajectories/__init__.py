"""Reference trajectories (ENU, SI): the paper's spiral and the delivery mission."""

from companion.trajectories.base import PHASES, Trajectory
from companion.trajectories.mission import Mission, Quintic, make_trajectory
from companion.trajectories.spiral import Spiral

__all__ = ["Trajectory", "PHASES", "Spiral", "Mission", "Quintic", "make_trajectory"]
