"""The DDPG training loop of the paper's Table 1 as one object: :class:`Trainer`, and :func:`train` that runs it.

:meth:`Trainer.run` reads as Table 1; each of its lines is one method (``select_action``, ``env_step``, ``store``,
``learn``), the bookkeeping around them is three more (``log``, ``validate``, ``save``), and every variable
the loop carries lives in one :class:`LoopState`. Every stateful part saves itself (``state_dict()`` /
``load_state_dict()``: agent, replay buffer, noise, envs, loop state), and a checkpoint is
:meth:`Trainer.state_dict`; :meth:`Trainer.from_checkpoint` continues a run from its ``latest.pt``.

Reliability:

* ``checkpoints/latest.pt`` (every ``train.checkpoint_every`` transitions, on SIGINT/SIGTERM, at the end)
  holds everything the loop needs to continue exactly: networks, targets, optimizers, the replay buffer
  (``train.save_buffer``), the noise process and every generator state, the envs' full state, the current
  observations, counters, accumulators and rolling metrics. ``train.resume=<run dir>`` continues that run
  in place and ends with the same weights, bit for bit on CPU, as a run that was never stopped.
* SIGINT / SIGTERM: the loop finishes its vector step, writes latest.pt and raises
  :class:`~ddpg_uav.errors.TrainingInterrupted`. A second signal stops at once (the previous latest.pt stays
  intact: writes are atomic).
* A non-finite action, loss or Q value stops training with :class:`~ddpg_uav.errors.NumericalFault` naming the
  step and the quantity; a checkpoint is never written from non-finite weights, so latest.pt stays the last
  good one.
* A run dir that cannot be written, or a checkpoint write that fails (disk full), is a one-line
  :class:`~ddpg_uav.errors.RunDirError`.
"""

from __future__ import annotations

import contextlib
import functools
import json
import shlex
import signal
import sys
import threading
import time
import warnings
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, Optional, Union

import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from ddpg_uav.agent.buffer import ReplayBuffer
from ddpg_uav.agent.ddpg import DDPG, AgentConfig, NoiseKind, UpdateMetrics, resolve_device
from ddpg_uav.agent.fast.threads import ThreadTuner, choose_threads, update_flops
from ddpg_uav.agent.noise import GaussianNoise, OrnsteinUhlenbeckNoise
from ddpg_uav.agent.nstep import NStepCollector
from ddpg_uav.agent.scaling import ActionScaler
from ddpg_uav.checkpoint import check_compatible, restoring_from, save_checkpoint, task_shape
from ddpg_uav.config import Config, TrainConfig, check_env_id, config_from_plain, to_plain
from ddpg_uav.errors import ConfigError, NumericalFault, ResumeNotExactWarning, RunDirError, TrainingInterrupted
from ddpg_uav.evaluation import EpisodeResults, run_episodes, summarize
from ddpg_uav.figure_worker import FigureRenderer, background_possible
from ddpg_uav.loop_times import LoopTimes, loop_times_text
from ddpg_uav.policy import ObservationScaler, Policy, load_policy, policy_payload
from ddpg_uav.report import figure_name, headline, report_label, steps_over_optimum, write_report
from ddpg_uav.resume import check_same_run, load_resume_checkpoint
from ddpg_uav.rundir import (
    FINAL_CHECKPOINT,
    FINAL_METRICS,
    FINAL_POLICY_METRICS,
    check_writable,
    refuse_links,
    remove_stale_temporaries,
)
from ddpg_uav.tasks import Task, mirrored_transitions

Noise = Union[OrnsteinUhlenbeckNoise, GaussianNoise]

# What a validation pass must meet to stop the run, as metrics.json and the closing lines name them.
STOP_RULE_KEYS = ("stop_at_success", "stop_after_passes", "stop_at_time_ratio", "max_command_rate")
# How busy the validation policy's N_a command is (ddpg_uav.evaluation.command_activity), logged as eval/<key>.
COMMAND_SCALARS = ("command_rate_mean", "command_sign_flip_fraction_mean", "command_total_variation_mean")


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


class SeedStreams(NamedTuple):
    """Independent children of ``seed``: the envs' starts, the noise, the warm-up actions, the networks and the
    buffer's sampling."""

    env: int
    noise: int
    warmup: int
    agent: int

    @classmethod
    def of(cls, seed: int, attempt: int = 0) -> SeedStreams:
        """The streams of ``seed``; those of a restart's ``attempt`` > 0 (``train.restart_below``) are spawned
        children of it, independent of attempt 0's and of every other seed's."""
        sequence = np.random.SeedSequence(seed, spawn_key=(attempt,) if attempt else ())
        return cls(*sequence.generate_state(len(cls._fields)).tolist())


class Transition(NamedTuple):
    """(s_t, a_t, r_t, s_{t+1}, terminated) of every env, observations normalised: what Table 1 stores in D;
    ``ended`` (terminated or truncated) closes each env's pending n-step returns (``agent.n_steps``)."""

    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray
    ended: np.ndarray


# ---- factories ---------------------------------------------------------------------------------------------


def make_envs(task: Task, num_envs: int) -> VectorEnv:
    return task.make_vector_env(num_envs)


def make_buffer(agent_cfg: AgentConfig, obs_dim: int, action_dim: int, device: torch.device, seed: int) -> ReplayBuffer:
    return ReplayBuffer(agent_cfg.buffer_size, obs_dim, action_dim, device, seed=seed, n_step=agent_cfg.n_steps > 1)


def make_nstep(agent_cfg: AgentConfig, num_envs: int, obs_dim: int, action_dim: int) -> Optional[NStepCollector]:
    """The n-step return collector of ``agent.n_steps`` > 1; None for DDPG's one-step transitions."""
    if agent_cfg.n_steps == 1:
        return None
    return NStepCollector(agent_cfg.n_steps, agent_cfg.gamma, num_envs, obs_dim, action_dim)


def make_agent(
    agent_cfg: AgentConfig,
    obs_dim: int,
    action_dim: int,
    device: torch.device,
    seed: int,
    mirror: Optional[tuple[np.ndarray, np.ndarray]] = None,
) -> DDPG:
    """The agent of Table 1; ``mirror``, the task's mirror signs, shapes a symmetric actor (agent.symmetric_actor)."""
    return DDPG(obs_dim, action_dim, agent_cfg, device, seed=seed, mirror=mirror)


def make_noise(agent_cfg: AgentConfig, num_envs: int, action_dim: int, dt: float, seed: int) -> Noise:
    """Eq. (24)'s N(t): one OU process per env (its dt the decision cycle unless ``agent.noise_dt``), or Gaussian."""
    rng = np.random.default_rng(seed)
    if agent_cfg.noise == NoiseKind.OU:
        noise_dt = agent_cfg.noise_dt if agent_cfg.noise_dt is not None else dt
        return OrnsteinUhlenbeckNoise(
            num_envs, action_dim, agent_cfg.noise_theta, agent_cfg.noise_sigma, agent_cfg.noise_mu, noise_dt, rng
        )
    return GaussianNoise(num_envs, action_dim, agent_cfg.noise_sigma, rng)


def make_writer(run_dir: Path, purge_step: Optional[int]) -> SummaryWriter:
    """TensorBoard events in the run dir. ``purge_step``: on resume, TensorBoard drops the events the stopped run
    logged after its checkpoint (the loop logs before it checkpoints), so the curves continue without duplicates."""
    try:
        return SummaryWriter(log_dir=str(run_dir), purge_step=purge_step)
    except OSError as err:
        raise RunDirError(f"cannot write TensorBoard events in {run_dir}: {err.strerror or err}") from None


# ---- loop state --------------------------------------------------------------------------------------------


@dataclass
class LoopState:
    """Every variable the training loop carries from one vector step to the next."""

    obs: np.ndarray
    episode_return: np.ndarray
    episode_length: np.ndarray
    exploration: np.ndarray
    recent_success: deque[bool]
    recent_returns: list[float] = field(default_factory=list)
    recent_lengths: list[int] = field(default_factory=list)
    metrics: Optional[UpdateMetrics] = None
    step: int = 0
    episodes: int = 0
    best_score: Optional[float] = None
    best_time_ratio: Optional[float] = None  # best.pt's validation mean time over the optimum (UAV tasks)
    best_command_rate: Optional[float] = None  # best.pt's validation mean abs(dN_a/dt) [1/s] (UAV tasks)
    passes_at_stop_score: int = 0  # consecutive validation passes that counted toward the stop, up to the latest
    attempt: int = 0  # restarts so far (train.restart_below); each attempt is a fresh agent from attempt_start on
    attempt_start: int = 0
    attempt_best_score: Optional[float] = None  # the best validation score of the current attempt
    # the next step at which each periodic job (log, eval, checkpoint) is due
    next_due: dict[str, int] = field(default_factory=dict)

    @classmethod
    def start(cls, obs: np.ndarray, action_dim: int, tc: TrainConfig) -> LoopState:
        n = tc.num_envs
        return cls(
            obs,
            np.zeros(n),
            np.zeros(n, dtype=np.int64),
            np.zeros((n, action_dim)),
            deque(maxlen=tc.success_window),
            next_due={"log": tc.log_every, "eval": tc.eval_every, "checkpoint": tc.checkpoint_every},
        )

    def state_dict(self) -> dict[str, Any]:
        """The loop's variables as tensors and plain data (step, episodes and best score go in ``progress``)."""
        metrics = self.metrics
        return {
            "obs": torch.from_numpy(np.array(self.obs)),
            "episode_return": torch.from_numpy(self.episode_return.copy()),
            "episode_length": torch.from_numpy(self.episode_length.copy()),
            "recent_success": [bool(x) for x in self.recent_success],
            "recent_returns": [float(x) for x in self.recent_returns],
            "recent_lengths": [int(x) for x in self.recent_lengths],
            "exploration": torch.from_numpy(np.array(self.exploration, dtype=np.float64)),
            "metrics": None if metrics is None else {k: v.detach().cpu() for k, v in metrics._asdict().items()},
            "next_log": self.next_due["log"],
            "next_eval": self.next_due["eval"],
            "next_ckpt": self.next_due["checkpoint"],
        }

    def load_state_dict(self, saved: dict[str, Any], progress: dict[str, Any], device: torch.device) -> None:
        self.obs = saved["obs"].numpy().copy()
        self.episode_return = saved["episode_return"].numpy().copy()
        self.episode_length = saved["episode_length"].numpy().copy()
        self.recent_success = deque(saved["recent_success"], maxlen=self.recent_success.maxlen)
        self.recent_returns = list(saved["recent_returns"])
        self.recent_lengths = list(saved["recent_lengths"])
        self.exploration = saved["exploration"].numpy().copy()
        self.metrics = (
            None
            if saved["metrics"] is None
            else UpdateMetrics(**{k: v.to(device) for k, v in saved["metrics"].items()})
        )
        self.step, self.episodes = int(progress["step"]), int(progress["episode"])
        self.best_score = progress["best_eval_score"]
        self.best_time_ratio = progress.get("best_eval_time_ratio")
        self.best_command_rate = progress.get("best_eval_command_rate")
        self.passes_at_stop_score = int(progress.get("passes_at_stop_score", 0))
        self.attempt = int(progress.get("attempt", 0))
        self.attempt_start = int(progress.get("attempt_start_step", 0))
        self.attempt_best_score = progress.get("attempt_best_eval_score", self.best_score)
        self.next_due = {
            "log": int(saved["next_log"]),
            "eval": int(saved["next_eval"]),
            "checkpoint": int(saved["next_ckpt"]),
        }


# ---- helpers -----------------------------------------------------------------------------------------------


def true_next_observations(next_obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
    """s' of every transition under same-step autoreset: the returned obs, except where an episode ended,
    where the env's reset obs is replaced by the real final one (``info["final_obs"]``)."""
    ended = info.get("_final_obs")
    if ended is None or not np.any(ended):
        return next_obs
    real = np.array(next_obs, copy=True)
    real[ended] = np.stack(list(info["final_obs"][ended]))
    return real


def _at_most(value: Optional[float], limit: float) -> bool:
    """A measured figure within its limit; a figure that was not measured (None) is not."""
    return value is not None and value <= limit


def counts_toward_stop(
    tc: TrainConfig, score: float, time_ratio: Optional[float], command_rate: Optional[float]
) -> bool:
    """Whether a validation pass counts toward ``train.stop_at_success``: it scores that, its flights take at
    most ``train.stop_at_time_ratio`` times the optimum (when set) and its command is no busier than
    ``train.max_command_rate`` (when set). A pass without the figure a limit needs does not count."""
    if tc.stop_at_success is None or score < tc.stop_at_success:
        return False
    return within_stop_limits(tc, time_ratio, command_rate)


def within_stop_limits(tc: TrainConfig, time_ratio: Optional[float], command_rate: Optional[float]) -> bool:
    """Whether a validation pass meets the stop rule's limits other than its score: flights within
    ``train.stop_at_time_ratio`` times the optimum and a command no busier than ``train.max_command_rate``,
    each when set (and always when neither is)."""
    if tc.stop_at_time_ratio is not None and not _at_most(time_ratio, tc.stop_at_time_ratio):
        return False
    return tc.max_command_rate is None or _at_most(command_rate, tc.max_command_rate)


def restart_due(tc: TrainConfig, s: LoopState) -> bool:
    """Whether the current attempt starts over (``train.restart_below``): restarts are left, it has trained
    ``train.restart_after`` transitions, and its best validation score is below ``train.restart_below``, counting
    only the passes within the stop rule's limits (:func:`within_stop_limits`): with ``restart_below`` equal to
    ``train.stop_at_success``, an attempt that has not met the stop rule in time starts over."""
    return (
        tc.restart_below is not None
        and s.attempt < tc.max_restarts
        and s.step - s.attempt_start >= tc.restart_after
        and (s.attempt_best_score is None or s.attempt_best_score < tc.restart_below)
    )


def reached_stop_score(tc: TrainConfig, best_score: Optional[float], passes_at_stop_score: int = 0) -> bool:
    """Whether ``train.stop_after_passes`` consecutive validation passes counted toward the stop
    (:func:`counts_toward_stop`; the run then stops training); with one pass and no time or command limit, whether
    any pass has scored ``train.stop_at_success``."""
    if tc.stop_at_success is None or best_score is None:
        return False
    if tc.stop_after_passes == 1 and tc.stop_at_time_ratio is None and tc.max_command_rate is None:
        return best_score >= tc.stop_at_success
    return passes_at_stop_score >= tc.stop_after_passes


def resume_hint(cfg: Config, run_dir: Path) -> str:
    """The command that resumes the run, quoted for a shell (a run dir with a space in it included)."""
    return f'make train TASK={Task.from_config(cfg.task).name} ARGS="train.resume={shlex.quote(str(run_dir))}"'


def flush_denormal_enabled() -> bool:
    """Whether this thread flushes subnormal floats to zero now (torch has a setter but no getter)."""
    return torch.tensor(1e-39, dtype=torch.float32).mul(1.0).item() == 0.0


def _hparams_text(plain: dict[str, Any]) -> str:
    rows = []
    for group, values in plain.items():
        items = values.items() if isinstance(values, dict) else [("", values)]
        rows += [f"|{group}{'.' + k if k else ''}|{v}|" for k, v in items]
    return "|key|value|\n|-|-|\n" + "\n".join(rows)


def _first_non_finite(metrics: Optional[UpdateMetrics]) -> Optional[tuple[str, float]]:
    if metrics is None:
        return None
    for name, value in zip(metrics._fields, metrics):
        number = float(value)
        if not np.isfinite(number):
            return name, number
    return None


def _non_finite_weights(agent: DDPG) -> Optional[str]:
    """The name of the first network holding a non-finite parameter or buffer, else None (checkpoint time only:
    one host sync per tensor)."""
    for name in ("actor", "critic", "actor_target", "critic_target"):
        for tensor in getattr(agent, name).state_dict().values():
            if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
                return f"{name} weights"
    return None


def _box(space: Any, kind: str) -> spaces.Box:
    """The env's single-env space if it is a Box (DDPG's continuous spaces), else a one-line ConfigError."""
    if not isinstance(space, spaces.Box):
        raise ConfigError(f"the env's {kind} space is {type(space).__name__}; DDPG needs a Box {kind} space")
    return space


def score_of(summary: dict[str, Any]) -> float:
    """A validation's score: its success rate, or the mean return of a task without success (task=gym)."""
    return float(summary.get("success_rate", summary["mean_return"]))


def replaces_best(
    score: float,
    time_ratio: Optional[float],
    best_score: Optional[float],
    best_time_ratio: Optional[float],
    prefer_shorter_flights: bool,
    command_rate: Optional[float] = None,
    best_command_rate: Optional[float] = None,
    max_command_rate: Optional[float] = None,
) -> bool:
    """Whether a validation pass replaces best.pt: a higher score always; an equal one if it is the later pass
    (trained longer: validation success often ties at 1.0 while the flights still get shorter), or with
    ``prefer_shorter_flights`` only if its flights are no longer than best.pt's (a mean time ratio of None, no
    successful flight or no optimum, never beats a number). With ``max_command_rate``, of two passes tied on the
    score one whose command rate is at most that limit (calm) comes before a busier one, before the flights are
    compared; a rate of None is not calm."""
    if best_score is None or score > best_score:
        return True
    if score < best_score:
        return False
    if max_command_rate is not None:
        calm = _at_most(command_rate, max_command_rate)
        best_calm = _at_most(best_command_rate, max_command_rate)
        if calm != best_calm:
            return calm
    if not prefer_shorter_flights or best_time_ratio is None:
        return True
    return _at_most(time_ratio, best_time_ratio)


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

    def __enter__(self) -> _StopSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()


# ---- the trainer -------------------------------------------------------------------------------------------


class Trainer:
    """DDPG on one task, Table 1 of the paper; built from the ``make_*`` factories above.

    T1.1  Initialize the experience replay buffer D                     -> ``buffer``
    T1.2  Initialize mu, mu', Q, Q'                                    -> ``agent`` (targets start as copies)
    T1.3  For episode = 1 to M                                         -> ``train.max_episodes`` (and/or
                                                                          ``train.total_steps``); N envs run
                                                                          their episodes side by side
    T1.4    Initialize the OU process N(t), get the initial state s_0  -> ``noise.reset(mask)`` per env whose
                                                                          episode starts; same-step autoreset
    T1.5    For t = 1 to T                                             -> the env truncates at T decisions
    T1.6      a_t = mu(s_t) + N(t)                                     -> :meth:`select_action`, eq. (24)
    T1.7-8    Execute a_t, get r_t and s_{t+1}                         -> :meth:`env_step`
    T1.9      Save (s_t, a_t, r_t, s_{t+1}) into D                     -> :meth:`store` (plus ``terminated``)
    T1.10     Randomly sample a batch from D                           -> :meth:`learn`: ``buffer.sample_many``
    T1.11     Update theta^Q by eq. (18), theta^mu by eq. (21)         -> :meth:`learn`: ``agent.update``
    T1.12     Update theta^Q', theta^mu' by eq. (23)                   -> inside ``agent.update``

    With ``num_envs=1``, ``learning_starts=0`` and ``updates_per_step=None`` this is Table 1 as printed:
    one transition, then one sampled update. With N envs, each vector step stores N transitions and, by
    default, makes N updates, keeping one update per stored transition.
    """

    writer: SummaryWriter  # open while run() runs
    figures: FigureRenderer  # the validation figures, drawn beside the loop where a second CPU is free
    progress: _Progress
    _last_log: tuple[float, int]  # (time, step) of the previous log

    def __init__(self, cfg: Config, run_dir: Path, started: Optional[float] = None) -> None:
        self.started = time.perf_counter() if started is None else started
        self.cfg, self.run_dir, self.tc = cfg, Path(run_dir), cfg.train
        self.task = Task.from_config(cfg.task)
        torch.set_flush_denormal(self.tc.flush_denormal)  # a no-op (False) on CPUs without FTZ/DAZ
        self.device = resolve_device(cfg.device)
        self.seeds = SeedStreams.of(cfg.seed)
        torch.manual_seed(self.seeds.agent)  # network initialisation; sampling uses the buffer's own generator
        self.envs = make_envs(self.task, self.tc.num_envs)
        obs_space, act_space = (
            _box(self.envs.single_observation_space, "observation"),
            _box(self.envs.single_action_space, "action"),
        )
        self.obs_dim, self.action_dim = int(np.prod(obs_space.shape)), int(np.prod(act_space.shape))
        self.threads = choose_threads(
            self.tc.torch_threads,
            update_flops(self.obs_dim, self.action_dim, cfg.agent.hidden_sizes, cfg.agent.batch_size),
        )
        # Measured between the rule's count and every usable CPU where the rule keeps one free (CPU only: on CUDA
        # the update's time is not the host's)
        self.tuner: Optional[ThreadTuner] = None
        if self.threads is not None:
            torch.set_num_threads(self.threads.threads)
            candidates = self.threads.candidates if self.device.type == "cpu" else ()
            shown = "-".join(str(c) for c in candidates) if len(candidates) > 1 else str(self.threads.threads)
            reason = self.threads.reason
            if self.threads.candidates and not candidates:
                reason += f"; not measured: the updates run on {self.device.type}"
            print(f"torch threads: {shown} ({reason})", flush=True)
            if len(candidates) > 1:
                self.tuner = ThreadTuner(candidates, torch.set_num_threads)
        self.action_space = act_space
        self.scale_obs = ObservationScaler.for_space(obs_space, already_normalized=self.task.is_uav)
        self.action_low = np.asarray(act_space.low, np.float32)
        self.action_high = np.asarray(act_space.high, np.float32)
        self.to_env_action = ActionScaler(self.action_low, self.action_high)
        self._new_member(self.seeds)  # T1.1-2
        products = self.agent.products_summary()
        if products is not None:
            print(products, flush=True)
        self.updates_per_step = self.tc.updates_per_step if self.tc.updates_per_step is not None else self.tc.num_envs
        self.mirror = self.task.mirror if self.tc.mirror_transitions else None
        self.plain_cfg = to_plain(cfg)
        self.ckpt_dir = self.run_dir / "checkpoints"
        self.last_good: tuple[Optional[Path], Optional[int]] = (None, None)
        self.prior_wall = 0.0
        self.loop_times = LoopTimes()
        self.resumed = False
        obs, _ = self.envs.reset(seed=self.seeds.env)  # T1.4: s_0 of every env
        self.noise.reset()
        self.state = LoopState.start(obs, self.action_dim, self.tc)
        self.intervals = {"log": self.tc.log_every, "eval": self.tc.eval_every, "checkpoint": self.tc.checkpoint_every}
        self.stop = _StopSignals()
        # (step, summary) of the newest periodic validation: finish() reuses it when no update came after it
        self._last_validation: Optional[tuple[int, dict[str, Any]]] = None
        self._validation_optimum: Optional[tuple[np.ndarray, np.ndarray, np.ndarray]] = None

    @classmethod
    def from_checkpoint(
        cls,
        source: Path | str,
        cfg: Optional[Config] = None,
        run_dir: Optional[Path] = None,
        data: Optional[dict[str, Any]] = None,
    ) -> Trainer:
        """The run saved in ``<source>/checkpoints/latest.pt``, ready to continue where it stopped.

        ``cfg``: the resume's config (default: the saved one); ``run_dir``: where it goes on writing (default:
        ``source``); ``data``: the checkpoint, when the caller already loaded it."""
        data = load_resume_checkpoint(str(source)) if data is None else data
        if cfg is None:
            cfg = config_from_plain(data["config"])
            cfg.train.resume = str(source)
        trainer = cls(cfg, Path(run_dir) if run_dir is not None else Path(source))
        with restoring_from(Path(source) / FINAL_CHECKPOINT):
            trainer.load_state_dict(data, source=Path(source))
        return trainer

    # ---- Table 1 ---------------------------------------------------------------------------------------------

    def run(self) -> TrainSummary:
        """Train until the budget is spent, a validation scores ``train.stop_at_success`` or a signal asks to
        stop; then test the final policy and best.pt on the held-out test starts."""
        self._open_outputs()
        try:
            with self.stop:
                clock, times = time.perf_counter, self.loop_times
                while not self.done():
                    t0 = clock()
                    obs, action = self.select_action()  # T1.6
                    t1 = clock()
                    transition = self.env_step(obs, action)  # T1.7-8, and T1.4 for each env whose episode ended
                    t2 = clock()
                    self.store(transition)  # T1.9
                    t3 = clock()
                    self.learn()  # T1.10-12
                    t4 = clock()
                    self.progress.update(self.tc.num_envs)
                    self.periodic()
                    times.add_step((t0, t1, t2, t3, t4, clock()))
                self.save("latest.pt", with_resume_state=True)  # end of the loop, or a signal asked to stop
            if self.stop.signum is not None:
                raise TrainingInterrupted(
                    self.stop.signum,
                    f"{signal.Signals(self.stop.signum).name} at step "
                    f"{self.state.step}: saved {self.ckpt_dir / 'latest.pt'}; resume with: "
                    f"{resume_hint(self.cfg, self.run_dir)}",
                )
            return self.finish()
        finally:
            self.close()

    def done(self) -> bool:
        s, tc = self.state, self.tc
        max_episodes = tc.max_episodes if tc.max_episodes is not None else np.inf
        return (
            s.step >= tc.total_steps
            or s.episodes >= max_episodes
            or self.stop.signum is not None
            or reached_stop_score(tc, s.best_score, s.passes_at_stop_score)
        )

    def select_action(self) -> tuple[np.ndarray, np.ndarray]:
        """(normalised s_t, a_t): uniform random actions during the warm-up, else a_t = mu(s_t) + N(t) (eq. 24)
        clipped to the action box."""
        s = self.state
        obs = self.scale_obs(s.obs)
        if s.step - s.attempt_start < self.tc.learning_starts:
            action = self.warmup_rng.uniform(-1.0, 1.0, size=(self.tc.num_envs, self.action_dim)).astype(np.float32)
        else:
            s.exploration = self.noise.sample()
            action = np.clip(self.agent.act(obs) + s.exploration, -1.0, 1.0).astype(np.float32)
        if not np.isfinite(action).all():  # NaN survives the clip; stop before it reaches D
            raise NumericalFault(f"non-finite action at step {s.step}: training stopped; {self._last_good_text()}")
        return obs, action

    def env_step(self, obs: np.ndarray, action: np.ndarray) -> Transition:
        """Execute a_t in every env; count the step, and restart the noise of each env whose episode ended."""
        next_obs, reward, terminated, truncated, info = self.envs.step(self.to_env_action(action))
        ended = terminated | truncated
        real_next = self.scale_obs(true_next_observations(next_obs, info))
        transition = Transition(obs, action, reward, real_next, terminated, ended)
        s = self.state
        s.obs = next_obs
        s.step += self.tc.num_envs
        s.episode_return += reward
        s.episode_length += 1
        if ended.any():
            self.noise.reset(ended)  # T1.4 for the envs whose next episode starts now
            s.recent_returns += s.episode_return[ended].tolist()
            s.recent_lengths += s.episode_length[ended].tolist()
            if "success" in info:
                s.recent_success.extend(np.asarray(info["success"])[ended].tolist())
            s.episodes += int(ended.sum())
            s.episode_return[ended] = 0.0
            s.episode_length[ended] = 0
        return transition

    def store(self, transition: Transition) -> None:
        """Save the transitions into D (with their mirror images under ``train.mirror_transitions``); with n-step
        returns, those whose n rewards are in or whose episode ended."""
        one_step = transition[:5]
        if self.nstep is None:
            if self.mirror is not None:
                self.buffer.add(*mirrored_transitions(*one_step, self.mirror))
            else:
                self.buffer.add(*one_step)
            return
        rows = self.nstep.push(*one_step, transition.ended)
        if self.mirror is not None:
            obs, action, ret, nxt, term = mirrored_transitions(*rows[:5], self.mirror)
            boot = np.concatenate((rows.bootstrap_observations, rows.bootstrap_observations * self.mirror[0]))
            self.buffer.add(obs, action, ret, nxt, term, boot, np.concatenate((rows.discounts, rows.discounts)))
        else:
            self.buffer.add(*rows)

    def learn(self) -> None:
        """Once the warm-up is over: ``updates_per_step`` sampled minibatches, one update each (eqs. 18-23).
        (With n-step returns D is still empty for the first n - 1 vector steps of a run without warm-up.)"""
        if self.state.step - self.state.attempt_start >= self.tc.learning_starts and len(self.buffer):
            if self.tuner is None:
                self._update()
            else:
                self.tuner.run(self.updates_per_step, self._update)

    def _update(self) -> None:
        for batch in self.buffer.sample_many(self.updates_per_step, self.cfg.agent.batch_size):
            self.state.metrics = self.agent.update(batch)
            self.loop_times.updates += 1

    # ---- periodic work ---------------------------------------------------------------------------------------

    def periodic(self) -> None:
        """Log, validate and checkpoint, each when its next trigger step (kept in the loop state) is reached."""
        if self._due("log"):
            self.log()
        if self._due("eval"):
            self.validate()
        if self._due("checkpoint"):
            self.save(f"step_{self.state.step:09d}.pt")
            self.save("latest.pt", with_resume_state=True)

    def _due(self, job: str) -> bool:
        due = self.state.step >= self.state.next_due[job]
        if due:
            self.state.next_due[job] += self.intervals[job]
        return due

    def log(self) -> None:
        """Scalars to TensorBoard and the progress line: the only host syncs of the loop."""
        s, tc, w = self.state, self.tc, self.writer
        now = time.perf_counter()
        sps = (s.step - self._last_log[1]) / max(now - self._last_log[0], 1e-9)
        self._last_log = (now, s.step)
        fields = {"episodes": str(s.episodes), "steps/s": f"{sps:.0f}"}
        w.add_scalar("charts/SPS", sps, s.step)
        w.add_scalar("charts/episodes", s.episodes, s.step)
        if s.recent_returns:
            w.add_scalar("charts/episodic_return", float(np.mean(s.recent_returns)), s.step)
            w.add_scalar("charts/episodic_length", float(np.mean(s.recent_lengths)), s.step)
            fields["return"] = f"{np.mean(s.recent_returns):.2f}"
            s.recent_returns, s.recent_lengths = [], []
        if len(s.recent_success) == tc.success_window:  # the rolling rate exists once its window is full
            rate = float(np.mean(s.recent_success))
            w.add_scalar("charts/success_rate", rate, s.step)
            fields["success"] = f"{rate:.2f}"
        w.add_scalar("charts/noise_scale", float(np.abs(s.exploration).mean()), s.step)
        if self.tuner is not None:
            w.add_scalar("charts/torch_threads", self.tuner.current, s.step)
            fields["threads"] = str(self.tuner.current)
        if s.metrics is not None:
            bad_metric = _first_non_finite(s.metrics)
            if bad_metric is not None:
                raise NumericalFault(
                    f"non-finite {bad_metric[0]} ({bad_metric[1]}) at step {s.step}: training "
                    f"stopped; {self._last_good_text()}"
                )
            values = {name: float(value) for name, value in zip(s.metrics._fields, s.metrics)}
            for name, value in values.items():
                w.add_scalar(f"losses/{name}", value, s.step)
            fields["critic"] = f"{values['critic_loss']:.3g}"
        self.progress.report(s.step, tc.total_steps, fields)

    def validate(self) -> None:
        """Fly the current policy from the validation starts; keep it as best.pt if it replaces the best
        (:func:`replaces_best`)."""
        s = self.state
        results, summary = self.validation(self.tc.eval_episodes, record=4)
        self._last_validation = (s.step, summary)
        self.writer.add_scalar("eval/mean_return", summary["mean_return"], s.step)
        for key in ("success_rate", "time_ratio_mean", *COMMAND_SCALARS):
            if summary.get(key) is not None:  # no mean time ratio while no validation flight succeeds
                self.writer.add_scalar(f"eval/{key}", summary[key], s.step)
        if self.task.is_uav:
            self.figures.draw(
                self.writer, "eval/trajectories", s.step, self.task.name, self.task.params, results.trajectories
            )
        at_stop = counts_toward_stop(
            self.tc, score_of(summary), summary.get("time_ratio_mean"), summary.get("command_rate_mean")
        )
        s.passes_at_stop_score = s.passes_at_stop_score + 1 if at_stop else 0
        self._keep_if_best(summary)
        if within_stop_limits(self.tc, summary.get("time_ratio_mean"), summary.get("command_rate_mean")):
            score = score_of(summary)
            s.attempt_best_score = score if s.attempt_best_score is None else max(s.attempt_best_score, score)
        if restart_due(self.tc, s):
            self.restart()

    def restart(self) -> None:
        """The restart rule (``train.restart_below``): a fresh member from here on, seeded from (seed, attempt):
        new networks, targets and optimizer state (T1.2), an empty replay buffer (T1.1), new noise and warm-up.
        The envs fly on; best.pt and the stop rule's score carry over (every attempt flies the same validation
        starts)."""
        s, cfg = self.state, self.cfg
        best = "none" if s.attempt_best_score is None else f"{s.attempt_best_score:.3f}"
        print(
            f"restart {s.attempt + 1} of {self.tc.max_restarts} at step {s.step}: best validation score {best} of "
            f"this attempt (passes within the stop rule's limits) < train.restart_below={self.tc.restart_below} "
            f"after {s.step - s.attempt_start} transitions",
            flush=True,
        )
        s.attempt += 1
        s.attempt_start, s.attempt_best_score, s.passes_at_stop_score = s.step, None, 0
        streams = SeedStreams.of(cfg.seed, s.attempt)
        torch.manual_seed(streams.agent)
        self._new_member(streams)
        self._last_validation = None  # it flew the weights just dropped
        self.writer.add_scalar("charts/attempt", s.attempt, s.step)

    def _new_member(self, streams: SeedStreams) -> None:
        """What one member learns with, from ``streams``: the replay buffer (T1.1), the n-step collector, the
        agent (T1.2: networks, targets, optimizers), the exploration noise and the warm-up's generator."""
        cfg = self.cfg
        self.buffer = make_buffer(cfg.agent, self.obs_dim, self.action_dim, self.device, streams.agent)
        self.nstep = make_nstep(cfg.agent, self.tc.num_envs, self.obs_dim, self.action_dim)
        self.agent = make_agent(cfg.agent, self.obs_dim, self.action_dim, self.device, streams.agent, self.task.mirror)
        self.noise = make_noise(cfg.agent, self.tc.num_envs, self.action_dim, self.task.dt, streams.noise)
        self.warmup_rng = np.random.default_rng(streams.warmup)

    def _keep_if_best(self, summary: dict[str, Any]) -> bool:
        s = self.state
        score, ratio, rate = score_of(summary), summary.get("time_ratio_mean"), summary.get("command_rate_mean")
        tc = self.tc
        if not replaces_best(
            score,
            ratio,
            s.best_score,
            s.best_time_ratio,
            tc.prefer_shorter_flights,
            rate,
            s.best_command_rate,
            tc.max_command_rate,
        ):
            return False
        s.best_score, s.best_time_ratio, s.best_command_rate = score, ratio, rate
        self.save("best.pt")
        return True

    def validation(self, episodes: int, record: int) -> tuple[EpisodeResults, dict[str, Any]]:
        seed = self.cfg.seed + self.cfg.eval.validation_seed_offset
        results = run_episodes(self.policy(), self.task, episodes, seed, self.cfg.eval.num_envs, record)
        return results, summarize(results, self._validation_time_ratio(results))

    def _validation_time_ratio(self, results: EpisodeResults) -> Optional[np.ndarray]:
        """Each validation flight's time over its start's optimum; the optimum is computed once a run (every
        pass flies the same starts), again only if the starts differ."""
        if results.start_states is None or results.targets is None:
            return None
        cached = self._validation_optimum
        if cached is None or not (
            np.array_equal(cached[0], results.start_states) and np.array_equal(cached[1], results.targets)
        ):
            best = self.task.min_time(results.start_states, results.targets)
            if best is None:
                return None
            cached = self._validation_optimum = (results.start_states, results.targets, best)
        return steps_over_optimum(results.steps, self.task.dt, cached[2])

    def policy(self) -> Policy:
        """The current deterministic policy a = mu(s) (eq. 25) on raw observations."""
        return Policy(self.agent.actor, self.scale_obs, self.action_low, self.action_high)

    # ---- saving and loading ----------------------------------------------------------------------------------

    def state_dict(self, with_resume_state: bool = True) -> dict[str, Any]:
        """A checkpoint: the policy (what :func:`~ddpg_uav.policy.load_policy` reads), the agent, the config, the
        network shape and progress; ``with_resume_state`` adds everything else an exact resume needs."""
        s = self.state
        payload: dict[str, Any] = {
            "policy": policy_payload(
                self.agent.actor, self.plain_cfg["agent"], self.scale_obs, self.action_space, self.plain_cfg["task"]
            ),
            "agent": self.agent.state_dict(),
            "config": self.plain_cfg,
            "shape": task_shape(self.task.name, self.obs_dim, self.action_dim, self.cfg.agent.hidden_sizes),
            "progress": {
                "step": s.step,
                "episode": s.episodes,
                "best_eval_score": s.best_score,
                "best_eval_time_ratio": s.best_time_ratio,
                "best_eval_command_rate": s.best_command_rate,
                "passes_at_stop_score": s.passes_at_stop_score,
                "attempt": s.attempt,
                "attempt_start_step": s.attempt_start,
                "attempt_best_eval_score": s.attempt_best_score,
                "wall_time_s": self.wall_time(),
                "loop_time_s": self.loop_times.state_dict(),
            },
        }
        if with_resume_state:
            env = self.envs.unwrapped
            payload["resume"] = {
                "buffer": self.buffer.state_dict() if self.tc.save_buffer else None,
                "noise": self.noise.state_dict(),
                "warmup_rng": dict(self.warmup_rng.bit_generator.state),
                "torch_rng": torch.get_rng_state(),
                "env": env.state_dict() if hasattr(env, "state_dict") else None,
                "nstep": None if self.nstep is None else self.nstep.state_dict(),
                **s.state_dict(),
            }
        return payload

    def load_state_dict(self, data: dict[str, Any], source: Optional[Path] = None) -> None:
        """Continue from a checkpoint taken by :meth:`state_dict` (a ``latest.pt``); refuses (one line) one of
        another config (:data:`~ddpg_uav.resume.RESUMABLE_KEYS` aside) or another network shape."""
        source = Path(source) if source is not None else self.run_dir
        check_same_run(data["config"], self.plain_cfg, source)
        check_compatible(
            data,
            self.obs_dim,
            self.action_dim,
            self.cfg.agent.hidden_sizes,
            self.task.name,
            source=f"checkpoint {source}/checkpoints/latest.pt",
        )
        saved, progress = _upgraded(data["resume"]), data["progress"]
        self.agent.load_state_dict(data["agent"])
        if saved["buffer"] is not None:
            self.buffer.load_state_dict(saved["buffer"])
        else:
            warnings.warn(
                "the checkpoint holds no replay buffer (train.save_buffer=false): the resumed run starts "
                "with an empty buffer and will not match an uninterrupted run",
                ResumeNotExactWarning,
                stacklevel=3,
            )
        self.noise.load_state_dict(saved["noise"])
        self.warmup_rng.bit_generator.state = saved["warmup_rng"]
        torch.set_rng_state(saved["torch_rng"])
        self.state.load_state_dict(saved, progress, self.device)
        if self.nstep is not None:
            self.nstep.load_state_dict(saved["nstep"])
        self._load_env_state(saved["env"])
        self.prior_wall = float(progress.get("wall_time_s", 0.0))
        self.loop_times.load_state_dict(progress.get("loop_time_s"), self.state.step)
        self.last_good = (source / "checkpoints" / "latest.pt", self.state.step)
        self.resumed = True
        print(f"resuming {self.run_dir} at step {self.state.step} (episode {self.state.episodes})", flush=True)

    def _load_env_state(self, env_state: Optional[dict[str, Any]]) -> None:
        env = self.envs.unwrapped
        if env_state is not None and hasattr(env, "load_state_dict"):
            env.load_state_dict(env_state)
            return
        # a generic Gymnasium env: its internals are not plain data, so every env restarts its episode
        warnings.warn(
            "task=gym: the env's internal state cannot be saved, so every env restarts its episode "
            "and the resumed run will not match an uninterrupted run",
            ResumeNotExactWarning,
            stacklevel=4,
        )
        s = self.state
        reseed = int(np.random.SeedSequence([self.seeds.env, s.step]).generate_state(1)[0])
        s.obs, _ = self.envs.reset(seed=reseed)
        s.episode_return[:] = 0.0
        s.episode_length[:] = 0
        self.noise.reset()
        if self.nstep is not None:
            self.nstep.clear()  # the pending decisions belong to the episodes just dropped

    def save(self, name: str, with_resume_state: bool = False) -> Path:
        """Write checkpoints/<name>; never from non-finite weights, so latest.pt stays the last good one."""
        path, step = self.ckpt_dir / name, self.state.step
        bad = _non_finite_weights(self.agent)
        bad_metric = _first_non_finite(self.state.metrics)
        if bad is not None or bad_metric is not None:
            quantity = bad or (f"{bad_metric[0]} ({bad_metric[1]})" if bad_metric else "")
            raise NumericalFault(
                f"non-finite {quantity} at step {step}: training stopped, {name} not written; {self._last_good_text()}"
            )
        try:
            save_checkpoint(self.state_dict(with_resume_state), path)
        except OSError as err:
            raise RunDirError(
                f"cannot write checkpoint {path} at step {step}: {err.strerror or err}; {self._last_good_text()}"
            ) from None
        if with_resume_state:
            self.last_good = (path, step)
        return path

    def _last_good_text(self) -> str:
        path, step = self.last_good
        if path is None:
            return "no checkpoint was written yet"
        return f"the last good checkpoint is {path} (step {step}); resume with: {resume_hint(self.cfg, self.run_dir)}"

    # ---- start and end ---------------------------------------------------------------------------------------

    def wall_time(self) -> float:
        """Seconds this run has trained, over all its sessions."""
        return self.prior_wall + time.perf_counter() - self.started

    def _open_outputs(self) -> None:
        self.writer = make_writer(self.run_dir, self.state.step + 1 if self.resumed else None)
        self.figures = FigureRenderer(background=self.task.is_uav and background_possible())
        if not self.resumed:
            self.writer.add_text("hyperparameters", _hparams_text(self.plain_cfg))
        self._last_log = (time.perf_counter(), self.state.step)
        self.progress = _Progress(
            self.tc.total_steps, self.tc.progress, initial=min(self.state.step, self.tc.total_steps)
        )

    def close(self) -> None:
        failing = sys.exc_info()[1] is not None  # closing on the way out of an error: that error is the one to tell
        if hasattr(self, "progress"):
            self.progress.close()
        if hasattr(self, "writer"):
            try:
                if hasattr(self, "figures"):
                    self.figures.close(self.writer)
            finally:
                try:
                    self.writer.close()
                except OSError as err:  # its last flush, on a full disk
                    if not failing:
                        raise RunDirError(
                            f"cannot write TensorBoard events in {self.run_dir}: {err.strerror or err}"
                        ) from None
        self.envs.close()

    def finish(self) -> TrainSummary:
        """The final validation (best.pt if it replaces the best: :func:`replaces_best`), then two reports on the
        same test starts: eval/final/ for the policy the loop ended with, eval/ for best.pt (what ``make eval
        RUN=<run>`` and ``load_policy(<run>)`` give a user). eval/metrics.json is written last: it means "finished"."""
        s = self.state
        # best.pt is chosen on validation starts only; the test starts below never take part in the choice.
        # A loop that ended on a validation step (a stop score, a budget that is a multiple of eval_every)
        # flew these starts with these same weights a moment ago: the same episodes, not flown twice.
        if self._last_validation is not None and self._last_validation[0] == s.step:
            validation = self._last_validation[1]
        else:
            _, validation = self.validation(self.tc.eval_episodes, record=0)
        best_is_final = self._keep_if_best(validation)
        wall = self.wall_time()
        extra = {
            "train_steps": s.step,
            "train_episodes": s.episodes,
            "train_wall_time_s": wall,
            "train_loop_time_s": self.loop_times.as_dict(),
            # None without a stop rule; False: the budget ran out first (closing_lines says so)
            "reached_stop_score": (
                None
                if self.tc.stop_at_success is None
                else reached_stop_score(self.tc, s.best_score, s.passes_at_stop_score)
            ),
            **{key: getattr(self.tc, key) for key in STOP_RULE_KEYS},
            "best_validation_score": s.best_score,
            "restarts": s.attempt,
        }
        try:
            final_results = test_episodes(self.policy(), self.cfg, self.task)
            final_dir = self.run_dir / FINAL_POLICY_METRICS.parent
            final_metrics = labelled_report(
                final_results, self.ckpt_dir / "latest.pt", "final", self.cfg, final_dir, extra, self.task
            )
            final_figure = final_dir / figure_name(self.task)
            # best.pt just written from the final weights flies the same episodes: no second test run
            best_results = (
                final_results
                if best_is_final
                else test_episodes(load_policy(self.ckpt_dir / "best.pt"), self.cfg, self.task)
            )
            best_metrics = labelled_report(
                best_results,
                self.ckpt_dir / "best.pt",
                "best",
                self.cfg,
                self.run_dir / FINAL_METRICS.parent,
                {**extra, "final_policy": headline(final_metrics)},
                self.task,
                figure_of_same_results=final_figure if best_is_final else None,
            )
        except OSError as err:
            raise RunDirError(
                f"cannot write the evaluation report in {self.run_dir / 'eval'}: "
                f"{err.strerror or err}; {self._last_good_text()}"
            ) from None
        for prefix, report in (("eval/final_", final_metrics), ("eval/best_", best_metrics)):
            self.writer.add_scalar(f"{prefix}mean_return", report["mean_return"], s.step)
            if "success_rate" in report:
                self.writer.add_scalar(f"{prefix}success_rate", report["success_rate"], s.step)
        rolling = float(np.mean(s.recent_success)) if s.recent_success else None
        return TrainSummary(self.run_dir, s.step, s.episodes, wall, rolling, s.best_score, best_metrics, final_metrics)


def _upgraded(saved: dict[str, Any]) -> dict[str, Any]:
    """A ``resume`` section in today's layout; checkpoints written before the noise saved itself kept its state
    and generator under two keys of their own."""
    if "noise" in saved:
        return saved
    return {**saved, "noise": {"state": saved["noise_state"], "rng": saved["noise_rng"]}}


# ---- reports -----------------------------------------------------------------------------------------------


def test_episodes(policy: Policy, cfg: Config, task: Optional[Task] = None) -> EpisodeResults:
    """``policy`` flown from the run's held-out test starts (``seed + eval.seed_offset``)."""
    return run_episodes(
        policy,
        task if task is not None else cfg.task,
        cfg.eval.episodes,
        cfg.seed + cfg.eval.seed_offset,
        cfg.eval.num_envs,
        cfg.eval.figure_episodes,
    )


def labelled_report(
    results: EpisodeResults,
    checkpoint: Path,
    kind: str,
    cfg: Config,
    out_dir: Path,
    extra: dict[str, Any],
    task: Optional[Task] = None,
    figure_of_same_results: Optional[Path] = None,
) -> dict[str, Any]:
    """Write the test report of the policy saved as ``checkpoint`` into ``out_dir``, naming it (``write_report``
    says what ``figure_of_same_results`` is)."""
    label = {**report_label(checkpoint, kind), "seed": cfg.seed + cfg.eval.seed_offset}
    metrics, _ = write_report(
        out_dir, task if task is not None else cfg.task, results, {**label, **extra}, figure_of_same_results
    )
    return metrics


def _test_headline(metrics: dict[str, Any]) -> str:
    if "success_rate" in metrics:
        return f"success {metrics['success_rate']:.3f}"
    return f"mean return {metrics['mean_return']:.2f}"


def _missed_stop_text(metrics: dict[str, Any]) -> str:
    best = metrics.get("best_validation_score")
    rule = ", ".join(f"train.{key}={metrics[key]}" for key in STOP_RULE_KEYS if metrics.get(key) is not None)
    return (
        f"stop score NOT reached: the budget ran out before a validation pass met {rule} (best validation "
        f"score {'none' if best is None else f'{best:.3f}'}; best.pt holds the best pass)\n"
    )


def closing_lines(summary: TrainSummary) -> str:
    """What a finished run prints: both test reports, each named, and the commands that read the run."""
    m, f = summary.metrics, summary.final_metrics
    return (
        f"done: {summary.steps} steps, {summary.episodes} episodes in {summary.wall_time_s:.0f} s\n"
        + (_missed_stop_text(m) if m.get("reached_stop_score") is False else "")
        + (f"restarts: {m['restarts']} (train.restart_below: each a fresh agent)\n" if m.get("restarts") else "")
        + (f"{loop_times_text(m['train_loop_time_s'])}\n" if "train_loop_time_s" in m else "")
        + f"test of checkpoints/best.pt (what make eval RUN=<run> loads): {_test_headline(m)} over "
        f"{m['episodes']} episodes -> {summary.run_dir / FINAL_METRICS}\n"
        f"test of the final policy (latest.pt): {_test_headline(f)} -> "
        f"{summary.run_dir / FINAL_POLICY_METRICS}\n"
        f"run dir: {summary.run_dir}\nevaluate: make eval RUN={shlex.quote(str(summary.run_dir))}\n"
        "tensorboard: make tensorboard"
    )


# ---- train() -----------------------------------------------------------------------------------------------


def finished_summary(resumed: dict[str, Any], tc: TrainConfig, run_dir: Path) -> Optional[TrainSummary]:
    """The summary of a run that has nothing left to do (budget spent and its final evaluation written at that
    step), else None. A run stopped during its final evaluation is not finished: the resume redoes it."""
    progress = resumed["progress"]
    step, episodes = int(progress["step"]), int(progress["episode"])
    limit = tc.max_episodes if tc.max_episodes is not None else np.inf
    stopped = reached_stop_score(tc, progress["best_eval_score"], int(progress.get("passes_at_stop_score", 0)))
    if step < tc.total_steps and episodes < limit and not stopped:
        return None
    try:
        metrics = json.loads((run_dir / FINAL_METRICS).read_text())
        final_metrics = json.loads((run_dir / FINAL_POLICY_METRICS).read_text())
    except (OSError, ValueError):
        return None
    if metrics.get("train_steps") != step or final_metrics.get("train_steps") != step:
        return None
    print(
        f"run {run_dir} already finished at step {step}: nothing to do (raise train.total_steps to train longer)",
        flush=True,
    )
    success = resumed["resume"]["recent_success"]
    return TrainSummary(
        run_dir,
        step,
        episodes,
        float(metrics.get("train_wall_time_s", 0.0)),
        float(np.mean(success)) if success else None,
        progress["best_eval_score"],
        metrics,
        final_metrics,
    )


@contextlib.contextmanager
def torch_settings_restored() -> Iterator[None]:
    """Puts back torch's thread count and subnormal flushing as they were on entry, however the block ends."""
    threads, flush = torch.get_num_threads(), flush_denormal_enabled()
    try:
        yield
    finally:
        torch.set_num_threads(threads)
        torch.set_flush_denormal(flush)


def _restoring_torch_settings(fn: Callable[[Config, Path], TrainSummary]) -> Callable[[Config, Path], TrainSummary]:
    """``train`` sets torch's thread count and subnormal flushing for its run (``train.torch_threads``,
    ``train.flush_denormal``); this puts back the caller's on the way out, however the run ends."""

    @functools.wraps(fn)
    def wrapper(cfg: Config, run_dir: Path) -> TrainSummary:
        with torch_settings_restored():
            return fn(cfg, run_dir)

    return wrapper


@_restoring_torch_settings
def train(cfg: Config, run_dir: Path) -> TrainSummary:
    """Train ``cfg`` into ``run_dir`` (:class:`Trainer`); with ``cfg.train.resume`` set, continue the run saved in
    ``<resume>/checkpoints/latest.pt`` (normally ``run_dir`` itself) exactly where it stopped; a run whose final
    evaluation is already written does nothing.

    Raises :class:`~ddpg_uav.errors.TrainingInterrupted` (SIGINT/SIGTERM, after writing latest.pt),
    :class:`~ddpg_uav.errors.NumericalFault`, :class:`~ddpg_uav.errors.RunDirError`,
    :class:`~ddpg_uav.errors.ConfigError` / :class:`~ddpg_uav.errors.CheckpointError` (a resume that does not fit).
    """
    started = time.perf_counter()
    check_env_id(cfg.task)
    check_writable(run_dir)
    refuse_links(run_dir)  # a run never writes through a link planted in its dir
    stale = remove_stale_temporaries(run_dir)
    if stale:
        print(f"removed {len(stale)} temporary file(s) a cut-short write left in {run_dir}", flush=True)
    if cfg.train.resume:
        data = load_resume_checkpoint(cfg.train.resume)
        finished = finished_summary(data, cfg.train, run_dir)
        if finished is not None:
            return finished
        trainer = Trainer(cfg, run_dir, started)
        with restoring_from(Path(cfg.train.resume) / FINAL_CHECKPOINT):  # a hand-edited latest.pt: one line
            trainer.load_state_dict(data, source=Path(cfg.train.resume))
    else:
        if not cfg.train.save_buffer:  # a resume says it once, in load_state_dict
            warnings.warn(
                "train.save_buffer=false: checkpoints leave out the replay buffer, so a resumed run will "
                "not match an uninterrupted run",
                ResumeNotExactWarning,
                stacklevel=3,
            )
        trainer = Trainer(cfg, run_dir, started)
    return trainer.run()
