"""One JSBSim 6-DoF aircraft (the F-16 by default) flying the point-mass action N_a through the autopilot.

:class:`JSBSimAircraft` wraps one ``jsbsim.FGFDMExec``: :meth:`~JSBSimAircraft.reset` trims it straight and
level at the point-mass state's speed, heading and altitude; :meth:`~JSBSimAircraft.step` holds a lateral
overload N_a [g] for one decision (0.1 s) while :class:`~ddpg_uav.jsbsim.autopilot.LevelTurnAutopilot` flies it
as a level coordinated turn at every JSBSim frame; both return the aircraft's state in the point-mass
columns of :mod:`ddpg_uav.sim.dynamics`:

    0 v      true airspeed [m/s] (= ground speed: JSBSim's atmosphere has no wind unless one is set)
    1 theta  flight-path angle [rad], > 0 climbing (``flight-path/gamma-rad``)
    2 psi_c  track angle [rad] in [-pi, pi), 0 north, counter-clockwise seen from above: minus the
             clockwise track of the NED velocity, atan2(v_east, v_north) (the heading ``attitude/psi-rad``
             differs from it only by the sideslip, which the FCS keeps near zero)
    3 x      north [m]
    4 y      up: altitude above sea level [m] (``position/h-sl-ft``)
    5 z      east [m]

Flat earth: x and z are the geodetic latitude / longitude offsets from a reference origin (lat0, lon0),
fixed at each reset where the aircraft starts, scaled by the WGS84 radii of curvature there:
``x = x0 + (lat - lat0) (M(lat0) + h0)`` and ``z = z0 + (lon - lon0) (N(lat0) + h0) cos(lat0)`` with
``M = a (1 - e^2) / (1 - e^2 sin^2 lat0)^1.5`` (meridian), ``N = a / (1 - e^2 sin^2 lat0)^0.5`` (prime
vertical), h0 the start altitude and (x0, z0) the requested start. Over the 50 km arena this is within
about 0.02 % of the geodesic distance (the neglected terms are of order (25 km / 6371 km)^2 and the
meridian convergence at 45 deg). The origin latitude defaults to 45 deg, where WGS84 gravity is within
0.1 % of the point mass's 9.81 m/s^2 (at the equator it is 0.3 % lower).

``python -m ddpg_uav.jsbsim.aircraft`` flies the checks of docs/jsbsim-autopilot.md and prints their figures.
"""

from __future__ import annotations

import math
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from ddpg_uav.envs.base import wrap_angle
from ddpg_uav.jsbsim.autopilot import ControlCommand, LevelTurnAutopilot, Measurement
from ddpg_uav.sim.dynamics import STATE_DIM

__all__ = ["JSBSimAircraft", "INSTALL_HINT", "fly"]

FloatArray = npt.NDArray[np.float64]

INSTALL_HINT: Final[str] = "JSBSim is not installed: pip install 'ddpg-uav[jsbsim]' (or pip install jsbsim)"

FT: Final[float] = 0.3048
"""Metres per foot (JSBSim's properties are in feet)."""
_WGS84_A: Final[float] = 6378137.0  # semi-major axis [m]
_WGS84_E2: Final[float] = 6.69437999014e-3  # first eccentricity squared
_TRIM_FULL: Final[int] = 1  # JSBSim's tFull trim mode: all six axes, straight and level at the given gamma


def _flat_earth_scales(lat0: float, h0: float) -> tuple[float, float]:
    """Metres per radian of latitude and of longitude at geodetic latitude ``lat0`` [rad], altitude ``h0`` [m]."""
    s2 = math.sin(lat0) ** 2
    meridian = _WGS84_A * (1.0 - _WGS84_E2) / (1.0 - _WGS84_E2 * s2) ** 1.5
    prime_vertical = _WGS84_A / math.sqrt(1.0 - _WGS84_E2 * s2)
    return meridian + h0, (prime_vertical + h0) * math.cos(lat0)


class JSBSimAircraft:
    """One JSBSim aircraft flown by N_a commands; see the module docstring for the state columns and frames.

    ``aircraft`` is a model under ``jsbsim.get_default_root_dir()/aircraft`` (``"f16"``: the autopilot's gains
    were tuned on it; another model needs its own). ``sim_dt`` [s] is JSBSim's frame and the autopilot's
    period. ``origin_lat_deg`` / ``origin_lon_deg`` place the flat-earth origin. Nothing is written to disk and
    JSBSim's console output is silenced. One instance per aircraft: the instances share nothing.
    """

    def __init__(
        self,
        aircraft: str = "f16",
        sim_dt: float = 1.0 / 120.0,
        origin_lat_deg: float = 45.0,
        origin_lon_deg: float = 0.0,
        autopilot: LevelTurnAutopilot | None = None,
    ) -> None:
        if not (math.isfinite(sim_dt) and 0.0 < sim_dt <= 0.05):
            raise ValueError(f"sim_dt must be in (0, 0.05] s, got {sim_dt!r}")
        if not (math.isfinite(origin_lat_deg) and abs(origin_lat_deg) <= 80.0 and math.isfinite(origin_lon_deg)):
            raise ValueError(
                f"origin must be a finite latitude within +-80 deg, got ({origin_lat_deg}, {origin_lon_deg})"
            )
        try:
            import jsbsim
        except ImportError as exc:
            raise ImportError(INSTALL_HINT) from exc
        # The banner and the model-loading report go to stdout at the default debug level; 0 silences them
        # for every later FGFDMExec too (it is a static of JSBSim's base class), before the constructor prints.
        jsbsim.FGJSBBase().debug_lvl = 0
        self._jsbsim: Any = jsbsim
        self._fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
        self._fdm.set_debug_level(0)
        if not self._fdm.load_model(aircraft):
            raise ValueError(f"JSBSim could not load the aircraft model {aircraft!r}")
        self._fdm.set_dt(sim_dt)
        self.aircraft = aircraft
        self.sim_dt = sim_dt
        self.autopilot = autopilot if autopilot is not None else LevelTurnAutopilot()
        self._lat0 = math.radians(origin_lat_deg)
        self._lon0 = math.radians(origin_lon_deg)
        self._origin = (0.0, 0.0)  # requested (x, z) start [m]
        self._scales = _flat_earth_scales(self._lat0, 0.0)
        self._initialised = False
        self._last_command = ControlCommand(0.0, 0.0, 0.0, 0.0)
        self._time = 0.0  # flown since the reset [s]; JSBSim's own clock also counts the trim's frames

    # ------------------------------------------------------------------ flight

    def reset(self, state: npt.ArrayLike) -> FloatArray:
        """Trim straight and level at ``state``'s speed, track angle and altitude, placed at its (x, z).

        ``state`` is the (6,) point-mass state (v, theta, psi_c, x, y, z); theta is not used: the aircraft
        starts level (gamma = 0), as every point-mass episode does. Engine running, gear up, JSBSim's full
        trim (all six axes). Returns the trimmed state in the same columns. Raises ``RuntimeError`` if the
        trim fails (e.g. a speed the F-16 cannot hold level).
        """
        s = np.asarray(state, dtype=np.float64)
        if s.shape != (STATE_DIM,):
            raise ValueError(f"state must have shape ({STATE_DIM},), got {s.shape}")
        if not np.all(np.isfinite(s)):
            raise ValueError(f"state must be finite, got {s.tolist()}")
        v, _, psi_c, x, y, z = (float(c) for c in s)
        if not 50.0 <= v <= 600.0 or not 0.0 < y <= 15000.0:
            raise ValueError(f"state needs 50 <= v <= 600 m/s and 0 < y <= 15000 m, got v={v}, y={y}")
        fdm = self._fdm
        fdm["ic/h-sl-ft"] = y / FT
        fdm["ic/vt-fps"] = v / FT
        fdm["ic/gamma-deg"] = 0.0
        fdm["ic/psi-true-deg"] = math.degrees(-psi_c) % 360.0  # JSBSim's heading is clockwise
        fdm["ic/phi-deg"] = 0.0
        fdm["ic/lat-geod-deg"] = math.degrees(self._lat0)
        fdm["ic/long-gc-deg"] = math.degrees(self._lon0)
        for rate in ("p", "q", "r"):
            fdm[f"ic/{rate}-rad_sec"] = 0.0
        if self._initialised:
            # Re-initialises every model (FCS integrators, engine spool, fuel to its loaded contents), then RunIC.
            fdm.reset_to_initial_conditions(0)
        elif not fdm.run_ic():
            raise RuntimeError(f"JSBSim could not initialise {self.aircraft} at v={v} m/s, h={y} m")
        self._initialised = True
        fdm["propulsion/set-running"] = -1  # all engines
        fdm["gear/gear-cmd-norm"] = 0.0
        fdm["gear/gear-pos-norm"] = 0.0
        for name in ("aileron", "elevator", "rudder"):
            fdm[f"fcs/{name}-cmd-norm"] = 0.0
        try:
            fdm.do_trim(_TRIM_FULL)
        except self._jsbsim.TrimFailureError as exc:
            raise RuntimeError(f"JSBSim could not trim {self.aircraft} level at v={v} m/s, h={y} m: {exc}") from None
        self._origin = (x, z)
        self._time = 0.0
        self._scales = _flat_earth_scales(self._lat0, y)
        self.autopilot.reset(
            altitude_ref=y,
            speed_ref=v,
            elevator_trim=fdm["fcs/elevator-cmd-norm"],
            throttle_trim=fdm["fcs/throttle-cmd-norm"],
        )
        self._last_command = ControlCommand(
            fdm["fcs/aileron-cmd-norm"], fdm["fcs/elevator-cmd-norm"], fdm["fcs/throttle-cmd-norm"], 0.0
        )
        return self.state

    def step(self, na: float, duration: float = 0.1) -> FloatArray:
        """Hold the lateral overload ``na`` [g] (> 0 right turn, clipped to +-``autopilot.na_max``) for
        ``duration`` [s], rounded to whole JSBSim frames, running the autopilot at every frame; returns the
        (6,) point-mass-column state at the end."""
        if not self._initialised:
            raise RuntimeError("call reset() before step()")
        na = float(na)
        if not math.isfinite(na):
            raise ValueError(f"na must be finite, got {na!r}")
        if not (math.isfinite(duration) and duration > 0.0):
            raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
        fdm, autopilot, dt = self._fdm, self.autopilot, self.sim_dt
        frames = max(1, round(duration / dt))
        for _ in range(frames):
            command = autopilot.command(na, self.measurement(), dt)
            fdm["fcs/aileron-cmd-norm"] = command.aileron
            fdm["fcs/elevator-cmd-norm"] = command.elevator
            fdm["fcs/throttle-cmd-norm"] = command.throttle
            fdm["fcs/rudder-cmd-norm"] = command.rudder
            if not fdm.run():
                raise RuntimeError(f"JSBSim stopped the {self.aircraft} run at t={fdm.get_sim_time():.3f} s")
            self._last_command = command
        self._time += frames * dt
        return self.state

    # ------------------------------------------------------------------ read-only views

    def measurement(self) -> Measurement:
        """What the autopilot reads now (SI units, JSBSim's signs; see :class:`Measurement`)."""
        fdm = self._fdm
        return Measurement(
            bank=fdm["attitude/phi-rad"],
            roll_rate=fdm["velocities/p-rad_sec"],
            load_factor=fdm["accelerations/Nz"],
            turn_rate=fdm["velocities/psidot-rad_sec"],
            altitude=fdm["position/h-sl-ft"] * FT,
            vertical_speed=fdm["velocities/h-dot-fps"] * FT,
            airspeed=fdm["velocities/vt-fps"] * FT,
        )

    @property
    def state(self) -> FloatArray:
        """The (6,) point-mass-column state now: (v, theta, psi_c, x, y, z); see the module docstring."""
        fdm = self._fdm
        track_cw = math.atan2(fdm["velocities/v-east-fps"], fdm["velocities/v-north-fps"])
        lat_scale, lon_scale = self._scales
        dlon = (fdm["position/long-gc-rad"] - self._lon0 + math.pi) % (2.0 * math.pi) - math.pi
        return np.array(
            [
                fdm["velocities/vt-fps"] * FT,
                fdm["flight-path/gamma-rad"],
                float(wrap_angle(-track_cw)),
                self._origin[0] + (fdm["position/lat-geod-rad"] - self._lat0) * lat_scale,
                fdm["position/h-sl-ft"] * FT,
                self._origin[1] + dlon * lon_scale,
            ]
        )

    @property
    def bank(self) -> float:
        """Bank angle [rad], > 0 right wing down."""
        return float(self._fdm["attitude/phi-rad"])

    @property
    def load_factor(self) -> float:
        """Normal load factor [g] along the body z-axis at the CG (``accelerations/Nz``), +1 in level flight."""
        return float(self._fdm["accelerations/Nz"])

    @property
    def altitude(self) -> float:
        """Altitude above sea level [m]."""
        return float(self._fdm["position/h-sl-ft"] * FT)

    @property
    def airspeed(self) -> float:
        """True airspeed [m/s]."""
        return float(self._fdm["velocities/vt-fps"] * FT)

    @property
    def heading_rate(self) -> float:
        """Rate of change of psi_c [rad/s] (counter-clockwise positive; -g N_a / v in the point mass's turn)."""
        fdm = self._fdm
        return float(
            -(
                fdm["velocities/r-rad_sec"] * math.cos(fdm["attitude/phi-rad"])
                + fdm["velocities/q-rad_sec"] * math.sin(fdm["attitude/phi-rad"])
            )
            / math.cos(fdm["attitude/theta-rad"])
        )

    @property
    def sim_time(self) -> float:
        """Time flown by :meth:`step` since the last reset [s] (whole frames of ``sim_dt``)."""
        return self._time

    @property
    def last_command(self) -> ControlCommand:
        """The normalised commands sent in the last frame (the trim after a reset)."""
        return self._last_command

    def property(self, name: str) -> float:
        """Any JSBSim property by name (read-only access for diagnostics, in JSBSim's units)."""
        return float(self._fdm[name])


def fly(aircraft: JSBSimAircraft, start: npt.ArrayLike, commands: npt.ArrayLike, duration: float = 0.1) -> FloatArray:
    """Reset at ``start`` and hold each of ``commands`` (N_a [g]) for ``duration`` [s]; one row per decision.

    Columns: time at the end of the decision [s], N_a [g] held over it, the (6,) point-mass state (v, theta,
    psi_c, x, y, z), bank [deg], load factor [g], heading rate [deg/s] (counter-clockwise positive, as psi_c).
    Row 0 is the trimmed start.
    """
    na = np.asarray(commands, dtype=np.float64).reshape(-1)
    rows = np.empty((na.size + 1, 11))

    def row(t: float, command: float, state: FloatArray) -> list[float]:
        rate = math.degrees(aircraft.heading_rate)
        return [t, command, *state, math.degrees(aircraft.bank), aircraft.load_factor, rate]

    rows[0] = row(0.0, 0.0, aircraft.reset(start))
    for k, command in enumerate(na, start=1):
        state = aircraft.step(float(command), duration)
        rows[k] = row(aircraft.sim_time, float(command), state)
    return rows
