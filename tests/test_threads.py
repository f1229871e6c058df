"""train.torch_threads=0 (auto): the update's work, the usable CPUs and the rule (ddpg_uav/agent/threads.py)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ddpg_uav.agent.threads import (
    MIN_FLOPS_PER_THREAD,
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
    assert choose_threads(3, flops) == (3, "train.torch_threads")
    auto = choose_threads(0, flops)
    assert auto is not None and auto.threads == 1
    with pytest.raises(ValueError, match=r"train.torch_threads must be >= 0 \(0 = auto\) or null, got -1"):
        choose_threads(-1, flops)
