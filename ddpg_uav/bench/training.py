"""Training benchmarks (commands, never tests): whole processes against Stable-Baselines3, time to a success
rate, throughput scaling, and peak memory. ``python -m ddpg_uav.bench`` runs them; this module holds the parts.

Every training run is its own process, timed from ``Popen`` to exit (interpreter start, imports, set-up,
training, final evaluation and report), with its peak RSS from ``os.wait4``. Ours goes through the real CLI
(``python -m ddpg_uav.cli.train``, Hydra and all) with the periodic evaluations and checkpoints pushed past the
end; Stable-Baselines3 through ``ddpg_uav.bench.sb3``. Both print ``step S/T | ... | success R`` lines (R: the
rolling success of the last 100 training episodes), which :func:`run_process` timestamps as they arrive.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ddpg_uav.training.layout import FINAL_METRICS

__all__ = [
    "OURS_QUIET",
    "first_crossing",
    "loop_times",
    "ours_command",
    "parse_progress",
    "run_process",
    "sb3_command",
    "throughput",
]

# Push evaluations and checkpoints past the end; keep the two evaluations at the end small, the validation
# pass that picks best.pt and the test report (part of the process, not of what is compared: SB3 evaluates
# nothing); progress lines (train.progress=true prints plain lines when not a tty).
OURS_QUIET: tuple[str, ...] = (
    "train.eval_every=1000000000",
    "train.checkpoint_every=1000000000",
    "train.progress=true",
    "train.eval_episodes=10",
    "eval.episodes=10",
    "eval.num_envs=10",
    "eval.figure_episodes=1",
)

_PROGRESS = re.compile(r"step (\d+)/\d+.*?\|\s*success ([0-9.]+)")


def ours_command(overrides: Sequence[str], run_dir: str) -> list[str]:
    """``python -m ddpg_uav.cli.train task=position <quiet> <overrides> hydra.run.dir=<run_dir>``."""
    return [
        sys.executable,
        "-m",
        "ddpg_uav.cli.train",
        "task=position",
        *OURS_QUIET,
        *overrides,
        f"hydra.run.dir={run_dir}",
    ]


def sb3_command(args: Sequence[str]) -> list[str]:
    """``python -m ddpg_uav.bench.sb3 <args>``."""
    return [sys.executable, "-m", "ddpg_uav.bench.sb3", *args]


def parse_progress(lines: Sequence[tuple[float, str]]) -> list[tuple[float, int, float]]:
    """(seconds since start, step, rolling success) of every progress line that reports a success rate."""
    out = []
    for t, line in lines:
        m = _PROGRESS.search(line)
        if m:
            out.append((t, int(m.group(1)), float(m.group(2))))
    return out


def first_crossing(curve: Sequence[tuple[float, int, float]], threshold: float) -> dict[str, Any]:
    """When the rolling success first reaches ``threshold`` (seconds, steps; None if never), and how well it
    holds afterwards: the fraction of later log points at >= threshold - 0.05, and the last value."""
    hit = next((i for i, (_, _, s) in enumerate(curve) if s >= threshold), None)
    out: dict[str, Any] = {
        "seconds": None,
        "steps": None,
        "held_fraction": None,
        "final_success": curve[-1][2] if curve else None,
        "max_success": max((s for _, _, s in curve), default=None),
    }
    if hit is not None:
        later = [s for _, _, s in curve[hit:]]
        out.update(
            seconds=curve[hit][0],
            steps=curve[hit][1],
            held_fraction=float(np.mean([s >= threshold - 0.05 for s in later])),
        )
    return out


def run_process(cmd: Sequence[str], timeout_s: float, env: dict[str, str] | None = None) -> dict[str, Any]:
    """Run ``cmd`` to completion: wall seconds (start to exit), peak RSS bytes (``ru_maxrss`` of this child
    alone, from ``os.wait4``), return code, and every output line with its arrival time in seconds."""
    full_env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
    t0 = time.perf_counter()
    proc = subprocess.Popen(list(cmd), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=full_env)
    timer = threading.Timer(timeout_s, proc.kill)
    timer.start()
    lines: list[tuple[float, str]] = []
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append((time.perf_counter() - t0, line.rstrip("\n")))
        _, status, usage = os.wait4(proc.pid, 0)
    finally:
        timer.cancel()
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    return {
        "wall_s": wall,
        "peak_rss_bytes": int(usage.ru_maxrss) * 1024,
        "returncode": proc.returncode,
        "lines": lines,
        "timed_out": wall >= timeout_s,
    }


def throughput(
    num_envs: int,
    updates_per_step: int,
    batch_size: int = 256,
    hidden_sizes: Sequence[int] = (64, 64),
    min_time_s: float = 1.5,
    seed: int = 0,
) -> dict[str, Any]:
    """Training-loop throughput in one process: the loop of ``ddpg_uav.cli.train`` (act, Gaussian noise, clip,
    vector env step, buffer add, ``updates_per_step`` updates from one ``sample_many``), on the position task,
    after a warm-up. Returns env transitions/s, gradient updates/s and microseconds per transition."""
    import gymnasium as gym
    import torch

    import ddpg_uav  # noqa: F401  (registers the envs)
    from ddpg_uav.agent.buffer import ReplayBuffer
    from ddpg_uav.agent.ddpg import DDPG, AgentConfig
    from ddpg_uav.agent.noise import GaussianNoise
    from ddpg_uav.agent.scaling import scale_action

    torch.set_flush_denormal(True)  # as train.flush_denormal's default
    envs = gym.make_vec("UAVPosition-v0", num_envs=num_envs)
    obs_dim = int(np.prod(envs.single_observation_space.shape))
    act_dim = int(np.prod(envs.single_action_space.shape))
    low, high = envs.single_action_space.low, envs.single_action_space.high
    cfg = AgentConfig(hidden_sizes=list(hidden_sizes), batch_size=batch_size, buffer_size=1_000_000)
    agent = DDPG(obs_dim, act_dim, cfg, torch.device("cpu"), seed)
    buf = ReplayBuffer(cfg.buffer_size, obs_dim, act_dim, torch.device("cpu"), seed)
    noise = GaussianNoise(num_envs, act_dim, 0.1, np.random.default_rng(seed))
    obs, _ = envs.reset(seed=seed)

    def vector_step() -> None:
        nonlocal obs
        action = np.clip(agent.act(obs) + noise.sample(), -1.0, 1.0).astype(np.float32)
        nxt, rew, term, trunc, info = envs.step(scale_action(action, low, high))
        final = info["final_obs"] if "final_obs" in info else nxt
        buf.add(obs, action, rew, final, term)
        obs = nxt
        for batch in buf.sample_many(updates_per_step, batch_size):
            agent.update(batch)

    while len(buf) < max(batch_size, 1000):
        vector_step()
    steps, t0, elapsed = 0, time.perf_counter(), 0.0
    while elapsed < min_time_s or steps < 5:
        vector_step()
        steps += 1
        elapsed = time.perf_counter() - t0
    envs.close()
    transitions = steps * num_envs
    return {
        **{"num_envs": num_envs, "updates_per_step": updates_per_step, "batch_size": batch_size},
        "hidden_sizes": list(hidden_sizes),
        "seconds": elapsed,
        "transitions_per_s": transitions / elapsed,
        "updates_per_s": steps * updates_per_step / elapsed,
        "us_per_transition": 1e6 * elapsed / transitions,
    }


def loop_times(run_dir: str) -> dict[str, Any]:
    """The seconds of each training-loop phase of our finished run in ``run_dir`` (``train_loop_time_s`` of its
    eval/metrics.json, :mod:`ddpg_uav.training.phase_times`)."""
    path = Path(run_dir) / FINAL_METRICS
    try:
        return dict(json.loads(path.read_text())["train_loop_time_s"])
    except (OSError, ValueError, KeyError) as err:
        raise RuntimeError(f"our run left no loop times in {path}: {err}") from None


def temp_run_dir() -> str:
    """A fresh directory for one benchmark run's outputs."""
    return tempfile.mkdtemp(prefix="ddpg_uav_bench_")
