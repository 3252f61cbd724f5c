"""Actuators: ideal wrench, mixer (eqs. 2–5, PX4 desaturation), ESC, motor, battery, and the chain."""

from sitl.actuators.battery import BatteryModel
from sitl.actuators.chain import EscMotorChain
from sitl.actuators.esc import EscOutput
from sitl.actuators.ideal import IdealActuators, rotor_speeds_from_wrench
from sitl.actuators.mixer import Mixer
from sitl.actuators.motor import MotorModel

__all__ = ["BatteryModel", "EscMotorChain", "EscOutput", "IdealActuators", "Mixer", "MotorModel",
           "rotor_speeds_from_wrench"]
