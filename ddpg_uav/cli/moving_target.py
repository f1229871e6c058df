"""``python -m ddpg_uav.cli.moving_target --json results/intercept/baselines.json``: the guidance laws of
``ddpg_uav.reference.guidance`` on fixed starts of the moving-target tasks, per target motion, with the exact
optimum (``ddpg_uav.reference.capture``) where there is one (straight and turning targets).

Each (task, motion) draws ``--starts`` starts once (``reset(seed=--seed)`` of a vector env of that many aircraft,
``target_motion`` = the motion), and every law flies the same ones. A row gives the share of starts that succeed
(each aircraft's first episode), the median flight time of the successes, and their flight time over the optimum
(median and max), over the successes whose optimum root is continuous (abs(residual) <= 1 m: there the optimum is
exact; elsewhere it is only a lower bound, see ``ddpg_uav.reference.capture``; the count of those is given), and
which start (its index among the ``--starts``) has the largest ratio. docs/intercept.md's table is generated from
the JSON (``python -m ddpg_uav.cli.docs``). ``--figure PATH`` also draws the intercept start (straight target) whose
worst law is slowest against the optimum: each law's track, the optimal path and the target's
(docs/intercept.png).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any, Optional

import numpy as np
from matplotlib.figure import Figure

from ddpg_uav.envs.intercept import InterceptVectorEnv, TailEntryVectorEnv
from ddpg_uav.evaluation.plotting import save_figure
from ddpg_uav.files import atomic_write
from ddpg_uav.reference.capture import EXACT_RESIDUAL, capture_time, target_pose_at
from ddpg_uav.reference.guidance import fly_first_episodes, guidance_laws_for, make_guidance_law
from ddpg_uav.sim.dubins import WORDS, dubins_path_points, shortest_dubins

MOTIONS = ("straight", "turn", "weave", "evade")
ENVS: dict[str, type[InterceptVectorEnv] | type[TailEntryVectorEnv]] = {
    "intercept": InterceptVectorEnv,
    "tail_entry": TailEntryVectorEnv,
}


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
            ratio_max_start=int(np.flatnonzero(use)[int(np.argmax(ratio))]) if ratio else None,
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


def _track(motion: str, state: np.ndarray, target: np.ndarray, law: str) -> tuple[np.ndarray, np.ndarray, bool]:
    """Our (x, z) and the target's (x, z) at every decision of one intercept episode under ``law``, and success."""
    env = InterceptVectorEnv(1, {"target_motion": motion})
    obs, info = env.reset(seed=0, options={"state": state[None], "target": target[None]})
    ours, theirs = [state[[3, 5]]], [target[:2]]
    policy = make_guidance_law(law, "intercept", env.params)
    for _ in range(env.params.max_steps):
        obs, _, terminated, truncated, info = env.step(policy(obs, info))
        ours.append(info["state"][0, [3, 5]])
        theirs.append(info["target_state"][0, [3, 5]])
        if terminated[0] or truncated[0]:
            break
    return np.array(ours), np.array(theirs), bool(info["success"][0])


def worst_start_figure(result: dict[str, Any], motion: str = "straight") -> Figure:
    """The intercept start (``motion`` target) with the largest time over the optimum of any law: each law's
    track, the optimal path (the Dubins path to the best pose on the d_min circle around the target at T*) and
    the target's track, top-down (east right, north up)."""
    from matplotlib import pyplot as plt  # after ddpg_uav.evaluation.plotting chose the file-only backend

    rows = [r for r in result["rows"] if r["task"] == "intercept" and r["motion"] == motion and r["ratio_max"]]
    worst = max(rows, key=lambda r: r["ratio_max"])
    env = InterceptVectorEnv(result["starts"], {"target_motion": motion})
    _, info = env.reset(seed=result["seed"])
    index = worst["ratio_max_start"]
    state, target = info["state"][index], info["target"][index]
    p = env.params
    best = float(optimum("intercept", env, info["state"][index : index + 1], target[None])[0][0])
    at = target_pose_at(target[None], np.array([best]))[0]
    ring, heading = (a.ravel() for a in np.meshgrid(np.linspace(0, 2 * np.pi, 720), np.linspace(-np.pi, np.pi, 360)))
    ends = np.stack([at[0] + p.d_min * np.cos(ring), at[1] + p.d_min * np.sin(ring), heading], 1)
    start = state[[3, 5, 2]]
    paths = shortest_dubins(np.repeat(start[None], len(ends), 0), ends, p.turn_radius)
    k = int(np.argmin(paths.length))
    path = dubins_path_points(start, WORDS[int(paths.word[k])], paths.segments[k], p.turn_radius)
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    longest = np.zeros((0, 2))
    for law in guidance_laws_for("intercept"):
        ours, theirs, _ = _track(motion, state, target, law)
        ax.plot(ours[:, 1] / 1e3, ours[:, 0] / 1e3, lw=1.2, label=f"{law}: {(len(ours) - 1) * p.dt:.1f} s")
        longest = theirs if len(theirs) > len(longest) else longest
    ax.plot(path[:, 1] / 1e3, path[:, 0] / 1e3, "k--", lw=1.5, label=f"optimal path: {best:.1f} s")
    ax.plot(longest[:, 1] / 1e3, longest[:, 0] / 1e3, "b:", lw=1.5, label="target")
    ax.plot(state[5] / 1e3, state[3] / 1e3, "ro", label="our start")
    ax.plot(target[1] / 1e3, target[0] / 1e3, "bo", label="target at t = 0")
    ax.add_patch(plt.Circle((at[1] / 1e3, at[0] / 1e3), p.d_min / 1e3, fill=False, ls="--", color="k"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("z (east) [km]")
    ax.set_ylabel("x (north) [km]")
    ax.legend(fontsize=7, loc="best")
    ax.set_title(f"intercept, {motion} target, start {index}: the slowest law {worst['ratio_max']:.2f}x the optimum\n"
                 "(dashed circle: d_min around the target at the optimal time)", fontsize=9)  # fmt: skip
    fig.tight_layout()
    return fig


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--starts", type=int, default=200, help="fixed starts per (task, motion) (default 200)")
    parser.add_argument("--seed", type=int, default=4800, help="reset seed of the starts (default 4800)")
    parser.add_argument("--json", type=Path, default=None, help="write the results here (else: print them)")
    parser.add_argument("--figure", type=Path, default=None, help="draw the intercept's slowest start here (PNG)")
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
    if args.figure is not None:
        save_figure(worst_start_figure(result), args.figure)
        print(f"wrote {args.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
