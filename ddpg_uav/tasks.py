"""From a task config to the env it describes: the UAV tasks' params objects and vector envs."""

from __future__ import annotations

import dataclasses
from typing import Any, Union

import gymnasium as gym
from gymnasium.vector import AutoresetMode, VectorEnv

from ddpg_uav.config import ConfigError
from ddpg_uav.envs.params import AttitudeParams, PositionParams

UAVParams = Union[PositionParams, AttitudeParams]

_PARAMS_OF_TASK: dict[str, type] = {"position": PositionParams, "attitude": AttitudeParams}


def task_name(task_cfg: Any) -> str:
    name = task_cfg.name
    return name.value if hasattr(name, "value") else str(name)


def task_params(task_cfg: Any) -> UAVParams | None:
    """The params object of a UAV task config (validated by its constructor); None for ``task=gym``."""
    params_type = _PARAMS_OF_TASK.get(task_name(task_cfg))
    if params_type is None:
        return None
    values = {f.name: getattr(task_cfg, f.name) for f in dataclasses.fields(params_type)}
    return params_type(**values)


def check_env_id(task_cfg: Any) -> None:
    """``task=gym``: refuse an unregistered ``task.env_id`` before any work (one-line :class:`ConfigError`)."""
    if task_params(task_cfg) is not None:
        return
    try:
        gym.spec(task_cfg.env_id)
    except gym.error.Error as err:
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ConfigError(f"task.env_id {task_cfg.env_id!r} is not a registered Gymnasium env: {reason}") from None


def make_vector_env(task_cfg: Any, num_envs: int) -> VectorEnv:
    """The task's vector env: the native batched env for the UAV tasks, a same-step-autoreset
    ``SyncVectorEnv`` for any other Gymnasium id, so that ``info["final_obs"]`` always holds s'."""
    params = task_params(task_cfg)
    if params is not None:
        return gym.make_vec(task_cfg.env_id, num_envs=num_envs, params=params)
    try:
        return gym.make_vec(
            task_cfg.env_id,
            num_envs=num_envs,
            vectorization_mode="sync",
            vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
            **dict(task_cfg.env_kwargs),
        )
    except gym.error.Error as err:
        raise ConfigError(f"task.env_id {task_cfg.env_id!r} cannot be made: {err}") from None
