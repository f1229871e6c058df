"""The 3-D tasks as tasks of the config (issue 47 item 2): task=position3d and task=endpoint3d compose, train and
report; their two-wide action's bookkeeping (the command activity of each command, the stop rule's rate, export,
replay) and their optimum, the CasADi reference of each start (ddpg_uav/reference/climb_times.py)."""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ddpg_uav.envs.endpoint3d import Endpoint3DVectorEnv
from ddpg_uav.envs.params import Endpoint3DParams, Position3DParams
from ddpg_uav.envs.position3d import Position3DVectorEnv
from ddpg_uav.errors import ConfigError
from ddpg_uav.evaluation.trajectory import Trajectory
from ddpg_uav.reference import climb_times

TASKS = ["position3d", "endpoint3d"]


def _casadi() -> None:
    pytest.importorskip("casadi")


@pytest.mark.parametrize("task", TASKS)
def test_the_task_config_composes_with_its_tuned_defaults_and_names_its_env(compose_config: Any, task: str) -> None:
    _casadi()
    from ddpg_uav.config import TaskName, validate
    from ddpg_uav.tasks import Task

    typed = validate(compose_config(f"task={task}", package_defaults=False))  # conf/tuned/<task>.yaml applies
    gamma = 0.999 if task == "position3d" else 0.998
    assert typed.task.name == TaskName(task) and typed.task.shaping_gamma == typed.agent.gamma == gamma
    assert typed.train.mirror_transitions and typed.train.total_steps == 300_000
    composed = Task.from_config(typed.task)
    assert type(composed.params) is (Position3DParams if task == "position3d" else Endpoint3DParams)
    assert composed.mirror is not None and composed.mirror[1].tolist() == [-1.0, 1.0]  # a_h mirrors, a_v does not
    env = composed.make_vector_env(2)
    assert isinstance(env, Endpoint3DVectorEnv if task == "endpoint3d" else Position3DVectorEnv)
    assert env.single_action_space.shape == (2,)


def test_without_casadi_the_3d_tasks_are_refused_in_one_line_naming_the_extra(
    compose_config: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    from ddpg_uav.config import validate

    monkeypatch.setitem(sys.modules, "casadi", None)  # import casadi raises ImportError
    with pytest.raises(ConfigError, match=r"`reference` extra.*pip install -e '\.\[reference\]'") as err:
        validate(compose_config("task=position3d"))
    assert "\n" not in str(err.value)
    validate(compose_config("task=position"))  # the planar tasks need no reference
    with pytest.raises(ConfigError, match="reference"):  # nor is there a silent fallback in the library
        climb_times.reference_times("position3d", Position3DParams(), np.zeros((1, 6)), np.zeros((1, 3)))


def test_min_time_solves_each_start_once_and_keeps_it_in_the_run_dirs_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from ddpg_uav.config import Position3DTaskConfig
    from ddpg_uav.tasks import Task

    solved: list[float] = []

    def fake_reference(problem: Any, start: Any, target: Any) -> float:
        solved.append(float(start[3]))
        return math.inf if len(solved) == 3 else 10.0 + len(solved)  # the third start: no guess converged

    monkeypatch.setattr(climb_times, "reference_time", fake_reference)
    monkeypatch.setattr(climb_times, "require_casadi", lambda: None)
    monkeypatch.setattr("ddpg_uav.reference.optimal_control.reference_time", fake_reference)
    _, info = Position3DVectorEnv(3).reset(seed=5)
    file = tmp_path / climb_times.REFERENCE_FILE
    task = Task.from_config(Position3DTaskConfig(), reference_file=file)
    first = task.min_time(info["state"], info["target"])
    assert first is not None and first[:2].tolist() == [11.0, 12.0] and math.isnan(first[2])
    again = Task.from_config(Position3DTaskConfig(), reference_file=file)  # a later process reads the file
    second = again.min_time(info["state"], info["target"])
    assert second is not None and len(solved) == 3 and np.array_equal(first, second, equal_nan=True)
    assert len(json.loads(file.read_text())["times"]) == 3
    assert Task.from_config(Position3DTaskConfig()).reference_cache is None  # no file: each call solves again


def test_the_reference_time_is_the_optimal_control_solution() -> None:
    _casadi()
    from ddpg_uav.config import Endpoint3DTaskConfig
    from ddpg_uav.reference.optimal_control import ClimbProblem, reference_time
    from ddpg_uav.tasks import Task

    task = Task.from_config(Endpoint3DTaskConfig())
    _, info = Endpoint3DVectorEnv(1).reset(seed=0)
    best = task.min_time(info["state"], info["target"])
    problem = ClimbProblem.of_params(Endpoint3DParams())
    assert best is not None and best[0] == reference_time(problem, info["state"][0], info["target"][0]) > 0


def test_starts_solved_on_two_processes_get_the_times_of_one(monkeypatch: pytest.MonkeyPatch) -> None:
    _casadi()
    _, info = Position3DVectorEnv(3).reset(seed=11)
    lines: list[str] = []
    one = climb_times.reference_times("position3d", Position3DParams(), info["state"], info["target"], say=print)
    monkeypatch.setattr(climb_times, "PARALLEL_FROM", 2)
    assert climb_times.reference_workers(3, workers=2) == 2 and climb_times.reference_workers(1, workers=2) == 1
    two = climb_times.reference_times(
        "position3d", Position3DParams(), info["state"], info["target"], say=lines.append, workers=2
    )
    np.testing.assert_array_equal(one, two)  # each start's solve is the same computation in either process
    assert "on 2 processes" in lines[0] and lines[-1].startswith("position3d: reference 3/3 starts solved")


def test_each_of_the_two_commands_is_counted_as_the_planar_tasks_command_is() -> None:
    """a = (+-0.5, +-0.25) alternating every decision, 20 decisions an episode (no start is reached in 400 m): 19
    pairs, each moving N_a = a_h na_max by 4 g and N_v = a_v nv_max by 1 g, each pair a sign flip."""
    from ddpg_uav.config import Position3DTaskConfig
    from ddpg_uav.evaluation.episodes import episode_command_activity, run_episodes, summarize
    from ddpg_uav.training.stop_rules import command_rate_of

    calls = []

    def policy(obs: np.ndarray) -> np.ndarray:
        sign = 1.0 if len(calls) % 2 == 0 else -1.0
        calls.append(sign)
        return np.tile(np.array([0.5 * sign, 0.25 * sign], np.float32), (len(obs), 1))

    results = run_episodes(policy, Position3DTaskConfig(max_steps=20), episodes=3, seed=0, num_envs=3, record=0)
    assert results.steps.tolist() == [20, 20, 20]
    activity = episode_command_activity(results)
    assert activity is not None
    np.testing.assert_allclose(activity["command_total_variation"], 19 * 4.0)
    np.testing.assert_allclose(activity["command_rate"], 4.0 / 0.1)
    np.testing.assert_allclose(activity["vertical_command_total_variation"], 19 * 1.0)
    np.testing.assert_allclose(activity["vertical_command_rate"], 1.0 / 0.1)
    assert activity["command_sign_flip_fraction"].tolist() == activity["vertical_command_sign_flip_fraction"].tolist()
    assert activity["vertical_command_sign_flip_fraction"].tolist() == [1.0, 1.0, 1.0]
    summary = summarize(results)
    assert summary["vertical_command_rate_mean"] == pytest.approx(10.0)
    # the stop rule's limit is on the busier command; the planar tasks' summaries have only N_a's
    assert command_rate_of(summary) == summary["command_rate_mean"] == pytest.approx(40.0)
    assert command_rate_of({"command_rate_mean": 0.5, "vertical_command_rate_mean": 2.0}) == 2.0
    assert command_rate_of({"command_rate_mean": 0.5}) == 0.5 and command_rate_of({}) is None


@pytest.mark.parametrize("task", TASKS)
def test_a_300_transition_training_run_of_each_task_finishes(compose_config: Any, task: str, tmp_path: Path) -> None:
    _casadi()
    from ddpg_uav.config import validate
    from ddpg_uav.training.loop import train

    tiny = [
        "train.total_steps=300", "train.learning_starts=60", "train.log_every=100", "train.eval_every=200",
        "train.eval_episodes=2", "train.checkpoint_every=100000", "train.progress=false", "train.torch_threads=1",
        "agent.batch_size=16", "agent.buffer_size=2000", "agent.hidden_sizes=[16,16]", "eval.episodes=2",
        "eval.num_envs=2", "eval.figure_episodes=1", "task.max_steps=50",
    ]  # fmt: skip
    summary = train(validate(compose_config(f"task={task}", *tiny, package_defaults=False)), tmp_path)
    assert summary.steps == 300 and summary.metrics["episodes"] == 2
    assert (tmp_path / "eval" / "trajectories.png").is_file() and (tmp_path / "eval" / "metrics.json").is_file()
    assert "vertical_command_rate_mean" in summary.metrics
    header, *rows = list(csv.reader((tmp_path / "eval" / "episodes.csv").open()))
    assert {"target_y", "time_ratio", "vertical_command_rate"} <= set(header) and len(rows) == 2
    times = json.loads((tmp_path / climb_times.REFERENCE_FILE).read_text())["times"]
    assert len(times) == 4  # two validation starts and two test starts, each solved once


def test_the_figure_shows_the_plan_view_and_the_side_view() -> None:
    from ddpg_uav.evaluation.plotting import episodes_figure, horizontal_distance_flown

    states = np.zeros((4, 6))
    states[:, 3], states[:, 5], states[:, 4] = (
        [0.0, 30.0, 30.0, 30.0],
        [0.0, 40.0, 40.0, 100.0],
        [1e3, 1.1e3, 1.2e3, 1.3e3],
    )
    assert horizontal_distance_flown(states).tolist() == [0.0, 50.0, 50.0, 110.0]
    traj = Trajectory(states, np.zeros((3, 2)), np.zeros(3), np.array([0.0, 2500.0, 0.0, 1.0]), False, 0.1)
    fig = episodes_figure("endpoint3d", Endpoint3DParams(), [traj])
    assert fig.axes[0].get_xlabel() == "z (east) [km]" and fig.axes[1].get_xlabel() == "horizontal distance flown [km]"
    assert fig.axes[1].get_ylabel() == "altitude y [km]"


def test_the_export_takes_each_observation_entry_in_its_unit_and_returns_both_overloads() -> None:
    from ddpg_uav.cli.export import input_fields, output_gain, raw_inputs
    from ddpg_uav.config import Endpoint3DTaskConfig, Position3DTaskConfig
    from ddpg_uav.tasks import Task

    for config, env_type in (
        (Position3DTaskConfig(), Position3DVectorEnv),
        (Endpoint3DTaskConfig(), Endpoint3DVectorEnv),
    ):
        task = Task.from_config(config)
        obs, _ = env_type(2).reset(seed=1)
        fields = input_fields(task, obs.shape[1])
        assert len(fields) == obs.shape[1] and fields[-2].name == "overload" and fields[-1].name == "vertical_overload"
        divisors = np.array([f.divisor for f in fields])
        np.testing.assert_allclose(raw_inputs(obs, fields) / divisors, obs, rtol=1e-6)
        assert output_gain(task) == [4.0, 2.0]  # (a_h, a_v) -> (N_a, N_v) [g]


def test_a_replay_banks_by_both_commands_and_puts_the_target_at_its_altitude() -> None:
    from ddpg_uav.evaluation.acmi import GeoOrigin, acmi_text

    states = np.zeros((3, 6))
    states[:, 0], states[:, 3], states[:, 5], states[:, 4] = 200.0, 1e3, 1e3, 2e3
    actions = np.array([[0.25, 0.0], [0.25, 0.5]])
    traj = Trajectory(states, actions, np.zeros(2), np.array([2e3, 3e3, 2e3]), False, 0.1)
    text = acmi_text(traj, "position3d", 4.0, "t", 500.0, GeoOrigin(40.0, -3.0), nv_max=2.0)
    banks = [float(line.split("|")[3]) for line in text.splitlines() if line.startswith("1,T=")]
    assert banks == pytest.approx([45.0, math.degrees(math.atan2(1.0, 2.0)), math.degrees(math.atan2(1.0, 2.0))])
    target = next(line for line in text.splitlines() if line.startswith("2,T="))
    assert target.split("|")[2].split(",")[0] == "3000" and "Radius=500" in target


@pytest.mark.parametrize(("key", "message"), [("acmi", None), ("jsbsim", "no JSBSim env")])
def test_make_eval_refuses_in_one_line_what_a_3d_flight_cannot_give(key: str, message: str | None) -> None:
    from ddpg_uav.cli.evaluate import check_outputs
    from ddpg_uav.config import EvalConfig, FlightModel, Position3DTaskConfig
    from ddpg_uav.tasks import Task

    ev = EvalConfig(acmi=key == "acmi")
    if key == "jsbsim":
        ev.flight_model = FlightModel.JSBSIM
    task = Task.from_config(Position3DTaskConfig())
    if message is None:
        check_outputs(ev, task)  # the Tacview replay draws the climb
        return
    with pytest.raises(ConfigError, match=message):
        check_outputs(ev, task)


@pytest.mark.parametrize("task_name", TASKS)
def test_make_eval_writes_a_3d_flight_s_gif(tmp_path: Path, task_name: str) -> None:
    """eval.video=true on a 3-D task: check_outputs lets it through and the recorded episodes become GIFs of the
    plan view over the side view (tests/test_render.py checks their frames against the env's own)."""
    from PIL import Image

    from ddpg_uav.cli.evaluate import check_outputs
    from ddpg_uav.config import Endpoint3DTaskConfig, EvalConfig, Position3DTaskConfig
    from ddpg_uav.envs.render import CLIMB_PIXELS
    from ddpg_uav.evaluation.episodes import run_episodes
    from ddpg_uav.evaluation.video import write_episode_videos
    from ddpg_uav.tasks import Task

    config = Position3DTaskConfig if task_name == "position3d" else Endpoint3DTaskConfig
    task = Task.from_config(config(max_steps=40))
    ev = EvalConfig(video=True, figure_episodes=1)
    check_outputs(ev, task)

    def climb(obs: np.ndarray) -> np.ndarray:
        """A climbing right turn, a = (0.3, 1), whatever the observation."""
        return np.tile(np.array([0.3, 1.0], dtype=np.float32), (len(obs), 1))

    results = run_episodes(climb, task, 1, seed=0, num_envs=1, record=ev.figure_episodes)
    (gif,) = write_episode_videos(tmp_path, results.trajectories, task.name, task.params, ev.video_every)
    assert gif == tmp_path / "video" / "episode_0.gif"
    steps = len(results.trajectories[0].states) - 1
    with Image.open(gif) as image:
        assert image.size == CLIMB_PIXELS and image.n_frames == steps // ev.video_every + 1 + (
            steps % ev.video_every != 0
        )
