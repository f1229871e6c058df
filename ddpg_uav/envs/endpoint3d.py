"""The 3-D endpoint task (issue 47): the sphere around a point, entered on a heading (``UAVEndpoint3D-v0``)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from ddpg_uav.envs.base import FloatArray, Obs, wrap_angle
from ddpg_uav.envs.endpoint import approach_path_length, endpoint_success
from ddpg_uav.envs.params import Endpoint3DParams, RewardForm
from ddpg_uav.envs.position3d import ClimbVectorEnv
from ddpg_uav.envs.rewards import attitude_reward, position_reward
from ddpg_uav.envs.single import UAVEnv

__all__ = ["Endpoint3DVectorEnv", "Endpoint3DEnv"]


class Endpoint3DVectorEnv(ClimbVectorEnv[Endpoint3DParams]):
    """3-D endpoint task: N UAVs, each to fly into the sphere D_T <= d_min around a point on a heading psi_c within
    ``heading_tolerance`` of the target heading psi_T (``UAVEndpoint3D-v0``).

    ## Description

    The planar endpoint task (``UAVEndpoint-v0``) with the climb free: the flight, the action and its cut, the
    starts, the arena and its ends are :class:`~ddpg_uav.envs.position3d.Position3DVectorEnv`'s (see there).
    The heading is the horizontal track angle psi_c; theta is free at the entry.

    ## Action Space

    ``Box(-1, 1, (N, 2), float32)``: (a_h, a_v), as the 3-D position task's.

    ## Observation Space

    ``Box((N, 7), float32)``:

    | Num | Observation                                                        | Min | Max                      |
    |-----|--------------------------------------------------------------------|-----|--------------------------|
    | 0   | D_T / d_max, 3-D distance to the target                            | 0   | arena diagonal / d_max   |
    | 1   | delta_psi_T / pi, signed horizontal bearing (eq. 7), + = left      | -1  | 1                        |
    | 2   | delta_psi_c / pi = wrap(psi_T - psi_c) / pi, eq. (9)               | -1  | 1                        |
    | 3   | delta_theta_T / pi, elevation of the target above the flight path  | -1  | 1                        |
    | 4   | theta / theta_max                                                  | -1  | 1                        |
    | 5   | a_h, the horizontal command just flown (0 at a start)              | -1  | 1                        |
    | 6   | a_v, the vertical command just flown (after its cut)               | -1  | 1                        |

    ## Rewards

    ``reward=shaped`` (default): gamma Phi(s') - Phi(s) (Phi = 0 at a terminal state) plus eq. (14) on
    termination; Phi = eq. (11) with D_T replaced by max(L_h, abs(y_T - y) / sin(theta_max)), L_h the planar
    task's approach-path estimate over the horizontal distance (``ddpg_uav.envs.endpoint.approach_path_length``,
    R = v^2 / (g na_max)), and N_y = abs(a_h) na_max. ``reward=paper``: eq. (11) on the 3-D D_T plus eq. (13)
    every step, plus eq. (14).

    ## Starting State

    The 3-D position task's (target at the arena centre, mid-height; horizontal distance 2-6 km, altitude
    difference uniform in +-2 km), then psi_T uniform in [-pi, pi): five uniform rows from ``self.np_random``.

    ## Episode End

    1. Termination, success: D_T <= d_min and abs(delta_psi_c) <= heading_tolerance at the same decision;
       reward +1. Entering the sphere off heading does not end the episode.
    2. Termination, failure: the ground, the ceiling or a side of the arena; reward -1.
    3. Truncation: ``max_steps`` decisions (1000 = 100 s).

    ## Info

    As the 3-D position task's, plus ``heading_error`` delta_psi_c [rad]; ``target`` is (N, 4) [x, y, z, psi_T].

    ## Arguments

    ``num_envs``, ``params`` (:class:`~ddpg_uav.envs.params.Endpoint3DParams`: the 3-D position task's and
    ``heading_tolerance``), ``render_mode``. ``gymnasium.make_vec("UAVEndpoint3D-v0", num_envs=N)`` returns this
    class. ``reset(options={"state": ..., "target": (4,) or (N, 4) [x, y, z, psi_T]})`` sets starts.
    """

    params_type = Endpoint3DParams
    error_key = "distance"
    extra_info_keys = ("heading_error",)
    render_task = "endpoint3d"
    target_shape = (4,)
    mirror_signs = ((1.0, -1.0, -1.0, 1.0, 1.0, -1.0, 1.0), (-1.0, 1.0))

    def __init__(
        self,
        num_envs: int = 1,
        params: Endpoint3DParams | Mapping[str, Any] | None = None,
        render_mode: str | None = None,
    ):
        super().__init__(num_envs, params, render_mode)

    def _observation_bounds(self) -> tuple[Obs, Obs]:
        p = self.params
        diagonal = math.sqrt(p.arena_x**2 + p.arena_z**2 + p.arena_height**2)
        low = np.full(7, -1.0, dtype=np.float32)
        high = np.ones(7, dtype=np.float32)
        low[0], high[0] = 0.0, diagonal / p.d_max
        return low, high

    def _target_extra(self, rng: np.random.Generator, k: int) -> FloatArray:
        return (-math.pi + 2.0 * math.pi * rng.random(k))[:, None]

    def _outcome(
        self, state: FloatArray, target: FloatArray, overload: FloatArray
    ) -> tuple[Obs, FloatArray, npt.NDArray[np.bool_], FloatArray]:
        p = self.params
        obs, distance, bearing = self._observation_head(state, target)
        heading_error = wrap_angle(target[:, 3] - state[2])
        obs[:, 2] = heading_error / math.pi
        self._observation_tail(obs, state, overload, 3)
        lateral = np.abs(self._command_columns(overload, obs.shape[0])[:, 0]) * p.na_max
        if p.reward is RewardForm.PAPER:
            phi = position_reward(distance, lateral, p.d_max, p.na_max, p.w_distance, p.w_overload)
            phi += attitude_reward(heading_error)
        else:
            planar = approach_path_length(self._horizontal, bearing, heading_error, p.turn_radius)
            length = np.maximum(planar, self._climb_length())
            phi = position_reward(length, lateral, p.d_max, p.na_max, p.w_distance, p.w_overload)
        success = endpoint_success(distance, heading_error, p.d_min, p.heading_tolerance)
        return obs, phi, success, distance

    def _extra_info(self) -> dict[str, FloatArray]:
        return {"heading_error": wrap_angle(self._target[:, 3] - self._state[2])}


class Endpoint3DEnv(UAVEnv[Endpoint3DParams]):
    """3-D endpoint task, one aircraft, as a ``gymnasium.Env`` (``gymnasium.make("UAVEndpoint3D-v0")``): the task
    of :class:`Endpoint3DVectorEnv` (the spec) with action ``Box(-1, 1, (2,))``, observation ``Box((7,))``, no
    autoreset; ``info``: ``success``, ``distance`` [m], ``heading_error`` [rad], ``state`` (6,), ``target`` (4,)
    [x, y, z, psi_T]."""

    vector_type = Endpoint3DVectorEnv

    def __init__(self, params: Endpoint3DParams | Mapping[str, Any] | None = None, render_mode: str | None = None):
        super().__init__(params, render_mode)
