"""The moving-target optimum (ddpg_uav/reference/capture.py): textbook cases, the root finder against a dense
scan on random starts, the tail-entry search against a fine pose grid, and the path it finds flown to the set."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from ddpg_uav.envs.intercept import InterceptVectorEnv, TailEntryVectorEnv
from ddpg_uav.reference.capture import (
    capture_time,
    first_crossing,
    intercept_length,
    tail_entry_length,
    target_pose_at,
)
from ddpg_uav.reference.guidance import make_guidance_law
from ddpg_uav.reference.optimum import position_min_time, turn_radius
from ddpg_uav.sim.dubins import WORDS, dubins_actions, shortest_dubins

V, NA, D_MIN, TOL = 200.0, 4.0, 500.0, math.radians(10.0)
R = turn_radius(V, NA)


def _row(x: float, z: float, psi: float, speed: float, motion: int = 0, rate: float = 0.0) -> np.ndarray:
    row = np.zeros(10)
    row[:6] = [x, z, psi, speed, motion, rate]
    return row


def test_head_on_and_tail_chase_are_the_textbook_closing_times() -> None:
    starts = np.zeros((2, 3))  # at the origin heading north
    targets = np.stack([_row(5000.0, 0.0, math.pi, 100.0), _row(5000.0, 0.0, 0.0, 100.0)])
    found = capture_time(starts, targets, V, NA, D_MIN)
    np.testing.assert_allclose(found.time, [4500.0 / 300.0, 4500.0 / 100.0], atol=2e-3)  # (D - d_min) / (v +- v_T)
    astern = capture_time(starts[1:], targets[1:], V, NA, D_MIN, TOL)
    assert astern.time[0] == pytest.approx(4500.0 / 100.0, abs=2e-3)  # already on its six: the same straight chase
    assert np.isnan(capture_time(starts[:1], _row(5000.0, 0.0, 0.0, 100.0, motion=2)[None], V, NA, D_MIN).time[0])


def test_a_crawling_target_gives_the_fixed_point_optimum() -> None:
    rng = np.random.default_rng(0)
    starts = np.stack([rng.uniform(-4000, 4000, 8), rng.uniform(-4000, 4000, 8), rng.uniform(-3, 3, 8)], 1)
    targets = np.stack([_row(0.0, 0.0, 0.0, 1e-6) for _ in range(8)])
    found = capture_time(starts, targets, V, NA, D_MIN, time_tolerance=1e-4)
    fixed = position_min_time(starts[:, 0], starts[:, 1], starts[:, 2], 0.0, 0.0, V, NA, D_MIN, grid_size=129)
    np.testing.assert_allclose(found.time, fixed, atol=1e-3)


def _starts(vector: type, motion: str, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    env = vector(n, {"target_motion": motion})
    _, info = env.reset(seed=seed)
    return info["state"][:, [3, 5, 2]], info["target"]


def _dense_first_root(
    starts: np.ndarray, targets: np.ndarray, tolerance: float | None, step: float, upto: np.ndarray
) -> np.ndarray:
    """Brute force: the gap on a dense grid up to ``upto`` (+1 s), its first t <= 0."""
    out = np.full(len(starts), np.inf)
    for i in range(len(starts)):
        t = np.arange(0.0, upto[i] + 1.0, step)
        pose = target_pose_at(np.repeat(targets[i : i + 1], t.size, 0), t)
        s = np.repeat(starts[i : i + 1], t.size, 0)
        if tolerance is None:
            gap = intercept_length(s, pose, V, NA, D_MIN) - V * t
        else:
            gap = tail_entry_length(s, pose, R, D_MIN, tolerance) - V * t
        below = np.flatnonzero(gap <= 0.0)
        out[i] = t[below[0]] if below.size else np.inf
    return out


@pytest.mark.parametrize("motion", ["straight", "turn"])
def test_intercept_root_matches_a_dense_scan_on_random_starts(motion: str) -> None:
    starts, targets = _starts(InterceptVectorEnv, motion, 50, 11)
    found = capture_time(starts, targets, V, NA, D_MIN, scan_step=0.5)
    dense = _dense_first_root(starts, targets, None, 0.02, found.time)
    np.testing.assert_allclose(found.time, dense, atol=0.021)  # the scan missed no earlier sign change


@pytest.mark.parametrize("motion", ["straight", "turn"])
def test_tail_entry_root_matches_a_dense_scan_on_random_starts(motion: str) -> None:
    starts, targets = _starts(TailEntryVectorEnv, motion, 12, 5)
    found = capture_time(starts, targets, V, NA, D_MIN, TOL, scan_step=0.5)
    dense = _dense_first_root(starts, targets, TOL, 0.1, found.time)
    np.testing.assert_allclose(found.time, dense, atol=0.101)


def test_tail_entry_search_is_no_longer_than_a_fine_pose_grid() -> None:
    rng = np.random.default_rng(2)
    n = 30
    starts = np.stack([rng.uniform(-5000, 5000, n), rng.uniform(-5000, 5000, n), rng.uniform(-3, 3, n)], 1)
    targets = np.stack([np.zeros(n), np.zeros(n), rng.uniform(-3, 3, n)], 1)
    found = tail_entry_length(starts, targets, R, D_MIN, TOL)
    # brute force: Dubins lengths to a fine grid of the set's poses (radius x rear bearing x heading)
    r, b, h = np.meshgrid(np.linspace(0, 1, 11), np.linspace(-0.5 * math.pi, 0.5 * math.pi, 61), np.linspace(-1, 1, 9))
    for i in range(n):
        beta = math.pi - targets[i, 2] + b.ravel()
        poses = np.stack(
            [r.ravel() * D_MIN * np.cos(beta), r.ravel() * D_MIN * np.sin(beta), targets[i, 2] + TOL * h.ravel()], 1
        )
        brute = shortest_dubins(np.repeat(starts[i : i + 1], len(poses), 0), poses, R).length.min()
        assert found[i] <= brute + 1.0


@pytest.mark.parametrize("tolerance", [None, TOL])
def test_the_gap_is_continuous_at_most_roots(tolerance: float | None) -> None:
    """Where f(T) = 0 at the root the shortest path into S(T) has length v T: the optimum is achievable there
    (elsewhere it is a lower bound); on the env's straight-target starts that is most of them."""
    starts, targets = _starts(TailEntryVectorEnv, "straight", 40, 21)
    found = capture_time(starts, targets, V, NA, D_MIN, tolerance)
    assert np.isfinite(found.time).all() and (found.residual <= 1e-9).all()  # the upper end: f <= 0
    assert (np.abs(found.residual) <= 1.0).mean() >= 0.7


def test_first_crossing_finds_the_first_of_several_roots() -> None:
    def gap(rows: np.ndarray, t: np.ndarray) -> np.ndarray:
        return np.cos(t) + 0.5 + 0.0 * rows  # first <= 0 at t = 2 pi / 3, not the later ones

    found = first_crossing(gap, 2, 20.0, 0.5, 1e-6)
    np.testing.assert_allclose(found, 2.0 * math.pi / 3.0, atol=2e-6)
    assert np.isinf(first_crossing(lambda rows, t: 1.0 + 0.0 * t, 1, 5.0, 0.5, 1e-3)).all()


# The intercept start where every guidance law took about 3x the optimum (seed 4800, start 26 of 200, straight
# target; docs/intercept.md, "Why the worst start takes 3x"): our start (x, z, psi_c) and the target row.
_WORST_START = np.array([47861.03625447886, 46510.356199344635, 1.8313737567984063])
_WORST_TARGET = np.array(
    [50000.0, 50000.0, -3.096805305940066, 154.55168640643828, 0.0, 0.0, 0.305, 0.16955, 3.39058, -3.02164]
)


def test_the_worst_baseline_start_has_the_optimum_it_claims_and_it_is_flown() -> None:
    found = capture_time(_WORST_START[None], _WORST_TARGET[None], V, NA, D_MIN)
    best = float(found.time[0])
    assert best == pytest.approx(29.456, abs=0.01) and abs(found.residual[0]) < 1.0
    # no earlier root of the gap with the fine closed-form disc optimum, every 0.05 s
    times = np.arange(0.0, best - 0.02, 0.05)
    poses = target_pose_at(np.repeat(_WORST_TARGET[None], len(times), 0), times)
    fine = position_min_time(*_WORST_START, poses[:, 0], poses[:, 1], V, NA, D_MIN) * V
    assert (fine - V * times > 0.0).all()
    # independently: the Dubins distance to a dense ring of end poses around the target at T* is v T* ...
    at = target_pose_at(_WORST_TARGET[None], np.array([best]))[0]
    angle, heading = (a.ravel() for a in np.meshgrid(np.linspace(0, 2 * np.pi, 720), np.linspace(-np.pi, np.pi, 360)))
    ends = np.stack([at[0] + D_MIN * np.cos(angle), at[1] + D_MIN * np.sin(angle), heading], 1)
    paths = shortest_dubins(np.repeat(_WORST_START[None], len(ends), 0), ends, R)
    k = int(np.argmin(paths.length))
    assert paths.length[k] == pytest.approx(V * best, abs=2.0)
    # ... and that path, flown in the env, ends the episode with a success at the decision after T*
    env = InterceptVectorEnv(1, {"target_motion": "straight"})
    state = np.array([[V, 0.0, _WORST_START[2], _WORST_START[0], 2500.0, _WORST_START[1]]])
    actions = dubins_actions(paths.segments[k], WORDS[int(paths.word[k])], R, V, 0.1, 400)
    success, flown = _episode(env, state, lambda obs, info, step: np.array([[actions[step]]], dtype=np.float32))
    assert success and flown == pytest.approx(best, abs=0.1)
    # lead pursuit turns the short way to the line of sight and ends in a stern chase: > 2.5x
    law = make_guidance_law("lead_pursuit", "intercept", env.params)
    success, flown = _episode(env, state, lambda obs, info, step: law(obs, info))
    assert success and flown > 2.5 * best


def _episode(env: InterceptVectorEnv, state: np.ndarray, act: Callable[..., np.ndarray]) -> tuple[bool, float]:
    """(success, flight time [s]) of one episode from ``state`` and the worst start's target, ``act(obs, info,
    step)`` choosing each action."""
    obs, info = env.reset(seed=0, options={"state": state, "target": _WORST_TARGET})
    for step in range(env.params.max_steps):
        obs, _, terminated, truncated, info = env.step(act(obs, info, step))
        if terminated[0] or truncated[0]:
            return bool(info["success"][0]), (step + 1) * env.params.dt
    return False, math.inf
