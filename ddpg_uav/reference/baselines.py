"""Hand-written baseline policies for both tasks, evaluated on the same starts as the learned policies.

Every policy maps a batch of observations (and the env's info dict, unused: see below) to normalised actions
a in [-1, 1], shape (N, 1), float32, with Na = a * Na_max.  Sign convention (team contract): Na > 0 is a right
turn, d psi_c / dt = -g Na / v (PAPER-NOTES item 2), and the signed errors delta (bearing delta_psi_T of eq. 7,
heading error delta_psi_c of eq. 9) are positive to the left, so the action that turns toward the goal is
-sign(delta).

Observation columns used (contract): position [D_T / D_max, delta_psi_T / pi, abs(Na) / Na_max] (eq. 6),
attitude [delta_psi_c / pi] (eq. 8).  The policies read the observation only: with same-step autoreset the info of
a step describes the outcome before the reset, so for an env that has just been reset info["state"] is the old
episode's last state while obs is the new start.

Policies are stateless, vectorised over envs, and hold no global RNG.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar, Optional, Protocol

import numpy as np
from numpy.typing import NDArray

from ddpg_uav.envs import VECTOR_ENVS

__all__ = [
    "BASELINES",
    "TASKS",
    "BangBang",
    "BaselinePolicy",
    "KinematicParams",
    "ProportionalNavigation",
    "PurePursuit",
    "RandomPolicy",
    "baselines_for",
    "make_baseline",
]

TASKS: tuple[str, ...] = ("position", "attitude", "endpoint")
_OBS_DIM: dict[str, int] = {"position": 3, "attitude": 1, "endpoint": 4}
# Column of the signed error delta / pi each baseline steers by: the bearing for the position task and for the
# endpoint task (pure pursuit there reaches the point and ignores the entry heading), the heading error for the
# attitude task.
_ERROR_COLUMN: dict[str, int] = {"position": 1, "attitude": 0, "endpoint": 1}


class KinematicParams(Protocol):
    """What a baseline needs from the env params (PositionParams and AttitudeParams both provide it)."""

    speed: float
    na_max: float
    dt: float
    g: float


class _PositionKinematicParams(KinematicParams, Protocol):
    d_max: float


def _task_of(params: Any, task: Optional[str]) -> str:
    """The task a params object describes: the explicit `task`, else PositionParams (has d_max) or AttitudeParams."""
    if task is None:
        if hasattr(params, "heading_range"):  # EndpointParams: a PositionParams with a heading tolerance
            return "endpoint"
        if hasattr(params, "d_max"):
            return "position"
        if hasattr(params, "heading_tolerance"):
            return "attitude"
        raise ValueError("task cannot be inferred from params (no d_max nor heading_tolerance): pass task=")
    task = str(getattr(task, "value", task))
    if task not in TASKS:
        raise ValueError(f"task must be one of {list(TASKS)}, got {task!r}")
    return task


def _step_turn(params: KinematicParams) -> float:
    """Heading change of one decision at full rate, w dt = g Na_max dt / v [rad] (eq. 3 with theta = 0)."""
    for name in ("speed", "na_max", "dt", "g"):
        value = float(getattr(params, name))
        if not math.isfinite(value) or value <= 0.0:
            raise ValueError(f"params.{name} must be a finite number > 0, got {value}")
    return float(params.g) * float(params.na_max) * float(params.dt) / float(params.speed)


def _obs_width(params: Any, task: str) -> int:
    """The observation width of `task` under `params`: eq. (6)'s, plus its angles in turn steps (``step_turn_obs``),
    less the last command's entry (``last_command_obs=false``; it comes after the columns the baselines read)."""
    env = VECTOR_ENVS[task]  # its layout: the angles step_turn_obs repeats, the entry last_command_obs drops
    extra = len(env.angle_obs_indices) if getattr(params, "step_turn_obs", False) else 0
    dropped = 0 if env.dropped_obs_index(params) is None else 1
    return _OBS_DIM[task] + extra - dropped


def _check_obs(obs: Any, task: str, width: int) -> NDArray[np.float64]:
    array = np.asarray(obs, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != width:
        raise ValueError(f"obs must have shape (N, {width}) for the {task} task, got {array.shape}")
    return array


def _null_error_in_one_step(delta: NDArray[np.float64], step_turn: float) -> NDArray[np.float32]:
    """a = clip(-delta / (w dt), -1, 1): full rate toward the goal, and exactly the remaining error on the last step.

    One decision at constant Na turns the heading by -a w dt, so a = -delta / (w dt) removes delta in one step;
    beyond one step's turn it saturates to -sign(delta), the bang-bang law.
    """
    return np.clip(-delta / step_turn, -1.0, 1.0).astype(np.float32)[:, None]


class BaselinePolicy:
    """Base of the baselines: `policy(obs, info) -> actions (N, 1) float32 in [-1, 1]`.

    `TASKS_SUPPORTED` names the tasks it applies to; `build(task, params, rng)` is the uniform constructor the
    registry uses.
    """

    TASKS_SUPPORTED: ClassVar[tuple[str, ...]] = TASKS

    @classmethod
    def build(cls, task: str, params: Any, rng: Optional[np.random.Generator]) -> BaselinePolicy:
        raise NotImplementedError

    def __call__(self, obs: NDArray[np.floating], info: Optional[Mapping[str, Any]] = None) -> NDArray[np.float32]:
        raise NotImplementedError


class RandomPolicy(BaselinePolicy):
    """Uniform actions in [-1, 1], drawn from the Generator it is given (seeded, reproducible)."""

    def __init__(self, rng: np.random.Generator) -> None:
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self.rng = rng

    @classmethod
    def build(cls, task: str, params: Any, rng: Optional[np.random.Generator]) -> RandomPolicy:
        if rng is None:
            raise ValueError("the random baseline needs rng (a numpy.random.Generator)")
        return cls(rng)

    def __call__(self, obs: NDArray[np.floating], info: Optional[Mapping[str, Any]] = None) -> NDArray[np.float32]:
        array = np.asarray(obs)
        if array.ndim != 2:
            raise ValueError(f"obs must have shape (N, obs_dim), got {array.shape}")
        return self.rng.uniform(-1.0, 1.0, size=(array.shape[0], 1)).astype(np.float32)


class PurePursuit(BaselinePolicy):
    """Turn at full rate toward the goal, then fly straight.

    The goal is the target bearing delta_psi_T (eq. 7) for the position task and the heading error delta_psi_c
    (eq. 9) for the attitude task: a = clip(-delta / (w dt), -1, 1), so within one step's turn w dt of alignment
    it commands exactly the Na that removes the remaining error in that step.  On the position task the line of
    sight keeps turning while the aircraft flies (by v sin(delta) / D per second), so "straight after" means
    small corrections; on the attitude task this law is the bang-bang optimum, identical to `BangBang`.
    A target strictly inside the minimum-radius turning circle (and farther than D_min from it) is orbited
    forever: pure pursuit has no way to open the range first.
    """

    def __init__(self, params: KinematicParams, task: Optional[str] = None) -> None:
        self.task = _task_of(params, task)
        self.step_turn = _step_turn(params)
        self.width = _obs_width(params, self.task)

    @classmethod
    def build(cls, task: str, params: Any, rng: Optional[np.random.Generator]) -> PurePursuit:
        return cls(params, task)

    def __call__(self, obs: NDArray[np.floating], info: Optional[Mapping[str, Any]] = None) -> NDArray[np.float32]:
        delta = _check_obs(obs, self.task, self.width)[:, _ERROR_COLUMN[self.task]] * math.pi
        return _null_error_in_one_step(delta, self.step_turn)


class ProportionalNavigation(BaselinePolicy):
    """Proportional navigation toward the fixed target (position task only).

    PN turns the velocity at N times the line-of-sight rate: d psi_c/dt = N d lambda/dt.  For a fixed target the
    line of sight lambda = psi_los turns at d lambda/dt = v sin(delta_psi_T) / D_T, so with d psi_c/dt = -g Na / v
    (PAPER-NOTES item 2): Na = -N v d lambda/dt / g = -N v^2 sin(delta_psi_T) / (g D_T), clipped to Na_max.
    The bearing then obeys d delta/dt = -(N - 1) v sin(delta) / D, which drives delta to 0 for N > 1 from any
    bearing but slowly near delta = +-pi (sin delta ~ 0: a target behind is an unstable equilibrium of PN, and the
    aircraft would fly away for a long time before turning).  What was done about it: for abs(delta_psi_T) > 90
    degrees the command saturates toward the target (-sign(delta) Na_max), i.e. pure pursuit in the rear
    hemisphere, PN in the front one.  Like pure pursuit it orbits a target strictly inside the turning circle.
    D_T is read from the observation (column 0 times params.d_max).
    """

    TASKS_SUPPORTED: ClassVar[tuple[str, ...]] = ("position",)

    def __init__(self, params: _PositionKinematicParams, gain: float = 3.0) -> None:
        self.step_turn = _step_turn(params)
        gain = float(gain)
        if not math.isfinite(gain) or gain <= 1.0:
            raise ValueError(f"gain must be a finite number > 1 (PN converges only for N > 1), got {gain}")
        d_max = float(getattr(params, "d_max", float("nan")))
        if not math.isfinite(d_max) or d_max <= 0.0:
            raise ValueError(f"params.d_max must be a finite number > 0, got {d_max}")
        self.gain = gain
        self.d_max = d_max
        self.width = _obs_width(params, "position")
        # a = Na / Na_max = -N v^2 sin(delta) / (g D Na_max): the factor in front of sin(delta) / D.
        self._scale = gain * float(params.speed) ** 2 / (float(params.g) * float(params.na_max))

    @classmethod
    def build(cls, task: str, params: Any, rng: Optional[np.random.Generator]) -> ProportionalNavigation:
        return cls(params)

    def __call__(self, obs: NDArray[np.floating], info: Optional[Mapping[str, Any]] = None) -> NDArray[np.float32]:
        array = _check_obs(obs, "position", self.width)
        distance = np.maximum(array[:, 0] * self.d_max, 1e-9 * self.d_max)  # D = 0 only at the target: saturate
        delta = array[:, 1] * math.pi
        pn = np.clip(-self._scale * np.sin(delta) / distance, -1.0, 1.0)
        rear = np.abs(delta) > 0.5 * math.pi
        # np.sign(0) = 0 cannot happen in the rear hemisphere; delta = -pi turns right, as wrap maps pi to -pi.
        return np.where(rear, -np.sign(delta), pn).astype(np.float32)[:, None]


class BangBang(BaselinePolicy):
    """Time-optimal heading change (attitude task only): full rate the shortest way round, exact final step.

    a = clip(-delta_psi_c / (w dt), -1, 1) with delta_psi_c wrapped to [-pi, pi) (eq. 9): the bang-bang solution
    whose duration is `optimum.attitude_min_time` (PAPER-NOTES item 6).  It reaches the tolerance in
    ceil(T* / dt) decisions, so its time ratio lies in [1, 1 + dt / T*]: the check of the metric itself.
    """

    TASKS_SUPPORTED: ClassVar[tuple[str, ...]] = ("attitude",)

    def __init__(self, params: KinematicParams) -> None:
        self.step_turn = _step_turn(params)
        self.width = _obs_width(params, "attitude")

    @classmethod
    def build(cls, task: str, params: Any, rng: Optional[np.random.Generator]) -> BangBang:
        return cls(params)

    def __call__(self, obs: NDArray[np.floating], info: Optional[Mapping[str, Any]] = None) -> NDArray[np.float32]:
        delta = _check_obs(obs, "attitude", self.width)[:, 0] * math.pi
        return _null_error_in_one_step(delta, self.step_turn)


BASELINES: dict[str, type[BaselinePolicy]] = {
    "random": RandomPolicy,
    "pure_pursuit": PurePursuit,
    "pn": ProportionalNavigation,
    "bang_bang": BangBang,
}
"""Name -> baseline class; each class's TASKS_SUPPORTED says where it applies."""


def baselines_for(task: str) -> list[str]:
    """Names of the baselines that apply to `task` ("position" or "attitude"), in registry order."""
    task = _task_of(None, task)
    return [name for name, cls in BASELINES.items() if task in cls.TASKS_SUPPORTED]


def make_baseline(name: str, task: str, params: Any, rng: Optional[np.random.Generator] = None) -> BaselinePolicy:
    """Build baseline `name` for `task` from the env params (speed, na_max, dt, g; d_max for PN).

    Raises:
        ValueError: unknown name (the message lists the known ones), unknown task, or a baseline that does not
            apply to the task (pn is position-only, bang_bang attitude-only).
    """
    if name not in BASELINES:
        raise ValueError(f"unknown baseline {name!r}; known: {', '.join(BASELINES)}")
    task = _task_of(params, task)
    cls = BASELINES[name]
    if task not in cls.TASKS_SUPPORTED:
        raise ValueError(f"baseline {name!r} applies to {', '.join(cls.TASKS_SUPPORTED)} only, got task {task!r}")
    return cls.build(task, params, rng)
