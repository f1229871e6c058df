"""One row per seed of a task's default and the across-seed figures over them (the learning success rate, with its
Wilson interval; wall time, time over the optimum and command activity, median and worst): what ``make seeds``
publishes and what a group of seeds trained side by side (``train.num_seeds``) writes in its parent dir."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ddpg_uav.evaluation.across_seeds import job_seed
from ddpg_uav.evaluation.episodes import wilson_interval
from ddpg_uav.training.layout import read_status

FINAL_METRICS = Path("eval") / "metrics.json"
THRESHOLD = 0.99


def _shown(run_dir: Path) -> str:
    """``run_dir`` relative to the working directory where it lies below it (a committed table then names no
    machine's absolute path), else as given."""
    try:
        return str(Path(run_dir).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(run_dir)


def seed_record(run_dir: Path) -> dict[str, Any]:
    """One seed's row: its best.pt test figures, or ``status`` saying why there are none."""
    overrides = run_dir / ".hydra" / "overrides.yaml"
    seed = job_seed(run_dir, None if overrides.is_file() else [])
    record: dict[str, Any] = {"seed": seed, "run_dir": _shown(run_dir)}
    try:
        metrics = json.loads((run_dir / FINAL_METRICS).read_text())
    except (OSError, ValueError):
        return {**record, "status": "unfinished"}
    keys = ("success_rate", "time_ratio_mean", "command_rate_mean", "train_wall_time_s", "train_steps")
    record.update({key: metrics.get(key) for key in keys})
    status = read_status(run_dir) or {}
    job_wall = None
    if status.get("status") == "completed" and not status.get("resumed") and "ended" in status:
        job_wall = float(status["ended"]) - float(status["started"])
    record.update(
        wall_s=job_wall if job_wall is not None else metrics.get("train_wall_time_s"),
        status="ok",
        reached_stop_score=metrics.get("reached_stop_score"),
        best_validation_score=metrics.get("best_validation_score"),
        attempts=metrics.get("restarts", 0) + 1,
    )
    return record


def learned(record: dict[str, Any], threshold: float = THRESHOLD) -> bool:
    """Whether a seed's best.pt reached ``threshold`` test success (a run that never finished did not)."""
    return record["status"] == "ok" and (record.get("success_rate") or 0.0) >= threshold


def _median_max(values: Sequence[Optional[float]]) -> tuple[Optional[float], Optional[float]]:
    finite = [float(v) for v in values if v is not None and np.isfinite(v)]
    if not finite:
        return None, None
    return float(np.median(finite)), float(np.max(finite))


def summarize_seeds(records: Sequence[dict[str, Any]], threshold: float = THRESHOLD) -> dict[str, Any]:
    """The across-seed figures of :func:`seed_record` rows (module docstring)."""
    wins = sum(learned(r, threshold) for r in records)
    n = len(records)
    lo, hi = wilson_interval(wins, n) if n else (None, None)
    wall = _median_max([r.get("wall_s") for r in records])
    ratio = _median_max([r.get("time_ratio_mean") for r in records])
    rate = _median_max([r.get("command_rate_mean") for r in records])
    return {
        "seeds": n,
        "threshold": threshold,
        "learned": wins,
        "learned_fraction": wins / n if n else None,
        "learned_ci95": [lo, hi],
        "not_learned": [r["seed"] for r in records if not learned(r, threshold)],
        "wall_s_median": wall[0],
        "wall_s_max": wall[1],
        "time_ratio_median": ratio[0],
        "time_ratio_worst": ratio[1],
        "command_rate_median": rate[0],
        "command_rate_worst": rate[1],
    }


def _fmt(value: Any, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def markdown(
    task: str, summary: dict[str, Any], records: Sequence[dict[str, Any]], command: str, seeds: str = "fresh seeds"
) -> str:
    """The table of one task's seeds, headline first."""
    s = summary
    lo, hi = s["learned_ci95"]
    lines = [
        f"**{task}**: {s['learned']} of {s['seeds']} {seeds} learn (best.pt >= {s['threshold']:.0%} test "
        f"success; 95% Wilson interval {_fmt(lo, '.2f')}-{_fmt(hi, '.2f')}); wall median "
        f"{_fmt(s['wall_s_median'], '.0f')} s, max {_fmt(s['wall_s_max'], '.0f')} s; time over the optimum "
        f"median {_fmt(s['time_ratio_median'], '.3f')}x, worst {_fmt(s['time_ratio_worst'], '.3f')}x; command "
        f"activity median {_fmt(s['command_rate_median'], '.2f')}/s, worst {_fmt(s['command_rate_worst'], '.2f')}/s.",
        "",
        f"Command: `{command}`",
        "",
        "| seed | test success | time / optimum | command [1/s] | wall [s] | transitions | attempts | stop score |",
        "|---:|---:|---:|---:|---:|---:|---:|:---|",
    ]
    for r in sorted(records, key=lambda r: (r["seed"] is None, r["seed"])):
        if r["status"] != "ok":
            lines.append(f"| {r['seed']} | {r['status']} | | | | | | |")
            continue
        reached = {True: "reached", False: "not reached", None: "-"}[r.get("reached_stop_score")]
        lines.append(
            f"| {r['seed']} | {_fmt(r['success_rate'], '.3f')} | {_fmt(r['time_ratio_mean'], '.3f')} | "
            f"{_fmt(r['command_rate_mean'], '.2f')} | {_fmt(r['wall_s'], '.0f')} | "
            f"{_fmt(r['train_steps'], 'd')} | {r['attempts']} | {reached} |"
        )
    return "\n".join(lines) + "\n"
