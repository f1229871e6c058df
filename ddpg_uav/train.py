"""Train DDPG: ``python -m ddpg_uav.train task=position [agent.*=...] [train.*=...] [seed=N]``.

:func:`train` is the paper's Table 1, top to bottom in one function; :func:`main` is the Hydra entry point
that composes ``conf/``, checks every value, and gives :func:`train` its run directory
``outputs/<task>/<time>/`` (config in ``.hydra/``, TensorBoard events, ``checkpoints/``, ``eval/``).

Reliability (issue 7):

* ``checkpoints/latest.pt`` (every ``train.checkpoint_every`` transitions, on SIGINT/SIGTERM, at the end)
  holds everything the loop needs to continue exactly: networks, targets, optimizers, the replay buffer
  (``train.save_buffer``), the noise process and every generator state, the envs' full state, the current
  observations, counters, accumulators and rolling metrics. ``train.resume=<run dir>`` continues that run
  in place and ends with the same weights, bit for bit on CPU, as a run that was never stopped.
* SIGINT / SIGTERM: the loop finishes its vector step, writes latest.pt and exits with 128 + signal
  (130 / 143), printing the command that resumes it. A second signal stops at once (the previous
  latest.pt stays intact: writes are atomic).
* A non-finite action, loss or Q value stops training with an error naming the step and the quantity;
  a checkpoint is never written from non-finite weights, so latest.pt stays the last good one (exit 3).
* A run dir that cannot be written, or a checkpoint write that fails (disk full), is one line and exit 4;
  config and checkpoint refusals are one line and exit 2.
"""

from __future__ import annotations

import functools
import json
import signal
import sys
import threading
import time
import warnings
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from ddpg_uav import plotting
from ddpg_uav.agent.buffer import ReplayBuffer
from ddpg_uav.agent.ddpg import DDPG, NoiseKind, UpdateMetrics, resolve_device
from ddpg_uav.agent.noise import GaussianNoise, OrnsteinUhlenbeckNoise
from ddpg_uav.agent.scaling import ActionScaler
from ddpg_uav.checkpoint import (
    CheckpointError,
    RunDirError,
    check_compatible,
    check_writable,
    save_checkpoint,
    task_shape,
)
from ddpg_uav.config import Config, ConfigError, TrainConfig, register_configs, to_plain, validate
from ddpg_uav.evaluation import EpisodeResults, run_episodes, summarize
from ddpg_uav.policy import ObservationScaler, Policy, load_policy, policy_payload
from ddpg_uav.report import headline, report_label, write_report
from ddpg_uav.resume import (  # noqa: F401  (ResumeNotExactWarning: re-exported, the warning train() raises)
    LoopState,
    ResumeNotExactWarning,
    capture_state,
    check_same_run,
    load_resume_checkpoint,
    prepare_argv,
    restore_state,
    resume_config,
)
from ddpg_uav.tasks import (
    check_env_id,
    make_vector_env,
    mirror_signs,
    mirrored_transitions,
    task_name,
    task_params,
)

# How busy the validation policy's N_a command is (ddpg_uav.evaluation.command_activity), logged as eval/<key>.
COMMAND_SCALARS = ("command_rate_mean", "command_sign_flip_fraction_mean", "command_total_variation_mean")

TRAIN_SEED_STREAMS = 4  # env, noise, warm-up actions, evaluation: independent children of `seed`

EXIT_CONFIG, EXIT_NUMERICAL, EXIT_IO = 2, 3, 4  # signals exit with 128 + signum (SIGINT 130, SIGTERM 143)


class TrainingInterrupted(Exception):
    """SIGINT / SIGTERM stopped the loop; latest.pt was written. ``exit_code`` is 128 + the signal number."""

    def __init__(self, signum: int, message: str) -> None:
        super().__init__(message)
        self.signum = signum
        self.exit_code = 128 + signum


class NumericalFault(FloatingPointError):
    """A non-finite action, loss, Q value or weight; the message names the step and the quantity."""


@dataclass
class TrainSummary:
    run_dir: Path
    steps: int
    episodes: int
    wall_time_s: float
    rolling_success_rate: Optional[float]
    best_eval_score: Optional[float]
    metrics: dict[str, Any]  # eval/metrics.json: the test of checkpoints/best.pt
    final_metrics: dict[str, Any]  # eval/final/metrics.json: the test of the policy the loop ended with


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

    def __init__(self, total: int, enabled: bool, initial: int = 0) -> None:
        self.tty = enabled and sys.stdout.isatty()
        self.bar = tqdm(total=total, initial=initial, unit="step", dynamic_ncols=True, disable=not self.tty)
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


# ---- run directory, signals, numerical checks ---------------------------------------------------------------


class _StopSignals:
    """While active, SIGINT and SIGTERM only set a flag the loop checks once per vector step; a second
    signal raises KeyboardInterrupt at once. Handlers are installed from the main thread only."""

    def __init__(self) -> None:
        self.signum: Optional[int] = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, frame: Any) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt
        self.signum = signum

    def __enter__(self) -> "_StopSignals":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()


def _non_finite_weights(agent: DDPG) -> Optional[str]:
    """The name of the first network holding a non-finite parameter or buffer, else None (checkpoint time only:
    one host sync per tensor)."""
    for name in ("actor", "critic", "actor_target", "critic_target"):
        for tensor in getattr(agent, name).state_dict().values():
            if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
                return f"{name} weights"
    return None


def _first_non_finite(metrics: Optional[UpdateMetrics]) -> Optional[tuple[str, float]]:
    if metrics is None:
        return None
    for name, value in zip(metrics._fields, metrics):
        number = float(value)
        if not np.isfinite(number):
            return name, number
    return None


def _finished_summary(resumed: dict[str, Any], tc: TrainConfig, run_dir: Path) -> Optional[TrainSummary]:
    """The summary of a run that has nothing left to do (budget spent and its final evaluation written at that
    step), else None. A run stopped during its final evaluation is not finished: the resume redoes it."""
    progress = resumed["progress"]
    step, episodes = int(progress["step"]), int(progress["episode"])
    limit = tc.max_episodes if tc.max_episodes is not None else np.inf
    if step < tc.total_steps and episodes < limit and not reached_stop_score(tc, progress["best_eval_score"]):
        return None
    try:
        metrics = json.loads((run_dir / "eval" / "metrics.json").read_text())
        final_metrics = json.loads((run_dir / "eval" / "final" / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    if metrics.get("train_steps") != step or final_metrics.get("train_steps") != step:
        return None
    print(f"run {run_dir} already finished at step {step}: nothing to do (raise train.total_steps to train longer)",
          flush=True)
    success = resumed["resume"]["recent_success"]
    return TrainSummary(run_dir, step, episodes, float(metrics.get("train_wall_time_s", 0.0)),
                        float(np.mean(success)) if success else None, progress["best_eval_score"], metrics,
                        final_metrics)


def reached_stop_score(tc: TrainConfig, best_score: Optional[float]) -> bool:
    """Whether a validation has scored ``train.stop_at_success`` (the run then stops training)."""
    return tc.stop_at_success is not None and best_score is not None and best_score >= tc.stop_at_success


def resume_hint(cfg: Config, run_dir: Path) -> str:
    return f'make train TASK={task_name(cfg.task)} ARGS="train.resume={run_dir}"'


# ---- the Table-1 loop ----------------------------------------------------------------------------------------


def flush_denormal_enabled() -> bool:
    """Whether this thread flushes subnormal floats to zero now (torch has a setter but no getter)."""
    return torch.tensor(1e-39, dtype=torch.float32).mul(1.0).item() == 0.0


def _restoring_torch_settings(fn: Callable[[Config, Path], TrainSummary]) -> Callable[[Config, Path], TrainSummary]:
    """``train`` sets torch's thread count and subnormal flushing for its run (``train.torch_threads``,
    ``train.flush_denormal``); this puts back the caller's on the way out, however the run ends."""
    @functools.wraps(fn)
    def wrapper(cfg: Config, run_dir: Path) -> TrainSummary:
        threads, flush = torch.get_num_threads(), flush_denormal_enabled()
        try:
            return fn(cfg, run_dir)
        finally:
            torch.set_num_threads(threads)
            torch.set_flush_denormal(flush)
    return wrapper


@_restoring_torch_settings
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

    ``cfg.train.resume`` set: continue the run saved in ``<resume>/checkpoints/latest.pt`` (normally
    ``run_dir`` itself) exactly where it stopped; a run whose final evaluation is already written does nothing.

    Raises :class:`TrainingInterrupted` (SIGINT/SIGTERM, after writing latest.pt), :class:`NumericalFault`,
    :class:`RunDirError`, :class:`ConfigError` / :class:`CheckpointError` (a resume that does not fit).
    """
    started = time.perf_counter()
    tc = cfg.train
    check_env_id(cfg.task)
    check_writable(run_dir)
    resumed = load_resume_checkpoint(tc.resume) if tc.resume else None
    if resumed is not None and (finished := _finished_summary(resumed, tc, run_dir)) is not None:
        return finished
    if not tc.save_buffer and resumed is None:  # a resume says it once, in _restore
        warnings.warn("train.save_buffer=false: checkpoints leave out the replay buffer, so a resumed run will not "
                      "match an uninterrupted run", ResumeNotExactWarning, stacklevel=2)
    if tc.torch_threads is not None:
        torch.set_num_threads(tc.torch_threads)
    torch.set_flush_denormal(tc.flush_denormal)  # a no-op (False) on CPUs without FTZ/DAZ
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
    to_env_action = ActionScaler(act_low, act_high)
    shape = task_shape(task_name(cfg.task), obs_dim, action_dim, cfg.agent.hidden_sizes)

    buffer = ReplayBuffer(cfg.agent.buffer_size, obs_dim, action_dim, device, seed=agent_seed)  # T1.1
    agent = DDPG(obs_dim, action_dim, cfg.agent, device, seed=agent_seed)  # T1.2
    noise = _make_noise(cfg, n_envs, action_dim, dt, np.random.default_rng(noise_seed))
    warmup_rng = np.random.default_rng(warmup_seed)
    updates_per_step = tc.updates_per_step if tc.updates_per_step is not None else n_envs
    mirror = mirror_signs(cfg.task) if tc.mirror_transitions else None

    plain_cfg = to_plain(cfg)
    ckpt_dir = run_dir / "checkpoints"
    task_plain = plain_cfg["task"]
    last_good: dict[str, Any] = {"path": None, "step": None}
    prior_wall = 0.0

    def checkpoint(name: str, with_resume_state: bool = False) -> Path:
        """Write checkpoints/<name>; never from non-finite weights, so latest.pt stays the last good one."""
        path = ckpt_dir / name
        bad = _non_finite_weights(agent)
        bad_metric = _first_non_finite(metrics)
        if bad is not None or bad_metric is not None:
            quantity = bad if bad is not None else f"{bad_metric[0]} ({bad_metric[1]})"
            raise NumericalFault(f"non-finite {quantity} at step {step}: training stopped, {name} not written; "
                                 f"{_last_good_text()}")
        payload: dict[str, Any] = {
            "policy": policy_payload(agent.actor, plain_cfg["agent"], scale_obs, act_space, task_plain),
            "agent": agent.state_dict(),
            "config": plain_cfg,
            "shape": shape,
            "progress": {"step": step, "episode": episodes, "best_eval_score": best_score,
                         "wall_time_s": prior_wall + time.perf_counter() - started},
        }
        if with_resume_state:
            payload["resume"] = capture_state(loop_state(), agent, buffer, noise, warmup_rng, envs, tc.save_buffer)
        try:
            save_checkpoint(payload, path)
        except OSError as err:
            raise RunDirError(f"cannot write checkpoint {path} at step {step}: {err.strerror or err}; "
                              f"{_last_good_text()}") from None
        if with_resume_state:
            last_good.update(path=path, step=step)
        return path

    def _last_good_text() -> str:
        if last_good["path"] is None:
            return "no checkpoint was written yet"
        return (f"the last good checkpoint is {last_good['path']} (step {last_good['step']}); "
                f"resume with: {resume_hint(cfg, run_dir)}")

    def loop_state() -> LoopState:
        return LoopState(obs, episode_return, episode_length, recent_success, recent_returns, recent_lengths,
                         exploration, metrics, step, episodes, next_log, next_eval, next_ckpt, best_score)

    def current_policy() -> Policy:
        return Policy(agent.actor, scale_obs, act_low, act_high)

    def evaluate_now(episodes: int, record: int):
        validation_seed = cfg.seed + cfg.eval.validation_seed_offset
        results = run_episodes(current_policy(), cfg.task, episodes, validation_seed, cfg.eval.num_envs, record)
        return results, summarize(results)

    obs, _ = envs.reset(seed=env_seed)  # T1.4: s_0 of every env
    noise.reset()
    episode_return = np.zeros(n_envs)
    episode_length = np.zeros(n_envs, dtype=np.int64)
    recent_success: deque[bool] = deque(maxlen=tc.success_window)
    recent_returns: list[float] = []
    recent_lengths: list[int] = []
    metrics: Optional[UpdateMetrics] = None
    exploration = np.zeros((n_envs, action_dim))
    step = episodes = 0
    next_log, next_eval, next_ckpt = tc.log_every, tc.eval_every, tc.checkpoint_every
    best_score: Optional[float] = None
    if resumed is not None:  # continue exactly where latest.pt left off
        check_same_run(resumed["config"], plain_cfg, Path(tc.resume))
        check_compatible(resumed, obs_dim, action_dim, cfg.agent.hidden_sizes, task_name(cfg.task),
                         source=f"checkpoint {tc.resume}/checkpoints/latest.pt")
        s = restore_state(resumed, agent, buffer, noise, warmup_rng, envs, tc, device, env_seed)
        obs, episode_return, episode_length, exploration, metrics = (s.obs, s.episode_return, s.episode_length,
                                                                     s.exploration, s.metrics)
        recent_success, recent_returns, recent_lengths = s.recent_success, s.recent_returns, s.recent_lengths
        step, episodes, best_score = s.step, s.episodes, s.best_score
        next_log, next_eval, next_ckpt = s.next_log, s.next_eval, s.next_ckpt
        prior_wall = float(resumed["progress"].get("wall_time_s", 0.0))
        last_good.update(path=Path(tc.resume) / "checkpoints" / "latest.pt", step=step)
        print(f"resuming {run_dir} at step {step} (episode {episodes})", flush=True)
    # purge_step: TensorBoard drops the events the stopped run logged after this checkpoint (steps > step:
    # the loop logs before it checkpoints), so the resumed run's new event file continues the curves
    # without duplicates.
    try:
        writer = SummaryWriter(log_dir=str(run_dir), purge_step=step + 1 if resumed is not None else None)
    except OSError as err:
        raise RunDirError(f"cannot write TensorBoard events in {run_dir}: {err.strerror or err}") from None
    if resumed is None:
        writer.add_text("hyperparameters", _hparams_text(plain_cfg))
    last_log_time, last_log_step = time.perf_counter(), step
    progress = _Progress(tc.total_steps, tc.progress, initial=min(step, tc.total_steps))
    max_episodes = tc.max_episodes if tc.max_episodes is not None else np.inf

    stop = _StopSignals()
    try:
        with stop:
            while (step < tc.total_steps and episodes < max_episodes and stop.signum is None
                   and not reached_stop_score(tc, best_score)):
                obs_n = scale_obs(obs)
                if step < tc.learning_starts:
                    action = warmup_rng.uniform(-1.0, 1.0, size=(n_envs, action_dim)).astype(np.float32)
                else:  # T1.6, eq. (24)
                    exploration = noise.sample()
                    action = np.clip(agent.act(obs_n) + exploration, -1.0, 1.0).astype(np.float32)
                if not np.isfinite(action).all():  # NaN survives the clip; stop before it reaches D
                    raise NumericalFault(f"non-finite action at step {step}: training stopped; {_last_good_text()}")
                next_obs, reward, terminated, truncated, info = envs.step(to_env_action(action))
                transitions = (obs_n, action, reward, scale_obs(true_next_observations(next_obs, info)), terminated)
                if mirror is not None:  # train.mirror_transitions: each transition and its mirror image
                    transitions = mirrored_transitions(*transitions, mirror)
                buffer.add(*transitions)  # T1.9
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
                    for batch in buffer.sample_many(updates_per_step, cfg.agent.batch_size):  # T1.10
                        metrics = agent.update(batch)  # T1.11-T1.12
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
                    if len(recent_success) == tc.success_window:  # the rolling rate exists once its window is full
                        rate = float(np.mean(recent_success))
                        writer.add_scalar("charts/success_rate", rate, step)
                        fields["success"] = f"{rate:.2f}"
                    writer.add_scalar("charts/noise_scale", float(np.abs(exploration).mean()), step)
                    if metrics is not None:
                        bad_metric = _first_non_finite(metrics)
                        if bad_metric is not None:
                            raise NumericalFault(f"non-finite {bad_metric[0]} ({bad_metric[1]}) at step {step}: "
                                                 f"training stopped; {_last_good_text()}")
                        values = {name: float(value) for name, value in zip(metrics._fields, metrics)}
                        for name, value in values.items():
                            writer.add_scalar(f"losses/{name}", value, step)
                        fields["critic"] = f"{values['critic_loss']:.3g}"
                    progress.report(step, tc.total_steps, fields)

                if step >= next_eval:
                    next_eval += tc.eval_every
                    results, summary = evaluate_now(tc.eval_episodes, record=4)
                    score = summary.get("success_rate", summary["mean_return"])
                    writer.add_scalar("eval/mean_return", summary["mean_return"], step)
                    for key in ("success_rate", *COMMAND_SCALARS):
                        if key in summary:
                            writer.add_scalar(f"eval/{key}", summary[key], step)
                    if params is not None:
                        fig = plotting.episodes_figure(task_name(cfg.task), params, results.trajectories)
                        writer.add_figure("eval/trajectories", fig, step)
                    # >=: of equally scored checkpoints the later one, trained longer (validation success often
                    # ties at 1.0 while the flights still get shorter)
                    if best_score is None or score >= best_score:
                        best_score = score
                        checkpoint("best.pt")

                if step >= next_ckpt:
                    next_ckpt += tc.checkpoint_every
                    checkpoint(f"step_{step:09d}.pt")
                    checkpoint("latest.pt", with_resume_state=True)
            checkpoint("latest.pt", with_resume_state=True)  # end of the loop, or a signal asked to stop
        if stop.signum is not None:
            raise TrainingInterrupted(stop.signum, f"{signal.Signals(stop.signum).name} at step {step}: saved "
                                                   f"{ckpt_dir / 'latest.pt'}; resume with: {resume_hint(cfg, run_dir)}")

        # best.pt is chosen on validation starts only; the test starts below never take part in the choice
        _, validation = evaluate_now(tc.eval_episodes, record=0)
        final_score = validation.get("success_rate", validation["mean_return"])
        best_is_final = best_score is None or final_score >= best_score
        if best_is_final:
            best_score = final_score
            checkpoint("best.pt")
        wall = prior_wall + time.perf_counter() - started
        extra = {"train_steps": step, "train_episodes": episodes, "train_wall_time_s": wall}
        try:
            # Two reports on the same test starts: eval/final/ for the policy the loop ended with, then eval/
            # for checkpoints/best.pt, the policy `make eval RUN=<run>` and load_policy(<run>) give a user.
            # eval/metrics.json is written last: the sweep reads it as "this run finished".
            final_results = test_episodes(current_policy(), cfg)
            final_metrics = labelled_report(final_results, ckpt_dir / "latest.pt", "final", cfg,
                                            run_dir / "eval" / "final", extra)
            # best.pt just written from the final weights flies the same episodes: no second test run
            best_results = final_results if best_is_final else test_episodes(load_policy(ckpt_dir / "best.pt"), cfg)
            best_metrics = labelled_report(best_results, ckpt_dir / "best.pt", "best", cfg, run_dir / "eval",
                                           {**extra, "final_policy": headline(final_metrics)})
        except OSError as err:
            raise RunDirError(f"cannot write the evaluation report in {run_dir / 'eval'}: {err.strerror or err}; "
                              f"{_last_good_text()}") from None
        for prefix, report in (("eval/final_", final_metrics), ("eval/best_", best_metrics)):
            writer.add_scalar(f"{prefix}mean_return", report["mean_return"], step)
            if "success_rate" in report:
                writer.add_scalar(f"{prefix}success_rate", report["success_rate"], step)
    finally:
        progress.close()
        writer.close()
        envs.close()
    rolling = float(np.mean(recent_success)) if recent_success else None
    return TrainSummary(run_dir, step, episodes, wall, rolling, best_score, best_metrics, final_metrics)


def test_episodes(policy: Policy, cfg: Config) -> EpisodeResults:
    """``policy`` flown from the run's held-out test starts (``seed + eval.seed_offset``)."""
    return run_episodes(policy, cfg.task, cfg.eval.episodes, cfg.seed + cfg.eval.seed_offset, cfg.eval.num_envs,
                        cfg.eval.figure_episodes)


def labelled_report(results: EpisodeResults, checkpoint: Path, kind: str, cfg: Config, out_dir: Path,
                    extra: dict[str, Any]) -> dict[str, Any]:
    """Write the test report of the policy saved as ``checkpoint`` into ``out_dir``, naming it."""
    label = {**report_label(checkpoint, kind), "seed": cfg.seed + cfg.eval.seed_offset}
    metrics, _ = write_report(out_dir, cfg.task, results, {**label, **extra})
    return metrics


def _test_headline(metrics: dict[str, Any]) -> str:
    if "success_rate" in metrics:
        return f"success {metrics['success_rate']:.3f}"
    return f"mean return {metrics['mean_return']:.2f}"


def closing_lines(summary: TrainSummary) -> str:
    """What a finished run prints: both test reports, each named, and the commands that read the run."""
    m, f = summary.metrics, summary.final_metrics
    return (f"done: {summary.steps} steps, {summary.episodes} episodes in {summary.wall_time_s:.0f} s\n"
            f"test of checkpoints/best.pt (what make eval RUN=<run> loads): {_test_headline(m)} over "
            f"{m['episodes']} episodes -> {summary.run_dir / 'eval' / 'metrics.json'}\n"
            f"test of the final policy (latest.pt): {_test_headline(f)} -> "
            f"{summary.run_dir / 'eval' / 'final' / 'metrics.json'}\n"
            f"run dir: {summary.run_dir}\nevaluate: make eval RUN={summary.run_dir}\ntensorboard: make tensorboard")


# ---- command line --------------------------------------------------------------------------------------------


def train_or_exit(cfg: Config, run_dir: Path, train_fn: Callable[[Config, Path], TrainSummary] = train
                  ) -> TrainSummary:
    """Run :func:`train`; turn each known failure into one line on stderr and its exit code."""
    def fail(kind: str, err: object, code: int) -> None:
        print(f"ddpg-uav-train: {kind}: {err}", file=sys.stderr, flush=True)
        sys.exit(code)

    try:
        return train_fn(cfg, run_dir)
    except TrainingInterrupted as err:
        fail("stopped", err, err.exit_code)
    except KeyboardInterrupt:  # a second signal, or Ctrl-C during the final evaluation
        fail("interrupted", f"the last checkpoint is {run_dir / 'checkpoints' / 'latest.pt'}; resume with: "
                            f"{resume_hint(cfg, run_dir)}", 128 + signal.SIGINT)
    except NumericalFault as err:
        fail("numerical fault", err, EXIT_NUMERICAL)
    except RunDirError as err:
        fail("cannot write", err, EXIT_IO)
    except (ConfigError, CheckpointError) as err:
        fail("config error", err, EXIT_CONFIG)
    raise AssertionError("unreachable")


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def _hydra_main(cfg: DictConfig) -> Optional[float]:
    try:
        typed = validate(cfg)
        if typed.train.resume is not None:
            typed = resume_config(cfg, HydraConfig.get().overrides.task)
        check_env_id(typed.task)
    except (ConfigError, CheckpointError) as err:
        print(f"ddpg-uav-train: config error: {err}", file=sys.stderr)
        sys.exit(EXIT_CONFIG)
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    summary = train_or_exit(typed, run_dir)
    print(closing_lines(summary), flush=True)
    return summary.best_eval_score


def main() -> None:
    register_configs()
    try:
        sys.argv = prepare_argv(sys.argv)
    except ConfigError as err:
        print(f"ddpg-uav-train: config error: {err}", file=sys.stderr)
        sys.exit(EXIT_CONFIG)
    except RunDirError as err:
        print(f"ddpg-uav-train: cannot write: {err}", file=sys.stderr)
        sys.exit(EXIT_IO)
    _hydra_main()


if __name__ == "__main__":
    main()
