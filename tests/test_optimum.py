"""Tests of ddpg_uav.reference.optimum: closed-form cases and a brute-force search over bang-bang/straight sequences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ddpg_uav.reference.optimum import (
    attitude_min_time,
    endpoint_min_time,
    max_turn_rate,
    position_min_time,
    turn_radius,
)
from ddpg_uav.sim.dubins import shortest_dubins

# Realistic numbers (v = 200 m/s, Na_max = 4): R = 1019.37 m, w = 0.1962 rad/s.
SPEED, NA_MAX, G = 200.0, 4.0, 9.81
RADIUS = SPEED**2 / (G * NA_MAX)


def _target_in_body_frame(
    forward: float, left: float, heading: float = 0.3, x0: float = 120.0, z0: float = -80.0
) -> tuple[float, float]:
    """World (x, z) of a target `forward` m ahead and `left` m to the left of an aircraft at (x0, z0), heading."""
    # Heading psi (counter-clockwise from north) points along (cos psi, -sin psi) in (x, z); its left, psi + pi/2,
    # along (-sin psi, -cos psi): left of north is west (-z).
    x = x0 + forward * math.cos(heading) - left * math.sin(heading)
    z = z0 - forward * math.sin(heading) - left * math.cos(heading)
    return x, z


def _min_time(forward: float, left: float, d_min: float, heading: float = 0.3) -> float:
    tx, tz = _target_in_body_frame(forward, left, heading)
    return float(position_min_time(120.0, -80.0, heading, tx, tz, SPEED, NA_MAX, d_min, G))


def test_turn_radius_and_rate() -> None:
    assert turn_radius(SPEED, NA_MAX, G) == pytest.approx(RADIUS)
    assert max_turn_rate(SPEED, NA_MAX, G) == pytest.approx(SPEED / RADIUS)


# --- attitude (closed form) ---------------------------------------------------------------------------------------


def test_attitude_min_time_closed_form_and_wrap() -> None:
    tol = math.radians(3.0)
    rate = G * NA_MAX / SPEED
    errors = np.array(
        [0.5, -0.5, math.radians(2.0), 0.0, math.pi, -math.pi, 2 * math.pi + 0.5, -(2 * math.pi - 0.5), 3.5]
    )
    expected = (
        np.array(
            [
                0.5 - tol,
                0.5 - tol,
                0.0,
                0.0,
                math.pi - tol,
                math.pi - tol,
                0.5 - tol,
                0.5 - tol,
                (2 * math.pi - 3.5) - tol,
            ]
        )
        / rate
    )
    np.testing.assert_allclose(attitude_min_time(errors, SPEED, NA_MAX, tol, G), expected, rtol=1e-12, atol=1e-12)


def test_attitude_min_time_keeps_shape_and_rejects_bad_input() -> None:
    assert attitude_min_time(np.zeros((3, 2)), SPEED, NA_MAX, 0.05).shape == (3, 2)
    with pytest.raises(ValueError, match="tolerance"):
        attitude_min_time([0.1], SPEED, NA_MAX, -0.1)
    with pytest.raises(ValueError, match="speed"):
        attitude_min_time([0.1], 0.0, NA_MAX, 0.1)
    with pytest.raises(ValueError, match="heading_error0"):
        attitude_min_time([np.nan], SPEED, NA_MAX, 0.1)


# --- position (closed form) ---------------------------------------------------------------------------------------


def test_target_straight_ahead() -> None:
    assert _min_time(5000.0, 0.0, 500.0) == pytest.approx((5000.0 - 500.0) / SPEED, rel=1e-9)


def test_target_directly_behind() -> None:
    # Symmetric: turn either way until the tangent through the target, then straight.  From the turning circle's
    # centre (0, R) the target (-D, 0) is at rho = sqrt(D^2 + R^2); the tangent leaves after 2 pi - 2 atan(D / R) and
    # its straight part is D long.  D = 4 R keeps the circle 3.1 R from the target, so the arc never enters the disc.
    distance, d_min = 4.0 * RADIUS, 500.0
    expected = (RADIUS * (2 * math.pi - 2 * math.atan(distance / RADIUS)) + distance - d_min) / SPEED
    assert _min_time(-distance, 0.0, d_min) == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_target_on_the_turning_circle_quarter_turn(side: float) -> None:
    # One radius ahead and one radius abeam lies on the turning circle a quarter turn away: t = (pi / 2) R / v.
    assert _min_time(RADIUS, side * RADIUS, 1e-6) == pytest.approx(0.5 * math.pi * RADIUS / SPEED, rel=1e-6)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_target_abeam_on_the_turning_circle(side: float) -> None:
    # Two radii abeam is the far point of the turning circle: a half turn to the point, and with a disc the arc
    # enters it when the chord to the target is D_min, i.e. after pi - 2 asin(D_min / (2 R)).
    assert _min_time(0.0, side * 2 * RADIUS, 1e-6) == pytest.approx(math.pi * RADIUS / SPEED, rel=1e-6)
    d_min = 500.0
    expected = (math.pi - 2 * math.asin(d_min / (2 * RADIUS))) * RADIUS / SPEED
    assert _min_time(0.0, side * 2 * RADIUS, d_min) == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_target_abeam_at_one_turn_radius(side: float) -> None:
    # One radius abeam is the centre of the turning circle, unreachable by turning toward it: the optimum is CC.
    # Turn away by a, then toward: the new circle (centre (2 sin a, -1 + 2 cos a) R) passes through the target when
    # cos a = 7/8; the second arc then spans 2 pi - 2 asin(sqrt(6) / 4) (chord sqrt(3/2) R).
    expected = (math.acos(7 / 8) + 2 * math.pi - 2 * math.asin(math.sqrt(6) / 4)) * RADIUS / SPEED
    assert _min_time(0.0, side * RADIUS, 1e-3) == pytest.approx(expected, abs=1e-5)
    # ... which beats turning away and coming round the far side on a tangent (5 pi / 3 + sqrt(3)).
    assert expected < (5 * math.pi / 3 + math.sqrt(3)) * RADIUS / SPEED


def test_inside_disc_is_zero_and_shape_is_kept() -> None:
    out = position_min_time(np.zeros((2, 3)), 0.0, 0.0, 100.0, 50.0, SPEED, NA_MAX, 500.0)
    assert out.shape == (2, 3)
    np.testing.assert_array_equal(out, 0.0)


def test_invariant_under_rigid_motion_and_mirror() -> None:
    rng = np.random.default_rng(3)
    n = 64
    forward, left = rng.uniform(-6000, 6000, n), rng.uniform(-6000, 6000, n)
    base = position_min_time(0.0, 0.0, 0.0, forward, -left, SPEED, NA_MAX, 300.0)
    heading, x0, z0 = rng.uniform(-math.pi, math.pi, n), rng.uniform(-1e4, 1e4, n), rng.uniform(-1e4, 1e4, n)
    tx = x0 + forward * np.cos(heading) - left * np.sin(heading)
    tz = z0 - forward * np.sin(heading) - left * np.cos(heading)
    moved = position_min_time(x0, z0, heading, tx, tz, SPEED, NA_MAX, 300.0)
    mirrored = position_min_time(0.0, 0.0, 0.0, forward, left, SPEED, NA_MAX, 300.0)
    np.testing.assert_allclose(moved, base, rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(mirrored, base, rtol=1e-7, atol=1e-6)


def test_lower_bounded_by_straight_line_and_upper_bounded_by_turn_then_straight() -> None:
    rng = np.random.default_rng(4)
    n, d_min = 256, 500.0
    forward, left = rng.uniform(-8000, 8000, n), rng.uniform(-8000, 8000, n)
    t = position_min_time(0.0, 0.0, 0.0, forward, -left, SPEED, NA_MAX, d_min)
    distance = np.hypot(forward, left)
    assert np.all(t >= np.maximum(distance - d_min, 0.0) / SPEED - 1e-9)
    # Any start can turn a full circle at most and then fly straight across 2 R more than the distance.
    assert np.all(t <= (2 * math.pi * RADIUS + distance + 2 * RADIUS) / SPEED)


def test_position_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="d_min"):
        position_min_time(0, 0, 0, 1, 1, SPEED, NA_MAX, -1.0)
    with pytest.raises(ValueError, match="na_max"):
        position_min_time(0, 0, 0, 1, 1, SPEED, 0.0, 1.0)
    with pytest.raises(ValueError, match="target_x"):
        position_min_time(0, 0, 0, np.inf, 1, SPEED, NA_MAX, 1.0)
    with pytest.raises(ValueError, match="refine_points"):
        position_min_time(0, 0, 0, 1, 1, SPEED, NA_MAX, 1.0, refine_points=4)


# --- position (brute force) ---------------------------------------------------------------------------------------


def _brute_force_first_entry(
    forward: np.ndarray,
    left: np.ndarray,
    d: np.ndarray,
    horizon: float,
    dt: float = 0.01,
    n_first: int = 181,
    n_second: int = 9,
) -> np.ndarray:
    """Time of first entry into the disc for every "turn s for t1, turn -s for t2, then straight" sequence.

    Unit speed and unit turn radius (v = 1, w = 1).  Each start is simulated with the exact level-turn step
    (chord of length v dt sinc(dpsi / 2), direction psi + dpsi / 2), controls piecewise constant per step, and the
    disc is checked at the end of every step: each time returned is that of a feasible path, never earlier than
    its true entry.  t1 is sampled every 2 degrees of turn (the time is most sensitive to it), t2 every 45 degrees
    (it only decides when the final straight starts).  Returns (starts, candidates), inf where a candidate does
    not enter before `horizon`.
    """
    t1 = np.linspace(0.0, 2 * math.pi, n_first)
    t2 = np.linspace(0.0, 2 * math.pi, n_second)
    sign, first, second = (a.reshape(-1) for a in np.meshgrid([1.0, -1.0], t1, t2, indexing="ij"))
    shape = (forward.size, sign.size)
    pos_a, pos_b, heading = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    entry = np.full(shape, np.inf)
    ta, tb, d_sq = forward[:, None], left[:, None], (d * d)[:, None]
    turn_chord = dt * np.sinc(dt / (2 * math.pi))  # chord of one step at the full rate w = 1
    for step in range(int(math.ceil(horizon / dt))):
        t = step * dt
        rate = np.where(t < first, sign, np.where(t < first + second, -sign, 0.0))
        chord = np.where(rate == 0.0, dt, turn_chord)
        mid = heading + (0.5 * dt) * rate
        pos_a += chord * np.cos(mid)
        pos_b += chord * np.sin(mid)
        heading += dt * rate
        hit = (pos_a - ta) ** 2 + (pos_b - tb) ** 2 <= d_sq
        entry = np.where(hit & (entry == np.inf), t + dt, entry)
    return entry


def test_position_min_time_against_brute_force() -> None:
    # Grid of starts (target placement relative to the aircraft, units of R): inside and outside both turning
    # circles, ahead, abeam, behind; disc radii small and large.
    ranges = np.array([0.6, 1.0, 1.7, 3.0])
    bearings = np.radians([0.0, 40.0, 90.0, 135.0, 180.0, -25.0, -110.0])
    rr, bb = np.meshgrid(ranges, bearings, indexing="ij")
    forward = (rr * np.cos(bb)).reshape(-1)
    left = (rr * np.sin(bb)).reshape(-1)
    d = np.where(np.arange(forward.size) % 2 == 0, 0.15, 0.4)
    keep = np.hypot(forward, left) > d
    forward, left, d = forward[keep], left[keep], d[keep]
    optimum = np.array(
        [float(position_min_time(0.0, 0.0, 0.0, fa, -lb, 1.0, 1.0, dm, g=1.0)) for fa, lb, dm in zip(forward, left, d)]
    )
    entry = _brute_force_first_entry(forward, left, d, horizon=float(optimum.max()) + 0.5)
    best = entry.min(axis=1)
    # No feasible sequence beats the routine ...
    assert np.all(entry >= optimum[:, None] - 1e-9)
    # ... and the best sequence on the (coarse) grid comes close to it.
    assert np.all(np.isfinite(best))
    # (2 degree t1 grid, 0.01 s step: the gap is 0.01-0.03 in units of R / v; it shrinks to 0.005 with a
    # 0.005 s step and a 1.25 degree grid.)
    np.testing.assert_array_less(best - optimum, 0.05)


# ---- the endpoint task: a point of the D_min disc on a heading within the tolerance --------------------------

CX = CZ = 25_000.0
TOL = math.radians(10.0)


def _endpoint_starts(n: int, seed: int, near: int) -> tuple[np.ndarray, ...]:
    """n starts 2-6 km from the target, the last ``near`` of them within 800 m (inside or by the disc)."""
    rng = np.random.default_rng(seed)
    distance = np.concatenate([rng.uniform(2_000.0, 6_000.0, n - near), rng.uniform(0.0, 800.0, near)])
    bearing, heading, target_heading = (rng.uniform(-math.pi, math.pi, n) for _ in range(3))
    return CX + distance * np.cos(bearing), CZ + distance * np.sin(bearing), heading, target_heading


def _brute_entry_search(sx: float, sz: float, heading: float, target_heading: float, fine: bool) -> float:
    """Shortest Dubins time to the best pose of a grid over the disc and the heading window: fine, 31 radii x 720
    bearings x 41 headings (915,000 entry poses); else 21 x 360 x 21."""
    rings, bearings, headings = (31, 720, 41) if fine else (21, 360, 21)
    radius_frac = np.sqrt(np.linspace(0.0, 1.0, rings))  # equal-area rings
    fr, fb, fh = (
        g.ravel()
        for g in np.meshgrid(
            radius_frac,
            np.linspace(0, 2 * math.pi, bearings, endpoint=False),
            np.linspace(-1, 1, headings),
            indexing="ij",
        )
    )
    poses = np.stack([CX + 500.0 * fr * np.cos(fb), CZ + 500.0 * fr * np.sin(fb), target_heading + TOL * fh], 1)
    return float(shortest_dubins(np.array([sx, sz, heading]), poses, RADIUS).length.min()) / SPEED


def test_optimal_times_against_a_brute_force_search_over_entry_poses() -> None:
    """4 far starts on the fine grid, 6 near ones on the coarse grid: ours is never above the brute-force grid
    (by more than 1e-5 of it), and for the far starts within 0.05% (the fine grid's own resolution). Near the disc
    the grid misses the one-arc entries that ours takes exactly, so there ours may be below it."""
    sx, sz, heading, target_heading = _endpoint_starts(10, 1, near=6)
    ours = endpoint_min_time(sx, sz, heading, CX, CZ, target_heading, SPEED, NA_MAX, 500.0, TOL, G)
    brute = np.array(
        [_brute_entry_search(*args, fine=k < 4) for k, args in enumerate(zip(sx, sz, heading, target_heading))]
    )
    off = np.abs(np.mod(heading - target_heading + math.pi, 2 * math.pi) - math.pi)
    brute[(np.hypot(sx - CX, sz - CZ) <= 500.0) & (off <= TOL)] = 0.0
    assert (ours <= brute * (1 + 1e-5) + 1e-9).all(), np.max(ours - brute)
    assert np.max(np.abs(ours[:4] - brute[:4]) / brute[:4]) < 5e-4
    assert (ours[4:] < brute[4:] - 0.01).any()  # a near start whose best entry is one arc, off the grid


def test_optimal_times_closed_forms_and_bounds() -> None:
    # on the target heading, straight at the disc 3 km away: 2.5 km of straight flight
    ahead = endpoint_min_time(CX - 3_000.0, CZ, 0.0, CX, CZ, 0.0, SPEED, NA_MAX, 500.0, TOL, G)
    assert float(ahead) == pytest.approx(2_500.0 / SPEED, abs=1e-9)
    # at the centre, 30 deg off the target heading: a pure 20 deg arc (it stays inside the 500 m disc)
    turn = endpoint_min_time(CX, CZ, 0.0, CX, CZ, math.radians(30.0), SPEED, NA_MAX, 500.0, TOL, G)
    assert float(turn) == pytest.approx(math.radians(20.0) / max_turn_rate(SPEED, NA_MAX, G), rel=1e-3)
    # already done
    assert float(endpoint_min_time(CX + 100.0, CZ, 0.05, CX, CZ, 0.0, SPEED, NA_MAX, 500.0, TOL, G)) == 0.0
    # never faster than the heading-free position optimum, nor than the heading change alone
    sx, sz, heading, target_heading = _endpoint_starts(300, 2, near=30)
    ours = endpoint_min_time(sx, sz, heading, CX, CZ, target_heading, SPEED, NA_MAX, 500.0, TOL, G)
    assert (ours >= position_min_time(sx, sz, heading, CX, CZ, SPEED, NA_MAX, 500.0, G) - 1e-9).all()
    assert (ours >= attitude_min_time(target_heading - heading, SPEED, NA_MAX, TOL, G) - 1e-9).all()
    with pytest.raises(ValueError, match="tolerance must be a finite number >= 0"):
        endpoint_min_time(0.0, 0.0, 0.0, CX, CZ, 0.0, SPEED, NA_MAX, 500.0, -1.0, G)


def test_endpoint_start_statistics_are_of_the_envs_own_starts(capsys: pytest.CaptureFixture[str]) -> None:
    from ddpg_uav.cli.optimal_times import main
    from ddpg_uav.envs import EndpointVectorEnv
    from ddpg_uav.reference.optimum import endpoint_start_statistics

    stats = endpoint_start_statistics(60, 4, chunk=30, progress=False)
    times = []
    for first in (0, 30):
        env = EndpointVectorEnv(30)
        _, info = env.reset(seed=4 + first)
        s, t, p = info["state"], info["target"], env.params
        args = (p.speed, p.na_max, p.d_min, p.heading_tolerance, p.g)
        times.append(endpoint_min_time(s[:, 3], s[:, 5], s[:, 2], t[:, 0], t[:, 1], t[:, 2], *args))
    assert stats["max_s"] == float(np.concatenate(times).max()) and stats["time_limit_s"] == 80.0
    assert main(["--starts", "20"]) == 0 and '"max_over_limit"' in capsys.readouterr().out


def test_a_start_already_on_heading_is_offered_its_short_arcs() -> None:
    """200 m short of the target, 510 m to its side, on the target heading: the straight ahead misses the ring
    by 10 m, a left arc of under 10 deg (inside the window) enters it. Arcs from a heading already in the window
    start at 0, not after a full circle."""
    from ddpg_uav.reference.optimum import _single_segment_lengths

    start = [CX - 200.0, CZ + 510.0, 0.0]
    length, pose = _single_segment_lengths(np.array([start]), np.array([[CX, CZ, 0.0]]), 500.0, TOL, RADIUS)
    assert 0.5 * TOL * RADIUS < length[0] <= TOL * RADIUS  # under 178 m of arc
    assert math.hypot(pose[0, 0] - CX, pose[0, 1] - CZ) <= 500.0 and abs(pose[0, 2]) <= TOL
    best = endpoint_min_time(*start, CX, CZ, 0.0, SPEED, NA_MAX, 500.0, TOL, G)
    assert float(best) <= length[0] / SPEED + 1e-9
