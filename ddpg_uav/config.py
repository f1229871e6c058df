"""Typed configuration: the dataclass schemas Hydra composes ``conf/`` against.

Each group has a schema in Hydra's ConfigStore, so an unknown key or a wrong type fails at start with
Hydra's own message. Range checks (``dt > 0``, ``0 < tau <= 1``, ...) are not expressible as types;
:func:`validate` runs them before any work and raises :class:`ConfigError` with one line naming the key.

The dataclasses of the parts live with the code that uses them (:class:`~ddpg_uav.envs.params.PositionParams`,
:class:`~ddpg_uav.agent.hyperparams.AgentConfig`, :class:`TrainConfig`, :class:`EvalConfig`); this module only
assembles them into one tree and registers it.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import typing
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any, Optional, Union

import torch
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from ddpg_uav.agent.ddpg import AgentConfig, resolve_device
from ddpg_uav.agent.hyperparams import ResearchExtras
from ddpg_uav.agent.members import unsupported_options
from ddpg_uav.envs.params import (
    AttitudeParams,
    Endpoint3DParams,
    EndpointParams,
    InterceptParams,
    Position3DParams,
    PositionParams,
    RewardForm,
    TailEntryParams,
    TurnModel,
)
from ddpg_uav.envs.registry import UAV_TASKS, check_env_id, mirror_signs, task_name, task_params
from ddpg_uav.errors import CheckpointError, ConfigError
from ddpg_uav.reference.climb_times import require_casadi

CONFIG_DIR = Path(__file__).resolve().parent.parent / "conf"  # the repo's conf/ (editable install)


class TaskName(str, Enum):
    """The task a config describes. ``str()`` is the value, so ``${task.name}`` in a run dir path (and any
    f-string) reads ``position``, not the member name Python 3.11+ would print for a str-mixin Enum."""

    POSITION = "position"
    ATTITUDE = "attitude"
    ENDPOINT = "endpoint"
    INTERCEPT = "intercept"
    TAIL_ENTRY = "tail_entry"
    POSITION3D = "position3d"
    ENDPOINT3D = "endpoint3d"
    GYM = "gym"
    # Lower-case aliases: OmegaConf parses enum values by member name (a checkpoint stores "position").
    position = "position"
    attitude = "attitude"
    endpoint = "endpoint"
    intercept = "intercept"
    tail_entry = "tail_entry"
    position3d = "position3d"
    endpoint3d = "endpoint3d"
    gym = "gym"

    def __str__(self) -> str:
        return str(self.value)

    __format__ = str.__format__  # type: ignore[assignment]  # str's formatting, not Enum's member name


@dataclass
class PositionTaskConfig(PositionParams):
    """``task=position``: the paper's position task (section 4.1); every field of :class:`PositionParams`."""

    name: TaskName = TaskName.POSITION
    env_id: str = UAV_TASKS["position"].env_id


@dataclass
class AttitudeTaskConfig(AttitudeParams):
    """``task=attitude``: the paper's attitude task (section 4.2); every field of :class:`AttitudeParams`."""

    name: TaskName = TaskName.ATTITUDE
    env_id: str = UAV_TASKS["attitude"].env_id


@dataclass
class EndpointTaskConfig(EndpointParams):
    """``task=endpoint``: the point and entry heading together (the paper's title); every field of
    :class:`EndpointParams`."""

    name: TaskName = TaskName.ENDPOINT
    env_id: str = UAV_TASKS["endpoint"].env_id


@dataclass
class InterceptTaskConfig(InterceptParams):
    """``task=intercept``: come within d_min of a moving target aircraft (issue 48, docs/intercept.md); every field
    of :class:`InterceptParams`."""

    name: TaskName = TaskName.INTERCEPT
    env_id: str = UAV_TASKS["intercept"].env_id


@dataclass
class TailEntryTaskConfig(TailEntryParams):
    """``task=tail_entry``: enter a moving target aircraft's six o'clock (issue 48, docs/intercept.md); every field
    of :class:`TailEntryParams`."""

    name: TaskName = TaskName.TAIL_ENTRY
    env_id: str = UAV_TASKS["tail_entry"].env_id


@dataclass
class Position3DTaskConfig(Position3DParams):
    """``task=position3d``: reach a sphere around a point with the climb free, a two-wide action (a_h, a_v) (issue
    47, docs/climb.md); every field of :class:`Position3DParams`."""

    name: TaskName = TaskName.POSITION3D
    env_id: str = UAV_TASKS["position3d"].env_id


@dataclass
class Endpoint3DTaskConfig(Endpoint3DParams):
    """``task=endpoint3d``: that sphere entered on a heading (issue 47, docs/climb.md); every field of
    :class:`Endpoint3DParams`."""

    name: TaskName = TaskName.ENDPOINT3D
    env_id: str = UAV_TASKS["endpoint3d"].env_id


@dataclass
class GymTaskConfig:
    """``task=gym task.env_id=Pendulum-v1``: any Gymnasium env with Box observation and action spaces."""

    name: TaskName = TaskName.GYM
    env_id: str = "Pendulum-v1"
    env_kwargs: dict[str, Any] = field(default_factory=dict)


@dataclass
class TrainConfig:
    """The training budget and its bookkeeping (Table 1's M and T live in the task and here)."""

    total_steps: int = 100_000  # env transitions, all envs together
    max_episodes: Optional[int] = None  # Table 1's M; None: only total_steps bounds the run
    # Stop once a periodic validation (train.eval_episodes starts, every train.eval_every transitions) scores a
    # success rate >= this; None: train the whole budget. The final validation and tests run as usual.
    stop_at_success: Optional[float] = None
    # ... in this many consecutive validation passes (1: the first such pass stops the run)
    stop_after_passes: int = 1
    # ... and only passes whose successful validation flights take at most this times the optimum on average
    # count toward the stop; null: any. With max_command_rate (below) a pass counts only if its command is no
    # busier than that, either way. UAV tasks only.
    stop_at_time_ratio: Optional[float] = None
    # Of validation passes that tie on that score, best.pt keeps the one whose successful validation flights are
    # shortest against the optimum (the mean time ratio on the same starts); false: the later one. UAV tasks only.
    prefer_shorter_flights: bool = False
    # Of validation passes tied on the score, best.pt keeps one whose command is no busier than this (mean
    # abs(dN_a/dt) over the validation flights [1/s]; the 3-D tasks: the busier of it and abs(dN_v/dt)) before a
    # busier one, and prefer_shorter_flights decides between two of a kind; null = no limit. UAV tasks only.
    max_command_rate: Optional[float] = None
    # Validation scores at or above this tie when best.pt is chosen, so that among the passes good enough
    # max_command_rate and prefer_shorter_flights decide (a later 99.7% pass with shorter flights then replaces
    # an earlier 100% one); null: a higher score always wins. UAV tasks only.
    tie_scores_from: Optional[float] = None
    # The restart rule: an attempt whose best validation score (of the passes within stop_at_time_ratio and
    # max_command_rate, where set) is still below restart_below once it has trained restart_after transitions
    # starts over as a fresh member (new networks, targets, optimizer state, empty
    # replay buffer, noise and warm-up, seeded from (seed, attempt)), at most max_restarts times. The budget
    # counts every attempt's transitions; best.pt is the best validation pass of any attempt (each flies the same
    # validation starts). null: never restart (DDPG as one run, Table 1).
    restart_below: Optional[float] = None
    restart_after: int = 30_000
    max_restarts: int = 3
    # Seeds side by side (ddpg_uav/training/seed_group.py): members seed, seed + 1, ..., seed + num_seeds - 1 trained
    # in one process, their updates batched over a member axis; each member writes a complete run dir
    # <run dir>/seed_<its seed>/. 1: one run, today's layout.
    num_seeds: int = 1
    num_envs: int = 1
    learning_starts: int = 0  # random-action warm-up transitions of each attempt; Table 1 has none
    updates_per_step: Optional[int] = None  # gradient updates per vector step; None: num_envs (one per transition)
    log_every: int = 1_000  # env transitions between scalar logs (the only host syncs of the loop)
    eval_every: int = 10_000  # env transitions between evaluations (rolling best checkpoint, trajectory figure)
    eval_episodes: int = 100
    checkpoint_every: int = 50_000
    success_window: int = 100  # episodes in the rolling success rate (logged once that many have ended)
    # 0 = auto (ddpg_uav/agent/fast/threads.py: from the update's work and the CPUs this process may use, one CPU
    # left free so that a busy neighbour never stalls the run; where the work asks for that CPU too, the run
    # times its own updates with and without it and keeps the faster); N forces N; null leaves torch's default
    torch_threads: Optional[int] = 0
    # Flush subnormal floats to zero in this process (torch.set_flush_denormal): tiny gradients and Adam
    # moments otherwise hit the CPU's slow subnormal path; measured 1.25x more steps/s at [256,256] on this
    # machine, same losses to the printed digits (README, "Performance"). Values below 1.2e-38 become 0.
    flush_denormal: bool = True
    # Store every transition and its left-right mirror image (UAVVectorEnv.mirror_signs): twice the data for
    # the same env steps and updates; the task is symmetric, so the policy learns both turn directions alike.
    mirror_transitions: bool = False
    progress: bool = True
    # Exact resume (ddpg_uav/cli/train.py): a run dir whose checkpoints/latest.pt the run continues in place, with
    # the saved config (only resume.RESUMABLE_KEYS may be overridden: the budget, the stop rule, which tied
    # validation pass best.pt keeps, progress, threads and eval.episodes / num_envs / figure_episodes).
    resume: Optional[str] = None
    save_buffer: bool = True  # False: smaller checkpoints, but a resumed run then is not exact (warned once)


class FlightModel(str, Enum):
    """What flies an evaluation's aircraft (``eval.flight_model``)."""

    POINT_MASS = "point_mass"
    """The paper's 3-DoF model, eqs. (3)-(5): what every policy here was trained on."""
    JSBSIM = "jsbsim"
    """JSBSim's 6-DoF aircraft (``eval.aircraft``) through our autopilot (ddpg_uav/jsbsim; the ``jsbsim`` extra)."""
    point_mass = "point_mass"  # lower-case aliases: OmegaConf parses enum overrides by member name
    jsbsim = "jsbsim"


@dataclass
class EvalConfig:
    """``ddpg_uav.cli.evaluate``: test episodes with a = mu(s) (eq. 25)."""

    episodes: int = 1_000
    seed_offset: int = 1_000_000  # test seeds = seed + offset: disjoint from training seeds
    # the periodic evaluations during training (which pick checkpoints/best.pt) use seed + this offset:
    # disjoint from the test seeds, so the final test never scores a checkpoint on the starts that chose it
    validation_seed_offset: int = 2_000_000
    num_envs: int = 1_000  # episodes run side by side in one vector env
    figure_episodes: int = 4  # trajectories in the paper-style figure (Fig. 8 / Fig. 9 show four)
    figures: bool = True  # false: draw no figure (report PNGs, TensorBoard trajectories), e.g. for big sweeps
    acmi: bool = False  # make eval: also a Tacview replay of each recorded episode, <report>/acmi/episode_<k>.acmi
    video: bool = False  # make eval: also an animation of each recorded episode, <report>/video/episode_<k>.gif
    video_every: int = 5  # decisions per animation frame: 5 at dt = 0.1 s plays the flight 5x faster at 10 fps
    out_dir: Optional[str] = None  # default: <run>/evals/<time>, outputs/eval/<task>/<time> for a shipped policy,
    # outputs/jsbsim/<task>/<time> on JSBSim
    run: Optional[str] = None  # run dir or checkpoint; None: newest run of the task, else the shipped policy
    outputs_root: str = "outputs"
    flight_model: FlightModel = FlightModel.POINT_MASS  # jsbsim: make jsbsim (the point mass flies the same starts too)
    aircraft: str = "f16"  # the JSBSim model (the autopilot's gains are tuned on the F-16)
    jsbsim_envs: int = 50  # JSBSim aircraft side by side (one JSBSim instance each, ~5 MB apiece)


@dataclass
class ExportConfig:
    """``python -m ddpg_uav.cli.export`` (``make export``): which policy, and where its exported files go."""

    run: Optional[str] = None  # run dir or checkpoint; None: newest run of the task, else the shipped policy
    out_dir: Optional[str] = None  # default: <outputs_root>/export/<task>/<time>
    outputs_root: str = "outputs"


@dataclass
class ExportCommandConfig:
    """The export command's whole config: the task group (only its name is read, to find the task's newest run
    or shipped policy; the exported task is the checkpoint's) and the ``export`` keys."""

    task: Any = MISSING
    export: ExportConfig = field(default_factory=ExportConfig)


@dataclass
class Config:
    task: Any = MISSING
    agent: AgentConfig = field(default_factory=AgentConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    seed: int = 0
    device: str = "auto"


_TASK_SCHEMAS = {
    TaskName.POSITION: PositionTaskConfig,
    TaskName.ATTITUDE: AttitudeTaskConfig,
    TaskName.ENDPOINT: EndpointTaskConfig,
    TaskName.INTERCEPT: InterceptTaskConfig,
    TaskName.TAIL_ENTRY: TailEntryTaskConfig,
    TaskName.POSITION3D: Position3DTaskConfig,
    TaskName.ENDPOINT3D: Endpoint3DTaskConfig,
    TaskName.GYM: GymTaskConfig,
}


# Task keys added with a default other than what the code did before them: a checkpoint written without the key
# trained with this value, so it keeps it (a resumed or re-evaluated run must not change its reward silently).
_TASK_KEYS_BEFORE_THEY_EXISTED: dict[TaskName, dict[str, Any]] = {
    TaskName.ENDPOINT: {"potential": "heading_fade"},
}


def task_config_from_plain(values: dict[str, Any]) -> Any:
    """Rebuild a typed task config from the plain dict a checkpoint stores (ValueError: an unknown task). A key
    the checkpoint lacks takes its default, except where the default is not what the checkpoint's code did."""
    try:
        name = TaskName(str(values.get("name")))
    except ValueError:
        raise ValueError(f"unknown task {values.get('name')!r}") from None
    values = {**_TASK_KEYS_BEFORE_THEY_EXISTED.get(name, {}), **values}
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(_TASK_SCHEMAS[name]), values))


# The keys that moved into a group, each old (flat) key and its new one: the old ones stay aliases on every
# command line (renamed_overrides) and in every saved config (grouped_agent, grouped_config).
EXTRAS_ALIASES: dict[str, str] = {
    f"agent.{f.name}": f"agent.extras.{f.name}" for f in dataclasses.fields(ResearchExtras)
}


def grouped_agent(values: dict[str, Any]) -> dict[str, Any]:
    """A plain ``agent`` section (a checkpoint's, a saved config.yaml's) in today's layout: the research extras it
    holds flat, as every run before the ``agent.extras`` group saved them, moved into ``extras``. A key given both
    ways with two values is refused (ValueError)."""
    if not isinstance(values, dict):
        return values  # not a section at all: the schema's merge says so
    flat = {leaf: values[leaf] for leaf in (k.rpartition(".")[2] for k in EXTRAS_ALIASES) if leaf in values}
    if not flat:
        return values
    extras = dict(values.get("extras") or {})
    for leaf, value in flat.items():
        if leaf in extras and extras[leaf] != value:
            raise ValueError(f"agent.{leaf} ({value!r}) and agent.extras.{leaf} ({extras[leaf]!r}) are the same key")
        extras[leaf] = value
    return {**{k: v for k, v in values.items() if k not in flat}, "extras": extras}


def grouped_config(plain: dict[str, Any]) -> dict[str, Any]:
    """A plain config (a checkpoint's ``"config"``) in today's layout (:func:`grouped_agent`)."""
    if isinstance(plain, dict) and isinstance(plain.get("agent"), dict):
        return {**plain, "agent": grouped_agent(plain["agent"])}
    return plain


def agent_config_from_plain(values: dict[str, Any]) -> AgentConfig:
    """Rebuild a typed :class:`AgentConfig` (enums included) from the plain dict a checkpoint stores, flat
    extras included (:func:`grouped_agent`)."""
    merged = OmegaConf.merge(OmegaConf.structured(AgentConfig), grouped_agent(values))
    return OmegaConf.to_object(merged)  # type: ignore[return-value]


def config_from_plain(plain: dict[str, Any]) -> Config:
    """The typed config a checkpoint's plain ``"config"`` describes (keys added since it was written get defaults)."""
    try:
        return Config(
            task=task_config_from_plain(plain["task"]),
            agent=agent_config_from_plain(plain["agent"]),
            train=OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(TrainConfig), plain["train"])),  # type: ignore[arg-type]
            eval=OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(EvalConfig), plain["eval"])),  # type: ignore[arg-type]
            seed=int(plain["seed"]),
            device=str(plain["device"]),
        )
    except (KeyError, ValueError, TypeError) as err:  # omegaconf's errors are ValueErrors
        message = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CheckpointError(f"the checkpoint's config cannot be read: {message}") from None


def _int_typed(schema: Any, key: str) -> bool:
    """Whether ``key`` of the dataclass ``schema`` is an ``int`` (or ``Optional[int]``) field."""
    hint = typing.get_type_hints(schema).get(key) if dataclasses.is_dataclass(schema) else None
    return hint is int or (typing.get_origin(hint) is Union and set(typing.get_args(hint)) == {int, type(None)})


_INTEGRAL_FLOAT = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)[eE][+-]?\d+|[+-]?\d+\.0*")


def renamed_overrides(args: Sequence[str]) -> list[str]:
    """Hydra overrides with every old key of :data:`EXTRAS_ALIASES` under its new name (``agent.n_steps=3`` ->
    ``agent.extras.n_steps=3``; ``+``, ``++`` and ``~`` kept, the value as given, multirun lists included), so
    that the flat keys of the runs, docs and scripts written before the ``agent.extras`` group go on working.
    Hydra's own flags (``-m``, ``--cfg``) and everything else pass as they are."""
    out = []
    for arg in args:
        key, sep, value = arg.partition("=")
        bare = key.lstrip("+~")
        if not arg.startswith("-") and bare in EXTRAS_ALIASES:
            arg = f"{key[: len(key) - len(bare)]}{EXTRAS_ALIASES[bare]}{sep}{value}"
        out.append(arg)
    return out


def integral_overrides(args: list[str], schema: Any = None) -> list[str]:
    """``key=1e6`` -> ``key=1000000`` where ``key`` is an integer field of ``schema`` (default :class:`Config`;
    ``task.*`` if any task's schema has it as an integer) and the number is a whole one: the docs write buffer
    sizes as 1e6, which Hydra parses as a float and an ``int`` field refuses. Anything else is left as it is."""
    schema = Config if schema is None else schema
    out = []
    for arg in args:
        key, sep, value = arg.partition("=")
        if sep and _INTEGRAL_FLOAT.fullmatch(value.strip()) and _integer_key(schema, key.lstrip("+~")):
            number = float(value)
            if math.isfinite(number) and number.is_integer():
                arg = f"{key}={int(number)}"
        out.append(arg)
    return out


def _integer_key(schema: Any, dotted: str) -> bool:
    group, _, leaf = dotted.rpartition(".")
    if not group:
        return _int_typed(schema, leaf)
    if group == "task":
        return any(_int_typed(task_schema, leaf) for task_schema in _TASK_SCHEMAS.values())
    sub = schema
    for part in group.split("."):  # agent.extras.n_steps: down the nested dataclasses
        sub = typing.get_type_hints(sub).get(part) if dataclasses.is_dataclass(sub) else None
    return _int_typed(sub, leaf)


def register_configs() -> None:
    """Register every schema with Hydra's ConfigStore (idempotent)."""
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=Config)
    cs.store(name="export_schema", node=ExportCommandConfig)
    cs.store(group="task", name="position_schema", node=PositionTaskConfig)
    cs.store(group="task", name="attitude_schema", node=AttitudeTaskConfig)
    cs.store(group="task", name="endpoint_schema", node=EndpointTaskConfig)
    cs.store(group="task", name="intercept_schema", node=InterceptTaskConfig)
    cs.store(group="task", name="tail_entry_schema", node=TailEntryTaskConfig)
    cs.store(group="task", name="position3d_schema", node=Position3DTaskConfig)
    cs.store(group="task", name="endpoint3d_schema", node=Endpoint3DTaskConfig)
    cs.store(group="task", name="gym_schema", node=GymTaskConfig)
    cs.store(group="agent", name="ddpg_schema", node=AgentConfig)


def _require(ok: bool, key: str, allowed: str, value: Any) -> None:
    if not ok:
        raise ConfigError(f"{key} must be {allowed}, got {value!r}")


def _check_train(train: TrainConfig, agent: AgentConfig) -> None:
    _require(train.total_steps >= 1, "train.total_steps", ">= 1", train.total_steps)
    _require(train.num_envs >= 1, "train.num_envs", ">= 1", train.num_envs)
    _check_seeds_side_by_side(train, agent)
    _require(
        train.num_envs <= train.total_steps,
        "train.num_envs",
        f"<= train.total_steps ({train.total_steps}: one vector step is num_envs transitions)",
        train.num_envs,
    )
    _require(train.learning_starts >= 0, "train.learning_starts", ">= 0", train.learning_starts)
    if train.max_episodes is not None:
        _require(train.max_episodes >= 1, "train.max_episodes", ">= 1 or null", train.max_episodes)
    _check_stop_rules(train)
    if train.updates_per_step is not None:
        _require(
            train.updates_per_step >= 1,
            "train.updates_per_step",
            ">= 1 or null (null: one update per transition; 0 would never learn)",
            train.updates_per_step,
        )
    for key in ("log_every", "eval_every", "eval_episodes", "checkpoint_every", "success_window"):
        value = getattr(train, key)
        _require(value >= 1, f"train.{key}", ">= 1", value)
    if train.torch_threads is not None:
        _require(train.torch_threads >= 0, "train.torch_threads", ">= 0 (0 = auto) or null", train.torch_threads)
    _require(
        agent.batch_size <= agent.buffer_size,
        "agent.batch_size",
        f"<= agent.buffer_size ({agent.buffer_size})",
        agent.batch_size,
    )


def _check_stop_rules(train: TrainConfig) -> None:
    """The stop, best.pt and restart rules' keys (``ddpg_uav.training.stop_rules``)."""
    if train.stop_at_success is not None:
        _require(
            0.0 < train.stop_at_success <= 1.0, "train.stop_at_success", "in (0, 1] or null", train.stop_at_success
        )
    _require(train.stop_after_passes >= 1, "train.stop_after_passes", ">= 1", train.stop_after_passes)
    if train.restart_below is not None:
        _require(
            math.isfinite(train.restart_below) and 0.0 < train.restart_below <= 1.0,
            "train.restart_below",
            "in (0, 1] or null",
            train.restart_below,
        )
    _require(train.restart_after >= 1, "train.restart_after", ">= 1", train.restart_after)
    _require(train.max_restarts >= 0, "train.max_restarts", ">= 0", train.max_restarts)
    if train.stop_at_time_ratio is not None:
        _require(
            math.isfinite(train.stop_at_time_ratio) and train.stop_at_time_ratio >= 1.0,
            "train.stop_at_time_ratio",
            ">= 1 (a flight's time over its optimum) or null",
            train.stop_at_time_ratio,
        )
    if train.max_command_rate is not None:
        _require(
            math.isfinite(train.max_command_rate) and train.max_command_rate > 0,
            "train.max_command_rate",
            "> 0 or null",
            train.max_command_rate,
        )
    if train.tie_scores_from is not None:
        _require(
            math.isfinite(train.tie_scores_from) and 0.0 < train.tie_scores_from <= 1.0,
            "train.tie_scores_from",
            "in (0, 1] (a validation success rate) or null",
            train.tie_scores_from,
        )


def _check_seeds_side_by_side(train: TrainConfig, agent: AgentConfig) -> None:
    _require(train.num_seeds >= 1, "train.num_seeds", ">= 1", train.num_seeds)
    refused = unsupported_options(agent) if train.num_seeds > 1 else []
    if refused:
        raise ConfigError(
            f"train.num_seeds={train.num_seeds}: seeds side by side do not support {', '.join(refused)}; "
            "train those seeds one process each (train.num_seeds=1, one seed= per run)"
        )


def _check_eval(ev: EvalConfig) -> None:
    for key in ("episodes", "num_envs", "figure_episodes", "video_every", "jsbsim_envs"):
        value = getattr(ev, key)
        _require(value >= 1, f"eval.{key}", ">= 1", value)
    _require(ev.seed_offset >= 0, "eval.seed_offset", ">= 0", ev.seed_offset)
    _require(
        ev.validation_seed_offset >= 0 and ev.validation_seed_offset != ev.seed_offset,
        "eval.validation_seed_offset",
        f">= 0 and != eval.seed_offset ({ev.seed_offset})",
        ev.validation_seed_offset,
    )


def _check_task_against_agent_and_train(typed: Config) -> None:
    """The rules that tie a UAV task's own keys to the agent's and the loop's."""
    task = typed.task
    # the options that use the task's left-right mirror: mirrored transitions and the symmetric actor
    mirror_users = (
        ("train.mirror_transitions", typed.train.mirror_transitions),
        ("agent.extras.symmetric_actor", typed.agent.extras.symmetric_actor),
    )
    for key, wanted in mirror_users:
        _require(
            not wanted or mirror_signs(task) is not None,
            key,
            "false for task=gym (a generic env declares no mirror symmetry)",
            wanted,
        )
    if task_name(task) == TaskName.GYM:
        _require(
            typed.train.stop_at_success is None,
            "train.stop_at_success",
            "null for task=gym (a generic env has no success rate)",
            typed.train.stop_at_success,
        )
        _require(
            typed.train.max_command_rate is None,
            "train.max_command_rate",
            "null for task=gym (a generic env has no N_a command)",
            typed.train.max_command_rate,
        )
        _require(
            typed.train.tie_scores_from is None,
            "train.tie_scores_from",
            "null for task=gym (a generic env has no success rate)",
            typed.train.tie_scores_from,
        )
        return
    # Under the printed mapping (eq. 5) N_a -> -N_a flips a pitch-up into a pitch-down, not a left turn into a
    # right one: the mirrored transitions would be flights that never happen.
    for key, wanted in mirror_users:
        _require(
            not wanted or TurnModel(task.turn_model) is TurnModel.COORDINATED,
            key,
            "false with task.turn_model=paper (N_a -> -N_a is no left-right mirror of the printed mapping)",
            wanted,
        )
    # Potential-based shaping keeps the optimal policy only when its discount is the agent's (Ng et al. 1999);
    # the task configs set task.shaping_gamma to ${agent.gamma}, so this fires only on an explicit other value.
    if RewardForm(task.reward) is RewardForm.SHAPED and task.shaping_gamma != typed.agent.gamma:
        raise ConfigError(
            f"task.shaping_gamma must equal agent.gamma ({typed.agent.gamma}) under task.reward=shaped "
            f"(potential-based shaping keeps the optimal policy only with the agent's discount), "
            f"got {task.shaping_gamma!r}: leave it unset, it follows agent.gamma"
        )


def _check_device(device: str) -> None:
    ok = device in ("auto", "cpu", "mps") or device == "cuda" or device.startswith("cuda:")
    _require(ok, "device", "'auto', 'cpu', 'cuda', 'cuda:N' or 'mps'", device)
    if device.startswith("cuda"):
        try:
            resolve_device(device)
        except ValueError as err:
            raise ConfigError(str(err)) from None
    if device == "mps":
        _require(torch.backends.mps.is_available(), "device", "available ('mps' is not on this machine)", device)


def _typed_group(node: Any, prefix: str) -> Any:
    """One group as its dataclass; the dataclass's own checks (``__post_init__``) name the key with its group."""
    try:
        return OmegaConf.to_object(node) if isinstance(node, DictConfig) else node
    except ValueError as err:
        message = str(err).strip().splitlines()[0]
        raise ConfigError(message if message.startswith(prefix) else prefix + message) from None


def _validated_agent(agent: AgentConfig) -> AgentConfig:
    try:
        agent.validate()
    except ValueError as err:
        raise ConfigError(str(err)) from None
    return agent


def _schema_keys(schema: Any) -> list[str]:
    return [f.name for f in dataclasses.fields(schema)]


def _refuse_unknown(node: Any, known: list[str], prefix: str) -> None:
    # a near miss of an old key points at its new name: agent.n_step -> agent.extras.n_steps
    aliases = {old[len(prefix) :]: new for old, new in EXTRAS_ALIASES.items() if old.startswith(prefix)}
    for key in map(str, node.keys() if isinstance(node, DictConfig) else ()):
        if key not in known:
            near = difflib.get_close_matches(key, [*known, *aliases], n=1, cutoff=0.6)
            hint = f" (did you mean {aliases.get(near[0], prefix + near[0])}?)" if near else ""
            raise ConfigError(
                f"{prefix}{key} is not a config key{hint}: the schema has no such key, so it would be ignored"
            )


def check_known_keys(cfg: DictConfig, schema: Any = None, groups: Optional[dict[str, Any]] = None) -> None:
    """Refuse (one-line :class:`ConfigError`) a key that no schema declares: ``+agent.foo=1`` adds one past
    Hydra's own struct check (``+`` opens the node), and nothing would read it. ``schema``: the top level's
    dataclass (:class:`Config`), ``groups``: each group's (default: agent, train, eval and the task's own)."""
    top = _schema_keys(schema if schema is not None else Config)
    _refuse_unknown(cfg, [*top, "hydra"], "")
    if groups is None:
        groups = {"agent": AgentConfig, "agent.extras": ResearchExtras, "train": TrainConfig, "eval": EvalConfig}
        task_node = cfg.get("task")
        if isinstance(task_node, DictConfig):
            try:
                groups["task"] = _TASK_SCHEMAS[TaskName(str(task_node.get("name")))]
            except ValueError:
                pass  # an unknown task: its own check names it
    for group, group_schema in groups.items():
        _refuse_unknown(OmegaConf.select(cfg, group), _schema_keys(group_schema), f"{group}.")


def validate(cfg: DictConfig | Config) -> Config:
    """Run every range check; return the config as typed dataclass objects.

    Raises :class:`ConfigError` (one line, naming the key) on the first value out of range or key no schema
    declares, before any work; for the 3-D tasks also without the ``reference`` extra (casadi), which their time
    over the optimum needs.
    """
    if isinstance(cfg, DictConfig):
        check_known_keys(cfg)
        # the agent first: the UAV tasks' shaping_gamma interpolates agent.gamma, whose own error names it
        agent = _validated_agent(_typed_group(cfg.agent, "agent."))
        typed = Config(
            task=_typed_group(cfg.task, "task."),
            agent=agent,
            train=_typed_group(cfg.train, "train."),
            eval=_typed_group(cfg.eval, "eval."),
            seed=int(cfg.seed),
            device=str(cfg.device),
        )
    else:
        typed = cfg
        _validated_agent(typed.agent)
    try:
        params = task_params(typed.task)
    except ValueError as err:
        raise ConfigError(f"task.{err}") from None
    if isinstance(params, Position3DParams):  # validation and reports measure their flights against it
        require_casadi()
    check_env_id(typed.task)
    _check_task_against_agent_and_train(typed)
    _check_train(typed.train, typed.agent)
    _check_eval(typed.eval)
    _require(typed.seed >= 0, "seed", ">= 0 (numpy's generators take no negative seed)", typed.seed)
    _check_device(typed.device)
    return typed


def _plain_values(value: Any) -> Any:
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, dict):
        return {k: _plain_values(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain_values(v) for v in value]
    return value


def to_plain(cfg: Any) -> dict[str, Any]:
    """The config as plain data (enums as their values): what checkpoints and metrics.json store."""
    if dataclasses.is_dataclass(cfg):
        cfg = OmegaConf.structured(cfg)
    return _plain_values(OmegaConf.to_container(cfg, resolve=True))
