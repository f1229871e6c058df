"""Config composition (Hydra compose API) and the refusals of bad keys, types and values."""

from __future__ import annotations

import dataclasses
import itertools
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra.errors import ConfigCompositionException

from ddpg_uav.agent.ddpg import AgentConfig, NoiseKind, ResearchExtras
from ddpg_uav.config import CONFIG_DIR, Config, ConfigError, TaskName, task_config_from_plain, to_plain, validate
from ddpg_uav.envs.params import AttitudeParams, EndpointPotential, PositionParams

TASKS = [p.stem for p in (CONFIG_DIR / "task").glob("*.yaml")]
AGENTS = [p.stem for p in (CONFIG_DIR / "agent").glob("*.yaml")]
EXPERIMENTS = [None] + [p.stem for p in (CONFIG_DIR / "experiment").glob("*.yaml")]


def test_groups_exist() -> None:
    assert {"position", "attitude", "gym"} <= set(TASKS)
    assert "ddpg" in AGENTS
    assert "paper" in EXPERIMENTS


@pytest.mark.parametrize("task,agent,experiment", list(itertools.product(TASKS, AGENTS, EXPERIMENTS)))
def test_every_combination_composes_and_validates(compose_config, task, agent, experiment) -> None:
    overrides = [f"task={task}", f"agent={agent}"] + ([f"experiment={experiment}"] if experiment else [])
    if task in ("position3d", "endpoint3d"):
        pytest.importorskip("casadi")  # their time over the optimum: validate refuses them without the extra
    if experiment == "flyable" and task in ("attitude", "gym", "position3d", "endpoint3d"):
        # the position task's preset prices time, a key these tasks do not have: refused as it composes
        with pytest.raises(ConfigCompositionException, match="experiment/flyable"):
            compose_config(*overrides, package_defaults=False)
        return
    if task == "gym" and experiment == "best":
        # the tuned preset mirrors transitions, which a generic env cannot: refused in one line, and fine without
        with pytest.raises(ConfigError, match=r"^train.mirror_transitions must be false for task=gym"):
            validate(compose_config(*overrides, package_defaults=False))
        overrides.append("train.mirror_transitions=false")
    cfg = compose_config(*overrides, package_defaults=False)
    typed = validate(cfg)
    assert isinstance(typed, Config)
    assert isinstance(typed.agent, AgentConfig)
    assert typed.task.name == TaskName(task)


def test_task_schema_defaults_are_the_params_defaults(compose_config) -> None:
    position = validate(compose_config("task=position")).task
    attitude = validate(compose_config("task=attitude")).task
    assert position.speed == PositionParams().speed and position.d_min == PositionParams().d_min
    assert attitude.heading_tolerance == AttitudeParams().heading_tolerance


def test_each_uav_task_has_one_entry_in_the_registry_that_its_schema_and_gymnasium_follow() -> None:
    """ddpg_uav.envs.registry is the home of a task's facts: its name, env id, envs and params class; the task
    schema's defaults, Gymnasium's registration and the composed Task all read them from there."""
    import gymnasium

    from ddpg_uav.config import (
        AttitudeTaskConfig,
        Endpoint3DTaskConfig,
        EndpointTaskConfig,
        InterceptTaskConfig,
        Position3DTaskConfig,
        PositionTaskConfig,
        TailEntryTaskConfig,
    )
    from ddpg_uav.envs.registry import ENV_IDS, UAV_TASKS, VECTOR_ENVS
    from ddpg_uav.tasks import Task

    assert ENV_IDS == {
        "UAVPosition-v0": ("ddpg_uav.envs.position:PositionEnv", "ddpg_uav.envs.position:PositionVectorEnv"),
        "UAVAttitude-v0": ("ddpg_uav.envs.attitude:AttitudeEnv", "ddpg_uav.envs.attitude:AttitudeVectorEnv"),
        "UAVEndpoint-v0": ("ddpg_uav.envs.endpoint:EndpointEnv", "ddpg_uav.envs.endpoint:EndpointVectorEnv"),
        "UAVIntercept-v0": ("ddpg_uav.envs.intercept:InterceptEnv", "ddpg_uav.envs.intercept:InterceptVectorEnv"),
        "UAVTailEntry-v0": ("ddpg_uav.envs.intercept:TailEntryEnv", "ddpg_uav.envs.intercept:TailEntryVectorEnv"),
        "UAVPosition3D-v0": ("ddpg_uav.envs.position3d:Position3DEnv", "ddpg_uav.envs.position3d:Position3DVectorEnv"),
        "UAVEndpoint3D-v0": ("ddpg_uav.envs.endpoint3d:Endpoint3DEnv", "ddpg_uav.envs.endpoint3d:Endpoint3DVectorEnv"),
    }
    assert set(UAV_TASKS) == {name.value for name in TaskName} - {"gym"} == set(VECTOR_ENVS)
    schemas = (
        PositionTaskConfig,
        AttitudeTaskConfig,
        EndpointTaskConfig,
        InterceptTaskConfig,
        TailEntryTaskConfig,
        Position3DTaskConfig,
        Endpoint3DTaskConfig,
    )
    for schema in schemas:
        entry = UAV_TASKS[schema.name.value]
        assert schema.env_id == entry.env_id and issubclass(schema, entry.params_type)
        assert gymnasium.spec(entry.env_id).vector_entry_point == ENV_IDS[entry.env_id][1]
        assert type(Task.from_config(schema()).params) is entry.params_type


def test_paper_preset_is_section_4(compose_config) -> None:
    typed = validate(compose_config("experiment=paper"))
    assert typed.train.max_episodes == 1000
    assert typed.task.max_steps == 500
    assert typed.task.dt == pytest.approx(0.1)
    assert typed.train.num_envs == 1 and typed.train.learning_starts == 0


def test_user_facing_keys_exist(compose_config) -> None:
    cfg = compose_config(
        "agent.hidden_sizes=[256,256]",
        "agent.batch_size=128",
        "agent.buffer_size=5000",
        "agent.gamma=0.98",
        "agent.tau=0.01",
        "agent.actor_lr=3e-4",
        "agent.critic_lr=3e-4",
        "train.total_steps=123",
        "train.num_envs=4",
        "train.learning_starts=10",
        "seed=7",
    )
    typed = validate(cfg)
    assert typed.agent.hidden_sizes == [256, 256]
    assert (typed.agent.batch_size, typed.agent.buffer_size, typed.train.num_envs, typed.seed) == (128, 5000, 4, 7)


@pytest.mark.parametrize("override", ["agent.bogus=1", "train.bogus=1", "task.bogus=1", "bogus=1"])
def test_unknown_key_fails_at_composition(compose_config, override) -> None:
    with pytest.raises(ConfigCompositionException):
        compose_config(override)


@pytest.mark.parametrize(
    "overrides,message",
    [
        (["+agent.foo=1"], "agent.foo is not a config key"),
        (["+agent.actor_Lr=0.5"], "agent.actor_Lr is not a config key (did you mean agent.actor_lr?)"),
        (["+task.heading_tolerance=0.1"], "task.heading_tolerance is not a config key"),
        (["task=attitude", "+task.d_min=1"], "task.d_min is not a config key"),
        (["+train.x.y=1"], "train.x is not a config key"),
        (["+eval.episode=3"], "eval.episode is not a config key (did you mean eval.episodes?)"),
        (["+sed=1"], "sed is not a config key (did you mean seed?)"),
    ],
)
def test_a_key_added_with_plus_that_no_schema_declares_is_refused(compose_config, overrides, message) -> None:
    with pytest.raises(ConfigError) as info:
        validate(compose_config(*overrides))
    assert str(info.value).startswith(message) and "\n" not in str(info.value)


@pytest.mark.parametrize("command", ["train", "evaluate", "export"])
def test_the_commands_refuse_an_added_unknown_key_in_one_line(tmp_path, command: str) -> None:
    key = {"train": "agent.foo", "evaluate": "eval.foo", "export": "export.foo"}[command]
    proc = subprocess.run(
        [sys.executable, "-m", f"ddpg_uav.cli.{command}", f"+{key}=1", f"eval.outputs_root={tmp_path}"]
        if command != "export"
        else [sys.executable, "-m", "ddpg_uav.cli.export", f"+{key}=1", f"export.outputs_root={tmp_path}"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and f"{key} is not a config key" in lines[0], proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_gym_env_kwargs_stay_free_form(compose_config) -> None:
    typed = validate(compose_config("task=gym", "+task.env_kwargs.g=9.81"))
    assert typed.task.env_kwargs == {"g": 9.81}


@pytest.mark.parametrize("override", ["seed=abc", "agent.batch_size=big", "task.speed=fast", "train.num_envs=1.5"])
def test_wrong_type_fails_at_composition(compose_config, override) -> None:
    with pytest.raises(ConfigCompositionException):
        compose_config(override)


@pytest.mark.parametrize(
    "overrides,key",
    [
        (["task.dt=0"], "task.dt"),
        (["task.dt=-0.1"], "task.dt"),
        (["task.speed=0"], "task.speed"),
        (["task.na_max=0"], "task.na_max"),
        (["task=attitude", "task.na_max=-1"], "task.na_max"),
        (["agent.tau=0"], "agent.tau"),
        (["agent.tau=1.5"], "agent.tau"),
        (["agent.gamma=1.01"], "agent.gamma"),
        (["agent.gamma=-0.1"], "agent.gamma"),
        (["agent.batch_size=0"], "agent.batch_size"),
        (["agent.batch_size=512", "agent.buffer_size=100"], "agent.batch_size"),
        (["agent.gradients=manual", "agent.batch_norm=true"], "agent.gradients"),
        (["task=gym", "train.mirror_transitions=true"], "train.mirror_transitions"),
        (["task=gym", "agent.extras.symmetric_actor=true"], "agent.extras.symmetric_actor"),
        (["task.turn_model=paper", "agent.extras.symmetric_actor=true"], "agent.extras.symmetric_actor"),
        (["agent.extras.symmetric_actor=true", "agent.gradients=manual"], "agent.gradients"),
        (["agent.extras.n_steps=0"], "agent.extras.n_steps"),
        (["agent.extras.preactivation_bound=1"], "agent.extras.preactivation_bound"),
        (["agent.gradients=manual", "agent.activation=elu"], "agent.gradients"),
        (["train.num_envs=0"], "train.num_envs"),
        (["train.total_steps=0"], "train.total_steps"),
        (["device=tpu"], "device"),
        (["task.max_steps=1000000000"], "task.max_steps"),
        (["task=endpoint", "task.max_steps=100001"], "task.max_steps"),
        (["task.wind_speed=200"], "task.wind_speed"),
        (["task=attitude", "task.speed=100", "task.wind_speed=150"], "task.wind_speed"),
        (["task.wind_speed=10", "task.wind_speed_max=250"], "task.wind_speed_max"),
        (["train.updates_per_step=0"], "train.updates_per_step"),
        (["train.num_envs=1000", "train.total_steps=100"], "train.num_envs"),
        (["seed=-1"], "seed"),
        (["eval.episodes=0"], "eval.episodes"),
        (["eval.validation_seed_offset=1000000"], "eval.validation_seed_offset"),
        (["task.shaping_gamma=0.9"], "task.shaping_gamma"),
        (["task=attitude", "agent.gamma=0.95", "task.shaping_gamma=0.99"], "task.shaping_gamma"),
        (["task.turn_model=paper", "train.mirror_transitions=true"], "train.mirror_transitions"),
        (["train.stop_at_success=0"], "train.stop_at_success"),
        (["train.stop_at_success=1.5"], "train.stop_at_success"),
        (["task=gym", "train.stop_at_success=0.9"], "train.stop_at_success"),
        (["task.action_rate_cost=0.001"], "task.action_rate_cost"),
        (["task=endpoint", "task.action_rate_cost=0.001"], "task.action_rate_cost"),
        (["task.signed_action_obs=true", "task.action_rate_cost=-1"], "task.action_rate_cost"),
        (["task.overload_cost=-0.001"], "task.overload_cost"),
        (["task=endpoint", "task.overload_cost=-1"], "task.overload_cost"),
        (["task=endpoint", "task.time_cost=-0.001"], "task.time_cost"),
        (["task.last_command_obs=false"], "task.w_overload"),
        (["task.last_command_obs=false", "task.w_overload=0", "task.signed_action_obs=true"], "task.signed_action_obs"),
    ],
)
def test_out_of_range_value_names_the_key(compose_config, overrides, key) -> None:
    with pytest.raises(ConfigError) as info:
        validate(compose_config(*overrides))
    message = str(info.value)
    assert message.startswith(key + " "), message
    assert "\n" not in message


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA")
@pytest.mark.parametrize("device", ["cuda", "cuda:0", "cuda:3"])
def test_a_cuda_device_on_a_machine_without_cuda_is_refused_before_any_work(compose_config, device: str) -> None:
    with pytest.raises(ConfigError, match=r"^device must be available, got 'cuda.*CUDA is not available$"):
        validate(compose_config(f"device={device}"))


def test_the_largest_values_in_range_are_accepted(compose_config) -> None:
    typed = validate(
        compose_config("task.max_steps=100000", "task.wind_speed=199", "train.num_envs=100", "train.total_steps=100")
    )
    assert typed.task.max_steps == 100_000 and typed.train.num_envs == typed.train.total_steps
    assert validate(compose_config("train.updates_per_step=1", "seed=0")).train.updates_per_step == 1


@pytest.mark.parametrize("task,index", [("position", 2), ("endpoint", 3)])
def test_a_signed_last_command_is_mirrored_with_the_action(compose_config, task: str, index: int) -> None:
    from ddpg_uav.tasks import Task

    plain = Task.from_config(validate(compose_config(f"task={task}")).task)
    signed_cfg = validate(compose_config(f"task={task}", "task.signed_action_obs=true", "task.action_rate_cost=0.001"))
    signed = Task.from_config(signed_cfg.task)
    assert signed.params is not None and signed.params.action_rate_cost == 0.001  # type: ignore[union-attr]
    assert plain.mirror is not None and signed.mirror is not None
    flipped = plain.mirror[0].copy()
    flipped[index] = -1.0
    assert plain.mirror[0][index] == 1.0
    np.testing.assert_array_equal(signed.mirror[0], flipped)
    np.testing.assert_array_equal(signed.mirror[1], plain.mirror[1])


def test_cli_refuses_bad_value_with_one_line_and_no_work(tmp_path) -> None:
    run_dir = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "ddpg_uav.cli.train", "agent.tau=2", f"hydra.run.dir={run_dir}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "agent.tau" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (run_dir / "checkpoints").exists()


@pytest.mark.parametrize("where", ["outputs_root", "run_dir"])
def test_a_config_error_leaves_no_run_dir_behind(tmp_path, where: str) -> None:
    place = f"eval.outputs_root={tmp_path}" if where == "outputs_root" else f"hydra.run.dir={tmp_path / 'run'}"
    proc = subprocess.run(
        [sys.executable, "-m", "ddpg_uav.cli.train", "agent.tau=2", place], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2 and "agent.tau" in proc.stderr, proc.stderr
    assert list(tmp_path.iterdir()) == [], list(tmp_path.rglob("*"))  # no .hydra/, no empty train.log


def test_cli_refuses_unknown_task(tmp_path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "ddpg_uav.cli.train", "task=nosuchtask", f"hydra.run.dir={tmp_path}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode != 0
    assert "nosuchtask" in proc.stderr


@pytest.mark.parametrize(("task", "default_gamma"), [("position", 0.999), ("attitude", 0.99)])
def test_shaping_discount_follows_the_agents(compose_config, task, default_gamma) -> None:
    """Potential-based shaping keeps the optimal policy only when its gamma is the agent's (Ng et al. 1999)."""
    default = validate(compose_config(f"task={task}", package_defaults=False))
    assert default.task.shaping_gamma == default.agent.gamma == default_gamma
    typed = validate(compose_config(f"task={task}", "agent.gamma=0.9", package_defaults=False))
    assert typed.task.shaping_gamma == 0.9
    from ddpg_uav.tasks import make_vector_env

    assert make_vector_env(typed.task, 1).params.shaping_gamma == 0.9  # the env the loop trains on
    # the printed reward has no shaping: its (unused) discount is free
    printed = validate(compose_config(f"task={task}", "task.reward=paper", "task.shaping_gamma=0.5"))
    assert printed.task.shaping_gamma == 0.5


@pytest.mark.parametrize("task", ["position", "attitude", "endpoint", "gym", "position3d", "endpoint3d"])
@pytest.mark.parametrize("experiment", ["paper", "best"])
def test_presets_ignore_the_per_task_defaults(compose_config, task, experiment) -> None:
    """An experiment preset sets every key it depends on: the same config with or without conf/tuned/."""
    if task.endswith("3d"):
        pytest.importorskip("casadi")  # validate refuses the 3-D tasks without the reference extra
    extra = ["train.mirror_transitions=false"] if (task, experiment) == ("gym", "best") else []
    with_tuned = to_plain(
        validate(compose_config(f"task={task}", f"experiment={experiment}", *extra, package_defaults=False))
    )
    without = to_plain(validate(compose_config(f"task={task}", f"experiment={experiment}", "tuned=none", *extra)))
    assert with_tuned == without


def test_paper_preset_is_table_1_with_lillicraps_settings(compose_config) -> None:
    typed = validate(compose_config("task=position", "experiment=paper"))
    assert (typed.agent.hidden_sizes, typed.agent.actor_lr, typed.agent.critic_lr) == ([256, 256], 1e-4, 1e-3)
    assert typed.agent.noise == NoiseKind.OU and typed.agent.noise_sigma == 0.2
    assert (typed.train.num_envs, typed.train.learning_starts, typed.train.updates_per_step) == (1, 0, None)
    assert not typed.train.mirror_transitions and typed.train.stop_at_success is None


# What the docs tell a reader to put before a position row's ARGS measured under the default before 2026-12-20
# (after the prefix of the default before 2026-12-25, below).
POSITION_DEFAULT_BEFORE_2026_12_20 = ("task.step_turn_obs=false", "task.w_overload=0.5", "agent.smooth_temporal=0")
# ... and before a row measured under the default of 2026-12-20 to 2026-12-24 (three-step returns, the calm and
# short stop and the restart rule came on 2026-12-25: conf/tuned/position.yaml)
POSITION_DEFAULT_BEFORE_2026_12_25 = (
    "agent.n_steps=1",
    "train.stop_at_time_ratio=null",
    "train.max_command_rate=null",
    "train.prefer_shorter_flights=false",
    "train.restart_below=null",
)


def test_the_documented_prefix_gives_back_the_position_default_before(compose_config) -> None:
    """docs/history.md gives the prefixes that put the older position rows' ARGS back on the default of that time
    (experiment=best, gamma 0.999, stop at the first 100% validation); the prefixes compose it."""
    before = validate(
        compose_config("task=position", "experiment=best", "agent.gamma=0.999", "train.stop_at_success=1.0")
    )
    prefixed = validate(
        compose_config(
            "task=position",
            *POSITION_DEFAULT_BEFORE_2026_12_25,
            *POSITION_DEFAULT_BEFORE_2026_12_20,
            package_defaults=False,
        )
    )
    assert to_plain(prefixed) == to_plain(before)
    for page in ("history.md",):
        text = " ".join((Path(__file__).resolve().parents[1] / "docs" / page).read_text().split())
        assert " ".join(POSITION_DEFAULT_BEFORE_2026_12_20) in text
        assert " ".join(POSITION_DEFAULT_BEFORE_2026_12_25) in text


def test_the_position_default_is_the_caps_row_it_was_chosen_from(compose_config) -> None:
    """docs/actor-levers.md's "CAPS's temporal term" row (bench/amd-epyc-avx2/caps_temporal.json: its
    overrides on the default before, a 60k budget no run of it reached) composes the default of 2026-12-20 to
    2026-12-24, so that default's runs are that row's, transition for transition."""
    row = ("task.step_turn_obs=true", "task.w_overload=0", "agent.smooth_temporal=0.05", "agent.smooth_spatial=0")
    before = (*POSITION_DEFAULT_BEFORE_2026_12_25, *POSITION_DEFAULT_BEFORE_2026_12_20)
    chosen = validate(compose_config("task=position", *before, *row, package_defaults=False))
    default_then = validate(
        compose_config("task=position", *POSITION_DEFAULT_BEFORE_2026_12_25, package_defaults=False)
    )
    assert to_plain(chosen) == to_plain(default_then)


# The overrides docs/flyable.md gives for the flyable rows trained to 150k transitions, on `make train TASK=position`.
FLYABLE_OVERRIDES = (
    "agent.extras.symmetric_actor=true agent.extras.smooth_temporal=0.3 agent.extras.preactivation_l2=0.001 "
    "agent.extras.preactivation_bound=3 "
    "task.time_cost=0.001 train.prefer_shorter_flights=true train.stop_at_success=null train.total_steps=150000 "
    "train.max_command_rate=0.195"
)


# ... and the stop docs/flyable.md adds to them for experiment=flyable
FLYABLE_STOP = "train.stop_at_success=1.0 train.stop_at_time_ratio=1.008"


def test_the_flyable_preset_is_the_documented_rows_on_the_position_default(compose_config) -> None:
    """experiment=flyable composes what docs/flyable.md's rows ran, with the stop it adds to them
    (ddpg_uav/policies/position.pt is seed 0's best.pt), on top of the position task's own defaults, which it
    keeps."""
    preset = validate(compose_config("task=position", "experiment=flyable", package_defaults=False))
    rows = (*POSITION_DEFAULT_BEFORE_2026_12_25, *FLYABLE_OVERRIDES.split(), *FLYABLE_STOP.split())
    assert to_plain(preset) == to_plain(validate(compose_config("task=position", *rows, package_defaults=False)))
    default = validate(compose_config("task=position", package_defaults=False))
    assert (preset.agent.gamma, preset.task.step_turn_obs, preset.task.w_overload) == (
        default.agent.gamma,
        default.task.step_turn_obs,
        default.task.w_overload,
    )
    assert (preset.train.total_steps, preset.train.stop_at_time_ratio, preset.train.max_command_rate) == (
        150_000,
        1.008,
        0.195,
    )
    docs = " ".join((Path(__file__).resolve().parents[1] / "docs" / "flyable.md").read_text().split())
    assert FLYABLE_OVERRIDES in docs and FLYABLE_STOP in docs


def test_make_train_defaults_are_the_tuned_settings_per_task(compose_config) -> None:
    def user(*overrides: str):
        return validate(compose_config(*overrides, package_defaults=False))

    best = user("task=position", "experiment=best")
    assert best.agent.gamma == 0.99
    # the position task's changes to the preset: a longer discount (the shaping discount follows), CAPS's
    # temporal term, the resolution entry and no overload term in the potential
    position = user("task=position")
    assert dataclasses.replace(position.agent, gamma=best.agent.gamma, extras=ResearchExtras()) == best.agent
    assert position.agent.extras == ResearchExtras(smooth_temporal=0.05, n_steps=3)
    assert (position.train.stop_at_time_ratio, position.train.max_command_rate) == (1.03, 1.0)
    assert position.train.prefer_shorter_flights
    assert (position.train.restart_below, position.train.restart_after, position.train.max_restarts) == (1.0, 30_000, 3)
    assert (position.agent.gamma, position.task.shaping_gamma) == (0.999, 0.999)
    assert (
        dataclasses.replace(position.task, shaping_gamma=best.task.shaping_gamma, step_turn_obs=False, w_overload=0.5)
        == best.task
    )
    assert (position.task.step_turn_obs, position.task.w_overload) == (True, 0.0)
    assert position.train.stop_at_success == 1.0
    assert position.train.total_steps == best.train.total_steps == 200_000
    # the endpoint task's: that discount's like, wider nets, a lower actor learning rate, three-step returns, the
    # resolution entry, a price on time and a fixed budget whose shortest 100% validation pass is best.pt
    endpoint = user("task=endpoint")
    preset = best.agent
    assert (
        dataclasses.replace(
            endpoint.agent,
            gamma=preset.gamma,
            hidden_sizes=preset.hidden_sizes,
            actor_lr=preset.actor_lr,
            extras=preset.extras,
        )
        == preset
    )
    assert (endpoint.agent.gamma, endpoint.task.shaping_gamma) == (0.998, 0.998)
    assert (endpoint.agent.hidden_sizes, endpoint.agent.actor_lr) == ([128, 128], 3e-4)
    assert endpoint.agent.extras == ResearchExtras(n_steps=3)
    assert (endpoint.train.stop_at_success, endpoint.train.total_steps) == (None, 300_000)
    assert endpoint.train.prefer_shorter_flights and endpoint.task.time_cost == 0.002
    assert endpoint.task.step_turn_obs and not user("task=endpoint", "experiment=best").task.step_turn_obs
    attitude = user("task=attitude")
    assert attitude.agent == best.agent and attitude.train.total_steps == 30_000
    assert attitude.train.mirror_transitions and attitude.train.stop_at_success == 1.0
    assert attitude.train.stop_at_time_ratio == 1.02 and attitude.train.prefer_shorter_flights
    gym_task = user("task=gym")  # nothing a generic env refuses
    assert gym_task.agent == AgentConfig() and not gym_task.train.mirror_transitions


def test_a_checkpoint_without_a_later_key_keeps_what_it_trained_with(compose_config) -> None:
    plain = to_plain(validate(compose_config("task=endpoint")))["task"]
    assert task_config_from_plain(plain).potential is EndpointPotential.APPROACH_PATH  # today's default
    older = {k: v for k, v in plain.items() if k != "potential"}  # written before the key existed
    assert task_config_from_plain(older).potential is EndpointPotential.HEADING_FADE
    assert task_config_from_plain({**older, "potential": "approach_path"}).potential is EndpointPotential.APPROACH_PATH
    position = to_plain(validate(compose_config("task=position")))["task"]
    assert not hasattr(task_config_from_plain(position), "potential")


@pytest.mark.parametrize("task", ["position", "attitude", "gym", "position3d"])
def test_run_dirs_are_named_after_the_task(task) -> None:
    """${task.name} in conf/config.yaml renders the task's value, not its enum member name."""
    from hydra import compose, initialize_config_dir
    from hydra.core.hydra_config import HydraConfig

    from ddpg_uav.config import register_configs

    register_configs()
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"task={task}"], return_hydra_config=True)
        HydraConfig.instance().set_config(cfg)
        assert str(cfg.hydra.run.dir).split("/")[:2] == ["outputs", task]
        assert str(cfg.hydra.sweep.dir).split("/")[:3] == ["outputs", "multirun", task]
    assert f"{TaskName.POSITION}" == str(TaskName.POSITION) == "position"


@pytest.mark.parametrize("task,width", [("position", 4), ("attitude", 2), ("endpoint", 6)])
def test_step_turn_obs_from_the_command_line_widens_the_observation_and_its_mirror(
    compose_config, task: str, width: int
) -> None:
    from ddpg_uav.tasks import Task

    built = Task.from_config(validate(compose_config(f"task={task}", "task.step_turn_obs=true")).task)
    env = built.make_vector_env(2)
    assert env.single_observation_space.shape == (width,)
    assert built.mirror is not None and built.mirror[0].shape == (width,)
    assert built.mirror[0][-1] == -1.0  # an angle in turn steps changes sign in the mirror image
    with pytest.raises(ConfigCompositionException, match="task.step_turn_obs=maybe"):  # the schema's bool
        compose_config(f"task={task}", "task.step_turn_obs=maybe")


def test_a_whole_number_written_as_a_float_is_accepted_for_an_integer_key(compose_config, tmp_path) -> None:
    from ddpg_uav.config import integral_overrides
    from ddpg_uav.training.resume import prepare_argv

    given = ["agent.buffer_size=1e6", "train.total_steps=2.5e5", "task.max_steps=5e2", "+agent.batch_size=1.28e2"]
    assert integral_overrides(given) == [
        "agent.buffer_size=1000000",
        "train.total_steps=250000",
        "task.max_steps=500",
        "+agent.batch_size=128",
    ]
    kept = ["agent.tau=1e-3", "agent.buffer_size=1.5", "agent.hidden_sizes=[1e2]", "task=attitude", "seed=x"]
    assert integral_overrides(kept) == kept
    typed = validate(compose_config(*integral_overrides(["agent.buffer_size=1e6", "train.max_episodes=1e3"])))
    assert typed.agent.buffer_size == 1_000_000 and isinstance(typed.agent.buffer_size, int)
    assert typed.train.max_episodes == 1000
    with pytest.raises(ConfigCompositionException):
        compose_config(*integral_overrides(["agent.buffer_size=1.5e0"]))  # not a whole number: refused as before
    argv = prepare_argv(["train", "tuned=none", "agent.buffer_size=1e6", f"hydra.run.dir={tmp_path / 'run'}"])
    assert argv[2] == "agent.buffer_size=1000000"


# One value of each research extra other than its default, as the command line writes it.
EXTRAS_VALUES = {
    "smooth_temporal": "0.1",
    "smooth_spatial": "0.2",
    "smooth_sigma": "0.1",
    "target_noise": "0.2",
    "target_noise_clip": "0.3",
    "action_l2": "0.1",
    "preactivation_l2": "0.01",
    "preactivation_bound": "1",  # with agent.extras.preactivation_l2 > 0, which it bounds
    "symmetric_actor": "true",
    "n_steps": "3",
}


def _composed(*overrides: str):
    """What a command composes from its command line: Hydra's compose after the commands' own rewrite."""
    from hydra import compose, initialize_config_dir

    from ddpg_uav.config import register_configs, renamed_overrides

    register_configs()
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=renamed_overrides(["tuned=none", *overrides]))


@pytest.mark.parametrize("key", list(EXTRAS_VALUES))
def test_each_old_flat_key_composes_the_same_config_as_its_new_key(key: str) -> None:
    """agent.<key>=v and ++agent.<key>=v, the flat keys of the runs before agent.extras, each compose what
    agent.extras.<key>=v does; the value reaches the typed config. (+agent.<key>=v is refused as before: the key
    exists, Hydra's + only adds one.)"""
    from ddpg_uav.config import EXTRAS_ALIASES

    assert (
        set(EXTRAS_ALIASES) == {f"agent.{k}" for k in EXTRAS_VALUES} == {f"agent.{k}" for k in vars(ResearchExtras())}
    )
    value, pull = EXTRAS_VALUES[key], ["agent.extras.preactivation_l2=0.01"] if key == "preactivation_bound" else []
    new = to_plain(validate(_composed(*pull, f"agent.extras.{key}={value}")))
    assert new["agent"]["extras"][key] != to_plain(ResearchExtras())[key]
    for prefix in ("", "++"):
        assert to_plain(validate(_composed(*pull, f"{prefix}agent.{key}={value}"))) == new, prefix
    with pytest.raises(ConfigCompositionException, match=f"An item is already at 'agent.extras.{key}'"):
        _composed(f"+agent.{key}={value}")


def test_the_alias_rewrite_keeps_hydras_forms_and_touches_nothing_else() -> None:
    from ddpg_uav.config import integral_overrides, renamed_overrides

    given = ["-m", "agent.n_steps=1,3", "~agent.target_noise", "++agent.action_l2=0.1", "agent.gamma=0.9", "seed=1"]
    assert renamed_overrides(given) == [
        "-m",
        "agent.extras.n_steps=1,3",  # a multirun's list, as given
        "~agent.extras.target_noise",
        "++agent.extras.action_l2=0.1",
        "agent.gamma=0.9",
        "seed=1",
    ]
    kept = ["agent.extras.n_steps=3", "task.n_steps=3", "agent.n_stepsx=1", "--cfg", "job", "agent.noise=ou"]
    assert renamed_overrides(kept) == kept
    assert integral_overrides(["agent.extras.n_steps=3e0", "agent.extras.action_l2=1e0"]) == [
        "agent.extras.n_steps=3",  # an integer key inside the group
        "agent.extras.action_l2=1e0",
    ]


def test_a_key_no_schema_declares_is_refused_in_one_line_and_points_at_the_new_name(compose_config) -> None:
    cases = {
        "+agent.foo=1": "agent.foo is not a config key: the schema has no such key, so it would be ignored",
        "+agent.extras.foo=1": "agent.extras.foo is not a config key: the schema",
        "+agent.n_step=3": "agent.n_step is not a config key (did you mean agent.extras.n_steps?)",
        "+agent.extras.n_step=3": "agent.extras.n_step is not a config key (did you mean agent.extras.n_steps?)",
    }
    for override, message in cases.items():
        with pytest.raises(ConfigError) as err:
            validate(compose_config(override))
        assert str(err.value).startswith(message) and "\n" not in str(err.value), override
    with pytest.raises(ConfigError, match=r"^agent.extras.n_steps must be an int >= 1, got 0$"):
        validate(compose_config("agent.n_steps=0"))  # the old key's value is checked under its new name


def _flat_layout(plain: dict) -> dict:
    """A plain config as every run before agent.extras saved it: the extras flat in ``agent``."""
    agent = dict(plain["agent"])
    return {**plain, "agent": {**{k: v for k, v in agent.items() if k != "extras"}, **agent["extras"]}}


def test_a_saved_config_with_the_extras_flat_loads_to_the_grouped_config(compose_config) -> None:
    from ddpg_uav.config import agent_config_from_plain, config_from_plain, grouped_config
    from ddpg_uav.errors import CheckpointError

    typed = validate(compose_config("task=position", "agent.extras.n_steps=3", "agent.extras.symmetric_actor=true"))
    old = _flat_layout(to_plain(typed))
    assert "extras" not in old["agent"] and old["agent"]["n_steps"] == 3
    assert config_from_plain(old) == typed == config_from_plain(to_plain(typed))
    assert agent_config_from_plain(old["agent"]) == typed.agent
    assert grouped_config(old) == to_plain(typed)
    both = {**old, "agent": {**old["agent"], "extras": {"n_steps": 5}}}  # one key given twice, two values
    with pytest.raises(CheckpointError, match=r"agent.n_steps \(3\) and agent.extras.n_steps \(5\) are the same key"):
        config_from_plain(both)
