"""Seeds side by side, whole runs (a command, never a test): ``python -m ddpg_uav.bench.seed_group``.

The wall time of one training process of N members (``train.num_seeds=N``) against one process of one seed, for
N = 1, 2, 5, 10, 20 (``--members``) at hidden sizes [64, 64] and [256, 256] (``--sizes``; [256, 256] takes
``--members-256``, default 1 and 5), and per seed against Stable-Baselines3's DDPG run as its users run seeds: one
process per seed, at most one per core at a time (``--cores`` of them side by side, one torch thread each), so
that N seeds cost ceil(N / cores) x one SB3 process and a seed costs that process's wall over ``cores``.

Every run is a whole process through the real CLI (``ddpg_uav.bench.training.run_process``: start-up, Hydra, the
members' final validation and test reports included), at the equal settings of the SB3 comparison
(docs/performance.md, "Against Stable-Baselines3": 1 env per seed, batch 256, 1000 warm-up transitions, one
update per transition, Gaussian noise 0.1, the same learning rates, tau, gamma and buffer), a fixed budget of
``--steps`` transitions per seed (20k), no early stop, no restart. The repeats are interleaved (every way once,
then again), medians over them, ratios taken repeat by repeat. The machine is shared and may be busy: compare the
ratios of one run, never numbers across runs. ``--json PATH`` also writes the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ddpg_uav.bench.training import ours_command, run_process, sb3_command, temp_run_dir


def ours_arguments(hidden: int, steps: int, members: int, threads: int = 0) -> list[str]:
    """Our overrides: the equal settings of the SB3 comparison at [hidden, hidden], ``members`` seeds side by side
    from seed 1000, the whole budget (no stop score, no restart), ``threads`` torch threads (0: automatic)."""
    return (
        "agent.extras.smooth_temporal=0 agent.extras.n_steps=1 task.step_turn_obs=false task.w_overload=0.5 "
        "train.mirror_transitions=true "
        f"agent.hidden_sizes=[{hidden},{hidden}] agent.batch_size=256 agent.buffer_size=1000000 agent.actor_lr=1e-3 "
        "agent.critic_lr=1e-3 agent.tau=0.005 agent.gamma=0.99 agent.noise=gaussian agent.noise_sigma=0.1 "
        "train.num_envs=1 train.updates_per_step=1 train.learning_starts=1000 train.stop_at_success=null "
        f"train.restart_below=null train.total_steps={steps} train.log_every={steps} seed=1000 "
        f"train.num_seeds={members} train.torch_threads={threads}"
    ).split()


def sb3_arguments(hidden: int, steps: int, seed: int) -> list[str]:
    return (
        f"--steps {steps} --hidden {hidden} {hidden} --learning-starts 1000 --noise-sigma 0.1 --batch-size 256 "
        f"--learning-rate 1e-3 --log-every {steps} --threads 1 --seed {seed}"
    ).split()


def ours_wall(hidden: int, steps: int, members: int, threads: int, timeout_s: float) -> float:
    run = run_process(ours_command(ours_arguments(hidden, steps, members, threads), temp_run_dir()), timeout_s)
    if run["returncode"] != 0:
        tail = "\n".join(line for _, line in run["lines"][-15:])
        raise RuntimeError(f"our run of {members} members at [{hidden},{hidden}] failed:\n{tail}")
    return float(run["wall_s"])


def sb3_wall_per_seed(hidden: int, steps: int, cores: int, timeout_s: float) -> float:
    """Wall seconds of ``cores`` SB3 processes started together (one seed each), over ``cores``: one seed's cost
    when seeds run one process per core."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    t0 = time.perf_counter()
    procs = [
        subprocess.Popen(
            sb3_command(sb3_arguments(hidden, steps, 1000 + k)),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for k in range(cores)
    ]
    for proc in procs:
        _, err = proc.communicate(timeout=timeout_s)
        if proc.returncode != 0:
            raise RuntimeError(f"SB3 at [{hidden},{hidden}] failed: {err[-2000:]}")
    return (time.perf_counter() - t0) / cores


def _median(values: Sequence[float]) -> float:
    return float(statistics.median(values))


def measure_size(
    hidden: int, counts: Sequence[int], steps: int, repeats: int, cores: int, sb3: bool, threads: int, timeout_s: float
) -> dict[str, Any]:
    """Every way at [hidden, hidden], interleaved over ``repeats``: our wall per N, SB3's per seed."""
    walls: dict[int, list[float]] = {n: [] for n in counts}
    sb3_per_seed: list[float] = []
    for r in range(repeats):
        for n in counts:
            walls[n].append(ours_wall(hidden, steps, n, threads, timeout_s))
            print(f"[{hidden},{hidden}] repeat {r + 1}/{repeats}: {n} member(s) {walls[n][-1]:.1f} s", flush=True)
        if sb3:
            sb3_per_seed.append(sb3_wall_per_seed(hidden, steps, cores, timeout_s))
            print(f"[{hidden},{hidden}] repeat {r + 1}/{repeats}: SB3 {sb3_per_seed[-1]:.1f} s a seed", flush=True)
    one = walls[counts[0]]
    rows = []
    for n in counts:
        ratios = [w / base for w, base in zip(walls[n], one)]
        row: dict[str, Any] = {
            "members": n,
            "wall_s": walls[n],
            "wall_s_median": _median(walls[n]),
            "x_one_seed_median": _median(ratios),
            "per_seed_s_median": _median([w / n for w in walls[n]]),
        }
        if sb3_per_seed:
            row["per_seed_x_sb3_median"] = _median([w / n / s for w, s in zip(walls[n], sb3_per_seed)])
        rows.append(row)
    return {"hidden": [hidden, hidden], "rows": rows, "sb3_per_seed_s": sb3_per_seed}


def _print(results: dict[str, Any]) -> None:
    for size in results["sizes"]:
        h = size["hidden"]
        print(f"\n[{h[0]},{h[1]}], {results['steps']} transitions a seed, {results['repeats']} repeats (medians):")
        print("| members | wall | x one seed | per seed | per seed x SB3 |")
        print("|---:|---:|---:|---:|---:|")
        for row in size["rows"]:
            vs = row.get("per_seed_x_sb3_median")
            print(
                f"| {row['members']} | {row['wall_s_median']:.1f} s | {row['x_one_seed_median']:.2f}x | "
                f"{row['per_seed_s_median']:.1f} s | {'-' if vs is None else f'{vs:.3f}x'} |"
            )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m ddpg_uav.bench.seed_group", description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20_000, help="transitions a seed")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 256])
    parser.add_argument("--members", type=int, nargs="+", default=[1, 2, 5, 10, 20], help="N at [64, 64]")
    parser.add_argument("--members-256", type=int, nargs="+", default=[1, 5], help="N at [256, 256]")
    parser.add_argument("--cores", type=int, default=os.cpu_count() or 1, help="SB3 processes side by side")
    parser.add_argument("--no-sb3", action="store_true", help="leave Stable-Baselines3 out")
    parser.add_argument("--threads", type=int, default=0, help="our train.torch_threads (0: automatic)")
    parser.add_argument("--timeout", type=float, default=3600.0, help="seconds one process may take")
    parser.add_argument("--json", type=Path, default=None)
    return parser


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    args = _parser().parse_args(argv)
    results: dict[str, Any] = {
        "command": "python -m ddpg_uav.bench.seed_group " + " ".join(sys.argv[1:] if argv is None else argv),
        "steps": args.steps,
        "repeats": args.repeats,
        "cores": args.cores,
        "threads": args.threads,
        "cpu": _cpu_name(),
        "sizes": [],
    }
    for hidden in args.sizes:
        counts = args.members if hidden != 256 else args.members_256
        results["sizes"].append(
            measure_size(
                hidden, counts, args.steps, args.repeats, args.cores, not args.no_sb3, args.threads, args.timeout
            )
        )
        if args.json is not None:  # after each size: a long run that is stopped keeps what it measured
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(results, indent=2) + "\n")
    _print(results)
    return results


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                flags = Path("/proc/cpuinfo").read_text()
                return line.split(":", 1)[1].strip() + (" (AVX-512)" if "avx512f" in flags else " (AVX2, no AVX-512)")
    except OSError:
        pass
    return "unknown"


if __name__ == "__main__":
    main()
