"""Shared machinery of the two tasks: one native NumPy vector env stepping N aircraft, and a one-aircraft view.

A task (``position.py``, ``attitude.py``) supplies four hooks: its observation bounds, how to draw start
states and targets, how to turn (state, target, |N_a|) into (observation, potential, success, error), and
how to parse a ``reset(options=...)`` target. Everything else lives here: action checks and scaling, the
RK4 of eq. (3), the arena check, the rewards, termination vs truncation, and the same-step autoreset.

Sign convention (team contract): x north, y up, z east; angles right-handed about +y (counter-clockwise seen
from above, psi_c = 0 north); N_a > 0 is a right turn; signed errors are positive to the left; so the action
that turns towards the goal is N_a = -sign(delta) * na_max in both tasks.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import sys
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar, Generic, Optional, TypeVar

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ddpg_uav.envs.params import FlightParams, RewardForm, TurnModel
from ddpg_uav.envs.rewards import potential_shaping, terminal_reward
from ddpg_uav.sim.dynamics import STATE_DIM, control_terms, rk4_inplace, rk4_level_inplace, rk4_workspace
from ddpg_uav.sim.turbulence import SCALE_LENGTH, DrydenGusts, Turbulence

if TYPE_CHECKING:
    from ddpg_uav.envs.render import TopDownRenderer

__all__ = ["wrap_angle", "turn_step_scale", "Eq6Adapter", "UAVVectorEnv", "UAVEnv"]

FloatArray = npt.NDArray[np.float64]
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


def turn_step_scale(params: FlightParams) -> float:
    """pi / (w dt): the factor from an angle / pi observation entry to the angle in units of one decision's
    full-rate turn (``step_turn_obs``); 0 where the params append no such entries."""
    return math.pi / params.step_turn if getattr(params, "step_turn_obs", False) else 0.0


def _turn_steps(angles: Obs, scale: float, out: Obs | None = None) -> Obs:
    """clip(angle / (w dt), -1, 1) from angle / pi entries: ``scale`` = pi / (w dt), in float32 as the env has
    always computed it."""
    steps = np.multiply(angles, scale, out=out)
    return np.clip(steps, -1.0, 1.0, out=steps)


@dataclasses.dataclass(frozen=True)
class Eq6Adapter:
    """A task observation that params reshape (``step_turn_obs``, ``last_command_obs=false``) from the
    observation of eq. (6) as the env's default params give it, exactly as the env builds it: the angles in turn
    steps appended, the last command's entry left out. So a policy trained on such an observation flies the
    default env, ``gym.make_vec("UAVPosition-v0")``, too."""

    eq6_width: int
    angle_indices: tuple[int, ...]
    step_turn_scale: float  # pi / (w dt); 0: nothing appended
    dropped_index: Optional[int]

    def __call__(self, eq6_obs: Obs) -> Obs:
        obs = np.asarray(eq6_obs, dtype=np.float32)
        if self.step_turn_scale:
            steps = _turn_steps(obs[:, list(self.angle_indices)], self.step_turn_scale)
            obs = np.concatenate([obs, steps], axis=1)
        return obs if self.dropped_index is None else np.delete(obs, self.dropped_index, axis=1)


def _check_num_envs(num_envs: Any) -> int:
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    return int(num_envs)


def _has_display() -> bool:
    """Whether a window can open: an X or Wayland display on Linux; macOS and Windows always have one."""
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


# "human" only where a window can open, so that gymnasium's check_env (which builds the env in every listed
# mode) holds on a headless machine too.
RENDER_MODES = ["human", "rgb_array"] if _has_display() else ["rgb_array"]


def _check_render_mode(render_mode: Any) -> None:
    if render_mode == "human" and render_mode not in RENDER_MODES:
        raise ValueError("render_mode='human' needs a display (no DISPLAY or WAYLAND_DISPLAY here): use 'rgb_array'")
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}")


class UAVVectorEnv(VectorEnv[Obs, Obs, np.ndarray], Generic[P]):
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
    render_task: ClassVar[str]  # "position" | "attitude": what a frame draws around the aircraft
    params_type: ClassVar[type[FlightParams]]
    single_observation_space: spaces.Box
    error_key: ClassVar[str]  # info key of the task's error measure ("distance" | "heading_error")
    extra_info_keys: ClassVar[tuple[str, ...]] = ()  # more per-aircraft info arrays, from _extra_info()
    target_shape: ClassVar[tuple[int, ...]]  # shape of one aircraft's target: (2,) or ()
    # Left-right mirror symmetry: the mirror image (through the vertical plane along the line of sight or
    # the target heading) of a transition (s, a, r, s', d) is (S*s, A*a, r, S*s', d) with these sign vectors
    # (S, A). Exact for the flight model and the rewards; only the arena edge, which the observation does not
    # show, is not mirrored. ``train.mirror_transitions`` stores both (tests/test_envs.py checks the claim).
    mirror_signs: ClassVar[tuple[tuple[float, ...], tuple[float, ...]]]
    # The observation entry that shows the last command (abs(N_a) / na_max, or signed with the task's
    # ``signed_action_obs``); None where the observation has none.
    action_obs_index: ClassVar[Optional[int]] = None
    # The observation entries that are angles / pi (the bearing, the heading error): with ``step_turn_obs`` the
    # observation ends with each again, in units of one decision's full-rate turn.
    angle_obs_indices: ClassVar[tuple[int, ...]]

    @classmethod
    def signed_action_index(cls, params: FlightParams) -> Optional[int]:
        """The observation entry that shows the signed last command under ``params``; None where it shows abs(N_a)
        or the observation has no such entry."""
        return cls.action_obs_index if getattr(params, "signed_action_obs", False) else None

    @classmethod
    def dropped_obs_index(cls, params: FlightParams) -> Optional[int]:
        """The entry of the observation's layout that ``params`` leave out (``last_command_obs=false``: the last
        command's); None where every entry is kept."""
        return cls.action_obs_index if not getattr(params, "last_command_obs", True) else None

    @classmethod
    def mirror_signs_for(cls, params: FlightParams) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """:attr:`mirror_signs` of an env built with ``params``: a signed last command mirrors with the action."""
        obs_signs, action_signs = cls.mirror_signs
        index = cls.signed_action_index(params)
        if index is not None:
            obs_signs = tuple(-sign if i == index else sign for i, sign in enumerate(obs_signs))
        if getattr(params, "step_turn_obs", False):  # an angle in turn steps mirrors as the angle does
            obs_signs = (*obs_signs, *(obs_signs[i] for i in cls.angle_obs_indices))
        dropped = cls.dropped_obs_index(params)
        if dropped is not None:
            obs_signs = tuple(sign for i, sign in enumerate(obs_signs) if i != dropped)
        return obs_signs, action_signs

    @classmethod
    def eq6_adapter(cls, params: FlightParams) -> Optional[Eq6Adapter]:
        """How the observation under ``params`` follows from eq. (6)'s under the default params; None where it is
        eq. (6)'s, or where eq. (6)'s does not hold it (a signed last command: the default shows abs(N_a))."""
        if getattr(params, "signed_action_obs", False):
            return None
        scale = turn_step_scale(params)
        dropped = cls.dropped_obs_index(params)
        if not scale and dropped is None:
            return None
        return Eq6Adapter(len(cls.mirror_signs[0]), tuple(cls.angle_obs_indices), scale, dropped)

    def __init__(self, num_envs: int = 1, params: P | Mapping[str, Any] | None = None, render_mode: str | None = None):
        self.num_envs = _check_num_envs(num_envs)
        _check_render_mode(render_mode)
        self.render_mode = render_mode
        self.params: P = self._coerce_params(params)
        p = self.params
        n = self.num_envs
        low, high = self._observation_bounds()
        self._signed_action_index = self.signed_action_index(p)
        if self._signed_action_index is not None:
            low[self._signed_action_index] = -1.0
        # angle / pi -> clip(angle / (w dt), -1, 1); 0 (and no entries) without step_turn_obs
        self._step_turn_scale = turn_step_scale(p)
        if p.step_turn_obs:
            ones = np.ones(len(self.angle_obs_indices), dtype=np.float32)
            low, high = np.concatenate([low, -ones]), np.concatenate([high, ones])
        self._layout_width = low.shape[0]  # what _outcome fills, the last command's entry included
        self._dropped_index = self.dropped_obs_index(p)
        if self._dropped_index is not None:
            low, high = np.delete(low, self._dropped_index), np.delete(high, self._dropped_index)
        self._rate_cost = float(getattr(p, "action_rate_cost", 0.0))
        self._overload_cost = float(getattr(p, "overload_cost", 0.0))
        self._time_cost = float(getattr(p, "time_cost", 0.0))
        self._last_na = np.zeros(n)  # the command of each aircraft's previous decision (0 at a start)
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.metadata = dict(self.metadata, render_fps=round(1.0 / p.dt))

        self._shaped = p.reward is RewardForm.SHAPED
        self._coordinated = p.turn_model is TurnModel.COORDINATED
        # Arena bounds in state-row order (x, y, z) for the cheap "everyone inside" test.
        self._arena_hi = (p.arena_x, p.arena_height, p.arena_z)
        self._state = np.zeros((STATE_DIM, n))
        self._target = np.zeros((n, *self.target_shape))
        self._phi = np.zeros(n)
        self._steps = np.zeros(n, dtype=np.int64)
        self._work = rk4_workspace(n)
        self._level = self._coordinated
        self._windy = p.windy  # checked every step: cached, as the reward form and turn model are
        self._wind = np.zeros((2, n))  # air-mass velocity (north, east) [m/s] of each env's episode
        self._gusts = (
            None
            if p.turbulence is Turbulence.NONE
            else DrydenGusts(p.turbulence_intensity, SCALE_LENGTH, p.speed, p.dt)
        )
        self._gust = np.zeros((3, n))  # each aircraft's Dryden state (ddpg_uav.sim.turbulence.DrydenGusts)
        self._renderers: list[TopDownRenderer] = []  # one per aircraft, made at the first render()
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
    ) -> tuple[Obs, FloatArray, npt.NDArray[np.bool_], FloatArray]:
        """(observation (k, obs_dim) float32, potential Phi (k,), success (k,), error measure (k,))."""
        raise NotImplementedError

    def _finish_observation(self, obs: Obs) -> Obs:
        """``obs`` as the params shape it: its last entries (``step_turn_obs``) filled from its angle entries,
        clip(angle / (w dt), -1, 1); the last command's entry removed (``last_command_obs=false``)."""
        if self._step_turn_scale:
            width = len(self.angle_obs_indices)
            _turn_steps(obs[:, self.angle_obs_indices], self._step_turn_scale, out=obs[:, -width:])
        if self._dropped_index is not None:
            return np.delete(obs, self._dropped_index, axis=1)
        return obs

    def _draw_wind(self, rng: np.random.Generator, k: int) -> FloatArray:
        """(2, k) air-mass velocities (north, east) for k new episodes; draws only what the params leave random,
        after the starts (so a still-air env's random stream is exactly what it was before wind existed)."""
        p = self.params
        speed = np.full(k, p.wind_speed)
        if p.wind_speed_max is not None and p.wind_speed_max > p.wind_speed:
            speed = p.wind_speed + (p.wind_speed_max - p.wind_speed) * rng.random(k)
        if p.wind_direction is None:
            from_north = 2.0 * math.pi * rng.random(k)
        else:
            from_north = np.full(k, math.radians(p.wind_direction))
        # blowing from bearing b (clockwise from north) the air moves towards b + pi
        return np.stack([-speed * np.cos(from_north), -speed * np.sin(from_north)])

    # ---- construction helpers ----------------------------------------------------------------------------------

    def _coerce_params(self, params: Any) -> P:
        if params is None:
            return self.params_type()  # type: ignore[return-value]
        if isinstance(params, self.params_type):
            return params  # type: ignore[return-value]
        if isinstance(params, Mapping):
            known = {f.name for f in dataclasses.fields(self.params_type)}
            unknown = sorted(set(params) - known)
            if unknown:
                raise ValueError(f"params has no fields {unknown}; {self.params_type.__name__} has {sorted(known)}")
            return self.params_type(**params)  # type: ignore[return-value]
        kind = self.params_type.__name__
        raise ValueError(f"params must be a {kind}, a mapping of its fields or None, got {type(params).__name__}")

    # ---- reset ---------------------------------------------------------------------------------------------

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
        if self._windy:
            self._wind[...] = self._draw_wind(self.np_random, n)
        if self._gusts is not None:
            self._gust[...] = self._gusts.stationary(self.np_random, n)
        self._state[...] = state
        self._target[...] = target
        self._steps[:] = 0
        self._last_na[:] = 0.0
        obs, phi, success, error = self._outcome(self._state, self._target, np.zeros(n))
        self._phi = phi
        self._level = self._coordinated and not self._state[1].any()
        self._needs_reset = False
        info = {
            "final_obs": obs.copy(),
            "_final_obs": np.zeros(n, dtype=bool),
            "success": success,
            self.error_key: error,
            "state": self._state.T.copy(),  # always a copy (for N = 1 the transpose is contiguous)
            "target": self._target_info(),
        }
        if self.extra_info_keys:
            info.update(self._extra_info())
        return obs, info

    def _apply_options(
        self, options: Mapping[str, Any], state: FloatArray, target: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        unknown = sorted(set(options) - {"state", "target"})
        if unknown:
            raise ValueError(f"options keys must be 'state' and/or 'target', got {unknown}")
        n = self.num_envs
        if "state" in options:
            s = np.asarray(options["state"], dtype=np.float64)
            if s.shape not in ((STATE_DIM,), (n, STATE_DIM)):
                raise ValueError(f"options['state'] must have shape (6,) or ({n}, 6), got {s.shape}")
            s = np.broadcast_to(s, (n, STATE_DIM)).T
            if not np.isfinite(s).all():
                raise ValueError("options['state'] must be finite")
            if not (s[0] > 0).all():
                raise ValueError("options['state'] speed v (column 0) must be > 0")
            p = self.params
            x, y, z = s[3], s[4], s[5]
            inside = (x >= 0) & (x <= p.arena_x) & (y >= 0) & (y <= p.arena_height) & (z >= 0) & (z <= p.arena_z)
            if not inside.all():
                raise ValueError("options['state'] positions (columns 3-5) must lie inside the arena")
            state = np.array(s)
        if "target" in options:
            target = self._parse_target(options["target"])
        return state, target

    def _parse_target(self, value: Any) -> FloatArray:
        raise NotImplementedError

    def _extra_info(self) -> dict[str, FloatArray]:
        """The :attr:`extra_info_keys` arrays of the aircraft as they are now (before any autoreset)."""
        return {}

    def _target_info(self) -> np.ndarray:
        return self._target.copy()

    # ---- state capture (exact resume of a training run) -------------------------------------------------------

    def get_state(self) -> dict[str, Any]:
        """Everything the next ``step()`` depends on, as plain data (lists, ints, bools, the generator's state).

        Aircraft states, targets, potentials Phi (the shaping of eq. 12 needs the previous one), step counters,
        the level-flight fast path flag, whether a reset is due, and ``np_random``'s bit-generator state. The
        dict survives ``torch.load(weights_only=True)``; :meth:`set_state` on an env built with the same
        ``num_envs`` and params continues bit for bit as this one would.
        """
        return {
            "num_envs": self.num_envs,
            "state": self._state.tolist(),
            "target": self._target.tolist(),
            "phi": self._phi.tolist(),
            "steps": self._steps.tolist(),
            "level": bool(self._level),
            "needs_reset": bool(self._needs_reset),
            "np_random": copy.deepcopy(self.np_random.bit_generator.state),
            "np_random_seed": int(self.np_random_seed),  # type: ignore[arg-type]  # set by every reset()
            **({"wind": self._wind.tolist()} if self._windy else {}),
            **({"gust": self._gust.tolist()} if self._gusts is not None else {}),
            **({"last_na": self._last_na.tolist()} if self._rate_cost else {}),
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
        aircraft = np.asarray(state["state"], dtype=np.float64)
        target = np.asarray(state["target"], dtype=np.float64)
        phi = np.asarray(state["phi"], dtype=np.float64)
        steps = np.asarray(state["steps"], dtype=np.int64)
        for name, value, shape in (
            ("state", aircraft, self._state.shape),
            ("target", target, self._target.shape),
            ("phi", phi, (n,)),
            ("steps", steps, (n,)),
        ):
            if value.shape != shape:
                raise ValueError(f"env state {name!r} must have shape {shape}, got {value.shape}")
        generator_state = dict(state["np_random"])
        bit_generator_type = getattr(np.random, str(generator_state.get("bit_generator")), None)
        if not (isinstance(bit_generator_type, type) and issubclass(bit_generator_type, np.random.BitGenerator)):
            raise ValueError(f"env state names an unknown bit generator {generator_state.get('bit_generator')!r}")
        bit_generator = bit_generator_type()
        bit_generator.state = generator_state
        self._state[...] = aircraft
        self._target[...] = target
        self._phi = phi
        self._steps[...] = steps
        self._level = bool(state["level"])
        self._needs_reset = bool(state["needs_reset"])
        self.np_random = np.random.Generator(bit_generator)
        self._np_random_seed = int(state["np_random_seed"])  # the setter above marks it -1 (unknown)
        self._last_na[:] = 0.0  # a state without it (saved before the cost existed): every aircraft as at a start
        for key, into in (("wind", self._wind), ("gust", self._gust), ("last_na", self._last_na)):
            if key in state:
                value = np.asarray(state[key], dtype=np.float64)
                if value.shape != into.shape:
                    raise ValueError(f"env state {key!r} must have shape {into.shape}, got {value.shape}")
                into[...] = value

    # ---- step ----------------------------------------------------------------------------------------------

    def _actions_to_na(self, actions: Any) -> FloatArray:
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 1):
            raise ValueError(f"actions must have shape ({self.num_envs}, 1), got {a.shape}")
        a = a[:, 0]
        if not np.isfinite(a).all():
            bad = int(np.flatnonzero(~np.isfinite(a))[0])
            raise ValueError(f"actions must be finite (no NaN/inf), got {a[bad]} for env {bad}")
        # Finite actions outside the Box are clipped to [-1, 1] (documented), then scaled to +-na_max.
        na = np.maximum(a, -1.0)
        np.minimum(na, 1.0, out=na)
        na *= self.params.na_max
        return na

    def _outside(self) -> npt.NDArray[np.bool_] | None:
        """Aircraft outside the arena, or None when none is (the common case, tested with two reductions).

        NaN compares false, so a non-finite state (reachable only in the paper turn model, whose eq. (3) is
        singular at v cos(theta) = 0) counts as outside: a failure that ends the episode.
        """
        pos = self._state[3:6]
        if pos.min() >= 0.0:
            hx, hy, hz = pos.max(axis=1).tolist()
            ax, ah, az = self._arena_hi
            if hx <= ax and hy <= ah and hz <= az:
                return None
        x, y, z = pos
        ax, ah, az = self._arena_hi
        inside = (x >= 0.0) & (x <= ax) & (y >= 0.0) & (y <= ah) & (z >= 0.0) & (z <= az)
        return ~inside

    def render(self) -> Optional[tuple[np.ndarray, ...]]:
        """``rgb_array`` (or ``human``): a tuple of one (H, W, 3) uint8 frame per aircraft; else None."""
        return _vector_render(self)

    def step(
        self, actions: Any
    ) -> tuple[Obs, FloatArray, npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]]:
        """Advance every aircraft one decision (dt) and autoreset the ones whose episode ended (SAME_STEP)."""
        if self._needs_reset:
            raise ResetNeeded(
                "call reset() before step(): no episode is running (never reset, or the last one "
                "terminated or was truncated)"
            )
        p = self.params
        na = self._actions_to_na(actions)
        overload = np.abs(na)
        self._fly(na)
        self._steps += 1

        obs, phi, success, error = self._outcome(self._state, self._target, overload)
        if self._signed_action_index is not None:
            np.multiply(na, 1.0 / p.na_max, out=obs[:, self._signed_action_index])
        command_cost = None  # the costs outside the potential: of changing the command, of holding one
        if self._rate_cost:
            command_cost = np.abs(na - self._last_na)
            command_cost *= self._rate_cost / p.na_max
            self._last_na[...] = na
        if self._overload_cost:
            effort = overload * (self._overload_cost / p.na_max)
            command_cost = effort if command_cost is None else command_cost + effort
        outside = self._outside()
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
        info: dict[str, Any] = {
            "final_obs": obs,  # s' of every env, before any reset (what the replay buffer stores)
            "_final_obs": done,
            "success": success,
            self.error_key: error,
            "state": self._state.T.copy(),  # always a copy (for N = 1 the transpose is contiguous)
            "target": self._target_info(),
        }
        if self.extra_info_keys:
            info.update(self._extra_info())
        out_obs = obs.copy()
        if done.any():
            self._end_episodes(obs, out_obs, phi, reward, success, terminated, truncated, done, outside)
        else:
            self._phi = phi
        if command_cost is not None:  # after the endings: the last decision's costs are paid too
            reward -= command_cost
        if self._time_cost:
            reward -= self._time_cost
        return out_obs, reward, terminated, truncated, info

    def _fly(self, na: FloatArray) -> None:
        """In place: every aircraft's state one decision dt on under the commands N_a (the flight model: the RK4
        of eq. (3), then the air mass's motion). Another flight model (a 6-DoF simulator) overrides this."""
        p = self.params
        g_nx, g_ny_cos, neg_g_ny_sin = control_terms(na, p.turn_model, p.g)
        gusts = self._gusts
        if gusts is not None:
            gust_north, gust_east = self._gust_velocity(gusts)
        if self._level:
            rk4_level_inplace(self._state, neg_g_ny_sin, p.dt, p.substeps, self._work)
        else:
            rk4_inplace(self._state, g_nx, g_ny_cos, neg_g_ny_sin, p.dt, p.substeps, p.g, self._work)
        if self._windy:  # a steady wind moves the air mass, and the aircraft with it, by wind * dt: exact
            self._state[3] += self._wind[0] * p.dt
            self._state[5] += self._wind[1] * p.dt
        if gusts is not None:  # the gust of this sample period, held over it; then the next sample
            self._state[3] += gust_north * p.dt
            self._state[5] += gust_east * p.dt
            gusts.advance(self._gust, self.np_random)

    def _gust_velocity(self, gusts: DrydenGusts) -> tuple[FloatArray, FloatArray]:
        """(north, east) air-mass velocity [m/s] of each aircraft's Dryden gust: u along the track at the step's
        start, v to its right (forward is (cos psi_c, -sin psi_c), right (sin psi_c, cos psi_c) in (north, east))."""
        u, v = gusts.longitudinal(self._gust), gusts.lateral(self._gust)
        sin_p, cos_p = np.sin(self._state[2]), np.cos(self._state[2])
        return u * cos_p + v * sin_p, v * cos_p - u * sin_p

    def _end_episodes(
        self,
        obs: Obs,
        out_obs: Obs,
        phi: FloatArray,
        reward: FloatArray,
        success: npt.NDArray[np.bool_],
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
        done: npt.NDArray[np.bool_],
        outside: Optional[npt.NDArray[np.bool_]],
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
        if self._windy:
            self._wind[:, idx] = self._draw_wind(self.np_random, k)
        if self._gusts is not None:
            self._gust[:, idx] = self._gusts.stationary(self.np_random, k)
        self._state[:, idx] = state
        self._target[idx] = target
        self._steps[idx] = 0
        self._last_na[idx] = 0.0
        obs, phi, _, _ = self._outcome(state, target, np.zeros(k))
        self._phi[idx] = phi
        if not self._level and self._coordinated:
            self._level = not self._state[1].any()
        return obs


def _vector_render(env: UAVVectorEnv[Any]) -> Optional[tuple[np.ndarray, ...]]:
    """``rgb_array``: one top-down frame per aircraft, of where it is now (no track: the single env keeps it)."""
    if env.render_mode is None:
        return None
    from ddpg_uav.envs.render import TopDownRenderer

    renderers = env._renderers
    while len(renderers) < env.num_envs:
        renderers.append(TopDownRenderer(env.render_task, env.params))
    s = env._state
    return tuple(
        renderers[i].frame(
            s[3, i : i + 1], s[5, i : i + 1], float(s[2, i]), env._target[i], env._steps[i] * env.params.dt
        )
        for i in range(env.num_envs)
    )


class UAVEnv(gym.Env[Obs, Obs], Generic[P]):
    """One aircraft, as a plain ``gymnasium.Env`` (no autoreset): a view on a one-aircraft vector env.

    It shares the vector env's code, so the two agree exactly on the same starts and actions; its
    randomness is its own ``self.np_random``, handed to the inner env at every reset.
    """

    metadata: dict[str, Any] = {"render_modes": RENDER_MODES, "render_fps": 10}
    vector_type: ClassVar[type[UAVVectorEnv[Any]]]
    _renderer: Optional[TopDownRenderer] = None
    _window: Any = None  # the pyplot image of render_mode="human"

    def __init__(self, params: P | Mapping[str, Any] | None = None, render_mode: str | None = None):
        _check_render_mode(render_mode)
        self.render_mode = render_mode
        self._vec: UAVVectorEnv[P] = self.vector_type(1, params, render_mode)
        self._vec._autoreset = False
        self.params: P = self._vec.params
        self.observation_space = copy.deepcopy(self._vec.single_observation_space)  # type: ignore[arg-type]
        self.action_space = copy.deepcopy(self._vec.single_action_space)
        self.metadata = dict(self.metadata, render_fps=self._vec.metadata["render_fps"])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Obs, dict[str, Any]]:
        """Start an episode; ``options`` as the vector env's (``"state"`` (6,), ``"target"``)."""
        super().reset(seed=seed)
        self._vec.np_random = self.np_random
        obs, info = self._vec.reset(options=options)
        if self.render_mode is not None:
            self._track = [info["state"][0].copy()]
            self._show()
        return obs[0], self._unbatch(info)

    def step(self, action: Any) -> tuple[Obs, float, bool, bool, dict[str, Any]]:
        """One decision; ``action`` shape (1,), clipped to [-1, 1] if finite, ValueError if NaN/inf."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (1,):
            raise ValueError(f"action must have shape (1,), got {a.shape}")
        obs, reward, terminated, truncated, info = self._vec.step(a.reshape(1, 1))
        if self.render_mode is not None:
            self._track.append(info["state"][0].copy())
            self._show()
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), self._unbatch(info)

    def render(self) -> Optional[np.ndarray]:
        """``rgb_array``: the top-down frame (H, W, 3) uint8 of the episode so far (track, aircraft, target);
        ``human``: the same frame is shown in a window at every step (this returns None); no render mode: None."""
        if self.render_mode != "rgb_array":
            return None
        return self._frame()

    def _frame(self) -> np.ndarray:
        if not getattr(self, "_track", None):
            raise ResetNeeded("call reset() before render(): there is no flight to draw yet")
        if self._renderer is None:
            from ddpg_uav.envs.render import TopDownRenderer  # matplotlib only for envs that render

            self._renderer = TopDownRenderer(self._vec.render_task, self.params)
        track = np.asarray(self._track)
        target = self._vec._target[0]
        return self._renderer.frame(
            track[:, 3], track[:, 5], float(track[-1, 2]), target, (len(track) - 1) * self.params.dt
        )

    def _show(self) -> None:
        if self.render_mode != "human":
            return
        import matplotlib.pyplot as plt

        frame = self._frame()
        if self._window is None:
            self._window = plt.imshow(frame)
            plt.axis("off")
        else:
            self._window.set_data(frame)
        plt.pause(1.0 / self.metadata["render_fps"])

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window.figure)
            self._window = None
        super().close()

    def _unbatch(self, info: dict[str, Any]) -> dict[str, Any]:
        key = self._vec.error_key
        target = info["target"][0]
        return {
            "success": bool(info["success"][0]),
            key: float(info[key][0]),
            **{extra: float(info[extra][0]) for extra in self._vec.extra_info_keys},
            "state": info["state"][0],
            "target": target if np.ndim(target) else float(target),
        }
