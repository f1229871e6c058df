"""The wind and turbulence table (ddpg_uav/cli/robustness.py): one row per task, policy and condition, the still-air
row equal to the plain evaluation, a turbulent row equal to an evaluation in that turbulence, and bad arguments
refused."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ddpg_uav.cli.robustness import main, robustness
from ddpg_uav.config import PositionTaskConfig
from ddpg_uav.envs import Turbulence
from ddpg_uav.evaluation.episodes import run_episodes, summarize
from ddpg_uav.evaluation.report import time_to_goal_ratio
from ddpg_uav.policies import load_policy, resolve_checkpoint
from ddpg_uav.tasks import Task


def test_the_table_has_every_policy_at_every_wind_and_still_air_is_the_plain_evaluation(tmp_path: Path) -> None:
    argv = ["--tasks", "position", "--winds", "0", "15", "--turbulence", "moderate", "--episodes", "40"]
    argv += ["--out", str(tmp_path)]
    argv += ["--policy", f"again={resolve_checkpoint('position')}"]
    assert main(argv) == 0
    rows = json.loads((tmp_path / "robustness.json").read_text())["rows"]
    columns = ("0 m/s", "15 m/s", "moderate", "15 m/s + moderate")
    assert {(r["policy"], r["condition"]) for r in rows} == {
        (p, c) for p in ("shipped", "again", "pure_pursuit", "pn") for c in columns
    }
    task = Task.from_config(PositionTaskConfig())
    results = run_episodes(load_policy("position"), task, 40, 1_000_000, num_envs=40, record=0)
    plain = summarize(results, time_to_goal_ratio(task, results))
    (still,) = [r for r in rows if r["policy"] == "shipped" and r["condition"] == "0 m/s"]
    assert (still["success_rate"], still["time_ratio_mean"]) == (plain["success_rate"], plain["time_ratio_mean"])
    (windy,) = [r for r in rows if r["policy"] == "shipped" and r["condition"] == "15 m/s"]
    assert windy["time_ratio_mean"] != still["time_ratio_mean"]  # the wind did blow
    rough_task = Task.from_config(PositionTaskConfig(turbulence=Turbulence.MODERATE))
    rough = run_episodes(load_policy("position"), rough_task, 40, 1_000_000, num_envs=40, record=0)
    (bumpy,) = [r for r in rows if r["policy"] == "shipped" and r["condition"] == "moderate"]
    assert bumpy["time_ratio_mean"] == summarize(rough, time_to_goal_ratio(rough_task, rough))["time_ratio_mean"]
    assert (bumpy["wind_speed"], bumpy["turbulence"]) == (0.0, "moderate")
    assert bumpy["time_ratio_mean"] != still["time_ratio_mean"]
    table = (tmp_path / "robustness.md").read_text()
    assert "| position | shipped | " in table and "| 0 m/s | 15 m/s | moderate | 15 m/s + moderate |" in table


def test_bad_arguments_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for argv, message in (
        (["--winds", "-5"], "every --winds value a finite number >= 0"),
        (["--policy", "nolabel"], "--policy takes LABEL=<run dir or checkpoint>"),
        (["--tasks", "position", "--policy", f"a={resolve_checkpoint('attitude')}"], "is a policy of task attitude"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            main([*argv, "--out", str(tmp_path)])
        assert exit_info.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "robustness.json").exists()


def test_a_policy_trained_in_a_wind_range_is_flown_in_each_columns_air_only() -> None:
    """The trained config's own wind range must not leak into the columns: 0 m/s is still air for every policy."""
    trained = PositionTaskConfig(wind_speed=0.0, wind_speed_max=20.0, turbulence=Turbulence.LIGHT)
    extra = {"windy": (resolve_checkpoint("position"), trained)}
    flown_in = [(0.0, Turbulence.NONE), (10.0, Turbulence.NONE)]
    rows = [r for r in robustness(["position"], flown_in, 30, 0, extra) if r["policy"] in ("shipped", "windy")]
    by = {(r["policy"], r["condition"]): r["time_ratio_mean"] for r in rows}
    assert by[("windy", "0 m/s")] == by[("shipped", "0 m/s")]
    assert by[("windy", "10 m/s")] == by[("shipped", "10 m/s")]
