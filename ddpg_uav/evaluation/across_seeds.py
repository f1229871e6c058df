"""Results across seeds of a sweep (the library of ``python -m ddpg_uav.cli.aggregate <multirun dir>``).

Reads every job dir of a Hydra multirun (``<dir>/<job num>/``, found by its ``.hydra/overrides.yaml``): the test
metrics of ``eval/metrics.json`` (the run's ``checkpoints/best.pt``, the policy ``make eval RUN=<job>`` loads) and the
rolling training success rate (``charts/success_rate`` vs step, from the TensorBoard events). Jobs are grouped by
their overrides less ``seed``; a job of seeds trained side by side (``train.num_seeds``) counts as one job per
member (``<job>/seed_<seed>/``), grouped with the job's other overrides. Each group gets the mean, standard
deviation and 95% interval of the mean (Student t over seeds) of the test success rate and the time-to-goal
ratio, and the steps and wall seconds until the rolling success first reached 95%. Writes into
``<dir>/aggregate/``: ``summary.csv``, ``summary.md`` (the table and the failed jobs with their error line),
``jobs.csv`` (one row per job) and ``learning_curves.png`` (each seed's curve, and the mean and a +-1 std band over
seeds per group on the steps they all reached).

A job without metrics (failed, cut off, still running) is listed with its error line and left out of the
statistics; it never stops the aggregate.
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np
import yaml

from ddpg_uav.errors import AggregateError
from ddpg_uav.training.layout import FINAL_METRICS, group_member_dirs, is_group_dir, read_status

CURVE_TAG = "charts/success_rate"
SUCCESS_THRESHOLD = 0.95
OUT_SUBDIR = "aggregate"
# Two-sided 95% Student t quantiles t_{0.975, df} for df = 1..30; beyond, the Cornish-Fisher expansion below.
_T975 = (
    12.706,
    4.303,
    3.182,
    2.776,
    2.571,
    2.447,
    2.365,
    2.306,
    2.262,
    2.228,
    2.201,
    2.179,
    2.160,
    2.145,
    2.131,
    2.120,
    2.110,
    2.101,
    2.093,
    2.086,
    2.080,
    2.074,
    2.069,
    2.064,
    2.060,
    2.056,
    2.052,
    2.048,
    2.045,
    2.042,
)
_Z975 = 1.959963984540054


def t_quantile_975(df: int) -> float:
    """t_{0.975, df}: the half-width factor of a two-sided 95% interval of a mean over ``df + 1`` samples.

    A table up to 30 degrees of freedom, then the Cornish-Fisher expansion (error < 1e-4 there); no scipy
    at run time.
    """
    if df < 1:
        raise ValueError(f"df must be >= 1, got {df}")
    if df <= len(_T975):
        return _T975[df - 1]
    z = _Z975
    return z + (z**3 + z) / (4 * df) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2)


def mean_std_ci(values: Sequence[float]) -> tuple[float, float, float, float]:
    """(mean, sample std, 95% interval low, high) of ``values``; NaN where undefined (std and CI of one value)."""
    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if x.size == 0:
        return (math.nan,) * 4
    mean = float(x.mean())
    if x.size == 1:
        return mean, math.nan, math.nan, math.nan
    std = float(x.std(ddof=1))
    half = t_quantile_975(x.size - 1) * std / math.sqrt(x.size)
    return mean, std, mean - half, mean + half


@dataclass
class Curve:
    steps: np.ndarray
    values: np.ndarray
    wall_s: np.ndarray  # seconds since the run's first event


@dataclass
class Job:
    name: str  # the job dir relative to the sweep dir (the job number)
    path: Path
    overrides: list[str]
    seed: Optional[int]
    group: tuple[str, ...]  # overrides less seed
    metrics: Optional[dict[str, Any]] = None
    curve: Optional[Curve] = None
    error: Optional[str] = None
    steps_to_threshold: Optional[float] = None
    wall_to_threshold: Optional[float] = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.metrics is not None


def find_jobs(sweep_dir: Path) -> list[Path]:
    """Job dirs under ``sweep_dir`` (any depth), in job-number order: each has ``.hydra/overrides.yaml``."""
    dirs = {p.parent.parent for p in sweep_dir.rglob(".hydra/overrides.yaml")}
    dirs = {d for d in dirs if OUT_SUBDIR not in d.relative_to(sweep_dir).parts}

    def key(d: Path) -> tuple:
        return tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in d.relative_to(sweep_dir).parts)

    return sorted(dirs, key=key)


def _override_key(override: str) -> str:
    return override.split("=", 1)[0].lstrip("+~")


def read_curve(job_dir: Path, tag: str = CURVE_TAG) -> Optional[Curve]:
    """``tag`` vs step from the job's TensorBoard events, or None if it never logged it."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(job_dir), size_guidance={"scalars": 0})  # 0: keep every point, not a sample
    acc.Reload()
    if tag not in acc.Tags().get("scalars", []):
        return None
    events = acc.Scalars(tag)
    try:
        t0 = acc.FirstEventTimestamp()
    except ValueError:
        t0 = events[0].wall_time
    return Curve(
        np.array([e.step for e in events], dtype=float),
        np.array([e.value for e in events], dtype=float),
        np.array([e.wall_time - t0 for e in events], dtype=float),
    )


def first_crossing(curve: Curve, threshold: float) -> tuple[Optional[float], Optional[float]]:
    """(step, wall seconds) where ``curve`` first reaches ``threshold``; (None, None) if it never does."""
    # TensorBoard stores scalars as float32: a logged 95/100 reads back as 0.9499999881, so compare in float32
    hit = np.flatnonzero(curve.values.astype(np.float32) >= np.float32(threshold))
    if hit.size == 0:
        return None, None
    return float(curve.steps[hit[0]]), float(curve.wall_s[hit[0]])


_TRACEBACK_END = re.compile(r"^(?:[\w.]+(?:Error|Exception|Interrupt|Exit)|[\w.]+Error\b.*?):\s*\S")


def failure_line(job_dir: Path) -> str:
    """Why a job has no metrics: the error its sweep job recorded, else the last exception line of its logs."""
    status = read_status(job_dir)
    if status is not None:
        if status.get("error"):
            return str(status["error"])
        if status.get("status") == "running":
            return "no eval/metrics.json: the job was still running or was killed (job_status.json says running)"
    for log in sorted(job_dir.glob("*.log")) + sorted(job_dir.glob("*.err")):
        lines = [ln.strip() for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
        errors = [ln for ln in lines if _TRACEBACK_END.match(ln) or "error:" in ln.lower()]
        if errors:
            return errors[-1]
    if (job_dir / "checkpoints" / "latest.pt").is_file():
        return "no eval/metrics.json: the run was cut off after a checkpoint (rerun the sweep to resume)"
    return "no eval/metrics.json and no recorded error (the job never finished)"


def job_overrides(job_dir: Path) -> list[str]:
    """The command line's overrides of a job, as Hydra recorded them (``.hydra/overrides.yaml``)."""
    return [str(o) for o in (yaml.safe_load((job_dir / ".hydra" / "overrides.yaml").read_text()) or [])]


def job_seed(job_dir: Path, overrides: Optional[Sequence[str]] = None) -> Optional[int]:
    """The seed a job trained with: its ``seed=`` override, else its recorded config's, else None."""
    for o in job_overrides(job_dir) if overrides is None else overrides:
        if _override_key(o) == "seed":
            return int(o.split("=", 1)[1])
    config = job_dir / ".hydra" / "config.yaml"
    return (yaml.safe_load(config.read_text()) or {}).get("seed") if config.is_file() else None


def load_jobs(sweep_dir: Path, job_dir: Path, tag: str, threshold: float) -> list[Job]:
    """The job of a job dir; for seeds trained side by side (``train.num_seeds``), one job per member, each
    grouped with the job's other overrides."""
    if not is_group_dir(job_dir):
        return [load_job(sweep_dir, job_dir, tag, threshold)]
    shared = [o for o in job_overrides(job_dir) if _override_key(o) not in ("seed", "train.num_seeds")]
    group = tuple(sorted(shared))
    return [
        _job_at(sweep_dir, member, [*shared, f"seed={member.name.removeprefix('seed_')}"], group, tag, threshold)
        for member in group_member_dirs(job_dir)
    ]


def load_job(sweep_dir: Path, job_dir: Path, tag: str, threshold: float) -> Job:
    """One job: its overrides, seed, metrics and curve, or its error line."""
    overrides = job_overrides(job_dir)
    group = tuple(sorted(o for o in overrides if _override_key(o) != "seed"))
    return _job_at(sweep_dir, job_dir, overrides, group, tag, threshold)


def _job_at(
    sweep_dir: Path, job_dir: Path, overrides: list[str], group: tuple[str, ...], tag: str, threshold: float
) -> Job:
    seed = job_seed(job_dir, overrides)
    job = Job(str(job_dir.relative_to(sweep_dir)), job_dir, overrides, seed, group)
    metrics_path = job_dir / FINAL_METRICS
    try:
        job.metrics = json.loads(metrics_path.read_text()) if metrics_path.is_file() else None
    except ValueError as err:
        job.error = f"unreadable {FINAL_METRICS}: {err}"
    if job.metrics is None and job.error is None:
        job.error = failure_line(job_dir)
    try:
        job.curve = read_curve(job_dir, tag)
    except Exception as err:  # a truncated event file must not stop the aggregate
        job.extra["curve_error"] = f"{type(err).__name__}: {err}"
    if job.curve is not None:
        job.steps_to_threshold, job.wall_to_threshold = first_crossing(job.curve, threshold)
    return job


def group_labels(jobs: Sequence[Job]) -> dict[tuple[str, ...], str]:
    """A short label per group: only the overrides that differ between groups (``all`` if none differ)."""
    groups = list(dict.fromkeys(j.group for j in jobs))
    values: dict[str, set[str]] = {}
    for g in groups:
        for o in g:
            values.setdefault(_override_key(o), set()).add(o)
    counts = {k: sum(1 for g in groups if any(_override_key(o) == k for o in g)) for k in values}
    varying = {k for k, v in values.items() if len(v) > 1 or counts[k] < len(groups)}
    return {g: " ".join(o for o in g if _override_key(o) in varying) or "all" for g in groups}


SUMMARY_COLUMNS = (
    "group",
    "seeds",
    "failed",
    "success_rate_mean",
    "success_rate_std",
    "success_rate_ci95_low",
    "success_rate_ci95_high",
    "time_ratio_mean",
    "time_ratio_std",
    "time_ratio_ci95_low",
    "time_ratio_ci95_high",
    "reached_95",
    "steps_to_95_mean",
    "steps_to_95_std",
    "wall_s_to_95_mean",
    "wall_s_to_95_std",
    "mean_return_mean",
    "mean_return_std",
)


def _finished_metric(done: Sequence[Job], key: str) -> list[float]:
    """``key`` of each finished job's test metrics, where it is recorded."""
    return [float(j.metrics[key]) for j in done if j.metrics and j.metrics.get(key) is not None]


def summarize_groups(jobs: Sequence[Job], threshold: float = SUCCESS_THRESHOLD) -> list[dict[str, Any]]:
    """One row per group (in first-job order) with the statistics over its finished seeds."""
    labels = group_labels(jobs)
    rows = []
    for group, label in labels.items():
        members = [j for j in jobs if j.group == group]
        done = [j for j in members if j.ok]

        sr = mean_std_ci(_finished_metric(done, "success_rate"))
        tr = mean_std_ci(_finished_metric(done, "time_ratio_mean"))
        reached = [j for j in done if j.steps_to_threshold is not None]
        steps = mean_std_ci([j.steps_to_threshold for j in reached if j.steps_to_threshold is not None])
        wall = mean_std_ci([j.wall_to_threshold for j in reached if j.wall_to_threshold is not None])
        ret = mean_std_ci(_finished_metric(done, "mean_return"))
        row: dict[str, Any] = {
            "group": label,
            "seeds": len(done),
            "failed": len(members) - len(done),
            "success_rate_mean": sr[0],
            "success_rate_std": sr[1],
            # a rate lives in [0, 1]: the t interval is clipped there
            "success_rate_ci95_low": max(sr[2], 0.0) if np.isfinite(sr[2]) else sr[2],
            "success_rate_ci95_high": min(sr[3], 1.0) if np.isfinite(sr[3]) else sr[3],
            "time_ratio_mean": tr[0],
            "time_ratio_std": tr[1],
            "time_ratio_ci95_low": tr[2],
            "time_ratio_ci95_high": tr[3],
            "reached_95": f"{len(reached)}/{len(done)}",
            "steps_to_95_mean": steps[0],
            "steps_to_95_std": steps[1],
            "wall_s_to_95_mean": wall[0],
            "wall_s_to_95_std": wall[1],
            "mean_return_mean": ret[0],
            "mean_return_std": ret[1],
        }
        rows.append(row)
    return rows


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.4g}"
    return str(value)


def write_csv(path: Path, rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> Path:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(columns))
        writer.writeheader()
        for row in rows:
            writer.writerow({c: _fmt(row.get(c)) for c in columns})
    return path


def markdown(rows: Sequence[dict[str, Any]], jobs: Sequence[Job], sweep_dir: Path, threshold: float) -> str:
    """The summary table and the failed jobs, as Markdown."""

    def pm(row: dict[str, Any], key: str) -> str:
        mean, std = row[f"{key}_mean"], row[f"{key}_std"]
        if math.isnan(mean):
            return "-"
        return f"{mean:.3g} ± {std:.2g}" if not math.isnan(std) else f"{mean:.3g}"

    def ci(row: dict[str, Any], key: str) -> str:
        lo, hi = row[f"{key}_ci95_low"], row[f"{key}_ci95_high"]
        return "-" if math.isnan(lo) else f"[{lo:.3g}, {hi:.3g}]"

    pct = f"{threshold:.0%}"
    lines = [
        f"# Sweep {sweep_dir}",
        "",
        f"{len(jobs)} jobs, {sum(j.ok for j in jobs)} finished. Test success and time-to-goal ratio of each job's "
        f"checkpoints/best.pt (eval/metrics.json). Mean ± std over seeds; 95% interval of the mean "
        f"(Student t); time to {pct}: first logged step at which the rolling training success rate reached {pct} "
        f"(seeds that reached it / finished seeds).",
        "",
        f"| group | seeds | failed | success rate | 95% CI | time-to-goal ratio | 95% CI | reached {pct} "
        f"| steps to {pct} | wall s to {pct} |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['group']} | {r['seeds']} | {r['failed']} | {pm(r, 'success_rate')} | "
            f"{ci(r, 'success_rate')} | {pm(r, 'time_ratio')} | {ci(r, 'time_ratio')} | {r['reached_95']} | "
            f"{pm(r, 'steps_to_95')} | {pm(r, 'wall_s_to_95')} |"
        )
    failed = [j for j in jobs if not j.ok]
    if failed:
        lines += ["", "## Failed jobs", ""]
        labels = group_labels(jobs)
        lines += [f"- job {j.name} ({labels[j.group]}, seed {j.seed}, {j.path}): {j.error}" for j in failed]
    return "\n".join(lines) + "\n"


def shared_mean_band(curves: Sequence[Curve]) -> tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]:
    """(steps, mean, std) of ``curves`` over the steps every one of them reached; std is None for one curve.

    Seeds log at their own steps, so each is interpolated onto the union of their steps inside the shared range; a
    run that stopped early (a sweep's early stop) ends the band there rather than being extrapolated.
    """
    lo, hi = max(c.steps[0] for c in curves), min(c.steps[-1] for c in curves)
    grid = np.unique(np.concatenate([c.steps for c in curves]))
    grid = grid[(grid >= lo) & (grid <= hi)] if hi >= lo else curves[0].steps
    stack = np.stack([np.interp(grid, c.steps, c.values) for c in curves])
    std = stack.std(axis=0, ddof=1) if len(curves) > 1 else None
    return grid, stack.mean(axis=0), std


def draw_curves(ax: Any, jobs: Sequence[Job]) -> int:
    """Each finished seed's curve (thin, to its last step) and its group's mean +- 1 std (thick, over the steps all
    of the group's seeds reached) on ``ax``; returns how many groups were drawn."""
    labels = group_labels(jobs)
    drawn = 0
    for group, label in labels.items():
        curves = [j.curve for j in jobs if j.group == group and j.ok and j.curve is not None and j.curve.steps.size]
        if not curves:
            continue
        grid, mean, std = shared_mean_band(curves)
        (line,) = ax.plot(grid, mean, linewidth=2.0, label=f"{label} ({len(curves)} seeds)")
        if std is not None:
            ax.fill_between(grid, mean - std, mean + std, color=line.get_color(), alpha=0.2, linewidth=0)
            for c in curves:
                ax.plot(c.steps, c.values, color=line.get_color(), linewidth=0.7, alpha=0.55)
        drawn += 1
    return drawn


def plot_curves(
    path: Path, jobs: Sequence[Job], tag: str = CURVE_TAG, threshold: float = SUCCESS_THRESHOLD
) -> Optional[Path]:
    """``draw_curves`` of ``tag`` vs step into ``path`` (a success rate with ``threshold`` dotted); None if no
    finished job logged it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    if not draw_curves(ax, jobs):
        plt.close(fig)
        return None
    ax.set_xlabel("environment steps")
    ax.set_ylabel(tag.split("/")[-1].replace("_", " "))
    if tag.endswith("success_rate"):
        ax.set_ylim(-0.02, 1.02)
        ax.axhline(threshold, color="0.4", linestyle=":", linewidth=1.0, label=f"{threshold:.0%}")
    ax.set_title("training curves: each seed (thin) and mean ± 1 std over the steps all seeds reached", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


JOB_COLUMNS = (
    "job",
    "status",
    "seed",
    "group",
    "success_rate",
    "time_ratio_mean",
    "mean_return",
    "steps_to_95",
    "wall_s_to_95",
    "train_wall_time_s",
    "error",
)


def aggregate(
    sweep_dir: Path, out_dir: Optional[Path] = None, tag: str = CURVE_TAG, threshold: float = SUCCESS_THRESHOLD
) -> dict[str, Any]:
    """Aggregate a multirun dir; return ``{"rows", "jobs", "paths"}``. Raises :class:`AggregateError` if
    ``sweep_dir`` holds no Hydra job."""
    if not sweep_dir.is_dir():
        raise AggregateError(f"sweep dir {sweep_dir} does not exist")
    if not 0.0 < threshold <= 1.0:
        raise AggregateError(f"threshold must be in (0, 1], got {threshold}")
    job_dirs = find_jobs(sweep_dir)
    if not job_dirs:
        raise AggregateError(f"{sweep_dir} holds no Hydra job (no */.hydra/overrides.yaml): not a multirun dir")
    jobs = [job for d in job_dirs for job in load_jobs(sweep_dir, d, tag, threshold)]
    rows = summarize_groups(jobs, threshold)
    out = out_dir or sweep_dir / OUT_SUBDIR
    out.mkdir(parents=True, exist_ok=True)
    labels = group_labels(jobs)
    job_rows = [
        {
            "job": j.name,
            "status": "ok" if j.ok else "failed",
            "seed": j.seed,
            "group": labels[j.group],
            "success_rate": (j.metrics or {}).get("success_rate"),
            "time_ratio_mean": (j.metrics or {}).get("time_ratio_mean"),
            "mean_return": (j.metrics or {}).get("mean_return"),
            "steps_to_95": j.steps_to_threshold,
            "wall_s_to_95": j.wall_to_threshold,
            "train_wall_time_s": (j.metrics or {}).get("train_wall_time_s"),
            "error": j.error or "",
        }
        for j in jobs
    ]
    paths = [write_csv(out / "summary.csv", rows, SUMMARY_COLUMNS), write_csv(out / "jobs.csv", job_rows, JOB_COLUMNS)]
    md = out / "summary.md"
    md.write_text(markdown(rows, jobs, sweep_dir, threshold))
    paths.append(md)
    png = plot_curves(out / "learning_curves.png", jobs, tag, threshold)
    if png is not None:
        paths.append(png)
    return {"rows": rows, "jobs": jobs, "paths": paths}
