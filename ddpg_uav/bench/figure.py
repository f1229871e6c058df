"""What one validation's TensorBoard figure costs the training loop: drawn inline vs in the figure worker.

``python -m ddpg_uav.bench.figure [--pairs 5] [--gap 2.0]``: the shipped position policy flies 1000 starts, and
its four recorded flights are drawn ``pairs`` times each way, interleaved; between drawing and collecting, the
caller sleeps ``gap`` seconds, as the loop trains on between two validations. Prints the seconds the caller spent
per figure (median and range) for each way. The worker's own drawing time is not counted: it runs on another CPU.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from typing import Any

from ddpg_uav.config import PositionTaskConfig
from ddpg_uav.evaluation.episodes import run_episodes
from ddpg_uav.evaluation.figure_worker import FigureRenderer
from ddpg_uav.policies import load_policy
from ddpg_uav.tasks import Task


def figure_costs(pairs: int, gap: float, warmup: float = 3.0) -> dict[str, list[float]]:
    """Seconds the caller spends per figure, ``{"inline": [...], "worker": [...]}``, ``pairs`` interleaved each;
    ``warmup`` seconds first, in which the worker starts (a run overlaps that with its warm-up)."""
    from torch.utils.tensorboard import SummaryWriter

    task = Task.from_config(PositionTaskConfig())
    trajectories = run_episodes(load_policy("position"), task, 1000, 7, 1000, record=4).trajectories
    costs: dict[str, list[float]] = {"inline": [], "worker": []}
    with tempfile.TemporaryDirectory() as logdir:
        writer = SummaryWriter(logdir)
        renderers = {"inline": FigureRenderer(background=False), "worker": FigureRenderer(background=True)}
        try:
            renderers["worker"].start()
            time.sleep(warmup)
            for k in range(pairs):
                for name, renderer in renderers.items():
                    start = time.perf_counter()
                    renderer.draw(writer, f"bench/{name}", k, task.name, task.params, trajectories)
                    spent = time.perf_counter() - start
                    time.sleep(gap)
                    start = time.perf_counter()
                    renderer.drain(writer)
                    costs[name].append(spent + time.perf_counter() - start)
        finally:
            for renderer in renderers.values():
                renderer.close(writer)
            writer.close()
    return costs


def main(argv: Any = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m ddpg_uav.bench.figure", description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=5, help="interleaved inline/worker pairs (default 5)")
    parser.add_argument("--gap", type=float, default=2.0, help="seconds between drawing and collecting (default 2)")
    args = parser.parse_args(argv)
    if args.pairs < 1 or args.gap < 0:
        parser.error(f"--pairs must be >= 1 and --gap >= 0, got {args.pairs} and {args.gap}")
    for name, values in figure_costs(args.pairs, args.gap).items():
        print(
            f"{name}: median {statistics.median(values) * 1e3:.0f} ms "
            f"(range {min(values) * 1e3:.0f}-{max(values) * 1e3:.0f}) per figure in the caller, {len(values)} figures"
        )


if __name__ == "__main__":
    main()
