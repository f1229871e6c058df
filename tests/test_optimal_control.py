"""The 3-D tasks' optimal-control reference (ddpg_uav/reference/optimal_control.py), with CasADi + IPOPT."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("casadi")

from ddpg_uav.envs.endpoint import EndpointVectorEnv  # noqa: E402
from ddpg_uav.envs.position import PositionVectorEnv  # noqa: E402
from ddpg_uav.reference.optimal_control import (  # noqa: E402
    ENDPOINT_GUESSES,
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


# Starts 916, 331 and 24 of UAVEndpoint-v0's reset(seed=2024) (--check-planar 1000), (state, target (x, z, psi_T)):
# with the guesses aimed at the target along psi_T alone, every guess of the first two converged to a longer local
# optimum (4.8x and 1.18x the closed form: the optimum enters the disc on the start's own turn, or after one turn
# and one the other way, RL), and the third's RLR path, whose switches fall inside intervals, came out 1.8e-3 long on
# 60 intervals (the refined solve brings it to 2e-4).
FORMER_FAILURES = [
    ([200.0, 0.0, -2.628046, 25575.313237, 2500.0, 23067.874852], [25000.0, 25000.0, -2.001914]),
    ([200.0, 0.0, -1.019671, 27918.559251, 2500.0, 23794.825518], [25000.0, 25000.0, -1.803277]),
    ([200.0, 0.0, 1.672892, 23057.00075, 2500.0, 27088.599605], [25000.0, 25000.0, 2.362138]),
]


def _endpoint_exact(start: np.ndarray, target: np.ndarray) -> float:
    p = EndpointVectorEnv(1).params
    return float(
        endpoint_min_time(start[3], start[5], start[2], *target, p.speed, p.na_max, p.d_min, p.heading_tolerance)
    )


@pytest.mark.parametrize("start, target", FORMER_FAILURES)
def test_endpoint_starts_whose_optimum_enters_the_disc_elsewhere_find_it(start: list, target: list) -> None:
    s, t = np.array(start), np.array(target)
    solution = solve_reference(ClimbProblem.of_params(EndpointVectorEnv(1).params, level=True), s, t)
    assert solution.time == pytest.approx(_endpoint_exact(s, t), rel=1e-3)
    assert solution.tried == ENDPOINT_GUESSES and solution.controls.shape == (180, 2)


@pytest.mark.parametrize("height", [0.0, 300.0, -300.0])
def test_in_3d_the_entry_guesses_find_the_level_optimum_made_up_to_the_height(height: float) -> None:
    """The first former failure in 3-D, the target at the start's altitude or 300 m off it: flying the level optimum
    (length L) at a constant climb takes about sqrt(L^2 + h^2) / v, which the reference must not exceed (the guesses
    aimed at the target alone gave 5.1x and 3.8x the level optimum)."""
    from ddpg_uav.envs.params import Endpoint3DParams

    p = Endpoint3DParams()
    s, t = np.array(FORMER_FAILURES[0][0]), np.array(FORMER_FAILURES[0][1])
    exact = _endpoint_exact(s, t)
    target = np.array([t[0], s[4] + height, t[1], t[2]])
    solution = solve_reference(ClimbProblem.of_params(p), s, target)
    assert solution.time <= math.hypot(exact * p.speed, height) / p.speed * (1.0 + 1e-3)
    assert "@" in solution.guess  # an entry guess's, not one aimed at the target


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
    (d_min = 0.1 m, tolerance 1e-4 rad): the success set's slack (~0.2 m) bounds the difference, from below."""
    problem = ClimbProblem(nv_max=200.0, d_min=0.1, heading_tolerance=1e-4, radius_floor=True, intervals=80)
    rng = np.random.default_rng(0)
    for _ in range(3):
        start = np.array([200.0, 0.0, rng.uniform(-3, 3), *(25e3 + rng.uniform(-4e3, 4e3, 1)), 2500.0, 25e3])
        start[4] += rng.uniform(-400, 400)
        start[5] += rng.uniform(-4e3, 4e3)
        target = np.array([25e3, 2500.0, 25e3, rng.uniform(-3, 3)])
        closed = dubins_airplane_time(problem, start, target)
        assert closed * (1.0 - 3e-4) <= solve_reference(problem, start, target).time <= closed * (1.0 + 1e-5)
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
