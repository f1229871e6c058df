"""The checks of what a caller hands a native env, each refusing with a one-line ValueError: ``num_envs``,
``render_mode``, ``params``, the actions of a step, the start states of ``reset(options=...)`` and the arrays and
generator of a saved state."""

from __future__ import annotations

import dataclasses
import os
import sys
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
import numpy.typing as npt

from ddpg_uav.envs.params import FlightParams
from ddpg_uav.sim.dynamics import STATE_DIM

if TYPE_CHECKING:
    from ddpg_uav.envs.arena import Arena

__all__ = [
    "RENDER_MODES",
    "check_num_envs",
    "check_render_mode",
    "coerce_params",
    "na_commands",
    "checked_start_states",
    "generator_from_state",
    "state_array",
    "load_array",
]

FloatArray = npt.NDArray[np.float64]
P = TypeVar("P", bound=FlightParams)


def _has_display() -> bool:
    """Whether a window can open: an X or Wayland display on Linux; macOS and Windows always have one."""
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


# "human" only where a window can open, so that gymnasium's check_env (which builds the env in every listed
# mode) holds on a headless machine too.
RENDER_MODES = ["human", "rgb_array"] if _has_display() else ["rgb_array"]


def check_num_envs(num_envs: Any) -> int:
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    return int(num_envs)


def check_render_mode(render_mode: Any) -> None:
    if render_mode == "human" and render_mode not in RENDER_MODES:
        raise ValueError("render_mode='human' needs a display (no DISPLAY or WAYLAND_DISPLAY here): use 'rgb_array'")
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}")


def coerce_params(params_type: type[P], params: Any) -> P:
    """``params`` as a ``params_type``: itself, the defaults for None, or built from a mapping of its fields."""
    if params is None:
        return params_type()
    if isinstance(params, params_type):
        return params
    if isinstance(params, Mapping):
        known = {f.name for f in dataclasses.fields(params_type)}
        unknown = sorted(set(params) - known)
        if unknown:
            raise ValueError(f"params has no fields {unknown}; {params_type.__name__} has {sorted(known)}")
        return params_type(**params)
    kind = params_type.__name__
    raise ValueError(f"params must be a {kind}, a mapping of its fields or None, got {type(params).__name__}")


def na_commands(actions: Any, num_envs: int, na_max: float) -> FloatArray:
    """The lateral overloads N_a (num_envs,) that ``actions`` (num_envs, 1) command: finite actions outside the
    Box clipped to [-1, 1] (documented), then scaled to +-na_max; NaN/inf or another shape refused."""
    a = np.asarray(actions, dtype=np.float64)
    if a.shape != (num_envs, 1):
        raise ValueError(f"actions must have shape ({num_envs}, 1), got {a.shape}")
    a = a[:, 0]
    if not np.isfinite(a).all():
        bad = int(np.flatnonzero(~np.isfinite(a))[0])
        raise ValueError(f"actions must be finite (no NaN/inf), got {a[bad]} for env {bad}")
    na = np.maximum(a, -1.0)
    np.minimum(na, 1.0, out=na)
    na *= na_max
    return na


def checked_start_states(value: Any, num_envs: int, arena: Arena) -> FloatArray:
    """``reset(options={"state": value})`` as (6, num_envs) states: (6,) or (num_envs, 6), finite, v > 0, inside
    the arena."""
    s = np.asarray(value, dtype=np.float64)
    if s.shape not in ((STATE_DIM,), (num_envs, STATE_DIM)):
        raise ValueError(f"options['state'] must have shape (6,) or ({num_envs}, 6), got {s.shape}")
    s = np.broadcast_to(s, (num_envs, STATE_DIM)).T
    if not np.isfinite(s).all():
        raise ValueError("options['state'] must be finite")
    if not (s[0] > 0).all():
        raise ValueError("options['state'] speed v (column 0) must be > 0")
    if not arena.contains(s[3], s[4], s[5]).all():
        raise ValueError("options['state'] positions (columns 3-5) must lie inside the arena")
    return np.array(s)


def generator_from_state(generator_state: Mapping[str, Any]) -> np.random.Generator:
    """The generator a saved ``bit_generator.state`` dict describes, of the bit generator it names."""
    generator_state = dict(generator_state)
    bit_generator_type = getattr(np.random, str(generator_state.get("bit_generator")), None)
    if not (isinstance(bit_generator_type, type) and issubclass(bit_generator_type, np.random.BitGenerator)):
        raise ValueError(f"env state names an unknown bit generator {generator_state.get('bit_generator')!r}")
    bit_generator = bit_generator_type()
    bit_generator.state = generator_state
    return np.random.Generator(bit_generator)


def state_array(state: Mapping[str, Any], key: str, shape: tuple[int, ...], dtype: type = np.float64) -> np.ndarray:
    """A saved state's array ``key``, of ``shape`` (else refused)."""
    value: np.ndarray = np.asarray(state[key], dtype=dtype)
    if value.shape != shape:
        raise ValueError(f"env state {key!r} must have shape {shape}, got {value.shape}")
    return value


def load_array(state: Mapping[str, Any], key: str, into: np.ndarray) -> None:
    """In place: ``into`` gets a saved state's ``key`` where the state has it (of ``into``'s shape, else refused)."""
    if key in state:
        into[...] = state_array(state, key, into.shape)
