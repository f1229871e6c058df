"""The one-aircraft view of a native vector env: a plain ``gymnasium.Env`` (no autoreset) over a vector env of
one aircraft, with the flight's track for its frames (``render_mode`` ``rgb_array`` or ``human``)."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar, Generic, Optional

import gymnasium as gym
import numpy as np
from gymnasium.error import ResetNeeded

from ddpg_uav.envs.base import P, UAVVectorEnv
from ddpg_uav.envs.checks import RENDER_MODES, check_render_mode
from ddpg_uav.envs.observation import Obs

if TYPE_CHECKING:
    from ddpg_uav.envs.render import FlightRenderer

__all__ = ["UAVEnv"]


class UAVEnv(gym.Env[Obs, Obs], Generic[P]):
    """One aircraft, as a plain ``gymnasium.Env`` (no autoreset): a view on a one-aircraft vector env.

    It shares the vector env's code, so the two agree exactly on the same starts and actions; its
    randomness is its own ``self.np_random``, handed to the inner env at every reset.
    """

    metadata: dict[str, Any] = {"render_modes": RENDER_MODES, "render_fps": 10}
    vector_type: ClassVar[type[UAVVectorEnv[Any]]]
    _renderer: Optional[FlightRenderer] = None
    _window: Any = None  # the pyplot image of render_mode="human"

    def __init__(self, params: P | Mapping[str, Any] | None = None, render_mode: str | None = None):
        check_render_mode(render_mode)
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
        """One decision; ``action`` of the action space's shape ((1,); (2,) in the 3-D tasks), clipped to [-1, 1] if
        finite, ValueError if NaN/inf."""
        a = np.asarray(action, dtype=np.float64)
        shape = self.action_space.shape
        if a.shape != shape:
            raise ValueError(f"action must have shape {shape}, got {a.shape}")
        obs, reward, terminated, truncated, info = self._vec.step(a.reshape(1, -1))
        if self.render_mode is not None:
            self._track.append(info["state"][0].copy())
            self._show()
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), self._unbatch(info)

    def render(self) -> Optional[np.ndarray]:
        """``rgb_array``: the frame (H, W, 3) uint8 of the episode so far (track, aircraft, target): the plan view,
        over the side view in the 3-D tasks (``ddpg_uav.envs.render``); ``human``: the same frame is shown in a
        window at every step (this returns None); no render mode: None."""
        if self.render_mode != "rgb_array":
            return None
        return self._frame()

    def _frame(self) -> np.ndarray:
        if not getattr(self, "_track", None):
            raise ResetNeeded("call reset() before render(): there is no flight to draw yet")
        if self._renderer is None:
            from ddpg_uav.envs.render import make_renderer  # matplotlib only for envs that render

            self._renderer = make_renderer(self._vec.render_task, self.params, name=self._vec.task_name)
        track = np.asarray(self._track)
        target = self._vec._render_target()[0]
        return self._renderer.track_frame(track, target, (len(track) - 1) * self.params.dt)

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
