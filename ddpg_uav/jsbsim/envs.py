"""The point-mass tasks flown on JSBSim: the same env, observation, rewards and success rules, another aircraft.

:class:`JSBSimFlight` replaces one method of the native vector env, ``_fly`` (the RK4 of eq. 3 and the air
mass's motion), by one :class:`~ddpg_uav.jsbsim.aircraft.JSBSimAircraft` per aircraft, each holding the
policy's N_a for the decision cycle through the autopilot. Starts, targets, observations, rewards, success,
arena and time limit are the point-mass env's own code, so a policy meets exactly the task it was trained on
with only the flight model changed. Every start is trimmed straight and level at the start's speed, heading
and altitude, and placed at its (x, z).

An evaluation env: only each aircraft's first episode is flown (the held-out start it was given). When that
episode ends the env autoresets as the point-mass env does, but the new episode's aircraft is parked at its
start and not flown (a JSBSim trim and flight the evaluation would discard); its steps report the parked state.
The flights are in still air (JSBSim's atmosphere, no wind): a task with wind or turbulence is refused.
The moving-target tasks' target keeps its own motion (``_move_targets``, the env's code: scripted, level, exact
to rounding, the evader reading where our JSBSim aircraft is); only our aircraft is on JSBSim.

Per aircraft it keeps the first episode's flight-quality figures (:attr:`JSBSimFlight.deviations`): mean and
largest absolute altitude deviation from the start altitude [m] and speed deviation from the task speed [m/s].
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from ddpg_uav.envs import AttitudeVectorEnv, EndpointVectorEnv, PositionVectorEnv, Turbulence, UAVVectorEnv
from ddpg_uav.envs.intercept import InterceptVectorEnv, TailEntryVectorEnv
from ddpg_uav.jsbsim.aircraft import JSBSimAircraft

__all__ = [
    "JSBSimFlight",
    "JSBSimPositionEnv",
    "JSBSimAttitudeEnv",
    "JSBSimEndpointEnv",
    "JSBSimInterceptEnv",
    "JSBSimTailEntryEnv",
    "JSBSIM_ENVS",
    "DEVIATION_KEYS",
]

FloatArray = npt.NDArray[np.float64]
DEVIATION_KEYS = ("altitude_error_mean", "altitude_error_max", "speed_error_mean", "speed_error_max")


class JSBSimFlight(UAVVectorEnv[Any]):
    """Mixin before a task's vector env: the task's env with ``_fly`` on JSBSim (see the module docstring).

    Args:
        num_envs: aircraft side by side, one JSBSim instance each.
        params: the task's params (still air only).
        render_mode: as the point-mass env.
        aircraft: JSBSim model name (``f16``: the autopilot's gains were tuned on it).
    """

    flight_model: ClassVar[str] = "jsbsim"

    def __init__(
        self,
        num_envs: int = 1,
        params: Any = None,
        render_mode: str | None = None,
        aircraft: str = "f16",
    ) -> None:
        super().__init__(num_envs, params, render_mode)
        p = self.params
        if p.windy or p.turbulence is not Turbulence.NONE:
            raise ValueError(
                "the JSBSim flights are in still air: task.wind_speed, wind_speed_max and turbulence must be 0 / none"
            )
        self.aircraft_name = aircraft
        self._aircraft = [JSBSimAircraft(aircraft) for _ in range(self.num_envs)]
        self._flown = np.zeros(self.num_envs, dtype=bool)  # first episode over: parked
        self._start_altitude = np.zeros(self.num_envs)
        self._sums = np.zeros((2, self.num_envs))  # sum |altitude error|, sum |speed error| over the first episode
        self._max = np.zeros((2, self.num_envs))
        self._decisions = np.zeros(self.num_envs, dtype=np.int64)

    @property
    def deviations(self) -> dict[str, FloatArray]:
        """Per aircraft, over its first episode: :data:`DEVIATION_KEYS` [m, m, m/s, m/s]."""
        flown = np.maximum(self._decisions, 1)
        return {
            "altitude_error_mean": self._sums[0] / flown,
            "altitude_error_max": self._max[0].copy(),
            "speed_error_mean": self._sums[1] / flown,
            "speed_error_max": self._max[1].copy(),
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """As the point-mass env's reset (``options`` ``state`` / ``target`` included), then every aircraft is
        trimmed at its start; first-episode figures start again."""
        obs, info = super().reset(seed=seed, options=options)
        self._flown[:] = False
        self._sums[...] = 0.0
        self._max[...] = 0.0
        self._decisions[:] = 0
        for i, aircraft in enumerate(self._aircraft):
            self._state[:, i] = aircraft.reset(self._state[:, i])
        self._start_altitude[:] = self._state[4]
        # the trimmed aircraft's own state (its track a hair off the requested one) is where the episode starts
        obs, self._phi, info["success"], info[self.error_key] = self._outcome(
            self._state, self._target, np.zeros(self.num_envs)
        )
        info["final_obs"] = obs.copy()
        info["state"] = self._state.T.copy()
        return obs, info

    def _fly(self, na: FloatArray) -> None:
        speed = self.params.speed
        dt = self.params.dt
        for i in np.flatnonzero(~self._flown):
            self._state[:, i] = self._aircraft[i].step(float(na[i]), dt)
        active = ~self._flown
        errors = np.abs(np.stack([self._state[4] - self._start_altitude, self._state[0] - speed]))
        self._sums[:, active] += errors[:, active]
        np.maximum(self._max, np.where(active, errors, 0.0), out=self._max)
        self._decisions[active] += 1

    def _reset_rows(self, idx: npt.NDArray[np.intp]) -> Any:
        self._flown[idx] = True
        return super()._reset_rows(idx)

    def get_state(self) -> dict[str, Any]:
        """Refused: a JSBSim aircraft's state is not plain data."""
        raise NotImplementedError("a JSBSim env's state cannot be saved (JSBSim keeps it); it is an evaluation env")

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Refused, as :meth:`get_state`."""
        raise NotImplementedError("a JSBSim env's state cannot be restored (JSBSim keeps it); it is an evaluation env")


class JSBSimPositionEnv(JSBSimFlight, PositionVectorEnv):
    """The position task (``UAVPosition-v0``) flown on JSBSim."""


class JSBSimAttitudeEnv(JSBSimFlight, AttitudeVectorEnv):
    """The attitude task (``UAVAttitude-v0``) flown on JSBSim."""


class JSBSimEndpointEnv(JSBSimFlight, EndpointVectorEnv):
    """The endpoint task (``UAVEndpoint-v0``) flown on JSBSim."""


class JSBSimInterceptEnv(JSBSimFlight, InterceptVectorEnv):
    """The intercept task (``UAVIntercept-v0``): our aircraft on JSBSim, the target flying its own motion."""


class JSBSimTailEntryEnv(JSBSimFlight, TailEntryVectorEnv):
    """The tail-entry task (``UAVTailEntry-v0``): our aircraft on JSBSim, the target flying its own motion."""


JSBSIM_ENVS: dict[str, type[JSBSimFlight]] = {
    "position": JSBSimPositionEnv,
    "attitude": JSBSimAttitudeEnv,
    "endpoint": JSBSimEndpointEnv,
    "intercept": JSBSimInterceptEnv,
    "tail_entry": JSBSimTailEntryEnv,
}
"""Task name -> its vector env on JSBSim."""
