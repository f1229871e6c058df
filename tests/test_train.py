"""End to end: a short training run writes config, events, checkpoints and an evaluation; evaluate and
load_policy read it back; TensorBoard serves its scalars over HTTP."""

from __future__ import annotations

import dataclasses
import json
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import ddpg_uav
from ddpg_uav import tasks
from ddpg_uav.config import ConfigError, task_config_from_plain, validate
from ddpg_uav.envs import Turbulence
from ddpg_uav.evaluation.episodes import run_episodes
from ddpg_uav.evaluation.report import time_to_goal_ratio
from ddpg_uav.policies import load_policy
from ddpg_uav.reference import optimum
from ddpg_uav.tasks import Task
from ddpg_uav.training.checkpoint import CheckpointError, load_checkpoint
from ddpg_uav.training.loop import Trainer, train
from ddpg_uav.training.state import true_next_observations
from ddpg_uav.training.stop_rules import reached_stop_score

SHORT = [
    "tuned=none",
    "task.max_steps=60",
    "train.success_window=5",
    "train.total_steps=600",
    "train.num_envs=4",
    "train.log_every=200",
    "train.eval_every=400",
    "train.eval_episodes=8",
    "train.checkpoint_every=400",
    "train.progress=false",
    "agent.batch_size=32",
    "agent.buffer_size=2000",
    "agent.hidden_sizes=[32,32]",
    "eval.episodes=16",
    "eval.num_envs=16",
]


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory) -> Path:
    """One real short training run through the CLI (Hydra composes, writes .hydra/ and the run dir)."""
    run_dir = tmp_path_factory.mktemp("run") / "position"
    proc = subprocess.run(
        [sys.executable, "-m", "ddpg_uav.cli.train", "task=position", *SHORT, f"hydra.run.dir={run_dir}"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "run dir:" in proc.stdout
    return run_dir


def test_run_dir_layout(trained_run: Path) -> None:
    assert (trained_run / ".hydra" / "config.yaml").is_file()
    assert list(trained_run.glob("events.out.tfevents.*"))
    ckpts = {p.name for p in (trained_run / "checkpoints").iterdir()}
    assert {"latest.pt", "best.pt", "step_000000400.pt"} <= ckpts
    for name in ("metrics.json", "episodes.csv", "trajectories.png"):
        assert (trained_run / "eval" / name).is_file(), name
        assert (trained_run / "eval" / "final" / name).is_file(), name


def test_the_runs_two_reports_name_the_policy_each_tested(trained_run: Path) -> None:
    best = json.loads((trained_run / "eval" / "metrics.json").read_text())
    final = json.loads((trained_run / "eval" / "final" / "metrics.json").read_text())
    assert (best["policy"], best["checkpoint"]) == ("best", str(trained_run / "checkpoints" / "best.pt"))
    assert (final["policy"], final["checkpoint"]) == ("final", str(trained_run / "checkpoints" / "latest.pt"))
    assert "load_policy" in best["policy_description"] and "ended with" in final["policy_description"]
    assert best["seed"] == final["seed"] == 1_000_000 and best["episodes"] == final["episodes"] == 16
    assert best["final_policy"]["success_rate"] == final["success_rate"]  # quoted beside, labelled
    # the policy load_policy(run) gives is the one eval/metrics.json tested
    assert ddpg_uav.load_policy(trained_run).meta["checkpoint"] == best["checkpoint"]


def test_event_file_has_the_scalar_tags(trained_run: Path) -> None:
    events = EventAccumulator(str(trained_run))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    expected = {
        "charts/episodic_return",
        "charts/success_rate",
        "charts/episodic_length",
        "charts/SPS",
        "charts/noise_scale",
        "losses/critic_loss",
        "losses/actor_loss",
        "losses/q_mean",
        "eval/success_rate",
        "eval/final_success_rate",
    }
    assert expected <= tags, expected - tags
    assert "eval/trajectories" in events.Tags()["images"]
    # the validation at step 400 drew its figure (beside the loop, on this 2-CPU machine): one image, step 400
    assert [image.step for image in events.Images("eval/trajectories")] == [400]
    assert "hyperparameters/text_summary" in events.Tags()["tensors"]
    assert all(np.isfinite(e.value) for e in events.Scalars("losses/critic_loss"))


def test_metrics_json_content(trained_run: Path) -> None:
    metrics = json.loads((trained_run / "eval" / "metrics.json").read_text())
    assert metrics["episodes"] == 16
    lo, hi = metrics["success_ci95"]
    assert 0.0 <= lo <= metrics["success_rate"] <= hi <= 1.0
    assert metrics["task"]["name"] == "position" and metrics["task"]["d_min"] > 0
    assert "mean_return" in metrics and metrics["train_steps"] == 600
    rows = (trained_run / "eval" / "episodes.csv").read_text().splitlines()
    assert len(rows) == 17 and rows[0].startswith("episode,return,steps,success,final_error")


def test_evaluate_cli_writes_into_chosen_dir(trained_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "eval_out"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "ddpg_uav.cli.evaluate",
            f"eval.run={trained_run}",
            "eval.episodes=12",
            "seed=123",
            f"eval.out_dir={out}",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "success rate" in proc.stdout and str(out / "metrics.json") in proc.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["episodes"] == 12 and metrics["seed"] == 123 + 1_000_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval_out"]  # nothing written to the cwd


def test_evaluate_flies_the_policy_in_the_wind_the_command_line_sets(tmp_path: Path) -> None:
    out = tmp_path / "windy"
    wind = ["task.wind_speed=15", "task.wind_direction=90", "task.turbulence=light"]
    budget = [
        "eval.episodes=20",
        "eval.num_envs=20",
        "eval.figure_episodes=1",
        "eval.figures=false",
        f"eval.out_dir={out}",
    ]
    cmd = [sys.executable, "-m", "ddpg_uav.cli.evaluate", "task=position", *wind, *budget]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert (metrics["task"]["wind_speed"], metrics["task"]["wind_direction"]) == (15.0, 90.0)
    assert metrics["task"]["turbulence"] == "light"
    assert "air               wind 15 m/s from 90 deg, light Dryden turbulence (sigma 1.98 m/s)" in proc.stdout
    policy = load_policy("position")
    # the shipped policy's own task (its observation and reward keys), in the air the command line set
    trained_on = task_config_from_plain(policy.meta["task"])
    assert trained_on.wind_speed == 0.0
    flown = Task.from_config(
        dataclasses.replace(trained_on, wind_speed=15.0, wind_direction=90.0, turbulence=Turbulence.LIGHT)
    )
    results = run_episodes(policy, flown, 20, metrics["seed"], num_envs=20, record=0)
    assert results.success is not None and results.success.mean() == metrics["success_rate"] > 0.9
    assert metrics["mean_return"] == pytest.approx(float(np.mean(results.returns)), abs=1e-12)


def test_evaluate_refuses_task_mismatch(trained_run: Path, tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "ddpg_uav.cli.evaluate", "task=attitude", f"eval.run={trained_run}"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert "holds a policy of task position" in proc.stderr and "Traceback" not in proc.stderr


def test_load_policy_round_trip(trained_run: Path) -> None:
    policy = ddpg_uav.load_policy(trained_run)
    assert policy.meta["checkpoint"].endswith("best.pt")
    direct = ddpg_uav.load_policy(trained_run / "checkpoints" / "latest.pt")
    obs = np.random.default_rng(0).uniform(0, 1, size=(5, 3)).astype(np.float32)
    actions = direct(obs)
    assert actions.shape == (5, 1) and actions.dtype == np.float32
    assert np.all(np.abs(actions) <= 1.0)
    assert np.array_equal(actions, direct(obs))  # deterministic (eq. 25)
    ckpt = load_checkpoint(trained_run / "checkpoints" / "latest.pt")
    assert ckpt["progress"]["step"] == 600
    with pytest.raises(ValueError, match="shape"):
        direct(np.zeros((5, 4), dtype=np.float32))
    with pytest.raises(CheckpointError):
        ddpg_uav.load_policy("no-such-task-or-file")


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_tensorboard_serves_the_scalar_tags(trained_run: Path) -> None:
    port = _free_port()
    tensorboard = Path(sys.executable).with_name("tensorboard")
    proc = subprocess.Popen(
        [str(tensorboard), "--logdir", str(trained_run), "--host", "127.0.0.1", "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 60
        body = None
        while time.monotonic() < deadline and body is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/data/plugin/scalars/tags", timeout=5) as r:
                    tags = json.loads(r.read())
                    if tags:
                        body = tags
            except OSError:
                time.sleep(0.5)
        assert body is not None, "tensorboard did not answer"
        run_tags = set().union(*(set(t) for t in body.values()))
        assert {"charts/success_rate", "losses/critic_loss"} <= run_tags
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_train_function_repeatable_bit_for_bit(compose_config, tmp_path: Path) -> None:
    overrides = [
        "task=attitude",
        "train.total_steps=300",
        "train.num_envs=2",
        "train.log_every=100",
        "train.eval_every=1000",
        "train.checkpoint_every=1000",
        "train.progress=false",
        "train.eval_episodes=4",  # the closing validation: 4 starts, not the default 100
        "agent.batch_size=16",
        "agent.hidden_sizes=[16,16]",
        "eval.episodes=4",
        "eval.num_envs=4",
        "eval.figures=false",
    ]
    first = train(validate(compose_config(*overrides)), tmp_path / "a")
    second = train(validate(compose_config(*overrides)), tmp_path / "b")
    a = load_checkpoint(tmp_path / "a" / "checkpoints" / "latest.pt")["agent"]
    b = load_checkpoint(tmp_path / "b" / "checkpoints" / "latest.pt")["agent"]
    for net in ("actor", "critic"):
        for key, value in a[net].items():
            assert np.array_equal(value.numpy(), b[net][key].numpy()), (net, key)
    assert first.final_metrics["mean_return"] == second.final_metrics["mean_return"]


def test_mirror_transitions_store_each_transition_and_its_mirror_image(compose_config, tmp_path: Path) -> None:
    cfg = validate(
        compose_config(
            "task=position",
            "train.total_steps=200",
            "train.num_envs=2",
            "train.log_every=100",
            "train.eval_every=1000",
            "train.checkpoint_every=1000",
            "train.progress=false",
            "train.learning_starts=100",
            "agent.batch_size=16",
            "agent.hidden_sizes=[16,16]",
            "eval.episodes=2",
            "eval.num_envs=2",
            "train.eval_episodes=2",
            "train.mirror_transitions=true",
            "eval.figures=false",
        )
    )
    summary = train(cfg, tmp_path)
    buffer = load_checkpoint(tmp_path / "checkpoints" / "latest.pt")["resume"]["buffer"]
    assert summary.steps == 200 and buffer["size"] == 400  # 100 vector steps of 2 envs, each stored twice
    rows = buffer["storage"].numpy()
    first, mirrored = rows[0:2], rows[2:4]  # one add per vector step: 2 transitions, then their mirror images
    obs_signs = np.array([1.0, -1.0, 1.0])
    np.testing.assert_array_equal(mirrored[:, 0:3], first[:, 0:3] * obs_signs)  # s
    np.testing.assert_array_equal(mirrored[:, 3], -first[:, 3])  # a
    np.testing.assert_array_equal(mirrored[:, 4:6], first[:, 4:6])  # r, terminated
    np.testing.assert_array_equal(mirrored[:, 6:9], first[:, 6:9] * obs_signs)  # s'


def test_generic_gym_task_trains(compose_config, tmp_path: Path) -> None:
    cfg = validate(
        compose_config(
            "task=gym",
            "task.env_id=MountainCarContinuous-v0",
            "train.total_steps=200",
            "train.eval_episodes=2",
            "train.num_envs=2",
            "train.log_every=100",
            "train.eval_every=1000",
            "train.checkpoint_every=1000",
            "train.progress=false",
            "agent.batch_size=16",
            "agent.hidden_sizes=[16,16]",
            "eval.episodes=2",
            "eval.num_envs=2",
        )
    )
    summary = train(cfg, tmp_path)
    assert summary.steps == 200
    assert (tmp_path / "eval" / "returns.png").is_file()
    policy = ddpg_uav.load_policy(tmp_path)
    action = policy(np.zeros((3, 2), dtype=np.float32))
    assert action.shape == (3, 1) and np.all(np.abs(action) <= 1.0)


# A tiny attitude run validated every 300 transitions that stops once a pass scores 0.9 (the tests add the budget
# and the validation size)
STOP_RUN = [
    "task=attitude",
    "task.max_steps=100",
    "train.num_envs=2",
    "train.log_every=100",
    "train.eval_every=300",
    "train.checkpoint_every=1000",
    "train.progress=false",
    "train.learning_starts=100",
    "agent.batch_size=16",
    "agent.hidden_sizes=[16,16]",
    "eval.episodes=4",
    "eval.num_envs=4",
    "eval.figures=false",  # no pictures drawn: the tests below look at best.pt, steps and metrics
    "train.stop_at_success=0.9",
]


def test_stop_at_success_ends_training_at_the_first_validation_that_scores_it(
    compose_config, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    base = [*STOP_RUN, "train.total_steps=900", "train.eval_episodes=8"]
    # an untrained policy's validations score below 0.9: the whole budget
    assert train(validate(compose_config(*base)), tmp_path / "full").steps == 900
    # the second validation (step 600) scores 1.0: training stops there, the final tests follow as usual
    real_validation, calls = Trainer.validation, []

    def second_validation_perfect(self, *args, **kwargs):
        calls.append(1)
        results, summary = real_validation(self, *args, **kwargs)
        return results, ({**summary, "success_rate": 1.0} if len(calls) == 2 else summary)

    monkeypatch.setattr(Trainer, "validation", second_validation_perfect)
    summary = train(validate(compose_config(*base, "eval.figures=true")), tmp_path / "stop")  # its figures compared
    assert summary.steps == 600 and summary.metrics["train_steps"] == 600 and summary.best_eval_score == 1.0
    # the final validation is the step-600 one: the same weights on the same starts are not flown again
    assert len(calls) == 2
    # best.pt is the final policy: its report's figure is the final report's picture, copied, not drawn again
    stop_eval = tmp_path / "stop" / "eval"
    assert (stop_eval / "episodes.csv").read_bytes() == (stop_eval / "final" / "episodes.csv").read_bytes()
    assert (stop_eval / "trajectories.png").read_bytes() == (stop_eval / "final" / "trajectories.png").read_bytes()
    monkeypatch.undo()
    # resuming a run that stopped this way does nothing more: it is finished
    again = train(validate(compose_config(*base, f"train.resume={tmp_path / 'stop'}")), tmp_path / "stop")
    assert again.steps == 600


def test_stop_after_passes_needs_consecutive_passes_at_the_score(
    compose_config, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    base = [*STOP_RUN, "train.total_steps=1500", "train.eval_episodes=4", "train.stop_after_passes=2"]
    # validations at 300, 600, 900, 1200 score 1.0, 0.5, 1.0, 1.0: the pair at 900-1200 stops the run, not 300
    scores = iter([1.0, 0.5, 1.0, 1.0, 0.0, 0.0])
    real_validation = Trainer.validation

    def scripted(self, *args, **kwargs):
        results, summary = real_validation(self, *args, **kwargs)
        return results, {**summary, "success_rate": next(scores)}

    monkeypatch.setattr(Trainer, "validation", scripted)
    summary = train(validate(compose_config(*base)), tmp_path / "run")
    assert summary.steps == 1200
    progress = load_checkpoint(tmp_path / "run" / "checkpoints" / "latest.pt")["progress"]
    assert progress["passes_at_stop_score"] == 2
    monkeypatch.undo()
    again = train(validate(compose_config(*base, f"train.resume={tmp_path / 'run'}")), tmp_path / "run")
    assert again.steps == 1200  # finished: a resume does nothing more
    with pytest.raises(ConfigError, match="train.stop_after_passes must be >= 1, got 0"):
        validate(compose_config(*base[:-1], "train.stop_after_passes=0"))


def test_prefer_shorter_flights_keeps_the_tied_pass_with_the_shortest_validation_flights(
    compose_config, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    base = [*STOP_RUN, "train.stop_at_success=null", "train.total_steps=900", "train.eval_episodes=4"]
    # validations at 300, 600 and 900 all score 1.0, their flights at 1.3x, 1.1x and 1.2x the optimum
    real_validation = Trainer.validation
    ratios: list[float] = []
    flown = []

    def scripted(self, *args, **kwargs):
        results, summary = real_validation(self, *args, **kwargs)
        ours = self.validator.time_ratio(results)
        flown.append((summary, ours, time_to_goal_ratio(self.task, results)))
        return results, {**summary, "success_rate": 1.0, "time_ratio_mean": ratios[len(flown) - 1]}

    monkeypatch.setattr(Trainer, "validation", scripted)
    solved: list[int] = []
    solve = optimum.attitude_min_time
    monkeypatch.setattr(tasks, "_MIN_TIMES", type(tasks._MIN_TIMES)())  # no set of starts solved before this test
    monkeypatch.setattr(optimum, "attitude_min_time", lambda error, *a: solved.append(len(error)) or solve(error, *a))
    for prefer, best_step, best_ratio in ((True, 600, 1.1), (False, 900, 1.2)):
        ratios[:], flown[:] = [1.3, 1.1, 1.2], []
        run = tmp_path / f"prefer_{prefer}"
        train(validate(compose_config(*base, f"train.prefer_shorter_flights={prefer}")), run)
        progress = load_checkpoint(run / "checkpoints" / "best.pt")["progress"]
        assert (progress["step"], progress["best_eval_time_ratio"]) == (best_step, best_ratio)
        metrics = json.loads((run / "eval" / "metrics.json").read_text())
        assert metrics["train_steps"] == 900 and metrics["checkpoint"].endswith("best.pt")
    # the real validation's time ratios: the test report's formula, on every pass (the optimum computed once)
    for summary, ours, reference in flown:
        np.testing.assert_array_equal(ours, reference)
        assert "time_ratio_mean" in summary
    # the optimum of each set of starts solved once: the 4 validation starts and the 4 test starts of the first run
    # (every pass, and best.pt's and the final policy's reports, fly the same); the second run flies the same sets
    assert solved == [4, 4]
    events = EventAccumulator(str(tmp_path / "prefer_False"))
    events.Reload()
    logged = [(e.step, e.value) for e in events.Scalars("eval/time_ratio_mean")]
    assert logged == [(300, pytest.approx(1.3)), (600, pytest.approx(1.1)), (900, pytest.approx(1.2))]
    assert any(summary["time_ratio_mean"] is not None for summary, *_ in flown)


def _script_validations(monkeypatch: pytest.MonkeyPatch, passes: list[tuple[float, float]]) -> list[dict]:
    """Every validation pass scores 1.0 with the next (time ratio, command rate) of ``passes``; returns the list
    of the real validations' summaries, one per pass flown (clear it, and refill ``passes``, between runs)."""
    real_validation = Trainer.validation
    flown: list[dict] = []

    def scripted(self, *args, **kwargs):
        results, summary = real_validation(self, *args, **kwargs)
        ratio, rate = passes[len(flown)]
        flown.append(summary)
        return results, {**summary, "success_rate": 1.0, "time_ratio_mean": ratio, "command_rate_mean": rate}

    monkeypatch.setattr(Trainer, "validation", scripted)
    return flown


def test_max_command_rate_keeps_best_pt_among_the_calm_passes(
    compose_config, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    base = [*STOP_RUN, "train.stop_at_success=null", "train.total_steps=900", "train.eval_episodes=4"]
    # validations at 300, 600 and 900 all score 1.0: flights at 1.3x, 1.1x, 1.2x, commands at 0.1, 0.5, 0.2 per s
    passes: list[tuple[float, float]] = []
    flown = _script_validations(monkeypatch, passes)
    for limit, best_step, best_rate in (("0.3", 900, 0.2), ("null", 600, 0.5), ("0.05", 600, 0.5)):
        passes[:], flown[:] = [(1.3, 0.1), (1.1, 0.5), (1.2, 0.2)], []
        run = tmp_path / f"limit_{limit}"
        overrides = ["train.prefer_shorter_flights=true", f"train.max_command_rate={limit}"]
        train(validate(compose_config(*base, *overrides)), run)
        progress = load_checkpoint(run / "checkpoints" / "best.pt")["progress"]
        assert (progress["step"], progress["best_eval_command_rate"]) == (best_step, best_rate), limit
        assert "command_rate_mean" in flown[0]  # the real validation measures the command
    with pytest.raises(ConfigError, match="train.max_command_rate must be > 0 or null, got 0.0"):
        validate(compose_config(*base, "train.max_command_rate=0"))
    with pytest.raises(ConfigError, match="train.max_command_rate must be null for task=gym"):
        validate(compose_config("task=gym", "train.max_command_rate=0.2"))


def test_stop_at_time_ratio_and_max_command_rate_choose_the_pass_that_stops_the_run(
    compose_config, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    base = [*STOP_RUN, "train.total_steps=1500", "train.eval_episodes=4", "train.prefer_shorter_flights=true"]
    # validations at 300, 600, 900, 1200 and 1500 all score 1.0: (time ratio, command rate) as below
    passes = [(1.3, 0.1), (1.1, 0.5), (1.2, 0.2), (1.1, 0.2), (1.0, 0.1)]
    flown = _script_validations(monkeypatch, passes)
    for limits, stop_step in (
        ([], 300),  # the first pass at the score, as before
        (["train.max_command_rate=0.3"], 300),  # calm as well
        (["train.stop_at_time_ratio=1.15"], 600),  # short enough
        (["train.stop_at_time_ratio=1.15", "train.max_command_rate=0.3"], 1200),  # both
        (["train.stop_at_time_ratio=1.05", "train.max_command_rate=0.3", "train.stop_after_passes=2"], 1500),
    ):
        flown[:] = []
        run = tmp_path / "_".join(x.split("=")[1] for x in limits) if limits else tmp_path / "none"
        summary = train(validate(compose_config(*base, *limits)), run)
        assert summary.steps == stop_step, limits
        if stop_step < 1500:  # the stopping pass is best.pt: the calm shortest so far
            assert load_checkpoint(run / "checkpoints" / "best.pt")["progress"]["step"] == stop_step, limits
    monkeypatch.undo()
    # a run stopped this way stays finished when resumed
    run = tmp_path / "1.15_0.3"
    again = train(validate(compose_config(*base, f"train.resume={run}")), run)
    assert again.steps == 1200
    with pytest.raises(
        ConfigError,
        match=r"^train.stop_at_time_ratio must be >= 1 \(a flight's time over its optimum\) or null, got 0.9$",
    ):
        validate(compose_config(*base, "train.stop_at_time_ratio=0.9"))
    # without a stop score it stops nothing (a per-task default limit must not refuse train.stop_at_success=null)
    unstopped = validate(compose_config(*base, "train.stop_at_success=null", "train.stop_at_time_ratio=1.01"))
    assert not reached_stop_score(unstopped.train, 1.0, 5)


def _leaves(tree: object, where: str = "") -> dict[str, object]:
    """Every leaf of a loaded checkpoint by its path (``agent.actor.fc1.weight``, ``progress.step``)."""
    if isinstance(tree, dict):
        return {k: v for key, value in tree.items() for k, v in _leaves(value, f"{where}{key}.").items()}
    if isinstance(tree, (list, tuple)):
        return {k: v for i, value in enumerate(tree) for k, v in _leaves(value, f"{where}{i}.").items()}
    return {where: tree}


def test_eval_figures_false_draws_no_figure_and_changes_no_bit(compose_config, tmp_path: Path) -> None:
    """The same run with figures and without (eval.figures): every checkpoint tensor equal, the reports' CSV byte
    for byte and their metrics equal (wall times aside), the validation scalars equal; no PNG in the reports and
    no TensorBoard image without."""
    import torch

    base = [*STOP_RUN, "train.stop_at_success=null", "train.total_steps=600", "train.eval_episodes=4"]
    runs = {flag: tmp_path / f"figures_{flag}" for flag in ("true", "false")}
    for flag, run in runs.items():
        train(validate(compose_config(*base, f"eval.figures={flag}")), run)
    on, off = runs["true"], runs["false"]
    for name in ("latest.pt", "best.pt"):
        a = _leaves(torch.load(on / "checkpoints" / name, weights_only=True))
        b = _leaves(torch.load(off / "checkpoints" / name, weights_only=True))
        assert a.keys() == b.keys(), name
        tensors = [key for key, value in a.items() if isinstance(value, torch.Tensor)]
        assert len(tensors) > 10 and all(torch.equal(a[key], b[key]) for key in tensors), name
        clocks = ("progress.wall_time_s.", "progress.loop_time_s.", "config.eval.figures.")
        assert {k: v for k, v in a.items() if k not in tensors and not k.startswith(clocks)} == {
            k: v for k, v in b.items() if k not in tensors and not k.startswith(clocks)
        }, name
    for report in ("eval", "eval/final"):
        assert (on / report / "episodes.csv").read_bytes() == (off / report / "episodes.csv").read_bytes()
        metrics = [
            json.loads((run / report / "metrics.json").read_text().replace(str(run), "<run>")) for run in runs.values()
        ]
        for m in metrics:
            m.pop("train_wall_time_s"), m.pop("train_loop_time_s")
        assert metrics[0] == metrics[1], report
        assert (on / report / "trajectories.png").is_file() and not list((off / report).glob("*.png")), report
    events = {}
    for flag, run in runs.items():
        events[flag] = EventAccumulator(str(run))
        events[flag].Reload()
    assert [image.step for image in events["true"].Images("eval/trajectories")] == [300, 600]
    assert events["false"].Tags()["images"] == []
    scalars = [tag for tag in events["true"].Tags()["scalars"] if tag.startswith(("eval/", "losses/"))]
    assert "eval/success_rate" in scalars and set(scalars) <= set(events["false"].Tags()["scalars"])
    for tag in scalars:
        values = [[(e.step, e.value) for e in events[flag].Scalars(tag)] for flag in runs]
        assert values[0] == values[1], tag


def test_true_next_observations_replaces_only_ended_rows() -> None:
    next_obs = np.array([[1.0], [2.0], [3.0]])
    final = np.empty(3, dtype=object)
    final[1] = np.array([9.0])
    info = {"final_obs": final, "_final_obs": np.array([False, True, False])}
    out = true_next_observations(next_obs, info)
    assert out.tolist() == [[1.0], [9.0], [3.0]]
    assert next_obs.tolist() == [[1.0], [2.0], [3.0]]
    assert true_next_observations(next_obs, {}) is next_obs
