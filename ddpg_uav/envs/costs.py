"""The per-decision costs a task's params may add outside the potential (so the shaping does not cancel them):
of changing the command, ``action_rate_cost`` c abs(a_t - a_{t-1}); of holding one, ``overload_cost``
c abs(a_t); of time, ``time_cost`` c; a = N_a / na_max, a_{-1} = 0 at a start. Each is 0 (absent) by default."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Optional, Union

import numpy as np
import numpy.typing as npt

from ddpg_uav.envs.checks import load_array
from ddpg_uav.envs.params import FlightParams

__all__ = ["CommandCosts"]

FloatArray = npt.NDArray[np.float64]


class CommandCosts:
    """The costs of ``params`` for N aircraft, and each aircraft's previous command (what the rate cost needs)."""

    def __init__(self, params: FlightParams, n: int) -> None:
        self.na_max = params.na_max
        self.rate = float(getattr(params, "action_rate_cost", 0.0))
        self.overload = float(getattr(params, "overload_cost", 0.0))
        self.time = float(getattr(params, "time_cost", 0.0))
        self.last_na = np.zeros(n)  # the command of each aircraft's previous decision (0 at a start)

    def of_commands(self, na: FloatArray, overload: FloatArray) -> Optional[FloatArray]:
        """The rate and overload costs of this decision's commands ``na`` (``overload`` = abs(na)); None where the
        params have neither. Remembers ``na`` for the next decision's rate."""
        command_cost = None
        if self.rate:
            command_cost = np.abs(na - self.last_na)
            command_cost *= self.rate / self.na_max
            self.last_na[...] = na
        if self.overload:
            effort = overload * (self.overload / self.na_max)
            command_cost = effort if command_cost is None else command_cost + effort
        return command_cost

    def charge(self, reward: FloatArray, command_cost: Optional[FloatArray]) -> None:
        """In place: ``reward`` less the decision's command costs and the time cost."""
        if command_cost is not None:
            reward -= command_cost
        if self.time:
            reward -= self.time

    def restart(self, rows: Union[slice, npt.NDArray[np.intp]]) -> None:
        """The aircraft ``rows`` start an episode: no previous command."""
        self.last_na[rows] = 0.0

    def state_dict(self) -> dict[str, Any]:
        """The previous commands, where the rate cost uses them."""
        return {"last_na": self.last_na.tolist()} if self.rate else {}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """A saved state without previous commands (saved before the cost existed): every aircraft as at a start."""
        self.last_na[:] = 0.0
        load_array(state, "last_na", self.last_na)
