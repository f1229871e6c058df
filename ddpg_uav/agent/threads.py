"""How many torch threads a training run uses when ``train.torch_threads=0`` (auto, the default).

Two facts measured on the 2-core development machines (docs/performance.md, "Threads"):

- A second thread pays only when an update has enough matrix work to split: with less than about
  ``MIN_FLOPS_PER_THREAD`` per thread the OpenMP fork/join costs what it saves. At batch 256, 2 threads
  against 1 on the idle machine (``python -m ddpg_uav.bench --only agent --sizes 64 96 112 128 256``):
  [64, 64] (22 MFLOP an update) 1.03x the time, [96, 96] (49 MFLOP) 0.88x, [112, 112] (67 MFLOP) 0.70x,
  [128, 128] (87 MFLOP) 0.73x, [256, 256] (342 MFLOP) 0.67x.
- A thread that shares its core with another busy process stalls every parallel region it is part of: with one
  other process busy, 2 threads on 2 cores made updates 2.5-3.9x slower than 1 thread.

So the rule: one thread for every full ``MIN_FLOPS_PER_THREAD`` of an update's work (each thread gets at least
that much; beyond 2 threads this is the same rule extrapolated, not measured here), and never more than the
usable CPUs less one, which stays free for the env stepping, the OS and whatever else runs (so a single
competing process never stalls the run). On 2 CPUs that is always 1 thread; on an 8-CPU laptop up to 7.

The usable CPUs are what this process may really run on: its CPU affinity, a cgroup CPU quota (containers,
``docker --cpus``), and ``OMP_NUM_THREADS`` when set (an explicit cap a user or a launcher gave).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple, Optional

__all__ = ["MIN_FLOPS_PER_THREAD", "ThreadChoice", "auto_threads", "choose_threads", "update_flops", "usable_cpus"]

MIN_FLOPS_PER_THREAD = 20e6
"""Update work [FLOP] below which one more thread does not pay (docs/performance.md, "Threads")."""

CGROUP_ROOT = Path("/sys/fs/cgroup")


class ThreadChoice(NamedTuple):
    """The thread count for a run and the one-line reason printed at its start."""

    threads: int
    reason: str


def update_flops(obs_dim: int, action_dim: int, hidden_sizes: Sequence[int], batch_size: int) -> float:
    """Floating-point operations of one ``DDPG.update`` (2 per multiply-add), from its matrix products.

    An update runs the critic forward three times (Q(s, a), the target Q'(s', mu'(s')), Q(s, mu(s))), the actor
    forward twice (mu'(s'), mu(s)), the critic's backward (weights and inputs: two products per layer), its
    input gradient once more for the actor step, and the actor's backward: about 6 critic and 4 actor forward
    passes' worth of products (actor input = obs_dim, critic input = obs_dim + action_dim, the action entering
    at the first layer as in the paper's Fig. 7).
    """
    hs = [int(h) for h in hidden_sizes]

    def macs(inputs: int, outputs: int) -> int:
        sizes = [inputs, *hs, outputs]
        return sum(a * b for a, b in zip(sizes[:-1], sizes[1:]))

    per_sample = 6 * macs(obs_dim + action_dim, 1) + 4 * macs(obs_dim, action_dim)
    return 2.0 * batch_size * per_sample


def _cgroup_cpus(root: Path) -> Optional[float]:
    """CPUs the cgroup quota allows (cgroup v2 ``cpu.max``, else v1 ``cpu.cfs_quota_us``), None without a quota."""
    try:
        quota, period = (root / "cpu.max").read_text().split()[:2]
        return None if quota == "max" else int(quota) / int(period)
    except (OSError, ValueError):
        pass
    try:
        quota_us = int((root / "cpu" / "cpu.cfs_quota_us").read_text())
        period_us = int((root / "cpu" / "cpu.cfs_period_us").read_text())
        return None if quota_us <= 0 or period_us <= 0 else quota_us / period_us
    except (OSError, ValueError):
        return None


def usable_cpus(environ: Optional[Mapping[str, str]] = None, cgroup_root: Optional[Path] = None) -> tuple[int, str]:
    """(CPUs this process may use, where the figure comes from): the smallest of its CPU affinity, the cgroup
    quota under ``cgroup_root`` (default ``CGROUP_ROOT``; rounded down, at least 1) and ``OMP_NUM_THREADS`` when
    that is a positive integer."""
    env = os.environ if environ is None else environ
    try:
        affinity = len(os.sched_getaffinity(0))
        limits = [(affinity, f"{affinity} in this process's CPU affinity")]
    except AttributeError:  # not Linux
        count = os.cpu_count() or 1
        limits = [(count, f"{count} CPUs")]
    quota = _cgroup_cpus(CGROUP_ROOT if cgroup_root is None else cgroup_root)
    if quota is not None:
        limits.append((max(1, math.floor(quota)), f"a cgroup CPU quota of {quota:g}"))
    omp = env.get("OMP_NUM_THREADS", "").strip()
    if omp.isdigit() and int(omp) >= 1:
        limits.append((int(omp), f"OMP_NUM_THREADS={omp}"))
    return min(limits, key=lambda item: item[0])


def auto_threads(flops: float, cpus: int, cpus_source: str) -> ThreadChoice:
    """The rule of this module's docstring: floor(flops / MIN_FLOPS_PER_THREAD) threads, at most ``cpus - 1``,
    at least 1."""
    if cpus < 1:
        raise ValueError(f"cpus must be >= 1, got {cpus}")
    by_work = max(1, math.floor(flops / MIN_FLOPS_PER_THREAD))
    cap = max(1, cpus - 1)
    threads = min(by_work, cap)
    why = (
        f"auto: {flops / 1e6:.0f} MFLOP an update would use {by_work}; {cpus_source}, one kept free"
        if by_work > cap
        else f"auto: {flops / 1e6:.0f} MFLOP an update, one thread per {MIN_FLOPS_PER_THREAD / 1e6:.0f} MFLOP"
    )
    return ThreadChoice(threads, why)


def choose_threads(setting: Optional[int], flops: float) -> Optional[ThreadChoice]:
    """``train.torch_threads``: 0 = :func:`auto_threads` over :func:`usable_cpus`, N >= 1 = N, None = leave torch's
    own default (returns None)."""
    if setting is None:
        return None
    if isinstance(setting, bool) or not isinstance(setting, int) or setting < 0:
        raise ValueError(f"train.torch_threads must be >= 0 (0 = auto) or null, got {setting!r}")
    if setting >= 1:
        return ThreadChoice(setting, "train.torch_threads")
    return auto_threads(flops, *usable_cpus())
