"""The arena every task flies in: the box 0 <= x <= arena_x, 0 <= y <= arena_height, 0 <= z <= arena_z [m].

Leaving it ends an episode as a failure (eq. 14's -1); a start given to ``reset(options=...)`` must lie in it.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
import numpy.typing as npt

from ddpg_uav.envs.params import FlightParams

__all__ = ["Arena"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


class Arena:
    """The arena of ``params``, tested on positions in state-row order (x, y, z)."""

    def __init__(self, params: FlightParams) -> None:
        self.high = (params.arena_x, params.arena_height, params.arena_z)

    def contains(self, x: FloatArray, y: FloatArray, z: FloatArray) -> BoolArray:
        ax, ah, az = self.high
        return (x >= 0.0) & (x <= ax) & (y >= 0.0) & (y <= ah) & (z >= 0.0) & (z <= az)

    def outside(self, position: FloatArray) -> Optional[BoolArray]:
        """Which aircraft of ``position`` (3, N) are outside, or None when none is (the common case, tested with
        two reductions).

        NaN compares false, so a non-finite state (reachable only in the paper turn model, whose eq. (3) is
        singular at v cos(theta) = 0) counts as outside: a failure that ends the episode.
        """
        if position.min() >= 0.0:
            hx, hy, hz = position.max(axis=1).tolist()
            ax, ah, az = self.high
            if hx <= ax and hy <= ah and hz <= az:
                return None
        x, y, z = position
        return ~self.contains(x, y, z)
