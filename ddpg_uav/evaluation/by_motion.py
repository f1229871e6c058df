"""A moving-target report split by the target's motion, with the guidance laws flown from the same starts.

Under ``target_motion=mixed`` one success rate and one time ratio mix four different problems: the straight and
turning targets have an exact optimum, the weave and the evader have none and are judged against the guidance laws
(issue 48). :func:`motion_breakdown` gives, per motion present in a report's episodes, the policy's success (with
its Wilson interval), median flight time and time over the optimum, and each law of
``ddpg_uav.reference.guidance`` flown from exactly those starts (our state and the target's row at the start),
with the policy's time over the law's on the starts both completed: below 1 the policy is the faster. The laws
fly the point mass (the task's own env) whatever flew the policy: a JSBSim report's table says so.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Optional

import gymnasium as gym
import numpy as np

from ddpg_uav.envs.params import InterceptParams
from ddpg_uav.evaluation.episodes import EpisodeResults, steps_over_optimum, wilson_interval
from ddpg_uav.reference.guidance import fly_first_episodes, guidance_laws_for, make_guidance_law
from ddpg_uav.sim.target_motion import MOTION, MOTIONS
from ddpg_uav.tasks import Task

__all__ = ["BY_MOTION_KEY", "fly_laws_from", "motion_breakdown", "outcome_row", "format_breakdown"]

BY_MOTION_KEY = "by_target_motion"
"""The metrics.json key of :func:`motion_breakdown`'s table."""


def fly_laws_from(
    task: Task, start_states: np.ndarray, targets: np.ndarray
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each guidance law of ``task`` flown from the given starts (first episodes): law -> (success, flight time [s]).

    The env is the task's own (its params: speeds, d_min, arena, steps) with the observation the laws read
    (no ``step_turn_obs``, the last command in): the flight does not depend on the observation's layout."""
    if not isinstance(task.params, InterceptParams):
        raise ValueError(f"the guidance laws fly the moving-target tasks, not {task.name!r}")
    params = dataclasses.replace(task.params, step_turn_obs=False, last_command_obs=True)
    env = gym.make_vec(task.env_id, num_envs=len(start_states), params=params)
    options = {"state": np.asarray(start_states, dtype=np.float64), "target": np.asarray(targets, dtype=np.float64)}
    out = {}
    for law in guidance_laws_for(task.name):
        success, flight, starts, _ = fly_first_episodes(env, make_guidance_law(law, task.name, params), None, options)
        np.testing.assert_array_equal(starts, options["state"])  # the laws flew the report's starts
        out[law] = (success, flight)
    env.close()
    return out


def outcome_row(success: np.ndarray, steps: np.ndarray, best: np.ndarray, dt: float) -> dict[str, Any]:
    """Of episodes that took ``steps`` decisions of ``dt`` [s]: success (share, Wilson 95% interval), median flight
    time [s] of the successes, and their time over the
    optimum ``best`` [s] (mean, median, over the successes whose optimum is known: nan elsewhere), as the whole
    report's ``time_ratio_*`` (``steps_over_optimum``: an optimum under one decision counts as one)."""
    n, wins = len(success), int(success.sum())
    lo, hi = wilson_interval(wins, n)
    flight = steps * dt
    ratio = steps_over_optimum(steps, dt, best)
    ratio = ratio[success & np.isfinite(ratio)]
    return {
        "episodes": n,
        "success_rate": wins / n,
        "success_ci95": [lo, hi],
        "time_median_s": float(np.median(flight[success])) if wins else None,
        "time_ratio_mean": float(np.mean(ratio)) if ratio.size else None,
        "time_ratio_median": float(np.median(ratio)) if ratio.size else None,
        "time_ratio_episodes": int(ratio.size),
    }


def motion_breakdown(task: Task, results: EpisodeResults) -> Optional[dict[str, Any]]:
    """Per target motion in ``results`` (a moving-target task's test episodes): ``{"policy": outcome_row,
    "laws": {law: outcome_row + policy_time_over_law_median, policy_faster_fraction, both_succeeded}}``; None for
    every other task. The optimum is ``task.min_time`` (nan for the weave, the evader and the starts where it is
    only a bound)."""
    if not isinstance(task.params, InterceptParams) or results.success is None:
        return None
    assert results.start_states is not None and results.targets is not None
    best = task.min_time(results.start_states, results.targets)
    assert best is not None
    steps = results.steps
    laws = fly_laws_from(task, results.start_states, results.targets)
    table: dict[str, Any] = {}
    for code, motion in enumerate(MOTIONS):
        mask = results.targets[:, MOTION] == code
        if not mask.any():
            continue
        ours = results.success[mask]
        entry: dict[str, Any] = {"policy": outcome_row(ours, steps[mask], best[mask], task.dt), "laws": {}}
        for law, (success, law_flight) in laws.items():
            law_steps = np.rint(law_flight[mask] / task.dt).astype(np.int64)
            row = outcome_row(success[mask], law_steps, best[mask], task.dt)
            both = ours & success[mask]
            over = steps[mask][both] / law_steps[both]
            row.update(
                both_succeeded=int(both.sum()),
                policy_time_over_law_median=float(np.median(over)) if over.size else None,
                policy_faster_fraction=float(np.mean(over < 1.0)) if over.size else None,
            )
            entry["laws"][law] = row
        table[motion] = entry
    return table


def _percent(value: Optional[float]) -> str:
    return "-" if value is None else f"{value:.1%}"


def _ratio(value: Optional[float]) -> str:
    return "-" if value is None else f"{value:.3f}x"


def format_breakdown(table: dict[str, Any]) -> list[str]:
    """The table as aligned text lines: one per motion and flyer (the policy, then each law)."""
    lines = [
        f"{'motion':9} {'flown by':13} {'success':>8} {'time med':>9} {'/opt mean':>10} {'ours/law med':>13}",
    ]
    for motion, entry in table.items():
        for name, row in [("policy", entry["policy"]), *entry["laws"].items()]:
            time = "-" if row["time_median_s"] is None else f"{row['time_median_s']:.1f} s"
            over = _ratio(row["policy_time_over_law_median"]) if "policy_time_over_law_median" in row else ""
            lines.append(
                f"{motion:9} {name:13} {_percent(row['success_rate']):>8} {time:>9} "
                f"{_ratio(row['time_ratio_mean']):>10} {over:>13}"
            )
    return lines
