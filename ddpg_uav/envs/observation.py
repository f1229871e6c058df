"""A task's observation as its params shape it, from the layout the task declares.

A task's observation (eq. 6 for the position task) has its entries in a fixed layout: its last command's entry
(abs(N_a) / na_max), its angles / pi (the bearing, the heading error). Three params reshape it:
``signed_action_obs`` (the last command signed, in [-1, 1]), ``step_turn_obs`` (each angle again at the end, in
units of one decision's full-rate turn w dt) and ``last_command_obs=false`` (the last command's entry left out).
:class:`ObservationLayout` is what a task class declares and what follows from it under params: the bounds,
the mirror signs, and how to get the reshaped observation from the default one (:class:`Eq6Adapter`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar, Optional

import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from ddpg_uav.envs.params import FlightParams

__all__ = ["turn_step_scale", "turn_steps", "Eq6Adapter", "ObservationLayout"]

Obs = npt.NDArray[np.float32]
Signs = tuple[tuple[float, ...], tuple[float, ...]]


def turn_step_scale(params: FlightParams) -> float:
    """pi / (w dt): the factor from an angle / pi observation entry to the angle in units of one decision's
    full-rate turn (``step_turn_obs``); 0 where the params append no such entries."""
    return math.pi / params.step_turn if getattr(params, "step_turn_obs", False) else 0.0


def turn_steps(angles: Obs, scale: float, out: Obs | None = None) -> Obs:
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
            steps = turn_steps(obs[:, list(self.angle_indices)], self.step_turn_scale)
            obs = np.concatenate([obs, steps], axis=1)
        return obs if self.dropped_index is None else np.delete(obs, self.dropped_index, axis=1)


class ObservationLayout:
    """Mixin of the native envs: the observation layout a task class declares, and what its params make of it.

    The class methods answer for any params (the config and the policies ask them without an env); an env
    builds its observation space with :meth:`_shaped_observation_space` and finishes each observation its task
    fills (the layout, :attr:`_layout_width` entries) with :meth:`_finish_observation`.
    """

    # Left-right mirror symmetry: the mirror image (through the vertical plane along the line of sight or
    # the target heading) of a transition (s, a, r, s', d) is (S*s, A*a, r, S*s', d) with these sign vectors
    # (S, A). Exact for the flight model and the rewards; only the arena edge, which the observation does not
    # show, is not mirrored. ``train.mirror_transitions`` stores both (tests/test_envs.py checks the claim).
    mirror_signs: ClassVar[Signs]
    # The observation entry that shows the last command (abs(N_a) / na_max, or signed with the task's
    # ``signed_action_obs``); None where the observation has none.
    action_obs_index: ClassVar[Optional[int]] = None
    # The observation entries that are angles / pi (the bearing, the heading error): with ``step_turn_obs`` the
    # observation ends with each again, in units of one decision's full-rate turn.
    angle_obs_indices: ClassVar[tuple[int, ...]]

    _signed_action_index: Optional[int]
    _step_turn_scale: float
    _layout_width: int
    _dropped_index: Optional[int]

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
    def mirror_signs_for(cls, params: FlightParams) -> Signs:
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

    def _shaped_observation_space(self, params: FlightParams, low: Obs, high: Obs) -> spaces.Box:
        """The observation space under ``params`` from the layout's bounds ``low``, ``high``: a signed last
        command from -1, the turn-step entries in [-1, 1] appended, the dropped entry left out."""
        self._signed_action_index = self.signed_action_index(params)
        if self._signed_action_index is not None:
            low[self._signed_action_index] = -1.0
        # angle / pi -> clip(angle / (w dt), -1, 1); 0 (and no entries) without step_turn_obs
        self._step_turn_scale = turn_step_scale(params)
        if params.step_turn_obs:
            ones = np.ones(len(self.angle_obs_indices), dtype=np.float32)
            low, high = np.concatenate([low, -ones]), np.concatenate([high, ones])
        self._layout_width = low.shape[0]  # what a task's _outcome fills, the last command's entry included
        self._dropped_index = self.dropped_obs_index(params)
        if self._dropped_index is not None:
            low, high = np.delete(low, self._dropped_index), np.delete(high, self._dropped_index)
        return spaces.Box(low, high, dtype=np.float32)

    def _finish_observation(self, obs: Obs) -> Obs:
        """``obs`` as the params shape it: its last entries (``step_turn_obs``) filled from its angle entries,
        clip(angle / (w dt), -1, 1); the last command's entry removed (``last_command_obs=false``)."""
        if self._step_turn_scale:
            width = len(self.angle_obs_indices)
            turn_steps(obs[:, self.angle_obs_indices], self._step_turn_scale, out=obs[:, -width:])
        if self._dropped_index is not None:
            return np.delete(obs, self._dropped_index, axis=1)
        return obs
