"""A task as one typed object: built once from its config, passed down to training, evaluation and reports.

:class:`Task` holds what every consumer needs to know about a task (its name, params, env factory, optimum,
figure and mirror symmetry), so that none of them re-derives it from the raw config.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from matplotlib.figure import Figure

from ddpg_uav.envs.params import AttitudeParams, EndpointParams, InterceptParams, Position3DParams, TailEntryParams
from ddpg_uav.envs.registry import UAVParams, mirror_signs, task_name, task_params
from ddpg_uav.errors import ConfigError
from ddpg_uav.evaluation import plotting
from ddpg_uav.evaluation.trajectory import Trajectory
from ddpg_uav.reference import capture, climb_times, optimum
from ddpg_uav.reference.optimal_control import ReferenceCache

# The optimum of a set of starts, kept for the few sets a process asks for again: a run's test starts are the same
# for its best.pt and its final policy, and for every member of a seed group (docs/seeds-side-by-side.md), and the
# position and endpoint optima cost about a second per 1000 starts.
_MIN_TIMES: OrderedDict[tuple[Any, ...], Optional[np.ndarray]] = OrderedDict()
_MIN_TIMES_KEPT = 8


def _remembered(
    compute: Callable[[Task, np.ndarray, np.ndarray], Optional[np.ndarray]],
) -> Callable[[Task, np.ndarray, np.ndarray], Optional[np.ndarray]]:
    """``compute`` once per (task, params, starts, targets): later calls get a copy of the same array."""

    def min_time(task: Task, start_states: np.ndarray, targets: np.ndarray) -> Optional[np.ndarray]:
        if task.params is None or task.reference_cache is not None:  # the 3-D tasks' cache is a file of its own
            return compute(task, start_states, targets)
        starts, goals = np.asarray(start_states), np.asarray(targets)
        key = (task.name, repr(task.params), starts.dtype.str, starts.shape, starts.tobytes(), goals.dtype.str,
               goals.shape, goals.tobytes())  # fmt: skip
        if key not in _MIN_TIMES:
            _MIN_TIMES[key] = compute(task, start_states, targets)
            while len(_MIN_TIMES) > _MIN_TIMES_KEPT:
                _MIN_TIMES.popitem(last=False)
        _MIN_TIMES.move_to_end(key)
        best = _MIN_TIMES[key]
        return None if best is None else best.copy()

    min_time.__doc__ = compute.__doc__
    return min_time


@dataclass(frozen=True)
class Task:
    """One task: ``position``, ``attitude`` (the paper's UAV tasks), ``endpoint`` (both at once), ``intercept``
    and ``tail_entry`` (a moving target, docs/intercept.md), ``position3d`` and ``endpoint3d`` (the climb free,
    docs/climb.md) or ``gym`` (any Gymnasium Box env).

    ``params`` is the UAV task's params object (None for ``gym``); ``mirror`` its left-right mirror symmetry as
    (observation signs, action signs), None where the task declares none; ``reference_cache`` (the 3-D tasks):
    where :meth:`min_time` keeps each start's solved reference, None to solve every call's starts again.
    """

    name: str
    config: Any
    params: Optional[UAVParams]
    mirror: Optional[tuple[np.ndarray, np.ndarray]]
    reference_cache: Optional[ReferenceCache] = field(default=None, compare=False, repr=False)

    @classmethod
    def from_config(cls, task_cfg: Any, reference_file: Optional[Path] = None) -> Task:
        """The task of a config; ``reference_file``: the 3-D tasks' :class:`ReferenceCache` file (read if it
        exists; ``climb_times.REFERENCE_FILE`` in a run dir), ignored by the other tasks."""
        params = task_params(task_cfg)
        climbs = isinstance(params, Position3DParams)
        cache = ReferenceCache(reference_file) if climbs and reference_file is not None else None
        return cls(task_name(task_cfg), task_cfg, params, mirror_signs(task_cfg), cache)

    @property
    def env_id(self) -> str:
        return str(self.config.env_id)

    @property
    def is_uav(self) -> bool:
        return self.params is not None

    @property
    def dt(self) -> float:
        """Seconds per decision (1 for a generic env, which has no clock)."""
        return float(self.params.dt) if self.params is not None else 1.0

    def make_vector_env(self, num_envs: int) -> VectorEnv:
        """The task's vector env: the native batched env for the UAV tasks, a same-step-autoreset
        ``SyncVectorEnv`` for any other Gymnasium id, so that ``info["final_obs"]`` always holds s'."""
        if self.params is not None:
            return gym.make_vec(self.env_id, num_envs=num_envs, params=self.params)
        try:
            return gym.make_vec(
                self.env_id,
                num_envs=num_envs,
                vectorization_mode="sync",
                vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
                **dict(self.config.env_kwargs),
            )
        except gym.error.Error as err:
            raise ConfigError(f"task.env_id {self.env_id!r} cannot be made: {err}") from None

    @_remembered
    def min_time(self, start_states: np.ndarray, targets: np.ndarray) -> Optional[np.ndarray]:
        """The physical minimum time [s] of each start (PAPER-NOTES item 6); None for ``gym``. The moving-target
        tasks have one for the straight and turning targets only (``reference.capture.exact_capture_time``):
        nan for a weaving or evading target and where the optimum is only a lower bound, so that those episodes
        have no time ratio (a report's ratios are over the others). The 3-D tasks' is the optimal-control
        reference, solved per start (``reference.climb_times``: 0.3-0.8 s a start, each solved once where
        ``reference_cache`` is set; nan where it did not converge), validation and reports alike; it needs the
        ``reference`` extra (casadi), a one-line ConfigError without it."""
        p = self.params
        if p is None:
            return None
        if isinstance(p, Position3DParams):  # and Endpoint3DParams
            return climb_times.reference_times(self.name, p, start_states, targets, self.reference_cache)
        if isinstance(p, InterceptParams):  # before the position task's branch: its params are PositionParams too
            tolerance = p.heading_tolerance if isinstance(p, TailEntryParams) else None
            return capture.exact_capture_time(
                start_states[:, [3, 5, 2]], targets, p.speed, p.na_max, p.d_min, tolerance, p.g,
                horizon=p.max_steps * p.dt,
            )  # fmt: skip
        if isinstance(p, AttitudeParams):
            # eq. (9) heading error at the start; attitude_min_time wraps it
            error = targets - start_states[:, 2]
            return optimum.attitude_min_time(error, p.speed, p.na_max, p.heading_tolerance, p.g)
        if isinstance(p, EndpointParams):
            return optimum.endpoint_min_time(
                start_states[:, 3],
                start_states[:, 5],
                start_states[:, 2],
                targets[:, 0],
                targets[:, 1],
                targets[:, 2],
                p.speed,
                p.na_max,
                p.d_min,
                p.heading_tolerance,
                p.g,
            )
        return optimum.position_min_time(
            start_states[:, 3],
            start_states[:, 5],
            start_states[:, 2],
            targets[:, 0],
            targets[:, 1],
            p.speed,
            p.na_max,
            p.d_min,
            p.g,
        )

    def figure(self, trajectories: Sequence[Trajectory]) -> Figure:
        """The paper-style figure of recorded test episodes (Fig. 8 / Fig. 9); ValueError for ``gym``."""
        return plotting.episodes_figure(self.name, self.params, trajectories)


def as_task(task: Any) -> Task:
    """``task`` itself if it is a :class:`Task`, else the Task its config describes."""
    return task if isinstance(task, Task) else Task.from_config(task)


def make_vector_env(task_cfg: Any, num_envs: int) -> VectorEnv:
    """The vector env of a task (a :class:`Task` or its config)."""
    return as_task(task_cfg).make_vector_env(num_envs)


def mirrored_transitions(
    obs: np.ndarray,
    action: np.ndarray,
    reward: np.ndarray,
    next_obs: np.ndarray,
    terminated: np.ndarray,
    signs: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """N transitions followed by their N mirror images (S*s, A*a, r, S*s', d): one batch for the buffer."""
    obs_signs, action_signs = signs
    return (
        np.concatenate((obs, obs * obs_signs)),
        np.concatenate((action, action * action_signs)),
        np.concatenate((reward, reward)),
        np.concatenate((next_obs, next_obs * obs_signs)),
        np.concatenate((terminated, terminated)),
    )
