"""The 3-D position task and the base of the 3-D tasks (ddpg_uav/envs/position3d.py), UAVPosition3D-v0."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ddpg_uav  # noqa: F401  (registers the ids)
from ddpg_uav.envs.params import Position3DParams
from ddpg_uav.envs.position import PositionVectorEnv
from ddpg_uav.envs.position3d import Position3DEnv, Position3DVectorEnv, sphere_starts


def test_both_checkers_pass() -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(gym.make("UAVPosition3D-v0").unwrapped)
    sb3_check_env(Position3DEnv())
    assert isinstance(gym.make_vec("UAVPosition3D-v0", num_envs=3), Position3DVectorEnv)


def test_level_flight_with_a_v_0_is_the_planar_position_env_bit_for_bit() -> None:
    """The same starts and lateral commands in UAVPosition-v0 and UAVPosition3D-v0 (a_v = 0), 1000 decisions (20 km
    of flight from within 5 km of the centre: no episode ends): the aircraft states are numpy-equal at every step
    (the planar env flies its level-flight kernel)."""
    n, steps = 8, 1000
    rng = np.random.default_rng(3)
    planar = PositionVectorEnv(n, {"max_steps": steps + 1})
    climb = Position3DVectorEnv(n, {"max_steps": steps + 1})
    start = np.column_stack(
        [np.full(n, 200.0), np.zeros(n), rng.uniform(-3, 3, n), rng.uniform(22e3, 28e3, (n, 1)), np.full(n, 2500.0)]
    )
    start = np.column_stack([start, rng.uniform(22e3, 28e3, n)])
    planar.reset(seed=0, options={"state": start, "target": [1000.0, 1000.0]})
    climb.reset(seed=0, options={"state": start, "target": [1000.0, 4900.0, 1000.0]})
    for _ in range(steps):
        a_h = rng.uniform(-1.3, 1.3, (n, 1))
        *_, planar_info = planar.step(a_h)
        *_, climb_info = climb.step(np.column_stack([a_h, np.zeros(n)]))
        assert np.array_equal(planar_info["state"], climb_info["state"])
        assert not planar_info["_final_obs"].any() and not climb_info["_final_obs"].any()
    assert planar._flight.level


def test_starts_lie_in_their_ranges_and_some_need_a_spiral() -> None:
    p = Position3DParams()
    state = sphere_starts(p, np.random.default_rng(0).random((4, 20_000)))
    horizontal = np.hypot(state[3] - 25e3, state[5] - 25e3)
    height = 2500.0 - state[4]
    assert horizontal.min() >= 2000 - 1e-9 and horizontal.max() <= 6000 + 1e-9
    assert np.abs(height).max() <= 2000 and height.min() < -1900 and height.max() > 1900
    assert (state[1] == 0).all() and (state[0] == 200).all()
    # a climb of abs(dy) at theta_max needs a path of abs(dy) / sin(theta_max): longer than the straight line
    assert ((np.abs(height) - p.d_min) / math.sin(p.theta_max) > horizontal + p.d_min).any()


def test_a_v_is_cut_so_theta_stays_inside_theta_max() -> None:
    env = Position3DVectorEnv(2, {"max_steps": 400})
    start = [[200.0, 0.0, 0.0, 25e3, 2500.0, 25e3]] * 2
    env.reset(seed=1, options={"state": start, "target": [1000.0, 2500.0, 1000.0]})
    thetas = []
    for _ in range(120):
        obs, *_, info = env.step([[0.0, 1.0], [0.0, -1.0]])
        thetas.append(info["state"][:, 1])
    thetas_arr = np.array(thetas)
    limit = math.radians(30)
    assert np.abs(thetas_arr).max() <= limit
    np.testing.assert_allclose(thetas_arr[-1], [limit, -limit], rtol=1e-12)
    assert obs[0, 5] == 0.0 and obs[0, 3] == pytest.approx(1.0)  # at the limit a_v = 1 is cut to 0


def test_the_ground_and_the_ceiling_end_an_episode_as_a_failure() -> None:
    env = Position3DVectorEnv(2)
    start = [[200.0, 0.0, 0.0, 25e3, 150.0, 25e3], [200.0, 0.0, 0.0, 25e3, 4850.0, 25e3]]
    env.reset(seed=2, options={"state": start, "target": [40e3, 2500.0, 25e3]})
    ended = np.zeros(2, dtype=bool)
    for _ in range(100):
        _, reward, terminated, truncated, info = env.step([[0.0, -1.0], [0.0, 1.0]])
        assert not (info["success"] & terminated).any() and not truncated.any()
        if terminated.any():
            assert (reward[terminated] < -0.5).all()
        ended |= terminated
        if ended.all():
            break
    assert ended.all()


def test_success_is_the_sphere_and_info_carries_state_and_target() -> None:
    env = Position3DEnv()
    obs, info = env.reset(
        seed=0, options={"state": [200.0, 0.0, 0.0, 25e3, 2600.0, 25e3], "target": [25530.0, 2600, 25e3]}
    )
    assert info["target"].tolist() == [25530.0, 2600.0, 25e3] and info["state"].shape == (6,)
    assert obs[1] == pytest.approx(0.0) and obs[2] == pytest.approx(0.0)
    _, reward, terminated, _, info = env.step(np.array([0.0, 0.0]))
    assert not terminated and info["distance"] == pytest.approx(510.0)
    _, reward, terminated, _, info = env.step(np.array([0.0, 0.0]))
    assert terminated and info["success"]
    phi_before = 0.5 * (16_000 - 510.0) / 16_000 + 0.5  # eq. (11) at the state before, no lateral overload
    assert reward == pytest.approx(1.0 - phi_before)  # eq. (14) + 0.99 * 0 - Phi(s)


def test_state_dict_resumes_exactly() -> None:
    env = Position3DVectorEnv(5)
    env.reset(seed=7)
    rng = np.random.default_rng(0)
    for _ in range(30):
        env.step(rng.uniform(-1, 1, (5, 2)))
    saved = env.state_dict()
    other = Position3DVectorEnv(5)
    other.load_state_dict(saved)
    actions = rng.uniform(-1, 1, (300, 5, 2))
    for a in actions:
        first, second = env.step(a), other.step(a)
        for x, y in zip(first[:4], second[:4]):
            assert np.array_equal(x, y)
        assert np.array_equal(first[4]["state"], second[4]["state"])


def test_the_mirror_image_of_a_flight_is_a_flight() -> None:
    env, mirror = Position3DVectorEnv(1), Position3DVectorEnv(1)
    start = np.array([200.0, 0.0, 0.4, 23e3, 1500.0, 24e3])
    mirrored = start * [1, 1, -1, 1, 1, 1]
    mirrored[5] = 50e3 - start[5]  # reflected through the plane z = 25 km (north-up, through the target)
    obs, _ = env.reset(seed=0, options={"state": start})
    mirror_obs, _ = mirror.reset(seed=0, options={"state": mirrored})
    obs_signs, action_signs = Position3DVectorEnv.mirror_signs
    rng = np.random.default_rng(1)
    for _ in range(100):
        a = rng.uniform(-1, 1, (1, 2))
        obs, *_ = env.step(a)
        mirror_obs, *_ = mirror.step(a * np.array(action_signs))
        np.testing.assert_allclose(mirror_obs, obs * np.array(obs_signs), atol=1e-5)


def test_bad_input_gets_a_one_line_error() -> None:
    env = Position3DVectorEnv(2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 2\)"):
        env.step(np.zeros((2, 1)))
    with pytest.raises(ValueError, match="actions must be finite"):
        env.step([[0.0, np.nan], [0.0, 0.0]])
    with pytest.raises(ValueError, match=r"options\['target'\] must have shape"):
        env.reset(options={"target": [1.0, 2.0]})
    with pytest.raises(ValueError, match="nv_max must be a finite number > 0"):
        Position3DParams(nv_max=0.0)
    with pytest.raises(ValueError, match="theta_max must be in"):
        Position3DParams(theta_max=2.0)
    with pytest.raises(ValueError, match="turn_model must be coordinated"):
        Position3DParams(turn_model="paper")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="altitude_difference_max must be"):
        Position3DParams(altitude_difference_max=2500.0)
    with pytest.raises(ValueError, match=r"action must have shape \(2,\)"):
        one = Position3DEnv()
        one.reset(seed=0)
        one.step(np.zeros(1))
