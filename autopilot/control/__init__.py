"""Control laws: the paper's RAC, its extension RACI and the baselines, behind one interface.

A law is registered once, in ``_BUILDERS``: its name is also its section of ``autopilot`` in the
vehicle file (``AutopilotConfig.<name>``) and its entry in ``autopilot.config.CONTROLLERS``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from autopilot.config import AXES, CONTROLLERS, AutopilotConfig
from autopilot.control.ardusub import ArdusubController
from autopilot.control.base import Controller, PerAxisController, axis_index
from autopilot.control.npdgb import NpdgbController
from autopilot.control.pid import PidController
from autopilot.control.rac import RacController
from autopilot.control.raci import RaciController
from autopilot.control.smc import SmcController

Builder = Callable[[dict[str, Any], list[bool], AutopilotConfig], Controller]
"""(per-axis parameters of the law's config section, active mask, whole config) → controller."""

_BUILDERS: Mapping[str, Builder] = {
    "rac": lambda params, active, cfg: RacController(params, active),
    "raci": lambda params, active, cfg: RaciController(params, active),
    "npdgb": lambda params, active, cfg: NpdgbController(params, active, cfg.model),
    "pid": lambda params, active, cfg: PidController(params, active),
    "smc": lambda params, active, cfg: SmcController(params, active),
    "ardusub": lambda params, active, cfg: ArdusubController(params, active),
}

CONTROLLER_NAMES: tuple[str, ...] = tuple(_BUILDERS)
assert CONTROLLER_NAMES == CONTROLLERS, "register a law both here and in autopilot.config.CONTROLLERS"

__all__ = [
    "CONTROLLER_NAMES",
    "ArdusubController",
    "Controller",
    "NpdgbController",
    "PerAxisController",
    "PidController",
    "RacController",
    "RaciController",
    "SmcController",
    "axis_index",
    "make_controller",
]


def make_controller(name: str, cfg: AutopilotConfig, active: Sequence[bool]) -> Controller:
    """The controller ``name`` (one of ``CONTROLLER_NAMES``) with its per-axis parameters from ``cfg``.

    ValueError if the name is unknown or an axis in ``active`` has no parameters for that
    controller in the config (the message names the axis and the config section).
    """
    build = _BUILDERS.get(name)
    if build is None:
        raise ValueError(f"unknown controller {name!r}: expected one of {', '.join(CONTROLLER_NAMES)}")
    flags = [bool(a) for a in active]
    if len(flags) != len(AXES):
        raise ValueError(f"active must have {len(AXES)} entries (one per axis), got {len(flags)}")
    params: Mapping[str, object] = getattr(cfg, name)
    missing = [axis for axis, a in zip(AXES, flags, strict=True) if a and axis not in params]
    if missing:
        raise ValueError(
            f"controller {name}: axes {', '.join(missing)} are active but autopilot.{name} has no "
            f"parameters for them"
        )
    return build(dict(params), flags, cfg)
