"""``python -m ddpg_uav.bench`` (``make bench``): every speed comparison of docs/performance.md, side by side.

Parts (``--only`` picks some; default all), each merged into ``bench/results.json`` under its own key:
  env      full env steps/s at N = 1, 64, 1024, 16384 (``ddpg_uav.bench.env``)
  agent    gradient updates/s at batch 256 for [h,h] of --sizes (default 64 256) and the defaults, 1 and 2 threads,
           beside the minimal eager update and the update at ``agent.precision=bfloat16`` (``ddpg_uav.bench.agent``)
  equal    whole-process training wall time at equal settings, ours (``python -m ddpg_uav.cli.train``) against
           Stable-Baselines3 DDPG (``ddpg_uav.bench.sb3``): 1 env, batch 256, learning starts 1000, one update
           per step, Gaussian noise 0.1, lr 1e-3, tau 0.005, gamma 0.99, buffer 1e6, CPU, --steps steps,
           [64,64] and [256,256]; the runs are interleaved (ours, SB3, ours, SB3, ...), median and min-max;
           twice: both at --threads torch threads (key ``equal``), and each program at its own default thread
           count (key ``equal_defaults``: ours automatic, SB3 torch's default); with --bfloat16 ours also at
           agent.precision=bfloat16 beside its float32 runs; for our runs also the seconds of each training-loop
           phase (their ``train_loop_time_s``) and ours / SB3 without the env steps, acting, buffer writes and
           periodic work (``ratio_<ours>_updates_and_start_over_sb3``)
  contention  the equal-settings runs at each program's default threads, alone and beside one busy process
           (ours automatic, SB3 torch's default, ours forced to every CPU): the slowdown busy / alone
  solve    wall time to 95% rolling training success (last 100 episodes) on the position task: ours at
           --best (Hydra overrides) against SB3 DDPG (its defaults, net_arch --sb3-arch, Gaussian noise 0.1)
  scaling  training-loop throughput (transitions/s, updates/s, us/transition) against train.num_envs and the
           batch size; plot bench/scaling.png
  memory   peak RSS of a training process with a 1e6 buffer that it fills, against the buffer's nbytes
The machine is shared and noisy: compare ratios within one run, never numbers across runs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Optional

from ddpg_uav.bench import training

PARTS = ("env", "agent", "equal", "contention", "solve", "scaling", "memory")
BEST_POSITION = ("experiment=best",)
DEFAULT_JSON = Path("bench/results.json")  # the published figures: only a full run writes them by default
DEFAULT_PLOT = Path("bench/scaling.png")
QUICK_DIR = Path("outputs/bench-quick")  # --quick's smoke figures, never over the published ones


def _cpu_model() -> str:
    """The CPU's model name (Linux ``/proc/cpuinfo``), else what ``platform`` says."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _machine() -> dict[str, Any]:
    import torch

    return {
        "cpus": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "cpu_model": _cpu_model(),
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "load_average_1_5_15min": list(os.getloadavg()),
    }


def _stats(values: Sequence[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def _equal_arguments(h: int, steps: int, threads: Optional[int]) -> tuple[list[str], list[str]]:
    """(our Hydra overrides, SB3 script arguments) of the equal-settings run at [h, h]; ``threads`` None leaves
    each program at its default thread count (ours ``train.torch_threads=0``, automatic)."""
    # plain DDPG on eq. (6)'s observation, as SB3 runs it: none of the position default's CAPS term, resolution
    # entry or cancelled overload term; every transition stored with its mirror image as every published row
    # ran (it only adds a buffer write per step: SB3 has no such option)
    ours = (
        "agent.extras.smooth_temporal=0 task.step_turn_obs=false task.w_overload=0.5 train.mirror_transitions=true "
        f"agent.hidden_sizes=[{h},{h}] agent.batch_size=256 agent.buffer_size=1000000 agent.actor_lr=1e-3 "
        "agent.critic_lr=1e-3 agent.tau=0.005 agent.gamma=0.99 agent.noise=gaussian agent.noise_sigma=0.1 "
        "train.num_envs=1 train.updates_per_step=1 train.learning_starts=1000 "
        f"train.total_steps={steps} train.torch_threads={0 if threads is None else threads} train.log_every={steps}"
    ).split()
    sb3 = (
        f"--steps {steps} --hidden {h} {h} --learning-starts 1000 --noise-sigma 0.1 --batch-size 256 "
        f"--learning-rate 1e-3 --log-every {steps}" + ("" if threads is None else f" --threads {threads}")
    ).split()
    return ours, sb3


class _BusyNeighbour:
    """One other process spinning on a core for as long as the ``with`` block lasts."""

    def __enter__(self) -> None:
        self.proc = subprocess.Popen([sys.executable, "-c", "while True: pass"])

    def __exit__(self, *exc: object) -> None:
        self.proc.kill()
        self.proc.wait()


def contention(steps: int, repeats: int, sizes: Sequence[int], timeout_s: float) -> dict[str, Any]:
    """What one competing busy process does to each program at its default threads: per repeat, ours (automatic
    threads), SB3 (torch's default) and ours forced to every CPU, each alone and then beside a busy process, the
    equal-settings runs of :func:`equal_settings`; the slowdown is busy / alone of the same repeat."""
    cpus = os.cpu_count() or 1
    out: dict[str, Any] = {"steps": steps, "repeats": repeats, "cpus": cpus, "by_hidden": {}}
    for h in sizes:
        ours_default, sb3_default = _equal_arguments(h, steps, None)
        programs = {
            "ours (auto threads)": ours_default,
            "sb3 (torch default threads)": sb3_default,
            f"ours ({cpus} threads)": _equal_arguments(h, steps, cpus)[0],
        }
        walls: dict[str, dict[str, list[float]]] = {n: {"alone": [], "busy": []} for n in programs}
        for r in range(repeats):
            for name, args in programs.items():
                for mode in ("alone", "busy"):
                    cmd = (
                        training.sb3_command([*args, "--seed", str(r)])
                        if name.startswith("sb3")
                        else training.ours_command([*args, f"seed={r}"], training.temp_run_dir())
                    )
                    if mode == "busy":
                        with _BusyNeighbour():
                            res = training.run_process(cmd, timeout_s)
                    else:
                        res = training.run_process(cmd, timeout_s)
                    if res["returncode"] != 0:
                        raise RuntimeError(f"{name} failed: " + "\n".join(t for _, t in res["lines"][-20:]))
                    walls[name][mode].append(res["wall_s"])
                    print(f"  contention [{h},{h}] {name} {mode} run {r}: {res['wall_s']:.1f} s", flush=True)
        out["by_hidden"][f"[{h},{h}]"] = {
            name: {
                "alone_wall_s": _stats(w["alone"]),
                "busy_wall_s": _stats(w["busy"]),
                "slowdown": _stats([b / a for a, b in zip(w["alone"], w["busy"])]),
            }
            for name, w in walls.items()
        }
    return out


BFLOAT16 = "agent.precision=bfloat16"


def equal_settings(
    steps: int,
    repeats: int,
    threads: Optional[int],
    sizes: Sequence[int],
    timeout_s: float,
    bfloat16: bool = False,
) -> dict[str, Any]:
    """Whole-process wall time, ours vs SB3 at equal settings, interleaved, per hidden width in ``sizes``.

    ``threads``: N forces N torch threads on both sides; None leaves each program at its own default (ours
    ``train.torch_threads=0``, the automatic choice; SB3 torch's default, every CPU). ``bfloat16``: ours also
    at ``agent.precision=bfloat16``, each repeat ours float32, ours bfloat16, SB3."""
    out: dict[str, Any] = {
        "steps": steps,
        "repeats": repeats,
        "torch_threads": "each program's default" if threads is None else threads,
        "by_hidden": {},
    }
    names = ("ours", "ours_bfloat16", "sb3") if bfloat16 else ("ours", "sb3")
    for h in sizes:
        ours_ov, sb3_args = _equal_arguments(h, steps, threads)
        runs = _interleaved_runs(h, names, ours_ov, sb3_args, repeats, timeout_s)
        ours_s, sb3_s = [x["wall_s"] for x in runs["ours"]], [x["wall_s"] for x in runs["sb3"]]
        row: dict[str, Any] = {
            "ours_wall_s": _stats(ours_s),
            "sb3_wall_s": _stats(sb3_s),
            "ratio_ours_over_sb3": _stats([o / s for o, s in zip(ours_s, sb3_s)]),
            **_without_loop_work("ours", runs["ours"], sb3_s),
            "ours_ms_per_step": 1e3 * statistics.median(ours_s) / steps,
            "sb3_ms_per_step": 1e3 * statistics.median(sb3_s) / steps,
            "ours_command": " ".join(training.ours_command([*ours_ov, "seed=0"], "<tmp>")),
            "sb3_command": " ".join(training.sb3_command([*sb3_args, "--seed", "0"])),
        }
        if bfloat16:
            bf16_s = [x["wall_s"] for x in runs["ours_bfloat16"]]
            row.update(
                {
                    "ours_bfloat16_wall_s": _stats(bf16_s),
                    "ratio_ours_bfloat16_over_sb3": _stats([b / s for b, s in zip(bf16_s, sb3_s)]),
                    "ratio_bfloat16_over_float32": _stats([b / o for b, o in zip(bf16_s, ours_s)]),
                    **_without_loop_work("ours_bfloat16", runs["ours_bfloat16"], sb3_s),
                }
            )
        out["by_hidden"][f"[{h},{h}]"] = row
    return out


def _interleaved_runs(
    h: int, names: Sequence[str], ours_ov: list[str], sb3_args: list[str], repeats: int, timeout_s: float
) -> dict[str, list[dict[str, Any]]]:
    """Each program of ``names`` (``ours``, ``ours_bfloat16``, ``sb3``) ``repeats`` times at [h, h], one run of
    each in turn per repeat, so that the machine's load drifts hit all alike; ours with their loop phases'
    seconds (``loop_time_s``)."""
    runs: dict[str, list[dict[str, Any]]] = {name: [] for name in names}
    for r in range(repeats):
        for name in names:
            run_dir = None if name == "sb3" else training.temp_run_dir()
            cmd = (
                training.sb3_command([*sb3_args, "--seed", str(r)])
                if run_dir is None
                else training.ours_command(
                    [*ours_ov, *([BFLOAT16] if name == "ours_bfloat16" else []), f"seed={r}"], run_dir
                )
            )
            res = training.run_process(cmd, timeout_s)
            if res["returncode"] != 0:
                raise RuntimeError(f"{name} failed: " + "\n".join(t for _, t in res["lines"][-20:]))
            if run_dir is not None:
                res["loop_time_s"] = training.loop_times(run_dir)
            runs[name].append(res)
            print(f"  equal [{h},{h}] {name} run {r}: {res['wall_s']:.1f} s", flush=True)
    return runs


def _without_loop_work(name: str, runs: Sequence[dict[str, Any]], sb3_s: Sequence[float]) -> dict[str, Any]:
    """Where our runs' time went (the medians of each loop phase's seconds, ``train_loop_time_s``), and what
    they would take against SB3's if their env steps, actions, buffer writes and periodic work cost nothing:
    (wall - those phases) / SB3's wall, per pair. That leaves the updates and the process's start and end, so it
    bounds what making any of the rest faster can reach."""
    rest = ("acting", "env_step", "buffer_write", "periodic")
    loops = [x["loop_time_s"] for x in runs]
    left = [x["wall_s"] - sum(loop[k] for k in rest) for x, loop in zip(runs, loops)]
    return {
        f"{name}_loop_time_s": {k: statistics.median(loop[k] for loop in loops) for k in loops[0]},
        f"ratio_{name}_updates_and_start_over_sb3": _stats([o / s for o, s in zip(left, sb3_s)]),
    }


def solve(
    seeds: Sequence[int],
    best: Sequence[str],
    ours_steps: int,
    sb3_steps: int,
    sb3_arch: Sequence[int],
    sb3_seeds: Sequence[int],
    threads: int,
    timeout_s: float,
    threshold: float = 0.95,
) -> dict[str, Any]:
    """Wall time (process start to the log line) to ``threshold`` rolling training success, per seed."""
    out: dict[str, Any] = {
        "threshold": threshold,
        "measure": "rolling training success, last 100 episodes",
        "ours_overrides": list(best),
        "ours_steps": ours_steps,
        "sb3_steps": sb3_steps,
        "sb3_net_arch": list(sb3_arch),
        "ours": [],
        "sb3": [],
    }
    plan = [("ours", s) for s in seeds] + [("sb3", s) for s in sb3_seeds]
    for name, seed in plan:
        if name == "ours":
            cmd = training.ours_command(
                [*best, f"train.total_steps={ours_steps}", "train.log_every=1000", f"seed={seed}"],
                training.temp_run_dir(),
            )
        else:
            hidden = " ".join(map(str, sb3_arch))
            cmd = training.sb3_command(
                f"--steps {sb3_steps} --hidden {hidden} --learning-starts 100 --noise-sigma 0.1 "
                f"--threads {threads} --log-every 1000 --seed {seed}".split()
            )
        res = training.run_process(cmd, timeout_s)
        curve = training.parse_progress(res["lines"])
        row = {
            "seed": seed,
            "wall_s": res["wall_s"],
            "returncode": res["returncode"],
            **training.first_crossing(curve, threshold),
            "curve": curve,
        }
        out[name].append(row)
        print(
            f"  solve {name} seed {seed}: to {threshold:.0%} {row['seconds']} s / {row['steps']} steps, "
            f"max {row['max_success']}, final {row['final_success']}",
            flush=True,
        )
    for name in ("ours", "sb3"):
        secs = [r["seconds"] for r in out[name]]
        reached = [s for s in secs if s is not None]
        out[f"{name}_reached"] = f"{len(reached)}/{len(secs)}"
        # The median over seeds, counting a seed that never reached the threshold as infinitely slow.
        ordered = sorted(s if s is not None else float("inf") for s in secs)
        out[f"{name}_median_s"] = statistics.median(ordered) if ordered else None
    return out


def scaling(quick: bool) -> dict[str, Any]:
    """Throughput against num_envs (one update per transition, and one update per vector step) and batch."""
    t = 0.5 if quick else 1.5
    envs = (1, 4, 16, 64) if not quick else (1, 16)
    rows = []
    for n in envs:
        for ups in sorted({n, 1}):
            rows.append(training.throughput(n, ups, 256, (64, 64), t))
            print(
                f"  scaling envs {n} updates/step {ups}: {rows[-1]['transitions_per_s']:.0f} transitions/s", flush=True
            )
    batches = []
    for b in (64, 128, 256, 512, 1024) if not quick else (64, 1024):
        batches.append(training.throughput(1, 1, b, (64, 64), t))
        print(f"  scaling batch {b}: {batches[-1]['updates_per_s']:.0f} updates/s", flush=True)
    return {"hidden_sizes": [64, 64], "by_num_envs": rows, "by_batch": batches}


def plot_scaling(result: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    rows = result["by_num_envs"]
    for label, pick in (
        ("one update per transition", lambda r: r["updates_per_step"] == r["num_envs"]),
        ("one update per vector step", lambda r: r["updates_per_step"] == 1),
    ):
        sel = [r for r in rows if pick(r)]
        x = [r["num_envs"] for r in sel]
        axes[0].plot(x, [r["transitions_per_s"] for r in sel], "o-", label=f"transitions/s, {label}")
        axes[0].plot(x, [r["updates_per_s"] for r in sel], "s--", label=f"updates/s, {label}")
        axes[1].plot(x, [r["us_per_transition"] for r in sel], "o-", label=label)
    for ax in axes[:2]:
        ax.set_xscale("log", base=2)
        ax.set_xlabel("train.num_envs")
        ax.grid(True, alpha=0.3)
    axes[0].set_yscale("log")
    axes[0].set_title("throughput, [64,64], batch 256")
    axes[0].legend(fontsize=7)
    axes[1].set_yscale("log")
    axes[1].set_ylabel("us per env transition")
    axes[1].set_title("cost per transition")
    axes[1].legend(fontsize=7)
    b = result["by_batch"]
    axes[2].plot([r["batch_size"] for r in b], [r["updates_per_s"] for r in b], "o-", label="updates/s")
    axes[2].plot(
        [r["batch_size"] for r in b],
        [r["updates_per_s"] * r["batch_size"] for r in b],
        "s--",
        label="sampled transitions/s",
    )
    axes[2].set_xscale("log", base=2)
    axes[2].set_yscale("log")
    axes[2].set_xlabel("agent.batch_size (1 env, 1 update per step)")
    axes[2].set_title("batch size")
    axes[2].grid(True, alpha=0.3)
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def memory(timeout_s: float) -> dict[str, Any]:
    """Peak RSS of a training process that fills a 1e6 buffer (1000 envs, 1000 vector steps), and of the same
    process with a 1e4 buffer (the rest of the process), against the buffer's nbytes."""
    out: dict[str, Any] = {}
    for cap in (1_000_000, 10_000):
        ov = [
            f"agent.buffer_size={cap}",
            "train.num_envs=1000",
            "train.updates_per_step=1",
            "train.learning_starts=1000",
            "train.total_steps=1001000",
            "train.log_every=100000",
            "train.torch_threads=1",
        ]
        res = training.run_process(training.ours_command(ov, training.temp_run_dir()), timeout_s)
        if res["returncode"] != 0:
            raise RuntimeError("memory run failed: " + "\n".join(t for _, t in res["lines"][-20:]))
        width = 2 * 3 + 1 + 2  # [s | a | r | d | s'] float32 columns of the position task
        out[str(cap)] = {
            "peak_rss_bytes": res["peak_rss_bytes"],
            "buffer_nbytes": cap * width * 4,
            "wall_s": res["wall_s"],
        }
        print(f"  memory buffer {cap}: peak RSS {res['peak_rss_bytes'] / 2**20:.0f} MiB", flush=True)
    big = out["1000000"]
    big["rss_minus_buffer_bytes"] = big["peak_rss_bytes"] - big["buffer_nbytes"]
    big["target_met"] = big["rss_minus_buffer_bytes"] <= 600 * 2**20
    return out


def _env_lines(e: dict[str, Any]) -> list[str]:
    rates = ", ".join(f"N={n}: {e['position']['vector'][str(n)]:,.0f}" for n in e["sizes"])
    return [f"env steps/s (position, vector env): {rates}"]


def _agent_lines(a: dict[str, Any]) -> list[str]:
    lines = ["gradient updates/s at batch 256 (median [min-max] ms per update):"]
    for r in a["rows"]:
        u, b = r["ways"]["update"], r["ways"]["minimal eager baseline"]
        lines.append(
            f"  {str(r['hidden_sizes']):<11} threads {r['threads']}: {u['updates_per_s_median']:6.0f}/s "
            f"{u['ms_median']:.2f} [{u['ms_min']:.2f}-{u['ms_max']:.2f}] ms; minimal eager baseline "
            f"{b['ms_median']:.2f} ms; ratio {r['update_over_baseline_median']:.2f}; through autograd "
            f"{r['ways']['update (autograd)']['ms_median']:.2f} ms"
            + (
                f"; bfloat16 {r['ways']['update (bfloat16)']['ms_median']:.2f} ms "
                f"({r['bfloat16_over_float32_median']:.2f}x, {'native' if r['native_bfloat16'] else 'emulated'})"
                if "update (bfloat16)" in r["ways"]
                else ""
            )
            + (
                f"; torch's kernels {r['ways']['update (torch kernels)']['ms_median']:.2f} ms, oneDNN for the hidden "
                f"layers {r['ways']['update (oneDNN hidden layers)']['ms_median']:.2f} ms "
                f"({r['onednn_over_torch_kernels_median']:.2f}x)"
            )
        )
    return lines


def _equal_lines(q: dict[str, Any]) -> list[str]:
    lines = [
        f"equal settings, whole process, {q['steps']} steps, {q['repeats']} interleaved runs each, "
        f"torch threads: {q['torch_threads']}:"
    ]
    for h, r in q["by_hidden"].items():
        o, s, x = r["ours_wall_s"], r["sb3_wall_s"], r["ratio_ours_over_sb3"]
        lines.append(
            f"  {h:<10} ours {o['median']:.1f} s [{o['min']:.1f}-{o['max']:.1f}]  SB3 {s['median']:.1f} s "
            f"[{s['min']:.1f}-{s['max']:.1f}]  ours/SB3 {x['median']:.2f} [{x['min']:.2f}-{x['max']:.2f}]"
        )
        lines.append(_floor_line(r, "ours"))
        if "ours_bfloat16_wall_s" in r:
            b, y = r["ours_bfloat16_wall_s"], r["ratio_ours_bfloat16_over_sb3"]
            lines.append(
                f"  {'':<10} ours at bfloat16 {b['median']:.1f} s [{b['min']:.1f}-{b['max']:.1f}]  "
                f"ours/SB3 {y['median']:.2f} [{y['min']:.2f}-{y['max']:.2f}]"
            )
            lines.append(_floor_line(r, "ours_bfloat16"))
    return lines


def _floor_line(r: dict[str, Any], name: str) -> str:
    loop, z = r[f"{name}_loop_time_s"], r[f"ratio_{name}_updates_and_start_over_sb3"]
    return (
        f"  {'':<10}   of which updates {loop['updates']:.1f} s, env steps {loop['env_step']:.1f} s, acting "
        f"{loop['acting']:.1f} s, buffer writes {loop['buffer_write']:.1f} s; without these three and the periodic "
        f"work: /SB3 {z['median']:.2f} [{z['min']:.2f}-{z['max']:.2f}]"
    )


def _contention_lines(c: dict[str, Any]) -> list[str]:
    lines = [
        f"one busy neighbour, {c['steps']} steps, {c['repeats']} runs each, {c['cpus']} CPUs: wall s alone -> "
        "beside it, slowdown median [min-max]"
    ]
    for h, rows in c["by_hidden"].items():
        for name, r in rows.items():
            a, b, x = r["alone_wall_s"], r["busy_wall_s"], r["slowdown"]
            lines.append(
                f"  {h:<10} {name:<28} {a['median']:.1f} -> {b['median']:.1f} s  {x['median']:.2f}x "
                f"[{x['min']:.2f}-{x['max']:.2f}]"
            )
    return lines


def _solve_lines(v: dict[str, Any]) -> list[str]:
    lines = [
        f"time to {v['threshold']:.0%} rolling training success (position): ours median "
        f"{v['ours_median_s']} s ({v['ours_reached']} seeds reached), SB3 median {v['sb3_median_s']} s "
        f"({v['sb3_reached']} reached)"
    ]
    for name in ("ours", "sb3"):
        for r in v[name]:
            lines.append(
                f"  {name} seed {r['seed']}: {r['seconds']} s, {r['steps']} steps, held "
                f"{r['held_fraction']}, max {r['max_success']}, final {r['final_success']}"
            )
    return lines


def _scaling_lines(sc: dict[str, Any]) -> list[str]:
    lines = ["scaling ([64,64], batch 256): num_envs, updates/step -> transitions/s, updates/s, us/transition"]
    for r in sc["by_num_envs"]:
        lines.append(
            f"  {r['num_envs']:>3} {r['updates_per_step']:>3} -> {r['transitions_per_s']:9.0f} "
            f"{r['updates_per_s']:7.0f} {r['us_per_transition']:8.1f}"
        )
    lines.append(
        "  batch -> updates/s: " + ", ".join(f"{r['batch_size']}: {r['updates_per_s']:.0f}" for r in sc["by_batch"])
    )
    return lines


def _memory_lines(mem: dict[str, Any]) -> list[str]:
    m = mem["1000000"]
    return [
        f"peak RSS, 1e6 buffer filled: {m['peak_rss_bytes'] / 2**20:.0f} MiB; buffer "
        f"{m['buffer_nbytes'] / 2**20:.0f} MiB; excess {m['rss_minus_buffer_bytes'] / 2**20:.0f} MiB "
        f"(target <= 600 MiB: {'met' if m['target_met'] else 'NOT met'}); same run with a 1e4 buffer "
        f"{mem['10000']['peak_rss_bytes'] / 2**20:.0f} MiB"
    ]


_SECTION_LINES = {
    "env": _env_lines,
    "agent": _agent_lines,
    "equal": _equal_lines,
    "equal_defaults": _equal_lines,
    "contention": _contention_lines,
    "solve": _solve_lines,
    "scaling": _scaling_lines,
    "memory": _memory_lines,
}


def _table(results: dict[str, Any]) -> str:
    lines = [f"machine: {results.get('machine')}"]
    for key, section_lines in _SECTION_LINES.items():
        if key in results:
            lines += section_lines(results[key])
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m ddpg_uav.bench", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="a short smoke run of every part (noisy numbers)")
    parser.add_argument("--only", nargs="+", choices=PARTS, default=list(PARTS), help="parts to run")
    parser.add_argument("--steps", type=int, default=20_000, help="equal-settings training steps")
    parser.add_argument("--repeats", type=int, default=3, help="equal-settings runs per program and size")
    parser.add_argument("--threads", type=int, default=1, help="torch threads of both programs' training")
    parser.add_argument(
        "--bfloat16",
        action="store_true",
        help="equal part: ours also at agent.precision=bfloat16, interleaved with the float32 and SB3 runs",
    )
    parser.add_argument(
        "--sizes",
        type=int,
        nargs="+",
        default=[64, 256],
        help="hidden widths [h, h] of the agent, equal and contention parts",
    )
    parser.add_argument("--seeds", type=int, default=3, help="seeds of ours in the solve part")
    parser.add_argument("--sb3-seeds", type=int, default=None, help="seeds of SB3 in the solve part (default --seeds)")
    parser.add_argument("--best", nargs="*", default=list(BEST_POSITION), help="Hydra overrides of ours (solve)")
    parser.add_argument("--solve-steps", type=int, default=60_000, help="ours' budget in the solve part")
    parser.add_argument("--sb3-steps", type=int, default=60_000, help="SB3's budget in the solve part")
    parser.add_argument("--sb3-arch", type=int, nargs="+", default=[64, 64], help="SB3 net_arch in the solve part")
    parser.add_argument(
        "--json",
        type=Path,
        default=None,
        help=f"results file (default {DEFAULT_JSON}; with --quick {QUICK_DIR / DEFAULT_JSON.name})",
    )
    parser.add_argument(
        "--plot",
        type=Path,
        default=None,
        help=f"scaling plot (default {DEFAULT_PLOT}; with --quick {QUICK_DIR / DEFAULT_PLOT.name})",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    args = _parser().parse_args(argv)
    if args.json is None:
        args.json = QUICK_DIR / DEFAULT_JSON.name if args.quick else DEFAULT_JSON
    if args.plot is None:
        args.plot = QUICK_DIR / DEFAULT_PLOT.name if args.quick else DEFAULT_PLOT

    results: dict[str, Any] = {}
    if args.json.exists():
        results = json.loads(args.json.read_text())
    results["machine"] = _machine()
    timeout = 600.0 if args.quick else 3600.0
    if "env" in args.only:
        from ddpg_uav.bench import env as env_bench

        results["env"] = env_bench.run_benchmark(min_time=0.02 if args.quick else 0.05, trials=3 if args.quick else 15)
    if "agent" in args.only:
        results["agent"] = _agent_part(args.sizes, args.quick)
    if "equal" in args.only:
        steps = 2000 if args.quick else args.steps
        repeats = 1 if args.quick else args.repeats
        results["equal"] = equal_settings(steps, repeats, args.threads, args.sizes, timeout, args.bfloat16)
        results["equal_defaults"] = equal_settings(
            steps, repeats, None, args.sizes[:1] if args.quick else args.sizes, timeout, args.bfloat16
        )
    if "contention" in args.only:
        results["contention"] = contention(
            2000 if args.quick else args.steps,
            1 if args.quick else args.repeats,
            args.sizes[:1] if args.quick else args.sizes,
            timeout,
        )
    if "solve" in args.only:
        results["solve"] = _solve_part(args, timeout)
    if "scaling" in args.only:
        results["scaling"] = scaling(args.quick)
        plot_scaling(results["scaling"], args.plot)
    if "memory" in args.only:
        results["memory"] = memory(timeout)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(results, indent=1, default=str) + "\n")
    print(_table(results))
    print(f"wrote {args.json}" + (f" and {args.plot}" if "scaling" in args.only else ""))
    return results


def _agent_part(hidden_widths: Sequence[int], quick: bool) -> dict[str, Any]:
    """The ``agent`` part: updates/s at [h, h] for each width and at the default networks, 1 and 2 threads."""
    from ddpg_uav.agent.ddpg import AgentConfig
    from ddpg_uav.bench import agent as agent_bench

    sizes = [[h, h] for h in hidden_widths]
    if list(AgentConfig().hidden_sizes) not in sizes:
        sizes.append(list(AgentConfig().hidden_sizes))
    # --quick times bfloat16 at [64,64] only: on a CPU without native bfloat16 a [256,256] update takes ~0.1 s
    rows = [
        agent_bench.time_updates(
            hs,
            256,
            th,
            50 if quick else 100,
            3 if quick else 5,
            bfloat16=not quick or hs == [64, 64],
        )
        for hs in sizes
        for th in (1, 2)
    ]
    return {"default_hidden_sizes": list(AgentConfig().hidden_sizes), "rows": rows}


def _solve_part(args: argparse.Namespace, timeout_s: float) -> dict[str, Any]:
    """The ``solve`` part with the command line's seeds and budgets (one seed and 3000 steps each with --quick)."""
    n = 1 if args.quick else args.seeds
    n_sb3 = n if args.sb3_seeds is None else args.sb3_seeds
    return solve(
        list(range(n)),
        args.best,
        3000 if args.quick else args.solve_steps,
        3000 if args.quick else args.sb3_steps,
        args.sb3_arch,
        list(range(n_sb3)),
        args.threads,
        timeout_s,
    )


if __name__ == "__main__":
    main()
