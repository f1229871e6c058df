"""ObservationScaler: the affine map of observations to [-1, 1] that the networks see."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

from ddpg_uav.agent.networks import Actor
from ddpg_uav.envs import VECTOR_ENVS
from ddpg_uav.envs.params import EndpointParams, PositionParams
from ddpg_uav.policies import ObservationScaler, Policy


def test_bounds_map_to_the_unit_box() -> None:
    space = spaces.Box(np.float32([0.0, -2.0]), np.float32([10.0, 2.0]))
    scale = ObservationScaler.for_space(space, already_normalized=False)
    out = scale(np.float32([[0.0, -2.0], [10.0, 2.0], [5.0, 0.0]]))
    np.testing.assert_allclose(out, [[-1.0, -1.0], [1.0, 1.0], [0.0, 0.0]], atol=1e-7)
    assert out.dtype == np.float32


def test_identity_scaler_is_an_exact_copy() -> None:
    # the UAV envs' observations are already normalised: offset 0, scale 1, and (x - 0) * 1 == x bit for bit
    space = spaces.Box(-np.inf, np.inf, (3,), np.float32)
    scale = ObservationScaler.for_space(space, already_normalized=True)
    obs = np.float32([[0.5, -0.0, np.nan], [1e-30, -3.0, 7.0]])
    out = scale(obs)
    general = (obs - scale.offset) * scale.scale
    np.testing.assert_array_equal(out.view(np.int32), general.view(np.int32))
    assert out is not obs and out.dtype == np.float32
    out[0, 0] = 9.0
    assert obs[0, 0] == np.float32(0.5)  # a copy: the caller's array is never aliased


def test_a_policy_on_a_reshaped_observation_flies_the_default_env_as_its_own() -> None:
    """A step_turn_obs policy (the position default) given eq. (6)'s observations of gym.make_vec("UAVPosition-v0")
    commands exactly what it commands on its own env's; another width is refused naming both it takes."""
    params = PositionParams(step_turn_obs=True, w_overload=0.0)
    adapter = VECTOR_ENVS["position"].eq6_adapter(params)
    assert adapter is not None and adapter.eq6_width == 3
    torch.manual_seed(0)
    actor = Actor(4, 1, [16, 16]).eval()
    for weights in actor.parameters():  # a command that moves with every input, not U(+-3e-3)'s near-constant
        torch.nn.init.normal_(weights, std=0.5)
    scaler = ObservationScaler.for_space(spaces.Box(-1.0, 1.0, (4,)), already_normalized=True)
    policy = Policy(actor, scaler, np.array([-1.0]), np.array([1.0]), from_eq6=adapter)
    default = gym.make_vec("UAVPosition-v0", 32)
    own = gym.make_vec("UAVPosition-v0", 32, params=params)
    obs_default, _ = default.reset(seed=3)
    obs_own, _ = own.reset(seed=3)
    for _ in range(100):
        action = policy(obs_default)
        np.testing.assert_array_equal(action, policy(obs_own))
        obs_default = default.step(action)[0]
        obs_own = own.step(action)[0]
    assert np.abs(action).std() > 0.01
    with pytest.raises(ValueError, match=r"shape \(N, 4\) or eq. \(6\)'s \(N, 3\), got \(5, 2\)"):
        policy(np.zeros((5, 2), dtype=np.float32))


def test_a_policy_of_eq_6s_own_observation_or_a_signed_one_takes_no_other_width() -> None:
    assert VECTOR_ENVS["position"].eq6_adapter(PositionParams()) is None
    assert VECTOR_ENVS["position"].eq6_adapter(PositionParams(signed_action_obs=True, step_turn_obs=True)) is None
    # step_turn_obs without the last command: 3 entries either way, so the widths cannot tell them apart
    ambiguous = VECTOR_ENVS["position"].eq6_adapter(
        PositionParams(step_turn_obs=True, last_command_obs=False, w_overload=0.0)
    )
    scaler = ObservationScaler.for_space(spaces.Box(-1.0, 1.0, (3,)), already_normalized=True)
    policy = Policy(Actor(3, 1, [8]), scaler, np.array([-1.0]), np.array([1.0]), from_eq6=ambiguous)
    assert ambiguous is not None and policy.from_eq6 is None
    endpoint = VECTOR_ENVS["endpoint"].eq6_adapter(
        EndpointParams(step_turn_obs=True, last_command_obs=False, w_overload=0.0)
    )
    assert endpoint is not None and (endpoint.eq6_width, endpoint.dropped_index) == (4, 3)


@pytest.mark.parametrize("task", ["position", "attitude", "endpoint"])
def test_a_shipped_policy_written_with_the_extras_flat_still_loads(task: str) -> None:
    """The shipped policies were saved before agent.extras (their research extras flat in the agent section):
    they load, with the extras they were trained with."""
    from ddpg_uav.config import agent_config_from_plain, config_from_plain
    from ddpg_uav.policies import SHIPPED_DIR, load_policy
    from ddpg_uav.training.checkpoint import load_checkpoint

    data = load_checkpoint(SHIPPED_DIR / f"{task}.pt")
    saved = data["policy"]["agent_config"]
    assert "extras" not in saved
    extras = agent_config_from_plain(saved).extras
    assert extras == config_from_plain(data["config"]).agent.extras
    if task == "position":  # experiment=flyable's seed 0: a symmetric actor, CAPS and the preactivation pull
        assert (extras.symmetric_actor, extras.smooth_temporal, extras.preactivation_bound) == (True, 0.3, 3.0)
    if task == "endpoint":
        assert extras.n_steps == 3
    policy = load_policy(task)
    assert (policy.actor.mirror() is not None) == extras.symmetric_actor
    assert np.isfinite(policy(np.zeros((2, data["policy"]["obs_dim"]), dtype=np.float32))).all()


def test_the_shipped_intercept_policy_intercepts_every_kind_of_target() -> None:
    """``load_policy("intercept")`` (issue 48): the default's seed 0, on fresh starts of every target motion."""
    from ddpg_uav.config import InterceptTaskConfig
    from ddpg_uav.evaluation.episodes import run_episodes
    from ddpg_uav.policies import load_policy
    from ddpg_uav.sim.target_motion import MOTION
    from ddpg_uav.tasks import Task

    policy = load_policy("intercept")
    assert policy.meta["task"]["name"] == "intercept"
    task = Task.from_config(InterceptTaskConfig(step_turn_obs=True))  # mixed motions, the policy's observation
    results = run_episodes(policy, task, 48, seed=4321, num_envs=48, record=0)
    assert results.success is not None and results.targets is not None
    assert set(results.targets[:, MOTION].astype(int)) == {0, 1, 2, 3}  # straight, turn, weave, evade
    assert results.success.mean() >= 0.95
