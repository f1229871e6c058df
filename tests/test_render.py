"""Rendering (ddpg_uav/envs/render.py, ddpg_uav/evaluation/video.py): rgb_array frames from the envs, Gymnasium's
RecordVideo and env checker with a render mode, and the animations of `make eval ARGS="eval.video=true"`."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from PIL import Image

import ddpg_uav
from ddpg_uav.config import ConfigError, PositionTaskConfig, validate
from ddpg_uav.envs import checks
from ddpg_uav.envs.params import AttitudeParams
from ddpg_uav.envs.position import PositionEnv, PositionVectorEnv
from ddpg_uav.envs.render import FRAME_PIXELS, TopDownRenderer
from ddpg_uav.evaluation.episodes import run_episodes
from ddpg_uav.evaluation.video import episode_frames, write_gif
from ddpg_uav.tasks import Task

BLUE = np.array([31, 119, 180])  # matplotlib's tab:blue, the aircraft and its track


@pytest.mark.parametrize("env_id", ["UAVPosition-v0", "UAVAttitude-v0"])
def test_check_env_passes_with_rgb_array_and_frames_show_the_flight(env_id: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=0)
    first = env.render()
    assert first.shape == (FRAME_PIXELS, FRAME_PIXELS, 3) and first.dtype == np.uint8
    for _ in range(30):
        obs, *_ = env.step(np.array([1.0], dtype=np.float32))
    later = env.render()
    assert not np.array_equal(first, later)  # the aircraft moved, and its track is drawn
    assert (np.abs(later.astype(int) - BLUE).sum(axis=-1) < 30).sum() > (
        np.abs(first.astype(int) - BLUE).sum(axis=-1) < 30
    ).sum()
    env.close()


def test_the_aircraft_points_along_its_heading() -> None:
    """North up, east right: psi_c = 0 flies up the frame, psi_c = pi/2 (counter-clockwise) to the left. The
    arrowhead reaches further forward from the aircraft's position than back."""
    renderer = TopDownRenderer("attitude", AttitudeParams())
    x, z = np.array([25_000.0]), np.array([25_000.0])

    def extents(psi: float) -> tuple[float, float, float, float]:
        """How far the aircraft's pixels reach up, down, left and right of its position."""
        frame = renderer.frame(x, z, psi, np.array(math.pi), 0.0)
        cx, cy = renderer.ax.transData.transform((25.0, 25.0))
        ys, xs = np.nonzero(np.abs(frame.astype(int) - BLUE).sum(axis=-1) < 30)
        rows = frame.shape[0] - 1 - ys  # image rows count down, display pixels up
        return rows.max() - cy, cy - rows.min(), cx - xs.min(), xs.max() - cx

    up, down, left, right = extents(0.0)
    assert up > 1.3 * down and abs(left - right) <= 2
    up, down, left, right = extents(math.pi / 2)
    assert left > 1.3 * right and abs(up - down) <= 2


def test_the_vector_env_renders_one_frame_per_aircraft() -> None:
    envs = gym.make_vec("UAVPosition-v0", num_envs=3, render_mode="rgb_array")
    envs.reset(seed=1)
    frames = envs.render()
    assert len(frames) == 3 and all(f.shape == (FRAME_PIXELS, FRAME_PIXELS, 3) for f in frames)
    assert gym.make_vec("UAVPosition-v0", num_envs=3).render() is None


def test_record_video_writes_an_episode(tmp_path: Path) -> None:
    pytest.importorskip("moviepy", reason="the `video` extra is not installed")
    env = gym.wrappers.RecordVideo(
        gym.make("UAVAttitude-v0", render_mode="rgb_array", params={"max_steps": 30}),
        str(tmp_path),
        episode_trigger=lambda e: True,
    )
    policy = ddpg_uav.load_policy("attitude")
    obs, _ = env.reset(seed=3)
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(policy(obs[None])[0])
        done = terminated or truncated
    env.close()
    (video,) = tmp_path.glob("*.mp4")
    assert video.stat().st_size > 1_000


def test_human_mode_without_a_display_is_refused_in_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(checks, "RENDER_MODES", ["rgb_array"])
    with pytest.raises(ValueError, match="render_mode='human' needs a display"):
        PositionEnv(render_mode="human")
    with pytest.raises(ValueError, match="render_mode must be None or one of"):
        PositionVectorEnv(2, render_mode="ansi")


def test_an_episode_animation_has_a_frame_every_k_decisions_and_the_last(tmp_path: Path) -> None:
    task = Task.from_config(PositionTaskConfig())
    (trajectory,) = run_episodes(ddpg_uav.load_policy("position"), task, 1, seed=4, num_envs=1).trajectories
    steps = len(trajectory.states) - 1
    frames = episode_frames(trajectory, "position", task.params, every=10)
    assert len(frames) == steps // 10 + 1 + (steps % 10 != 0)
    gif = write_gif(tmp_path / "a.gif", frames)
    with Image.open(gif) as image:
        assert image.n_frames == len(frames) and image.info["loop"] == 0
    with pytest.raises(ValueError, match="every must be >= 1"):
        episode_frames(trajectory, "position", task.params, every=0)


def test_eval_video_every_below_one_is_refused(compose_config: Any) -> None:
    """`make eval ARGS="eval.video=true"` itself runs with the README's commands (tests/test_documented_commands.py)."""
    with pytest.raises(ConfigError, match="eval.video_every must be >= 1, got 0"):
        validate(compose_config("task=attitude", "eval.video=true", "eval.video_every=0"))


@pytest.mark.parametrize(("env_id", "task"), [("UAVIntercept-v0", "intercept"), ("UAVTailEntry-v0", "tail_entry")])
def test_a_moving_target_animation_is_the_env_s_own_frames(env_id: str, task: str) -> None:
    from ddpg_uav.evaluation.trajectory import Trajectory
    from ddpg_uav.reference.guidance import make_guidance_law

    env = gym.make(env_id, render_mode="rgb_array", params={"target_motion": "turn"})
    obs, info = env.reset(seed=3)
    params = env.unwrapped.params
    law = make_guidance_law("pure_pursuit", task, params)
    row, states, actions, frames = info["target"].copy(), [info["state"].copy()], [], [env.render()]
    for _ in range(25):
        action = law(obs[None])[0]
        obs, _, terminated, truncated, info = env.step(action)
        states.append(info["state"].copy())
        actions.append(action)
        frames.append(env.render())
        assert not (terminated or truncated)
    trajectory = Trajectory(np.array(states), np.array(actions), np.zeros(25), row, False, params.dt)
    drawn = episode_frames(trajectory, task, params, every=1)
    assert len(drawn) == len(frames)
    for ours, envs in zip(drawn, frames):
        np.testing.assert_array_equal(ours, envs)  # the target drawn where the env had it, frame by frame
    # the env's frames follow the moving target (the view centres on it): so do the animation's, which replay it
    assert not np.array_equal(trajectory.target[:2], info["target"][:2])
