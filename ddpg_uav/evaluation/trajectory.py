"""One recorded flight: what a test episode leaves for the figures (and, later, for replays)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ddpg_uav.sim.target_motion import PSI as TARGET_PSI
from ddpg_uav.sim.target_motion import X as TARGET_X
from ddpg_uav.sim.target_motion import Z as TARGET_Z
from ddpg_uav.sim.target_motion import advance_targets

STATE_X, STATE_Z, STATE_PSI = 3, 5, 2  # columns of our state (v, theta, psi, x, y, z)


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


def target_track(traj: Trajectory, params: Any) -> np.ndarray:
    """(T+1, 3) poses (x, z, psi_T) of a moving target over a recorded episode: its row at the start
    (``traj.target``) flown on as the env flies it (``advance_targets``, the evader reading our recorded states)."""
    rows = np.array(traj.target, dtype=np.float64).reshape(1, -1)
    poses = [rows[0, [TARGET_X, TARGET_Z, TARGET_PSI]].copy()]
    for k in range(len(traj.states) - 1):
        x, z = traj.states[k : k + 1, STATE_X], traj.states[k : k + 1, STATE_Z]
        advance_targets(
            rows, np.array([k * traj.dt]), traj.dt, x, z, params.g, params.target_na_max, params.evade_range
        )
        poses.append(rows[0, [TARGET_X, TARGET_Z, TARGET_PSI]].copy())
    return np.array(poses)
