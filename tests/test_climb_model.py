"""The climb model of the 3-D tasks (ddpg_uav/sim/climb_model.py): eq. (3) with theta free at constant speed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ddpg_uav.sim.climb_model import (
    climb_controls,
    climb_derivatives,
    climb_rk4_inplace,
    climb_rk4_step,
    climb_workspace,
    pitch_command_bounds,
)
from ddpg_uav.sim.dynamics import G, control_terms, derivatives, rk4_inplace, rk4_level_inplace, rk4_workspace

V, NA, NV = 200.0, 4.0, 2.0


def test_climb_controls_put_into_eq3_hold_the_speed_and_give_the_commanded_rates() -> None:
    rng = np.random.default_rng(0)
    n = 64
    theta = rng.uniform(-0.5, 0.5, n)
    a_h, a_v = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    state = np.column_stack([np.full(n, V), theta, rng.uniform(-3, 3, n), rng.uniform(0, 1e4, (n, 3))])
    controls = climb_controls(a_h, a_v, theta, NA, NV)
    rates = derivatives(state, controls)
    np.testing.assert_allclose(rates[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(rates[:, 1], G * NV * a_v / V, rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(rates[:, 2], -G * NA * a_h / (V * np.cos(theta)), rtol=1e-9, atol=1e-13)
    # level flight, a_v = 0: the planar coordinated turn N_y = sqrt(1 + N_a^2), gamma_c = atan(N_a)
    level = climb_controls(a_h, np.zeros(n), np.zeros(n), NA, NV)
    np.testing.assert_allclose(level[:, 1], np.sqrt(1 + (NA * a_h) ** 2), rtol=1e-15)
    np.testing.assert_allclose(level[:, 2], np.arctan(NA * a_h), rtol=1e-15, atol=1e-16)


def test_climb_derivatives_are_eq3_under_the_climb_controls() -> None:
    rng = np.random.default_rng(1)
    n = 32
    theta = rng.uniform(-0.5, 0.5, n)
    state = np.column_stack([rng.uniform(150, 250, n), theta, rng.uniform(-3, 3, n), rng.uniform(0, 1e4, (n, 3))])
    a_h, a_v = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    expected = derivatives(state, climb_controls(a_h, a_v, theta, NA, NV))
    expected[:, 0] = 0.0  # N_x = sin(theta): the two terms cancel exactly in the climb model
    np.testing.assert_allclose(climb_derivatives(state, a_h, a_v, NA, NV), expected, rtol=1e-9, atol=1e-10)
    with pytest.raises(ValueError, match="state must have shape"):
        climb_derivatives(np.zeros(6), a_h[:1], a_v[:1], NA, NV)


def test_pitch_command_bounds_keep_theta_inside_its_limit() -> None:
    theta_max, dt = math.radians(30), 0.1
    theta = np.array([-theta_max, -0.5, 0.0, 0.5, theta_max - 1e-4, theta_max])
    low, high = pitch_command_bounds(theta, V, NV, theta_max, dt)
    assert (low >= -1).all() and (high <= 1).all() and (low <= 0).all() and (high >= 0).all()
    assert high[-1] == 0.0 and low[0] == 0.0 and low[2] == -1.0 and high[2] == 1.0
    for a_v in (low, high):
        after = theta + G * NV * a_v * dt / V
        assert (np.abs(after) <= theta_max + 1e-12).all()


def test_from_level_flight_with_a_v_0_the_climb_integrator_is_the_planar_turn_bit_for_bit() -> None:
    """Both of the planar envs' kernels (the general RK4 and the level-flight one) against the climb RK4, 2000
    decisions of a random lateral command: numpy exact equality on every state."""
    rng = np.random.default_rng(2)
    n = 16
    start = np.zeros((6, n))
    start[0], start[2], start[3], start[4], start[5] = V, rng.uniform(-3, 3, n), 25e3, 2500.0, 25e3
    planar, level, climb = start.copy(), start.copy(), start.copy()
    work_p, work_l, work_c = rk4_workspace(n), rk4_workspace(n), climb_workspace(n)
    zeros = np.zeros(n)
    for _ in range(2000):
        na = np.clip(rng.uniform(-1.2, 1.2, n), -1, 1) * NA
        g_nx, g_ny_cos, neg_g_ny_sin = control_terms(na, "coordinated", G)
        rk4_inplace(planar, g_nx, g_ny_cos, neg_g_ny_sin, 0.1, 1, G, work_p)
        rk4_level_inplace(level, neg_g_ny_sin, 0.1, 1, work_l)
        climb_rk4_inplace(climb, -G * na, G * (zeros * NV), 0.1, 1, work_c)
    assert np.array_equal(climb, planar) and np.array_equal(climb, level)
    assert not climb[1].any() and np.array_equal(climb[4], start[4])


def test_climb_rk4_step_matches_an_ode_solver_in_a_climbing_turn() -> None:
    state = np.array([[V, 0.1, 0.3, 1000.0, 2500.0, -500.0]])
    a_h, a_v = np.array([0.7]), np.array([0.3])

    def rhs(_: float, y: np.ndarray) -> np.ndarray:
        return climb_derivatives(y[None], a_h, a_v, NA, NV)[0]

    exact = solve_ivp(rhs, (0.0, 2.0), state[0], rtol=1e-11, atol=1e-9).y[:, -1]
    out = state
    for _ in range(20):
        out = climb_rk4_step(out, a_h, a_v, 0.1, NA, NV)
    np.testing.assert_allclose(out[0], exact, rtol=1e-9, atol=1e-6)
    assert out[0, 0] == V  # the speed is held exactly
    with pytest.raises(ValueError, match="dt must be"):
        climb_rk4_step(state, a_h, a_v, 0.0, NA, NV)
