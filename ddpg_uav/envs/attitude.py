"""The attitude task (paper sections 2.3(3), 2.4(2), 4.2): turn a UAV onto a target heading, eqs. (8)-(9), (12)-(14)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from ddpg_uav.envs.base import FloatArray, Obs, UAVVectorEnv, wrap_angle
from ddpg_uav.envs.params import AttitudeParams
from ddpg_uav.envs.rewards import attitude_reward
from ddpg_uav.envs.single import UAVEnv

__all__ = ["heading_error", "attitude_success", "AttitudeVectorEnv", "AttitudeEnv"]


def heading_error(psi_target: npt.ArrayLike, psi: npt.ArrayLike) -> FloatArray:
    """Eq. (9): delta_psi_c = psi_T - psi_c, wrapped to [-pi, pi).

    Positive = the target heading is counter-clockwise (to the LEFT, right-hand rule about +y); the printed
    difference is not wrapped, which would make 359 deg and 1 deg look 358 deg apart.
    """
    return wrap_angle(np.subtract(psi_target, psi))


def attitude_success(error: FloatArray, tolerance: float) -> npt.NDArray[np.bool_]:
    """Eq. (12): the episode succeeds when |psi_c - psi_T| <= delta_psi^min, on the wrapped error of eq. (9)."""
    return np.less_equal(np.abs(error), tolerance)


class AttitudeVectorEnv(UAVVectorEnv[AttitudeParams]):
    """Attitude task: N UAVs, each to turn from a random heading onto a random target heading within 3 deg.

    ## Description

    The paper's second example (section 4.2): change from any heading to a given target heading in the
    horizontal plane. Flight is eq. (3) with RK4 over each ``dt``, the action N_a of eq. (4) mapped by a
    coordinated level turn (default) or by eq. (5) as printed (``TurnModel.PAPER``, which cannot turn).
    The fastest possible turn takes |delta_psi_c0| v / (g na_max) s (bang-bang, the short way round).
    A steady wind (``params.wind_speed``) and Dryden turbulence (``params.turbulence``) move the aircraft with
    the air mass but leave its heading alone: the point mass has no weathercock stability to turn it.

    ## Action Space

    ``Box(-1, 1, (N, 1), float32)``: a = N_a / na_max; N_a > 0 turns right (psi_c decreases). Finite
    actions outside [-1, 1] are clipped; NaN/inf or a shape other than (N, 1) raise ValueError.

    ## Observation Space

    ``Box((N, 1), float32)``, eq. (8) normalised:

    | Num | Observation                                       | Min | Max |
    |-----|---------------------------------------------------|-----|-----|
    | 0   | delta_psi_c / pi, wrapped heading error, + = left  | -1  | 1   |

    With ``params.step_turn_obs`` entry 1 follows, clip(delta_psi_c / (w dt), -1, 1): the heading error in
    units of one decision's full-rate turn w dt = g na_max dt / v. (With the default 3 deg tolerance it is
    +-1 until the episode ends: one decision turns 1.1 deg.)

    ## Rewards

    Phi(s) = eq. (13) = (pi - |delta_psi_c|) / pi on the state reached; eq. (14) = +1 on success, -1 on
    failure (leaving the arena).

    - ``RewardForm.SHAPED`` (default): r = shaping_gamma * Phi(s') - Phi(s) + eq. (14) on the ending step,
      Phi(s') = 0 when s' is terminal (potential-based shaping: turning onto the heading always beats
      flying on just outside the tolerance).
    - ``RewardForm.PAPER``: r = Phi(s') every step + eq. (14) on the ending step, as printed.

    ## Starting State

    Aircraft at the arena centre at mid-height, level, at v = speed; it cannot leave the arena in one
    episode (10 km of flight, 25 km to the edge). Target heading psi_T uniform in [-pi, pi); start heading
    uniform among the headings more than ``heading_tolerance`` from psi_T. ``reset(options={"state": (N, 6),
    "target": (N,)})`` sets starts explicitly.

    ## Episode End

    1. Termination, success: |delta_psi_c| <= heading_tolerance (eq. 12, 3 deg), reward eq. (14) = +1.
    2. Termination, failure: leaving the arena (possible only in the paper turn model or from custom starts),
       reward eq. (14) = -1.
    3. Truncation: ``max_steps`` decisions without 1 or 2. Truncated is never also terminated.

    ## Autoreset

    ``AutoresetMode.SAME_STEP``, as :class:`~ddpg_uav.envs.position.PositionVectorEnv`; ``info`` has
    ``"final_obs"`` (N, 1), ``"_final_obs"``, ``"success"``, ``"heading_error"`` (signed delta_psi_c [rad]),
    ``"state"`` (N, 6) and ``"target"`` (N,) target headings [rad], all describing the step's outcome.

    ## Arguments

    ``num_envs`` (int >= 1), ``params`` (:class:`~ddpg_uav.envs.params.AttitudeParams`, a mapping of its fields, or
    None; ``env.unwrapped.params``), ``render_mode`` (None, ``"rgb_array"``: ``render()`` gives a top-down frame per
    aircraft, ``"human"``: where a display exists).
    ``gymnasium.make_vec("UAVAttitude-v0", num_envs=N, params=...)`` returns this class.
    """

    params_type = AttitudeParams
    error_key = "heading_error"
    render_task = "attitude"
    target_shape = ()
    mirror_signs = ((-1.0,), (-1.0,))  # heading error and N_a change sign
    angle_obs_indices = (0,)

    def __init__(
        self,
        num_envs: int = 1,
        params: AttitudeParams | Mapping[str, Any] | None = None,
        render_mode: str | None = None,
    ):
        super().__init__(num_envs, params, render_mode)

    def _observation_bounds(self) -> tuple[Obs, Obs]:
        return np.array([-1.0], dtype=np.float32), np.array([1.0], dtype=np.float32)

    def _sample(self, rng: np.random.Generator, k: int) -> tuple[FloatArray, FloatArray]:
        p = self.params
        u = rng.random((2, k))
        target = -math.pi + 2.0 * math.pi * u[0]
        # heading error drawn uniformly from (tol, 2 pi - tol) around the circle: never a finished start
        offset = p.heading_tolerance + (2.0 * math.pi - 2.0 * p.heading_tolerance) * u[1]
        state = np.empty((6, k))
        state[0] = p.speed
        state[1] = 0.0
        state[2] = wrap_angle(target - offset)
        state[3] = 0.5 * p.arena_x
        state[4] = 0.5 * p.arena_height
        state[5] = 0.5 * p.arena_z
        return state, target

    def _outcome(
        self, state: FloatArray, target: FloatArray, overload: FloatArray
    ) -> tuple[Obs, FloatArray, npt.NDArray[np.bool_], FloatArray]:
        p = self.params
        error = heading_error(target, state[2])
        obs = np.empty((error.shape[0], self._layout_width), dtype=np.float32)
        np.multiply(error, 1.0 / math.pi, out=obs[:, 0])
        # eq. (13) is the potential (SHAPED) or the per-step reward (PAPER), on the state reached
        phi = attitude_reward(error)
        return self._finish_observation(obs), phi, attitude_success(error, p.heading_tolerance), error

    def _parse_target(self, value: Any) -> FloatArray:
        n = self.num_envs
        t = np.asarray(value, dtype=np.float64)
        if t.shape not in ((), (1,), (n,)):
            raise ValueError(f"options['target'] must be a heading [rad], shape () or ({n},), got {t.shape}")
        if not np.isfinite(t).all():
            raise ValueError("options['target'] must be finite")
        return np.array(np.broadcast_to(t, (n,)))


class AttitudeEnv(UAVEnv[AttitudeParams]):
    """Attitude task, one aircraft, as a ``gymnasium.Env`` (``gymnasium.make("UAVAttitude-v0", params=...)``).

    The same task as :class:`AttitudeVectorEnv` (see there for the full spec) with single-aircraft shapes:
    action ``Box(-1, 1, (1,), float32)``; observation ``Box((1,), float32)`` [delta_psi_c / pi]; reward
    eq. (13) as potential (default) or as printed, eq. (14) on ending; termination on
    |delta_psi_c| <= heading_tolerance (eq. 12) or leaving the arena, truncation after ``max_steps``. No
    autoreset. ``info``: ``"success"``, ``"heading_error"`` (float, rad), ``"state"`` (6,), ``"target"``
    (float, rad). Finite actions outside [-1, 1] are clipped; NaN/inf or shape != (1,) raise ValueError.
    """

    vector_type = AttitudeVectorEnv

    def __init__(self, params: AttitudeParams | Mapping[str, Any] | None = None, render_mode: str | None = None):
        super().__init__(params, render_mode)
