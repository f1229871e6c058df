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

The CPU kept free is taken back by measurement where it pays: when an update's work asks for more threads
than that rule gives (``by_work`` above ``cpus - 1``), the run also tries every usable CPU, timing its own
updates (:class:`ThreadTuner`: blocks of ``PROBE_UPDATES`` updates at each candidate, again every
``PROBE_EVERY`` updates), and keeps the faster count. An idle machine then gives a large network the second
core; a busy neighbour makes the extra thread measure slower, and the run stays at the rule's count. On this
CPU and torch the thread count changes no bit of an update or of acting (tests/test_threads.py), so the
choice moves speed only, never results.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import NamedTuple, Optional

__all__ = [
    "MIN_FLOPS_PER_THREAD",
    "PROBE_EVERY",
    "PROBE_UPDATES",
    "SWITCH_MARGIN",
    "ThreadChoice",
    "ThreadTuner",
    "auto_threads",
    "choose_threads",
    "update_flops",
    "usable_cpus",
]

MIN_FLOPS_PER_THREAD = 20e6
"""Update work [FLOP] below which one more thread does not pay (docs/performance.md, "Threads")."""

CGROUP_ROOT = Path("/sys/fs/cgroup")


PROBE_UPDATES = 25
"""Updates timed at each candidate thread count in one probe of :class:`ThreadTuner`."""

PROBE_EVERY = 2_000
"""Updates between the end of one probe and the start of the next (a neighbour may come or go)."""

SWITCH_MARGIN = 0.9
"""A candidate replaces the current count only if it measured at most this fraction of its time per update."""


class ThreadChoice(NamedTuple):
    """The thread count for a run and the one-line reason printed at its start; ``candidates``, when it holds more
    than one count, are the counts a :class:`ThreadTuner` tries by timing the run's updates (``threads`` first)."""

    threads: int
    reason: str
    candidates: tuple[int, ...] = ()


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
    at least 1; where the work asks for more, every usable CPU (up to the work's count) as a measured candidate."""
    if cpus < 1:
        raise ValueError(f"cpus must be >= 1, got {cpus}")
    by_work = max(1, math.floor(flops / MIN_FLOPS_PER_THREAD))
    cap = max(1, cpus - 1)
    threads = min(by_work, cap)
    if by_work <= cap:
        why = f"auto: {flops / 1e6:.0f} MFLOP an update, one thread per {MIN_FLOPS_PER_THREAD / 1e6:.0f} MFLOP"
        return ThreadChoice(threads, why)
    most = min(by_work, cpus)
    if most == threads:  # one CPU: nothing to measure
        return ThreadChoice(threads, f"auto: {flops / 1e6:.0f} MFLOP an update would use {by_work}; {cpus_source}")
    why = (
        f"auto: {flops / 1e6:.0f} MFLOP an update would use {by_work}; {cpus_source}: {threads} with one CPU kept "
        f"free, {most} while the run's own updates measure at least {1 - SWITCH_MARGIN:.0%} faster with it"
    )
    return ThreadChoice(threads, why, (threads, most))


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


class ThreadTuner:
    """Chooses between thread counts by timing the training loop's own updates (no extra work is run).

    The loop hands every call that runs updates to :meth:`run`. A probe times ``probe_updates`` updates at each
    candidate in turn (the current count first); the candidate with the least time per update becomes current if
    it took at most ``margin`` of the current count's time (so noise does not flip the choice); the next probe
    starts ``every`` updates later. The first probe starts after ``warmup`` updates (allocator and cache warm-up).
    ``set_threads`` applies a count (``torch.set_num_threads``); ``clock`` is injectable for tests.
    """

    def __init__(
        self,
        candidates: Sequence[int],
        set_threads: Callable[[int], None],
        probe_updates: int = PROBE_UPDATES,
        every: int = PROBE_EVERY,
        margin: float = SWITCH_MARGIN,
        warmup: int = PROBE_UPDATES,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        counts = tuple(int(c) for c in candidates)
        if len(counts) < 2 or len(set(counts)) != len(counts) or min(counts) < 1:
            raise ValueError(f"ThreadTuner needs two or more distinct thread counts >= 1, got {candidates!r}")
        if probe_updates < 1 or every < 0 or warmup < 0 or not 0 < margin <= 1:
            raise ValueError("ThreadTuner needs probe_updates >= 1, every >= 0, warmup >= 0 and 0 < margin <= 1")
        self.candidates = counts
        self.current = counts[0]
        self.probes = 0  # finished probes
        self.last_times: dict[int, float] = {}  # seconds per update at each count, from the last finished probe
        self._set, self._clock = set_threads, clock
        self._probe_updates, self._every, self._margin = int(probe_updates), int(every), float(margin)
        self._updates = 0
        self._next_probe = int(warmup)
        self._queue: list[int] = []  # counts still to time in the running probe (the one being timed first)
        self._timing: list[float] = [0.0, 0.0]  # [seconds, updates] of the count being timed
        self._times: dict[int, float] = {}
        self._applied = self.current
        self._set(self.current)

    def run(self, updates: int, work: Callable[[], None]) -> None:
        """Run ``work`` (``updates`` updates) at the count the schedule asks for, timing it while a probe runs."""
        if not self._queue and self._updates >= self._next_probe:
            self._queue = [self.current, *(c for c in self.candidates if c != self.current)]
            self._times = {}
        threads = self._queue[0] if self._queue else self.current
        if threads != self._applied:
            self._set(threads)
            self._applied = threads
        start = self._clock()
        work()
        elapsed = self._clock() - start
        self._updates += updates
        if self._queue:
            self._timing[0] += elapsed
            self._timing[1] += updates
            if self._timing[1] >= self._probe_updates:
                self._times[self._queue.pop(0)] = self._timing[0] / self._timing[1]
                self._timing = [0.0, 0.0]
                if not self._queue:
                    self._finish_probe()

    def _finish_probe(self) -> None:
        best = min(self._times, key=lambda c: (self._times[c], c))
        if best != self.current and self._times[best] <= self._margin * self._times[self.current]:
            self.current = best
        if self._applied != self.current:
            self._set(self.current)
            self._applied = self.current
        self.last_times = dict(self._times)
        self.probes += 1
        self._next_probe = self._updates + self._every
