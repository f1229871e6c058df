"""The Trainer as an object: Table 1's steps one method each, its state saved and restored whole, and a fast
in-process smoke run over the options (each task, noise kind, batch norm, gradient path, env count, mirroring)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from ddpg_uav.config import Config, TrainConfig, validate
from ddpg_uav.tasks import Task
from ddpg_uav.training.checkpoint import load_checkpoint, save_checkpoint
from ddpg_uav.training.end_of_run import closing_lines
from ddpg_uav.training.factories import make_agent
from ddpg_uav.training.loop import Trainer, train
from ddpg_uav.training.outputs import RunOutputs
from ddpg_uav.training.phase_times import LOOP_PHASES, loop_times_text
from ddpg_uav.training.state import LoopState, SeedStreams
from ddpg_uav.training.stop_rules import counts_toward_stop, reached_stop_score, replaces_best, restart_due

TINY = [
    "train.total_steps=240",
    "train.learning_starts=60",
    "train.log_every=60",
    "train.eval_every=100000",
    "train.checkpoint_every=100000",
    "train.progress=false",
    "train.torch_threads=1",
    "agent.batch_size=16",
    "agent.buffer_size=2000",
    "agent.hidden_sizes=[16,16]",
    "eval.episodes=2",
    "eval.num_envs=2",
    "eval.figure_episodes=1",
    "eval.figures=false",  # no test here looks at a picture
    "train.eval_episodes=2",
]


def _cfg(compose_config: Any, *extra: str) -> Config:
    task = [] if any(e.startswith("task=") for e in extra) else ["task=attitude", "task.max_steps=50"]
    return validate(compose_config(*task, *TINY, *extra))


def _flat(tree: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(tree, dict):
        out: dict[str, Any] = {}
        for key, value in tree.items():
            out.update(_flat(value, f"{prefix}{key}."))
        return out
    if isinstance(tree, (list, tuple)) and tree and isinstance(tree[0], (dict, torch.Tensor)):
        return {k: v for i, item in enumerate(tree) for k, v in _flat(item, f"{prefix}{i}.").items()}
    return {prefix: tree}


def assert_same_state(a: dict[str, Any], b: dict[str, Any], *ignored: str) -> None:
    """Every tensor and value of two trainer state dicts equal, bit for bit (wall time, the loop's phase seconds
    and ``ignored`` aside; the loop's update count is compared)."""
    fa, fb = _flat(a), _flat(b)
    clocks = [f"progress.loop_time_s.{key}." for key, _ in LOOP_PHASES]
    for key in ("progress.wall_time_s.", *clocks, *ignored):
        fa.pop(key), fb.pop(key)
    assert fa.keys() == fb.keys()
    for key in fa:
        x, y = fa[key], fb[key]
        if isinstance(x, torch.Tensor):
            assert torch.equal(x, y), key
        else:
            assert x == y, key


def _steps(trainer: Trainer, n: int) -> None:
    """n vector steps of Table 1, driven by hand through the trainer's own methods."""
    for _ in range(n):
        obs, action = trainer.select_action()
        trainer.store(trainer.env_step(obs, action))
        trainer.learn()


def test_seed_streams_are_independent_children_of_the_seed() -> None:
    streams = SeedStreams.of(7)
    assert streams == SeedStreams.of(7) and len(set(streams)) == 4 and streams != SeedStreams.of(8)


def test_loop_state_starts_with_every_periodic_job_due_after_its_interval(compose_config: Any) -> None:
    cfg = _cfg(compose_config, "train.num_envs=3")
    state = LoopState.start(np.zeros((3, 3)), 1, cfg.train)
    assert state.next_due == {"log": 60, "eval": 100000, "checkpoint": 100000}
    assert state.episode_return.shape == (3,) and state.exploration.shape == (3, 1) and state.step == 0


def test_a_trainer_state_round_trip_continues_bit_for_bit(compose_config: Any, tmp_path: Path) -> None:
    """Save mid-run, load into a fresh trainer built from another seed's objects, go on: both end equal."""
    cfg = _cfg(compose_config, "train.num_envs=2", "agent.noise=ou")
    first = Trainer(cfg, tmp_path / "a")
    _steps(first, 40)  # past the warm-up: the noise, the agent and the buffer all carry state
    path = save_checkpoint(first.state_dict(), tmp_path / "latest.pt")
    second = Trainer(
        validate(compose_config("task=attitude", "task.max_steps=50", *TINY, "train.num_envs=2", "agent.noise=ou")),
        tmp_path / "b",
    )
    second.load_state_dict(load_checkpoint(path), source=tmp_path)  # weights_only: what a checkpoint file holds
    assert second.state.step == first.state.step == 80
    _steps(first, 25)
    _steps(second, 25)
    assert_same_state(first.state_dict(), second.state_dict())
    first.close()
    second.close()


def test_a_measured_thread_choice_trains_the_same_bits(compose_config: Any, tmp_path: Path) -> None:
    """The ThreadTuner switching between 1 and 2 threads mid-run (a fake clock makes each win in turn) leaves
    the trainer's state as a run at one thread leaves it."""
    from ddpg_uav.agent.fast.threads import ThreadTuner

    previous = torch.get_num_threads()
    cfg = _cfg(compose_config, "train.num_envs=2")
    plain, tuned = Trainer(cfg, tmp_path / "plain"), Trainer(cfg, tmp_path / "tuned")
    applied: list[int] = []
    now = [0.0, 0]  # seconds, calls

    def clock() -> float:  # 2 threads look faster in the first probes, slower in the later ones
        now[1] += 1
        if torch.get_num_threads() == 2:
            now[0] += 0.5 if now[1] < 40 else 3.0
        else:
            now[0] += 1.0
        return now[0]

    def set_threads(n: int) -> None:
        applied.append(n)
        torch.set_num_threads(n)

    try:
        tuned.tuner = ThreadTuner((1, 2), set_threads, probe_updates=2, every=6, warmup=1, clock=clock)
        _steps(plain, 40)  # updates start at step 30 (train.learning_starts=60, two envs)
        _steps(tuned, 40)
        assert tuned.tuner.current == 2  # switched up
        _steps(plain, 40)
        _steps(tuned, 40)
        assert tuned.tuner.current == 1 and tuned.tuner.probes >= 4  # and down again
        assert_same_state(plain.state_dict(), tuned.state_dict())
    finally:
        torch.set_num_threads(previous)
        plain.close()
        tuned.close()


def test_from_checkpoint_resumes_a_stopped_run_to_the_same_end(compose_config: Any, tmp_path: Path) -> None:
    cfg = _cfg(compose_config, "train.num_envs=2", "train.checkpoint_every=120")
    reference = train(cfg, tmp_path / "reference")
    stopped = Trainer(
        _cfg(compose_config, "train.num_envs=2", "train.checkpoint_every=120", "train.total_steps=120"),
        tmp_path / "run",
    )
    stopped.run()
    resumed = Trainer.from_checkpoint(
        tmp_path / "run",
        _cfg(compose_config, "train.num_envs=2", "train.checkpoint_every=120", f"train.resume={tmp_path / 'run'}"),
    )
    assert resumed.state.step == 120
    summary = resumed.run()
    assert summary.steps == reference.steps == 240
    # the loop times go on through the resume: the same updates counted as the uninterrupted run's
    ours, theirs = summary.metrics["train_loop_time_s"], reference.metrics["train_loop_time_s"]
    assert ours["updates_count"] == theirs["updates_count"] > 0 and "since_step" not in ours
    assert_same_state(
        load_checkpoint(tmp_path / "reference" / "checkpoints" / "latest.pt"),
        load_checkpoint(tmp_path / "run" / "checkpoints" / "latest.pt"),
        "config.train.resume.",
        "config.train.total_steps.",
    )  # the keys a resume may change


def test_a_fault_injected_through_learn_stops_at_that_step(
    compose_config: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from ddpg_uav.errors import NumericalFault

    real_learn = Trainer.learn

    def learn_then_spoil(self: Trainer) -> None:
        real_learn(self)
        if self.state.step == 100:
            with torch.no_grad():
                next(self.agent.actor.parameters()).fill_(float("nan"))

    monkeypatch.setattr(Trainer, "learn", learn_then_spoil)
    with pytest.raises(NumericalFault, match="non-finite action at step 100"):
        train(_cfg(compose_config, "train.num_envs=2"), tmp_path)


# ---- smoke: every option, a few hundred transitions, in process ---------------------------------------------

SMOKE = {
    "position": ["task=position"],
    "attitude": ["task=attitude", "task.max_steps=50"],
    "gym": ["task=gym", "task.env_id=Pendulum-v1"],
    "gaussian-noise": ["agent.noise=gaussian"],
    "batch-norm": ["agent.batch_norm=true"],
    "autograd": ["agent.gradients=autograd"],
    "manual-gradients": ["agent.gradients=manual"],
    "one-env": ["train.num_envs=1"],
    "three-envs-two-updates": ["train.num_envs=3", "train.updates_per_step=2"],
    "mirrored": ["train.mirror_transitions=true"],
    "caps": ["agent.extras.smooth_temporal=0.1", "agent.extras.smooth_spatial=0.1"],
    "symmetric-actor": ["task=position", "agent.extras.symmetric_actor=true"],
    "paper-reward": ["task=position", "task.reward=paper"],
    "max-episodes": ["task=attitude", "task.max_steps=20", "train.max_episodes=5"],
    "n-step": ["task=position", "agent.extras.n_steps=3", "train.mirror_transitions=true", "train.num_envs=3"],
    "n-step-no-warm-up": ["agent.extras.n_steps=4", "train.learning_starts=0"],  # D is empty for the first 3 steps
}


def test_nstep_rows_reach_the_buffer_with_their_mirror_images(compose_config: Any, tmp_path: Path) -> None:
    """agent.extras.n_steps=3 beside train.mirror_transitions: every decision is stored once (with its mirror image)
    when its third reward is in or its episode ends, and each stored pair mirrors the bootstrap state too."""
    cfg = _cfg(compose_config, "agent.extras.n_steps=3", "train.mirror_transitions=true", "train.num_envs=2")
    trainer = Trainer(cfg, tmp_path)
    for _ in range(80):  # max_steps 50: every env ends an episode on the way
        obs, action = trainer.select_action()
        before = len(trainer.buffer)
        trainer.store(trainer.env_step(obs, action))
        stored = trainer.buffer.state_dict()["storage"][before:]
        half = len(stored) // 2
        obs_signs = torch.from_numpy(trainer.task.mirror[0])
        o, buf = trainer.obs_dim, trainer.buffer
        for cols in (slice(0, o), slice(buf._s1, buf._s1 + o), slice(buf._boot, buf._g)):
            torch.testing.assert_close(stored[half:, cols], stored[:half, cols] * obs_signs, rtol=0, atol=0)
    assert len(trainer.buffer) + 2 * trainer.nstep.pending == 2 * 80 * 2  # nothing lost, nothing twice
    discounts = trainer.buffer.state_dict()["storage"][:, -1]
    gamma = cfg.agent.gamma
    assert set(discounts.tolist()) <= {float(torch.tensor(gamma**m, dtype=torch.float32)) for m in (1, 2, 3)}


@pytest.mark.parametrize("updates_per_step", [1, 2])
def test_a_run_reports_its_loop_phases_and_counts_every_update(
    updates_per_step: int, compose_config: Any, tmp_path: Path
) -> None:
    cfg = _cfg(compose_config, "train.num_envs=2", f"train.updates_per_step={updates_per_step}", "train.eval_every=120")
    steps, starts, num_envs = cfg.train.total_steps, cfg.train.learning_starts, cfg.train.num_envs
    summary = train(cfg, tmp_path)
    times = summary.metrics["train_loop_time_s"]
    assert summary.final_metrics["train_loop_time_s"] == times
    # updates_per_step updates a vector step from the one whose transitions reach learning_starts (step 60 of
    # 2, 4, ..., 240) on
    assert (steps, starts, num_envs) == (240, 60, 2)
    assert times["updates_count"] == ((steps - starts) // num_envs + 1) * updates_per_step
    phases = [times[key] for key, _ in LOOP_PHASES]
    assert all(s >= 0 for s in phases) and times["updates"] > 0 and times["periodic"] > 0  # two validations
    assert sum(phases) <= summary.wall_time_s
    assert loop_times_text(times) in closing_lines(summary).splitlines()


@pytest.mark.parametrize("name", sorted(SMOKE))
def test_smoke(name: str, compose_config: Any, tmp_path: Path) -> None:
    cfg = _cfg(compose_config, *SMOKE[name])
    summary = train(cfg, tmp_path)
    if name == "max-episodes":
        assert 5 <= summary.episodes and summary.steps < cfg.train.total_steps
    else:
        assert summary.steps == cfg.train.total_steps
    assert np.isfinite(summary.metrics["mean_return"]) and summary.metrics["episodes"] == 2
    data = load_checkpoint(tmp_path / "checkpoints" / "latest.pt")
    assert data["progress"]["step"] == summary.steps
    assert all(torch.isfinite(t).all() for t in data["agent"]["actor"].values())
    assert (tmp_path / "eval" / "metrics.json").is_file() and (tmp_path / "eval" / "final" / "metrics.json").is_file()
    if name == "symmetric-actor":  # the saved policy loads as the symmetric actor that trained
        from ddpg_uav.policies import load_policy

        policy, (obs_signs, action_signs) = load_policy(tmp_path), Task.from_config(cfg.task).mirror
        assert policy.actor.mirror() == data["policy"]["actor_mirror"] == (obs_signs.tolist(), action_signs.tolist())
        signs = torch.from_numpy(obs_signs)
        assert signs.tolist() == [1.0, -1.0, 1.0]  # eq. (6): only the bearing changes sign
        s = torch.rand(64, 3) * 2 - 1
        with torch.no_grad():
            torch.testing.assert_close(policy.actor(s * signs), -policy.actor(s), atol=1e-7, rtol=0)


def test_auto_threads_are_chosen_and_said(
    compose_config: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """train.torch_threads=0 (the default) sets the automatic count for the run and prints why; N forces N."""
    from ddpg_uav.agent.fast.threads import auto_threads, update_flops

    assert compose_config().train.torch_threads == 0
    monkeypatch.setattr("os.sched_getaffinity", lambda pid: set(range(8)))
    monkeypatch.setattr("ddpg_uav.agent.fast.threads.CGROUP_ROOT", tmp_path)  # no quota
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    before = torch.get_num_threads()
    try:
        cfg = _cfg(compose_config, "train.torch_threads=0", "agent.hidden_sizes=[256,256]", "agent.batch_size=256")
        trainer = Trainer(cfg, tmp_path / "auto")
        expected = auto_threads(update_flops(trainer.obs_dim, trainer.action_dim, [256, 256], 256), 8, "8 CPUs")
        assert expected.threads == 7 and torch.get_num_threads() == 7  # 8 CPUs less one, to start with
        assert "torch threads: 7-8 (auto: " in capsys.readouterr().out  # and the eighth, where it measures faster
        assert trainer.tuner is not None and trainer.tuner.candidates == (7, 8)
        trainer.close()
        small = Trainer(_cfg(compose_config, "train.torch_threads=0"), tmp_path / "small")  # [16, 16]: no split
        assert small.tuner is None and "torch threads: 1 (auto: " in capsys.readouterr().out
        small.close()
        forced = Trainer(_cfg(compose_config, "train.torch_threads=2", "agent.hidden_sizes=[256,256]"), tmp_path / "f")
        assert torch.get_num_threads() == 2 and forced.tuner is None
        assert "torch threads: 2 (train.torch_threads)" in capsys.readouterr().out
        forced.close()
    finally:
        torch.set_num_threads(before)


@pytest.mark.parametrize(
    "score,ratio,best_score,best_ratio,prefer,expected",
    [
        (0.5, 1.2, None, None, False, True),  # the first pass
        (0.5, None, None, None, True, True),
        (0.9, 1.5, 0.8, 1.0, True, True),  # a higher score wins whatever its flights
        (0.7, 1.0, 0.8, 1.2, True, False),  # a lower one never does
        (0.8, 1.3, 0.8, 1.2, False, True),  # a tie: the later pass
        (0.8, 1.3, 0.8, 1.2, True, False),  # ... or, preferring shorter flights, not a longer one
        (0.8, 1.2, 0.8, 1.2, True, True),  # ... an equal one is the later, trained longer
        (0.8, 1.1, 0.8, 1.2, True, True),
        (0.8, None, 0.8, 1.2, True, False),  # no ratio never beats a number
        (0.8, 1.1, 0.8, None, True, True),
    ],
)
def test_replaces_best(
    score: float,
    ratio: float | None,
    best_score: float | None,
    best_ratio: float | None,
    prefer: bool,
    expected: bool,
) -> None:
    assert replaces_best(score, ratio, best_score, best_ratio, prefer) is expected
    # no limit on the command, or a limit both passes keep or both break: the same rule
    for rate, best_rate in ((None, None), (0.2, 0.1), (3.0, 5.0)):
        assert replaces_best(score, ratio, best_score, best_ratio, prefer, rate, best_rate, None) is expected
    for rate, best_rate in ((0.2, 0.1), (3.0, 5.0), (None, 5.0)):
        assert replaces_best(score, ratio, best_score, best_ratio, prefer, rate, best_rate, 0.25) is expected


@pytest.mark.parametrize(
    "score,rate,best_score,best_rate,expected",
    [
        (0.5, 9.0, None, None, True),  # the first pass, however busy
        (1.0, 0.9, 0.9, 0.2, True),  # the score comes first: a higher one wins, however busy ...
        (0.9, 0.2, 1.0, 0.9, False),  # ... and a lower one loses, however calm
        (1.0, 0.3, 1.0, 0.2, False),  # tied: a busier pass never replaces a calm best.pt ...
        (1.0, 0.25, 1.0, 0.3, True),  # ... a calm one replaces a busy best.pt (at the limit is calm)
        (1.0, None, 1.0, 0.2, False),  # no rate is not calm ...
        (1.0, 0.2, 1.0, None, True),  # ... and a calm pass replaces it
    ],
)
def test_replaces_best_with_a_command_rate_limit(score, rate, best_score, best_rate, expected) -> None:
    assert replaces_best(score, 1.0, best_score, 1.0, True, rate, best_rate, 0.25) is expected


@pytest.mark.parametrize(
    "score,ratio,rate,time_limit,rate_limit,expected",
    [
        (1.0, 1.3, 9.0, None, None, True),  # no limit: the score alone
        (0.9, 1.0, 0.1, None, None, False),
        (1.0, 1.008, 9.0, 1.008, None, True),  # at the time limit counts ...
        (1.0, 1.0081, 0.1, 1.008, None, False),  # ... beyond it does not
        (1.0, None, 0.1, 1.008, None, False),  # no ratio (no successful flight) does not
        (1.0, 1.3, 0.195, None, 0.195, True),  # at the command limit counts ...
        (1.0, 1.3, 0.196, None, 0.195, False),  # ... a busier pass does not
        (1.0, 1.3, None, None, 0.195, False),
        (1.0, 1.005, 0.19, 1.008, 0.195, True),  # both limits kept
        (1.0, 1.005, 0.2, 1.008, 0.195, False),
        (0.99, 1.005, 0.19, 1.008, 0.195, False),  # the score still first
    ],
)
def test_counts_toward_stop(score, ratio, rate, time_limit, rate_limit, expected) -> None:
    tc = TrainConfig(stop_at_success=1.0, stop_at_time_ratio=time_limit, max_command_rate=rate_limit)
    assert counts_toward_stop(tc, score, ratio, rate) is expected
    assert counts_toward_stop(TrainConfig(stop_at_success=None), score, ratio, rate) is False


def test_reached_stop_score_counts_passes_once_a_limit_narrows_them() -> None:
    # without a time or command limit, one pass at the score ever is enough (the rule before the limits)
    assert reached_stop_score(TrainConfig(stop_at_success=1.0), 1.0, 0)
    # with either limit, the pass must have counted: best.pt at 100% is not enough
    for tc in (
        TrainConfig(stop_at_success=1.0, stop_at_time_ratio=1.01),
        TrainConfig(stop_at_success=1.0, max_command_rate=0.2),
    ):
        assert not reached_stop_score(tc, 1.0, 0)
        assert reached_stop_score(tc, 1.0, 1)
    assert not reached_stop_score(
        TrainConfig(stop_at_success=1.0, stop_at_time_ratio=1.01, stop_after_passes=2), 1.0, 1
    )
    assert not reached_stop_score(TrainConfig(stop_at_success=None, stop_at_time_ratio=None), 1.0, 5)


def test_a_run_that_misses_its_stop_score_says_so(compose_config: Any, tmp_path: Path) -> None:
    """metrics.json's reached_stop_score and best_validation_score, and a closing line, for a budget that ran out."""
    cfg = _cfg(compose_config, "train.stop_at_success=1.0", "train.eval_every=120", "task.max_steps=5")
    summary = train(cfg, tmp_path)
    assert summary.metrics["reached_stop_score"] is False
    assert summary.metrics["stop_at_success"] == 1.0
    assert summary.metrics["best_validation_score"] == summary.best_eval_score
    assert summary.best_eval_score is not None and summary.best_eval_score < 1.0  # 5 decisions never reach 3 deg
    line = closing_lines(summary).splitlines()[1]
    assert line.startswith("stop score NOT reached") and f"{summary.best_eval_score:.3f}" in line
    no_rule = train(_cfg(compose_config, "task.max_steps=5"), tmp_path / "no_rule")
    assert no_rule.metrics["reached_stop_score"] is None
    assert "NOT reached" not in closing_lines(no_rule)


RESTARTS = ("train.restart_below=1.0", "train.restart_after=60", "train.max_restarts=2", "train.eval_every=60")


def test_restart_due_needs_restarts_left_a_spent_attempt_and_a_low_score() -> None:
    tc = TrainConfig(restart_below=0.5, restart_after=100, max_restarts=1)
    state = LoopState.start(np.zeros((1, 1)), 1, tc)
    state.step, state.attempt_best_score = 100, 0.2
    assert restart_due(tc, state)
    state.attempt_best_score = 0.5  # reached the bar
    assert not restart_due(tc, state)
    state.attempt_best_score, state.step = 0.2, 99  # too early
    assert not restart_due(tc, state)
    state.step, state.attempt = 100, 1  # no restart left
    assert not restart_due(tc, state)
    assert not restart_due(TrainConfig(), LoopState.start(np.zeros((1, 1)), 1, TrainConfig()))  # off by default


def test_a_restart_is_a_fresh_agent_seeded_from_seed_and_attempt(compose_config: Any, tmp_path: Path) -> None:
    """Each restart starts a new agent, buffer and warm-up from (seed, attempt)'s streams; the run counts them."""
    cfg = _cfg(compose_config, *RESTARTS)
    trainer = Trainer(cfg, tmp_path)
    summary = trainer.run()
    assert summary.metrics["restarts"] == 2 == trainer.state.attempt
    assert trainer.state.attempt_start == 120  # restarts at the validations of steps 60 and 120
    # the buffer holds only the last attempt's transitions (its own warm-up included)
    assert len(trainer.buffer) == cfg.train.total_steps - 120
    assert "restarts: 2" in closing_lines(summary)
    assert SeedStreams.of(cfg.seed, 0) == SeedStreams.of(cfg.seed)
    assert len({SeedStreams.of(cfg.seed, k).agent for k in range(3)}) == 3


def test_a_run_resumed_after_a_restart_ends_bit_for_bit_as_one_never_stopped(
    compose_config: Any, tmp_path: Path
) -> None:
    common = (*RESTARTS, "train.checkpoint_every=90")
    reference = train(_cfg(compose_config, *common), tmp_path / "reference")
    assert reference.metrics["restarts"] == 2
    Trainer(_cfg(compose_config, *common, "train.total_steps=90"), tmp_path / "run").run()  # after restart 1
    resumed = Trainer.from_checkpoint(
        tmp_path / "run", _cfg(compose_config, *common, f"train.resume={tmp_path / 'run'}")
    )
    assert (resumed.state.attempt, resumed.state.attempt_start) == (1, 60)
    assert resumed.run().metrics["restarts"] == 2
    assert_same_state(
        load_checkpoint(tmp_path / "reference" / "checkpoints" / "latest.pt"),
        load_checkpoint(tmp_path / "run" / "checkpoints" / "latest.pt"),
        "config.train.resume.",
        "config.train.total_steps.",
    )


def test_restart_builds_the_agent_of_seed_and_attempt(compose_config: Any, tmp_path: Path) -> None:
    cfg = _cfg(compose_config, *RESTARTS)
    trainer = Trainer(cfg, tmp_path)
    trainer.outputs = RunOutputs(tmp_path, trainer.tc, trainer.task, trainer.plain_cfg, 0, resumed=False)
    try:
        trainer.state.step = 0
        trainer.state.attempt_best_score = None  # no pass within the stop rule's limits yet
        trainer.restart()
    finally:
        trainer.close()
    streams = SeedStreams.of(cfg.seed, 1)
    fresh = make_agent(cfg.agent, trainer.obs_dim, trainer.action_dim, trainer.device, streams.agent)
    for ours, theirs in ((trainer.agent.actor, fresh.actor), (trainer.agent.critic, fresh.critic)):
        for key, value in ours.state_dict().items():
            assert torch.equal(value, theirs.state_dict()[key]), key
    assert len(trainer.buffer) == 0 and trainer.state.attempt == 1
    assert trainer.warmup_rng.bit_generator.state == np.random.default_rng(streams.warmup).bit_generator.state


@pytest.mark.parametrize(
    "score,ratio,rate,best_score,best_ratio,best_rate,expected",
    [
        (0.997, 1.06, 0.3, 1.0, 1.13, 0.4, True),  # good enough both: the shorter flights win, not the 100%
        (0.997, 1.20, 0.3, 1.0, 1.13, 0.4, False),  # ... a longer one does not
        (0.997, 1.06, 2.0, 1.0, 1.13, 0.4, False),  # ... nor a busy one over a calm best.pt
        (0.990, 1.01, 0.3, 0.995, 1.13, 0.4, False),  # below the tie a higher score still wins
        (1.0, 1.30, 0.3, 0.993, 1.05, 0.4, True),  # ... and a pass reaching it beats one below it
    ],
)
def test_tie_scores_from_lets_the_good_enough_passes_tie(
    score, ratio, rate, best_score, best_ratio, best_rate, expected
) -> None:
    assert replaces_best(score, ratio, best_score, best_ratio, True, rate, best_rate, 1.0, 0.995) is expected
    # without it the score decides first, as before
    assert replaces_best(score, ratio, best_score, best_ratio, True, rate, best_rate, 1.0, None) is (
        score > best_score or (score == best_score and expected)
    )


def test_tie_scores_from_is_checked_in_one_line(compose_config) -> None:
    from ddpg_uav.config import ConfigError, validate

    for bad in ("0", "1.5", "nan"):
        with pytest.raises(ConfigError, match=r"train.tie_scores_from must be in \(0, 1\]"):
            validate(compose_config("task=position", f"train.tie_scores_from={bad}"))
    with pytest.raises(ConfigError, match="train.tie_scores_from must be null for task=gym"):
        validate(compose_config("task=gym", "train.tie_scores_from=0.99"))
    assert validate(compose_config("task=intercept", "train.tie_scores_from=0.995")).train.tie_scores_from == 0.995
