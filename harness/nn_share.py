"""How much the adaptive RBF term contributes: ``python -m harness.nn_share`` (issue 15 item 3).

The NN term of eq. 34 is −𝔤 β̂ ‖χ‖² s, beside the robust −(k + ½) s; with β̂̇ = −μ β̂ + 𝔤 ‖s‖² ‖χ‖²
(eq. 35) β̂ tracks 𝔤 ‖s‖² ‖χ‖²/μ, so the NN's share of the sliding gain, 𝔤 β̂ ‖χ‖²/(k + ½), scales as
(𝔤²/μ) ‖χ‖⁴ ‖s‖²/(k + ½) — with the paper's 𝔤 = 0.2, μ = 0.7, ‖χ‖² ≤ n/(2π ℓ²) = 0.40 and
centimetre-level s it is of order 1e-5. This flies one in-process flight and prints the measured
share per channel (translational 1, rotational 2) from the controller's internals.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

__all__ = ["nn_share", "main"]


def nn_share(scenario: str, gains: str, mode: str = "actuator", duration: float | None = 10.0) -> dict:
    """Max and median of 𝔤 β̂ ‖χ‖²/(k + ½) per channel over one flight, with max β̂ and ‖χ‖²."""
    from companion.config import load_gains
    from harness.engine import fly_in_process
    g = load_gains(gains).for_controller("hgdo-nn-afsmc")
    r = fly_in_process(scenario, "hgdo-nn-afsmc", mode, duration=duration, gains=gains)
    out = {}
    for ch, k, gg in (("1", g.k1, g.g1), ("2", g.k2, g.g2)):
        b = np.array([s.internals["beta_hat" + ch] for s in r.samples])
        c = np.array([s.internals["chi_sq" + ch] for s in r.samples])
        share = gg * b * c / (k + 0.5)
        out[ch] = {"beta_hat_max": float(b.max()), "chi_sq_max": float(c.max()),
                   "share_max": float(share.max()), "share_median": float(np.median(share))}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harness.nn_share", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--gains", default=None, help="gains file (default: the scenario's name)")
    ap.add_argument("--mode", choices=("actuator", "attitude"), default="actuator")
    ap.add_argument("--duration", type=float, default=10.0)
    a = ap.parse_args(argv)
    res = nn_share(a.scenario, a.gains or a.scenario, a.mode, a.duration)
    for ch, v in res.items():
        print(f"{a.scenario} ({a.gains or a.scenario}, {a.mode}) channel {ch}: max β̂ {v['beta_hat_max']:.3g}, "
              f"max ‖χ‖² {v['chi_sq_max']:.3g}; NN share of the sliding gain: max {v['share_max']:.3g}, "
              f"median {v['share_median']:.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
