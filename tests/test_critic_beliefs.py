"""ddpg_uav.bench.critic_beliefs: its pure helpers against hand-computed values, and one tiny run end to end."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ddpg_uav.bench import critic_beliefs as cb
from ddpg_uav.config import validate
from ddpg_uav.envs.position import PositionVectorEnv
from ddpg_uav.training.loop import train


def test_returns_to_go_match_a_loop() -> None:
    rng = np.random.default_rng(0)
    rewards = rng.normal(size=(3, 17))
    gamma = 0.9
    expected = np.zeros_like(rewards)
    for i in range(3):
        for t in range(17):
            expected[i, t] = sum(gamma**k * rewards[i, t + k] for k in range(17 - t))
    np.testing.assert_allclose(cb.returns_to_go(rewards, gamma), expected, rtol=1e-12)
    np.testing.assert_allclose(cb.returns_to_go([1.0, 1.0, 1.0], 0.5), [1.75, 1.5, 1.0])


def _shaped_flight(phi: np.ndarray, gamma: float, ending: float) -> np.ndarray:
    """The env's rewards for potentials phi_0..phi_T: gamma phi' - phi, the last step ending (if not 0) with
    eq. (14) and Phi(terminal) = 0."""
    rewards = gamma * phi[1:] - phi[:-1]
    if ending != 0.0:
        rewards[-1] = ending - phi[-2]
    return rewards


@pytest.mark.parametrize("ending", [1.0, -1.0, 0.0])
def test_shaped_return_telescopes(ending: float) -> None:
    rng = np.random.default_rng(1)
    phi, gamma = rng.uniform(0.1, 0.5, size=9), 0.99  # phi_0 .. phi_8: 8 decisions
    g = cb.returns_to_go(_shaped_flight(phi, gamma, ending), gamma)[0]
    closed = cb.shaped_return(np.array([phi[0]]), gamma, np.array([8]), np.array([ending]), np.array([phi[-1]]))
    np.testing.assert_allclose(g, closed[0], rtol=1e-12)
    if ending == 1.0:  # reaching after T decisions is worth gamma^(T-1) more than being cut with Phi = 0
        assert closed[0] == pytest.approx(-phi[0] + gamma**7)


def test_toward_sign_turns_the_aircraft_toward_the_target() -> None:
    env = PositionVectorEnv(2)
    obs, _ = env.reset(seed=3)
    assert (obs[:, 1] != 0).all()
    side = cb.toward_sign(obs[:, 1])
    bearing = np.abs(obs[:, 1])
    for _ in range(5):
        obs, *_ = env.step(side[:, None].astype(np.float32))
    assert (np.abs(obs[:, 1]) < bearing).all()
    np.testing.assert_array_equal(cb.toward_sign(np.array([0.3, -0.2, 0.0])), [-1.0, 1.0, 0.0])


def test_statistics_by_hand() -> None:
    assert cb.pearson(np.array([1.0, 2.0, 3.0]), np.array([2.0, 4.0, 6.0])) == pytest.approx(1.0)
    assert cb.pearson(np.array([1.0, 2.0, 3.0]), np.array([3.0, 2.0, 1.0])) == pytest.approx(-1.0)
    assert cb.pearson(np.ones(4), np.arange(4.0)) is None
    fraction, mean_z = cb.saturation(np.array([0.0, 3.0, -3.0, 10.0]))  # tanh(3) = 0.99505 > 0.99
    assert fraction == 0.75 and mean_z == 4.0
    assert cb.saturation(np.array([2.6]))[0] == 0.0  # tanh(2.6) = 0.98903
    grid = np.array([-1.0, 0.0, 1.0])
    np.testing.assert_array_equal(cb.grid_argmax(np.array([[0.0, 1.0, 0.5], [2.0, 1.0, 2.0]]), grid), [0.0, -1.0])
    assert cb.agreement(np.array([1.0, -1.0, 0.5, 3.0]), np.array([1.0, 1.0, 0.0, 1.0])) == pytest.approx(2 / 3)
    assert cb.agreement(np.array([1.0]), np.array([0.0])) is None


def test_successes_and_actions_from_buffer_rows() -> None:
    # num_envs 2, mirrored: each vector step stores 2 own rows then their 2 mirror images (4 rows, 2 transitions)
    rewards = np.zeros(12)
    terminated = np.zeros(12)
    rewards[[0, 2]], terminated[[0, 2]] = 0.7, 1  # step 1 (2 transitions): env 0 succeeds; row 2 is its mirror
    rewards[[9, 11]], terminated[[9, 11]] = -1.3, 1  # step 3: env 1 leaves the arena
    rewards[5] = 0.01  # a positive shaping reward that ends nothing
    assert cb.successes_by_step(rewards, terminated, 2, True, [2, 4, 6]) == [1, 1, 1]
    assert cb.successes_by_step(rewards[:8], terminated[:8], 2, False, [2, 4, 8]) == [1, 2, 2]  # rows 0 and 2
    actions = np.array([1.0, 0.5, -1.0, -0.5, -1.0, 1.0, 1.0, -1.0])
    bearings = np.array([-0.1, -0.1, 0.1, 0.1, 0.2, 0.2, -0.2, -0.2])  # toward: +1, +1, -, -, -1, -1, -, -
    out = cb.actions_by_interval(actions, bearings, 2, True, [2, 4])
    assert out[0] == {"train_action_full_turn_fraction": 0.5, "train_action_toward_fraction": 1.0}
    assert out[1] == {"train_action_full_turn_fraction": 1.0, "train_action_toward_fraction": 0.5}


def test_first_parting() -> None:
    assert cb.first_parting([5, 10, 15], [False, True, True], [False, False, True]) == 10
    assert cb.first_parting([5, 10], [None, True], [False, True]) is None


def test_a_tiny_run_end_to_end(compose_config: Any, tmp_path: Path) -> None:
    cfg = validate(
        compose_config(
            "task=position",
            "task.max_steps=30",
            "train.total_steps=240",
            "train.learning_starts=60",
            "train.log_every=60",
            "train.eval_every=120",
            "train.checkpoint_every=120",
            "train.progress=false",
            "train.torch_threads=1",
            "train.eval_episodes=3",
            "train.mirror_transitions=true",
            "agent.batch_size=16",
            "agent.buffer_size=2000",
            "agent.hidden_sizes=[16,16]",
            "eval.episodes=2",
            "eval.num_envs=3",
            "eval.figure_episodes=1",
            "eval.figures=false",  # the run's pictures; the command's own are checked below
        )
    )
    run = tmp_path / "run"
    train(cfg, run)
    assert [p.name for p in cb.checkpoints_of(run)] == ["step_000000120.pt", "step_000000240.pt"]
    out = tmp_path / "out"
    assert cb.main([str(run), "--out", str(out), "--starts", "3", "--horizon", "60", "--zoom", "120"]) == 0
    result = json.loads((out / "critic_beliefs.json").read_text())
    (measured,) = result["runs"]
    assert measured["starts"] == 3 and measured["horizon"] == 60 and measured["train_max_steps"] == 30
    rows = measured["checkpoints"]
    assert [r["step"] for r in rows] == [120, 240]
    for row in rows:
        assert 0.0 <= row["saturated_fraction"] <= 1.0 and np.isfinite(row["q_bias_mean"])
        assert row["train_successes"] is not None and row["train_successes"] >= 0
        assert row["validation_success"] is not None  # eval/success_rate, logged at each validation
    assert (out / "critic_beliefs.png").stat().st_size > 0 and (out / "critic_beliefs_first120.png").is_file()
