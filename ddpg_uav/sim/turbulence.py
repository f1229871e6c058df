"""Dryden turbulence for the point-mass envs: MIL-F-8785C / MIL-HDBK-1797, medium/high-altitude form.

The envs fly at 2500 m (8,200 ft), above the 2,000 ft where the medium/high-altitude model applies (not the
below-1,000-ft one): the turbulence is isotropic, with scale length L = 1750 ft for every component and one
intensity sigma, read from the exceedance-probability table of MIL-F-8785C (Fig. 7; the same table JSBSim's
FGWinds uses) at the altitude flown, linearly interpolated. Light, moderate and severe turbulence are the
table's 10^-2, 10^-3 and 10^-5 exceedance rows, as MIL-F-8785C section 3.7.2.1 names them.

The horizontal-plane model feels two gust components (the vertical one would move the aircraft off the level
plane the coordinated turn holds, so it is left out): the longitudinal gust u along the track and the lateral
gust v to the right of it. With the frozen-field assumption (the aircraft flies at airspeed V through a field
that does not change), the Dryden spatial spectra

    Phi_u(Omega) = sigma^2 (2 L / pi) / (1 + (L Omega)^2)
    Phi_v(Omega) = sigma^2 (L / pi) (1 + 3 (L Omega)^2) / (1 + (L Omega)^2)^2

become, in time with T = L / V, the autocorrelations

    R_u(tau) = sigma^2 exp(-tau / T)                                   (:func:`longitudinal_autocorrelation`)
    R_v(tau) = sigma^2 (1 - tau / (2 T)) exp(-tau / T)                 (:func:`lateral_autocorrelation`)

(MIL-HDBK-1797 writes the lateral spectrum with L_v = L / 2 and 2 L_v in place of L: the same spectrum.)

Discretised at the decision cycle dt without approximation: u is a first-order Gauss-Markov process,
u_{k+1} = a u_k + sigma sqrt(1 - a^2) n_k with a = exp(-dt / T); v is the output of the critically damped
two-state filter (1 + sqrt(3) T s) / (1 + T s)^2, advanced by its matrix exponential with the process-noise
covariance P - Ad P Ad^T (P its stationary covariance). So the sampled gusts have exactly the model's variance
and autocorrelation at every multiple of dt, whatever dt is, and every episode starts from the stationary
distribution (no transient). State: three rows per aircraft (u, and the lateral filter's two states).
"""

from __future__ import annotations

import math
from enum import Enum
from typing import Final

import numpy as np
import numpy.typing as npt

__all__ = [
    "Turbulence",
    "FEET",
    "SCALE_LENGTH",
    "EXCEEDANCE",
    "intensity",
    "longitudinal_autocorrelation",
    "lateral_autocorrelation",
    "DrydenGusts",
]

FloatArray = npt.NDArray[np.float64]

FEET: Final[float] = 0.3048
"""Metres per foot."""
SCALE_LENGTH: Final[float] = 1750.0 * FEET
"""Dryden scale length L of every component above 2,000 ft: 1750 ft = 533.4 m (MIL-F-8785C 3.7.2.1)."""


class Turbulence(str, Enum):
    """Dryden turbulence level (``task.turbulence``): the MIL-F-8785C exceedance probability of its intensity."""

    NONE = "none"
    """Still air (default): nothing is drawn, every result is the turbulence-free model's."""
    LIGHT = "light"
    """Intensity exceeded with probability 10^-2."""
    MODERATE = "moderate"
    """Intensity exceeded with probability 10^-3."""
    SEVERE = "severe"
    """Intensity exceeded with probability 10^-5."""
    # Lower-case aliases: OmegaConf parses enum overrides by member name (task.turbulence=moderate).
    none = "none"
    light = "light"
    moderate = "moderate"
    severe = "severe"


_ALTITUDES_FT: Final = np.array([500, 1750, 3750, 7500, 15000, 25000, 35000, 45000, 55000, 65000, 75000, 80000.0])
EXCEEDANCE: Final[dict[Turbulence, FloatArray]] = {
    Turbulence.LIGHT: np.array([6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0, 0, 0, 0, 0]),
    Turbulence.MODERATE: np.array([8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0, 0, 0]),
    Turbulence.SEVERE: np.array([15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1]),
}
"""MIL-F-8785C Fig. 7: rms turbulence intensity [ft/s] at the altitudes 500 ... 80,000 ft, per level."""


def intensity(level: Turbulence, altitude: float) -> float:
    """rms gust intensity sigma [m/s] of a turbulence level at an altitude [m] above 2,000 ft (MIL-F-8785C
    Fig. 7, linear in altitude between the table's points); 0 for ``Turbulence.NONE``.

    Raises:
        ValueError: below 2,000 ft (609.6 m), where the low-altitude model (not built here) applies.
    """
    level = Turbulence(level)
    if level is Turbulence.NONE:
        return 0.0
    feet = altitude / FEET
    if not feet > 2000.0:
        raise ValueError(
            f"altitude must be above 2000 ft (609.6 m) for the medium/high-altitude Dryden model, got {altitude} m"
        )
    return float(np.interp(feet, _ALTITUDES_FT, EXCEEDANCE[level])) * FEET


def longitudinal_autocorrelation(lag: npt.ArrayLike, sigma: float, scale_length: float, airspeed: float) -> FloatArray:
    """R_u(tau) = sigma^2 exp(-V tau / L) of the Dryden longitudinal gust [m^2/s^2], lag tau [s]."""
    tau = np.abs(np.asarray(lag, dtype=np.float64)) * airspeed / scale_length
    return sigma**2 * np.exp(-tau)


def lateral_autocorrelation(lag: npt.ArrayLike, sigma: float, scale_length: float, airspeed: float) -> FloatArray:
    """R_v(tau) = sigma^2 (1 - V tau / (2 L)) exp(-V tau / L) of the Dryden lateral gust [m^2/s^2], lag tau [s]."""
    tau = np.abs(np.asarray(lag, dtype=np.float64)) * airspeed / scale_length
    return sigma**2 * (1.0 - 0.5 * tau) * np.exp(-tau)


class DrydenGusts:
    """The exact discrete-time Dryden gusts of N aircraft flying at one airspeed: coefficients only; the (3, N)
    state lives with the env (so it is saved with the env's state), and randomness comes from the env's generator.

    Rows of a state: 0 the longitudinal gust u [m/s]; 1-2 the lateral filter's states, whose output
    :meth:`lateral` is the lateral gust v [m/s]. u and v each have variance sigma^2.

    Args:
        sigma: rms intensity [m/s] of each component (:func:`intensity`).
        scale_length: L [m] (:data:`SCALE_LENGTH`).
        airspeed: V [m/s]; the field is frozen, so the gusts' time scale is T = L / V.
        dt: sample period [s], the envs' decision cycle.
    """

    def __init__(self, sigma: float, scale_length: float, airspeed: float, dt: float) -> None:
        for name, value in (("sigma", sigma), ("scale_length", scale_length), ("airspeed", airspeed), ("dt", dt)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"DrydenGusts {name} must be a finite number > 0, got {value!r}")
        self.sigma, self.scale_length, self.airspeed, self.dt = sigma, scale_length, airspeed, dt
        t = scale_length / airspeed
        h = dt / t
        decay = math.exp(-h)
        self._u_decay = decay
        self._u_noise = sigma * math.sqrt(1.0 - decay * decay)
        # Lateral filter in companion form: T^2 y'' + 2 T y' + y = w (unit white noise), output y + sqrt(3) T y'.
        a = 1.0 / t
        self._v_transition = decay * np.array([[1.0 + h, dt], [-a * a * dt, 1.0 - h]])  # expm(A dt), exact
        # Stationary covariance of (y, y'): the solution of A P + P A^T + B B^T = 0 with A = [[0, 1], [-a^2, -2a]],
        # B = [0, a^2] (tests/test_turbulence.py checks it), diag(a / 4, a^3 / 4).
        stationary = np.diag([a / 4.0, a**3 / 4.0])
        output = np.array([1.0, math.sqrt(3.0) * t])
        self._v_output: FloatArray = sigma / math.sqrt(float(output @ stationary @ output)) * output
        self._v_noise = np.linalg.cholesky(stationary - self._v_transition @ stationary @ self._v_transition.T)
        self._v_start = np.linalg.cholesky(stationary)

    def stationary(self, rng: np.random.Generator, k: int) -> FloatArray:
        """(3, k) states drawn from the stationary distribution: episodes start in developed turbulence."""
        n = rng.standard_normal((3, k))
        state = np.empty((3, k))
        state[0] = self.sigma * n[0]
        state[1:] = self._v_start @ n[1:]
        return state

    def advance(self, state: FloatArray, rng: np.random.Generator) -> None:
        """In place: every aircraft's gust state one sample period dt on (three standard normals each)."""
        n = rng.standard_normal((3, state.shape[1]))
        state[0] *= self._u_decay
        state[0] += self._u_noise * n[0]
        state[1:] = self._v_transition @ state[1:] + self._v_noise @ n[1:]

    def longitudinal(self, state: FloatArray) -> FloatArray:
        """The gust along the track, u [m/s] (positive: the air moves the way the aircraft flies)."""
        return state[0]

    def lateral(self, state: FloatArray) -> FloatArray:
        """The gust across the track, v [m/s] (positive: the air moves to the aircraft's right)."""
        out: FloatArray = self._v_output @ state[1:]
        return out
