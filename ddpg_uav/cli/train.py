"""Train DDPG: ``python -m ddpg_uav.cli.train task=position [agent.*=...] [train.*=...] [seed=N]``.

The command line around :class:`ddpg_uav.training.loop.Trainer`: :func:`main` composes ``conf/`` with Hydra, checks
every value, and :func:`run` trains into the run directory ``outputs/<task>/<time>/`` (config in ``.hydra/``,
TensorBoard events, ``checkpoints/``, ``eval/``), turning each known failure into one line on stderr and an exit
status: config 2, numerical fault 3, I/O 4, SIGINT / SIGTERM 128 + the signal (130 / 143, after saving
latest.pt; the line names the command that resumes the run).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, Optional

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from ddpg_uav.config import Config, check_env_id, register_configs, validate
from ddpg_uav.errors import (  # noqa: F401  (NumericalFault, ResumeNotExactWarning: re-exported)
    CheckpointError,
    ConfigError,
    NumericalFault,
    ResumeNotExactWarning,
    RunDirError,
    TrainingInterrupted,
)
from ddpg_uav.training.loop import (  # noqa: F401  (re-exported: the names the training API has always had)
    TrainSummary,
    closing_lines,
    flush_denormal_enabled,
    labelled_report,
    reached_stop_score,
    resume_hint,
    test_episodes,
    train,
    true_next_observations,
)
from ddpg_uav.training.resume import prepare_argv, resume_config

EXIT_CONFIG, EXIT_NUMERICAL, EXIT_IO = 2, 3, 4  # signals exit with 128 + signum (SIGINT 130, SIGTERM 143)


class _Terminated(BaseException):
    """SIGTERM outside the loop's own handler (the final evaluation, the start): stop with one line."""


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """While active (main thread only), SIGTERM raises :class:`_Terminated`; the loop's own handler takes over
    inside the loop (:class:`~ddpg_uav.training.loop.Trainer` saves and stops) and gives this one back after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminate(signum: int, frame: Any) -> None:
        raise _Terminated

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def train_or_exit(cfg: Config, run_dir: Path, train_fn: Callable[[Config, Path], TrainSummary] = train) -> TrainSummary:
    """Run :func:`~ddpg_uav.training.loop.train`; turn each known failure into one line on stderr and its exit code."""

    def fail(kind: str, err: object, code: int) -> None:
        print(f"ddpg-uav-train: {kind}: {err}", file=sys.stderr, flush=True)
        sys.exit(code)

    def last_checkpoint() -> str:
        latest = run_dir / "checkpoints" / "latest.pt"
        if not latest.is_file():
            return "no checkpoint was written yet: start the run again"
        return f"the last checkpoint is {latest}; resume with: {resume_hint(cfg, run_dir)}"

    try:
        with _sigterm_raises():
            return train_fn(cfg, run_dir)
    except TrainingInterrupted as err:
        fail("stopped", err, err.exit_code)
    except _Terminated:  # during the final evaluation (latest.pt is written; the resume redoes the evaluation)
        fail("stopped", f"SIGTERM outside the training loop; {last_checkpoint()}", 128 + signal.SIGTERM)
    except KeyboardInterrupt:  # a second signal, or Ctrl-C during the final evaluation
        fail("interrupted", last_checkpoint(), 128 + signal.SIGINT)
    except NumericalFault as err:
        fail("numerical fault", err, EXIT_NUMERICAL)
    except RunDirError as err:
        fail("cannot write", err, EXIT_IO)
    except (ConfigError, CheckpointError) as err:
        fail("config error", err, EXIT_CONFIG)
    raise AssertionError("unreachable")


def run(cfg: DictConfig, run_dir: Path, overrides: Sequence[str] = ()) -> Optional[float]:
    """What ``python -m ddpg_uav.cli.train <overrides>`` does with its composed config: check it (a resume's config
    is the saved one, plus the ``overrides`` a resume may change), train into ``run_dir``, print the closing
    lines; returns the best validation score. Exits (``sys.exit``) with one line on each known failure."""
    try:
        typed = validate(cfg)
        if typed.train.resume is not None:
            typed = resume_config(cfg, overrides)
        check_env_id(typed.task)
    except (ConfigError, CheckpointError) as err:
        print(f"ddpg-uav-train: config error: {err}", file=sys.stderr)
        sys.exit(EXIT_CONFIG)
    summary = train_or_exit(typed, Path(run_dir))
    print(closing_lines(summary), flush=True)
    return summary.best_eval_score


@hydra.main(config_path="../../conf", config_name="config", version_base="1.3")
def _hydra_main(cfg: DictConfig) -> Optional[float]:
    hydra_cfg = HydraConfig.get()
    return run(cfg, Path(hydra_cfg.runtime.output_dir), list(hydra_cfg.overrides.task))


def main() -> None:
    register_configs()
    try:
        sys.argv = prepare_argv(sys.argv)
    except ConfigError as err:
        print(f"ddpg-uav-train: config error: {err}", file=sys.stderr)
        sys.exit(EXIT_CONFIG)
    except RunDirError as err:
        print(f"ddpg-uav-train: cannot write: {err}", file=sys.stderr)
        sys.exit(EXIT_IO)
    _hydra_main()


if __name__ == "__main__":
    main()
