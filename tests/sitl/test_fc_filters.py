"""PX4 gyro filtering for the rate loop: LowPassFilter2p, AlphaFilter, VehicleAngularVelocity."""

from __future__ import annotations

import math

import pytest

from sitl.fc.filters import AlphaFilter, AngularVelocityFilter, LowPassFilter2p


def _gain(f: LowPassFilter2p, fs: float, freq: float) -> float:
    """Steady-state amplitude of the filter's response to a unit sine at ``freq``."""
    n = int(fs * 4)
    ys = [f.apply(math.sin(2 * math.pi * freq * k / fs)) for k in range(n)]
    return max(abs(y) for y in ys[n // 2:])


def test_lpf2p_is_px4s_butterworth():
    # GIVEN PX4's default IMU_GYRO_CUTOFF 40 Hz at SIH's 250 Hz gyro rate
    fs, fc = 250.0, 40.0
    # WHEN a constant, the cutoff and a far sine go through it
    f = LowPassFilter2p(fs, fc)
    dc = [f.apply(1.0) for _ in range(500)][-1]
    # THEN DC passes, the cutoff is at -3 dB (Butterworth), 100 Hz is well attenuated
    assert dc == pytest.approx(1.0, abs=1e-9)
    assert _gain(LowPassFilter2p(fs, fc), fs, fc) == pytest.approx(1 / math.sqrt(2), abs=0.01)
    assert _gain(LowPassFilter2p(fs, fc), fs, 100.0) < 0.2
    # and the coefficients are PX4's (LowPassFilter2p::set_cutoff_frequency)
    ohm = math.tan(math.pi * fc / fs)
    c = 1 + 2 * math.cos(math.pi / 4) * ohm + ohm * ohm
    assert f._b0 == pytest.approx(ohm * ohm / c) and f._a1 == pytest.approx(2 * (ohm * ohm - 1) / c)


def test_lpf2p_disabled_outside_its_range_and_reset_to_steady_state():
    # GIVEN a cutoff of 0 or at/above Nyquist (PX4 disables the filter)
    for fc in (0.0, 125.0, 300.0):
        f = LowPassFilter2p(250.0, fc)
        # THEN the output is the input
        assert not f.enabled and f.apply(3.5) == 3.5
    # GIVEN an enabled filter reset to a value WHEN that value keeps coming THEN the output stays at it
    f = LowPassFilter2p(250.0, 40.0)
    f.reset(2.0)
    assert f.apply(2.0) == pytest.approx(2.0)


def test_alpha_filter_time_constant():
    # GIVEN a 20 Hz first-order filter (IMU_DGYRO_CUTOFF default) sampled at 1 kHz
    f = AlphaFilter(20.0)
    tau = 1 / (2 * math.pi * 20.0)
    # WHEN a unit step is applied for one time constant
    n = round(tau / 0.001)
    for _ in range(n):
        y = f.update(1.0, 0.001)
    # THEN it has reached PX4's discrete 1 − (1 − α)^n, α = dt/(dt + τ), ≈ 1 − 1/e
    alpha = 0.001 / (0.001 + tau)
    assert y == pytest.approx(1 - (1 - alpha) ** n, rel=1e-9)
    assert y == pytest.approx(1 - math.exp(-1), abs=0.03)
    # and cutoff 0 passes through
    assert AlphaFilter(0.0).update(4.0, 0.001) == 4.0


def test_d_term_input_is_the_derivative_of_the_unfiltered_gyro():
    # GIVEN PX4's VehicleAngularVelocity with the rate low-pass far lower than the D-term one
    dt = 0.004
    avf = AngularVelocityFilter(1 / dt, 5.0, 0.0)      # D term unfiltered (IMU_DGYRO_CUTOFF 0)
    avf.update((0.0, 0.0, 0.0), dt)
    # WHEN the gyro ramps at 10 rad/s² on roll
    for k in range(1, 20):
        rate, acc = avf.update((10.0 * k * dt, 0.0, 0.0), dt)
    # THEN the D-term input is the raw derivative (10 rad/s²), not that of the lagging filtered rate
    assert acc[0] == pytest.approx(10.0)
    assert rate[0] < 10.0 * 19 * dt * 0.9          # the rate itself is low-passed (lags the ramp)
    assert acc[1] == 0.0 and acc[2] == 0.0
