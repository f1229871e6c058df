"""The paper's two tasks and the endpoint task of its title as Gymnasium envs: ``UAVPosition-v0``,
``UAVAttitude-v0`` and ``UAVEndpoint-v0``.

Each task is one native NumPy vector env (``PositionVectorEnv``, ``AttitudeVectorEnv``: all N aircraft in
one object, no per-aircraft Python loop, same-step autoreset) and a one-aircraft ``gymnasium.Env`` view
(``PositionEnv``, ``AttitudeEnv``). :func:`register_envs` registers both ids with an ``entry_point`` and a
``vector_entry_point``, so ``gymnasium.make_vec(id, num_envs=N)`` returns the native vector env.
"""

from __future__ import annotations

import gymnasium

from ddpg_uav.envs.attitude import AttitudeEnv, AttitudeVectorEnv, attitude_success, heading_error
from ddpg_uav.envs.base import UAVEnv, UAVVectorEnv, wrap_angle
from ddpg_uav.envs.endpoint import (
    EndpointEnv,
    EndpointVectorEnv,
    approach_path_length,
    approach_path_potential,
    endpoint_potential,
    endpoint_success,
)
from ddpg_uav.envs.params import (
    AttitudeParams,
    EndpointParams,
    EndpointPotential,
    FlightParams,
    PositionParams,
    RewardForm,
    Turbulence,
    TurnModel,
)
from ddpg_uav.envs.position import PositionEnv, PositionVectorEnv, distance_and_bearing, position_success
from ddpg_uav.envs.rewards import attitude_reward, position_reward, potential_shaping, terminal_reward

__all__ = [
    "ENV_IDS",
    "VECTOR_ENVS",
    "register_envs",
    "TurnModel",
    "RewardForm",
    "Turbulence",
    "FlightParams",
    "PositionParams",
    "AttitudeParams",
    "EndpointParams",
    "EndpointPotential",
    "UAVVectorEnv",
    "UAVEnv",
    "PositionVectorEnv",
    "PositionEnv",
    "AttitudeVectorEnv",
    "AttitudeEnv",
    "EndpointVectorEnv",
    "EndpointEnv",
    "endpoint_success",
    "endpoint_potential",
    "approach_path_length",
    "approach_path_potential",
    "wrap_angle",
    "distance_and_bearing",
    "position_success",
    "heading_error",
    "attitude_success",
    "position_reward",
    "attitude_reward",
    "terminal_reward",
    "potential_shaping",
]

ENV_IDS: dict[str, tuple[str, str]] = {
    "UAVPosition-v0": ("ddpg_uav.envs.position:PositionEnv", "ddpg_uav.envs.position:PositionVectorEnv"),
    "UAVAttitude-v0": ("ddpg_uav.envs.attitude:AttitudeEnv", "ddpg_uav.envs.attitude:AttitudeVectorEnv"),
    "UAVEndpoint-v0": ("ddpg_uav.envs.endpoint:EndpointEnv", "ddpg_uav.envs.endpoint:EndpointVectorEnv"),
}
"""Gymnasium id -> (entry_point, vector_entry_point)."""

VECTOR_ENVS: dict[str, type[UAVVectorEnv]] = {
    "position": PositionVectorEnv,
    "attitude": AttitudeVectorEnv,
    "endpoint": EndpointVectorEnv,
}
"""Task name -> its native vector env class (which names its params type and mirror symmetry)."""


def register_envs() -> None:
    """Register ``UAVPosition-v0`` and ``UAVAttitude-v0`` with Gymnasium; calling it again does nothing.

    Both take ``params=`` (a ``PositionParams`` / ``AttitudeParams``): ``gymnasium.make(id, params=p)`` gives
    the one-aircraft env, ``gymnasium.make_vec(id, num_envs=N, params=p)`` the native vector env. No
    ``max_episode_steps`` is registered: the envs truncate at ``params.max_steps`` themselves.
    """
    for env_id, (entry_point, vector_entry_point) in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, vector_entry_point=vector_entry_point)
