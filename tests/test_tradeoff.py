"""The time-against-command-activity figure (ddpg_uav.bench.tradeoff): which runs it reads and how it groups
them, pure pursuit flown on the runs' test starts, and the command's refusals."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ddpg_uav.bench import tradeoff
from ddpg_uav.bench.tradeoff import RecordedRun, config_of, recorded_runs, seed_of

REPO = Path(__file__).resolve().parent.parent


def test_config_of_drops_the_seed_and_a_capping_budget_only() -> None:
    assert config_of('make train TASK=position ARGS="seed=3 task.w_overload=0 train.total_steps=60000"') == (
        "task.w_overload=0"
    )
    assert config_of('make train TASK=position ARGS="seed=1"') == "default"
    assert config_of("/usr/bin/time make train TASK=position") == "default"
    # without a validation stop the budget is the run's length: it stays
    unstopped = 'make train TASK=position ARGS="seed=2 train.stop_at_success=null train.total_steps=150000"'
    assert config_of(unstopped) == "train.stop_at_success=null train.total_steps=150000"
    # a key that only starts like a dropped one stays
    assert config_of('make train TASK=position ARGS="seed=0 train.total_steps_x=1 agent.seed_like=2"') == (
        "train.total_steps_x=1 agent.seed_like=2"
    )


def test_seed_of_reads_the_seed_override_only() -> None:
    assert seed_of('make train TASK=endpoint ARGS="seed=3 a=1"') == 3
    assert seed_of('make train TASK=endpoint ARGS="a=1 seed=12"') == 12
    assert seed_of('make train TASK=endpoint ARGS="agent.seed_like=2 xseed=4"') is None
    assert seed_of("make train TASK=position") is None


def test_recorded_runs_reads_both_layouts_and_keeps_runs_that_did_not_learn(tmp_path: Path) -> None:
    runs_file = tmp_path / "runs.json"
    runs_file.write_text(
        json.dumps(
            {
                "runs": [
                    {
                        "command": 'make train TASK=position ARGS="seed=0 a=1"',
                        "time_ratio_mean": 1.01,
                        "command_rate_mean_per_s": 0.3,
                    },
                    {"command": 'make train TASK=position ARGS="seed=2 a=1"', "validation_success": [[5000, 0.02]]},
                ]
            }
        )
    )
    alone = tmp_path / "alone.json"
    alone.write_text(
        json.dumps(
            {
                "make_train_alone": [
                    {"command": "make train TASK=position", "time_ratio_mean": 1.03, "command_rate_mean": 5.2}
                ]
            }
        )
    )
    assert recorded_runs(runs_file) == [
        RecordedRun("a=1", 1.01, 0.3, (), 0),
        RecordedRun("a=1", None, None, ((5000, 0.02),), 2),
    ]
    assert recorded_runs(alone) == [RecordedRun("default", 1.03, 5.2)]
    empty = tmp_path / "empty.json"
    empty.write_text(json.dumps({"machine": "x"}))
    with pytest.raises(ValueError, match="empty.json: no 'runs'"):
        recorded_runs(empty)


def test_every_published_bench_file_of_the_figure_is_readable() -> None:
    for name in ("time_to_policy", "action_rate_cost", "step_turn_obs", "caps_temporal", "target_noise"):
        runs = recorded_runs(REPO / "bench" / "amd-epyc-avx2" / f"{name}.json")
        assert runs and all(r.config for r in runs)
        assert all(r.time_ratio is None or 0.99 < r.time_ratio < 1.5 for r in runs), name
    preactivation = recorded_runs(REPO / "bench" / "amd-epyc-zen5" / "preactivation.json")
    assert len(preactivation) == 46 and all(r.flown and r.seed is not None for r in preactivation)


def test_pure_pursuit_is_flown_on_the_test_starts_of_each_seed(monkeypatch: pytest.MonkeyPatch) -> None:
    flown: list[int] = []
    real = tradeoff.run_episodes

    def recording(policy, task, episodes, seed, *args, **kwargs):
        flown.append(seed)
        return real(policy, task, episodes, seed, *args, **kwargs)

    monkeypatch.setattr(tradeoff, "run_episodes", recording)
    rate, ratio = tradeoff.pure_pursuit_point(seeds=[0, 2], episodes=20)
    assert flown == [1_000_000, 1_000_002]
    assert 0 < rate < 5 and 1.0 <= ratio < 1.05  # pure pursuit flies within a few percent of the optimum


def test_draw_writes_the_figure(tmp_path: Path) -> None:
    runs = [RecordedRun("default", 1.03, 5.2), RecordedRun("default", None, None), RecordedRun("a=1", 1.01, 0.3)]
    out = tmp_path / "tradeoff.png"
    tradeoff.draw(runs, (0.19, 1.002), out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_shared_overrides_are_those_every_configuration_names(tmp_path: Path) -> None:
    configs = ["a=1 b=2 c=3", "b=2 a=1", "a=1 d=4 b=2"]
    assert tradeoff.shared_overrides(configs) == ["a=1", "b=2"]  # in the first one's order
    assert tradeoff.shared_overrides(["a=1 b=2"]) == []  # one configuration: its label says it all
    assert tradeoff.shared_overrides(["default", "a=1"]) == []
    assert tradeoff.shared_overrides(["a=1", "b=2"]) == []
    out = tmp_path / "shared.png"
    runs = [RecordedRun(c, 1.01, 0.2) for c in configs]
    tradeoff.draw(runs, (0.19, 1.002), out, xlim=(0.1, 1.0), ylim=(1.0, 1.04))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_command_refuses_bad_limits_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        tradeoff.main(["x.json", "--ylim", "1.04", "1.0"])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].endswith("--ylim needs 0 < LOW < HIGH, got 1.04 1.0")


def test_the_command_refuses_a_missing_or_unreadable_file_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        tradeoff.main([str(tmp_path / "nope.json")])
    assert exit_info.value.code == 2 and "no such file: " in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(SystemExit):
        tradeoff.main([str(bad), "--out", str(tmp_path / "x.png")])
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f"python -m ddpg_uav.bench.tradeoff: error: {bad}: not JSON")
    assert not (tmp_path / "x.png").exists()
