"""ddpg_uav.evaluation.across_seeds and its command ddpg_uav.cli.aggregate on hand-made multirun dirs: statistics
across seeds, time to 95% success from the TensorBoard curve, failed jobs named with their error line, the files
written."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Optional

import numpy as np
import pytest
from torch.utils.tensorboard import SummaryWriter

from ddpg_uav.cli import aggregate as aggregate_cli
from ddpg_uav.evaluation import across_seeds
from ddpg_uav.training import layout


def make_job(
    sweep_dir: Path,
    num: int,
    overrides: Sequence[str],
    metrics: Optional[dict] = None,
    curve: Sequence[tuple[int, float]] = (),
) -> Path:
    job = sweep_dir / str(num)
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))
    if metrics is not None:
        (job / "eval").mkdir()
        (job / "eval" / "metrics.json").write_text(json.dumps(metrics))
    if curve:
        writer = SummaryWriter(log_dir=str(job))
        for step, value in curve:
            writer.add_scalar("charts/success_rate", value, step)
        writer.close()
    return job


@pytest.fixture
def sweep_dir(tmp_path: Path) -> Path:
    """lr 1e-4: seeds 0, 1, 2 (seed 2 never reaches 95%); lr 1e-3: seed 0 done, seed 1 failed."""
    d = tmp_path / "multirun"
    rising = [(100, 0.2), (200, 0.6), (300, 0.96), (400, 0.99)]
    make_job(
        d,
        0,
        ["task=position", "seed=0", "agent.actor_lr=1e-4"],
        {"success_rate": 0.90, "time_ratio_mean": 1.10, "mean_return": 1.0},
        rising,
    )
    make_job(
        d,
        1,
        ["task=position", "seed=0", "agent.actor_lr=1e-3"],
        {"success_rate": 0.50, "time_ratio_mean": 1.50, "mean_return": 0.0},
        [(100, 0.1), (200, 0.5)],
    )
    make_job(
        d,
        2,
        ["task=position", "seed=1", "agent.actor_lr=1e-4"],
        {"success_rate": 0.80, "time_ratio_mean": 1.20, "mean_return": 0.8},
        [(100, 0.5), (200, 0.95)],
    )
    failed = make_job(d, 3, ["task=position", "seed=1", "agent.actor_lr=1e-3"])
    layout.write_status(failed, status="failed", error="NumericalFault: non-finite critic_loss at step 4000")
    make_job(
        d,
        4,
        ["task=position", "seed=2", "agent.actor_lr=1e-4"],
        {"success_rate": 0.70, "time_ratio_mean": None, "mean_return": 0.5},
        [(100, 0.3), (200, 0.4)],
    )
    return d


def test_t_quantile_matches_scipy() -> None:
    stats = pytest.importorskip("scipy.stats")
    for df in (1, 2, 4, 9, 29, 30, 31, 50, 200):
        assert across_seeds.t_quantile_975(df) == pytest.approx(stats.t.ppf(0.975, df), abs=2e-3)
    with pytest.raises(ValueError, match="df must be >= 1"):
        across_seeds.t_quantile_975(0)


def test_mean_std_ci() -> None:
    mean, std, lo, hi = across_seeds.mean_std_ci([0.9, 0.8, 0.7])
    assert (mean, std) == (pytest.approx(0.8), pytest.approx(0.1))
    assert (lo, hi) == (
        pytest.approx(0.8 - 4.303 * 0.1 / math.sqrt(3)),
        pytest.approx(0.8 + 4.303 * 0.1 / math.sqrt(3)),
    )
    one = across_seeds.mean_std_ci([0.5])
    assert one[0] == 0.5 and all(math.isnan(v) for v in one[1:])
    assert all(math.isnan(v) for v in across_seeds.mean_std_ci([None, float("nan")]))


def test_groups_by_the_non_seed_overrides(sweep_dir: Path) -> None:
    rows = {r["group"]: r for r in across_seeds.aggregate(sweep_dir)["rows"]}
    assert list(rows) == ["agent.actor_lr=1e-4", "agent.actor_lr=1e-3"]  # task=position is common: not shown
    slow = rows["agent.actor_lr=1e-4"]
    assert (slow["seeds"], slow["failed"]) == (3, 0)
    assert slow["success_rate_mean"] == pytest.approx(0.8) and slow["success_rate_std"] == pytest.approx(0.1)
    assert slow["success_rate_ci95_high"] <= 1.0
    assert slow["time_ratio_mean"] == pytest.approx(1.15)  # the seed without a ratio is left out
    assert slow["reached_95"] == "2/3"
    assert slow["steps_to_95_mean"] == pytest.approx(250.0)  # seed 0 at step 300, seed 1 at step 200
    assert slow["wall_s_to_95_mean"] >= 0.0
    fast = rows["agent.actor_lr=1e-3"]
    assert (fast["seeds"], fast["failed"], fast["reached_95"]) == (1, 1, "0/1")
    assert math.isnan(fast["success_rate_std"]) and math.isnan(fast["steps_to_95_mean"])


def test_failed_jobs_are_named_with_their_error_line(sweep_dir: Path) -> None:
    result = across_seeds.aggregate(sweep_dir)
    failed = [j for j in result["jobs"] if not j.ok]
    assert [(j.name, j.seed, j.error) for j in failed] == [
        ("3", 1, "NumericalFault: non-finite critic_loss at step 4000")
    ]
    md = (sweep_dir / "aggregate" / "summary.md").read_text()
    assert "- job 3 (agent.actor_lr=1e-3, seed 1" in md and "non-finite critic_loss" in md
    with (sweep_dir / "aggregate" / "jobs.csv").open() as f:
        jobs = list(csv.DictReader(f))
    assert [r["status"] for r in jobs] == ["ok", "ok", "ok", "failed", "ok"]
    assert jobs[0]["steps_to_95"] == "300" and jobs[3]["error"].startswith("NumericalFault")


def test_error_line_from_the_log_when_no_status_file(tmp_path: Path) -> None:
    job = make_job(tmp_path, 0, ["seed=0"])
    (job / "train.log").write_text(
        "[2026-01-01][root][INFO] - starting\nTraceback (most recent call last):\n"
        '  File "x.py", line 1\nRuntimeError: CUDA out of memory\n'
    )
    assert across_seeds.failure_line(job) == "RuntimeError: CUDA out of memory"
    cut = make_job(tmp_path, 1, ["seed=1"])
    (cut / "checkpoints").mkdir()
    (cut / "checkpoints" / "latest.pt").write_bytes(b"x")
    assert "cut off" in across_seeds.failure_line(cut)
    running = make_job(tmp_path, 2, ["seed=2"])
    layout.write_status(running, status="running")
    assert "still running or was killed" in across_seeds.failure_line(running)


def test_writes_csv_markdown_and_curves(sweep_dir: Path) -> None:
    paths = across_seeds.aggregate(sweep_dir)["paths"]
    assert {p.name for p in paths} == {"summary.csv", "jobs.csv", "summary.md", "learning_curves.png"}
    with (sweep_dir / "aggregate" / "summary.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(across_seeds.SUMMARY_COLUMNS) and len(rows) == 2
    assert (sweep_dir / "aggregate" / "learning_curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a second aggregate does not mistake its own output for a job
    assert len(across_seeds.aggregate(sweep_dir)["jobs"]) == 5


def test_single_group_and_no_curves(tmp_path: Path) -> None:
    make_job(tmp_path, 0, ["seed=0"], {"success_rate": 1.0, "mean_return": 2.0})
    result = across_seeds.aggregate(tmp_path)
    assert [r["group"] for r in result["rows"]] == ["all"]
    assert "learning_curves.png" not in {p.name for p in result["paths"]}


def test_not_a_multirun_dir(tmp_path: Path, capsys) -> None:
    with pytest.raises(across_seeds.AggregateError, match="no Hydra job"):
        across_seeds.aggregate(tmp_path)
    assert aggregate_cli.main([str(tmp_path / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().err


def _curve(points: Sequence[tuple[float, float]]) -> across_seeds.Curve:
    steps, values = (np.array(v, dtype=float) for v in zip(*points))
    return across_seeds.Curve(steps, values, np.zeros_like(steps))


def test_shared_mean_band_ends_at_the_shortest_run() -> None:
    long = _curve([(100, 0.2), (200, 0.4), (300, 0.9), (400, 1.0)])
    short = _curve([(100, 0.4), (250, 0.7)])
    grid, mean, std = across_seeds.shared_mean_band([long, short])
    np.testing.assert_array_equal(grid, [100, 200, 250])
    at = {100: (0.2, 0.4), 200: (0.4, 0.6), 250: (0.65, 0.7)}  # each curve interpolated on the union of steps
    np.testing.assert_allclose(mean, [(a + b) / 2 for a, b in at.values()])
    assert std is not None
    np.testing.assert_allclose(std, [abs(a - b) / math.sqrt(2) for a, b in at.values()])  # sample std of two
    assert across_seeds.shared_mean_band([long])[2] is None


def test_draw_curves_shows_each_seed_to_its_last_step(sweep_dir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    jobs = across_seeds.aggregate(sweep_dir)["jobs"]
    fig, ax = plt.subplots()
    try:
        assert across_seeds.draw_curves(ax, jobs) == 2
        ends = sorted(float(line.get_xdata()[-1]) for line in ax.get_lines())
        # lr 1e-4: three seeds to 400, 200, 200 and their mean to 200; lr 1e-3: one finished seed, its own line
        assert ends == [200.0, 200.0, 200.0, 200.0, 400.0]
        assert len(ax.collections) == 1  # one band: a single seed has none
    finally:
        plt.close(fig)
