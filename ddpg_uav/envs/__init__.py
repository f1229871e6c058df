"""The paper's two tasks and the endpoint task of its title as Gymnasium envs: ``UAVPosition-v0``,
``UAVAttitude-v0`` and ``UAVEndpoint-v0``; and the 3-D tasks of issue 47, the climb free: ``UAVPosition3D-v0``,
``UAVEndpoint3D-v0`` (``Position3DVectorEnv``, ``Endpoint3DVectorEnv``).

Each task is one native NumPy vector env (``PositionVectorEnv``, ``AttitudeVectorEnv``: all N aircraft in
one object, no per-aircraft Python loop, same-step autoreset) and a one-aircraft ``gymnasium.Env`` view
(``PositionEnv``, ``AttitudeEnv``, ``EndpointEnv``). :func:`register_envs` registers each id with an
``entry_point`` and a ``vector_entry_point``, so ``gymnasium.make_vec(id, num_envs=N)`` returns the native vector
env. Which task has which id, envs and params class: ``ddpg_uav.envs.registry``.
"""

from __future__ import annotations

from ddpg_uav.envs.attitude import AttitudeEnv, AttitudeVectorEnv, attitude_success, heading_error
from ddpg_uav.envs.base import UAVVectorEnv, wrap_angle
from ddpg_uav.envs.endpoint import (
    EndpointEnv,
    EndpointVectorEnv,
    approach_path_length,
    approach_path_potential,
    endpoint_potential,
    endpoint_success,
)
from ddpg_uav.envs.endpoint3d import Endpoint3DEnv, Endpoint3DVectorEnv
from ddpg_uav.envs.params import (
    AttitudeParams,
    Endpoint3DParams,
    EndpointParams,
    EndpointPotential,
    FlightParams,
    Position3DParams,
    PositionParams,
    RewardForm,
    Turbulence,
    TurnModel,
)
from ddpg_uav.envs.position import PositionEnv, PositionVectorEnv, distance_and_bearing, position_success
from ddpg_uav.envs.position3d import Position3DEnv, Position3DVectorEnv
from ddpg_uav.envs.registry import ENV_IDS, VECTOR_ENVS, register_envs
from ddpg_uav.envs.rewards import attitude_reward, position_reward, potential_shaping, terminal_reward
from ddpg_uav.envs.single import UAVEnv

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
    "Position3DParams",
    "Endpoint3DParams",
    "Position3DVectorEnv",
    "Position3DEnv",
    "Endpoint3DVectorEnv",
    "Endpoint3DEnv",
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
