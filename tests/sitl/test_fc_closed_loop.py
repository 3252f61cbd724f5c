"""FlightController on the real SITL plant (sitl.vehicle.SimVehicle): delivery mission and paper hold."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavlink_defs.frames import quat_from_euler, quat_multiply, quat_conjugate
from mavlink_defs.mav import mav
from mavlink_defs.px4_modes import AutoSubMode, MainMode
from mavlink_defs.scenario import load_scenario

vehicle_mod = pytest.importorskip("sitl.vehicle")
config_mod = pytest.importorskip("sitl.config")
from sitl.fc import FlightController  # noqa: E402


class Sim:
    def __init__(self, name: str, seed: int = 1):
        self.sc = load_scenario(name)
        self.cfg = config_mod.load_sitl_config(self.sc)
        self.veh = vehicle_mod.SimVehicle(self.sc, self.cfg, rng=np.random.default_rng(seed))
        self.fc = FlightController(self.sc.vehicle, self.sc.sitl.get("fc"), initially_armed=self.cfg.initial.armed)
        self.stream = None

    def run(self, T, until=None):
        veh, fc, dt = self.veh, self.fc, self.veh.dt
        for k in range(int(round(T / dt))):
            if self.stream is not None and k % 10 == 0:
                self.stream(veh.t)
            fc.update(veh.t, dt, veh.estimate())
            veh.step(fc.motor_cmd, fc.armed)
            if k % 100 == 0:
                fc.set_battery(veh.battery_voltage / 3.0, veh.battery_remaining)
            if until is not None and until():
                return True
        return False

    def cmd(self, c, *p):
        p = tuple(p) + (0.0,) * (6 - len(p)) + ((math.nan,) if len(p) < 7 else ())
        return self.fc.handle_command(c, p[:7], self.veh.t)


def test_delivery_takeoff_hold_land_disarm_on_the_sitl_plant():
    s = Sim("delivery")
    s.run(0.05)
    assert s.cmd(400, 1).result == mav.MAV_RESULT_ACCEPTED
    assert s.cmd(22).result == mav.MAV_RESULT_ACCEPTED
    assert s.run(10.0, until=lambda: s.fc.sub_mode == AutoSubMode.LOITER)
    s.run(8.0)
    errs = []
    for _ in range(40):                       # 4 s of hold in wind, turbulence and δa
        s.run(0.1)
        errs.append(np.array(s.veh.truth()["p_ned"]) - [0, 0, -2.5])
    errs = np.array(errs)
    # 0.4 m: PX4-default gains against δa = 0.8 sin t N and Dryden turbulence (≈ ±0.25 m measured)
    assert np.max(np.hypot(errs[:, 0], errs[:, 1])) < 0.4
    assert np.max(np.abs(errs[:, 2])) < 0.1   # vertical hold is stiffer (MPC_Z_VEL_P_ACC 4)
    assert s.cmd(21).result == mav.MAV_RESULT_ACCEPTED
    assert s.run(20.0, until=lambda: not s.fc.armed)
    assert s.veh.estimate().on_ground and s.fc.landed_state == mav.MAV_LANDED_STATE_ON_GROUND


def test_delivery_offboard_attitude_hover_and_failsafe_land_on_the_sitl_plant():
    s = Sim("delivery")
    s.run(0.05)
    s.cmd(400, 1)
    s.cmd(22)
    assert s.run(10.0, until=lambda: s.fc.sub_mode == AutoSubMode.LOITER)
    s.run(3.0)
    q_sp = s.fc.attitude_target[0]
    thr = s.fc.attitude_target[2]
    s.stream = lambda t: s.fc.on_attitude_setpoint(t, 0b111, q_sp, (0, 0, 0), thr)
    s.run(0.2)
    assert s.cmd(176, 1, MainMode.OFFBOARD, 0).result == mav.MAV_RESULT_ACCEPTED
    s.run(1.0)
    qe = quat_multiply(quat_conjugate(q_sp), s.veh.truth()["q"])
    assert 2 * math.acos(min(1.0, abs(qe[0]))) < math.radians(5)   # 5°: turbulence and δb on the FC loops
    s.stream = None
    assert s.run(1.2, until=lambda: s.fc.mode_name == "AUTO.LAND")
    assert s.run(20.0, until=lambda: not s.fc.armed)


def test_paper_airborne_start_holds_attitude_with_scaled_gains():
    s = Sim("paper")
    assert s.fc.armed and s.fc.landed_state == mav.MAV_LANDED_STATE_IN_AIR
    q_sp = quat_from_euler([0.0, 0.0, 0.0])
    hover = s.fc.params.get("MPC_THR_HOVER")
    s.stream = lambda t: s.fc.on_attitude_setpoint(t, 0b111, q_sp, (0, 0, 0), hover)
    s.run(0.2)
    assert s.cmd(176, 1, MainMode.OFFBOARD, 0).result == mav.MAV_RESULT_ACCEPTED
    if hasattr(s.veh, "hold"):
        s.veh.hold(False)
    s.run(5.0)
    qe = quat_multiply(quat_conjugate(q_sp), s.veh.truth()["q"])
    # 3°: the paper's large δb torques (up to 2.15 N·m) against rate gains scaled by J/torque_max
    assert 2 * math.acos(min(1.0, abs(qe[0]))) < math.radians(3)
