"""Exact resume after a crash or a signal, refusals of resumes that do not fit, numerical faults,
a run dir that cannot be written and a disk that fills. Every resumed run is checked against one
uninterrupted run of the same seed: the final latest.pt must be identical (networks, targets, optimizer
states, replay buffer, noise, generators, env state, counters), bit for bit, on CPU."""

from __future__ import annotations

import datetime
import errno
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402
from hydra import compose, initialize_config_dir  # noqa: E402
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator  # noqa: E402

import ddpg_uav  # noqa: E402,F401  (registers the envs)
import ddpg_uav.training.checkpoint as checkpoint_module  # noqa: E402
from ddpg_uav.agent.ddpg import DDPG, UpdateMetrics  # noqa: E402
from ddpg_uav.cli import train as train_module  # noqa: E402
from ddpg_uav.cli.common import train_or_exit  # noqa: E402
from ddpg_uav.config import CONFIG_DIR, Config, ConfigError, register_configs, renamed_overrides, validate  # noqa: E402
from ddpg_uav.errors import ResumeNotExactWarning, RunDirError  # noqa: E402
from ddpg_uav.training.checkpoint import CheckpointError, load_checkpoint  # noqa: E402
from ddpg_uav.training.loop import (
    Trainer,  # noqa: E402
    train,  # noqa: E402
)
from ddpg_uav.training.resume import (
    prepare_argv,  # noqa: E402
    resume_config,  # noqa: E402
)

TOTAL = 1200
# Tiny nets, short episodes (T = 60, so autoresets happen), a warm-up that spans the first checkpoint, one
# update per vector step, no evaluation during training, no figures (eval.figures: the slow part of a report,
# no effect on weights), one torch thread.
BASE = [
    "tuned=none",
    "task=attitude",
    "task.max_steps=60",
    "train.num_envs=2",
    f"train.total_steps={TOTAL}",
    "train.updates_per_step=1",
    "train.learning_starts=150",
    "train.log_every=100",
    "train.eval_every=100000",
    "train.checkpoint_every=100",
    "train.progress=false",
    "train.torch_threads=1",
    "agent.batch_size=16",
    "agent.buffer_size=5000",
    "agent.hidden_sizes=[16,16]",
    "eval.episodes=2",
    "eval.num_envs=2",
    "eval.figure_episodes=1",
    "eval.figures=false",
]


def _compose(*overrides: str):
    register_configs()
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def _cfg(*extra: str) -> Config:
    return validate(_compose(*BASE, *extra))


def _resume_cfg(run_dir: Path, *extra: str) -> Config:
    """The config `make train TASK=attitude ARGS="train.resume=<run dir> <extra>"` resumes with."""
    task = [] if any(e.startswith("task=") for e in extra) else ["task=attitude"]
    overrides = renamed_overrides([*task, f"train.resume={run_dir}", *extra])  # as the train command rewrites them
    return resume_config(_compose(*overrides), overrides)


@pytest.fixture(scope="module", autouse=True)
def torch_threads_back() -> Iterator[None]:
    """The test process gets its torch thread count back (the runs use train.torch_threads=1)."""
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


def _same(a: Any, b: Any, where: str = "") -> None:
    """Recursive bit-for-bit equality of checkpoint sections (tensors with torch.equal, the rest with ==)."""
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b), where
    elif isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (where, set(a) ^ set(b))
        for key in a:
            _same(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    else:
        assert a == b, (where, a, b)


def _assert_identical_runs(resumed_dir: Path, reference_dir: Path) -> None:
    got = load_checkpoint(resumed_dir / "checkpoints" / "latest.pt")
    want = load_checkpoint(reference_dir / "checkpoints" / "latest.pt")
    _same(got["agent"], want["agent"], "agent")  # actor, critic, targets, optimizer states
    _same(got["resume"], want["resume"], "resume")  # buffer, noise, generators, env, obs, counters
    for key in ("step", "episode", "best_eval_score"):
        assert got["progress"][key] == want["progress"][key], key


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The uninterrupted run every resumed run must reproduce."""
    run_dir = tmp_path_factory.mktemp("reference") / "run"
    summary = train(_cfg(), run_dir)
    assert summary.steps == TOTAL
    return run_dir


def _wait_for(predicate, proc: subprocess.Popen, what: str, timeout: float = 180.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"training ended (rc {proc.returncode}) before {what}:\n{err[-3000:]}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.01)


def _saved_steps(run_dir: Path) -> list[int]:
    return sorted(int(p.stem.split("_")[1]) for p in (run_dir / "checkpoints").glob("step_*.pt"))


@pytest.mark.slow
def test_sigkill_then_cli_resume_then_sigterm_then_resume_matches_uninterrupted(
    reference: Path, tmp_path: Path
) -> None:
    """A run killed by SIGKILL right after its first checkpoint is resumed through the CLI; that run gets
    SIGTERM mid-run (saves, exits 143, says how to resume) and is resumed again: the end is identical."""
    run_dir = tmp_path / "run"
    first = subprocess.Popen(
        [sys.executable, "-m", "ddpg_uav.cli.train", *BASE, f"hydra.run.dir={run_dir}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    _wait_for(lambda: (run_dir / "checkpoints" / "latest.pt").is_file(), first, "the first checkpoint")
    first.kill()  # SIGKILL: no handler runs, nothing is saved on the way out
    first.communicate()
    assert first.returncode == -signal.SIGKILL
    killed_at = load_checkpoint(run_dir / "checkpoints" / "latest.pt")["progress"]["step"]
    assert 0 < killed_at < TOTAL
    config_before = (run_dir / ".hydra" / "config.yaml").read_text()

    # `make train TASK=attitude ARGS="train.resume=<run dir>"`; agent=ddpg: the group choice the run was made with
    second = subprocess.Popen(
        [sys.executable, "-m", "ddpg_uav.cli.train", "task=attitude", "agent=ddpg", f"train.resume={run_dir}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    _wait_for(lambda: any(s > killed_at + 100 for s in _saved_steps(run_dir)), second, "a checkpoint of the resume")
    second.send_signal(signal.SIGTERM)
    out, err = second.communicate(timeout=120)
    assert second.returncode == 128 + signal.SIGTERM, err[-3000:]
    assert f"resuming {run_dir} at step {killed_at}" in out
    message = [line for line in err.splitlines() if "SIGTERM" in line]
    assert len(message) == 1 and f'make train TASK=attitude ARGS="train.resume={run_dir}"' in message[0], err
    stopped_at = load_checkpoint(run_dir / "checkpoints" / "latest.pt")["progress"]["step"]
    assert killed_at < stopped_at < TOTAL
    assert (run_dir / ".hydra" / "config.yaml").read_text() == config_before  # the saved config stays
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # the resume wrote nowhere else

    summary = train(_resume_cfg(run_dir), run_dir)
    assert summary.steps == TOTAL
    _assert_identical_runs(run_dir, reference)

    # TensorBoard: three event files in the one run dir; the curves equal the uninterrupted run's.
    assert len(list(run_dir.glob("events.out.tfevents.*"))) == 3
    curves = []
    for directory in (run_dir, reference):
        events = EventAccumulator(str(directory))
        events.Reload()
        curves.append([(e.step, e.value) for e in events.Scalars("losses/critic_loss")])
    assert curves[0] == curves[1] and len(curves[0]) == TOTAL // 100 - 1


def _crash_after_checkpoint(monkeypatch: pytest.MonkeyPatch, nth: int, run: Any) -> None:
    """``run()`` with the process "crashing" right after its ``nth`` latest.pt write (a RuntimeError)."""
    real_save = Trainer.save
    writes = []

    def save_then_crash(self, name, with_resume_state=False):
        out = real_save(self, name, with_resume_state)
        writes.append(name)
        if writes.count("latest.pt") == nth:
            raise RuntimeError("simulated crash right after a checkpoint")
        return out

    monkeypatch.setattr(Trainer, "save", save_then_crash)
    with pytest.raises(RuntimeError, match="simulated crash"):
        run()
    monkeypatch.undo()


def test_crash_at_a_checkpoint_boundary_then_resume_in_process(
    reference: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run_dir = tmp_path / "run"
    _crash_after_checkpoint(monkeypatch, 7, lambda: train(_cfg(), run_dir))
    assert load_checkpoint(run_dir / "checkpoints" / "latest.pt")["progress"]["step"] == 700
    train(_resume_cfg(run_dir), run_dir)
    _assert_identical_runs(run_dir, reference)


def test_sigint_saves_exits_130_and_resumes_exactly(
    reference: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Ctrl-C between two checkpoints (vector step 377): latest.pt is written there, exit code 130."""
    run_dir = tmp_path / "run"
    handler_before = signal.getsignal(signal.SIGINT)
    real_step = Trainer.env_step  # once per vector step
    calls = []

    def step_and_interrupt(self, *args):
        calls.append(1)
        if len(calls) == 377:
            signal.raise_signal(signal.SIGINT)
        return real_step(self, *args)

    monkeypatch.setattr(Trainer, "env_step", step_and_interrupt)
    with pytest.raises(SystemExit) as info:
        train_or_exit(_cfg(), run_dir)
    monkeypatch.undo()
    assert info.value.code == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "SIGINT at step 754" in err[0] and f"train.resume={run_dir}" in err[0]
    assert load_checkpoint(run_dir / "checkpoints" / "latest.pt")["progress"]["step"] == 754
    assert signal.getsignal(signal.SIGINT) is handler_before  # the handlers are put back
    train(_resume_cfg(run_dir), run_dir)
    _assert_identical_runs(run_dir, reference)


def test_finished_run_does_nothing_and_can_train_longer(
    reference: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir = tmp_path / "run"
    train(_cfg(f"train.total_steps={TOTAL // 2}"), run_dir)
    latest = run_dir / "checkpoints" / "latest.pt"
    before = (latest.read_bytes(), sorted(p.name for p in run_dir.rglob("*")))
    capsys.readouterr()
    summary = train(_resume_cfg(run_dir), run_dir)
    assert f"already finished at step {TOTAL // 2}: nothing to do" in capsys.readouterr().out
    assert summary.steps == TOTAL // 2 and "success_rate" in summary.final_metrics
    assert (latest.read_bytes(), sorted(p.name for p in run_dir.rglob("*"))) == before

    summary = train(_resume_cfg(run_dir, f"train.total_steps={TOTAL}"), run_dir)  # train longer
    assert summary.steps == TOTAL
    _assert_identical_runs(run_dir, reference)


@pytest.mark.parametrize(
    "override,needle",
    [
        ("task=position", "is a run of task attitude; task=position cannot resume it"),
        ("agent.hidden_sizes=[32,32]", "agent.hidden_sizes is [16, 16] in the run"),
        ("task.dt=0.2", "task.dt is 0.1"),
        ("seed=5", "seed is 0"),
        ("experiment=paper", "would replace part of the saved config"),
    ],
)
def test_resume_refuses_overrides_that_change_the_run(reference: Path, override: str, needle: str) -> None:
    with pytest.raises(ConfigError) as info:
        _resume_cfg(reference, override)
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_resume_keeps_saved_config_and_accepts_longer_budget(reference: Path) -> None:
    cfg = _resume_cfg(
        reference,
        "train.total_steps=5000",
        "eval.episodes=7",
        "train.log_every=100",
        "train.prefer_shorter_flights=true",
        "train.max_command_rate=0.2",
        "train.stop_at_success=1.0",
        "train.stop_at_time_ratio=1.01",
        "eval.figures=true",
    )
    assert (cfg.train.total_steps, cfg.eval.episodes, cfg.train.prefer_shorter_flights) == (5000, 7, True)
    assert cfg.eval.figures  # what the resumed run draws (the run drew none), not what it trains
    assert (cfg.train.max_command_rate, cfg.train.stop_at_success, cfg.train.stop_at_time_ratio) == (0.2, 1.0, 1.01)
    assert cfg.task.max_steps == 60 and cfg.agent.hidden_sizes == [16, 16] and cfg.train.num_envs == 2
    assert cfg.train.resume == str(reference)


def test_resume_refuses_a_checkpoint_of_another_shape(reference: Path, tmp_path: Path) -> None:
    """A library caller handing train() a config of another network: one line naming both shapes."""
    data = load_checkpoint(reference / "checkpoints" / "latest.pt")
    data["config"]["agent"]["hidden_sizes"] = [32, 32]  # a config that disagrees with the file's tensors
    run_dir = tmp_path / "run"
    checkpoint_module.save_checkpoint(
        {k: v for k, v in data.items() if k not in ("kind", "format_version")}, run_dir / "checkpoints" / "latest.pt"
    )
    with pytest.raises(ConfigError, match=r"agent.hidden_sizes is \[32, 32\] in the run"):
        train(_cfg(f"train.resume={run_dir}"), run_dir)
    cfg = _cfg(f"train.resume={run_dir}", "agent.hidden_sizes=[32,32]")
    with pytest.raises(
        CheckpointError,
        match=r"hidden \[16, 16\]\), which does not fit \(task attitude, obs 1, "
        r"action 1, hidden \[32, 32\]\)",
    ):
        train(cfg, run_dir)  # the config matches the file's, the tensors do not


def test_save_buffer_false_warns_that_resume_is_not_exact(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    with pytest.warns(ResumeNotExactWarning, match="save_buffer=false"):
        train(_cfg("train.save_buffer=false", "train.total_steps=200"), run_dir)
    data = load_checkpoint(run_dir / "checkpoints" / "latest.pt")
    assert data["resume"]["buffer"] is None
    with pytest.warns(ResumeNotExactWarning, match="empty buffer"):
        summary = train(_resume_cfg(run_dir, "train.total_steps=400"), run_dir)
    assert summary.steps == 400


# ---- numerical faults ---------------------------------------------------------------------------------------


def _poison_from(monkeypatch: pytest.MonkeyPatch, step: int, poison) -> None:
    """From training step ``step`` on, ``poison`` spoils what each learning step leaves behind."""
    real_learn = Trainer.learn

    def learn(self):
        real_learn(self)
        if self.state.step >= step and self.state.metrics is not None:
            self.state.metrics = poison(self.agent, self.state.metrics)

    monkeypatch.setattr(Trainer, "learn", learn)


def _nan_q(agent: DDPG, metrics: UpdateMetrics) -> UpdateMetrics:
    return metrics._replace(q_mean=torch.tensor(float("nan")))


def _nan_actor(agent: DDPG, metrics: UpdateMetrics) -> UpdateMetrics:
    with torch.no_grad():
        next(agent.actor.parameters()).fill_(float("nan"))
    return metrics


@pytest.mark.parametrize(
    "poison,extra,message,last_good",
    [
        (_nan_q, [], "non-finite q_mean (nan) at step 400: training stopped", 300),  # caught at the log
        (_nan_actor, [], "non-finite action at step 360: training stopped", 300),  # caught before env.step
        # logs too rare to see it: the checkpoint refuses to write non-finite values over the good one
        (
            _nan_q,
            ["train.log_every=100000"],
            "non-finite q_mean (nan) at step 400: training stopped, step_000000400.pt not written",
            300,
        ),
    ],
)
def test_numerical_fault_stops_with_step_and_quantity_and_keeps_last_good_checkpoint(
    poison,
    extra,
    message,
    last_good,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    run_dir = tmp_path / "run"
    _poison_from(monkeypatch, 360, poison)
    with pytest.raises(SystemExit) as info:
        train_or_exit(_cfg(*extra), run_dir)
    assert info.value.code == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert f"the last good checkpoint is {run_dir / 'checkpoints' / 'latest.pt'} (step {last_good})" in err[0]
    data = load_checkpoint(run_dir / "checkpoints" / "latest.pt")
    assert data["progress"]["step"] == last_good
    assert all(torch.isfinite(t).all() for t in data["agent"]["actor"].values())
    assert not (run_dir / "checkpoints" / "step_000000400.pt").exists()


# ---- run dir and disk ---------------------------------------------------------------------------------------


def test_disk_full_during_checkpoint_is_one_line_and_keeps_last_good(
    reference: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir = tmp_path / "run"
    real_save = torch.save
    latest_writes = []

    def filling_disk(obj, handle, *args, **kwargs):
        if "resume" in obj:
            latest_writes.append(1)
            if len(latest_writes) == 3:
                handle.write(b"partial")
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_save(obj, handle, *args, **kwargs)

    monkeypatch.setattr(checkpoint_module.torch, "save", filling_disk)
    with pytest.raises(SystemExit) as info:
        train_or_exit(_cfg(), run_dir)
    monkeypatch.undo()
    assert info.value.code == 4
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left on device" in err[0], err
    assert "cannot write checkpoint" in err[0] and "latest.pt at step 300" in err[0]
    assert "the last good checkpoint is" in err[0] and "(step 200)" in err[0]
    assert not [p for p in (run_dir / "checkpoints").iterdir() if p.name.endswith(".tmp")]
    assert load_checkpoint(run_dir / "checkpoints" / "latest.pt")["progress"]["step"] == 200
    train(_resume_cfg(run_dir), run_dir)  # space freed: the run goes on and loses nothing
    _assert_identical_runs(run_dir, reference)


def test_unwritable_run_dir_is_refused_before_any_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    # root ignores permission bits, so the unwritable places are a path under a regular file and /proc
    for bad in (blocker / "sub", Path("/proc/ddpg-uav-test/sub")):
        with pytest.raises(RunDirError, match=re.escape(f"cannot write the run directory {bad}: ")):
            train(_cfg(), bad)
        monkeypatch.setattr(sys, "argv", ["ddpg_uav.cli.train", "task=attitude", f"hydra.run.dir={bad}"])
        with pytest.raises(SystemExit) as info:
            train_module.main()
        assert info.value.code == 4
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"cannot write the run directory {bad}" in err[0], err
    monkeypatch.setattr(sys, "argv", ["ddpg_uav.cli.train", f"eval.outputs_root={blocker}"])
    with pytest.raises(SystemExit) as info:
        train_module.main()
    assert info.value.code == 4


def test_resume_of_a_dir_without_checkpoint_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(sys, "argv", ["ddpg_uav.cli.train", f"train.resume={tmp_path}"])
    with pytest.raises(SystemExit) as info:
        train_module.main()
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"train.resume: {tmp_path} has no checkpoints/latest.pt" in err[0]


def test_unknown_gym_env_id_is_refused_before_any_work(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:  # refused by the config checks, before train() exists
        train(validate(_compose("task=gym", "task.env_id=NoSuchEnv-v0")), tmp_path / "run")
    assert str(info.value).startswith("task.env_id 'NoSuchEnv-v0' is not a registered Gymnasium env")
    assert "\n" not in str(info.value)
    assert not (tmp_path / "run").exists()


def test_env_state_round_trip_is_exact() -> None:
    import gymnasium as gym

    for env_id in ("UAVPosition-v0", "UAVAttitude-v0"):
        a, b = gym.make_vec(env_id, num_envs=3), gym.make_vec(env_id, num_envs=3)
        a.reset(seed=3)
        rng = np.random.default_rng(0)
        for _ in range(40):
            a.step(rng.uniform(-1, 1, (3, 1)))
        b.set_state(a.get_state())
        for _ in range(600):  # long enough for autoresets, which draw from the restored generator
            action = rng.uniform(-1, 1, (3, 1))
            for x, y in zip(a.step(action)[:4], b.step(action)[:4]):
                assert np.array_equal(x, y)
        with pytest.raises(ValueError, match="env state is of 3 envs, this vector env has 2"):
            gym.make_vec(env_id, num_envs=2).set_state(a.get_state())


def test_gym_task_resume_is_inexact_with_a_warning(tmp_path: Path) -> None:
    """A generic Gymnasium env's internals are not plain data: its episodes restart on resume (warned)."""
    run_dir = tmp_path / "run"
    gym_args = [
        "task=gym",
        "task.env_id=Pendulum-v1",
        "train.num_envs=2",
        "train.total_steps=100",
        "train.eval_episodes=2",
        "train.log_every=50",
        "train.eval_every=100000",
        "train.checkpoint_every=50",
        "train.progress=false",
        "agent.batch_size=16",
        "agent.hidden_sizes=[16,16]",
        "eval.episodes=1",
        "eval.num_envs=1",
        "eval.figures=false",
    ]
    train(validate(_compose(*gym_args)), run_dir)
    assert load_checkpoint(run_dir / "checkpoints" / "latest.pt")["resume"]["env"] is None
    overrides = ["task=gym", f"train.resume={run_dir}", "train.total_steps=200"]
    with pytest.warns(ResumeNotExactWarning, match="task=gym"):
        summary = train(resume_config(_compose(*overrides), overrides), run_dir)
    assert summary.steps == 200


def test_nstep_run_resumes_exactly_with_its_pending_returns(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """agent.extras.n_steps=3: the decisions still waiting for their third reward at the checkpoint are in latest.pt,
    so the resumed run stores and learns what the uninterrupted one did."""
    reference_dir, run_dir = tmp_path / "reference", tmp_path / "run"
    train(_cfg("agent.extras.n_steps=3"), reference_dir)
    saved = load_checkpoint(reference_dir / "checkpoints" / "latest.pt")["resume"]
    assert saved["nstep"]["n"] == 3 and saved["buffer"]["n_step"] is True
    _crash_after_checkpoint(monkeypatch, 5, lambda: train(_cfg("agent.extras.n_steps=3"), run_dir))
    assert int(load_checkpoint(run_dir / "checkpoints" / "latest.pt")["resume"]["nstep"]["count"].sum()) > 0
    train(_resume_cfg(run_dir), run_dir)
    _assert_identical_runs(run_dir, reference_dir)


def _frozen_clock(monkeypatch: pytest.MonkeyPatch) -> None:
    """Hydra's ${now:...} reads 2026-01-01 00:00:00, however long the test takes."""
    import hydra.core.utils

    class Frozen(datetime.datetime):
        @classmethod
        def now(cls, tz: Any = None) -> Frozen:
            return cls(2026, 1, 1, 0, 0, 0)

    monkeypatch.setattr(hydra.core.utils, "datetime", Frozen)


def test_two_runs_started_in_the_same_second_get_a_run_dir_each(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _frozen_clock(monkeypatch)
    argv = ["ddpg_uav.cli.train", "tuned=none", "task=attitude", f"eval.outputs_root={tmp_path}"]
    chosen = []
    for _ in range(3):
        prepared = prepare_argv(list(argv))
        assert prepared[: len(argv)] == argv and len(prepared) == len(argv) + 1
        key, _, value = prepared[-1].partition("=")
        assert key == "hydra.run.dir"
        chosen.append(Path(value))
    stamp = tmp_path / "attitude" / "2026-01-01_00-00-00"
    assert chosen == [stamp, stamp.with_name(stamp.name + "_1"), stamp.with_name(stamp.name + "_2")]
    assert all(path.is_dir() for path in chosen)


def test_resume_never_writes_through_a_symlink_planted_in_the_run_dir(tmp_path: Path) -> None:
    run_dir, outside = tmp_path / "run", tmp_path / "outside"
    train(_cfg("train.total_steps=200"), run_dir)
    outside.mkdir()
    for name in ("metrics.json", "final/episodes.csv"):
        victim = outside / name.replace("/", "_")
        victim.write_text("not yours")
        (run_dir / "eval" / name).unlink()
        (run_dir / "eval" / name).symlink_to(victim)
    train(_resume_cfg(run_dir, "train.total_steps=400"), run_dir)
    assert [p.read_text() for p in sorted(outside.iterdir())] == ["not yours", "not yours"]
    assert not (run_dir / "eval" / "metrics.json").is_symlink()
    assert json.loads((run_dir / "eval" / "metrics.json").read_text())["train_steps"] == 400
    # a directory the run writes into, planted as a link out of the run dir: refused before any work
    latest = (run_dir / "checkpoints" / "latest.pt").read_bytes()
    (run_dir / "eval").rename(outside / "eval")
    (run_dir / "eval").symlink_to(outside / "eval")
    with pytest.raises(RunDirError, match=r"eval is a symbolic link") as info:
        train(_resume_cfg(run_dir, "train.total_steps=600"), run_dir)
    assert "\n" not in str(info.value)
    assert (run_dir / "checkpoints" / "latest.pt").read_bytes() == latest


def _edited_copy(reference: Path, tmp_path: Path, edit) -> Path:
    """A copy of the reference run whose latest.pt was edited by ``edit(data)`` (and saved with its format tags)."""
    import shutil

    run_dir = tmp_path / "edited"
    shutil.copytree(reference, run_dir)
    latest = run_dir / "checkpoints" / "latest.pt"
    data = load_checkpoint(latest)
    edit(data)
    checkpoint_module.save_checkpoint({k: v for k, v in data.items() if k not in ("kind", "format_version")}, latest)
    return run_dir


def _first(tree: dict) -> str:
    return next(iter(tree))


HAND_EDITS = {
    "missing resume key": (lambda d: d["resume"].pop("torch_rng"), "has no 'torch_rng' entry"),
    "missing agent key": (lambda d: d["agent"].pop("critic_target"), "has no 'critic_target' entry"),
    "missing config section": (lambda d: d["config"].pop("eval"), "its config has no 'eval' entry"),
    "wrong critic shape": (
        lambda d: d["agent"]["critic"].__setitem__(_first(d["agent"]["critic"]), torch.zeros(3, 3)),
        "size mismatch",
    ),
    "lying obs_dim": (lambda d: d["agent"].__setitem__("obs_dim", 7), "checkpoint dims must be (obs 1"),
    "wrong Adam moment shape": (
        lambda d: d["agent"]["critic_optimizer"]["state"][0].__setitem__("exp_avg", torch.zeros(2)),
        "critic_optimizer exp_avg of parameter 0 has shape (2,)",
    ),
    "short buffer": (
        lambda d: d["resume"]["buffer"].__setitem__("storage", d["resume"]["buffer"]["storage"][:-5]),
        "replay buffer storage must have shape",
    ),
}


@pytest.mark.parametrize("case", list(HAND_EDITS))
def test_a_hand_edited_latest_pt_is_refused_in_one_line(reference: Path, tmp_path: Path, case: str) -> None:
    edit, needle = HAND_EDITS[case]
    run_dir = _edited_copy(reference, tmp_path, edit)
    with pytest.raises(CheckpointError) as info:
        train(_resume_cfg(run_dir, f"train.total_steps={TOTAL + 200}"), run_dir)
    message = str(info.value)
    assert needle in message and "\n" not in message, message
    assert str(run_dir / "checkpoints" / "latest.pt") in message


def test_another_tasks_latest_pt_copied_into_a_run_dir_is_refused(reference: Path, tmp_path: Path) -> None:
    run_dir = _edited_copy(reference, tmp_path, lambda data: None)
    (run_dir / ".hydra").mkdir()
    (run_dir / ".hydra" / "config.yaml").write_text("task:\n  name: POSITION\n  env_id: UAVPosition-v0\n")
    with pytest.raises(CheckpointError) as info:
        _resume_cfg(run_dir)
    message = str(info.value)
    assert "task.name=attitude" in message and "task.name=POSITION" in message and "\n" not in message
    for name in ("ATTITUDE", "attitude"):  # its own record (Hydra writes the enum's member name): resumed
        (run_dir / ".hydra" / "config.yaml").write_text(f"task:\n  name: {name}\n  env_id: UAVAttitude-v0\n")
        assert _resume_cfg(run_dir).train.resume == str(run_dir)


def _failing_writer_close(monkeypatch: pytest.MonkeyPatch) -> None:
    """TensorBoard's last flush hits a full disk (the events are written, then the close fails)."""
    from torch.utils.tensorboard import SummaryWriter

    real_close = SummaryWriter.close

    def close_on_a_full_disk(self) -> None:
        real_close(self)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(SummaryWriter, "close", close_on_a_full_disk)


def test_a_full_disk_during_the_final_report_is_its_one_line_not_the_event_writers_close_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import ddpg_uav.training.end_of_run as end_of_run_module

    def full_disk(*args: Any, **kwargs: Any) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(end_of_run_module, "write_report", full_disk)
    _failing_writer_close(monkeypatch)
    with pytest.raises(SystemExit) as info:
        train_or_exit(_cfg("train.total_steps=200"), tmp_path / "run")
    assert info.value.code == 4
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot write the evaluation report" in err[0] and "No space left" in err[0], err
    monkeypatch.undo()
    _failing_writer_close(monkeypatch)  # the close error alone: one line, exit 4, like any other full disk
    with pytest.raises(SystemExit) as info:
        train_or_exit(_cfg("train.total_steps=200"), tmp_path / "run2")
    assert info.value.code == 4
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot write TensorBoard events" in err[0], err


def _make_runs(argv: list[str], module: str) -> list[str]:
    """The arguments ``make -n`` shows the recipe passing to ``python -m <module>``, for ``argv`` as a shell
    would split a printed command."""
    repo = Path(__file__).resolve().parent.parent
    shown = subprocess.run(["make", "-n", *argv], cwd=repo, capture_output=True, text=True, timeout=60).stdout
    line = next(line for line in shown.splitlines() if f"-m {module}" in line)
    return shlex.split(line)


def test_the_printed_commands_work_for_a_run_dir_with_a_space(tmp_path: Path) -> None:
    from ddpg_uav.training.end_of_run import closing_lines
    from ddpg_uav.training.run import resume_hint
    from ddpg_uav.training.state import TrainSummary

    run_dir = tmp_path / "my runs" / "attitude run"
    hint = resume_hint(_cfg(), run_dir)
    assert hint.startswith("make train TASK=attitude ARGS=")
    assert f"train.resume={run_dir}" in _make_runs(shlex.split(hint)[1:], "ddpg_uav.cli.train")
    metrics = {"episodes": 2, "success_rate": 1.0}
    summary = TrainSummary(run_dir, 1, 1, 1.0, None, 1.0, metrics, metrics)
    evaluate = next(line for line in closing_lines(summary).splitlines() if line.startswith("evaluate: "))
    assert f"eval.run={run_dir}" in _make_runs(shlex.split(evaluate.partition(": ")[2])[1:], "ddpg_uav.cli.evaluate")
    for target, key in (("export", "export.run"), ("jsbsim", "eval.run")):
        module = "ddpg_uav.cli.export" if target == "export" else "ddpg_uav.cli.evaluate"
        assert f"{key}={run_dir}" in _make_runs([target, f"RUN={run_dir}"], module)
    assert str(run_dir) in _make_runs(["aggregate", f"DIR={run_dir}"], "ddpg_uav.cli.aggregate")


def test_sigterm_during_the_final_evaluation_is_one_line_and_the_resume_redoes_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir = tmp_path / "run"
    real_finish = Trainer.finish

    def terminated_in_finish(self: Trainer):
        os.kill(os.getpid(), signal.SIGTERM)  # delivered at once: the handler raises here
        time.sleep(5)
        return real_finish(self)

    monkeypatch.setattr(Trainer, "finish", terminated_in_finish)
    with pytest.raises(SystemExit) as info:
        train_or_exit(_cfg("train.total_steps=200"), run_dir)
    monkeypatch.undo()
    assert info.value.code == 128 + signal.SIGTERM
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "SIGTERM" in err[0] and f"train.resume={run_dir}" in err[0], err
    assert not (run_dir / "eval" / "metrics.json").exists()
    summary = train(_resume_cfg(run_dir), run_dir)  # the run is not finished: its resume evaluates it
    assert summary.steps == 200 and (run_dir / "eval" / "metrics.json").is_file()
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_a_signal_before_the_first_checkpoint_offers_no_resume_of_a_missing_latest_pt(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def stopped_at_once(cfg: Config, run_dir: Path):
        raise KeyboardInterrupt  # a second Ctrl-C while the first vector steps run

    with pytest.raises(SystemExit) as info:
        train_or_exit(_cfg(), tmp_path / "run", stopped_at_once)
    assert info.value.code == 130
    err = capsys.readouterr().err.strip()
    assert "no checkpoint was written yet" in err and "resume with" not in err and "\n" not in err


def test_temporary_files_a_sigkill_left_mid_write_are_removed_on_resume(
    reference: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import shutil

    run_dir = tmp_path / "run"
    shutil.copytree(reference, run_dir)
    left = [run_dir / "checkpoints" / ".latest.pt.k2j3h4.tmp", run_dir / "eval" / ".metrics.json.a1b2c3.tmp"]
    for path in left:
        path.write_bytes(b"\0" * 4096)
    kept = run_dir / "checkpoints" / "notes.tmp"  # not one of ours (no leading dot): left alone
    kept.write_text("mine")
    capsys.readouterr()
    train(_resume_cfg(run_dir), run_dir)  # finished: nothing to do, but the leftovers go
    assert not any(path.exists() for path in left) and kept.exists()
    assert f"removed 2 temporary file(s) a cut-short write left in {run_dir}" in capsys.readouterr().out


def _extras_flat(data: dict) -> None:
    """A latest.pt as every run before agent.extras wrote it: the research extras flat in the agent section."""
    for agent in (data["config"]["agent"], data["policy"]["agent_config"]):  # one dict in a saved file: once
        agent.update(agent.pop("extras", {}))


def test_a_run_saved_with_the_extras_flat_resumes_exactly_and_keeps_its_extras(reference: Path, tmp_path: Path) -> None:
    """A run written before agent.extras (its checkpoint's extras flat) resumes as before: an override equal to
    its saved value passes under either spelling, another value is refused under the new name, and training
    longer is the uninterrupted run bit for bit."""
    half = tmp_path / "half"
    train(_cfg(f"train.total_steps={TOTAL // 2}"), half)
    run_dir = _edited_copy(half, tmp_path, _extras_flat)
    assert "n_steps" in load_checkpoint(run_dir / "checkpoints" / "latest.pt")["config"]["agent"]
    for same in ("agent.n_steps=1", "agent.extras.n_steps=1"):
        assert _resume_cfg(run_dir, same).agent.extras.n_steps == 1
    for other in ("agent.n_steps=3", "agent.extras.n_steps=3"):
        with pytest.raises(ConfigError, match=r"^train.resume: agent.extras.n_steps is 1 in the run at .*, got 3;"):
            _resume_cfg(run_dir, other)
    train(_resume_cfg(run_dir, f"train.total_steps={TOTAL}"), run_dir)
    _assert_identical_runs(run_dir, reference)


def test_the_train_command_line_takes_the_old_flat_keys(tmp_path: Path) -> None:
    """prepare_argv, the train command's rewrite before Hydra: old keys under their new names, in Hydra's own
    modes (-m, --cfg) too."""
    run = f"hydra.run.dir={tmp_path / 'run'}"
    assert prepare_argv(["train", *BASE, "agent.n_steps=3", "++agent.action_l2=1e-3", run])[1:] == [
        *BASE,
        "agent.extras.n_steps=3",
        "++agent.extras.action_l2=1e-3",
        run,
    ]
    assert prepare_argv(["train", "-m", "agent.n_steps=1,3", "agent.action_l2=2e0"])[1:] == [
        "-m",
        "agent.extras.n_steps=1,3",
        "agent.extras.action_l2=2e0",
    ]
