"""Guidance laws for the moving-target tasks (issue 48), as baselines on the same starts as a learned policy.

Same interface as ``ddpg_uav.reference.baselines``: ``policy(obs, info) -> actions (N, 1) float32 in [-1, 1]``,
a = N_a / na_max, N_a > 0 a right turn, d psi_c/dt = -g N_a / v; ``build(task, params, rng)`` is the uniform
constructor. They read the observation of ``ddpg_uav.envs.intercept`` only: [R / d_max, delta / pi, A / pi,
V_c / v, v_T / v, abs(N_a) / na_max] (bearing delta + left, aspect A = wrap(lambda - psi_T), 0 dead astern).
From it the line of sight lambda = psi_c + delta turns at

    dlambda/dt = (v sin(delta) - v_T sin(A)) / R,

and every law below commands a turn rate w_c, flown as a = clip(-w_c / w_max, -1, 1), w_max = g na_max / v.
Each flies pure pursuit (full rate towards the target) while the target is behind us (abs(delta) > 90 deg), as
``ProportionalNavigation`` does, since a law built on small angles turns the wrong way or not at all there.

- ``pure_pursuit``: point at the target: w_c = delta / dt, saturated (``baselines.PurePursuit``'s law).
- ``lead_pursuit``: point at the collision course, the heading that matches the target's velocity across the
  line of sight: v sin(delta*) = v_T sin(A), delta* = asin((v_T / v) sin A) (pure pursuit where no such course
  exists), w_c = (delta - delta*) / dt, saturated.
- ``pn3``, ``pn4``: proportional navigation, w_c = N dlambda/dt, N = 3 and 4 (Zarchan, *Tactical and Strategic
  Missile Guidance*, ch. 2; pure PN: the commanded turn is N times the line of sight's).
- ``impact_angle``: the energy-optimal guidance law with a terminal impact-angle constraint of Ryoo, Cho and
  Tahk, "Optimal guidance laws with terminal impact angle constraint", J. Guidance, Control, and Dynamics 28(4),
  724-732, 2005: a = (V / t_go) (6 lambda - 4 gamma - 2 gamma_f), i.e. PN of N = 4 plus a bias
  2 (lambda - gamma_f) / t_go. For the six o'clock the terminal line of sight is the target's heading
  (gamma_f = psi_T: at the end we look along its track from behind, where the collision course is that track), so
  w_c = 4 dlambda/dt + 2 wrap(lambda - psi_T) / t_go = 4 dlambda/dt + 2 A / t_go, t_go = R / max(V_c, 0.1 v)
  (the law is derived for a stationary target and small angles; applied here to the moving target's relative
  geometry it is a trajectory-shaping PN, which is what it is measured as).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar, Optional

import numpy as np
from numpy.typing import NDArray

from ddpg_uav.envs.intercept import MOVING_TARGET_TASKS, InterceptVectorEnv
from ddpg_uav.reference.baselines import BaselinePolicy

__all__ = ["GUIDANCE_TASKS", "GUIDANCE_LAWS", "GuidanceLaw", "guidance_laws_for", "make_guidance_law"]

GUIDANCE_TASKS: tuple[str, ...] = MOVING_TARGET_TASKS
_WIDTH = len(InterceptVectorEnv.mirror_signs[0])


class GuidanceLaw(BaselinePolicy):
    """One of the laws of this module's docstring, by ``law`` name; vectorised, stateless, no randomness."""

    TASKS_SUPPORTED: ClassVar[tuple[str, ...]] = GUIDANCE_TASKS
    LAWS: ClassVar[tuple[str, ...]] = ("pure_pursuit", "lead_pursuit", "pn3", "pn4", "impact_angle")

    def __init__(self, law: str, params: Any) -> None:
        if law not in self.LAWS:
            raise ValueError(f"law must be one of {list(self.LAWS)}, got {law!r}")
        for name in ("speed", "na_max", "dt", "g", "d_max"):
            value = float(getattr(params, name))
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"params.{name} must be a finite number > 0, got {value}")
        if getattr(params, "step_turn_obs", False) or not getattr(params, "last_command_obs", True):
            raise ValueError("the guidance laws read the default observation (no step_turn_obs, last_command_obs)")
        self.law = law
        self.speed, self.dt, self.d_max = float(params.speed), float(params.dt), float(params.d_max)
        self.max_rate = float(params.g) * float(params.na_max) / self.speed

    @classmethod
    def build(cls, task: str, params: Any, rng: Optional[np.random.Generator]) -> GuidanceLaw:
        raise NotImplementedError("build a law by name: make_guidance_law(name, task, params)")

    def rate(self, obs: NDArray[np.float64]) -> NDArray[np.float64]:
        """The commanded turn rate w_c [rad/s] (counter-clockwise positive) of each observation row."""
        distance = np.maximum(obs[:, 0] * self.d_max, 1.0)
        delta, aspect = obs[:, 1] * math.pi, obs[:, 2] * math.pi
        closure, ratio = obs[:, 3] * self.speed, obs[:, 4]
        los_rate = self.speed * (np.sin(delta) - ratio * np.sin(aspect)) / distance
        if self.law == "pure_pursuit":
            rate = delta / self.dt
        elif self.law == "lead_pursuit":
            across = ratio * np.sin(aspect)
            lead = np.where(np.abs(across) <= 1.0, np.arcsin(np.clip(across, -1.0, 1.0)), 0.0)
            rate = (delta - lead) / self.dt
        elif self.law in ("pn3", "pn4"):
            rate = (3.0 if self.law == "pn3" else 4.0) * los_rate
        else:
            t_go = distance / np.maximum(closure, 0.1 * self.speed)
            rate = 4.0 * los_rate + 2.0 * aspect / t_go
        behind = np.abs(delta) > 0.5 * math.pi
        return np.where(behind, np.sign(delta) * self.max_rate, rate)

    def __call__(self, obs: NDArray[np.floating], info: Optional[Mapping[str, Any]] = None) -> NDArray[np.float32]:
        array = np.asarray(obs, dtype=np.float64)
        if array.ndim != 2 or array.shape[1] != _WIDTH:
            raise ValueError(f"obs must have shape (N, {_WIDTH}) for the moving-target tasks, got {array.shape}")
        action = np.clip(-self.rate(array) / self.max_rate, -1.0, 1.0)
        return action.astype(np.float32)[:, None]


GUIDANCE_LAWS: dict[str, tuple[str, ...]] = {
    "intercept": ("pure_pursuit", "lead_pursuit", "pn3", "pn4"),
    "tail_entry": ("pure_pursuit", "lead_pursuit", "pn3", "pn4", "impact_angle"),
}
"""Task -> the laws measured on it (the impact-angle law is the tail entry's)."""


def guidance_laws_for(task: str) -> list[str]:
    """Names of the laws that apply to ``task`` (``intercept`` or ``tail_entry``)."""
    if task not in GUIDANCE_LAWS:
        raise ValueError(f"task must be one of {list(GUIDANCE_LAWS)}, got {task!r}")
    return list(GUIDANCE_LAWS[task])


def make_guidance_law(name: str, task: str, params: Any) -> GuidanceLaw:
    """The law ``name`` for ``task`` from the env params (speed, na_max, dt, g, d_max); ValueError for an unknown
    name or one that does not apply to the task."""
    if name not in guidance_laws_for(task):
        raise ValueError(f"law {name!r} does not apply to {task!r}; known: {', '.join(GUIDANCE_LAWS[task])}")
    return GuidanceLaw(name, params)


def fly_first_episodes(
    env: InterceptVectorEnv | Any,
    policy: BaselinePolicy,
    seed: Optional[int],
    options: Optional[Mapping[str, Any]] = None,
) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Each env's first episode from ``env.reset(seed=seed, options=options)`` under ``policy`` (``options``: the
    env's fixed starts, ``{"state": ..., "target": ...}``): (success, flight time [s], start states (N, 6), target
    rows (N, 10) at the start). Later episodes (the autoreset's) are not counted."""
    obs, info = env.reset(seed=seed, options=dict(options) if options is not None else None)
    starts, targets = info["state"].copy(), info["target"].copy()
    n = env.num_envs
    ended = np.zeros(n, dtype=bool)
    success = np.zeros(n, dtype=bool)
    steps = np.zeros(n, dtype=np.int64)
    for step in range(1, env.params.max_steps + 1):
        obs, _, terminated, truncated, info = env.step(policy(obs, info))
        now = (terminated | truncated) & ~ended
        success[now] = info["success"][now]
        steps[now] = step
        ended |= now
        if ended.all():
            break
    return success, steps * env.params.dt, starts, targets
