"""The Task object: its optimum of a set of starts is computed once per process and handed out as copies."""

from __future__ import annotations

import numpy as np
import pytest

from ddpg_uav import tasks
from ddpg_uav.config import PositionTaskConfig
from ddpg_uav.reference import optimum
from ddpg_uav.tasks import Task


def _starts(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    states = np.zeros((n, 6))
    states[:, 0] = 200.0
    states[:, 2] = rng.uniform(-np.pi, np.pi, n)
    states[:, 3] = rng.uniform(-4000.0, 4000.0, n)
    states[:, 5] = rng.uniform(-4000.0, 4000.0, n)
    return states, np.zeros((n, 2))


def test_min_time_is_computed_once_per_start_set_and_returned_as_a_copy(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[int] = []
    solver = optimum.position_min_time

    def counted(*args: object) -> np.ndarray:
        calls.append(1)
        return solver(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(optimum, "position_min_time", counted)
    monkeypatch.setattr(tasks, "_MIN_TIMES", type(tasks._MIN_TIMES)())
    task = Task.from_config(PositionTaskConfig())
    starts, targets = _starts(20, 0)
    first = task.min_time(starts, targets)
    assert first is not None and len(calls) == 1
    first[:] = -1.0  # a caller's change never reaches the next caller
    again = Task.from_config(PositionTaskConfig()).min_time(starts.copy(), targets.copy())  # an equal task: a member
    assert len(calls) == 1
    assert again is not None
    p = PositionTaskConfig()
    expected = solver(starts[:, 3], starts[:, 5], starts[:, 2], targets[:, 0], targets[:, 1], p.speed, p.na_max,
                      p.d_min, p.g)  # fmt: skip
    np.testing.assert_array_equal(again, expected)
    Task.from_config(PositionTaskConfig(d_min=400.0)).min_time(starts, targets)  # other params: solved again
    other, _ = _starts(20, 1)
    task.min_time(other, targets)  # other starts: solved again
    assert len(calls) == 3


def test_min_time_keeps_only_a_few_start_sets(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(tasks, "_MIN_TIMES", type(tasks._MIN_TIMES)())
    task = Task.from_config(PositionTaskConfig())
    for seed in range(tasks._MIN_TIMES_KEPT + 3):
        task.min_time(*_starts(3, seed))
    assert len(tasks._MIN_TIMES) == tasks._MIN_TIMES_KEPT
