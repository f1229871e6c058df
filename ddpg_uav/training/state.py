"""What a training run carries: the loop's variables (:class:`LoopState`), one vector step's transitions, the
random streams of a seed, and the summary a finished run returns."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, Optional

import numpy as np
import torch

from ddpg_uav.agent.ddpg import UpdateMetrics
from ddpg_uav.config import TrainConfig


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
    ``ended`` (terminated or truncated) closes each env's pending n-step returns (``agent.extras.n_steps``)."""

    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray
    ended: np.ndarray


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
    best_command_rate: Optional[float] = None  # best.pt's validation command rate [1/s] (stop_rules.command_rate_of)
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

    def progress(self) -> dict[str, Any]:
        """The counters and the stop, best.pt and restart rules' records, as a checkpoint's ``progress`` holds them
        (every checkpoint, best.pt included)."""
        return {
            "step": self.step,
            "episode": self.episodes,
            "best_eval_score": self.best_score,
            "best_eval_time_ratio": self.best_time_ratio,
            "best_eval_command_rate": self.best_command_rate,
            "passes_at_stop_score": self.passes_at_stop_score,
            "attempt": self.attempt,
            "attempt_start_step": self.attempt_start,
            "attempt_best_eval_score": self.attempt_best_score,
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


def true_next_observations(next_obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
    """s' of every transition under same-step autoreset: the returned obs, except where an episode ended,
    where the env's reset obs is replaced by the real final one (``info["final_obs"]``)."""
    ended = info.get("_final_obs")
    if ended is None or not np.any(ended):
        return next_obs
    real = np.array(next_obs, copy=True)
    real[ended] = np.stack(list(info["final_obs"][ended]))
    return real
