"""The endpoint task (the paper's title, Fig. 2 and section 2.3): reach the target point *on* the target heading."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from ddpg_uav.envs.base import FloatArray, Obs, UAVVectorEnv, wrap_angle
from ddpg_uav.envs.params import EndpointParams, EndpointPotential, RewardForm
from ddpg_uav.envs.position import distance_and_bearing, ring_starts
from ddpg_uav.envs.rewards import attitude_reward, position_reward
from ddpg_uav.envs.single import UAVEnv

__all__ = [
    "endpoint_success",
    "endpoint_potential",
    "approach_path_length",
    "approach_path_potential",
    "EndpointVectorEnv",
    "EndpointEnv",
]


def endpoint_success(
    distance: FloatArray, heading_error: FloatArray, d_min: float, tolerance: float
) -> npt.NDArray[np.bool_]:
    """Eq. (10) and eq. (12) at the same decision: D_T <= D_min and abs(delta_psi_c) <= the heading tolerance."""
    return np.less_equal(distance, d_min) & np.less_equal(np.abs(heading_error), tolerance)


def endpoint_potential(
    distance: FloatArray, overload: FloatArray, heading_error: FloatArray, p: EndpointParams
) -> FloatArray:
    """The ``potential=heading_fade`` shaping potential Phi = eq. (11) + w_heading * closeness * eq. (13),
    closeness = max(0, 1 - D_T / heading_range): the distance and overload terms everywhere, the heading term
    fading in over the last ``heading_range`` metres (far away, pointing at the target matters, not the final
    heading)."""
    phi = position_reward(distance, overload, p.d_max, p.na_max, p.w_distance, p.w_overload)
    closeness = np.maximum(1.0 - distance / p.heading_range, 0.0)
    phi += p.w_heading * closeness * attitude_reward(heading_error)
    return phi


def approach_path_length(
    distance: FloatArray, bearing: FloatArray, heading_error: FloatArray, turn_radius: float
) -> FloatArray:
    """An estimate of the path to go [m]: turn onto the line of sight, fly it, turn onto psi_T at the target,
    each turn at full rate: D_T + R (abs(delta_psi_T) + abs(wrap(delta_psi_c - delta_psi_T))).

    delta_psi_T is eq. (7)'s bearing and delta_psi_c - delta_psi_T = psi_T - psi_los the angle from the line of
    sight to the target heading (eq. 9's error once the aircraft points at the target). It ignores that the
    turns move the aircraft, so it is not the optimum (``ddpg_uav.reference.optimum.endpoint_min_time``), and it uses no
    optimum routine."""
    length = np.abs(wrap_angle(heading_error - bearing))
    length += np.abs(bearing)
    length *= turn_radius
    length += distance
    return length


def approach_path_potential(
    distance: FloatArray, bearing: FloatArray, overload: FloatArray, heading_error: FloatArray, p: EndpointParams
) -> FloatArray:
    """The ``potential=approach_path`` shaping potential: eq. (11) with D_T replaced by
    :func:`approach_path_length` (so a metre less to go is worth what it is in eq. 11)."""
    length = approach_path_length(distance, bearing, heading_error, p.turn_radius)
    return position_reward(length, overload, p.d_max, p.na_max, p.w_distance, p.w_overload)


class EndpointVectorEnv(UAVVectorEnv[EndpointParams]):
    """Endpoint task: N UAVs, each to fly into the ring D_T <= d_min around a fixed point on a heading within
    ``heading_tolerance`` of the target heading psi_T (``UAVEndpoint-v0``).

    ## Description

    The constraint of the paper's title: section 2.3 and Fig. 2 define the target position X_TGT and the
    entry yaw psi_T together; the paper's experiments take them one at a time (position task, attitude task).
    Here both must hold at the same decision, as on a runway approach or an attack axis. Flight model, speed,
    na_max, dt, turn model, wind and turbulence options and arena are the position task's.

    ## Action Space

    ``Box(-1, 1, (N, 1), float32)``: a = N_a / na_max, N_a > 0 a right turn (psi_c decreases). Finite actions
    outside [-1, 1] are clipped; NaN/inf or a shape other than (N, 1) raise ValueError.

    ## Observation Space

    ``Box((N, 4), float32)``, the paper's relative quantities:

    | Num | Observation                                           | Min | Max                           |
    |-----|-------------------------------------------------------|-----|-------------------------------|
    | 0   | D_T / d_max, horizontal distance to the target point  | 0   | arena diagonal / d_max (4.42) |
    | 1   | delta_psi_T / pi, signed bearing of the target, + left | -1  | 1                             |
    | 2   | delta_psi_c / pi = wrap(psi_T - psi_c) / pi, eq. (9)  | -1  | 1                             |
    | 3   | abs(N_a) / na_max, the action just applied            | 0   | 1                             |

    With ``params.signed_action_obs`` entry 3 is the signed N_a / na_max of the action just applied, in [-1, 1].
    With ``params.step_turn_obs`` entries 4 and 5 follow, entries 1 and 2 in units of one decision's full-rate
    turn w dt = g na_max dt / v, clipped: clip(delta_psi_T / (w dt), -1, 1), clip(delta_psi_c / (w dt), -1, 1).
    With ``params.last_command_obs`` false entry 3 is left out (the entries after it move up one; needs
    ``w_overload=0`` under shaping).

    ## Rewards

    ``reward=shaped`` (default): gamma Phi(s') - Phi(s) (Phi = 0 at a terminal state), plus eq. (14) on
    termination: potential-based shaping, so the optimal policy is the sparse +-1 problem's; no optimum routine
    is used. ``params.potential``: ``approach_path`` (default), Phi = eq. (11) with D_T replaced by an estimate
    of the path to go, D_T + R (abs(delta_psi_T) + abs(wrap(delta_psi_c - delta_psi_T))), R = v^2 / (g na_max)
    (:func:`approach_path_potential`); ``heading_fade``, Phi = eq. (11) + w_heading * max(0, 1 - D_T /
    heading_range) * eq. (13) (:func:`endpoint_potential`). ``reward=paper``: eq. (11) + eq. (13) every step (the
    printed per-step terms summed), plus eq. (14) on termination.
    With ``params.action_rate_cost`` = c > 0 every step also pays -c abs(a_t - a_{t-1}) (a_{-1} = 0 at a start),
    with ``params.overload_cost`` = c > 0 -c abs(a_t), and with ``params.time_cost`` = c > 0 -c, as the position
    task's.

    ## Starting State

    Target at the arena centre (mid-height), psi_T uniform in [-pi, pi). Aircraft level at v = speed,
    start_distance uniform in [start_distance_min, start_distance_max] (2-6 km) at a uniform bearing, with a
    uniform heading. Drawn from ``self.np_random``: starts, then psi_T, then wind and turbulence if any.

    ## Episode End

    1. Termination, success: D_T <= d_min and abs(delta_psi_c) <= heading_tolerance at the same decision;
       reward eq. (14) = +1. Entering the ring off heading does not end the episode.
    2. Termination, failure: leaving the arena; reward eq. (14) = -1.
    3. Truncation: ``max_steps`` decisions (800 = 80 s).

    ## Info

    As the position task's (``final_obs``, ``_final_obs``, ``success``, ``distance``, ``state``), plus
    ``heading_error`` delta_psi_c [rad]; ``target`` is (N, 3) [x, z, psi_T].

    ## Arguments

    ``num_envs``, ``params`` (:class:`~ddpg_uav.envs.params.EndpointParams`, a mapping of its fields, or None),
    ``render_mode`` as the position task's. ``gymnasium.make_vec("UAVEndpoint-v0", num_envs=N)`` returns this
    class. ``reset(options={"state": ..., "target": (3,) or (N, 3) [x, z, psi_T]})`` sets starts.
    """

    params_type = EndpointParams
    error_key = "distance"
    extra_info_keys = ("heading_error",)
    render_task = "endpoint"
    target_shape = (3,)
    # mirrored through the vertical plane along the line of sight: distance and |N_a| stay, both angles and N_a
    # change sign (the target heading is mirrored with the aircraft)
    mirror_signs = ((1.0, -1.0, -1.0, 1.0), (-1.0,))
    action_obs_index = 3
    angle_obs_indices = (1, 2)

    def __init__(
        self,
        num_envs: int = 1,
        params: EndpointParams | Mapping[str, Any] | None = None,
        render_mode: str | None = None,
    ):
        super().__init__(num_envs, params, render_mode)

    def _observation_bounds(self) -> tuple[Obs, Obs]:
        p = self.params
        diagonal = math.hypot(p.arena_x, p.arena_z)
        low = np.array([0.0, -1.0, -1.0, 0.0], dtype=np.float32)
        high = np.array([diagonal / p.d_max, 1.0, 1.0, 1.0], dtype=np.float32)
        return low, high

    def _sample(self, rng: np.random.Generator, k: int) -> tuple[FloatArray, FloatArray]:
        p = self.params
        u = rng.random((4, k))  # the position task's three start rows, then psi_T
        target = np.empty((k, 3))
        target[:, 0] = 0.5 * p.arena_x
        target[:, 1] = 0.5 * p.arena_z
        target[:, 2] = -math.pi + 2.0 * math.pi * u[3]
        return ring_starts(p, u[:3]), target

    def _outcome(
        self, state: FloatArray, target: FloatArray, overload: FloatArray
    ) -> tuple[Obs, FloatArray, npt.NDArray[np.bool_], FloatArray]:
        p = self.params
        distance, bearing = distance_and_bearing(state[3], state[5], target[:, 0], target[:, 1], state[2])
        heading_error = wrap_angle(target[:, 2] - state[2])
        obs = np.empty((distance.shape[0], self._layout_width), dtype=np.float32)
        np.multiply(distance, 1.0 / p.d_max, out=obs[:, 0])
        np.multiply(bearing, 1.0 / math.pi, out=obs[:, 1])
        np.multiply(heading_error, 1.0 / math.pi, out=obs[:, 2])
        np.multiply(overload, 1.0 / p.na_max, out=obs[:, 3])
        if p.reward is RewardForm.PAPER:  # the printed per-step terms summed: eq. (11) + eq. (13)
            phi = position_reward(distance, overload, p.d_max, p.na_max, p.w_distance, p.w_overload)
            phi += attitude_reward(heading_error)
        elif p.potential is EndpointPotential.APPROACH_PATH:
            phi = approach_path_potential(distance, bearing, overload, heading_error, p)
        else:
            phi = endpoint_potential(distance, overload, heading_error, p)
        success = endpoint_success(distance, heading_error, p.d_min, p.heading_tolerance)
        return self._finish_observation(obs), phi, success, distance

    def _extra_info(self) -> dict[str, FloatArray]:
        return {"heading_error": wrap_angle(self._target[:, 2] - self._state[2])}

    def _parse_target(self, value: Any) -> FloatArray:
        n = self.num_envs
        t = np.asarray(value, dtype=np.float64)
        if t.shape not in ((3,), (n, 3)):
            raise ValueError(f"options['target'] must have shape (3,) or ({n}, 3) [x, z, psi_T], got {t.shape}")
        t = np.broadcast_to(t, (n, 3))
        p = self.params
        inside = (t[:, 0] >= 0).all() and (t[:, 1] >= 0).all() and (t[:, 0] <= p.arena_x).all()
        if not (np.isfinite(t).all() and inside and (t[:, 1] <= p.arena_z).all()):
            raise ValueError("options['target'] must be finite [x, z, psi_T] with (x, z) inside the arena")
        return np.array(t)


class EndpointEnv(UAVEnv[EndpointParams]):
    """Endpoint task, one aircraft, as a ``gymnasium.Env`` (``gymnasium.make("UAVEndpoint-v0", params=...)``).

    The task of :class:`EndpointVectorEnv` (see there for the full spec) with single-aircraft shapes: action
    ``Box(-1, 1, (1,), float32)``; observation ``Box((4,), float32)`` [D_T / d_max, delta_psi_T / pi,
    delta_psi_c / pi, abs(N_a) / na_max]; termination on D_T <= d_min with abs(delta_psi_c) <= the heading
    tolerance, or leaving the arena; truncation after ``max_steps``. No autoreset. ``info``: ``"success"``,
    ``"distance"`` [m], ``"heading_error"`` [rad], ``"state"`` (6,), ``"target"`` (3,) [x, z, psi_T].
    """

    vector_type = EndpointVectorEnv

    def __init__(self, params: EndpointParams | Mapping[str, Any] | None = None, render_mode: str | None = None):
        super().__init__(params, render_mode)
