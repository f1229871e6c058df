"""Policies in wind and turbulence: ``python -m ddpg_uav.cli.robustness [--winds 0 5 10 20]
[--turbulence light moderate severe] [--policy LABEL=RUN ...]`` (``make robustness``).

For each task, each policy (the shipped one, any ``--policy label=<run dir or checkpoint>`` of that task, and
the hand-written baselines) and each flight condition, ``--episodes`` held-out test starts (seed ``--seed`` +
eval.seed_offset, as ``make eval``): success rate and time over the still-air optimum (so air that helps shows
below 1, air that hurts above). The conditions: each steady wind speed without turbulence, the wind blowing
from a direction uniform per episode; each Dryden turbulence level in still air; and the strongest wind with
the strongest turbulence. Writes ``<out>/robustness.json`` and ``<out>/robustness.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ddpg_uav.cli.common import checkpoint_task
from ddpg_uav.config import AttitudeTaskConfig, EvalConfig, PositionTaskConfig
from ddpg_uav.envs import Turbulence
from ddpg_uav.evaluation.episodes import PolicyFn, run_episodes, summarize
from ddpg_uav.evaluation.report import time_to_goal_ratio
from ddpg_uav.policies import load_policy, resolve_checkpoint
from ddpg_uav.reference.baselines import baselines_for, make_baseline
from ddpg_uav.tasks import Task
from ddpg_uav.training.checkpoint import CheckpointError, load_checkpoint

TASK_CONFIGS = {"position": PositionTaskConfig, "attitude": AttitudeTaskConfig}
WINDS = (0.0, 5.0, 10.0, 20.0)
TURBULENCE = (Turbulence.LIGHT, Turbulence.MODERATE, Turbulence.SEVERE)


def conditions(winds: Sequence[float], levels: Sequence[Turbulence]) -> list[tuple[float, Turbulence]]:
    """(wind speed, turbulence) pairs: every wind in smooth air, every level in still air, then the strongest
    of both together (when there are both)."""
    out = [(float(w), Turbulence.NONE) for w in winds]
    out += [(0.0, Turbulence(t)) for t in levels if (0.0, Turbulence(t)) not in out]
    if levels and max(winds, default=0.0) > 0:
        strongest = max((Turbulence(t) for t in levels), key=TURBULENCE.index)
        out.append((float(max(winds)), strongest))
    return out


def condition_label(wind: float, turbulence: Turbulence) -> str:
    """A table column's name: "10 m/s", "moderate", "20 m/s + severe"."""
    if turbulence is Turbulence.NONE:
        return f"{wind:g} m/s"
    return turbulence.value if wind == 0 else f"{wind:g} m/s + {turbulence.value}"


def trained_task(where: str) -> tuple[Path, Any]:
    """(checkpoint file, the task config its policy was trained on) of a shipped task name, run dir or file."""
    path = resolve_checkpoint(where)
    return path, checkpoint_task(path, load_checkpoint(path), None)


def _policies(task: str, extra: dict[str, tuple[Path, Any]], seed: int) -> dict[str, tuple[PolicyFn, Any]]:
    """label -> (policy, the task config it was trained on); baselines fly the default task."""
    out: dict[str, tuple[PolicyFn, Any]] = {}
    for label, (path, trained) in {"shipped": trained_task(task), **extra}.items():
        if Task.from_config(trained).name == task:
            out[label] = (load_policy(path), trained)
    for name in baselines_for(task):
        if name != "random":
            base = TASK_CONFIGS[task]()
            out[name] = (make_baseline(name, task, Task.from_config(base).params, np.random.default_rng(seed)), base)
    return out


def robustness(
    tasks: Sequence[str],
    flown_in: Sequence[tuple[float, Turbulence]],
    episodes: int,
    seed: int,
    extra: dict[str, tuple[Path, Any]],
) -> list[dict[str, Any]]:
    """One row per (task, policy, condition of :func:`conditions`); ``extra``: label -> :func:`trained_task`."""
    test_seed = seed + EvalConfig().seed_offset
    rows = []
    for task in tasks:
        for label, (policy, trained) in _policies(task, extra, seed).items():
            for wind, turbulence in flown_in:
                air = {"wind_speed": wind, "wind_speed_max": None, "wind_direction": None, "turbulence": turbulence}
                air_cfg = dataclasses.replace(trained, **air)
                flown = Task.from_config(air_cfg)
                started = time.perf_counter()
                results = run_episodes(policy, flown, episodes, test_seed, num_envs=min(episodes, 1000), record=0)
                m = summarize(results, time_to_goal_ratio(flown, results))
                rows.append(
                    {
                        "task": task,
                        "policy": label,
                        "trained_wind": [trained.wind_speed, trained.wind_speed_max],
                        "wind_speed": float(wind),
                        "turbulence": turbulence.value,
                        "turbulence_sigma": air_cfg.turbulence_intensity,
                        "altitude": air_cfg.flight_altitude,
                        "condition": condition_label(wind, turbulence),
                        "episodes": episodes,
                        "seed": test_seed,
                        "success_rate": m["success_rate"],
                        "time_ratio_mean": m.get("time_ratio_mean"),
                        "command_rate_mean": m.get("command_rate_mean"),
                        "wall_s": time.perf_counter() - started,
                    }
                )
                where = condition_label(wind, turbulence)
                print(f"{task:8} {label:24} {where:16}: success {m['success_rate']:.3f}", flush=True)
    return rows


def markdown(rows: Sequence[dict[str, Any]], command: str) -> str:
    columns = list(dict.fromkeys(r["condition"] for r in rows))
    levels = {(r["turbulence"], r["turbulence_sigma"], r["altitude"]): None for r in rows if r["turbulence"] != "none"}
    gusts = "; ".join(f"{level} {sigma:.2f} m/s rms at {altitude:g} m" for level, sigma, altitude in levels)
    lines = [
        "# Policies in wind and turbulence",
        "",
        f"`{command}`. Each cell: success rate / mean time over the still-air optimum, "
        f"{rows[0]['episodes'] if rows else 0} held-out starts (seed {rows[0]['seed'] if rows else '-'}). "
        "Wind from a direction uniform per episode; turbulence: Dryden, MIL-F-8785C medium/high altitude, along and "
        f"across the track ({gusts or 'none flown'}); the agent observes neither.",
        "",
        f"| task | policy | {' | '.join(columns)} |",
        "|---|---|" + "---|" * len(columns),
    ]
    for task in dict.fromkeys(r["task"] for r in rows):
        for policy in dict.fromkeys(r["policy"] for r in rows if r["task"] == task):
            cells = []
            for column in columns:
                (r,) = [x for x in rows if x["task"] == task and x["policy"] == policy and x["condition"] == column]
                ratio = r["time_ratio_mean"]
                cells.append(
                    f"{r['success_rate']:.1%} / {ratio:.3f}x" if ratio is not None else f"{r['success_rate']:.1%}"
                )
            lines.append(f"| {task} | {policy} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _label_path(text: str) -> tuple[str, str]:
    label, sep, where = text.partition("=")
    if not sep or not label or not where:
        raise argparse.ArgumentTypeError(f"--policy takes LABEL=<run dir or checkpoint>, got {text!r}")
    return label, where


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ddpg_uav.cli.robustness", description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", nargs="+", choices=list(TASK_CONFIGS), default=list(TASK_CONFIGS))
    parser.add_argument("--winds", nargs="+", type=float, default=list(WINDS), help="steady wind speeds [m/s]")
    parser.add_argument(
        "--turbulence",
        nargs="*",
        choices=[t.value for t in TURBULENCE],
        default=[t.value for t in TURBULENCE],
        help="Dryden turbulence levels, each flown in still air (none: no turbulence columns)",
    )
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0, help="test starts: seed + eval.seed_offset")
    parser.add_argument("--policy", type=_label_path, action="append", default=[], metavar="LABEL=RUN")
    parser.add_argument("--out", type=Path, default=Path("results"))
    args = parser.parse_args(argv)
    if args.episodes < 1 or any(not np.isfinite(w) or w < 0 for w in args.winds):
        parser.error("--episodes must be >= 1 and every --winds value a finite number >= 0")
    extra = {}
    for label, where in args.policy:
        try:
            extra[label] = trained_task(where)
        except CheckpointError as err:
            parser.error(f"--policy {label}={where}: {err}")
        name = Task.from_config(extra[label][1]).name
        if name not in args.tasks:
            parser.error(f"--policy {label}={where} is a policy of task {name}, not of {args.tasks}")
    flown_in = conditions(args.winds, [Turbulence(t) for t in args.turbulence])
    rows = robustness(args.tasks, flown_in, args.episodes, args.seed, extra)
    args.out.mkdir(parents=True, exist_ok=True)
    command = "python -m ddpg_uav.cli.robustness " + " ".join(argv if argv is not None else sys.argv[1:])
    (args.out / "robustness.json").write_text(json.dumps({"command": command.strip(), "rows": rows}, indent=2) + "\n")
    (args.out / "robustness.md").write_text(markdown(rows, command.strip()))
    print(f"wrote {args.out / 'robustness.json'}\nwrote {args.out / 'robustness.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
