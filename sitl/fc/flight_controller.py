"""The flight controller the SITL runner drives: one object, PX4-shaped, no I/O.

Frames: world NED, body FRD, quaternions (w, x, y, z) FRD→NED; SI inside. Output: the normalised
wrench ``[roll, pitch, yaw torque FRD −1..1, thrust 0..1]`` (``mavlink_defs.actuator_norm``
semantics), and the per-motor commands its control allocation makes of it (``motor_cmd``,
``sitl.fc.allocation``), which the vehicle takes.

Loop rates (sim time): checks run on every ``update`` call (the runner calls it every physics
step, 1 kHz); the loops run when the estimate carries a new gyro sample (``est.t`` changed: PX4's
mc_rate_control runs on each vehicle_angular_velocity update) and hold their output in between;
the attitude loop is decimated to ``ATTITUDE_LOOP_HZ`` and the position loop to
``POSITION_LOOP_HZ`` (PX4 runs them at IMU and EKF rates). The rate loop sees the gyro through
PX4's VehicleAngularVelocity filters (``sitl.fc.filters``) and its yaw torque is low-passed at
MC_YAW_TQ_CUTOFF (MulticopterRateControl).

Two PX4 timings, both off by default (scenario ``[sitl.fc_timing]``, ``sitl.config.FcTiming``):
``rate_sp_handoff`` runs the rate loop before the attitude loop of the same gyro sample, on the
rate (and thrust) setpoint the attitude loop published one cycle earlier, as PX4's work queues do;
``setpoint_delay`` makes each offboard setpoint take effect that many s after it arrives (the
MAVLink hop of a real-time PX4; ``sitl.fc.setpoint_delay``).

Pipeline (PX4 uORB topics as plain values): navigator / offboard setpoint → PositionControl
(auto modes) → AttitudeControl → RateControl → wrench → ControlAllocator → motor commands.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from mavlink_defs.mav import mav
from mavlink_defs.px4_modes import AutoSubMode, MainMode, custom_mode
from mavlink_defs.vehicle import Vehicle

from sitl.fc.allocation import AllocationResult, allocator_for_vehicle
from sitl.fc.attitude_control import AttitudeControl
from sitl.fc.commander import Commander, CommandResult, VehicleView
from sitl.fc.failsafe import BatteryWarning
from sitl.fc.filters import AlphaFilter, AngularVelocityFilter
from sitl.fc.land_detector import LandDetector
from sitl.fc.gripper import Gripper  # noqa: I001  (kept apart from the loops' imports, for merging)
from sitl.fc.navigator import Navigator
from sitl.fc.offboard import (ActuatorSetpoint, AttitudeSetpoint, OffboardWatchdog, PositionSetpoint,
                              parse_actuator_setpoint, parse_attitude_setpoint, parse_position_setpoint)
from sitl.fc.params import ParamTable
from sitl.fc.position_control import PositionControl
from sitl.fc.rate_control import RateControl
from sitl.fc.setpoint_delay import SetpointDelay

__all__ = ["FlightController", "POSITION_LOOP_HZ", "ATTITUDE_LOOP_HZ", "VELOCITY_DERIVATIVE_CUTOFF_HZ"]

POSITION_LOOP_HZ = 100.0            # Hz  position/velocity loop (PX4: EKF output rate)
ATTITUDE_LOOP_HZ = 250.0            # Hz  attitude loop (PX4 mc_att_control runs at ~250 Hz)
VELOCITY_DERIVATIVE_CUTOFF_HZ = 5.0  # Hz  low-pass of dv/dt for the velocity D term (PX4 MPC_VELD_LP)

_AUTO = int(MainMode.AUTO)
_OFFBOARD = int(MainMode.OFFBOARD)
_TAKEOFF = int(AutoSubMode.TAKEOFF)
_LAND, _RTL = int(AutoSubMode.LAND), int(AutoSubMode.RTL)
_AUTO_FLAGS = (mav.MAV_MODE_FLAG_AUTO_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
               | mav.MAV_MODE_FLAG_GUIDED_ENABLED)
_SENSORS = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_AHRS)
_CONTROL = (mav.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | mav.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
            | mav.MAV_SYS_STATUS_SENSOR_YAW_POSITION | mav.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
            | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL)
_MOTORS = mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
_BATTERY = mav.MAV_SYS_STATUS_SENSOR_BATTERY
_PREARM = mav.MAV_SYS_STATUS_PREARM_CHECK


def _f(a, n):
    """n plain floats from an ndarray or sequence."""
    if isinstance(a, np.ndarray):
        return a.tolist()
    return [float(a[i]) for i in range(n)]


class FlightController:
    """PX4-style flight controller: commands, modes, offboard watchdog and failsafe, loops, params.

    Parameters
    ----------
    vehicle : mavlink_defs.vehicle.Vehicle
        Nominal vehicle (limits for normalisation; mass, inertia for the parameter defaults).
    overrides : mapping of str to float, optional
        Scenario ``[sitl.fc]`` table {PX4 name: value}; ``ConfigError`` names a bad key or value.
    initially_armed : bool
        Airborne start (paper scenario): armed, in air, holding the first reported position.
    origin_alt_amsl : float
        Altitude AMSL [m] of the NED origin; MAV_CMD_NAV_TAKEOFF's param7 is read against it.
        Use the same value as GLOBAL_POSITION_INT / HOME_POSITION.
    rate_sp_handoff : bool
        PX4's hand-off: on each gyro sample the rate loop runs first, on the rate and thrust
        setpoint of the previous attitude-loop cycle, then the attitude loop publishes the next
        (mc_rate_control on wq:rate_ctrl, mc_att_control on wq:nav_and_controllers after EKF2).
        False: the attitude loop first, the rate loop on its fresh output.
    setpoint_delay : float
        Offboard setpoints take effect this long [s] of FC time after they arrive (0: at once).

    Notes
    -----
    PX4 source for both (main 02e73e3b): ``MulticopterRateControl::Run`` (runs on
    vehicle_angular_velocity, reads the latest vehicle_rates_setpoint incl. thrust_body),
    ``MulticopterAttitudeControl::Run`` (runs on vehicle_attitude, which EKF2 publishes after
    the same gyro sample, and publishes vehicle_rates_setpoint); ``Sih::lockstep_loop`` (one
    sim-time tick per sensor sample: a setpoint arriving in a tick is used from the next).
    """

    def __init__(self, vehicle: Vehicle, overrides: Mapping[str, float] | None = None, *,
                 initially_armed: bool = False, origin_alt_amsl: float = 0.0,
                 rate_sp_handoff: bool = False, setpoint_delay: float = 0.0) -> None:
        self.vehicle = vehicle
        self.params = ParamTable.for_vehicle(vehicle, overrides)
        self._wd = OffboardWatchdog(self.params["COM_OF_LOSS_T"])
        self._nav = Navigator()
        self._cm = Commander(self.params, self._nav, armed=initially_armed, origin_alt_amsl=origin_alt_amsl)
        self._battery_remaining = -1.0        # [0, 1], negative: unknown until set_battery
        self._view = VehicleView(landed=not initially_armed, maybe_landed=not initially_armed)
        self._ld = LandDetector(landed=not initially_armed)
        self.gripper = Gripper(vehicle.payload_mass > 0.0)
        self._att = AttitudeControl()
        self._rate = RateControl()
        self._pos = PositionControl()
        self._alloc = allocator_for_vehicle(vehicle)
        self._alloc_idle = AllocationResult((0.0,) * self._alloc.n, (0.0, 0.0, 0.0, 0.0), False)
        self._alloc_res = self._alloc_idle
        self._gyro: AngularVelocityFilter | None = None   # built at the second gyro sample (its rate)
        self._yaw_tq = AlphaFilter(0.0)
        self._apply_params()
        self.params.on_change(lambda name, value: self._apply_params())
        self._sp: ActuatorSetpoint | AttitudeSetpoint | PositionSetpoint | None = None
        self._yaw_hold = math.nan             # offboard position/velocity: heading held while yaw is NaN
        self._att_thrust = math.nan           # last offboard attitude-mode thrust (thrust may be ignored)
        self._q_sp = (1.0, 0.0, 0.0, 0.0)
        self._rate_sp = (0.0, 0.0, 0.0)
        self._thrust_sp = 0.0
        self._out = (0.0, 0.0, 0.0, 0.0)
        self._first = True
        self._wdot = (0.0, 0.0, 0.0)
        self._imu_t = math.nan                # time of the last gyro sample the loops ran on [s]
        self._since = 0.0                     # time since then [s]
        self._v_prev = (0.0, 0.0, 0.0)
        self._vdot = [0.0, 0.0, 0.0]
        self._pos_acc = math.inf              # time since the last position / attitude update [s]
        self._att_acc = math.inf
        self._pos_period = 1.0 / POSITION_LOOP_HZ
        self._att_period = 1.0 / ATTITUDE_LOOP_HZ
        self._handoff = bool(rate_sp_handoff)
        self._delay: SetpointDelay[ActuatorSetpoint | AttitudeSetpoint | PositionSetpoint] | None = (
            SetpointDelay(setpoint_delay) if setpoint_delay != 0.0 else None)   # SetpointDelay refuses < 0, NaN

    # ------------------------------------------------------------------ parameters → loops
    def _apply_params(self) -> None:
        p = self.params
        r = math.radians
        self._wd.loss_timeout = p["COM_OF_LOSS_T"]
        self._att.set_proportional_gain(p["MC_ROLL_P"], p["MC_PITCH_P"], p["MC_YAW_P"], p["MC_YAW_WEIGHT"])
        self._att.set_rate_limit(r(p["MC_ROLLRATE_MAX"]), r(p["MC_PITCHRATE_MAX"]), r(p["MC_YAWRATE_MAX"]))
        k = (p["MC_ROLLRATE_K"], p["MC_PITCHRATE_K"], p["MC_YAWRATE_K"])
        ax = ("MC_ROLLRATE_", "MC_PITCHRATE_", "MC_YAWRATE_")
        self._rate.set_gains([k[i] * p[ax[i] + "P"] for i in range(3)],
                             [k[i] * p[ax[i] + "I"] for i in range(3)],
                             [k[i] * p[ax[i] + "D"] for i in range(3)])
        self._rate.set_feed_forward_gain([p[a + "FF"] for a in ax])
        self._rate.set_integrator_limit([p["MC_RR_INT_LIM"], p["MC_PR_INT_LIM"], p["MC_YR_INT_LIM"]])
        self._gyro = None                     # rebuilt at the next sample with the new cutoffs (PX4 resets too)
        self._yaw_tq = AlphaFilter(p["MC_YAW_TQ_CUTOFF"])
        pc = self._pos
        pc.set_gains((p["MPC_XY_P"], p["MPC_XY_P"], p["MPC_Z_P"]),
                     (p["MPC_XY_VEL_P_ACC"], p["MPC_XY_VEL_P_ACC"], p["MPC_Z_VEL_P_ACC"]),
                     (p["MPC_XY_VEL_I_ACC"], p["MPC_XY_VEL_I_ACC"], p["MPC_Z_VEL_I_ACC"]),
                     (p["MPC_XY_VEL_D_ACC"], p["MPC_XY_VEL_D_ACC"], p["MPC_Z_VEL_D_ACC"]))
        pc.set_velocity_limits(min(p["MPC_XY_CRUISE"], p["MPC_XY_VEL_MAX"]), p["MPC_Z_VEL_MAX_UP"],
                               p["MPC_Z_VEL_MAX_DN"])
        pc.set_thrust_limits(p["MPC_THR_MIN"], p["MPC_THR_MAX"], p["MPC_THR_XY_MARG"])
        pc.set_tilt_limit(r(p["MPC_TILTMAX_AIR"]))
        pc.set_hover_thrust(p["MPC_THR_HOVER"])
        nav = self._nav
        nav.takeoff_speed, nav.land_speed = p["MPC_TKO_SPEED"], p["MPC_LAND_SPEED"]
        nav.alt_acceptance, nav.rtl_return_alt = p["NAV_MC_ALT_RAD"], p["RTL_RETURN_ALT"]
        low = p["MPC_THR_MIN"] + p["LNDMC_LOW_T_THR"] * max(p["MPC_THR_HOVER"] - p["MPC_THR_MIN"], 0.0)
        self._ld.configure(p["LNDMC_TRIG_TIME"], p["LNDMC_Z_VEL_MAX"], p["LNDMC_XY_VEL_MAX"], low)
        self._alloc.airmode = int(p["MC_AIRMODE"])

    # ------------------------------------------------------------------ inputs
    def handle_command(self, command: int, params: Sequence[float], t: float) -> CommandResult:
        """COMMAND_LONG / COMMAND_INT → result (MAV_RESULT_*) and optional STATUSTEXT text.

        ARM_DISARM (400, param2 21196 forces), DO_SET_MODE (176, param2/3 PX4 main/sub), NAV_TAKEOFF
        (22, param7 altitude AMSL or NaN → MIS_TAKEOFF_ALT above home), NAV_LAND (21),
        NAV_RETURN_TO_LAUNCH (20), DO_SET_HOME (179, param1 = 1), DO_GRIPPER (211, ``Gripper``).
        Others → UNSUPPORTED.
        """
        if int(command) == mav.MAV_CMD_DO_GRIPPER:
            return CommandResult(*self.gripper.handle(params, float(t)))
        return self._cm.handle_command(int(command), params, self._view_at(float(t)))

    def on_actuator_setpoint(self, t: float, controls: Sequence[float]) -> bool:
        """SET_ACTUATOR_CONTROL_TARGET group 0; False (no state change) when invalid."""
        sp = parse_actuator_setpoint(self._effect_time(t), controls)
        if sp is None:
            return False
        self._receive(t, sp)
        return True

    def on_attitude_setpoint(self, t: float, type_mask: int, q: Sequence[float],
                             body_rates_frd: Sequence[float], thrust: float) -> bool:
        """SET_ATTITUDE_TARGET (PX4 type_mask rules); False (no state change) when invalid."""
        sp = parse_attitude_setpoint(self._effect_time(t), type_mask, q, body_rates_frd, thrust)
        if sp is None:
            return False
        self._receive(t, sp)
        return True

    def on_position_setpoint(self, t: float, frame: int, type_mask: int, pos: Sequence[float],
                             vel: Sequence[float], acc: Sequence[float], yaw: float, yaw_rate: float) -> bool:
        """SET_POSITION_TARGET_LOCAL_NED (PX4 type_mask rules, NED); False (no state change) when invalid."""
        sp = parse_position_setpoint(self._effect_time(t), frame, type_mask, pos, vel, acc, yaw, yaw_rate,
                                     self._view.yaw)
        if sp is None:
            return False
        self._receive(t, sp)
        return True

    def _effect_time(self, t: float) -> float:
        """FC time [s] at which a setpoint arriving at ``t`` [s] takes effect."""
        return t if self._delay is None else self._delay.effect_time(t)

    def _receive(self, t: float, sp: ActuatorSetpoint | AttitudeSetpoint | PositionSetpoint) -> None:
        """A valid setpoint arrived at ``t`` [s]: in effect now, or queued for ``setpoint_delay``."""
        if self._delay is None:
            self._accept(sp)
        else:
            self._delay.push(t, sp)

    def _accept(self, sp: ActuatorSetpoint | AttitudeSetpoint | PositionSetpoint) -> None:
        """The setpoint takes effect (at ``sp.t``): the loops use it, the watchdog counts it."""
        self._sp = sp
        if isinstance(sp, AttitudeSetpoint) and sp.thrust is not None:
            self._att_thrust = sp.thrust
        self._wd.on_setpoint(sp.t)

    def set_battery(self, voltage_per_cell: float, remaining: float) -> None:
        """Battery report: voltage per cell [V], remaining charge [0, 1] (negative: unknown).

        The commander sees the charge in the next ``VehicleView`` (pre-arm check, battery failsafe).
        """
        self._battery_remaining = float(remaining) if math.isfinite(remaining) else -1.0

    def _view_at(self, t: float) -> VehicleView:
        """The last update's vehicle state at time ``t`` [s], with the current battery and link."""
        return self._view._replace(t=t, battery_remaining=self._battery_remaining,
                                   offboard_available=self._wd.available(t), offboard_lost=self._wd.lost(t))

    # ------------------------------------------------------------------ the step
    def update(self, t: float, dt: float, est) -> np.ndarray:
        """One FC step at time ``t`` [s] after ``dt`` [s]: checks, failsafes, land detector, loops.

        ``est`` has ``p_ned``, ``v_ned`` (3,), ``q`` (4,) FRD→NED, ``omega_frd`` (3,), ``on_ground``.
        Returns the normalised wrench (4,): torque FRD −1..1, thrust 0..1; zeros when disarmed.
        """
        if self._delay is not None:
            for sp in self._delay.due(t):
                self._accept(sp)
        p = _f(est.p_ned, 3)
        v = _f(est.v_ned, 3)
        q = _f(est.q, 4)
        w = _f(est.omega_frd, 3)
        on_ground = bool(est.on_ground)
        q0, q1, q2, q3 = q
        yaw = math.atan2(2.0 * (q0 * q3 + q1 * q2), 1.0 - 2.0 * (q2 * q2 + q3 * q3))
        cm = self._cm
        if self._first:
            self._first = False
            self._v_prev = tuple(v)
            if cm.armed:
                cm.set_home(p, yaw)
            self._nav.hold(p, yaw)
        # velocity derivative for the velocity D term (MPC_VELD_LP)
        if dt > 0.0:
            av = dt / (dt + 1.0 / (2.0 * math.pi * VELOCITY_DERIVATIVE_CUTOFF_HZ))
            vd, vp = self._vdot, self._v_prev
            for i in range(3):
                vd[i] += av * ((v[i] - vp[i]) / dt - vd[i])
        self._v_prev = v
        # land detector (input: last commanded collective thrust)
        ld = self._ld
        if cm.armed:
            ld.update(t, on_ground, v[0], v[1], v[2], self._out[3])
        else:
            ld.force(on_ground)
        tilt = math.acos(min(max(1.0 - 2.0 * (q1 * q1 + q2 * q2), -1.0), 1.0))
        wd = self._wd
        self._view = view = VehicleView(t, (p[0], p[1], p[2]), yaw, tilt, ld.landed, ld.maybe_landed,
                                        self._battery_remaining, wd.available(t), wd.lost(t))
        takeoff_done = False
        if cm.main == _AUTO:
            takeoff_done = self._nav.update(dt, p, v)
        cm.tick(view, takeoff_done)
        if cm.take_mode_changed():
            self._pos_acc = self._att_acc = math.inf   # run the outer loops now
        self._since += dt
        est_t = float(getattr(est, "t", t))
        if est_t != self._imu_t or not cm.armed:
            cdt, self._since = self._since, 0.0
            if est_t != self._imu_t:
                w = self._filter_gyro(w, est_t)
            out = self._control(t, cdt, p, v, q, w, ld.landed)
            self._out = out
            self._alloc_res = self._alloc.allocate(out) if cm.armed else self._alloc_idle
        return np.array(self._out)

    def _filter_gyro(self, w, est_t: float) -> list[float]:
        """New gyro sample → PX4 VehicleAngularVelocity output (rates; D-term input kept in ``_wdot``)."""
        gdt = est_t - self._imu_t if math.isfinite(self._imu_t) else 0.0
        self._imu_t = est_t
        if self._gyro is None and gdt > 0.0:
            p = self.params
            self._gyro = AngularVelocityFilter(1.0 / gdt, p["IMU_GYRO_CUTOFF"], p["IMU_DGYRO_CUTOFF"])
        if self._gyro is None:
            return w
        wf, self._wdot = self._gyro.update(w, gdt)
        return list(wf)

    def _idle(self, q) -> tuple[float, float, float, float]:
        self._rate.reset_integral()
        self._pos.reset_integral()
        self._yaw_tq.reset()
        self._q_sp, self._rate_sp, self._thrust_sp = tuple(q), (0.0, 0.0, 0.0), 0.0
        return (0.0, 0.0, 0.0, 0.0)

    def _control(self, t, dt, p, v, q, w, landed) -> tuple[float, float, float, float]:
        cm = self._cm
        if not cm.armed:
            return self._idle(q)
        if cm.main == _OFFBOARD:
            sp = self._sp
            if isinstance(sp, ActuatorSetpoint):
                self._rate.reset_integral()
                self._thrust_sp = sp.thrust
                return (sp.torque[0], sp.torque[1], sp.torque[2], sp.thrust)
            if sp is None:
                return self._idle(q)
            if isinstance(sp, PositionSetpoint):
                return self._offboard_position(sp, dt, p, v, q, w, landed)
            thrust = self._att_thrust if not math.isnan(self._att_thrust) else self.params["MPC_THR_HOVER"]
            if sp.q is not None:
                published = self._rate_sp, self._thrust_sp     # the previous attitude cycle's output
                self._offboard_attitude(sp, q, dt)
                self._thrust_sp = thrust
                if self._handoff:
                    return self._rate_step(w, dt, landed, published[1], published[0])
                return self._rate_step(w, dt, landed, thrust)
            lim = self._att.rate_limit
            self._rate_sp = tuple(min(max(sp.rates[i], -lim[i]), lim[i]) for i in range(3))
            self._q_sp = tuple(q)
            self._thrust_sp = thrust
            return self._rate_step(w, dt, landed, thrust)
        # AUTO modes
        nav = self._nav
        if landed and cm.sub != _TAKEOFF:
            return self._idle(q)        # on the ground in Hold / after touchdown: motors at idle
        sp = nav.sp
        return self._position_step(dt, p, v, q, w, landed, sp.pos, sp.vel, (math.nan,) * 3, sp.yaw,
                                   sp.landing)

    def _offboard_attitude(self, sp: AttitudeSetpoint, q, dt: float) -> None:
        """Attitude loop (decimated) on an offboard attitude setpoint, given rates as feed-forward."""
        self._att_acc += dt
        if self._att_acc >= self._att_period - 1e-9:
            self._att_acc = 0.0
            if sp.q != self._q_sp:
                self._att.set_attitude_setpoint(sp.q, 0.0)
                self._q_sp = sp.q
            r = self._att.update(q)
            lim = self._att.rate_limit
            g = sp.rates_given
            rs = sp.rates
            self._rate_sp = tuple(min(max(r[i] + (rs[i] if g[i] else 0.0), -lim[i]), lim[i])
                                  for i in range(3))

    def _offboard_position(self, sp: PositionSetpoint, dt, p, v, q, w,
                           landed) -> tuple[float, float, float, float]:
        """OFFBOARD position/velocity/acceleration: the AUTO modes' loops on the client's setpoint.

        A NaN yaw holds the heading at that moment, turned by a given yaw rate (PX4 trajectory_setpoint)."""
        if math.isfinite(sp.yaw):
            self._yaw_hold = math.nan
            yaw_sp = sp.yaw
        else:
            if math.isnan(self._yaw_hold) or math.isinf(self._pos_acc):   # first step in this mode
                self._yaw_hold = self._view.yaw
            if math.isfinite(sp.yaw_rate):
                self._yaw_hold += sp.yaw_rate * dt
            yaw_sp = self._yaw_hold
        return self._position_step(dt, p, v, q, w, landed, sp.pos, sp.vel, sp.acc, yaw_sp, False)

    def _position_step(self, dt, p, v, q, w, landed, pos_sp, vel_sp, acc_sp, yaw_sp: float,
                       landing: bool) -> tuple[float, float, float, float]:
        """Position loop (decimated) → attitude loop (decimated) → rate loop, NED setpoints (NaN: free)."""
        published = self._rate_sp, self._thrust_sp     # the previous attitude cycle's output
        self._pos_acc += dt
        if self._pos_acc >= self._pos_period - 1e-9:
            pdt = self._pos_acc if math.isfinite(self._pos_acc) else self._pos_period
            self._pos_acc = 0.0
            o = self._pos.update(pdt, p, v, self._vdot, pos_sp, vel_sp, acc_sp, yaw_sp)
            thrust = o.thrust
            if landing and self._ld.ground_contact:
                thrust = 0.0              # touched down: cut thrust so the detector can confirm (PX4)
                self._pos.reset_integral()
            self._thrust_sp = thrust
            if o.q_sp != self._q_sp:
                self._q_sp = o.q_sp
                self._att.set_attitude_setpoint(o.q_sp, 0.0)
        self._att_acc += dt
        if self._att_acc >= self._att_period - 1e-9:
            self._att_acc = 0.0
            self._rate_sp = self._att.update(q)
        if self._handoff:
            return self._rate_step(w, dt, landed, published[1], published[0])
        return self._rate_step(w, dt, landed, self._thrust_sp)

    def _rate_step(self, w, dt, landed, thrust, rate_sp=None) -> tuple[float, float, float, float]:
        """Rate loop on body rates ``w`` [rad/s FRD] toward ``rate_sp`` (default: the latest)."""
        rc = self._rate
        tq = rc.update(w, self._rate_sp if rate_sp is None else rate_sp, self._wdot, dt, landed)
        t0 = min(max(tq[0], -1.0), 1.0)
        t1 = min(max(tq[1], -1.0), 1.0)
        t2 = min(max(self._yaw_tq.update(tq[2], dt), -1.0), 1.0)
        rc.set_saturation_status((t0 >= 1.0, t1 >= 1.0, t2 >= 1.0), (t0 <= -1.0, t1 <= -1.0, t2 <= -1.0))
        if not (math.isfinite(t0) and math.isfinite(t1) and math.isfinite(t2)):
            t0 = t1 = t2 = 0.0          # never publish non-finite torque (PX4 zeroes it too)
            rc.reset_integral()
        return (t0, t1, t2, min(max(thrust, 0.0), 1.0))

    # ------------------------------------------------------------------ outputs
    @property
    def motor_cmd(self) -> tuple[float, ...]:
        """Per-motor commands (n,) of the last ``update`` (allocation of its wrench; zeros disarmed)."""
        return self._alloc_res.u

    @property
    def allocation(self) -> AllocationResult:
        """The last allocation: motor commands, unallocated normalised wrench, saturation flag."""
        return self._alloc_res

    @property
    def armed(self) -> bool:
        return self._cm.armed

    @property
    def main_mode(self) -> int:
        return self._cm.main

    @property
    def sub_mode(self) -> int:
        return self._cm.sub

    @property
    def custom_mode(self) -> int:
        """PX4 custom_mode word: main << 16 | sub << 24."""
        return custom_mode(self._cm.main, self._cm.sub)

    @property
    def mode_name(self) -> str:
        """PX4 mode name, e.g. 'AUTO.LOITER', 'OFFBOARD'."""
        return self._cm.mode_name

    @property
    def base_mode(self) -> int:
        """HEARTBEAT base_mode as PX4 encodes it."""
        b = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self._cm.armed:
            b |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        if self._cm.main in (_AUTO, _OFFBOARD):
            b |= _AUTO_FLAGS
        return b

    @property
    def system_status(self) -> int:
        """MAV_STATE_STANDBY (disarmed), ACTIVE (armed), CRITICAL (failsafe), EMERGENCY (battery)."""
        cm = self._cm
        if not cm.armed:
            return mav.MAV_STATE_STANDBY
        if cm.battery >= BatteryWarning.EMERGENCY and cm.failsafe:
            return mav.MAV_STATE_EMERGENCY
        return mav.MAV_STATE_CRITICAL if cm.failsafe else mav.MAV_STATE_ACTIVE

    @property
    def failsafe(self) -> bool:
        """A failsafe action (offboard loss, battery) is in effect."""
        return self._cm.failsafe

    @property
    def landed_state(self) -> int:
        """MAV_LANDED_STATE_ON_GROUND / TAKEOFF / IN_AIR / LANDING."""
        cm = self._cm
        if self._ld.landed:
            return mav.MAV_LANDED_STATE_ON_GROUND
        if cm.armed and cm.main == _AUTO:
            if cm.sub == _TAKEOFF:
                return mav.MAV_LANDED_STATE_TAKEOFF
            if self._nav.sp.landing and cm.sub in (_LAND, _RTL):
                return mav.MAV_LANDED_STATE_LANDING
        return mav.MAV_LANDED_STATE_IN_AIR

    @property
    def home_ned(self) -> np.ndarray:
        """Home position NED [m] (set at arming; the first position until then)."""
        h = self._cm.home if self._cm.home is not None else self._view.pos
        return np.array(h, dtype=float)

    @property
    def offboard_active(self) -> bool:
        """In OFFBOARD mode."""
        return self._cm.main == _OFFBOARD

    @property
    def offboard_available(self) -> bool:
        """Setpoints are streaming fast enough to enter OFFBOARD (at the last update's time)."""
        return self._wd.available(self._cm.view.t)

    @property
    def attitude_target(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(q_sp (4,) FRD→NED, body-rate setpoint FRD (3,) [rad/s], thrust 0..1) for ATTITUDE_TARGET."""
        return np.array(self._q_sp, dtype=float), np.array(self._rate_sp, dtype=float), float(self._thrust_sp)

    @property
    def battery_remaining(self) -> float:
        """Remaining charge [0, 1] of the last ``set_battery`` (negative: unknown)."""
        return self._battery_remaining

    def drain_statustext(self) -> list[tuple[int, str]]:
        """(MAV_SEVERITY_*, text) queued since the last call."""
        return self._cm.drain_statustext()

    def sys_status_sensors(self) -> tuple[int, int, int]:
        """(present, enabled, health) bitmasks for SYS_STATUS (MAV_SYS_STATUS_SENSOR_*)."""
        cm = self._cm
        present = _SENSORS | _CONTROL | _MOTORS | _BATTERY | _PREARM
        enabled = _SENSORS | _BATTERY | _PREARM
        if cm.armed:
            enabled |= _MOTORS
            if cm.main == _AUTO:
                enabled |= _CONTROL
            elif cm.main == _OFFBOARD and isinstance(self._sp, PositionSetpoint):
                enabled |= _CONTROL
            elif cm.main == _OFFBOARD and isinstance(self._sp, AttitudeSetpoint):
                enabled |= (mav.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                            | mav.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION)
        health = _SENSORS | _CONTROL | _MOTORS
        if cm.battery < BatteryWarning.CRITICAL:
            health |= _BATTERY
        if cm.armed or cm.arming_check(self._view_at(cm.view.t)) is None:
            health |= _PREARM
        return present, enabled, health

    def status(self) -> dict[str, float | list[float] | bool | int]:
        """Internals for logging (JSON-able): setpoints, integrators, land-detector stages."""
        return {
            "mode": self.mode_name, "armed": self.armed, "failsafe": self._cm.failsafe,
            "landed": self._ld.landed, "maybe_landed": self._ld.maybe_landed,
            "ground_contact": self._ld.ground_contact,
            "q_sp": list(self._q_sp), "rate_sp": list(self._rate_sp), "thrust_sp": self._thrust_sp,
            "rate_integrator": list(self._rate.status().integrator),
            "vel_integrator": list(self._pos.integral),
            "pos_sp": list(self._nav.sp.pos), "vel_sp": list(self._nav.sp.vel),
            "wrench_norm": list(self._out),
            "motor_cmd": list(self._alloc_res.u),
            "unallocated": list(self._alloc_res.unallocated),
        }
