"""The learning success rate across fresh seeds (``make seeds``): counted from each run's best.pt test report,
with a Wilson interval over seeds, and a run that never finished counted as a seed that did not learn."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from ddpg_uav.cli.seeds import main, seed_record, summarize_seeds
from ddpg_uav.evaluation.episodes import wilson_interval


def _job(sweep: Path, k: int, seed: int, metrics: dict[str, Any] | None, task: str = "position") -> Path:
    job = sweep / str(k)
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "config.yaml").write_text(f"task:\n  name: {task}\nseed: {seed}\ndevice: auto\n")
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


def test_a_report_without_the_split_by_motion_gives_the_same_row_summary_and_table(tmp_path: Path) -> None:
    """The fixed-target tasks' rows, summaries and tables hold exactly the keys and values they held before the
    moving-target figures (the committed tables are checked by the test above)."""
    from ddpg_uav.evaluation.seed_records import markdown

    job = _job(tmp_path / "sweep", 0, 1000, _metrics(1.0, 1.01, 100.0))
    record = seed_record(job)
    today = {
        "seed": 1000,
        "run_dir": str(job),
        "success_rate": 1.0,
        "time_ratio_mean": 1.01,
        "command_rate_mean": 0.3,
        "train_wall_time_s": 100.0,
        "train_steps": 30000,
        "wall_s": 105.0,
        "status": "ok",
        "reached_stop_score": True,
        "best_validation_score": 1.0,
        "attempts": 1,
    }
    assert record == today and list(record) == list(today)  # and in the order the JSON writes them
    summary = summarize_seeds([record])
    assert list(summary) == [
        "seeds",
        "threshold",
        "learned",
        "learned_fraction",
        "learned_ci95",
        "not_learned",
        "wall_s_median",
        "wall_s_max",
        "time_ratio_median",
        "time_ratio_worst",
        "command_rate_median",
        "command_rate_worst",
    ]
    table = markdown("position", summary, [record], "make seeds TASK=position N=1")
    assert "By target motion" not in table and table.endswith(
        "| 1000 | 1.000 | 1.010 | 0.30 | 105 | 30000 | 1 | reached |\n"
    )


def _row(success: float, ratio: float | None, episodes: int = 200) -> dict[str, Any]:
    """An ``outcome_row`` of ``episodes`` episodes at ``success`` (the other keys plausible, unread here)."""
    wins = round(success * episodes)
    return {
        "episodes": episodes,
        "success_rate": success,
        "success_ci95": [success - 0.01, min(1.0, success + 0.01)],
        "time_median_s": 28.0,
        "time_ratio_mean": ratio,
        "time_ratio_median": ratio,
        "time_ratio_episodes": 0 if ratio is None else wins - 5,
    }


def _law_row(success: float, ratio: float | None, over: float, both: int) -> dict[str, Any]:
    return {
        **_row(success, ratio),
        "both_succeeded": both,
        "policy_time_over_law_median": over,
        "policy_faster_fraction": 0.5,
    }


# Per seed and motion: the policy's (success, time over the optimum), PN's (success, policy time over PN's).
SEEDS_BY_MOTION: dict[int, dict[str, tuple[tuple[float, float | None], tuple[float, float]]]] = {
    1000: {
        "straight": ((1.0, 1.02), (0.995, 0.98)),
        "turn": ((0.995, 1.04), (1.0, 0.99)),
        "weave": ((1.0, None), (1.0, 0.97)),
        "evade": ((0.99, None), (0.98, 1.01)),
    },
    1001: {
        "straight": ((0.985, 1.06), (0.99, 1.02)),
        "turn": ((1.0, 1.03), (1.0, 1.00)),
        "weave": ((0.98, None), (0.99, 1.05)),
        "evade": ((1.0, None), (1.0, 0.95)),
    },
    1002: {
        "straight": ((1.0, 1.01), (1.0, 0.96)),
        "turn": ((0.99, 1.08), (0.995, 1.01)),
        "weave": ((1.0, None), (0.97, 0.99)),
        "evade": ((0.97, None), (0.96, 0.99)),
    },
}


def _by_target_motion(seed: int) -> dict[str, Any]:
    """A by_target_motion table as motion_breakdown writes it: the policy's row and every intercept law's."""
    table = {}
    for motion, ((success, ratio), (pn_success, over)) in SEEDS_BY_MOTION[seed].items():
        other = _law_row(0.5, ratio and ratio + 0.5, 2.0, 90)  # a law that is not PN: never read
        laws = {law: other for law in ("pure_pursuit", "lead_pursuit", "pn3")}
        laws["pn4"] = _law_row(pn_success, ratio and ratio + 0.01, over, 190)
        table[motion] = {"policy": _row(success, ratio), "laws": laws}
    return table


def _moving_sweep(sweep: Path) -> list[dict[str, Any]]:
    """Three finished intercept seeds with the split by motion and one that never finished."""
    for k, seed in enumerate(SEEDS_BY_MOTION):
        metrics = {**_metrics(0.99, 1.04, 300.0), "by_target_motion": _by_target_motion(seed)}
        _job(sweep, k, seed, metrics, task="intercept")
    _job(sweep, 3, 1003, None, task="intercept")
    return [seed_record(sweep / str(k)) for k in range(4)]


def test_the_fake_tables_have_the_keys_of_the_real_one() -> None:
    """The rows above are shaped as by_motion.py writes them (so the tests read what a report holds)."""
    import numpy as np

    from ddpg_uav.evaluation import by_motion, seed_records

    real = by_motion.outcome_row(np.array([True, False]), np.array([100, 90]), np.array([9.0, 8.0]), 0.1)
    assert set(_row(1.0, 1.1)) == set(real)
    assert seed_records.PN_LAW in by_motion.guidance_laws_for("intercept")
    assert seed_records.PN_LAW in by_motion.guidance_laws_for("tail_entry")


def test_a_seed_keeps_per_motion_its_success_time_over_the_optimum_and_over_pn(tmp_path: Path) -> None:
    records = _moving_sweep(tmp_path / "sweep")
    assert "by_motion" not in records[3] and records[3]["status"] == "unfinished"
    first = records[0]["by_motion"]
    assert list(first) == ["straight", "turn", "weave", "evade"]
    assert first["straight"] == {
        "episodes": 200,
        "success_rate": 1.0,
        "time_ratio_mean": 1.02,
        "time_ratio_episodes": 195,
        "pn_success_rate": 0.995,
        "time_over_pn": 0.98,
        "pn_both_succeeded": 190,
    }
    assert first["evade"] == {
        "episodes": 200,
        "success_rate": 0.99,
        "time_ratio_mean": None,
        "time_ratio_episodes": 0,
        "pn_success_rate": 0.98,
        "time_over_pn": 1.01,
        "pn_both_succeeded": 190,
    }
    # the row's other figures are the whole report's, as for every task
    assert records[0]["success_rate"] == 0.99 and records[0]["time_ratio_mean"] == 1.04


def test_across_seeds_per_motion_counts_the_seeds_at_the_threshold_and_the_median_and_worst(tmp_path: Path) -> None:
    records = _moving_sweep(tmp_path / "sweep")
    by_motion = summarize_seeds(records)["by_motion"]
    assert list(by_motion) == ["straight", "turn", "weave", "evade"]
    # by hand from SEEDS_BY_MOTION; the unfinished seed counts among the seeds, not among those at 99%
    expected = {
        "straight": (2, 1.0, 0.985, 1.02, 1.06, 0.98, 1.02, 0.995),
        "turn": (3, 0.995, 0.99, 1.04, 1.08, 1.00, 1.01, 1.0),
        "weave": (2, 1.0, 0.98, None, None, 0.99, 1.05, 0.99),
        "evade": (2, 0.99, 0.97, None, None, 0.99, 1.01, 0.98),
    }
    for motion, (wins, s_med, s_worst, r_med, r_worst, pn_med, pn_worst, pn_success) in expected.items():
        m = by_motion[motion]
        assert (m["seeds"], m["tested"], m["learned"]) == (4, 3, wins), motion
        assert (m["success_median"], m["success_worst"]) == (s_med, s_worst), motion
        assert (m["time_ratio_median"], m["time_ratio_worst"]) == (r_med, r_worst), motion
        assert (m["time_over_pn_median"], m["time_over_pn_worst"]) == (pn_med, pn_worst), motion
        assert m["pn_success_median"] == pn_success, motion


def test_a_moving_target_table_adds_one_row_per_motion_and_survives_its_json(tmp_path: Path) -> None:
    from ddpg_uav.cli.seeds import table_of

    sweep = tmp_path / "sweep"
    _moving_sweep(sweep)
    out = tmp_path / "out"
    assert main([str(sweep), "--task", "intercept", "--out", str(out)]) == 0
    table = (out / "intercept.md").read_text()
    assert table.startswith("**intercept**: 3 of 4 fresh seeds learn")  # the headline: the whole report's 0.99
    lines = table.splitlines()
    start = lines.index(
        "| target | seeds >= 99% | success, median / worst | time / optimum, median / worst "
        "| time / PN, median / worst | PN success, median |"
    )
    assert "PN is `pn4`, proportional navigation with N = 4" in lines[start - 2]
    assert lines[start + 2 :] == [
        "| straight | 2 of 4 | 1.000 / 0.985 | 1.020x / 1.060x | 0.980x / 1.020x | 0.995 |",
        "| turn | 3 of 4 | 0.995 / 0.990 | 1.040x / 1.080x | 1.000x / 1.010x | 1.000 |",
        "| weave | 2 of 4 | 1.000 / 0.980 | - | 0.990x / 1.050x | 0.990 |",
        "| evade | 2 of 4 | 0.990 / 0.970 | - | 0.990x / 1.010x | 0.980 |",
    ]
    assert table_of(out, "intercept") == table  # the docs block regenerates from the JSON alone
