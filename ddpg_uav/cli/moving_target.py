"""``python -m ddpg_uav.cli.moving_target --json results/intercept/baselines.json``: the guidance laws of
``ddpg_uav.reference.guidance`` on fixed starts of the moving-target tasks, per target motion, with the exact
optimum (``ddpg_uav.reference.capture``) where there is one (straight and turning targets).

Each (task, motion) draws ``--starts`` starts once (``reset(seed=--seed)`` of a vector env of that many aircraft,
``target_motion`` = the motion), and every law flies the same ones. A row gives the share of starts that succeed
(each aircraft's first episode), the median flight time of the successes, and their flight time over the optimum
(median and max), over the successes whose optimum root is continuous (abs(residual) <= 1 m: there the optimum is
exact; elsewhere it is only a lower bound, see ``ddpg_uav.reference.capture``; the count of those is given).
docs/intercept.md's table is generated from the JSON (``python -m ddpg_uav.cli.docs``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ddpg_uav.envs.intercept import InterceptVectorEnv, TailEntryVectorEnv
from ddpg_uav.files import atomic_write
from ddpg_uav.reference.capture import capture_time
from ddpg_uav.reference.guidance import fly_first_episodes, guidance_laws_for, make_guidance_law

MOTIONS = ("straight", "turn", "weave", "evade")
ENVS: dict[str, type[InterceptVectorEnv] | type[TailEntryVectorEnv]] = {
    "intercept": InterceptVectorEnv,
    "tail_entry": TailEntryVectorEnv,
}
EXACT_RESIDUAL = 1.0  # [m]: |f(T)| at the root within this, the optimum is exact (f continuous there)


def optimum(task: str, env: Any, starts: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(optimal time [s] or nan, whether it is exact) of each start."""
    p = env.params
    tolerance = getattr(p, "heading_tolerance", None) if task == "tail_entry" else None
    horizon = p.max_steps * p.dt
    found = capture_time(starts[:, [3, 5, 2]], targets, p.speed, p.na_max, p.d_min, tolerance, p.g, horizon=horizon)
    return found.time, np.abs(found.residual) <= EXACT_RESIDUAL


def row(
    task: str, motion: str, law: str, starts: int, seed: int, optimal: Optional[tuple[np.ndarray, np.ndarray]]
) -> dict[str, Any]:
    env = ENVS[task](starts, {"target_motion": motion})
    success, flight, _, _ = fly_first_episodes(env, make_guidance_law(law, task, env.params), seed)
    out: dict[str, Any] = {
        "task": task,
        "motion": motion,
        "law": law,
        "starts": starts,
        "success": float(success.mean()),
        "time_median_s": statistics.median(flight[success].tolist()) if success.any() else None,
    }
    if optimal is not None:
        time, exact = optimal
        use = success & exact & np.isfinite(time) & (time > 0)
        ratio = (flight[use] / time[use]).tolist()
        out.update(
            ratio_median=statistics.median(ratio) if ratio else None,
            ratio_max=max(ratio) if ratio else None,
            ratio_starts=len(ratio),
            optimum_lower_bound_only=int((np.isfinite(time) & ~exact).sum()),
        )
    return out


def measure(starts: int, seed: int) -> dict[str, Any]:
    rows = []
    for task, env_type in ENVS.items():
        for motion in MOTIONS:
            optimal = None
            if motion in ("straight", "turn"):
                env = env_type(starts, {"target_motion": motion})
                _, info = env.reset(seed=seed)
                optimal = optimum(task, env, info["state"], info["target"])
            for law in guidance_laws_for(task):
                rows.append(row(task, motion, law, starts, seed, optimal))
                print(json.dumps(rows[-1]), file=sys.stderr)
    command = f"python -m ddpg_uav.cli.moving_target --starts {starts} --seed {seed} --json <path>"
    return {"command": command, "starts": starts, "seed": seed, "rows": rows}


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--starts", type=int, default=200, help="fixed starts per (task, motion) (default 200)")
    parser.add_argument("--seed", type=int, default=4800, help="reset seed of the starts (default 4800)")
    parser.add_argument("--json", type=Path, default=None, help="write the results here (else: print them)")
    args = parser.parse_args(argv)
    if args.starts < 1:
        parser.error("--starts must be >= 1")
    result = measure(args.starts, args.seed)
    text = json.dumps(result, indent=2, allow_nan=False) + "\n"
    if args.json is None:
        print(text, end="")
    else:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(args.json, text)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
