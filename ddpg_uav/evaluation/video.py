"""Animations of recorded flights (``make eval ARGS="eval.video=true"``): one GIF per episode, drawn by the
envs' own top-down renderer (:mod:`ddpg_uav.envs.render`), so a video and ``render_mode="rgb_array"`` show
the same picture. GIF because Pillow (a matplotlib dependency) writes it with nothing else installed."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from ddpg_uav.envs.render import TopDownRenderer
from ddpg_uav.evaluation.trajectory import Trajectory, target_track
from ddpg_uav.reference.guidance import GUIDANCE_TASKS

FRAMES_PER_SECOND = 10


def episode_frames(trajectory: Trajectory, task: str, params: Any, every: int = 5) -> list[np.ndarray]:
    """Frames after decisions 0, every, 2 every, ... and the last one (H, W, 3) uint8. A moving target
    (``intercept``, ``tail_entry``) is drawn where it is at each frame (``target_track``: its start row flown on as
    the env flew it), in the endpoint task's view: its d_min ring and its heading."""
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    s = np.asarray(trajectory.states)
    last = s.shape[0] - 1
    steps = sorted({*range(0, last + 1, every), last})
    moving = task in GUIDANCE_TASKS
    poses = target_track(trajectory, params) if moving else None
    renderer = TopDownRenderer("endpoint" if moving else task, params, name=task)
    try:
        return [
            renderer.frame(
                s[: k + 1, 3],
                s[: k + 1, 5],
                float(s[k, 2]),
                poses[k] if poses is not None else np.asarray(trajectory.target),
                k * trajectory.dt,
            )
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
