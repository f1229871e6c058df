"""Facts about a run directory that training, sweeps and reports share: where things lie and what "finished" is.

A run dir (``outputs/<task>/<time>/`` or a sweep job's dir) holds ``.hydra/``, the TensorBoard events,
``checkpoints/`` (latest.pt, best.pt, step_*.pt), ``eval/`` (the test of best.pt; ``eval/final/`` the test of
the final policy) and, for a sweep job, ``job_status.json``.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any, Optional

from ddpg_uav.errors import CheckpointError, RunDirError
from ddpg_uav.files import atomic_write

STATUS_FILE = "job_status.json"
# The parent dir of seeds trained side by side (train.num_seeds > 1) holds this record of the group.
GROUP_MANIFEST = "seed_group.json"
CHECKPOINT_DIR = Path("checkpoints")
FINAL_CHECKPOINT = CHECKPOINT_DIR / "latest.pt"
BEST_CHECKPOINT = CHECKPOINT_DIR / "best.pt"
# Written last by a finished run: its presence (with latest.pt) means "this run finished".
FINAL_METRICS = Path("eval") / "metrics.json"
FINAL_POLICY_METRICS = Path("eval") / "final" / "metrics.json"


def is_finished(run_dir: Path) -> bool:
    """Whether ``run_dir`` holds a finished training run (its final checkpoint and its test metrics); for seeds
    trained side by side, whether every member's run is finished."""
    if is_group_dir(run_dir):
        try:
            return all(is_finished(member) for member in group_member_dirs(run_dir))
        except CheckpointError:
            return False
    return (run_dir / FINAL_CHECKPOINT).is_file() and (run_dir / FINAL_METRICS).is_file()


def read_status(run_dir: Path) -> Optional[dict[str, Any]]:
    """The job's ``job_status.json``, or None if it has none (or an unreadable one)."""
    try:
        data = json.loads((run_dir / STATUS_FILE).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def write_status(run_dir: Path, **fields: Any) -> None:
    """Replace ``job_status.json`` atomically (a reader never sees half a file, even if the job is killed)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    atomic_write(run_dir / STATUS_FILE, json.dumps(fields, indent=2, default=str) + "\n")


def create_unique_dir(path: Path) -> Path:
    """Create ``path`` (and its parents) exclusively; if it exists, the first of ``<path>_1``, ``<path>_2``, ...
    that does not: two runs or reports started in the same second get a directory each. One-line
    :class:`RunDirError` if the directory cannot be created."""
    path = Path(path)
    candidate, n = path, 1
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            try:
                candidate.mkdir()
                return candidate
            except FileExistsError:
                candidate, n = path.with_name(f"{path.name}_{n}"), n + 1
    except OSError as err:
        raise RunDirError(f"cannot create the directory {candidate}: {err.strerror or err}") from None


# The entries of a run dir that training writes into (or, for train.log, Hydra's logging appends to).
WRITTEN_ENTRIES = ("train.log", ".hydra", "checkpoints", "eval", "eval/final")


def refuse_links(run_dir: Path) -> None:
    """One-line :class:`RunDirError` if an entry of ``run_dir`` that training writes into is a symbolic link: a
    run never writes through a link planted in its dir (files it replaces are renamed over, see
    :func:`atomic_path`)."""
    for entry in WRITTEN_ENTRIES:
        if (Path(run_dir) / entry).is_symlink():
            raise RunDirError(f"{Path(run_dir) / entry} is a symbolic link: a run does not write through one")


def check_writable(directory: Path) -> None:
    """Create ``directory`` if needed and prove a file can be written in it; else one-line :class:`RunDirError`.

    A real write, not ``os.access``: we may run as root (access says yes to everything) and the path may
    lie under a regular file or in /proc, which no permission bit describes.
    """
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as err:
        reason = err.strerror or str(err)
        raise RunDirError(f"cannot write the run directory {directory}: {reason}") from None


def remove_stale_temporaries(run_dir: Path) -> list[Path]:
    """Remove the temporary files (``.<name>.<random>.tmp``) that a write cut short (a SIGKILL mid-write) left in
    ``run_dir``, its ``checkpoints/``, ``eval/`` and ``eval/final/``; return them. Called as a run starts or
    resumes, when no write of its own is under way."""
    removed = []
    for sub in ("", "checkpoints", "eval", "eval/final"):
        for tmp in sorted((Path(run_dir) / sub).glob(".*.tmp")):
            if tmp.is_file() and not tmp.is_symlink():
                tmp.unlink(missing_ok=True)
                removed.append(tmp)
    return removed


def is_group_dir(path: Path) -> bool:
    """Whether ``path`` is the parent dir of seeds trained side by side (it holds ``seed_group.json``)."""
    return (Path(path) / GROUP_MANIFEST).is_file()


def read_manifest(run_dir: Path) -> dict[str, Any]:
    """``<run dir>/seed_group.json``: ``{"config": <the group's plain config>, "seeds": [...]}``; a one-line
    :class:`CheckpointError` if it is missing or not one."""
    path = Path(run_dir) / GROUP_MANIFEST
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise CheckpointError(f"{path} cannot be read as a seed group's record: {err}") from None
    if (
        not isinstance(data, dict)
        or not isinstance(data.get("config"), dict)
        or not isinstance(data.get("seeds"), list)
    ):
        raise CheckpointError(f"{path} is not a seed group's record (no config or seeds)")
    return data


def member_dir(run_dir: Path, seed: int) -> Path:
    """Where the member of ``seed`` of seeds trained side by side writes its run: ``<run dir>/seed_<seed>/``."""
    return Path(run_dir) / f"seed_{int(seed)}"


def group_member_dirs(run_dir: Path) -> list[Path]:
    """The members' run dirs of seeds trained side by side, in seed order (``seed_group.json``)."""
    return [member_dir(run_dir, seed) for seed in read_manifest(run_dir)["seeds"]]


def prepare_run_dir(run_dir: Path) -> None:
    """Before a run writes into ``run_dir``: it can be written (:func:`check_writable`), holds no planted link
    (:func:`refuse_links`), and the temporary files a cut-short write left there are removed (said in a line)."""
    check_writable(run_dir)
    refuse_links(run_dir)  # a run never writes through a link planted in its dir
    stale = remove_stale_temporaries(run_dir)
    if stale:
        print(f"removed {len(stale)} temporary file(s) a cut-short write left in {run_dir}", flush=True)
