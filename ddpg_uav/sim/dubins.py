"""Shortest paths of bounded curvature between two poses (Dubins 1957), vectorised over N pairs in NumPy.

A Dubins car moves forward at constant speed with turn radius at least R; between any two poses its shortest
path is one of six words of at most three segments, C (a minimum-radius arc, L left or R right) and S (a
straight): LSL, RSR, LSR, RSL, RLR, LRL. For each word the segment lengths have closed forms (Shkel and
Lumelsky 2001, in the normalisation of Walker's ``dubins`` C library): with the goal at distance D and bearing
phi from the start, d = D / R, alpha = theta_0 - phi and beta = theta_1 - phi (mod 2 pi), each word's
(t, p, q) are arc angles [rad] and, for S, a length in units of R. :func:`dubins_words` gives all six (inf where a
word does not exist), :func:`shortest_dubins` the best one, :func:`dubins_path_end` integrates a word exactly
(used to check the closed forms: tests/test_dubins.py also checks them against a brute-force search).

Poses are the envs' (x north [m], z east [m], psi_c [rad], counter-clockwise seen from above, 0 north), so
a left turn increases psi_c. Internally the plane is (X, Y) = (x, -z): right-handed with psi_c its polar angle.
"""

from __future__ import annotations

import math
from typing import Final, NamedTuple

import numpy as np
import numpy.typing as npt

__all__ = [
    "WORDS",
    "DubinsPath",
    "dubins_words",
    "shortest_dubins",
    "dubins_path_end",
    "dubins_path_points",
    "dubins_actions",
]

FloatArray = npt.NDArray[np.float64]
_TWO_PI: Final[float] = 2.0 * math.pi
_SNAP: Final[float] = 1e-9  # rad, or units of R: rounding, not geometry

WORDS: Final[tuple[str, ...]] = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")
"""The six candidate words, in the order of :func:`dubins_words`'s first axis."""


class DubinsPath(NamedTuple):
    """The shortest path of each pair: ``length`` [m], ``word`` (index into :data:`WORDS`), ``segments`` (N, 3)
    (t, p, q) in units of R (arc angles in rad; the middle of a CSC word is a length / R)."""

    length: FloatArray
    word: npt.NDArray[np.intp]
    segments: FloatArray


def _mod2pi(angle: FloatArray) -> FloatArray:
    """angle mod 2 pi, with a hair below 2 pi (rounding of what is 0) snapped to 0: no spurious full circles."""
    out = np.mod(angle, _TWO_PI)
    return np.where(out > _TWO_PI - _SNAP, 0.0, out)


def _poses(name: str, value: npt.ArrayLike) -> FloatArray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape[-1:] != (3,) or array.ndim > 2:
        raise ValueError(f"{name} must have shape (3,) or (N, 3): (x north, z east, psi_c), got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite")
    return np.atleast_2d(array)


def _radius(radius: float) -> float:
    value = float(radius)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"radius must be a finite number > 0, got {radius!r}")
    return value


def dubins_words(start: npt.ArrayLike, goal: npt.ArrayLike, radius: float) -> FloatArray:
    """(6, N, 3) segment lengths (t, p, q) of every word of :data:`WORDS` from each start to each goal pose,
    in units of R; inf where the word does not exist. ``start`` and ``goal``: (N, 3) or (3,) (x, z, psi_c)."""
    s, g, r = _poses("start", start), _poses("goal", goal), _radius(radius)
    s, g = np.broadcast_arrays(s, g)
    dx, dy = g[:, 0] - s[:, 0], -(g[:, 1] - s[:, 1])
    d = np.hypot(dx, dy) / r
    phi = np.arctan2(dy, dx)
    alpha, beta = _mod2pi(s[:, 2] - phi), _mod2pi(g[:, 2] - phi)
    sa, sb, ca, cb = np.sin(alpha), np.sin(beta), np.cos(alpha), np.cos(beta)
    c_ab = np.cos(alpha - beta)
    out = np.full((6, len(d), 3), np.inf)
    with np.errstate(invalid="ignore"):
        # LSL
        p_sq = 2.0 + d * d - 2.0 * c_ab + 2.0 * d * (sa - sb)
        ok = p_sq >= -_SNAP
        turn = np.arctan2(cb - ca, d + sa - sb)
        out[0] = np.where(
            ok[:, None],
            np.stack([_mod2pi(turn - alpha), np.sqrt(np.maximum(p_sq, 0.0)), _mod2pi(beta - turn)], 1),
            np.inf,
        )
        # RSR
        p_sq = 2.0 + d * d - 2.0 * c_ab + 2.0 * d * (sb - sa)
        ok = p_sq >= -_SNAP
        turn = np.arctan2(ca - cb, d - sa + sb)
        out[1] = np.where(
            ok[:, None],
            np.stack([_mod2pi(alpha - turn), np.sqrt(np.maximum(p_sq, 0.0)), _mod2pi(turn - beta)], 1),
            np.inf,
        )
        # LSR
        p_sq = -2.0 + d * d + 2.0 * c_ab + 2.0 * d * (sa + sb)
        ok = p_sq >= -_SNAP
        p = np.sqrt(np.maximum(p_sq, 0.0))
        turn = np.arctan2(-ca - cb, d + sa + sb) - np.arctan2(-2.0, p)
        out[2] = np.where(ok[:, None], np.stack([_mod2pi(turn - alpha), p, _mod2pi(turn - beta)], 1), np.inf)
        # RSL
        p_sq = -2.0 + d * d + 2.0 * c_ab - 2.0 * d * (sa + sb)
        ok = p_sq >= -_SNAP
        p = np.sqrt(np.maximum(p_sq, 0.0))
        turn = np.arctan2(ca + cb, d - sa - sb) - np.arctan2(2.0, p)
        out[3] = np.where(ok[:, None], np.stack([_mod2pi(alpha - turn), p, _mod2pi(beta - turn)], 1), np.inf)
        # RLR
        cos_p = (6.0 - d * d + 2.0 * c_ab + 2.0 * d * (sa - sb)) / 8.0
        ok = np.abs(cos_p) <= 1.0 + _SNAP
        p = _mod2pi(_TWO_PI - np.arccos(np.clip(cos_p, -1.0, 1.0)))
        t = _mod2pi(alpha - np.arctan2(ca - cb, d - sa + sb) + p / 2.0)
        q = _mod2pi(alpha - beta - t + p)
        out[4] = np.where(ok[:, None], np.stack([t, p, q], 1), np.inf)
        # LRL
        cos_p = (6.0 - d * d + 2.0 * c_ab + 2.0 * d * (sb - sa)) / 8.0
        ok = np.abs(cos_p) <= 1.0 + _SNAP
        p = _mod2pi(_TWO_PI - np.arccos(np.clip(cos_p, -1.0, 1.0)))
        t = _mod2pi(-alpha - np.arctan2(ca - cb, d + sa - sb) + p / 2.0)
        q = _mod2pi(beta - alpha - t + p)
        out[5] = np.where(ok[:, None], np.stack([t, p, q], 1), np.inf)
    return out


def shortest_dubins(start: npt.ArrayLike, goal: npt.ArrayLike, radius: float) -> DubinsPath:
    """The shortest of the six words for each (start, goal) pair; ``length`` in metres (``radius`` R [m])."""
    words = dubins_words(start, goal, radius)
    lengths = words.sum(axis=2)
    best = np.argmin(lengths, axis=0)
    index = np.arange(lengths.shape[1])
    return DubinsPath(lengths[best, index] * float(radius), best, words[best, index])


def dubins_path_end(start: npt.ArrayLike, word: str, segments: npt.ArrayLike, radius: float) -> FloatArray:
    """The pose (N, 3) reached by flying ``word`` with ``segments`` (N, 3) (t, p, q in units of R) from
    ``start``: each arc and straight integrated in closed form (no use of :func:`dubins_words`)."""
    if len(word) != 3 or set(word) - {"L", "R", "S"}:
        raise ValueError(f"word must be three letters of L, R, S, got {word!r}")
    pose = _poses("start", start).copy()
    seg = np.atleast_2d(np.asarray(segments, dtype=np.float64))
    r = _radius(radius)
    big_x, big_y, theta = pose[:, 0].copy(), -pose[:, 1], pose[:, 2].copy()
    for letter, length in zip(word, seg.T):
        if letter == "S":
            big_x, big_y = big_x + r * length * np.cos(theta), big_y + r * length * np.sin(theta)
            continue
        side = 1.0 if letter == "L" else -1.0  # the circle's centre is to the left (+) or right (-)
        end = theta + side * length
        big_x = big_x + side * r * (np.sin(end) - np.sin(theta))
        big_y = big_y - side * r * (np.cos(end) - np.cos(theta))
        theta = end
    return np.stack([big_x, -big_y, np.mod(theta + math.pi, _TWO_PI) - math.pi], axis=1)


def dubins_path_points(
    start: npt.ArrayLike, word: str, segments: npt.ArrayLike, radius: float, samples: int = 200
) -> FloatArray:
    """(samples, 3) poses evenly spaced along one Dubins path (``start`` (3,), ``segments`` (3,) in units of
    R), from the start to the end: for drawing the path."""
    seg = np.asarray(segments, dtype=np.float64).reshape(3)
    along = np.linspace(0.0, float(seg.sum()), int(samples))
    before = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
    partial = np.clip(along[:, None] - before[None, :], 0.0, seg[None, :])  # each segment flown so far
    return dubins_path_end(np.broadcast_to(_poses("start", start), (len(along), 3)), word, partial, radius)


def dubins_actions(
    segments: npt.ArrayLike, word: str, radius: float, speed: float, dt: float, decisions: int
) -> FloatArray:
    """(decisions,) env actions a = N_a / na_max that fly one Dubins path at decision cycle ``dt`` [s]: each
    decision's a is the time-weighted mean of the turns it spans (L: -1, a left turn; R: +1; S: 0), so every
    heading change is exact and a corner is cut by at most one decision's fraction. After the path: 0."""
    if len(word) != 3 or set(word) - {"L", "R", "S"}:
        raise ValueError(f"word must be three letters of L, R, S, got {word!r}")
    durations = np.asarray(segments, dtype=np.float64).reshape(3) * _radius(radius) / float(speed)
    turns = np.array([{"L": -1.0, "R": 1.0, "S": 0.0}[c] for c in word])
    edges = np.concatenate([[0.0], np.cumsum(durations)])
    lo = np.arange(int(decisions))[:, None] * dt
    overlap = np.clip(np.minimum(edges[None, 1:], lo + dt) - np.maximum(edges[None, :-1], lo), 0.0, None)
    out: FloatArray = overlap @ turns / dt
    return out
