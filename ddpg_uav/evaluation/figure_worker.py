"""The TensorBoard trajectory figure of each validation, drawn on a spare CPU.

Drawing the paper-style figure (Fig. 8: eight axes) costs ~1.2 s of matplotlib on this project's reference machine,
about as much as flying the validation's 1000 episodes; a 25k-transition ``make train TASK=position`` validates five
times. Where the process may use two CPUs or more, the training loop leaves one free (``train.torch_threads`` auto;
a large network takes it back only while its updates measure faster with it, which a figure being drawn beside them
makes less likely), so the figure is drawn in a worker process (``python -m ddpg_uav.evaluation.figure_worker``:
numpy, matplotlib and the env code, no torch) while training goes on, and its pixels are written to TensorBoard at
the next validation or at the end of the run. The image is the same, pixel for pixel, as
``SummaryWriter.add_figure`` of the same figure would write (tests/test_figure_worker.py); only when it reaches the
event file changes. On one CPU the figure is drawn in the loop, as before. Nothing here touches the training's
random streams or tensors.
"""

from __future__ import annotations

import os
import pickle
import struct
import subprocess
import sys
from collections.abc import Sequence
from typing import IO, Any, Optional, Protocol

import numpy as np

from ddpg_uav.evaluation.trajectory import Trajectory

__all__ = ["FigureRenderer", "figure_pixels", "background_possible", "serve"]

_HEADER = struct.Struct("<Q")


class ImageWriter(Protocol):
    def add_image(self, tag: str, img_tensor: Any, global_step: Optional[int] = None, *, dataformats: str) -> None: ...


def figure_pixels(task_name: str, params: Any, trajectories: Sequence[Trajectory]) -> np.ndarray:
    """(H, W, 3) uint8 RGB of the task's paper-style figure of ``trajectories``, rendered by Agg as
    ``SummaryWriter.add_figure`` renders it."""
    from matplotlib import pyplot as plt
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from ddpg_uav.evaluation import plotting

    fig = plotting.episodes_figure(task_name, params, trajectories)
    try:
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        width, height = fig.canvas.get_width_height()
        return np.frombuffer(canvas.buffer_rgba(), dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
    finally:
        plt.close(fig)


def _send(stream: IO[bytes], message: Any) -> None:
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)))
    stream.write(data)
    stream.flush()


def _receive(stream: IO[bytes]) -> Any:
    header = stream.read(_HEADER.size)
    if len(header) < _HEADER.size:
        raise EOFError
    (size,) = _HEADER.unpack(header)
    data = stream.read(size)
    if len(data) < size:
        raise EOFError
    return pickle.loads(data)


def serve(requests: IO[bytes], replies: IO[bytes]) -> None:
    """The worker: for each (task name, params, trajectories) read, the reply ("ok", pixels) or ("error",
    the exception); returns at the end of ``requests``."""
    while True:
        try:
            request = _receive(requests)
        except EOFError:
            return
        try:
            reply: tuple[str, Any] = ("ok", figure_pixels(*request))
        except Exception as err:  # noqa: BLE001  # handed to the trainer, which raises it
            reply = ("error", err)
        try:
            _send(replies, reply)
        except (pickle.PicklingError, TypeError, AttributeError):
            _send(replies, ("error", RuntimeError(f"{type(reply[1]).__name__}: {reply[1]}")))


def background_possible() -> bool:
    """Whether the figures can be drawn beside the loop: a POSIX system (the worker runs in its own session) and
    two usable CPUs or more (:func:`ddpg_uav.agent.fast.threads.usable_cpus`)."""
    from ddpg_uav.agent.fast.threads import usable_cpus

    return os.name == "posix" and usable_cpus()[0] >= 2


class FigureRenderer:
    """Draws each validation's figure into a TensorBoard writer: in a worker process (``background``) or in
    the caller. One figure is drawn at a time: :meth:`draw` first writes the previous one (waiting for it if
    it is not ready; it has had a whole validation interval), :meth:`drain` writes the one in flight. A figure
    that failed in the worker raises its exception there, as it would have inline."""

    def __init__(self, background: bool) -> None:
        self._background = background
        self._pending: Optional[tuple[str, int]] = None
        self._worker: Optional[subprocess.Popen[bytes]] = None  # started at the first figure

    @property
    def background(self) -> bool:
        return self._background

    def start(self) -> None:
        """Start the worker now rather than at the first figure (no-op inline or when it runs)."""
        if self._background:
            self._started_worker()

    def _started_worker(self) -> subprocess.Popen[bytes]:
        if self._worker is None:
            # its own session: the Ctrl-C meant for the trainer (which saves, then stops) does not reach it;
            # it ends when its input closes, at the trainer's end whatever the cause
            self._worker = subprocess.Popen(
                [sys.executable, "-m", "ddpg_uav.evaluation.figure_worker"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                start_new_session=True,
            )
        return self._worker

    def draw(
        self, writer: ImageWriter, tag: str, step: int, task_name: str, params: Any, trajectories: Sequence[Trajectory]
    ) -> None:
        """The figure of ``trajectories`` as image ``tag`` at ``step``: written now (inline) or once drawn."""
        if not self._background:
            writer.add_image(tag, figure_pixels(task_name, params, trajectories), step, dataformats="HWC")
            return
        self.drain(writer)
        worker = self._started_worker()
        assert worker.stdin is not None
        try:
            _send(worker.stdin, (task_name, params, list(trajectories)))
        except BrokenPipeError:
            raise RuntimeError(self._exited()) from None
        self._pending = (tag, step)

    def drain(self, writer: ImageWriter) -> None:
        """Write the figure being drawn, once it is (nothing to do inline or with none in flight)."""
        if self._pending is None or self._worker is None:
            return
        stdout = self._worker.stdout
        assert stdout is not None
        tag, step = self._pending
        self._pending = None
        try:
            status, value = _receive(stdout)
        except EOFError:
            raise RuntimeError(self._exited()) from None
        if status != "ok":
            raise value
        writer.add_image(tag, value, step, dataformats="HWC")

    def _exited(self) -> str:
        assert self._worker is not None
        code = self._worker.wait()
        return f"the figure worker (python -m ddpg_uav.evaluation.figure_worker) exited with code {code}"

    def close(self, writer: Optional[ImageWriter] = None) -> None:
        """Write the figure still being drawn into ``writer`` (dropped without one), then stop the worker."""
        worker = self._worker
        try:
            if writer is not None:
                self.drain(writer)
        finally:
            self._pending = None
            self._worker = None
            self._background = False  # closed: any later figure is drawn in the caller
            if worker is not None:
                assert worker.stdin is not None and worker.stdout is not None
                try:
                    worker.stdin.close()
                except BrokenPipeError:
                    pass
                try:
                    worker.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    worker.kill()
                    worker.wait()
                worker.stdout.close()


def _main() -> None:
    # the replies go out on a private copy of stdout; anything an import prints lands on stderr instead
    replies = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    try:
        serve(sys.stdin.buffer, replies)
    except BrokenPipeError:  # the trainer is gone (killed while a figure was drawn): nobody to reply to
        os._exit(0)  # at once: the interpreter's exit would flush the dead pipe again and print that it failed


if __name__ == "__main__":
    _main()
