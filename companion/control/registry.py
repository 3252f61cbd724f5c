"""Controller registry: name → factory ("hgdo-nn-afsmc", "-literal", "-spread", "rfbl", "nftsmc")."""

from __future__ import annotations

from typing import Callable

from companion.config import CONTROLLER_NAMES, GainsFile
from companion.control.afsmc import HGDONNAFSMC
from companion.control.base import Controller, Limits, NominalModel
from companion.control.nftsmc import NFTSMC
from companion.control.rfbl import RFBL

__all__ = ["make_controller", "controller_names", "FACTORIES"]


def _afsmc(name: str, **kw):
    def f(model, gains, limits, mode, rate_hz):
        return HGDONNAFSMC(model, gains, limits, mode, rate_hz, name=name, **kw)
    return f


FACTORIES: dict[str, Callable[..., Controller]] = {
    "hgdo-nn-afsmc": _afsmc("hgdo-nn-afsmc"),
    "hgdo-nn-afsmc-literal": _afsmc("hgdo-nn-afsmc-literal", literal=True),
    "hgdo-nn-afsmc-spread": _afsmc("hgdo-nn-afsmc-spread", spread=True),
    "rfbl": lambda model, gains, limits, mode, rate_hz: RFBL(model, gains, limits, mode, rate_hz),
    "nftsmc": lambda model, gains, limits, mode, rate_hz: NFTSMC(model, gains, limits, mode, rate_hz),
}
assert tuple(FACTORIES) == CONTROLLER_NAMES


def controller_names() -> tuple[str, ...]:
    """The valid registry names."""
    return CONTROLLER_NAMES


def make_controller(name: str, model: NominalModel, gains, limits: Limits | None = None,
                    mode: str = "actuator", rate_hz: float = 500.0, *, vehicle=None) -> Controller:
    """Build controller ``name``.

    Parameters
    ----------
    name : str
        Registry name; unknown → ``ValueError`` listing the valid names.
    model : NominalModel
        Nominal model.
    gains : GainsFile or gains dataclass
        A loaded gains file (the controller's table is picked) or the table itself.
    limits : Limits or None
        Output limits; None → from ``vehicle`` with the gains' tilt_max.
    mode : str
        "actuator" or "attitude".
    rate_hz : float
        Call rate [Hz].
    vehicle : mavlink_defs.vehicle.Vehicle, optional
        Used for ``limits`` when they are not given.
    """
    if name not in FACTORIES:
        raise ValueError(f"unknown controller {name!r}; valid names: {', '.join(CONTROLLER_NAMES)}")
    if isinstance(gains, GainsFile):
        gains = gains.for_controller(name)
    if limits is None:
        if vehicle is None:
            raise ValueError("make_controller needs limits or vehicle")
        limits = Limits.from_vehicle(vehicle, tilt_max=gains.tilt_max,
                                      thrust_max_frac=getattr(gains, "thrust_max_frac", 1.0))
    return FACTORIES[name](model, gains, limits, mode, rate_hz)


def controller_from_scenario(scenario, name: str | None = None, mode: str | None = None,
                             gains: str | None = None) -> Controller:
    """Controller for a ``mavlink_defs.scenario.Scenario`` (its ``[companion]`` table, overridable)."""
    from companion.config import load_companion_config, load_gains
    cc = load_companion_config(scenario)
    name = name or cc.controller
    mode = mode or cc.mode
    gf = load_gains(gains or cc.gains)
    return make_controller(name, NominalModel.from_vehicle(scenario.vehicle), gf, None, mode,
                           cc.rate_hz(mode), vehicle=scenario.vehicle)


__all__.append("controller_from_scenario")
