"""The moving-target tasks (issue 48): intercept a target aircraft (``UAVIntercept-v0``), or enter its six o'clock
(``UAVTailEntry-v0``). Our aircraft is the planar tasks' (eqs. 3-5); the target flies as ``ddpg_uav.sim.target_motion``
says."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar, TypeVar

import numpy as np

from ddpg_uav.envs.base import BoolArray, FloatArray, Obs, UAVVectorEnv, wrap_angle
from ddpg_uav.envs.endpoint import approach_path_length
from ddpg_uav.envs.params import InterceptParams, TailEntryParams, TargetMotion
from ddpg_uav.envs.position import distance_and_bearing, ring_starts
from ddpg_uav.envs.rewards import position_reward
from ddpg_uav.envs.single import UAVEnv
from ddpg_uav.sim.target_motion import (
    AMPLITUDE,
    MEAN_HEADING,
    MOTION,
    MOTIONS,
    OMEGA,
    PHASE,
    PSI,
    RATE,
    SPEED,
    TARGET_COLUMNS,
    TURN,
    WEAVE,
    X,
    Z,
    advance_targets,
)

__all__ = [
    "MOVING_TARGET_TASKS",
    "Geometry",
    "relative_geometry",
    "tail_entry_success",
    "target_state",
    "InterceptVectorEnv",
    "InterceptEnv",
    "TailEntryVectorEnv",
    "TailEntryEnv",
]

MOVING_TARGET_TASKS: tuple[str, ...] = ("intercept", "tail_entry")
"""The tasks whose target moves (each env's ``task_name``): their replays and videos fly it along its track."""
PT = TypeVar("PT", bound=InterceptParams)
_MOTION_CODE = {TargetMotion(name): code for code, name in enumerate(MOTIONS)}


class Geometry:
    """Range R [m], bearing delta [rad] (eq. 7: the target's, + left), aspect A [rad], closure rate V_c [m/s] and
    heading error wrap(psi_T - psi_c) [rad] of N (aircraft, target) pairs.

    With lambda = psi_c + delta the line of sight from us to the target: A = wrap(lambda - psi_T), 0 when we are
    dead astern of the target (it flies straight away from us), +-pi head-on, A > 0 on its right side;
    V_c = -dR/dt = v cos(delta) - v_T cos(A); the line of sight turns at dlambda/dt = (v sin(delta) - v_T sin(A)) / R.
    """

    def __init__(self, state: FloatArray, target: FloatArray) -> None:
        self.range, self.bearing = distance_and_bearing(state[3], state[5], target[:, X], target[:, Z], state[2])
        self.aspect = wrap_angle(self.bearing + state[2] - target[:, PSI])
        self.closure = state[0] * np.cos(self.bearing) - target[:, SPEED] * np.cos(self.aspect)
        self.heading_error = wrap_angle(target[:, PSI] - state[2])


def relative_geometry(state: FloatArray, target: FloatArray) -> Geometry:
    """:class:`Geometry` of aircraft states (6, N) and target rows (N, 10) (``ddpg_uav.sim.target_motion``)."""
    return Geometry(state, target)


def tail_entry_success(
    distance: FloatArray, aspect: FloatArray, heading_error: FloatArray, d_min: float, tolerance: float
) -> BoolArray:
    """The six o'clock: R <= d_min, in the rear hemisphere ((p - p_T) . u_T = -R cos(A) <= 0, i.e. abs(A) <= pi/2)
    and abs(wrap(psi_T - psi_c)) <= tolerance, at the same decision."""
    return (distance <= d_min) & (np.cos(aspect) >= 0.0) & (np.abs(heading_error) <= tolerance)


def target_state(target: FloatArray, height: FloatArray) -> FloatArray:
    """(N, 6) target states in our state's columns (v_T, theta = 0, psi_T, x, y, z), ``height`` y [m]."""
    n = target.shape[0]
    return np.stack([target[:, SPEED], np.zeros(n), target[:, PSI], target[:, X], height, target[:, Z]], 1)


class _MovingTargetVectorEnv(UAVVectorEnv[PT]):
    """The shared part of the two moving-target envs; see :class:`InterceptVectorEnv` for the spec."""

    error_key = "distance"
    extra_info_keys = ("aspect", "closure", "heading_error")
    render_task = "endpoint"  # the ring around the target and its heading, redrawn as it moves
    target_shape = (len(TARGET_COLUMNS),)
    # mirrored through the vertical plane along the line of sight: range, closure, speed and |N_a| stay; the
    # bearing, the aspect and N_a change sign (the target's motion is mirrored with it: exact for every motion)
    mirror_signs = ((1.0, -1.0, -1.0, 1.0, 1.0, 1.0), (-1.0,))
    action_obs_index = 5
    angle_obs_indices = (1, 2)
    task_name: ClassVar[str]

    def __init__(self, num_envs: int = 1, params: PT | Mapping[str, Any] | None = None, render_mode: str | None = None):
        super().__init__(num_envs, params, render_mode)

    def _observation_bounds(self) -> tuple[Obs, Obs]:
        p = self.params
        # we stay in the arena (or the episode ends), the target starts in it and flies at most v_T T
        far = math.hypot(p.arena_x, p.arena_z) + p.target_speed_max * p.speed * p.max_steps * p.dt
        fastest = 1.0 + p.target_speed_max
        low = np.array([0.0, -1.0, -1.0, -fastest, p.target_speed_min, 0.0], dtype=np.float32)
        high = np.array([far / p.d_max, 1.0, 1.0, fastest, p.target_speed_max, 1.0], dtype=np.float32)
        return low, high

    def _sample(self, rng: np.random.Generator, k: int) -> tuple[FloatArray, FloatArray]:
        p = self.params
        u = rng.random((10, k))  # our start (3 rows), then the target's 7, whatever its motion
        target = np.zeros((k, len(TARGET_COLUMNS)))
        target[:, X], target[:, Z] = 0.5 * p.arena_x, 0.5 * p.arena_z
        target[:, PSI] = -math.pi + 2.0 * math.pi * u[3]
        target[:, SPEED] = p.speed * (p.target_speed_min + (p.target_speed_max - p.target_speed_min) * u[4])
        if p.target_motion is TargetMotion.MIXED:
            target[:, MOTION] = np.minimum(np.floor(u[5] * len(MOTIONS)), len(MOTIONS) - 1)
        else:
            target[:, MOTION] = _MOTION_CODE[p.target_motion]
        turn = target[:, MOTION] == TURN
        target[:, RATE] = np.where(turn, p.g * p.target_na_max * (2.0 * u[6] - 1.0) / target[:, SPEED], 0.0)
        target[:, AMPLITUDE] = p.weave_amplitude_min + (p.weave_amplitude_max - p.weave_amplitude_min) * u[7]
        target[:, OMEGA] = 2.0 * math.pi / (p.weave_period_min + (p.weave_period_max - p.weave_period_min) * u[8])
        target[:, PHASE] = 2.0 * math.pi * u[9]
        target[:, MEAN_HEADING] = target[:, PSI] - target[:, AMPLITUDE] * np.sin(target[:, PHASE])
        return ring_starts(p, u[:3]), target

    def _move_targets(self) -> None:
        """The target first (before our aircraft flies the decision), deciding from where we are at its start."""
        p = self.params
        t = np.multiply(self._steps, p.dt, dtype=np.float64)
        advance_targets(self._target, t, p.dt, self._state[3], self._state[5], p.g, p.target_na_max, p.evade_range)

    def _potential(self, geometry: Geometry, overload: FloatArray) -> FloatArray:
        raise NotImplementedError

    def _success(self, geometry: Geometry) -> BoolArray:
        raise NotImplementedError

    def _outcome(
        self, state: FloatArray, target: FloatArray, overload: FloatArray
    ) -> tuple[Obs, FloatArray, BoolArray, FloatArray]:
        p = self.params
        geometry = Geometry(state, target)
        obs = np.empty((geometry.range.shape[0], self._layout_width), dtype=np.float32)
        np.multiply(geometry.range, 1.0 / p.d_max, out=obs[:, 0])
        np.multiply(geometry.bearing, 1.0 / math.pi, out=obs[:, 1])
        np.multiply(geometry.aspect, 1.0 / math.pi, out=obs[:, 2])
        np.multiply(geometry.closure, 1.0 / p.speed, out=obs[:, 3])
        np.multiply(target[:, SPEED], 1.0 / p.speed, out=obs[:, 4])
        np.multiply(overload, 1.0 / p.na_max, out=obs[:, 5])
        phi = self._potential(geometry, overload)
        return self._finish_observation(obs), phi, self._success(geometry), geometry.range

    def _extra_info(self) -> dict[str, FloatArray]:
        geometry = Geometry(self._state, self._target)
        return {"aspect": geometry.aspect, "closure": geometry.closure, "heading_error": geometry.heading_error}

    def _info(self, final_obs: Obs, ended: BoolArray, success: BoolArray, error: FloatArray) -> dict[str, Any]:
        info = super()._info(final_obs, ended, success, error)
        info["target_state"] = target_state(self._target, self._state[4])
        return info

    def _parse_target(self, value: Any) -> FloatArray:
        n, width = self.num_envs, len(TARGET_COLUMNS)
        t = np.asarray(value, dtype=np.float64)
        if t.shape not in ((width,), (n, width)):
            raise ValueError(f"options['target'] must have shape ({width},) or ({n}, {width}) {TARGET_COLUMNS}")
        t = np.array(np.broadcast_to(t, (n, width)))
        p = self.params
        inside = (t[:, X] >= 0).all() and (t[:, Z] >= 0).all() and (t[:, X] <= p.arena_x).all()
        codes = np.isin(t[:, MOTION], np.arange(len(MOTIONS)))
        if not (np.isfinite(t).all() and inside and (t[:, Z] <= p.arena_z).all() and codes.all()):
            raise ValueError(
                "options['target'] must be finite target rows with (x, z) inside the arena and motion a code of "
                f"{MOTIONS}"
            )
        if not (t[:, SPEED] > 0).all():
            raise ValueError("options['target'] speeds must be > 0")
        weave = t[:, MOTION] == WEAVE  # the weave's mean heading follows from its start heading
        t[:, MEAN_HEADING] = np.where(weave, t[:, PSI] - t[:, AMPLITUDE] * np.sin(t[:, PHASE]), t[:, MEAN_HEADING])
        return t


class InterceptVectorEnv(_MovingTargetVectorEnv[InterceptParams]):
    """Intercept task: N UAVs, each to come within d_min of a target aircraft, any heading (``UAVIntercept-v0``).

    ## Description

    Issue 48. Our aircraft is the position task's: eq. (3) by RK4 over each decision with the command held, the
    coordinated level turn of eqs. (4)-(5) as corrected (PAPER-NOTES item 2). The target flies level at our height
    at a constant speed v_T, uniform in [target_speed_min, target_speed_max] x our speed (0.4-0.8), its heading as
    ``params.target_motion`` says (``ddpg_uav.sim.target_motion``): ``straight``; ``turn``, a constant rate
    g N_T / v_T with N_T uniform in [-target_na_max, target_na_max]; ``weave``, psi_T = psi_mean + a sin(2 pi t /
    P + phase) with a, P and the phase uniform in their params' ranges; ``evade``, straight until we are in its
    rear hemisphere within ``evade_range``, then a full-rate turn (g target_na_max / v_T) away from our side, held
    while we stay there; ``mixed`` (the default), one of the four per episode, uniformly. Each decision the target
    moves first (the evader decides from where we are at the decision's start), then we do.

    ## Action Space

    ``Box(-1, 1, (N, 1), float32)``: a = N_a / na_max, N_a > 0 a right turn, as the position task's.

    ## Observation Space

    ``Box((N, 6), float32)``, relative quantities in the paper's style (eq. 6 with the target's motion):

    | Num | Observation                                                        | Min          | Max             |
    |-----|--------------------------------------------------------------------|--------------|-----------------|
    | 0   | R / d_max, the range (horizontal distance to the target)           | 0            | see below       |
    | 1   | delta / pi, eq. (7)'s signed bearing of the target, + left          | -1           | 1               |
    | 2   | A / pi, the target's aspect angle A = wrap(lambda - psi_T)          | -1           | 1               |
    | 3   | V_c / v, closure rate -dR/dt = v cos(delta) - v_T cos(A) over v     | -(1 + k_max) | 1 + k_max       |
    | 4   | v_T / v, the target's speed over ours                              | k_min        | k_max           |
    | 5   | abs(N_a) / na_max, the action just applied                         | 0            | 1               |

    lambda = psi_c + delta is the line of sight from us to the target; A = 0 when we are dead astern of it, +-pi
    head-on, A > 0 on its right side; the heading error is wrap(psi_T - psi_c) = wrap(delta - A), and the line of
    sight turns at (v sin(delta) - v_T sin(A)) / R: the observation holds everything a guidance law needs but the
    target's turn rate. Max of entry 0: (arena diagonal + k_max v max_steps dt) / d_max. k_min, k_max are
    ``target_speed_min`` and ``target_speed_max``. ``signed_action_obs``, ``step_turn_obs`` (entries 1 and 2 in
    turn steps appended) and ``last_command_obs`` act as in the position task.

    ## Rewards

    ``reward=shaped`` (default): gamma Phi(s') - Phi(s) (Phi = 0 at a terminal state), plus eq. (14) on
    termination, Phi = eq. (11) on the range: w_distance (d_max - R) / d_max + w_overload (na_max - N_y) / na_max.
    ``reward=paper``: Phi every step, plus eq. (14). ``action_rate_cost``, ``overload_cost`` and ``time_cost`` as
    the position task's.

    ## Starting State

    The target at the arena centre (mid-height) with a uniform heading, its speed and motion drawn as above. Our
    aircraft level at v = speed, start_distance uniform in [start_distance_min, start_distance_max] (2-5 km) from
    the target at a uniform bearing, with a uniform heading. Drawn from ``self.np_random`` only, ten uniforms per
    episode whatever the motion: our three (as the position task), then the target's heading, speed, motion (for
    ``mixed``), turn load, weave amplitude, period and phase.

    ## Episode End

    1. Termination, success: R <= d_min (any heading); reward eq. (14) = +1.
    2. Termination, failure: our aircraft leaves the arena (100 km x 100 km by default); -1. The target may leave
       it: that ends nothing.
    3. Truncation: ``max_steps`` decisions (1500 = 150 s).

    ## Info

    ``final_obs``, ``_final_obs``, ``success``, ``distance`` (R [m]), ``state`` (N, 6) ours (v, theta, psi_c, x, y,
    z), ``target_state`` (N, 6) the target's in the same columns (v_T, 0, psi_T, x, y, z), ``aspect`` A [rad],
    ``closure`` V_c [m/s], ``heading_error`` wrap(psi_T - psi_c) [rad], and ``target`` (N, 10), the target rows of
    ``ddpg_uav.sim.target_motion.TARGET_COLUMNS`` (its motion and that motion's constants); at reset and every step,
    before any autoreset.

    ## Arguments

    ``num_envs``, ``params`` (:class:`~ddpg_uav.envs.params.InterceptParams`, a mapping of its fields, or None),
    ``render_mode`` as the position task's; ``gymnasium.make_vec("UAVIntercept-v0", num_envs=N, params={...})``
    returns this class. ``reset(options={"state": (N, 6), "target": (10,) or (N, 10) target rows})`` sets starts
    (the episode clock starts at 0: a weave row's mean heading is recomputed from its psi, amplitude and phase).
    ``state_dict()`` / ``load_state_dict()`` save and restore everything the next step depends on (the target rows
    included), for exact resume.
    """

    params_type = InterceptParams
    task_name = "intercept"

    def _potential(self, geometry: Geometry, overload: FloatArray) -> FloatArray:
        p = self.params
        return position_reward(geometry.range, overload, p.d_max, p.na_max, p.w_distance, p.w_overload)

    def _success(self, geometry: Geometry) -> BoolArray:
        return np.less_equal(geometry.range, self.params.d_min)


class TailEntryVectorEnv(_MovingTargetVectorEnv[TailEntryParams]):
    """Tail-entry task: N UAVs, each to enter a target aircraft's six o'clock (``UAVTailEntry-v0``).

    Everything as :class:`InterceptVectorEnv` (flight, target motions, observation, starts, info, arguments)
    but success and the potential.

    ## Episode End

    1. Termination, success, at one decision: R <= d_min, we are in the target's rear hemisphere
       ((p - p_T) . u_T <= 0 with u_T the target's forward unit vector, i.e. abs(A) <= pi/2) and our heading is
       within ``heading_tolerance`` (10 deg) of the target's, abs(wrap(psi_T - psi_c)) <= tolerance; +1. Passing
       within d_min otherwise ends nothing.
    2. Termination, failure: leaving the arena; -1. 3. Truncation: ``max_steps``.

    ## Rewards

    ``reward=shaped`` (default): gamma Phi(s') - Phi(s) plus eq. (14), Phi = eq. (11) with R replaced by the
    endpoint task's path-to-go estimate towards the six: R + R_turn (abs(delta) + abs(A)) (``approach_path_length``
    with the target heading as the entry heading, R_turn = v^2 / (g na_max)): turn onto the line of sight, fly it,
    turn onto psi_T; zero in both angles is dead astern, pointing at the target. ``reward=paper``: Phi every step.
    """

    params_type = TailEntryParams
    task_name = "tail_entry"

    def _potential(self, geometry: Geometry, overload: FloatArray) -> FloatArray:
        p = self.params
        to_go = approach_path_length(geometry.range, geometry.bearing, geometry.heading_error, p.turn_radius)
        return position_reward(to_go, overload, p.d_max, p.na_max, p.w_distance, p.w_overload)

    def _success(self, geometry: Geometry) -> BoolArray:
        p = self.params
        return tail_entry_success(geometry.range, geometry.aspect, geometry.heading_error, p.d_min, p.heading_tolerance)


class _MovingTargetEnv(UAVEnv[PT]):
    """One aircraft of a moving-target task; ``info["target_state"]`` is (6,)."""

    def _unbatch(self, info: dict[str, Any]) -> dict[str, Any]:
        out = super()._unbatch(info)
        out["target_state"] = info["target_state"][0]
        return out


class InterceptEnv(_MovingTargetEnv[InterceptParams]):
    """Intercept task, one aircraft, as a ``gymnasium.Env`` (``gymnasium.make("UAVIntercept-v0", params=...)``):
    :class:`InterceptVectorEnv`'s task with single-aircraft shapes (observation (6,), action (1,)), no autoreset;
    ``info`` as there with floats and (6,) / (10,) arrays."""

    vector_type = InterceptVectorEnv

    def __init__(self, params: InterceptParams | Mapping[str, Any] | None = None, render_mode: str | None = None):
        super().__init__(params, render_mode)


class TailEntryEnv(_MovingTargetEnv[TailEntryParams]):
    """Tail-entry task, one aircraft, as a ``gymnasium.Env`` (``gymnasium.make("UAVTailEntry-v0", params=...)``):
    :class:`TailEntryVectorEnv`'s task with single-aircraft shapes."""

    vector_type = TailEntryVectorEnv

    def __init__(self, params: TailEntryParams | Mapping[str, Any] | None = None, render_mode: str | None = None):
        super().__init__(params, render_mode)
