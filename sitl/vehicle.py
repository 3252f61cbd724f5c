"""The simulated vehicle: plant + actuators + environment + sensors, advanced one physics step at a time.

``SimVehicle`` is what the SITL runner, the FC tests and the in-process harness drive. It picks
the plant from ``vehicle.model`` ("euler": the paper's eq. 1; "quaternion": 6-DoF body) and the
actuator path from ``vehicle.actuators`` ("ideal": each rotor's thrust as commanded; "esc_motor":
ESC → motor → rotor with battery). It takes per-motor commands, one per ``[[rotor]]``; the
allocation from wrench to motors is the FC's (``sitl.fc.allocation``, nominal model). The
plant's parameters are the vehicle's nominal ones × ``[sitl.uncertainty]``.

Frames at this edge: NED world, FRD body, quaternion (w, x, y, z) FRD→NED; SI units.
The scenario's initial state is ENU/FLU and converted here with ``mavlink_defs.frames``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Sequence

import numpy as np

from mavlink_defs import frames, geometry
from mavlink_defs.config import ConfigError
from mavlink_defs.jit import njit, pack_arrays, seg
from sitl.actuators import chain, ideal
from sitl.actuators.chain import EscMotorChain, chain_after_step, chain_update
from sitl.actuators.ideal import IdealActuators, ideal_update
from sitl.config import SitlConfig, load_sitl_config
from sitl.environment.disturbances import PaperDisturbance
from sitl.environment.wind import WindModel
from mavlink_defs.constants import STANDARD_GRAVITY
from sitl.plant.base import euler_from_q_f, rotate_inv_f
from sitl.plant.paper_model import EulerModel, euler_advance
from sitl.plant.rigid_body import QuadRigidBody, quat_advance
from sitl.sensors import Estimate, SensorModel

__all__ = ["SimVehicle", "Estimate", "warm_kernels", "clean_commands", "plant_tick", "vehicle_tick"]

# The vehicle's slots in its packed buffers, from ``b`` = ``chain.N_SLOTS`` or ``ideal.N_SLOTS``
# (after the actuators' slots): state X: plant x, x before the last step, plant input scratch,
# plant flags (on_ground,), (x_prev valid,), cleaned motor commands; constants P: plant constants,
# (ground, friction).
V_X, V_XPREV, V_U, V_OG, V_VF, V_CMD, V_C, V_GF = range(8)


@njit
def clean_commands(u: tuple, clip: bool, out: np.ndarray) -> None:
    """Motor commands ``u`` (n floats) into ``out`` (n,): clipped to 0..1 when ``clip``; any
    non-finite entry makes every command 0 (NaN fails every comparison, ±inf the range test)."""
    ok = True
    for i in range(len(u)):
        if not -1e300 < u[i] < 1e300:
            ok = False
    for i in range(len(u)):
        x = u[i] if ok else 0.0
        if clip:
            x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)
        out[i] = x


@njit
def plant_tick(b: int, quat: bool, held: bool, t: float, dt: float, thrust: float, tx: float, ty: float,
               tz: float, hz: float, wn: float, we: float, wd: float, X: np.ndarray, P: np.ndarray,
               L: np.ndarray) -> None:
    """One rigid-body step from ``t`` [s] with the wrench (FRD) and wind NED held (``Plant.step``),
    keeping the state before it for the specific force; nothing while ``held``."""
    vf = seg(X, L, b + V_VF)
    if held:
        vf[0] = 0.0
        return
    x = seg(X, L, b + V_X)
    xp = seg(X, L, b + V_XPREV)
    for i in range(x.shape[0]):
        xp[i] = x[i]
    vf[0] = 1.0
    u, c, gf, og = seg(X, L, b + V_U), seg(P, L, b + V_C), seg(P, L, b + V_GF), seg(X, L, b + V_OG)
    if quat:
        quat_advance(t, dt, x, u, c, gf, og, thrust, tx, ty, tz, hz, wn, we, wd)
    else:
        euler_advance(t, dt, x, u, c, gf, og, thrust, tx, ty, tz, hz, wn, we, wd)


@njit
def vehicle_tick(is_ideal: bool, u: tuple, armed: bool, n: int, quat: bool, held: bool, t: float, dt: float,
                 wn: float, we: float, wd: float, X: np.ndarray, P: np.ndarray, L: np.ndarray) -> None:
    """``SimVehicle.step`` at physics step ``n`` (time ``t`` [s], wind NED held): commands cleaned,
    actuators (ideal, or ESC → motors → rotors), rigid body, battery (esc_motor)."""
    b = ideal.N_SLOTS if is_ideal else chain.N_SLOTS
    cmd = seg(X, L, b + V_CMD)
    clean_commands(u, not is_ideal, cmd)
    if is_ideal:
        ideal_update(cmd, armed, X, P, L)
        f = seg(X, L, ideal.S_WRENCH)
    else:
        chain_update(cmd, armed, n, X, P, L)
        f = seg(X, L, chain.S_WRENCH)
    plant_tick(b, quat, held, t, dt, f[0], f[1], f[2], f[3], f[4], wn, we, wd, X, P, L)
    if not is_ideal:
        chain_after_step(dt, X, P, L)


class _NoBattery:
    """Stand-in for vehicles without a battery table (ideal actuators): a full 3S pack, no load."""
    voltage = 12.6
    current = 0.0
    remaining = 1.0

    def step(self, current: float, dt: float) -> None:  # noqa: D102
        return None


def _as_floats(cmd: Sequence[float], n: int) -> tuple[float, ...]:
    """Motor commands as a tuple of n floats; anything else → all zero (``clean_commands`` does the rest)."""
    try:
        u = tuple(map(float, cmd))
    except (TypeError, ValueError):
        return (0.0,) * n
    return u if len(u) == n else (0.0,) * n


class SimVehicle:
    """One simulated quadrotor.

    Parameters
    ----------
    scenario : mavlink_defs.scenario.Scenario
    cfg : SitlConfig or None
        The scenario's ``[sitl]`` table; loaded from ``scenario`` when None.
    rng : np.random.Generator or None
        Parent stream; independent child streams are spawned for wind and sensors (so adding a
        noise source does not shift the others). None: ``default_rng(scenario.run.seed)``.

    Attributes
    ----------
    dt : float [s], physics step 1 / physics_rate_hz.
    t : float [s], sim time since boot (= steps × dt, no accumulated rounding).
    mass : float [kg], true current mass.
    """

    def __init__(self, scenario, cfg: SitlConfig | None = None, rng: np.random.Generator | None = None) -> None:
        if cfg is None:
            cfg = load_sitl_config(scenario)
        if rng is None:
            rng = np.random.default_rng(scenario.run.seed)
        self.scenario = scenario
        self.cfg = cfg
        veh = self.vehicle = scenario.vehicle
        unc = cfg.uncertainty
        self.dt = 1.0 / cfg.physics_rate_hz
        self._n = 0
        self.t = 0.0
        self._held = False
        wind_rng, sensor_rng = rng.spawn(2)

        # true plant parameters = nominal × uncertainty factor
        self.mass0 = veh.mass * unc.mass
        self.payload_mass = veh.payload_mass * unc.mass
        self.payload_attached = veh.payload_mass > 0.0
        J = tuple(i * unc.inertia for i in veh.inertia)
        dl = tuple(c * unc.drag for c in veh.drag.linear)
        dr = tuple(c * unc.drag for c in veh.drag.rotational)
        dq = tuple(c * unc.drag for c in veh.drag.quadratic)
        self.rotors_true = tuple(dataclasses.replace(r, k=r.k * unc.k_thrust, b=r.b * unc.b_torque)
                                 for r in veh.rotor)
        self.n_rotors = len(self.rotors_true)
        self.inertia_true = J
        self.disturbance = PaperDisturbance(enabled=cfg.disturbance.enabled, inertia=J,
                                            torque_is_acceleration=cfg.disturbance.torque_is_acceleration,
                                            scale=cfg.disturbance.scale, phase_s=cfg.disturbance.phase_s)
        ini = cfg.initial
        p_ned = tuple(frames.ned_from_enu(ini.position_enu).tolist())
        v_ned = tuple(frames.ned_from_enu(ini.velocity_enu).tolist())
        q0 = frames.q_ned_frd_from_enu_flu(frames.quat_from_euler(ini.euler_enu))
        if veh.model == "euler":
            self.plant = EulerModel(mass=self.mass0, inertia=J, drag_linear=dl, drag_rotational=dr,
                                    drag_quadratic=dq, disturbance=self.disturbance, ground=cfg.ground,
                                    p_enu=ini.position_enu, v_enu=ini.velocity_enu, euler=ini.euler_enu)
        else:
            self.plant = QuadRigidBody(mass=self.mass0, inertia=J, drag_linear=dl, drag_rotational=dr,
                                       drag_quadratic=dq, disturbance=self.disturbance, ground=cfg.ground,
                                       friction=cfg.ground_contact.friction, p_ned=p_ned, v_ned=v_ned,
                                       q=tuple(q0.tolist()))
        self.wind = WindModel(steady_enu=cfg.wind.steady_enu, turbulence=cfg.wind.turbulence,
                              sigma_u=cfg.wind.turbulence_intensity, altitude=cfg.wind.turbulence_altitude,
                              min_airspeed=cfg.wind.min_airspeed, dt=self.dt, rng=wind_rng)
        self.sensors = SensorModel(cfg.sensors, sensor_rng)

        self._build_actuators(scenario, cfg)
        self._quat = isinstance(self.plant, QuadRigidBody)
        self._bind()

    def _bind(self) -> None:
        """Pack the plant's (and the esc_motor chain's) arrays into ``_X``, ``_P``, ``_L`` (slots
        ``V_*`` from ``_b``), the buffers of ``esc_motor_tick`` / ``plant_tick``."""
        pl = self.plant
        self._xprev = pl.x.copy()          # plant state before the last step (``_vflags[0]``: valid)
        self._vflags = np.zeros(1)
        self._cmd = np.zeros(self.n_rotors)
        xo = [(pl, "x"), (self, "_xprev"), (pl, "_u"), (pl, "flags"), (self, "_vflags"), (self, "_cmd")]
        po = [(pl, "_params"), (pl, "_gf")]
        act = self.act
        X, rx = pack_arrays(act.owners_x() + xo)
        P, rp = pack_arrays(act.owners_p() + po)
        act.bind(X, rx, P, rp)
        self._b = ideal.N_SLOTS if self.ideal else chain.N_SLOTS
        self._X, self._P, self._L = act.X, act.P, act.L

    def _build_actuators(self, scenario, cfg: SitlConfig) -> None:
        """The actuator path of ``vehicle.actuators`` on the true rotors, the battery, the failure event."""
        veh = self.vehicle
        ini = cfg.initial
        self.ideal = veh.actuators == "ideal"
        self._fail_t = float(cfg.events.motor_failure_s)      # < 0: no motor failure
        self._fail_index = int(cfg.events.motor_failure_index)
        if self._fail_t >= 0.0 and self._fail_index > self.n_rotors:
            raise ConfigError(scenario.name, "sitl.events.motor_failure_index", self._fail_index,
                              f"the vehicle has rotors 1..{self.n_rotors}")
        if self.ideal:
            wmax = veh.motor.omega_max if veh.motor is not None else math.inf
            self.act = IdealActuators(rotors_true=self.rotors_true, thrust_max=veh.limits.thrust_max,
                                      rotor_inertia=veh.rotor_inertia, omega_max=wmax)
            self.battery = _NoBattery()
            if ini.armed:   # airborne start: the commanded wrench is unknown until the first step
                self.act.update((0.0,) * self.n_rotors, True)
        else:
            self.act = EscMotorChain(veh, rotors_true=self.rotors_true, dt=self.dt)
            self.battery = self.act.battery
            if ini.armed and not self.plant.on_ground:
                self.act.set_hover(self.mass0 * STANDARD_GRAVITY)

    # ---------------------------------------------------------------- stepping
    def step(self, motor_cmd: Sequence[float], armed: bool) -> None:
        """Advance one ``dt`` with per-motor commands (n,) from the FC's allocation.

        esc_motor: thrust fractions 0..1 (clipped); ideal: rotor thrust / (thrust_max / n),
        unclipped. Any non-finite entry, or the wrong count, makes every command 0. Disarmed:
        zero wrench (ideal) or rotors spinning down to 0 (esc_motor).
        """
        u = _as_floats(motor_cmd, self.n_rotors)
        act = self.act
        if not self.ideal and self._fail_t >= 0.0 and self.t >= self._fail_t and not act.failed:
            act.fail_motor(self._fail_index)     # scenario event: one motor's thrust to zero
        wn, we, wd = self.wind.ned
        vehicle_tick(self.ideal, u, bool(armed), self._n, self._quat, self._held, self.t, self.dt, wn, we, wd,
                     self._X, self._P, self._L)
        self.wind.step()
        n = self._n + 1
        self._n = n
        self.t = n * self.dt

    def step_wrench(self, thrust: float, torque_frd) -> None:
        """Test API: apply thrust [N] along body −z and torque [N·m] FRD for one ``dt`` (no actuators)."""
        tx, ty, tz = (float(c) for c in torque_frd)
        self._advance(float(thrust), tx, ty, tz, 0.0)

    def step_rotor_speeds(self, omega: Sequence[float]) -> None:
        """Test API: rotor speeds (n,) [rad/s] held for one ``dt`` (the rotors' geometry, true k, b)."""
        w = [float(c) for c in omega]
        S = geometry.speed_effectiveness(self.rotors_true)
        tx, ty, tz, T = (float(x) for x in S @ [x * x for x in w])
        spin = [geometry.spin_sign(r.spin) for r in self.rotors_true]
        hz = -self.vehicle.rotor_inertia * sum(s * x for s, x in zip(spin, w))
        self._advance(T, tx, ty, tz, hz)

    def _advance(self, T: float, tx: float, ty: float, tz: float, hz: float) -> None:
        dt = self.dt
        w = self.wind.ned
        plant_tick(self._b, self._quat, self._held, self.t, dt, T, tx, ty, tz, hz, w[0], w[1], w[2], self._X, self._P,
                   self._L)
        self.wind.step()
        if not self.ideal:
            self.act.after_step(dt)
        n = self._n + 1
        self._n = n
        self.t = n * dt

    # ---------------------------------------------------------------- outputs
    def _specific_force_frd(self, q) -> tuple[float, float, float]:
        """Specific force FRD [m/s²]: R(q)ᵀ (v̄̇ − g), v̄̇ the mean acceleration over the last step."""
        if not self._vflags[0] or self.plant.on_ground:
            an = ae = ad = 0.0
        else:
            x0, x1 = self._xprev.tolist(), self.plant.x.tolist()
            idt = 1.0 / self.dt
            if self._quat:
                an, ae, ad = (x1[3] - x0[3]) * idt, (x1[4] - x0[4]) * idt, (x1[5] - x0[5]) * idt
            else:   # Euler state is ENU
                an, ae, ad = (x1[4] - x0[4]) * idt, (x1[3] - x0[3]) * idt, (x0[5] - x1[5]) * idt
        return rotate_inv_f(q[0], q[1], q[2], q[3], an, ae, ad - STANDARD_GRAVITY)

    def estimate(self) -> Estimate:
        """EKF-like output (noisy unless ``[sitl.sensors] noiseless``) at the current ``t``."""
        p, v, q, w = self.plant.ned_frd()
        return self.sensors.measure(self.t, p, v, q, w, self._specific_force_frd(q), self.plant.on_ground)

    def truth(self) -> dict[str, Any]:
        """Ground truth as a JSON-able dict (NED/FRD, SI)."""
        p, v, q, w = self.plant.ned_frd()
        t = self.t
        dist = self.disturbance.ned_frd(t)
        act = self.act
        return {
            "t": t,
            "p_ned": list(p), "v_ned": list(v), "q": list(q), "omega_frd": list(w),
            "euler_ned": list(euler_from_q_f(*q)),
            "accel_frd": list(self._specific_force_frd(q)),
            "force_dist_ned": list(dist[0:3]), "torque_dist_frd": list(dist[3:6]),
            "wind_ned": list(self.wind.ned),
            "rotor_omega": [float(x) for x in act.rotor_omega],
            "motor_cmd": [float(x) for x in act.motor_cmd],
            "pwm_us": list(self.pwm_us()),
            "battery_v": float(self.battery.voltage), "battery_a": float(self.battery.current),
            "battery_soc": float(self.battery.remaining),
            "mass": float(self.plant.mass),
            "thrust": float(act.thrust), "torque_frd": [float(act.tx), float(act.ty), float(act.tz)],
            "saturated": bool(act.saturated),
            "on_ground": bool(self.plant.on_ground),
            "held": self._held,
        }

    @property
    def on_ground(self) -> bool:
        """Truth-based contact with the ground."""
        return bool(self.plant.on_ground)

    @property
    def battery_voltage(self) -> float:
        """Pack voltage under load [V]."""
        return float(self.battery.voltage)

    @property
    def battery_current(self) -> float:
        """Pack current [A]."""
        return float(self.battery.current)

    @property
    def battery_remaining(self) -> float:
        """State of charge, 0..1."""
        return float(self.battery.remaining)

    def pwm_us(self) -> tuple[int, ...]:
        """SERVO_OUTPUT_RAW values [µs] (n,): ESC outputs; ideal: derived from each rotor's thrust share."""
        if self.ideal:
            return tuple(int(round(1000.0 + 1000.0 * u)) for u in self.act.motor_cmd)
        return self.act.pwm_us()

    def rotor_rpm(self) -> tuple[float, ...]:
        """Rotor speeds [rpm] (n,) (ESC_STATUS)."""
        f = 60.0 / (2.0 * math.pi)
        return tuple(float(w) * f for w in self.act.rotor_omega)

    def release_payload(self) -> bool:
        """Drop the payload (mass decreases by the true payload mass). Returns False if none left."""
        if not self.payload_attached:
            return False
        self.payload_attached = False
        self.plant.set_mass(self.mass0 - self.payload_mass)
        return True

    def hold(self, enabled: bool) -> None:
        """Freeze the rigid-body state while enabled (``step`` still advances ``t`` and actuators)."""
        self._held = bool(enabled)

    @property
    def held(self) -> bool:
        return self._held

    @property
    def mass(self) -> float:
        return float(self.plant.mass)


def warm_kernels(scenario, cfg: SitlConfig | None = None) -> None:
    """Fly a throwaway copy of the vehicle for a few ticks, on the ground and in the air, so numba
    compiles the plant kernels (or loads them from the on-disk cache) before any link is open: a
    cold first compile (about 30 s) in the middle of a run would look like a dead autopilot."""
    v = SimVehicle(scenario, cfg, rng=np.random.default_rng(0))
    hover = [0.5] * v.n_rotors
    for _ in range(3):
        v.step(hover, True)
        v.estimate()
    v.truth()

