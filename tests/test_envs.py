"""The two task envs (ddpg_uav/envs): spaces, eqs. (7), (9)-(14), episode ends, autoreset, seeding, checker."""

from __future__ import annotations

import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

from ddpg_uav.bench.env import python_loop_attitude_step, python_loop_position_step
from ddpg_uav.envs import (
    AttitudeEnv,
    AttitudeParams,
    AttitudeVectorEnv,
    EndpointEnv,
    EndpointParams,
    EndpointVectorEnv,
    PositionEnv,
    PositionParams,
    PositionVectorEnv,
    RewardForm,
    TurnModel,
    attitude_reward,
    attitude_success,
    distance_and_bearing,
    heading_error,
    position_reward,
    position_success,
    potential_shaping,
    register_envs,
    terminal_reward,
    wrap_angle,
)

register_envs()

CX = CZ = 25_000.0  # arena centre = default target
H = 2_500.0  # mid-height


def _state(x: float, z: float, psi: float, v: float = 200.0) -> list[float]:
    return [v, 0.0, psi, x, H, z]


def _toward(obs: np.ndarray, column: int, params: Any) -> np.ndarray:
    """Turn towards the goal as fast as allowed, without overshooting: Na = -delta / (rate dt), saturated."""
    step_turn = params.max_turn_rate * params.dt
    return np.clip(-obs[:, column : column + 1] * math.pi / step_turn, -1.0, 1.0).astype(np.float32)


def _discounted(rewards: list[float], gamma: float = 0.99) -> float:
    return float(sum(r * gamma**t for t, r in enumerate(rewards)))


# ---- registration, spaces, checker ---------------------------------------------------------------------------


@pytest.mark.parametrize("env_id", ["UAVPosition-v0", "UAVAttitude-v0", "UAVEndpoint-v0"])
@pytest.mark.parametrize("params", [None, {"step_turn_obs": True}])
def test_gymnasium_env_checker_passes_without_warnings(env_id: str, params: Any) -> None:
    env = gym.make(env_id, params=params)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []
    env.close()


@pytest.mark.parametrize(
    ("env_id", "vector_type", "single_type", "obs_dim"),
    [
        ("UAVPosition-v0", PositionVectorEnv, PositionEnv, 3),
        ("UAVAttitude-v0", AttitudeVectorEnv, AttitudeEnv, 1),
        ("UAVEndpoint-v0", EndpointVectorEnv, EndpointEnv, 4),
    ],
)
def test_make_vec_returns_the_native_vector_env(
    env_id: str, vector_type: type, single_type: type, obs_dim: int
) -> None:
    params = vector_type.params_type(speed=150.0)
    env = gym.make_vec(env_id, num_envs=7, params=params)
    assert type(env) is vector_type and env.num_envs == 7
    assert env.unwrapped.params is params
    assert env.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert env.single_action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert env.action_space.shape == (7, 1) and env.observation_space.shape == (7, obs_dim)
    assert env.single_observation_space.dtype == np.float32
    space = env.single_observation_space
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    single = gym.make(env_id, params=params)
    assert type(single.unwrapped) is single_type and single.unwrapped.params is params
    assert single.observation_space == env.single_observation_space
    env.close()
    single.close()


def test_bad_params_raise_at_construction() -> None:
    bad = [
        (PositionParams, {"dt": 0.0}, "dt must be"),
        (PositionParams, {"speed": -1.0}, "speed must be"),
        (PositionParams, {"max_steps": 0}, "max_steps must be"),
        (PositionParams, {"substeps": 1.5}, "substeps must be"),
        (PositionParams, {"na_max": math.inf}, "na_max must be"),
        (PositionParams, {"w_distance": 2.0}, "w_distance must be"),
        (PositionParams, {"start_distance_min": 400.0}, "start_distance_min must be"),
        (PositionParams, {"start_distance_max": 1000.0}, "start_distance_max must be"),
        (PositionParams, {"start_distance_max": 30_000.0}, "start_distance_max must be"),
        (PositionParams, {"turn_model": "banked"}, "turn_model must be"),
        (PositionParams, {"shaping_gamma": 1.5}, "shaping_gamma must be"),
        (AttitudeParams, {"heading_tolerance": 0.0}, "heading_tolerance must be"),
        (AttitudeParams, {"reward": "dense"}, "reward must be"),
    ]
    for kind, kwargs, message in bad:
        with pytest.raises(ValueError, match=message):
            kind(**kwargs)
    with pytest.raises(ValueError, match="num_envs must be"):
        PositionVectorEnv(0)
    with pytest.raises(ValueError, match="no fields"):
        PositionVectorEnv(2, params={"name": "position"})
    with pytest.raises(ValueError, match="render_mode must be None"):
        PositionEnv(render_mode="rgb")  # rendering itself: tests/test_render.py
    assert PositionParams(turn_model="paper", reward="paper").turn_model is TurnModel.PAPER
    assert PositionVectorEnv(2, params={"speed": 120.0}).params == PositionParams(speed=120.0)


def test_defaults_are_the_stated_choices() -> None:
    p = PositionParams()
    assert (p.speed, p.na_max, p.dt, p.max_steps, p.substeps) == (200.0, 4.0, 0.1, 500, 1)
    assert (p.arena_x, p.arena_z, p.arena_height) == (50_000.0, 50_000.0, 5_000.0)
    assert (p.d_min, p.d_max, p.w_distance, p.w_overload) == (500.0, 10_000.0, 0.5, 0.5)
    assert (p.start_distance_min, p.start_distance_max) == (2_000.0, 6_000.0)
    assert p.turn_model is TurnModel.COORDINATED and p.reward is RewardForm.SHAPED and p.shaping_gamma == 0.99
    assert p.turn_radius == pytest.approx(1019.37, abs=0.01) and p.episode_distance == pytest.approx(10_000.0)
    assert AttitudeParams().heading_tolerance == pytest.approx(math.radians(3.0))


# ---- eq. (7), (9), (10), (12): geometry ------------------------------------------------------------------------


def test_signed_bearing_is_positive_for_a_target_on_the_left() -> None:
    # heading north (psi = 0): west (-z) is on the left, east (+z) on the right
    def bearing(tx: float, tz: float) -> tuple[float, float]:
        d, b = distance_and_bearing(*(np.array([v]) for v in (0.0, 0.0, tx, tz, 0.0)))
        return float(d[0]), float(b[0])

    (d, left), (_, right), (_, ahead) = bearing(0.0, -1000.0), bearing(0.0, 1000.0), bearing(500.0, 0.0)
    assert d == pytest.approx(1000.0)
    assert left == pytest.approx(math.pi / 2) and right == pytest.approx(-math.pi / 2) and ahead == 0.0
    # and through the env: a target on the left gives obs[1] = +0.5, so the toward action is negative (left)
    env = PositionVectorEnv(2)
    obs, _ = env.reset(seed=0, options={"state": [_state(CX, CZ + 3000.0, 0.0), _state(CX, CZ - 3000.0, 0.0)]})
    np.testing.assert_allclose(obs[:, 1], [0.5, -0.5], atol=1e-7)
    assert _toward(obs, 1, env.params)[0, 0] < 0 < _toward(obs, 1, env.params)[1, 0]


def test_bearing_magnitude_is_the_papers_arccos() -> None:
    rng = np.random.default_rng(3)
    x, z, tx, tz = rng.uniform(0, 1e4, (4, 1000))
    psi = rng.uniform(-10.0, 10.0, 1000)  # integrated headings, not wrapped
    d, bearing = distance_and_bearing(x, z, tx, tz, psi)
    los = np.stack([tx - x, tz - z])
    axis = np.stack([np.cos(psi), -np.sin(psi)])  # (dx, dz) direction of flight, eq. (3)
    arccos = np.arccos(np.clip((axis * los).sum(0) / d, -1.0, 1.0))
    np.testing.assert_allclose(np.abs(bearing), arccos, atol=1e-6)
    assert np.all((bearing >= -math.pi) & (bearing < math.pi))


def test_heading_error_wraps_across_pi() -> None:
    psi_target = np.array([math.pi - 0.01, -math.pi + 0.01, 0.5])
    err = heading_error(psi_target, np.array([-math.pi + 0.01, math.pi - 0.01, 0.5 + 2 * math.pi]))
    np.testing.assert_allclose(err, [-0.02, 0.02, 0.0], atol=1e-12)
    w = wrap_angle(np.array([math.pi, -math.pi, 3 * math.pi, -7.0, 7.0, 1e-17]))
    assert np.all((w >= -math.pi) & (w < math.pi))
    expected = [-math.pi, -math.pi, -math.pi, 2 * math.pi - 7.0, 7.0 - 2 * math.pi, 1e-17]
    np.testing.assert_allclose(w, expected, atol=1e-12)
    assert float(wrap_angle(7.0)) == pytest.approx(7.0 - 2 * math.pi)  # scalars too


def test_end_conditions_eq10_and_eq12() -> None:
    np.testing.assert_array_equal(position_success(np.array([499.0, 500.0, 501.0]), 500.0), [True, True, False])
    tol = math.radians(3.0)
    np.testing.assert_array_equal(attitude_success(np.array([-tol, 0.9 * tol, 1.1 * tol]), tol), [True, True, False])


# ---- eq. (11), (13), (14) and the shaping ------------------------------------------------------------------------


def test_reward_equations_on_hand_built_values() -> None:
    # eq. (11): 0.5 (10000 - 2000)/10000 + 0.5 (4 - 2)/4 = 0.4 + 0.25
    r11 = position_reward(np.array([2000.0, 10_000.0, 0.0]), np.array([2.0, 4.0, 0.0]), 10_000.0, 4.0, 0.5, 0.5)
    np.testing.assert_allclose(r11, [0.65, 0.0, 1.0])
    r13 = attitude_reward(np.array([math.pi / 2, -math.pi / 4, 0.0, -math.pi]))
    np.testing.assert_allclose(r13, [0.5, 0.75, 1.0, 0.0])
    np.testing.assert_array_equal(terminal_reward(np.array([True, False])), [1.0, -1.0])
    np.testing.assert_allclose(potential_shaping(np.array([0.5]), np.array([0.6]), 0.99), [0.99 * 0.6 - 0.5])
    np.testing.assert_allclose(potential_shaping(np.array([0.5]), np.array([0.6]), 0.99, next_terminal=True), [-0.5])


@pytest.mark.parametrize("form", [RewardForm.SHAPED, RewardForm.PAPER])
def test_env_pays_eq11_as_potential_or_as_printed(form: RewardForm) -> None:
    params = PositionParams(reward=form)
    env = PositionVectorEnv(1, params)
    obs0, info0 = env.reset(options={"state": _state(CX + 3000.0, CZ, 1.0)})
    obs1, reward, terminated, truncated, info1 = env.step(np.array([[0.5]], dtype=np.float32))
    phi0 = position_reward(info0["distance"], np.zeros(1), 10_000.0, 4.0, 0.5, 0.5)
    phi1 = position_reward(info1["distance"], np.array([2.0]), 10_000.0, 4.0, 0.5, 0.5)
    expected = 0.99 * phi1 - phi0 if form is RewardForm.SHAPED else phi1
    np.testing.assert_allclose(reward, expected, rtol=1e-12)
    # observation normalisation: [D / d_max, bearing / pi, |Na| / na_max]
    np.testing.assert_allclose(obs1[0, [0, 2]], [info1["distance"][0] / 10_000.0, 0.5], rtol=1e-6)
    assert not terminated[0] and not truncated[0]


# ---- episode ends ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("form", [RewardForm.SHAPED, RewardForm.PAPER])
def test_success_and_leaving_the_arena_terminate_with_eq14(form: RewardForm) -> None:
    env = PositionVectorEnv(2, PositionParams(reward=form))
    starts = [
        _state(CX + 510.0, CZ, math.pi),  # 510 m north of the target heading south: in the ring next step
        _state(50_000.0 - 5.0, CZ, 0.0),  # 5 m from the north edge heading north: out next step
    ]
    _, info0 = env.reset(seed=1, options={"state": starts})
    obs, reward, terminated, truncated, info = env.step(np.zeros((2, 1), dtype=np.float32))
    np.testing.assert_array_equal(terminated, [True, True])
    np.testing.assert_array_equal(truncated, [False, False])
    np.testing.assert_array_equal(info["success"], [True, False])
    phi0 = position_reward(info0["distance"], np.zeros(2), 10_000.0, 4.0, 0.5, 0.5)
    phi1 = position_reward(info["distance"], np.zeros(2), 10_000.0, 4.0, 0.5, 0.5)
    ending = np.array([1.0, -1.0])
    expected = ending - phi0 if form is RewardForm.SHAPED else ending + phi1  # Phi(terminal) = 0 when shaped
    np.testing.assert_allclose(reward, expected, rtol=1e-12)
    assert info["distance"][0] <= 500.0 and info["state"][1, 3] > 50_000.0  # the outcome, before the reset
    assert env.single_observation_space.contains(info["final_obs"][1])


def test_time_limit_truncates_and_never_terminates() -> None:
    env = PositionVectorEnv(3, PositionParams(max_steps=4))
    env.reset(seed=2)
    for step in range(1, 9):
        _, _, terminated, truncated, info = env.step(np.zeros((3, 1), dtype=np.float32))
        assert not terminated.any()
        assert truncated.all() == (step % 4 == 0) and truncated.any() == (step % 4 == 0)
        assert not (terminated & truncated).any()
        np.testing.assert_array_equal(info["_final_obs"], truncated)


@pytest.mark.parametrize(
    "env_type,params_type",
    [(PositionEnv, PositionParams), (AttitudeEnv, AttitudeParams), (EndpointEnv, EndpointParams)],
)
def test_single_env_refuses_to_step_an_ended_episode(env_type: type, params_type: type) -> None:
    """As a gymnasium.Env: once an episode terminated or was truncated, step() needs a reset() first."""
    env = env_type(params_type(max_steps=3))
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(1, dtype=np.float32))
    env.reset(seed=0)
    for _ in range(3):
        _, _, terminated, truncated, _ = env.step(np.zeros(1, dtype=np.float32))
    assert truncated and not terminated
    with pytest.raises(ResetNeeded, match="call reset"):
        env.step(np.zeros(1, dtype=np.float32))
    env.reset(seed=1)
    env.step(np.zeros(1, dtype=np.float32))  # a new episode steps again


def test_same_step_autoreset_gives_the_true_final_observation() -> None:
    env = PositionVectorEnv(2)
    env.reset(seed=3, options={"state": [_state(CX + 510.0, CZ, math.pi), _state(CX + 4000.0, CZ, 0.0)]})
    obs, _, terminated, _, info = env.step(np.zeros((2, 1), dtype=np.float32))
    assert terminated[0] and not terminated[1]
    np.testing.assert_array_equal(info["_final_obs"], [True, False])
    assert info["final_obs"][0, 0] <= 0.05  # reached the ring: D / d_max <= 500 / 10000
    assert 0.2 <= obs[0, 0] <= 0.6 and obs[0, 2] == 0.0  # a new start, 2-6 km out, no action yet
    np.testing.assert_array_equal(info["final_obs"][1], obs[1])
    # the next step continues from the new start, not from the ring
    _, _, terminated, _, info = env.step(np.zeros((2, 1), dtype=np.float32))
    assert not terminated.any() and info["distance"][0] > 1900.0


def test_info_keys_shapes_and_dtypes() -> None:
    cases = ((PositionVectorEnv(5), "distance", (5, 2)), (AttitudeVectorEnv(5), "heading_error", (5,)))
    for env, key, target_shape in cases:
        obs, info = env.reset(seed=0)
        _, reward, terminated, truncated, info_step = env.step(np.zeros((5, 1), dtype=np.float32))
        assert set(info) == set(info_step) == {"final_obs", "_final_obs", "success", key, "state", "target"}
        for i in (info, info_step):
            assert i["final_obs"].dtype == np.float32 and i["final_obs"].shape == obs.shape
            assert i["_final_obs"].dtype == bool and i["success"].dtype == bool and i["success"].shape == (5,)
            assert i[key].dtype == np.float64 and i[key].shape == (5,)
            assert i["state"].dtype == np.float64 and i["state"].shape == (5, 6) and i["state"].flags.c_contiguous
            assert i["target"].shape == target_shape
        assert reward.dtype == np.float64 and terminated.dtype == bool and truncated.dtype == bool


def test_actions_nan_and_wrong_shapes_raise_out_of_range_is_clipped() -> None:
    env = PositionVectorEnv(2)
    with pytest.raises(ResetNeeded):
        env.step(np.zeros((2, 1)))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([[0.0], [np.nan]]))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([[np.inf], [0.0]]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2))
    single = PositionEnv()
    single.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        single.step(np.zeros((1, 1)))
    with pytest.raises(ValueError, match="finite"):
        single.step(np.array([np.nan]))
    a, b = PositionVectorEnv(2), PositionVectorEnv(2)
    a.reset(seed=4)
    b.reset(seed=4)
    out_a = a.step(np.array([[5.0], [-7.5]]))
    out_b = b.step(np.array([[1.0], [-1.0]]))
    np.testing.assert_array_equal(out_a[0], out_b[0])
    np.testing.assert_array_equal(out_a[4]["state"], out_b[4]["state"])


def test_reset_options_are_validated() -> None:
    env = PositionVectorEnv(2)
    with pytest.raises(ValueError, match="options keys"):
        env.reset(options={"start": 1})
    with pytest.raises(ValueError, match=r"options\['state'\] must have shape"):
        env.reset(options={"state": np.zeros((3, 6))})
    with pytest.raises(ValueError, match="inside the arena"):
        env.reset(options={"state": _state(-1.0, CZ, 0.0)})
    with pytest.raises(ValueError, match="target"):
        env.reset(options={"target": [1.0, 2.0, 3.0]})
    obs, info = env.reset(options={"state": _state(CX, CZ + 1000.0, 0.0), "target": [CX, CZ]})
    np.testing.assert_allclose(info["distance"], [1000.0, 1000.0])


# ---- starts, seeding, vector vs single --------------------------------------------------------------------------


def test_start_distribution_is_the_stated_one() -> None:
    p = PositionParams()
    _, info = PositionVectorEnv(4000, p).reset(seed=5)
    d = info["distance"]
    assert d.min() >= p.start_distance_min and d.max() <= p.start_distance_max
    assert abs(d.mean() - 4000.0) < 100.0  # uniform in [2, 6] km
    np.testing.assert_array_equal(info["target"], np.tile([CX, CZ], (4000, 1)))
    assert np.all(info["state"][:, 4] == H) and np.all(info["state"][:, 1] == 0.0)
    assert np.all(info["state"][:, 0] == 200.0)
    _, info = AttitudeVectorEnv(4000).reset(seed=5)
    err = np.abs(info["heading_error"])
    assert err.min() > math.radians(3.0) and err.max() <= math.pi and not info["success"].any()
    assert np.all(info["state"][:, 3] == CX) and np.all(info["state"][:, 5] == CZ)


def _rollout(env: Any, seed: int, steps: int, actions_seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(actions_seed)
    obs, info = env.reset(seed=seed)
    out = [obs, info["state"]]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, (env.num_envs, 1)).astype(np.float32))
        out += [obs, reward, terminated, truncated, info["state"]]
    return out


@pytest.mark.parametrize("vector_type", [PositionVectorEnv, AttitudeVectorEnv, EndpointVectorEnv])
def test_same_seed_same_episodes(vector_type: type) -> None:
    # 8 envs, max_steps 20: the 60 steps cross three autoresets, whose starts come from the env's generator
    params = vector_type.params_type(max_steps=20)
    first = _rollout(vector_type(8, params), seed=11, steps=60)
    again = _rollout(vector_type(8, params), seed=11, steps=60)
    other = _rollout(vector_type(8, params), seed=12, steps=60)
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(first[0], other[0])


@pytest.mark.parametrize(
    ("vector_type", "single_type"),
    [(PositionVectorEnv, PositionEnv), (AttitudeVectorEnv, AttitudeEnv), (EndpointVectorEnv, EndpointEnv)],
)
def test_vector_env_agrees_with_single_envs(vector_type: type, single_type: type) -> None:
    params = vector_type.params_type(max_steps=30)
    n = 3
    vec = vector_type(n, params)
    obs, info = vec.reset(seed=21)
    starts, targets = info["state"], info["target"]
    singles = [single_type(params) for _ in range(n)]
    single_obs = [s.reset(options={"state": starts[i], "target": targets[i]})[0] for i, s in enumerate(singles)]
    np.testing.assert_allclose(obs, np.stack(single_obs), rtol=1e-12, atol=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(29):  # up to (not across) the first autoreset
        actions = rng.uniform(-1.2, 1.2, (n, 1)).astype(np.float32)
        obs, reward, terminated, truncated, info = vec.step(actions)
        for i, s in enumerate(singles):
            o, r, te, tr, inf = s.step(actions[i])
            np.testing.assert_allclose(o, obs[i], rtol=1e-12, atol=1e-12)
            assert r == pytest.approx(reward[i], rel=1e-12, abs=1e-12)
            assert (te, tr) == (terminated[i], truncated[i])
            np.testing.assert_allclose(inf["state"], info["state"][i], rtol=1e-12)
    # and with the same seed a one-aircraft vector env and the single env draw the same episodes
    one = vector_type(1, params)
    single = single_type(params)
    o_vec, _ = one.reset(seed=5)
    o_single, _ = single.reset(seed=5)
    np.testing.assert_array_equal(o_vec[0], o_single)


# ---- PAPER-NOTES item 5 and 7: reachable starts, and loitering does not pay when shaped --------------------------


def test_worst_case_start_is_reachable_in_time() -> None:
    # 6 km out pointing straight away: turn-around plus the run back must fit the 500 decisions
    env = PositionVectorEnv(1)
    p = env.params
    obs, _ = env.reset(options={"state": _state(CX + p.start_distance_max, CZ, 0.0)})
    for step in range(1, p.max_steps + 1):  # noqa: B007 (the step that ended it is checked below)
        obs, _, terminated, truncated, info = env.step(_toward(obs, 1, p))
        if terminated[0] or truncated[0]:
            break
    assert info["success"][0] and step <= 0.95 * p.max_steps
    # and from random starts, the same pursuit always gets there
    env = PositionVectorEnv(128)
    obs, _ = env.reset(seed=9)
    done = np.zeros(128, dtype=bool)
    for _ in range(p.max_steps):
        obs, _, terminated, truncated, info = env.step(_toward(obs, 1, p))
        assert not (truncated & ~done).any()
        done |= terminated
    assert done.all()


def _position_loiter_returns(form: RewardForm) -> tuple[float, float, bool, bool]:
    """From 600 m out, on a tangent: enter the ring (pursuit) vs orbit the target at 600 m until truncated.

    A 100 m/s aircraft with na_max 4 turns on 255 m, so it can hold a 600 m orbit just outside the 500 m ring
    (Na = v^2 / (g 600) = 1.7) for the whole episode.
    """
    params = PositionParams(speed=100.0, reward=form)
    start = _state(CX + 600.0, CZ, math.pi / 2, v=100.0)  # north of the target, flying west: target on the left
    orbit = -(100.0**2 / (9.81 * 600.0)) / params.na_max  # steady left turn
    results = []
    for policy in ("enter", "loiter"):
        env = PositionVectorEnv(1, params)
        obs, _ = env.reset(options={"state": start})
        rewards = []
        while True:
            action = _toward(obs, 1, params) if policy == "enter" else np.array([[orbit]], dtype=np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            rewards.append(float(reward[0]))
            if terminated[0] or truncated[0]:
                break
        results.append((_discounted(rewards), bool(info["success"][0]), bool(truncated[0])))
    (enter, entered, _), (loiter, loiter_success, loiter_truncated) = results
    assert entered and not loiter_success and loiter_truncated
    return enter, loiter, entered, loiter_truncated


def test_shaped_position_reward_pays_entering_more_than_loitering() -> None:
    enter, loiter, _, _ = _position_loiter_returns(RewardForm.SHAPED)
    assert enter > loiter


def test_printed_position_reward_pays_loitering_more_than_entering() -> None:
    enter, loiter, _, _ = _position_loiter_returns(RewardForm.PAPER)
    assert loiter > enter


def _attitude_loiter_returns(form: RewardForm) -> tuple[float, float]:
    """Just outside the 3 deg tolerance: turn in (one step) vs fly straight on at that error until truncated."""
    params = AttitudeParams(reward=form)
    start = _state(CX, CZ, 0.0)
    target = params.heading_tolerance + 0.01  # target heading 0.01 rad beyond the tolerance, to the left
    returns = []
    for action in (-1.0, 0.0):  # Na < 0 turns left, towards the target; 0 keeps the error constant
        env = AttitudeVectorEnv(1, params)
        env.reset(options={"state": start, "target": target})
        rewards = []
        while True:
            _, reward, terminated, truncated, info = env.step(np.array([[action]], dtype=np.float32))
            rewards.append(float(reward[0]))
            if terminated[0] or truncated[0]:
                break
        assert bool(info["success"][0]) == (action != 0.0) and bool(truncated[0]) == (action == 0.0)
        returns.append(_discounted(rewards))
    return returns[0], returns[1]


def test_shaped_attitude_reward_pays_entering_more_than_loitering() -> None:
    enter, loiter = _attitude_loiter_returns(RewardForm.SHAPED)
    assert enter > loiter


def test_printed_attitude_reward_pays_loitering_more_than_entering() -> None:
    enter, loiter = _attitude_loiter_returns(RewardForm.PAPER)
    assert loiter > enter


# ---- turn models, bounds, and the independent Python reference -------------------------------------------------


def test_paper_turn_model_never_turns_in_the_env() -> None:
    env = AttitudeVectorEnv(16, AttitudeParams(turn_model=TurnModel.PAPER))
    _, info = env.reset(seed=0)
    psi0 = info["state"][:, 2].copy()
    rng = np.random.default_rng(0)
    for _ in range(30):  # 3 s: no episode can end (no success possible, the arena is 2.5 km away)
        _, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, (16, 1)))
        assert not (terminated | truncated).any()
        np.testing.assert_array_equal(info["state"][:, 2], psi0)  # heading exactly constant
    assert np.abs(info["state"][:, 1]).max() > 0.1  # it pitches instead
    assert not info["success"].any()


@pytest.mark.parametrize("turn_model", [TurnModel.COORDINATED, TurnModel.PAPER])
@pytest.mark.parametrize("vector_type", [PositionVectorEnv, AttitudeVectorEnv, EndpointVectorEnv])
def test_random_rollouts_stay_in_the_observation_space(vector_type: type, turn_model: TurnModel) -> None:
    params = vector_type.params_type(turn_model=turn_model, max_steps=150)
    env = vector_type(64, params)
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(400):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1.5, 1.5, (64, 1)))
        assert env.observation_space.contains(obs) and env.observation_space.contains(info["final_obs"])
        assert np.all(np.isfinite(reward)) and not (terminated & truncated).any()


def test_vector_env_matches_the_per_aircraft_python_loop() -> None:
    # the benchmark's plain-Python step is an independent implementation of the same task step
    n, rng = 6, np.random.default_rng(2)
    env = PositionVectorEnv(n)
    _, info = env.reset(seed=3)
    states, steps = [list(map(float, s)) for s in info["state"]], [0] * n
    phis = list(position_reward(info["distance"], np.zeros(n), 10_000.0, 4.0, 0.5, 0.5))
    for _ in range(40):  # 40 steps = 1.6 km: nobody can reach the ring from >= 2 km, so no resets
        actions = rng.uniform(-1.0, 1.0, (n, 1))
        obs, reward, _, _, info = env.step(actions)
        ref_obs, ref_reward, _, _ = python_loop_position_step(states, phis, steps, actions[:, 0], env.params, rng)
        np.testing.assert_allclose(obs, np.array(ref_obs, dtype=np.float32), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(reward, ref_reward, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(info["state"], np.array(states), rtol=1e-12, atol=1e-9)
    env = AttitudeVectorEnv(n)
    _, info = env.reset(seed=3)
    states, targets, steps = [list(map(float, s)) for s in info["state"]], list(info["target"]), [0] * n
    phis = list(attitude_reward(info["heading_error"]))
    for _ in range(40):
        actions = rng.uniform(-1.0, 1.0, (n, 1))
        obs, reward, terminated, truncated, info = env.step(actions)
        ref = python_loop_attitude_step(states, targets, phis, steps, actions[:, 0], env.params, rng)
        alive = ~info["_final_obs"]  # the loop draws its resets differently; compare until an env ends
        np.testing.assert_allclose(obs[alive], np.array(ref[0], dtype=np.float32)[alive], atol=1e-6)
        np.testing.assert_allclose(reward, ref[1], rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(terminated, ref[2])
        if not alive.all():
            break


@pytest.mark.parametrize(
    "env_id,params",
    [
        ("UAVPosition-v0", {}),
        ("UAVAttitude-v0", {}),
        ("UAVEndpoint-v0", {}),
        ("UAVPosition-v0", {"signed_action_obs": True, "action_rate_cost": 0.01}),
        ("UAVEndpoint-v0", {"signed_action_obs": True, "action_rate_cost": 0.01}),
        ("UAVPosition-v0", {"step_turn_obs": True, "signed_action_obs": True, "action_rate_cost": 0.01}),
        ("UAVAttitude-v0", {"step_turn_obs": True}),
        ("UAVEndpoint-v0", {"step_turn_obs": True}),
        ("UAVPosition-v0", {"step_turn_obs": True, "last_command_obs": False, "w_overload": 0.0}),
        ("UAVEndpoint-v0", {"last_command_obs": False, "w_overload": 0.0, "overload_cost": 0.001}),
    ],
)
def test_mirror_image_of_a_flight_is_a_flight(env_id: str, params: dict[str, Any]) -> None:
    """``mirror_signs_for``: reflect the start (z about the target's z, psi -> -psi; target heading -> -target)
    and negate every action: each observation is the original's times the signs, each reward the same (a
    signed last command changes sign with the action; the cost of changing it is the same)."""
    rng = np.random.default_rng(5)
    n = 8
    env = gym.make_vec(env_id, num_envs=2 * n, params=params or None)
    env.reset(seed=0)
    obs_signs, action_signs = (np.asarray(s) for s in type(env.unwrapped).mirror_signs_for(env.unwrapped.params))
    if params:
        assert obs_signs[-1] == -1.0  # the signed command is the last entry
    start = np.array(
        [
            [200.0, 0.0, rng.uniform(-np.pi, np.pi), rng.uniform(21e3, 29e3), 2500.0, rng.uniform(21e3, 29e3)]
            for _ in range(n)
        ]
    )
    mirror = start.copy()
    mirror[:, 2] = -start[:, 2]
    if env_id == "UAVPosition-v0":
        target = np.full((n, 2), 25_000.0)
        mirror[:, 5] = 2 * target[:, 1] - start[:, 5]
        targets = np.concatenate([target, target])
    elif env_id == "UAVEndpoint-v0":  # the target heading is mirrored with the aircraft
        target = np.stack([np.full(n, 25_000.0), np.full(n, 25_000.0), rng.uniform(-np.pi, np.pi, n)], 1)
        mirror[:, 5] = 2 * target[:, 1] - start[:, 5]
        targets = np.concatenate([target, target * np.array([1.0, 1.0, -1.0])])
    else:
        target = rng.uniform(-np.pi, np.pi, n)
        targets = np.concatenate([target, -target])
    obs, _ = env.reset(options={"state": np.concatenate([start, mirror]), "target": targets})
    np.testing.assert_allclose(obs[n:], obs[:n] * obs_signs, atol=1e-6)
    for _ in range(60):
        action = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        obs, reward, terminated, truncated, _ = env.step(np.concatenate([action, action * action_signs]))
        np.testing.assert_array_equal(terminated[n:], terminated[:n])
        np.testing.assert_array_equal(truncated[n:], truncated[:n])
        np.testing.assert_allclose(reward[n:], reward[:n], rtol=1e-9, atol=1e-12)
        if (terminated | truncated).any():
            break  # the next episodes start at random, unmirrored
        np.testing.assert_allclose(obs[n:], obs[:n] * obs_signs, atol=1e-5)


def test_mirrored_transitions_append_the_mirror_images() -> None:
    from ddpg_uav.tasks import mirrored_transitions

    signs = (np.array([1.0, -1.0, 1.0], np.float32), np.array([-1.0], np.float32))
    obs = np.array([[0.5, 0.25, 0.125]], np.float32)  # binary fractions: exact in float32
    nxt = np.array([[0.375, -0.5, 0.25]], np.float32)
    o, a, r, n2, d = mirrored_transitions(
        obs, np.array([[0.75]], np.float32), np.array([0.1]), nxt, np.array([True]), signs
    )
    np.testing.assert_array_equal(o, [[0.5, 0.25, 0.125], [0.5, -0.25, 0.125]])
    np.testing.assert_array_equal(a, [[0.75], [-0.75]])
    np.testing.assert_array_equal(r, [0.1, 0.1])
    np.testing.assert_array_equal(n2, [[0.375, -0.5, 0.25], [0.375, 0.5, 0.25]])
    np.testing.assert_array_equal(d, [True, True])
    assert o.dtype == np.float32 and a.dtype == np.float32


# ---- steady wind ---------------------------------------------------------------------------------------------


def test_still_air_draws_nothing_more_than_before_wind_existed() -> None:
    """wind_speed 0: the generator advances exactly as the start sampling alone makes it, and the state dict has
    no wind entry, so every still-air stream, start and checkpoint is what it was."""
    env = PositionVectorEnv(4)
    env.reset(seed=11)
    for _ in range(600):  # through autoresets
        env.step(np.full((4, 1), 0.3))
    fresh = PositionVectorEnv(4)
    fresh.reset(seed=11)
    rng, _ = gym.utils.seeding.np_random(11)
    fresh._sample(rng, 4)  # the start draws alone
    assert fresh.get_state()["np_random"] == rng.bit_generator.state
    assert "wind" not in env.get_state()
    windless = PositionVectorEnv(4, params={"wind_speed": 0.0, "wind_direction": 90.0})
    windless.reset(seed=11)
    for _ in range(600):
        windless.step(np.full((4, 1), 0.3))
    assert windless.get_state() == env.get_state()


def test_a_steady_wind_shifts_a_straight_flight_by_wind_times_t() -> None:
    still = PositionVectorEnv(1)
    windy = PositionVectorEnv(1, params={"wind_speed": 10.0, "wind_direction": 270.0})  # from the west
    start = _state(CX - 4_000.0, CZ - 3_000.0, 0.3)
    for env in (still, windy):
        env.reset(seed=0, options={"state": start})
    for _ in range(100):
        _, _, _, _, a = still.step(np.zeros((1, 1)))
        _, _, _, _, b = windy.step(np.zeros((1, 1)))
    shift = b["state"][0] - a["state"][0]
    assert shift[3] == pytest.approx(0.0, abs=1e-9)  # north
    assert shift[5] == pytest.approx(10.0 * 100 * 0.1, abs=1e-9)  # east: the air moves east at 10 m/s
    assert shift[2] == 0.0  # the heading is the aircraft's, not its track


def test_random_wind_per_episode_is_drawn_within_its_range_and_saved_with_the_state() -> None:
    env = PositionVectorEnv(2000, params={"wind_speed": 5.0, "wind_speed_max": 20.0})
    env.reset(seed=3)
    north, east = env._flight.air.wind
    speed = np.hypot(north, east)
    assert speed.min() >= 5.0 - 1e-9 and speed.max() <= 20.0 + 1e-9
    assert abs(speed.mean() - 12.5) < 0.5
    from_north = np.degrees(np.arctan2(-east, -north)) % 360.0
    assert np.histogram(from_north, bins=4, range=(0, 360))[0].min() > 400  # every quadrant
    copy = PositionVectorEnv(2000, params={"wind_speed": 5.0, "wind_speed_max": 20.0})
    copy.set_state(env.get_state())
    np.testing.assert_array_equal(copy._flight.air.wind, env._flight.air.wind)
    action = np.zeros((2000, 1))
    np.testing.assert_array_equal(copy.step(action)[0], env.step(action)[0])


@pytest.mark.parametrize(
    "params,message",
    [
        ({"wind_speed": -1.0}, "wind_speed must be a finite number >= 0"),
        ({"wind_speed": 5.0, "wind_speed_max": 2.0}, r"wind_speed_max must be >= wind_speed \(5.0\)"),
        ({"wind_direction": float("nan")}, "wind_direction must be a finite number or null"),
    ],
)
def test_bad_wind_params_are_refused(params: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PositionParams(**params)


# ---- the last command in the observation, and the cost of changing it -----------------------------------------


@pytest.mark.parametrize("vector_type,index", [(PositionVectorEnv, 2), (EndpointVectorEnv, 3)])
def test_signed_action_obs_shows_the_command_just_applied(vector_type: type, index: int) -> None:
    plain, signed = vector_type(4), vector_type(4, params={"signed_action_obs": True})
    assert plain.single_observation_space.low[index] == 0.0 and signed.single_observation_space.low[index] == -1.0
    np.testing.assert_array_equal(
        np.delete(plain.single_observation_space.low, index), np.delete(signed.single_observation_space.low, index)
    )
    obs_plain, _ = plain.reset(seed=1)
    obs_signed, _ = signed.reset(seed=1)
    np.testing.assert_array_equal(obs_plain, obs_signed)  # a start shows 0 either way
    action = np.array([[0.5], [-0.25], [1.5], [-1.0]], np.float32)  # 1.5 is clipped to 1
    obs_plain = plain.step(action)[0]
    obs_signed, _, _, _, info = signed.step(action)
    np.testing.assert_array_equal(obs_signed[:, index], [0.5, -0.25, 1.0, -1.0])
    np.testing.assert_array_equal(obs_plain[:, index], [0.5, 0.25, 1.0, 1.0])
    np.testing.assert_array_equal(np.delete(obs_plain, index, 1), np.delete(obs_signed, index, 1))
    np.testing.assert_array_equal(info["final_obs"], obs_signed)
    assert signed.single_observation_space.contains(obs_signed[0])


@pytest.mark.parametrize(
    "vector_type,angles,extra",
    [
        (PositionVectorEnv, (1,), {}),
        # the default 3 deg tolerance ends an attitude episode before its error is within one turn step (1.1 deg)
        (AttitudeVectorEnv, (0,), {"heading_tolerance": 0.005}),
        (EndpointVectorEnv, (1, 2), {}),
    ],
)
def test_step_turn_obs_appends_each_angle_in_units_of_one_decisions_turn(
    vector_type: type, angles: tuple[int, ...], extra: dict[str, Any]
) -> None:
    """clip(angle / (g na_max dt / v), -1, 1) after eq. (6)'s entries, which stay as they were, at a start, after
    steps and across autoresets (final_obs included); the bounds gain [-1, 1] per angle."""
    plain = vector_type(256, params={"max_steps": 5, **extra})
    fine = vector_type(256, params={"step_turn_obs": True, "max_steps": 5, **extra})
    width = plain.single_observation_space.shape[0]
    assert fine.single_observation_space.shape == (width + len(angles),)
    np.testing.assert_array_equal(fine.single_observation_space.low[width:], -1.0)
    np.testing.assert_array_equal(fine.single_observation_space.high[width:], 1.0)
    step_turn = 9.81 * 4.0 * 0.1 / 200.0  # w dt of the default aircraft [rad]
    assert fine.params.step_turn == pytest.approx(step_turn, rel=1e-15)

    def expected(paper_obs: np.ndarray) -> np.ndarray:
        return np.clip(paper_obs[:, list(angles)] * (np.pi / step_turn), -1.0, 1.0)

    from_eq6 = vector_type.eq6_adapter(fine.params)
    assert from_eq6 is not None and from_eq6.eq6_width == width
    obs_plain, _ = plain.reset(seed=3)
    obs_fine, _ = fine.reset(seed=3)
    actions = np.random.default_rng(1).uniform(-1, 1, (8, 256, 1)).astype(np.float32)
    inside = 0
    for t in range(-1, 8):  # the start, then 8 steps (every episode ends and autoresets at the 5th)
        if t >= 0:
            obs_plain, _, _, _, info_plain = plain.step(actions[t])
            obs_fine, _, _, _, info = fine.step(actions[t])
            np.testing.assert_array_equal(info["final_obs"][:, :width], info_plain["final_obs"])
            np.testing.assert_allclose(info["final_obs"][:, width:], expected(info_plain["final_obs"]), atol=1e-6)
            inside += int((np.abs(info["final_obs"][:, width:]) < 1.0).sum())  # attitude: success ends it
        np.testing.assert_array_equal(obs_fine[:, :width], obs_plain)
        np.testing.assert_allclose(obs_fine[:, width:], expected(obs_plain), rtol=1e-6, atol=1e-6)
        np.testing.assert_array_equal(from_eq6(obs_plain), obs_fine)  # what a policy builds: bit for bit
        assert all(fine.single_observation_space.contains(o) for o in obs_fine)
    assert inside > 0  # some angle within one decision's turn: the entry is not only the clip's +-1


def test_eq6_adapter_leaves_out_the_last_command_as_the_env_does() -> None:
    params = {"step_turn_obs": True, "last_command_obs": False, "w_overload": 0.0}
    plain, reshaped = EndpointVectorEnv(64), EndpointVectorEnv(64, params=params)
    from_eq6 = EndpointVectorEnv.eq6_adapter(reshaped.params)
    assert from_eq6 is not None
    obs_plain, obs = plain.reset(seed=5)[0], reshaped.reset(seed=5)[0]
    for action in np.random.default_rng(2).uniform(-1, 1, (20, 64, 1)).astype(np.float32):
        np.testing.assert_array_equal(from_eq6(obs_plain), obs)
        obs_plain, obs = plain.step(action)[0], reshaped.step(action)[0]
    assert obs.shape == (64, 5)


@pytest.mark.parametrize("form", [RewardForm.SHAPED, RewardForm.PAPER])
def test_action_rate_cost_pays_c_times_each_command_change(form: RewardForm) -> None:
    """r = the task's reward - c abs(a_t - a_{t-1}), with a_{-1} = 0 at every start, autoresets included."""
    c, n, steps = 0.01, 3, 25
    base = {"signed_action_obs": True, "reward": form, "max_steps": 10}  # episodes end (truncate) at 10 and 20
    free, costly = PositionVectorEnv(n, params=base), PositionVectorEnv(n, params={**base, "action_rate_cost": c})
    free.reset(seed=4)
    costly.reset(seed=4)
    actions = np.random.default_rng(0).uniform(-1.3, 1.3, (steps, n, 1)).astype(np.float32)
    previous, ended = np.zeros(n), 0
    for t in range(steps):
        _, r_free, term, trunc, _ = free.step(actions[t])
        _, r_costly, term_c, trunc_c, _ = costly.step(actions[t])
        applied = np.clip(actions[t, :, 0], -1.0, 1.0).astype(np.float64)
        np.testing.assert_allclose(r_free - r_costly, c * np.abs(applied - previous), rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(term, term_c)
        np.testing.assert_array_equal(trunc, trunc_c)
        previous = np.where(term | trunc, 0.0, applied)
        ended += int((term | trunc).sum())
    assert ended >= 2 * n  # every env crossed two autoresets


@pytest.mark.parametrize("vector_type", [PositionVectorEnv, EndpointVectorEnv])
def test_overload_cost_pays_c_times_each_commands_magnitude(vector_type: type) -> None:
    """r = the task's reward - c abs(a_t) every decision, ending ones included, alone and beside the rate cost."""
    c, rate, n, steps = 0.002, 0.01, 3, 25
    base = {"max_steps": 10, "signed_action_obs": True}  # every episode ends (truncates) at 10 and 20
    free = vector_type(n, params=base)
    costly = vector_type(n, params={**base, "overload_cost": c})
    both = vector_type(n, params={**base, "overload_cost": c, "action_rate_cost": rate})
    rated = vector_type(n, params={**base, "action_rate_cost": rate})
    for env in (free, costly, both, rated):
        env.reset(seed=4)
    actions = np.random.default_rng(0).uniform(-1.3, 1.3, (steps, n, 1)).astype(np.float32)
    for t in range(steps):
        r_free, r_costly, r_both, r_rated = (env.step(actions[t])[1] for env in (free, costly, both, rated))
        applied = np.clip(actions[t, :, 0], -1.0, 1.0).astype(np.float64)
        np.testing.assert_allclose(r_free - r_costly, c * np.abs(applied), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(r_rated - r_both, c * np.abs(applied), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("vector_type", [PositionVectorEnv, EndpointVectorEnv])
def test_time_cost_pays_c_every_decision(vector_type: type) -> None:
    """r = the task's reward - c every decision, ending ones included (the terminals and the time limit)."""
    c, n, steps = 0.002, 4, 25
    base = {"max_steps": 10}  # every episode ends (truncates) at 10 and 20
    free, costly = vector_type(n, params=base), vector_type(n, params={**base, "time_cost": c})
    for env in (free, costly):
        env.reset(seed=5)
    actions = np.random.default_rng(1).uniform(-1.3, 1.3, (steps, n, 1)).astype(np.float32)
    ended = 0
    for t in range(steps):
        obs_f, r_free, term_f, trunc_f, _ = free.step(actions[t])
        obs_c, r_costly, term_c, trunc_c, _ = costly.step(actions[t])
        np.testing.assert_allclose(r_free - r_costly, np.full(n, c), rtol=1e-12)
        np.testing.assert_array_equal(obs_f, obs_c)  # a price on time, not another flight
        np.testing.assert_array_equal(term_f | trunc_f, term_c | trunc_c)
        ended += int((term_f | trunc_f).sum())
    assert ended >= 2 * n


def test_action_rate_cost_is_saved_with_the_env_state() -> None:
    params = {"signed_action_obs": True, "action_rate_cost": 0.01}
    env, copy = PositionVectorEnv(3, params=params), PositionVectorEnv(3, params=params)
    env.reset(seed=2)
    env.step(np.array([[1.0], [-0.5], [0.25]]))
    assert env.get_state()["last_na"] == [4.0, -2.0, 1.0]  # N_a = a * na_max [g]
    copy.set_state(env.get_state())
    action = np.array([[-1.0], [0.5], [0.0]])
    np.testing.assert_array_equal(copy.step(action)[1], env.step(action)[1])
    assert "last_na" not in PositionVectorEnv(3).get_state()  # without the cost, the state is what it was


@pytest.mark.parametrize(
    "params,message",
    [
        ({"action_rate_cost": 0.01}, "action_rate_cost must be 0 unless signed_action_obs is true"),
        ({"signed_action_obs": True, "action_rate_cost": -0.1}, "action_rate_cost must be a finite number >= 0"),
        ({"signed_action_obs": 1}, "signed_action_obs must be true or false, got 1"),
        ({"overload_cost": -0.001}, "overload_cost must be a finite number >= 0"),
        ({"overload_cost": float("nan")}, "overload_cost must be a finite number >= 0"),
        ({"time_cost": -0.001}, "time_cost must be a finite number >= 0"),
    ],
)
def test_bad_action_rate_params_are_refused(params: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PositionParams(**params)
    with pytest.raises(ValueError, match=message):
        EndpointParams(**params)


@pytest.mark.parametrize("vector_type,index", [(PositionVectorEnv, 2), (EndpointVectorEnv, 3)])
@pytest.mark.parametrize("step_turn_obs", [False, True])
def test_last_command_obs_false_leaves_the_commands_entry_out(
    vector_type: type, index: int, step_turn_obs: bool
) -> None:
    """The same observation as with the entry, less that column (the step-turn entries after it move up one)."""
    params = {"w_overload": 0.0, "step_turn_obs": step_turn_obs, "max_steps": 5}
    kept, dropped = vector_type(16, params=params), vector_type(16, params={**params, "last_command_obs": False})
    np.testing.assert_array_equal(
        dropped.single_observation_space.low, np.delete(kept.single_observation_space.low, index)
    )
    np.testing.assert_array_equal(
        dropped.single_observation_space.high, np.delete(kept.single_observation_space.high, index)
    )
    obs_kept, _ = kept.reset(seed=2)
    obs_dropped, _ = dropped.reset(seed=2)
    np.testing.assert_array_equal(obs_dropped, np.delete(obs_kept, index, 1))
    actions = np.random.default_rng(3).uniform(-1, 1, (7, 16, 1)).astype(np.float32)
    for action in actions:  # across an autoreset at the 5th step
        obs_kept, r_kept, _, _, info_kept = kept.step(action)
        obs_dropped, r_dropped, _, _, info_dropped = dropped.step(action)
        np.testing.assert_array_equal(obs_dropped, np.delete(obs_kept, index, 1))
        np.testing.assert_array_equal(info_dropped["final_obs"], np.delete(info_kept["final_obs"], index, 1))
        np.testing.assert_array_equal(r_dropped, r_kept)  # w_overload = 0: the reward never read that entry
        assert all(dropped.single_observation_space.contains(o) for o in obs_dropped)


@pytest.mark.parametrize(
    "params,message",
    [
        ({"last_command_obs": False}, "w_overload must be 0 when last_command_obs is false under reward=shaped"),
        (
            {"last_command_obs": False, "w_overload": 0.0, "signed_action_obs": True},
            "signed_action_obs must be false when last_command_obs is false",
        ),
        ({"last_command_obs": "no"}, "last_command_obs must be true or false, got 'no'"),
    ],
)
def test_bad_last_command_params_are_refused(params: dict[str, Any], message: str) -> None:
    for params_type in (PositionParams, EndpointParams):
        with pytest.raises(ValueError, match=message):
            params_type(**params)
    PositionParams(last_command_obs=False, reward=RewardForm.PAPER)  # eq. (11) per step reads the new command


def test_a_step_turn_obs_that_is_not_a_bool_is_refused() -> None:
    for params_type in (PositionParams, AttitudeParams, EndpointParams):
        with pytest.raises(ValueError, match="step_turn_obs must be true or false, got 'yes'"):
            params_type(step_turn_obs="yes")
