"""The reproduction driver's own arithmetic and table (the training it drives is tested elsewhere)."""

from __future__ import annotations

import pytest

from ddpg_uav.cli import reproduce


def test_across_seeds_mean_std_min() -> None:
    per_seed = [
        {"success_rate": 1.0, "time_ratio_mean": 1.1, "mean_return": 0.0},
        {"success_rate": 0.8, "time_ratio_mean": 1.3, "mean_return": -1.0},
        {"success_rate": 0.9, "time_ratio_mean": None, "mean_return": -0.5},
    ]
    out = reproduce._across(per_seed)
    assert out["success_rate_mean"] == pytest.approx(0.9)
    assert out["success_rate_std"] == pytest.approx(0.1)  # sample std (ddof 1)
    assert out["success_rate_min"] == pytest.approx(0.8)
    assert out["time_ratio_mean_mean"] == pytest.approx(1.2)  # seeds without a ratio are left out
    assert reproduce._across([{"success_rate": 0.5}])["success_rate_std"] == 0.0


def test_summary_table_has_one_row_per_config_and_baseline() -> None:
    rows = [
        {
            "task": "position",
            "config": "best",
            "policy": "best.pt",
            "seeds": 5,
            "failed": 1,
            "success_rate_mean": 0.95,
            "success_rate_std": 0.05,
            "success_rate_min": 0.89,
            "time_ratio_mean_mean": 1.05,
            "time_ratio_mean_std": 0.03,
            "steps_to_95_median": 63000.0,
            "steps_to_95_reached": 3,
            "wall_s_to_95_median": 244.0,
        }
    ]
    baselines = {
        "position": {
            "pure_pursuit": {
                "per_seed": [{}, {}],
                "success_rate_mean": 1.0,
                "success_rate_std": 0.0,
                "success_rate_min": 1.0,
                "time_ratio_mean_mean": 1.002,
                "command_rate_mean_mean": 0.199,
            }
        }
    }
    table = reproduce._summary_markdown(rows, baselines, episodes=1000).splitlines()
    body = [line for line in table if line.startswith("| position")]
    assert len(body) == 2
    assert "| best.pt | 5, 1 failed |" in body[0] and "0.950 +- 0.050 [0.890]" in body[0]
    assert "63000 (n=3)" in body[0]
    assert "baseline `pure_pursuit` | - | 2 |" in body[1] and "| 1.002 | 0.20 |" in body[1]
    assert "| 1.050 +- 0.030 | n/a |" in body[0]  # a run without the command measure says so


def test_job_records_read_the_report_of_each_policy(tmp_path) -> None:
    """The final rows come from <run>/eval/final/, the best.pt rows from <run>/eval/: the two reports training
    wrote on the same test starts, never one for the other."""
    import json

    from ddpg_uav.evaluation.across_seeds import Job

    job_dir = tmp_path / "0"
    (job_dir / "eval" / "final").mkdir(parents=True)
    (job_dir / "eval" / "metrics.json").write_text(json.dumps({"policy": "best", "success_rate": 1.0}))
    (job_dir / "eval" / "final" / "metrics.json").write_text(json.dumps({"policy": "final", "success_rate": 0.5}))
    agg = {
        "jobs": [
            Job("0", job_dir, [], 3, (), metrics={"policy": "best", "success_rate": 1.0}),
            Job("1", tmp_path / "1", [], 4, (), error="boom"),
        ]
    }
    final = reproduce._job_records(tmp_path, agg, "final")
    best = reproduce._job_records(tmp_path, agg, "bestpt")
    assert [r["success_rate"] for r in final] == [0.5, None] and [r["success_rate"] for r in best] == [1.0, None]
    assert final[1]["status"] == "failed" and final[1]["error"] == "boom"


def test_bad_arguments_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        reproduce.main(["--seeds", "0"])
    assert info.value.code == 2
    assert "--seeds and --jobs must be >= 1" in capsys.readouterr().err


def test_the_endpoint_best_budget_is_what_make_train_task_endpoint_runs(compose_config) -> None:
    """experiment=best replaces conf/tuned/, so the endpoint rows name the task's own choices again: the agent
    and training keys then match `make train TASK=endpoint` (conf/tuned/endpoint.yaml) exactly."""
    from omegaconf import OmegaConf

    user = compose_config("task=endpoint", package_defaults=False)
    rows = compose_config(
        "task=endpoint", "experiment=best", *reproduce.BUDGET[("endpoint", "best")], package_defaults=False
    )
    for group in ("agent", "train", "task"):
        assert OmegaConf.to_container(rows[group], resolve=True) == OmegaConf.to_container(user[group], resolve=True)
    assert set(reproduce.BUDGET) == {(t, c) for t in reproduce.TASKS for c in reproduce.CONFIGS}


def test_the_baselines_fly_the_env_of_the_tables_ddpg_rows() -> None:
    """Not the position default's reshaped observation and reward (task.step_turn_obs, task.w_overload=0): the
    env the `best` rows trained and were tested on, so their mean returns compare."""
    position = reproduce._compose("position").task
    assert (position.step_turn_obs, position.w_overload) == (False, 0.5)
    endpoint = reproduce._compose("endpoint").task  # the endpoint rows' own (BUDGET): their price on time too
    assert endpoint.step_turn_obs and endpoint.time_cost == 0.002


def test_endpoint_baselines_include_the_optimums_own_path_on_the_same_starts() -> None:
    """The endpoint table's Dubins follower flies the very starts `python -m ddpg_uav.cli.optimal_times --follower`
    does (seed + eval.seed_offset): all of them, within a decision of the optimum; pure pursuit, which ignores the
    heading, succeeds far less often."""
    from ddpg_uav.reference.optimum import dubins_follower

    table = reproduce._baselines("endpoint", [0], episodes=40)
    assert set(table) == {"random", "pure_pursuit", "dubins_follower"}
    follower = table["dubins_follower"]["per_seed"][0]
    check = dubins_follower(40, 1_000_000)
    assert follower["success_rate"] == check["success_rate"] == 1.0
    assert follower["time_ratio_mean"] == pytest.approx(check["time_ratio_mean"], rel=1e-12)
    assert 1.0 <= follower["time_ratio_mean"] < 1.02
    assert table["pure_pursuit"]["per_seed"][0]["success_rate"] < 0.6
    assert follower["command_rate_mean"] >= 0.0


def test_test_starts_are_those_run_episodes_flies_in_chunks() -> None:
    """The follower's starts beyond one chunk: chunk c from reset(seed + c), as run_episodes draws them."""
    import numpy as np

    from ddpg_uav.evaluation.episodes import run_episodes
    from ddpg_uav.reference.baselines import make_baseline

    cfg = reproduce._compose("endpoint")
    states, targets = reproduce._test_starts(cfg, 7, 40, 3)
    flown = run_episodes(make_baseline("random", "endpoint", None, np.random.default_rng(0)), cfg.task, 7, 40, 3, 0)
    assert np.array_equal(states, flown.start_states) and np.array_equal(targets, flown.targets)


def test_a_follower_flies_one_batch_and_refuses_another(tmp_path) -> None:
    import numpy as np

    from ddpg_uav.envs import EndpointParams, EndpointVectorEnv
    from ddpg_uav.reference.optimum import DubinsFollower

    p = EndpointParams()
    env = EndpointVectorEnv(3, p)
    obs, info = env.reset(seed=5)
    follower = DubinsFollower(info["state"], info["target"], p)
    assert follower(obs).shape == (3, 1) and follower.plan.shape == (3, p.max_steps)
    with pytest.raises(ValueError, match="flies 3 episodes side by side, got 2"):
        follower(obs[:2])
    for _ in range(p.max_steps - 1):
        follower(obs)
    with pytest.raises(ValueError, match=f"holds {p.max_steps} decisions, all flown"):
        follower(obs)
    assert np.isfinite(follower.optimal_time).all()


def test_endpoint_baselines_land_in_the_summary(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    """`--baselines-only --tasks endpoint` writes the task's baselines file and table rows and prints the table."""
    import json

    out = tmp_path / "results"
    assert (
        reproduce.main(["--tasks", "endpoint", "--baselines-only", "--quick", "--seeds", "1", "--out", str(out)]) == 0
    )
    table = (out / "summary.md").read_text()
    assert "| endpoint | baseline `dubins_follower` | - | 1 | 1.000 +- 0.000 [1.000] |" in table
    assert "| endpoint | baseline `pure_pursuit` |" in table
    assert set(json.loads((out / "endpoint_baselines.json").read_text())) == {
        "random",
        "pure_pursuit",
        "dubins_follower",
    }
    assert table in capsys.readouterr().out
