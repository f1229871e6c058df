"""One recorded flight: what a test episode leaves for the figures (and, later, for replays)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Trajectory:
    """One recorded test episode: aircraft states s_0..s_T (T+1 rows), env actions and rewards a_1..a_T,
    r_1..r_T, and its target."""

    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    target: np.ndarray
    success: bool
    dt: float
