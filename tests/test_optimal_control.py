"""The 3-D tasks' optimal-control reference (ddpg_uav/reference/optimal_control.py), with CasADi + IPOPT."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("casadi")

from ddpg_uav.envs.endpoint import EndpointVectorEnv  # noqa: E402
from ddpg_uav.envs.position import PositionVectorEnv  # noqa: E402
from ddpg_uav.reference.optimal_control import (  # noqa: E402
    ClimbProblem,
    ReferenceCache,
    dubins_airplane_time,
    initial_guesses,
    solve_reference,
)
from ddpg_uav.reference.optimum import endpoint_min_time, position_min_time  # noqa: E402
from ddpg_uav.sim.climb_model import climb_rk4_step  # noqa: E402


@pytest.mark.parametrize("env_type", [PositionVectorEnv, EndpointVectorEnv])
def test_with_level_flight_forced_it_is_the_planar_closed_form_optimum(env_type: type) -> None:
    env = env_type(5)
    _, info = env.reset(seed=2024)
    p, s, t = env.params, info["state"], info["target"]
    if env_type is PositionVectorEnv:
        exact = position_min_time(s[:, 3], s[:, 5], s[:, 2], t[:, 0], t[:, 1], p.speed, p.na_max, p.d_min)
    else:
        args = (s[:, 3], s[:, 5], s[:, 2], t[:, 0], t[:, 1], t[:, 2])
        exact = endpoint_min_time(*args, p.speed, p.na_max, p.d_min, p.heading_tolerance)
    problem = ClimbProblem.of_params(p, level=True)
    times = np.array([solve_reference(problem, start, target).time for start, target in zip(s, t)])
    np.testing.assert_allclose(times, exact, rtol=1e-3)


def _spiral_start() -> tuple[np.ndarray, np.ndarray]:
    """800 m from the target, pointing at it, 1.9 km below it: a climb at 30 deg needs 2.8 km of path at least.
    (The env's starts, 2 km or more away and at most 2 km below, make their height up with a detour: their optima
    turn less than a full circle.)"""
    return np.array([200.0, 0.0, 0.0, 24_200.0, 600.0, 25_000.0]), np.array([25_000.0, 2_500.0, 25_000.0])


def test_a_start_far_below_needs_a_spiral_and_its_controls_fly_into_the_sphere() -> None:
    from ddpg_uav.envs.params import Position3DParams

    problem = ClimbProblem.of_params(Position3DParams())
    start, target = _spiral_start()
    names = [name for name, _ in initial_guesses(problem, start, target)]
    assert any("+" in name for name in names) and any("+" not in name for name in names)
    solution = solve_reference(problem, start, target)
    least = (1_900.0 - problem.d_min) / (problem.speed * math.sin(problem.theta_max))
    assert solution.converged >= 2 and solution.time > least
    assert np.abs(solution.path[:, 1]).max() <= problem.theta_max + 1e-7  # IPOPT relaxes its bounds by 1e-8
    # the controls flown through the env's integrator (the same RK4, one step per interval) end in the sphere
    state = start[None]
    dt = solution.time / len(solution.controls)  # the refined solve's intervals
    for a_h, a_v in solution.controls:
        state = climb_rk4_step(state, [a_h], [a_v], dt, problem.na_max, problem.nv_max)
    np.testing.assert_allclose(state[0], solution.path[-1], atol=1e-4)
    assert np.linalg.norm(state[0, 3:6] - target) <= problem.d_min + 1e-3
    turned = abs(solution.path[-1, 2] - solution.path[0, 2])
    assert "+" in solution.guess and turned > math.pi  # the best came from a spiral's guess, and it turns round


def test_the_dubins_airplane_variant_is_the_low_altitude_closed_form() -> None:
    """Horizontal radius held at R (abs(a_h) <= cos(theta)^2), theta all but free (nv_max = 200), a pose target
    (d_min = 1 m, tolerance 1e-3 rad): the success set's slack (~2 m) bounds the difference."""
    problem = ClimbProblem(nv_max=200.0, d_min=1.0, heading_tolerance=1e-3, radius_floor=True, intervals=80)
    rng = np.random.default_rng(0)
    for _ in range(3):
        start = np.array([200.0, 0.0, rng.uniform(-3, 3), *(25e3 + rng.uniform(-4e3, 4e3, 1)), 2500.0, 25e3])
        start[4] += rng.uniform(-400, 400)
        start[5] += rng.uniform(-4e3, 4e3)
        target = np.array([25e3, 2500.0, 25e3, rng.uniform(-3, 3)])
        closed = dubins_airplane_time(problem, start, target)
        assert solve_reference(problem, start, target).time == pytest.approx(closed, rel=1.5e-3)
    with pytest.raises(ValueError, match="not the low-altitude case"):
        dubins_airplane_time(problem, np.array([200.0, 0, 0, 24e3, 0.0, 25e3]), np.array([25e3, 2500.0, 25e3, 0.0]))


def test_the_cache_keeps_times_by_start_and_refuses_another_problem(tmp_path) -> None:  # type: ignore[no-untyped-def]
    problem = ClimbProblem(level=True)
    start, target = np.array([200.0, 0.0, 0.0, 22e3, 2500.0, 25e3]), np.array([25e3, 25e3])
    cache = ReferenceCache(tmp_path / "cache.json")
    first = cache.time("position", problem, start, target)
    cache.save()
    again = ReferenceCache(tmp_path / "cache.json")
    assert again.times == cache.times and again.time("position", problem, start, target) == first
    with pytest.raises(ValueError, match="holds task 'position' for another problem"):
        again.time("position", ClimbProblem(level=True, d_min=400.0), start, target)


def test_bad_input_gets_a_one_line_error() -> None:
    with pytest.raises(ValueError, match="theta_max must be in"):
        ClimbProblem(theta_max=0.0)
    with pytest.raises(ValueError, match="intervals must be an integer >= 4"):
        ClimbProblem(intervals=2)
    with pytest.raises(ValueError, match="refine must be an integer >= 1"):
        ClimbProblem(refine=0)
    with pytest.raises(ValueError, match="target must be 3 finite numbers"):
        solve_reference(ClimbProblem(), np.array([200.0, 0, 0, 0, 0, 0]), [1.0, np.nan, 2.0])
