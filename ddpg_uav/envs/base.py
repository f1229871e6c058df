"""The base of the tasks' native vector envs: N aircraft stepped together, one episode each, same-step autoreset.

A task (``position.py``, ``attitude.py``, ``endpoint.py``) is a small subclass that supplies the hooks: its
observation bounds, how to draw start states and targets, how to turn (state, target, |N_a|) into (observation,
potential, success, error), and how to parse a ``reset(options=...)`` target. The base keeps the episodes: the
rewards (eq. 14 and the shaping), termination vs truncation, the autoreset, the info and the saved state. The
parts it is made of live beside it: the flight and the air mass (``flight.py``, over ``ddpg_uav.sim``), the
arena (``arena.py``), the costs outside the potential (``costs.py``), the observation layout and its params
(``observation.py``), the argument checks (``checks.py``); the one-aircraft ``gymnasium.Env`` view is
``single.py``.

Sign convention (team contract): x north, y up, z east; angles right-handed about +y (counter-clockwise seen
from above, psi_c = 0 north); N_a > 0 is a right turn; signed errors are positive to the left; so the action
that turns towards the goal is N_a = -sign(delta) * na_max in both tasks.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar, Generic, Optional, TypeVar

import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ddpg_uav.envs.arena import Arena
from ddpg_uav.envs.checks import (
    RENDER_MODES,
    check_num_envs,
    check_render_mode,
    checked_start_states,
    coerce_params,
    generator_from_state,
    na_commands,
    state_array,
)
from ddpg_uav.envs.costs import CommandCosts
from ddpg_uav.envs.flight import PointMassFlight
from ddpg_uav.envs.observation import (
    ObservationLayout,
)
from ddpg_uav.envs.params import FlightParams, RewardForm
from ddpg_uav.envs.rewards import potential_shaping, terminal_reward
from ddpg_uav.sim.dynamics import STATE_DIM

if TYPE_CHECKING:
    from ddpg_uav.envs.render import FlightRenderer

__all__ = ["wrap_angle", "UAVVectorEnv"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Obs = npt.NDArray[np.float32]
P = TypeVar("P", bound=FlightParams)

_TWO_PI = 2.0 * math.pi
_INV_TWO_PI = 1.0 / _TWO_PI
_BELOW_PI = math.nextafter(math.pi, 0.0)


def wrap_angle(angle: npt.ArrayLike, out: FloatArray | None = None) -> FloatArray:
    """Wrap angles [rad] to [-pi, pi): a - 2 pi floor(a / 2 pi + 1/2), then clamped into the interval.

    pi maps to -pi. The clamp only moves values that rounding left a hair outside [-pi, pi) (by an ulp),
    so the half-open interval holds exactly. Cheaper than ``np.mod`` (~2x here); ``out`` may alias ``angle``.
    """
    a = np.asarray(angle, dtype=np.float64)
    if a.ndim == 0:  # numpy's out= arguments refuse 0-d results: wrap a scalar as a 1-element array
        return wrap_angle(a.reshape(1))[0]
    k = np.multiply(a, _INV_TWO_PI)
    k += 0.5
    np.floor(k, out=k)
    k *= _TWO_PI
    r = np.subtract(a, k, out=out)
    np.maximum(r, -math.pi, out=r)
    np.minimum(r, _BELOW_PI, out=r)
    return r


class UAVVectorEnv(ObservationLayout, VectorEnv[Obs, Obs, np.ndarray], Generic[P]):
    """Base of the native vector envs; see :class:`~ddpg_uav.envs.position.PositionVectorEnv` for the spec.

    State is kept as structure-of-arrays (6, N) so every ufunc runs on contiguous rows; buffers are
    preallocated; the only Python-level branching per step is "did any aircraft end", and the ending
    aircraft are handled by index (there is no loop over aircraft anywhere).
    """

    metadata: dict[str, Any] = {
        "render_modes": RENDER_MODES,
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.SAME_STEP,
    }
    # "position" | "attitude" | "endpoint" (a plan view) | "position3d" | "endpoint3d" (plan and side view): what a
    # frame draws around the aircraft (ddpg_uav.envs.render.make_renderer)
    render_task: ClassVar[str]
    # the task a frame's title names where it is drawn in another task's view (the moving targets'); None: render_task
    task_name: ClassVar[Optional[str]] = None
    params_type: ClassVar[type[FlightParams]]
    single_observation_space: spaces.Box
    error_key: ClassVar[str]  # info key of the task's error measure ("distance" | "heading_error")
    extra_info_keys: ClassVar[tuple[str, ...]] = ()  # more per-aircraft info arrays, from _extra_info()
    target_shape: ClassVar[tuple[int, ...]]  # shape of one aircraft's target: (2,) or ()
    action_dim: ClassVar[int] = 1  # the action's width: N_a / na_max (the 3-D tasks: (a_h, a_v))

    def __init__(self, num_envs: int = 1, params: P | Mapping[str, Any] | None = None, render_mode: str | None = None):
        self.num_envs = check_num_envs(num_envs)
        check_render_mode(render_mode)
        self.render_mode = render_mode
        self.params: P = coerce_params(self.params_type, params)  # type: ignore[assignment]
        p = self.params
        n = self.num_envs
        self.single_observation_space = self._shaped_observation_space(p, *self._observation_bounds())
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(self.action_dim,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.metadata = dict(self.metadata, render_fps=round(1.0 / p.dt))
        self._shaped = p.reward is RewardForm.SHAPED
        self._arena = Arena(p)
        self._flight = PointMassFlight(p, n)
        self._costs = CommandCosts(p, n)
        self._state = np.zeros((STATE_DIM, n))
        self._target = np.zeros((n, *self.target_shape))
        self._phi = np.zeros(n)
        self._steps = np.zeros(n, dtype=np.int64)
        self._renderers: list[FlightRenderer] = []  # one per aircraft, made at the first render()
        self._autoreset = True  # the single-aircraft view turns it off: gymnasium.Env does not autoreset
        self._needs_reset = True

    # ---- task hooks --------------------------------------------------------------------------------------------

    def _observation_bounds(self) -> tuple[Obs, Obs]:
        raise NotImplementedError

    def _sample(self, rng: np.random.Generator, k: int) -> tuple[FloatArray, FloatArray]:
        """k start states (6, k) and targets (k, *target_shape), from ``rng`` only."""
        raise NotImplementedError

    def _outcome(
        self, state: FloatArray, target: FloatArray, overload: FloatArray
    ) -> tuple[Obs, FloatArray, BoolArray, FloatArray]:
        """(observation (k, obs_dim) float32, potential Phi (k,), success (k,), error measure (k,))."""
        raise NotImplementedError

    def _parse_target(self, value: Any) -> FloatArray:
        raise NotImplementedError

    def _extra_info(self) -> dict[str, FloatArray]:
        """The :attr:`extra_info_keys` arrays of the aircraft as they are now (before any autoreset)."""
        return {}

    def _target_info(self) -> np.ndarray:
        return self._target.copy()

    def _render_target(self) -> FloatArray:
        """The targets as the frames draw them: (k, 2) [x, z], (k, 3) [x, z, psi_T] or (k,) psi_T; the 3-D tasks'
        (k, 3) [x, y, z] or (k, 4) [x, y, z, psi_T]."""
        return self._target

    def _commands(self, actions: Any) -> tuple[FloatArray, FloatArray]:
        """The commands a step's ``actions`` give (checked; what :meth:`_fly` flies and the costs charge) and what
        :meth:`_outcome` gets of them: here N_a (N,) = clip(a, -1, 1) na_max, and abs(N_a)."""
        na = na_commands(actions, self.num_envs, self.params.na_max)
        return na, np.abs(na)

    # ---- reset -------------------------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Obs, dict[str, Any]]:
        """Start a new episode in every env; ``seed`` reseeds the env's generator (``self.np_random``).

        ``options`` (all optional, for evaluation on fixed starts): ``"state"``, (N, 6) or (6,) aircraft
        states (v, theta, psi_c, x, y, z) inside the arena with v > 0; ``"target"``, (N, 2) or (2,) [x, z]
        (position) or (N,) or () headings [rad] (attitude). Starts are drawn as usual first (so the
        generator advances the same way) and then overwritten. Later autoresets draw from the distribution.
        """
        super().reset(seed=seed)
        n = self.num_envs
        state, target = self._sample(self.np_random, n)
        if options:
            state, target = self._apply_options(options, state, target)
        self._state[...] = state
        self._target[...] = target
        self._flight.start(self._state, self.np_random)
        self._steps[:] = 0
        self._costs.restart(slice(None))
        obs, phi, success, error = self._outcome(self._state, self._target, np.zeros(n))
        self._phi = phi
        self._needs_reset = False
        return obs, self._info(obs.copy(), np.zeros(n, dtype=bool), success, error)

    def _apply_options(
        self, options: Mapping[str, Any], state: FloatArray, target: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        unknown = sorted(set(options) - {"state", "target"})
        if unknown:
            raise ValueError(f"options keys must be 'state' and/or 'target', got {unknown}")
        if "state" in options:
            state = checked_start_states(options["state"], self.num_envs, self._arena)
        if "target" in options:
            target = self._parse_target(options["target"])
        return state, target

    def _info(self, final_obs: Obs, ended: BoolArray, success: BoolArray, error: FloatArray) -> dict[str, Any]:
        """The info of a reset or a step: what every aircraft reached, before any autoreset."""
        info: dict[str, Any] = {
            "final_obs": final_obs,  # s' of every env, before any reset (what the replay buffer stores)
            "_final_obs": ended,
            "success": success,
            self.error_key: error,
            "state": self._state.T.copy(),  # always a copy (for N = 1 the transpose is contiguous)
            "target": self._target_info(),
        }
        if self.extra_info_keys:
            info.update(self._extra_info())
        return info

    # ---- state capture (exact resume of a training run) -------------------------------------------------------

    def get_state(self) -> dict[str, Any]:
        """Everything the next ``step()`` depends on, as plain data (lists, ints, bools, the generator's state).

        Aircraft states, targets, potentials Phi (the shaping of eq. 12 needs the previous one), step counters,
        the level-flight fast path flag, whether a reset is due, ``np_random``'s bit-generator state, and the
        wind, gust and previous-command states where the params use them. The dict survives
        ``torch.load(weights_only=True)``; :meth:`set_state` on an env built with the same ``num_envs`` and
        params continues bit for bit as this one would.
        """
        return {
            "num_envs": self.num_envs,
            "state": self._state.tolist(),
            "target": self._target.tolist(),
            "phi": self._phi.tolist(),
            "steps": self._steps.tolist(),
            "level": bool(self._flight.level),
            "needs_reset": bool(self._needs_reset),
            "np_random": copy.deepcopy(self.np_random.bit_generator.state),
            "np_random_seed": int(self.np_random_seed),  # type: ignore[arg-type]  # set by every reset()
            **self._flight.air.state_dict(),
            **self._costs.state_dict(),
        }

    def state_dict(self) -> dict[str, Any]:
        """:meth:`get_state` under the name the agent, buffer and noise use."""
        return self.get_state()

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """:meth:`set_state` under the name the agent, buffer and noise use."""
        self.set_state(state)

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore a :meth:`get_state` dict; ValueError (one line) if it was taken from another number of envs."""
        n = self.num_envs
        if int(state["num_envs"]) != n:
            raise ValueError(f"env state is of {state['num_envs']} envs, this vector env has {n}")
        aircraft = state_array(state, "state", self._state.shape)
        target = state_array(state, "target", self._target.shape)
        phi = state_array(state, "phi", (n,))
        steps = state_array(state, "steps", (n,), np.int64)
        generator = generator_from_state(state["np_random"])
        self._state[...] = aircraft
        self._target[...] = target
        self._phi = phi
        self._steps[...] = steps
        self._flight.level = bool(state["level"])
        self._needs_reset = bool(state["needs_reset"])
        self.np_random = generator
        self._np_random_seed = int(state["np_random_seed"])  # the setter above marks it -1 (unknown)
        self._flight.air.load_state_dict(state)
        self._costs.load_state_dict(state)

    # ---- step --------------------------------------------------------------------------------------------------

    def render(self) -> Optional[tuple[np.ndarray, ...]]:
        """``rgb_array`` (or ``human``): a tuple of one (H, W, 3) uint8 frame per aircraft, of where it is now
        (no track: the single env keeps it); else None."""
        if self.render_mode is None:
            return None
        from ddpg_uav.envs.render import fleet_frames  # matplotlib only for envs that render

        targets = self._render_target()
        return fleet_frames(
            self._renderers, self.render_task, self.params, self._state, targets, self._steps, self.task_name
        )

    def step(self, actions: Any) -> tuple[Obs, FloatArray, BoolArray, BoolArray, dict[str, Any]]:
        """Advance every aircraft one decision (dt) and autoreset the ones whose episode ended (SAME_STEP)."""
        if self._needs_reset:
            raise ResetNeeded(
                "call reset() before step(): no episode is running (never reset, or the last one "
                "terminated or was truncated)"
            )
        p = self.params
        na, overload = self._commands(actions)
        self._move_targets()
        self._fly(na)
        self._steps += 1

        obs, phi, success, error = self._outcome(self._state, self._target, overload)
        if self._signed_action_index is not None:
            np.multiply(na, 1.0 / p.na_max, out=obs[:, self._signed_action_index])
        command_cost = self._costs.of_commands(na, overload)  # the costs outside the potential, paid below
        outside = self._arena.outside(self._state[3:6])
        if outside is None:
            terminated = success.copy()
        else:
            success &= ~outside  # entering the ring while leaving the arena is not a success
            terminated = success | outside
        truncated = self._steps >= p.max_steps
        if self._shaped:
            reward = potential_shaping(self._phi, phi, p.shaping_gamma)
        else:
            reward = phi.copy()
        done = terminated | truncated
        info = self._info(obs, done, success, error)
        out_obs = obs.copy()
        if done.any():
            self._end_episodes(obs, out_obs, phi, reward, success, terminated, truncated, done, outside)
        else:
            self._phi = phi
        self._costs.charge(reward, command_cost)  # after the endings: the last decision's costs are paid too
        return out_obs, reward, terminated, truncated, info

    def _move_targets(self) -> None:
        """In place: the targets one decision on, before the aircraft fly it (a fixed target: nothing). Apart from
        :meth:`_fly` so that another flight model of our aircraft keeps a moving target's motion."""

    def _fly(self, na: FloatArray) -> None:
        """In place: every aircraft's state one decision dt on under the commands N_a (the flight model: the RK4
        of eq. (3), then the air mass's motion). Another flight model (a 6-DoF simulator) overrides this."""
        self._flight.fly(self._state, na, self.np_random)

    def _end_episodes(
        self,
        obs: Obs,
        out_obs: Obs,
        phi: FloatArray,
        reward: FloatArray,
        success: BoolArray,
        terminated: BoolArray,
        truncated: BoolArray,
        done: BoolArray,
        outside: Optional[BoolArray],
    ) -> None:
        """In place: the terminal rewards (eq. 14) of the envs that terminated, their final obs, and the
        same-step autoreset of every ended env (``out_obs`` gets its start obs)."""
        p = self.params
        t_idx = np.flatnonzero(terminated)
        if t_idx.size:
            truncated[t_idx] = False
            ending = terminal_reward(success[t_idx])
            if self._shaped:
                ending += potential_shaping(self._phi[t_idx], phi[t_idx], p.shaping_gamma, next_terminal=True)
            else:
                ending += reward[t_idx]
            if outside is not None:
                # A non-finite state (paper turn model only) counts as outside; it must not put NaN into
                # rewards or observations, and a step out of the arena may overshoot the obs bounds.
                ending = np.nan_to_num(ending)
                low, high = self.single_observation_space.low, self.single_observation_space.high
                obs[t_idx] = np.clip(np.nan_to_num(obs[t_idx]), low, high)
                out_obs[t_idx] = obs[t_idx]
            reward[t_idx] = ending
        self._phi = phi
        if self._autoreset:
            out_obs[done] = self._reset_rows(np.flatnonzero(done))
        else:  # the single-aircraft env: as a gymnasium.Env, it refuses to step an ended episode
            self._needs_reset = True

    def _reset_rows(self, idx: npt.NDArray[np.intp]) -> Obs:
        """Same-step autoreset of the envs ``idx``: new starts, step counters and potentials; their start obs."""
        k = idx.size
        state, target = self._sample(self.np_random, k)
        self._state[:, idx] = state
        self._target[idx] = target
        self._flight.restart(self._state, idx, self.np_random)
        self._steps[idx] = 0
        self._costs.restart(idx)
        obs, phi, _, _ = self._outcome(state, target, np.zeros(k))
        self._phi[idx] = phi
        return obs
