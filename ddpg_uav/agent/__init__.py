"""DDPG components (paper section 3): networks, replay buffer (eq. 22), noise (eq. 24), updates (eqs. 18-23).

``ddpg.py`` is the paper's DDPG with its autograd update, ``hyperparams.py`` its configuration, ``extras.py`` the
research extras' loss terms; ``fast/`` holds the speed paths (the hand-derived update strategy, oneDNN products,
the fused Adam step, bfloat16, thread choice), the same maths.
"""

from ddpg_uav.agent.buffer import NStepReplayBatch, ReplayBatch, ReplayBuffer
from ddpg_uav.agent.ddpg import (
    DDPG,
    AutogradUpdate,
    UpdateMetrics,
    UpdateStrategy,
    actor_loss,
    critic_loss,
    soft_update_,
    td_target,
)
from ddpg_uav.agent.hyperparams import AgentConfig, NoiseKind, ResearchExtras, resolve_device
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
    "AutogradUpdate",
    "Critic",
    "GaussianNoise",
    "NStepBatch",
    "NStepCollector",
    "NStepReplayBatch",
    "NoiseKind",
    "OrnsteinUhlenbeckNoise",
    "ReplayBatch",
    "ReplayBuffer",
    "ResearchExtras",
    "UpdateMetrics",
    "UpdateStrategy",
    "actor_loss",
    "check_bounds",
    "critic_loss",
    "resolve_device",
    "scale_action",
    "soft_update_",
    "td_target",
    "unscale_action",
]
