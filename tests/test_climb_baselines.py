"""The 3-D tasks' baselines (ddpg_uav/reference/climb_baselines.py)."""

from __future__ import annotations

import numpy as np
import pytest

from ddpg_uav.envs.position3d import Position3DVectorEnv
from ddpg_uav.reference.climb_baselines import ClimbPursuit, ReferenceFollower, fly_episodes, interval_actions
from ddpg_uav.reference.optimal_control import ReferenceSolution


def test_pursuit_reaches_the_sphere_from_every_start() -> None:
    env = Position3DVectorEnv(16)
    _, info = env.reset(seed=3)
    result = fly_episodes(Position3DVectorEnv(16), ClimbPursuit(env.params), info["state"], info["target"])
    assert result["success"].all() and np.isfinite(result["time"]).all()


def test_interval_actions_are_the_time_weighted_means_of_the_intervals_a_decision_spans() -> None:
    controls = np.array([[1.0, 0.5], [-1.0, 0.0], [0.25, -1.0]])
    solution = ReferenceSolution(0.36, np.zeros((4, 6)), controls, "LSL", 1, 1)  # intervals of 0.12 s
    actions = interval_actions(solution, 0.1, 6)
    np.testing.assert_allclose(actions[0], controls[0])
    np.testing.assert_allclose(actions[1], (0.02 * controls[0] + 0.08 * controls[1]) / 0.1)
    np.testing.assert_allclose(actions[3], controls[2])  # the last decision: the part of it the path covers
    assert np.isnan(actions[4:]).all() and np.isfinite(actions[:4]).all()


def test_the_follower_flies_its_plan_then_pursues() -> None:
    env = Position3DVectorEnv(1)
    plan = ReferenceSolution(0.2, np.zeros((2, 6)), np.array([[1.0, 1.0]]), "LSL", 1, 1)
    follower = ReferenceFollower(env.params, [plan], 5)
    obs = np.zeros((1, 6), dtype=np.float32)
    obs[0, 1] = 0.5
    assert follower(obs).tolist() == [[1.0, 1.0]] and follower(obs).tolist() == [[1.0, 1.0]]
    assert follower(obs)[0, 0] == pytest.approx(-1.0)  # pursuit: the target on the left, a left turn
