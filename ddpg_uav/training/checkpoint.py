"""Checkpoint files: atomic writes, and loads that cannot run code.

A checkpoint is a dict of tensors and plain data (numbers, strings, lists, dicts) only, so it loads
with ``torch.load(..., weights_only=True)``: a file that carries pickled code is refused and nothing
in it runs. Writes go to a temporary file in the same directory, are flushed and fsynced, then renamed
over the target, so a crash at any moment leaves the previous checkpoint intact. Every checkpoint names
the task and network shape it was written for (``"shape"``); :func:`check_compatible` refuses a mismatch.
"""

from __future__ import annotations

import contextlib
import errno
import os
import pickle
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, Optional

import torch

from ddpg_uav.errors import CheckpointError, ConfigError, RunDirError

FORMAT_VERSION = 1
KIND = "ddpg-uav-checkpoint"
ZIP_MAGIC = b"PK\x03\x04"  # torch.save writes a zip archive (since torch 1.6); anything else is no checkpoint


def save_checkpoint(payload: dict[str, Any], path: Path) -> Path:
    """Write ``payload`` (plus format tags) to ``path`` atomically; return the path. A failed write is an
    ``OSError`` (:class:`RunDirError` where torch reports it as a ``RuntimeError``); the old file stays."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"kind": KIND, "format_version": FORMAT_VERSION, **payload}
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            try:
                torch.save(data, handle)
            except RuntimeError as err:  # torch's zip writer reports a failed write (a full disk) so
                raise RunDirError(errno.EIO, f"torch.save failed: {one_line(err)}") from None
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp_name, path)
    except BaseException:
        Path(tmp_name).unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)  # make the rename itself durable
    finally:
        os.close(dir_fd)
    return path


def load_checkpoint(path: Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Load a checkpoint safely (``weights_only=True``) and check its format tags."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(ZIP_MAGIC))
    except OSError as err:
        raise CheckpointError(f"checkpoint {path} cannot be read: {err.strerror or err}") from None
    if not head:
        raise CheckpointError(f"checkpoint {path} is empty (0 bytes): not a checkpoint (a write that never finished?)")
    if head != ZIP_MAGIC:
        raise CheckpointError(f"{path} is not a ddpg-uav checkpoint (not a file torch.save writes)")
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as err:
        first_line = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CheckpointError(
            f"checkpoint {path} was refused: it holds more than tensors and plain data ({first_line})"
        ) from None
    except (RuntimeError, EOFError, OSError) as err:
        raise CheckpointError(f"checkpoint {path} cannot be read: {one_line(err)}") from None
    if not isinstance(data, dict) or data.get("kind") != KIND:
        raise CheckpointError(f"{path} is not a ddpg-uav checkpoint")
    version = data.get("format_version")
    if version != FORMAT_VERSION:
        raise CheckpointError(f"checkpoint {path} has format version {version}, this code reads {FORMAT_VERSION}")
    for section in WEIGHT_SECTIONS:
        bad = first_non_finite_tensor(data.get(section), section)
        if bad is not None:
            raise CheckpointError(f"checkpoint {path} was refused: {bad}")
    return data


# The sections that hold network weights and optimizer states: never loaded with a NaN or inf in them.
WEIGHT_SECTIONS = ("policy", "agent")


def first_non_finite_tensor(tree: Any, where: str) -> Optional[str]:
    """``"<where>.<key>... holds N non-finite values of M"`` for the first floating tensor in ``tree`` (nested
    dicts and lists) with a NaN or inf; None if every one is finite."""
    if isinstance(tree, torch.Tensor):
        if tree.is_floating_point() or tree.is_complex():
            finite = torch.isfinite(tree)
            if not bool(finite.all()):
                return f"{where} holds {int((~finite).sum())} non-finite values of {tree.numel()}"
        return None
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) if isinstance(tree, (list, tuple)) else ()
    for key, value in items:
        bad = first_non_finite_tensor(value, f"{where}.{key}")
        if bad is not None:
            return bad
    return None


def task_shape(task: str, obs_dim: int, action_dim: int, hidden_sizes: Sequence[int]) -> dict[str, Any]:
    """The ``"shape"`` section of a checkpoint: what a network loaded from it must match."""
    return {
        "task": str(task),
        "obs_dim": int(obs_dim),
        "action_dim": int(action_dim),
        "hidden_sizes": [int(h) for h in hidden_sizes],
    }


def checkpoint_shape(data: dict[str, Any]) -> dict[str, Any]:
    """The shape a checkpoint was written for; derived from its policy section if it predates ``"shape"``."""
    shape = data.get("shape")
    if isinstance(shape, dict):
        return shape
    policy = data.get("policy") or {}
    return task_shape(
        (policy.get("task") or {}).get("name", "?"),
        policy.get("obs_dim", -1),
        policy.get("action_dim", -1),
        (policy.get("agent_config") or {}).get("hidden_sizes", []),
    )


def _describe(shape: dict[str, Any]) -> str:
    return (
        f"task {shape['task']}, obs {shape['obs_dim']}, action {shape['action_dim']}, "
        f"hidden {list(shape['hidden_sizes'])}"
    )


def check_compatible(
    data: dict[str, Any],
    obs_dim: int,
    action_dim: int,
    hidden_sizes: Sequence[int],
    task: Optional[str] = None,
    source: str | Path = "checkpoint",
) -> None:
    """Refuse (one-line :class:`CheckpointError` naming both shapes) a checkpoint of another task or network.

    ``task=None`` skips the task-name check (a caller that only needs matching tensor shapes).
    """
    saved = checkpoint_shape(data)
    wanted = task_shape(task if task is not None else saved["task"], obs_dim, action_dim, hidden_sizes)
    if any(saved.get(key) != value for key, value in wanted.items()):
        raise CheckpointError(f"{source} holds ({_describe(saved)}), which does not fit ({_describe(wanted)})")


def one_line(err: BaseException) -> str:
    """An error's message on one line (torch's load_state_dict lists each mismatch on a line of its own)."""
    parts = [part.strip() for part in str(err).splitlines() if part.strip()]
    return "; ".join(parts) if parts else type(err).__name__


@contextlib.contextmanager
def restoring_from(path: str | Path) -> Iterator[None]:
    """Turn what a hand-edited or damaged checkpoint makes the restoring code raise (a missing key, a tensor of
    the wrong shape, a section of the wrong type) into a one-line :class:`CheckpointError` naming ``path``;
    config refusals (:class:`ConfigError`) pass through as they are."""
    try:
        yield
    except (CheckpointError, ConfigError):
        raise
    except KeyError as err:
        key = err.args[0] if err.args else "?"
        raise CheckpointError(f"checkpoint {path} does not load: it has no {key!r} entry") from None
    except (ValueError, RuntimeError, TypeError, IndexError, AttributeError) as err:
        raise CheckpointError(f"checkpoint {path} does not load: {one_line(err)}") from None
