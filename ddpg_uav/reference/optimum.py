"""Minimum-time references for both tasks (PAPER-NOTES item 6): the physical limit a policy is measured against.

Both routines assume the coordinated level turn of PAPER-NOTES item 2 (eq. 3 with theta = 0): constant speed v,
heading psi_c (counter-clockwise, x north, z east), dx/dt = v cos psi_c, dz/dt = -v sin psi_c and
d psi_c/dt = -g Na / v with abs(Na) <= Na_max.  The turn rate is therefore bounded by w = g Na_max / v and the
turn radius by R = v^2 / (g Na_max).

Geometry of `position_min_time` (the paragraph the README quotes)
------------------------------------------------------------------
Work in the aircraft's frame, lengths in units of R: the aircraft sits at the origin heading along +a, +b is its
left, the target centre is C = (a_T, b_T) and the goal is the closed disc of radius d = D_min / R around C (eq. 10).
The time to first enter the disc is the minimum, over paths of bounded curvature, of their length to the disc
boundary.  Pontryagin's principle for this problem (free final heading, target set a disc) says an optimal path is
made of minimum-radius arcs (C) and straight segments (S), that every switch happens on the line through the entry
point parallel to the terminal costate, which transversality makes the disc's normal there, and hence that a
final straight segment points at C; the known point-target result (Bui, Souères, Boissonnat and Laumond) leaves
C, CS and CC.  The routine therefore takes the minimum over, for both first-turn directions:
(i) C: the first angle at which the minimum-radius circle enters the disc (circle-circle intersection, exact);
(ii) CS: the arc that leaves the circle on the tangent through C, of length phi_t + sqrt(rho^2 - 1) - d, rho the
distance from the circle centre to C (exact);
(iii) "turn a, then go straight or turn the other way until first contact": for every first-arc angle a the
straight continuation (ray-disc intersection) and the opposite-turn circle (circle-circle intersection) are exact,
and a is searched on a grid of `grid_size` points over [0, 2 pi], seeded with the two exact angles at which the
opposite circle passes through C (the point-target CC solutions, so that small discs are not missed) and refined
by repeated local zooms around the best value.  Every candidate is a feasible path, so the result never
undershoots the true optimum by more than rounding; the grid only decides how closely it approaches it.
A start already inside the disc gives 0.  Time = length * R / v.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpg_uav.sim.dubins import shortest_dubins

if TYPE_CHECKING:
    from ddpg_uav.envs.params import EndpointParams

__all__ = [
    "G",
    "DubinsFollower",
    "attitude_min_time",
    "endpoint_entry",
    "endpoint_min_time",
    "endpoint_start_statistics",
    "dubins_follower",
    "potential_correlations",
    "max_turn_rate",
    "position_min_time",
    "turn_radius",
]

G: float = 9.81
"""Standard gravity [m/s^2], the default of every routine here (the env's g must match)."""

_TWO_PI = 2.0 * math.pi
# A turn this close to a full circle is the same path as no turn: snapping it to 0 stops rounding in mod 2 pi
# from turning "straight ahead" into "one full circle, then straight ahead".
_FULL_TURN_SNAP = 1e-9
# Elements per chunk of the (starts x grid) search, so memory stays bounded for any number of starts.
_CHUNK_ELEMENTS = 1 << 21


def _positive_scalar(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value}")
    return value


def _nonnegative_scalar(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value < 0.0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value}")
    return value


def _finite_array(name: str, value: ArrayLike) -> NDArray[np.float64]:
    array = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got non-finite entries")
    return array


def turn_radius(speed: float, na_max: float, g: float = G) -> float:
    """Minimum turn radius of the coordinated level turn, R = v^2 / (g Na_max) [m] (PAPER-NOTES item 2)."""
    speed = _positive_scalar("speed", speed)
    return speed * speed / (_positive_scalar("g", g) * _positive_scalar("na_max", na_max))


def max_turn_rate(speed: float, na_max: float, g: float = G) -> float:
    """Maximum turn rate of the coordinated level turn, w = g Na_max / v [rad/s] (eq. 3 with theta = 0)."""
    return _positive_scalar("g", g) * _positive_scalar("na_max", na_max) / _positive_scalar("speed", speed)


def attitude_min_time(
    heading_error0: ArrayLike,
    speed: float,
    na_max: float,
    tolerance: float,
    g: float = G,
) -> NDArray[np.float64]:
    """Minimum time to bring the heading error within `tolerance` (attitude task, eqs. 9 and 12).

    With the turn rate bounded by w = g Na_max / v the fastest manoeuvre is bang-bang the shortest way round:
    T* = max(abs(wrap(delta_psi_c0)) - tolerance, 0) * v / (g Na_max), with abs(wrap(.)) in [0, pi].

    Args:
        heading_error0: initial heading errors delta_psi_c0 = psi_T - psi_c0 [rad], any shape, any winding.
        speed: v [m/s].
        na_max: bound on the lateral overload abs(Na).
        tolerance: end condition delta_psi_min of eq. (12) [rad].
        g: gravity [m/s^2].

    Returns:
        float64 array of the shape of `heading_error0`, seconds.
    """
    error = _finite_array("heading_error0", heading_error0)
    tolerance = _nonnegative_scalar("tolerance", tolerance)
    rate = max_turn_rate(speed, na_max, g)
    # Shortest way round: the magnitude of the error wrapped to [-pi, pi) lies in [0, pi].
    magnitude = np.abs(np.mod(error + math.pi, _TWO_PI) - math.pi)
    return np.maximum(magnitude - tolerance, 0.0) / rate


def _circle_first_entry(
    rel_a: NDArray[np.float64],
    rel_b: NDArray[np.float64],
    d: NDArray[np.float64],
    theta0: NDArray[np.float64],
    counter_clockwise: bool,
) -> NDArray[np.float64]:
    """Angle travelled on a unit circle from polar angle theta0 until first inside the disc (centre rel, radius d).

    rel is the disc centre relative to the circle's centre.  Points of the circle at polar angle theta are inside
    when 1 + rho^2 - 2 rho cos(theta - beta) <= d^2, i.e. cos(theta - beta) >= k = (1 + rho^2 - d^2) / (2 rho);
    moving counter-clockwise the first such angle is beta - acos(k), clockwise beta + acos(k).  inf where the
    circle misses the disc.  Callers handle starts already inside the disc.
    """
    rho = np.hypot(rel_a, rel_b)
    beta = np.arctan2(rel_b, rel_a)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = (1.0 + rho * rho - d * d) / (2.0 * rho)
    hits = (
        k <= 1.0
    )  # NaN (rho = 0, circle concentric with the disc) compares False: handled by the caller's inside test
    half_width = np.arccos(np.clip(np.where(hits, k, 1.0), -1.0, 1.0))
    if counter_clockwise:
        angle = np.mod(beta - half_width - theta0, _TWO_PI)
    else:
        angle = np.mod(theta0 - beta - half_width, _TWO_PI)
    angle = np.where(angle > _TWO_PI - _FULL_TURN_SNAP, 0.0, angle)
    return np.where(hits, angle, np.inf)


def _left_circle_entry(ca: NDArray[np.float64], cb: NDArray[np.float64], d: NDArray[np.float64]) -> NDArray[np.float64]:
    """Length of the pure left arc until it first enters the disc (family C; the left circle is centred at (0, 1))."""
    return _circle_first_entry(ca, cb - 1.0, d, np.full_like(ca, -0.5 * math.pi), counter_clockwise=True)


def _left_tangent(ca: NDArray[np.float64], cb: NDArray[np.float64], d: NDArray[np.float64]) -> NDArray[np.float64]:
    """Length of the left arc + straight path that ends aimed at C, stopped at the disc (family CS, exact).

    The tangent from the unit circle centred at O = (0, 1) (travelled counter-clockwise from polar angle -pi/2)
    to C leaves at polar angle beta - acos(1 / rho); the arc is phi_t = mod(beta - acos(1/rho) + pi/2, 2 pi) and
    the straight part sqrt(rho^2 - 1).  Valid where C is outside the circle and the straight part reaches the disc
    (otherwise the arc itself entered it first, which `_left_circle_entry` covers).
    """
    rel_b = cb - 1.0
    rho = np.hypot(ca, rel_b)
    outside = rho >= 1.0
    safe_rho = np.where(outside, rho, 1.0)
    phi = np.mod(np.arctan2(rel_b, ca) - np.arccos(1.0 / safe_rho) + 0.5 * math.pi, _TWO_PI)
    phi = np.where(phi > _TWO_PI - _FULL_TURN_SNAP, 0.0, phi)
    straight = np.sqrt(np.maximum(safe_rho * safe_rho - 1.0, 0.0))
    return np.where(outside & (straight >= d), phi + straight - d, np.inf)


def _after_left_arc(
    a: NDArray[np.float64], ca: NDArray[np.float64], cb: NDArray[np.float64], d: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Length of "left arc of angle a, then straight or a right arc, until first inside the disc" (families CS, CC).

    After the arc the pose is P = (sin a, 1 - cos a), heading a.  Straight on: ray-disc intersection at
    s = along - sqrt(d^2 - perp^2).  Turning right: the circle centred at P + (sin a, -cos a), travelled clockwise
    from polar angle a + pi/2.  Where P is already inside the disc the value is a, never below the exact C entry.
    """
    sin_a, cos_a = np.sin(a), np.cos(a)
    pa, pb = sin_a, 1.0 - cos_a
    wa, wb = ca - pa, cb - pb
    inside = wa * wa + wb * wb <= d * d
    along = wa * cos_a + wb * sin_a
    perp_sq = np.maximum(wa * wa + wb * wb - along * along, 0.0)
    chord_sq = d * d - perp_sq
    ray = along - np.sqrt(np.maximum(chord_sq, 0.0))
    ray = np.where((chord_sq >= 0.0) & (ray >= 0.0), ray, np.inf)
    right = _circle_first_entry(
        ca - 2.0 * sin_a, cb - (1.0 - 2.0 * cos_a), d, a + 0.5 * math.pi, counter_clockwise=False
    )
    return np.where(inside, a, a + np.minimum(ray, right))


def _left_then_right_through_centre(ca: NDArray[np.float64], cb: NDArray[np.float64]) -> NDArray[np.float64]:
    """The (up to two) first-arc angles a at which the right circle after a left arc passes through C, shape (N, 2).

    That circle is centred at (2 sin a, 1 - 2 cos a); unit distance to C gives
    4 a_T sin a + 4 (1 - b_T) cos a = 3 + a_T^2 + (1 - b_T)^2, i.e. M cos(a - phi) = rhs.  These are the
    point-target CC solutions; they seed the search so that a small disc inside the turning circle is not missed.
    Missing solutions are returned as 0 (a harmless extra sample).
    """
    coef_sin, coef_cos = 4.0 * ca, 4.0 * (1.0 - cb)
    rhs = 3.0 + ca * ca + (1.0 - cb) ** 2
    magnitude = np.hypot(coef_sin, coef_cos)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = rhs / magnitude
    solvable = np.abs(ratio) <= 1.0
    offset = np.arccos(np.clip(np.where(solvable, ratio, 1.0), -1.0, 1.0))
    phase = np.arctan2(coef_sin, coef_cos)
    seeds = np.mod(np.stack([phase + offset, phase - offset], axis=-1), _TWO_PI)
    return np.where(solvable[..., None], seeds, 0.0)


def _left_first_length(
    ca: NDArray[np.float64],
    cb: NDArray[np.float64],
    d: NDArray[np.float64],
    grid_size: int,
    refine_steps: int,
    refine_points: int,
) -> NDArray[np.float64]:
    """Shortest length (units of R) to the disc over paths whose first turn, if any, is to the left."""
    exact = np.minimum(_left_circle_entry(ca, cb, d), _left_tangent(ca, cb, d))
    col_a, col_b, col_d = ca[:, None], cb[:, None], d[:, None]
    grid = np.linspace(0.0, _TWO_PI, grid_size)
    angles = np.concatenate(
        [np.broadcast_to(grid, (ca.size, grid_size)), _left_then_right_through_centre(ca, cb)], axis=1
    )
    values = _after_left_arc(angles, col_a, col_b, col_d)
    best = np.argmin(values, axis=1)
    rows = np.arange(ca.size)
    centre, length = angles[rows, best], values[rows, best]
    half_width = _TWO_PI / (grid_size - 1)
    offsets = np.linspace(-1.0, 1.0, refine_points)
    for _ in range(refine_steps):
        # Zoom: the previous best is one of the samples (offset 0), so the value never gets worse.
        local = np.clip(centre[:, None] + half_width * offsets, 0.0, _TWO_PI)
        local_values = _after_left_arc(local, col_a, col_b, col_d)
        best = np.argmin(local_values, axis=1)
        centre, length = local[rows, best], np.minimum(length, local_values[rows, best])
        half_width *= 2.0 / (refine_points - 1)
    return np.minimum(exact, length)


def _check_search(grid_size: int, refine_steps: int, refine_points: int) -> None:
    if grid_size < 3:
        raise ValueError(f"grid_size must be >= 3, got {grid_size}")
    if refine_steps < 0:
        raise ValueError(f"refine_steps must be >= 0, got {refine_steps}")
    if refine_points < 3 or refine_points % 2 == 0:
        raise ValueError(f"refine_points must be odd and >= 3, got {refine_points}")


def position_min_time(
    start_x: ArrayLike,
    start_z: ArrayLike,
    start_heading: ArrayLike,
    target_x: ArrayLike,
    target_z: ArrayLike,
    speed: float,
    na_max: float,
    d_min: float,
    g: float = G,
    *,
    grid_size: int = 1025,
    refine_steps: int = 6,
    refine_points: int = 17,
) -> NDArray[np.float64]:
    """Minimum time from a start pose to the D_min disc around a fixed target (position task, eqs. 6, 7 and 10).

    The vehicle flies at constant speed v with turn radius at least R = v^2 / (g Na_max) and a free final heading
    (PAPER-NOTES item 6).  T* = L* R / v, where L* is the shortest bounded-curvature length, in units of R, to the
    disc of radius D_min / R: the minimum over the C, CS and CC families described in this module's docstring.
    Starts already inside the disc give 0. Returns seconds, float64, of the position arguments' broadcast shape.

    Args:
        start_x, start_z, start_heading: start position [m] (x north, z east) and psi_c [rad] (0 = north,
            counter-clockwise positive); target_x, target_z: target position [m]. All broadcast together.
        speed, na_max, d_min, g: v [m/s], the bound on abs(Na), the end ring's radius D_min [m] (>= 0), gravity.
        grid_size: samples of the first-arc angle over [0, 2 pi] (family "turn, then straight or turn back").
        refine_steps: local zooms around the best sample, each shrinking the window by (refine_points - 1) / 2.
        refine_points: samples per zoom (odd, so the previous best is kept).
    """
    radius = turn_radius(speed, na_max, g)
    d_min = _nonnegative_scalar("d_min", d_min)
    _check_search(grid_size, refine_steps, refine_points)
    arrays = np.broadcast_arrays(
        _finite_array("start_x", start_x),
        _finite_array("start_z", start_z),
        _finite_array("start_heading", start_heading),
        _finite_array("target_x", target_x),
        _finite_array("target_z", target_z),
    )
    shape = arrays[0].shape
    sx, sz, heading, tx, tz = (array.reshape(-1) for array in arrays)
    # Aircraft frame in units of R: forward a along the heading, b to the left.  In (x, -z) the heading is an
    # ordinary counter-clockwise angle (contract: psi_los = atan2(-(z_T - z), x_T - x)).
    north, west = (tx - sx) / radius, -(tz - sz) / radius
    cos_h, sin_h = np.cos(heading), np.sin(heading)
    ca = north * cos_h + west * sin_h
    cb = -north * sin_h + west * cos_h
    d = np.full_like(ca, d_min / radius)
    length = np.empty_like(ca)
    chunk = max(1, _CHUNK_ELEMENTS // grid_size)
    for start in range(0, ca.size, chunk):  # chunks of starts bound memory; each chunk is fully vectorised
        part = slice(start, start + chunk)
        pa, pb, pd = ca[part], cb[part], d[part]
        # Right-first paths are the mirror image (b -> -b) of left-first ones.
        left = _left_first_length(pa, pb, pd, grid_size, refine_steps, refine_points)
        right = _left_first_length(pa, -pb, pd, grid_size, refine_steps, refine_points)
        length[part] = np.where(np.hypot(pa, pb) <= pd, 0.0, np.minimum(left, right))
    return (length * radius / speed).reshape(shape)


def _endpoint_poses(
    tx: NDArray[np.float64],
    tz: NDArray[np.float64],
    psi_t: NDArray[np.float64],
    radius_frac: NDArray[np.float64],
    bearing: NDArray[np.float64],
    heading_frac: NDArray[np.float64],
    d_min: float,
    tolerance: float,
) -> NDArray[np.float64]:
    """(..., 3) entry poses (x, z, psi_c): the point at radius_frac * d_min and ``bearing`` [rad] from the target,
    heading psi_T + heading_frac * tolerance."""
    r = np.clip(radius_frac, 0.0, 1.0) * d_min
    return np.stack(
        [tx + r * np.cos(bearing), tz + r * np.sin(bearing), psi_t + np.clip(heading_frac, -1.0, 1.0) * tolerance], -1
    )


def _entry_lengths(
    starts: NDArray[np.float64],
    targets: NDArray[np.float64],
    candidates: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
    d_min: float,
    tolerance: float,
    radius: float,
) -> NDArray[np.float64]:
    """(m, k) Dubins lengths [m] from each of m starts to its k candidate entry poses ((m, k) arrays each)."""
    r, b, h = candidates
    k = r.shape[1]
    poses = _endpoint_poses(targets[:, 0:1], targets[:, 1:2], targets[:, 2:3], r, b, h, d_min, tolerance)
    found = shortest_dubins(np.repeat(starts, k, axis=0), poses.reshape(-1, 3), radius).length
    return found.reshape(len(starts), k)


# Local zooms start from this many of the coarse grid's best entry poses: the search over entry poses is not
# convex (two ways round the disc, two ends of the heading window), and near starts have close local minima.
_ENDPOINT_SEEDS = 6


def _single_segment_lengths(
    starts: NDArray[np.float64],
    targets: NDArray[np.float64],
    d_min: float,
    tolerance: float,
    radius: float,
    samples: int = 257,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Length [m] of the shortest one-segment path into the endpoint set (straight ahead, or one minimum-radius
    arc left or right), inf where none enters it, and its entry pose (m, 3). These entry poses sit on the start's
    own arcs, where the Dubins distance to nearby poses jumps by a full circle: a grid of entry poses misses
    them, so they are taken exactly (the straight) or on a fine sampling of the arc angles that bring the
    heading into the window (``samples`` over its 2 tolerance width)."""
    x, z, psi = starts.T
    tx, tz, psi_t = targets.T
    best = np.full(len(starts), np.inf)
    # straight ahead: heading already in the window, the first point of the ray inside the disc
    ok = np.abs(np.mod(psi - psi_t + math.pi, _TWO_PI) - math.pi) <= tolerance
    fx, fz = np.cos(psi), -np.sin(psi)
    along = (tx - x) * fx + (tz - z) * fz
    miss_sq = (tx - x) ** 2 + (tz - z) ** 2 - along**2
    with np.errstate(invalid="ignore"):
        entry = along - np.sqrt(d_min * d_min - miss_sq)
    hit = ok & (miss_sq <= d_min * d_min) & (along + np.sqrt(np.maximum(d_min * d_min - miss_sq, 0.0)) >= 0)
    best = np.where(hit, np.maximum(entry, 0.0), best)
    run = np.where(hit, np.maximum(entry, 0.0), 0.0)
    pose = np.stack([x + run * fx, z + run * fz, psi], -1)
    # one arc: only a start within 2R + d_min of the target can reach the disc on its circle
    near = np.hypot(tx - x, tz - z) <= 2.0 * radius + d_min
    if not near.any():
        return best, pose
    idx = np.flatnonzero(near)
    fraction = np.linspace(0.0, 1.0, samples)
    for side in (1.0, -1.0):  # left: psi_c grows
        # arc angles that put the heading in [psi_T - tol, psi_T + tol]: from the window's near edge on
        lo = np.mod(side * (psi_t[idx] - psi[idx]) - tolerance, _TWO_PI)
        # a heading already in the window wraps it past 2 pi: its short arcs [0, lo + 2 tol - 2 pi] come first
        wrapped = lo + 2.0 * tolerance - _TWO_PI
        short = np.where(wrapped[:, None] > 0, wrapped[:, None] * fraction[None, :], lo[:, None])  # else: repeats lo
        phi = np.concatenate([short, lo[:, None] + 2.0 * tolerance * fraction[None, :]], 1)
        heading = psi[idx, None] + side * phi
        # the circle's centre is to the left (side +1) or right; x north, z east, forward (cos, -sin)
        cx = x[idx, None] - side * radius * np.sin(psi[idx, None])
        cz = z[idx, None] - side * radius * np.cos(psi[idx, None])
        px = cx + side * radius * np.sin(heading)
        pz = cz + side * radius * np.cos(heading)
        inside = np.hypot(px - tx[idx, None], pz - tz[idx, None]) <= d_min
        first = np.argmax(inside, axis=1)
        reach = inside.any(axis=1)
        rows = np.arange(len(idx))
        length = np.where(reach, phi[rows, first] * radius, np.inf)
        better = length < best[idx]
        best[idx] = np.where(better, length, best[idx])
        arc_pose = np.stack([px[rows, first], pz[rows, first], heading[rows, first]], -1)
        pose[idx] = np.where(better[:, None], arc_pose, pose[idx])
    return best, pose


def _endpoint_search(
    starts: NDArray[np.float64],
    targets: NDArray[np.float64],
    coarse: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
    steps: tuple[float, float, float],
    refine_steps: int,
    d_min: float,
    tolerance: float,
    radius: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Shortest Dubins length [m] from each start to the endpoint set, and the entry pose (m, 3) it ends at: the
    coarse grid, then local 3 x 3 x 3 zooms (each halving the step) from each start's best few grid poses, and
    the one-segment entries."""
    m = len(starts)
    tiled = (np.tile(coarse[0], (m, 1)), np.tile(coarse[1], (m, 1)), np.tile(coarse[2], (m, 1)))
    found = _entry_lengths(starts, targets, tiled, d_min, tolerance, radius)
    seeds = min(_ENDPOINT_SEEDS, found.shape[1])
    pick = np.argsort(found, axis=1)[:, :seeds]
    # one row per (start, seed)
    rows_start, rows_target = np.repeat(starts, seeds, axis=0), np.repeat(targets, seeds, axis=0)
    r0, b0, h0 = (c[pick].ravel() for c in coarse)
    value = np.take_along_axis(found, pick, axis=1).ravel()
    zoom = np.array([-1.0, 0.0, 1.0])
    dr, db, dh = (g.ravel() for g in np.meshgrid(zoom, zoom, zoom, indexing="ij"))
    step_r, step_b, step_h = steps
    rows = np.arange(len(value))
    for _ in range(refine_steps):
        r = np.clip(r0[:, None] + step_r * dr, 0.0, 1.0)
        b = b0[:, None] + step_b * db
        h = np.clip(h0[:, None] + step_h * dh, -1.0, 1.0)
        trial = _entry_lengths(rows_start, rows_target, (r, b, h), d_min, tolerance, radius)
        arg = np.argmin(trial, axis=1)
        better = trial[rows, arg] < value
        value = np.where(better, trial[rows, arg], value)
        r0, b0, h0 = (np.where(better, c[rows, arg], c0) for c, c0 in ((r, r0), (b, b0), (h, h0)))
        step_r, step_b, step_h = 0.5 * step_r, 0.5 * step_b, 0.5 * step_h
    per_seed = value.reshape(m, seeds)
    pick_seed = np.argmin(per_seed, axis=1)
    chosen = np.arange(m) * seeds + pick_seed
    grid = per_seed[np.arange(m), pick_seed]
    grid_pose = _endpoint_poses(
        targets[:, 0], targets[:, 1], targets[:, 2], r0[chosen], b0[chosen], h0[chosen], d_min, tolerance
    )
    single, single_pose = _single_segment_lengths(starts, targets, d_min, tolerance, radius)
    take = single < grid
    return np.where(take, single, grid), np.where(take[:, None], single_pose, grid_pose)


def endpoint_min_time(
    start_x: ArrayLike,
    start_z: ArrayLike,
    start_heading: ArrayLike,
    target_x: ArrayLike,
    target_z: ArrayLike,
    target_heading: ArrayLike,
    speed: float,
    na_max: float,
    d_min: float,
    tolerance: float,
    g: float = G,
) -> NDArray[np.float64]:
    """Minimum time [s] from a start pose to any pose that ends the endpoint task: the first return value of
    :func:`endpoint_entry` (same arguments, the method described there)."""
    start = (start_x, start_z, start_heading)
    return endpoint_entry(*start, target_x, target_z, target_heading, speed, na_max, d_min, tolerance, g)[0]


def endpoint_entry(
    start_x: ArrayLike,
    start_z: ArrayLike,
    start_heading: ArrayLike,
    target_x: ArrayLike,
    target_z: ArrayLike,
    target_heading: ArrayLike,
    speed: float,
    na_max: float,
    d_min: float,
    tolerance: float,
    g: float = G,
    *,
    bearings: int = 48,
    radii: int = 5,
    headings: int = 5,
    refine_steps: int = 8,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Minimum time from a start pose to any pose that ends the endpoint task (a point of the D_min disc around
    the target, interior points count, with heading within ``tolerance`` of the target heading psi_T), and the
    entry pose (x, z, psi_c) that time reaches: the optimal path is the Dubins path from the start to it.

    Constant speed v and turn radius R = v^2 / (g Na_max) (the coordinated level turn): between two poses the
    shortest path is the Dubins path (:func:`ddpg_uav.sim.dubins.shortest_dubins`), so the optimum is
    min over entry poses P of dubins(start, P) / v. The entry pose is searched on a polar grid of the disc
    (``radii`` rings including the centre and the rim, ``bearings`` points each) times ``headings`` headings over
    [psi_T - tolerance, psi_T + tolerance], then refined around each start's best few grid poses by
    ``refine_steps`` local 3 x 3 x 3 zooms, each halving the step; and, exactly, the one-segment entries
    (straight ahead, or a single arc that brings the heading into the window inside the disc), which a grid of
    entry poses cannot find near the start. Every candidate is a feasible path, so the result approaches the
    true optimum from above; tests/test_optimum.py checks it against a fine brute-force grid. A start that
    already ends the task gives 0 (and its own pose). Returns seconds, float64, of the arguments' broadcast
    shape, and the entry poses, of that shape + (3,).

    Args:
        start_x, start_z, start_heading: start position [m] (x north, z east) and psi_c [rad].
        target_x, target_z, target_heading: the target point [m] and psi_T [rad]. All broadcast together.
        speed, na_max, d_min, tolerance, g: v [m/s], the bound on abs(Na), D_min [m] (>= 0), the heading
            tolerance [rad] (>= 0), gravity.
    """
    radius = turn_radius(speed, na_max, g)
    d_min = _nonnegative_scalar("d_min", d_min)
    tolerance = _nonnegative_scalar("tolerance", tolerance)
    coarse, steps = _entry_grid(bearings, radii, headings, refine_steps)
    poses = (start_x, start_z, start_heading, target_x, target_z, target_heading)
    shape, (sx, sz, sh, tx, tz, th) = _flat_poses(poses)
    starts, targets = np.stack([sx, sz, sh], -1), np.stack([tx, tz, th], -1)
    best, entry = np.empty(sx.size), np.empty((sx.size, 3))
    chunk = max(1, _CHUNK_ELEMENTS // (8 * coarse[0].size))
    for first in range(0, sx.size, chunk):
        part = slice(first, first + chunk)
        best[part], entry[part] = _endpoint_search(
            starts[part], targets[part], coarse, steps, refine_steps, d_min, tolerance, radius
        )
    done = (np.hypot(sx - tx, sz - tz) <= d_min) & (np.abs(np.mod(sh - th + math.pi, _TWO_PI) - math.pi) <= tolerance)
    entry = np.where(done[:, None], starts, entry)
    return (np.where(done, 0.0, best) / speed).reshape(shape), entry.reshape(*shape, 3)


_POSE_NAMES = ("start_x", "start_z", "start_heading", "target_x", "target_z", "target_heading")


def _flat_poses(poses: tuple[ArrayLike, ...]) -> tuple[tuple[int, ...], list[NDArray[np.float64]]]:
    """The broadcast shape of the start and target pose arguments (each checked finite), and each of them
    broadcast to it and flattened."""
    arrays = np.broadcast_arrays(*(_finite_array(name, value) for name, value in zip(_POSE_NAMES, poses)))
    return arrays[0].shape, [a.reshape(-1) for a in arrays]


def _entry_grid(
    bearings: int, radii: int, headings: int, refine_steps: int
) -> tuple[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]], tuple[float, float, float]]:
    """The coarse grid of entry poses, as (radius fraction, bearing, heading fraction) rows with the centre once,
    and the grid's step along each of the three; ValueError for a grid too coarse to search."""
    for name, value, low in (("bearings", bearings, 4), ("radii", radii, 2), ("headings", headings, 1)):
        if int(value) != value or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value}")
    if int(refine_steps) != refine_steps or refine_steps < 0:
        raise ValueError(f"refine_steps must be an integer >= 0, got {refine_steps}")
    rings = np.linspace(0.0, 1.0, radii)[1:]
    grid_r = np.concatenate([[0.0], np.repeat(rings, bearings)])
    grid_b = np.concatenate([[0.0], np.tile(np.linspace(0.0, _TWO_PI, bearings, endpoint=False), radii - 1)])
    grid_h = np.linspace(-1.0, 1.0, headings) if headings > 1 else np.zeros(1)
    coarse = (np.repeat(grid_r, grid_h.size), np.repeat(grid_b, grid_h.size), np.tile(grid_h, grid_r.size))
    steps = (1.0 / (radii - 1), _TWO_PI / bearings, 2.0 / (headings - 1) if headings > 1 else 0.0)
    return coarse, steps


def _endpoint_min_time_of(
    p: EndpointParams,
    x: NDArray[np.float64],
    z: NDArray[np.float64],
    heading: NDArray[np.float64],
    target: NDArray[np.float64],
) -> NDArray[np.float64]:
    """:func:`endpoint_min_time` of poses (x, z, heading) to targets (N, 3) [x, z, psi_T] under the aircraft
    and success set of ``p``."""
    return endpoint_min_time(
        x, z, heading, target[:, 0], target[:, 1], target[:, 2], p.speed, p.na_max, p.d_min, p.heading_tolerance, p.g
    )


def endpoint_start_statistics(starts: int, seed: int, chunk: int = 10_000, progress: bool = True) -> dict[str, float]:
    """The optimal time [s] over ``starts`` starts drawn as ``UAVEndpoint-v0`` draws them (its default params,
    ``reset(seed=seed)`` in chunks): mean, 99th percentile, max, and the episode's time limit."""
    from ddpg_uav.envs.endpoint import EndpointVectorEnv  # the env's own start distribution

    times = []
    for first in range(0, starts, chunk):
        n = min(chunk, starts - first)
        env = EndpointVectorEnv(n)
        _, info = env.reset(seed=seed + first)
        s, t, p = info["state"], info["target"], env.params
        times.append(_endpoint_min_time_of(p, s[:, 3], s[:, 5], s[:, 2], t))
        if progress:
            print(f"{first + n}/{starts} starts", flush=True)
    flat = np.concatenate(times)
    limit = p.max_steps * p.dt
    return {
        "starts": float(starts),
        "mean_s": float(flat.mean()),
        "p99_s": float(np.percentile(flat, 99)),
        "max_s": float(flat.max()),
        "time_limit_s": limit,
        "max_over_limit": float(flat.max() / limit),
    }


def _ranks(values: NDArray[np.float64]) -> NDArray[np.float64]:
    ranks = np.empty(values.shape[0])
    ranks[np.argsort(values, kind="stable")] = np.arange(values.shape[0])
    return ranks


def potential_correlations(
    poses: int, seed: int, chunk: int = 2_000, progress: bool = True
) -> dict[str, dict[str, float]]:
    """How near each of ``UAVEndpoint-v0``'s shaping potentials is to the ideal one, minus the time to go (Ng et al.
    1999: shaping helps most when Phi approaches the optimal value): Pearson and Spearman correlation of Phi with
    -:func:`endpoint_min_time` over ``poses`` poses, drawn as the env draws its starts (``reset(seed=seed)``)
    and then pulled towards the target by a factor uniform in [0.05, 1] (``default_rng(seed)``), so that the
    poses near the ring, where the heading counts, are weighed too; poses already in the success set are left
    out. Phi is evaluated with N_a = 0 (its overload term is the same for every pose). Progress every ``chunk``
    poses."""
    from ddpg_uav.envs.base import wrap_angle
    from ddpg_uav.envs.endpoint import EndpointVectorEnv, approach_path_potential, endpoint_potential
    from ddpg_uav.envs.params import EndpointPotential
    from ddpg_uav.envs.position import distance_and_bearing

    env = EndpointVectorEnv(poses)
    p = env.params
    _, info = env.reset(seed=seed)
    s, t = info["state"], info["target"]
    pull = np.random.default_rng(seed).uniform(0.05, 1.0, poses)
    x = t[:, 0] + (s[:, 3] - t[:, 0]) * pull
    z = t[:, 1] + (s[:, 5] - t[:, 1]) * pull
    best = np.empty(poses)
    for first in range(0, poses, chunk):
        part = slice(first, first + chunk)
        best[part] = _endpoint_min_time_of(p, x[part], z[part], s[part, 2], t[part])
        if progress:
            print(f"{min(first + chunk, poses)}/{poses} poses", flush=True)
    keep = best > 0
    distance, bearing = distance_and_bearing(x, z, t[:, 0], t[:, 1], s[:, 2])
    heading_error = wrap_angle(t[:, 2] - s[:, 2])
    overload = np.zeros(poses)
    potentials = {
        EndpointPotential.HEADING_FADE.value: endpoint_potential(distance, overload, heading_error, p),
        EndpointPotential.APPROACH_PATH.value: approach_path_potential(distance, bearing, overload, heading_error, p),
    }
    to_go = -best[keep]
    out = {}
    for name, phi in potentials.items():
        pearson = float(np.corrcoef(phi[keep], to_go)[0, 1])
        spearman = float(np.corrcoef(_ranks(phi[keep]), _ranks(to_go))[0, 1])
        out[name] = {"pearson": pearson, "spearman": spearman}
    out["poses"] = {"counted": float(keep.sum()), "in_success_set": float((~keep).sum())}
    return out


class DubinsFollower:
    """The optimum's own path as a policy: for each of a vector env's episodes, the Dubins path from its start to
    :func:`endpoint_entry`'s entry pose for a set ``inside`` m inside the ring and ``heading_inside`` rad inside
    the heading window (the continuous optimum can graze the rim on the window's edge, an instant 0.1 s
    decisions step over), flown open loop with the env's actions and dt (:func:`ddpg_uav.sim.dubins.dubins_actions`).

    Call k returns every episode's k-th action, so one follower flies one batch of episodes from their first
    step: built from the ``states`` (N, 6) and ``targets`` (N, 3) that batch's reset gave. :attr:`optimal_time`:
    each start's :func:`endpoint_min_time`, the nominal optimum the flown time is measured against.
    """

    def __init__(
        self,
        states: ArrayLike,
        targets: ArrayLike,
        params: EndpointParams,
        inside: float = 20.0,
        heading_inside: float = math.radians(1.0),
    ) -> None:
        from ddpg_uav.sim.dubins import WORDS, dubins_actions

        s, t, p = np.asarray(states, dtype=np.float64), np.asarray(targets, dtype=np.float64), params
        where = (s[:, 3], s[:, 5], s[:, 2], t[:, 0], t[:, 1], t[:, 2], p.speed, p.na_max)
        self._nominal = (*where, p.d_min, p.heading_tolerance, p.g)
        _, entry = endpoint_entry(
            *where, max(p.d_min - inside, 0.0), max(p.heading_tolerance - heading_inside, 0.0), p.g
        )
        radius = turn_radius(p.speed, p.na_max, p.g)
        path = shortest_dubins(s[:, [3, 5, 2]], entry, radius)
        self.plan: NDArray[np.float64] = np.stack(
            [
                dubins_actions(path.segments[i], WORDS[path.word[i]], radius, p.speed, p.dt, p.max_steps)
                for i in range(len(s))
            ]
        ).reshape(len(s), p.max_steps)
        self._step = 0

    @functools.cached_property
    def optimal_time(self) -> NDArray[np.float64]:
        """Each start's :func:`endpoint_min_time` [s] (computed when first asked: a caller that measures the
        flights itself, as a report does, need not pay for it)."""
        return endpoint_entry(*self._nominal)[0]

    def __call__(self, obs: ArrayLike) -> NDArray[np.float32]:
        episodes, decisions = self.plan.shape
        if len(np.asarray(obs)) != episodes:
            raise ValueError(f"this follower flies {episodes} episodes side by side, got {len(np.asarray(obs))}")
        if self._step >= decisions:
            raise ValueError(f"this follower's plan holds {decisions} decisions, all flown")
        action = self.plan[:, self._step : self._step + 1].astype(np.float32)
        self._step += 1
        return action


def dubins_follower(
    episodes: int, seed: int, inside: float = 20.0, heading_inside: float = math.radians(1.0)
) -> dict[str, float]:
    """The check of the endpoint metric: :class:`DubinsFollower` flown from ``reset(seed=seed)``'s ``episodes``
    starts of ``UAVEndpoint-v0``; success rate and flown time over the (nominal) optimum, which must not fall
    below 1."""
    from ddpg_uav.envs.endpoint import EndpointVectorEnv

    env = EndpointVectorEnv(episodes)
    p = env.params
    obs, info = env.reset(seed=seed)
    follower = DubinsFollower(info["state"], info["target"], p, inside, heading_inside)
    best = follower.optimal_time
    steps, success = np.zeros(episodes, dtype=np.int64), np.zeros(episodes, dtype=bool)
    for k in range(p.max_steps):
        obs, _, terminated, truncated, info = env.step(follower(obs))
        ended = (terminated | truncated) & (steps == 0)
        success[ended], steps[ended] = info["success"][ended], k + 1
        if (steps > 0).all():
            break
    with np.errstate(divide="ignore"):
        ratio = (steps * p.dt / best)[success & (best > 0)]
    return {
        "episodes": float(episodes),
        "success_rate": float(success.mean()),
        "time_ratio_mean": float(ratio.mean()),
        "time_ratio_median": float(np.median(ratio)),
        "time_ratio_min": float(ratio.min()),
        "time_ratio_max": float(ratio.max()),
    }
