"""The validation figure drawn in a worker process is the picture add_figure would write, at the same step."""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
import pytest
from torch.utils.tensorboard._utils import figure_to_image

from ddpg_uav.config import PositionTaskConfig
from ddpg_uav.envs.registry import task_params
from ddpg_uav.evaluation import plotting
from ddpg_uav.evaluation.episodes import run_episodes
from ddpg_uav.evaluation.figure_worker import FigureRenderer, figure_pixels


class _Recorder:
    """The add_image calls a SummaryWriter would get."""

    def __init__(self) -> None:
        self.images: list[tuple[str, Optional[int], np.ndarray, str]] = []

    def add_image(self, tag: str, img_tensor: Any, global_step: Optional[int] = None, *, dataformats: str) -> None:
        self.images.append((tag, global_step, np.asarray(img_tensor), dataformats))


@pytest.fixture(scope="module")
def flights() -> tuple[Any, list[Any]]:
    task = PositionTaskConfig(max_steps=30)
    rng = np.random.default_rng(0)
    policy = lambda obs: rng.uniform(-1, 1, (len(obs), 1)).astype(np.float32)  # noqa: E731
    results = run_episodes(policy, task, episodes=4, seed=3, num_envs=4, record=4)
    return task_params(task), results.trajectories


def test_pixels_are_what_add_figure_renders(flights: tuple[Any, list[Any]]) -> None:
    params, trajectories = flights
    expected = figure_to_image(plotting.episodes_figure("position", params, trajectories))  # (3, H, W)
    pixels = figure_pixels("position", params, trajectories)
    assert pixels.dtype == np.uint8 and pixels.ndim == 3 and pixels.shape[2] == 3
    np.testing.assert_array_equal(np.moveaxis(pixels, 2, 0), expected)
    assert pixels.std() > 0  # a picture, not a blank canvas


def test_worker_writes_the_same_images_in_order(flights: tuple[Any, list[Any]]) -> None:
    params, trajectories = flights
    inline, background = _Recorder(), _Recorder()
    here, worker = FigureRenderer(background=False), FigureRenderer(background=True)
    assert not here.background and worker.background
    try:
        for step, flown in ((5000, trajectories), (10000, trajectories[:2])):
            here.draw(inline, "eval/trajectories", step, "position", params, flown)
            worker.draw(background, "eval/trajectories", step, "position", params, flown)
        assert len(inline.images) == 2  # inline: written at once
        worker.drain(background)
    finally:
        worker.close()
        here.close()
    assert [(t, s, f) for t, s, _, f in background.images] == [
        ("eval/trajectories", 5000, "HWC"),
        ("eval/trajectories", 10000, "HWC"),
    ]
    for (_, _, a, _), (_, _, b, _) in zip(inline.images, background.images):
        np.testing.assert_array_equal(a, b)
    assert inline.images[0][2].shape != inline.images[1][2].shape  # two figures, four and two columns


def test_close_writes_what_is_still_being_drawn(flights: tuple[Any, list[Any]]) -> None:
    params, trajectories = flights
    writer = _Recorder()
    worker = FigureRenderer(background=True)
    worker.draw(writer, "eval/trajectories", 7, "position", params, trajectories)
    worker.close(writer)
    assert [(t, s) for t, s, _, _ in writer.images] == [("eval/trajectories", 7)]
    assert not worker.background


def test_a_figure_that_fails_in_the_worker_raises_in_the_caller(flights: tuple[Any, list[Any]]) -> None:
    params, trajectories = flights
    worker = FigureRenderer(background=True)
    try:
        worker.draw(_Recorder(), "eval/trajectories", 1, "gym", params, trajectories)
        with pytest.raises(ValueError):
            worker.drain(_Recorder())
    finally:
        worker.close()


def test_no_worker_process_until_the_first_figure() -> None:
    renderer = FigureRenderer(background=True)
    assert renderer.background and renderer._worker is None  # a run without validations starts no process
    renderer.close(_Recorder())
    assert not renderer.background


def test_a_worker_whose_trainer_was_killed_mid_figure_exits_without_a_word(flights: tuple[Any, list[Any]]) -> None:
    import subprocess
    import sys

    from ddpg_uav.evaluation.figure_worker import _send

    params, trajectories = flights
    worker = subprocess.Popen(
        [sys.executable, "-m", "ddpg_uav.evaluation.figure_worker"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert worker.stdin is not None and worker.stdout is not None and worker.stderr is not None
    for _ in range(3):  # requests in flight, then the trainer's end of both pipes closes, as a SIGKILL closes it
        _send(worker.stdin, ("position", params, trajectories))
    worker.stdout.close()
    worker.stdin.close()
    assert worker.wait(timeout=120) == 0
    assert worker.stderr.read().decode() == ""
