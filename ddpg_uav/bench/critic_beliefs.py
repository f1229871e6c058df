"""What a run's critic believes against what its flights truly return, checkpoint by checkpoint: why a seed loiters.

``python -m ddpg_uav.bench.critic_beliefs RUN_A RUN_B ... --out DIR`` reads every ``checkpoints/step_*.pt`` of
each run directory (a position-task run trained with ``train.checkpoint_every``) and measures, on a fixed set of
the run's own validation starts (the first ``--starts`` of the 1000 that ``Trainer.validation`` flies, seed
``seed + eval.validation_seed_offset``):

a. **Belief against truth.** mu (no noise) is flown from every start with the task's time limit raised from
   ``task.max_steps`` (500) to ``--horizon`` (6000) decisions. The env truncates at 500, but the critic bootstraps
   through truncations (eq. 18 with d = 0 there): it estimates the infinite-horizon return, and
   gamma^5500 = 0.999^5500 ~ 0.004 makes the long flight's discounted return G_t = sum_k gamma^k r_{t+k} that
   return to about 0.004 * Phi (~1e-3). Along the first ``task.max_steps`` decisions of each flight (the states the
   critic was trained on) Q(s_t, mu(s_t)) is compared with G_t: mean bias, Pearson correlation, both also at the
   start states alone. A long flight can leave the arena (-1, which a 500-decision episode never meets): counted.
b. **Circling against reaching.** At each start: the critic's Q(s, a) on a grid of a in [-1, 1], its argmax,
   mu(s), Q(s, a_reach) with a_reach the pure-pursuit baseline's action (a full turn toward the target from every
   start off the nose) and Q(s, a_circle) with a_circle the full turn away from it, what a loitering policy holds.
   Their truths: the pure pursuit flown to the goal and the constant turn away flown for the whole horizon
   (behaviour against behaviour), and the one-step deviations a_reach then mu, a_circle then mu (what a perfect
   critic of mu, Q^mu, would say). The actor: its pre-activation z (mu = tanh z: ``Actor.preactivation``), the
   fraction of states with abs(mu) > 0.99 and the mean abs(z), and dQ/da at mu(s), its sign against the turn
   toward the target and the part that reaches z through the tanh, dQ/da (1 - mu^2) (eq. 21).
c. **What exploration reached.** From each run's TensorBoard events: the validation success (``eval/success_rate``,
   1000 starts), the training episodes' rolling success and return (``charts/success_rate`` once its 100-episode
   window is full, ``charts/episodic_return``), ``charts/episodes``; and, exactly, the successful training episodes
   up to each checkpoint, counted in the replay buffer of the run's final ``latest.pt`` (a success is the one
   terminal transition with a positive reward: +1 - Phi; leaving the arena pays -1 - Phi).
d. **When the runs part.** For every two runs of different experiments (:func:`family`: seed, agent and task
   config), the first common checkpoint step at which an indicator of ``INDICATORS`` (the critic ranks reaching
   above circling at 3 of 4 starts; mu turns toward the target at 3 of 4 starts; the actor is unsaturated at most
   states; dQ/da points toward the target at most states where mu turns away) holds for one and not the other.

Output: ``DIR/critic_beliefs.json`` (``--json`` elsewhere) with one row per checkpoint per run, and a figure
``DIR/critic_beliefs.png`` (``--figure``; ``--zoom K`` adds ``<figure>_first<K>.png`` of the steps up to K):
validation success, Q bias, Q(reach) - Q(circle) by critic and by truth, and the saturation fraction, over
transitions, one line per experiment (runs of one family, e.g. one seed trained twice with other checkpoint
spacings, are the same bits at common steps and share a line). The helpers below (returns to go, the shaped
return's closed form, the statistics, the buffer counts) are pure and tested in tests/test_critic_beliefs.py.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np
import torch

from ddpg_uav.agent.ddpg import DDPG
from ddpg_uav.config import Config, config_from_plain
from ddpg_uav.evaluation.episodes import episode_chunks
from ddpg_uav.reference.baselines import PurePursuit
from ddpg_uav.tasks import Task
from ddpg_uav.training.checkpoint import load_checkpoint

ActFn = Callable[[np.ndarray], np.ndarray]
GRID_POINTS = 41  # Q(s, a) on a in linspace(-1, 1, 41): steps of 0.05
SATURATED = 0.99  # abs(mu) beyond this counts as a saturated tanh (abs(z) > 2.65, slope 1 - mu^2 < 0.02)
TRAJECTORY_STRIDE = 10  # along a flight, every 10th decision enters the Q-grid statistics
TAGS = ("eval/success_rate", "charts/success_rate", "charts/episodic_return", "charts/episodes")
COMMAND = "python -m ddpg_uav.bench.critic_beliefs"


# ---- pure helpers ------------------------------------------------------------------------------------------


def returns_to_go(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """G_t = sum_k gamma^k r_{t+k} along the last axis (rewards after an episode's end must be 0)."""
    r = np.asarray(rewards, dtype=np.float64)
    out = np.empty_like(r)
    running = np.zeros(r.shape[:-1])
    for t in range(r.shape[-1] - 1, -1, -1):
        running = r[..., t] + gamma * running
        out[..., t] = running
    return out


def shaped_return(
    phi_start: np.ndarray, gamma: float, steps: np.ndarray, ending: np.ndarray, phi_last: np.ndarray
) -> np.ndarray:
    """The discounted return of a flight under potential-based shaping, r = gamma Phi(s') - Phi(s) plus eq. (14):
    the sum telescopes to -Phi(s_0) + gamma^(T-1) * ending for a flight that terminates at decision T (ending +1
    for success, -1 for leaving the arena; Phi(terminal) = 0), and to -Phi(s_0) + gamma^T Phi(s_T) for one cut
    after T decisions (ending 0). So reaching after T decisions is worth gamma^(T-1) more than never reaching."""
    steps = np.asarray(steps, dtype=np.float64)
    ending = np.asarray(ending, dtype=np.float64)
    terminal = np.power(gamma, steps - 1.0) * ending
    cut = np.power(gamma, steps) * np.asarray(phi_last, dtype=np.float64)
    return -np.asarray(phi_start, dtype=np.float64) + np.where(ending != 0.0, terminal, cut)


def toward_sign(bearing: np.ndarray) -> np.ndarray:
    """The sign of the action that turns toward the target: a > 0 is a right turn and a positive bearing
    (eq. 7, observation entry 1) is a target on the left, so -sign(bearing) (0 dead ahead)."""
    return -np.sign(np.asarray(bearing, dtype=np.float64))


def pearson(x: np.ndarray, y: np.ndarray) -> Optional[float]:
    """Pearson's correlation of two samples; None where either is constant or there are fewer than 3 points."""
    x, y = np.asarray(x, dtype=np.float64).ravel(), np.asarray(y, dtype=np.float64).ravel()
    if x.size < 3 or np.std(x) == 0.0 or np.std(y) == 0.0:
        return None
    return float(np.corrcoef(x, y)[0, 1])


def saturation(preactivation: np.ndarray, threshold: float = SATURATED) -> tuple[float, float]:
    """(fraction of entries with abs(tanh z) > threshold, mean abs(z)) of an actor's pre-activations z."""
    z = np.asarray(preactivation, dtype=np.float64)
    return float(np.mean(np.abs(np.tanh(z)) > threshold)), float(np.mean(np.abs(z)))


def grid_argmax(q: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The action of ``grid`` (G,) at which each row of ``q`` (N, G) is largest (the first, on ties)."""
    return np.asarray(grid)[np.argmax(np.asarray(q), axis=1)]


def agreement(values: np.ndarray, wanted_sign: np.ndarray) -> Optional[float]:
    """The fraction of ``values`` whose sign is ``wanted_sign`` among the entries where that sign is not 0."""
    values, wanted_sign = np.asarray(values, dtype=np.float64), np.asarray(wanted_sign, dtype=np.float64)
    keep = wanted_sign != 0.0
    if not keep.any():
        return None
    return float(np.mean(np.sign(values[keep]) == wanted_sign[keep]))


def successes_by_step(
    rewards: np.ndarray, terminated: np.ndarray, num_envs: int, mirrored: bool, steps: Sequence[int]
) -> list[int]:
    """Successful training episodes up to each of ``steps`` transitions, from a replay buffer's rows in the order
    they were stored: each vector step adds ``num_envs`` rows (then as many mirror images when ``mirrored``), and
    a success is a terminal row with a positive reward (+1 - Phi; leaving the arena pays -1 - Phi < 0)."""
    per_step = num_envs * (2 if mirrored else 1)
    row = np.arange(len(rewards))
    own = (row % per_step) < num_envs
    won = own & (np.asarray(terminated) > 0.5) & (np.asarray(rewards) > 0.0)
    at = (row[won] // per_step + 1) * num_envs  # the transition count once that vector step is done
    return [int(np.sum(at <= s)) for s in steps]


def actions_by_interval(
    actions: np.ndarray, bearings: np.ndarray, num_envs: int, mirrored: bool, steps: Sequence[int]
) -> list[dict[str, Optional[float]]]:
    """The executed training actions between consecutive ``steps`` (the first interval from 0), from a replay
    buffer's rows in the order stored (own rows only, as :func:`successes_by_step`): the fraction at full turn
    (abs(a) > SATURATED) and the fraction that turn toward the target (bearing = observation entry 1)."""
    per_step = num_envs * (2 if mirrored else 1)
    row = np.arange(len(actions))
    own = (row % per_step) < num_envs
    at = (row // per_step + 1) * num_envs
    a, side = np.asarray(actions, dtype=np.float64), toward_sign(bearings)
    out: list[dict[str, Optional[float]]] = []
    for lo, hi in zip([0, *steps[:-1]], steps):
        keep = own & (at > lo) & (at <= hi)
        out.append(
            {
                "train_action_full_turn_fraction": mean_or_none(np.abs(a[keep]) > SATURATED),
                "train_action_toward_fraction": agreement(a[keep], side[keep]),
            }
        )
    return out


def first_parting(steps: Sequence[int], a: Sequence[Optional[bool]], b: Sequence[Optional[bool]]) -> Optional[int]:
    """The first of the common ``steps`` at which two runs' indicator differs (None where either is unknown)."""
    for step, x, y in zip(steps, a, b):
        if x is not None and y is not None and x != y:
            return int(step)
    return None


def mean_or_none(values: np.ndarray) -> Optional[float]:
    values = np.asarray(values, dtype=np.float64)
    return float(np.mean(values)) if values.size else None


# ---- loading -----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Loaded:
    step: int
    cfg: Config
    task: Task
    agent: DDPG


def load_agent(path: Path) -> Loaded:
    """A checkpoint's config, task and agent (actor, critic and their targets)."""
    data = load_checkpoint(path)
    cfg = config_from_plain(data["config"])
    task = Task.from_config(cfg.task)
    if task.name != "position":
        raise SystemExit(f"{path}: task {task.name}; this measurement is written for the position task")
    state = data["agent"]
    agent = DDPG(int(state["obs_dim"]), int(state["action_dim"]), cfg.agent, "cpu", seed=0, mirror=task.mirror)
    agent.load_state_dict(state)
    agent.actor.eval()
    agent.critic.eval()
    return Loaded(int(data["progress"]["step"]), cfg, task, agent)


def long_task(task: Task, horizon: int) -> Task:
    """The same task with its time limit raised to ``horizon`` decisions."""
    return Task.from_config(dataclasses.replace(task.config, max_steps=int(horizon)))


def validation_starts(cfg: Config, task: Task, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(start obs, states, targets) of the first ``count`` validation starts (Trainer.validation's first chunk)."""
    n, seed = episode_chunks(cfg.train.eval_episodes, cfg.eval.num_envs, cfg.seed + cfg.eval.validation_seed_offset)[0]
    env = task.make_vector_env(n)
    try:
        obs, info = env.reset(seed=seed)
    finally:
        env.close()
    k = min(count, n)
    return np.asarray(obs[:k]), np.asarray(info["state"][:k]), np.asarray(info["target"][:k])


# ---- flying ------------------------------------------------------------------------------------------------


@dataclass
class Flight:
    rewards: np.ndarray  # (N, horizon), 0 after the end
    steps: np.ndarray  # decisions flown
    success: np.ndarray
    left: np.ndarray  # left the arena
    obs: np.ndarray  # (N, record, obs_dim): the first ``record`` observations (stale after the end)


def fly(
    task: Task, states: np.ndarray, targets: np.ndarray, act: ActFn, record: int, first: Optional[np.ndarray] = None
) -> Flight:
    """Fly ``act`` (normalised obs -> actions in [-1, 1]) from the given starts until each episode ends (the task's
    max_steps is the horizon); ``first`` (N, 1): the first decision's actions instead of act's."""
    n, horizon = len(states), int(task.config.max_steps)
    env = task.make_vector_env(n)
    rewards = np.zeros((n, horizon))
    steps = np.zeros(n, dtype=np.int64)
    success, left = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    try:
        obs, _ = env.reset(options={"state": states, "target": targets})
        seen = np.zeros((n, record, obs.shape[1]), dtype=np.float32)
        active = np.ones(n, dtype=bool)
        for t in range(horizon):
            if t < record:
                seen[active, t] = obs[active]
            action = act(obs) if t > 0 or first is None else first
            obs, reward, terminated, truncated, info = env.step(np.asarray(action, dtype=np.float32))
            rewards[active, t] = reward[active]
            steps[active] += 1
            ended = (terminated | truncated) & active
            success |= ended & info["success"]
            left |= ended & terminated & ~info["success"]
            active &= ~ended
            if not active.any():
                break
    finally:
        env.close()
    return Flight(rewards, steps, success, left, seen)


def actor_fn(agent: DDPG) -> ActFn:
    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return agent.actor(torch.as_tensor(obs, dtype=torch.float32)).numpy()

    return act


def constant_fn(value: float) -> ActFn:
    return lambda obs: np.full((len(obs), 1), value, dtype=np.float32)


# ---- the critic's side -------------------------------------------------------------------------------------


def q_values(agent: DDPG, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        o = torch.as_tensor(obs, dtype=torch.float32)
        a = torch.as_tensor(np.asarray(actions, dtype=np.float32).reshape(len(obs), -1))
        return agent.critic(o, a).numpy().astype(np.float64)


def q_grid(agent: DDPG, obs: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Q(s, a) of every obs (N, d) at every action of ``grid`` (G,): (N, G)."""
    n, g = len(obs), len(grid)
    tiled = np.repeat(obs, g, axis=0)
    return q_values(agent, tiled, np.tile(grid, n)).reshape(n, g)


def actor_probe(agent: DDPG, obs: np.ndarray) -> dict[str, np.ndarray]:
    """mu(s), its pre-activation z, Q(s, mu(s)) and dQ/da at mu(s) of every obs."""
    o = torch.as_tensor(obs, dtype=torch.float32)
    with torch.no_grad():
        z = agent.actor.preactivation(o)
    a = torch.tanh(z).clone().requires_grad_(True)
    q = agent.critic(o, a)
    (grad,) = torch.autograd.grad(q.sum(), a)
    return {
        "z": z[:, 0].numpy().astype(np.float64),
        "mu": a.detach()[:, 0].numpy().astype(np.float64),
        "q": q.detach().numpy().astype(np.float64),
        "dq_da": grad[:, 0].numpy().astype(np.float64),
    }


# ---- one checkpoint ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunContext:
    """What every checkpoint of one run is measured on: the starts and the truths that depend on no network."""

    obs0: np.ndarray
    states: np.ndarray
    targets: np.ndarray
    long: Task
    gamma: float
    train_steps: int  # task.max_steps: the horizon the critic was trained on
    g_reach: np.ndarray  # pure pursuit flown from each start, its discounted return
    reach_success: np.ndarray
    g_circle: np.ndarray  # the full turn away flown for the whole horizon
    circle_success: np.ndarray
    a_reach: np.ndarray  # (N,) pure pursuit's first action
    a_circle: np.ndarray  # (N,) the full turn away from the target


def run_context(loaded: Loaded, starts: int, horizon: int) -> RunContext:
    cfg, task = loaded.cfg, loaded.task
    obs0, states, targets = validation_starts(cfg, task, starts)
    long = long_task(task, horizon)
    gamma = float(cfg.agent.gamma)
    pursuit = PurePursuit(task.params, "position")
    a_reach = pursuit(obs0)[:, 0].astype(np.float64)
    side = toward_sign(obs0[:, 1])
    a_circle = np.where(side == 0.0, 1.0, -side)  # dead ahead: either turn is away
    reach = fly(long, states, targets, lambda o: pursuit(o), 1)
    circle = fly(long, states, targets, lambda o: np.asarray(a_circle[:, None], dtype=np.float32), 1)
    return RunContext(
        obs0,
        states,
        targets,
        long,
        gamma,
        int(task.config.max_steps),
        returns_to_go(reach.rewards, gamma)[:, 0],
        reach.success,
        returns_to_go(circle.rewards, gamma)[:, 0],
        circle.success,
        a_reach,
        a_circle,
    )


def _belief_along(agent: DDPG, flight: Flight, g: np.ndarray, train_steps: int) -> dict[str, Any]:
    """Q(s_t, mu(s_t)) against G_t over the first ``train_steps`` decisions of every flight, and the actor and
    the Q grid along them (every TRAJECTORY_STRIDE-th decision)."""
    horizon = min(train_steps, flight.obs.shape[1])
    t = np.arange(horizon)
    inside = t[None, :] < np.minimum(flight.steps, horizon)[:, None]  # (N, horizon)
    obs = flight.obs[:, :horizon][inside]
    truth = g[:, :horizon][inside]
    probe = actor_probe(agent, obs)
    sub = (t[None, :] % TRAJECTORY_STRIDE == 0) & inside
    sub_obs = flight.obs[:, :horizon][sub]
    grid = np.linspace(-1.0, 1.0, GRID_POINTS)
    best = grid_argmax(q_grid(agent, sub_obs, grid), grid)
    sat, mean_z = saturation(probe["z"])
    side = toward_sign(obs[:, 1])
    away = np.sign(probe["mu"]) == -side  # the states where mu turns away from the target
    dq_dz = np.abs(probe["dq_da"] * (1.0 - probe["mu"] ** 2))
    return {
        "q_bias_mean": float(np.mean(probe["q"] - truth)),
        "q_abs_error_mean": float(np.mean(np.abs(probe["q"] - truth))),
        "q_truth_corr": pearson(probe["q"], truth),
        "q_mean": float(np.mean(probe["q"])),
        "g_mean": float(np.mean(truth)),
        "states": int(obs.shape[0]),
        "saturated_fraction": sat,
        "mean_abs_z": mean_z,
        "mean_z": float(np.mean(probe["z"])),
        "std_z": float(np.std(probe["z"])),  # how much mu depends on the state at all
        "dq_da_toward_fraction": agreement(probe["dq_da"], side),
        "mu_away_fraction": float(np.mean(away)),
        "dq_da_toward_where_mu_away_fraction": agreement(probe["dq_da"][away], side[away]),
        "mean_abs_dq_da": float(np.mean(np.abs(probe["dq_da"]))),
        "mean_abs_dq_dz": float(np.mean(dq_dz)),
        "median_abs_dq_dz": float(np.median(dq_dz)),
        "mu_toward_fraction": agreement(probe["mu"], side),
        "argmax_toward_fraction": agreement(best, toward_sign(sub_obs[:, 1])),
        "argmax_minus_mu_abs_mean": float(np.mean(np.abs(best - actor_fn(agent)(sub_obs)[:, 0]))),
    }


def _at_starts(agent: DDPG, ctx: RunContext, g_mu: np.ndarray, g_dev: tuple[np.ndarray, np.ndarray]) -> dict[str, Any]:
    """The critic's ranking of reaching against circling at the start states, next to the truths."""
    obs0 = ctx.obs0
    probe = actor_probe(agent, obs0)
    grid = np.linspace(-1.0, 1.0, GRID_POINTS)
    best = grid_argmax(q_grid(agent, obs0, grid), grid)
    q_reach, q_circle = q_values(agent, obs0, ctx.a_reach), q_values(agent, obs0, ctx.a_circle)
    side = toward_sign(obs0[:, 1])
    sat, mean_z = saturation(probe["z"])
    return {
        "start_q_mu_mean": float(np.mean(probe["q"])),
        "start_g_mu_mean": float(np.mean(g_mu)),
        "start_q_bias_mean": float(np.mean(probe["q"] - g_mu)),
        "start_q_truth_corr": pearson(probe["q"], g_mu),
        "q_reach_minus_circle_mean": float(np.mean(q_reach - q_circle)),
        "critic_prefers_reach_fraction": float(np.mean(q_reach > q_circle)),
        "true_reach_minus_circle_mean": float(np.mean(ctx.g_reach - ctx.g_circle)),
        "true_qmu_reach_minus_circle_mean": float(np.mean(g_dev[0] - g_dev[1])),
        "true_qmu_prefers_reach_fraction": float(np.mean(g_dev[0] > g_dev[1])),
        "q_reach_mean": float(np.mean(q_reach)),
        "q_circle_mean": float(np.mean(q_circle)),
        "g_reach_mean": float(np.mean(ctx.g_reach)),
        "g_circle_mean": float(np.mean(ctx.g_circle)),
        "start_argmax_toward_fraction": agreement(best, side),
        "start_argmax_abs_mean": float(np.mean(np.abs(best))),
        "start_mu_toward_fraction": agreement(probe["mu"], side),
        "start_saturated_fraction": sat,
        "start_mean_abs_z": mean_z,
        "start_dq_da_toward_fraction": agreement(probe["dq_da"], side),
        "start_mean_abs_dq_dz": float(np.mean(np.abs(probe["dq_da"] * (1.0 - probe["mu"] ** 2)))),
    }


def measure_checkpoint(loaded: Loaded, ctx: RunContext) -> dict[str, Any]:
    """Every measurement of one checkpoint on its run's starts (module docstring, a and b)."""
    agent, n = loaded.agent, len(ctx.states)
    act = actor_fn(agent)
    states3 = np.concatenate([ctx.states] * 3)
    targets3 = np.concatenate([ctx.targets] * 3)
    first = np.concatenate([act(ctx.obs0), ctx.a_reach[:, None], ctx.a_circle[:, None]]).astype(np.float32)
    flights = fly(ctx.long, states3, targets3, act, ctx.train_steps, first)
    g = returns_to_go(flights.rewards, ctx.gamma)
    mu = slice(0, n)
    mu_flight = Flight(flights.rewards[mu], flights.steps[mu], flights.success[mu], flights.left[mu], flights.obs[mu])
    row: dict[str, Any] = {
        "step": loaded.step,
        "success_within_limit": float(np.mean(mu_flight.success & (mu_flight.steps <= ctx.train_steps))),
        "success_within_horizon": float(np.mean(mu_flight.success)),
        "left_arena_within_horizon": float(np.mean(mu_flight.left)),
    }
    row.update(_belief_along(agent, mu_flight, g[mu], ctx.train_steps))
    row.update(_at_starts(agent, ctx, g[mu, 0], (g[n : 2 * n, 0], g[2 * n :, 0])))
    return row


# ---- TensorBoard and the replay buffer ---------------------------------------------------------------------


def read_scalars(run_dir: Path, tags: Sequence[str] = TAGS) -> dict[str, list[tuple[int, float]]]:
    """(step, value) of each of ``tags`` in the run's TensorBoard events (absent tags: empty lists)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run_dir), size_guidance={"scalars": 0})
    acc.Reload()
    present = set(acc.Tags().get("scalars", []))
    return {tag: [(int(e.step), float(e.value)) for e in acc.Scalars(tag)] if tag in present else [] for tag in tags}


def value_at(series: Sequence[tuple[int, float]], step: int) -> Optional[float]:
    """The last value logged at or before ``step``; None before the first."""
    before = [v for s, v in series if s <= step]
    return before[-1] if before else None


def buffer_statistics(run_dir: Path, cfg: Config, steps: Sequence[int]) -> Optional[list[dict[str, Any]]]:
    """Per checkpoint step: the successful training episodes up to it (:func:`successes_by_step`) and the executed
    actions since the previous one (:func:`actions_by_interval`), from the replay buffer of the run's latest.pt;
    None where it cannot tell (no buffer saved, n-step rows, a ring that wrapped, a restart that emptied it)."""
    path = run_dir / "checkpoints" / "latest.pt"
    if not path.is_file():
        return None
    data = load_checkpoint(path)
    buffer = (data.get("resume") or {}).get("buffer")
    if buffer is None or buffer.get("n_step") or int(data["progress"].get("attempt", 0)) > 0:
        return None
    if int(buffer["size"]) >= int(buffer["capacity"]):
        return None
    storage = buffer["storage"].numpy()
    o, a = int(buffer["obs_dim"]), int(buffer["action_dim"])
    n, mirrored = cfg.train.num_envs, cfg.train.mirror_transitions
    wins = successes_by_step(storage[:, o + a], storage[:, o + a + 1], n, mirrored, steps)
    acts = actions_by_interval(storage[:, o], storage[:, 1], n, mirrored, steps)
    return [{"train_successes": w, **x} for w, x in zip(wins, acts)]


# ---- runs --------------------------------------------------------------------------------------------------


def checkpoints_of(run_dir: Path) -> list[Path]:
    return sorted((run_dir / "checkpoints").glob("step_*.pt"))


def measure_run(run_dir: Path, starts: int, horizon: int) -> dict[str, Any]:
    """Every step_*.pt of one run, the TensorBoard curves and the training successes at each checkpoint."""
    paths = checkpoints_of(run_dir)
    if not paths:
        raise SystemExit(f"{run_dir}: no checkpoints/step_*.pt (train with train.checkpoint_every)")
    first = load_agent(paths[0])
    ctx = run_context(first, starts, horizon)
    rows = []
    for path in paths:
        loaded = load_agent(path)
        rows.append(measure_checkpoint(loaded, ctx))
        print(f"{run_dir.name} step {loaded.step}: {_row_line(rows[-1])}", flush=True)
    scalars = read_scalars(run_dir)
    steps = [r["step"] for r in rows]
    from_buffer = buffer_statistics(run_dir, first.cfg, steps)
    for i, row in enumerate(rows):
        row["validation_success"] = value_at(scalars["eval/success_rate"], row["step"])
        row["train_episodes"] = value_at(scalars["charts/episodes"], row["step"])
        row["train_rolling_success"] = value_at(scalars["charts/success_rate"], row["step"])
        row["train_episodic_return"] = value_at(scalars["charts/episodic_return"], row["step"])
        row.update(from_buffer[i] if from_buffer is not None else {"train_successes": None})
    return {
        "run": str(run_dir),
        "seed": first.cfg.seed,
        "agent_config": _plain_group(paths[0], "agent"),
        "task_config": _plain_group(paths[0], "task"),
        "gamma": ctx.gamma,
        "starts": len(ctx.states),
        "horizon": horizon,
        "train_max_steps": ctx.train_steps,
        "pure_pursuit_success": float(np.mean(ctx.reach_success)),
        "circle_success": float(np.mean(ctx.circle_success)),
        "checkpoints": rows,
        "tensorboard": scalars,
    }


def _plain_group(path: Path, group: str) -> dict[str, Any]:
    """A config group of a checkpoint as the plain data it stores (enums as their values)."""
    return json.loads(json.dumps(load_checkpoint(path)["config"][group], default=str))


def family(run: dict[str, Any]) -> str:
    """What makes two runs the same experiment: seed, agent and task config (the budget and checkpoint spacing
    aside: runs of one family are the same bits at their common checkpoints)."""
    return json.dumps([run["seed"], run["agent_config"], run["task_config"]], sort_keys=True)


def label(run: dict[str, Any], reference: dict[str, Any]) -> str:
    """``seed N``, plus the agent and task settings in which the run differs from ``reference``."""
    changed = [
        f"{group}.{key}={value}"
        for group in ("agent", "task")
        for key, value in run[f"{group}_config"].items()
        if reference[f"{group}_config"].get(key) != value
    ]
    return " ".join([f"seed {run['seed']}", *changed])


def _row_line(row: dict[str, Any]) -> str:
    def f(key: str) -> str:
        value = row.get(key)
        return "-" if value is None else f"{value:.3f}"

    return (
        f"success {f('success_within_limit')}, Q bias {f('q_bias_mean')} (corr {f('q_truth_corr')}), "
        f"Q(reach)-Q(circle) {f('q_reach_minus_circle_mean')} vs true {f('true_reach_minus_circle_mean')}, "
        f"saturated {f('saturated_fraction')}, mean |z| {f('mean_abs_z')}"
    )


def _above(key: str, level: float) -> Callable[[dict[str, Any]], Optional[bool]]:
    return lambda row: None if row.get(key) is None else bool(row[key] > level)


# What "qualitatively different" means for :func:`parting`: each a yes/no of one checkpoint's row.
INDICATORS: dict[str, Callable[[dict[str, Any]], Optional[bool]]] = {
    "critic_prefers_reach_at_3_of_4_starts": _above("critic_prefers_reach_fraction", 0.75),
    "mu_turns_toward_at_3_of_4_starts": _above("start_mu_toward_fraction", 0.75),
    "actor_unsaturated_at_most_states": lambda row: bool(row["saturated_fraction"] < 0.5),
    "dq_da_toward_where_mu_turns_away_at_most_states": _above("dq_da_toward_where_mu_away_fraction", 0.5),
}


def parting(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Optional[int]]:
    """For each indicator, the first common checkpoint step at which runs ``a`` and ``b`` differ."""
    rows_a = {r["step"]: r for r in a["checkpoints"]}
    rows_b = {r["step"]: r for r in b["checkpoints"]}
    steps = sorted(set(rows_a) & set(rows_b))
    return {
        name: first_parting(steps, [rule(rows_a[s]) for s in steps], [rule(rows_b[s]) for s in steps])
        for name, rule in INDICATORS.items()
    }


# ---- figure ------------------------------------------------------------------------------------------------


PANELS: tuple[tuple[str, tuple[str, ...], Optional[tuple[float, float]]], ...] = (
    ("validation success (train.eval_episodes starts)", ("validation_success",), (-0.05, 1.05)),
    ("critic bias: mean Q(s_t, mu(s_t)) - G_t along mu's flights", ("q_bias_mean",), None),
    (
        "Q(s0, a_reach) - Q(s0, a_circle): critic (solid); truth: behaviours (dashed), Q^mu (dotted)",
        ("q_reach_minus_circle_mean", "true_reach_minus_circle_mean", "true_qmu_reach_minus_circle_mean"),
        None,
    ),
    (
        "actor: fraction abs(mu) > 0.99 (solid); mean abs(z), right axis (dotted)",
        ("saturated_fraction",),
        (-0.05, 1.05),
    ),
)
STYLES = (("-", ""), ("--", " truth"), (":", " Q^mu truth"))


def _series(run: dict[str, Any], key: str) -> tuple[list[float], list[float]]:
    rows = run["checkpoints"]
    return [r["step"] / 1000 for r in rows], [math.nan if r.get(key) is None else float(r[key]) for r in rows]


def zoomed(run: dict[str, Any], last_step: int) -> dict[str, Any]:
    """The run with only its checkpoints up to ``last_step``."""
    return {**run, "checkpoints": [r for r in run["checkpoints"] if r["step"] <= last_step]}


def merged_families(runs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One run per :func:`family`, holding the checkpoints of all its runs by step (a step two of them measured is
    the same bits in both: the first run's row is kept)."""
    merged: dict[str, dict[str, Any]] = {}
    for run in runs:
        key = family(run)
        if key not in merged:
            merged[key] = {**run, "checkpoints": list(run["checkpoints"])}
            continue
        have = {r["step"] for r in merged[key]["checkpoints"]}
        rows = merged[key]["checkpoints"] + [r for r in run["checkpoints"] if r["step"] not in have]
        merged[key]["checkpoints"] = sorted(rows, key=lambda r: r["step"])
    return list(merged.values())


def draw(runs: Sequence[dict[str, Any]], out: Path) -> None:
    """The four panels of the module docstring, one line per :func:`family` (:func:`merged_families`)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 6.8), sharex=True)
    runs = merged_families(runs)
    colors = [plt.get_cmap("tab10")(i % 10) for i in range(len(runs))]
    for ax, (title, keys, ylim) in zip(axes.flat, PANELS):
        for i, run in enumerate(runs):
            for key, (style, suffix) in zip(keys, STYLES):
                ax.plot(*_series(run, key), style, marker=".", color=colors[i], label=f"{label(run, runs[0])}{suffix}")
        ax.set_title(title, fontsize=8.5)
        ax.grid(alpha=0.3)
        if ylim is not None:
            ax.set_ylim(*ylim)
    axes[0, 0].legend(fontsize=7, loc="center right")
    twin = axes[1, 1].twinx()
    for i, run in enumerate(runs):
        twin.plot(*_series(run, "mean_abs_z"), ":", marker="x", ms=4, color=colors[i])
    twin.set_ylabel("mean abs(z)", fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("transitions [thousands]")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


# ---- command line ------------------------------------------------------------------------------------------


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog=COMMAND, description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run directories with checkpoints/step_*.pt")
    parser.add_argument("--out", type=Path, required=True, help="directory for critic_beliefs.json and .png")
    parser.add_argument("--json", type=Path, default=None, help="write the numbers here instead")
    parser.add_argument("--figure", type=Path, default=None, help="write the figure here instead")
    parser.add_argument("--starts", type=int, default=200, help="validation starts measured (default 200)")
    parser.add_argument("--horizon", type=int, default=6000, help="decisions of the long flights (default 6000)")
    parser.add_argument(
        "--zoom",
        type=int,
        default=None,
        help="also draw the checkpoints up to this step, as <figure>_first<K>.png (5000: _first5k)",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    runs = [measure_run(run, args.starts, args.horizon) for run in args.runs]
    result: dict[str, Any] = {
        "command": " ".join([COMMAND, *(sys.argv[1:] if argv is None else argv)]),
        "runs": runs,
        "parting": {
            f"{a['run']} vs {b['run']}": parting(a, b)
            for i, a in enumerate(runs)
            for b in runs[i + 1 :]
            if family(a) != family(b)
        },
    }
    json_path = args.json or args.out / "critic_beliefs.json"
    figure_path = args.figure or args.out / "critic_beliefs.png"
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(result, indent=1) + "\n")
    draw(runs, figure_path)
    print(f"wrote {json_path} and {figure_path}")
    if args.zoom is not None:
        k = f"{args.zoom // 1000}k" if args.zoom % 1000 == 0 else str(args.zoom)
        zoom_path = figure_path.with_name(f"{figure_path.stem}_first{k}{figure_path.suffix}")
        draw([zoomed(run, args.zoom) for run in runs], zoom_path)
        print(f"wrote {zoom_path}")
    print(json.dumps(result["parting"], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
