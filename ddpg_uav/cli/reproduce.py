"""Reproduce the paper's two experiments, and the endpoint task, and regenerate ``results/``:
``python -m ddpg_uav.cli.reproduce``.

For each task (position, attitude, endpoint) and configuration (``best``: ``experiment=best``; ``paper``:
``experiment=paper``, section 4 as printed) it trains ``--seeds`` seeds as one Hydra multirun
(:mod:`ddpg_uav.cli.sweep`, joblib launcher, jobs side by side), aggregates them across seeds
(:mod:`ddpg_uav.cli.aggregate`), evaluates the baselines (:mod:`ddpg_uav.reference.baselines`) on the very starts each
seed's policy was tested on, and writes:

- ``results/runs/<task>/<config>/``: the multirun (every job a normal run dir) and its ``aggregate/``;
- ``results/<task>_<config>.json`` / ``.csv``: per-seed metrics and the across-seed summary of the final
  policies; ``results/<task>_<config>_bestpt.json`` / ``.csv``: the same for each run's ``checkpoints/best.pt``
  (chosen on validation starts during training; training tests it on the final policy's test starts into
  ``<run>/eval/``, and the final policy into ``<run>/eval/final/``);
- ``results/<task>_baselines.json``: the baselines' metrics on the same starts (for the endpoint task also
  the optimum's own Dubins path flown with the env's actions and dt, the check of its time metric);
- ``results/summary.md``: the README's results table; ``results/figures/``: learning curves, the time-to-goal
  histogram and the paper-style figures (Fig. 8 / Fig. 9 layouts) of the best seed.

``--quick`` runs a few-minute version (2 seeds, small budgets, 200 test episodes) that exercises every step.
Rerunning skips the training jobs that already finished (the sweep's own skip).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Optional

import numpy as np
from hydra import compose, initialize_config_dir

from ddpg_uav.config import CONFIG_DIR, Config, register_configs, renamed_overrides, validate
from ddpg_uav.envs.registry import task_params
from ddpg_uav.evaluation import plotting
from ddpg_uav.evaluation.across_seeds import aggregate
from ddpg_uav.evaluation.episodes import episode_chunks, run_episodes, summarize
from ddpg_uav.evaluation.report import time_to_goal_ratio
from ddpg_uav.reference.baselines import baselines_for, make_baseline
from ddpg_uav.reference.optimum import DubinsFollower
from ddpg_uav.tasks import make_vector_env

TASKS = ("position", "attitude", "endpoint")
CONFIGS = ("best", "paper")
# Which policy of each run is tested: the final one and the validation-chosen checkpoints/best.pt; results file
# suffix and the table's label.
SELECTIONS = {"final": ("", "final"), "bestpt": ("_bestpt", "best.pt")}
REPORT = {"final": Path("eval") / "final", "bestpt": Path("eval")}  # where training wrote each test report
# How busy each policy's N_a command is (ddpg_uav.evaluation.episodes.command_activity): mean over a seed's episodes.
COMMAND_KEYS = ("command_rate_mean", "command_sign_flip_fraction_mean")
# Transitions per run; the paper preset's budget is its own (M = 1000 episodes, at most 500k transitions).
BUDGET = {
    ("position", "best"): [],
    ("attitude", "best"): ["train.total_steps=30000"],
    # experiment=best replaces conf/tuned/, so the endpoint task's own choices (conf/tuned/endpoint.yaml) are
    # named again here: the runs docs/endpoint.md reports.
    ("endpoint", "best"): [
        "agent.gamma=0.998",
        "agent.hidden_sizes=[128,128]",
        "agent.actor_lr=3e-4",
        "agent.extras.n_steps=3",
        "task.step_turn_obs=true",
        "task.time_cost=0.002",
        "train.total_steps=300000",
        "train.stop_at_success=null",
        "train.prefer_shorter_flights=true",
    ],
    ("position", "paper"): [],
    ("attitude", "paper"): [],
    ("endpoint", "paper"): [],
}
QUICK = [
    "train.total_steps=4000",
    "train.max_episodes=null",
    "train.eval_every=2000",
    "train.eval_episodes=50",
    "eval.episodes=200",
    "eval.num_envs=200",
]


def _sweep(
    task: str, config: str, seeds: int, jobs: int, sweep_dir: Path, extra: Sequence[str], side_by_side: bool = False
) -> int:
    """Train ``seeds`` seeds of one task and configuration as a Hydra multirun (``side_by_side``: one job, the
    seeds in one process, ``train.num_seeds``); ``extra`` (the quick budget, ``--override``) comes last, so it
    wins over the configuration's own budget."""
    jobs = 1 if side_by_side else jobs
    threads = max(1, (os.cpu_count() or 1) // jobs)
    seed_args = ["seed=0", f"train.num_seeds={seeds}"] if side_by_side else [f"seed=range({seeds})"]
    cmd = [
        sys.executable,
        "-m",
        "ddpg_uav.cli.sweep",
        "-m",
        f"task={task}",
        f"experiment={config}",
        *seed_args,
        f"train.torch_threads={threads}",
        "train.progress=false",
        "hydra/launcher=joblib",
        f"hydra.launcher.n_jobs={jobs}",
        f"hydra.sweep.dir={sweep_dir}",
        *BUDGET[(task, config)],
        *extra,
    ]  # later overrides win: extra replaces the budget
    print("$ " + " ".join(cmd), flush=True)
    return subprocess.run(cmd).returncode


def _compose(task: str) -> Config:
    """The config of the table's `best` rows of ``task``: the baselines fly their env (its reward included), not
    whatever `make train TASK=<task>` adds to it today."""
    register_configs()
    overrides = [f"task={task}", "experiment=best", *BUDGET[(task, "best")]]
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return validate(compose(config_name="config", overrides=renamed_overrides(overrides)))


def _baselines(task: str, seeds: Sequence[int], episodes: int) -> dict[str, Any]:
    """Every baseline of ``task`` on the test starts of each training seed (``seed + eval.seed_offset``, as
    the trained policies' final evaluation)."""
    cfg = _compose(task)
    params = task_params(cfg.task)
    out: dict[str, Any] = {}
    for name in baselines_for(task):
        per_seed = []
        for seed in seeds:
            policy = make_baseline(name, task, params, np.random.default_rng(seed))
            results = run_episodes(
                policy, cfg.task, episodes, seed + cfg.eval.seed_offset, num_envs=min(episodes, 1000), record=0
            )
            per_seed.append(summarize(results, time_to_goal_ratio(cfg.task, results)))
        out[name] = {"per_seed": per_seed, **_across(per_seed)}
    if task == "endpoint":
        out["dubins_follower"] = _dubins_follower(cfg, params, seeds, episodes)
    return out


def _test_starts(cfg: Config, episodes: int, seed: int, chunk: int) -> tuple[np.ndarray, np.ndarray]:
    """The (start states, targets) ``run_episodes(..., episodes, seed, num_envs=chunk)`` flies: chunk c of
    ``chunk`` envs from ``reset(seed=seed + c)``."""
    states, targets = [], []
    for n, chunk_seed in episode_chunks(episodes, chunk, seed):
        env = make_vector_env(cfg.task, n)
        try:
            _, info = env.reset(seed=chunk_seed)
            states.append(np.array(info["state"]))
            targets.append(np.array(info["target"]))
        finally:
            env.close()
    return np.concatenate(states), np.concatenate(targets)


def _dubins_follower(cfg: Config, params: Any, seeds: Sequence[int], episodes: int) -> dict[str, Any]:
    """The endpoint optimum's own path (:class:`ddpg_uav.reference.optimum.DubinsFollower`) on each seed's test starts,
    those the other baselines fly (chunks of 1000), all planned and flown as one batch."""
    per_seed = []
    for seed in seeds:
        starts = _test_starts(cfg, episodes, seed + cfg.eval.seed_offset, min(episodes, 1000))
        follower = DubinsFollower(*starts, params)
        results = run_episodes(
            follower, cfg.task, episodes, seed + cfg.eval.seed_offset, num_envs=episodes, record=0, starts=starts
        )
        per_seed.append(summarize(results, time_to_goal_ratio(cfg.task, results)))
    return {"per_seed": per_seed, **_across(per_seed)}


def _across(per_seed: Sequence[dict[str, Any]]) -> dict[str, Any]:
    summary: dict[str, Any] = {}
    for key in ("success_rate", "time_ratio_mean", "mean_return", *COMMAND_KEYS):
        values = [m[key] for m in per_seed if m.get(key) is not None]
        if values:
            summary[f"{key}_mean"] = float(np.mean(values))
            summary[f"{key}_std"] = float(np.std(values, ddof=1)) if len(values) > 1 else 0.0
            summary[f"{key}_min"] = float(np.min(values))
    return summary


def _fmt(value: Optional[float], digits: int = 3) -> str:
    return "n/a" if value is None or (isinstance(value, float) and not np.isfinite(value)) else f"{value:.{digits}f}"


def _job_records(sweep_dir: Path, agg: dict[str, Any], selection: str = "final") -> list[dict[str, Any]]:
    """One row per training job: the test report of its final policy (``<run>/eval/final/``), or
    (``selection="bestpt"``) of its validation-chosen best.pt (``<run>/eval/``). Training writes both on the
    same test starts (``seed + eval.seed_offset``)."""
    records = []
    for job in agg["jobs"]:
        metrics: dict[str, Any] = {}
        if job.ok:
            report = sweep_dir / job.name / REPORT[selection] / "metrics.json"
            metrics = json.loads(report.read_text()) if report.is_file() else {}
        records.append(
            {
                "seed": job.seed,
                "status": "ok" if job.ok else "failed",
                "error": job.error or "",
                "success_rate": metrics.get("success_rate"),
                "success_ci95": metrics.get("success_ci95"),
                "time_ratio_mean": metrics.get("time_ratio_mean"),
                "mean_steps_to_success": metrics.get("mean_steps_to_success"),
                "mean_return": metrics.get("mean_return"),
                "train_steps": metrics.get("train_steps"),
                **{key: metrics.get(key) for key in COMMAND_KEYS},
                "train_episodes": metrics.get("train_episodes"),
                "train_wall_time_s": metrics.get("train_wall_time_s"),
                "steps_to_95": job.steps_to_threshold,
                "wall_s_to_95": job.wall_to_threshold,
                "run_dir": str(sweep_dir / job.name),
            }
        )
    return records


def _write_config_results(
    out: Path, task: str, config: str, records: list[dict[str, Any]], selection: str = "final"
) -> dict[str, Any]:
    ok = [r for r in records if r["status"] == "ok"]
    suffix, label = SELECTIONS[selection]
    summary = {
        "task": task,
        "config": config,
        "policy": label,
        "seeds": len(records),
        "failed": len(records) - len(ok),
        **_across(ok),
    }
    for key in ("steps_to_95", "wall_s_to_95"):
        values = [r[key] for r in ok if r[key] is not None]
        summary[f"{key}_median"] = float(np.median(values)) if values else None
        summary[f"{key}_reached"] = len(values)
    name = f"{task}_{config}{suffix}"
    (out / f"{name}.json").write_text(json.dumps({"summary": summary, "seeds": records}, indent=2) + "\n")
    columns = [k for k in records[0] if k != "success_ci95"] if records else []
    with (out / f"{name}.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(records)
    return summary


def _figures(out: Path, task: str, config: str, sweep_dir: Path, records: list[dict[str, Any]]) -> None:
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    curves = sweep_dir / "aggregate" / "learning_curves.png"
    if curves.is_file():
        shutil.copy(curves, figures / f"{task}_{config}_learning.png")
    ok = [r for r in records if r["status"] == "ok" and r["success_rate"] is not None]
    if not ok:
        return
    best = max(ok, key=lambda r: (r["success_rate"], -(r["time_ratio_mean"] or np.inf)))
    report = REPORT["final"]
    episodes = Path(best["run_dir"]) / report / "trajectories.png"
    if episodes.is_file():  # none where the runs were given eval.figures=false
        shutil.copy(episodes, figures / f"{task}_{config}_episodes.png")
    ratios = []
    for record in ok:
        with (Path(record["run_dir"]) / report / "episodes.csv").open() as handle:
            for row in csv.DictReader(handle):
                if row.get("success") == "1" and row.get("time_ratio") not in (None, "", "inf"):
                    ratios.append(float(row["time_ratio"]))
    if ratios:
        fig = plotting.histogram(
            np.asarray(ratios), f"{task}, {config}: {len(ratios)} successful test episodes", "time to goal / optimum"
        )
        plotting.save_figure(fig, figures / f"{task}_{config}_time_ratio.png")


def _summary_markdown(rows: list[dict[str, Any]], baselines: dict[str, dict[str, Any]], episodes: int) -> str:
    lines = [
        f"Test success rate on {episodes} held-out starts per seed and mean time-to-goal ratio over successful "
        "episodes (1.00 = the physical optimum): mean +- std over seeds, worst seed in brackets. abs(dN_a/dt): how "
        "busy the overload command is, the mean over all test episodes of sum abs(N_a,t - N_a,t-1) / (episode "
        "time), n/a for runs trained before it was recorded. Steps and wall "
        "seconds until the rolling training success (last 100 episodes, with exploration noise) first reached "
        "95%: median over the seeds that reached it (n). Baselines run on the same starts.",
        "",
        "| task | policy | tested | seeds | success rate | time / optimum | abs(dN_a/dt) [1/s] | steps to 95% "
        "| wall s to 95% |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        failed = f", {row['failed']} failed" if row.get("failed") else ""
        lines.append(
            f"| {row['task']} | DDPG, `experiment={row['config']}` | {row.get('policy', 'final')} | "
            f"{row['seeds']}{failed} | "
            f"{_fmt(row.get('success_rate_mean'))} +- {_fmt(row.get('success_rate_std'))} "
            f"[{_fmt(row.get('success_rate_min'))}] | "
            f"{_fmt(row.get('time_ratio_mean_mean'))} +- {_fmt(row.get('time_ratio_mean_std'))} | "
            f"{_fmt(row.get('command_rate_mean_mean'), 2)} | "
            f"{_fmt(row.get('steps_to_95_median'), 0)} (n={row.get('steps_to_95_reached')}) | "
            f"{_fmt(row.get('wall_s_to_95_median'), 0)} |"
        )
    for task, table in baselines.items():
        for name, result in table.items():
            lines.append(
                f"| {task} | baseline `{name}` | - | {len(result['per_seed'])} | "
                f"{_fmt(result.get('success_rate_mean'))} +- {_fmt(result.get('success_rate_std'))} "
                f"[{_fmt(result.get('success_rate_min'))}] | {_fmt(result.get('time_ratio_mean_mean'))} | "
                f"{_fmt(result.get('command_rate_mean_mean'), 2)} | - | - |"
            )
    return "\n".join(lines) + "\n"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m ddpg_uav.cli.reproduce", description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", nargs="+", choices=TASKS, default=list(TASKS))
    parser.add_argument("--configs", nargs="+", choices=CONFIGS, default=list(CONFIGS))
    parser.add_argument("--seeds", type=int, default=None, help="seeds per task and configuration (5; --quick: 2)")
    parser.add_argument("--jobs", type=int, default=max(1, os.cpu_count() or 1), help="training jobs side by side")
    parser.add_argument("--out", type=Path, default=Path("results"))
    parser.add_argument(
        "--side-by-side",
        action="store_true",
        help="train each task and configuration's seeds in one process (train.num_seeds); the published results "
        "were trained one process per seed, which the default keeps, bit for bit",
    )
    parser.add_argument(
        "--quick", action="store_true", help="small budgets (and 2 seeds unless --seeds): a few minutes"
    )
    parser.add_argument(
        "--baselines-only",
        action="store_true",
        help="evaluate only the baselines (no training) and rebuild summary.md from the results there",
    )
    parser.add_argument(
        "--override",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a Hydra override for every training job (repeatable), e.g. train.total_steps=100000",
    )
    return parser


def _write_summary(out: Path, episodes: int) -> None:
    """summary.md over every task and configuration in ``out``, also those of earlier invocations."""
    rows = [
        json.loads((out / f"{t}_{c}{suffix}.json").read_text())["summary"]
        for t in TASKS
        for c in CONFIGS
        for suffix, _ in SELECTIONS.values()
        if (out / f"{t}_{c}{suffix}.json").is_file()
    ]
    baselines = {
        t: json.loads((out / f"{t}_baselines.json").read_text())
        for t in TASKS
        if (out / f"{t}_baselines.json").is_file()
    }
    (out / "summary.md").write_text(_summary_markdown(rows, baselines, episodes))


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    seeds = args.seeds if args.seeds is not None else (2 if args.quick else 5)
    if seeds < 1 or args.jobs < 1:
        parser.error("--seeds and --jobs must be >= 1")
    extra = (QUICK if args.quick else []) + list(args.override)
    episodes = 200 if args.quick else 1000
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    failures = 0
    for task in args.tasks:
        for config in [] if args.baselines_only else args.configs:
            sweep_dir = out / "runs" / task / config
            failures += _sweep(task, config, seeds, args.jobs, sweep_dir, extra, args.side_by_side) != 0
            agg = aggregate(sweep_dir)
            records = _job_records(sweep_dir, agg)
            _write_config_results(out, task, config, records)
            _figures(out, task, config, sweep_dir, records)
            _write_config_results(out, task, config, _job_records(sweep_dir, agg, "bestpt"), "bestpt")
    for task in args.tasks:
        table = _baselines(task, range(seeds), episodes)
        (out / f"{task}_baselines.json").write_text(json.dumps(table, indent=2) + "\n")
    _write_summary(out, episodes)
    print((out / "summary.md").read_text(), end="")
    print(f"results in {out} ({time.perf_counter() - started:.0f} s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
