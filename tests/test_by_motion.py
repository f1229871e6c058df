"""A moving-target report split by motion, with the guidance laws flown from the report's own starts."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ddpg_uav.evaluation.by_motion import BY_MOTION_KEY, fly_laws_from, motion_breakdown, outcome_row
from ddpg_uav.evaluation.episodes import EpisodeResults, wilson_interval
from ddpg_uav.evaluation.report import format_summary, write_report
from ddpg_uav.reference.guidance import fly_first_episodes, guidance_laws_for, make_guidance_law
from ddpg_uav.sim.target_motion import MOTION, MOTIONS
from ddpg_uav.tasks import Task

N = 48


def _task(compose_config: Any, task: str, *overrides: str) -> Task:
    return Task.from_config(compose_config(f"task={task}", "task.max_steps=600", *overrides).task)


def _starts(task: Task, seed: int = 2) -> tuple[np.ndarray, np.ndarray]:
    _, info = task.make_vector_env(N).reset(seed=seed)
    return info["state"].copy(), info["target"].copy()


def _as_results(task: Task, starts: np.ndarray, targets: np.ndarray, success: np.ndarray, flight: np.ndarray) -> Any:
    steps = np.rint(flight / task.dt).astype(np.int64)
    return EpisodeResults(np.zeros(N), steps, success, np.zeros(N), starts, targets, [], dt=task.dt)


@pytest.mark.parametrize("name", ["intercept", "tail_entry"])
def test_the_laws_fly_the_given_starts_as_from_the_seed_that_drew_them(compose_config: Any, name: str) -> None:
    task = _task(compose_config, name)
    starts, targets = _starts(task)
    flown = fly_laws_from(task, starts, targets)
    assert sorted(flown) == sorted(guidance_laws_for(name))
    for law, (success, flight) in flown.items():
        env = task.make_vector_env(N)
        ref_success, ref_flight, ref_starts, _ = fly_first_episodes(env, make_guidance_law(law, name, task.params), 2)
        np.testing.assert_array_equal(ref_starts, starts)
        np.testing.assert_array_equal(success, ref_success)
        np.testing.assert_array_equal(flight, ref_flight)


def test_a_training_observation_does_not_change_what_the_laws_fly(compose_config: Any) -> None:
    plain = _task(compose_config, "intercept", "task.step_turn_obs=false")
    stepped = _task(compose_config, "intercept", "task.step_turn_obs=true")
    starts, targets = _starts(plain)
    a, b = fly_laws_from(plain, starts, targets), fly_laws_from(stepped, starts, targets)
    for law in a:
        np.testing.assert_array_equal(a[law][1], b[law][1])


def test_a_policy_that_is_a_law_ties_with_it_and_the_table_counts_each_motion(compose_config: Any) -> None:
    task = _task(compose_config, "intercept")
    starts, targets = _starts(task)
    success, flight = fly_laws_from(task, starts, targets)["pn4"]
    table = motion_breakdown(task, _as_results(task, starts, targets, success, flight))
    assert table is not None and set(table) <= set(MOTIONS)
    assert sum(entry["policy"]["episodes"] for entry in table.values()) == N
    best = task.min_time(starts, targets)
    for code, motion in enumerate(MOTIONS):
        if motion not in table:
            continue
        mask = targets[:, MOTION] == code
        entry = table[motion]
        same = {k: v for k, v in entry["laws"]["pn4"].items() if k in entry["policy"]}
        assert same == entry["policy"]
        assert entry["laws"]["pn4"]["policy_time_over_law_median"] == 1.0
        assert entry["laws"]["pn4"]["policy_faster_fraction"] == 0.0
        wins = int(success[mask].sum())
        assert entry["policy"]["success_rate"] == wins / mask.sum()
        assert entry["policy"]["success_ci95"] == list(wilson_interval(wins, int(mask.sum())))
        known = success[mask] & np.isfinite(best[mask])
        if motion in ("weave", "evade"):
            assert entry["policy"]["time_ratio_mean"] is None and not known.any()
        elif known.any():
            expected = np.mean(flight[mask][known] / best[mask][known])
            assert entry["policy"]["time_ratio_mean"] == pytest.approx(expected, rel=1e-12)


def test_outcome_row_against_hand_numbers() -> None:
    success = np.array([True, True, False, True])
    steps = np.array([100, 300, 1500, 200])
    best = np.array([5.0, np.nan, 10.0, 10.0])
    row = outcome_row(success, steps, best, 0.1)
    assert row["episodes"] == 4 and row["success_rate"] == 0.75
    assert row["time_median_s"] == pytest.approx(20.0)
    assert row["time_ratio_mean"] == pytest.approx((2.0 + 2.0) / 2) and row["time_ratio_episodes"] == 2
    none = outcome_row(np.zeros(2, dtype=bool), np.array([5, 5]), np.array([1.0, 1.0]), 0.1)
    assert none["time_median_s"] is None and none["time_ratio_mean"] is None and none["success_rate"] == 0.0


def test_a_fixed_target_task_has_no_breakdown(compose_config: Any) -> None:
    task = Task.from_config(compose_config("task=position").task)
    results = EpisodeResults(np.zeros(2), np.ones(2, dtype=int), np.ones(2, dtype=bool), np.zeros(2),
                             np.zeros((2, 6)), np.zeros((2, 2)), [])  # fmt: skip
    assert motion_breakdown(task, results) is None


def test_the_report_writes_and_prints_the_breakdown(compose_config: Any, tmp_path: Path) -> None:
    task = _task(compose_config, "intercept")
    starts, targets = _starts(task)
    success, flight = fly_laws_from(task, starts, targets)["lead_pursuit"]
    metrics, _ = write_report(tmp_path, task, _as_results(task, starts, targets, success, flight), {}, figures=False)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved[BY_MOTION_KEY] == json.loads(json.dumps(metrics[BY_MOTION_KEY]))
    text = format_summary({**metrics, "seed": 2})
    assert "by target motion, the guidance laws flown from the same starts:" in text
    on_jsbsim = format_summary({**metrics, "seed": 2, "flight_model": "jsbsim"})
    assert "(the policy on JSBSim, the laws on the point mass)" in on_jsbsim  # which flight model flew which row
    for motion in saved[BY_MOTION_KEY]:
        for law in guidance_laws_for("intercept"):
            assert any(line.split()[:2] == [motion, law] for line in text.splitlines())
