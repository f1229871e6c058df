"""Affine maps between the networks' normalised action space [-1, 1] and an env's Box bounds [low, high].

The actor's tanh output and the noisy action mu(s) + N(t) (eq. 24) live in [-1, 1]; any Gymnasium Box with
finite, possibly asymmetric bounds is reached by a = low + (u + 1)(high - low)/2. The training loop clips
u = mu(s) + N(t) to [-1, 1] first, stores that u in the replay buffer, and sends scale_action(u) to the env,
so that the critic sees the action that was actually executed.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np
import torch

__all__ = ["ActionScaler", "check_bounds", "scale_action", "unscale_action"]

ArrayT = TypeVar("ArrayT", np.ndarray, torch.Tensor)


def check_bounds(low: np.ndarray, high: np.ndarray) -> None:
    """Raise ValueError unless ``low`` and ``high`` are finite, of one shape, and low < high everywhere."""
    low, high = np.asarray(low), np.asarray(high)
    if low.shape != high.shape:
        raise ValueError(f"action bounds must have one shape, got low {low.shape} and high {high.shape}")
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise ValueError(f"action bounds must be finite, got low={low} high={high}")
    if not np.all(low < high):
        raise ValueError(f"action bounds must satisfy low < high, got low={low} high={high}")


def _as_like(bound: np.ndarray, like: ArrayT) -> np.ndarray | torch.Tensor:
    if isinstance(like, torch.Tensor):
        return torch.as_tensor(np.asarray(bound), dtype=like.dtype, device=like.device)
    return np.asarray(bound, dtype=like.dtype if np.issubdtype(like.dtype, np.floating) else np.float64)


def scale_action(action: ArrayT, low: np.ndarray, high: np.ndarray) -> ArrayT:
    """Map u in [-1, 1] to low + (u + 1)(high - low)/2 (numpy or torch, broadcast over leading dims).

    No clipping here: clip u first (see the module docstring), so the stored action is the executed one.
    """
    check_bounds(low, high)
    lo, hi = _as_like(low, action), _as_like(high, action)
    return _from_unit(action, lo, 0.5 * (hi - lo))


def _from_unit(action: ArrayT, lo: ArrayT, half_range: ArrayT) -> ArrayT:
    """lo + (u + 1) half_range: the one place the map is written (``scale_action``, ``ActionScaler``)."""
    return lo + (action + 1.0) * half_range


def unscale_action(action: ArrayT, low: np.ndarray, high: np.ndarray) -> ArrayT:
    """Inverse of ``scale_action``: map a in [low, high] to 2 (a - low)/(high - low) - 1 in [-1, 1]."""
    check_bounds(low, high)
    lo, hi = _as_like(low, action), _as_like(high, action)
    return 2.0 * (action - lo) / (hi - lo) - 1.0


class ActionScaler:
    """``scale_action`` for float32 actions with the bounds checked once, for a loop that maps an action every
    step (the training loop): the same float32 operations (``_from_unit``), so the same bits."""

    def __init__(self, low: np.ndarray, high: np.ndarray) -> None:
        check_bounds(low, high)
        self.low = np.asarray(low, dtype=np.float32)
        self.half_range = 0.5 * (np.asarray(high, dtype=np.float32) - self.low)

    def __call__(self, action: np.ndarray) -> np.ndarray:
        """low + (u + 1)(high - low)/2 for u of dtype float32."""
        return _from_unit(action, self.low, self.half_range)
