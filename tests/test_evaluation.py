"""Statistics of test episodes, and the reports that carry them."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from ddpg_uav.cli import common
from ddpg_uav.cli.common import fresh_dir
from ddpg_uav.cli.evaluate import evaluation_seed
from ddpg_uav.config import AttitudeTaskConfig, EndpointTaskConfig, PositionTaskConfig
from ddpg_uav.evaluation.episodes import (
    EpisodeResults,
    command_activity,
    episode_command_activity,
    run_episodes,
    summarize,
    wilson_interval,
)
from ddpg_uav.evaluation.report import report_label, write_episodes_csv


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
        start_states=None,
        targets=None,
        trajectories=[],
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
    from ddpg_uav.evaluation import plotting

    with pytest.raises(ValueError, match="'endpoint', 'intercept' or 'tail_entry', got 'gym'"):
        plotting.episodes_figure("gym", None, [])


def test_fresh_dir_never_reuses_an_existing_report_dir(tmp_path) -> None:
    first = fresh_dir(tmp_path)
    second = fresh_dir(tmp_path)
    assert second != first and second.parent == tmp_path and first.is_dir() and second.is_dir()
    assert second.name.startswith(first.name[:16])  # same timestamp to the minute, or a later one


def test_two_evaluations_in_the_same_second_get_a_dir_each(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(common.time, "strftime", lambda pattern: "2026-01-01_00-00-00")
    dirs = [fresh_dir(tmp_path / "evals") for _ in range(3)]
    assert [d.name for d in dirs] == ["2026-01-01_00-00-00", "2026-01-01_00-00-00_1", "2026-01-01_00-00-00_2"]
    assert all(d.is_dir() for d in dirs)


def test_report_labels_name_the_policy() -> None:
    label = report_label(Path("run/checkpoints/best.pt"), "best")
    assert label["policy"] == "best" and label["checkpoint"] == "run/checkpoints/best.pt"
    with pytest.raises(ValueError, match="kind must be one of"):
        report_label(Path("x.pt"), "mystery")


def test_command_activity_by_hand() -> None:
    # N_a = 4, -4, 4, 4, 0 at dt = 0.1: |dN_a| = 8, 8, 0, 4 -> 20 over 4 intervals of 0.1 s; two sign flips
    out = command_activity(np.array([20.0, 0.0]), np.array([2, 0]), steps=np.array([5, 1]), dt=0.1)
    assert out["command_total_variation"].tolist() == [20.0, 0.0]
    assert out["command_rate"] == pytest.approx([50.0, 0.0])
    assert out["command_sign_flip_fraction"] == pytest.approx([0.5, 0.0])  # one decision: no pair, no flip


def test_run_episodes_records_the_command_activity_of_each_episode() -> None:
    rng = np.random.default_rng(3)
    policy = lambda obs: rng.uniform(-1.3, 1.3, size=(len(obs), 1)).astype(np.float32)  # noqa: E731
    task = PositionTaskConfig(max_steps=30)
    results = run_episodes(policy, task, episodes=3, seed=0, num_envs=3, record=3)
    activity = episode_command_activity(results)
    for i, traj in enumerate(results.trajectories):  # the same numbers from the recorded actions
        na = task.na_max * np.clip(traj.actions[:, 0], -1.0, 1.0)
        assert activity["command_total_variation"][i] == pytest.approx(np.abs(np.diff(na)).sum())
        assert activity["command_rate"][i] == pytest.approx(np.abs(np.diff(na)).sum() / ((len(na) - 1) * 0.1))
        assert activity["command_sign_flip_fraction"][i] == pytest.approx(np.mean(na[1:] * na[:-1] < 0))
    summary = summarize(results)
    assert summary["command_rate_mean"] == pytest.approx(np.mean(activity["command_rate"]))
    # a constant command never varies
    steady = run_episodes(lambda obs: np.full((len(obs), 1), 0.5, np.float32), task, episodes=2, seed=0, num_envs=2)
    assert summarize(steady)["command_total_variation_mean"] == 0.0


def test_evaluation_seed_is_the_runs_own_unless_given() -> None:
    trained_with_3 = {"config": {"seed": 3}}
    assert evaluation_seed(trained_with_3, seed=0, seed_given=False) == 3  # the run's own test starts
    assert evaluation_seed(trained_with_3, seed=0, seed_given=True) == 0  # seed=0 on the command line
    assert evaluation_seed({}, seed=7, seed_given=False) == 7  # a file without its training config


@pytest.mark.parametrize(
    ("task", "target_columns"),
    [
        (PositionTaskConfig(max_steps=20), ["target_x", "target_z"]),
        (AttitudeTaskConfig(max_steps=20), ["target_heading"]),
        (EndpointTaskConfig(max_steps=20), ["target_x", "target_z", "target_heading"]),
    ],
)
def test_episodes_csv_names_every_column_it_writes(task: object, target_columns: list[str], tmp_path: Path) -> None:
    results = run_episodes(lambda obs: np.zeros((len(obs), 1), np.float32), task, episodes=3, seed=0, num_envs=3)
    path = write_episodes_csv(tmp_path / "episodes.csv", results, np.ones(3))
    header, *rows = list(csv.reader(path.open()))
    assert all(len(row) == len(header) for row in rows) and len(rows) == 3
    named = [dict(zip(header, row)) for row in rows]
    targets = np.atleast_2d(results.targets.T).T
    for k, name in enumerate(target_columns):
        assert [float(r[name]) for r in named] == targets[:, k].tolist()
    assert [float(r["time_ratio"]) for r in named] == [1.0, 1.0, 1.0]


def test_a_report_draws_the_time_ratio_histogram_of_its_successes(tmp_path: Path) -> None:
    """time_ratio.png beside the figure when an episode succeeded (copied with the figure when another report
    drew the same results), none when no episode did."""
    from ddpg_uav.evaluation.report import TIME_RATIO_FIGURE, write_report
    from ddpg_uav.reference.baselines import make_baseline
    from ddpg_uav.tasks import Task

    task = Task.from_config(AttitudeTaskConfig())
    policy = make_baseline("bang_bang", "attitude", task.params)
    results = run_episodes(policy, task, episodes=6, seed=0, num_envs=6, record=2)
    assert results.success.all()
    _, paths = write_report(tmp_path / "a", task, results, {})
    histogram = tmp_path / "a" / TIME_RATIO_FIGURE
    assert histogram in paths and histogram.stat().st_size > 5_000
    _, copied = write_report(tmp_path / "b", task, results, {}, tmp_path / "a" / "trajectories.png")
    assert (tmp_path / "b" / TIME_RATIO_FIGURE).read_bytes() == histogram.read_bytes()
    assert tmp_path / "b" / TIME_RATIO_FIGURE in copied
    short = Task.from_config(PositionTaskConfig(max_steps=5))
    none_won = run_episodes(lambda obs: np.zeros((len(obs), 1), np.float32), short, 3, 0, 3, record=1)
    assert not none_won.success.any()
    _, paths = write_report(tmp_path / "c", short, none_won, {})
    assert not (tmp_path / "c" / TIME_RATIO_FIGURE).exists() and len(paths) == 3


def test_a_report_without_figures_writes_the_same_metrics_and_csv_and_claims_no_figure(tmp_path: Path) -> None:
    """eval.figures=false: metrics.json and episodes.csv byte for byte as with figures, no figure written nor
    returned, and none left from an earlier report in the same dir (a link there is removed, not followed)."""
    from ddpg_uav.evaluation.report import TIME_RATIO_FIGURE, write_report
    from ddpg_uav.reference.baselines import make_baseline
    from ddpg_uav.tasks import Task

    task = Task.from_config(AttitudeTaskConfig())
    results = run_episodes(make_baseline("bang_bang", "attitude", task.params), task, 4, 0, 4, record=1)
    assert results.success.all()  # so a report with figures draws time_ratio.png too
    with_figures, without = tmp_path / "figures", tmp_path / "none"
    metrics, paths = write_report(with_figures, task, results, {"seed": 3})
    assert {p.name for p in paths} == {"metrics.json", "episodes.csv", "trajectories.png", TIME_RATIO_FIGURE}
    plain, plain_paths = write_report(without, task, results, {"seed": 3}, figures=False)
    assert plain == metrics and plain_paths == [without / "metrics.json", without / "episodes.csv"]
    assert sorted(p.name for p in without.iterdir()) == ["episodes.csv", "metrics.json"]
    for name in ("metrics.json", "episodes.csv"):
        assert (without / name).read_bytes() == (with_figures / name).read_bytes(), name
    outside = tmp_path / "outside.png"
    outside.write_text("not yours")
    (with_figures / "trajectories.png").unlink()
    (with_figures / "trajectories.png").symlink_to(outside)
    # over the report with figures (and its figure of the same results, which a copy would have used)
    _, paths = write_report(with_figures, task, results, {"seed": 3}, with_figures / TIME_RATIO_FIGURE, False)
    assert [p.name for p in paths] == ["metrics.json", "episodes.csv"]
    assert sorted(p.name for p in with_figures.iterdir()) == ["episodes.csv", "metrics.json"]
    assert outside.read_text() == "not yours"


def test_a_report_replaces_symlinks_planted_in_its_dir_and_never_writes_through_them(tmp_path: Path) -> None:
    from ddpg_uav.evaluation.report import TIME_RATIO_FIGURE, write_report
    from ddpg_uav.reference.baselines import make_baseline
    from ddpg_uav.tasks import Task

    task = Task.from_config(AttitudeTaskConfig())
    results = run_episodes(make_baseline("bang_bang", "attitude", task.params), task, 4, 0, 4, record=1)
    out, outside = tmp_path / "report", tmp_path / "outside"
    out.mkdir()
    outside.mkdir()
    names = ["metrics.json", "episodes.csv", "trajectories.png", TIME_RATIO_FIGURE]
    for name in names:
        (outside / name).write_text("not yours")
        (out / name).symlink_to(outside / name)
    _, paths = write_report(out, task, results, {})
    assert {p.name for p in paths} == set(names)
    for name in names:
        assert (outside / name).read_text() == "not yours", name
        assert (out / name).is_file() and not (out / name).is_symlink(), name
    assert sorted(p.name for p in out.iterdir()) == sorted(names)  # no temporary file left
    assert oct((out / "metrics.json").stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    import os

    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_a_shipped_name_that_is_also_a_local_dir_says_which_it_took(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    from ddpg_uav.cli.common import choose_checkpoint
    from ddpg_uav.policies import SHIPPED_DIR

    monkeypatch.chdir(tmp_path)
    path, kind, what = choose_checkpoint("position", "position", tmp_path / "outputs")
    assert (path, kind) == (SHIPPED_DIR / "position.pt", "shipped") and "local" not in what
    (tmp_path / "position" / "checkpoints").mkdir(parents=True)
    path, kind, what = choose_checkpoint("position", "position", tmp_path / "outputs")
    assert (path, kind) == (SHIPPED_DIR / "position.pt", "shipped")
    assert "shipped policy" in what and f"for the local {tmp_path / 'position'} give ./position" in what


def test_the_evaluate_command_line_takes_the_old_flat_keys(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    from ddpg_uav.cli import evaluate

    seen: list[list[str]] = []
    monkeypatch.setattr(evaluate, "_hydra_main", lambda: seen.append(list(sys.argv)))
    monkeypatch.setattr(sys, "argv", ["evaluate", "agent.n_steps=3", "eval.episodes=1e3"])
    evaluate.main()
    assert seen == [["evaluate", "agent.extras.n_steps=3", "eval.episodes=1000"]]


def test_make_eval_without_figures_writes_and_prints_only_the_metrics_and_csv(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``make eval ARGS="eval.figures=false"`` (the command's function, in this process): the report's two files,
    each named in a ``wrote`` line, and no figure written or claimed."""
    from hydra import compose, initialize_config_dir
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    from ddpg_uav.cli.evaluate import evaluate
    from ddpg_uav.config import CONFIG_DIR, register_configs
    from ddpg_uav.policies import SHIPPED_DIR

    out = tmp_path / "report"
    overrides = ["eval.episodes=4", "eval.num_envs=4", "eval.figures=false", f"eval.out_dir={out}"]
    register_configs()
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(
            config_name="evaluate",
            overrides=["task=attitude", f"eval.run={SHIPPED_DIR / 'attitude.pt'}", *overrides],
            return_hydra_config=True,
        )
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        del cfg["hydra"]
    metrics = evaluate(cfg)
    assert metrics["episodes"] == 4 and metrics["success_rate"] > 0  # a success: time_ratio.png had been drawn
    wrote = [line for line in capsys.readouterr().out.splitlines() if line.startswith("wrote ")]
    assert wrote == [f"wrote {out / 'metrics.json'}", f"wrote {out / 'episodes.csv'}"]
    assert sorted(p.name for p in out.iterdir()) == ["episodes.csv", "metrics.json"]
