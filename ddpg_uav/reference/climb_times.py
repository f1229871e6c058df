"""The 3-D tasks' optimum per start: the minimum-time optimal control of :mod:`ddpg_uav.reference.optimal_control`
(CasADi + IPOPT, 0.3-0.8 s a start), what ``Task.min_time`` gives for ``position3d`` and ``endpoint3d``.

Each start is solved once: the times are kept by start (``optimal_control.start_key``) in a
:class:`~ddpg_uav.reference.optimal_control.ReferenceCache` file. A training run keeps its own,
``<run dir>/reference_times.json`` (:data:`REFERENCE_FILE`): its validation starts are solved at its first
validation pass, its test starts for its first test report (the report of the other policy reads them), and
``make eval`` of the run reads and adds to the same file. Without a file, each call solves its starts again.
A start on which no guess converged has no reference: nan, so that its episode has no time ratio (as the
moving-target tasks' starts without an optimum). The endpoint reference is the best of local solutions, an upper
bound of the true optimum on a few starts (docs/climb.md): a ratio there can fall below 1.

Solving needs the optional ``reference`` extra (casadi): :func:`require_casadi` refuses in one line without it,
never falling back to another time.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
import time
from collections.abc import Callable, Iterator
from typing import Any, Optional

import numpy as np
import numpy.typing as npt

from ddpg_uav.errors import ConfigError
from ddpg_uav.reference.optimal_control import ClimbProblem, ReferenceCache, reference_time, start_key

__all__ = [
    "REFERENCE_FILE",
    "REFERENCE_MISSING",
    "PARALLEL_FROM",
    "require_casadi",
    "reference_times",
    "reference_workers",
]

PARALLEL_FROM = 20
"""Fewer starts than this are solved in the calling process."""

REFERENCE_FILE = "reference_times.json"
"""Where a run dir keeps the reference time of each start its 3-D task flew."""

REFERENCE_MISSING = (
    "the 3-D tasks' time over the optimum is their CasADi reference, which needs the `reference` extra: "
    "pip install -e '.[reference]'"
)


def require_casadi() -> None:
    """:class:`ConfigError` (:data:`REFERENCE_MISSING`, one line) unless casadi can be imported."""
    try:
        import casadi  # noqa: F401
    except ImportError:
        raise ConfigError(REFERENCE_MISSING) from None


def usable_cpus() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _solve(job: tuple[ClimbProblem, npt.NDArray[np.float64], npt.NDArray[np.float64]]) -> float:
    problem, start, target = job
    return float(reference_time(problem, start, target))


@contextlib.contextmanager
def _mapper(workers: int) -> Iterator[Callable[..., Iterator[float]]]:
    """``map`` over ``workers`` processes (spawned: CasADi and IPOPT need no state of ours), or in this process."""
    if workers <= 1:
        yield map
        return
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        yield lambda fn, jobs: pool.map(fn, jobs, chunksize=2)


def reference_workers(todo: int, workers: Optional[int] = None) -> int:
    """How many processes solve ``todo`` starts: ``workers`` (default: every usable CPU), one below
    :data:`PARALLEL_FROM` starts (starting processes costs more than it saves) and in a daemonic process (which
    may not have children)."""
    if todo < PARALLEL_FROM or multiprocessing.current_process().daemon:
        return 1
    return max(1, min(todo, usable_cpus() if workers is None else workers))


def reference_times(
    task: str,
    params: Any,
    starts: npt.ArrayLike,
    targets: npt.ArrayLike,
    cache: Optional[ReferenceCache] = None,
    say: Callable[[str], None] = lambda line: print(line, flush=True),
    workers: Optional[int] = None,
) -> npt.NDArray[np.float64]:
    """The reference time [s] of each start ((k, 6) env states, (k, 3 | 4) targets) of ``task`` with ``params``
    (``Position3DParams`` / ``Endpoint3DParams``), nan where no guess converged. Starts ``cache`` holds are read
    from it, the others solved, added and saved (every tenth of them, so an interrupted solve keeps its work);
    ``say`` gets a line before the solving and one per tenth solved. The starts are solved on ``workers``
    processes (:func:`reference_workers`); each start's solve is the same computation wherever it runs, so the
    times do not depend on how many."""
    problem = ClimbProblem.of_params(params)
    starts, targets = np.asarray(starts, dtype=np.float64), np.asarray(targets, dtype=np.float64)
    keys = [start_key(task, s, t) for s, t in zip(starts, targets)]
    if cache is not None:
        cache.check(task, problem)
    known = {} if cache is None else cache.times
    first: dict[str, int] = {}
    for i, key in enumerate(keys):
        first.setdefault(key, i)  # a start given twice is solved once
    todo = [i for key, i in first.items() if key not in known]
    solved: dict[str, float] = {}
    if todo:
        require_casadi()
        processes = reference_workers(len(todo), workers)
        kept = f", kept in {cache.path}" if cache is not None else ""
        on = f" on {processes} processes" if processes > 1 else ""
        say(f"{task}: solving the optimal-control reference of {len(todo)} starts (CasADi, about 0.5 s each{on}{kept})")
        every, started = max(1, len(todo) // 10), time.perf_counter()
        with _mapper(processes) as mapped:
            jobs = ((problem, starts[i], targets[i]) for i in todo)
            for done, (i, value) in enumerate(zip(todo, mapped(_solve, jobs)), start=1):
                solved[keys[i]] = value
                if cache is not None:
                    cache.times[keys[i]] = value
                if done % every == 0 or done == len(todo):
                    if cache is not None:
                        cache.save()
                    say(f"{task}: reference {done}/{len(todo)} starts solved ({time.perf_counter() - started:.0f} s)")
    times = np.array([solved[key] if key in solved else known[key] for key in keys], dtype=np.float64)
    return np.where(np.isfinite(times), times, np.nan)
