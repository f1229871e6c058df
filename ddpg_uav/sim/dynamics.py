"""The paper's 3-DoF point-mass flight model, eqs. (3)-(5), vectorised over N aircraft in pure NumPy.

State columns (paper section 2.2, same order everywhere in this package):

    0 v      speed                      [m/s]
    1 theta  flight-path (track tilt)   [rad]
    2 psi_c  track (heading) angle      [rad]  0 = north, grows counter-clockwise seen from above
    3 x      north                      [m]
    4 y      up                         [m]
    5 z      east                       [m]

Control columns: (N_x, N_y, gamma_c) = tangential overload, normal overload, bank (velocity roll) angle [rad].

Public API (used by the envs, the tests and outside checks): :func:`derivatives` (eq. 3), :func:`rk4_step`
(classical RK4 with the control held over the step), :func:`controls_from_action` (eq. 5 and the coordinated
level turn used instead, see there) and :data:`G`.

The environments call the lower-level :func:`rk4_inplace` on a structure-of-arrays (6, N) state with a
preallocated work buffer from :func:`rk4_workspace`, and get the control terms of eq. (3) straight from the
action with :func:`control_terms`; these are the same arithmetic as the public functions, without the
(N, 6) <-> (6, N) copies and temporaries that would otherwise dominate the cost of an env step.
"""

from __future__ import annotations

from enum import Enum
from typing import Final

import numpy as np
import numpy.typing as npt

__all__ = [
    "G",
    "STATE_DIM",
    "CONTROL_DIM",
    "derivatives",
    "rk4_step",
    "controls_from_action",
    "control_terms",
    "rk4_workspace",
    "rk4_inplace",
    "rk4_level_inplace",
]

G: Final[float] = 9.81
"""Gravitational acceleration [m/s^2] (the paper's g in eq. 3)."""

STATE_DIM: Final[int] = 6
CONTROL_DIM: Final[int] = 3
_WORK_ROWS: Final[int] = 4 * STATE_DIM + 3 + 5  # k1..k4, the RK4 stage (v, theta, psi), 5 scratch rows

FloatArray = npt.NDArray[np.float64]


def _mode_value(mode: str | Enum) -> str:
    """Accept the TurnModel enum (a str Enum) or its string value; reject anything else by name."""
    value = mode.value if isinstance(mode, Enum) else mode
    if value not in ("coordinated", "paper"):
        raise ValueError(f"mode must be 'coordinated' or 'paper', got {mode!r}")
    return str(value)


def _as_batch(array: npt.ArrayLike, name: str, width: int) -> FloatArray:
    out = np.asarray(array, dtype=np.float64)
    if out.ndim != 2 or out.shape[1] != width:
        raise ValueError(f"{name} must have shape (N, {width}), got {out.shape}")
    return out


def _derivatives_soa(
    vtp: FloatArray,
    g_nx: float | FloatArray | None,
    g_ny_cos: float | FloatArray,
    neg_g_ny_sin: float | FloatArray,
    g: float,
    k: FloatArray,
    scratch: FloatArray,
) -> None:
    """Eq. (3) on structure-of-arrays rows ``vtp`` = (v, theta, psi_c), (3, N), written into ``k`` (6, N).

    One ufunc call per term and no temporaries. The control enters only through three per-aircraft
    constants, precomputed once per step (the control is held over the step): ``g_nx = g N_x`` (``None``
    when N_x = 0, which both turn models use), ``g_ny_cos = g N_y cos(gamma_c)`` and
    ``neg_g_ny_sin = -g N_y sin(gamma_c)``. sin and cos of (theta, psi_c) are taken in one call each on the
    two adjacent rows: the transcendental calls are most of the cost.
    """
    v = vtp[0]
    sines, cosines, v_cos = scratch[0:2], scratch[2:4], scratch[4]
    np.sin(vtp[1:3], out=sines)
    np.cos(vtp[1:3], out=cosines)
    sin_t, sin_p = sines
    cos_t, cos_p = cosines
    # dv/dt = (N_x - sin theta) g
    np.multiply(sin_t, -g, out=k[0])
    if g_nx is not None:
        np.add(k[0], g_nx, out=k[0])
    # dtheta/dt = (N_y cos gamma_c - cos theta) g / v
    np.multiply(cos_t, -g, out=k[1])
    np.add(k[1], g_ny_cos, out=k[1])
    np.divide(k[1], v, out=k[1])
    # dpsi_c/dt = -N_y g sin gamma_c / (v cos theta)
    np.multiply(v, cos_t, out=v_cos)
    np.divide(neg_g_ny_sin, v_cos, out=k[2])
    # dx/dt = v cos theta cos psi_c ; dy/dt = v sin theta ; dz/dt = -v cos theta sin psi_c
    np.multiply(v_cos, cos_p, out=k[3])
    np.multiply(v, sin_t, out=k[4])
    np.multiply(v_cos, sin_p, out=k[5])
    np.negative(k[5], out=k[5])


def _terms_from_controls(control: FloatArray, g: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    nx, ny, gamma = control[:, 0], control[:, 1], control[:, 2]
    return g * nx, g * ny * np.cos(gamma), -g * ny * np.sin(gamma)


def derivatives(state: npt.ArrayLike, control: npt.ArrayLike, g: float = G) -> FloatArray:
    """Right-hand side of eq. (3) for a batch of aircraft.

    Args:
        state: (N, 6) columns (v, theta, psi_c, x, y, z) in m/s, rad, rad, m, m, m.
        control: (N, 3) columns (N_x, N_y, gamma_c), gamma_c in rad.
        g: gravitational acceleration [m/s^2].

    Returns:
        (N, 6) time derivatives (dv/dt, dtheta/dt, dpsi_c/dt, dx/dt, dy/dt, dz/dt).

    Raises:
        ValueError: if the shapes are wrong or N differs between ``state`` and ``control``.
    """
    s = _as_batch(state, "state", STATE_DIM)
    c = _as_batch(control, "control", CONTROL_DIM)
    if s.shape[0] != c.shape[0]:
        raise ValueError(f"state and control must have the same N, got {s.shape[0]} and {c.shape[0]}")
    n = s.shape[0]
    soa = np.ascontiguousarray(s.T)
    k = np.empty((STATE_DIM, n))
    g_nx, g_ny_cos, neg_g_ny_sin = _terms_from_controls(c, g)
    _derivatives_soa(soa[:3], g_nx, g_ny_cos, neg_g_ny_sin, g, k, np.empty((5, n)))
    return np.ascontiguousarray(k.T)


def rk4_workspace(num_aircraft: int) -> FloatArray:
    """Preallocated scratch buffer for :func:`rk4_inplace` (reused every step so the integrator allocates nothing)."""
    if isinstance(num_aircraft, bool) or not isinstance(num_aircraft, (int, np.integer)) or num_aircraft < 1:
        raise ValueError(f"num_aircraft must be an integer >= 1, got {num_aircraft!r}")
    return np.empty((_WORK_ROWS, int(num_aircraft)))


def rk4_inplace(
    state: FloatArray,
    g_nx: float | FloatArray | None,
    g_ny_cos: float | FloatArray,
    neg_g_ny_sin: float | FloatArray,
    dt: float,
    substeps: int,
    g: float,
    work: FloatArray,
) -> None:
    """Advance a structure-of-arrays state (6, N) by ``dt`` with classical RK4, in place.

    Classical fourth-order Runge-Kutta (k1..k4 with weights 1/6, 1/3, 1/3, 1/6), the control held constant
    over the step (zero-order hold: the agent decides every ``dt``), split into ``substeps`` equal sub-steps.
    Positions do not appear on the right-hand side of eq. (3), so the intermediate stages only need
    (v, theta, psi_c); x, y, z are integrated with the same weights.

    Args:
        state: (6, N) C-contiguous float64, rows (v, theta, psi_c, x, y, z); updated in place.
        g_nx, g_ny_cos, neg_g_ny_sin: control terms of eq. (3), see :func:`control_terms`.
        dt: step [s], > 0. substeps: number of RK4 sub-steps, >= 1.
        g: gravitational acceleration. work: buffer from :func:`rk4_workspace` with the same N.
    """
    k1, k2, k3, k4 = work[0:6], work[6:12], work[12:18], work[18:24]
    stage = work[24:27]
    scratch = work[27:32]
    h = dt / substeps
    for _ in range(substeps):
        _derivatives_soa(state[:3], g_nx, g_ny_cos, neg_g_ny_sin, g, k1, scratch)
        np.multiply(k1[:3], 0.5 * h, out=stage)
        np.add(stage, state[:3], out=stage)
        _derivatives_soa(stage, g_nx, g_ny_cos, neg_g_ny_sin, g, k2, scratch)
        np.multiply(k2[:3], 0.5 * h, out=stage)
        np.add(stage, state[:3], out=stage)
        _derivatives_soa(stage, g_nx, g_ny_cos, neg_g_ny_sin, g, k3, scratch)
        np.multiply(k3[:3], h, out=stage)
        np.add(stage, state[:3], out=stage)
        _derivatives_soa(stage, g_nx, g_ny_cos, neg_g_ny_sin, g, k4, scratch)
        # state += h/6 (k1 + 2 k2 + 2 k3 + k4), as whole-block ops on (6, N)
        np.add(k2, k3, out=k2)
        np.multiply(k2, 2.0, out=k2)
        np.add(k2, k1, out=k2)
        np.add(k2, k4, out=k2)
        np.multiply(k2, h / 6.0, out=k2)
        np.add(state, k2, out=state)


def _check_step_args(dt: float, substeps: int) -> None:
    if (
        isinstance(dt, bool)
        or not isinstance(dt, (int, float, np.floating, np.integer))
        or not (np.isfinite(dt) and dt > 0)
    ):
        raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")


def rk4_step(state: npt.ArrayLike, control: npt.ArrayLike, dt: float, substeps: int = 1, g: float = G) -> FloatArray:
    """One decision step of eq. (3): classical RK4 with the control held over ``dt``, in ``substeps`` sub-steps.

    Args:
        state: (N, 6) columns (v, theta, psi_c, x, y, z).
        control: (N, 3) columns (N_x, N_y, gamma_c), held constant over the step.
        dt: step length [s], > 0.
        substeps: equal RK4 sub-steps per ``dt``, >= 1.
        g: gravitational acceleration [m/s^2].

    Returns:
        The new (N, 6) state (the input is not modified). psi_c is integrated, not wrapped.

    Raises:
        ValueError: on wrong shapes, mismatched N, dt <= 0 or substeps < 1.
    """
    _check_step_args(dt, substeps)
    s = _as_batch(state, "state", STATE_DIM)
    c = _as_batch(control, "control", CONTROL_DIM)
    if s.shape[0] != c.shape[0]:
        raise ValueError(f"state and control must have the same N, got {s.shape[0]} and {c.shape[0]}")
    soa = np.array(s.T, order="C")  # always a copy (for N = 1 the transpose is already contiguous)
    g_nx, g_ny_cos, neg_g_ny_sin = _terms_from_controls(c, g)
    rk4_inplace(soa, g_nx, g_ny_cos, neg_g_ny_sin, float(dt), int(substeps), g, rk4_workspace(s.shape[0]))
    return np.ascontiguousarray(soa.T)


def controls_from_action(na: npt.ArrayLike, mode: str | Enum = "coordinated") -> FloatArray:
    """Map the lateral overload action N_a (eq. 4) to the controls (N_x, N_y, gamma_c) of eq. (3).

    ``"paper"`` is eq. (5) as printed: N_x = 0, N_y = |N_a|, gamma_c = 0 for N_a >= 0 and pi (180 deg) otherwise.
    With gamma_c in {0, pi}, sin(gamma_c) = 0, so eq. (3) gives dpsi_c/dt = 0 for every N_a: the aircraft only
    pitches (up for N_a > 1, down otherwise) and can never turn towards a target off its nose (PAPER-NOTES
    item 1). It is kept so users can see that, and selectable as ``TurnModel.PAPER`` in the envs.

    ``"coordinated"`` (the default, and what the paper's horizontal-plane tasks need) is the coordinated level
    turn: N_x = 0, N_y = sqrt(1 + N_a^2), gamma_c = atan(N_a). Then N_y cos(gamma_c) = 1 = cos(0), so theta
    stays 0 and v stays constant, and dpsi_c/dt = -g N_a / v: N_a is the horizontal (lateral) overload, a
    circle of radius v^2 / (g |N_a|); N_a > 0 is a right turn (psi_c decreases, team sign convention).

    Args:
        na: (N,) lateral overloads (unitless, in g).
        mode: ``"coordinated"`` or ``"paper"`` (or the ``TurnModel`` enum).

    Returns:
        (N, 3) controls (N_x, N_y, gamma_c).

    Raises:
        ValueError: if ``na`` is not one-dimensional or ``mode`` is unknown.
    """
    m = _mode_value(mode)
    a = np.asarray(na, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"na must have shape (N,), got {a.shape}")
    out = np.zeros((a.shape[0], CONTROL_DIM))
    if m == "coordinated":
        out[:, 1] = np.sqrt(1.0 + a * a)
        out[:, 2] = np.arctan(a)
    else:
        out[:, 1] = np.abs(a)
        out[:, 2] = np.where(a >= 0.0, 0.0, np.pi)
    return out


def control_terms(
    na: FloatArray, mode: str | Enum, g: float = G
) -> tuple[None, float | FloatArray, float | FloatArray]:
    """The control terms of eq. (3) for :func:`rk4_inplace`, straight from N_a, exactly.

    Algebraically identical to ``controls_from_action`` followed by (g N_x, g N_y cos gamma_c,
    -g N_y sin gamma_c), but without the trigonometry and its rounding:

    - coordinated: N_y cos(atan N_a) = 1 and N_y sin(atan N_a) = N_a, so the terms are (None, g, -g N_a)
      and theta stays exactly 0 (not 1e-16 per step) in level flight;
    - paper: N_y cos gamma_c = N_a (|N_a| times +-1) and N_y sin gamma_c = 0 exactly (np.sin(pi) would give
      1.2e-16, and dpsi_c/dt = 0/(v cos theta) stays finite as long as cos theta != 0).

    N_x = 0 in both models, returned as ``None`` so the integrator skips the term.
    """
    m = _mode_value(mode)
    if m == "coordinated":
        return None, g, -g * na
    return None, g * na, 0.0


def rk4_level_inplace(
    state: FloatArray, neg_g_ny_sin: float | FloatArray, dt: float, substeps: int, work: FloatArray
) -> None:
    """:func:`rk4_inplace` specialised to coordinated level flight; bit-for-bit the same result, ~3x cheaper.

    Valid when theta == 0 exactly for every aircraft, N_x = 0 and N_y cos(gamma_c) = 1 (the coordinated turn
    model, whose ``control_terms`` give exactly that). Then eq. (3) has sin(theta) = 0, cos(theta) = 1 in
    IEEE arithmetic, so dv/dt = dtheta/dt = dy/dt = 0 at every RK4 stage, v never changes and
    dpsi_c/dt = -g N_a / v is the same at all four stages. Stages 2 and 3 then sit at the same heading, so the
    step needs sin/cos at 3 headings instead of sin/cos of theta and psi at 4 stages (6 instead of 16
    transcendental calls, which dominate the cost). Every remaining floating-point operation is the one
    :func:`rk4_inplace` performs, in the same order, so the two agree exactly (tested); theta stays exactly 0.

    Args:
        state: (6, N) C-contiguous float64, rows (v, theta, psi_c, x, y, z), theta all zero; updated in place.
        neg_g_ny_sin: -g N_y sin(gamma_c) = -g N_a, scalar or (N,).
        dt, substeps: as :func:`rk4_inplace`. work: buffer from :func:`rk4_workspace` with the same N.
    """
    n = state.shape[1]
    angles = work[0:3]  # psi_c at stage 1, stages 2 = 3, stage 4
    rates = work[3:9].reshape(2, 3, n)  # (dx/dt, dz/dt) at those three headings
    omega, acc_psi = work[9], work[10]
    acc_xz = work[11:13]
    v, psi = state[0], state[2]
    h = dt / substeps
    # rk4_inplace: v_cos = v * cos(0) = v exactly, so k_psi = neg_g_ny_sin / v at every stage
    np.divide(neg_g_ny_sin, v, out=omega)
    for _ in range(substeps):
        np.copyto(angles[0], psi)
        np.multiply(omega, 0.5 * h, out=angles[1])
        np.add(angles[1], psi, out=angles[1])
        np.multiply(omega, h, out=angles[2])
        np.add(angles[2], psi, out=angles[2])
        np.cos(angles, out=rates[0])
        np.sin(angles, out=rates[1])
        np.multiply(rates, v, out=rates)  # v cos(theta) cos(psi), v cos(theta) sin(psi) with cos(theta) = 1
        np.negative(rates[1], out=rates[1])  # dz/dt = -v cos(theta) sin(psi)
        # (k2 + k3) * 2 + k1 + k4, times h/6, in rk4_inplace's order; k2 = k3
        np.add(rates[:, 1], rates[:, 1], out=acc_xz)
        np.multiply(acc_xz, 2.0, out=acc_xz)
        np.add(acc_xz, rates[:, 0], out=acc_xz)
        np.add(acc_xz, rates[:, 2], out=acc_xz)
        np.multiply(acc_xz, h / 6.0, out=acc_xz)
        np.add(state[3], acc_xz[0], out=state[3])
        np.add(state[5], acc_xz[1], out=state[5])
        np.add(omega, omega, out=acc_psi)
        np.multiply(acc_psi, 2.0, out=acc_psi)
        np.add(acc_psi, omega, out=acc_psi)
        np.add(acc_psi, omega, out=acc_psi)
        np.multiply(acc_psi, h / 6.0, out=acc_psi)
        np.add(psi, acc_psi, out=psi)
