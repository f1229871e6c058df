"""The position task (paper sections 2.3(2), 2.4(1), 4.1): fly a UAV into a ring around a point, eqs. (6)-(11), (14)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from ddpg_uav.envs.base import FloatArray, Obs, UAVVectorEnv, wrap_angle
from ddpg_uav.envs.params import PositionParams
from ddpg_uav.envs.rewards import position_reward
from ddpg_uav.envs.single import UAVEnv

__all__ = ["distance_and_bearing", "position_success", "ring_starts", "PositionVectorEnv", "PositionEnv"]


def distance_and_bearing(
    x: FloatArray, z: FloatArray, target_x: FloatArray, target_z: FloatArray, psi: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Eq. (7): distance D_T [m] and signed bearing delta_psi_T [rad] of the target, in the horizontal plane.

    D_T = |X_UAV - X_TGT| over (x, z) (the task lives in the horizontal plane; the target has no height).
    The paper's delta_psi_T = arccos(X_f . D_T / (|X_f| |D_T|)) is the unsigned angle between the aircraft's
    axis and the line of sight; its sign "by the right-hand rule" (about +y, up) is that of
    wrap(psi_los - psi_c) with psi_los = atan2(-(z_T - z), x_T - x): positive = target on the LEFT.
    Both come out of that one expression, in [-pi, pi).
    """
    dx = np.subtract(target_x, x)
    west = np.subtract(z, target_z)  # -(z_T - z): the line of sight's component towards -z (west)
    distance = np.multiply(dx, dx)
    distance += west * west
    np.sqrt(distance, out=distance)
    los = np.arctan2(west, dx)
    los -= psi
    return distance, wrap_angle(los, out=los)


def position_success(distance: FloatArray, d_min: float) -> npt.NDArray[np.bool_]:
    """Eq. (10): the episode succeeds when D_T <= D_min (the aircraft is inside the endpoint ring)."""
    return np.less_equal(distance, d_min)


def ring_starts(p: PositionParams, u: FloatArray) -> FloatArray:
    """(6, k) start states from three rows of uniform draws u (3, k): level at v = speed at mid-height,
    start_distance uniform in [start_distance_min, start_distance_max] from the arena centre at a uniform
    bearing (u[1]), heading uniform (u[2]). The position and endpoint tasks start alike."""
    distance = p.start_distance_min + (p.start_distance_max - p.start_distance_min) * u[0]
    bearing = -math.pi + 2.0 * math.pi * u[1]  # of the aircraft seen from the target, counter-clockwise
    cx, cz = 0.5 * p.arena_x, 0.5 * p.arena_z
    state = np.empty((6, u.shape[1]))
    state[0] = p.speed
    state[1] = 0.0
    state[2] = -math.pi + 2.0 * math.pi * u[2]
    state[3] = cx + distance * np.cos(bearing)
    state[4] = 0.5 * p.arena_height
    state[5] = cz - distance * np.sin(bearing)  # counter-clockwise from north is towards -z (west)
    return state


class PositionVectorEnv(UAVVectorEnv[PositionParams]):
    """Position task: N UAVs, each to fly from a random start into the ring D_T <= d_min around a fixed point.

    ## Description

    The paper's first example (section 4.1): in the horizontal plane, reach a target point from any
    position and heading. Flight is the 3-DoF point-mass model of eq. (3), integrated with RK4 over each
    decision cycle ``dt`` with the control held; the action is the lateral overload N_a of eq. (4), turned
    into (N_x, N_y, gamma_c) by a coordinated level turn (default, ``TurnModel.COORDINATED``) or by eq. (5)
    as printed (``TurnModel.PAPER``, which cannot turn: see ``ddpg_uav.sim.dynamics.controls_from_action``).
    With ``params.wind_speed`` (or ``wind_speed_max``) > 0 the air mass moves: each decision adds wind * dt
    to the position (exact for a steady wind), drawn per episode after the start; still air draws nothing.
    With ``params.turbulence`` (light | moderate | severe) Dryden gusts (``ddpg_uav.sim.turbulence``) along and
    across the track add gust * dt too, sampled exactly at dt from the env's generator; ``none`` draws nothing.

    ## Action Space

    ``Box(-1, 1, (N, 1), float32)``: a = N_a / na_max. N_a > 0 is a right turn (psi_c decreases), turn rate
    g N_a / v. Finite actions outside [-1, 1] are clipped to it; NaN/inf or a shape other than (N, 1)
    raise ValueError.

    ## Observation Space

    ``Box((N, 3), float32)``, eq. (6) normalised:

    | Num | Observation                                   | Min  | Max                               |
    |-----|-----------------------------------------------|------|-----------------------------------|
    | 0   | D_T / d_max, horizontal distance to the target | 0    | arena diagonal / d_max (7.07)     |
    | 1   | delta_psi_T / pi, signed bearing, + = left     | -1   | 1                                 |
    | 2   | N_y / na_max = abs(N_a) / na_max, last action  | 0    | 1                                 |

    N_y is the magnitude of the action just applied (0 at a start). With ``params.signed_action_obs`` entry 2
    is the signed N_a / na_max in [-1, 1] instead (Min -1): the state then shows the command the next one
    departs from. A step that leaves the arena is clipped into the bounds (it ends the episode).
    With ``params.step_turn_obs`` a fourth entry follows, clip(delta_psi_T / (w dt), -1, 1) in [-1, 1]: the
    bearing in units of one decision's full-rate turn w dt = g na_max dt / v (1.1 deg by default), where
    entry 1 resolves that last decision of a turn in 0.6% of its range.
    With ``params.last_command_obs`` false entry 2 is left out (the entries after it move up one): the state is
    then where the target is, and nothing of the command before (needs ``w_overload=0`` under shaping).

    ## Rewards

    Phi(s) = eq. (11) = w_distance (d_max - D_T) / d_max + w_overload (na_max - N_y) / na_max, on the state
    reached; eq. (14) = +1 when the episode succeeds, -1 when it fails (leaves the arena).

    - ``RewardForm.SHAPED`` (default): r = shaping_gamma * Phi(s') - Phi(s) + eq. (14) on the ending step,
      with Phi(s') = 0 when s' is terminal (potential-based shaping, Ng et al. 1999: keeps the optimal policy
      of the sparse +-1 problem, so reaching the ring is always worth more than loitering near it).
    - ``RewardForm.PAPER``: r = Phi(s') every step + eq. (14) on the ending step, as printed.

    With ``params.action_rate_cost`` = c > 0 (needs ``signed_action_obs``) every step also pays
    -c abs(a_t - a_{t-1}), a = N_a / na_max and a_{-1} = 0 at a start: a cost on command changes, outside the
    potential, so unlike eq. (11)'s abs(N_a) term it is not cancelled by the shaping (it changes the optimum).
    With ``params.overload_cost`` = c > 0 every step also pays -c abs(a_t): eq. (11)'s overload term as a cost
    outside the potential (a turn pays c a decision whatever its rate; a command held while flying straight pays
    for nothing). With ``params.time_cost`` = c > 0 every step also pays -c: a price on time, outside the
    potential, that keeps the sparse problem's optimum (the shortest successful flight pays least).

    ## Starting State

    Target at the arena centre (arena_x / 2, arena_z / 2). Aircraft at mid-height (arena_height / 2),
    level (theta = 0), at v = speed, at a distance uniform in [start_distance_min, start_distance_max] from
    the target, at a uniform random bearing, with a uniform random heading psi_c in [-pi, pi).
    ``reset(options={"state": ..., "target": ...})`` sets starts explicitly ((N, 6) states, (N, 2) [x, z]).

    ## Episode End

    1. Termination, success: D_T <= d_min (eq. 10), reward eq. (14) = +1.
    2. Termination, failure: leaving the arena (x or z outside [0, arena], y outside [0, arena_height];
       a non-finite state counts as outside), reward eq. (14) = -1.
    3. Truncation: ``max_steps`` decisions (T = 500) without 1 or 2. Truncated is never also terminated.

    ## Autoreset

    ``metadata["autoreset_mode"] = AutoresetMode.SAME_STEP``: an env whose episode ends is reset inside
    ``step``, and the returned obs is its new start. ``info`` (arrays of length N) describes the step's
    outcome, before the reset: ``"final_obs"`` (N, 3) float32, the observation reached by every env (equal
    to the returned obs where nothing ended: store it as s'), ``"_final_obs"`` which envs ended,
    ``"success"`` bool, ``"distance"`` D_T [m], ``"state"`` (N, 6) float64 aircraft states
    (v, theta, psi_c, x, y, z; psi_c integrated, not wrapped), ``"target"`` (N, 2) [x, z] [m].
    ``reset`` returns the same keys for the start state.

    ## Arguments

    ``num_envs`` (int >= 1), ``params`` (:class:`~ddpg_uav.envs.params.PositionParams`, a mapping of its fields, or
    None for the defaults; reachable as ``env.unwrapped.params``), ``render_mode`` (None, ``"rgb_array"``:
    ``render()`` gives a top-down frame per aircraft, ``"human"``: where a display exists).
    ``gymnasium.make_vec("UAVPosition-v0", num_envs=N, params=...)`` returns this class.
    Randomness comes only from ``self.np_random``; ``reset(seed=s)`` makes the episode sequence reproducible.
    """

    params_type = PositionParams
    error_key = "distance"
    render_task = "position"
    target_shape = (2,)
    mirror_signs = ((1.0, -1.0, 1.0), (-1.0,))  # distance and |N_a| stay, bearing and N_a change sign
    action_obs_index = 2
    angle_obs_indices = (1,)

    def __init__(
        self,
        num_envs: int = 1,
        params: PositionParams | Mapping[str, Any] | None = None,
        render_mode: str | None = None,
    ):
        super().__init__(num_envs, params, render_mode)

    def _observation_bounds(self) -> tuple[Obs, Obs]:
        p = self.params
        diagonal = math.hypot(p.arena_x, p.arena_z)
        low = np.array([0.0, -1.0, 0.0], dtype=np.float32)
        high = np.array([diagonal / p.d_max, 1.0, 1.0], dtype=np.float32)
        return low, high

    def _sample(self, rng: np.random.Generator, k: int) -> tuple[FloatArray, FloatArray]:
        p = self.params
        state = ring_starts(p, rng.random((3, k)))
        target = np.empty((k, 2))
        target[:, 0] = 0.5 * p.arena_x
        target[:, 1] = 0.5 * p.arena_z
        return state, target

    def _outcome(
        self, state: FloatArray, target: FloatArray, overload: FloatArray
    ) -> tuple[Obs, FloatArray, npt.NDArray[np.bool_], FloatArray]:
        p = self.params
        distance, bearing = distance_and_bearing(state[3], state[5], target[:, 0], target[:, 1], state[2])
        obs = np.empty((distance.shape[0], self._layout_width), dtype=np.float32)
        np.multiply(distance, 1.0 / p.d_max, out=obs[:, 0])
        np.multiply(bearing, 1.0 / math.pi, out=obs[:, 1])
        np.multiply(overload, 1.0 / p.na_max, out=obs[:, 2])
        # eq. (11) is the potential (SHAPED) or the per-step reward (PAPER), on the state reached
        phi = position_reward(distance, overload, p.d_max, p.na_max, p.w_distance, p.w_overload, out=bearing)
        return self._finish_observation(obs), phi, position_success(distance, p.d_min), distance

    def _parse_target(self, value: Any) -> FloatArray:
        n = self.num_envs
        t = np.asarray(value, dtype=np.float64)
        if t.shape not in ((2,), (n, 2)):
            raise ValueError(f"options['target'] must have shape (2,) or ({n}, 2) [x, z], got {t.shape}")
        t = np.broadcast_to(t, (n, 2))
        p = self.params
        ok = np.isfinite(t).all() and (t >= 0).all() and (t[:, 0] <= p.arena_x).all() and (t[:, 1] <= p.arena_z).all()
        if not ok:
            raise ValueError("options['target'] must be finite [x, z] inside the arena")
        return np.array(t)


class PositionEnv(UAVEnv[PositionParams]):
    """Position task, one aircraft, as a ``gymnasium.Env`` (``gymnasium.make("UAVPosition-v0", params=...)``).

    The same task as :class:`PositionVectorEnv` (see there for the full spec) with single-aircraft shapes:
    action ``Box(-1, 1, (1,), float32)``; observation ``Box((3,), float32)`` [D_T / d_max, delta_psi_T / pi,
    abs(N_a) / na_max]; reward as there (eq. 11 as potential or as printed, eq. 14 on ending); termination
    on D_T <= d_min (eq. 10) or leaving the arena, truncation after ``max_steps``. No autoreset: call
    ``reset()`` after an episode ends. ``info``: ``"success"`` (bool), ``"distance"`` (float, m),
    ``"state"`` (6,) float64, ``"target"`` (2,) [x, z]. ``reset(options={"state": (6,), "target": (2,)})``
    sets the start. Finite actions outside [-1, 1] are clipped; NaN/inf or shape != (1,) raise ValueError.
    """

    vector_type = PositionVectorEnv

    def __init__(self, params: PositionParams | Mapping[str, Any] | None = None, render_mode: str | None = None):
        super().__init__(params, render_mode)
