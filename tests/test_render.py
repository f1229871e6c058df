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
from ddpg_uav.envs.params import AttitudeParams, Endpoint3DParams, Position3DParams
from ddpg_uav.envs.position import PositionEnv, PositionVectorEnv
from ddpg_uav.envs.render import CLIMB_PIXELS, FRAME_PIXELS, ClimbRenderer, TopDownRenderer, make_renderer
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


CLIMB_ENVS = [("UAVPosition3D-v0", "position3d"), ("UAVEndpoint3D-v0", "endpoint3d")]


def _blue(frame: np.ndarray) -> np.ndarray:
    """Where a frame has the aircraft's colour (a boolean mask of its pixels)."""
    return np.abs(frame.astype(int) - BLUE).sum(axis=-1) < 30


def _climbing_flight(env: Any, steps: int, below: float, frames: list[np.ndarray] | None = None) -> Any:
    """A right turn pitched up (a = (0.5, 1)) from 700 m south of the target and ``below`` [m] under it, heading
    south-east, away from it (no success in the first decisions); its ``Trajectory``, the env's frames in
    ``frames``."""
    from ddpg_uav.evaluation.trajectory import Trajectory

    p = env.unwrapped.params
    start = [p.speed, 0.0, -2.5, 0.5 * p.arena_x - 700.0, p.flight_altitude - below, 0.5 * p.arena_z]
    _, info = env.reset(seed=2, options={"state": start})
    row, states, actions = np.array(info["target"]), [info["state"].copy()], []
    if frames is not None:
        frames.append(env.render())
    action = np.array([0.5, 1.0], dtype=np.float32)
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(action)
        states.append(info["state"].copy())
        actions.append(action)
        if frames is not None:
            frames.append(env.render())
        assert not (terminated or truncated)
    return Trajectory(np.array(states), np.array(actions), np.zeros(steps), row, False, p.dt)


@pytest.mark.parametrize("env_id", [env_id for env_id, _ in CLIMB_ENVS])
def test_the_3d_envs_pass_check_env_with_rgb_array_and_draw_both_views(env_id: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (CLIMB_PIXELS[1], CLIMB_PIXELS[0], 3) and frame.dtype == np.uint8
    side = env.unwrapped._renderer.side
    assert side.get_ylim()[0] < 0.0 < env.unwrapped.params.arena_height / 1e3 < side.get_ylim()[1]  # ground, ceiling
    env.close()
    envs = gym.make_vec(env_id, num_envs=2, render_mode="rgb_array")
    envs.reset(seed=1)
    frames = envs.render()
    assert len(frames) == 2 and all(f.shape == frame.shape for f in frames) and not np.array_equal(*frames)


@pytest.mark.parametrize(("env_id", "task"), CLIMB_ENVS)
def test_a_3d_animation_is_the_env_s_own_frames(env_id: str, task: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array")
    frames: list[np.ndarray] = []
    trajectory = _climbing_flight(env, 60, 100.0, frames)
    # the flight outgrew the side view's first length, 1.3 times the 700 m to the target: so the frames after
    # its background was drawn again are compared too
    assert env.unwrapped._renderer.side.get_xlim()[1] == pytest.approx(1.5 * 1.3 * 0.7)
    drawn = episode_frames(trajectory, task, env.unwrapped.params, every=1)
    assert len(drawn) == len(frames) == 61
    for ours, envs in zip(drawn, frames):
        np.testing.assert_array_equal(ours, envs)
    env.close()


def test_a_3d_animation_has_a_frame_every_k_decisions_and_the_last(tmp_path: Path) -> None:
    env = gym.make("UAVEndpoint3D-v0")
    trajectory = _climbing_flight(env, 23, 1_000.0)
    frames = episode_frames(trajectory, "endpoint3d", env.unwrapped.params, every=5)
    assert len(frames) == 23 // 5 + 2  # decisions 0, 5, 10, 15, 20 and the last, 23
    assert all(f.shape == (CLIMB_PIXELS[1], CLIMB_PIXELS[0], 3) for f in frames)
    gif = write_gif(tmp_path / "a.gif", frames)
    with Image.open(gif) as image:
        assert image.n_frames == len(frames)


def test_a_climbing_flight_s_side_view_draws_the_aircraft_higher_at_the_end() -> None:
    """The aircraft's marker in the side view sits where the altitude puts it: about 1.2 km higher after 15 s of
    climbing, above where it started."""
    env = gym.make("UAVPosition3D-v0")
    trajectory = _climbing_flight(env, 150, 1_000.0)
    s = trajectory.states
    climbed = s[-1, 4] - s[0, 4]
    assert climbed > 1_000.0
    renderer = ClimbRenderer("position3d", env.unwrapped.params)

    def marker_row(states: np.ndarray) -> float:
        """The mean image row of the side view's aircraft marker: its blue pixels near the track's right end."""
        frame = renderer.track_frame(states, trajectory.target, 0.0)
        box = renderer.side.get_window_extent()
        top, bottom = frame.shape[0] - int(box.y1), frame.shape[0] - int(box.y0)
        rows, cols = np.nonzero(_blue(frame[top:bottom, int(box.x0) : int(box.x1)]))
        near_end = cols >= cols.max() - 12
        return top + float(rows[near_end].mean())

    first, last = marker_row(s[:1]), marker_row(s)
    pixels_per_km = renderer.side.get_window_extent().height / np.ptp(renderer.side.get_ylim())
    assert first - last == pytest.approx(climbed / 1e3 * pixels_per_km, abs=4.0)  # image rows count down
    renderer.close()


def test_a_3d_renderer_refuses_another_view_or_target_in_one_line() -> None:
    with pytest.raises(ValueError, match="task must be one of"):
        ClimbRenderer("position", Position3DParams())
    with pytest.raises(ValueError, match="view must be one of"):
        make_renderer("gym", Position3DParams())
    renderer = ClimbRenderer("endpoint3d", Endpoint3DParams())
    state = np.array([[200.0, 0.0, 0.0, 20_000.0, 2_000.0, 20_000.0]])
    with pytest.raises(ValueError, match=r"endpoint3d's target must have shape \(4,\)"):
        renderer.track_frame(state, np.array([25_000.0, 2_500.0, 25_000.0]), 0.0)
    with pytest.raises(ValueError, match=r"states must have shape \(k >= 1, 6\)"):
        renderer.track_frame(state[0], np.array([25_000.0, 2_500.0, 25_000.0, 0.0]), 0.0)
    renderer.close()
