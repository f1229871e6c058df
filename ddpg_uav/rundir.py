"""Facts about a run directory that training, sweeps and reports share: where things lie and what "finished" is.

A run dir (``outputs/<task>/<time>/`` or a sweep job's dir) holds ``.hydra/``, the TensorBoard events,
``checkpoints/`` (latest.pt, best.pt, step_*.pt), ``eval/`` (the test of best.pt; ``eval/final/`` the test of
the final policy) and, for a sweep job, ``job_status.json``.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any, Optional

from ddpg_uav.errors import RunDirError

STATUS_FILE = "job_status.json"
CHECKPOINT_DIR = Path("checkpoints")
FINAL_CHECKPOINT = CHECKPOINT_DIR / "latest.pt"
BEST_CHECKPOINT = CHECKPOINT_DIR / "best.pt"
# Written last by a finished run: its presence (with latest.pt) means "this run finished".
FINAL_METRICS = Path("eval") / "metrics.json"
FINAL_POLICY_METRICS = Path("eval") / "final" / "metrics.json"


def is_finished(run_dir: Path) -> bool:
    """Whether ``run_dir`` holds a finished training run (its final checkpoint and its test metrics)."""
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
    tmp = run_dir / f".{STATUS_FILE}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(fields, indent=2, default=str) + "\n")
    os.replace(tmp, run_dir / STATUS_FILE)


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
