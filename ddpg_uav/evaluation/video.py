"""Animations of recorded flights (``make eval ARGS="eval.video=true"``): one GIF per episode, drawn by the
envs' own renderers (:mod:`ddpg_uav.envs.render`: the top-down view, the 3-D tasks' plan view over their side
view), so a video and ``render_mode="rgb_array"`` show the same picture. GIF because Pillow (a matplotlib
dependency) writes it with nothing else installed."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from ddpg_uav.envs.intercept import MOVING_TARGET_TASKS
from ddpg_uav.envs.registry import VECTOR_ENVS
from ddpg_uav.envs.render import make_renderer
from ddpg_uav.evaluation.trajectory import Trajectory, target_track

FRAMES_PER_SECOND = 10


def episode_frames(trajectory: Trajectory, task: str, params: Any, every: int = 5) -> list[np.ndarray]:
    """Frames after decisions 0, every, 2 every, ... and the last one (H, W, 3) uint8. A moving target
    (``intercept``, ``tail_entry``) is drawn where it is at each frame (``target_track``: its start row flown on as
    the env flew it), in the endpoint task's view: its d_min ring and its heading. The 3-D tasks (``position3d``,
    ``endpoint3d``) are drawn as their envs draw them (``ClimbRenderer``): the plan view over the side view,
    altitude against the horizontal distance flown."""
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    s = np.asarray(trajectory.states)
    last = s.shape[0] - 1
    steps = sorted({*range(0, last + 1, every), last})
    poses = target_track(trajectory, params) if task in MOVING_TARGET_TASKS else None
    renderer = make_renderer(VECTOR_ENVS[task].render_task, params, name=task)  # the view the task's env draws
    target = np.asarray(trajectory.target)
    try:
        return [
            renderer.track_frame(s[: k + 1], poses[k] if poses is not None else target, k * trajectory.dt)
            for k in steps
        ]
    finally:
        renderer.close()


def write_gif(path: Path, frames: list[np.ndarray], fps: int = FRAMES_PER_SECOND) -> Path:
    """An endlessly looping GIF; the last frame is held for a second."""
    images = [Image.fromarray(f).quantize(colors=64, method=Image.Quantize.MEDIANCUT) for f in frames]
    durations = [round(1000 / fps)] * (len(images) - 1) + [1000]
    images[0].save(path, save_all=True, append_images=images[1:], duration=durations, loop=0, optimize=True)
    return path


def write_episode_videos(
    out_dir: Path, trajectories: list[Trajectory], task: str, params: Any, every: int = 5
) -> list[Path]:
    """``<out_dir>/video/episode_<k>.gif`` for each recorded episode."""
    video_dir = out_dir / "video"
    video_dir.mkdir(parents=True, exist_ok=True)
    return [
        write_gif(video_dir / f"episode_{k}.gif", episode_frames(t, task, params, every))
        for k, t in enumerate(trajectories)
    ]
