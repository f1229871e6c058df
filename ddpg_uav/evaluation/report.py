"""Test reports: ``metrics.json``, ``episodes.csv`` and the paper-style figure of a batch of test episodes (no
figure with ``eval.figures=false``).

Every report names the policy it tested (``policy``, ``checkpoint``), so two numbers for one run can always be
told apart: a training run writes ``<run>/eval/`` for ``checkpoints/best.pt`` (what ``make eval RUN=<run>`` and
``load_policy(<run>)`` load) and ``<run>/eval/final/`` for the policy the loop ended with.
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ddpg_uav.config import to_plain
from ddpg_uav.evaluation import plotting
from ddpg_uav.evaluation.by_motion import BY_MOTION_KEY, format_breakdown, motion_breakdown
from ddpg_uav.evaluation.episodes import EpisodeResults, episode_command_activity, steps_over_optimum, summarize
from ddpg_uav.files import atomic_path, atomic_write
from ddpg_uav.sim.target_motion import TARGET_COLUMNS
from ddpg_uav.sim.turbulence import Turbulence, intensity
from ddpg_uav.tasks import Task, as_task

# What each kind of tested policy is, in the words a report uses.
POLICY_LABELS = {
    "best": "checkpoints/best.pt: the checkpoint with the best validation score during training "
    "(what make eval RUN=<run> and load_policy(<run>) load)",
    "final": "checkpoints/latest.pt: the run's newest weights (once training finished, the policy the loop ended with)",
    "shipped": "a policy shipped with the package (ddpg_uav/policies/)",
    "checkpoint": "a checkpoint file",
}


def report_label(checkpoint: Path, kind: str) -> dict[str, str]:
    """The ``policy`` / ``policy_description`` / ``checkpoint`` fields that say which policy a report tested."""
    if kind not in POLICY_LABELS:
        raise ValueError(f"kind must be one of {sorted(POLICY_LABELS)}, got {kind!r}")
    return {"policy": kind, "policy_description": POLICY_LABELS[kind], "checkpoint": str(checkpoint)}


def headline(metrics: dict[str, Any]) -> dict[str, Any]:
    """The few numbers of a report that another report quotes beside its own."""
    keys = ("policy", "checkpoint", "episodes", "success_rate", "time_ratio_mean", "mean_return")
    return {k: metrics[k] for k in keys if k in metrics}


def time_to_goal_ratio(task: Task | Any, results: EpisodeResults) -> Optional[np.ndarray]:
    """Per-episode steps * dt over the physical minimum time (PAPER-NOTES item 6); None for ``task=gym``."""
    task = as_task(task)
    if task.params is None or results.start_states is None or results.targets is None:
        return None
    best = task.min_time(results.start_states, results.targets)
    assert best is not None  # None only for task=gym
    return steps_over_optimum(results.steps, task.dt, best)


# A target's columns by its width: the attitude task's psi_T, the position task's point, the endpoint task's both,
# the moving-target tasks' target row (ddpg_uav.sim.target_motion).
_TARGET_COLUMNS = {
    1: ["target_heading"],
    2: ["target_x", "target_z"],
    3: ["target_x", "target_z", "target_heading"],
    len(TARGET_COLUMNS): [f"target_{name}" for name in TARGET_COLUMNS],  # the moving target's row at the start
}
# The 3-D tasks' targets: a point in space (x, y, z), the endpoint task's with psi_T (widths 3 and 4 of their own).
_CLIMB_TARGET_COLUMNS = {
    "position3d": ["target_x", "target_y", "target_z"],
    "endpoint3d": ["target_x", "target_y", "target_z", "target_heading"],
}


def target_columns(task: str, width: int) -> list[str]:
    """The episodes.csv columns of a ``task``'s target of ``width`` entries."""
    return _CLIMB_TARGET_COLUMNS.get(task) or _TARGET_COLUMNS[width]


def write_episodes_csv(
    path: Path, results: EpisodeResults, time_ratio: Optional[np.ndarray], task: Optional[str] = None
) -> Path:
    """One row per episode: its return, steps, outcome, start, target (``task`` names the target's columns where
    its width alone does not), time ratio and command activity."""
    columns = ["episode", "return", "steps"]
    rows: list[list[Any]] = [list(range(len(results.returns))), results.returns.tolist(), results.steps.tolist()]
    if results.success is not None:
        assert results.final_error is not None and results.start_states is not None and results.targets is not None
        columns += ["success", "final_error"]
        rows += [results.success.astype(int).tolist(), results.final_error.tolist()]
        columns += ["start_v", "start_theta", "start_psi", "start_x", "start_y", "start_z"]
        rows += [results.start_states[:, i].tolist() for i in range(6)]
        targets = np.atleast_2d(results.targets.T).T
        columns += target_columns(task or "", targets.shape[1])
        rows += [targets[:, i].tolist() for i in range(targets.shape[1])]
    if time_ratio is not None:
        columns.append("time_ratio")
        rows.append(time_ratio.tolist())
    activity = episode_command_activity(results)
    if activity is not None:
        columns += list(activity)
        rows += [values.tolist() for values in activity.values()]
    with atomic_path(path) as tmp, tmp.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        writer.writerows(zip(*rows))
    return path


TIME_RATIO_FIGURE = "time_ratio.png"
"""A UAV report's histogram of flight time over the optimum, one count per successful test episode."""


def time_ratio_figure(task: Task, results: EpisodeResults, ratio: Optional[np.ndarray]) -> Optional[Any]:
    """The histogram of the successful episodes' time over the optimum, or None when none succeeded."""
    if ratio is None or results.success is None:
        return None
    won = ratio[results.success & np.isfinite(ratio)]
    if won.size == 0:
        return None
    title = (
        f"{task.env_id}: {won.size} of {len(ratio)} test episodes successful\n"
        f"time / optimum: mean {np.mean(won):.3f}x, median {np.median(won):.3f}x"
    )
    return plotting.histogram(won, title, "flight time / optimum (dashed: the optimum)", reference=1.0)


def figure_name(task: Task | Any) -> str:
    """The report figure's file name: the paper-style trajectories of a UAV task, else a return histogram."""
    return "trajectories.png" if as_task(task).is_uav else "returns.png"


def _copy(source: Path, target: Path) -> None:
    with atomic_path(target) as tmp:
        shutil.copyfile(source, tmp)


def write_report(
    out_dir: Path,
    task: Task | Any,
    results: EpisodeResults,
    extra: dict[str, Any],
    figure_of_same_results: Optional[Path] = None,
    figures: bool = True,
) -> tuple[dict[str, Any], list[Path]]:
    """Write metrics.json, episodes.csv, the figure and (a UAV task with a success) the time-ratio histogram
    ``time_ratio.png`` into ``out_dir``, each atomically (a symlink in its place is replaced, never written
    through); return the metrics and the paths written.

    ``figure_of_same_results``: the figure another report drew of these same ``results``, copied with its
    histogram instead of drawn again (the pictures are the same; drawing them costs ~1 s). ``figures=False``
    (``eval.figures``): metrics.json and episodes.csv only, the same bytes. A figure of this name that the call
    did not write (an earlier report's in the same dir) is removed: it pictures other results."""
    task = as_task(task)
    out_dir.mkdir(parents=True, exist_ok=True)
    ratio = time_to_goal_ratio(task, results)
    metrics = {**summarize(results, ratio), **extra, "task": to_plain(task.config)}
    by_motion = motion_breakdown(task, results)  # the moving-target tasks: per motion, beside the guidance laws
    if by_motion is not None:
        metrics[BY_MOTION_KEY] = by_motion
    paths = [out_dir / "metrics.json", write_episodes_csv(out_dir / "episodes.csv", results, ratio, task.name)]
    atomic_write(paths[0], json.dumps(metrics, indent=2, default=float) + "\n")
    if figures:
        paths += _report_figures(out_dir, task, results, ratio, figure_of_same_results)
    for stale in (out_dir / figure_name(task), out_dir / TIME_RATIO_FIGURE):
        if stale not in paths:
            stale.unlink(missing_ok=True)
    return metrics, paths


def _report_figures(
    out_dir: Path, task: Task, results: EpisodeResults, ratio: Optional[np.ndarray], same: Optional[Path]
) -> list[Path]:
    """Draw (or copy from ``same``'s dir) the report's figure and time-ratio histogram; the paths written."""
    figure_path = out_dir / figure_name(task)
    ratio_path = out_dir / TIME_RATIO_FIGURE
    if same is not None:
        _copy(same, figure_path)
        if not (same.parent / TIME_RATIO_FIGURE).is_file():
            return [figure_path]
        _copy(same.parent / TIME_RATIO_FIGURE, ratio_path)
        return [figure_path, ratio_path]
    if task.is_uav:
        fig = task.figure(results.trajectories)
    else:
        fig = plotting.histogram(
            results.returns, f"{task.env_id}: {len(results.returns)} test episodes", "episode return"
        )
    paths = [plotting.save_figure(fig, figure_path)]
    ratios = time_ratio_figure(task, results, ratio)
    if ratios is not None:
        paths.append(plotting.save_figure(ratios, ratio_path))
    return paths


def flight_air(task: Any) -> Optional[str]:
    """What air a UAV task's aircraft flew in, in words ("still air", "wind 10 m/s from 90 deg, turbulence
    moderate"); None for a task without a flight model. ``task`` is the plain dict of a report's ``task``."""
    if not isinstance(task, dict) or "wind_speed" not in task:
        return None
    parts = []
    top = task.get("wind_speed_max")
    if task["wind_speed"] > 0 or (top is not None and top > 0):
        speed = (
            f"{task['wind_speed']:g}" if top is None or top == task["wind_speed"] else f"{task['wind_speed']:g}-{top:g}"
        )
        source = (
            "a direction uniform per episode"
            if task.get("wind_direction") is None
            else f"{task['wind_direction']:g} deg"
        )
        parts.append(f"wind {speed} m/s from {source}")
    turbulence = Turbulence(task.get("turbulence", Turbulence.NONE))
    if turbulence is not Turbulence.NONE:
        sigma = intensity(turbulence, 0.5 * float(task["arena_height"]))
        parts.append(f"{turbulence.value} Dryden turbulence (sigma {sigma:.2f} m/s)")
    return ", ".join(parts) if parts else "still air"


def format_summary(metrics: dict[str, Any]) -> str:
    """The report's headline as aligned ``name  value`` lines: the policy, the episodes, the air, the success rate
    and what came with it, the command's activity, the return, and a flight model's comparison with the point
    mass."""
    rows = [
        ("policy", f"{metrics.get('policy', '?')} ({metrics.get('checkpoint', '')})"),
        *([("flight model", f"JSBSim {metrics.get('aircraft')}")] if metrics.get("flight_model") == "jsbsim" else []),
        (
            "episodes",
            f"{metrics['episodes']} (test seed {metrics['seed']})" if "seed" in metrics else metrics["episodes"],
        ),
    ]
    air = flight_air(metrics.get("task"))
    if air is not None:
        rows.append(("air", air))
    if "success_rate" in metrics:
        rows += _success_rows(metrics)
    for prefix, name in (("", "N_a"), ("vertical_", "N_v")):  # N_v: the 3-D tasks' second command, a_v nv_max
        if f"{prefix}command_rate_mean" in metrics:
            rows.append(
                (
                    f"command {name}",
                    f"mean abs(d{name}/dt) {metrics[f'{prefix}command_rate_mean']:.3g} /s, sign flips "
                    f"{metrics[f'{prefix}command_sign_flip_fraction_mean']:.1%} of decisions, total variation "
                    f"{metrics[f'{prefix}command_total_variation_mean']:.3g} per episode",
                )
            )
    rows.append(("mean return", f"{metrics['mean_return']:.3f}"))
    rows += _flight_model_rows(metrics)
    width = max(len(k) for k, _ in rows)
    lines = [f"{k.ljust(width)}  {v}" for k, v in rows]
    if BY_MOTION_KEY in metrics:  # the moving-target tasks: by motion, the guidance laws on the same starts
        on = " (the policy on JSBSim, the laws on the point mass)" if metrics.get("flight_model") == "jsbsim" else ""
        lines += [f"by target motion, the guidance laws flown from the same starts{on}:"]
        lines += ["  " + line for line in format_breakdown(metrics[BY_MOTION_KEY])]
    return "\n".join(lines)


def _success_rows(metrics: dict[str, Any]) -> list[tuple[str, Any]]:
    """The success rate with its interval, the steps and time it took, and the final error."""
    lo, hi = metrics["success_ci95"]
    rows: list[tuple[str, Any]] = [("success rate", f"{metrics['success_rate']:.3f}  (95% CI {lo:.3f}-{hi:.3f})")]
    if metrics.get("median_steps_to_success") is not None:
        rows.append(
            (
                "steps to success",
                f"mean {metrics['mean_steps_to_success']:.1f}, median {metrics['median_steps_to_success']:.0f}",
            )
        )
    if metrics.get("time_ratio_mean") is not None:
        rows.append(
            ("time / optimum", f"mean {metrics['time_ratio_mean']:.3f}, median {metrics['time_ratio_median']:.3f}")
        )
    rows.append(("final error", f"median {metrics['final_error_median']:.4g}, p95 {metrics['final_error_p95']:.4g}"))
    return rows


def _flight_model_rows(metrics: dict[str, Any]) -> list[tuple[str, Any]]:
    """A flight on another flight model: the point mass's figures on the same starts, and the flight quality."""
    rows: list[tuple[str, Any]] = []
    reference = metrics.get("point_mass")
    if reference is not None:
        ratio = reference.get("time_ratio_mean")
        rows.append(
            (
                "point mass",
                f"same starts: success rate {reference['success_rate']:.3f}"
                + (f", time / optimum mean {ratio:.3f}" if ratio is not None else ""),
            )
        )
    quality = metrics.get("flight_quality")
    if quality is not None:
        rows.append(
            (
                "flight quality",
                f"altitude error mean {quality['altitude_error_mean_m']:.1f} m, "
                f"max {quality['altitude_error_max_m']:.1f} m; "
                f"speed error mean {quality['speed_error_mean_mps']:.1f} m/s, "
                f"max {quality['speed_error_max_mps']:.1f} m/s",
            )
        )
    return rows
