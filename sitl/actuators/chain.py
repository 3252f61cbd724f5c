"""The ESC/motor actuator path: per-motor commands → ESC output (zero-order hold at the ESC
rate) → motor → rotor forces, with the battery whose loaded voltage caps the rotor speed.

Per physics step (``update`` before the rigid-body step, ``after_step`` after it):

1. at each ESC period (1 / rate_hz of the vehicle's ``[esc]``; steps where ⌊n·dt·rate⌋
   changes) the FC's latest motor commands u_i (``sitl.fc.allocation``) are latched as ESC
   outputs (PWM µs or DShot, per rotor's ESC table);
2. the motors relax toward their targets over this step (exact first-order update), limited by
   kv·V_loaded of the previous step (one-step lag breaks the current ↔ voltage loop);
3. the rotor forces use each rotor's *mean* ω² over the step (``motor``), its position and
   spin, and the *true* k, b (``mavlink_defs.geometry.speed_effectiveness``);
4. the battery is discharged by the electrical power Σ b ω³ / η + avionics.

Not modelled: rotor reaction torque from rotor acceleration (I_r ω̇_i), blade flapping,
ground effect, ESC active braking beyond τ_down.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from mavlink_defs import geometry
from mavlink_defs.jit import layout, njit, pack_arrays, seg
from sitl.actuators.battery import BatteryModel, battery_draw
from sitl.actuators.esc import EscOutput, esc_decode, esc_encode
from sitl.actuators.motor import MotorModel, motor_speed, motor_step
from sitl.actuators.outputs import WrenchOutputs

__all__ = ["EscMotorChain", "rotor_wrench", "electrical_power", "chain_update", "chain_after_step", "N_SLOTS"]

# Slots of the chain's packed buffers (``mavlink_defs.jit.pack_arrays``; ``EscMotorChain.owners``).
# State X: motor ω, target, step means of ω² and ω, capped flag; latched commands, ESC outputs,
# ESC period index, wrench (``outputs.WrenchOutputs``); battery state (``battery_draw``).
# Constants P: motor kv, lag-on-ω², exact-lag coefficients, speed curve; ESC params (n, 5); S; spins;
# alive; b/η; (ESC periods per physics step, I_r, avionics current); battery constants, OCV shape.
(S_W, S_TARGET, S_WSQ, S_WM, S_CAPPED, S_CMD, S_OUT, S_ESCK, S_WRENCH, S_BAT,
 S_KV, S_ONSQ, S_COEF, S_SPEED, S_ESC, S_S, S_SPIN, S_ALIVE, S_BEL, S_PRM, S_BC, S_SHAPE) = range(22)
N_SLOTS = 22


@njit
def rotor_wrench(S: np.ndarray, wsq: np.ndarray, wm: np.ndarray, spins: np.ndarray, alive: np.ndarray,
                 ir: float) -> tuple:
    """(T [N], tx, ty, tz [N·m] FRD, h_z [N·m·s]) from the rotors' step means (module doc, 3).

    ``S`` (n, 4) rows (tx, ty, tz, T) per unit ω² (true k, b; ``geometry.speed_effectiveness``ᵀ);
    ``wsq``, ``wm`` (n,) mean ω², ω; ``spins`` (n,) +1 counter-clockwise; ``alive`` (n,) 0 for a
    failed rotor (no thrust: its speeds are zeroed in place); ``ir`` rotor inertia [kg·m²].
    """
    T = tx = ty = tz = h = 0.0
    for i in range(wsq.shape[0]):
        if alive[i] == 0.0:
            wsq[i] = wm[i] = 0.0
        s2 = wsq[i]
        tx += S[i, 0] * s2
        ty += S[i, 1] * s2
        tz += S[i, 2] * s2
        T += S[i, 3] * s2
        h -= spins[i] * wm[i]                   # counter-clockwise spins about −z FRD
    return T, tx, ty, tz, ir * h


@njit
def electrical_power(bel: np.ndarray, w: np.ndarray) -> float:
    """Σ (b/η)_i ω_i³ [W]: the motors' electrical power at speeds ``w`` (n,) [rad/s]."""
    p = 0.0
    for i in range(w.shape[0]):
        x = w[i]
        p += bel[i] * x * x * x
    return p


@njit
def chain_update(u: tuple, armed: bool, n: int, X: np.ndarray, P: np.ndarray, L: np.ndarray) -> None:
    """Module doc steps 1–3 at physics step ``n``: latch ``u`` (n,) 0..1 at an ESC period, motors
    over the step at the battery's loaded voltage, rotor wrench (into the chain scalars)."""
    st, prm = seg(X, L, S_ESCK), seg(P, L, S_PRM)
    k = int(n * prm[0] + 1e-9)
    m = L[S_W, 1] - L[S_W, 0]
    tgt = seg(X, L, S_TARGET)
    if k != st[0]:
        st[0] = k
        cmd, out = seg(X, L, S_CMD), seg(X, L, S_OUT)
        esc, spd = seg(P, L, S_ESC).reshape((m, 5)), seg(P, L, S_SPEED).reshape((m, 4))
        for i in range(m):
            x = u[i] if armed else 0.0
            cmd[i] = x
            out[i] = esc_encode(x, armed, esc[i])
            tgt[i] = motor_speed(esc_decode(out[i], esc[i]), spd[i])
    chain_spin(X, P, L)


@njit
def chain_spin(X: np.ndarray, P: np.ndarray, L: np.ndarray) -> None:
    """Motors toward their targets over this step, then the rotor forces from the step means."""
    w, wsq, wm, st, alive = seg(X, L, S_W), seg(X, L, S_WSQ), seg(X, L, S_WM), seg(X, L, S_WRENCH), seg(P, L, S_ALIVE)
    m = w.shape[0]
    seg(X, L, S_CAPPED)[0] = motor_step(seg(X, L, S_BAT)[3], seg(X, L, S_TARGET), w, wsq, wm, seg(P, L, S_KV),
                                        seg(P, L, S_ONSQ), seg(P, L, S_COEF).reshape((m, 6)))
    for i in range(m):
        if alive[i] == 0.0:                     # failed motors make no thrust (issue 6 event)
            w[i] = 0.0
    st[0], st[1], st[2], st[3], st[4] = rotor_wrench(seg(P, L, S_S).reshape((m, 4)), wsq, wm, seg(P, L, S_SPIN),
                                                     alive, seg(P, L, S_PRM)[1])


@njit
def chain_after_step(dt: float, X: np.ndarray, P: np.ndarray, L: np.ndarray) -> None:
    """Module doc step 4: discharge the battery by this step's electrical power Σ b ω³/η + avionics."""
    bat = seg(X, L, S_BAT)
    v = bat[3]
    p = electrical_power(seg(P, L, S_BEL), seg(X, L, S_W))
    battery_draw(bat, p / (v if v > 1.0 else 1.0) + seg(P, L, S_PRM)[2], dt, seg(P, L, S_BC), seg(P, L, S_SHAPE))


class EscMotorChain(WrenchOutputs):
    """Actuator path of an ``esc_motor`` vehicle with n rotors.

    Parameters
    ----------
    vehicle : mavlink_defs.vehicle.Vehicle (nominal; needs [motor], [esc], [battery])
    rotors_true : sequence of ``Rotor``, the plant's true rotors (k, b × uncertainty)
    dt : float [s], physics step

    Attributes (after ``update``)
    ----------
    thrust [N], tx, ty, tz [N·m] FRD, h_rotor [N·m·s] rotor momentum along FRD z;
    rotor_omega (n,) [rad/s]; motor_cmd (n,) latched commands 0..1; outputs (n,) ESC values;
    saturated (bool); battery (``BatteryModel``); failed: set of failed rotors (1-based).
    """

    def __init__(self, vehicle, *, rotors_true: Sequence, dt: float) -> None:
        n = vehicle.rotor_count
        self.n = n
        bat = vehicle.battery
        escs = [vehicle.rotor_esc(i) for i in range(n)]
        motors = [vehicle.rotor_motor(i) for i in range(n)]
        self.esc = [EscOutput(protocol=e.protocol, pwm_min_us=e.pwm_min_us, pwm_max_us=e.pwm_max_us,
                              spin_min=e.spin_min, thrust_curve=e.thrust_curve) for e in escs]
        self.motor = MotorModel(motors, escs, dt=dt)
        self.battery = BatteryModel(cells=bat.cells, capacity_mah=bat.capacity_mah, v_full_cell=bat.v_full_cell,
                                    v_empty_cell=bat.v_empty_cell, internal_resistance=bat.internal_resistance,
                                    soc0=bat.soc0)
        self.failed: frozenset[int] = frozenset()     # rotors (1..n) that make no thrust
        self._S = np.ascontiguousarray(geometry.speed_effectiveness(rotors_true).T, dtype=float)
        self._spins = np.array([float(geometry.spin_sign(r.spin)) for r in rotors_true])
        self._alive = np.ones(n)
        self._bel = np.array([r.b / m.efficiency for r, m in zip(rotors_true, motors)])
        self._k = [r.k for r in rotors_true]
        self._prm = np.array([vehicle.esc.rate_hz * dt, float(vehicle.rotor_inertia), bat.avionics_current])
        self._esc_p = np.array([e.params for e in self.esc])
        self._cmd = np.zeros(n)
        self._out = np.array([float(e.encode(0.0, False)) for e in self.esc])
        self._esc_k = np.array([-1.0])                 # ESC period of the latched commands (−1: none)
        self._wrench = np.zeros(5)
        self.bind(*pack_arrays(self.owners_x()), *pack_arrays(self.owners_p()))

    def owners_x(self) -> list[tuple[object, str]]:
        """The state arrays in slot order (``S_W`` … ``S_BAT``), as (object, attribute)."""
        m = self.motor
        return [(m, "_w"), (m, "_target"), (m, "omega_sq_mean"), (m, "omega_mean"), (m, "flags"),
                (self, "_cmd"), (self, "_out"), (self, "_esc_k"), (self, "_wrench"), (self.battery, "state")]

    def owners_p(self) -> list[tuple[object, str]]:
        """The constant arrays in slot order (``S_KV`` … ``S_SHAPE``), as (object, attribute)."""
        m, b = self.motor, self.battery
        return [(m, "_kv"), (m, "_on_sq"), (m, "_coef"), (m, "speed_params"), (self, "_esc_p"), (self, "_S"),
                (self, "_spins"), (self, "_alive"), (self, "_bel"), (self, "_prm"), (b, "_c"), (b, "shape")]

    def bind(self, X: np.ndarray, rx: list, P: np.ndarray, rp: list) -> None:
        """Use buffers ``X``, ``P`` (``pack_arrays`` rows ``rx``, ``rp``) whose first rows are this
        chain's slots; rows a caller packed after them follow in the layout, X's then P's."""
        nx = len(self.owners_x())
        self.X, self.P, self.L = X, P, layout(rx, rp, nx, N_SLOTS - nx)


    @property
    def motor_cmd(self) -> tuple[float, ...]:
        """Latched commands (n,) 0..1."""
        return tuple(self._cmd.tolist())

    @property
    def outputs(self) -> list[int]:
        """Latched ESC outputs (n,): PWM [µs] or DShot values."""
        return [int(o) for o in self._out.tolist()]

    def set_hover(self, weight: float) -> None:
        """Start with the rotors at the speed that carries ``weight`` [N] (airborne armed start)."""
        w = math.sqrt(weight / sum(self._k))
        self.motor.omega = (w,) * self.n
        self.motor.target = (w,) * self.n

    def update(self, u: Sequence[float], armed: bool, n: int) -> None:
        """Motor commands (n,) 0..1 (finite, clipped) at physics step ``n`` → rotor speeds and forces."""
        chain_update(tuple(float(x) for x in u), bool(armed), int(n), self.X, self.P, self.L)

    def update_speed_targets(self, omega_cmd: Sequence[float]) -> None:
        """Test API: rotor speed commands (n,) [rad/s] straight to the motors (no ESC), one step."""
        self.motor.target = [float(w) for w in omega_cmd]
        chain_spin(self.X, self.P, self.L)

    def fail_motor(self, index: int) -> None:
        """Rotor ``index`` (1..n) stops making thrust from now on (motor failure event)."""
        if not 1 <= int(index) <= self.n:
            raise ValueError(f"motor_failure_index {index}: the vehicle has rotors 1..{self.n}")
        self.failed = self.failed | {int(index)}
        self._alive[int(index) - 1] = 0.0

    def after_step(self, dt: float) -> None:
        """Discharge the battery by this step's electrical power."""
        chain_after_step(float(dt), self.X, self.P, self.L)

    @property
    def rotor_omega(self) -> tuple[float, ...]:
        return tuple(self.motor.omega.tolist())

    @property
    def saturated(self) -> bool:
        """Any latched command at a bound while armed, or a speed capped by the battery."""
        if self.motor.capped:
            return True
        return self._esc_k[0] >= 0 and any(x <= 0.0 or x >= 1.0 for x in self.motor_cmd) and any(self.motor_cmd)

    def pwm_us(self) -> tuple[int, ...]:
        """SERVO_OUTPUT_RAW values [µs] (DShot mapped onto 1000–2000)."""
        return tuple(e.pwm_equivalent(o) for e, o in zip(self.esc, self.outputs))
