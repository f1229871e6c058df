"""The 3-D endpoint task (ddpg_uav/envs/endpoint3d.py), UAVEndpoint3D-v0."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ddpg_uav  # noqa: F401  (registers the ids)
from ddpg_uav.envs.endpoint3d import Endpoint3DEnv, Endpoint3DVectorEnv
from ddpg_uav.envs.params import Endpoint3DParams


def test_both_checkers_pass() -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(gym.make("UAVEndpoint3D-v0").unwrapped)
    sb3_check_env(Endpoint3DEnv())
    assert isinstance(gym.make_vec("UAVEndpoint3D-v0", num_envs=2), Endpoint3DVectorEnv)


def test_success_needs_the_sphere_and_the_heading() -> None:
    env = Endpoint3DVectorEnv(2)
    start = [[200.0, 0.0, 0.0, 25e3, 2500.0, 25e3]] * 2
    target = [[25510.0, 2500.0, 25e3, 0.0], [25510.0, 2500.0, 25e3, math.radians(30)]]
    obs, info = env.reset(seed=0, options={"state": start, "target": target})
    assert info["target"].shape == (2, 4) and info["heading_error"][1] == pytest.approx(math.radians(30))
    assert obs.shape == (2, 7) and obs[1, 2] == pytest.approx(30 / 180, rel=1e-6)
    _, reward, terminated, _, info = env.step(np.zeros((2, 2)))
    assert terminated.tolist() == [True, False] and info["success"].tolist() == [True, False]
    assert info["distance"][1] == pytest.approx(490.0)


def test_starts_draw_the_target_heading_after_the_start() -> None:
    env = Endpoint3DVectorEnv(500)
    _, info = env.reset(seed=5)
    heading = info["target"][:, 3]
    assert (heading >= -math.pi).all() and (heading < math.pi).all() and heading.std() > 1.5
    height = info["target"][:, 1] - info["state"][:, 4]
    assert np.abs(height).max() <= 2000 and (info["target"][:, :3] == [25e3, 2500.0, 25e3]).all()


def test_state_dict_resumes_exactly() -> None:
    env = Endpoint3DVectorEnv(3)
    env.reset(seed=11)
    rng = np.random.default_rng(0)
    for _ in range(20):
        env.step(rng.uniform(-1, 1, (3, 2)))
    other = Endpoint3DVectorEnv(3)
    other.load_state_dict(env.state_dict())
    for a in rng.uniform(-1, 1, (200, 3, 2)):
        first, second = env.step(a), other.step(a)
        assert all(np.array_equal(x, y) for x, y in zip(first[:4], second[:4]))


def test_bad_params_and_targets_get_one_line_errors() -> None:
    with pytest.raises(ValueError, match="heading_tolerance must be in"):
        Endpoint3DParams(heading_tolerance=0.0)
    env = Endpoint3DVectorEnv(1)
    with pytest.raises(ValueError, match=r"\[x, y, z, psi_T\] with \(x, y, z\) inside the arena"):
        env.reset(options={"target": [25e3, 6000.0, 25e3, 0.0]})
