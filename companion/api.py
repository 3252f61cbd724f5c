"""The Python API: ``from companion import fly`` — one flight, its metrics and its time series.

``fly`` runs the same flight as ``companion fly`` (``engine="udp"``: the bundled SITL as a
process, over loopback UDP) or as ``harness.engine.fly_in_process`` (``engine="inprocess"``: the
same SITL runner and flight loop in this process, no sockets). That in-process engine is the one
place ``companion`` reaches ``harness``, and only lazily, from here (tests/contract/test_boundaries.py).
docs/API.md has a worked example; examples/plot_result.py plots a result.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mavlink_defs.timebase import s_from_ns, s_from_us
from mavlink_defs.recording import topic_names

__all__ = ["fly", "FlightRun", "ENGINES", "SERIES_KEYS", "true_inertia"]

ENGINES = ("inprocess", "udp")
SERIES_KEYS = (
    "t",
    "t_us",
    "phase",
    "p",
    "p_ref",
    "euler",
    "euler_ref",
    "p_true",
    "euler_true",
    "command",
    "applied",
    "d_hat",
    "d_true",
)


@dataclass(frozen=True)
class FlightRun:
    """What ``fly`` returns.

    Attributes
    ----------
    completed : bool
        The sequence finished and the vehicle flew the trajectory (``companion fly``'s exit 0).
    metrics : dict
        The same dict ``companion fly --json`` writes (``FlightResult.to_json()``).
    series : dict of str to ndarray
        Keys, n rows each (one per controller step); world ENU, body FLU, SI:

        - ``t`` (n,) [s] flight time (since the controller took over); ``t_us`` (n,) [µs] FC time;
          ``phase`` (n,) str trajectory phase;
        - ``p`` (n, 3) [m] position the controller flew on (the FC estimate), ENU;
          ``p_ref`` (n, 3) [m] reference position, ENU; ``p_true`` (n, 3) [m] true position, ENU;
        - ``euler`` (n, 3) [rad] estimated (roll, pitch, yaw), intrinsic Z-Y-X of FLU → ENU;
          ``euler_ref`` (n, 3) [rad] the attitude command the attitude loop tracks;
          ``euler_true`` (n, 3) [rad] true attitude;
        - ``command`` (n, 4) the controller's output as sent: thrust [N] along body +z,
          torque (x, y, z) [N·m] FLU (attitude mode: thrust, 0, 0, 0);
          ``applied`` (n, 4) the same quantities as the plant produced them (true rotor thrust and
          torque, after the FC's mixer, motor lag and saturation);
        - ``d_hat`` (n, 6) the disturbance estimate: translational d̂1 [m/s²] ENU, then rotational
          d̂2 [rad/s²] FLU (zeros for a controller without an observer);
          ``d_true`` (n, 6) the true disturbance in the same frames and units: δa/m, J⁻¹δb.

        Truth-based columns are linearly interpolated from the SITL's 50 Hz truth channel.
    log : str or None
        The MCAP recording's path, or None when ``log`` was not given.
    """

    completed: bool
    metrics: dict
    series: dict[str, NDArray] = field(repr=False)
    log: str | None


def _interp(t_q: NDArray, t: NDArray, y: NDArray) -> NDArray:
    """Columns of ``y`` (m, k) at times ``t_q`` by linear interpolation (NaN without data)."""
    if len(t) < 2:
        return np.full((len(t_q), y.shape[1] if y.ndim == 2 else 1), np.nan)
    return np.stack([np.interp(t_q, t, y[:, i]) for i in range(y.shape[1])], axis=1)


def true_inertia(scenario) -> NDArray:
    """(Ix, Iy, Iz) [kg·m²] of the plant: the vehicle file's × ``[sitl.uncertainty] inertia``."""
    f = float(scenario.sitl.get("uncertainty", {}).get("inertia", 1.0))
    return np.asarray(scenario.vehicle.inertia, float) * f


def _truth_series(log: str, t_s: NDArray, J: NDArray) -> dict[str, NDArray]:
    """p_true, euler_true, applied, d_true at FC times ``t_s`` [s] from the recording's truth;
    ``J`` (3,) [kg·m²] the true inertia."""
    from mavlink_defs.frames import enu_from_ned, euler_from_quat, flu_from_frd, q_enu_flu_from_ned_frd
    from mavlink_defs.recording.reader import iter_json

    rows = [(s_from_ns(t_ns), d) for t_ns, _, d in iter_json(log, topic_names.SITL_TRUTH)]
    tt = np.array([r[0] for r in rows])
    p = np.array([enu_from_ned(d["p_ned"]) for _, d in rows]).reshape(-1, 3)
    eu = np.array([euler_from_quat(q_enu_flu_from_ned_frd(d["q"])) for _, d in rows]).reshape(-1, 3)
    eu = np.unwrap(eu, axis=0) if len(eu) else eu
    w = np.array([[d["thrust"], *flu_from_frd(d["torque_frd"])] for _, d in rows]).reshape(-1, 4)
    d = np.array(
        [
            [
                *(enu_from_ned(d["force_dist_ned"]) / float(d["mass"])),
                *(flu_from_frd(d["torque_dist_frd"]) / J),
            ]
            for _, d in rows
        ]
    ).reshape(-1, 6)  # δa/m [m/s²] ENU, J⁻¹δb [rad/s²] FLU
    euler_true = _interp(t_s, tt, eu)
    euler_true = (euler_true + np.pi) % (2 * np.pi) - np.pi
    return {
        "p_true": _interp(t_s, tt, p),
        "euler_true": euler_true,
        "applied": _interp(t_s, tt, w),
        "d_true": _interp(t_s, tt, d),
    }


def _series(log: str, J: NDArray) -> dict[str, NDArray]:
    """The per-step series of a flight recording (``fly``'s docstring gives keys, frames, units)."""
    from companion.compare import _internals
    from companion.report import load_samples

    s = load_samples(log)
    t_s = s_from_us(s["t_us"])
    ti, d1h, d2h, _ = _internals(log)
    d_hat = _interp(t_s, ti, np.concatenate([d1h.reshape(-1, 3), d2h.reshape(-1, 3)], axis=1))
    out = {
        "t": s["t"],
        "t_us": s["t_us"],
        "phase": s["phase"],
        "p": s["p"],
        "p_ref": s["p_d"],
        "euler": s["euler"],
        "euler_ref": s["euler_cmd"],
        "command": s["u"],
        "d_hat": d_hat,
    }
    out.update(_truth_series(log, t_s, J))
    return out


def _run(engine: str, scenario, controller, mode, duration, seed, log_path: str):
    """One flight; no per-step ``Sample`` is kept (the series come from the recording)."""
    if engine == "inprocess":
        from harness.engine import fly_in_process  # the one lazy way into harness (module doc)

        return fly_in_process(scenario, controller, mode, seed=seed, duration=duration, log_path=log_path,
                              keep_samples=False)
    from companion.flight import FlightOptions
    from companion.flight import fly as fly_udp

    return fly_udp(
        FlightOptions(
            scenario=scenario,
            controller=controller,
            mode=mode,
            duration=duration,
            seed=seed,
            log_path=log_path,
            progress=False,
            keep_samples=False,
        )
    )


def fly(
    scenario="paper",
    controller: str | None = None,
    mode: str | None = None,
    duration: float | None = None,
    seed: int | None = None,
    engine: str = "inprocess",
    log: str | os.PathLike | None = None,
    series: bool = True,
) -> FlightRun:
    """Fly one lockstep flight and return its metrics and time series.

    Parameters
    ----------
    scenario : str or Scenario
        Bundled name ("paper", "delivery", ...), a scenario TOML path, or a loaded Scenario.
    controller : str or None
        Registry name, ``package.module:Class`` or entry-point name (docs/CONTROLLERS.md);
        None: the scenario's.
    mode : {"actuator", "attitude"} or None
        None: the scenario's.
    duration : float or None
        Flight length [s of FC time]; None: the trajectory's.
    seed : int or None
        None: the scenario's ``run.seed``.
    engine : {"inprocess", "udp"}
        "inprocess": SITL and companion in this process (``harness.engine``); "udp": the bundled
        SITL as a process over loopback UDP, as ``companion fly``. Same seed → same numbers.
    log : path or None
        Keep the MCAP recording here; None: record to a temporary file, deleted after reading.
    series : bool
        Read the series from the recording after the flight; False: {} and (without ``log``) no
        recording, so memory does not grow with the flight (issue 14; docs/API.md).

    Returns
    -------
    FlightRun
        ``completed``, ``metrics`` (the ``--json`` dict), ``series`` (keys, frames and units in
        ``FlightRun``'s docstring and docs/API.md), ``log``.

    Raises
    ------
    ValueError
        A bad engine, controller or mode; ``CompanionError`` / ``ConfigError`` (one line) when the
        flight cannot run.
    """
    from mavlink_defs.scenario import Scenario, load_scenario

    if engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r}; use one of {', '.join(ENGINES)}")
    scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    with tempfile.TemporaryDirectory(prefix="companion-api-") as tmp:
        path = os.fspath(log) if log is not None else (os.path.join(tmp, "flight.mcap") if series else "")
        res = _run(engine, scenario, controller, mode, duration, seed, path)
        arrays = _series(res.log, true_inertia(scenario)) if (series and res.log) else {}
    metrics = res.to_json()
    if log is None:
        metrics["log"] = None  # the temporary recording is gone
    return FlightRun(completed=bool(res.completed), metrics=metrics, series=arrays,
                     log=None if log is None else res.log)
