"""The moving-target envs (UAVIntercept-v0, UAVTailEntry-v0): checkers, observation against its textbook forms,
success sets, seeding and exact state round trips."""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import ddpg_uav  # noqa: F401  (registers the ids)
from ddpg_uav.envs.intercept import (
    InterceptEnv,
    InterceptVectorEnv,
    TailEntryEnv,
    TailEntryVectorEnv,
    tail_entry_success,
)
from ddpg_uav.envs.params import InterceptParams, TailEntryParams
from ddpg_uav.sim.target_motion import STRAIGHT, TURN

C = 50_000.0  # the arena centre (100 km arena)
H = 2_500.0


def _target(x: float, z: float, psi: float, speed: float, motion: int = STRAIGHT, rate: float = 0.0) -> list[float]:
    return [x, z, psi, speed, float(motion), rate, 0.0, 0.0, 0.0, 0.0]


@pytest.mark.parametrize("env_type", [InterceptEnv, TailEntryEnv])
def test_gymnasium_and_sb3_checkers_pass(env_type: Any) -> None:
    check_env(env_type(), skip_render_check=True)
    sb3_check_env(env_type())


@pytest.mark.parametrize(
    ("env_id", "vector"), [("UAVIntercept-v0", InterceptVectorEnv), ("UAVTailEntry-v0", TailEntryVectorEnv)]
)
def test_make_vec_gives_the_native_env_with_params(env_id: str, vector: type) -> None:
    env = gymnasium.make_vec(env_id, num_envs=3, params={"target_motion": "weave"})
    assert type(env) is vector and env.observation_space.shape == (3, 6)
    _, info = env.reset(seed=0)
    assert (info["target"][:, 4] == 2).all()  # the weave's code
    assert info["state"].shape == (3, 6) and info["target_state"].shape == (3, 6)
    single = gymnasium.make(env_id)
    _, one = single.reset(seed=0)
    assert one["target_state"].shape == (6,) and isinstance(one["aspect"], float)


def test_observation_is_range_bearing_aspect_closure_speed_command() -> None:
    env = InterceptVectorEnv(1)
    # we 3 km south of the target heading north; the target flies west (+pi/2) at 100 m/s
    obs, info = env.reset(
        options={"state": [200.0, 0.0, 0.0, C - 3000.0, H, C], "target": _target(C, C, math.pi / 2, 100.0)}
    )
    p = env.params
    # bearing 0; the line of sight is north (lambda = 0), so A = wrap(0 - pi/2) = -pi/2: we are on its left side
    # closure v cos 0 - v_T cos(-pi/2) = 200
    np.testing.assert_allclose(obs[0], [3000.0 / p.d_max, 0.0, -0.5, 1.0, 0.5, 0.0], atol=1e-6)
    np.testing.assert_allclose(info["target_state"][0], [100.0, 0.0, math.pi / 2, C, H, C])
    # the closure rate is -dR/dt: a central difference of the range over one decision of straight flight
    before = info["distance"][0]
    obs, _, _, _, info = env.step(np.zeros((1, 1)))
    after = info["distance"][0]
    closure = obs[0, 3] * p.speed
    assert closure == pytest.approx(-(after - before) / p.dt, rel=2e-3)


def test_intercept_ends_in_the_disc_any_heading() -> None:
    env = InterceptVectorEnv(1)
    env.reset(options={"state": [200.0, 0.0, 0.0, C - 1000.0, H, C], "target": _target(C, C, math.pi, 100.0)})
    for step in range(1, 20):  # noqa: B007
        _, reward, terminated, _, info = env.step(np.zeros((1, 1)))
        if terminated[0]:
            break
    # head-on at 300 m/s closing: 500 m to the ring in 500 / 300 s, i.e. the 2nd decision
    assert info["success"][0] and step == math.ceil(500.0 / 300.0 / 0.1)
    assert reward[0] > 0.0  # eq. (14) +1 less Phi of the state before (shaping, Phi = 0 at the end)


def test_tail_entry_needs_the_rear_hemisphere_and_the_heading() -> None:
    np.testing.assert_array_equal(
        tail_entry_success(
            np.array([400.0, 400.0, 400.0, 600.0]),
            np.array([0.3, 2.0, 0.3, 0.0]),
            np.array([0.1, 0.1, 0.3, 0.0]),
            500.0,
            math.radians(10.0),
        ),
        [True, False, False, False],
    )
    head_on, astern = TailEntryVectorEnv(1), TailEntryVectorEnv(1)
    head_on.reset(options={"state": [200.0, 0.0, 0.0, C - 2000.0, H, C], "target": _target(C, C, math.pi, 80.0)})
    astern.reset(options={"state": [200.0, 0.0, 0.0, C - 2000.0, H, C], "target": _target(C, C, 0.0, 80.0)})
    for _ in range(80):  # head-on straight through the target: never a success
        _, _, terminated, _, info = head_on.step(np.zeros((1, 1)))
        assert not terminated[0] and not info["success"][0]
    for step in range(1, 200):  # noqa: B007
        _, _, terminated, _, info = astern.step(np.zeros((1, 1)))
        if terminated[0]:
            break
    assert info["success"][0] and step == math.ceil(1500.0 / 120.0 / 0.1 - 1e-9)  # 1.5 km at 120 m/s closing


def _rollout(env: Any, seed: int, steps: int = 300) -> list[np.ndarray]:
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for k in range(steps):
        action = np.sin(0.05 * k + np.arange(env.num_envs))[:, None] * 0.8
        obs, reward, _, _, info = env.step(action)
        out += [obs, reward, info["target"]]
    return out


@pytest.mark.parametrize("vector", [InterceptVectorEnv, TailEntryVectorEnv])
def test_reset_and_step_are_deterministic_under_a_seed(vector: type) -> None:
    a = _rollout(vector(4, {"target_motion": "mixed", "start_distance_min": 600.0, "start_distance_max": 1500.0}), 7)
    b = _rollout(vector(4, {"target_motion": "mixed", "start_distance_min": 600.0, "start_distance_max": 1500.0}), 7)
    c = _rollout(vector(4, {"target_motion": "mixed", "start_distance_min": 600.0, "start_distance_max": 1500.0}), 8)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], c[0])


@pytest.mark.parametrize("vector", [InterceptVectorEnv, TailEntryVectorEnv])
def test_state_dict_round_trip_continues_bit_for_bit(vector: type) -> None:
    params = {"target_motion": "mixed", "start_distance_min": 600.0, "start_distance_max": 1500.0}
    env = vector(5, params)
    _rollout(env, 3, steps=120)  # autoresets and evaders mid-turn included
    saved = env.state_dict()
    later = _rollout_from(env, 150)
    other = vector(5, params)
    other.load_state_dict(saved)
    again = _rollout_from(other, 150)
    for x, y in zip(later, again):
        np.testing.assert_array_equal(x, y)


def _rollout_from(env: Any, steps: int) -> list[np.ndarray]:
    out = []
    for k in range(steps):
        obs, reward, terminated, truncated, info = env.step(np.cos(0.1 * k + np.arange(env.num_envs))[:, None])
        out += [obs, reward, terminated, truncated, info["target_state"]]
    return out


def test_a_turning_target_in_the_env_follows_its_circle() -> None:
    env = InterceptVectorEnv(1, {"max_steps": 100_000})
    w = 0.05
    env.reset(options={"state": [200.0, 0.0, 0.0, C - 40_000.0, H, C], "target": _target(C, C, 0.0, 100.0, TURN, w)})
    for _ in range(300):
        _, _, _, _, info = env.step(np.zeros((1, 1)))
    x, z = info["target_state"][0, 3], info["target_state"][0, 5]
    assert x == pytest.approx(C + 100.0 / w * math.sin(w * 30.0), abs=1e-6)
    assert z == pytest.approx(C + 100.0 / w * (math.cos(w * 30.0) - 1.0), abs=1e-6)


def test_params_refuse_bad_values() -> None:
    with pytest.raises(ValueError, match="target_speed_max"):
        InterceptParams(target_speed_max=1.0)
    with pytest.raises(ValueError, match="target_motion"):
        InterceptParams(target_motion="loop")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="weave_amplitude_max"):
        InterceptParams(weave_amplitude_max=1.5)
    assert TailEntryParams().heading_tolerance == pytest.approx(math.radians(10.0))
    with pytest.raises(ValueError, match="target"):
        InterceptVectorEnv(1).reset(options={"target": [C, C, 0.0, 100.0, 7.0, 0, 0, 0, 0, 0]})


@pytest.mark.parametrize("task", ["intercept", "tail_entry"])
def test_the_task_config_composes_with_its_tuned_defaults_and_names_its_env(compose_config: Any, task: str) -> None:
    from ddpg_uav.config import TaskName, validate
    from ddpg_uav.tasks import Task

    typed = validate(compose_config(f"task={task}", package_defaults=False))  # conf/tuned/<task>.yaml applies
    assert typed.task.name == TaskName(task) and typed.task.shaping_gamma == typed.agent.gamma == 0.998
    composed = Task.from_config(typed.task)
    params_type = TailEntryParams if task == "tail_entry" else InterceptParams
    assert type(composed.params) is params_type and composed.mirror is not None
    env = composed.make_vector_env(4)
    assert isinstance(env, TailEntryVectorEnv if task == "tail_entry" else InterceptVectorEnv)
    # the time ratio's optimum: the straight and turning targets have one, the weave and the evader none (nan)
    _, info = env.reset(seed=3, options={"target": np.array([_target(C, C, 0.3, 120.0, code) for code in range(4)])})
    best = composed.min_time(info["state"], info["target"])
    assert best is not None and np.isfinite(best[:2]).all() and (best[:2] > 0).all() and np.isnan(best[2:]).all()


@pytest.mark.parametrize("task", ["intercept", "tail_entry"])
def test_a_300_transition_training_run_of_each_task_finishes(compose_config: Any, task: str, tmp_path: Any) -> None:
    from ddpg_uav.config import validate
    from ddpg_uav.training.loop import train

    tiny = [
        "train.total_steps=300", "train.learning_starts=60", "train.log_every=100", "train.eval_every=200",
        "train.eval_episodes=2", "train.checkpoint_every=100000", "train.progress=false", "train.torch_threads=1",
        "agent.batch_size=16", "agent.buffer_size=2000", "agent.hidden_sizes=[16,16]", "eval.episodes=2",
        "eval.num_envs=2", "eval.figure_episodes=1", "task.max_steps=50", "task.target_motion=straight",
    ]  # fmt: skip
    summary = train(validate(compose_config(f"task={task}", *tiny, package_defaults=False)), tmp_path)
    assert summary.steps == 300 and summary.metrics["episodes"] == 2
    assert (tmp_path / "eval" / "trajectories.png").is_file() and (tmp_path / "eval" / "metrics.json").is_file()


def test_the_figure_replays_the_target_as_the_env_flew_it() -> None:
    from ddpg_uav.evaluation.plotting import target_track
    from ddpg_uav.evaluation.trajectory import Trajectory

    env = InterceptVectorEnv(1, {"target_motion": "evade"})
    _, info = env.reset(seed=0, options={"target": np.array(_target(C + 2000.0, C, 0.0, 120.0, 3))})
    row, states, flown = info["target"][0].copy(), [info["state"][0].copy()], [info["target_state"][0, [3, 5, 2]]]
    for _ in range(80):
        _, _, _, _, info = env.step(np.full((1, 1), 0.3, dtype=np.float32))
        states.append(info["state"][0].copy())
        flown.append(info["target_state"][0, [3, 5, 2]])
    traj = Trajectory(np.array(states), np.zeros((80, 1)), np.zeros(80), row, False, env.params.dt)
    np.testing.assert_allclose(target_track(traj, env.params), np.array(flown), atol=1e-6)
