"""Tacview replays: a recorded flight as an ACMI 2.2 text file (``make eval ARGS="eval.acmi=true"``).

The envs fly in local metres: x north, z east, y up (``ddpg_uav.sim.dynamics``), with psi_c counter-clockwise from
north. A replay places that frame at :data:`ORIGIN` (the arena's corner x = z = 0; ``ReferenceLatitude`` /
``ReferenceLongitude`` of the file): latitude and longitude offsets are north / M and east / (N cos(lat0)),
with M and N the WGS-84 meridional and prime-vertical radii at lat0, so a 10 km arena is placed to well under a
metre of what Tacview measures. Heading (clockwise from north, Tacview's yaw) is -psi_c; roll is the bank angle
of the coordinated turn, atan(N_a) (right wing down for N_a > 0, a right turn); pitch is theta. The 3-D tasks'
two commands (a_h, a_v) bank the aircraft by atan2(N_a, cos(theta) + N_v) (N_y sin(gamma_c) = N_a,
N_y cos(gamma_c) = cos(theta) + N_v: ``ddpg_uav.sim.climb_model``).

Objects: ``1`` the aircraft, ``2`` the target (position task: the target point, with the success ring as its
``Radius``; the 3-D tasks: the target point at its own altitude, the success sphere as its ``Radius``; attitude
task: a marker 5 km ahead of the start on the target heading; the moving-target tasks: the target aircraft, a
second track replayed from its start row as the env flew it (``trajectory.target_track``), banked by its own
turn, atan(-v_T dpsi_T/dt / g), with the d_min disc as its ``Radius``). One frame per decision, ``#<t>`` at
multiples of dt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ddpg_uav.envs.base import wrap_angle
from ddpg_uav.envs.intercept import MOVING_TARGET_TASKS
from ddpg_uav.evaluation.trajectory import Trajectory, target_track
from ddpg_uav.sim.target_motion import SPEED

WGS84_A = 6_378_137.0  # semi-major axis [m]
WGS84_E2 = 6.694379990141317e-3  # first eccentricity squared
REFERENCE_TIME = "2019-07-01T09:00:00Z"  # EUCASS 2019 (Madrid), a fixed date so that files are reproducible
HEADING_MARKER_DISTANCE = 5_000.0  # [m] ahead of the start, attitude task


@dataclass(frozen=True)
class GeoOrigin:
    """Where the local frame's x = z = 0 lies, and at what height its y = 0 lies (metres above sea level)."""

    latitude: float
    longitude: float
    altitude: float = 0.0

    def radii(self) -> tuple[float, float]:
        """(meridional M, prime vertical N) WGS-84 radii of curvature [m] at this latitude."""
        s2 = math.sin(math.radians(self.latitude)) ** 2
        n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s2)
        return n * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2), n


ORIGIN = GeoOrigin(latitude=40.4, longitude=-3.7)  # Madrid, where EUCASS 2019 met


def local_to_geo(north: np.ndarray, east: np.ndarray, origin: GeoOrigin = ORIGIN) -> tuple[np.ndarray, np.ndarray]:
    """(latitude, longitude) offsets [deg] from the origin of local north / east metres."""
    m, n = origin.radii()
    dlat = np.degrees(np.asarray(north, dtype=np.float64) / m)
    dlon = np.degrees(np.asarray(east, dtype=np.float64) / (n * math.cos(math.radians(origin.latitude))))
    return dlat, dlon


def geo_to_local(dlat: np.ndarray, dlon: np.ndarray, origin: GeoOrigin = ORIGIN) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`local_to_geo`: (north, east) metres of latitude / longitude offsets [deg]."""
    m, n = origin.radii()
    north = np.radians(np.asarray(dlat, dtype=np.float64)) * m
    east = np.radians(np.asarray(dlon, dtype=np.float64)) * n * math.cos(math.radians(origin.latitude))
    return north, east


def _fmt(value: float) -> str:
    return f"{value:.9f}".rstrip("0").rstrip(".") if value else "0"


def acmi_text(
    trajectory: Trajectory,
    task: str,
    na_max: float,
    title: str,
    ring_radius: Optional[float] = None,
    origin: GeoOrigin = ORIGIN,
    nv_max: Optional[float] = None,
    target_poses: Optional[np.ndarray] = None,
    g: float = 9.81,
) -> str:
    """The ACMI 2.2 text of one recorded episode (``trajectory.states``: rows (v, theta, psi, x, y, z));
    ``ring_radius``: the position task's success ring D_min [m], drawn as the target's Radius; ``nv_max``: the 3-D
    tasks' (their actions (a_h, a_v)); ``target_poses``: a moving target's (x, z, psi_T) at each recorded state
    (``trajectory.target_track``), its speed the start row's, banked as gravity ``g`` [m/s^2] says."""
    s = np.asarray(trajectory.states, dtype=np.float64)
    dlat, dlon = local_to_geo(s[:, 3], s[:, 5], origin)
    altitude = origin.altitude + s[:, 4]
    # the command flown during step k is actions[k]; the last state keeps the last command's bank
    if nv_max is None:
        na = np.clip(np.asarray(trajectory.actions, dtype=np.float64).reshape(-1), -1.0, 1.0) * na_max
        bank = np.degrees(np.arctan(np.concatenate([na, na[-1:]] if na.size else [np.zeros(1)])))
    else:
        bank = _climb_bank(trajectory, s, na_max, nv_max)
    heading = np.mod(-np.degrees(s[:, 2]), 360.0)
    pitch = np.degrees(s[:, 1])
    lines = [
        "FileType=text/acmi/tacview",
        "FileVersion=2.2",
        f"0,ReferenceTime={REFERENCE_TIME}",
        f"0,ReferenceLatitude={_fmt(origin.latitude)},ReferenceLongitude={_fmt(origin.longitude)}",
        f"0,Title={title}",
        "0,Author=ddpg-uav",
    ]
    radius = f",Radius={_fmt(ring_radius)}" if ring_radius is not None else ""
    moving = None if target_poses is None else _moving_target_lines(trajectory, target_poses, altitude, origin, g)
    for k in range(s.shape[0]):
        lines.append(f"#{_fmt(round(k * trajectory.dt, 6))}")
        t = "|".join(_fmt(v) for v in (dlon[k], dlat[k], altitude[k], bank[k], pitch[k], heading[k]))
        props = ",Type=Air+FixedWing,Name=UAV,Color=Blue" if k == 0 else ""
        lines.append(f"1,T={t}{props}")
        if moving is not None:
            lines.append(moving[k] + (f",Type=Air+FixedWing,Name=Target,Color=Red{radius}" if k == 0 else ""))
        elif k == 0:
            lines.append(_target_line(trajectory, task, s, origin, altitude[0]) + radius)
    return "\n".join(lines) + "\n"


def _moving_target_lines(
    trajectory: Trajectory, poses: np.ndarray, altitude: np.ndarray, origin: GeoOrigin, g: float
) -> list[str]:
    """Object 2's ``T=`` line at each recorded state of a moving target: its (x, z, psi_T) ``poses`` at our
    altitude (it flies level at our height), banked by the turn it flies over the next decision (the last state
    keeps the last one's)."""
    poses = np.asarray(poses, dtype=np.float64)
    if poses.shape != (len(altitude), 3):
        raise ValueError(f"target_poses must have shape ({len(altitude)}, 3) (x, z, psi_T), got {poses.shape}")
    dlat, dlon = local_to_geo(poses[:, 0], poses[:, 1], origin)
    speed = float(np.asarray(trajectory.target, dtype=np.float64).reshape(-1)[SPEED])
    rate = wrap_angle(np.diff(poses[:, 2])) / trajectory.dt
    rate = np.concatenate([rate, rate[-1:]]) if rate.size else np.zeros(1)
    bank = np.degrees(np.arctan(-speed * rate / g))  # N_T = -v_T dpsi_T/dt / g, > 0 a right turn
    heading = np.mod(-np.degrees(poses[:, 2]), 360.0)
    return [
        "2,T=" + "|".join(_fmt(v) for v in (dlon[k], dlat[k], altitude[k], bank[k], 0.0, heading[k]))
        for k in range(len(altitude))
    ]


def _climb_bank(trajectory: Trajectory, s: np.ndarray, na_max: float, nv_max: float) -> np.ndarray:
    """The bank angle [deg] at each recorded state of a 3-D flight: atan2(N_a, cos(theta) + N_v) of the command
    flown from it (the last state keeps the last command's)."""
    a = np.clip(np.asarray(trajectory.actions, dtype=np.float64).reshape(-1, 2), -1.0, 1.0)
    if not a.size:
        return np.zeros(1)
    a = np.concatenate([a, a[-1:]])
    return np.degrees(np.arctan2(a[:, 0] * na_max, np.cos(s[: len(a), 1]) + a[:, 1] * nv_max))


def _target_line(trajectory: Trajectory, task: str, s: np.ndarray, origin: GeoOrigin, altitude: float) -> str:
    target = np.asarray(trajectory.target, dtype=np.float64).reshape(-1)
    if task in ("position3d", "endpoint3d"):  # (x, y, z[, psi_T]): the point at its own altitude
        lat, lon = local_to_geo(target[0:1], target[2:3], origin)
        altitude = origin.altitude + float(target[1])
        name = "Target" if task == "position3d" else f"Target entry heading {math.degrees(-target[3]) % 360.0:.0f} deg"
    elif task in ("position", "endpoint"):
        lat, lon = local_to_geo(target[0:1], target[1:2], origin)
        name = "Target" if task == "position" else f"Target entry heading {math.degrees(-target[2]) % 360.0:.0f} deg"
    else:  # attitude: a marker ahead of the start on the target heading psi_T
        psi_t = float(target[0])
        north = s[0, 3] + HEADING_MARKER_DISTANCE * math.cos(psi_t)
        east = s[0, 5] - HEADING_MARKER_DISTANCE * math.sin(psi_t)
        lat, lon = local_to_geo(np.array([north]), np.array([east]), origin)
        name = f"Target heading {math.degrees(-psi_t) % 360.0:.0f} deg"
    t = "|".join(_fmt(v) for v in (float(lon[0]), float(lat[0]), altitude))
    return f"2,T={t},Type=Navaid+Static+Waypoint,Name={name},Color=Red"


def write_acmi_files(
    out_dir: Path, trajectories: list[Trajectory], task: str, params: Any, label: str, origin: GeoOrigin = ORIGIN
) -> list[Path]:
    """``<out_dir>/acmi/episode_<k>.acmi`` for each recorded episode; the position and endpoint tasks' target
    carries the success ring ``d_min`` as its Radius (the endpoint task's name gives its entry heading), the
    moving-target tasks' target flies its own track with the d_min disc."""
    acmi_dir = out_dir / "acmi"
    acmi_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, trajectory in enumerate(trajectories):
        outcome = "success" if trajectory.success else "no success"
        title = f"{label}: {task} episode {k} ({outcome})"
        moving = task in MOVING_TARGET_TASKS
        ring = float(params.d_min) if moving or task in ("position", "endpoint", "position3d", "endpoint3d") else None
        nv_max = float(params.nv_max) if task in ("position3d", "endpoint3d") else None
        poses = target_track(trajectory, params) if moving else None
        text = acmi_text(trajectory, task, float(params.na_max), title, ring, origin, nv_max, poses, float(params.g))
        path = acmi_dir / f"episode_{k}.acmi"
        path.write_text(text)
        paths.append(path)
    return paths
