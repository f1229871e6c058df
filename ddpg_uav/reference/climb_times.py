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

import time
from collections.abc import Callable
from typing import Any, Optional

import numpy as np
import numpy.typing as npt

from ddpg_uav.errors import ConfigError
from ddpg_uav.reference.optimal_control import ClimbProblem, ReferenceCache, reference_time, start_key

__all__ = ["REFERENCE_FILE", "REFERENCE_MISSING", "require_casadi", "reference_times"]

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


def reference_times(
    task: str,
    params: Any,
    starts: npt.ArrayLike,
    targets: npt.ArrayLike,
    cache: Optional[ReferenceCache] = None,
    say: Callable[[str], None] = lambda line: print(line, flush=True),
) -> npt.NDArray[np.float64]:
    """The reference time [s] of each start ((k, 6) env states, (k, 3 | 4) targets) of ``task`` with ``params``
    (``Position3DParams`` / ``Endpoint3DParams``), nan where no guess converged. Starts ``cache`` holds are read
    from it, the others solved, added and saved (every tenth of them, so an interrupted solve keeps its work);
    ``say`` gets a line before the solving and one per tenth solved."""
    problem = ClimbProblem.of_params(params)
    starts, targets = np.asarray(starts, dtype=np.float64), np.asarray(targets, dtype=np.float64)
    keys = [start_key(task, s, t) for s, t in zip(starts, targets)]
    todo = len(keys) if cache is None else len({k for k in keys if k not in cache.times})
    if todo:
        require_casadi()
        kept = f", kept in {cache.path}" if cache is not None else ""
        say(f"{task}: solving the optimal-control reference of {todo} starts (CasADi, about 0.5 s each{kept})")
    every, solved, started = max(1, todo // 10), 0, time.perf_counter()
    times = np.empty(len(keys))
    for i, (state, target, key) in enumerate(zip(starts, targets, keys)):
        if cache is not None and key in cache.times:
            times[i] = cache.time(task, problem, state, target)  # checks the cache is of this problem
            continue
        times[i] = reference_time(problem, state, target) if cache is None else cache.time(task, problem, state, target)
        solved += 1
        if solved % every == 0 or solved == todo:
            if cache is not None:
                cache.save()
            say(f"{task}: reference {solved}/{todo} starts solved ({time.perf_counter() - started:.0f} s)")
    return np.where(np.isfinite(times), times, np.nan)
