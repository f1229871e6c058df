"""The 3-D tasks' reference: the minimum-time optimal control of the climb model, solved with CasADi and IPOPT.

The model is ``ddpg_uav.sim.climb_model``'s, exactly, with continuous controls: at constant speed v, in units of the
turn radius R = v^2 / (g na_max) and of time R / v (so a_h = 1 turns at 1 rad per unit time in level flight),

    dtheta/dtau = (nv_max / na_max) a_v,  dpsi/dtau = -a_h / cos(theta),
    dX/dtau = cos(theta) cos(psi),  dY/dtau = sin(theta),  dZ/dtau = -cos(theta) sin(psi),

with (X, Y, Z) the position relative to the target, a_h, a_v in [-1, 1] and abs(theta) <= theta_max. The
success set is the env's: X^2 + Y^2 + Z^2 <= (d_min / R)^2 and, for the endpoint task, the heading within the
tolerance of psi_T, written cos(psi - psi_T) >= cos(tolerance) (no winding to choose). ``level=True`` forces
the planar tasks' flight (theta = 0, a_v = 0, the height left out: the disc of eq. 10), which is what the
closed-form optima of ``ddpg_uav.reference.optimum`` solve: the check of this solver.

Transcription: direct multiple shooting, ``intervals`` equal intervals of a free final time, the controls held
over each, one RK4 step per interval; IPOPT solves the NLP, built once per problem (:func:`solver_for`) with the
start and psi_T as parameters. A local solver can stop at a local optimum, so every start is solved from several
initial guesses (:func:`initial_guesses`), each the path of a Dubins word (``ddpg_uav.sim.dubins``) flown at the
constant climb that makes up the height, and, where that climb would pass theta_max, the same word with as many
extra full turns of its first arc as the height needs (a spiral): to a pose just inside the success set on the
target's approach (psi_T for the endpoint task, the line of sight for the position task); and, for the endpoint
task, to other poses of its success set, where the optimum often enters it (elsewhere on the disc, at an edge of
the heading window, or turning inside it): the best pose of each word over a grid of the disc and the window, and
the first entries of the one- and two-segment paths. The endpoint task solves the few shortest of them.

A switch of the controls inside an interval costs time of the order of the interval squared (up to 1e-2 relative
on 60 intervals), so the best converged solution is solved again on ``refine`` times as many intervals, from
itself: that is the reference.

``casadi`` is an optional extra (``pip install -e '.[reference]'``): importing this module does not need it,
solving does.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np
import numpy.typing as npt

from ddpg_uav.sim.dubins import WORDS, dubins_path_points, dubins_words

__all__ = [
    "ClimbProblem",
    "ReferenceSolution",
    "solver_for",
    "initial_guesses",
    "solve_reference",
    "reference_time",
    "dubins_airplane_time",
    "start_key",
    "ReferenceCache",
]

FloatArray = npt.NDArray[np.float64]
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class ClimbProblem:
    """The constants of one minimum-time problem: the env params that shape it (the 3-D tasks' names)."""

    speed: float = 200.0
    na_max: float = 4.0
    nv_max: float = 2.0
    theta_max: float = math.radians(30.0)
    d_min: float = 500.0
    heading_tolerance: Optional[float] = None
    """None: the position task (any heading); else the endpoint task's tolerance [rad]."""
    level: bool = False
    """True: the planar tasks' flight (theta = 0 forced), success on the horizontal distance."""
    radius_floor: bool = False
    """True: the Dubins airplane's horizontal turn bound (Owen, Beard and McLain 2014), abs(a_h) <= cos(theta)^2,
    so that the horizontal turn radius never drops below R (in this model a climbing turn is tighter,
    R cos(theta)^2): the variant whose low-altitude optimum has a closed form (:func:`dubins_airplane_time`)."""
    g: float = 9.81
    intervals: int = 60
    """Multiple-shooting intervals of the free final time, of every guess's solve."""
    refine: int = 3
    """The best guess's solution is solved again on ``refine`` times as many intervals, from itself (1: not): a
    switch of the controls inside an interval costs O((tau / intervals)^2) of time, here up to 1e-2 relative."""

    def __post_init__(self) -> None:
        for name in ("speed", "na_max", "nv_max", "d_min", "g"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not 0.0 < self.theta_max < 0.5 * math.pi:
            raise ValueError(f"theta_max must be in (0, pi/2) rad, got {self.theta_max!r}")
        if self.heading_tolerance is not None and not 0.0 < self.heading_tolerance < math.pi:
            raise ValueError(f"heading_tolerance must be in (0, pi) rad or None, got {self.heading_tolerance!r}")
        if isinstance(self.intervals, bool) or not isinstance(self.intervals, int) or self.intervals < 4:
            raise ValueError(f"intervals must be an integer >= 4, got {self.intervals!r}")
        if isinstance(self.refine, bool) or not isinstance(self.refine, int) or self.refine < 1:
            raise ValueError(f"refine must be an integer >= 1, got {self.refine!r}")

    @property
    def radius(self) -> float:
        """R = v^2 / (g na_max) [m], the unit of length."""
        return self.speed**2 / (self.g * self.na_max)

    @property
    def time_unit(self) -> float:
        """R / v [s], the unit of time."""
        return self.radius / self.speed

    @classmethod
    def of_params(cls, params: Any, *, level: bool = False, intervals: int = 60) -> ClimbProblem:
        """The problem of an env's params (``Position3DParams``, ``Endpoint3DParams``, or the planar tasks' with
        ``level=True``: their nv_max and theta_max are left at the defaults, which level flight does not use)."""
        return cls(
            speed=params.speed,
            na_max=params.na_max,
            nv_max=getattr(params, "nv_max", 2.0),
            theta_max=getattr(params, "theta_max", math.radians(30.0)),
            d_min=params.d_min,
            heading_tolerance=getattr(params, "heading_tolerance", None),
            level=level,
            g=params.g,
            intervals=intervals,
        )


@dataclass(frozen=True)
class ReferenceSolution:
    """The best solution of one start: ``time`` [s] (inf where no guess converged), the path (N + 1, 6) in the env's
    state columns (v, theta, psi_c, x, y, z) at the interval ends, the controls (N, 2) (a_h, a_v) of each interval
    (N = intervals x refine, or intervals where the refined solve did not converge), the guess that gave it, how
    many guesses converged and how many were tried."""

    time: float
    path: FloatArray
    controls: FloatArray
    guess: str
    converged: int
    tried: int


def _rhs(problem: ClimbProblem, s: Any, u: Any) -> Any:
    import casadi as ca

    if problem.level:
        psi = s[0]
        return ca.vertcat(-u[0], ca.cos(psi), -ca.sin(psi))
    theta, psi = s[0], s[1]
    cos_t = ca.cos(theta)
    rate = problem.nv_max / problem.na_max
    return ca.vertcat(rate * u[1], -u[0] / cos_t, cos_t * ca.cos(psi), ca.sin(theta), -cos_t * ca.sin(psi))


@functools.lru_cache(maxsize=16)
def solver_for(problem: ClimbProblem, polish: bool = False) -> Any:
    """The IPOPT solver of ``problem``'s NLP (built once): x = (states (nx, N + 1), controls (nu, N), tau_f),
    p = (start state (nx,), psi_T). Level: states (psi, X, Z), controls (a_h); else (theta, psi, X, Y, Z), (a_h, a_v).
    ``polish``: for a start that is already a solution (on coarser intervals), a small barrier (mu_init 1e-4) and
    the start kept where it is (bound_push, bound_frac 1e-6), so that IPOPT stays in its basin: with the defaults it
    pushes the start 1e-2 off the bounds and can leave it (measured: up to 3% slower local optima in 3-D).
    """
    import casadi as ca

    nx, nu, n = (3, 1, problem.intervals) if problem.level else (5, 2, problem.intervals)
    states, controls, tau = ca.SX.sym("s", nx, n + 1), ca.SX.sym("u", nu, n), ca.SX.sym("tau")
    start, psi_t = ca.SX.sym("s0", nx), ca.SX.sym("psi_T")
    s, u = ca.SX.sym("s", nx), ca.SX.sym("u", nu)
    h = ca.SX.sym("h")
    f = ca.Function("f", [s, u], [_rhs(problem, s, u)])
    k1 = f(s, u)
    k2 = f(s + 0.5 * h * k1, u)
    k3 = f(s + 0.5 * h * k2, u)
    k4 = f(s + h * k3, u)
    step = ca.Function("rk4", [s, u, h], [s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    shooting = step.map(n)(states[:, :-1], controls, tau / n) - states[:, 1:]
    final = states[:, -1]
    position = final[1:] if problem.level else final[2:]
    d = problem.d_min / problem.radius
    constraints = [states[:, 0] - start, ca.reshape(shooting, -1, 1), ca.sumsqr(position) - d * d]
    if problem.heading_tolerance is not None:
        psi = final[0] if problem.level else final[1]
        constraints.append(math.cos(problem.heading_tolerance) - ca.cos(psi - psi_t))
    if problem.radius_floor and not problem.level:
        # theta is linear over an interval (a_v held), so abs(theta) peaks at one of its ends: the bound at both
        # ends holds it all along
        constraints.append((controls[0, :] ** 2 - ca.cos(states[0, :-1]) ** 4).T)
        constraints.append((controls[0, :] ** 2 - ca.cos(states[0, 1:]) ** 4).T)
    x = ca.vertcat(ca.reshape(states, -1, 1), ca.reshape(controls, -1, 1), tau)
    nlp = {"x": x, "p": ca.vertcat(start, psi_t), "f": tau, "g": ca.vertcat(*constraints)}
    options: dict[str, Any] = {
        "print_time": False,
        "ipopt": {"print_level": 0, "max_iter": 400, "tol": 1e-10, "sb": "yes"},
    }
    if polish:
        options["ipopt"].update({"mu_init": 1e-4, "bound_push": 1e-6, "bound_frac": 1e-6})
    return ca.nlpsol("climb_reference", "ipopt", nlp, options)


def _bounds(problem: ClimbProblem) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(lbx, ubx, lbg, ubg) of :func:`solver_for`'s NLP."""
    nx, nu, n = (3, 1, problem.intervals) if problem.level else (5, 2, problem.intervals)
    state_low, state_high = np.full((n + 1, nx), -np.inf), np.full((n + 1, nx), np.inf)
    if not problem.level:
        state_low[:, 0], state_high[:, 0] = -problem.theta_max, problem.theta_max
    lbx = np.concatenate([state_low.ravel(), -np.ones(n * nu), [1e-3]])
    ubx = np.concatenate([state_high.ravel(), np.ones(n * nu), [np.inf]])
    equalities = nx + nx * n
    inequalities = 1 if problem.heading_tolerance is None else 2
    if problem.radius_floor and not problem.level:
        inequalities += 2 * n
    lbg = np.concatenate([np.zeros(equalities), np.full(inequalities, -np.inf)])
    ubg = np.zeros(equalities + inequalities)
    return lbx, ubx, lbg, ubg


def _goal_poses(problem: ClimbProblem, start: FloatArray, target: FloatArray) -> FloatArray:
    """(3,) goal pose (x, z, psi) of the guesses: a point 0.9 d_min short of the target along the entry heading
    (psi_T for the endpoint task, the line of sight from the start for the position task)."""
    if problem.heading_tolerance is not None:
        heading = float(target[3])
    else:
        heading = math.atan2(-(target[2] - start[5]), target[0] - start[3])
    back = 0.9 * problem.d_min
    return np.array([target[0] - back * math.cos(heading), target[2] + back * math.sin(heading), heading])


# The endpoint task's entry guesses: Dubins words to the poses of a polar grid of the disc (rings as fractions of
# d_min, and the centre) times headings (fractions of the tolerance about psi_T), the best pose of each word; and
# the first entries of the paths of one or two segments, the first of two at _FIRST_ARCS angles a turn.
_ENTRY_RINGS = (0.5, 0.98)
_ENTRY_BEARINGS = 24
_ENTRY_HEADINGS = (-0.95, 0.0, 0.95)
_FIRST_ARCS = 720
ENDPOINT_GUESSES = 3
"""How many guesses of an endpoint start are solved: the shortest (:func:`initial_guesses`)."""


def _disc_poses(problem: ClimbProblem, target: FloatArray) -> FloatArray:
    """(K, 3) poses (x, z, psi) of the endpoint task's success set seen from above: a polar grid of the disc times
    headings in the window."""
    d, tol, psi_t = problem.d_min, float(problem.heading_tolerance or 0.0), float(target[3])
    bearings = np.linspace(0.0, _TWO_PI, _ENTRY_BEARINGS, endpoint=False)
    radius = np.concatenate([[0.0], np.repeat(np.array(_ENTRY_RINGS) * d, bearings.size)])
    bearing = np.concatenate([[0.0], np.tile(bearings, len(_ENTRY_RINGS))])
    heading = psi_t + tol * np.array(_ENTRY_HEADINGS)
    x = np.repeat(target[0] + radius * np.cos(bearing), heading.size)
    z = np.repeat(target[2] + radius * np.sin(bearing), heading.size)
    return np.column_stack([x, z, np.tile(heading, radius.size)])


def _arc(x: Any, z: Any, psi: Any, side: float, phi: Any, r: float) -> tuple[Any, Any, Any]:
    """The pose (x, z, psi) after an arc of angle ``phi`` [rad] of radius r, to the left (side 1) or right (-1)."""
    heading = psi + side * phi
    return (
        x + side * r * (np.sin(heading) - np.sin(psi)),
        z + side * r * (np.cos(heading) - np.cos(psi)),
        heading,
    )


def _first_of_both(start_a: Any, width_a: Any, start_b: Any, width_b: Any) -> Any:
    """The first angle b >= 0 in both arcs [start, start + width] (mod 2 pi, width in [0, 2 pi]), inf where
    they do not meet: 0 or where one of them begins."""
    best = np.full(np.broadcast(start_a, start_b).shape, np.inf)
    for b in (np.zeros_like(best), np.mod(start_a, _TWO_PI), np.mod(start_b, _TWO_PI)):
        both = (np.mod(b - start_a, _TWO_PI) <= width_a) & (np.mod(b - start_b, _TWO_PI) <= width_b)
        best = np.where(both, np.minimum(best, b), best)
    return best


def _arc_entry(problem: ClimbProblem, target: FloatArray, x: Any, z: Any, psi: Any, side: float) -> Any:
    """The angle [rad] of the tightest turn to the left (side 1) or right (-1) from poses until they first end the
    endpoint task seen from above (the disc of d_min, the heading within the tolerance of psi_T), inf where they
    never do: the first angle of both the arc inside the disc (circle-disc intersection) and the heading window."""
    r, tol = problem.radius, float(problem.heading_tolerance or 0.0)
    # the circle's centre and the polar angle about it of the start point, in (x, -z), where psi is a polar angle
    cx, cy = x - side * r * np.sin(psi), -z + side * r * np.cos(psi)
    polar = psi - side * 0.5 * math.pi
    wx, wy = target[0] - cx, -target[2] - cy
    rho = np.hypot(wx, wy)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = (r * r + rho * rho - problem.d_min**2) / (2.0 * r * rho)
    half = np.arccos(np.clip(k, -1.0, 1.0))
    width = np.where(k <= 1.0, 2.0 * half, -1.0)  # -1: the circle misses the disc
    middle = side * (np.arctan2(wy, wx) - polar)  # the turn angle to the point of the circle nearest the target
    in_disc = middle - half
    in_window = side * (target[3] - psi) - tol
    return _first_of_both(in_disc, width, in_window, 2.0 * tol)


def _straight_entry(problem: ClimbProblem, target: FloatArray, x: Any, z: Any, psi: Any) -> Any:
    """Length [m] flown straight on from poses until they first end the endpoint task seen from above, inf where
    they never do."""
    fx, fz = np.cos(psi), -np.sin(psi)
    along = (target[0] - x) * fx + (target[2] - z) * fz
    chord_sq = problem.d_min**2 - ((target[0] - x) ** 2 + (target[2] - z) ** 2 - along**2)
    half = np.sqrt(np.maximum(chord_sq, 0.0))
    off = np.abs(np.mod(psi - target[3] + math.pi, _TWO_PI) - math.pi)
    hit = (chord_sq >= 0.0) & (along + half >= 0.0) & (off <= float(problem.heading_tolerance or 0.0))
    return np.where(hit, np.maximum(along - half, 0.0), np.inf)


def _first_entries(problem: ClimbProblem, start: FloatArray, target: FloatArray) -> list[tuple[str, FloatArray]]:
    """(word, segments) of the shortest path of each family of one or two segments (S, L, R, LS, RS, LR, RL) into
    the endpoint task's set seen from above, where one enters it: a Dubins word with its last segments 0. The
    second segment's entry is exact (:func:`_straight_entry`, :func:`_arc_entry`), the first arc of two sampled."""
    r = problem.radius
    x, z, psi = float(start[3]), float(start[5]), float(start[2])
    out: list[tuple[str, FloatArray]] = []
    run = float(_straight_entry(problem, target, x, z, psi))
    if math.isfinite(run):
        out.append(("LSL", np.array([0.0, run / r, 0.0])))
    first = np.linspace(0.0, _TWO_PI, _FIRST_ARCS, endpoint=False)
    for side, word in ((1.0, "LRL"), (-1.0, "RLR")):
        turn = float(_arc_entry(problem, target, x, z, psi, side))
        if math.isfinite(turn):
            out.append((word, np.array([turn, 0.0, 0.0])))
        px, pz, heading = _arc(x, z, psi, side, first, r)  # the first arc of two, then straight on
        runs = _straight_entry(problem, target, px, pz, heading) / r
        if np.isfinite(runs).any():
            k = int(np.argmin(first + runs))
            out.append(("LSL" if side > 0 else "RSR", np.array([first[k], runs[k], 0.0])))
        turns = _arc_entry(problem, target, px, pz, heading, -side)  # or an arc the other way
        if np.isfinite(turns).any():
            k = int(np.argmin(first + turns))
            out.append((word, np.array([first[k], turns[k], 0.0])))
    return out


def _entry_words(problem: ClimbProblem, start: FloatArray, target: FloatArray) -> list[tuple[str, str, FloatArray]]:
    """(name, word, segments) of the endpoint task's entry guesses: the best disc pose of each Dubins word
    (``<word>@disc``) and the first entries of one or two segments (``<word>@entry``)."""
    pose = np.array([start[3], start[5], start[2]])
    words = dubins_words(pose, _disc_poses(problem, target), problem.radius)  # (6, K, 3)
    lengths = words.sum(axis=2)
    best = np.argmin(lengths, axis=1)
    out = [(f"{w}@disc", w, words[i, best[i]]) for i, w in enumerate(WORDS) if np.isfinite(lengths[i, best[i]])]
    return out + [(f"{w}@entry", w, segments) for w, segments in _first_entries(problem, start, target)]


def _climbs(problem: ClimbProblem, word: str, segments: FloatArray, height: float) -> list[tuple[str, FloatArray]]:
    """(suffix, segments) of one word's guesses: as it is, and where its constant climb would pass 0.8 theta_max
    also with as many extra full turns of its first arc as make the height up at 0.8 theta_max (``+<n>``)."""
    length = float(segments.sum())
    steepest = math.tan(0.8 * problem.theta_max)
    out = [("", segments)]
    if not problem.level and abs(height) > steepest * length:
        loops = math.ceil((abs(height) / steepest - length) / _TWO_PI)
        out.append((f"+{loops}", segments + np.array([_TWO_PI * loops, 0.0, 0.0])))
    return out


def initial_guesses(problem: ClimbProblem, start: FloatArray, target: FloatArray) -> list[tuple[str, FloatArray]]:
    """(name, x0) initial guesses of one start, each a Dubins path (:func:`_guess_vector`) flown at the constant
    climb that makes up the height: each existing word to the goal pose of :func:`_goal_poses` (``<word>``), for
    the endpoint task also the entry guesses of :func:`_entry_words` (``<word>@disc``, ``<word>@entry``), and of
    each, where that climb would pass 0.8 theta_max, also the word with as many extra full turns of its first arc
    as make the height up at 0.8 theta_max (a spiral, ``+<n>``). The position task solves them all. The endpoint
    task solves the :data:`ENDPOINT_GUESSES` shortest, by max(sqrt(L^2 + h^2), abs(h) / sin(theta_max)) for a
    path of length L and a height h (a guess too steep to climb needs a detour): level, of them all (there the
    length is the guess's time); in 3-D, of the entry guesses, besides every aimed one (a climbing or diving turn
    is tighter, R cos(theta)^2, and a height is made up by detours: the planar length ranks them less well).
    ``start`` is the env state (6,), ``target`` (x, y, z[, psi_T])."""
    pose = np.array([start[3], start[5], start[2]])
    height = (float(target[1]) - float(start[4])) / problem.radius
    words = dubins_words(pose, _goal_poses(problem, start, target), problem.radius)[:, 0, :]
    aimed = [(word, word, segments) for word, segments in zip(WORDS, words) if np.isfinite(segments).all()]
    entries = _entry_words(problem, start, target) if problem.heading_tolerance is not None else []
    least = abs(height) / math.sin(problem.theta_max)

    def climbs(plans: list[tuple[str, str, FloatArray]]) -> list[tuple[str, str, FloatArray]]:
        return [(n + suffix, w, s) for n, w, plain in plans for suffix, s in _climbs(problem, w, plain, height)]

    def shortest(guesses: list[tuple[str, str, FloatArray]]) -> list[tuple[str, str, FloatArray]]:
        ranked = sorted(guesses, key=lambda guess: max(math.hypot(float(guess[2].sum()), height), least))
        return ranked[:ENDPOINT_GUESSES]

    if problem.level and entries:
        chosen = shortest(climbs(aimed + entries))
    else:
        chosen = climbs(aimed) + shortest(climbs(entries))
    return [(name, _guess_vector(problem, start, target, word, segments)) for name, word, segments in chosen]


def _guess_vector(
    problem: ClimbProblem, start: FloatArray, target: FloatArray, word: str, segments: FloatArray
) -> FloatArray:
    """The NLP's x0 along one word's path (``segments`` in units of R): states at N + 1 points evenly spaced along
    it, the height made up at a constant theta, a_h from the heading's changes, a_v = 0."""
    r, n = problem.radius, problem.intervals
    pose = np.array([start[3], start[5], start[2]])
    points = dubins_path_points(pose, word, segments, r, samples=n + 1)
    length = max(float(segments.sum()), 1e-3)
    height = (float(target[1]) - float(start[4])) / r
    limit = 0.95 * problem.theta_max
    theta = 0.0 if problem.level else float(np.clip(math.atan2(height, length), -limit, limit))
    tau = length / math.cos(theta)
    psi = np.unwrap(points[:, 2])
    psi += float(start[2]) - psi[0]
    x, z = (points[:, 0] - target[0]) / r, (points[:, 1] - target[2]) / r
    a_h = np.clip(-np.diff(psi) / (tau / n) * math.cos(theta), -1.0, 1.0)
    if problem.level:
        states = np.column_stack([psi, x, z])
        controls = a_h[:, None]
    else:
        y = (float(start[4]) - float(target[1])) / r + height * np.linspace(0.0, 1.0, n + 1)
        states = np.column_stack([np.full(n + 1, theta), psi, x, y, z])
        controls = np.column_stack([a_h, np.zeros(n)])
    return np.concatenate([states.ravel(), controls.ravel(), [tau]])


def _relative(problem: ClimbProblem, state: FloatArray, target: FloatArray) -> FloatArray:
    """The NLP's start parameter: (psi, X, Z) or (theta, psi, X, Y, Z), positions relative to the target in R."""
    r = problem.radius
    x, y, z = (state[3] - target[0]) / r, (state[4] - target[1]) / r, (state[5] - target[2]) / r
    if problem.level:
        return np.array([state[2], x, z])
    return np.array([state[1], state[2], x, y, z])


def solve_reference(problem: ClimbProblem, start: npt.ArrayLike, target: npt.ArrayLike) -> ReferenceSolution:
    """The minimum time from ``start`` (the env's (6,) state, v = problem.speed) to the success set around
    ``target`` ((x, y, z) or (x, y, z, psi_T); the planar tasks' (x, z[, psi_T]) with ``level``): the best of
    :func:`initial_guesses`, each solved by IPOPT."""
    state = np.asarray(start, dtype=np.float64)
    goal = _target_xyz(problem, target, state)
    if state.shape != (6,) or not np.isfinite(state).all():
        raise ValueError(f"start must be a finite (6,) state (v, theta, psi_c, x, y, z), got shape {state.shape}")
    solver = solver_for(problem)
    lbx, ubx, lbg, ubg = _bounds(problem)
    p = np.concatenate([_relative(problem, state, goal), [goal[3] if goal.size > 3 else 0.0]])
    best: Optional[tuple[float, FloatArray, str]] = None
    converged, guesses = 0, initial_guesses(problem, state, goal)
    for name, x0 in guesses:
        out = solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        if not solver.stats()["success"]:
            continue
        converged += 1
        x = np.asarray(out["x"]).ravel()
        if best is None or x[-1] < best[0]:
            best = (float(x[-1]), x, name)
    if best is None:
        return ReferenceSolution(math.inf, np.empty((0, 6)), np.empty((0, 2)), "", 0, len(guesses))
    solved, x = _refined(problem, best[1], p)
    path, controls = _unpack(solved, x, goal)
    return ReferenceSolution(float(x[-1]) * problem.time_unit, path, controls, best[2], converged, len(guesses))


def _refined(problem: ClimbProblem, x: FloatArray, p: FloatArray) -> tuple[ClimbProblem, FloatArray]:
    """The problem on ``problem.refine`` times its intervals and its solution from ``x`` (:func:`_resampled`), or
    ``problem`` and ``x`` where refine is 1 or that solve does not converge."""
    if problem.refine == 1:
        return problem, x
    fine = dataclasses.replace(problem, intervals=problem.intervals * problem.refine, refine=1)
    solver = solver_for(fine, polish=True)
    lbx, ubx, lbg, ubg = _bounds(fine)
    out = solver(x0=_resampled(problem, x, fine.intervals), p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    if not solver.stats()["success"]:
        return problem, x
    return fine, np.asarray(out["x"]).ravel()


def _resampled(problem: ClimbProblem, x: FloatArray, intervals: int) -> FloatArray:
    """A solution ``x`` of ``problem``'s NLP on ``intervals`` intervals (a multiple of its own): the states
    interpolated linearly in time, each interval's controls held over the intervals it splits into."""
    nx, nu, n = (3, 1, problem.intervals) if problem.level else (5, 2, problem.intervals)
    states = x[: nx * (n + 1)].reshape(n + 1, nx)
    controls = x[nx * (n + 1) : -1].reshape(n, nu)
    coarse, fine = np.linspace(0.0, 1.0, n + 1), np.linspace(0.0, 1.0, intervals + 1)
    resampled = np.column_stack([np.interp(fine, coarse, column) for column in states.T])
    held = controls[np.arange(intervals) * n // intervals]
    return np.concatenate([resampled.ravel(), held.ravel(), x[-1:]])


def _target_xyz(problem: ClimbProblem, target: npt.ArrayLike, state: FloatArray) -> FloatArray:
    """(x, y, z[, psi_T]) of a target; a planar target (x, z[, psi_T]) of a ``level`` problem gets the start's y."""
    t = np.asarray(target, dtype=np.float64).ravel()
    width = 3 if problem.heading_tolerance is None else 4
    if problem.level and t.size == width - 1:
        t = np.concatenate([[t[0], state[4] if state.shape == (6,) else 0.0], t[1:]])
    if t.size != width or not np.isfinite(t).all():
        raise ValueError(f"target must be {width} finite numbers (x, y, z{', psi_T' if width == 4 else ''}), got {t}")
    return t


def _unpack(problem: ClimbProblem, x: FloatArray, target: FloatArray) -> tuple[FloatArray, FloatArray]:
    nx, nu, n = (3, 1, problem.intervals) if problem.level else (5, 2, problem.intervals)
    states = x[: nx * (n + 1)].reshape(n + 1, nx)
    controls = x[nx * (n + 1) : -1].reshape(n, nu)
    r = problem.radius
    path = np.zeros((n + 1, 6))
    path[:, 0] = problem.speed
    if problem.level:
        path[:, 2], path[:, 3], path[:, 4], path[:, 5] = states[:, 0], states[:, 1], 0.0, states[:, 2]
        path[:, 4] = target[1]
        path[:, 3] = states[:, 1] * r + target[0]
        path[:, 5] = states[:, 2] * r + target[2]
        return path, np.column_stack([controls[:, 0], np.zeros(n)])
    path[:, 1], path[:, 2] = states[:, 0], states[:, 1]
    path[:, 3:6] = states[:, 2:5] * r + target[:3]
    return path, controls


def reference_time(problem: ClimbProblem, start: npt.ArrayLike, target: npt.ArrayLike) -> float:
    """:func:`solve_reference`'s time [s] alone."""
    return solve_reference(problem, start, target).time


def dubins_airplane_time(problem: ClimbProblem, start: npt.ArrayLike, target: npt.ArrayLike) -> float:
    """The Dubins airplane's minimum time [s] from ``start`` (6,) to the pose ``target`` (x, y, z, psi_T), low-altitude
    case (Chitsaz and LaValle 2007; Owen, Beard and McLain 2014): horizontal turn radius at least R, constant
    speed v along the 3-D path, flight-path angle free up to theta_max. The horizontal path is the shortest Dubins
    path of length L (``ddpg_uav.sim.dubins``) and the height h is made up at the constant angle atan(h / L), so
    T = sqrt(L^2 + h^2) / v, valid when abs(h) <= L tan(theta_max) (else the case needs a spiral: ValueError).
    It is the optimum of :class:`ClimbProblem` with ``radius_floor`` as nv_max grows and d_min and the
    tolerance shrink (theta then jumps, and the target is a pose)."""
    from ddpg_uav.sim.dubins import shortest_dubins

    s, t = np.asarray(start, dtype=np.float64), np.asarray(target, dtype=np.float64)
    length = float(shortest_dubins([s[3], s[5], s[2]], [t[0], t[2], t[3]], problem.radius).length[0])
    height = float(t[1] - s[4])
    if abs(height) > length * math.tan(problem.theta_max):
        raise ValueError(f"height {height:.1f} m is not the low-altitude case over a {length:.1f} m Dubins path")
    return math.hypot(length, height) / problem.speed


def start_key(task: str, start: npt.ArrayLike, target: npt.ArrayLike) -> str:
    """The cache key of one start: the task and the start state and target rounded to mm and micro-radians."""
    values = [*np.asarray(start, dtype=np.float64).ravel(), *np.asarray(target, dtype=np.float64).ravel()]
    return task + ":" + ",".join(f"{v:.6f}" for v in values)


class ReferenceCache:
    """Reference times by :func:`start_key`, kept in a JSON file (``results/climb/reference_cache.json``), so that a
    report does not solve a start again; the problem each task was solved for is kept beside the times, and a cache
    of another problem is refused."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        data: dict[str, Any] = json.loads(self.path.read_text()) if self.path.exists() else {}
        self.problems: dict[str, dict[str, Any]] = dict(data.get("problems", {}))
        self.times: dict[str, float] = {k: float(v) for k, v in data.get("times", {}).items()}

    def check(self, task: str, problem: ClimbProblem) -> None:
        """ValueError if this cache holds ``task`` for another problem; else ``task`` is now of ``problem``."""
        described = asdict(problem)
        known = self.problems.setdefault(task, described)
        if known != described:
            raise ValueError(f"the reference cache {self.path} holds task {task!r} for another problem: {known}")

    def time(self, task: str, problem: ClimbProblem, start: npt.ArrayLike, target: npt.ArrayLike) -> float:
        """The cached time of a start, else solved (and cached)."""
        self.check(task, problem)
        key = start_key(task, start, target)
        if key not in self.times:
            self.times[key] = reference_time(problem, start, target)
        return self.times[key]

    def save(self) -> None:
        from ddpg_uav.files import atomic_write

        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(self.path, json.dumps({"problems": self.problems, "times": self.times}, indent=1) + "\n")
