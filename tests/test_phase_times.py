"""Where a run's time goes: the loop's phase timer, its checkpoint round trip and its closing-line text (a real
run's report: tests/test_trainer.py)."""

from __future__ import annotations

from ddpg_uav.training.phase_times import LOOP_PHASES, LoopTimes, loop_times_text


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
