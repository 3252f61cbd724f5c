"""Environment: steady wind + Dryden turbulence (``wind``), the paper's disturbances (``disturbances``)."""

from sitl.environment.disturbances import PaperDisturbance
from sitl.environment.wind import WindModel, dryden_scales

__all__ = ["PaperDisturbance", "WindModel", "dryden_scales"]
