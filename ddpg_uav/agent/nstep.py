"""n-step returns for the replay buffer (``agent.extras.n_steps``): each vector step's one-step transitions, per env,
into transitions that bootstrap n decisions later.

For a transition s_t, a_t the collector stores the first reward's next state s_{t+1} as usual (CAPS's temporal
term compares consecutive decisions) and, for eq. (18)'s target, the discounted sum of the next m rewards, the
state m decisions on and its discount:

    R_t = sum_{k<m} gamma^k r_{t+k},   s_boot = s_{t+m},   discount = gamma^m,   m = min(n, decisions left)

so that y = R_t + gamma^m (1 - terminated(s_{t+m})) Q'(s_{t+m}, mu'(s_{t+m})) (Sutton and Barto 2018, eq. 7.1;
the n-step DDPG of D4PG, Barth-Maron et al. 2018, and Stable-Baselines3's ``n_steps``). m is n except at the end
of an episode, where every transition still pending is flushed with the decisions it has: a terminal end does not
bootstrap, a truncated one (the time limit) bootstraps from the final state with gamma^m. Like D4PG and SB3 the
returns are uncorrected: rewards from the exploring behaviour policy enter the target as they were collected.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch

__all__ = ["NStepBatch", "NStepCollector"]


class NStepBatch(NamedTuple):
    """n-step transitions ready for ``ReplayBuffer.add``: (N, obs_dim), (N, action_dim), (N,), (N, obs_dim),
    (N,), (N, obs_dim), (N,)."""

    observations: np.ndarray
    actions: np.ndarray
    returns: np.ndarray
    next_observations: np.ndarray
    terminated: np.ndarray
    bootstrap_observations: np.ndarray
    discounts: np.ndarray


class NStepCollector:
    """Per env, the last ``n - 1`` decisions whose n-step return is not complete yet; :meth:`push` adds one
    vector step and returns what completed.

    Args:
        n: decisions per return (n = 1 gives the one-step transitions with discount gamma).
        gamma: the discount of eq. (18).
        num_envs, obs_dim, action_dim: the vector env's sizes.
    """

    def __init__(self, n: int, gamma: float, num_envs: int, obs_dim: int, action_dim: int) -> None:
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        self.n, self.gamma = int(n), float(gamma)
        self.num_envs, self.obs_dim, self.action_dim = int(num_envs), int(obs_dim), int(action_dim)
        self._obs = np.zeros((num_envs, n, obs_dim), dtype=np.float32)
        self._next = np.zeros((num_envs, n, obs_dim), dtype=np.float32)  # each pending decision's s_{t+1}
        self._act = np.zeros((num_envs, n, action_dim), dtype=np.float32)
        self._rew = np.zeros((num_envs, n), dtype=np.float64)
        self._count = np.zeros(num_envs, dtype=np.int64)
        self._powers = self.gamma ** np.arange(n + 1, dtype=np.float64)
        # suffix[k, j] = gamma^(k - j) for k >= j: rewards (., n) @ suffix gives each entry j's return to the end
        k, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        self._suffix = np.where(k >= j, self.gamma ** np.maximum(k - j, 0), 0.0)

    @property
    def pending(self) -> int:
        """Decisions held back, over all envs (stored once their return completes or their episode ends)."""
        return int(self._count.sum())

    def push(
        self,
        observations: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_observations: np.ndarray,
        terminated: np.ndarray,
        ended: np.ndarray,
    ) -> NStepBatch:
        """Add one vector step (each env's s_t, a_t, r_t, s_{t+1}, terminated, terminated-or-truncated) and return
        the transitions it completed: every env's oldest pending decision once it has n rewards, then, for the
        envs whose episode ended, every decision still pending, oldest first."""
        e = np.arange(self.num_envs)
        at = self._count
        self._obs[e, at] = observations
        self._next[e, at] = next_observations
        self._act[e, at] = actions
        self._rew[e, at] = rewards
        self._count += 1
        terminated = np.asarray(terminated, dtype=bool)
        ended = np.asarray(ended, dtype=bool)
        parts = [self._completed(terminated, next_observations), self._flushed(ended, terminated, next_observations)]
        self._count[ended] = 0
        return self._concat([part for part in parts if part is not None])

    def _completed(self, terminated: np.ndarray, next_observations: np.ndarray) -> NStepBatch | None:
        """Every env's oldest pending decision once it has n rewards (then dropped from the pending ones)."""
        full = np.flatnonzero(self._count == self.n)
        if not full.size:
            return None
        batch = NStepBatch(
            self._obs[full, 0],
            self._act[full, 0],
            self._rew[full] @ self._powers[: self.n],
            self._next[full, 0],
            terminated[full],
            next_observations[full],
            np.full(full.size, self._powers[self.n]),
        )
        for buf in (self._obs, self._next, self._act, self._rew):
            buf[full, :-1] = buf[full, 1:]
        self._count[full] -= 1
        return batch

    def _flushed(self, ended: np.ndarray, terminated: np.ndarray, next_observations: np.ndarray) -> NStepBatch | None:
        """For the envs whose episode ended, every decision still pending, oldest first, with the rewards it has."""
        done = np.flatnonzero(ended & (self._count > 0))
        if not done.size:
            return None
        counts = self._count[done]
        pending = np.arange(self.n)[None, :] < counts[:, None]
        env_of, entry = np.nonzero(pending)  # (env, entry) pairs, in order
        rew = np.where(pending, self._rew[done], 0.0)
        returns = (rew @ self._suffix)[env_of, entry]
        src = done[env_of]
        return NStepBatch(
            self._obs[src, entry],
            self._act[src, entry],
            returns,
            self._next[src, entry],
            terminated[src],
            next_observations[src],
            self._powers[counts[env_of] - entry],
        )

    def _concat(self, parts: list[NStepBatch]) -> NStepBatch:
        if not parts:
            o, a = self.obs_dim, self.action_dim
            f32 = np.float32
            return NStepBatch(
                np.empty((0, o), f32),
                np.empty((0, a), f32),
                np.empty(0),
                np.empty((0, o), f32),
                np.empty(0, bool),
                np.empty((0, o), f32),
                np.empty(0),
            )
        if len(parts) == 1:
            return parts[0]
        return NStepBatch(*(np.concatenate(cols) for cols in zip(*parts)))

    def clear(self) -> None:
        """Drop every pending decision (their episodes were abandoned, not ended)."""
        self._count[:] = 0

    def state_dict(self) -> dict[str, Any]:
        """The pending decisions and sizes, tensors and plain numbers only (weights_only-loadable), so that a
        resumed run stores what the uninterrupted one would have."""
        return {
            "n": self.n,
            "gamma": self.gamma,
            "observations": torch.from_numpy(self._obs.copy()),
            "next_observations": torch.from_numpy(self._next.copy()),
            "actions": torch.from_numpy(self._act.copy()),
            "rewards": torch.from_numpy(self._rew.copy()),
            "count": torch.from_numpy(self._count.copy()),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a ``state_dict()``; n, gamma and the sizes must match."""
        if int(state["n"]) != self.n or float(state["gamma"]) != self.gamma:
            raise ValueError(
                f"n-step state is for n={state['n']}, gamma={state['gamma']}; this run has n={self.n}, "
                f"gamma={self.gamma}"
            )
        got = tuple(state["observations"].shape), tuple(state["actions"].shape)
        if got != (self._obs.shape, self._act.shape):
            raise ValueError(
                f"n-step state holds {got[0]} observations and {got[1]} actions; this run needs "
                f"{self._obs.shape} and {self._act.shape}"
            )
        self._obs[...] = np.asarray(state["observations"])
        self._next[...] = np.asarray(state["next_observations"])
        self._act[...] = np.asarray(state["actions"])
        self._rew[...] = np.asarray(state["rewards"])
        self._count[...] = np.asarray(state["count"])
