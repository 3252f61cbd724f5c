"""The contract's ``truth`` block is computed from the SITL's true state, never from the estimate."""

from __future__ import annotations

import numpy as np
import pytest

from companion.flight_metrics import StepSeries, evaluate
from companion.truth import truth_from_records
from mavlink_defs.frames import ned_from_enu


def _flight(n: int = 250, seed: int = 7):
    """Steps at 50 Hz on the truth samples: truth = a slow curve, estimate = truth + 1 cm noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.02
    p_true = np.stack([0.05 * np.sin(t), 0.03 * np.cos(2 * t), 0.01 * t], axis=1)
    p_est = p_true + rng.normal(0.0, 0.01, size=p_true.shape)
    t_us = np.round(t * 1e6).astype(np.int64)
    rec = [(int(tu) * 1000, {"p_ned": list(ned_from_enu(p)), "v_ned": [0.0, 0.0, 0.0], "q": [1.0, 0.0, 0.0, 0.0],
                             "omega_frd": [0.0, 0.0, 0.0]}) for tu, p in zip(t_us, p_true)]
    z3, z4 = np.zeros((n, 3)), np.zeros((n, 4))
    s = StepSeries(t=t, t_us=t_us, phase=np.array(["fly"] * n), p_d=np.zeros((n, 3)), p_est=p_est,
                   euler_est=z3, euler_cmd=z3, euler_raw=z3, u=z4)
    return s, truth_from_records(rec), p_true, p_est


def test_truth_block_is_the_true_state_and_estimate_beside_it():
    s, truth, p_true, p_est = _flight()
    c = evaluate(s, truth, np.ones(len(s.t), bool)).contract
    assert c["metrics_source"] == "truth"
    for i, a in enumerate(("x", "y", "z")):
        assert c["truth"][a]["rmse"] == pytest.approx(np.sqrt(np.mean(p_true[:, i] ** 2)), rel=1e-9)
        assert c["estimate"][a]["rmse"] == pytest.approx(np.sqrt(np.mean(p_est[:, i] ** 2)), rel=1e-9)
        assert abs(c["truth"][a]["rmse"] - c["estimate"][a]["rmse"]) > 1e-4


def test_without_truth_the_estimate_is_the_source():
    s, _, _, p_est = _flight()
    c = evaluate(s, None, np.ones(len(s.t), bool)).contract
    assert c["metrics_source"] == "estimate" and c["truth"] is None
    assert c["estimate"]["x"]["rmse"] == pytest.approx(np.sqrt(np.mean(p_est[:, 0] ** 2)), rel=1e-9)
