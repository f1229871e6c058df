"""Evaluate a trained policy: ``python -m ddpg_uav.evaluate [task=position] [eval.run=DIR|FILE] [eval.*=...]``.

Runs ``eval.episodes`` test episodes with a = mu(s) (eq. 25, no noise) from seeds ``seed + eval.seed_offset``
and writes into ``<run>/eval/`` (or ``eval.out_dir``): ``metrics.json``, ``episodes.csv`` and the
paper-style figure (``trajectories.png``: Fig. 8 or Fig. 9 layout; ``returns.png`` for ``task=gym``).
Without ``eval.run`` it takes the newest run of the task under ``eval.outputs_root``, else the policy
shipped with the package.
"""

from __future__ import annotations

import csv
import json
import sys
import time
from pathlib import Path
from typing import Any, Optional

import hydra
import numpy as np
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from ddpg_uav import optimum, plotting
from ddpg_uav.checkpoint import CheckpointError, load_checkpoint
from ddpg_uav.config import (
    AttitudeTaskConfig,
    ConfigError,
    GymTaskConfig,
    PositionTaskConfig,
    register_configs,
    to_plain,
    validate,
)
from ddpg_uav.evaluation import EpisodeResults, PolicyFn, run_episodes, summarize
from ddpg_uav.policy import SHIPPED_DIR, load_policy, resolve_checkpoint
from ddpg_uav.tasks import task_name, task_params

_TASK_SCHEMAS = {"position": PositionTaskConfig, "attitude": AttitudeTaskConfig, "gym": GymTaskConfig}


def task_config_from_plain(values: dict[str, Any]) -> Any:
    """Rebuild a typed task config from the plain dict a checkpoint stores."""
    schema = _TASK_SCHEMAS.get(str(values.get("name")))
    if schema is None:
        raise CheckpointError(f"checkpoint names an unknown task {values.get('name')!r}")
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(schema), values))


def time_to_goal_ratio(task_cfg: Any, results: EpisodeResults) -> Optional[np.ndarray]:
    """Per-episode steps * dt over the physical minimum time (PAPER-NOTES item 6); None for ``task=gym``."""
    params = task_params(task_cfg)
    if params is None or results.start_states is None or results.targets is None:
        return None
    states = results.start_states
    if task_name(task_cfg) == "attitude":
        best = optimum.attitude_min_time(
            results.targets - states[:, 2],  # eq. (9) heading error at the start; attitude_min_time wraps it
            params.speed, params.na_max, params.heading_tolerance, params.g,
        )
    else:
        best = optimum.position_min_time(
            states[:, 3], states[:, 5], states[:, 2], results.targets[:, 0], results.targets[:, 1],
            params.speed, params.na_max, params.d_min, params.g,
        )
    taken = results.steps * params.dt
    with np.errstate(divide="ignore", invalid="ignore"):
        # an optimum below one decision cycle cannot be beaten by the discrete policy: floor it at dt
        return taken / np.maximum(best, params.dt)


def write_episodes_csv(path: Path, results: EpisodeResults, time_ratio: Optional[np.ndarray]) -> Path:
    columns = ["episode", "return", "steps"]
    rows: list[list[Any]] = [list(range(len(results.returns))), results.returns.tolist(), results.steps.tolist()]
    if results.success is not None:
        columns += ["success", "final_error"]
        rows += [results.success.astype(int).tolist(), results.final_error.tolist()]
        columns += ["start_v", "start_theta", "start_psi", "start_x", "start_y", "start_z"]
        rows += [results.start_states[:, i].tolist() for i in range(6)]
        targets = np.atleast_2d(results.targets.T).T
        target_names = ["target_x", "target_z"] if targets.shape[1] == 2 else ["target_heading"]
        columns += target_names
        rows += [targets[:, i].tolist() for i in range(targets.shape[1])]
    if time_ratio is not None:
        columns.append("time_ratio")
        rows.append(time_ratio.tolist())
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        writer.writerows(zip(*rows))
    return path


def write_report(
    out_dir: Path, task_cfg: Any, results: EpisodeResults, extra: dict[str, Any]
) -> tuple[dict[str, Any], list[Path]]:
    """Write metrics.json, episodes.csv and the figure into ``out_dir``; return the metrics and the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    ratio = time_to_goal_ratio(task_cfg, results)
    metrics = {**summarize(results, ratio), **extra, "task": to_plain(task_cfg)}
    paths = [out_dir / "metrics.json", write_episodes_csv(out_dir / "episodes.csv", results, ratio)]
    paths[0].write_text(json.dumps(metrics, indent=2, default=float) + "\n")
    name = task_name(task_cfg)
    if name != "gym":
        fig = plotting.episodes_figure(name, task_params(task_cfg), results.trajectories)
    else:
        fig = plotting.histogram(results.returns, f"{task_cfg.env_id}: {len(results.returns)} test episodes",
                                 "episode return")
    paths.append(plotting.save_figure(fig, out_dir / ("returns.png" if name == "gym" else "trajectories.png")))
    return metrics, paths


def newest_run(outputs_root: Path, task: str) -> Optional[Path]:
    """The newest run dir under ``outputs_root/<task>/`` that has a checkpoint."""
    runs = sorted(p for p in (outputs_root / task).glob("*") if (p / "checkpoints").is_dir())
    return runs[-1] if runs else None


def _explicit_task_override() -> Optional[str]:
    for override in HydraConfig.get().overrides.task:
        if override.startswith("task="):
            return override.split("=", 1)[1]
    return None


def evaluate(cfg: DictConfig) -> dict[str, Any]:
    typed = validate(cfg)
    ev = typed.eval
    requested_task = task_name(typed.task)
    source = ev.run
    if source is None:
        run = newest_run(Path(ev.outputs_root), requested_task)
        source = str(run) if run is not None else requested_task
    checkpoint_path = resolve_checkpoint(source)
    checkpoint = load_checkpoint(checkpoint_path)
    task_cfg = task_config_from_plain(checkpoint["policy"]["task"])
    explicit = _explicit_task_override()
    if explicit is not None and explicit != task_name(task_cfg):
        raise ConfigError(f"task={explicit} was asked for, but {checkpoint_path} holds a {task_name(task_cfg)} policy")
    policy: PolicyFn = load_policy(checkpoint_path)
    if ev.out_dir is not None:
        out_dir = Path(ev.out_dir)
    elif checkpoint_path.parent.name == "checkpoints":
        out_dir = checkpoint_path.parent.parent / "eval"
    else:  # a shipped policy or a loose file: never write into the package
        out_dir = Path(ev.outputs_root) / "eval" / task_name(task_cfg) / time.strftime("%Y-%m-%d_%H-%M-%S")
    seed = typed.seed + ev.seed_offset
    started = time.perf_counter()
    results = run_episodes(policy, task_cfg, ev.episodes, seed, ev.num_envs, ev.figure_episodes)
    extra = {"checkpoint": str(checkpoint_path), "seed": seed, "shipped": checkpoint_path.parent == SHIPPED_DIR,
             "wall_time_s": time.perf_counter() - started}
    metrics, paths = write_report(out_dir, task_cfg, results, extra)
    print(format_summary(metrics))
    for path in paths:
        print(f"wrote {path}")
    return metrics


def format_summary(metrics: dict[str, Any]) -> str:
    rows = [("checkpoint", metrics.get("checkpoint", "")), ("episodes", metrics["episodes"])]
    if "success_rate" in metrics:
        lo, hi = metrics["success_ci95"]
        rows.append(("success rate", f"{metrics['success_rate']:.3f}  (95% CI {lo:.3f}-{hi:.3f})"))
        if metrics.get("median_steps_to_success") is not None:
            rows.append(("steps to success", f"mean {metrics['mean_steps_to_success']:.1f}, "
                                             f"median {metrics['median_steps_to_success']:.0f}"))
        if metrics.get("time_ratio_mean") is not None:
            rows.append(("time / optimum", f"mean {metrics['time_ratio_mean']:.3f}, "
                                           f"median {metrics['time_ratio_median']:.3f}"))
        rows.append(("final error", f"median {metrics['final_error_median']:.4g}, p95 {metrics['final_error_p95']:.4g}"))
    rows.append(("mean return", f"{metrics['mean_return']:.3f}"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k.ljust(width)}  {v}" for k, v in rows)


@hydra.main(config_path="../conf", config_name="evaluate", version_base="1.3")
def _hydra_main(cfg: DictConfig) -> None:
    try:
        evaluate(cfg)
    except (ConfigError, CheckpointError) as err:
        print(f"ddpg-uav-eval: error: {err}", file=sys.stderr)
        sys.exit(2)


def main() -> None:
    register_configs()
    _hydra_main()


if __name__ == "__main__":
    main()
