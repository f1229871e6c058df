"""The learning success rate across fresh seeds (``make seeds``): counted from each run's best.pt test report,
with a Wilson interval over seeds, and a run that never finished counted as a seed that did not learn."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from ddpg_uav.cli.seeds import main, seed_record, summarize_seeds
from ddpg_uav.evaluation.episodes import wilson_interval


def _job(sweep: Path, k: int, seed: int, metrics: dict[str, Any] | None) -> Path:
    job = sweep / str(k)
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "config.yaml").write_text(f"task:\n  name: position\nseed: {seed}\ndevice: auto\n")
    if metrics is not None:
        started = 1_800_000_000.0
        status = {"status": "completed", "started": started, "ended": started + metrics["train_wall_time_s"] + 5}
        (job / "job_status.json").write_text(json.dumps(status))
        (job / "eval").mkdir()
        (job / "eval" / "metrics.json").write_text(json.dumps(metrics))
    return job


def _metrics(success: float, ratio: float, wall: float, reached: bool = True) -> dict[str, Any]:
    return {
        "success_rate": success,
        "time_ratio_mean": ratio,
        "command_rate_mean": 0.3,
        "train_wall_time_s": wall,
        "train_steps": 30000,
        "reached_stop_score": reached,
        "best_validation_score": success,
    }


def test_the_rate_counts_seeds_at_the_threshold_and_an_unfinished_run_as_not_learned(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    _job(sweep, 0, 1000, _metrics(1.0, 1.01, 100.0))
    _job(sweep, 1, 1001, _metrics(0.99, 1.05, 200.0))
    _job(sweep, 2, 1002, _metrics(0.021, 1.30, 700.0, reached=False))
    _job(sweep, 3, 1003, None)
    records = [seed_record(sweep / str(k)) for k in range(4)]
    assert [r["seed"] for r in records] == [1000, 1001, 1002, 1003]
    assert records[3]["status"] == "unfinished"
    summary = summarize_seeds(records)
    assert (summary["seeds"], summary["learned"]) == (4, 2)
    assert summary["not_learned"] == [1002, 1003]
    assert summary["learned_ci95"] == pytest.approx(list(wilson_interval(2, 4)))
    assert summary["wall_s_median"] == 205.0 and summary["wall_s_max"] == 705.0  # the job's, its tests included
    assert summary["time_ratio_median"] == pytest.approx(1.05) and summary["time_ratio_worst"] == pytest.approx(1.30)


def test_main_writes_the_json_and_the_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sweep = tmp_path / "sweep"
    for k in range(3):
        _job(sweep, k, 1000 + k, _metrics(1.0, 1.02, 90.0 + k))
    out = tmp_path / "out"
    assert main([str(sweep), "--task", "position", "--out", str(out)]) == 0
    payload = json.loads((out / "position.json").read_text())
    assert payload["summary"]["learned"] == 3 and len(payload["per_seed"]) == 3
    table = (out / "position.md").read_text()
    assert table.startswith("**position**: 3 of 3 fresh seeds learn")
    assert "make seeds TASK=position N=3" in table
    assert table.count("| 100") == 3  # one row a seed
    assert (out / "position.png").stat().st_size > 10_000  # the per-seed figure
    assert "3 of 3" in capsys.readouterr().out


def test_main_names_a_missing_sweep_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path / "nowhere"), "--task", "position"]) == 2
    assert "is not a directory" in capsys.readouterr().err


def test_the_docs_block_is_replaced_and_a_page_without_one_refused(tmp_path: Path) -> None:
    from ddpg_uav.cli.seeds import block_markers, with_table

    start, end = block_markers("position")
    page = f"# Seeds\n\nintro\n\n{start}\nold table\n{end}\n\nafter\n"
    new = with_table(page, "position", "new table\n")
    assert new == f"# Seeds\n\nintro\n\n{start}\nnew table\n{end}\n\nafter\n"
    with pytest.raises(ValueError, match="no block"):
        with_table("# no block\n", "position", "x\n")


def test_docs_seeds_md_holds_the_tables_of_the_committed_results() -> None:
    """docs/seeds.md's generated blocks are what results/seeds/<task>.json gives (make seeds regenerates both)."""
    from ddpg_uav.cli.seeds import block_markers, table_of

    root = Path(__file__).resolve().parent.parent
    results = root / "results" / "seeds"
    page = (root / "docs" / "seeds.md").read_text()
    tasks = sorted(p.stem for p in results.glob("*.json"))
    assert tasks, "results/seeds/ holds no task's results"
    for task in tasks:
        start, end = block_markers(task)
        assert f"{start}\n{table_of(results, task)}{end}" in page, f"docs/seeds.md's {task} table is stale"
