"""Experience replay buffer D = {[s, a, r, s']} (paper eq. 22), plus the `terminated` flag of each row.

One preallocated float32 tensor of shape (capacity, width) on the agent's device holds every transition as a
row [s | a | r | terminated | s'], so that memory is exactly capacity x transition size (``nbytes``), adding N
transitions is one or two slice copies, and sampling is one index tensor and one ``index_select``; the
fields of a ``ReplayBatch`` are column views of that one gathered block. With n-step returns (``agent.extras.n_steps``)
a row also holds the state its target bootstraps from and that bootstrap's discount: [... | s_boot | gamma^m].

Only `terminated` is stored, never `truncated`: a time-limit end must still bootstrap in the TD target
(PAPER-NOTES, "What the paper leaves open"), so the training loop passes ``terminated`` only.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch

__all__ = ["NStepReplayBatch", "ReplayBatch", "ReplayBuffer"]


class ReplayBatch(NamedTuple):
    """A sampled minibatch {[s, a, r, s']} (eq. 22) with terminations; float32 tensors on the buffer's device.

    Shapes: observations (B, obs_dim), actions (B, action_dim), rewards (B,), next_observations (B, obs_dim),
    terminations (B,) with 1.0 where the state eq. (18) bootstraps from is a true terminal state.

    A buffer made with ``n_step=True`` returns :class:`NStepReplayBatch` instead.
    """

    observations: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    next_observations: torch.Tensor
    terminations: torch.Tensor


class NStepReplayBatch(NamedTuple):
    """A ``ReplayBatch`` of n-step rows (``agent.extras.n_steps`` > 1, ``ddpg_uav.agent.nstep``): ``rewards`` holds each
    row's discounted sum of m rewards, ``bootstrap_observations`` (B, obs_dim) the state m decisions on, whose
    termination ``terminations`` flags, and ``discounts`` (B,) gamma^m; ``next_observations`` stays s_{t+1}."""

    observations: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    next_observations: torch.Tensor
    terminations: torch.Tensor
    bootstrap_observations: torch.Tensor
    discounts: torch.Tensor


def _make_generator(seed: int | torch.Generator, device: torch.device) -> torch.Generator:
    if isinstance(seed, torch.Generator):
        if seed.device.type != device.type:
            raise ValueError(f"generator must live on {device.type}, got a generator on {seed.device}")
        return seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an int or a torch.Generator, got {seed!r}")
    gen = torch.Generator(device=device)
    gen.manual_seed(int(seed))
    return gen


class ReplayBuffer:
    """Fixed-capacity ring of transitions (eq. 22) with uniform sampling from a seeded ``torch.Generator``.

    Args:
        capacity: number of transitions kept; the oldest are overwritten first.
        obs_dim, action_dim: sizes of s and a.
        device: where the storage lives (the agent's device), so sampled batches need no copy.
        seed: an int, or a ``torch.Generator`` on ``device``; the only source of sampling randomness.
        n_step: rows also hold a bootstrap state and its discount (n-step returns, ``NStepReplayBatch``).
    """

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        action_dim: int,
        device: torch.device | str,
        seed: int | torch.Generator,
        n_step: bool = False,
    ) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        if obs_dim < 1:
            raise ValueError(f"obs_dim must be >= 1, got {obs_dim}")
        if action_dim < 1:
            raise ValueError(f"action_dim must be >= 1, got {action_dim}")
        self.capacity = int(capacity)
        self.obs_dim = int(obs_dim)
        self.action_dim = int(action_dim)
        self.device = torch.device(device)
        self.generator = _make_generator(seed, self.device)
        o, a = self.obs_dim, self.action_dim
        self.n_step = bool(n_step)
        # Column layout of a row: [s | a | r | terminated | s'], and with n-step returns [... | s_boot | discount].
        self._a0, self._r, self._d, self._s1 = o, o + a, o + a + 1, o + a + 2
        self._boot, self._g = 2 * o + a + 2, 3 * o + a + 2
        self.width = 3 * o + a + 3 if self.n_step else 2 * o + a + 2
        # torch.empty: pages are only touched when written, so an unfilled 1e6 buffer costs little RSS.
        self._storage = torch.empty((self.capacity, self.width), dtype=torch.float32, device=self.device)
        self._pos = 0
        self._size = 0

    def __len__(self) -> int:
        return self._size

    @property
    def nbytes(self) -> int:
        """Bytes of the preallocated storage: capacity x (2 obs_dim + action_dim + 2) x 4 (with n-step returns
        capacity x (3 obs_dim + action_dim + 3) x 4)."""
        return self._storage.numel() * self._storage.element_size()

    @property
    def full(self) -> bool:
        return self._size == self.capacity

    def add(
        self,
        observations: np.ndarray | torch.Tensor,
        actions: np.ndarray | torch.Tensor,
        rewards: np.ndarray | torch.Tensor,
        next_observations: np.ndarray | torch.Tensor,
        terminated: np.ndarray | torch.Tensor,
        bootstrap_observations: np.ndarray | torch.Tensor | None = None,
        discounts: np.ndarray | torch.Tensor | None = None,
    ) -> None:
        """Store N transitions at once (one row per env).

        Shapes (N, obs_dim), (N, action_dim), (N,), (N, obs_dim), (N,), and in a buffer made with ``n_step``
        (N, obs_dim) and (N,) (required there, refused otherwise).

        ``next_observations`` is the observation each step reached (the env's ``final_obs``), not the reset
        observation; ``terminated`` excludes truncation so that time limits bootstrap.
        """
        parts = (observations, actions, rewards, terminated, next_observations)
        extra = self._checked_extra(parts, bootstrap_observations, discounts)
        if observations.shape[0] == 0:
            return
        self._write(self._rows(parts, extra))

    def _checked_extra(
        self,
        parts: tuple[np.ndarray | torch.Tensor, ...],
        bootstrap_observations: np.ndarray | torch.Tensor | None,
        discounts: np.ndarray | torch.Tensor | None,
    ) -> tuple[np.ndarray | torch.Tensor, ...]:
        """ValueError unless ``add``'s arguments have their shapes; the n-step columns, () for a one-step buffer."""
        if self.n_step != (bootstrap_observations is not None) or self.n_step != (discounts is not None):
            raise ValueError(
                "this buffer stores n-step rows: pass bootstrap_observations and discounts"
                if self.n_step
                else "bootstrap_observations and discounts need a buffer made with n_step=True"
            )
        observations, actions, rewards, terminated, next_observations = parts
        n = observations.shape[0]
        o, a = self.obs_dim, self.action_dim
        if tuple(observations.shape) != (n, o) or tuple(next_observations.shape) != (n, o):
            raise ValueError(
                f"observations and next_observations must have shape ({n}, {o}), "
                f"got {tuple(observations.shape)} and {tuple(next_observations.shape)}"
            )
        if tuple(actions.shape) != (n, a):
            raise ValueError(f"actions must have shape ({n}, {a}), got {tuple(actions.shape)}")
        if tuple(rewards.shape) != (n,) or tuple(terminated.shape) != (n,):
            raise ValueError(
                f"rewards and terminated must have shape ({n},), "
                f"got {tuple(rewards.shape)} and {tuple(terminated.shape)}"
            )
        if bootstrap_observations is None or discounts is None:
            return ()
        if tuple(bootstrap_observations.shape) != (n, o) or tuple(discounts.shape) != (n,):
            raise ValueError(
                f"bootstrap_observations and discounts must have shape ({n}, {o}) and ({n},), "
                f"got {tuple(bootstrap_observations.shape)} and {tuple(discounts.shape)}"
            )
        return bootstrap_observations, discounts

    def _rows(
        self, parts: tuple[np.ndarray | torch.Tensor, ...], extra: tuple[np.ndarray | torch.Tensor, ...]
    ) -> torch.Tensor:
        """The rows [s | a | r | terminated | s' (| s_boot | discount)] of ``add``'s (s, a, r, terminated, s')."""
        o = self.obs_dim
        if all(isinstance(p, np.ndarray) for p in (*parts, *extra)):
            # Assemble the rows on the host and move them in one copy.
            host = np.empty((parts[0].shape[0], self.width), dtype=np.float32)
            host[:, : self._a0] = parts[0]
            host[:, self._a0 : self._r] = parts[1]
            host[:, self._r] = parts[2]
            host[:, self._d] = parts[3]
            host[:, self._s1 : self._s1 + o] = parts[4]
            if extra:
                host[:, self._boot : self._g] = extra[0]
                host[:, self._g] = extra[1]
            return torch.from_numpy(host)
        ts = [torch.as_tensor(p, dtype=torch.float32, device=self.device) for p in (*parts, *extra)]
        cols = [ts[0], ts[1], ts[2][:, None], ts[3][:, None], ts[4]]
        if extra:
            cols += [ts[5], ts[6][:, None]]
        return torch.cat(cols, dim=1)

    def _write(self, rows: torch.Tensor) -> None:
        """Copy ``rows`` into the ring at its position, wrapping round, the oldest overwritten first."""
        n = rows.shape[0]
        if n > self.capacity:
            # Only the newest `capacity` rows survive a ring this small; write them in the order they came.
            rows = rows[n - self.capacity :]
            self._pos = (self._pos + n - self.capacity) % self.capacity
            n = self.capacity
        first = min(n, self.capacity - self._pos)
        self._storage[self._pos : self._pos + first].copy_(rows[:first])
        if first < n:
            self._storage[: n - first].copy_(rows[first:])
        self._pos = (self._pos + n) % self.capacity
        self._size = min(self._size + n, self.capacity)

    def sample(self, batch_size: int) -> ReplayBatch | NStepReplayBatch:
        """Uniform sample with replacement of ``batch_size`` rows from the filled part only."""
        if self._size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        idx = torch.randint(self._size, (batch_size,), generator=self.generator, device=self.device)
        return self._batch(self._storage.index_select(0, idx))

    def _batch(self, rows: torch.Tensor) -> ReplayBatch | NStepReplayBatch:
        fields = (
            rows[:, : self._a0],
            rows[:, self._a0 : self._r],
            rows[:, self._r],
            rows[:, self._s1 : self._s1 + self.obs_dim],
            rows[:, self._d],
        )
        if self.n_step:
            return NStepReplayBatch(*fields, rows[:, self._boot : self._g], rows[:, self._g])
        return ReplayBatch(*fields)

    def sample_many(self, num_batches: int, batch_size: int) -> list[ReplayBatch | NStepReplayBatch]:
        """``num_batches`` uniform samples of ``batch_size`` rows, drawn with one index tensor and one gather.

        The same batches, bit for bit, as ``num_batches`` calls of ``sample(batch_size)`` with nothing added in
        between (the CPU generator draws a (K B,) ``randint`` in the order of K draws of (B,); the tests check
        this), for ``num_batches`` gradient updates per vector step at the cost of one sample.
        """
        if num_batches < 0:
            raise ValueError(f"num_batches must be >= 0, got {num_batches}")
        if num_batches == 0:
            return []
        if num_batches == 1:
            return [self.sample(batch_size)]
        if self._size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        idx = torch.randint(self._size, (num_batches * batch_size,), generator=self.generator, device=self.device)
        rows = self._storage.index_select(0, idx)
        return [self._batch(rows[k * batch_size : (k + 1) * batch_size]) for k in range(num_batches)]

    def state_dict(self) -> dict[str, Any]:
        """Filled rows, ring position, sizes and generator state: tensors and ints only (weights_only-loadable)."""
        return {
            "capacity": self.capacity,
            "obs_dim": self.obs_dim,
            "action_dim": self.action_dim,
            "n_step": self.n_step,
            "pos": self._pos,
            "size": self._size,
            # clone: torch.save of a view would write the whole (capacity-sized) storage.
            "storage": self._storage[: self._size].clone().cpu(),
            "generator_state": self.generator.get_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a ``state_dict()``; capacity and dims must match this buffer."""
        for key in ("capacity", "obs_dim", "action_dim"):
            if int(state[key]) != getattr(self, key):
                raise ValueError(f"replay buffer {key} must be {getattr(self, key)}, got {state[key]}")
        if bool(state.get("n_step", False)) != self.n_step:
            raise ValueError(
                f"replay buffer rows {'hold' if state.get('n_step') else 'lack'} n-step columns; this run "
                f"{'uses' if self.n_step else 'does not use'} n-step returns (agent.extras.n_steps)"
            )
        size, pos = int(state["size"]), int(state["pos"])
        storage = state["storage"]
        if not (0 <= size <= self.capacity) or tuple(storage.shape) != (size, self.width):
            raise ValueError(
                f"replay buffer storage must have shape ({size}, {self.width}), got {tuple(storage.shape)}"
            )
        if not (0 <= pos < self.capacity):
            raise ValueError(f"replay buffer pos must be in [0, {self.capacity}), got {pos}")
        self._storage[:size].copy_(storage)
        self._size, self._pos = size, pos
        self.generator.set_state(state["generator_state"])
