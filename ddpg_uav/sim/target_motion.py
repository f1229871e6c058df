"""The target aircraft of the moving-target tasks: level flight at a constant speed, its heading as a motion says.

One target is one row of :data:`TARGET_COLUMNS` (a (N, 10) float64 array for N targets, kept by the env as its
``target``, so that the env's state dict saves it whole):

    0 x, 1 z          position [m] (x north, z east), at the height of our aircraft
    2 psi             heading psi_T [rad] (counter-clockwise seen from above, 0 north; integrated, not wrapped)
    3 speed           v_T [m/s], constant
    4 motion          0 straight, 1 turn, 2 weave, 3 evade (:data:`MOTIONS`)
    5 rate            turn: the constant rate [rad/s]; evade: the rate of the current decision (0 straight)
    6 amplitude       weave: a [rad]
    7 omega           weave: 2 pi / P [rad/s]
    8 phase           weave: the phase at t = 0 [rad]
    9 mean_heading    weave: psi_mean [rad], psi_T(t) = psi_mean + a sin(omega t + phase)

Each decision holds one turn rate over dt and moves the target along that arc exactly (:func:`arc_step`): the
``straight`` and ``turn`` targets therefore follow their closed-form paths (:func:`constant_rate_pose`) to
rounding, whatever dt. The ``weave``'s heading is exact at every decision (the rate of a decision is the heading
change over it divided by dt), its position between decisions follows that mean rate's arc. The ``evade`` target
looks at us at the start of each decision (:func:`evade_rates`). Nothing here draws random numbers.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
import numpy.typing as npt

__all__ = [
    "TARGET_COLUMNS",
    "MOTIONS",
    "X",
    "Z",
    "PSI",
    "SPEED",
    "MOTION",
    "RATE",
    "AMPLITUDE",
    "OMEGA",
    "PHASE",
    "MEAN_HEADING",
    "STRAIGHT",
    "TURN",
    "WEAVE",
    "EVADE",
    "arc_step",
    "constant_rate_pose",
    "weave_heading",
    "evade_rates",
    "advance_targets",
]

FloatArray = npt.NDArray[np.float64]

TARGET_COLUMNS: Final[tuple[str, ...]] = (
    "x",
    "z",
    "psi",
    "speed",
    "motion",
    "rate",
    "amplitude",
    "omega",
    "phase",
    "mean_heading",
)
X, Z, PSI, SPEED, MOTION, RATE, AMPLITUDE, OMEGA, PHASE, MEAN_HEADING = range(10)
MOTIONS: Final[tuple[str, ...]] = ("straight", "turn", "weave", "evade")
"""The codes of the ``motion`` column, in order (``mixed`` is a draw among them, not a motion)."""
STRAIGHT, TURN, WEAVE, EVADE = range(4)


def arc_step(
    x: FloatArray, z: FloatArray, psi: FloatArray, speed: FloatArray, rate: FloatArray, duration: float | FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(x, z, psi) after ``duration`` [s] at constant speed and turn rate, in closed form.

    The chord of an arc of angle D = rate * duration has length v duration sinc(D / 2) and points along
    psi + D / 2; in (x north, z east) with dx/dt = v cos psi and dz/dt = -v sin psi that is
    x' = x + v T sinc(D/2) cos(psi + D/2), z' = z - v T sinc(D/2) sin(psi + D/2), psi' = psi + D (a straight line
    for rate 0, with no division by the rate).
    """
    turn = np.multiply(rate, duration)
    half = 0.5 * turn
    chord = np.multiply(speed, duration) * np.sinc(half / math.pi)  # numpy's sinc is sin(pi u) / (pi u)
    middle = psi + half
    return x + chord * np.cos(middle), z - chord * np.sin(middle), psi + turn


def constant_rate_pose(
    x: FloatArray, z: FloatArray, psi: FloatArray, speed: FloatArray, rate: FloatArray, t: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The pose (x, z, psi) at time ``t`` of a target that started at (x, z, psi) and flies at a constant speed
    and rate (the ``straight`` and ``turn`` motions): :func:`arc_step` over t, all arguments broadcast."""
    return arc_step(
        np.asarray(x, np.float64),
        np.asarray(z, np.float64),
        np.asarray(psi, np.float64),
        np.asarray(speed, np.float64),
        np.asarray(rate, np.float64),
        np.asarray(t, np.float64),
    )


def weave_heading(rows: FloatArray, t: float | FloatArray) -> FloatArray:
    """psi_T(t) = psi_mean + a sin(omega t + phase) of ``weave`` rows (any rows: the columns are read as they are)."""
    return rows[:, MEAN_HEADING] + rows[:, AMPLITUDE] * np.sin(rows[:, OMEGA] * t + rows[:, PHASE])


def evade_rates(
    rows: FloatArray, our_x: FloatArray, our_z: FloatArray, full_rate: FloatArray, evade_range: float
) -> FloatArray:
    """The turn rate of each ``evade`` target for the coming decision [rad/s].

    We are in its rear hemisphere when (p_us - p_T) . u_T <= 0 (u_T = (cos psi_T, -sin psi_T), its forward unit
    vector) and within ``evade_range`` when abs(p_us - p_T) <= evade_range. There it turns at ``full_rate``
    (g target_na_max / v_T) away from our side: right (rate < 0) when we are on its left,
    (p_us - p_T) . (-sin psi_T, -cos psi_T) > 0, else left; a turn once begun keeps its direction while we stay
    there (so the tail swings past us instead of dithering about dead astern). Elsewhere: 0, straight on.
    """
    dx, dz = our_x - rows[:, X], our_z - rows[:, Z]
    sin_p, cos_p = np.sin(rows[:, PSI]), np.cos(rows[:, PSI])
    behind = dx * cos_p - dz * sin_p <= 0.0
    near = dx * dx + dz * dz <= evade_range * evade_range
    left_of_it = -dx * sin_p - dz * cos_p > 0.0
    fresh = np.where(left_of_it, -full_rate, full_rate)
    turning = rows[:, RATE] != 0.0
    rate = np.where(turning, np.sign(rows[:, RATE]) * full_rate, fresh)
    return np.where(behind & near, rate, 0.0)


def advance_targets(
    rows: FloatArray,
    t: FloatArray,
    dt: float,
    our_x: FloatArray,
    our_z: FloatArray,
    g: float,
    target_na_max: float,
    evade_range: float,
) -> None:
    """In place: every target one decision on, from time ``t`` [s] (each row's own episode time) to t + dt.

    Each motion's rate for the decision: straight 0, turn its constant rate, weave (psi_T(t + dt) - psi_T) / dt
    (its heading lands exactly on :func:`weave_heading`), evade :func:`evade_rates` from where we are now
    (``our_x``, ``our_z``), stored in the ``rate`` column; then the arc of that rate (:func:`arc_step`).
    """
    motion = rows[:, MOTION]
    rate = np.where(motion == TURN, rows[:, RATE], 0.0)
    weave = motion == WEAVE
    if weave.any():
        ahead = weave_heading(rows, t + dt)
        rate = np.where(weave, (ahead - rows[:, PSI]) / dt, rate)
    evade = motion == EVADE
    if evade.any():
        full = g * target_na_max / rows[:, SPEED]
        evading = evade_rates(rows, our_x, our_z, full, evade_range)
        rows[:, RATE] = np.where(evade, evading, rows[:, RATE])
        rate = np.where(evade, evading, rate)
    x, z, psi = arc_step(rows[:, X], rows[:, Z], rows[:, PSI], rows[:, SPEED], rate, dt)
    if weave.any():
        psi = np.where(weave, ahead, psi)  # exact, not psi + rate dt's rounding
    rows[:, X], rows[:, Z], rows[:, PSI] = x, z, psi
