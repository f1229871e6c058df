"""Agent benchmark (a command, never a test): ``python -m ddpg_uav.bench.agent`` (``make bench-agent``).

Prints, for batch 256 and the UAV position task's dims (obs 3, action 1):
  * gradient updates per second of ``DDPG.update`` (critic step, actor step, soft update; eqs. 18, 21, 23)
    with its hand-derived gradients (``agent.gradients=auto``) and through autograd (``=autograd``),
    subnormals flushed as in training (``train.flush_denormal``), for the default networks and for
    hidden_sizes [64, 64] and [256, 256], at 1 and at all torch threads, alone and with the replay-buffer
    sample included; median of several repeats, with min-max;
  * the update at ``agent.precision=bfloat16`` beside float32 (native or emulated bfloat16: the CPU decides);
  * the update with torch's own kernels for every product (``agent.onednn_min_width=null``) and with oneDNN's
    for the hidden-to-hidden layers (``agent.onednn_min_width`` = the hidden width), and the ratio of the two;
  * the update with CAPS's temporal term (``agent.extras.smooth_temporal=0.05``) by hand (``agent.gradients=manual``)
    and through autograd (what ``auto`` takes with it), and the ratio of the two;
  * side by side, in the same run, the "minimal eager update", the plainest correct PyTorch DDPG update
    (zero_grad / backward / fused ``Adam.step``, requires_grad toggling for the actor step, ``_foreach_lerp_``)
    on the same networks, and the ratio of the two (the machine is shared and noisy: compare ratios, not
    absolute numbers);
  * the replay buffer's byte size and the measured peak-RSS growth of filling it at capacity 1e6.
``--json PATH`` also writes the numbers (for bench/results.json).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import statistics
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np
import torch

from ddpg_uav.agent.buffer import ReplayBatch, ReplayBuffer
from ddpg_uav.agent.ddpg import DDPG, AgentConfig, GradientMode, Precision, UpdateMetrics
from ddpg_uav.agent.fast.precision import native_bfloat16_missing
from ddpg_uav.errors import SlowPrecisionWarning
from ddpg_uav.training.loop import torch_settings_restored

OBS_DIM, ACTION_DIM = 3, 1  # UAV position task: {D_T, delta_psi_T, N_y} (eq. 6) and {Na} (eq. 4)
CAPS_TEMPORAL = 0.05  # the weight of docs/results.md's calmest position runs


def _peak_rss_bytes() -> int:
    """High-water mark of this process's resident set (Linux /proc), in bytes."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("VmHWM not found in /proc/self/status")


def measure_buffer_memory(capacity: int = 1_000_000, chunk: int = 65_536) -> dict[str, Any]:
    """Byte size of a ReplayBuffer(capacity) and the peak RSS growth of creating and filling it completely.

    Run first in the process, before the networks, so the high-water mark reflects the buffer alone.
    """
    rng = np.random.default_rng(0)
    before = _peak_rss_bytes()
    buf = ReplayBuffer(capacity, OBS_DIM, ACTION_DIM, torch.device("cpu"), 0)
    obs = rng.standard_normal((chunk, OBS_DIM)).astype(np.float32)
    act = rng.uniform(-1, 1, (chunk, ACTION_DIM)).astype(np.float32)
    rew = rng.standard_normal(chunk).astype(np.float32)
    term = np.zeros(chunk, dtype=bool)
    for _ in range(-(-capacity // chunk)):
        buf.add(obs, act, rew, obs, term)
    peak = _peak_rss_bytes() - before
    return {
        "capacity": capacity,
        "obs_dim": OBS_DIM,
        "action_dim": ACTION_DIM,
        "nbytes": buf.nbytes,
        "peak_rss_growth_bytes": peak,
        "filled": len(buf),
    }


class MinimalEagerUpdate:
    """The reference update: a plain eager DDPG update on ``agent``'s networks (same maths as
    ``DDPG.update``), written the textbook way: zero_grad, backward, fused ``Adam.step``, critic
    ``requires_grad`` off for the actor step, one ``_foreach_lerp_`` for the targets."""

    def __init__(self, agent: DDPG) -> None:
        self.a = agent
        self.opt_a = torch.optim.Adam(agent.actor.parameters(), lr=agent.config.actor_lr, fused=True)
        self.opt_c = torch.optim.Adam(agent.critic.parameters(), lr=agent.config.critic_lr, fused=True)
        self.critic_params = list(agent.critic.parameters())
        self.src = [*agent.actor.parameters(), *agent.critic.parameters()]
        self.dst = [*agent.actor_target.parameters(), *agent.critic_target.parameters()]

    def __call__(self, batch: ReplayBatch) -> UpdateMetrics:
        a = self.a
        obs, act, rew, nxt, term = batch
        with torch.no_grad():
            y = rew + a.gamma * (1.0 - term) * a.critic_target(nxt, a.actor_target(nxt))
        q = a.critic(obs, act)
        c_loss = torch.nn.functional.mse_loss(q, y)
        self.opt_c.zero_grad(set_to_none=True)
        c_loss.backward()
        self.opt_c.step()
        for p in self.critic_params:
            p.requires_grad_(False)
        a_loss = -a.critic(obs, a.actor(obs)).mean()
        self.opt_a.zero_grad(set_to_none=True)
        a_loss.backward()
        self.opt_a.step()
        for p in self.critic_params:
            p.requires_grad_(True)
        with torch.no_grad():
            torch._foreach_lerp_(self.dst, self.src, a.tau)
        return UpdateMetrics(c_loss.detach(), a_loss.detach(), q.detach().mean())


def _random_buffer(capacity: int, n: int, seed: int) -> ReplayBuffer:
    """A buffer holding ``n`` random transitions of the position task's dims (1% terminal)."""
    buf = ReplayBuffer(capacity, OBS_DIM, ACTION_DIM, torch.device("cpu"), seed)
    rng = np.random.default_rng(seed)
    buf.add(
        rng.standard_normal((n, OBS_DIM)),
        rng.uniform(-1, 1, (n, ACTION_DIM)),
        rng.standard_normal(n),
        rng.standard_normal((n, OBS_DIM)),
        rng.random(n) < 0.01,
    )
    return buf


def time_updates(
    hidden_sizes: list[int],
    batch_size: int = 256,
    threads: int = 1,
    updates: int = 200,
    repeats: int = 7,
    seed: int = 0,
    bfloat16: bool = True,
) -> dict[str, Any]:
    """Milliseconds per update for the ways of running one step, interleaved block by block so that the
    machine's load drifts hit all alike: ``DDPG.update`` on a fixed batch (hand-derived gradients), the same
    through autograd, buffer sample + ``DDPG.update``, the minimal eager baseline on a fixed batch, and with
    ``bfloat16`` the update at ``agent.precision=bfloat16``, and the update with CAPS's temporal term by hand and
    through autograd. Median and min-max over ``repeats``. The caller's
    torch thread count and subnormal flushing are put back afterwards."""
    with torch_settings_restored():
        torch.set_num_threads(threads)
        torch.set_flush_denormal(True)  # as train.flush_denormal's default
        return _time_updates(hidden_sizes, batch_size, threads, updates, repeats, seed, bfloat16)


def _time_updates(
    hidden_sizes: list[int], batch_size: int, threads: int, updates: int, repeats: int, seed: int, bfloat16: bool
) -> dict[str, Any]:
    ms = _time_ways(_update_ways(hidden_sizes, batch_size, seed, bfloat16), updates, repeats)
    out: dict[str, Any] = {
        "hidden_sizes": list(hidden_sizes),
        "batch_size": batch_size,
        "threads": threads,
        "repeats": repeats,
        "updates_per_block": updates,
        "ways": {},
    }
    for name, v in ms.items():
        med = statistics.median(v)
        out["ways"][name] = {"ms_median": med, "ms_min": min(v), "ms_max": max(v), "updates_per_s_median": 1e3 / med}
    ratios = [u / b for u, b in zip(ms["update"], ms["minimal eager baseline"])]
    out["update_over_baseline_median"] = statistics.median(ratios)
    out["update_over_autograd_median"] = statistics.median(u / a for u, a in zip(ms["update"], ms["update (autograd)"]))
    out["caps_manual_over_autograd_median"] = statistics.median(
        m / a for m, a in zip(ms["update (CAPS, manual)"], ms["update (CAPS, autograd)"])
    )
    out["onednn_over_torch_kernels_median"] = statistics.median(
        o / t for o, t in zip(ms["update (oneDNN hidden layers)"], ms["update (torch kernels)"])
    )
    if bfloat16:
        out["bfloat16_over_float32_median"] = statistics.median(
            b / u for b, u in zip(ms["update (bfloat16)"], ms["update"])
        )
        out["native_bfloat16"] = native_bfloat16_missing(torch.device("cpu")) is None
    return out


def _update_ways(
    hidden_sizes: list[int], batch_size: int, seed: int, bfloat16: bool
) -> dict[str, Callable[[], UpdateMetrics]]:
    """Name -> one update, each way on agents of the same networks and one fixed batch (``sample+update``
    samples its own): what :func:`time_updates` times."""
    cfg = AgentConfig(hidden_sizes=list(hidden_sizes), batch_size=batch_size, buffer_size=100_000)
    agent = DDPG(OBS_DIM, ACTION_DIM, cfg, torch.device("cpu"), seed)
    autograd_cfg = AgentConfig(
        hidden_sizes=list(hidden_sizes), batch_size=batch_size, buffer_size=100_000, gradients=GradientMode.AUTOGRAD
    )
    autograd_agent = DDPG(OBS_DIM, ACTION_DIM, autograd_cfg, torch.device("cpu"), seed)
    baseline_agent = DDPG(OBS_DIM, ACTION_DIM, cfg, torch.device("cpu"), seed)
    baseline = MinimalEagerUpdate(baseline_agent)
    buf = _random_buffer(cfg.buffer_size, 50_000, seed)
    fixed = buf.sample(batch_size)
    ways: dict[str, Callable[[], UpdateMetrics]] = {
        "update": lambda: agent.update(fixed),
        "update (autograd)": lambda: autograd_agent.update(fixed),
        "sample+update": lambda: agent.update(buf.sample(batch_size)),
        "minimal eager baseline": lambda: baseline(fixed),
    }
    # The kernels of the hand-derived products (agent.onednn_min_width): torch's own everywhere, and oneDNN for
    # every hidden-to-hidden layer of this size; ``update`` is one of the two, by the default width.
    for name, width in (("update (torch kernels)", None), ("update (oneDNN hidden layers)", min(hidden_sizes))):
        kernels_agent = DDPG(
            OBS_DIM, ACTION_DIM, dataclasses.replace(cfg, onednn_min_width=width), torch.device("cpu"), seed
        )
        ways[name] = functools.partial(kernels_agent.update, fixed)
    for mode in (GradientMode.MANUAL, GradientMode.AUTOGRAD):
        caps = dataclasses.replace(cfg.extras, smooth_temporal=CAPS_TEMPORAL)
        caps_cfg = dataclasses.replace(cfg, extras=caps, gradients=mode)
        caps_agent = DDPG(OBS_DIM, ACTION_DIM, caps_cfg, torch.device("cpu"), seed)
        ways[f"update (CAPS, {mode.value})"] = functools.partial(caps_agent.update, fixed)
    if bfloat16:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SlowPrecisionWarning)  # measuring how slow is the point here
            bf16_cfg = dataclasses.replace(cfg, precision=Precision.BFLOAT16)
            bf16_agent = DDPG(OBS_DIM, ACTION_DIM, bf16_cfg, torch.device("cpu"), seed)
        ways["update (bfloat16)"] = lambda: bf16_agent.update(fixed)
    return ways


def _time_ways(ways: dict[str, Callable[[], UpdateMetrics]], updates: int, repeats: int) -> dict[str, list[float]]:
    """Milliseconds per update of each way, one block of ``updates`` per way in turn, ``repeats`` times, after a
    warm-up of every way."""
    for fn in ways.values():
        for _ in range(30):  # warm-up: allocator, oneDNN primitive caches
            fn()
    ms: dict[str, list[float]] = {k: [] for k in ways}
    for _ in range(repeats):
        for name, fn in ways.items():
            t0 = time.perf_counter()
            for _ in range(updates):
                m = fn()
            m.critic_loss.item()  # one sync per block, as the training loop logs every K steps
            ms[name].append(1e3 * (time.perf_counter() - t0) / updates)
    return ms


def run_benchmark(repeats: int = 7, updates: int = 200, buffer_capacity: int = 1_000_000) -> dict[str, Any]:
    """Everything this module prints, as a dict."""
    memory = measure_buffer_memory(buffer_capacity)  # first, so the RSS high-water mark is the buffer's
    default_hs = list(AgentConfig().hidden_sizes)
    configs: list[tuple[str, list[int]]] = []
    for hs in (default_hs, [64, 64], [256, 256]):
        if all(hs != c for _, c in configs):
            configs.append(("default" if hs == default_hs else "", hs))
    max_threads = torch.get_num_threads()
    rows = []
    for label, hs in configs:
        for threads in sorted({1, max_threads}):
            r = time_updates(hs, 256, threads, updates, repeats)
            r["label"] = label
            rows.append(r)
    torch.set_num_threads(max_threads)
    return {
        "torch": torch.__version__,
        "cpu_threads_available": max_threads,
        "default_config": asdict(AgentConfig()),
        "updates": rows,
        "buffer": memory,
    }


def _print(results: dict[str, Any]) -> None:
    print(
        f"Gradient updates at batch 256, obs {OBS_DIM}, action {ACTION_DIM}, torch {results['torch']} CPU "
        f"(median of {results['updates'][0]['repeats']} blocks of {results['updates'][0]['updates_per_block']}"
        " updates, min-max in brackets)"
    )
    head = f"{'hidden':<20} {'thr':>3} | {'update/s':>8} {'ms [min-max]':>20} | {'autograd ms':>11} | "
    print(
        head + f"{'sample+update/s':>15} | {'baseline/s':>10} {'ms [min-max]':>20} | {'vs autograd':>11} | "
        f"{'vs baseline':>11} | {'bfloat16 ms':>11} {'bf16/fp32':>9} | {'CAPS ms':>7} {'by hand/autograd':>16} | "
        f"{'torch kernels ms':>16} {'oneDNN ms':>9} {'ratio':>5}"
    )
    for r in results["updates"]:
        hs = "[" + ",".join(map(str, r["hidden_sizes"])) + "]" + (f" ({r['label']})" if r["label"] else "")
        u, ag, su, b = (
            r["ways"][k] for k in ("update", "update (autograd)", "sample+update", "minimal eager baseline")
        )
        rng = lambda w: f"{w['ms_median']:.2f} [{w['ms_min']:.2f}-{w['ms_max']:.2f}]"  # noqa: E731
        print(
            f"{hs:<20} {r['threads']:>3} | {u['updates_per_s_median']:>8.0f} {rng(u):>20} | "
            f"{ag['ms_median']:>11.2f} | {su['updates_per_s_median']:>15.0f} | "
            f"{b['updates_per_s_median']:>10.0f} {rng(b):>20} | {r['update_over_autograd_median']:>11.2f} | "
            f"{r['update_over_baseline_median']:>11.2f} | "
            f"{r['ways']['update (bfloat16)']['ms_median']:>11.2f} {r['bfloat16_over_float32_median']:>9.2f} | "
            f"{r['ways']['update (CAPS, manual)']['ms_median']:>7.2f} {r['caps_manual_over_autograd_median']:>16.2f} | "
            f"{r['ways']['update (torch kernels)']['ms_median']:>16.2f} "
            f"{r['ways']['update (oneDNN hidden layers)']['ms_median']:>9.2f} "
            f"{r['onednn_over_torch_kernels_median']:>5.2f}"
        )
    if results["updates"] and not results["updates"][0]["native_bfloat16"]:
        print("bfloat16: this CPU has no native bfloat16 matrix instructions (AVX512-BF16 or AMX): emulated")
    b = results["buffer"]
    print(
        f"Replay buffer, capacity {b['capacity']:,} (obs {b['obs_dim']}, action {b['action_dim']}, float32 rows "
        f"[s|a|r|d|s']): nbytes {b['nbytes'] / 2**20:.1f} MiB; measured peak-RSS growth creating and filling "
        f"it: {b['peak_rss_growth_bytes'] / 2**20:.1f} MiB"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=7, help="timed blocks per row (median, min-max)")
    parser.add_argument("--updates", type=int, default=200, help="updates per timed block")
    parser.add_argument("--json", default=None, help="also write the results to this JSON file")
    args = parser.parse_args(argv)
    results = run_benchmark(args.repeats, args.updates)
    _print(results)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2, default=str)


if __name__ == "__main__":
    main()
