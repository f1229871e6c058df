"""``make bench-env``: full env steps per second of the native vector envs, beside a per-aircraft Python loop.

A "full env step" is everything ``step`` does: action checks and scaling, RK4 of eq. (3), observation,
reward, arena check, termination/truncation, info, and the same-step autoreset of the aircraft that ended,
under uniform random actions. The Python loop does the same step for one aircraft at a time with ``math``
(RK4 of eq. 3 with the control held, eq. (7) observation, shaped eq. (11) reward, termination, reset).
It also times the bare integrators and measures the RK4 error behind the default ``substeps = 1``.

Run: ``python -m ddpg_uav.bench.env [--quick] [--json PATH]``. It prints a table and, with ``--json``,
merges its dict into PATH under the key ``"env"`` (the lead merges it into ``bench/results.json``).
Timings are the best of 15 short (~0.05 s) trials, so a busy neighbour on the shared 2-core machine costs
repeats, not accuracy; never assert on them in tests.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ddpg_uav.envs import AttitudeParams, PositionParams, register_envs
from ddpg_uav.sim.dynamics import G, control_terms, rk4_inplace, rk4_level_inplace, rk4_step, rk4_workspace

__all__ = ["python_loop_position_step", "python_loop_attitude_step", "rk4_error", "run_benchmark", "main"]

SIZES: tuple[int, ...] = (1, 64, 1024, 16384)
TASKS: dict[str, str] = {"position": "UAVPosition-v0", "attitude": "UAVAttitude-v0"}


# ---- the per-aircraft Python reference (same step, one aircraft at a time) -----------------------------------


def _rk4_one(s: list[float], na: float, dt: float, g: float) -> list[float]:
    """RK4 of eq. (3) for one aircraft, coordinated turn (N_x = 0, N_y cos gamma_c = 1, N_y sin gamma_c = N_a)."""

    def f(v: float, th: float, ps: float) -> tuple[float, ...]:
        ct, st, cp, sp = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
        return (-st * g, (1.0 - ct) * g / v, -g * na / (v * ct), v * ct * cp, v * st, -v * ct * sp)

    v, th, ps = s[0], s[1], s[2]
    k1 = f(v, th, ps)
    k2 = f(v + 0.5 * dt * k1[0], th + 0.5 * dt * k1[1], ps + 0.5 * dt * k1[2])
    k3 = f(v + 0.5 * dt * k2[0], th + 0.5 * dt * k2[1], ps + 0.5 * dt * k2[2])
    k4 = f(v + dt * k3[0], th + dt * k3[1], ps + dt * k3[2])
    return [s[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(6)]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def python_loop_position_step(
    states: list[list[float]],
    phis: list[float],
    steps: list[int],
    actions: Sequence[float],
    p: PositionParams,
    rng: np.random.Generator,
) -> tuple[list[list[float]], list[float], list[bool], list[bool]]:
    """One full position-task step for every aircraft, in a plain Python loop (the benchmark's reference).

    ``states``/``phis``/``steps`` are updated in place (autoreset included); the target is the arena centre.
    Returns (observations, rewards, terminated, truncated).
    """
    cx, cz = 0.5 * p.arena_x, 0.5 * p.arena_z
    obs: list[list[float]] = []
    rewards: list[float] = []
    terms: list[bool] = []
    truncs: list[bool] = []
    for i in range(len(states)):
        na = max(-1.0, min(1.0, float(actions[i]))) * p.na_max
        s = _rk4_one(states[i], na, p.dt, p.g)
        steps[i] += 1
        dx, west = cx - s[3], s[5] - cz
        d = math.sqrt(dx * dx + west * west)
        bearing = _wrap(math.atan2(west, dx) - s[2])
        n_y = abs(na)
        phi = p.w_distance * (p.d_max - d) / p.d_max + p.w_overload * (p.na_max - n_y) / p.na_max
        outside = not (0 <= s[3] <= p.arena_x and 0 <= s[4] <= p.arena_height and 0 <= s[5] <= p.arena_z)
        success = d <= p.d_min and not outside
        term = success or outside
        trunc = steps[i] >= p.max_steps and not term
        if term:
            r = (1.0 if success else -1.0) - phis[i]
        else:
            r = p.shaping_gamma * phi - phis[i]
        o = [d / p.d_max, bearing / math.pi, n_y / p.na_max]
        if term or trunc:
            u0, u1, u2 = rng.random(3)
            dist = p.start_distance_min + (p.start_distance_max - p.start_distance_min) * u0
            beta = -math.pi + 2.0 * math.pi * u1
            s = [
                p.speed,
                0.0,
                -math.pi + 2.0 * math.pi * u2,
                cx + dist * math.cos(beta),
                0.5 * p.arena_height,
                cz - dist * math.sin(beta),
            ]
            steps[i] = 0
            dx, west = cx - s[3], s[5] - cz
            d = math.sqrt(dx * dx + west * west)
            phi = p.w_distance * (p.d_max - d) / p.d_max + p.w_overload
            o = [d / p.d_max, _wrap(math.atan2(west, dx) - s[2]) / math.pi, 0.0]
        states[i] = s
        phis[i] = phi
        obs.append(o)
        rewards.append(r)
        terms.append(term)
        truncs.append(trunc)
    return obs, rewards, terms, truncs


def python_loop_attitude_step(
    states: list[list[float]],
    targets: list[float],
    phis: list[float],
    steps: list[int],
    actions: Sequence[float],
    p: AttitudeParams,
    rng: np.random.Generator,
) -> tuple[list[list[float]], list[float], list[bool], list[bool]]:
    """One full attitude-task step for every aircraft, in a plain Python loop (the benchmark's reference)."""
    obs: list[list[float]] = []
    rewards: list[float] = []
    terms: list[bool] = []
    truncs: list[bool] = []
    for i in range(len(states)):
        na = max(-1.0, min(1.0, float(actions[i]))) * p.na_max
        s = _rk4_one(states[i], na, p.dt, p.g)
        steps[i] += 1
        err = _wrap(targets[i] - s[2])
        phi = (math.pi - abs(err)) / math.pi
        outside = not (0 <= s[3] <= p.arena_x and 0 <= s[4] <= p.arena_height and 0 <= s[5] <= p.arena_z)
        success = abs(err) <= p.heading_tolerance and not outside
        term = success or outside
        trunc = steps[i] >= p.max_steps and not term
        r = ((1.0 if success else -1.0) - phis[i]) if term else p.shaping_gamma * phi - phis[i]
        o = [err / math.pi]
        if term or trunc:
            u0, u1 = rng.random(2)
            targets[i] = -math.pi + 2.0 * math.pi * u0
            off = p.heading_tolerance + (2.0 * math.pi - 2.0 * p.heading_tolerance) * u1
            s = [p.speed, 0.0, _wrap(targets[i] - off), 0.5 * p.arena_x, 0.5 * p.arena_height, 0.5 * p.arena_z]
            steps[i] = 0
            err = _wrap(targets[i] - s[2])
            phi = (math.pi - abs(err)) / math.pi
            o = [err / math.pi]
        states[i] = s
        phis[i] = phi
        obs.append(o)
        rewards.append(r)
        terms.append(term)
        truncs.append(trunc)
    return obs, rewards, terms, truncs


# ---- timing ------------------------------------------------------------------------------------------------

Runner = Callable[[int], None]  # run(calls): perform `calls` steps


def _calibrate(run: Runner, min_time: float) -> int:
    """Number of calls that takes about ``min_time`` seconds."""
    run(1)  # warm-up
    calls = 1
    while True:
        t0 = time.perf_counter()
        run(calls)
        elapsed = time.perf_counter() - t0
        if elapsed >= min_time / 4 or calls >= 1 << 20:
            return max(1, int(calls * min_time / max(elapsed, 1e-9)))
        calls *= 2


def _interleaved_rates(runs: dict[str, tuple[Runner, int]], min_time: float, trials: int) -> dict[str, float]:
    """Items/s of each ``name: (run, items_per_call)``, best of ``trials``, the variants taking turns.

    Taking turns means every variant sees the same neighbours on a shared machine (here 2 cores, often busy),
    so ratios between them stay meaningful even when the absolute figures drift.
    """
    calls = {name: _calibrate(run, min_time) for name, (run, _) in runs.items()}
    best = dict.fromkeys(runs, math.inf)
    for _ in range(trials):
        for name, (run, _) in runs.items():
            t0 = time.perf_counter()
            run(calls[name])
            best[name] = min(best[name], time.perf_counter() - t0)
    return {name: items * calls[name] / best[name] for name, (_, items) in runs.items()}


def _vector_runner(env_id: str, n: int, level: bool) -> Runner:
    env = gym.make_vec(env_id, num_envs=n)
    env.reset(seed=0)
    base = env.unwrapped
    actions = np.random.default_rng(1).uniform(-1.0, 1.0, (16, n, 1)).astype(np.float32)

    def run(calls: int) -> None:
        for i in range(calls):
            if not level:
                base._flight.level = False  # force the general RK4 kernel (what the paper turn model always uses)
            env.step(actions[i & 15])

    return run


def _loop_runner(task: str, n: int) -> Runner:
    rng = np.random.default_rng(0)
    env = gym.make_vec(TASKS[task], num_envs=n)
    _, info = env.reset(seed=0)
    p = env.unwrapped.params
    states = [list(map(float, row)) for row in info["state"]]
    steps = [0] * n
    phis = [0.5] * n
    actions = np.random.default_rng(1).uniform(-1.0, 1.0, (16, n)).tolist()
    if task == "position":

        def run(calls: int) -> None:
            for i in range(calls):
                python_loop_position_step(states, phis, steps, actions[i & 15], p, rng)

        return run
    targets = [float(t) for t in info["target"]]

    def run_attitude(calls: int) -> None:
        for i in range(calls):
            python_loop_attitude_step(states, targets, phis, steps, actions[i & 15], p, rng)

    return run_attitude


def _integrator_runners(n: int) -> dict[str, Runner]:
    p = PositionParams()
    rng = np.random.default_rng(0)
    state = np.zeros((6, n))
    state[0] = p.speed
    state[2] = rng.uniform(-math.pi, math.pi, n)
    na = rng.uniform(-p.na_max, p.na_max, n)
    work = rk4_workspace(n)
    g_nx, g_ny_cos, neg_g_ny_sin = control_terms(na, "coordinated", G)
    control = np.stack([np.zeros(n), np.sqrt(1 + na * na), np.arctan(na)], axis=1)
    rows = np.ascontiguousarray(state.T)

    def general(calls: int) -> None:
        for _ in range(calls):
            rk4_inplace(state, g_nx, g_ny_cos, neg_g_ny_sin, p.dt, 1, G, work)

    def level(calls: int) -> None:
        for _ in range(calls):
            rk4_level_inplace(state, neg_g_ny_sin, p.dt, 1, work)

    def public(calls: int) -> None:
        for _ in range(calls):
            rk4_step(rows, control, p.dt)

    return {"rk4_inplace": general, "rk4_level_inplace": level, "rk4_step": public}


def rk4_error(substeps: int, dt: float = 0.1, steps: int = 500) -> float:
    """Position error [m] of RK4 after ``steps`` decisions of a max-rate level turn, against the exact circle.

    Default aircraft (200 m/s, na_max = 4): the circle has radius v^2 / (g na_max) = 1019 m and the 50 s
    cover ~2.5 turns. Runs the general kernel (``rk4_step``) so nothing is specialised away.
    """
    p = PositionParams()
    na = np.array([p.na_max])
    control = np.array([[0.0, math.sqrt(1.0 + p.na_max**2), math.atan(p.na_max)]])
    state = np.array([[p.speed, 0.0, 0.0, 0.0, 0.0, 0.0]])
    for _ in range(steps):
        state = rk4_step(state, control, dt, substeps)
    t = steps * dt
    r = p.speed**2 / (p.g * float(na[0]))
    omega = -p.g * float(na[0]) / p.speed  # right turn: psi decreases
    # x = r sin(-omega t)... from (0, 0) heading north turning right about the centre (0, r) in (x, z)
    x_exact = r * math.sin(-omega * t)
    z_exact = r * (1.0 - math.cos(omega * t))
    return math.hypot(float(state[0, 3]) - x_exact, float(state[0, 5]) - z_exact)


def run_benchmark(sizes: Sequence[int] = SIZES, min_time: float = 0.05, trials: int = 15) -> dict[str, Any]:
    """Measure everything; returns the dict that ``--json`` writes (rates keyed by str(N))."""
    register_envs()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    result: dict[str, Any] = {
        "machine": {
            "cpus": os.cpu_count(),
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "gymnasium": gym.__version__,
            "load_average_1min_at_start": load,
        },
        "sizes": list(sizes),
        "unit": "aircraft-steps per second, best of interleaved trials",
        "actions": "uniform random in [-1, 1]",
    }
    for task in TASKS:
        result[task] = {"vector": {}, "vector_general_rk4": {}, "python_loop": {}}
    result["integrator"] = {}
    for n in sizes:
        runs: dict[str, tuple[Runner, int]] = {}
        for task, env_id in TASKS.items():
            runs[f"{task}/vector"] = (_vector_runner(env_id, n, level=True), n)
            runs[f"{task}/vector_general_rk4"] = (_vector_runner(env_id, n, level=False), n)
        for name, run in _integrator_runners(n).items():
            runs[f"integrator/{name}"] = (run, n)
        rates = _interleaved_rates(runs, min_time, trials)
        loop_trials = max(3, trials // 3)  # a 16384-aircraft loop step takes ~0.15 s
        loops: dict[str, tuple[Runner, int]] = {f"{t}/python_loop": (_loop_runner(t, n), n) for t in TASKS}
        rates.update(_interleaved_rates(loops, min_time, loop_trials))
        for key, rate in rates.items():
            group, name = key.split("/")
            result[group].setdefault(name, {})[str(n)] = rate
    result["rk4_error_after_50s_m"] = {str(k): rk4_error(k) for k in (1, 2, 4)}
    return result


def _format(result: dict[str, Any]) -> str:
    machine = result["machine"]
    lines = [
        f"{result['unit']} ({result['actions']} actions); {machine['cpus']} CPUs, numpy {machine['numpy']}, "
        f"gymnasium {machine['gymnasium']}, load average {machine['load_average_1min_at_start']}",
        "",
    ]
    head = (
        f"{'task':9s} {'N':>6s} {'vector env':>12s} {'general RK4':>12s} {'Python loop':>12s} "
        f"{'vs loop':>8s} {'bare RK4':>12s} {'step/RK4':>9s}"
    )
    lines += [head, "-" * len(head)]
    for task in TASKS:
        for n in result["sizes"]:
            key = str(n)
            v = result[task]["vector"][key]
            vg = result[task]["vector_general_rk4"][key]
            lp = result[task]["python_loop"][key]
            bare = result["integrator"]["rk4_inplace"][key]
            lines.append(
                f"{task:9s} {n:6d} {v:12,.0f} {vg:12,.0f} {lp:12,.0f} {v / lp:7.1f}x {bare:12,.0f} {bare / vg:8.2f}x"
            )
    lines += [
        "",
        "vector env: the default (coordinated, level) path; general RK4: the same env forced onto the",
        "general eq. (3) kernel; bare RK4: rk4_inplace alone; step/RK4: time of a full general-kernel step",
        "over the bare integrator's. Bare integrators (aircraft-steps/s):",
    ]
    for name, by_n in result["integrator"].items():
        lines.append(f"  {name:18s} " + "  ".join(f"N={n}: {by_n[str(n)]:,.0f}" for n in result["sizes"]))
    lines += ["", "RK4 position error after 50 s of a max-rate level turn vs the exact circle (m):"]
    lines += [f"  substeps = {k}: {e:.2e}" for k, e in result["rk4_error_after_50s_m"].items()]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Command-line entry: print the table; ``--json PATH`` merges the result into PATH under ``"env"``."""
    parser = argparse.ArgumentParser(prog="python -m ddpg_uav.bench.env", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter trials (a smoke run, noisier figures)")
    parser.add_argument("--json", type=Path, default=None, help="merge the result into this JSON file under 'env'")
    args = parser.parse_args(argv)
    result = run_benchmark(min_time=0.02 if args.quick else 0.05, trials=3 if args.quick else 15)
    print(_format(result))
    if args.json is not None:
        data: dict[str, Any] = {}
        if args.json.exists():
            data = json.loads(args.json.read_text())
            if not isinstance(data, dict):
                raise ValueError(f"--json {args.json} must hold a JSON object, got {type(data).__name__}")
        data["env"] = result
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(data, indent=2) + "\n")
        print(f"\nwrote {args.json} ['env']")
    return result


if __name__ == "__main__":
    main()
