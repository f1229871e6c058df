"""Eq. (3) with the climb free, at constant speed: the model of the 3-D tasks (issue 47), vectorised NumPy RK4.

The planar tasks hold theta = 0 (the coordinated level turn, ``ddpg_uav.sim.dynamics.controls_from_action``).
Here a two-dimensional action a = (a_h, a_v) in [-1, 1]^2 sets the two components of the normal overload
(:func:`climb_controls`):

    N_x              = sin(theta)                  tangential overload that holds the speed: dv/dt = 0
    N_y sin(gamma_c) = a_h na_max                  the planar tasks' lateral overload N_a (> 0 turns right)
    N_y cos(gamma_c) = cos(theta) + a_v nv_max     a_v = 0 holds theta; > 0 pitches the path up

Put into eq. (3) (:func:`climb_derivatives`) this is

    dv/dt = 0,  dtheta/dt = g nv_max a_v / v,  dpsi_c/dt = -g na_max a_h / (v cos theta),
    dx/dt = v cos theta cos psi_c,  dy/dt = v sin theta,  dz/dt = -v cos theta sin psi_c,

with abs(theta) <= theta_max kept by cutting a_v (:func:`pitch_command_bounds`). From level flight with a_v = 0
every operation of the integrator (:func:`climb_rk4_inplace`) is the one ``dynamics.rk4_inplace`` performs for the
coordinated turn, in the same order, so the planar flight comes out bit for bit (tests/test_climb_model.py).

State columns are eq. (3)'s, as in ``dynamics``: (v, theta, psi_c, x, y, z); the integrator works on the
structure-of-arrays (6, N) layout, the public :func:`climb_rk4_step` on (N, 6) rows.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt

from ddpg_uav.sim.dynamics import STATE_DIM, G

__all__ = [
    "climb_controls",
    "pitch_command_bounds",
    "climb_derivatives",
    "climb_workspace",
    "climb_rk4_inplace",
    "climb_rk4_step",
]

FloatArray = npt.NDArray[np.float64]
_WORK_ROWS: Final[int] = 4 * STATE_DIM + 3 + 5  # k1..k4, the RK4 stage (v, theta, psi), 5 scratch rows


def _column(name: str, value: npt.ArrayLike) -> FloatArray:
    array = np.asarray(value, dtype=np.float64)
    if array.ndim != 1:
        raise ValueError(f"{name} must have shape (N,), got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite")
    return array


def climb_controls(
    a_h: npt.ArrayLike, a_v: npt.ArrayLike, theta: npt.ArrayLike, na_max: float, nv_max: float
) -> FloatArray:
    """The action mapping of the 3-D tasks (in place of eq. 5): (a_h, a_v) -> the controls (N_x, N_y, gamma_c)
    of eq. (3) at flight-path angle theta.

    N_x = sin(theta) (dv/dt = 0), N_y sin(gamma_c) = a_h na_max and N_y cos(gamma_c) = cos(theta) + a_v nv_max,
    so N_y = hypot of the two and gamma_c = atan2(a_h na_max, cos(theta) + a_v nv_max). With theta = 0 and
    a_v = 0 it is the planar tasks' coordinated turn: N_y = sqrt(1 + N_a^2), gamma_c = atan(N_a).

    Args:
        a_h, a_v, theta: (N,) horizontal and vertical actions (in [-1, 1], the envs clip them) and theta [rad].
        na_max, nv_max: the overloads a_h = 1 and a_v = 1 command [g].

    Returns:
        (N, 3) controls (N_x, N_y, gamma_c), gamma_c in rad.
    """
    h, v, t = _column("a_h", a_h), _column("a_v", a_v), _column("theta", theta)
    lateral = h * na_max
    vertical = np.cos(t) + v * nv_max
    return np.stack([np.sin(t), np.hypot(lateral, vertical), np.arctan2(lateral, vertical)], axis=1)


def pitch_command_bounds(
    theta: FloatArray, speed: FloatArray | float, nv_max: float, theta_max: float, dt: float, g: float = G
) -> tuple[FloatArray, FloatArray]:
    """The range (low, high) of a_v that keeps abs(theta) <= theta_max over one decision dt, within [-1, 1].

    dtheta/dt = g nv_max a_v / v is constant over a decision (v is), so theta moves by g nv_max a_v dt / v:
    a_v in [(-theta_max - theta) v / (g nv_max dt), (theta_max - theta) v / (g nv_max dt)] intersected with
    [-1, 1]. At theta = theta_max the bounds are (-1, 0): the path may stay at the limit or come back.
    """
    scale = np.divide(speed, g * nv_max * dt)
    low = np.maximum((-theta_max - theta) * scale, -1.0)
    high = np.minimum((theta_max - theta) * scale, 1.0)
    return np.minimum(low, 0.0), np.maximum(high, 0.0)


def _derivatives_soa(
    vtp: FloatArray, neg_g_nh: FloatArray, g_nv: FloatArray, k: FloatArray, scratch: FloatArray
) -> None:
    """:func:`climb_derivatives` on structure-of-arrays rows ``vtp`` = (v, theta, psi_c) (3, N), into ``k`` (6, N).

    The order of operations is ``dynamics._derivatives_soa``'s for the coordinated turn (g_nx = None,
    g_ny_cos = g), so level flight with a_v = 0 gives the same bits: there dv/dt = -g sin(0) = -0.0 and
    dtheta/dt = (g - g cos 0) / v = 0; here 0.0 and g nv_max a_v / v = 0 exactly.
    """
    v = vtp[0]
    sines, cosines, v_cos = scratch[0:2], scratch[2:4], scratch[4]
    np.sin(vtp[1:3], out=sines)
    np.cos(vtp[1:3], out=cosines)
    sin_t, sin_p = sines
    cos_t, cos_p = cosines
    k[0] = 0.0  # dv/dt = (N_x - sin theta) g with N_x = sin theta
    np.divide(g_nv, v, out=k[1])  # dtheta/dt = (N_y cos gamma_c - cos theta) g / v = g nv_max a_v / v
    np.multiply(v, cos_t, out=v_cos)
    np.divide(neg_g_nh, v_cos, out=k[2])  # dpsi_c/dt = -N_y g sin gamma_c / (v cos theta) = -g N_a / (v cos theta)
    np.multiply(v_cos, cos_p, out=k[3])
    np.multiply(v, sin_t, out=k[4])
    np.multiply(v_cos, sin_p, out=k[5])
    np.negative(k[5], out=k[5])


def climb_derivatives(
    state: npt.ArrayLike, a_h: npt.ArrayLike, a_v: npt.ArrayLike, na_max: float, nv_max: float, g: float = G
) -> FloatArray:
    """Eq. (3) under the controls of :func:`climb_controls`, for a batch of aircraft.

    Args:
        state: (N, 6) rows (v, theta, psi_c, x, y, z). a_h, a_v: (N,) actions. na_max, nv_max: their overloads.

    Returns:
        (N, 6) time derivatives: (0, g nv_max a_v / v, -g na_max a_h / (v cos theta), v cos theta cos psi_c,
        v sin theta, -v cos theta sin psi_c).
    """
    s = np.asarray(state, dtype=np.float64)
    if s.ndim != 2 or s.shape[1] != STATE_DIM:
        raise ValueError(f"state must have shape (N, 6), got {s.shape}")
    h, v = _column("a_h", a_h), _column("a_v", a_v)
    if h.shape[0] != s.shape[0] or v.shape[0] != s.shape[0]:
        raise ValueError(f"a_h and a_v must have the state's N = {s.shape[0]}, got {h.shape[0]} and {v.shape[0]}")
    n = s.shape[0]
    k = np.empty((STATE_DIM, n))
    soa = np.ascontiguousarray(s.T)
    _derivatives_soa(soa[:3], -g * (h * na_max), g * (v * nv_max), k, np.empty((5, n)))
    return np.ascontiguousarray(k.T)


def climb_workspace(num_aircraft: int) -> FloatArray:
    """Preallocated scratch buffer for :func:`climb_rk4_inplace`."""
    if isinstance(num_aircraft, bool) or not isinstance(num_aircraft, (int, np.integer)) or num_aircraft < 1:
        raise ValueError(f"num_aircraft must be an integer >= 1, got {num_aircraft!r}")
    return np.empty((_WORK_ROWS, int(num_aircraft)))


def climb_rk4_inplace(
    state: FloatArray, neg_g_nh: FloatArray, g_nv: FloatArray, dt: float, substeps: int, work: FloatArray
) -> None:
    """Advance a (6, N) state by ``dt`` with classical RK4 (the command held), in place: ``dynamics.rk4_inplace``
    for :func:`climb_derivatives`, operation for operation.

    Args:
        state: (6, N) C-contiguous float64; updated in place.
        neg_g_nh: -g N_a = -g (a_h na_max), (N,). g_nv: g (a_v nv_max), (N,).
        dt, substeps: step [s] and its RK4 sub-steps. work: :func:`climb_workspace` of the same N.
    """
    k1, k2, k3, k4 = work[0:6], work[6:12], work[12:18], work[18:24]
    stage = work[24:27]
    scratch = work[27:32]
    h = dt / substeps
    for _ in range(substeps):
        _derivatives_soa(state[:3], neg_g_nh, g_nv, k1, scratch)
        np.multiply(k1[:3], 0.5 * h, out=stage)
        np.add(stage, state[:3], out=stage)
        _derivatives_soa(stage, neg_g_nh, g_nv, k2, scratch)
        np.multiply(k2[:3], 0.5 * h, out=stage)
        np.add(stage, state[:3], out=stage)
        _derivatives_soa(stage, neg_g_nh, g_nv, k3, scratch)
        np.multiply(k3[:3], h, out=stage)
        np.add(stage, state[:3], out=stage)
        _derivatives_soa(stage, neg_g_nh, g_nv, k4, scratch)
        np.add(k2, k3, out=k2)
        np.multiply(k2, 2.0, out=k2)
        np.add(k2, k1, out=k2)
        np.add(k2, k4, out=k2)
        np.multiply(k2, h / 6.0, out=k2)
        np.add(state, k2, out=state)


def climb_rk4_step(
    state: npt.ArrayLike,
    a_h: npt.ArrayLike,
    a_v: npt.ArrayLike,
    dt: float,
    na_max: float,
    nv_max: float,
    substeps: int = 1,
    g: float = G,
) -> FloatArray:
    """One decision of the climb model: RK4 with (a_h, a_v) held over ``dt``; (N, 6) in, a new (N, 6) out.

    The actions are used as given (the envs clip them to [-1, 1] and cut a_v with :func:`pitch_command_bounds`).
    """
    s = np.asarray(state, dtype=np.float64)
    if s.ndim != 2 or s.shape[1] != STATE_DIM:
        raise ValueError(f"state must have shape (N, 6), got {s.shape}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    h, v = _column("a_h", a_h), _column("a_v", a_v)
    soa = np.array(s.T, order="C")
    climb_rk4_inplace(soa, -g * (h * na_max), g * (v * nv_max), float(dt), int(substeps), climb_workspace(s.shape[0]))
    return np.ascontiguousarray(soa.T)
