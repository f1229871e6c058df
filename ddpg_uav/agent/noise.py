"""Exploration noise N(t) of a_t = mu(s_t) + N(t) (paper eq. 24), vectorised over N environments.

The paper's N(t) is an Ornstein-Uhlenbeck process (ref. [15]); Table 1 initialises it at the start of each
episode, so with N envs each env has its own process and ``reset(mask)`` restarts only the envs whose episode
just began. A Gaussian alternative is offered. Noise comes from a seeded ``np.random.Generator`` only.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import torch

__all__ = ["GaussianNoise", "OrnsteinUhlenbeckNoise"]


def _check_common(num_envs: int, action_dim: int, sigma: float, rng: np.random.Generator) -> None:
    if num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {num_envs}")
    if action_dim < 1:
        raise ValueError(f"action_dim must be >= 1, got {action_dim}")
    if not (sigma >= 0.0 and math.isfinite(sigma)):
        raise ValueError(f"sigma must be finite and >= 0, got {sigma}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")


def _check_mask(mask: np.ndarray | None, num_envs: int) -> np.ndarray | None:
    if mask is None:
        return None
    mask = np.asarray(mask)
    if mask.shape != (num_envs,) or mask.dtype != np.bool_:
        raise ValueError(f"mask must be a bool array of shape ({num_envs},), got {mask.dtype} {mask.shape}")
    return mask


class OrnsteinUhlenbeckNoise:
    """Ornstein-Uhlenbeck process per env and action dimension (eq. 24), Euler-Maruyama discrete form:

        x <- x + theta (mu - x) dt + sigma sqrt(dt) eps,   eps ~ N(0, 1).

    The discrete process is AR(1) with coefficient (1 - theta dt); its stationary variance is
    sigma^2 dt / (1 - (1 - theta dt)^2), which tends to the continuous sigma^2 / (2 theta) as dt -> 0.
    ``dt`` should be the decision cycle (0.1 s in the paper), so that 1/theta is a time in seconds.
    ``sample()`` advances the process one step and returns the new value; ``reset()`` sets x back to mu.
    """

    def __init__(
        self,
        num_envs: int,
        action_dim: int,
        theta: float,
        sigma: float,
        mu: float,
        dt: float,
        rng: np.random.Generator,
    ) -> None:
        _check_common(num_envs, action_dim, sigma, rng)
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be finite and > 0, got {dt}")
        # 0 < theta dt < 2 keeps the AR(1) coefficient inside (-1, 1), i.e. the process mean-reverting.
        if not (theta > 0.0 and theta * dt < 2.0):
            raise ValueError(f"theta must satisfy 0 < theta * dt < 2, got theta={theta}, dt={dt}")
        if not math.isfinite(mu):
            raise ValueError(f"mu must be finite, got {mu}")
        self.num_envs, self.action_dim = int(num_envs), int(action_dim)
        self.theta, self.sigma, self.mu, self.dt = float(theta), float(sigma), float(mu), float(dt)
        self.rng = rng
        self._decay = 1.0 - self.theta * self.dt
        self._scale = self.sigma * math.sqrt(self.dt)
        self.state = np.full((self.num_envs, self.action_dim), self.mu, dtype=np.float64)

    @property
    def stationary_variance(self) -> float:
        """Variance of the discrete process at stationarity: sigma^2 dt / (1 - (1 - theta dt)^2)."""
        return self.sigma**2 * self.dt / (1.0 - self._decay**2)

    def sample(self) -> np.ndarray:
        """Advance every env's process one step; returns a copy, shape (num_envs, action_dim), float64."""
        eps = self.rng.standard_normal(self.state.shape)
        self.state += self.theta * (self.mu - self.state) * self.dt + self._scale * eps
        return self.state.copy()

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Restart the process (x = mu) for the envs where ``mask`` is True, or all envs if ``mask`` is None."""
        m = _check_mask(mask, self.num_envs)
        if m is None:
            self.state.fill(self.mu)
        else:
            self.state[m] = self.mu

    def state_dict(self) -> dict[str, Any]:
        """The process value x of every env and the generator's state (tensors and plain data)."""
        return {"state": torch.from_numpy(self.state.copy()), "rng": copy.deepcopy(self.rng.bit_generator.state)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue exactly where :meth:`state_dict` was taken (ValueError: another number of envs or dims)."""
        value = np.asarray(state["state"], dtype=np.float64)
        if value.shape != self.state.shape:
            raise ValueError(f"noise state has shape {value.shape}, this process has {self.state.shape}")
        self.state[...] = value
        self.rng.bit_generator.state = state["rng"]


class GaussianNoise:
    """Uncorrelated N(0, sigma^2) noise per env and action dimension (the alternative to eq. 24's OU)."""

    def __init__(self, num_envs: int, action_dim: int, sigma: float, rng: np.random.Generator) -> None:
        _check_common(num_envs, action_dim, sigma, rng)
        self.num_envs, self.action_dim = int(num_envs), int(action_dim)
        self.sigma = float(sigma)
        self.rng = rng

    def sample(self) -> np.ndarray:
        """Fresh noise, shape (num_envs, action_dim), float64."""
        return self.sigma * self.rng.standard_normal((self.num_envs, self.action_dim))

    def reset(self, mask: np.ndarray | None = None) -> None:
        """No state to reset; validates ``mask`` so that both noises share one interface."""
        _check_mask(mask, self.num_envs)

    def state_dict(self) -> dict[str, Any]:
        """The generator's state: all this noise carries from one sample to the next."""
        return {"state": None, "rng": copy.deepcopy(self.rng.bit_generator.state)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rng.bit_generator.state = state["rng"]
