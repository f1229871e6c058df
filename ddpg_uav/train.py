"""Train DDPG: ``python -m ddpg_uav.train task=position [agent.*=...] [train.*=...] [seed=N]``.

:func:`train` is the paper's Table 1, top to bottom in one function; :func:`main` is the Hydra entry point
that composes ``conf/``, checks every value, and gives :func:`train` its run directory
``outputs/<task>/<time>/`` (config in ``.hydra/``, TensorBoard events, ``checkpoints/``, ``eval/``).
"""

from __future__ import annotations

import sys
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from ddpg_uav import plotting
from ddpg_uav.agent.buffer import ReplayBuffer
from ddpg_uav.agent.ddpg import DDPG, NoiseKind, resolve_device
from ddpg_uav.agent.noise import GaussianNoise, OrnsteinUhlenbeckNoise
from ddpg_uav.agent.scaling import scale_action
from ddpg_uav.checkpoint import save_checkpoint
from ddpg_uav.config import Config, ConfigError, register_configs, to_plain, validate
from ddpg_uav.evaluate import write_report
from ddpg_uav.evaluation import run_episodes, summarize
from ddpg_uav.policy import ObservationScaler, Policy, policy_payload
from ddpg_uav.tasks import make_vector_env, task_name, task_params

TRAIN_SEED_STREAMS = 4  # env, noise, warm-up actions, evaluation: independent children of `seed`


@dataclass
class TrainSummary:
    run_dir: Path
    steps: int
    episodes: int
    wall_time_s: float
    rolling_success_rate: Optional[float]
    best_eval_score: Optional[float]
    final_metrics: dict[str, Any]


def true_next_observations(next_obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
    """s' of every transition under same-step autoreset: the returned obs, except where an episode ended,
    where the env's reset obs is replaced by the real final one (``info["final_obs"]``)."""
    ended = info.get("_final_obs")
    if ended is None or not np.any(ended):
        return next_obs
    real = np.array(next_obs, copy=True)
    real[ended] = np.stack(list(info["final_obs"][ended]))
    return real


def _make_noise(cfg: Config, num_envs: int, action_dim: int, dt: float, rng: np.random.Generator):
    agent = cfg.agent
    if agent.noise == NoiseKind.OU:
        noise_dt = agent.noise_dt if agent.noise_dt is not None else dt
        return OrnsteinUhlenbeckNoise(num_envs, action_dim, agent.noise_theta, agent.noise_sigma, agent.noise_mu,
                                      noise_dt, rng)
    return GaussianNoise(num_envs, action_dim, agent.noise_sigma, rng)


def _hparams_text(plain: dict[str, Any]) -> str:
    rows = []
    for group, values in plain.items():
        items = values.items() if isinstance(values, dict) else [("", values)]
        rows += [f"|{group}{'.' + k if k else ''}|{v}|" for k, v in items]
    return "|key|value|\n|-|-|\n" + "\n".join(rows)


class _Progress:
    """A tqdm bar on a terminal; plain periodic lines otherwise (CI logs)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.tty = enabled and sys.stdout.isatty()
        self.bar = tqdm(total=total, unit="step", dynamic_ncols=True, disable=not self.tty)
        self.enabled = enabled

    def update(self, n: int) -> None:
        self.bar.update(n)

    def report(self, step: int, total: int, fields: dict[str, str]) -> None:
        if self.tty:
            self.bar.set_postfix(fields, refresh=False)
        elif self.enabled:
            print(f"step {step}/{total} | " + " | ".join(f"{k} {v}" for k, v in fields.items()), flush=True)

    def close(self) -> None:
        self.bar.close()


def train(cfg: Config, run_dir: Path) -> TrainSummary:
    """DDPG training, Table 1 of the paper line by line (comments ``T1.n`` name the table's lines).

    T1.1  Initialize the experience replay buffer D                     -> ``buffer``
    T1.2  Initialize mu, mu', Q, Q'                                    -> ``agent`` (targets start as copies)
    T1.3  For episode = 1 to M                                         -> ``train.max_episodes`` (and/or
                                                                          ``train.total_steps``); N envs run
                                                                          their episodes side by side
    T1.4    Initialize the OU process N(t), get the initial state s_0  -> ``noise.reset(mask)`` per env whose
                                                                          episode starts; same-step autoreset
    T1.5    For t = 1 to T                                             -> the env truncates at T decisions
    T1.6      a_t = mu(s_t) + N(t)                                     -> eq. (24), clipped to the action box
    T1.7-8    Execute a_t, get r_t and s_{t+1}                         -> ``envs.step``
    T1.9      Save (s_t, a_t, r_t, s_{t+1}) into D                     -> plus ``terminated`` for eq. (18)
    T1.10     Randomly sample a batch from D                           -> ``buffer.sample``
    T1.11     Update theta^Q by eq. (18), theta^mu by eq. (21)         -> ``agent.update``
    T1.12     Update theta^Q', theta^mu' by eq. (23)                   -> inside ``agent.update``

    With ``num_envs=1``, ``learning_starts=0`` and ``updates_per_step=None`` this is Table 1 as printed:
    one transition, then one sampled update. With N envs, each vector step stores N transitions and, by
    default, makes N updates, keeping one update per stored transition.
    """
    started = time.perf_counter()
    tc = cfg.train
    if tc.torch_threads is not None:
        torch.set_num_threads(tc.torch_threads)
    device = resolve_device(cfg.device)
    env_seed, noise_seed, warmup_seed, agent_seed = np.random.SeedSequence(cfg.seed).generate_state(
        TRAIN_SEED_STREAMS
    ).tolist()
    torch.manual_seed(agent_seed)  # network initialisation; sampling uses the buffer's own generator

    envs = make_vector_env(cfg.task, tc.num_envs)
    n_envs = tc.num_envs
    obs_space, act_space = envs.single_observation_space, envs.single_action_space
    obs_dim, action_dim = int(np.prod(obs_space.shape)), int(np.prod(act_space.shape))
    params = task_params(cfg.task)
    dt = float(params.dt) if params is not None else 1.0
    scale_obs = ObservationScaler.for_space(obs_space, already_normalized=params is not None)
    act_low, act_high = np.asarray(act_space.low, np.float32), np.asarray(act_space.high, np.float32)

    buffer = ReplayBuffer(cfg.agent.buffer_size, obs_dim, action_dim, device, seed=agent_seed)  # T1.1
    agent = DDPG(obs_dim, action_dim, cfg.agent, device, seed=agent_seed)  # T1.2
    noise = _make_noise(cfg, n_envs, action_dim, dt, np.random.default_rng(noise_seed))
    warmup_rng = np.random.default_rng(warmup_seed)
    updates_per_step = tc.updates_per_step if tc.updates_per_step is not None else n_envs

    plain_cfg = to_plain(cfg)
    writer = SummaryWriter(log_dir=str(run_dir))
    writer.add_text("hyperparameters", _hparams_text(plain_cfg))
    ckpt_dir = run_dir / "checkpoints"
    task_plain = plain_cfg["task"]

    def checkpoint(name: str, step: int, episodes: int, best: Optional[float]) -> Path:
        payload = {
            "policy": policy_payload(agent.actor, plain_cfg["agent"], scale_obs, act_space, task_plain),
            "agent": agent.state_dict(),
            "config": plain_cfg,
            "progress": {"step": step, "episode": episodes, "best_eval_score": best},
        }
        return save_checkpoint(payload, ckpt_dir / name)

    def current_policy() -> Policy:
        return Policy(agent.actor, scale_obs, act_low, act_high)

    def evaluate_now(episodes: int, record: int):
        results = run_episodes(current_policy(), cfg.task, episodes, cfg.seed + cfg.eval.seed_offset,
                               cfg.eval.num_envs, record)
        return results, summarize(results)

    obs, _ = envs.reset(seed=env_seed)  # T1.4: s_0 of every env
    noise.reset()
    episode_return = np.zeros(n_envs)
    episode_length = np.zeros(n_envs, dtype=np.int64)
    recent_success: deque[bool] = deque(maxlen=tc.success_window)
    recent_returns: list[float] = []
    recent_lengths: list[int] = []
    metrics = None
    exploration = np.zeros((n_envs, action_dim))
    step = episodes = 0
    next_log, next_eval, next_ckpt = tc.log_every, tc.eval_every, tc.checkpoint_every
    best_score: Optional[float] = None
    last_log_time, last_log_step = time.perf_counter(), 0
    progress = _Progress(tc.total_steps, tc.progress)
    max_episodes = tc.max_episodes if tc.max_episodes is not None else np.inf

    try:
        while step < tc.total_steps and episodes < max_episodes:
            obs_n = scale_obs(obs)
            if step < tc.learning_starts:
                action = warmup_rng.uniform(-1.0, 1.0, size=(n_envs, action_dim)).astype(np.float32)
            else:  # T1.6, eq. (24)
                exploration = noise.sample()
                action = np.clip(agent.act(obs_n) + exploration, -1.0, 1.0).astype(np.float32)
            next_obs, reward, terminated, truncated, info = envs.step(scale_action(action, act_low, act_high))
            buffer.add(obs_n, action, reward, scale_obs(true_next_observations(next_obs, info)), terminated)  # T1.9
            obs = next_obs
            step += n_envs
            episode_return += reward
            episode_length += 1
            ended = terminated | truncated
            if ended.any():
                noise.reset(ended)  # T1.4 for the envs whose next episode starts now
                recent_returns += episode_return[ended].tolist()
                recent_lengths += episode_length[ended].tolist()
                if "success" in info:
                    recent_success.extend(np.asarray(info["success"])[ended].tolist())
                episodes += int(ended.sum())
                episode_return[ended] = 0.0
                episode_length[ended] = 0
            if step >= tc.learning_starts:
                for _ in range(updates_per_step):  # T1.10-T1.12
                    metrics = agent.update(buffer.sample(cfg.agent.batch_size))
            progress.update(n_envs)

            if step >= next_log:  # the only host syncs of the loop happen here, every log_every transitions
                next_log += tc.log_every
                now = time.perf_counter()
                sps = (step - last_log_step) / max(now - last_log_time, 1e-9)
                last_log_time, last_log_step = now, step
                fields = {"episodes": str(episodes), "steps/s": f"{sps:.0f}"}
                writer.add_scalar("charts/SPS", sps, step)
                writer.add_scalar("charts/episodes", episodes, step)
                if recent_returns:
                    writer.add_scalar("charts/episodic_return", float(np.mean(recent_returns)), step)
                    writer.add_scalar("charts/episodic_length", float(np.mean(recent_lengths)), step)
                    fields["return"] = f"{np.mean(recent_returns):.2f}"
                    recent_returns, recent_lengths = [], []
                if recent_success:
                    rate = float(np.mean(recent_success))
                    writer.add_scalar("charts/success_rate", rate, step)
                    fields["success"] = f"{rate:.2f}"
                writer.add_scalar("charts/noise_scale", float(np.abs(exploration).mean()), step)
                if metrics is not None:
                    values = {name: float(value) for name, value in zip(metrics._fields, metrics)}
                    for name, value in values.items():
                        if not np.isfinite(value):
                            raise FloatingPointError(f"non-finite {name} ({value}) at step {step}: training stopped")
                        writer.add_scalar(f"losses/{name}", value, step)
                    fields["critic"] = f"{values['critic_loss']:.3g}"
                progress.report(step, tc.total_steps, fields)

            if step >= next_eval:
                next_eval += tc.eval_every
                results, summary = evaluate_now(tc.eval_episodes, record=4)
                score = summary.get("success_rate", summary["mean_return"])
                writer.add_scalar("eval/mean_return", summary["mean_return"], step)
                if "success_rate" in summary:
                    writer.add_scalar("eval/success_rate", summary["success_rate"], step)
                if params is not None:
                    fig = (plotting.position_figure(results.trajectories, params.d_min)
                           if task_name(cfg.task) == "position" else plotting.attitude_figure(results.trajectories))
                    writer.add_figure("eval/trajectories", fig, step)
                if best_score is None or score > best_score:
                    best_score = score
                    checkpoint("best.pt", step, episodes, best_score)

            if step >= next_ckpt:
                next_ckpt += tc.checkpoint_every
                checkpoint(f"step_{step:09d}.pt", step, episodes, best_score)
                checkpoint("latest.pt", step, episodes, best_score)
    finally:
        progress.close()

    checkpoint("latest.pt", step, episodes, best_score)
    results = run_episodes(current_policy(), cfg.task, cfg.eval.episodes, cfg.seed + cfg.eval.seed_offset,
                           cfg.eval.num_envs, cfg.eval.figure_episodes)
    final_score = summarize(results).get("success_rate", float(np.mean(results.returns)))
    if best_score is None or final_score >= best_score:
        best_score = final_score
        checkpoint("best.pt", step, episodes, best_score)
    wall = time.perf_counter() - started
    final_metrics, paths = write_report(run_dir / "eval", cfg.task, results,
                                        {"checkpoint": str(ckpt_dir / "latest.pt"), "train_steps": step,
                                         "train_episodes": episodes, "train_wall_time_s": wall})
    writer.add_scalar("eval/final_mean_return", final_metrics["mean_return"], step)
    if "success_rate" in final_metrics:
        writer.add_scalar("eval/final_success_rate", final_metrics["success_rate"], step)
    writer.close()
    envs.close()
    rolling = float(np.mean(recent_success)) if recent_success else None
    return TrainSummary(run_dir, step, episodes, wall, rolling, best_score, final_metrics)


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def _hydra_main(cfg: DictConfig) -> Optional[float]:
    try:
        typed = validate(cfg)
    except ConfigError as err:
        print(f"ddpg-uav-train: config error: {err}", file=sys.stderr)
        sys.exit(2)
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    summary = train(typed, run_dir)
    m = summary.final_metrics
    headline = f"success {m['success_rate']:.3f}" if "success_rate" in m else f"mean return {m['mean_return']:.2f}"
    print(f"done: {summary.steps} steps, {summary.episodes} episodes in {summary.wall_time_s:.0f} s; "
          f"test {headline} over {m['episodes']} episodes\nrun dir: {run_dir}\n"
          f"evaluate: make eval RUN={run_dir}\ntensorboard: make tensorboard")
    return summary.best_eval_score


def main() -> None:
    register_configs()
    _hydra_main()


if __name__ == "__main__":
    main()
