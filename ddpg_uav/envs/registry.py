"""The UAV tasks' facts, in one place: each task's name, Gymnasium id, envs and params class, and what a task config
says through them (its task's name, its params, its mirror symmetry, whether its env id exists).

Everything above the envs asks here: the config schemas (``ddpg_uav.config``) take their default env ids from
:data:`UAV_TASKS` and check a config with :func:`task_params` and :func:`check_env_id`; a composed
:class:`~ddpg_uav.tasks.Task` reads its name, params and mirror signs with the functions below. A task config is
any object with the task's fields as attributes (typed or a plain config node); ``task=gym`` has no entry here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Union

import gymnasium
import numpy as np

from ddpg_uav.envs.attitude import AttitudeEnv, AttitudeVectorEnv
from ddpg_uav.envs.base import UAVVectorEnv
from ddpg_uav.envs.endpoint import EndpointEnv, EndpointVectorEnv
from ddpg_uav.envs.endpoint3d import Endpoint3DEnv, Endpoint3DVectorEnv
from ddpg_uav.envs.intercept import InterceptEnv, InterceptVectorEnv, TailEntryEnv, TailEntryVectorEnv
from ddpg_uav.envs.params import (
    AttitudeParams,
    Endpoint3DParams,
    EndpointParams,
    FlightParams,
    InterceptParams,
    Position3DParams,
    PositionParams,
    TailEntryParams,
)
from ddpg_uav.envs.position import PositionEnv, PositionVectorEnv
from ddpg_uav.envs.position3d import Position3DEnv, Position3DVectorEnv
from ddpg_uav.envs.single import UAVEnv
from ddpg_uav.errors import ConfigError

__all__ = [
    "UAVParams",
    "TaskEnvs",
    "UAV_TASKS",
    "ENV_IDS",
    "VECTOR_ENVS",
    "register_envs",
    "task_name",
    "task_params",
    "mirror_signs",
    "check_env_id",
]

UAVParams = Union[
    PositionParams, AttitudeParams, EndpointParams, InterceptParams, TailEntryParams, Position3DParams, Endpoint3DParams
]


@dataclass(frozen=True)
class TaskEnvs:
    """The envs of one UAV task: its Gymnasium id, the one-aircraft ``gymnasium.Env`` and the native vector env
    (which names the task's params class and mirror symmetry)."""

    env_id: str
    env: type[UAVEnv[Any]]
    vector_env: type[UAVVectorEnv[Any]]

    @property
    def params_type(self) -> type[FlightParams]:
        return self.vector_env.params_type


UAV_TASKS: dict[str, TaskEnvs] = {
    "position": TaskEnvs("UAVPosition-v0", PositionEnv, PositionVectorEnv),
    "attitude": TaskEnvs("UAVAttitude-v0", AttitudeEnv, AttitudeVectorEnv),
    "endpoint": TaskEnvs("UAVEndpoint-v0", EndpointEnv, EndpointVectorEnv),
    "intercept": TaskEnvs("UAVIntercept-v0", InterceptEnv, InterceptVectorEnv),
    "tail_entry": TaskEnvs("UAVTailEntry-v0", TailEntryEnv, TailEntryVectorEnv),
    "position3d": TaskEnvs("UAVPosition3D-v0", Position3DEnv, Position3DVectorEnv),
    "endpoint3d": TaskEnvs("UAVEndpoint3D-v0", Endpoint3DEnv, Endpoint3DVectorEnv),
}
"""Task name -> its envs (``intercept`` and ``tail_entry``: the moving-target tasks of issue 48,
``ddpg_uav.envs.intercept``; ``position3d`` and ``endpoint3d``: the 3-D tasks of issue 47, the climb free, with
a two-wide action (a_h, a_v), ``ddpg_uav.envs.position3d`` and ``endpoint3d``)."""


def _entry_point(env_type: type) -> str:
    return f"{env_type.__module__}:{env_type.__qualname__}"


ENV_IDS: dict[str, tuple[str, str]] = {
    task.env_id: (_entry_point(task.env), _entry_point(task.vector_env)) for task in UAV_TASKS.values()
}
"""Gymnasium id -> (entry_point, vector_entry_point)."""

VECTOR_ENVS: dict[str, type[UAVVectorEnv[Any]]] = {name: task.vector_env for name, task in UAV_TASKS.items()}
"""Task name -> its native vector env class (which names its params type and mirror symmetry)."""


def register_envs() -> None:
    """Register ``UAVPosition-v0``, ``UAVAttitude-v0``, ``UAVEndpoint-v0``, the 3-D tasks ``UAVPosition3D-v0`` and
    ``UAVEndpoint3D-v0``, and the moving-target tasks ``UAVIntercept-v0`` and ``UAVTailEntry-v0`` with Gymnasium;
    calling it again does nothing.

    Each takes ``params=`` (its task's params): ``gymnasium.make(id, params=p)`` gives the one-aircraft env,
    ``gymnasium.make_vec(id, num_envs=N, params=p)`` the native vector env. No ``max_episode_steps`` is
    registered: the envs truncate at ``params.max_steps`` themselves.
    """
    for env_id, (entry_point, vector_entry_point) in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, vector_entry_point=vector_entry_point)


def task_name(task_cfg: Any) -> str:
    """``position``, ``attitude``, ``endpoint``, ``intercept``, ``tail_entry``, ``position3d``, ``endpoint3d`` or
    ``gym``: the name of a task config (typed or plain)."""
    name = task_cfg.name
    return name.value if hasattr(name, "value") else str(name)


def task_params(task_cfg: Any) -> UAVParams | None:
    """The params object of a UAV task config (validated by its constructor); None for ``task=gym``."""
    task = UAV_TASKS.get(task_name(task_cfg))
    if task is None:
        return None
    params_type = task.params_type
    values = {f.name: getattr(task_cfg, f.name) for f in dataclasses.fields(params_type)}
    return params_type(**values)  # type: ignore[return-value]  # params_type is one of UAVParams' classes


def mirror_signs(task_cfg: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """(observation signs, action signs) of the task's left-right mirror symmetry
    (``UAVVectorEnv.mirror_signs_for`` its params) as float32 arrays; None for ``task=gym``, which declares none."""
    task = UAV_TASKS.get(task_name(task_cfg))
    params = task_params(task_cfg)
    if task is None or params is None:
        return None
    obs_signs, action_signs = task.vector_env.mirror_signs_for(params)
    return np.asarray(obs_signs, np.float32), np.asarray(action_signs, np.float32)


def check_env_id(task_cfg: Any) -> None:
    """``task=gym``: refuse an unregistered ``task.env_id`` before any work (one-line :class:`ConfigError`)."""
    if task_name(task_cfg) in UAV_TASKS:
        return
    try:
        gymnasium.spec(task_cfg.env_id)
    except gymnasium.error.Error as err:
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ConfigError(f"task.env_id {task_cfg.env_id!r} is not a registered Gymnasium env: {reason}") from None
