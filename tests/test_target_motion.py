"""The target aircraft of the moving-target tasks (ddpg_uav/sim/target_motion.py): each motion against its
textbook form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ddpg_uav.sim.target_motion import (
    EVADE,
    PSI,
    RATE,
    TURN,
    WEAVE,
    X,
    Z,
    advance_targets,
    arc_step,
    constant_rate_pose,
    evade_rates,
    weave_heading,
)


def _row(x: float, z: float, psi: float, speed: float, motion: int = 0, rate: float = 0.0) -> np.ndarray:
    row = np.zeros(10)
    row[:6] = [x, z, psi, speed, motion, rate]
    return row


def test_a_constant_rate_arc_is_the_textbook_circle() -> None:
    # dx/dt = v cos psi, dz/dt = -v sin psi, dpsi/dt = w: x = x0 + (v/w)(sin psi1 - sin psi0),
    # z = z0 + (v/w)(cos psi1 - cos psi0)
    v, w, psi0, t = 120.0, 0.07, 0.4, np.array([0.0, 3.0, 17.5, 90.0])
    x, z, psi = constant_rate_pose(10.0, -5.0, psi0, v, w, t)
    psi1 = psi0 + w * t
    np.testing.assert_allclose(x, 10.0 + v / w * (np.sin(psi1) - math.sin(psi0)), atol=1e-9)
    np.testing.assert_allclose(z, -5.0 + v / w * (np.cos(psi1) - math.cos(psi0)), atol=1e-9)
    np.testing.assert_allclose(psi, psi1)
    # rate 0: the straight line, no division by the rate
    x, z, psi = arc_step(np.array([0.0]), np.array([0.0]), np.array([0.3]), np.array([100.0]), np.array([0.0]), 2.0)
    np.testing.assert_allclose([x[0], z[0], psi[0]], [200.0 * math.cos(0.3), -200.0 * math.sin(0.3), 0.3])


def test_stepping_a_turning_target_follows_its_closed_form() -> None:
    rows = np.stack([_row(0.0, 0.0, 1.0, 100.0, TURN, -0.05), _row(5.0, 5.0, -2.0, 150.0)])
    start = rows.copy()
    for k in range(600):
        advance_targets(rows, np.full(2, k * 0.1), 0.1, np.zeros(2), np.zeros(2), 9.81, 2.0, 3000.0)
    x, z, psi = constant_rate_pose(start[:, X], start[:, Z], start[:, PSI], start[:, 3], start[:, RATE], 60.0)
    np.testing.assert_allclose(rows[:, X], x, atol=1e-6)
    np.testing.assert_allclose(rows[:, Z], z, atol=1e-6)
    np.testing.assert_allclose(rows[:, PSI], psi, atol=1e-12)


def test_the_weave_heading_is_exact_at_every_decision() -> None:
    row = _row(0.0, 0.0, 0.0, 100.0, WEAVE)
    row[6:10] = [0.3, 2.0 * math.pi / 40.0, 0.7, 0.5]  # amplitude, omega, phase, mean heading
    rows = row[None, :].copy()
    rows[0, PSI] = weave_heading(rows, 0.0)[0]
    for k in range(250):
        advance_targets(rows, np.array([k * 0.1]), 0.1, np.zeros(1), np.zeros(1), 9.81, 2.0, 3000.0)
        assert rows[0, PSI] == pytest.approx(0.5 + 0.3 * math.sin(2.0 * math.pi / 40.0 * (k + 1) * 0.1 + 0.7))


def test_the_evader_turns_away_from_our_side_and_holds_the_turn() -> None:
    # target at the origin heading north; we are 1 km behind and 300 m to its left (west, -z)
    rows = _row(0.0, 0.0, 0.0, 100.0, EVADE)[None, :].copy()
    full = np.array([9.81 * 2.0 / 100.0])
    rate = evade_rates(rows, np.array([-1000.0]), np.array([-300.0]), full, 3000.0)
    assert rate[0] == pytest.approx(-full[0])  # we are on its left: it breaks right (psi decreases)
    assert evade_rates(rows, np.array([-1000.0]), np.array([300.0]), full, 3000.0)[0] == pytest.approx(full[0])
    assert evade_rates(rows, np.array([1000.0]), np.array([-300.0]), full, 3000.0)[0] == 0.0  # ahead of it
    assert evade_rates(rows, np.array([-4000.0]), np.array([-300.0]), full, 3000.0)[0] == 0.0  # too far
    rows[0, RATE] = -full[0]  # a turn begun keeps its direction, even with us now on its right
    assert evade_rates(rows, np.array([-1000.0]), np.array([300.0]), full, 3000.0)[0] == pytest.approx(-full[0])
