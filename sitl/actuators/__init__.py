"""Actuators: ideal per-rotor thrust, ESC, motor, battery, and the chain (allocation is the FC's)."""

from sitl.actuators.battery import BatteryModel
from sitl.actuators.chain import EscMotorChain
from sitl.actuators.esc import EscOutput
from sitl.actuators.ideal import IdealActuators
from sitl.actuators.motor import MotorModel

__all__ = ["BatteryModel", "EscMotorChain", "EscOutput", "IdealActuators", "MotorModel"]
