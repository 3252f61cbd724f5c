"""PX4-shaped flight-controller logic for the SITL (pure: no I/O).

``FlightController`` is the facade the runner calls; the loops and state machines are usable on
their own (``AttitudeControl``, ``RateControl``, ``PositionControl``, ``Commander``,
``OffboardWatchdog``, ``LandDetector``, ``ParamTable``, ``ControlAllocator``).
"""

from sitl.fc.allocation import AllocationResult, ControlAllocator, allocator_for_vehicle
from sitl.fc.attitude_control import AttitudeControl
from sitl.fc.commander import Commander, CommandResult
from sitl.fc.flight_controller import ATTITUDE_LOOP_HZ, POSITION_LOOP_HZ, FlightController
from sitl.fc.land_detector import LandDetector
from sitl.fc.offboard import OffboardWatchdog
from sitl.fc.params import ParamTable, load_param_defs, rate_gain_scale, vehicle_defaults
from sitl.fc.position_control import PositionControl
from sitl.fc.rate_control import RateControl

__all__ = ["FlightController", "CommandResult", "ParamTable", "AttitudeControl", "RateControl",
           "PositionControl", "Commander", "OffboardWatchdog", "LandDetector", "load_param_defs",
           "vehicle_defaults", "rate_gain_scale", "POSITION_LOOP_HZ", "ATTITUDE_LOOP_HZ",
           "ControlAllocator", "AllocationResult", "allocator_for_vehicle"]
