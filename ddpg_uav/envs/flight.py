"""How the native envs' aircraft fly one decision: the point mass of ``ddpg_uav.sim.dynamics`` (the RK4 of eq. 3
with the command held) in an air mass that moves (a steady wind drawn per episode, Dryden gusts).

The env owns the aircraft states, (6, N) structure-of-arrays; :class:`PointMassFlight` moves them in place and
keeps what flying needs besides them. Randomness comes only from the generator handed in, and in a fixed order:
a new episode draws its wind, then its gust state (each only where the params ask for it, so a still-air env's
random stream is exactly what it was before wind existed); each decision in turbulence draws the next gusts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Optional, Union

import numpy as np
import numpy.typing as npt

from ddpg_uav.envs.checks import load_array
from ddpg_uav.envs.params import FlightParams, TurnModel
from ddpg_uav.sim.dynamics import control_terms, rk4_inplace, rk4_level_inplace, rk4_workspace
from ddpg_uav.sim.turbulence import SCALE_LENGTH, DrydenGusts, Turbulence

__all__ = ["AirMass", "PointMassFlight"]

FloatArray = npt.NDArray[np.float64]
Rows = Union[slice, npt.NDArray[np.intp]]  # every aircraft (slice(None)) or some, by index


class AirMass:
    """The air each aircraft flies in: a steady wind per episode and, with ``params.turbulence``, the Dryden
    gust state of each aircraft (``ddpg_uav.sim.turbulence.DrydenGusts``)."""

    def __init__(self, params: FlightParams, n: int) -> None:
        self.params = params
        self.windy = params.windy  # checked every decision: cached
        self.wind = np.zeros((2, n))  # air-mass velocity (north, east) [m/s] of each aircraft's episode
        self.gusts = (
            None
            if params.turbulence is Turbulence.NONE
            else DrydenGusts(params.turbulence_intensity, SCALE_LENGTH, params.speed, params.dt)
        )
        self.gust = np.zeros((3, n))  # each aircraft's Dryden state

    def start(self, rows: Rows, k: int, rng: np.random.Generator) -> None:
        """The air of ``k`` new episodes, ``rows`` of the aircraft: their wind, then their stationary gust state."""
        if self.windy:
            self.wind[:, rows] = self._draw_wind(rng, k)
        if self.gusts is not None:
            self.gust[:, rows] = self.gusts.stationary(rng, k)

    def _draw_wind(self, rng: np.random.Generator, k: int) -> FloatArray:
        """(2, k) air-mass velocities (north, east); draws only what the params leave random."""
        p = self.params
        speed = np.full(k, p.wind_speed)
        if p.wind_speed_max is not None and p.wind_speed_max > p.wind_speed:
            speed = p.wind_speed + (p.wind_speed_max - p.wind_speed) * rng.random(k)
        if p.wind_direction is None:
            from_north = 2.0 * math.pi * rng.random(k)
        else:
            from_north = np.full(k, math.radians(p.wind_direction))
        # blowing from bearing b (clockwise from north) the air moves towards b + pi
        return np.stack([-speed * np.cos(from_north), -speed * np.sin(from_north)])

    def gust_velocity(self, heading: FloatArray) -> Optional[tuple[FloatArray, FloatArray]]:
        """(north, east) velocity [m/s] of each aircraft's gust, u along the track of ``heading`` psi_c and v to
        its right (forward is (cos psi_c, -sin psi_c), right (sin psi_c, cos psi_c) in (north, east)); None in
        air without turbulence."""
        if self.gusts is None:
            return None
        u, v = self.gusts.longitudinal(self.gust), self.gusts.lateral(self.gust)
        sin_p, cos_p = np.sin(heading), np.cos(heading)
        return u * cos_p + v * sin_p, v * cos_p - u * sin_p

    def carry(self, state: FloatArray, gust: Optional[tuple[FloatArray, FloatArray]], rng: np.random.Generator) -> None:
        """In place: the aircraft moved with the air over one decision dt, by the wind and by ``gust`` (the
        :meth:`gust_velocity` of the decision's start, held over it); then the next gust sample."""
        dt = self.params.dt
        if self.windy:  # a steady wind moves the air mass, and the aircraft with it, by wind * dt: exact
            state[3] += self.wind[0] * dt
            state[5] += self.wind[1] * dt
        if gust is not None and self.gusts is not None:
            gust_north, gust_east = gust
            state[3] += gust_north * dt
            state[5] += gust_east * dt
            self.gusts.advance(self.gust, rng)

    def state_dict(self) -> dict[str, Any]:
        """The wind and gust states, as lists, where the params use them."""
        return {
            **({"wind": self.wind.tolist()} if self.windy else {}),
            **({"gust": self.gust.tolist()} if self.gusts is not None else {}),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        load_array(state, "wind", self.wind)
        load_array(state, "gust", self.gust)


class PointMassFlight:
    """One decision of N point-mass aircraft: eq. (3) integrated by RK4 over dt with N_a held (``substeps`` per
    decision), then the air mass's motion (:class:`AirMass`).

    While every aircraft flies level in the coordinated turn model (theta = 0, which that model keeps), the
    level-flight kernel integrates only what changes; a start off level switches to the general kernel until
    every aircraft is level again.
    """

    def __init__(self, params: FlightParams, n: int) -> None:
        self.params = params
        self.coordinated = params.turn_model is TurnModel.COORDINATED
        self.level = self.coordinated
        self.air = AirMass(params, n)
        self._work = rk4_workspace(n)

    def fly(self, state: FloatArray, na: FloatArray, rng: np.random.Generator) -> None:
        """In place: every aircraft's ``state`` one decision on under the commands ``na``."""
        p = self.params
        g_nx, g_ny_cos, neg_g_ny_sin = control_terms(na, p.turn_model, p.g)
        gust = self.air.gust_velocity(state[2])
        if self.level:
            rk4_level_inplace(state, neg_g_ny_sin, p.dt, p.substeps, self._work)
        else:
            rk4_inplace(state, g_nx, g_ny_cos, neg_g_ny_sin, p.dt, p.substeps, p.g, self._work)
        self.air.carry(state, gust, rng)

    def start(self, state: FloatArray, rng: np.random.Generator) -> None:
        """Every aircraft at a new start (``state``, already placed): the air of its episode, and whether all fly
        level."""
        self.air.start(slice(None), state.shape[1], rng)
        self.level = self.coordinated and not state[1].any()

    def restart(self, state: FloatArray, rows: npt.NDArray[np.intp], rng: np.random.Generator) -> None:
        """The aircraft ``rows`` of ``state`` at new starts (already placed): the air of their episodes; a fleet
        that was off level may be level again."""
        self.air.start(rows, rows.size, rng)
        if not self.level and self.coordinated:
            self.level = not state[1].any()
