"""Where a run's time goes: the loop's phase timer, its report in eval/metrics.json and the closing line."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from ddpg_uav.config import validate
from ddpg_uav.loop_times import LOOP_PHASES, LoopTimes, loop_times_text
from ddpg_uav.trainer import closing_lines, train


def test_add_step_sums_each_phase_between_its_two_readings() -> None:
    times = LoopTimes()
    times.add_step((10.0, 10.5, 11.0, 11.25, 14.25, 14.5))
    times.add_step((20.0, 20.5, 22.0, 22.25, 23.25, 23.5))
    times.updates = 7
    assert times.as_dict() == {
        "acting": 1.0,
        "env_step": 2.0,
        "buffer_write": 0.5,
        "updates": 4.0,
        "periodic": 0.5,
        "updates_count": 7,
    }
    assert [key for key, _ in LOOP_PHASES] == list(times.as_dict())[:-1]


def test_the_text_puts_the_largest_phase_first_and_gives_the_mean_update() -> None:
    text = loop_times_text(
        {"acting": 1.5, "env_step": 2.25, "buffer_write": 0.5, "updates": 16.0, "periodic": 0.0, "updates_count": 20000}
    )
    assert text == (
        "time in the training loop: updates 16.0 s (20000 updates, 0.80 ms each, minibatch sampling "
        "included), env steps 2.2 s, acting 1.5 s, buffer writes 0.5 s, periodic work (logs, validation, "
        "checkpoints) 0.0 s"
    )
    assert "ms each" not in loop_times_text(dict.fromkeys(("acting", "updates"), 0.0))  # no update yet: no mean


def test_a_checkpoint_carries_the_times_and_an_older_one_counts_from_the_resume() -> None:
    times = LoopTimes()
    times.add_step((0.0, 1.0, 2.0, 3.0, 4.0, 5.0))
    times.updates = 3
    resumed = LoopTimes()
    resumed.load_state_dict(times.state_dict(), step=100)
    assert resumed.as_dict() == times.as_dict() and "since_step" not in resumed.as_dict()
    older = LoopTimes()
    older.load_state_dict(None, step=100)  # a checkpoint written before the loop was timed
    assert older.as_dict() == {**dict.fromkeys((k for k, _ in LOOP_PHASES), 0.0), "updates_count": 0, "since_step": 100}
    again = LoopTimes()
    again.load_state_dict(older.state_dict(), step=200)  # resumed once more: still counted from step 100
    assert again.since_step == 100
    assert loop_times_text(again.as_dict()).startswith("time in the training loop since its resume at step 100: ")


@pytest.mark.parametrize("updates_per_step", [1, 2])
def test_a_run_reports_its_phases_and_counts_every_update(
    updates_per_step: int, compose_config: Any, tmp_path: Path
) -> None:
    steps, starts, num_envs = 240, 60, 2
    cfg = validate(
        compose_config(
            "task=attitude",
            "task.max_steps=50",
            f"train.total_steps={steps}",
            f"train.learning_starts={starts}",
            f"train.num_envs={num_envs}",
            f"train.updates_per_step={updates_per_step}",
            "train.log_every=60",
            "train.eval_every=120",
            "train.checkpoint_every=100000",
            "train.progress=false",
            "train.torch_threads=1",
            "agent.batch_size=16",
            "agent.buffer_size=2000",
            "agent.hidden_sizes=[16,16]",
            "eval.episodes=2",
            "eval.num_envs=2",
            "eval.figure_episodes=1",
            "train.eval_episodes=2",
        )
    )
    summary = train(cfg, tmp_path)
    times = summary.metrics["train_loop_time_s"]
    assert summary.final_metrics["train_loop_time_s"] == times
    # updates_per_step updates a vector step from the one whose transitions reach learning_starts (step 60 of
    # 2, 4, ..., 240) on
    assert times["updates_count"] == ((steps - starts) // num_envs + 1) * updates_per_step
    phases = [times[key] for key, _ in LOOP_PHASES]
    assert all(s >= 0 for s in phases) and times["updates"] > 0 and times["periodic"] > 0  # two validations
    assert sum(phases) <= summary.wall_time_s
    assert loop_times_text(times) in closing_lines(summary).splitlines()
