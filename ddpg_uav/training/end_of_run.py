"""The end of a run: the test reports of best.pt and of the final policy on the held-out test starts, the
closing lines, and the summary of a run that has nothing left to do."""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ddpg_uav.config import Config, TrainConfig
from ddpg_uav.errors import RunDirError
from ddpg_uav.evaluation.episodes import EpisodeResults, run_episodes
from ddpg_uav.evaluation.report import figure_name, headline, report_label, write_report
from ddpg_uav.policies import Policy, load_policy
from ddpg_uav.tasks import Task
from ddpg_uav.training.layout import FINAL_METRICS, FINAL_POLICY_METRICS
from ddpg_uav.training.phase_times import LoopTimes, loop_times_text
from ddpg_uav.training.state import LoopState, TrainSummary
from ddpg_uav.training.stop_rules import STOP_RULE_KEYS, reached_stop_score


def run_facts(tc: TrainConfig, s: LoopState, wall: float, loop_times: LoopTimes) -> dict[str, Any]:
    """What both test reports add about the training: its length, time, stop rule and restarts."""
    return {
        "train_steps": s.step,
        "train_episodes": s.episodes,
        "train_wall_time_s": wall,
        "train_loop_time_s": loop_times.as_dict(),
        # None without a stop rule; False: the budget ran out first (closing_lines says so)
        "reached_stop_score": (
            None if tc.stop_at_success is None else reached_stop_score(tc, s.best_score, s.passes_at_stop_score)
        ),
        **{key: getattr(tc, key) for key in STOP_RULE_KEYS},
        "best_validation_score": s.best_score,
        "restarts": s.attempt,
    }


def test_reports(
    final_policy: Policy,
    cfg: Config,
    task: Task,
    run_dir: Path,
    facts: dict[str, Any],
    best_is_final: bool,
    last_good: str,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """(final, best) reports on the same test starts: eval/final/ for the policy the loop ended with, eval/ for
    best.pt (what ``make eval RUN=<run>`` and ``load_policy(<run>)`` give a user), written last: it means
    "finished". ``best_is_final``: best.pt was just written from the final weights, so it flies the same
    episodes and is not flown twice. A report that cannot be written is a RunDirError naming ``last_good``."""
    ckpt_dir = run_dir / "checkpoints"
    try:
        final_results = test_episodes(final_policy, cfg, task)
        final_dir = run_dir / FINAL_POLICY_METRICS.parent
        final_metrics = labelled_report(final_results, ckpt_dir / "latest.pt", "final", cfg, final_dir, facts, task)
        final_figure = final_dir / figure_name(task)
        best_results = final_results if best_is_final else test_episodes(load_policy(ckpt_dir / "best.pt"), cfg, task)
        best_metrics = labelled_report(
            best_results,
            ckpt_dir / "best.pt",
            "best",
            cfg,
            run_dir / FINAL_METRICS.parent,
            {**facts, "final_policy": headline(final_metrics)},
            task,
            figure_of_same_results=final_figure if best_is_final and cfg.eval.figures else None,
        )
    except OSError as err:
        raise RunDirError(
            f"cannot write the evaluation report in {run_dir / 'eval'}: {err.strerror or err}; {last_good}"
        ) from None
    return final_metrics, best_metrics


def test_episodes(policy: Policy, cfg: Config, task: Optional[Task] = None) -> EpisodeResults:
    """``policy`` flown from the run's held-out test starts (``seed + eval.seed_offset``)."""
    return run_episodes(
        policy,
        task if task is not None else cfg.task,
        cfg.eval.episodes,
        cfg.seed + cfg.eval.seed_offset,
        cfg.eval.num_envs,
        cfg.eval.figure_episodes,
    )


def labelled_report(
    results: EpisodeResults,
    checkpoint: Path,
    kind: str,
    cfg: Config,
    out_dir: Path,
    extra: dict[str, Any],
    task: Optional[Task] = None,
    figure_of_same_results: Optional[Path] = None,
) -> dict[str, Any]:
    """Write the test report of the policy saved as ``checkpoint`` into ``out_dir``, naming it (``write_report``
    says what ``figure_of_same_results`` is); its figures only with ``eval.figures``."""
    label = {**report_label(checkpoint, kind), "seed": cfg.seed + cfg.eval.seed_offset}
    metrics, _ = write_report(
        out_dir,
        task if task is not None else cfg.task,
        results,
        {**label, **extra},
        figure_of_same_results,
        figures=cfg.eval.figures,
    )
    return metrics


def _test_headline(metrics: dict[str, Any]) -> str:
    if "success_rate" in metrics:
        return f"success {metrics['success_rate']:.3f}"
    return f"mean return {metrics['mean_return']:.2f}"


def _missed_stop_text(metrics: dict[str, Any]) -> str:
    best = metrics.get("best_validation_score")
    rule = ", ".join(f"train.{key}={metrics[key]}" for key in STOP_RULE_KEYS if metrics.get(key) is not None)
    return (
        f"stop score NOT reached: the budget ran out before a validation pass met {rule} (best validation "
        f"score {'none' if best is None else f'{best:.3f}'}; best.pt holds the best pass)\n"
    )


def closing_lines(summary: TrainSummary) -> str:
    """What a finished run prints: both test reports, each named, and the commands that read the run."""
    m, f = summary.metrics, summary.final_metrics
    return (
        f"done: {summary.steps} steps, {summary.episodes} episodes in {summary.wall_time_s:.0f} s\n"
        + (_missed_stop_text(m) if m.get("reached_stop_score") is False else "")
        + (f"restarts: {m['restarts']} (train.restart_below: each a fresh agent)\n" if m.get("restarts") else "")
        + (f"{loop_times_text(m['train_loop_time_s'])}\n" if "train_loop_time_s" in m else "")
        + f"test of checkpoints/best.pt (what make eval RUN=<run> loads): {_test_headline(m)} over "
        f"{m['episodes']} episodes -> {summary.run_dir / FINAL_METRICS}\n"
        f"test of the final policy (latest.pt): {_test_headline(f)} -> "
        f"{summary.run_dir / FINAL_POLICY_METRICS}\n"
        f"run dir: {summary.run_dir}\nevaluate: make eval RUN={shlex.quote(str(summary.run_dir))}\n"
        "tensorboard: make tensorboard"
    )


def finished_summary(resumed: dict[str, Any], tc: TrainConfig, run_dir: Path) -> Optional[TrainSummary]:
    """The summary of a run that has nothing left to do (budget spent and its final evaluation written at that
    step), else None. A run stopped during its final evaluation is not finished: the resume redoes it."""
    progress = resumed["progress"]
    step, episodes = int(progress["step"]), int(progress["episode"])
    limit = tc.max_episodes if tc.max_episodes is not None else np.inf
    stopped = reached_stop_score(tc, progress["best_eval_score"], int(progress.get("passes_at_stop_score", 0)))
    if step < tc.total_steps and episodes < limit and not stopped:
        return None
    try:
        metrics = json.loads((run_dir / FINAL_METRICS).read_text())
        final_metrics = json.loads((run_dir / FINAL_POLICY_METRICS).read_text())
    except (OSError, ValueError):
        return None
    if metrics.get("train_steps") != step or final_metrics.get("train_steps") != step:
        return None
    print(
        f"run {run_dir} already finished at step {step}: nothing to do (raise train.total_steps to train longer)",
        flush=True,
    )
    success = resumed["resume"]["recent_success"]
    return TrainSummary(
        run_dir,
        step,
        episodes,
        float(metrics.get("train_wall_time_s", 0.0)),
        float(np.mean(success)) if success else None,
        progress["best_eval_score"],
        metrics,
        final_metrics,
    )
