"""Validation success against transitions for every recorded run, one panel per configuration: the learning
curves behind a results table.

``python -m ddpg_uav.bench.curves --out docs/endpoint_learning.png --title "Endpoint task" FILE.json ...`` reads
the recorded runs of each file (:func:`ddpg_uav.bench.tradeoff.recorded_runs`; each run's
``validation_success``, the (transitions, success) of every validation pass training made, 1000 validation
starts each) and groups them by their command without ``seed=N`` and ``train.total_steps=N``. Each panel draws
its runs' curves and the dotted 99% line; a run's last point is where it stopped (the budget, or a validation
pass at 100%). Runs recorded without a curve are counted in the panel's title, not drawn, and so are runs whose
curve is the start of another's of the same seed (a shorter budget of the same run, or the run a longer one
resumed): the longer curve holds it.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path

from ddpg_uav.bench.tradeoff import RecordedRun, read_runs

TARGET_SUCCESS = 0.99


def longest_curves(runs: Sequence[RecordedRun]) -> list[RecordedRun]:
    """The runs with a curve, less those whose curve is a proper prefix of another's of the same seed."""
    with_curve = [r for r in runs if r.validation]

    def covered(run: RecordedRun) -> bool:
        n = len(run.validation)
        return any(
            o.seed == run.seed and len(o.validation) > n and tuple(o.validation[:n]) == tuple(run.validation)
            for o in with_curve
        )

    return [r for r in with_curve if not covered(r)]


def draw(runs: Sequence[RecordedRun], title: str, out: Path) -> None:
    from matplotlib import pyplot as plt

    configs = list(dict.fromkeys(r.config for r in runs))
    colors = plt.get_cmap("tab10")  # a seed has one colour in every panel
    columns = min(3, len(configs))
    rows = math.ceil(len(configs) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(5.2 * columns, 3.4 * rows), squeeze=False, sharey=True)
    for ax in axes.flat[len(configs) :]:
        ax.set_visible(False)
    for ax, config in zip(axes.flat, configs):
        mine = [r for r in runs if r.config == config]
        drawn = sorted(longest_curves(mine), key=lambda r: (r.seed is None, r.seed or 0))
        for run in drawn:
            steps, success = zip(*run.validation)
            color = None if run.seed is None else colors(run.seed % 10)
            label = "seed ?" if run.seed is None else f"seed {run.seed}"
            ax.plot([s / 1000 for s in steps], [100 * v for v in success], lw=1.0, marker=".", ms=3, color=color)
            ax.lines[-1].set_label(label)
        ax.legend(fontsize=6, loc="lower right")
        ax.axhline(100 * TARGET_SUCCESS, color="k", ls=":", lw=0.8)
        without = sum(not r.validation for r in mine)
        inside = len(mine) - without - len(drawn)
        count = f"{len(drawn)} run{'s' * (len(drawn) != 1)}" + (f", {without} without a curve" if without else "")
        count += f", {inside} as their starts" if inside else ""
        ax.set_title(f"{config.replace('task.', '').replace('agent.', '')} ({count})", fontsize=8)
        ax.set_ylim(0, 101)
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("transitions [thousands]")
    for ax in axes[:, 0]:
        ax.set_ylabel("validation success [%]")
    fig.suptitle(f"{title}: validation success (1000 starts) of every recorded run, a seed one colour throughout")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m ddpg_uav.bench.curves", description=__doc__.split("\n")[0])
    parser.add_argument("files", nargs="+", type=Path, help="bench JSON files of recorded runs")
    parser.add_argument("--out", type=Path, default=Path("learning.png"))
    parser.add_argument("--title", default="Recorded runs")
    args = parser.parse_args(argv)
    runs = read_runs(parser, args.files)
    drawn = sum(bool(r.validation) for r in runs)
    if not drawn:
        parser.error(f"no recorded run in {', '.join(map(str, args.files))} has a validation_success curve")
    draw(runs, args.title, args.out)
    configs = len(dict.fromkeys(r.config for r in runs))
    print(f"{len(runs)} runs ({drawn} with a curve) in {configs} configurations")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
