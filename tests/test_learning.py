"""DDPG learns: the attitude task reaches >= 90% success on held-out starts after a small budget.

This is the one learning test CI can afford (about 15-30 s on 2 cores): 4000 transitions from 8 envs side by
side, 1000 gradient updates, tiny networks, a fixed seed. Evaluation runs a = mu(s) (eq. 25) on 200 starts
drawn from seeds disjoint from training (``seed + eval.seed_offset``).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from ddpg_uav.config import validate
from ddpg_uav.training.loop import train

pytestmark = pytest.mark.slow  # minutes: make test-fast skips this module

BUDGET = [
    "task=attitude",
    "seed=0",
    "train.total_steps=4000",
    "train.num_envs=8",
    "train.updates_per_step=2",
    "train.learning_starts=500",
    "agent.batch_size=64",
    "agent.hidden_sizes=[32,32]",
    "agent.actor_lr=1e-3",
    "agent.critic_lr=1e-3",
    "agent.noise=gaussian",
    "agent.noise_sigma=0.1",
    "train.torch_threads=1",
    "train.progress=false",
    "train.eval_every=100000",
    "train.checkpoint_every=100000",
    "eval.episodes=200",
    "eval.num_envs=200",
    "eval.figures=false",
]


def test_attitude_task_is_learned(compose_config, tmp_path: Path) -> None:
    summary = train(validate(compose_config(*BUDGET)), tmp_path)
    metrics = summary.final_metrics
    assert metrics["episodes"] == 200
    assert metrics["success_rate"] >= 0.90, metrics
    # successful episodes end within the 3 degree tolerance (eq. 12)
    assert metrics["final_error_median"] <= 0.0524
