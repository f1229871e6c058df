"""The 3-D tasks' optimal-control reference, checked and used (issue 47).

    python -m ddpg_uav.cli.climb_reference --check-planar 1000 --json results/climb/reference_checks.json
    python -m ddpg_uav.cli.climb_reference --baselines 50 --json results/climb/baselines.json

``--check-planar N``: the reference (``ddpg_uav.reference.optimal_control``) with level flight forced on N starts
of each planar task (UAVPosition-v0 and UAVEndpoint-v0, ``reset(seed=2024)``), against the closed-form optima
of ``ddpg_uav.reference.optimum``; and the Dubins-airplane variant against its low-altitude closed form on 5
starts. ``--baselines N``: on N fixed starts of each 3-D task (``reset(seed=0)``), the reference time (kept in
``results/climb/reference_cache.json`` by start) and the pursuit and reference-follower baselines' success and
time over it. Both write one JSON (``--json``), which ``make docs`` turns into docs/climb.md's tables.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ddpg_uav.envs.base import UAVVectorEnv
from ddpg_uav.envs.endpoint import EndpointVectorEnv
from ddpg_uav.envs.endpoint3d import Endpoint3DVectorEnv
from ddpg_uav.envs.position import PositionVectorEnv
from ddpg_uav.envs.position3d import Position3DVectorEnv
from ddpg_uav.files import atomic_write
from ddpg_uav.reference.climb_baselines import ClimbPursuit, ReferenceFollower, fly_episodes
from ddpg_uav.reference.optimal_control import (
    ClimbProblem,
    ReferenceCache,
    dubins_airplane_time,
    solve_reference,
)
from ddpg_uav.reference.optimum import endpoint_min_time, position_min_time

CACHE = "results/climb/reference_cache.json"


def _planar(task: str, n: int) -> dict[str, Any]:
    env: UAVVectorEnv[Any] = PositionVectorEnv(n) if task == "position" else EndpointVectorEnv(n)
    _, info = env.reset(seed=2024)
    p, s, t = env.params, info["state"], info["target"]
    if task == "position":
        exact = position_min_time(s[:, 3], s[:, 5], s[:, 2], t[:, 0], t[:, 1], p.speed, p.na_max, p.d_min)
    else:
        args = (s[:, 3], s[:, 5], s[:, 2], t[:, 0], t[:, 1], t[:, 2])
        exact = endpoint_min_time(*args, p.speed, p.na_max, p.d_min, p.heading_tolerance)
    problem = ClimbProblem.of_params(p, level=True)
    began = time.perf_counter()
    times = np.array([solve_reference(problem, a, b).time for a, b in zip(s, t)])
    relative = (times - exact) / exact
    return {
        "starts": n,
        "within_1e-3": int((np.abs(relative) <= 1e-3).sum()),
        "median_abs_relative": float(np.median(np.abs(relative))),
        "max_abs_relative": float(np.abs(relative).max()),
        "min_relative": float(relative.min()),
        "max_relative": float(relative.max()),
        "solve_s_per_start": (time.perf_counter() - began) / n,
    }


def _dubins_airplane(n: int) -> dict[str, Any]:
    problem = ClimbProblem(nv_max=200.0, d_min=0.1, heading_tolerance=1e-4, radius_floor=True, intervals=80)
    rng = np.random.default_rng(0)
    rows = []
    for _ in range(n):
        start = np.array([200.0, 0.0, rng.uniform(-3, 3), 25e3 + rng.uniform(-4e3, 4e3), 2500.0, 25e3])
        start[4] += rng.uniform(-400, 400)
        start[5] += rng.uniform(-4e3, 4e3)
        target = np.array([25e3, 2500.0, 25e3, rng.uniform(-3, 3)])
        closed, solved = dubins_airplane_time(problem, start, target), solve_reference(problem, start, target).time
        rows.append({"closed_form_s": closed, "reference_s": solved, "relative": (solved - closed) / closed})
    return {"starts": n, "problem": "nv_max=200, d_min=0.1 m, tolerance=1e-4 rad, radius_floor", "rows": rows}


def check_planar(n: int) -> dict[str, Any]:
    """The checks of ``--check-planar`` as one JSON-ready dict."""
    return {
        "command": f"python -m ddpg_uav.cli.climb_reference --check-planar {n}",
        "position": _planar("position", n),
        "endpoint": _planar("endpoint", n),
        "dubins_airplane": _dubins_airplane(5),
    }


def _task_baselines(task: str, n: int, cache: ReferenceCache) -> dict[str, Any]:
    env = Position3DVectorEnv(n) if task == "position3d" else Endpoint3DVectorEnv(n)
    _, info = env.reset(seed=0)
    p, starts, targets = env.params, info["state"], info["target"]
    problem = ClimbProblem.of_params(p)
    reference = np.array([cache.time(task, problem, s, t) for s, t in zip(starts, targets)])
    # the follower flies a path into a slightly smaller success set, so that flying it at the decision cycle
    # (a decision's controls are the mean over the intervals it spans) still ends inside the env's
    tol = getattr(p, "heading_tolerance", None)
    inner = dataclasses.replace(problem, d_min=0.95 * p.d_min, heading_tolerance=None if tol is None else 0.8 * tol)
    plans = [solve_reference(inner, s, t) for s, t in zip(starts, targets)]
    out: dict[str, Any] = {
        "starts": n,
        "reference_median_s": float(np.median(reference)),
        "reference_max_s": float(reference.max()),
        "max_steps_s": p.max_steps * p.dt,
        "baselines": {},
    }
    policies = {"pursuit": ClimbPursuit(p), "reference follower": ReferenceFollower(p, plans, p.max_steps)}
    for name, policy in policies.items():
        fresh = Position3DVectorEnv(n) if task == "position3d" else Endpoint3DVectorEnv(n)
        result = fly_episodes(fresh, policy, starts, targets)
        ok = result["success"]
        ratio = result["time"][ok] / reference[ok]
        out["baselines"][name] = {
            "success": float(ok.mean()),
            "time_over_reference_median": float(np.median(ratio)) if ratio.size else None,
            "time_over_reference_max": float(ratio.max()) if ratio.size else None,
        }
    return out


def baselines(n: int, cache_path: str = CACHE) -> dict[str, Any]:
    """The table of ``--baselines`` as one JSON-ready dict (the reference times cached in ``cache_path``)."""
    cache = ReferenceCache(cache_path)
    out = {
        "command": f"python -m ddpg_uav.cli.climb_reference --baselines {n}",
        "position3d": _task_baselines("position3d", n, cache),
        "endpoint3d": _task_baselines("endpoint3d", n, cache),
    }
    cache.save()
    return out


def _count(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text}")
    return value


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ddpg_uav.cli.climb_reference", description=__doc__.split("\n")[0])
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--check-planar", type=_count, metavar="N", help="N starts of each planar task")
    what.add_argument("--baselines", type=_count, metavar="N", help="N fixed starts of each 3-D task")
    parser.add_argument("--json", type=Path, required=True, help="where to write the result")
    parser.add_argument("--cache", default=CACHE, help=f"the reference times by start (default {CACHE})")
    args = parser.parse_args(argv)
    try:
        import casadi  # noqa: F401
    except ImportError:
        print("error: the reference needs casadi: pip install -e '.[reference]'", file=sys.stderr)
        return 2
    began = time.perf_counter()
    result = check_planar(args.check_planar) if args.check_planar else baselines(args.baselines, args.cache)
    result["wall_s"] = round(time.perf_counter() - began, 1)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(args.json, json.dumps(result, indent=1, default=lambda v: None if v is None else float(v)) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k != "dubins_airplane"}, indent=1)[:2000])
    return 0 if math.isfinite(result["wall_s"]) else 1


if __name__ == "__main__":
    sys.exit(main())
