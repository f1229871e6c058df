"""Sweeps over seeds and hyperparameters: ``python -m ddpg_uav.cli.sweep -m task=position 'seed=range(5)' ...``.

The same Hydra app as :mod:`ddpg_uav.cli.train` (same ``conf/``, same run dirs), with a task function that makes a
multirun safe to run long and to run again:

* each job records its outcome in ``<job>/job_status.json`` (``running`` -> ``completed`` / ``failed`` /
  ``interrupted``, with the error's type, its one-line message and the traceback). Hydra itself keeps a failed
  job's exception only in memory (``JobReturn.return_value``) and re-raises it after the whole batch; nothing
  lands in the job dir, so without this file the aggregate could not say why a job died;
* a config error is raised as an exception, not ``sys.exit(2)`` as the CLI does: ``SystemExit`` is not an
  ``Exception``, so Hydra's ``run_job`` would not catch it and, in a joblib worker, it takes the pool (and every
  other job of the sweep) down with it;
* a job whose dir already holds a finished run (``checkpoints/latest.pt`` and ``eval/metrics.json``, which
  training writes last; with seeds side by side, ``train.num_seeds``, every member's) of the same config is
  skipped: rerunning a sweep with ``hydra.sweep.dir=<that dir>`` trains only what is missing. A job cut off
  midway resumes when training supports ``train.resume``.

Hydra runs every job of a batch even when one fails (the basic sweeper sends one batch by default and reads
the results afterwards), then exits non-zero naming the first failure; ``python -m ddpg_uav.cli.aggregate`` reads
what the others wrote.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any, Optional

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf, open_dict

from ddpg_uav.cli.common import run_training
from ddpg_uav.config import register_configs, renamed_overrides, to_plain, validate
from ddpg_uav.errors import CheckpointError, ConfigError, JobFailed, SweepError, error_line
from ddpg_uav.training.layout import (
    FINAL_CHECKPOINT,
    is_finished,
    is_group_dir,
    read_status,
    write_status,
)
from ddpg_uav.training.resume import changed_keys, saved_run_config

# Keys that say where or how verbosely a run works, not what it computes: a rerun may change them freely.
NON_IDENTITY_KEYS = (
    ("train", "progress"),
    ("train", "resume"),
    ("eval", "outputs_root"),
    ("eval", "run"),
    ("eval", "out_dir"),
    ("eval", "figures"),  # drawn or not, the same metrics and weights (and a job of an older sweep is skipped)
)


def config_digest(cfg: DictConfig) -> str:
    """A short hash of the resolved job config, less :data:`NON_IDENTITY_KEYS`: equal digests, same run."""
    plain = OmegaConf.to_container(cfg, resolve=True, enum_to_str=True)
    assert isinstance(plain, dict)
    plain.pop("hydra", None)
    agent = plain.get("agent")
    if isinstance(agent, dict) and isinstance(agent.get("extras"), dict):
        agent.update(agent.pop("extras"))  # flat, as before agent.extras: a finished job of an older sweep is skipped
    for group, key in NON_IDENTITY_KEYS:
        section = plain.get(group)
        if isinstance(section, dict):
            section.pop(key, None)
    text = json.dumps(plain, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _saved_config_is(cfg: DictConfig, run_dir: Path) -> bool:
    """Whether the run saved in ``run_dir`` was trained with ``cfg`` where both have a key (``changed_keys``, the
    rule a resume applies): a config digest also changes when keys are added to the config, and a run finished
    before they existed took their defaults. False when the dir holds no saved run config."""
    try:
        saved = saved_run_config(run_dir)
    except (CheckpointError, ConfigError, OSError):
        return False
    plain = {key: value for key, value in to_plain(cfg).items() if key != "hydra"}
    return not changed_keys(saved, plain, ignore=[".".join(key) for key in NON_IDENTITY_KEYS])


def _set_resume(cfg: DictConfig, run_dir: Path) -> bool:
    """Point ``train.resume`` at ``run_dir`` when it holds a checkpoint of a cut-off run and training has the key."""
    saved = (run_dir / FINAL_CHECKPOINT).is_file() or is_group_dir(run_dir)
    if not saved or "resume" not in cfg.train or cfg.train.resume is not None:
        return False
    with open_dict(cfg):
        cfg.train.resume = str(run_dir)
    return True


def run_job(cfg: DictConfig, run_dir: Path, task: Optional[Callable[[DictConfig], Any]] = None) -> Any:
    """One sweep job in ``run_dir``: skip it if finished, else train (resuming a cut-off run), recording the outcome.

    Raises :class:`SweepError` if ``run_dir`` holds a finished run of another config, and re-raises whatever
    training raised (a :class:`~ddpg_uav.config.ConfigError` for a bad value) after recording it.
    """
    overrides = list(HydraConfig.get().overrides.task) if HydraConfig.initialized() else []
    digest = config_digest(cfg)
    previous = read_status(run_dir)
    common = {"overrides": overrides, "config_digest": digest, "host": socket.gethostname(), "pid": os.getpid()}
    known = previous.get("config_digest") if previous else None
    if previous is not None and known is not None and known != digest and not _saved_config_is(cfg, run_dir):
        # a job number names another config when the sweep's overrides changed: never mix two runs in one dir
        state = "finished run" if is_finished(run_dir) else f"{previous.get('status', 'unknown')} job"
        raise SweepError(
            f"{run_dir} holds a {state} of another config (overrides {previous.get('overrides')}); "
            f"rerun the same sweep, or sweep into a new hydra.sweep.dir"
        )
    if is_finished(run_dir):
        older = " (its config predates keys added since, and equals this one where both have a key)"
        print(
            f"ddpg-uav-sweep: {run_dir} is finished; skipped{older if known not in (None, digest) else ''}", flush=True
        )
        write_status(
            run_dir,
            **{**(previous or {}), **common, "status": "completed", "skipped_at": time.strftime("%Y-%m-%dT%H:%M:%S")},
        )
        return None
    started = time.time()
    write_status(run_dir, **common, status="running", started=started)
    try:
        validate(cfg)  # a bad value becomes an ordinary exception here, before the CLI would sys.exit(2)
        resumed = _set_resume(cfg, run_dir)
        try:
            result = task(cfg) if task is not None else run_training(cfg, run_dir, overrides)
        except SystemExit as err:  # the CLI's exit; keep it from killing a joblib worker pool
            raise JobFailed(err) from err
    except BaseException as err:
        interrupted = isinstance(err, KeyboardInterrupt) or (isinstance(err, JobFailed) and err.interrupted)
        write_status(
            run_dir,
            **common,
            status="interrupted" if interrupted else "failed",
            started=started,
            ended=time.time(),
            error=error_line(err),
            error_type=type(err).__name__,
            traceback="".join(traceback.format_exception(type(err), err, err.__traceback__)),
        )
        raise
    write_status(
        run_dir, **common, status="completed", started=started, ended=time.time(), resumed=resumed, result=result
    )
    return result


@hydra.main(config_path="../../conf", config_name="config", version_base="1.3")
def _sweep_main(cfg: DictConfig) -> Any:
    return run_job(cfg, Path(HydraConfig.get().runtime.output_dir))


def main() -> None:
    register_configs()
    sys.argv = [sys.argv[0], *renamed_overrides(sys.argv[1:])]  # agent.n_steps=1,3: the flat keys, as aliases
    _sweep_main()


if __name__ == "__main__":
    main()
