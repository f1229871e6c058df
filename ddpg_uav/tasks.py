"""From a task config to the env it describes: the UAV tasks' params objects and vector envs."""

from __future__ import annotations

import dataclasses
from typing import Any, Union

import gymnasium as gym
from gymnasium.vector import AutoresetMode, VectorEnv

import numpy as np

from ddpg_uav.config import ConfigError
from ddpg_uav.envs.attitude import AttitudeVectorEnv
from ddpg_uav.envs.params import AttitudeParams, PositionParams
from ddpg_uav.envs.position import PositionVectorEnv

UAVParams = Union[PositionParams, AttitudeParams]

_VECTOR_ENV_OF_TASK: dict[str, type] = {"position": PositionVectorEnv, "attitude": AttitudeVectorEnv}
_PARAMS_OF_TASK: dict[str, type] = {name: env.params_type for name, env in _VECTOR_ENV_OF_TASK.items()}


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


def mirror_signs(task_cfg: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """(observation signs, action signs) of the task's left-right mirror symmetry
    (``UAVVectorEnv.mirror_signs``) as float32 arrays; None for ``task=gym``, which declares none."""
    env_type = _VECTOR_ENV_OF_TASK.get(task_name(task_cfg))
    if env_type is None:
        return None
    obs_signs, action_signs = env_type.mirror_signs
    return np.asarray(obs_signs, np.float32), np.asarray(action_signs, np.float32)


def mirrored_transitions(
    obs: np.ndarray, action: np.ndarray, reward: np.ndarray, next_obs: np.ndarray, terminated: np.ndarray,
    signs: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """N transitions followed by their N mirror images (S*s, A*a, r, S*s', d): one batch for the buffer."""
    obs_signs, action_signs = signs
    return (np.concatenate((obs, obs * obs_signs)), np.concatenate((action, action * action_signs)),
            np.concatenate((reward, reward)), np.concatenate((next_obs, next_obs * obs_signs)),
            np.concatenate((terminated, terminated)))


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
