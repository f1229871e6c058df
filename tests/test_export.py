"""The exported policies (ddpg_uav/cli/export.py): onnxruntime and torch.export give load_policy's actions on the
whole observation box, fly the same episodes to the same ends, and the command writes what it promises."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from ddpg_uav.agent.networks import Actor
from ddpg_uav.cli.export import (
    ExportedPolicy,
    export,
    export_files,
    file_sha256,
    input_fields,
    normalized_inputs,
    output_gain,
    raw_inputs,
    turn_step_inputs,
)
from ddpg_uav.config import (
    ConfigError,
    EndpointTaskConfig,
    ExportConfig,
    PositionTaskConfig,
    task_config_from_plain,
)
from ddpg_uav.evaluation.episodes import run_episodes
from ddpg_uav.policies import ObservationScaler, Policy, load_policy, resolve_checkpoint
from ddpg_uav.tasks import Task
from ddpg_uav.training.checkpoint import load_checkpoint

ort = pytest.importorskip("onnxruntime", reason="the `export` extra is not installed")
pytest.importorskip("onnxscript", reason="the `export` extra is not installed")

ROOT = Path(__file__).resolve().parent.parent
# N_a [g], by shipped policy: float32 rounding of the raw inputs (up to 70 km in metres for the endpoint task)
# through the endpoint actor, the steepest, moves its ONNX command by up to 5.9e-5 g (attitude 2.4e-6; torch.export
# 0; the shipped policies of 2026-12-17); the position policy of 2026-12-20 sees the bearing also in turn steps,
# 160x steeper than bearing / pi: 1.5e-5 g; a wrong mapping moves it by ~1 g
TOLERANCE = {"position": 1e-4, "attitude": 1e-5, "endpoint": 1e-4}


def _task(name: str) -> Task:
    data = load_checkpoint(resolve_checkpoint(name))
    return Task.from_config(task_config_from_plain(data["policy"]["task"]))


@pytest.fixture(scope="module", params=["position", "attitude", "endpoint"])
def exported(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> dict:
    name = request.param
    out = tmp_path_factory.mktemp(f"export_{name}")
    policy, task = load_policy(name), _task(name)
    export_files(policy, task, resolve_checkpoint(name), out)
    session = ort.InferenceSession(str(out / "policy.onnx"), providers=["CPUExecutionProvider"])
    program = torch.export.load(out / "policy.pt2").module()
    return {"name": name, "out": out, "policy": policy, "task": task, "session": session, "program": program}


def _onnx(exported: dict, raw: np.ndarray) -> np.ndarray:
    return exported["session"].run(None, {"observation": raw})[0]


def _box_samples(task: Task, n: int, seed: int) -> np.ndarray:
    """Raw inputs (metres, radians, g) spread over the whole observation box."""
    space = gym.make(task.env_id, params=task.params).observation_space
    obs = np.random.default_rng(seed).uniform(space.low, space.high, (n, space.shape[0]))
    return raw_inputs(obs, input_fields(task, space.shape[0]))


def test_onnx_and_torch_export_equal_load_policy_on_the_observation_box(exported: dict) -> None:
    task = exported["task"]
    raw = _box_samples(task, 10_000, 0)
    fields = input_fields(task, raw.shape[1])
    expected = exported["policy"](normalized_inputs(raw, fields)) * output_gain(task)
    via_onnx = _onnx(exported, raw)
    via_program = exported["program"](torch.as_tensor(raw)).detach().numpy()
    assert via_onnx.shape == expected.shape == (10_000, 1) and via_onnx.dtype == np.float32
    tolerance = TOLERANCE[exported["name"]]
    assert np.abs(via_onnx - expected).max() <= tolerance
    assert np.abs(via_program - expected).max() <= tolerance
    # the command is N_a in g, up to na_max, not the actor's [-1, 1]
    na_max = task.params.na_max
    assert np.abs(via_onnx).max() <= na_max and np.abs(via_onnx).max() > 0.9 * na_max


def test_the_batch_size_is_dynamic(exported: dict) -> None:
    for n in (1, 7, 1000):
        raw = _box_samples(exported["task"], n, n)
        assert _onnx(exported, raw).shape == (n, 1)
        assert exported["program"](torch.as_tensor(raw)).shape == (n, 1)


def test_the_exported_policy_flies_the_same_200_episodes_to_the_same_end(exported: dict) -> None:
    task = exported["task"]
    fields = input_fields(task, 0)
    original = run_episodes(exported["policy"], task, 200, seed=123, num_envs=200, record=0)
    gain = output_gain(task)

    def exported_policy(obs: np.ndarray) -> np.ndarray:  # the env takes a = N_a / na_max
        return _onnx(exported, raw_inputs(obs, fields)) / gain

    flown = run_episodes(exported_policy, task, 200, seed=123, num_envs=200, record=0)
    assert original.success is not None and flown.success is not None
    np.testing.assert_array_equal(flown.success, original.success)
    # float32 rounding (raw inputs back to the env's normalised ones, ORT's kernels) moves a chattering
    # command by ~1e-6 g: an arrival may come one 0.1 s decision earlier or later, never more. The endpoint
    # policy chatters (its N_a moves 9 g a second) for up to 800 decisions, some around the ring: there a
    # flight can fork at such a decision and end the same way seconds later (on these starts 85% within one
    # decision, 72% to the decision; every flight's success the same)
    near = np.abs(flown.steps - original.steps) <= 1
    endpoint = exported["name"] == "endpoint"
    assert near.mean() >= 0.8 if endpoint else near.all()
    assert (flown.steps == original.steps).mean() >= (0.7 if endpoint else 0.95)
    assert original.success.mean() > 0.9  # the shipped policies fly; an all-fail match would prove little


def test_policy_json_says_what_goes_in_and_out(exported: dict) -> None:
    spec = json.loads((exported["out"] / "policy.json").read_text())
    task = exported["task"]
    assert spec["task"] == exported["name"] and spec["env_id"] == task.env_id
    assert [f["name"] for f in spec["input"]["fields"]] == [f.name for f in input_fields(task, 0)]
    assert spec["input"]["fields"][0]["unit"] == ("rad" if exported["name"] == "attitude" else "m")
    assert spec["output"]["name"] == "overload" and spec["output"]["unit"].startswith("g")
    assert spec["output"]["high"] == [task.params.na_max] and spec["output"]["low"] == [-task.params.na_max]
    assert spec["output"]["gain"] == task.params.na_max
    assert spec["task_params"]["dt"] == task.params.dt
    assert spec["source_sha256"] == file_sha256(resolve_checkpoint(exported["name"]))
    session_input = exported["session"].get_inputs()[0]
    assert session_input.name == spec["input"]["name"] and session_input.shape[1] == len(spec["input"]["fields"])


def test_a_generic_env_policy_keeps_its_observation_scaler_and_action_bounds(tmp_path: Path) -> None:
    """Pendulum: finite observation bounds (so a non-trivial scaler) and a torque Box of +-2."""
    env = gym.make("Pendulum-v1")
    torch.manual_seed(0)
    actor = Actor(3, 1, [16, 16]).eval()
    scaler = ObservationScaler.for_space(env.observation_space, already_normalized=False)
    policy = Policy(actor, scaler, env.action_space.low, env.action_space.high)
    task = Task(name="gym", config=None, params=None, mirror=None)
    obs = np.random.default_rng(1).uniform(env.observation_space.low, env.observation_space.high, (500, 3))
    fields = input_fields(task, 3)
    assert [f.divisor for f in fields] == [1.0, 1.0, 1.0]
    module = ExportedPolicy(policy, [f.divisor for f in fields])
    got = module(torch.as_tensor(raw_inputs(obs, fields))).detach().numpy()
    assert np.abs(got - policy(obs.astype(np.float32))).max() <= 1e-6
    assert np.abs(got).max() <= 2.0


def test_the_command_refuses_bad_input_in_one_line(tmp_path: Path) -> None:
    """The command line itself (the export of the shipped policy on a fresh clone, and of a run, are
    README-command tests: tests/test_documented_commands.py)."""
    cmd = [sys.executable, "-m", "ddpg_uav.cli.export", f"export.run={tmp_path / 'nowhere'}"]
    missing = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert missing.returncode == 2 and missing.stderr.startswith("ddpg-uav-export: error: ")
    assert "nowhere" in missing.stderr and len(missing.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "outputs").exists()


def test_a_policy_of_another_task_than_asked_is_refused(tmp_path: Path) -> None:
    attitude = str(resolve_checkpoint("attitude"))
    with pytest.raises(ConfigError, match="task=position was asked for, but .* holds a policy of task attitude"):
        export(ExportConfig(run=attitude, out_dir=str(tmp_path / "x")), "position", "position")
    assert not (tmp_path / "x").exists()


def test_endpoint_inputs_are_its_four_observation_components() -> None:
    from ddpg_uav.envs import EndpointVectorEnv

    task = Task.from_config(EndpointTaskConfig())
    fields = input_fields(task, 4)
    assert [f.name for f in fields] == [
        "distance_to_target",
        "bearing_to_target",
        "heading_error",
        "overload_magnitude",
    ]
    env = EndpointVectorEnv(5)
    obs, info = env.reset(seed=0)
    raw = np.stack([info["distance"], obs[:, 1] * np.pi, info["heading_error"], np.zeros(5)], 1)
    np.testing.assert_allclose(normalized_inputs(raw, fields), obs, atol=1e-6)


def test_a_signed_last_command_is_named_and_a_dropped_one_is_no_input() -> None:
    signed = input_fields(Task.from_config(PositionTaskConfig(signed_action_obs=True)), 3)
    assert signed[-1].name == "overload" and signed[-1].divisor == 4.0
    assert input_fields(Task.from_config(PositionTaskConfig()), 3)[-1].name == "overload_magnitude"
    dropped = input_fields(Task.from_config(EndpointTaskConfig(last_command_obs=False, w_overload=0.0)), 3)
    assert [f.name for f in dropped] == ["distance_to_target", "bearing_to_target", "heading_error"]


TURN_STEP_TASKS = {
    "position": PositionTaskConfig(step_turn_obs=True, w_overload=0.0),
    "endpoint": EndpointTaskConfig(step_turn_obs=True, last_command_obs=False, w_overload=0.0),
}


@pytest.mark.parametrize("symmetric", [False, True], ids=["plain", "symmetric-actor"])
@pytest.mark.parametrize("name", sorted(TURN_STEP_TASKS))
def test_the_graph_derives_the_turn_step_entries_and_gives_the_actions_on_env_observations(
    name: str, symmetric: bool, tmp_path: Path
) -> None:
    """A policy trained with task.step_turn_obs (the position default) takes eq. (6)'s raw inputs: the graph
    appends clip(angle / (w dt), -1, 1) as the env does, so on the env's own observations the ONNX graph
    commands what the policy does, and policy.json names what it derives; a symmetric actor
    (agent.extras.symmetric_actor) exports its mirrored half inside the same graph."""
    task = Task.from_config(TURN_STEP_TASKS[name])
    env = gym.make_vec(task.env_id, 64, params=task.params)
    obs_dim = env.single_observation_space.shape[0]
    fields, turn_steps = input_fields(task, obs_dim), turn_step_inputs(task)
    assert turn_steps is not None and len(fields) + len(turn_steps.indices) == obs_dim
    torch.manual_seed(0)
    actor = Actor(obs_dim, 1, [16, 16], mirror=task.mirror if symmetric else None).eval()
    for weights in actor.parameters():  # out of the U(+-3e-3) final layer's near-constant output
        torch.nn.init.normal_(weights, std=0.5)
    scaler = ObservationScaler.for_space(env.single_observation_space, already_normalized=True)
    policy = Policy(actor, scaler, np.array([-1.0]), np.array([1.0]))
    rng = np.random.default_rng(0)
    observations = [env.reset(seed=0)[0]]
    pursuing = (
        np.arange(64) < 32
    )  # half the aircraft null the bearing (its entries inside the clip), half fly at random
    for _ in range(300):
        steer = np.clip(-observations[-1][:, len(fields)], -1.0, 1.0)
        action = np.where(pursuing, steer, rng.uniform(-1, 1, 64)).astype(np.float32)[:, None]
        observations.append(env.step(action)[0])
    obs = np.concatenate(observations)
    raw = raw_inputs(obs, fields)
    np.testing.assert_allclose(normalized_inputs(raw, fields, turn_steps), obs, rtol=1e-5, atol=1e-6)
    unclipped = np.abs(obs[:, len(fields) :]) < 1.0
    assert unclipped.sum() >= 50 and (~unclipped).mean() > 0.1  # both sides of the clip, on every task
    checkpoint = tmp_path / "policy.pt"
    checkpoint.write_bytes(b"the source checkpoint's bytes")
    export_files(policy, task, checkpoint, tmp_path / "out")
    session = ort.InferenceSession(str(tmp_path / "out" / "policy.onnx"), providers=["CPUExecutionProvider"])
    expected = policy(obs) * output_gain(task)
    assert expected.std() > 0.1  # a policy whose command moves with the observation, not a constant
    assert np.abs(session.run(None, {"observation": raw})[0] - expected).max() <= 1e-4
    spec = json.loads((tmp_path / "out" / "policy.json").read_text())
    assert spec["input"]["shape"] == ["batch", len(fields)] and len(spec["input"]["offset"]) == obs_dim
    assert [d["from_index"] for d in spec["input"]["derived"]] == list(turn_steps.indices)


def test_a_policy_whose_networks_do_not_match_its_task_is_refused(tmp_path: Path) -> None:
    task = Task.from_config(PositionTaskConfig(step_turn_obs=True, w_overload=0.0))
    scaler = ObservationScaler.for_space(gym.spaces.Box(-1.0, 1.0, (3,)), already_normalized=True)
    policy = Policy(Actor(3, 1, [16, 16]).eval(), scaler, np.array([-1.0]), np.array([1.0]))
    with pytest.raises(ConfigError, match=r"^export: the policy takes 3 observation entries, but task position"):
        export_files(policy, task, tmp_path / "policy.pt", tmp_path / "out")
    assert not (tmp_path / "out").exists()
