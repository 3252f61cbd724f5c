"""The tuner's effort / chattering penalty (harness.flights._effort): one weight for every controller."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from companion.types import AttitudeCommand
from harness.flights import ATT_STEP_REF_RAD, _effort


def _run(angles):
    """A fake flight whose spiral-phase attitude setpoints are roll rotations by ``angles`` [rad]."""
    smp = [SimpleNamespace(phase="spiral", command=AttitudeCommand(
        q_d=np.array([np.cos(a / 2), np.sin(a / 2), 0.0, 0.0]), thrust=10.0)) for a in angles]
    return SimpleNamespace(samples=smp)


def test_attitude_mode_charges_a_chattering_setpoint_and_not_a_smooth_one():
    # GIVEN a setpoint alternating ±0.01 rad every step, and one ramping 1e-4 rad per step
    chatter = _run([0.01 * (-1) ** k for k in range(100)])
    smooth = _run([1e-4 * k for k in range(100)])
    # THEN each costs (its step / ATT_STEP_REF_RAD)² per step
    assert abs(_effort(chatter, None, "attitude") - (0.02 / ATT_STEP_REF_RAD) ** 2) < 1e-6
    assert abs(_effort(smooth, None, "attitude") - (1e-4 / ATT_STEP_REF_RAD) ** 2) < 1e-9


def test_attitude_mode_treats_q_and_minus_q_as_the_same_setpoint():
    run = _run([0.2] * 10)
    for k in range(0, 10, 2):
        run.samples[k].command.q_d[:] *= -1.0
    assert _effort(run, None, "attitude") < 1e-12
