"""The delivery actuator path: mixer → ESC output (zero-order hold at the ESC rate) → motor → rotor
forces, with the battery whose loaded voltage caps the rotor speed.

Per physics step (``update`` before the rigid-body step, ``after_step`` after it):

1. at each ESC period (1 / rate_hz; steps where ⌊n·dt·rate⌋ changes) the FC side mixes the
   normalised wrench (nominal model) and latches new ESC outputs (PWM µs or DShot);
2. the motors relax toward their targets over this step (exact first-order update), limited by
   kv·V_loaded of the previous step (one-step lag breaks the current ↔ voltage loop);
3. the rotor forces use the new speeds and the *true* k, b (eqs. 2–5 in FRD, see ``mixer``);
4. the battery is discharged by the electrical power Σ b ω³ / η + avionics.

Not modelled: rotor reaction torque from rotor acceleration (I_r ω̇_i), blade flapping,
ground effect, ESC active braking beyond τ_down.
"""

from __future__ import annotations

import math

from sitl.actuators.battery import BatteryModel
from sitl.actuators.esc import EscOutput
from sitl.actuators.mixer import Mixer
from sitl.actuators.motor import MotorModel

__all__ = ["EscMotorChain"]


class EscMotorChain:
    """Actuator path of an ``esc_motor`` vehicle.

    Parameters
    ----------
    vehicle : mavlink_defs.vehicle.Vehicle (nominal; needs [motor], [esc], [battery])
    k_true, b_true : float, the plant's true thrust / torque coefficients
    dt : float [s], physics step

    Attributes (after ``update``)
    ----------
    thrust [N], tx, ty, tz [N·m] FRD, h_rotor [N·m·s] rotor momentum along FRD z;
    rotor_omega (4,) [rad/s]; motor_cmd (4,) mixer outputs 0..1; outputs (4,) ESC values;
    unallocated (4,) normalised; saturated (bool); battery (``BatteryModel``).
    """

    def __init__(self, vehicle, *, k_true: float, b_true: float, dt: float) -> None:
        m, e, bat = vehicle.motor, vehicle.esc, vehicle.battery
        self.mixer = Mixer(k=vehicle.k_thrust, b=vehicle.b_torque, arm=vehicle.arm_length,
                           omega_idle=m.omega_idle, omega_max=m.omega_max,
                           thrust_max=vehicle.limits.thrust_max, torque_max=vehicle.limits.torque_max)
        self.esc = EscOutput(protocol=e.protocol, pwm_min_us=e.pwm_min_us, pwm_max_us=e.pwm_max_us,
                             spin_min=e.spin_min, thrust_curve=e.thrust_curve)
        self.motor = MotorModel(omega_idle=m.omega_idle, omega_max=m.omega_max, tau_up=m.tau_up_s,
                                tau_down=m.tau_down_s, kv=m.kv_rad_per_volt, spin_min=e.spin_min,
                                thrust_curve=e.thrust_curve, dt=dt)
        self.battery = BatteryModel(cells=bat.cells, capacity_mah=bat.capacity_mah, v_full_cell=bat.v_full_cell,
                                    v_empty_cell=bat.v_empty_cell, internal_resistance=bat.internal_resistance,
                                    soc0=bat.soc0)
        self._rate_dt = e.rate_hz * dt
        self.failed: frozenset[int] = frozenset()     # rotors (1..4) that make no thrust
        self._esc_k = -1
        self.outputs = [self.esc.encode(0.0, False)] * 4
        self._k, self._b, self._l, self._ir = float(k_true), float(b_true), float(vehicle.arm_length), \
            float(vehicle.rotor_inertia)
        self._bel = float(b_true) / m.efficiency
        self._iav = bat.avionics_current
        self.thrust = self.tx = self.ty = self.tz = self.h_rotor = 0.0
        self.motor_cmd = (0.0, 0.0, 0.0, 0.0)
        self.unallocated = (0.0, 0.0, 0.0, 0.0)

    def set_hover(self, weight: float) -> None:
        """Start with the rotors at the speed that carries ``weight`` [N] (airborne armed start)."""
        w = math.sqrt(weight / (4.0 * self._k))
        self.motor.omega = [w, w, w, w]
        self.motor.target = [w, w, w, w]

    def update(self, c0: float, c1: float, c2: float, c3: float, armed: bool, n: int) -> None:
        """Normalised wrench (finite, clipped) at physics step ``n`` → rotor speeds and forces."""
        k = int(n * self._rate_dt + 1e-9)
        if k != self._esc_k:
            self._esc_k = k
            mixer = self.mixer
            esc = self.esc
            if armed:
                u = mixer.mix(c0, c1, c2, c3)
                self.unallocated = mixer.unallocated
            else:
                u = (0.0, 0.0, 0.0, 0.0)
                self.unallocated = (0.0, 0.0, 0.0, 0.0)
            self.motor_cmd = u
            o = [esc.encode(x, armed) for x in u]
            self.outputs = o
            d = esc.decode
            self.motor.set_targets(d(o[0]), d(o[1]), d(o[2]), d(o[3]))
        w1, w2, w3, w4 = self.motor.step(self.battery.voltage)
        f = self.failed
        if f:                                           # failed motors make no thrust (issue 6 event)
            if 1 in f:
                w1 = 0.0
            if 2 in f:
                w2 = 0.0
            if 3 in f:
                w3 = 0.0
            if 4 in f:
                w4 = 0.0
            om = self.motor.omega
            for i in f:
                om[i - 1] = 0.0
        s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
        kk = self._k
        kl = kk * self._l
        self.thrust = kk * (s1 + s2 + s3 + s4)          # eq. 2
        self.tx = kl * (s3 - s1)                        # eq. 3, FRD roll
        self.ty = kl * (s2 - s4)                        # eq. 4, FRD pitch = −τχ
        self.tz = self._b * (s1 + s3 - s2 - s4)         # eq. 5, FRD yaw = −τη
        self.h_rotor = self._ir * (-w1 + w2 - w3 + w4)  # 1, 3 counter-clockwise: −z FRD

    def fail_motor(self, index: int) -> None:
        """Rotor ``index`` (1..4) stops making thrust from now on (motor failure event)."""
        self.failed = self.failed | {int(index)}

    def after_step(self, dt: float) -> None:
        """Discharge the battery by this step's electrical power."""
        w1, w2, w3, w4 = self.motor.omega
        p = self._bel * (w1 * w1 * w1 + w2 * w2 * w2 + w3 * w3 * w3 + w4 * w4 * w4)
        bat = self.battery
        v = bat.voltage
        bat.step(p / (v if v > 1.0 else 1.0) + self._iav, dt)

    @property
    def rotor_omega(self) -> tuple[float, float, float, float]:
        return tuple(self.motor.omega)  # type: ignore[return-value]

    @property
    def saturated(self) -> bool:
        """Any rotor at a limit: the mixer could not allocate, or a speed was capped by the battery."""
        return bool(self.mixer.saturated and self._esc_k >= 0 and any(abs(x) > 1e-6 for x in self.unallocated)) \
            or self.motor.capped

    def pwm_us(self) -> tuple[int, int, int, int]:
        """SERVO_OUTPUT_RAW values [µs] (DShot mapped onto 1000–2000)."""
        f = self.esc.pwm_equivalent
        o = self.outputs
        return (f(o[0]), f(o[1]), f(o[2]), f(o[3]))
