"""The ``make_*`` factories that wire a run (TorchRL's style): envs, replay buffer, n-step collector, agent,
exploration noise, and the update's thread count."""

from __future__ import annotations

from typing import Any, Optional, Union

import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import VectorEnv

from ddpg_uav.agent.buffer import ReplayBuffer
from ddpg_uav.agent.ddpg import DDPG, AgentConfig, NoiseKind
from ddpg_uav.agent.fast.threads import ThreadChoice, ThreadTuner, choose_threads
from ddpg_uav.agent.noise import GaussianNoise, OrnsteinUhlenbeckNoise
from ddpg_uav.agent.nstep import NStepCollector
from ddpg_uav.config import TrainConfig
from ddpg_uav.errors import ConfigError
from ddpg_uav.tasks import Task

Noise = Union[OrnsteinUhlenbeckNoise, GaussianNoise]


def make_envs(task: Task, num_envs: int) -> VectorEnv:
    return task.make_vector_env(num_envs)


def make_buffer(agent_cfg: AgentConfig, obs_dim: int, action_dim: int, device: torch.device, seed: int) -> ReplayBuffer:
    return ReplayBuffer(
        agent_cfg.buffer_size, obs_dim, action_dim, device, seed=seed, n_step=agent_cfg.extras.n_steps > 1
    )


def make_nstep(agent_cfg: AgentConfig, num_envs: int, obs_dim: int, action_dim: int) -> Optional[NStepCollector]:
    """The n-step return collector of ``agent.extras.n_steps`` > 1; None for DDPG's one-step transitions."""
    if agent_cfg.extras.n_steps == 1:
        return None
    return NStepCollector(agent_cfg.extras.n_steps, agent_cfg.gamma, num_envs, obs_dim, action_dim)


def make_agent(
    agent_cfg: AgentConfig,
    obs_dim: int,
    action_dim: int,
    device: torch.device,
    seed: int,
    mirror: Optional[tuple[np.ndarray, np.ndarray]] = None,
) -> DDPG:
    """The agent of Table 1; ``mirror``, the task's mirror signs, shapes a symmetric actor
    (agent.extras.symmetric_actor)."""
    return DDPG(obs_dim, action_dim, agent_cfg, device, seed=seed, mirror=mirror)


def make_noise(agent_cfg: AgentConfig, num_envs: int, action_dim: int, dt: float, seed: int) -> Noise:
    """Eq. (24)'s N(t): one OU process per env (its dt the decision cycle unless ``agent.noise_dt``), or Gaussian."""
    rng = np.random.default_rng(seed)
    if agent_cfg.noise == NoiseKind.OU:
        noise_dt = agent_cfg.noise_dt if agent_cfg.noise_dt is not None else dt
        return OrnsteinUhlenbeckNoise(
            num_envs, action_dim, agent_cfg.noise_theta, agent_cfg.noise_sigma, agent_cfg.noise_mu, noise_dt, rng
        )
    return GaussianNoise(num_envs, action_dim, agent_cfg.noise_sigma, rng)


def box(space: Any, kind: str) -> spaces.Box:
    """The env's single-env space if it is a Box (DDPG's continuous spaces), else a one-line ConfigError."""
    if not isinstance(space, spaces.Box):
        raise ConfigError(f"the env's {kind} space is {type(space).__name__}; DDPG needs a Box {kind} space")
    return space


def make_threads(
    tc: TrainConfig, device: torch.device, update_cost: float
) -> tuple[Optional[ThreadChoice], Optional[ThreadTuner]]:
    """torch's thread count for the run (``train.torch_threads``; set here and printed), and the tuner that
    measures the candidates between the rule's count and every usable CPU where the rule keeps one free (CPU
    only: on CUDA the update's time is not the host's)."""
    threads = choose_threads(tc.torch_threads, update_cost)
    if threads is None:
        return None, None
    torch.set_num_threads(threads.threads)
    candidates = threads.candidates if device.type == "cpu" else ()
    shown = "-".join(str(c) for c in candidates) if len(candidates) > 1 else str(threads.threads)
    reason = threads.reason
    if threads.candidates and not candidates:
        reason += f"; not measured: the updates run on {device.type}"
    print(f"torch threads: {shown} ({reason})", flush=True)
    return threads, ThreadTuner(candidates, torch.set_num_threads) if len(candidates) > 1 else None
