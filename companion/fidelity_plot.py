"""Figures of ``companion fidelity`` (matplotlib Agg): spiral errors, step responses, thrust map."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from companion.fidelity_metrics import AXES, EULER, step_windows, wrap_pi

__all__ = ["figures"]

SIDES = (("peer", "PX4 SIH", "tab:red"), ("sitl", "our SITL", "tab:blue"))


def _spiral(plt, sides: dict, out: Path) -> Path:
    fig, axs = plt.subplots(2, 3, figsize=(13, 6), sharex=True)
    for key, label, color in SIDES:
        sp = sides[key]["spiral"]
        t = np.asarray(sp["t"]) - sp["t"][0]
        for src, ls in (("true", "-"), ("", ":")):
            p = np.asarray(sp["p_true" if src else "p"]) - np.asarray(sp["p_d"])
            e = wrap_pi(np.asarray(sp["euler_true" if src else "euler"]) - np.asarray(sp["euler_d"]))
            for i in range(3):
                axs[0, i].plot(t, p[:, i] * 100, ls, color=color, lw=0.9,
                               label=f"{label} {'truth' if src else 'estimate'}")
                axs[1, i].plot(t, e[:, i], ls, color=color, lw=0.9)
    for i in range(3):
        axs[0, i].set_title(f"{AXES[i]} error [cm]")
        axs[1, i].set_title(f"{EULER[i]} error [rad]")
        axs[1, i].set_xlabel("spiral time [s]")
    axs[0, 0].legend(fontsize=7)
    return _save(plt, fig, out / "fidelity_spiral_errors.png", "spiral tracking errors (ENU/FLU)")


def _steps(plt, sides: dict, out: Path) -> Path:
    fig, axs = plt.subplots(1, 3, figsize=(13, 4))
    for key, label, color in SIDES:
        pr, ev = sides[key]["probe"], sides[key]["events"]
        t = np.asarray(pr["t"])
        src = pr["euler_true"] if np.any(np.isfinite(pr["euler_true"])) else pr["euler"]
        eul = np.asarray(src, dtype=float).copy()
        eul[:, 2] = np.unwrap(eul[:, 2])
        for e, i, delta in step_windows(pr, ev):
            sel = (t >= e["t0"] - 0.2) & (t < e["t1"])
            y0 = np.mean(eul[(t >= e["t0"] - 0.05) & (t < e["t0"]), i])
            axs[i].plot(t[sel] - e["t0"], (eul[sel, i] - y0) / delta, color=color, label=label)
    for i in range(3):
        axs[i].axhline(1.0, color="k", lw=0.6, ls="--")
        axs[i].set_title(f"{EULER[i]} step (normalised by the step asked for)")
        axs[i].set_xlabel("time from setpoint [s]")
    axs[0].legend(fontsize=8)
    return _save(plt, fig, out / "fidelity_steps.png", "OFFBOARD attitude steps (truth where recorded)")


def _thrust(plt, metrics: dict, out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for key, label, color in SIDES:
        m = metrics[key]
        pts = np.array(m["thrust_points"], dtype=float).reshape(-1, 2)
        ax.plot(pts[:, 0], pts[:, 1], "o", color=color, label=f"{label}, hover {m['hover_thrust']:.3f}")
        if m["thrust_gain"] is not None:
            d = np.linspace(pts[:, 0].min(), pts[:, 0].max(), 2)
            ax.plot(d, m["thrust_gain"] * d, "-", color=color, lw=0.8)
    ax.set_xlabel("Δ thrust from hover [normalised]")
    ax.set_ylabel("vertical acceleration, up [m/s²]")
    ax.legend(fontsize=8)
    return _save(plt, fig, out / "fidelity_thrust_map.png", "thrust → acceleration")


def _save(plt, fig, path: Path, title: str) -> Path:
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def figures(sides: dict, metrics: dict, out: str | Path) -> list[Path]:
    """Write the three PNGs into ``out``; ``sides``/``metrics`` keyed ``peer`` and ``sitl``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return [_spiral(plt, sides, out), _steps(plt, sides, out), _thrust(plt, metrics, out)]
