"""Test episodes with the deterministic policy a = mu(s) (eq. 25), vectorised, and their statistics."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
from gymnasium.vector import VectorEnv

from ddpg_uav.envs.params import Position3DParams
from ddpg_uav.evaluation.trajectory import Trajectory
from ddpg_uav.tasks import Task, as_task

PolicyFn = Callable[[np.ndarray], np.ndarray]
EnvFactory = Callable[[int], VectorEnv]


@dataclass
class EpisodeResults:
    """Per-episode outcomes of a batch of test episodes (arrays of length ``episodes``)."""

    returns: np.ndarray
    steps: np.ndarray
    success: Optional[np.ndarray]  # None for envs without a success notion (task=gym)
    final_error: Optional[np.ndarray]  # distance [m] or heading error [rad]; None for task=gym
    start_states: Optional[np.ndarray]  # (episodes, 6) aircraft states at reset
    targets: Optional[np.ndarray]  # position: (episodes, 2) [x, z]; attitude: (episodes,) heading
    trajectories: list[Trajectory]
    # How busy the command is, per episode (UAV tasks; None for task=gym): sum over consecutive decisions of
    # abs(N_a,t - N_a,t-1), and how many consecutive pairs have opposite signs. See command_activity().
    command_variation: Optional[np.ndarray] = None
    command_sign_flips: Optional[np.ndarray] = None
    dt: float = 1.0  # seconds per decision
    # Per-episode figures a flight model other than the point mass reports (the JSBSim env's ``deviations``:
    # altitude and speed errors); None for the point mass.
    flight_quality: Optional[dict[str, np.ndarray]] = None
    # The 3-D tasks' second command, N_v = a_v nv_max, counted as N_a is (None for every other task).
    vertical_command_variation: Optional[np.ndarray] = None
    vertical_command_sign_flips: Optional[np.ndarray] = None


def command_activity(
    variation: np.ndarray, sign_flips: np.ndarray, steps: np.ndarray, dt: float
) -> dict[str, np.ndarray]:
    """Per-episode smoothness of the lateral overload command N_a over an episode of ``steps`` decisions.

    - ``command_total_variation`` = sum_t abs(N_a,t - N_a,t-1) (N_a units);
    - ``command_rate`` = mean abs(dN_a/dt) = total variation / ((steps - 1) dt) [1/s];
    - ``command_sign_flip_fraction`` = the fraction of the steps - 1 consecutive decision pairs whose N_a have
      opposite signs (a zero command flips nothing).

    An episode of one decision has no pair: its rate and flip fraction are 0. A two-wide action (the 3-D tasks'
    (a_h, a_v)) counts each command on its own: N_a = a_h na_max under these names, N_v = a_v nv_max under the
    same names prefixed ``vertical_`` (:func:`episode_command_activity`).
    """
    pairs = np.maximum(np.asarray(steps) - 1, 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.where(pairs > 0, variation / (pairs * dt), 0.0)
        flips = np.where(pairs > 0, sign_flips / pairs, 0.0)
    return {
        "command_total_variation": np.asarray(variation, dtype=np.float64),
        "command_rate": rate,
        "command_sign_flip_fraction": flips,
    }


def wilson_interval(successes: int, trials: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95% for the default z)."""
    if trials <= 0:
        return (math.nan, math.nan)
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def error_key(task: str) -> Optional[str]:
    if task == "attitude":
        return "heading_error"
    return (
        "distance" if task in ("position", "endpoint", "intercept", "tail_entry", "position3d", "endpoint3d") else None
    )


def episode_chunks(episodes: int, num_envs: int, seed: int) -> list[tuple[int, int]]:
    """(envs, reset seed) of each chunk :func:`run_episodes` flies: ``num_envs`` side by side (fewer in the
    last), chunk c from ``reset(seed=seed + c)``."""
    return [(min(num_envs, episodes - first), seed + c) for c, first in enumerate(range(0, episodes, num_envs))]


def run_episodes(
    policy: PolicyFn,
    task: Task | Any,
    episodes: int,
    seed: int,
    num_envs: int = 1_000,
    record: int = 4,
    starts: Optional[tuple[np.ndarray, np.ndarray]] = None,
    make_env: Optional[EnvFactory] = None,
    on_chunk: Optional[Callable[[int], None]] = None,
) -> EpisodeResults:
    """Run ``episodes`` test episodes of ``task`` (a :class:`Task` or its config), ``num_envs`` side by side,
    each env's first episode counted once.

    Episode k of chunk c starts from ``reset(seed=seed + c)``: the same seed gives the same starts.
    The first ``record`` episodes are kept whole for the figures. ``starts``: (start states (episodes, 6),
    targets) to fly instead (a UAV task's ``reset(options=...)``), e.g. another run's ``start_states`` and
    ``targets``, so that two flight models meet the same starts whatever ``num_envs`` each uses. ``make_env``:
    num_envs -> the vector env to fly (default: the task's own); an env with a ``deviations`` dict of
    per-aircraft arrays reports them as ``flight_quality``. ``on_chunk(episodes done so far)`` after each chunk.
    """
    task = as_task(task)
    if starts is not None and (len(starts[0]) != episodes or len(starts[1]) != episodes):
        raise ValueError(
            f"starts must hold {episodes} start states and targets, got {len(starts[0])} and {len(starts[1])}"
        )
    chunks: list[dict[str, np.ndarray]] = []
    trajectories: list[Trajectory] = []
    done_so_far = 0
    for n, chunk_seed in episode_chunks(episodes, num_envs, seed):
        n_rec = min(max(record - len(trajectories), 0), n) if task.is_uav else 0
        given = (
            None
            if starts is None
            else (starts[0][done_so_far : done_so_far + n], starts[1][done_so_far : done_so_far + n])
        )
        out, recorded = _run_chunk(policy, task, n, chunk_seed, n_rec, given, make_env)
        chunks.append(out)
        trajectories += recorded
        done_so_far += n
        if on_chunk is not None:
            on_chunk(done_so_far)
    return _joined(chunks, trajectories, task.dt)


def _joined(chunks: list[dict[str, np.ndarray]], trajectories: list[Trajectory], dt: float) -> EpisodeResults:
    """The chunks' per-episode arrays, one after the other, as one :class:`EpisodeResults`."""

    def cat(field: str) -> Optional[np.ndarray]:
        return np.concatenate([c[field] for c in chunks]) if field in chunks[0] else None

    quality_keys = sorted(k.removeprefix("quality/") for k in chunks[0] if k.startswith("quality/"))
    return EpisodeResults(
        np.concatenate([c["returns"] for c in chunks]),
        np.concatenate([c["steps"] for c in chunks]),
        cat("success"),
        cat("final_error"),
        cat("start_states"),
        cat("targets"),
        trajectories,
        cat("command_variation"),
        cat("command_sign_flips"),
        dt,
        {k: np.concatenate([c["quality/" + k] for c in chunks]) for k in quality_keys} if quality_keys else None,
        cat("vertical_command_variation"),
        cat("vertical_command_sign_flips"),
    )


def _run_chunk(
    policy: PolicyFn,
    task: Task,
    n: int,
    seed: int,
    n_rec: int,
    starts: Optional[tuple[np.ndarray, np.ndarray]] = None,
    make_env: Optional[EnvFactory] = None,
) -> tuple[dict[str, np.ndarray], list[Trajectory]]:
    """``n`` episodes side by side from ``reset(seed=seed)`` (with ``starts`` as its options), the first
    ``n_rec`` of them recorded whole."""
    key, params = error_key(task.name), task.params
    env = task.make_vector_env(n) if make_env is None else make_env(n)
    try:
        options = None if starts is None else {"state": starts[0], "target": starts[1]}
        obs, info = env.reset(seed=seed, options=options)
        nv_max = params.nv_max if isinstance(params, Position3DParams) else None  # the 3-D tasks' N_v = a_v nv_max
        out = _chunk_outcomes(n, info, params is not None, nv_max is not None)
        commands = None if params is None else _CommandCounter(n, params.na_max, nv_max)
        recording = _Recording(info, n_rec)
        active = np.ones(n, dtype=bool)
        while active.any():
            action = policy(obs)
            if commands is not None:
                commands.count(action, active & (out["steps"] > 0), out)
            obs, reward, terminated, truncated, info = env.step(action)
            out["returns"][active] += reward[active]
            out["steps"][active] += 1
            recording.add(active, info, reward, action)
            ended = (terminated | truncated) & active
            if key is not None and ended.any():
                out["success"][ended] = info["success"][ended]
                out["final_error"][ended] = info[key][ended]
            active &= ~ended
        quality = getattr(env, "deviations", None)
        if isinstance(quality, dict):
            out.update({f"quality/{k}": np.asarray(v, dtype=np.float64) for k, v in quality.items()})
    finally:
        env.close()
    return out, recording.trajectories(out, task.dt)


def _chunk_outcomes(n: int, info: dict[str, Any], uav: bool, vertical: bool = False) -> dict[str, np.ndarray]:
    """The per-episode arrays a chunk fills, zeroed; a UAV task's also hold its starts from the reset's ``info``
    (and, with ``vertical``, the counts of a second command)."""
    out = {"returns": np.zeros(n), "steps": np.zeros(n, dtype=np.int64)}
    if uav:
        out.update(
            success=np.zeros(n, dtype=bool),
            final_error=np.zeros(n),
            start_states=np.array(info["state"], dtype=np.float64),
            targets=np.array(info["target"], dtype=np.float64),
            command_variation=np.zeros(n),
            command_sign_flips=np.zeros(n, dtype=np.int64),
        )
    if uav and vertical:
        out.update(vertical_command_variation=np.zeros(n), vertical_command_sign_flips=np.zeros(n, dtype=np.int64))
    return out


class _CommandCounter:
    """How much each episode's N_a command moves: the change and the sign flips between consecutive decisions,
    of N_a as the env applies it (a clipped to [-1, 1], times na_max; the first column of a wider action). With
    ``nv_max`` (the 3-D tasks) the second column too, N_v = a_v nv_max (a_v clipped to [-1, 1]: the command as
    the policy gives it, before the env's cut that keeps abs(theta) <= theta_max)."""

    def __init__(self, n: int, na_max: float, nv_max: Optional[float] = None) -> None:
        # (action column, gain, prefix of its counts' names) of each command counted
        self.commands = [(0, na_max, "")] + ([] if nv_max is None else [(1, nv_max, "vertical_")])
        self.previous = [np.zeros(n) for _ in self.commands]

    def count(self, action: np.ndarray, paired: np.ndarray, out: dict[str, np.ndarray]) -> None:
        """Add this decision's change from the previous one to ``out``'s counts where ``paired``."""
        a = np.asarray(action, dtype=np.float64)
        for k, (column, gain, prefix) in enumerate(self.commands):
            command, previous = gain * np.clip(a[:, column], -1.0, 1.0), self.previous[k]
            out[f"{prefix}command_variation"][paired] += np.abs(command - previous)[paired]
            out[f"{prefix}command_sign_flips"][paired] += (command * previous < 0.0)[paired]
            self.previous[k] = command


class _Recording:
    """The first ``n_rec`` episodes of a chunk kept whole: every state from the start, reward and action."""

    def __init__(self, info: dict[str, Any], n_rec: int) -> None:
        self.states = [[info["state"][i].copy()] for i in range(n_rec)]
        self.rewards: list[list[float]] = [[] for _ in range(n_rec)]
        self.actions: list[list[np.ndarray]] = [[] for _ in range(n_rec)]

    def add(self, active: np.ndarray, info: dict[str, Any], reward: np.ndarray, action: np.ndarray) -> None:
        """One decision of the recorded episodes still running."""
        for i in range(len(self.states)):
            if active[i]:
                self.states[i].append(info["state"][i].copy())
                self.rewards[i].append(float(reward[i]))
                self.actions[i].append(np.array(action[i], dtype=np.float64))

    def trajectories(self, out: dict[str, np.ndarray], dt: float) -> list[Trajectory]:
        """The recorded episodes, with their targets and outcomes from the chunk's ``out``."""
        return [
            Trajectory(
                np.array(self.states[i]),
                np.array(self.actions[i]),
                np.array(self.rewards[i]),
                out["targets"][i],
                bool(out["success"][i]),
                dt,
            )
            for i in range(len(self.states))
        ]


def episode_command_activity(results: EpisodeResults) -> Optional[dict[str, np.ndarray]]:
    """:func:`command_activity` of every episode of ``results`` (N_a; the 3-D tasks' N_v too, its names prefixed
    ``vertical_``); None where it was not recorded (task=gym)."""
    if results.command_variation is None or results.command_sign_flips is None:
        return None
    activity = command_activity(results.command_variation, results.command_sign_flips, results.steps, results.dt)
    variation, flips = results.vertical_command_variation, results.vertical_command_sign_flips
    if variation is not None and flips is not None:
        vertical = command_activity(variation, flips, results.steps, results.dt)
        activity.update({f"vertical_{name}": values for name, values in vertical.items()})
    return activity


def steps_over_optimum(steps: np.ndarray, dt: float, best: np.ndarray) -> np.ndarray:
    """Each episode's flight time steps * dt over its start's optimal time ``best`` [s]."""
    with np.errstate(divide="ignore", invalid="ignore"):
        # an optimum below one decision cycle cannot be beaten by the discrete policy: floor it at dt
        return steps * dt / np.maximum(best, dt)


def summarize(results: EpisodeResults, time_ratio: Optional[np.ndarray] = None) -> dict[str, Any]:
    """Scalar statistics of a batch of test episodes (what metrics.json holds, less the config)."""
    n = len(results.returns)
    summary: dict[str, Any] = {
        "episodes": n,
        "mean_return": float(np.mean(results.returns)),
        "std_return": float(np.std(results.returns)),
        "mean_steps": float(np.mean(results.steps)),
    }
    if results.success is not None and results.final_error is not None:
        wins = int(results.success.sum())
        lo, hi = wilson_interval(wins, n)
        won_steps = results.steps[results.success]
        err = np.abs(results.final_error)
        summary.update(
            success_rate=wins / n,
            success_ci95=[lo, hi],
            successes=wins,
            mean_steps_to_success=float(np.mean(won_steps)) if wins else None,
            median_steps_to_success=float(np.median(won_steps)) if wins else None,
            final_error_mean=float(np.mean(err)),
            final_error_median=float(np.median(err)),
            final_error_p95=float(np.percentile(err, 95)),
            final_error_max=float(np.max(err)),
        )
    activity = episode_command_activity(results)
    if activity is not None:  # means over all episodes, successful or not
        summary.update({f"{name}_mean": float(np.mean(values)) for name, values in activity.items()})
    if time_ratio is not None and results.success is not None:
        ratios = time_ratio[results.success & np.isfinite(time_ratio)]
        summary.update(
            time_ratio_mean=float(np.mean(ratios)) if ratios.size else None,
            time_ratio_median=float(np.median(ratios)) if ratios.size else None,
        )
    return summary
