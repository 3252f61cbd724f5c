"""The one-kernel physics tick (``vehicle.vehicle_tick``) shares its state with the objects."""

import numpy as np
import pytest

from mavlink_defs.scenario import load_scenario
from sitl.vehicle import SimVehicle


@pytest.mark.parametrize("name", ["paper", "delivery"])
def test_tick_state_is_the_objects_state(name):
    # GIVEN a vehicle WHEN it ticks THEN the plant, actuators and battery (views of the packed
    # buffers) report what the kernel computed, and the plant state is updated in place
    v = SimVehicle(load_scenario(name), rng=np.random.default_rng(3))
    x = v.plant.x
    x0 = x.copy()
    assert np.shares_memory(x, v._X)
    for _ in range(400):
        v.step([0.7] * v.n_rotors, True)
    assert v.plant.x is x and not np.array_equal(x, x0) and not v.plant.on_ground
    assert all(w > 0.0 for w in v.act.rotor_omega) and v.act.thrust > 0.0
    if name == "delivery":
        assert v.act.motor_cmd == (0.7,) * v.n_rotors
        assert v.battery_voltage < v.act.battery.v_oc and v.battery_current > 0.0
        np.testing.assert_array_equal(v.act.motor.omega, np.array(v.act.rotor_omega))


def test_held_tick_keeps_the_state_and_zeroes_the_specific_force_difference():
    v = SimVehicle(load_scenario("delivery"), rng=np.random.default_rng(3))
    for _ in range(30):
        v.step([0.7] * v.n_rotors, True)
    v.hold(True)
    x = v.plant.x.copy()
    v.step([0.7] * v.n_rotors, True)
    np.testing.assert_array_equal(v.plant.x, x)
    assert v._vflags[0] == 0.0
