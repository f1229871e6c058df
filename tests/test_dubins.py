"""The Dubins solver (ddpg_uav/sim/dubins.py): closed forms, every word lands on its goal, and the shortest word
against an independent brute-force search over arc-straight-arc and arc-arc-arc paths."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from ddpg_uav.sim.dubins import WORDS, dubins_path_end, dubins_words, shortest_dubins

R = 1000.0
TWO_PI = 2.0 * math.pi


def _random_pairs(n: int, seed: int, spread: float = 5_000.0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)

    def poses() -> np.ndarray:
        return np.stack(
            [rng.uniform(-spread, spread, n), rng.uniform(-spread, spread, n), rng.uniform(-3.2, 3.2, n)], 1
        )

    return poses(), poses()


@pytest.mark.parametrize(
    "goal,length",
    [
        ([5_000.0, 0.0, 0.0], 5_000.0),  # straight ahead (north)
        ([R, -R, math.pi / 2], math.pi / 2 * R),  # a quarter turn left: psi_c grows, the aircraft goes west
        ([R, R, -math.pi / 2], math.pi / 2 * R),  # a quarter turn right
        ([0.0, -2 * R, math.pi], math.pi * R),  # a U-turn to the left at the minimum radius
        ([0.0, 0.0, 0.0], 0.0),  # already there
        ([-3_000.0, -2 * R, math.pi], math.pi * R + 3_000.0),  # a U-turn left, then 3 km straight back south
    ],
)
def test_closed_forms(goal: list[float], length: float) -> None:
    assert shortest_dubins([0.0, 0.0, 0.0], goal, R).length[0] == pytest.approx(length, abs=1e-6)


def test_every_existing_word_lands_exactly_on_its_goal() -> None:
    start, goal = _random_pairs(3000, 1)
    words = dubins_words(start, goal, R)
    for k, word in enumerate(WORDS):
        ok = np.isfinite(words[k, :, 0])
        assert ok.mean() > 0.2, word
        end = dubins_path_end(start[ok], word, words[k, ok], R)
        np.testing.assert_allclose(end[:, :2], goal[ok, :2], atol=1e-7)
        heading_error = np.abs(np.mod(end[:, 2] - goal[ok, 2] + math.pi, TWO_PI) - math.pi)
        assert heading_error.max() < 1e-9, word
    assert np.isfinite(words[:2]).all()  # LSL and RSR always exist


def _bisect(gap: Callable[[float], float], a: float, b: float) -> float:
    """A root of ``gap`` in [a, b] (a sign change there), to 60 halvings."""
    sign_a = np.sign(gap(a))
    for _ in range(60):
        m = 0.5 * (a + b)
        a, b = (m, b) if np.sign(gap(m)) == sign_a else (a, m)
    return a


def _arc_end(m: Any, pose: tuple[float, float, float], first: float) -> tuple[Any, Any, Any]:
    """Where an arc of angle m (first = +1 left, -1 right) from pose (X, Y, theta) ends: X, Y, heading."""
    x0, y0, th0 = pose
    th = th0 + first * m
    return x0 + first * R * (np.sin(th) - np.sin(th0)), y0 - first * R * (np.cos(th) - np.cos(th0)), th


def _csc_gap(m: Any, pose: tuple[float, float, float], first: float, centre: tuple[float, float], last: float) -> Any:
    """C S C closes when the straight from the first arc's end is tangent to the last circle, on its `last` side."""
    qx, qy, th = _arc_end(m, pose, first)
    return np.cos(th) * (centre[1] - qy) - np.sin(th) * (centre[0] - qx) - last * R


def _middle_centre(m: Any, pose: tuple[float, float, float], first: float) -> tuple[Any, Any]:
    """Centre of the circle turning the other way, tangent at the first arc's end."""
    qx, qy, th = _arc_end(m, pose, first)
    return qx + first * R * np.sin(th), qy - first * R * np.cos(th)


def _ccc_gap(m: Any, pose: tuple[float, float, float], first: float, centre: tuple[float, float]) -> Any:
    """C C C closes when the middle circle touches the last circle (centres 2R apart)."""
    mx, my = _middle_centre(m, pose, first)
    return np.hypot(mx - centre[0], my - centre[1]) - 2.0 * R


def _brute_force(start: np.ndarray, goal: np.ndarray, grid: int = 20_000) -> np.ndarray:
    """Shortest C S C or C C C path by sweeping the first arc's angle t and root-finding the tangency condition
    that closes the path (independent of the closed forms). Standard frame (X, Y) = (x, -z)."""
    best = np.full(len(start), np.inf)
    t = np.linspace(0.0, TWO_PI, grid, endpoint=False)
    step = TWO_PI / grid
    for i, (s, g) in enumerate(zip(start, goal)):
        pose = (s[0], -s[1], s[2])
        xg, yg, thg = g[0], -g[1], g[2]
        for first in (1.0, -1.0):  # +1 left, -1 right
            for last in (1.0, -1.0):
                centre = (xg - last * R * np.sin(thg), yg + last * R * np.cos(thg))  # the goal's last circle
                gap = functools.partial(_csc_gap, pose=pose, first=first, centre=centre, last=last)
                f = gap(t)
                for j in np.flatnonzero(np.sign(f) != np.sign(np.roll(f, -1))):
                    a = _bisect(gap, t[j], t[j] + step)
                    qx, qy, thm = _arc_end(a, pose, first)
                    straight = np.cos(thm) * (centre[0] - qx) + np.sin(thm) * (centre[1] - qy)
                    if straight < -1e-6:
                        continue
                    q = np.mod(last * (thg - thm), TWO_PI)
                    best[i] = min(best[i], R * (a + q) + max(straight, 0.0))
            # C C C: the middle circle (the other way round) touches the goal's circle of the first's direction
            centre = (xg - first * R * np.sin(thg), yg + first * R * np.cos(thg))
            gap = functools.partial(_ccc_gap, pose=pose, first=first, centre=centre)
            f = gap(t)
            for j in np.flatnonzero((np.sign(f) != np.sign(np.roll(f, -1))) & (np.abs(f) < R)):
                a = _bisect(gap, t[j], t[j] + step)
                thm = _arc_end(a, pose, first)[2]
                ccx, ccy = _middle_centre(a, pose, first)
                touch_x, touch_y = 0.5 * (ccx + centre[0]), 0.5 * (ccy + centre[1])
                # heading on the middle circle (turning -first) at the touching point
                th_touch = math.atan2(touch_y - ccy, touch_x - ccx) - first * math.pi / 2
                middle = np.mod(-first * (th_touch - thm), TWO_PI)
                q = np.mod(first * (thg - th_touch), TWO_PI)
                best[i] = min(best[i], R * (a + middle + q))
    return best


def test_the_shortest_word_matches_a_brute_force_search() -> None:
    """40 random pairs (near and far) plus pairs closer than 2R, where the C C C words win."""
    start, goal = _random_pairs(30, 7)
    near_start, near_goal = _random_pairs(10, 8, spread=900.0)
    start, goal = np.concatenate([start, near_start]), np.concatenate([goal, near_goal])
    ours = shortest_dubins(start, goal, R).length
    brute = _brute_force(start, goal)
    relative = np.abs(ours - brute) / np.maximum(brute, 1.0)
    assert relative.max() < 1e-6, relative.max()
    words = shortest_dubins(start, goal, R).word
    assert {WORDS[w] for w in words} >= {"LSL", "RSR", "LSR", "RSL"}


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match=r"start must have shape \(3,\) or \(N, 3\)"):
        shortest_dubins([0.0, 0.0], [1.0, 0.0, 0.0], R)
    with pytest.raises(ValueError, match="goal must be finite"):
        shortest_dubins([0.0, 0.0, 0.0], [math.nan, 0.0, 0.0], R)
    with pytest.raises(ValueError, match="radius must be a finite number > 0"):
        shortest_dubins([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0)
    with pytest.raises(ValueError, match="word must be three letters"):
        dubins_path_end([0.0, 0.0, 0.0], "LSX", [[1.0, 1.0, 1.0]], R)


def test_path_points_run_from_the_start_to_the_end_at_even_spacing() -> None:
    from ddpg_uav.sim.dubins import dubins_path_points

    start, goal = _random_pairs(5, 3)
    best = shortest_dubins(start, goal, R)
    for i in range(5):
        points = dubins_path_points(start[i], WORDS[best.word[i]], best.segments[i], R, samples=400)
        np.testing.assert_allclose(points[0, :2], start[i, :2], atol=1e-9)
        np.testing.assert_allclose(points[-1, :2], goal[i, :2], atol=1e-6)
        steps = np.hypot(*np.diff(points[:, :2], axis=0).T)
        spacing = best.length[i] / 399
        assert np.all(steps <= spacing + 1e-6) and steps.sum() == pytest.approx(best.length[i], rel=1e-4)
