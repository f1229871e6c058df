"""The paper-style figures plot the paper's own reward terms: the same numbers the env computes."""

from __future__ import annotations

import numpy as np
import pytest

from ddpg_uav.config import AttitudeTaskConfig, PositionTaskConfig
from ddpg_uav.envs.params import RewardForm
from ddpg_uav.envs.registry import task_params
from ddpg_uav.evaluation import plotting
from ddpg_uav.evaluation.episodes import run_episodes


def _random_policy(seed: int):
    """Actions spread over the whole box and beyond it (the env clips them): abs(a) in [0, 1.2]."""
    rng = np.random.default_rng(seed)
    return lambda obs: rng.uniform(-1.2, 1.2, size=(len(obs), 1)).astype(np.float32)


def test_plotted_eq11_curve_is_the_envs_eq11_term() -> None:
    # reward=paper pays eq. (11) on the state after each decision; on a truncated episode that is all it pays
    task = PositionTaskConfig(reward=RewardForm.PAPER, max_steps=40)
    results = run_episodes(_random_policy(0), task, episodes=4, seed=5, num_envs=4, record=4)
    params = task_params(task)
    assert all(not traj.success for traj in results.trajectories)
    for traj in results.trajectories:
        assert np.ptp(np.abs(traj.actions)) > 0.5  # the overload term really varies along the flight
        plotted = plotting.paper_position_reward(traj, params)
        # the last decision also pays eq. (14) only if it terminated: truncated here, so every step compares
        np.testing.assert_allclose(plotted, traj.rewards, rtol=0, atol=1e-12)


def test_plotted_eq13_curve_is_the_envs_eq13_term() -> None:
    task = AttitudeTaskConfig(reward=RewardForm.PAPER, max_steps=30)
    slow = lambda obs: np.full((len(obs), 1), 0.01, np.float32)  # noqa: E731  (turns too slowly to succeed)
    results = run_episodes(slow, task, episodes=3, seed=2, num_envs=3, record=3)
    for traj in results.trajectories:
        if traj.success:
            pytest.skip("a start within one slow turn of the target")
        np.testing.assert_allclose(plotting.paper_attitude_reward(traj), traj.rewards, rtol=0, atol=1e-12)
