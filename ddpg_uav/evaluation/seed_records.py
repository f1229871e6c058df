"""One row per seed of a task's default and the across-seed figures over them (the learning success rate, with its
Wilson interval; wall time, time over the optimum and command activity, median and worst): what ``make seeds``
publishes and what a group of seeds trained side by side (``train.num_seeds``) writes in its parent dir.

A moving-target task's report splits its test episodes by the target's motion (``by_target_motion``,
:mod:`ddpg_uav.evaluation.by_motion`): its rows then keep, per motion, the policy's success and time over the
optimum and its time over proportional navigation's (:data:`PN_LAW`) with PN's success, and the summary and the
table add those figures across seeds (:func:`motion_figures`, :func:`summarize_motions`). Every other task's
rows, summary and table are exactly what they were before: the keys appear only where a report has the split."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ddpg_uav.evaluation.across_seeds import job_seed
from ddpg_uav.evaluation.by_motion import BY_MOTION_KEY
from ddpg_uav.evaluation.episodes import wilson_interval
from ddpg_uav.sim.target_motion import MOTIONS
from ddpg_uav.training.layout import read_status

FINAL_METRICS = Path("eval") / "metrics.json"
THRESHOLD = 0.99
PN_LAW = "pn4"
"""The law the weave and the evader are judged against (issue 48: "proportional navigation"): PN with N = 4. Of
the two PN laws it is the faster on the intercept's straight targets at the same success (docs/intercept.md's
baselines: 1.044x against pn3's 1.083x the optimum, both 99.5%)."""
MOTION_KEY = "by_motion"
"""The key of the per-motion figures in a row and in the summary."""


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
    if BY_MOTION_KEY in metrics:  # only the moving-target tasks: every other row stays as it was
        record[MOTION_KEY] = motion_figures(metrics[BY_MOTION_KEY])
    return record


def motion_figures(table: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Per motion of a report's ``by_target_motion`` table, what a seed's row keeps: the policy's test episodes,
    success rate and mean time over the optimum (``time_ratio_mean``, over its ``time_ratio_episodes``
    successes with an exact optimum: None on the weave and the evader, which have none), and against
    :data:`PN_LAW` from the same starts PN's success rate (``pn_success_rate``) and the policy's flight time over
    PN's, median over the ``pn_both_succeeded`` starts both completed (``time_over_pn``: below 1 the policy is
    faster). The PN figures are None where the report flew no such law."""
    figures = {}
    for motion, entry in table.items():
        policy = entry["policy"]
        pn = entry.get("laws", {}).get(PN_LAW, {})
        figures[motion] = {
            "episodes": policy["episodes"],
            "success_rate": policy["success_rate"],
            "time_ratio_mean": policy["time_ratio_mean"],
            "time_ratio_episodes": policy["time_ratio_episodes"],
            "pn_success_rate": pn.get("success_rate"),
            "time_over_pn": pn.get("policy_time_over_law_median"),
            "pn_both_succeeded": pn.get("both_succeeded"),
        }
    return figures


def learned(record: dict[str, Any], threshold: float = THRESHOLD) -> bool:
    """Whether a seed's best.pt reached ``threshold`` test success (a run that never finished did not)."""
    return record["status"] == "ok" and (record.get("success_rate") or 0.0) >= threshold


def _median_worst(
    values: Sequence[Optional[float]], worst: Callable[[list[float]], float] = max
) -> tuple[Optional[float], Optional[float]]:
    """The median and the worst (``worst``: ``max`` for a time or a rate, ``min`` for a success rate) of the finite
    values; (None, None) without one."""
    finite = [float(v) for v in values if v is not None and np.isfinite(v)]
    if not finite:
        return None, None
    return float(np.median(finite)), float(worst(finite))


def _motions_of(records: Sequence[dict[str, Any]]) -> list[str]:
    """The motions any row has figures for, in :data:`MOTIONS` order (one this module does not know last)."""
    seen = {motion for r in records for motion in r.get(MOTION_KEY, {})}
    return [m for m in MOTIONS if m in seen] + sorted(seen.difference(MOTIONS))


def summarize_motions(records: Sequence[dict[str, Any]], threshold: float = THRESHOLD) -> dict[str, dict[str, Any]]:
    """Per motion, across the seeds: how many reach ``threshold`` test success on that motion (``learned``, of
    ``seeds``: every seed, so that one that failed, never finished or tested no such target counts as one that
    did not, as in the headline; ``tested``: those whose report has the motion), the success median and worst
    (lowest), the time over the optimum median and worst (highest) of the seeds' means, the time over PN
    median and worst of the seeds' medians, and PN's success median over the same seeds' starts."""
    out = {}
    for motion in _motions_of(records):
        rows = [r[MOTION_KEY][motion] for r in records if r["status"] == "ok" and motion in r.get(MOTION_KEY, {})]
        success = _median_worst([row["success_rate"] for row in rows], min)
        ratio = _median_worst([row["time_ratio_mean"] for row in rows])
        over_pn = _median_worst([row["time_over_pn"] for row in rows])
        pn_success = _median_worst([row["pn_success_rate"] for row in rows], min)
        out[motion] = {
            "seeds": len(records),
            "tested": len(rows),
            "learned": sum((row["success_rate"] or 0.0) >= threshold for row in rows),
            "success_median": success[0],
            "success_worst": success[1],
            "time_ratio_median": ratio[0],
            "time_ratio_worst": ratio[1],
            "time_over_pn_median": over_pn[0],
            "time_over_pn_worst": over_pn[1],
            "pn_success_median": pn_success[0],
        }
    return out


def summarize_seeds(records: Sequence[dict[str, Any]], threshold: float = THRESHOLD) -> dict[str, Any]:
    """The across-seed figures of :func:`seed_record` rows (module docstring)."""
    wins = sum(learned(r, threshold) for r in records)
    n = len(records)
    lo, hi = wilson_interval(wins, n) if n else (None, None)
    wall = _median_worst([r.get("wall_s") for r in records])
    ratio = _median_worst([r.get("time_ratio_mean") for r in records])
    rate = _median_worst([r.get("command_rate_mean") for r in records])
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
        # only where some row has the split by motion: every other task's summary stays as it was
        **({MOTION_KEY: summarize_motions(records, threshold)} if any(MOTION_KEY in r for r in records) else {}),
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
    if MOTION_KEY in s:
        lines += ["", *motion_table(s[MOTION_KEY], s["threshold"])]
    return "\n".join(lines) + "\n"


def _pair(median: Optional[float], worst: Optional[float], spec: str, unit: str = "") -> str:
    return "-" if median is None else f"{format(median, spec)}{unit} / {_fmt(worst, spec)}{unit}"


def motion_table(by_motion: dict[str, dict[str, Any]], threshold: float) -> list[str]:
    """The lines of the by-motion table under a moving-target task's seed table: one row per target motion."""
    lines = [
        f"By target motion, over each seed's test starts of that motion. PN is `{PN_LAW}`, proportional navigation "
        "with N = 4, flown from the same starts; time / PN is a seed's median over the starts both completed "
        "(below 1: the policy is faster). The weave and the evader have no optimum; time / optimum is, as above, "
        "over the successes whose optimum is exact.",
        "",
        f"| target | seeds >= {threshold:.0%} | success, median / worst | time / optimum, median / worst "
        "| time / PN, median / worst | PN success, median |",
        "|:---|---:|---:|---:|---:|---:|",
    ]
    for motion, m in by_motion.items():
        lines.append(
            f"| {motion} | {m['learned']} of {m['seeds']} | {_pair(m['success_median'], m['success_worst'], '.3f')} | "
            f"{_pair(m['time_ratio_median'], m['time_ratio_worst'], '.3f', 'x')} | "
            f"{_pair(m['time_over_pn_median'], m['time_over_pn_worst'], '.3f', 'x')} | "
            f"{_fmt(m['pn_success_median'], '.3f')} |"
        )
    return lines
