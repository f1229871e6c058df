"""What a run shows while it trains: TensorBoard scalars and figures (CleanRL's ``charts/``, ``losses/``,
``eval/`` tags), the progress bar or lines, and the signal handlers that let the loop stop cleanly."""

from __future__ import annotations

import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Optional

import numpy as np
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from ddpg_uav.agent.fast.threads import ThreadTuner
from ddpg_uav.config import TrainConfig
from ddpg_uav.errors import RunDirError
from ddpg_uav.evaluation.episodes import EpisodeResults
from ddpg_uav.evaluation.figure_worker import FigureRenderer, background_possible
from ddpg_uav.tasks import Task
from ddpg_uav.training.state import LoopState

# How busy the validation policy's N_a command is (ddpg_uav.evaluation.episodes.command_activity), logged as eval/<key>;
# the 3-D tasks' N_v under the same names prefixed vertical_ (absent for the other tasks, so not logged).
_N_A_SCALARS = ("command_rate_mean", "command_sign_flip_fraction_mean", "command_total_variation_mean")
COMMAND_SCALARS: tuple[str, ...] = (*_N_A_SCALARS, *(f"vertical_{key}" for key in _N_A_SCALARS))


def make_writer(run_dir: Path, purge_step: Optional[int]) -> SummaryWriter:
    """TensorBoard events in the run dir. ``purge_step``: on resume, TensorBoard drops the events the stopped run
    logged after its checkpoint (the loop logs before it checkpoints), so the curves continue without duplicates."""
    try:
        return SummaryWriter(log_dir=str(run_dir), purge_step=purge_step)
    except OSError as err:
        raise RunDirError(f"cannot write TensorBoard events in {run_dir}: {err.strerror or err}") from None


def hparams_text(plain: dict[str, Any]) -> str:
    rows = []
    for group, values in plain.items():
        items = values.items() if isinstance(values, dict) else [("", values)]
        rows += [f"|{group}{'.' + k if k else ''}|{v}|" for k, v in items]
    return "|key|value|\n|-|-|\n" + "\n".join(rows)


class Progress:
    """A tqdm bar on a terminal; plain periodic lines otherwise (CI logs)."""

    def __init__(self, total: int, enabled: bool, initial: int = 0, label: str = "") -> None:
        self.tty = enabled and sys.stdout.isatty()
        self.bar = tqdm(
            total=total, initial=initial, unit="step", dynamic_ncols=True, disable=not self.tty, desc=label or None
        )
        self.enabled = enabled
        self.prefix = f"{label}: " if label else ""

    def update(self, n: int) -> None:
        self.bar.update(n)

    def report(self, step: int, total: int, fields: dict[str, str]) -> None:
        if self.tty:
            self.bar.set_postfix(fields, refresh=False)
        elif self.enabled:
            print(
                f"{self.prefix}step {step}/{total} | " + " | ".join(f"{k} {v}" for k, v in fields.items()), flush=True
            )

    def close(self) -> None:
        self.bar.close()


class StopSignals:
    """While active, SIGINT and SIGTERM only set a flag the loop checks once per vector step; a second
    signal raises KeyboardInterrupt at once. Handlers are installed from the main thread only."""

    def __init__(self) -> None:
        self.signum: Optional[int] = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, frame: Any) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt
        self.signum = signum

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()


class RunOutputs:
    """The TensorBoard events, validation figures and progress report of a run, open while its loop runs."""

    def __init__(
        self,
        run_dir: Path,
        tc: TrainConfig,
        task: Task,
        plain_cfg: dict[str, Any],
        step: int,
        resumed: bool,
        label: str = "",
        figures: bool = True,
    ) -> None:
        self.run_dir = run_dir
        self.draw_figures = figures and task.is_uav  # eval.figures=false: the same events, less the images
        self.writer = make_writer(run_dir, step + 1 if resumed else None)
        try:
            self.figures = FigureRenderer(background=self.draw_figures and background_possible())
        except BaseException:
            self.writer.close()
            raise
        if not resumed:
            self.writer.add_text("hyperparameters", hparams_text(plain_cfg))
        self.last_log = (time.perf_counter(), step)  # (time, step) of the previous log
        self.progress = Progress(tc.total_steps, tc.progress, initial=min(step, tc.total_steps), label=label)
        self.total_steps = tc.total_steps

    def log_charts(self, s: LoopState, success_window: int, tuner: Optional[ThreadTuner]) -> dict[str, str]:
        """The ``charts/`` scalars of the loop state; returns the progress line's fields so far."""
        w = self.writer
        now = time.perf_counter()
        sps = (s.step - self.last_log[1]) / max(now - self.last_log[0], 1e-9)
        self.last_log = (now, s.step)
        fields = {"episodes": str(s.episodes), "steps/s": f"{sps:.0f}"}
        w.add_scalar("charts/SPS", sps, s.step)
        w.add_scalar("charts/episodes", s.episodes, s.step)
        if s.recent_returns:
            w.add_scalar("charts/episodic_return", float(np.mean(s.recent_returns)), s.step)
            w.add_scalar("charts/episodic_length", float(np.mean(s.recent_lengths)), s.step)
            fields["return"] = f"{np.mean(s.recent_returns):.2f}"
            s.recent_returns, s.recent_lengths = [], []
        if len(s.recent_success) == success_window:  # the rolling rate exists once its window is full
            rate = float(np.mean(s.recent_success))
            w.add_scalar("charts/success_rate", rate, s.step)
            fields["success"] = f"{rate:.2f}"
        w.add_scalar("charts/noise_scale", float(np.abs(s.exploration).mean()), s.step)
        if tuner is not None:
            w.add_scalar("charts/torch_threads", tuner.current, s.step)
            fields["threads"] = str(tuner.current)
        return fields

    def log_losses(self, s: LoopState, fields: dict[str, str]) -> None:
        """The ``losses/`` scalars of the last update (checked finite by the caller), then the progress line."""
        if s.metrics is not None:
            values = {name: float(value) for name, value in zip(s.metrics._fields, s.metrics)}
            for name, value in values.items():
                self.writer.add_scalar(f"losses/{name}", value, s.step)
            fields["critic"] = f"{values['critic_loss']:.3g}"
        self.progress.report(s.step, self.total_steps, fields)

    def log_validation(self, step: int, summary: dict[str, Any], task: Task, results: EpisodeResults) -> None:
        """A validation pass's ``eval/`` scalars and, for the UAV tasks, its trajectory figure (with
        ``eval.figures``)."""
        self.writer.add_scalar("eval/mean_return", summary["mean_return"], step)
        for key in ("success_rate", "time_ratio_mean", *COMMAND_SCALARS):
            if summary.get(key) is not None:  # no mean time ratio while no validation flight succeeds
                self.writer.add_scalar(f"eval/{key}", summary[key], step)
        if self.draw_figures:
            self.figures.draw(self.writer, "eval/trajectories", step, task.name, task.params, results.trajectories)

    def log_tests(self, step: int, reports: dict[str, dict[str, Any]]) -> None:
        """The test reports' headline scalars, ``eval/<prefix>mean_return`` and ``success_rate``."""
        for prefix, report in reports.items():
            self.writer.add_scalar(f"{prefix}mean_return", report["mean_return"], step)
            if "success_rate" in report:
                self.writer.add_scalar(f"{prefix}success_rate", report["success_rate"], step)

    def close(self, failing: bool) -> None:
        """Close the bar, the figure worker and the events; a failing last flush is a RunDirError unless the run
        is already ``failing`` (that error is the one to tell)."""
        self.progress.close()
        try:
            self.figures.close(self.writer)
        finally:
            try:
                self.writer.close()
            except OSError as err:  # its last flush, on a full disk
                if not failing:
                    raise RunDirError(
                        f"cannot write TensorBoard events in {self.run_dir}: {err.strerror or err}"
                    ) from None
