"""The paper's reward equations (11), (13), (14) and the potential-based shaping built from them.

Each equation is one vectorised function over a batch of aircraft; the envs call these same functions in
their step (with ``out=`` buffers where it saves a temporary), so what is tested here is what is paid.

Which reward an env pays is :class:`~ddpg_uav.envs.params.RewardForm`:

- ``PAPER`` (as printed): r_t = R(s_{t+1}) from eq. (11) or (13) on every step, plus eq. (14) on the step
  that ends the episode (terminated, not truncated).
- ``SHAPED`` (default): r_t = shaping_gamma * Phi(s_{t+1}) - Phi(s_t) + eq. (14) on the ending step, with
  Phi = eq. (11) or (13) and Phi(s_{t+1}) = 0 when s_{t+1} is terminal. This is potential-based shaping
  (Ng, Harada and Russell 1999): the discounted shaping terms telescope to -Phi(s_0) plus a bounded tail, so
  the optimal policy is the one of the sparse +-1 problem of eq. (14). The printed form pays a positive
  amount every step, so with gamma = 0.99 staying just outside the goal is worth up to ~100x a step's pay,
  against +1 for reaching it (PAPER-NOTES item 7).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["position_reward", "attitude_reward", "terminal_reward", "potential_shaping"]

FloatArray = npt.NDArray[np.float64]


def position_reward(
    distance: FloatArray,
    overload: FloatArray,
    d_max: float,
    na_max: float,
    w_distance: float,
    w_overload: float,
    out: FloatArray | None = None,
) -> FloatArray:
    """Eq. (11): R = w_D (D_max - D_T) / D_max + w_N (N_max - N_y) / N_max.

    Args:
        distance: D_T [m], (N,). overload: N_y = |N_a| of the action just applied, (N,).
        d_max: D_T^max [m]. na_max: N_y^max. w_distance, w_overload: omega_D, omega_N in [0, 1].
        out: optional (N,) float64 buffer for the result (must not alias the inputs).

    Returns:
        (N,) rewards. Not clipped: the distance term is negative beyond D_max, as the formula says.
    """
    r = np.subtract(d_max, distance, out=out)
    np.multiply(r, w_distance / d_max, out=r)
    r += np.subtract(na_max, overload) * (w_overload / na_max)
    return r


def attitude_reward(heading_error: FloatArray, out: FloatArray | None = None) -> FloatArray:
    """Eq. (13): R = (pi - |delta_psi_c|) / pi, with delta_psi_c the wrapped heading error of eq. (9)."""
    r = np.abs(heading_error, out=out)
    np.subtract(np.pi, r, out=r)
    np.multiply(r, 1.0 / np.pi, out=r)
    return r


def terminal_reward(success: npt.NDArray[np.bool_]) -> FloatArray:
    """Eq. (14): +1 on a successful ending, -1 on a failed one, for the episodes that end (terminate).

    The failed ending is leaving the arena. Running out of the T decisions is a time limit (truncation), not
    an ending of the task: it is paid nothing here and the critic must still bootstrap there.
    """
    return np.where(success, 1.0, -1.0)


def potential_shaping(phi: FloatArray, phi_next: FloatArray, gamma: float, next_terminal: bool = False) -> FloatArray:
    """Potential-based shaping term F = gamma * Phi(s') - Phi(s) (Ng, Harada and Russell 1999).

    Args:
        phi: Phi(s) before the step, (N,). phi_next: Phi(s') after it, (N,).
        gamma: discount of the shaping (= the agent's gamma for exact policy invariance).
        next_terminal: True when every s' given is terminal: then Phi(s') = 0, so F = -Phi(s). (A truncated
            s' is not terminal: its potential stays, as its value does in the critic's target.)
    """
    if next_terminal:
        return np.negative(phi)
    r = np.multiply(phi_next, gamma)
    r -= phi
    return r
