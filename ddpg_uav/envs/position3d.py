"""The 3-D position task (issue 47): reach a sphere around a point with the climb free (``UAVPosition3D-v0``).

:class:`ClimbVectorEnv` is what the 3-D tasks share over base.py's hooks: the two-dimensional action
(a_h, a_v) and its flight (``ddpg_uav.sim.climb_model``), the starts with an altitude difference, the target
(x, y, z[, psi_T]) and the geometry of the observation. The tasks are its subclasses: this module's
:class:`Position3DVectorEnv` and ``endpoint3d.py``'s :class:`~ddpg_uav.envs.endpoint3d.Endpoint3DVectorEnv`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar, TypeVar

import numpy as np
import numpy.typing as npt

from ddpg_uav.envs.base import FloatArray, Obs, UAVVectorEnv
from ddpg_uav.envs.params import Position3DParams
from ddpg_uav.envs.position import distance_and_bearing
from ddpg_uav.envs.rewards import position_reward
from ddpg_uav.envs.single import UAVEnv
from ddpg_uav.sim.climb_model import climb_rk4_inplace, climb_workspace, pitch_command_bounds

__all__ = [
    "climb_commands",
    "sphere_starts",
    "sphere_geometry",
    "ClimbVectorEnv",
    "Position3DVectorEnv",
    "Position3DEnv",
]

C = TypeVar("C", bound=Position3DParams)


def climb_commands(actions: Any, num_envs: int, theta: FloatArray, p: Position3DParams) -> FloatArray:
    """The commands (num_envs, 2) (a_h, a_v) that ``actions`` (num_envs, 2) give: finite actions clipped to
    [-1, 1], then a_v cut into :func:`~ddpg_uav.sim.climb_model.pitch_command_bounds` so abs(theta) stays within
    theta_max; NaN/inf or another shape refused (one-line ValueError)."""
    a = np.asarray(actions, dtype=np.float64)
    if a.shape != (num_envs, 2):
        raise ValueError(f"actions must have shape ({num_envs}, 2) (a_h, a_v), got {a.shape}")
    if not np.isfinite(a).all():
        bad = int(np.flatnonzero(~np.isfinite(a).all(axis=1))[0])
        raise ValueError(f"actions must be finite (no NaN/inf), got {a[bad].tolist()} for env {bad}")
    commands = np.clip(a, -1.0, 1.0)
    low, high = pitch_command_bounds(theta, p.speed, p.nv_max, p.theta_max, p.dt, p.g)
    np.clip(commands[:, 1], low, high, out=commands[:, 1])
    return commands


def sphere_starts(p: Position3DParams, u: FloatArray) -> FloatArray:
    """(6, k) start states from four rows of uniform draws u (4, k): level at v = speed, the horizontal distance
    uniform in [start_distance_min, start_distance_max] from the arena centre at a uniform bearing (u[1]), a
    uniform heading (u[2]), and the altitude mid-height - uniform in [-altitude_difference_max,
    altitude_difference_max] (u[3]): the target, at mid-height, lies that far above the start."""
    distance = p.start_distance_min + (p.start_distance_max - p.start_distance_min) * u[0]
    bearing = -math.pi + 2.0 * math.pi * u[1]
    state = np.empty((6, u.shape[1]))
    state[0] = p.speed
    state[1] = 0.0
    state[2] = -math.pi + 2.0 * math.pi * u[2]
    state[3] = 0.5 * p.arena_x + distance * np.cos(bearing)
    state[4] = p.flight_altitude - p.altitude_difference_max * (2.0 * u[3] - 1.0)
    state[5] = 0.5 * p.arena_z - distance * np.sin(bearing)
    return state


def sphere_geometry(
    state: FloatArray, target: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The target (k, >= 3) [x, y, z, ...] seen from the aircraft (6, k): the 3-D distance D_T [m], the horizontal
    distance [m], the signed horizontal bearing delta_psi_T [rad] (eq. 7, + = left), the target's elevation above
    the flight path, delta_theta_T = atan2(y_T - y, horizontal distance) - theta [rad] (+ = above), and the height
    y_T - y [m]."""
    horizontal, bearing = distance_and_bearing(state[3], state[5], target[:, 0], target[:, 2], state[2])
    height = target[:, 1] - state[4]
    elevation = np.arctan2(height, horizontal) - state[1]
    return np.hypot(horizontal, height), horizontal, bearing, elevation, height


class ClimbVectorEnv(UAVVectorEnv[C]):
    """The base of the 3-D tasks: the action (a_h, a_v), its flight, the starts and the target (x, y, z, ...).

    A subclass gives :meth:`_target_extra` (what follows (x, y, z) in a target), :meth:`_outcome` and the class
    facts (params_type, error_key, render_task, target_shape, mirror_signs).
    """

    action_dim = 2
    angle_obs_indices: ClassVar[tuple[int, ...]] = ()

    def __init__(self, num_envs: int = 1, params: C | Mapping[str, Any] | None = None, render_mode: str | None = None):
        super().__init__(num_envs, params, render_mode)
        self._climb_work = climb_workspace(self.num_envs)
        self._neg_g_nh = np.zeros(self.num_envs)
        self._g_nv = np.zeros(self.num_envs)

    # ---- the 3-D hooks --------------------------------------------------------------------------------------

    def _target_extra(self, rng: np.random.Generator, k: int) -> FloatArray:
        """(k, target_shape[0] - 3): the target's entries after (x, y, z), drawn after the starts."""
        return np.empty((k, 0))

    def _sample(self, rng: np.random.Generator, k: int) -> tuple[FloatArray, FloatArray]:
        p = self.params
        state = sphere_starts(p, rng.random((4, k)))
        target = np.empty((k, 3))
        target[:, 0], target[:, 1], target[:, 2] = 0.5 * p.arena_x, p.flight_altitude, 0.5 * p.arena_z
        return state, np.concatenate([target, self._target_extra(rng, k)], axis=1)

    def _commands(self, actions: Any) -> tuple[FloatArray, FloatArray]:
        commands = climb_commands(actions, self.num_envs, self._state[1], self.params)
        return commands, commands  # _outcome shows the commands flown (after the a_v cut)

    def _fly(self, commands: FloatArray) -> None:
        """In place: every aircraft one decision on under (a_h, a_v) (``ddpg_uav.sim.climb_model``), then the air mass's
        motion (the planar tasks' wind and gusts)."""
        p = self.params
        np.multiply(commands[:, 0], p.na_max, out=self._neg_g_nh)
        np.multiply(self._neg_g_nh, -p.g, out=self._neg_g_nh)  # -g N_a, as dynamics.control_terms computes it
        np.multiply(commands[:, 1], p.nv_max, out=self._g_nv)
        np.multiply(self._g_nv, p.g, out=self._g_nv)
        air = self._flight.air
        gust = air.gust_velocity(self._state[2])
        climb_rk4_inplace(self._state, self._neg_g_nh, self._g_nv, p.dt, p.substeps, self._climb_work)
        np.clip(self._state[1], -p.theta_max, p.theta_max, out=self._state[1])  # rounding only (the cut holds it)
        air.carry(self._state, gust, self.np_random)

    @staticmethod
    def _command_columns(commands: FloatArray, k: int) -> FloatArray:
        """(k, 2) commands; a reset hands base.py's zeros (k,): no command yet."""
        return np.broadcast_to(commands.reshape(k, -1), (k, 2))

    def _parse_target(self, value: Any) -> FloatArray:
        n, width = self.num_envs, self.target_shape[0]
        names = "[x, y, z]" if width == 3 else "[x, y, z, psi_T]"
        t = np.asarray(value, dtype=np.float64)
        if t.shape not in ((width,), (n, width)):
            raise ValueError(f"options['target'] must have shape ({width},) or ({n}, {width}) {names}, got {t.shape}")
        t = np.broadcast_to(t, (n, width))
        if not (np.isfinite(t).all() and self._arena.contains(t[:, 0], t[:, 1], t[:, 2]).all()):
            raise ValueError(f"options['target'] must be finite {names} with (x, y, z) inside the arena")
        return np.array(t)

    def _observation_head(self, state: FloatArray, target: FloatArray) -> tuple[Obs, FloatArray, FloatArray]:
        """(observation (k, width) with entries 0 and 1 (D_T / d_max, delta_psi_T / pi) filled, D_T, bearing);
        the subclass fills the rest."""
        p = self.params
        distance, horizontal, bearing, elevation, height = sphere_geometry(state, target)
        obs = np.empty((distance.shape[0], self._layout_width), dtype=np.float32)
        obs[:, 0] = distance / p.d_max
        obs[:, 1] = bearing / math.pi
        self._horizontal, self._elevation, self._height = horizontal, elevation, height
        return obs, distance, bearing

    def _observation_tail(self, obs: Obs, state: FloatArray, commands: FloatArray, first: int) -> None:
        """In place: entries first.. of ``obs``: delta_theta_T / pi, theta / theta_max, a_h, a_v."""
        p = self.params
        k = obs.shape[0]
        obs[:, first] = self._elevation / math.pi
        obs[:, first + 1] = state[1] / p.theta_max
        obs[:, first + 2 :] = self._command_columns(commands, k)

    def _climb_length(self) -> FloatArray:
        """The least path length [m] that can make up the height to the target: abs(y_T - y) / sin(theta_max)."""
        return np.abs(self._height) / math.sin(self.params.theta_max)


class Position3DVectorEnv(ClimbVectorEnv[Position3DParams]):
    """3-D position task: N UAVs, each to fly from a random start into the sphere D_T <= d_min around a point,
    climbing or descending on the way (``UAVPosition3D-v0``).

    ## Description

    Issue 47's first 3-D task. Flight is eq. (3) with the climb free at constant speed (``ddpg_uav.sim.climb_model``):
    N_x = sin(theta), N_y sin(gamma_c) = a_h na_max (the planar tasks' N_a), N_y cos(gamma_c) = cos(theta) +
    a_v nv_max, integrated with RK4 over each decision ``dt`` with the command held. The planar tasks' wind and
    turbulence options apply (horizontal, as there).

    ## Action Space

    ``Box(-1, 1, (N, 2), float32)``: (a_h, a_v). a_h = N_a / na_max, > 0 a right turn (psi_c decreases), turn
    rate g na_max a_h / (v cos theta); a_v > 0 pitches the path up at g nv_max a_v / v. Finite actions outside
    [-1, 1] are clipped to it, then a_v is cut so that abs(theta) <= theta_max after the decision
    (``ddpg_uav.sim.climb_model.pitch_command_bounds``); NaN/inf or another shape raise ValueError.

    ## Observation Space

    ``Box((N, 6), float32)``:

    | Num | Observation                                                        | Min | Max                      |
    |-----|--------------------------------------------------------------------|-----|--------------------------|
    | 0   | D_T / d_max, 3-D distance to the target                            | 0   | arena diagonal / d_max   |
    | 1   | delta_psi_T / pi, signed horizontal bearing (eq. 7), + = left      | -1  | 1                        |
    | 2   | delta_theta_T / pi, elevation of the target above the flight path  | -1  | 1                        |
    | 3   | theta / theta_max                                                  | -1  | 1                        |
    | 4   | a_h, the horizontal command just flown (0 at a start)              | -1  | 1                        |
    | 5   | a_v, the vertical command just flown (after its cut)               | -1  | 1                        |

    delta_theta_T = atan2(y_T - y, horizontal distance) - theta. A step that leaves the arena is clipped into
    the bounds (it ends the episode).

    ## Rewards

    Phi(s) = eq. (11) with D_T replaced by max(D_T, abs(y_T - y) / sin(theta_max)) (the least path that makes
    up the height: far below or above the target, a spiral's length counts) and N_y = abs(a_h) na_max.
    ``reward=shaped`` (default): r = shaping_gamma Phi(s') - Phi(s), Phi = 0 at a terminal state, plus eq. (14)
    on termination (potential-based shaping: the sparse +-1 problem's optimal policy). ``reward=paper``: Phi(s')
    every step plus eq. (14).

    ## Starting State

    Target at the arena centre, mid-height (arena_height / 2). Aircraft level at v = speed, at a horizontal
    distance uniform in [start_distance_min, start_distance_max] (2-6 km), uniform bearing and heading, at the
    target's altitude less a difference uniform in [-altitude_difference_max, altitude_difference_max]
    (+-2 km): a start 2 km from the target and 2 km below it needs a spiral. Drawn from ``self.np_random``:
    four uniform rows (distance, bearing, heading, altitude), then wind and turbulence if any.

    ## Episode End

    1. Termination, success: D_T <= d_min (3-D), reward eq. (14) = +1.
    2. Termination, failure: leaving the arena: the ground (y < 0), the ceiling (y > arena_height) or a side
       (x, z outside [0, arena]); reward -1.
    3. Truncation: ``max_steps`` decisions (800 = 80 s).

    ## Info

    ``final_obs``, ``_final_obs``, ``success`` and ``distance`` (3-D D_T [m]) as the planar tasks'; ``state``
    (N, 6) float64 (v, theta, psi_c, x, y, z); ``target`` (N, 3) [x, y, z] [m]. ``reset`` returns the same keys.

    ## Arguments

    ``num_envs`` (int >= 1), ``params`` (:class:`~ddpg_uav.envs.params.Position3DParams`: ``speed``, ``na_max``,
    ``nv_max``, ``theta_max``, ``d_min``, ``max_steps``, ...; a mapping of its fields, or None), ``render_mode``
    (None or ``"rgb_array"``: the plan view over the side view, ``ddpg_uav.envs.render.ClimbRenderer``).
    ``gymnasium.make_vec("UAVPosition3D-v0", num_envs=N)`` returns this class.
    ``reset(options={"state": (N, 6) or (6,), "target": (N, 3) or (3,) [x, y, z]})`` sets starts. Randomness
    only from ``self.np_random``; ``state_dict`` / ``load_state_dict`` resume exactly.
    """

    params_type = Position3DParams
    error_key = "distance"
    render_task = "position3d"
    target_shape = (3,)
    # mirrored through the vertical plane along the line of sight: the bearing and a_h change sign
    mirror_signs = ((1.0, -1.0, 1.0, 1.0, -1.0, 1.0), (-1.0, 1.0))

    def __init__(
        self,
        num_envs: int = 1,
        params: Position3DParams | Mapping[str, Any] | None = None,
        render_mode: str | None = None,
    ):
        super().__init__(num_envs, params, render_mode)

    def _observation_bounds(self) -> tuple[Obs, Obs]:
        p = self.params
        diagonal = math.sqrt(p.arena_x**2 + p.arena_z**2 + p.arena_height**2)
        low = np.array([0.0, -1.0, -1.0, -1.0, -1.0, -1.0], dtype=np.float32)
        high = np.array([diagonal / p.d_max, 1.0, 1.0, 1.0, 1.0, 1.0], dtype=np.float32)
        return low, high

    def _outcome(
        self, state: FloatArray, target: FloatArray, overload: FloatArray
    ) -> tuple[Obs, FloatArray, npt.NDArray[np.bool_], FloatArray]:
        p = self.params
        obs, distance, _ = self._observation_head(state, target)
        self._observation_tail(obs, state, overload, 2)
        lateral = np.abs(self._command_columns(overload, obs.shape[0])[:, 0]) * p.na_max
        length = np.maximum(distance, self._climb_length())
        phi = position_reward(length, lateral, p.d_max, p.na_max, p.w_distance, p.w_overload)
        return obs, phi, np.less_equal(distance, p.d_min), distance


class Position3DEnv(UAVEnv[Position3DParams]):
    """3-D position task, one aircraft, as a ``gymnasium.Env`` (``gymnasium.make("UAVPosition3D-v0")``): the task
    of :class:`Position3DVectorEnv` (the spec) with action ``Box(-1, 1, (2,))``, observation ``Box((6,))``, no
    autoreset; ``info``: ``success``, ``distance`` [m], ``state`` (6,), ``target`` (3,) [x, y, z]."""

    vector_type = Position3DVectorEnv

    def __init__(self, params: Position3DParams | Mapping[str, Any] | None = None, render_mode: str | None = None):
        super().__init__(params, render_mode)
