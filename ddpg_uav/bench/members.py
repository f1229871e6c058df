"""Members benchmark (a command, never a test): ``python -m ddpg_uav.bench.members`` (issue 44, "seeds side by side").

Wall time of one update of N members side by side (``ddpg_uav.agent.members.Members.update``: every member's
critic step, actor step and soft update, eqs. 18, 21, 23) for N = 1, 2, 5, 10, 20 (``--members``), against one
single ``DDPG.update`` on its fast default path (hand-derived gradients, oneDNN for the 256-wide layers) and on
its autograd path (``agent.gradients=autograd``, torch's own kernels), at hidden sizes [64, 64] and [256, 256]
(``--sizes``), batch 256, the position task's dims (obs 3, action 1), fixed minibatches (the replay buffer's
sampling is not in it). The members run both their gradient paths: by hand (``agent.gradients=auto``) and
autograd through the batched forward. All ways of one size are timed in the same run, interleaved block by
block (so the box's load drifts hit them alike), each block about ``--block-s`` seconds; medians over
``--repeats`` blocks, ratios taken block by block. "x single" is the members' update over one single update:
N separate single agents cost N x single, so a ratio below N is the saving.

Beside it (``--vmap``, default N = 5 and 20), the gradients alone (eqs. 18 and 21 given the TD target, no optimizer) of
N members three ways: the batched products by hand (``stacked.py``), autograd over the batched products, and
``torch.func`` (``vmap(grad(...))`` of the single agent's networks through ``functional_call`` over the stacked
parameters), which decides how ``Members`` takes its gradients.

The machine is shared and may be busy: compare ratios within one run, never numbers across runs.
``--json PATH`` also writes the numbers.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor
from torch.func import functional_call, grad, vmap

from ddpg_uav.agent import DDPG, ActionInput, Activation, AgentConfig, ReplayBatch
from ddpg_uav.agent import stacked as stacked_nets
from ddpg_uav.agent.members import Members, stack_batches

OBS_DIM, ACTION_DIM = 3, 1  # UAV position task: {D_T, delta_psi_T, N_y} (eq. 6) and {Na} (eq. 4)
SINGLE_FAST, SINGLE_AUTOGRAD = "single (fast default)", "single (autograd)"
CPU = torch.device("cpu")


def _machine() -> dict[str, Any]:
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpus": os.cpu_count(),
        "cpu_model": model,
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "load_average_1_5_15min": list(os.getloadavg()),
    }


@contextmanager
def _torch_settings_restored() -> Iterator[None]:
    """Torch's thread count and subnormal flushing put back as they were (here, not imported from training/, which
    others reshape)."""
    threads = torch.get_num_threads()
    flush = torch.tensor(1e-39, dtype=torch.float32).mul(1.0).item() == 0.0  # torch has no getter
    try:
        yield
    finally:
        torch.set_num_threads(threads)
        torch.set_flush_denormal(flush)


def _batches(n: int, batch_size: int, seed: int) -> list[ReplayBatch]:
    """``n`` random minibatches of the position task's dims (1 row in 100 terminal)."""
    gen = torch.Generator().manual_seed(seed)
    return [
        ReplayBatch(
            torch.randn(batch_size, OBS_DIM, generator=gen),
            torch.rand(batch_size, ACTION_DIM, generator=gen) * 2 - 1,
            torch.randn(batch_size, generator=gen),
            torch.randn(batch_size, OBS_DIM, generator=gen),
            (torch.rand(batch_size, generator=gen) < 0.01).float(),
        )
        for _ in range(n)
    ]


def _ways(hidden: list[int], counts: Sequence[int], batch_size: int, seed: int) -> dict[str, Callable[[], Any]]:
    """name -> one update, for the two single agents and the members of every count on both gradient paths."""
    cfg = AgentConfig(hidden_sizes=list(hidden), batch_size=batch_size, buffer_size=max(batch_size, 10_000))
    autograd = dataclasses.replace(cfg, gradients="autograd", onednn_min_width=None)
    batches = _batches(max(counts), batch_size, seed)
    fast_agent = DDPG(OBS_DIM, ACTION_DIM, cfg, CPU, seed)
    autograd_agent = DDPG(OBS_DIM, ACTION_DIM, autograd, CPU, seed)
    ways: dict[str, Callable[[], Any]] = {
        SINGLE_FAST: lambda: fast_agent.update(batches[0]),
        SINGLE_AUTOGRAD: lambda: autograd_agent.update(batches[0]),
    }
    for n in counts:
        stacked_batch = stack_batches(batches[:n])
        for label, config in (("by hand", cfg), ("autograd", autograd)):
            members = Members(OBS_DIM, ACTION_DIM, config, CPU, [seed + k for k in range(n)])
            ways[f"{n} members ({label})"] = functools.partial(members.update, stacked_batch)
    return ways


def _block_size(fn: Callable[[], Any], block_s: float) -> int:
    """Updates per timed block: about ``block_s`` seconds of ``fn`` (3 to 2000), after a short warm-up."""
    for _ in range(3):
        fn()
    t0 = time.perf_counter()
    for _ in range(3):
        fn()
    each = (time.perf_counter() - t0) / 3
    return max(3, min(2000, round(block_s / max(each, 1e-6))))


def _sync(result: Any) -> None:
    """One host sync per block, as the training loop reads its metrics every K steps."""
    first = result[0] if isinstance(result, (tuple, list)) else result
    if isinstance(first, Tensor):
        first.sum().item()
    elif isinstance(result, tuple) and hasattr(result, "critic_loss"):
        result.critic_loss.sum().item()


def time_interleaved(ways: dict[str, Callable[[], Any]], repeats: int, block_s: float) -> dict[str, list[float]]:
    """Milliseconds per call of every way, ``repeats`` blocks each, the ways taking turns block by block."""
    sizes = {name: _block_size(fn, block_s) for name, fn in ways.items()}
    ms: dict[str, list[float]] = {name: [] for name in ways}
    for _ in range(repeats):
        for name, fn in ways.items():
            t0 = time.perf_counter()
            for _ in range(sizes[name]):
                out = fn()
            _sync(out)
            ms[name].append(1e3 * (time.perf_counter() - t0) / sizes[name])
    return ms


def _ratio(ms: dict[str, list[float]], name: str, base: str) -> float:
    return statistics.median(a / b for a, b in zip(ms[name], ms[base]))


def update_times(
    hidden: list[int], counts: Sequence[int], batch_size: int, repeats: int, block_s: float
) -> dict[str, Any]:
    """One size's rows: ms per update (median, min, max) and the ratios to the single agent's update."""
    ms = time_interleaved(_ways(hidden, counts, batch_size, 0), repeats, block_s)
    rows = []
    for name, values in ms.items():
        n = int(name.split()[0]) if name[0].isdigit() else 1
        rows.append(
            {
                "way": name,
                "members": n,
                "ms_median": statistics.median(values),
                "ms_min": min(values),
                "ms_max": max(values),
                "over_single_fast": _ratio(ms, name, SINGLE_FAST),
                "over_single_autograd": _ratio(ms, name, SINGLE_AUTOGRAD),
                "per_member_over_single_fast": _ratio(ms, name, SINGLE_FAST) / n,
            }
        )
    return {"hidden_sizes": list(hidden), "batch_size": batch_size, "repeats": repeats, "rows": rows}


def _gradient_ways(members: Members, batch: ReplayBatch, y: Tensor) -> dict[str, Callable[[], list[Tensor]]]:
    """The gradients of eqs. (18) and (21) given y, for every member, three ways (module docstring)."""
    obs, actions = batch.observations, batch.actions
    n = obs.shape[1]
    k = 0 if ActionInput(members.config.action_input) is ActionInput.FIRST else 1  # the layer the action joins
    act = Activation(members.config.activation)
    actor_p, critic_p = members.actor, members.critic

    @torch.no_grad()
    def by_hand() -> list[Tensor]:
        fwd = stacked_nets.critic_forward(critic_p, obs, actions, k, act, True)
        c = stacked_nets.critic_backward(critic_p, fwd, (fwd.q - y).mul_(2.0 / n), k, act)
        pi = stacked_nets.actor_forward(actor_p, obs, act, True)
        q_pi = stacked_nets.critic_forward(critic_p, obs, pi.action, k, act, True)
        grad_q = q_pi.q.new_full(q_pi.q.shape, -1.0 / n)
        grad_a = stacked_nets.critic_action_grad(critic_p, q_pi, grad_q, k, act, ACTION_DIM)
        return c + stacked_nets.actor_backward(actor_p, pi, grad_a, act)

    leaves_a = [p.detach().requires_grad_(True) for p in actor_p]
    leaves_c = [p.detach().requires_grad_(True) for p in critic_p]

    def autograd() -> list[Tensor]:
        q = stacked_nets.critic_forward(leaves_c, obs, actions, k, act, False).q
        c = torch.autograd.grad((q - y).square().mean(1).sum(), leaves_c)
        pi = stacked_nets.actor_forward(leaves_a, obs, act, False).action
        a_loss = stacked_nets.critic_forward(leaves_c, obs, pi, k, act, False).q.mean(1).neg().sum()
        return [*c, *torch.autograd.grad(a_loss, leaves_a)]

    template = DDPG(OBS_DIM, ACTION_DIM, members.config, CPU, 0)
    actor, critic = template.actor, template.critic
    a_dict = dict(zip([name for name, _ in actor.named_parameters()], actor_p))
    c_dict = dict(zip([name for name, _ in critic.named_parameters()], critic_p))

    def critic_loss(cp: dict[str, Tensor], o: Tensor, a: Tensor, target: Tensor) -> Tensor:
        return F.mse_loss(functional_call(critic, cp, (o, a)), target)

    def actor_loss(ap: dict[str, Tensor], cp: dict[str, Tensor], o: Tensor) -> Tensor:
        return functional_call(critic, cp, (o, functional_call(actor, ap, (o,)))).mean().neg()

    critic_grads, actor_grads = vmap(grad(critic_loss)), vmap(grad(actor_loss))

    def func_vmap() -> list[Tensor]:
        c = critic_grads(c_dict, obs, actions, y)
        a = actor_grads(a_dict, c_dict, obs)
        return [*c.values(), *a.values()]

    return {
        "by hand (batched products)": by_hand,
        "autograd (batched products)": autograd,
        "torch.func vmap": func_vmap,
    }


def gradient_times(hidden: list[int], n: int, batch_size: int, repeats: int, block_s: float) -> dict[str, Any]:
    """ms of the gradients alone of ``n`` members, the three ways, and how far their gradients are apart."""
    cfg = AgentConfig(hidden_sizes=list(hidden), batch_size=batch_size, buffer_size=max(batch_size, 10_000))
    members = Members(OBS_DIM, ACTION_DIM, cfg, CPU, list(range(n)))
    batch = stack_batches(_batches(n, batch_size, 1))
    y = torch.randn(n, batch_size, generator=torch.Generator().manual_seed(2))
    ways = _gradient_ways(members, batch, y)
    results = {name: fn() for name, fn in ways.items()}
    reference = results["by hand (batched products)"]
    ms = time_interleaved(ways, repeats, block_s)
    return {
        "hidden_sizes": list(hidden),
        "members": n,
        "batch_size": batch_size,
        "ways": {
            name: {
                "ms_median": statistics.median(v),
                "ms_min": min(v),
                "ms_max": max(v),
                "over_by_hand": _ratio(ms, name, "by hand (batched products)"),
                "max_abs_gradient_difference_to_by_hand": max(
                    float((a - b).abs().max()) for a, b in zip(results[name], reference)
                ),
            }
            for name, v in ms.items()
        },
    }


def run_benchmark(args: argparse.Namespace) -> dict[str, Any]:
    """Everything this module prints, as a dict (torch's threads and subnormal flushing set as training sets them)."""
    started = time.perf_counter()
    with _torch_settings_restored():  # puts back the caller's threads and subnormal flushing
        torch.set_num_threads(args.threads)
        torch.set_flush_denormal(True)  # as train.flush_denormal's default
        sizes = [update_times([h, h], args.members, args.batch_size, args.repeats, args.block_s) for h in args.sizes]
        grads = [
            gradient_times([h, h], n, args.batch_size, args.repeats, args.block_s)
            for h in args.sizes
            for n in args.vmap
        ]
    return {
        "command": "python -m ddpg_uav.bench.members " + " ".join(sys.argv[1:]),
        "machine": _machine(),
        "note": args.note,
        "threads": args.threads,
        "block_s": args.block_s,
        "wall_s": time.perf_counter() - started,
        "updates": sizes,
        "gradients": grads,
    }


def _print(results: dict[str, Any]) -> None:
    m = results["machine"]
    print(
        f"Members' update against one DDPG.update: batch {results['updates'][0]['batch_size']}, obs {OBS_DIM}, "
        f"action {ACTION_DIM}, {results['threads']} torch thread(s), {m['cpu_model']}, torch {m['torch']}, load "
        f"average {m['load_average_1_5_15min'][0]:.1f} (medians of {results['updates'][0]['repeats']} interleaved "
        "blocks, min-max in brackets; 'x single' block by block)"
    )
    print(
        f"{'hidden':<10} {'way':<26} {'ms/update [min-max]':>24} {'x single fast':>14} {'x single autograd':>18} "
        f"{'per member x fast':>18}"
    )
    for size in results["updates"]:
        hs = "[" + ",".join(map(str, size["hidden_sizes"])) + "]"
        for r in size["rows"]:
            rng = f"{r['ms_median']:.2f} [{r['ms_min']:.2f}-{r['ms_max']:.2f}]"
            print(
                f"{hs:<10} {r['way']:<26} {rng:>24} {r['over_single_fast']:>14.2f} {r['over_single_autograd']:>18.2f} "
                f"{r['per_member_over_single_fast']:>18.2f}"
            )
    for g in results["gradients"]:
        hs = "[" + ",".join(map(str, g["hidden_sizes"])) + "]"
        print(f"Gradients alone (eqs. 18, 21 given y), {g['members']} members, {hs}:")
        for name, w in g["ways"].items():
            print(
                f"  {name:<28} {w['ms_median']:.2f} ms [{w['ms_min']:.2f}-{w['ms_max']:.2f}]  "
                f"x by hand {w['over_by_hand']:.2f}  max |gradient - by hand| "
                f"{w['max_abs_gradient_difference_to_by_hand']:.1e}"
            )
    print(f"wall {results['wall_s']:.0f} s; the box may be shared: compare ratios within this run only")


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 256], help="hidden widths h of [h, h]")
    parser.add_argument("--members", type=int, nargs="+", default=[1, 2, 5, 10, 20], help="member counts N")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=11, help="timed blocks per way (median, min-max)")
    parser.add_argument("--block-s", type=float, default=0.4, help="seconds per timed block, about")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument(
        "--vmap", type=int, nargs="*", default=[5, 20], help="member counts of the gradients-alone part"
    )
    parser.add_argument("--json", default=None, help="also write the results to this JSON file")
    parser.add_argument("--note", default="", help="a line about the run (the box, its load) kept in the JSON")
    args = parser.parse_args(argv)
    results = run_benchmark(args)
    _print(results)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=1) + "\n")
    return results


if __name__ == "__main__":
    main()
