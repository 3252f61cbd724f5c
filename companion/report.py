"""``companion report``: the DESIGN §8 metrics of a recorded flight, and figures like the paper's.

Figures (PNG, matplotlib's Agg backend): Fig. 2-like disturbance against the HGDO estimate
(SITL truth vs d̂, in N and N·m), Fig. 3 control signals, Fig. 4 attitude tracking, Fig. 5
position tracking, Fig. 6 the 3D path. All in ENU/FLU, SI.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from companion.errors import CompanionError

__all__ = ["load_samples", "report"]


def load_samples(path: str | Path) -> dict[str, np.ndarray]:
    """The per-step samples of a recording (``/companion/sample``) as arrays.

    Keys: t (flight time [s]), t_us (FC time of the state answered [µs], the log time), p, p_d,
    euler, euler_d (raw eq. 50 command), euler_cmd (the command the attitude loop tracked; the raw
    one in recordings made before it was recorded), u, phase.
    """
    from mavlink_defs.recording.reader import iter_json
    rows = [(t_ns, d) for t_ns, _, d in iter_json(path, "/companion/sample")]
    if not rows:
        raise CompanionError(f"{path}: no /companion/sample messages (not a companion flight recording)")
    out = {k: np.array([r[k] for _, r in rows], dtype=float) for k in ("t", "p", "p_d", "euler", "euler_d", "u")}
    out["euler_cmd"] = np.array([r.get("euler_cmd", r["euler_d"]) for _, r in rows], dtype=float)
    out["t_us"] = np.array([round(t_ns / 1000) for t_ns, _ in rows], dtype=np.int64)
    out["phase"] = np.array([r["phase"] for _, r in rows])
    return out


def _window(path, s):
    from mavlink_defs.recording.reader import read_metadata
    from mavlink_defs.scenario import load_scenario
    fl = read_metadata(path).get("flight", {})
    try:
        sc_path = fl.get("scenario_path", "")
        sc = load_scenario(sc_path if sc_path and Path(sc_path).exists() else fl.get("scenario", "paper"))
        w = sc.run.steady_window_s
    except Exception:
        w = (s["t"][0], s["t"][-1])
    return fl, w


def report(path: str | Path, out_dir: str | Path | None = None,
           window: tuple[float, float] | None = None) -> tuple[object, dict, list[Path]]:
    """(``flight_metrics.Summary``, JSON dict, figure paths) of a recording.

    Metrics from the recording's truth channel (``/sitl/truth``, present when the bundled SITL
    flew) with the FC estimate's beside it, as ``companion fly`` reports them; a recording of a
    foreign autopilot has no truth and reports the estimate (``metrics_source`` "estimate").
    ``window`` [s] (flight time; from the spiral start on missions) replaces the scenario's steady
    window, and one the flight does not cover raises ``WindowNotCovered`` (a one-line ValueError).
    """
    from companion.flight_metrics import StepSeries, summarize
    from companion.truth import read_truth
    s = load_samples(path)
    fl, sc_window = _window(path, s)
    series = StepSeries(t=s["t"], t_us=s["t_us"], phase=s["phase"], p_d=s["p_d"], p_est=s["p"],
                        euler_est=s["euler"], euler_cmd=s["euler_cmd"], euler_raw=s["euler_d"], u=s["u"])
    truth = read_truth(path)
    sm = summarize(series, truth, sc_window if window is None else window, require_window=window is not None)
    if sm.contract["metrics_source"] == "truth":      # for the figures: the true state at each step
        s["p_true"], s["euler_true"] = truth.at(s["t_us"])
    js = {"file": str(path), "scenario": fl.get("scenario"), "controller": fl.get("controller"),
          "mode": fl.get("mode"), "metrics": sm.table.to_json(), **sm.contract, "steady": sm.steady,
          "steady_window_s": sm.extra["steady_window_s"], "phase_metrics": sm.extra["phase_metrics"]}
    for k in ("steady_window_note", "metrics_notes"):
        if sm.extra.get(k):
            js[k] = sm.extra[k]
    figs: list[Path] = []
    if out_dir is not None:
        figs = _figures(path, s, Path(out_dir), f"{fl.get('scenario', '')} / {fl.get('controller', '')}")
    return sm, js, figs


def _truth_and_estimates(path):
    from mavlink_defs.frames import enu_from_ned, flu_from_frd
    from mavlink_defs.recording.reader import iter_json
    tt, fa, tb = [], [], []
    for t_ns, _, d in iter_json(path, "/sitl/truth"):
        tt.append(t_ns * 1e-9)
        fa.append(enu_from_ned(d["force_dist_ned"]))
        tb.append(flu_from_frd(d["torque_dist_frd"]))
    te, d1, d2 = [], [], []
    for t_ns, _, d in iter_json(path, "/companion/internals"):
        te.append(t_ns * 1e-9)
        d1.append(d.get("d_hat1", [0, 0, 0]))
        d2.append(d.get("d_hat2", [0, 0, 0]))
    return (np.array(tt), np.array(fa), np.array(tb)), (np.array(te), np.array(d1), np.array(d2))


def _figures(path, s, out: Path, title: str) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    files = []
    t = s["t"]
    ax_names = ("x", "y", "z")
    eu_names = ("roll ρ", "pitch χ", "yaw η")

    def save(fig, name):
        f = out / name
        fig.suptitle(f"{title} — {fig._suptitle_text}" if hasattr(fig, "_suptitle_text") else title)
        fig.tight_layout()
        fig.savefig(f, dpi=110)
        plt.close(fig)
        files.append(f)

    # Fig. 2: disturbance vs HGDO estimate (needs the SITL's truth in the same file)
    (tt, fa, tb), (te, d1, d2) = _truth_and_estimates(path)
    if len(tt) and len(te):
        import json

        from mavlink_defs.recording.reader import read_metadata
        meta = read_metadata(path)
        veh = json.loads(meta.get("vehicle", {}).get("json", "{}") or "{}")
        m0 = float(veh.get("mass", 1.0))
        J0 = np.array(veh.get("inertia", [1.0, 1.0, 1.0]))
        fig, axs = plt.subplots(2, 3, figsize=(13, 6), sharex=True)
        for i in range(3):
            axs[0, i].plot(tt, fa[:, i], label="true δa [N]")
            axs[0, i].plot(te, d1[:, i] * m0, label="HGDO m0·d̂1 [N]", alpha=0.8)
            axs[0, i].set_title(f"force {ax_names[i]}")
            axs[1, i].plot(tt, tb[:, i], label="true δb [N·m]")
            axs[1, i].plot(te, d2[:, i] * J0[i], label="HGDO J0·d̂2 [N·m]", alpha=0.8)
            axs[1, i].set_title(f"torque {eu_names[i]}")
        axs[0, 0].legend(fontsize=8)
        axs[1, 0].legend(fontsize=8)
        axs[1, 1].set_xlabel("FC time [s]")
        save(fig, "fig2_disturbance_estimate.png")

    fig, axs = plt.subplots(4, 1, figsize=(10, 8), sharex=True)
    for i, lab in enumerate(("thrust u1 [N]", "τρ [N·m]", "τχ [N·m]", "τη [N·m]")):
        axs[i].plot(t, s["u"][:, i])
        axs[i].set_ylabel(lab)
    axs[-1].set_xlabel("t [s]")
    save(fig, "fig3_control_signals.png")

    fig, axs = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for i in range(3):
        if "euler_true" in s:
            axs[i].plot(t, s["euler_true"][:, i], label="true")
        axs[i].plot(t, s["euler"][:, i], lw=0.7, alpha=0.7, label="FC estimate")
        axs[i].plot(t, s["euler_cmd"][:, i], "--", label="tracked command")
        axs[i].plot(t, s["euler_d"][:, i], ":", label="raw eq. 50 command")
        axs[i].set_ylabel(f"{eu_names[i]} [rad]")
    axs[0].legend()
    axs[-1].set_xlabel("t [s]")
    save(fig, "fig4_attitude_tracking.png")

    fig, axs = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for i in range(3):
        if "p_true" in s:
            axs[i].plot(t, s["p_true"][:, i], label="true")
        axs[i].plot(t, s["p"][:, i], lw=0.7, alpha=0.7, label="FC estimate")
        axs[i].plot(t, s["p_d"][:, i], "--", label="desired")
        axs[i].set_ylabel(f"{ax_names[i]} [m]")
    axs[0].legend()
    axs[-1].set_xlabel("t [s]")
    save(fig, "fig5_position_tracking.png")

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*s.get("p_true", s["p"]).T, label="true" if "p_true" in s else "FC estimate")
    ax.plot(*s["p_d"].T, "--", label="desired")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend()
    save(fig, "fig6_path_3d.png")
    return files
