"""Statistics of test episodes, and the reports that carry them."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ddpg_uav.evaluate import fresh_dir
from ddpg_uav.evaluation import EpisodeResults, summarize, wilson_interval
from ddpg_uav.report import report_label


def test_wilson_interval_textbook_values() -> None:
    # Wilson (1927) score interval, z = 1.96: 8 of 10 -> (0.4902, 0.9433) (Newcombe 1998, table I)
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4)
    assert hi == pytest.approx(0.9433, abs=1e-4)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson_interval(10, 10)
    assert hi == pytest.approx(1.0) and lo == pytest.approx(0.7225, abs=1e-4)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_summarize_counts_success_and_steps() -> None:
    results = EpisodeResults(
        returns=np.array([1.0, 2.0, 3.0, 4.0]),
        steps=np.array([10, 20, 500, 30]),
        success=np.array([True, True, False, True]),
        final_error=np.array([400.0, 450.0, 3000.0, -100.0]),
        start_states=None, targets=None, trajectories=[],
    )
    s = summarize(results, time_ratio=np.array([1.1, 1.2, np.inf, 1.0]))
    assert s["success_rate"] == 0.75 and s["successes"] == 3
    assert s["mean_steps_to_success"] == pytest.approx(20.0)
    assert s["median_steps_to_success"] == pytest.approx(20.0)
    assert s["mean_return"] == pytest.approx(2.5)
    assert s["final_error_max"] == pytest.approx(3000.0)
    assert s["time_ratio_mean"] == pytest.approx(1.1)
    lo, hi = s["success_ci95"]
    assert lo < 0.75 < hi


def test_episodes_figure_refuses_a_task_without_a_paper_layout() -> None:
    from ddpg_uav import plotting

    with pytest.raises(ValueError, match="position' or 'attitude"):
        plotting.episodes_figure("gym", None, [])


def test_fresh_dir_never_reuses_an_existing_report_dir(tmp_path) -> None:
    first = fresh_dir(tmp_path)
    first.mkdir()
    second = fresh_dir(tmp_path)
    assert second != first and second.parent == tmp_path and not second.exists()
    assert second.name.startswith(first.name[:16])  # same timestamp to the minute, or a later one


def test_report_labels_name_the_policy() -> None:
    label = report_label(Path("run/checkpoints/best.pt"), "best")
    assert label["policy"] == "best" and label["checkpoint"] == "run/checkpoints/best.pt"
    with pytest.raises(ValueError, match="kind must be one of"):
        report_label(Path("x.pt"), "mystery")
