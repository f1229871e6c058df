"""Hand-written policies of the 3-D tasks, in the style of ``reference/baselines.py``, and the episodes that measure
them on fixed starts against the optimal-control reference (``reference/optimal_control.py``).

- :class:`ClimbPursuit`: pure pursuit in bearing and elevation: turn the bearing of the target to zero and pitch
  the flight path onto its line of sight, each at full rate and exactly the rest on the last decision.
- :class:`ReferenceFollower`: the reference path's controls, flown open loop at the decision cycle (each decision
  the time-weighted mean of the intervals it spans), then pursuit once the path is flown.

A policy is ``policy(obs, info) -> actions (N, 2) float32``; ``info`` is the env's (its ``state`` and ``target``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Optional

import numpy as np
from numpy.typing import NDArray

from ddpg_uav.envs.params import Position3DParams
from ddpg_uav.envs.position3d import ClimbVectorEnv
from ddpg_uav.reference.optimal_control import ReferenceSolution

__all__ = ["ClimbPursuit", "ReferenceFollower", "interval_actions", "fly_episodes"]

FloatArray = NDArray[np.float64]


class ClimbPursuit:
    """Pure pursuit in bearing and elevation: a_h = clip(-delta_psi_T / (w dt)), a_v = clip(delta_theta_T /
    (q dt)), w dt = g na_max dt / v and q dt = g nv_max dt / v the turn and pitch of one decision at full rate."""

    def __init__(self, params: Position3DParams) -> None:
        self.turn = params.g * params.na_max * params.dt / params.speed
        self.pitch = params.g * params.nv_max * params.dt / params.speed
        self.first = 3 if hasattr(params, "heading_tolerance") else 2  # the elevation's entry

    def __call__(self, obs: NDArray[np.floating], info: Optional[Mapping[str, Any]] = None) -> NDArray[np.float32]:
        o = np.asarray(obs, dtype=np.float64)
        bearing, elevation = o[:, 1] * math.pi, o[:, self.first] * math.pi
        a_h = np.clip(-bearing / self.turn, -1.0, 1.0)
        a_v = np.clip(elevation / self.pitch, -1.0, 1.0)
        return np.column_stack([a_h, a_v]).astype(np.float32)


def interval_actions(solution: ReferenceSolution, dt: float, decisions: int) -> FloatArray:
    """(decisions, 2) actions that fly a reference's piecewise-constant controls at the decision cycle ``dt``: each
    decision's the time-weighted mean of the intervals it spans; after the path, NaN (the path is flown)."""
    n = solution.controls.shape[0]
    edges = np.linspace(0.0, solution.time, n + 1)
    lo = np.arange(decisions)[:, None] * dt
    overlap = np.clip(np.minimum(edges[None, 1:], lo + dt) - np.maximum(edges[None, :-1], lo), 0.0, None)
    covered = overlap.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out: FloatArray = (overlap @ solution.controls) / covered
    out[covered[:, 0] < 1e-12] = np.nan
    return out


class ReferenceFollower:
    """The reference path's controls (:func:`interval_actions`) of each aircraft's start, then pursuit."""

    def __init__(self, params: Position3DParams, solutions: list[ReferenceSolution], decisions: int) -> None:
        self.pursuit = ClimbPursuit(params)
        self.plans = np.stack([interval_actions(s, params.dt, decisions) for s in solutions], axis=1)
        self.step = 0

    def __call__(self, obs: NDArray[np.floating], info: Optional[Mapping[str, Any]] = None) -> NDArray[np.float32]:
        actions = self.pursuit(obs)
        if self.step < self.plans.shape[0]:
            plan = self.plans[self.step]
            known = np.isfinite(plan).all(axis=1)
            actions[known] = plan[known]
        self.step += 1
        return actions


def fly_episodes(env: ClimbVectorEnv[Any], policy: Any, starts: FloatArray, targets: FloatArray) -> dict[str, Any]:
    """One episode from each start (``env.num_envs`` of them) under ``policy``: success (N,) and the time [s] of
    each episode's end (N,), inf where it did not succeed. An ended aircraft is reset by the env and flies on;
    only its first episode counts."""
    obs, info = env.reset(seed=0, options={"state": starts, "target": targets})
    n, dt = env.num_envs, env.params.dt
    success, ended = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    times = np.full(n, np.inf)
    for step in range(1, env.params.max_steps + 1):
        obs, _, terminated, truncated, info = env.step(policy(obs, info))
        new = (terminated | truncated) & ~ended
        success |= new & info["success"]
        times[new & info["success"]] = step * dt
        ended |= new
        if ended.all():
            break
    return {"success": success, "time": times}
