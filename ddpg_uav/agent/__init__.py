"""DDPG components (paper section 3): networks, replay buffer (eq. 22), noise (eq. 24), updates (eqs. 18-23)."""

from ddpg_uav.agent.buffer import NStepReplayBatch, ReplayBatch, ReplayBuffer
from ddpg_uav.agent.ddpg import (
    DDPG,
    AgentConfig,
    NoiseKind,
    UpdateMetrics,
    actor_loss,
    critic_loss,
    resolve_device,
    soft_update_,
    td_target,
)
from ddpg_uav.agent.networks import ActionInput, Activation, Actor, Critic
from ddpg_uav.agent.noise import GaussianNoise, OrnsteinUhlenbeckNoise
from ddpg_uav.agent.nstep import NStepBatch, NStepCollector
from ddpg_uav.agent.scaling import check_bounds, scale_action, unscale_action

__all__ = [
    "DDPG",
    "ActionInput",
    "Activation",
    "Actor",
    "AgentConfig",
    "Critic",
    "GaussianNoise",
    "NStepBatch",
    "NStepCollector",
    "NStepReplayBatch",
    "NoiseKind",
    "OrnsteinUhlenbeckNoise",
    "ReplayBatch",
    "ReplayBuffer",
    "UpdateMetrics",
    "actor_loss",
    "check_bounds",
    "critic_loss",
    "resolve_device",
    "scale_action",
    "soft_update_",
    "td_target",
    "unscale_action",
]
