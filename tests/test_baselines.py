"""Tests of ddpg_uav.reference.baselines with a local exact level-turn integrator, and in the real vector envs when
present."""

from __future__ import annotations

import math
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from ddpg_uav.reference.baselines import (
    BASELINES,
    BangBang,
    ProportionalNavigation,
    PurePursuit,
    RandomPolicy,
    baselines_for,
    make_baseline,
)
from ddpg_uav.reference.optimum import attitude_min_time, position_min_time

PARAMS = SimpleNamespace(
    speed=200.0, na_max=4.0, dt=0.1, g=9.81, d_min=500.0, d_max=10_000.0, heading_tolerance=math.radians(3.0)
)
RADIUS = PARAMS.speed**2 / (PARAMS.g * PARAMS.na_max)
ATTITUDE = SimpleNamespace(speed=200.0, na_max=4.0, dt=0.1, g=9.81, heading_tolerance=math.radians(3.0))


def _wrap(angle: np.ndarray) -> np.ndarray:
    return np.mod(angle + math.pi, 2 * math.pi) - math.pi


def _step(
    x: np.ndarray, z: np.ndarray, psi: np.ndarray, action: np.ndarray, params: Any = PARAMS
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact coordinated level turn over one decision: d psi/dt = -g Na / v, position along the arc's chord."""
    na = action * params.na_max
    dpsi = -params.g * na / params.speed * params.dt
    chord = params.speed * params.dt * np.sinc(dpsi / (2 * math.pi))
    mid = psi + 0.5 * dpsi
    return x + chord * np.cos(mid), z - chord * np.sin(mid), psi + dpsi


def _position_obs(
    x: np.ndarray, z: np.ndarray, psi: np.ndarray, tx: np.ndarray, tz: np.ndarray, last_action: np.ndarray
) -> np.ndarray:
    distance = np.hypot(tx - x, tz - z)
    bearing = _wrap(np.arctan2(-(tz - z), tx - x) - psi)
    return np.stack([distance / PARAMS.d_max, bearing / math.pi, np.abs(last_action)], axis=1).astype(np.float32)


def _fly_position(
    policy: Callable[..., np.ndarray], tx: np.ndarray, tz: np.ndarray, psi0: np.ndarray, max_steps: int = 600
) -> tuple[np.ndarray, np.ndarray]:
    """Fly from (0, 0) heading psi0 until within D_min; returns decisions taken (inf if never) and first actions."""
    n = tx.size
    x, z, psi = np.zeros(n), np.zeros(n), psi0.astype(np.float64).copy()
    last = np.zeros(n)
    steps = np.full(n, np.inf)
    first = None
    for k in range(1, max_steps + 1):
        action = policy(_position_obs(x, z, psi, tx, tz, last), None)
        assert action.shape == (n, 1) and action.dtype == np.float32
        assert np.all(np.abs(action) <= 1.0)
        if first is None:
            first = action[:, 0].copy()
        last = action[:, 0].astype(np.float64)
        x, z, psi = _step(x, z, psi, last)
        reached = (np.hypot(tx - x, tz - z) <= PARAMS.d_min) & np.isinf(steps)
        steps[reached] = k
    return steps, first


def _body_target(forward: np.ndarray, left: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World (x, z) of a point `forward` ahead and `left` to the left of an aircraft at the origin heading psi."""
    return forward * np.cos(psi) - left * np.sin(psi), -forward * np.sin(psi) - left * np.cos(psi)


# --- pure pursuit ---------------------------------------------------------------------------------------------------


def test_pure_pursuit_turns_toward_left_and_right_targets() -> None:
    policy = PurePursuit(PARAMS)
    psi = np.zeros(2)
    tx, tz = _body_target(np.array([3000.0, 3000.0]), np.array([3000.0, -3000.0]), psi)  # left, right
    obs = _position_obs(np.zeros(2), np.zeros(2), psi, tx, tz, np.zeros(2))
    action = policy(obs)[:, 0]
    # Left target: Na < 0 (left turn, psi grows); right target: Na > 0.  Both at full rate (45 deg off the nose).
    np.testing.assert_array_equal(action, [-1.0, 1.0])
    _, _, new_psi = _step(np.zeros(2), np.zeros(2), psi, action.astype(np.float64))
    assert new_psi[0] > 0.0 > new_psi[1]


def test_pure_pursuit_flies_straight_at_a_target_ahead() -> None:
    policy = PurePursuit(PARAMS)
    distance = np.array([2010.0, 5033.0, 9071.0])  # not on a step boundary
    psi = np.array([0.0, 1.0, -2.5])
    tx, tz = _body_target(distance, np.zeros(3), psi)
    steps, first = _fly_position(policy, tx, tz, psi)
    np.testing.assert_allclose(first, 0.0, atol=1e-5)
    np.testing.assert_array_equal(steps, np.ceil((distance - PARAMS.d_min) / (PARAMS.speed * PARAMS.dt)))


def test_pure_pursuit_exact_final_step_aligns_the_nose() -> None:
    policy = PurePursuit(PARAMS)
    step_turn = PARAMS.g * PARAMS.na_max * PARAMS.dt / PARAMS.speed
    delta = np.array([0.3 * step_turn, -0.7 * step_turn, 1.5 * step_turn])
    obs = np.stack([np.full(3, 0.5), delta / math.pi, np.zeros(3)], axis=1).astype(np.float32)
    np.testing.assert_allclose(policy(obs)[:, 0], [-0.3, 0.7, -1.0], rtol=1e-5)


def test_pure_pursuit_reaches_targets_outside_the_turning_circles_no_faster_than_the_optimum() -> None:
    rng = np.random.default_rng(7)
    n = 200
    distance = rng.uniform(2500.0, 8000.0, n)  # > 2 R + D_min: outside both turning circles
    bearing = rng.uniform(-math.pi, math.pi, n)
    psi = rng.uniform(-math.pi, math.pi, n)
    tx, tz = _body_target(distance * np.cos(bearing), distance * np.sin(bearing), psi)
    steps, _ = _fly_position(PurePursuit(PARAMS), tx, tz, psi)
    assert np.all(np.isfinite(steps))
    best = position_min_time(0.0, 0.0, psi, tx, tz, PARAMS.speed, PARAMS.na_max, PARAMS.d_min, PARAMS.g)
    ratio = steps * PARAMS.dt / best
    assert np.all(ratio >= 1.0 - 1e-9)  # nothing flies faster than the optimum
    assert np.all(ratio <= 1.25)  # pure pursuit is near-optimal from outside the turning circle


def test_pure_pursuit_orbits_a_target_inside_the_turning_circle() -> None:
    # Documented limitation: one turn radius abeam (the turning circle's centre) is circled for ever.
    tx, tz = _body_target(np.array([0.0]), np.array([RADIUS]), np.zeros(1))
    steps, _ = _fly_position(PurePursuit(PARAMS), tx, tz, np.zeros(1), max_steps=800)
    assert np.isinf(steps[0])


# --- proportional navigation ----------------------------------------------------------------------------------------


def test_pn_sign_and_rear_hemisphere_saturation() -> None:
    policy = ProportionalNavigation(PARAMS, gain=3.0)
    bearing = np.radians([30.0, -30.0, 120.0, -120.0, 0.0])
    obs = np.stack([np.full(5, 0.5), bearing / math.pi, np.zeros(5)], axis=1).astype(np.float32)
    action = policy(obs)[:, 0]
    expected_front = -3.0 * PARAMS.speed**2 * np.sin(bearing[:2]) / (PARAMS.g * 5000.0 * PARAMS.na_max)
    np.testing.assert_allclose(action[:2], expected_front, rtol=1e-5)
    np.testing.assert_array_equal(action[2:], [-1.0, 1.0, 0.0])


def test_pn_reaches_targets_in_the_forward_hemisphere() -> None:
    rng = np.random.default_rng(11)
    n = 200
    distance = rng.uniform(2000.0, 8000.0, n)
    bearing = rng.uniform(-0.5 * math.pi, 0.5 * math.pi, n)
    psi = rng.uniform(-math.pi, math.pi, n)
    tx, tz = _body_target(distance * np.cos(bearing), distance * np.sin(bearing), psi)
    steps, _ = _fly_position(ProportionalNavigation(PARAMS), tx, tz, psi)
    assert np.all(np.isfinite(steps))
    best = position_min_time(0.0, 0.0, psi, tx, tz, PARAMS.speed, PARAMS.na_max, PARAMS.d_min, PARAMS.g)
    assert np.all(steps * PARAMS.dt >= best - 1e-9)


def test_pn_rejects_bad_gain_and_missing_d_max() -> None:
    with pytest.raises(ValueError, match="gain"):
        ProportionalNavigation(PARAMS, gain=1.0)
    with pytest.raises(ValueError, match="d_max"):
        ProportionalNavigation(ATTITUDE)


# --- bang-bang ------------------------------------------------------------------------------------------------------


def test_bang_bang_reaches_tolerance_in_ceil_min_time_over_dt_steps() -> None:
    rng = np.random.default_rng(5)
    n = 500
    psi = rng.uniform(-math.pi, math.pi, n)
    target = rng.uniform(-math.pi, math.pi, n)
    best = attitude_min_time(target - psi, ATTITUDE.speed, ATTITUDE.na_max, ATTITUDE.heading_tolerance, ATTITUDE.g)
    policy = BangBang(ATTITUDE)
    steps = np.full(n, np.inf)
    heading = psi.copy()
    inside = np.abs(_wrap(target - heading)) <= ATTITUDE.heading_tolerance
    steps[inside] = 0
    for k in range(1, 200):
        obs = (_wrap(target - heading) / math.pi).astype(np.float32)[:, None]
        action = policy(obs, None)
        assert action.shape == (n, 1) and action.dtype == np.float32
        heading = heading - ATTITUDE.g * action[:, 0] * ATTITUDE.na_max / ATTITUDE.speed * ATTITUDE.dt
        done = (np.abs(_wrap(target - heading)) <= ATTITUDE.heading_tolerance) & np.isinf(steps)
        steps[done] = k
    np.testing.assert_array_equal(steps, np.ceil(best / ATTITUDE.dt))
    ratio = steps[best > 0] * ATTITUDE.dt / best[best > 0]
    assert np.all(ratio >= 1.0) and np.all(ratio <= 1.0 + ATTITUDE.dt / best[best > 0] + 1e-9)


def test_bang_bang_turns_the_shortest_way() -> None:
    # +170 deg to the left: turn left (Na < 0); -170 deg: right; +190 deg arrives wrapped as -170 deg.
    obs = (np.radians([170.0, -170.0]) / math.pi).astype(np.float32)[:, None]
    np.testing.assert_array_equal(BangBang(ATTITUDE)(obs)[:, 0], [-1.0, 1.0])


def test_pure_pursuit_on_the_attitude_task_is_bang_bang() -> None:
    obs = np.linspace(-1.0, 1.0, 101, endpoint=False).astype(np.float32)[:, None]
    np.testing.assert_array_equal(PurePursuit(ATTITUDE)(obs), BangBang(ATTITUDE)(obs))


# --- random, registry, validation -----------------------------------------------------------------------------------


def test_random_is_seeded_and_in_bounds() -> None:
    obs = np.zeros((1000, 3), dtype=np.float32)
    a = RandomPolicy(np.random.default_rng(42))(obs)
    b = RandomPolicy(np.random.default_rng(42))(obs)
    c = RandomPolicy(np.random.default_rng(43))(obs)
    assert a.shape == (1000, 1) and a.dtype == np.float32
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.all(np.abs(a) <= 1.0) and a.min() < -0.9 and a.max() > 0.9


def test_registry_and_factory() -> None:
    assert set(BASELINES) == {"random", "pure_pursuit", "pn", "bang_bang"}
    assert baselines_for("position") == ["random", "pure_pursuit", "pn"]
    assert baselines_for("attitude") == ["random", "pure_pursuit", "bang_bang"]
    rng = np.random.default_rng(0)
    assert isinstance(make_baseline("random", "position", PARAMS, rng), RandomPolicy)
    assert isinstance(make_baseline("pure_pursuit", "attitude", ATTITUDE, rng), PurePursuit)
    assert isinstance(make_baseline("pn", "position", PARAMS, rng), ProportionalNavigation)
    assert isinstance(make_baseline("bang_bang", "attitude", ATTITUDE, None), BangBang)
    with pytest.raises(ValueError, match=r"unknown baseline 'lqr'; known: random, pure_pursuit, pn, bang_bang"):
        make_baseline("lqr", "position", PARAMS, rng)
    with pytest.raises(ValueError, match="pn"):
        make_baseline("pn", "attitude", ATTITUDE, rng)
    with pytest.raises(ValueError, match="bang_bang"):
        make_baseline("bang_bang", "position", PARAMS, rng)
    with pytest.raises(ValueError, match="task"):
        make_baseline("pure_pursuit", "hover", PARAMS, rng)
    with pytest.raises(ValueError, match="rng"):
        make_baseline("random", "position", PARAMS, None)


def test_bad_obs_and_params_are_rejected() -> None:
    with pytest.raises(ValueError, match="obs must have shape"):
        PurePursuit(PARAMS)(np.zeros((4, 1), dtype=np.float32))
    with pytest.raises(ValueError, match="obs must have shape"):
        BangBang(ATTITUDE)(np.zeros(4, dtype=np.float32))
    with pytest.raises(ValueError, match="params.dt"):
        PurePursuit(SimpleNamespace(speed=200.0, na_max=4.0, dt=0.0, g=9.81, d_max=1.0))


# --- integration with the real vector envs (when the env package is present) ---------------------------------------


def _run_first_episodes(
    env_id: str, name: str, num_envs: int, seed: int
) -> tuple[dict[str, np.ndarray], Any, np.ndarray, np.ndarray]:
    """Run baseline `name` in the native vector env until every env has ended one episode.

    Returns the reset info (start states and targets), the env params, decisions taken and success per env.
    """
    envs_pkg = pytest.importorskip("ddpg_uav.envs")
    gym = pytest.importorskip("gymnasium")
    envs_pkg.register_envs()
    env = gym.make_vec(env_id, num_envs=num_envs)
    try:
        params = env.unwrapped.params if hasattr(env, "unwrapped") else env.params
        task = "position" if env_id.startswith("UAVPosition") else "attitude"
        policy = make_baseline(name, task, params, np.random.default_rng(seed))
        obs, info = env.reset(seed=seed)
        start = {"state": np.array(info["state"], copy=True), "target": np.array(info["target"], copy=True)}
        steps = np.zeros(num_envs, dtype=np.int64)
        success = np.zeros(num_envs, dtype=bool)
        ended = np.zeros(num_envs, dtype=bool)
        for _ in range(int(params.max_steps) + 1):
            obs, _, terminated, truncated, info = env.step(policy(obs, info))
            steps[~ended] += 1
            newly = (np.asarray(terminated) | np.asarray(truncated)) & ~ended
            success[newly] = np.asarray(info["success"])[newly]
            ended |= newly
            if ended.all():
                break
        assert ended.all()
        return start, params, steps, success
    finally:
        env.close()


def test_bang_bang_in_the_attitude_env_matches_the_closed_form_optimum() -> None:
    start, params, steps, success = _run_first_episodes("UAVAttitude-v0", "bang_bang", 256, seed=2024)
    best = attitude_min_time(
        start["target"] - start["state"][:, 2], params.speed, params.na_max, params.heading_tolerance, params.g
    )
    assert success.all()
    long_enough = best > params.dt  # starts already inside (or a step from) the tolerance say nothing of the ratio
    ratio = steps[long_enough] * params.dt / best[long_enough]
    assert np.all(ratio >= 1.0 - 1e-6)
    assert np.all(ratio <= 1.0 + params.dt / best[long_enough] + 1e-6)


@pytest.mark.parametrize("name", ["pure_pursuit", "pn"])
def test_position_baselines_in_the_env_never_beat_the_optimum(name: str) -> None:
    start, params, steps, success = _run_first_episodes("UAVPosition-v0", name, 256, seed=99)
    state, target = start["state"], start["target"]
    best = position_min_time(
        state[:, 3],
        state[:, 5],
        state[:, 2],
        target[:, 0],
        target[:, 1],
        params.speed,
        params.na_max,
        params.d_min,
        params.g,
    )
    assert success.mean() >= 0.9
    assert np.all(steps[success] * params.dt >= best[success] - 1e-6)


@pytest.mark.parametrize(
    "env_id,task,names",
    [
        ("UAVPosition-v0", "position", ("pure_pursuit", "pn")),
        ("UAVAttitude-v0", "attitude", ("pure_pursuit", "bang_bang")),
        ("UAVEndpoint-v0", "endpoint", ("pure_pursuit",)),
    ],
)
def test_baselines_read_an_observation_with_its_angles_in_turn_steps(env_id: str, task: str, names: tuple) -> None:
    """``step_turn_obs`` appends entries after eq. (6)'s, ``last_command_obs=false`` leaves one out: a baseline
    flies such an env as it flies the plain one, and refuses the plain width there (and the other in a plain env)."""
    gym = pytest.importorskip("gymnasium")
    fine_params: dict[str, Any] = {"step_turn_obs": True}
    if task != "attitude":  # and without the last command's entry, which comes after the columns they read
        fine_params.update(last_command_obs=False, w_overload=0.0)
    plain, fine = (gym.make_vec(env_id, num_envs=32, params=p) for p in (None, fine_params))
    for name in names:
        plain_policy = make_baseline(name, task, plain.unwrapped.params)
        fine_policy = make_baseline(name, task, fine.unwrapped.params)
        obs_plain, _ = plain.reset(seed=7)
        obs_fine, _ = fine.reset(seed=7)
        for _ in range(20):
            action = plain_policy(obs_plain)
            np.testing.assert_array_equal(fine_policy(obs_fine), action)
            obs_plain = plain.step(action)[0]
            obs_fine = fine.step(action)[0]
        if obs_plain.shape != obs_fine.shape:  # position: one entry more, one less
            with pytest.raises(ValueError, match="obs must have shape"):
                fine_policy(obs_plain)
            with pytest.raises(ValueError, match="obs must have shape"):
                plain_policy(obs_fine)
