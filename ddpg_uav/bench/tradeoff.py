"""Flight time against command activity, one point per measured position run: the picture of docs/results.md's
"Why the default flies long and chatters".

``python -m ddpg_uav.bench.tradeoff --out docs/tradeoff.png FILE.json ...`` reads the recorded runs of each file
(a ``runs`` list, or ``make_train_alone``: each run's ``command`` with its best.pt's test ``time_ratio_mean`` and
command rate), groups them by their command without ``seed=N`` and ``train.total_steps=N`` (the budget only caps
a run that validation stops first), and draws each run at (mean abs(dN_a/dt), time / optimum). Pure pursuit is
flown here on the test starts of seeds 0-4 (1000 each, the default position task; its mean is drawn), with the
issue's target region: no slower than 1.01x the optimum, no busier than pure pursuit. Runs that did not learn
(no time ratio recorded) are counted in the legend, not drawn.
"""

from __future__ import annotations

import argparse
import json
import re
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddpg_uav.config import EvalConfig, PositionTaskConfig
from ddpg_uav.evaluation.episodes import run_episodes, summarize
from ddpg_uav.evaluation.report import time_to_goal_ratio
from ddpg_uav.reference.baselines import make_baseline
from ddpg_uav.tasks import Task

TEST_SEED = EvalConfig().seed_offset  # a run of seed=N tests on the held-out starts of seed TEST_SEED + N
TARGET_TIME_RATIO = 1.01
_DROPPED = re.compile(r"^(seed|train\.total_steps)=")


@dataclass(frozen=True)
class RecordedRun:
    config: str  # the command's overrides, seed and budget left out ("default" for none)
    time_ratio: float | None  # None: the run did not learn
    command_rate: float | None
    validation: tuple[tuple[int, float], ...] = ()  # (transitions, validation success) per pass, if recorded
    seed: int | None = None  # the command's seed=N, if it names one

    @property
    def flown(self) -> bool:
        return self.time_ratio is not None and self.command_rate is not None


def config_of(command: str) -> str:
    """``make train TASK=position ARGS="seed=3 task.w_overload=0"`` -> ``task.w_overload=0``. The budget is kept
    where no validation stop can end the run first (``train.stop_at_success=null``): there it is the run's length."""
    args = re.search(r'ARGS="([^"]*)"', command)
    words = args.group(1).split() if args else []
    unstopped = "train.stop_at_success=null" in words
    kept = [a for a in words if not _DROPPED.match(a) or (unstopped and a.startswith("train.total_steps="))]
    return " ".join(kept) or "default"


def seed_of(command: str) -> int | None:
    """``make train TASK=position ARGS="seed=3 task.w_overload=0"`` -> 3; None when the command names no seed."""
    found = re.search(r'ARGS="(?:[^"]*\s)?seed=(\d+)', command)
    return int(found.group(1)) if found else None


def recorded_runs(path: Path) -> list[RecordedRun]:
    """The runs a bench JSON records, whichever of this project's two layouts it has."""
    data = json.loads(path.read_text())
    rows = data.get("runs") or data.get("make_train_alone")
    if not rows:
        raise ValueError(f"{path}: no 'runs' or 'make_train_alone' list of recorded runs")
    runs = []
    for row in rows:
        rate = row.get("command_rate_mean_per_s", row.get("command_rate_mean"))
        curve = tuple((int(step), float(value)) for step, value in row.get("validation_success", ()))
        command = row["command"]
        runs.append(RecordedRun(config_of(command), row.get("time_ratio_mean"), rate, curve, seed_of(command)))
    return runs


def read_runs(parser: argparse.ArgumentParser, files: Sequence[Path]) -> list[RecordedRun]:
    """Every file's recorded runs, or the parser's one-line error naming the file that is missing, not JSON or
    without runs."""
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        parser.error(f"no such file: {', '.join(missing)}")
    runs: list[RecordedRun] = []
    for path in files:
        try:
            runs += recorded_runs(path)
        except json.JSONDecodeError as err:
            parser.error(f"{path}: not JSON ({err})")
        except KeyError as err:
            parser.error(f"{path}: a recorded run has no {err}")
        except ValueError as err:
            parser.error(str(err))
    return runs


def pure_pursuit_point(seeds: Sequence[int] = range(5), episodes: int = 1000) -> tuple[float, float]:
    """(command rate [1/s], time / optimum) of pure pursuit, the mean over the test starts of runs ``seed=N``
    for N in ``seeds`` (a run of seed N tests on the starts of seed ``TEST_SEED + N``)."""
    task_cfg = PositionTaskConfig()
    task = Task.from_config(task_cfg)
    policy = make_baseline("pure_pursuit", task.name, task.params)
    points = []
    for seed in seeds:
        results = run_episodes(policy, task_cfg, episodes, TEST_SEED + seed, num_envs=min(episodes, 1000), record=0)
        summary = summarize(results, time_to_goal_ratio(task_cfg, results))
        points.append((float(summary["command_rate_mean"]), float(summary["time_ratio_mean"])))
    rate, ratio = np.mean(points, axis=0)
    return float(rate), float(ratio)


def shared_overrides(configs: Sequence[str]) -> list[str]:
    """The overrides every one of two or more configurations names, in the first one's order: said once in the
    figure's title instead of in every label (none for a single configuration, or where one is ``default``)."""
    if len(configs) < 2 or "default" in configs:
        return []
    common = set.intersection(*(set(c.split()) for c in configs))
    return [o for o in configs[0].split() if o in common]


def _short(overrides: Sequence[str]) -> str:
    return " ".join(overrides).replace("task.", "").replace("agent.", "")


def draw(
    runs: Sequence[RecordedRun],
    pursuit: tuple[float, float],
    out: Path,
    xlim: tuple[float, float] = (0.05, 100.0),
    ylim: tuple[float, float] = (0.995, 1.11),
) -> None:
    from matplotlib import pyplot as plt

    configs = list(dict.fromkeys(r.config for r in runs))
    shared = shared_overrides(configs)
    fig, ax = plt.subplots(figsize=(14, 6.5))
    ax.fill_between([1e-2, pursuit[0]], 0.99, TARGET_TIME_RATIO, color="tab:green", alpha=0.12, label="target")
    markers = "osD^v<>PXh*"
    colors = plt.get_cmap("tab20")
    for i, config in enumerate(configs):
        mine = [r for r in runs if r.config == config]
        flown = [r for r in mine if r.flown]
        failed = len(mine) - len(flown)
        short = _short([o for o in config.split() if o not in shared]) or "nothing else"
        label = f"{short} ({len(flown)} run{'s' * (len(flown) != 1)}{f', {failed} not learned' if failed else ''})"
        xs = [r.command_rate for r in flown]
        ys = [r.time_ratio for r in flown]
        ax.scatter(xs, ys, s=36, marker=markers[i % len(markers)], color=colors(i % 20), label=label)
    ax.scatter([pursuit[0]], [pursuit[1]], s=160, marker="*", color="black", label="pure pursuit", zorder=5)
    ax.set_xscale("log")
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel("mean abs(dN_a/dt) over the test flights [1/s]  (log)")
    ax.set_ylabel("flight time / optimum (mean)")
    title = "Position task: each run's best.pt on its seed's 1000 test starts"
    if shared:
        title += "\nevery run: " + "\n".join(textwrap.wrap(_short(shared), 110))
    ax.set_title(title, fontsize=10 if shared else None)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.subplots_adjust(left=0.06, right=0.53, bottom=0.09, top=0.94)
    fig.savefig(out, dpi=110, bbox_inches="tight")  # the legend grows with the configurations: never cut it
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m ddpg_uav.bench.tradeoff", description=__doc__.split("\n")[0])
    parser.add_argument("files", nargs="+", type=Path, help="bench JSON files of recorded position runs")
    parser.add_argument("--out", type=Path, default=Path("tradeoff.png"))
    parser.add_argument("--xlim", type=float, nargs=2, default=(0.05, 100.0), metavar=("LOW", "HIGH"))
    parser.add_argument("--ylim", type=float, nargs=2, default=(0.995, 1.11), metavar=("LOW", "HIGH"))
    args = parser.parse_args(argv)
    for name in ("xlim", "ylim"):
        low, high = getattr(args, name)
        if not (np.isfinite(low) and np.isfinite(high) and 0 < low < high):
            parser.error(f"--{name} needs 0 < LOW < HIGH, got {low} {high}")
    runs = read_runs(parser, args.files)
    pursuit = pure_pursuit_point()
    draw(runs, pursuit, args.out, tuple(args.xlim), tuple(args.ylim))
    flown = sum(r.flown for r in runs)
    print(f"pure pursuit: {pursuit[0]:.3f} per second, {pursuit[1]:.4f}x; {len(runs)} runs, {flown} flown")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
