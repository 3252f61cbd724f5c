"""Build telemetry messages from the vehicle's estimate, its truth and the FC state.

Wire conventions: local NED, body FRD, quaternion (w, x, y, z), time since boot. Global
position is the local position on a flat earth around PX4 SITL's default home
(47.397742 N, 8.545594 E, 488 m AMSL). The streamed messages are built as
``mavlink_defs.generated.fastcodec`` classes (struct-packed, byte-identical to pymavlink's,
which still build and pack the rest).
"""

from __future__ import annotations

import math

from mavlink_defs.frames import euler_from_quat
from mavlink_defs.generated import fastcodec as fast
from mavlink_defs.mav import mav
from mavlink_defs.timebase import NS_PER_US, US_PER_MS

__all__ = ["CAPABILITY_SET_ACTUATOR_TARGET", "HOME_ALT_M", "HOME_LAT_DEG", "HOME_LON_DEG", "Builder",
           "mav_type_for_rotors"]

HOME_LAT_DEG = 47.397742
HOME_LON_DEG = 8.545594
HOME_ALT_M = 488.0
_R_EARTH = 6378137.0
# MAV_PROTOCOL_CAPABILITY_SET_ACTUATOR_TARGET (bit 10): PX4 ≤ v1.13 sets it; current common.xml
# renamed the bit RESERVED3 when msg 139 was deprecated, so the generated dialect has no name for it.
CAPABILITY_SET_ACTUATOR_TARGET = 1 << 10
_NAN = float("nan")


_MAV_TYPE_BY_ROTORS = {3: mav.MAV_TYPE_TRICOPTER, 4: mav.MAV_TYPE_QUADROTOR, 6: mav.MAV_TYPE_HEXAROTOR,
                       8: mav.MAV_TYPE_OCTOROTOR, 10: mav.MAV_TYPE_DECAROTOR, 12: mav.MAV_TYPE_DODECAROTOR}


def mav_type_for_rotors(n: int) -> int:
    """HEARTBEAT type for a multirotor with ``n`` rotors (PX4's MAV_TYPE from the airframe)."""
    return _MAV_TYPE_BY_ROTORS.get(int(n), mav.MAV_TYPE_GENERIC)


def _latlon_from_ned(n: float, e: float) -> tuple[float, float]:
    lat = HOME_LAT_DEG + math.degrees(n / _R_EARTH)
    lon = HOME_LON_DEG + math.degrees(e / (_R_EARTH * math.cos(math.radians(HOME_LAT_DEG))))
    return lat, lon


class Builder:
    """Makes one message of a given id for the current tick (``est``, ``veh``, ``fc``, time)."""

    def __init__(self, veh, fc, vehicle_params) -> None:
        self.veh = veh
        self.fc = fc
        self.vp = vehicle_params
        self.est = None
        self.t_us = 0
        self._euler = None
        self._mav_type = mav_type_for_rotors(len(vehicle_params.rotor))
        self._multi = {mav.MAVLINK_MSG_ID_ESC_STATUS: self.esc_status_all}
        self._table = {
            mav.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat,
            mav.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            mav.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self.attitude_quaternion,
            mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            mav.MAVLINK_MSG_ID_ODOMETRY: self.odometry,
            mav.MAVLINK_MSG_ID_HIGHRES_IMU: self.highres_imu,
            mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            mav.MAVLINK_MSG_ID_GPS_RAW_INT: self.gps_raw_int,
            mav.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            mav.MAVLINK_MSG_ID_BATTERY_STATUS: self.battery_status,
            mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: self.servo_output_raw,
            mav.MAVLINK_MSG_ID_ESC_STATUS: self.esc_status,
            mav.MAVLINK_MSG_ID_ATTITUDE_TARGET: self.attitude_target,
            mav.MAVLINK_MSG_ID_TIMESYNC: self.timesync,
            mav.MAVLINK_MSG_ID_ALTITUDE: self.altitude,
            mav.MAVLINK_MSG_ID_VFR_HUD: self.vfr_hud,
            mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.autopilot_version,
            mav.MAVLINK_MSG_ID_PROTOCOL_VERSION: self.protocol_version,
        }

    def can_build(self, msg_id: int) -> bool:
        return msg_id in self._table

    def set_tick(self, t_us: int, est) -> None:
        """Bind this tick's time [µs] and estimate (``sitl.vehicle.Estimate``)."""
        self.t_us = t_us
        self.est = est
        self._euler = None

    def build(self, msg_id: int):
        """One message of ``msg_id`` (for ESC_STATUS, the first batch of four ESCs)."""
        return self._table[msg_id]()

    def build_all(self, msg_id: int) -> list:
        """Every message a stream of ``msg_id`` sends per period: ESC_STATUS one per 4 ESCs (PX4)."""
        f = self._multi.get(msg_id)
        return f() if f is not None else [self._table[msg_id]()]

    # -- helpers ---------------------------------------------------------------------------
    @property
    def _ms(self) -> int:
        return (self.t_us // US_PER_MS) & 0xFFFFFFFF

    def _rpy(self):
        if self._euler is None:
            self._euler = euler_from_quat(self.est.q)
        return self._euler

    # -- messages --------------------------------------------------------------------------
    def heartbeat(self):
        fc = self.fc
        return fast.HEARTBEAT(
            self._mav_type, mav.MAV_AUTOPILOT_PX4, fc.base_mode, fc.custom_mode,
            fc.system_status, 3)

    def sys_status(self):
        present, enabled, health = self.fc.sys_status_sensors()
        v = self.veh.battery_voltage
        a = self.veh.battery_current
        rem = self.veh.battery_remaining
        return fast.SYS_STATUS(
            present, enabled, health, 250, int(min(v, 65.0) * 1000), int(a * 100),
            int(round(rem * 100)), 0, 0, 0, 0, 0, 0)

    def extended_sys_state(self):
        return fast.EXTENDED_SYS_STATE(mav.MAV_VTOL_STATE_UNDEFINED, self.fc.landed_state)

    def attitude(self):
        r, p, y = self._rpy()
        w = self.est.omega_frd
        return fast.ATTITUDE(self._ms, r, p, y, w[0], w[1], w[2])

    def attitude_quaternion(self):
        q = self.est.q
        w = self.est.omega_frd
        return fast.ATTITUDE_QUATERNION(self._ms, q[0], q[1], q[2], q[3], w[0], w[1], w[2],
                                                       [0.0, 0.0, 0.0, 0.0])

    def local_position_ned(self):
        p = self.est.p_ned
        v = self.est.v_ned
        return fast.LOCAL_POSITION_NED(self._ms, p[0], p[1], p[2], v[0], v[1], v[2])

    def odometry(self):
        """ODOMETRY: pose in local NED (frame_id), velocity in local NED (child_frame_id LOCAL_NED;
        PX4 v1.13 sends BODY_FRD velocity instead — clients must honour child_frame_id)."""
        e = self.est
        p, v, q, w = e.p_ned, e.v_ned, e.q, e.omega_frd
        return fast.ODOMETRY(
            self.t_us, mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_LOCAL_NED,
            p[0], p[1], p[2], [q[0], q[1], q[2], q[3]], v[0], v[1], v[2], w[0], w[1], w[2],
            [_NAN] * 21, [_NAN] * 21, 0, mav.MAV_ESTIMATOR_TYPE_VIO, 100)

    def highres_imu(self):
        e = self.est
        a = e.accel_frd
        w = e.omega_frd
        alt = HOME_ALT_M - e.p_ned[2]
        return fast.HIGHRES_IMU(
            self.t_us, a[0], a[1], a[2], w[0], w[1], w[2], 0.21, 0.0, 0.42,
            1013.25 * math.exp(-(alt) / 8434.0), 0.0, alt, 25.0, 0x1FFF, 0)

    def global_position_int(self):
        e = self.est
        lat, lon = _latlon_from_ned(e.p_ned[0], e.p_ned[1])
        yaw = self._rpy()[2]
        hdg = int(round(math.degrees(yaw) % 360.0 * 100)) % 36000
        return fast.GLOBAL_POSITION_INT(
            self._ms, int(lat * 1e7), int(lon * 1e7), int((HOME_ALT_M - e.p_ned[2]) * 1000),
            int(-e.p_ned[2] * 1000), int(e.v_ned[0] * 100), int(e.v_ned[1] * 100),
            int(e.v_ned[2] * 100), hdg)

    def gps_raw_int(self):
        e = self.est
        lat, lon = _latlon_from_ned(e.p_ned[0], e.p_ned[1])
        return mav.MAVLink_gps_raw_int_message(
            self.t_us, mav.GPS_FIX_TYPE_RTK_FIXED, int(lat * 1e7), int(lon * 1e7),
            int((HOME_ALT_M - e.p_ned[2]) * 1000), 50, 80, int(math.hypot(e.v_ned[0], e.v_ned[1]) * 100),
            65535, 16)

    def home_position(self):
        h = self.fc.home_ned
        lat, lon = _latlon_from_ned(h[0], h[1])
        return mav.MAVLink_home_position_message(
            int(lat * 1e7), int(lon * 1e7), int((HOME_ALT_M - h[2]) * 1000), h[0], h[1], h[2],
            [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, self.t_us)

    def battery_status(self):
        veh = self.veh
        v = veh.battery_voltage
        cells = self.vp.battery.cells if self.vp.battery is not None else 3
        cell_mv = int(v / cells * 1000)
        volts = [cell_mv] * cells + [65535] * (10 - cells)
        return mav.MAVLink_battery_status_message(
            0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500, volts,
            int(veh.battery_current * 100), -1, -1, int(round(veh.battery_remaining * 100)))

    def servo_output_raw(self):
        """One output per rotor, in ``[[rotor]]`` order (servo1..16; unused outputs 0)."""
        pwm = list(self.veh.pwm_us())[:16]
        pwm += [0] * (16 - len(pwm))
        return fast.SERVO_OUTPUT_RAW(self.t_us & 0xFFFFFFFF, 0, *pwm)

    def esc_status(self):
        return self.esc_status_all()[0]

    def esc_status_all(self) -> list:
        """ESC_STATUS with index 0, 4, 8 …: four ESCs each (PX4's batches), unused slots 0."""
        rpm = [int(x) for x in self.veh.rotor_rpm()]
        n = len(rpm)
        v = self.veh.battery_voltage
        a = self.veh.battery_current / n
        out = []
        for i in range(0, n, 4):
            m = len(rpm[i:i + 4])
            pad = [0] * (4 - m)
            zero = [0.0] * (4 - m)
            out.append(fast.ESC_STATUS(i, self.t_us, rpm[i:i + 4] + pad, [v] * m + zero,
                                                      [a] * m + zero))
        return out

    def attitude_target(self):
        q, rates, thrust = self.fc.attitude_target
        return fast.ATTITUDE_TARGET(
            self._ms, 0, [q[0], q[1], q[2], q[3]], rates[0], rates[1], rates[2], thrust)

    def timesync(self):
        # PX4 streams TIMESYNC requests (tc1 = 0, ts1 = own time in ns).
        return fast.TIMESYNC(0, self.t_us * NS_PER_US)

    def altitude(self):
        e = self.est
        amsl = HOME_ALT_M - e.p_ned[2]
        rel = -e.p_ned[2]
        return fast.ALTITUDE(self.t_us, amsl, amsl, rel, rel, -1000.0, -1000.0)

    def vfr_hud(self):
        e = self.est
        gs = math.hypot(e.v_ned[0], e.v_ned[1])
        yaw = self._rpy()[2]
        hdg = int(round(math.degrees(yaw))) % 360
        thr = int(round(self.fc.attitude_target[2] * 100))
        return fast.VFR_HUD(gs, gs, hdg, thr, HOME_ALT_M - e.p_ned[2], -e.v_ned[2])

    def autopilot_version(self):
        # PX4's Mavlink::send_autopilot_capabilities() minus what this FC does not implement
        # (FTP, SET_POSITION_TARGET_GLOBAL_INT, flight termination): clients must not be told to use them.
        caps = (mav.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | CAPABILITY_SET_ACTUATOR_TARGET
                | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
        # flight_sw_version as PX4 encodes it: major<<24 | minor<<16 | patch<<8 | type (255 release)
        sw = (1 << 24) | (13 << 16) | (3 << 8) | 255
        return mav.MAVLink_autopilot_version_message(
            caps, sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x26AC, 0x0011, 1, [0] * 18)

    def protocol_version(self):
        return mav.MAVLink_protocol_version_message(200, 100, 200, [0] * 8, [0] * 8)
