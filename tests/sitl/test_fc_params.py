"""Parameter table: loading, vehicle scaling, overrides, PARAM-protocol accessors, and a table-driven
check that every parameter changes the behaviour it claims to drive."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from mavlink_defs.config import ConfigError
from mavlink_defs.mav import mav
from mavlink_defs.px4_modes import MainMode
from mavlink_defs.vehicle import load_vehicle
from sitl.fc import FlightController
from sitl.fc.params import ParamTable, load_param_defs, rate_gain_scale, vehicle_defaults
from sitl.fc.testing import Harness, RigidBodyDouble

DELIVERY = load_vehicle("delivery")
PAPER = load_vehicle("paper")
DEFS = load_param_defs()
NAN = math.nan


# ---------------------------------------------------------------------------- table
def test_required_parameters_present_with_declared_defaults():
    for name, default in [("COM_OF_LOSS_T", 1.0), ("COM_OBL_RC_ACT", 4), ("COM_DISARM_LAND", 2.0),
                          ("MIS_TAKEOFF_ALT", 2.5), ("MPC_XY_P", 0.95), ("MC_ROLL_P", 4.0),
                          ("MPC_TILTMAX_AIR", 45.0), ("BAT_CRIT_THR", 0.07)]:
        assert DEFS[name].default == default
    for name in ("COM_DISARM_PRFLT", "MPC_THR_HOVER", "MPC_Z_P", "MPC_XY_VEL_P_ACC", "MPC_XY_VEL_I_ACC",
                 "MPC_XY_VEL_D_ACC", "MPC_Z_VEL_P_ACC", "MPC_Z_VEL_I_ACC", "MPC_Z_VEL_D_ACC", "MPC_LAND_SPEED",
                 "MPC_TKO_SPEED", "MPC_XY_VEL_MAX", "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN", "MC_PITCH_P",
                 "MC_YAW_P", "MC_ROLLRATE_K", "MC_PITCHRATE_D", "MC_YAWRATE_I", "MC_ROLLRATE_MAX",
                 "BAT_LOW_THR"):
        assert name in DEFS
    for d in DEFS.values():
        assert d.description and d.drives and d.unit


def test_delivery_defaults_are_the_file_and_hover_is_mg_over_thrust_max():
    vals = vehicle_defaults(DELIVERY)
    assert vals == {n: d.default for n, d in DEFS.items()}
    assert vals["MPC_THR_HOVER"] == pytest.approx(2.0 * 9.80665 / 38.24, rel=1e-5)
    assert rate_gain_scale(DELIVERY) == pytest.approx((1.0, 1.0, 1.0))


def test_paper_vehicle_rate_gains_scaled_by_inertia_over_torque_max():
    vals = vehicle_defaults(PAPER)
    s = ((0.75 / 200) / (0.022 / 1.912), (1.5 / 200) / (0.040 / 0.228))
    assert vals["MC_ROLLRATE_P"] == pytest.approx(0.15 * s[0], rel=1e-5)
    assert vals["MC_YAWRATE_P"] == pytest.approx(1.0 * s[1], rel=1e-5)
    assert vals["MPC_THR_HOVER"] == pytest.approx(2.0 * 9.80665 / 200.0, rel=1e-5)
    assert vals["MC_ROLL_P"] == 4.0           # attitude gains are [1/s]: vehicle independent (PX4 default)


def test_overrides_validated_by_name_and_range():
    t = ParamTable.for_vehicle(DELIVERY, {"COM_OF_LOSS_T": 0.5, "COM_OBL_RC_ACT": 5})
    assert t.get("COM_OF_LOSS_T") == 0.5 and t.get("COM_OBL_RC_ACT") == 5
    for bad, key in [({"COM_OF_LOS_T": 1.0}, "COM_OF_LOS_T"), ({"COM_OBL_RC_ACT": 9}, "COM_OBL_RC_ACT"),
                     ({"COM_OBL_RC_ACT": 1.5}, "COM_OBL_RC_ACT"), ({"MC_ROLL_P": NAN}, "MC_ROLL_P"),
                     ({"MC_ROLL_P": "6"}, "MC_ROLL_P")]:
        with pytest.raises(ConfigError) as e:
            FlightController(DELIVERY, bad)
        assert e.value.key == key


def test_param_protocol_accessors():
    t = ParamTable.for_vehicle(DELIVERY)
    names = t.names()
    assert len(names) == len(set(names)) == len(DEFS)
    assert [t.index(n) for n in names] == list(range(len(names)))
    assert t.type_of("COM_OBL_RC_ACT") == mav.MAV_PARAM_TYPE_INT32
    assert t.type_of("MPC_XY_P") == mav.MAV_PARAM_TYPE_REAL32
    assert t.set("MPC_XY_P", 1.2) and t.get("MPC_XY_P") == 1.2
    for name, value in [("MPC_XY_P", 99.0), ("NOPE", 1.0), ("COM_OBL_RC_ACT", 2.5), ("MPC_XY_P", NAN)]:
        before = t.as_dict()
        assert t.set(name, value) is False
        assert t.as_dict() == before


def test_param_set_reaches_the_running_loops():
    fc = FlightController(DELIVERY)
    assert fc.params.set("COM_OF_LOSS_T", 0.3)
    assert fc._wd.loss_timeout == 0.3
    assert fc.params.set("MC_ROLLRATE_K", 2.0)
    assert fc._rate._kp[0] == pytest.approx(0.3)


# ---------------------------------------------------------------------------- every parameter matters
DT = 0.002   # 500 Hz keeps the table fast; the FC runs at any step ≥ 250 Hz


def _harness(overrides, **body):
    fc = FlightController(DELIVERY, overrides, initially_armed=body.pop("armed", False))
    h = Harness(fc, RigidBodyDouble(DELIVERY, tau=0.03, **body), dt=DT)
    h.stream_period = 10
    h.step(5)
    return h


def _record(h, T, every=10):
    rows = []
    for _ in range(int(round(T / DT / every))):
        h.step(every)
        rows.append([*h.body.p, *h.body.q, *h.last_u, h.fc.main_mode, h.fc.sub_mode, float(h.fc.armed),
                     h.fc.landed_state])
    return rows


def _takeoff(h):
    h.command(400, 1)
    h.command(22, 0, 0, 0, 0, 0, 0, NAN)


def sc_fly(ov):
    """Takeoff, then a 3 m / 2 m / 0.6 rad hold-point step."""
    h = _harness(ov)
    _takeoff(h)
    rows = _record(h, 4.0)
    h.fc._nav.hold((3.0, 2.0, -2.5), 0.6)
    rows += _record(h, 4.0)
    return rows


def sc_land(ov):
    h = _harness(ov)
    _takeoff(h)
    h.run(5.0)
    h.command(21)
    return _record(h, 9.0)


def sc_ground(ov):
    """Airborne-armed FC on a pad that reports contact while drifting (0.3, 0, 0.2) m/s; offboard thrust 0.2."""
    fc = FlightController(DELIVERY, ov, initially_armed=True)

    @dataclass
    class Est:
        p_ned: tuple = (0.0, 0.0, 0.0)
        v_ned: tuple = (0.3, 0.0, 0.2)
        q: tuple = (1.0, 0.0, 0.0, 0.0)
        omega_frd: tuple = (0.0, 0.0, 0.0)
        on_ground: bool = True
    e, rows, t = Est(), [], 0.0
    for k in range(2500):
        t = (k + 1) * DT
        if k % 10 == 0:
            fc.on_attitude_setpoint(t, 0b111, (1, 0, 0, 0), (0, 0, 0), 0.2)
        if k == 20:
            fc.handle_command(176, (1, MainMode.OFFBOARD, 0, 0, 0, 0, 0), t)
        fc.update(t, DT, e)
        rows.append([fc.landed_state, float(fc.armed)])
    return rows


def sc_offboard_loss(ov):
    h = _harness(ov)
    _takeoff(h)
    h.run(5.0)
    thr = h.fc.params.get("MPC_THR_HOVER")
    h.stream = lambda t: h.fc.on_attitude_setpoint(t, 0b111, (1, 0, 0, 0), (0, 0, 0), thr)
    h.run(0.2)
    h.command(176, 1, MainMode.OFFBOARD, 0)
    h.run(0.5)
    h.stream = None
    return _record(h, 3.0)


def sc_rtl(ov):
    h = _harness(ov)
    _takeoff(h)
    h.run(4.0)
    h.command(20)
    return _record(h, 6.0)


def sc_prflt(ov):
    h = _harness(ov)
    h.command(400, 1)
    return _record(h, 12.0, every=50)


def sc_battery(remaining):
    def run(ov):
        h = _harness(ov)
        _takeoff(h)
        h.run(4.0)
        h.fc.set_battery(3.6, remaining)
        rows = _record(h, 1.0)
        n = len(h.fc.drain_statustext())
        return [r + [n] for r in rows]
    return run


def sc_airmode(ov):
    """Armed on the pad, actuator setpoints at 5 % thrust with a full roll demand: allocation saturates low."""
    h = _harness(ov, armed=True)
    rows = []
    for k in range(20):
        t = (k + 1) * DT
        h.fc.on_actuator_setpoint(t, (1.0, 0.0, 0.0, 0.05))
        h.fc.handle_command(176, (1, MainMode.OFFBOARD, 0, 0, 0, 0, 0), t) if k == 0 else None
        h.fc.update(t, DT, h.body.estimate())
        rows.append(list(h.fc.motor_cmd))
    return rows


# (parameter, changed value, scenario, context overrides applied to both runs)
CASES = [
    ("COM_OF_LOSS_T", 0.4, sc_offboard_loss, {}),
    ("COM_OBL_RC_ACT", 5, sc_offboard_loss, {}),
    ("COM_DISARM_LAND", 0.5, sc_ground, {}),
    ("COM_DISARM_PRFLT", 4.0, sc_prflt, {}),
    ("COM_LOW_BAT_ACT", 0, sc_battery(0.06), {}),
    ("BAT_LOW_THR", 0.12, sc_battery(0.13), {}),
    ("BAT_CRIT_THR", 0.12, sc_battery(0.10), {}),
    ("BAT_EMERGEN_THR", 0.07, sc_battery(0.06), {"COM_LOW_BAT_ACT": 3}),
    ("MIS_TAKEOFF_ALT", 4.0, sc_fly, {}),
    ("NAV_MC_ALT_RAD", 0.1, sc_fly, {}),
    ("RTL_RETURN_ALT", 5.0, sc_rtl, {}),
    ("MPC_LAND_SPEED", 0.4, sc_land, {}),
    ("MPC_TKO_SPEED", 1.0, sc_fly, {}),
    ("MPC_XY_CRUISE", 1.0, sc_fly, {}),
    ("MPC_THR_HOVER", 0.45, sc_fly, {}),
    ("MPC_THR_MIN", 0.0, sc_ground, {}),
    ("MPC_THR_MAX", 0.7, sc_fly, {}),
    ("MPC_THR_XY_MARG", 0.0, sc_fly, {"MPC_THR_MAX": 0.55}),
    ("MPC_XY_P", 0.5, sc_fly, {}),
    ("MPC_Z_P", 0.5, sc_fly, {}),
    ("MPC_XY_VEL_P_ACC", 3.0, sc_fly, {}),
    ("MPC_XY_VEL_I_ACC", 2.0, sc_fly, {}),
    ("MPC_XY_VEL_D_ACC", 0.5, sc_fly, {}),
    ("MPC_Z_VEL_P_ACC", 6.0, sc_fly, {}),
    ("MPC_Z_VEL_I_ACC", 0.5, sc_fly, {}),
    ("MPC_Z_VEL_D_ACC", 0.5, sc_fly, {}),
    ("MPC_TILTMAX_AIR", 20.0, sc_fly, {}),
    ("MPC_XY_VEL_MAX", 1.0, sc_fly, {}),
    ("MPC_Z_VEL_MAX_UP", 0.8, sc_fly, {}),
    ("MPC_Z_VEL_MAX_DN", 0.5, sc_land, {}),
    ("MC_ROLL_P", 3.0, sc_fly, {}),
    ("MC_PITCH_P", 3.0, sc_fly, {}),
    ("MC_YAW_P", 1.0, sc_fly, {}),
    ("MC_YAW_WEIGHT", 1.0, sc_fly, {}),
    ("MC_ROLLRATE_MAX", 10.0, sc_fly, {}),
    ("MC_PITCHRATE_MAX", 10.0, sc_fly, {}),
    ("MC_YAWRATE_MAX", 5.0, sc_fly, {}),
    ("MC_ROLLRATE_P", 0.3, sc_fly, {}),
    ("MC_ROLLRATE_I", 1.0, sc_fly, {}),
    ("MC_ROLLRATE_D", 0.01, sc_fly, {}),
    ("MC_ROLLRATE_FF", 0.1, sc_fly, {}),
    ("MC_ROLLRATE_K", 2.0, sc_fly, {}),
    ("MC_RR_INT_LIM", 0.0, sc_fly, {}),
    ("MC_PITCHRATE_P", 0.3, sc_fly, {}),
    ("MC_PITCHRATE_I", 1.0, sc_fly, {}),
    ("MC_PITCHRATE_D", 0.01, sc_fly, {}),
    ("MC_PITCHRATE_FF", 0.1, sc_fly, {}),
    ("MC_PITCHRATE_K", 2.0, sc_fly, {}),
    ("MC_PR_INT_LIM", 0.0, sc_fly, {}),
    ("MC_YAWRATE_P", 0.5, sc_fly, {}),
    ("MC_YAWRATE_I", 0.1, sc_fly, {}),
    ("MC_YAWRATE_D", 0.01, sc_fly, {}),
    ("MC_YAWRATE_FF", 0.1, sc_fly, {}),
    ("MC_YAWRATE_K", 2.0, sc_fly, {}),
    ("MC_YR_INT_LIM", 0.0, sc_fly, {}),
    ("IMU_DGYRO_CUTOFF", 0.0, sc_fly, {}),
    ("IMU_GYRO_CUTOFF", 0.0, sc_fly, {}),
    ("MC_YAW_TQ_CUTOFF", 0.0, sc_fly, {}),
    ("MC_AIRMODE", 1, sc_airmode, {}),
    ("LNDMC_TRIG_TIME", 3.0, sc_ground, {}),
    ("LNDMC_Z_VEL_MAX", 0.1, sc_ground, {}),
    ("LNDMC_XY_VEL_MAX", 0.2, sc_ground, {}),
    ("LNDMC_LOW_T_THR", 0.1, sc_ground, {}),
]

_baselines: dict = {}


def test_every_parameter_has_a_case():
    assert sorted(c[0] for c in CASES) == sorted(DEFS)


@pytest.mark.parametrize("name,value,scenario,context", CASES, ids=[c[0] for c in CASES])
def test_parameter_changes_behaviour(name, value, scenario, context):
    # GIVEN a scenario that exercises what the parameter drives
    assert DEFS[name].default != value and DEFS[name].min <= value <= DEFS[name].max
    key = (scenario.__name__, scenario.__qualname__, id(scenario), tuple(sorted(context.items())))
    if key not in _baselines:
        _baselines[key] = np.array(scenario(dict(context)), dtype=object)
    base = _baselines[key]
    # WHEN only that parameter changes
    changed = np.array(scenario({**context, name: value}), dtype=object)
    # THEN the recorded behaviour differs (1e-6: well above float noise, far below any real effect)
    same_shape = base.shape == changed.shape
    differs = (not same_shape) or np.max(np.abs(base.astype(float) - changed.astype(float))) > 1e-6
    assert differs, f"{name} = {value} changed nothing in {scenario.__name__}"
