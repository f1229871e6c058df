"""Eq. (3)-(5): the point-mass model, its RK4 integration and the action mapping (ddpg_uav/sim/dynamics.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ddpg_uav.sim.dynamics import (
    G,
    control_terms,
    controls_from_action,
    derivatives,
    rk4_inplace,
    rk4_level_inplace,
    rk4_step,
    rk4_workspace,
)

V = 200.0


def _level_state(psi: float = 0.0) -> np.ndarray:
    return np.array([[V, 0.0, psi, 0.0, 2500.0, 0.0]])


def _fly(state: np.ndarray, control: np.ndarray, dt: float, seconds: float, substeps: int = 1) -> np.ndarray:
    for _ in range(round(seconds / dt)):
        state = rk4_step(state, control, dt, substeps)
    return state


def _circle(t: float, na: float) -> tuple[float, float]:
    """Exact (x, z) of a level turn at overload na from (0, 0) heading north: radius v^2/(g|na|)."""
    omega = -G * na / V  # dpsi/dt; na > 0 turns right
    return (V / omega) * math.sin(omega * t), (V / omega) * (math.cos(omega * t) - 1.0)


def test_derivatives_match_eq3_by_hand() -> None:
    v, th, ps = 180.0, 0.1, 0.3
    nx, ny, gc = 0.2, 1.5, 0.4
    out = derivatives([[v, th, ps, 1.0, 2.0, 3.0]], [[nx, ny, gc]])
    expected = [
        (nx - math.sin(th)) * G,
        (ny * math.cos(gc) - math.cos(th)) * G / v,
        -ny * G * math.sin(gc) / (v * math.cos(th)),
        v * math.cos(th) * math.cos(ps),
        v * math.sin(th),
        -v * math.cos(th) * math.sin(ps),
    ]
    assert out.shape == (1, 6)
    np.testing.assert_allclose(out[0], expected, rtol=1e-14, atol=1e-14)


def test_derivatives_are_vectorised_row_by_row() -> None:
    rng = np.random.default_rng(0)
    states = np.column_stack([rng.uniform(100, 300, 5), rng.uniform(-1, 1, (5, 2)), rng.uniform(0, 1e4, (5, 3))])
    controls = np.column_stack([rng.uniform(-1, 1, 5), rng.uniform(0, 4, 5), rng.uniform(-1, 1, 5)])
    batch = derivatives(states, controls)
    for i in range(5):
        np.testing.assert_array_equal(batch[i], derivatives(states[i : i + 1], controls[i : i + 1])[0])


def test_bad_shapes_and_arguments_raise() -> None:
    with pytest.raises(ValueError, match="state must have shape"):
        derivatives(np.zeros(6), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="control must have shape"):
        rk4_step(np.zeros((2, 6)), np.zeros((2, 2)), 0.1)
    with pytest.raises(ValueError, match="same N"):
        rk4_step(np.ones((2, 6)), np.zeros((3, 3)), 0.1)
    with pytest.raises(ValueError, match="dt must be"):
        rk4_step(_level_state(), np.zeros((1, 3)), 0.0)
    with pytest.raises(ValueError, match="substeps must be"):
        rk4_step(_level_state(), np.zeros((1, 3)), 0.1, substeps=0)
    with pytest.raises(ValueError, match="mode must be"):
        controls_from_action(np.zeros(2), mode="banked")
    with pytest.raises(ValueError, match="na must have shape"):
        controls_from_action(np.zeros((2, 1)))


def test_rk4_step_leaves_its_input_alone() -> None:
    state = _level_state()
    before = state.copy()
    rk4_step(state, controls_from_action(np.array([2.0])), 0.1)
    np.testing.assert_array_equal(state, before)


def test_rk4_is_fourth_order_on_the_level_turn_circle() -> None:
    na = 4.0
    control = controls_from_action(np.array([na]))
    errors = []
    for dt in (0.4, 0.2, 0.1):
        end = _fly(_level_state(), control, dt, 20.0)
        x, z = _circle(20.0, na)
        errors.append(math.hypot(end[0, 3] - x, end[0, 5] - z))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(14.0 < r < 18.0 for r in ratios), (errors, ratios)


def test_substeps_are_equal_sub_steps() -> None:
    control = controls_from_action(np.array([-2.5]))
    once = rk4_step(_level_state(0.7), control, 0.1, substeps=2)
    twice = rk4_step(rk4_step(_level_state(0.7), control, 0.05), control, 0.05)
    np.testing.assert_allclose(once, twice, rtol=1e-14, atol=1e-9)


@pytest.mark.parametrize("na", [3.0, -3.0, 0.5])
def test_coordinated_turn_is_a_level_circle_of_radius_v2_over_g_na(na: float) -> None:
    control = controls_from_action(np.array([na]))
    radius = V**2 / (G * abs(na))
    centre_z = math.copysign(radius, na)  # right turn (na > 0) from north: centre to the east (+z)
    state = _level_state()
    for _ in range(300):
        state = rk4_step(state, control, 0.1)
        assert math.hypot(state[0, 3], state[0, 5] - centre_z) == pytest.approx(radius, abs=1e-6)
    assert abs(state[0, 1]) < 1e-12  # theta: rounding of N_y cos(atan N_a) = 1 only
    assert state[0, 0] == pytest.approx(V, abs=1e-9)
    assert state[0, 4] == pytest.approx(2500.0, abs=1e-9)


def test_positive_na_is_a_right_turn() -> None:
    state = rk4_step(_level_state(), controls_from_action(np.array([2.0])), 0.1)
    assert state[0, 2] < 0.0  # psi_c decreases
    assert state[0, 5] > 0.0  # from a north heading it drifts east: a right turn seen from above


def test_paper_mapping_cannot_turn_it_only_pitches() -> None:
    # eq. (5) as printed: gamma_c in {0, pi}, so dpsi_c/dt = 0 for every N_a (PAPER-NOTES item 1)
    na = np.array([-4.0, -1.0, 0.0, 1.0, 3.0])
    control = controls_from_action(na, mode="paper")
    np.testing.assert_array_equal(control[:, 1], np.abs(na))
    np.testing.assert_array_equal(control[:, 2], np.where(na >= 0, 0.0, np.pi))
    rates = derivatives(np.tile(_level_state(), (5, 1)), control)
    assert np.all(np.abs(rates[:, 2]) < 1e-15)  # sin(pi) = 1.2e-16, not exactly 0
    up = _fly(_level_state(), controls_from_action(np.array([3.0]), "paper"), 0.1, 5.0)
    down = _fly(_level_state(), controls_from_action(np.array([-3.0]), "paper"), 0.1, 5.0)
    assert abs(up[0, 2]) < 1e-12 and abs(down[0, 2]) < 1e-12
    assert up[0, 1] == pytest.approx(0.511, abs=1e-3) and up[0, 4] - 2500.0 == pytest.approx(238.0, abs=1.0)
    assert down[0, 1] == pytest.approx(-0.914, abs=1e-3)


def test_control_terms_equal_the_mapping_but_exact() -> None:
    na = np.linspace(-4.0, 4.0, 17)
    for mode in ("coordinated", "paper"):
        c = controls_from_action(na, mode)
        g_nx, g_ny_cos, neg_g_ny_sin = control_terms(na, mode)
        assert g_nx is None and np.all(c[:, 0] == 0.0)
        np.testing.assert_allclose(np.broadcast_to(g_ny_cos, na.shape), G * c[:, 1] * np.cos(c[:, 2]), atol=1e-13)
        np.testing.assert_allclose(np.broadcast_to(neg_g_ny_sin, na.shape), -G * c[:, 1] * np.sin(c[:, 2]), atol=1e-13)
    # coordinated level flight keeps theta exactly 0 with the exact terms
    state = np.ascontiguousarray(np.tile(_level_state(), (17, 1)).T)
    _, g_ny_cos, neg_g_ny_sin = control_terms(na, "coordinated")
    for _ in range(100):
        rk4_inplace(state, None, g_ny_cos, neg_g_ny_sin, 0.1, 1, G, rk4_workspace(17))
    assert not state[1].any() and np.all(state[0] == V)


@pytest.mark.parametrize("substeps", [1, 3])
def test_level_kernel_is_bit_identical_to_the_general_rk4(substeps: int) -> None:
    rng = np.random.default_rng(7)
    n = 33
    general = np.zeros((6, n))
    general[0] = rng.uniform(150.0, 250.0, n)
    general[2] = rng.uniform(-math.pi, math.pi, n)
    general[3:6] = rng.uniform(0.0, 1e4, (3, n))
    level = general.copy()
    work_a, work_b = rk4_workspace(n), rk4_workspace(n)
    for _ in range(200):
        na = rng.uniform(-4.0, 4.0, n)
        _, g_ny_cos, neg_g_ny_sin = control_terms(na, "coordinated")
        rk4_inplace(general, None, g_ny_cos, neg_g_ny_sin, 0.1, substeps, G, work_a)
        rk4_level_inplace(level, neg_g_ny_sin, 0.1, substeps, work_b)
    np.testing.assert_array_equal(level, general)


@pytest.mark.parametrize(
    ("start", "control"),
    [
        ([200.0, 0.0, 0.3, 0.0, 2500.0, 0.0], "coordinated"),
        ([200.0, 0.0, 0.0, 0.0, 2500.0, 0.0], "paper"),
        ([170.0, 0.15, -1.0, 100.0, 2000.0, -50.0], [0.3, 1.8, 0.6]),  # climbing, accelerating, banked
    ],
)
def test_rk4_agrees_with_solve_ivp_to_well_under_a_metre_after_5_s(start: list[float], control: object) -> None:
    if isinstance(control, str):
        c = controls_from_action(np.array([3.0]), control)
    else:
        c = np.array([control])
    end = _fly(np.array([start]), c, 0.1, 5.0)
    reference = solve_ivp(
        lambda _t, y: derivatives(y[None, :], c)[0],
        (0.0, 5.0),
        np.array(start),
        method="DOP853",
        rtol=1e-10,
        atol=1e-10,
    )
    assert reference.success
    gap = np.abs(end[0] - reference.y[:, -1])
    assert np.linalg.norm(gap[3:6]) < 1e-3  # metres; "well under a metre"
    assert np.all(gap[:3] < 1e-6)
