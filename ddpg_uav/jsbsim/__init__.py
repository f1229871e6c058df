"""The point-mass policy's command N_a flown on JSBSim's 6-DoF F-16 through an outer-loop autopilot of our own.

:mod:`~ddpg_uav.jsbsim.autopilot` holds the control laws (pure Python, no JSBSim); :mod:`~ddpg_uav.jsbsim.aircraft`
wraps one ``jsbsim.FGFDMExec`` (imported only when a :class:`JSBSimAircraft` is built; install it with
``pip install 'ddpg-uav[jsbsim]'``). Control laws, gains and measured figures: docs/jsbsim-autopilot.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ddpg_uav.jsbsim.autopilot import (
    PID,
    ControlCommand,
    LevelTurnAutopilot,
    Measurement,
    bank_command,
    load_factor_command,
)

if TYPE_CHECKING:
    from ddpg_uav.jsbsim.aircraft import INSTALL_HINT, JSBSimAircraft, fly

__all__ = [
    "INSTALL_HINT",
    "JSBSimAircraft",
    "fly",
    "PID",
    "ControlCommand",
    "LevelTurnAutopilot",
    "Measurement",
    "bank_command",
    "load_factor_command",
]


def __getattr__(name: str) -> Any:
    # aircraft is loaded on first use, so that `python -m ddpg_uav.jsbsim.aircraft` does not find it already
    # imported by its package (runpy warns about that).
    if name in ("INSTALL_HINT", "JSBSimAircraft", "fly"):
        from ddpg_uav.jsbsim import aircraft

        return getattr(aircraft, name)
    raise AttributeError(f"module 'ddpg_uav.jsbsim' has no attribute {name!r}")
