"""Minimum times of the moving-target tasks (issue 48) for the targets whose future is known: ``straight`` and
``turn`` (a constant rate). For ``weave`` and ``evade`` there is none here (the evader reacts to us; nothing below
is claimed for it).

The problem
-----------
We fly at constant speed v with turn radius at least R = v^2 / (g Na_max) (the coordinated level turn, as in
``ddpg_uav.reference.optimum``); the target's pose P_T(t) = (x_T, z_T, psi_T)(t) is known in closed form
(``ddpg_uav.sim.target_motion.constant_rate_pose``). Success at time t means our pose is in the success set S(t)
around P_T(t). Let L(t) be the length of the shortest bounded-curvature path from our start into S(t), a fixed set
once t is fixed. The earliest capture is

    T* = min { t >= 0 : L(t) <= v t },

the first root of the gap f(t) = L(t) - v t. Why that is the optimum: a flight that succeeds at t has flown a path
of length v t into S(t), so L(t) <= v t at every success time and no flight beats the first root; conversely at the
first root of a continuous f, L(T*) = v T* exactly and flying that shortest path arrives in S(T*) at T*. f need not
be monotone (the target can swing towards us and away), so the root is found by a scan of f on a grid of
``scan_step`` from t = 0 for the first sign change, then bisection on that bracket to ``tolerance`` seconds
(:func:`first_crossing`); tests/test_capture.py checks it against a dense scan.

The sets, and how L(t) is computed
----------------------------------
* ``intercept``: S(t) is the closed disc of radius d_min around the target's position at t, any heading.
  L(t) = v ``position_min_time`` (the C / CS / CC families of ``ddpg_uav.reference.optimum``'s docstring).
* ``tail_entry``: S(t) = { (p, psi) : abs(p - p_T) <= d_min, (p - p_T) . u_T <= 0, abs(wrap(psi - psi_T))
  <= tolerance }, u_T = (cos psi_T, -sin psi_T) the target's forward unit vector: the rear half of the disc
  (its diameter across the target's track included) with our heading within the tolerance of the target's, the
  env's success test exactly. L(t) is the minimum of the Dubins distance (``ddpg_uav.sim.dubins``) over S(t):
  a grid of entry poses (``radii`` x ``bearings`` over the rear half-circle x ``headings`` over the window),
  local 3 x 3 x 3 zooms around each start's best few, and the one-segment entries (straight ahead, or one
  full-rate arc, into S(t)) that a grid cannot find, as ``endpoint_entry`` does for the endpoint task.

Which way the bounds go: every candidate path of either search is a feasible path into S(t), so the computed
L(t) >= the true one, and its first root T_hat >= the true first root. Where the computed f is continuous at
T_hat, flying the path found arrives in S(T_hat) at T_hat, so T_hat is an achievable time: T* <= T_hat, within the
search's resolution (tests: against a fine pose grid, and by flying the path). :class:`Capture` returns the gap
at the root (``residual``), to show where f jumps instead (then T_hat is a lower bound of what that search can fly).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple, Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpg_uav.reference.optimum import G, position_min_time, turn_radius
from ddpg_uav.sim.dubins import shortest_dubins
from ddpg_uav.sim.target_motion import MOTION, PSI, RATE, SPEED, STRAIGHT, TURN, X, Z, constant_rate_pose

__all__ = [
    "Capture",
    "first_crossing",
    "target_pose_at",
    "intercept_length",
    "tail_entry_length",
    "capture_time",
    "EXACT_RESIDUAL",
    "exact_capture_time",
]

FloatArray = NDArray[np.float64]
Gap = Callable[[NDArray[np.intp], FloatArray], FloatArray]  # (rows, times) -> f of those rows at those times
_TWO_PI = 2.0 * math.pi
EXACT_RESIDUAL = 1.0  # [m]: abs(f(T)) at the root within this, the optimum is exact (f continuous there)
_SEEDS = 3  # local zooms start from each start's best few grid poses (the search over poses is not convex)


class Capture(NamedTuple):
    """``time`` [s] of each start (inf where no root was found within the horizon, nan for a target with no
    optimum: weave, evade) and ``residual`` f(time) [m], the gap at the root (about 0 where f is continuous)."""

    time: FloatArray
    residual: FloatArray


def first_crossing(gap: Gap, n: int, horizon: float, scan_step: float, tolerance: float) -> FloatArray:
    """The first t in [0, horizon] with gap(t) <= 0 for each of ``n`` rows (inf where there is none).

    ``gap(rows, t)`` evaluates f for the rows ``rows`` at times ``t`` (same length). A row with f(0) <= 0 gives 0.
    Otherwise f is scanned on t_k = k scan_step, in blocks, for rows still without a sign change; the first bracket
    (f(t_{k-1}) > 0 >= f(t_k)) is bisected to ``tolerance`` seconds and the upper end, where f <= 0, returned.
    """
    found = np.full(n, np.inf)
    rows = np.arange(n)
    at_zero = gap(rows, np.zeros(n)) <= 0.0
    found[at_zero] = 0.0
    pending = rows[~at_zero]
    low = np.zeros(n)
    high = np.full(n, np.inf)
    steps = int(math.ceil(horizon / scan_step))
    block = 16
    for first in range(1, steps + 1, block):
        if pending.size == 0:
            break
        ks = np.arange(first, min(first + block, steps + 1))
        times = np.minimum(ks * scan_step, horizon)
        values = gap(np.repeat(pending, ks.size), np.tile(times, pending.size)).reshape(pending.size, ks.size)
        crossed = values <= 0.0
        hit = crossed.any(axis=1)
        k = np.argmax(crossed, axis=1)
        done = pending[hit]
        high[done] = times[k[hit]]
        low[done] = np.where(k[hit] > 0, times[np.maximum(k[hit] - 1, 0)], (first - 1) * scan_step)
        pending = pending[~hit]
    bracketed = np.flatnonzero(np.isfinite(high) & ~at_zero)
    while bracketed.size and (high[bracketed] - low[bracketed]).max() > tolerance:
        middle = 0.5 * (low[bracketed] + high[bracketed])
        below = gap(bracketed, middle) <= 0.0
        high[bracketed] = np.where(below, middle, high[bracketed])
        low[bracketed] = np.where(below, low[bracketed], middle)
    found[bracketed] = high[bracketed]
    return found


def target_pose_at(targets: FloatArray, t: FloatArray) -> FloatArray:
    """(n, 3) poses (x, z, psi_T) at times ``t`` (n,) of target rows (n, 10) that fly at a constant rate (straight:
    rate 0; turn: its rate), from their pose at t = 0."""
    rate = np.where(targets[:, MOTION] == TURN, targets[:, RATE], 0.0)
    x, z, psi = constant_rate_pose(targets[:, X], targets[:, Z], targets[:, PSI], targets[:, SPEED], rate, t)
    return np.stack([x, z, psi], 1)


def intercept_length(
    starts: FloatArray,
    points: FloatArray,
    speed: float,
    na_max: float,
    d_min: float,
    g: float = G,
    grid_size: int = 129,
) -> FloatArray:
    """Shortest bounded-curvature length [m] from poses (n, 3) (x, z, psi_c) into the d_min discs around points
    (n, 2+) (x, z), any heading: v times ``position_min_time``."""
    time = position_min_time(
        starts[:, 0], starts[:, 1], starts[:, 2], points[:, 0], points[:, 1], speed, na_max, d_min, g,
        grid_size=grid_size, refine_steps=5,
    )  # fmt: skip
    return np.asarray(time * speed, dtype=np.float64)


def _rear_poses(
    targets: FloatArray, r: FloatArray, b: FloatArray, h: FloatArray, d_min: float, tolerance: float
) -> FloatArray:
    """(..., 3) poses of S: radius r d_min (r in [0, 1]), at b in [-1, 1] across the rear half-circle (b = 0 dead
    astern), heading psi_T + h tolerance. The offset (r cos beta, r sin beta) in (x, z) with beta = pi - psi_T +
    b pi / 2 has (p - p_T) . u_T = r d_min cos(beta + psi_T) <= 0."""
    rr = np.clip(r, 0.0, 1.0) * d_min
    psi_t = targets[:, 2:3]
    beta = math.pi - psi_t + 0.5 * math.pi * np.clip(b, -1.0, 1.0)
    heading = psi_t + tolerance * np.clip(h, -1.0, 1.0)
    return np.stack([targets[:, 0:1] + rr * np.cos(beta), targets[:, 1:2] + rr * np.sin(beta), heading], -1)


def _lengths_to(starts: FloatArray, poses: FloatArray, radius: float) -> FloatArray:
    m, k = poses.shape[:2]
    return shortest_dubins(np.repeat(starts, k, axis=0), poses.reshape(-1, 3), radius).length.reshape(m, k)


def _in_tail_set(px: FloatArray, pz: FloatArray, targets: FloatArray, d_min: float) -> NDArray[np.bool_]:
    """Whether points lie in the rear half-disc (the heading is checked by the caller)."""
    dx, dz = px - targets[:, 0:1], pz - targets[:, 1:2]
    psi_t = targets[:, 2:3]
    return (dx * dx + dz * dz <= d_min * d_min) & (dx * np.cos(psi_t) - dz * np.sin(psi_t) <= 0.0)


def _one_segment(
    starts: FloatArray, targets: FloatArray, d_min: float, tolerance: float, radius: float, samples: int = 129
) -> FloatArray:
    """Length [m] of the shortest one-segment path into S (inf where none): straight ahead (heading already in
    the window; along the ray (p - p_T) . u_T grows, so the chord's first point is its most rearward), or one
    full-rate arc, sampled over the arc angles that put the heading in the window."""
    x, z, psi = starts.T
    tx, tz, psi_t = targets.T
    aligned = np.abs(np.mod(psi - psi_t + math.pi, _TWO_PI) - math.pi) <= tolerance
    fx, fz = np.cos(psi), -np.sin(psi)
    along = (tx - x) * fx + (tz - z) * fz
    miss_sq = (tx - x) ** 2 + (tz - z) ** 2 - along**2
    half_chord = np.sqrt(np.maximum(d_min * d_min - miss_sq, 0.0))
    run = np.maximum(along - half_chord, 0.0)
    ex, ez = x + run * fx, z + run * fz
    rear = (ex - tx) * np.cos(psi_t) - (ez - tz) * np.sin(psi_t) <= 0.0
    hit = aligned & (miss_sq <= d_min * d_min) & (along + half_chord >= 0.0) & rear
    best = np.where(hit, run, np.inf)
    fraction = np.linspace(0.0, 1.0, samples)
    for side in (1.0, -1.0):  # left: psi_c grows
        lo = np.mod(side * (psi_t - psi) - tolerance, _TWO_PI)
        wrapped = lo + 2.0 * tolerance - _TWO_PI
        short = np.where(wrapped[:, None] > 0, wrapped[:, None] * fraction[None, :], lo[:, None])
        phi = np.concatenate([short, lo[:, None] + 2.0 * tolerance * fraction[None, :]], 1)
        heading = psi[:, None] + side * phi
        cx, cz = x[:, None] - side * radius * np.sin(psi[:, None]), z[:, None] - side * radius * np.cos(psi[:, None])
        px, pz = cx + side * radius * np.sin(heading), cz + side * radius * np.cos(heading)
        inside = _in_tail_set(px, pz, targets, d_min)
        first = np.argmax(inside, axis=1)
        length = np.where(inside.any(axis=1), phi[np.arange(len(x)), first] * radius, np.inf)
        best = np.minimum(best, length)
    return best


def tail_entry_length(
    starts: FloatArray,
    targets: FloatArray,
    radius: float,
    d_min: float,
    tolerance: float,
    *,
    radii: int = 4,
    bearings: int = 9,
    headings: int = 3,
    refine_steps: int = 6,
) -> FloatArray:
    """Shortest Dubins length [m] from poses (n, 3) into the tail-entry sets S around target poses (n, 3)
    (x, z, psi_T) (this module's docstring): the pose grid with its zooms, and the one-segment entries; 0 for a
    start already in S. An upper bound of the true minimum over S (every candidate is a path into S)."""
    r_grid, b_grid, h_grid = np.meshgrid(
        np.linspace(0.0, 1.0, radii), np.linspace(-1.0, 1.0, bearings), np.linspace(-1.0, 1.0, headings), indexing="ij"
    )
    coarse = [c.ravel()[None, :].repeat(len(starts), 0) for c in (r_grid, b_grid, h_grid)]
    found = _lengths_to(starts, _rear_poses(targets, coarse[0], coarse[1], coarse[2], d_min, tolerance), radius)
    seeds = min(_SEEDS, found.shape[1])
    pick = np.argsort(found, axis=1)[:, :seeds]
    rows_start, rows_target = np.repeat(starts, seeds, axis=0), np.repeat(targets, seeds, axis=0)
    r0, b0, h0 = (np.take_along_axis(c, pick, axis=1).ravel() for c in coarse)
    value = np.take_along_axis(found, pick, axis=1).ravel()
    zoom = np.array([-1.0, 0.0, 1.0])
    dr, db, dh = (g.ravel() for g in np.meshgrid(zoom, zoom, zoom, indexing="ij"))
    step = np.array([1.0 / (radii - 1), 2.0 / (bearings - 1), 2.0 / max(headings - 1, 1)])
    every = np.arange(len(value))
    for _ in range(refine_steps):
        r = np.clip(r0[:, None] + step[0] * dr, 0.0, 1.0)
        b = np.clip(b0[:, None] + step[1] * db, -1.0, 1.0)
        h = np.clip(h0[:, None] + step[2] * dh, -1.0, 1.0)
        trial = _lengths_to(rows_start, _rear_poses(rows_target, r, b, h, d_min, tolerance), radius)
        arg = np.argmin(trial, axis=1)
        better = trial[every, arg] < value
        value = np.where(better, trial[every, arg], value)
        r0, b0, h0 = (np.where(better, c[every, arg], c0) for c, c0 in ((r, r0), (b, b0), (h, h0)))
        step *= 0.5
    grid = value.reshape(len(starts), seeds).min(axis=1)
    best = np.minimum(grid, _one_segment(starts, targets, d_min, tolerance, radius))
    inside = _in_tail_set(starts[:, 0:1], starts[:, 1:2], targets, d_min)[:, 0] & (
        np.abs(np.mod(starts[:, 2] - targets[:, 2] + math.pi, _TWO_PI) - math.pi) <= tolerance
    )
    return np.where(inside, 0.0, best)


def capture_time(
    starts: ArrayLike,
    targets: ArrayLike,
    speed: float,
    na_max: float,
    d_min: float,
    tolerance: Optional[float] = None,
    g: float = G,
    *,
    horizon: float = 150.0,
    scan_step: float = 0.5,
    time_tolerance: float = 1e-3,
    grid_size: int = 129,
) -> Capture:
    """Earliest capture [s] of each target row (n, 10) (``ddpg_uav.sim.target_motion``) from our start poses (n, 3)
    (x, z, psi_c): the intercept (``tolerance`` None: the d_min disc, any heading) or the tail entry (``tolerance``
    [rad]: the rear half-disc, heading within it of psi_T), by :func:`first_crossing` over [0, ``horizon``] (see
    the module's docstring). nan for ``weave`` and ``evade`` rows."""
    start = np.atleast_2d(np.asarray(starts, dtype=np.float64))
    target = np.atleast_2d(np.asarray(targets, dtype=np.float64))
    if start.shape[1] != 3 or target.shape[0] != start.shape[0] or not np.isfinite(start).all():
        raise ValueError(f"starts must be finite (n, 3) and targets (n, 10), got {start.shape} and {target.shape}")
    known = np.isin(target[:, MOTION], (STRAIGHT, TURN))
    radius = turn_radius(speed, na_max, g)
    rows_known = np.flatnonzero(known)
    s, tg = start[rows_known], target[rows_known]

    def gap(rows: NDArray[np.intp], t: FloatArray) -> FloatArray:
        pose = target_pose_at(tg[rows], t)
        if tolerance is None:
            length = intercept_length(s[rows], pose, speed, na_max, d_min, g, grid_size)
        else:
            length = tail_entry_length(s[rows], pose, radius, d_min, float(tolerance))
        return length - speed * t

    time = np.full(len(start), np.nan)
    residual = np.full(len(start), np.nan)
    if rows_known.size:
        found = first_crossing(gap, rows_known.size, horizon, scan_step, time_tolerance)
        time[rows_known] = found
        finite = np.flatnonzero(np.isfinite(found))
        if finite.size:
            residual[rows_known[finite]] = gap(finite, found[finite])
    return Capture(time, residual)


def exact_capture_time(
    starts: ArrayLike,
    targets: ArrayLike,
    speed: float,
    na_max: float,
    d_min: float,
    tolerance: Optional[float] = None,
    g: float = G,
    *,
    horizon: float = 150.0,
) -> FloatArray:
    """:func:`capture_time`'s time where it is the optimum (abs(residual) <= :data:`EXACT_RESIDUAL`: the gap is
    continuous at its root), nan elsewhere: for ``weave`` and ``evade`` rows and where the gap jumps at its root
    (there the root is only a lower bound, module docstring); inf where no root lies within ``horizon``. What a
    time over the optimum is measured against (``ddpg_uav.tasks.Task.min_time``)."""
    found = capture_time(starts, targets, speed, na_max, d_min, tolerance, g, horizon=horizon)
    keep = ~np.isfinite(found.time) | (np.abs(found.residual) <= EXACT_RESIDUAL)
    return np.where(keep, found.time, np.nan)
