"""train.torch_threads=0 (auto): the update's work, the usable CPUs, the rule (ddpg_uav/agent/fast/threads.py) and the
measured choice where the rule would keep a CPU free (ThreadTuner), which must not move a bit of training."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

from ddpg_uav.agent.buffer import ReplayBatch
from ddpg_uav.agent.ddpg import DDPG, AgentConfig, ResearchExtras
from ddpg_uav.agent.fast.threads import (
    MIN_FLOPS_PER_THREAD,
    SWITCH_MARGIN,
    ThreadTuner,
    auto_threads,
    choose_threads,
    update_flops,
    usable_cpus,
)


def test_update_flops_counts_ten_forward_passes_of_products() -> None:
    # [64, 64], obs 3, action 1, batch 256: actor 3*64 + 64*64 + 64*1, critic (3+1)*64 + 64*64 + 64*1 MACs
    actor, critic = 3 * 64 + 64 * 64 + 64, 4 * 64 + 64 * 64 + 64
    assert update_flops(3, 1, [64, 64], 256) == 2 * 256 * (4 * actor + 6 * critic)
    assert update_flops(3, 1, [64, 64], 512) == 2 * update_flops(3, 1, [64, 64], 256)


@pytest.mark.parametrize(
    ("flops", "cpus", "threads"),
    [
        (update_flops(3, 1, [64, 64], 256), 16, 1),  # 22 MFLOP: too little work to split
        (update_flops(3, 1, [96, 96], 256), 16, 2),  # 49 MFLOP: floor(49 / 20)
        (update_flops(3, 1, [128, 128], 256), 16, 4),  # 87 MFLOP
        (update_flops(3, 1, [256, 256], 256), 2, 1),  # two CPUs: one stays free
        (update_flops(3, 1, [256, 256], 256), 4, 3),  # capped at the CPUs less one
        (update_flops(3, 1, [256, 256], 256), 64, 17),  # 342 MFLOP: floor(342 / 20)
        (1e12, 1, 1),
    ],
)
def test_auto_threads_rule(flops: float, cpus: int, threads: int) -> None:
    choice = auto_threads(flops, cpus, f"{cpus} CPUs")
    assert choice.threads == threads
    assert choice.threads == max(1, min(flops // MIN_FLOPS_PER_THREAD, cpus - 1))
    assert choice.reason.startswith("auto: ")
    # the CPU the rule keeps free is a measured candidate exactly where the work asks for it
    by_work = max(1, flops // MIN_FLOPS_PER_THREAD)
    expected = (threads, min(by_work, cpus)) if min(by_work, cpus) > threads else ()
    assert choice.candidates == expected


def test_the_two_core_machine_measures_one_against_two_threads_for_large_networks() -> None:
    small = auto_threads(update_flops(4, 1, [64, 64], 256), 2, "2 in this process's CPU affinity")
    assert small == (1, "auto: 23 MFLOP an update, one thread per 20 MFLOP", ())
    large = auto_threads(update_flops(4, 1, [128, 128], 256), 2, "2 in this process's CPU affinity")
    assert large.threads == 1 and large.candidates == (1, 2)
    assert "1 with one CPU kept free, 2 while the run's own updates measure at least 10% faster" in large.reason


class _FakeClock:
    """perf_counter for a ThreadTuner: each timed call lasts ``seconds[threads]`` a update."""

    def __init__(self, seconds: dict[int, float]) -> None:
        self.seconds, self.now, self.threads, self.started = seconds, 0.0, 1, False
        self.applied: list[int] = []

    def set_threads(self, n: int) -> None:
        self.threads = n
        self.applied.append(n)

    def __call__(self) -> float:
        if self.started:  # the end of a call: it took its threads' time
            self.now += self.seconds[self.threads]
        self.started = not self.started
        return self.now


def _drive(tuner: ThreadTuner, clock: _FakeClock, calls: int) -> list[int]:
    """The thread count each of ``calls`` one-update calls ran at."""
    used = []
    for _ in range(calls):
        tuner.run(1, lambda: used.append(clock.threads))
    return used


def test_the_tuner_takes_the_faster_count_after_its_probe() -> None:
    clock = _FakeClock({1: 1.0, 2: 0.6})
    tuner = ThreadTuner((1, 2), clock.set_threads, probe_updates=3, every=10, warmup=2, clock=clock)
    used = _drive(tuner, clock, 2 + 3 + 3 + 10)
    # warm-up at 1, the probe times 1 (the current count) then 2, then 2 wins by more than the margin
    assert used == [1, 1] + [1, 1, 1] + [2, 2, 2] + [2] * 10
    assert tuner.current == 2 and tuner.probes == 1 and tuner.last_times == pytest.approx({1: 1.0, 2: 0.6})


def test_the_tuner_keeps_the_current_count_under_contention_and_within_the_margin() -> None:
    for slower in (2.5, SWITCH_MARGIN + 0.05):  # a busy neighbour; a gain smaller than the margin asks for
        clock = _FakeClock({1: 1.0, 2: slower})
        tuner = ThreadTuner((1, 2), clock.set_threads, probe_updates=2, every=5, warmup=0, clock=clock)
        used = _drive(tuner, clock, 2 + 2 + 5)
        assert used == [1, 1, 2, 2] + [1] * 5 and tuner.current == 1


def test_the_tuner_probes_again_and_follows_a_neighbour_that_comes_and_goes() -> None:
    clock = _FakeClock({1: 1.0, 2: 0.5})
    tuner = ThreadTuner((1, 2), clock.set_threads, probe_updates=2, every=4, warmup=0, clock=clock)
    _drive(tuner, clock, 4)
    assert tuner.current == 2
    clock.seconds = {1: 1.0, 2: 2.4}  # a busy process takes one of the two cores
    used = _drive(tuner, clock, 4 + 4)  # 4 updates at 2, then the probe: 2 (current) first, then 1
    assert used == [2] * 4 + [2, 2, 1, 1] and tuner.current == 1 and tuner.probes == 2
    assert clock.applied[-1] == 1


def test_the_tuner_refuses_bad_arguments() -> None:
    for bad in ((1,), (2, 2), (0, 1)):
        with pytest.raises(ValueError, match="two or more distinct thread counts >= 1"):
            ThreadTuner(bad, lambda n: None)
    with pytest.raises(ValueError, match="probe_updates >= 1"):
        ThreadTuner((1, 2), lambda n: None, probe_updates=0)
    with pytest.raises(ValueError, match="0 < margin <= 1"):
        ThreadTuner((1, 2), lambda n: None, margin=1.5)


def _updates_at(threads: int, hidden: list[int], smooth_temporal: float) -> torch.Tensor:
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        agent = DDPG(
            4,
            1,
            AgentConfig(hidden_sizes=hidden, extras=ResearchExtras(smooth_temporal=smooth_temporal)),
            "cpu",
            seed=0,
        )
        g = torch.Generator().manual_seed(0)
        batch = ReplayBatch(
            torch.randn(256, 4, generator=g),
            torch.rand(256, 1, generator=g) * 2 - 1,
            torch.randn(256, generator=g),
            torch.randn(256, 4, generator=g),
            (torch.rand(256, generator=g) < 0.05).float(),
        )
        for _ in range(30):
            agent.update(batch)
        acted = torch.from_numpy(agent.act(torch.randn(1000, 4, generator=g).numpy()))
        weights = [p.detach().flatten() for net in (agent.actor, agent.critic) for p in net.parameters()]
        return torch.cat([*weights, acted.flatten()])
    finally:
        torch.set_num_threads(previous)


@pytest.mark.parametrize("smooth_temporal", [0.0, 0.05])  # the hand-derived path and the CAPS autograd path
def test_the_thread_count_changes_no_bit_of_an_update_or_of_acting(smooth_temporal: float) -> None:
    """Why the measured choice may move freely: 30 updates and 1000 actions at [256, 256], 1 and 2 threads."""
    one, two = _updates_at(1, [256, 256], smooth_temporal), _updates_at(2, [256, 256], smooth_temporal)
    assert torch.equal(one, two)


def test_auto_threads_refuses_no_cpus() -> None:
    with pytest.raises(ValueError, match="cpus must be >= 1"):
        auto_threads(1e9, 0, "none")


def _cgroup(tmp_path: Path, v2: str | None = None, v1: tuple[str, str] | None = None) -> Path:
    tmp_path.mkdir(parents=True, exist_ok=True)
    if v2 is not None:
        (tmp_path / "cpu.max").write_text(v2 + "\n")
    if v1 is not None:
        (tmp_path / "cpu").mkdir()
        (tmp_path / "cpu" / "cpu.cfs_quota_us").write_text(v1[0] + "\n")
        (tmp_path / "cpu" / "cpu.cfs_period_us").write_text(v1[1] + "\n")
    return tmp_path


def test_usable_cpus_takes_the_smallest_limit(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3})
    assert usable_cpus({}, tmp_path) == (4, "4 in this process's CPU affinity")
    assert usable_cpus({}, _cgroup(tmp_path / "a", v2="max 100000"))[0] == 4  # no quota
    assert usable_cpus({}, _cgroup(tmp_path / "b", v2="250000 100000")) == (2, "a cgroup CPU quota of 2.5")
    assert usable_cpus({}, _cgroup(tmp_path / "c", v2="50000 100000"))[0] == 1  # half a CPU: still one
    assert usable_cpus({}, _cgroup(tmp_path / "d", v1=("300000", "100000")))[0] == 3
    assert usable_cpus({}, _cgroup(tmp_path / "e", v1=("-1", "100000")))[0] == 4  # v1's "no quota"
    assert usable_cpus({"OMP_NUM_THREADS": "1"}, tmp_path) == (1, "OMP_NUM_THREADS=1")
    assert usable_cpus({"OMP_NUM_THREADS": "lots"}, tmp_path)[0] == 4  # not a count: ignored


def test_choose_threads_settings() -> None:
    flops = update_flops(3, 1, [64, 64], 256)
    assert choose_threads(None, flops) is None
    assert choose_threads(3, flops) == (3, "train.torch_threads", ())
    auto = choose_threads(0, flops)
    assert auto is not None and auto.threads == 1
    with pytest.raises(ValueError, match=r"train.torch_threads must be >= 0 \(0 = auto\) or null, got -1"):
        choose_threads(-1, flops)
