"""train.overlap_updates: the updates on a second thread while the main thread acts and steps the envs; the same
run on every repeat, whatever the threads' timing, with the actor one vector step of updates behind."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, Optional

import pytest
import torch

import ddpg_uav.trainer as trainer_module
from ddpg_uav.checkpoint import load_checkpoint
from ddpg_uav.config import Config, validate
from ddpg_uav.overlap import BackgroundUpdates, copy_weights, stale_copy
from ddpg_uav.trainer import Trainer, train
from tests.test_trainer import TINY, assert_same_state

OVERLAP = "train.overlap_updates=true"


def _cfg(compose_config: Any, *extra: str) -> Config:
    return validate(compose_config("task=attitude", "task.max_steps=50", *TINY, "train.num_envs=2", *extra))


def _steps(trainer: Trainer, n: int) -> None:
    for _ in range(n):
        obs, action = trainer.select_action()
        trainer.store(trainer.env_step(obs, action))
        trainer.learn()


class DeferredUpdates:
    """BackgroundUpdates' schedule on one thread: the job runs when it is waited for."""

    def __init__(self, flush_denormal: bool) -> None:
        self._job: Optional[Callable[[], None]] = None

    def submit(self, job: Callable[[], None]) -> None:
        assert self._job is None
        self._job = job

    def wait(self) -> None:
        job, self._job = self._job, None
        if job is not None:
            job()

    def close(self) -> None:
        self._job = None


def _params(module: torch.nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def test_the_threaded_run_is_the_deferred_schedule_bit_for_bit(
    compose_config: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """No race: the update thread computes exactly what the same schedule computes on one thread."""
    threaded = Trainer(_cfg(compose_config, OVERLAP), tmp_path / "threaded")
    _steps(threaded, 100)
    monkeypatch.setattr(trainer_module, "BackgroundUpdates", DeferredUpdates)
    deferred = Trainer(_cfg(compose_config, OVERLAP), tmp_path / "deferred")
    _steps(deferred, 100)
    assert threaded.state.step == deferred.state.step == 200
    assert_same_state(threaded.state_dict(), deferred.state_dict())
    threaded.close()
    deferred.close()


def test_the_acting_actor_is_the_one_before_the_last_vector_steps_updates(compose_config: Any, tmp_path: Path) -> None:
    trainer = Trainer(_cfg(compose_config, OVERLAP), tmp_path / "run")
    assert trainer.acting_actor is not None and trainer.background is not None
    _steps(trainer, 40)  # past the warm-up (60 transitions)
    obs, action = trainer.select_action()
    trainer.store(trainer.env_step(obs, action))  # settled: the copy caught up
    before = _params(trainer.agent.actor)
    assert all(torch.equal(a, b) for a, b in zip(_params(trainer.acting_actor), before))
    trainer.learn()
    trainer.background.wait()  # the updates are done; nothing copied yet
    assert all(torch.equal(a, b) for a, b in zip(_params(trainer.acting_actor), before))
    assert not all(torch.equal(a, b) for a, b in zip(_params(trainer.agent.actor), before))
    scaled = trainer.scale_obs(trainer.state.obs)
    stale, fresh = trainer.agent.act(scaled, trainer.acting_actor), trainer.agent.act(scaled)
    assert not (stale == fresh).all()
    trainer.close()


def test_overlap_makes_another_run_and_off_builds_nothing(compose_config: Any, tmp_path: Path) -> None:
    """Off, the loop is Table 1's (every other test's runs); on, the stale actor makes another run."""
    on, off = Trainer(_cfg(compose_config, OVERLAP), tmp_path / "on"), Trainer(_cfg(compose_config), tmp_path / "off")
    assert off.background is None and off.acting_actor is None
    _steps(on, 60)
    _steps(off, 60)
    assert not all(torch.equal(a, b) for a, b in zip(_params(on.agent.actor), _params(off.agent.actor)))
    on.close()
    off.close()


def test_an_overlapped_run_resumes_to_the_same_end(compose_config: Any, tmp_path: Path) -> None:
    every = "train.checkpoint_every=120"
    reference = train(_cfg(compose_config, OVERLAP, every), tmp_path / "reference")
    Trainer(_cfg(compose_config, OVERLAP, every, "train.total_steps=120"), tmp_path / "run").run()
    resumed = Trainer.from_checkpoint(
        tmp_path / "run", _cfg(compose_config, OVERLAP, every, f"train.resume={tmp_path / 'run'}")
    )
    assert resumed.run().steps == reference.steps == 240
    assert_same_state(
        load_checkpoint(tmp_path / "reference" / "checkpoints" / "latest.pt"),
        load_checkpoint(tmp_path / "run" / "checkpoints" / "latest.pt"),
        "config.train.resume.",
        "config.train.total_steps.",
    )


def test_an_update_that_raises_raises_at_the_wait_and_close_does_not() -> None:
    updates = BackgroundUpdates(flush_denormal=False)

    def fail() -> None:
        raise ValueError("spoiled update")

    updates.submit(fail)
    with pytest.raises(ValueError, match="spoiled update"):
        updates.wait()
    updates.submit(fail)
    with pytest.raises(RuntimeError, match="still running"):
        updates.submit(fail)
    updates.close()


def test_the_update_thread_takes_the_callers_torch_settings() -> None:
    seen: dict[str, Any] = {}
    threads = torch.get_num_threads()
    updates = BackgroundUpdates(flush_denormal=True)

    def record() -> None:
        seen["threads"] = torch.get_num_threads()
        seen["flushed"] = (torch.tensor([1e-38]) * 0.01).item() == 0.0  # a subnormal result, flushed to 0

    updates.submit(record)
    updates.wait()
    updates.close()
    assert seen["threads"] == threads
    assert seen["flushed"] == torch.set_flush_denormal(True)  # False where the CPU has no FTZ/DAZ


def test_copy_weights_copies_parameters_and_buffers() -> None:
    net = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.BatchNorm1d(4))
    twin = stale_copy(net)
    assert not any(p.requires_grad for p in twin.parameters())
    with torch.no_grad():
        for p in net.parameters():
            p.add_(1.0)
    net.train()(torch.randn(8, 3))  # moves the running statistics
    copy_weights(twin, net)
    assert all(torch.equal(a, b) for a, b in zip(twin.state_dict().values(), net.state_dict().values()))
