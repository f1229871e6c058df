"""What the commands share: finding the run or checkpoint a command works on, and turning each known failure
into one line on stderr and an exit status.

Exit statuses, the same for every command: config errors and unusable checkpoints 2, a numerical fault 3, a dir
that cannot be written 4, SIGINT / SIGTERM 128 + the signal (130 / 143).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, Optional, TypeVar

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from ddpg_uav.config import Config, task_config_from_plain, validate
from ddpg_uav.envs.registry import check_env_id, task_name
from ddpg_uav.errors import (
    CheckpointError,
    ConfigError,
    NumericalFault,
    RunDirError,
    TrainingInterrupted,
    os_error_line,
)
from ddpg_uav.policies import SHIPPED_DIR, SHIPPED_TASKS, resolve_checkpoint
from ddpg_uav.training.end_of_run import closing_lines
from ddpg_uav.training.layout import FINAL_CHECKPOINT, create_unique_dir, is_group_dir
from ddpg_uav.training.loop import train
from ddpg_uav.training.resume import resume_config
from ddpg_uav.training.run import resume_hint
from ddpg_uav.training.seed_group import GroupSummary, group_closing_lines, train_seeds
from ddpg_uav.training.state import TrainSummary

Outcome = TypeVar("Outcome", TrainSummary, GroupSummary)  # what a training function returns: one run's, a group's

EXIT_CONFIG, EXIT_NUMERICAL, EXIT_IO = 2, 3, 4  # signals exit with 128 + signum (SIGINT 130, SIGTERM 143)


@contextlib.contextmanager
def report_exits(program: str) -> Iterator[None]:
    """A command that writes a report (evaluate, export): a config error or an unusable checkpoint is one line
    ``<program>: error: ...`` and exit 2; a dir that cannot be written (read-only, a full disk) is
    ``<program>: cannot write: ...`` and exit 4."""
    try:
        yield
    except (ConfigError, CheckpointError) as err:
        print(f"{program}: error: {err}", file=sys.stderr)
        sys.exit(EXIT_CONFIG)
    except OSError as err:
        print(f"{program}: cannot write: {os_error_line(err)}", file=sys.stderr)
        sys.exit(EXIT_IO)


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


def train_or_exit(cfg: Config, run_dir: Path, train_fn: Callable[[Config, Path], Outcome] = train) -> Outcome:  # type: ignore[assignment]
    """Run :func:`~ddpg_uav.training.loop.train`; turn each known failure into one line on stderr and its exit code."""

    def fail(kind: str, err: object, code: int) -> None:
        print(f"ddpg-uav-train: {kind}: {err}", file=sys.stderr, flush=True)
        sys.exit(code)

    def last_checkpoint() -> str:
        latest = run_dir / "checkpoints" / "latest.pt"
        if is_group_dir(run_dir):
            return f"each running member's last checkpoint is its seed_<seed>/{FINAL_CHECKPOINT}; resume with: " + (
                resume_hint(cfg, run_dir)
            )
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


def run_training(cfg: DictConfig, run_dir: Path, overrides: Sequence[str] = ()) -> Optional[float]:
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
    if typed.train.num_seeds > 1:
        group = train_or_exit(typed, Path(run_dir), train_seeds)
        print(group_closing_lines(group), flush=True)
        if group.failed:
            sys.exit(EXIT_NUMERICAL)
        return None
    summary = train_or_exit(typed, Path(run_dir))
    print(closing_lines(summary), flush=True)
    return summary.best_eval_score


def newest_run(outputs_root: Path, task: str) -> Optional[Path]:
    """The newest run dir under ``outputs_root/<task>/`` that has a checkpoint."""
    runs = sorted(p for p in (outputs_root / task).glob("*") if (p / "checkpoints").is_dir())
    return runs[-1] if runs else None


def explicit_override(key: str) -> Optional[str]:
    """The value of ``key=...`` on the command line, or None when the config's default is in force."""
    for override in HydraConfig.get().overrides.task:
        if override.startswith(f"{key}="):
            return override.split("=", 1)[1]
    return None


def checkpoint_task(path: Path, checkpoint: dict[str, Any], asked: Optional[str]) -> Any:
    """The task config of the policy in ``checkpoint`` (read from ``path``); ConfigError if the command line
    asked for another task (``asked``: its ``task=`` value, or None)."""
    try:
        task_cfg = task_config_from_plain(checkpoint["policy"]["task"])
    except KeyError:
        raise CheckpointError(f"{path}: no task in its policy section") from None
    except ValueError as err:
        raise CheckpointError(f"{path}: {err}") from None
    if asked is not None and asked != task_name(task_cfg):
        raise ConfigError(f"task={asked} was asked for, but {path} holds a policy of task {task_name(task_cfg)}")
    return task_cfg


def choose_checkpoint(run: Optional[str], task: str, outputs_root: Path) -> tuple[Path, str, str]:
    """(checkpoint file, policy kind for the report, the line that says what is evaluated and why).

    ``run`` given: that run dir (its best.pt, else latest.pt) or file. Otherwise the newest run of ``task``
    under ``outputs_root``, else the policy shipped for ``task``, else a :class:`CheckpointError`."""
    if run is not None:
        path = resolve_checkpoint(run).resolve()
        what = f"evaluating {path}"
        if run in SHIPPED_TASKS and Path(run).exists():  # the shipped name wins over a local path: say so
            what = (
                f"evaluating the shipped policy {shipped_display(path)}: {run!r} names a shipped policy first; "
                f"for the local {Path(run).resolve()} give ./{run}"
            )
        return path, policy_kind(path), what
    newest = newest_run(outputs_root, task)
    if newest is not None:
        path = resolve_checkpoint(newest).resolve()
        return path, policy_kind(path), f"evaluating the newest run of task {task}: {path}"
    where = f"no run of task {task} under {outputs_root}/"
    if task not in SHIPPED_TASKS:
        raise CheckpointError(f"{where}, and no policy is shipped for task {task}: pass eval.run=<run dir or file>")
    path = resolve_checkpoint(task)
    return path, "shipped", f"{where}: evaluating the shipped policy {shipped_display(path)}"


def policy_kind(path: Path) -> str:
    if path.parent == SHIPPED_DIR:
        return "shipped"
    if path.parent.name == "checkpoints" and path.name in ("best.pt", "latest.pt"):
        return "best" if path.name == "best.pt" else "final"
    return "checkpoint"


def shipped_display(path: Path) -> str:
    """A shipped policy's path as the repo shows it (ddpg_uav/policies/<task>.pt), else the path itself."""
    try:
        return str(path.relative_to(SHIPPED_DIR.parent.parent))
    except ValueError:
        return str(path)


def fresh_dir(parent: Path) -> Path:
    """A new timestamped dir under ``parent`` (``<YYYY-mm-dd_HH-MM-SS>``, ``_1``, ``_2``, ... if that exists),
    created exclusively: an evaluation never writes over an earlier report, nor two started in the same second
    into one dir."""
    return create_unique_dir(parent / time.strftime("%Y-%m-%d_%H-%M-%S"))
