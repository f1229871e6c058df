"""A training run's parts and how they save themselves: :class:`TrainingRun` builds the envs, the learners
(replay buffer, agent, noise) and the loop state from a config, and writes and reads the checkpoint that holds
them all; :class:`~ddpg_uav.training.loop.Trainer` runs Table 1's loop over them.

A checkpoint (:meth:`TrainingRun.state_dict`) is the policy (what :func:`~ddpg_uav.policies.load_policy` reads),
the agent, the config, the network shape and the progress; ``latest.pt`` adds everything an exact resume needs:
the replay buffer, the noise process and every generator state, the envs' full state and the loop's variables.
A checkpoint is never written from non-finite weights, so ``latest.pt`` stays the last good one.
"""

from __future__ import annotations

import shlex
import time
import warnings
from pathlib import Path
from typing import Any, Optional, TypeVar

import numpy as np
import torch

from ddpg_uav.agent.ddpg import DDPG, UpdateMetrics, resolve_device
from ddpg_uav.agent.fast.threads import ThreadChoice, ThreadTuner, update_flops
from ddpg_uav.agent.scaling import ActionScaler
from ddpg_uav.config import Config, config_from_plain, to_plain
from ddpg_uav.errors import NumericalFault, ResumeNotExactWarning, RunDirError
from ddpg_uav.policies import ObservationScaler, Policy, policy_payload
from ddpg_uav.reference.climb_times import REFERENCE_FILE
from ddpg_uav.tasks import Task
from ddpg_uav.training.checkpoint import check_compatible, restoring_from, save_checkpoint, task_shape
from ddpg_uav.training.factories import box, make_agent, make_buffer, make_envs, make_noise, make_nstep, make_threads
from ddpg_uav.training.layout import FINAL_CHECKPOINT
from ddpg_uav.training.phase_times import LoopTimes
from ddpg_uav.training.resume import check_same_run, load_resume_checkpoint
from ddpg_uav.training.state import LoopState, SeedStreams

Self = TypeVar("Self", bound="TrainingRun")


class TrainingRun:
    """The envs, one member's learners (buffer, n-step collector, agent, noise, warm-up generator), the loop
    state and the run's bookkeeping, built from ``cfg``; saved and restored whole."""

    def __init__(self, cfg: Config, run_dir: Path, started: Optional[float] = None) -> None:
        self.started = time.perf_counter() if started is None else started
        self.cfg, self.run_dir, self.tc = cfg, Path(run_dir), cfg.train
        # the 3-D tasks' reference time of each validation and test start, solved once (reference/climb_times.py)
        self.task = Task.from_config(cfg.task, reference_file=self.run_dir / REFERENCE_FILE)
        torch.set_flush_denormal(self.tc.flush_denormal)  # a no-op (False) on CPUs without FTZ/DAZ
        self.device = resolve_device(cfg.device)
        self.seeds = SeedStreams.of(cfg.seed)
        torch.manual_seed(self.seeds.agent)  # network initialisation; sampling uses the buffer's own generator
        self.envs = make_envs(self.task, self.tc.num_envs)
        obs_space = box(self.envs.single_observation_space, "observation")
        act_space = box(self.envs.single_action_space, "action")
        self.obs_dim, self.action_dim = int(np.prod(obs_space.shape)), int(np.prod(act_space.shape))
        self.update_cost = update_flops(self.obs_dim, self.action_dim, cfg.agent.hidden_sizes, cfg.agent.batch_size)
        self.threads, self.tuner = self._make_threads(self.update_cost)
        self.action_space = act_space
        self.scale_obs = ObservationScaler.for_space(obs_space, already_normalized=self.task.is_uav)
        self.action_low = np.asarray(act_space.low, np.float32)
        self.action_high = np.asarray(act_space.high, np.float32)
        self.to_env_action = ActionScaler(self.action_low, self.action_high)
        self._new_member(self.seeds)  # T1.1-2
        self._announce_products()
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

    @classmethod
    def from_checkpoint(
        cls: type[Self],
        source: Path | str,
        cfg: Optional[Config] = None,
        run_dir: Optional[Path] = None,
        data: Optional[dict[str, Any]] = None,
    ) -> Self:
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

    def _make_threads(self, update_cost: float) -> tuple[Optional[ThreadChoice], Optional[ThreadTuner]]:
        """torch's thread count for the update of this cost (``factories.make_threads``)."""
        return make_threads(self.tc, self.device, update_cost)

    def _announce_products(self) -> None:
        """Print the start line on the update's matrix kernels, where there is one."""
        products = self.agent.products_summary()
        if products is not None:
            print(products, flush=True)

    def _new_member(self, streams: SeedStreams) -> None:
        """What one member learns with, from ``streams``: the replay buffer (T1.1), the n-step collector, the
        agent (T1.2: networks, targets, optimizers), the exploration noise and the warm-up's generator."""
        cfg = self.cfg
        self.buffer = make_buffer(cfg.agent, self.obs_dim, self.action_dim, self.device, streams.agent)
        self.nstep = make_nstep(cfg.agent, self.tc.num_envs, self.obs_dim, self.action_dim)
        self.agent = make_agent(cfg.agent, self.obs_dim, self.action_dim, self.device, streams.agent, self.task.mirror)
        self.noise = make_noise(cfg.agent, self.tc.num_envs, self.action_dim, self.task.dt, streams.noise)
        self.warmup_rng = np.random.default_rng(streams.warmup)

    def policy(self) -> Policy:
        """The current deterministic policy a = mu(s) (eq. 25) on raw observations."""
        return Policy(self.agent.actor, self.scale_obs, self.action_low, self.action_high)

    def wall_time(self) -> float:
        """Seconds this run has trained, over all its sessions."""
        return self.prior_wall + time.perf_counter() - self.started

    def state_dict(self, with_resume_state: bool = True) -> dict[str, Any]:
        """A checkpoint: the policy (what :func:`~ddpg_uav.policies.load_policy` reads), the agent, the config, the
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
                **s.progress(),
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
        another config (:data:`~ddpg_uav.training.resume.RESUMABLE_KEYS` aside) or another network shape."""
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
        saved, progress = upgraded(data["resume"]), data["progress"]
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
        bad = non_finite_weights(self.agent)
        bad_metric = first_non_finite(self.state.metrics)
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


def resume_hint(cfg: Config, run_dir: Path) -> str:
    """The command that resumes the run, quoted for a shell (a run dir with a space in it included)."""
    return f'make train TASK={Task.from_config(cfg.task).name} ARGS="train.resume={shlex.quote(str(run_dir))}"'


def first_non_finite(metrics: Optional[UpdateMetrics]) -> Optional[tuple[str, float]]:
    if metrics is None:
        return None
    for name, value in zip(metrics._fields, metrics):
        number = float(value)
        if not np.isfinite(number):
            return name, number
    return None


def non_finite_weights(agent: DDPG) -> Optional[str]:
    """The name of the first network holding a non-finite parameter or buffer, else None (checkpoint time only:
    one host sync per tensor)."""
    networks = agent.state_dict()
    for name in ("actor", "critic", "actor_target", "critic_target"):
        for tensor in networks[name].values():
            if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
                return f"{name} weights"
    return None


def upgraded(saved: dict[str, Any]) -> dict[str, Any]:
    """A ``resume`` section in today's layout; checkpoints written before the noise saved itself kept its state
    and generator under two keys of their own."""
    if "noise" in saved:
        return saved
    return {**saved, "noise": {"state": saved["noise_state"], "rng": saved["noise_rng"]}}
