"""Figures in the paper's layout: Fig. 8 (position task) and Fig. 9 (attitude task), and a return histogram.

Top-down maps put east (z) to the right and north (x) up, so a right turn (Na > 0) looks like one.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Optional

import matplotlib

matplotlib.use("Agg")  # files only: no display needed, in CI or over ssh
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ddpg_uav.envs import wrap_angle  # noqa: E402
from ddpg_uav.envs.intercept import MOVING_TARGET_TASKS  # noqa: E402
from ddpg_uav.envs.params import PositionParams  # noqa: E402
from ddpg_uav.envs.rewards import attitude_reward, position_reward  # noqa: E402
from ddpg_uav.evaluation.trajectory import STATE_PSI, STATE_X, STATE_Z, Trajectory, target_track  # noqa: E402
from ddpg_uav.files import atomic_path  # noqa: E402
from ddpg_uav.reference.optimum import endpoint_entry  # noqa: E402
from ddpg_uav.sim.dubins import WORDS, dubins_path_points, shortest_dubins  # noqa: E402


def paper_position_reward(traj: Trajectory, params: PositionParams) -> np.ndarray:
    """Eq. (11) along a trajectory, on the state after each decision: what Fig. 8's bottom row shows (the
    training reward may be its shaped form; this is the paper's own term whichever form was trained).
    ``traj.actions`` are env actions a in [-1, 1]; eq. (11) takes N_y = abs(N_a) = na_max * abs(a), as the env
    computes it (clipped to the action box first)."""
    after = traj.states[1:]
    distance = np.hypot(after[:, STATE_X] - traj.target[0], after[:, STATE_Z] - traj.target[1])
    overload = params.na_max * np.abs(np.clip(traj.actions[:, 0], -1.0, 1.0))
    return position_reward(distance, overload, params.d_max, params.na_max, params.w_distance, params.w_overload)


def paper_attitude_reward(traj: Trajectory) -> np.ndarray:
    """Eq. (13) along a trajectory, on the state after each decision (Fig. 9's reward curve)."""
    return attitude_reward(wrap_angle(float(traj.target) - traj.states[1:, STATE_PSI]))


def position_figure(trajectories: Sequence[Trajectory], params: PositionParams) -> Figure:
    """Fig. 8 layout: trajectories with start (red), end (green) and the endpoint ring; eq. (11) below."""
    d_min = params.d_min
    cols = max(len(trajectories), 1)
    fig, axes = plt.subplots(2, cols, figsize=(3.6 * cols, 6.4), squeeze=False)
    for col, traj in enumerate(trajectories):
        top, bottom = axes[0, col], axes[1, col]
        x_km, z_km = traj.states[:, STATE_X] / 1e3, traj.states[:, STATE_Z] / 1e3
        tx, tz = traj.target[0] / 1e3, traj.target[1] / 1e3
        top.plot(z_km, x_km, "r-", lw=1.5, label="trajectory")
        top.plot(z_km[0], x_km[0], "o", color="red", label="start")
        top.plot(z_km[-1], x_km[-1], "o", color="green", label="end")
        top.add_patch(plt.Circle((tz, tx), d_min / 1e3, fill=False, ls="--", color="k", label="endpoint ring"))
        top.plot(tz, tx, "k+")
        top.set_aspect("equal", adjustable="datalim")
        top.set_xlabel("z (east) [km]")
        top.set_ylabel("x (north) [km]")
        top.set_title(f"{'success' if traj.success else 'failure'}, {len(traj.rewards)} steps", fontsize=9)
        bottom.plot(np.arange(1, len(traj.rewards) + 1) * traj.dt, paper_position_reward(traj, params), "b-")
        bottom.set_xlabel("time [s]")
        bottom.set_ylabel("reward, eq. (11)")
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle("Position task: test episodes, a = mu(s) (eq. 25)")
    fig.tight_layout()
    return fig


def attitude_figure(trajectories: Sequence[Trajectory]) -> Figure:
    """Fig. 9 layout: trajectories with final (green) and target (blue) heading lines; heading and reward below."""
    cols = max(len(trajectories), 1)
    fig, axes = plt.subplots(2, cols, figsize=(3.6 * cols, 6.4), squeeze=False)
    for col, traj in enumerate(trajectories):
        top, bottom = axes[0, col], axes[1, col]
        x_km, z_km = traj.states[:, STATE_X] / 1e3, traj.states[:, STATE_Z] / 1e3
        psi_end, psi_target = float(wrap_angle(traj.states[-1, STATE_PSI])), float(wrap_angle(traj.target))
        span = max(np.ptp(x_km), np.ptp(z_km), 1.0)
        top.plot(z_km, x_km, "r-", lw=1.5, label="trajectory")
        top.plot(z_km[0], x_km[0], "o", color="red", label="start")
        for psi, style, label in ((psi_end, "g:", "final heading"), (psi_target, "b:", "target heading")):
            # heading psi points along (dx, dz) = (cos psi, -sin psi)
            top.plot(
                [z_km[-1], z_km[-1] - span * np.sin(psi)],
                [x_km[-1], x_km[-1] + span * np.cos(psi)],
                style,
                lw=1.5,
                label=label,
            )
        top.set_aspect("equal", adjustable="datalim")
        top.set_xlabel("z (east) [km]")
        top.set_ylabel("x (north) [km]")
        top.set_title(f"end {np.degrees(psi_end):.1f} deg, target {np.degrees(psi_target):.1f} deg", fontsize=9)
        time = np.arange(len(traj.states)) * traj.dt
        heading_deg = np.degrees(np.unwrap(traj.states[:, STATE_PSI]))
        target_deg = np.degrees(psi_target) + 360.0 * np.round((heading_deg[-1] - np.degrees(psi_target)) / 360.0)
        bottom.plot(time, heading_deg, "r-", label="heading")
        bottom.axhline(target_deg, color="g", ls="--", label="target")
        bottom.set_xlabel("time [s]")
        bottom.set_ylabel("heading [deg]")
        twin = bottom.twinx()
        twin.plot(time[1:], paper_attitude_reward(traj), "b-", lw=0.8, alpha=0.6, label="reward")
        twin.set_ylabel("reward, eq. (13)")
    axes[0, 0].legend(fontsize=7, loc="best")
    axes[1, 0].legend(fontsize=7, loc="best")
    fig.suptitle("Attitude task: test episodes, a = mu(s) (eq. 25)")
    fig.tight_layout()
    return fig


def endpoint_figure(trajectories: Sequence[Trajectory], params: Any) -> Figure:
    """Fig. 8 layout for the endpoint task: the position figure, with the target heading psi_T drawn through the
    ring (blue), the optimal (Dubins) path from each start dashed (:func:`ddpg_uav.reference.optimum.endpoint_entry`),
    and each episode's final heading error in its title."""
    fig = position_figure(trajectories, params)
    radius = params.speed**2 / (params.g * params.na_max)
    for traj, top in zip(trajectories, fig.axes[: len(trajectories)]):  # the top row comes first
        tx, tz, psi_t = (float(v) for v in traj.target[:3])
        s0 = traj.states[0]
        _, entry = endpoint_entry(
            s0[STATE_X],
            s0[STATE_Z],
            s0[STATE_PSI],
            tx,
            tz,
            psi_t,
            params.speed,
            params.na_max,
            params.d_min,
            params.heading_tolerance,
            params.g,
        )
        start = np.array([s0[STATE_X], s0[STATE_Z], s0[STATE_PSI]])
        best = shortest_dubins(start, entry.reshape(1, 3), radius)
        path = dubins_path_points(start, WORDS[int(best.word[0])], best.segments[0], radius)
        top.plot(path[:, 1] / 1e3, path[:, 0] / 1e3, "k--", lw=1.0, label="optimal path")
        reach = 2.0 * params.d_min / 1e3
        dz, dx = -reach * np.sin(psi_t), reach * np.cos(psi_t)  # psi_c along (dx, dz) = (cos, -sin)
        top.annotate(
            "",
            xy=(tz / 1e3 + dz, tx / 1e3 + dx),
            xytext=(tz / 1e3 - dz, tx / 1e3 - dx),
            arrowprops={"arrowstyle": "->", "color": "tab:blue", "lw": 1.5},
            annotation_clip=False,  # drawn even where its tip leaves the view
        )
        error = float(np.degrees(wrap_angle(psi_t - traj.states[-1, STATE_PSI])))
        top.set_title(f"{top.get_title()}, heading error {error:+.1f} deg", fontsize=8)
    fig.axes[0].legend(fontsize=7, loc="best")
    fig.suptitle("Endpoint task: test episodes, a = mu(s) (eq. 25); blue arrow: target heading; dashed: optimal path")
    return fig


def moving_target_figure(task: str, trajectories: Sequence[Trajectory], params: Any) -> Figure:
    """The moving-target tasks' test episodes: our track (red) and the target's (blue, dotted), the d_min circle
    around the target where the episode ended (and its heading, for the tail entry); the range below."""
    cols = max(len(trajectories), 1)
    fig, axes = plt.subplots(2, cols, figsize=(3.6 * cols, 6.4), squeeze=False)
    for col, traj in enumerate(trajectories):
        top, bottom = axes[0, col], axes[1, col]
        target = target_track(traj, params)
        x_km, z_km = traj.states[:, STATE_X] / 1e3, traj.states[:, STATE_Z] / 1e3
        top.plot(z_km, x_km, "r-", lw=1.5, label="trajectory")
        top.plot(target[:, 1] / 1e3, target[:, 0] / 1e3, "b:", lw=1.5, label="target")
        top.plot(z_km[0], x_km[0], "o", color="red", label="start")
        top.plot(target[0, 1] / 1e3, target[0, 0] / 1e3, "o", color="blue")
        tx, tz, psi_t = target[-1]
        top.add_patch(plt.Circle((tz / 1e3, tx / 1e3), params.d_min / 1e3, fill=False, ls="--", color="k"))
        if task == "tail_entry":
            reach = 2.0 * params.d_min / 1e3
            top.annotate(
                "",
                xy=(tz / 1e3 - reach * np.sin(psi_t), tx / 1e3 + reach * np.cos(psi_t)),
                xytext=(tz / 1e3, tx / 1e3),
                arrowprops={"arrowstyle": "->", "color": "tab:blue", "lw": 1.5},
                annotation_clip=False,
            )
        top.set_aspect("equal", adjustable="datalim")
        top.set_xlabel("z (east) [km]")
        top.set_ylabel("x (north) [km]")
        top.set_title(f"{'success' if traj.success else 'failure'}, {len(traj.rewards)} steps", fontsize=9)
        distance = np.hypot(traj.states[:, STATE_X] - target[:, 0], traj.states[:, STATE_Z] - target[:, 1])
        bottom.plot(np.arange(len(distance)) * traj.dt, distance / 1e3, "b-")
        bottom.axhline(params.d_min / 1e3, color="k", ls="--", lw=1.0)
        bottom.set_xlabel("time [s]")
        bottom.set_ylabel("range [km]")
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{task} task: test episodes, a = mu(s) (eq. 25); dashed: d_min around the target at the end")
    fig.tight_layout()
    return fig


def horizontal_distance_flown(states: np.ndarray) -> np.ndarray:
    """(T+1,) the horizontal path length [m] flown from the start to each recorded state."""
    steps = np.hypot(np.diff(states[:, STATE_X]), np.diff(states[:, STATE_Z]))
    return np.concatenate([[0.0], np.cumsum(steps)])


def climb_figure(task: str, trajectories: Sequence[Trajectory], params: Any) -> Figure:
    """The 3-D tasks' test episodes: the plan view (Fig. 8's: track, start, end, the success sphere's circle at
    the target's height and, for ``endpoint3d``, the target heading) above the side view, altitude against the
    horizontal distance flown, with the target's altitude and the sphere's vertical extent around it."""
    cols = max(len(trajectories), 1)
    fig, axes = plt.subplots(2, cols, figsize=(3.6 * cols, 6.4), squeeze=False)
    d_min = params.d_min / 1e3
    for col, traj in enumerate(trajectories):
        top, bottom = axes[0, col], axes[1, col]
        x_km, z_km = traj.states[:, STATE_X] / 1e3, traj.states[:, STATE_Z] / 1e3
        tx, ty, tz = (float(v) / 1e3 for v in traj.target[:3])
        top.plot(z_km, x_km, "r-", lw=1.5, label="trajectory")
        top.plot(z_km[0], x_km[0], "o", color="red", label="start")
        top.plot(z_km[-1], x_km[-1], "o", color="green", label="end")
        top.add_patch(plt.Circle((tz, tx), d_min, fill=False, ls="--", color="k", label="success sphere"))
        top.plot(tz, tx, "k+")
        if task == "endpoint3d":
            psi_t, reach = float(traj.target[3]), 2.0 * d_min
            top.annotate(
                "",
                xy=(tz - reach * np.sin(psi_t), tx + reach * np.cos(psi_t)),  # psi_c along (dx, dz) = (cos, -sin)
                xytext=(tz + reach * np.sin(psi_t), tx - reach * np.cos(psi_t)),
                arrowprops={"arrowstyle": "->", "color": "tab:blue", "lw": 1.5},
                annotation_clip=False,
            )
        top.set_aspect("equal", adjustable="datalim")
        top.set_xlabel("z (east) [km]")
        top.set_ylabel("x (north) [km]")
        top.set_title(f"{'success' if traj.success else 'failure'}, {len(traj.rewards)} steps", fontsize=9)
        flown = horizontal_distance_flown(traj.states) / 1e3
        bottom.axhspan(ty - d_min, ty + d_min, color="0.9", label="target altitude +- d_min")
        bottom.axhline(ty, color="k", ls="--", lw=1.0)
        bottom.plot(flown, traj.states[:, 4] / 1e3, "r-", lw=1.5)
        bottom.plot(flown[0], traj.states[0, 4] / 1e3, "o", color="red")
        bottom.plot(flown[-1], traj.states[-1, 4] / 1e3, "o", color="green")
        bottom.set_xlabel("horizontal distance flown [km]")
        bottom.set_ylabel("altitude y [km]")
    axes[0, 0].legend(fontsize=7, loc="best")
    axes[1, 0].legend(fontsize=7, loc="best")
    arrow = "; blue arrow: target heading" if task == "endpoint3d" else ""
    fig.suptitle(f"{task} task: test episodes, a = mu(s) (eq. 25); plan view above, side view below{arrow}")
    fig.tight_layout()
    return fig


def episodes_figure(task: str, params: Any, trajectories: Sequence[Trajectory]) -> Figure:
    """The paper-style figure of a UAV task's test episodes: Fig. 8 for ``position`` (and ``endpoint``, with
    the target heading), Fig. 9 for ``attitude``, :func:`moving_target_figure` for ``intercept`` and
    ``tail_entry``, :func:`climb_figure` for ``position3d`` and ``endpoint3d``."""
    if task == "position":
        return position_figure(trajectories, params)
    if task == "endpoint":
        return endpoint_figure(trajectories, params)
    if task == "attitude":
        return attitude_figure(trajectories)
    if task in ("intercept", "tail_entry"):
        return moving_target_figure(task, trajectories, params)
    if task in ("position3d", "endpoint3d"):
        return climb_figure(task, trajectories, params)
    raise ValueError(
        f"task must be 'position3d', 'endpoint3d', 'position', 'attitude', 'endpoint', 'intercept' or 'tail_entry', "
        f"got {task!r}"
    )


def flight_model_figure(
    task: str, params: Any, flown: Sequence[Trajectory], point_mass: Sequence[Trajectory], label: str
) -> Figure:
    """Top-down tracks of the same starts flown on two flight models: ``flown`` (solid, named ``label``) over the
    point mass (dashed); below, the N_a command each received, and the altitude of the ``flown`` aircraft."""
    cols = max(len(flown), 1)
    fig, axes = plt.subplots(2, cols, figsize=(3.6 * cols, 6.4), squeeze=False)
    for col, (ours, ref) in enumerate(zip(flown, point_mass)):
        top, bottom = axes[0, col], axes[1, col]
        for traj, style, name in ((ref, "k--", "point mass"), (ours, "r-", label)):
            top.plot(traj.states[:, STATE_Z] / 1e3, traj.states[:, STATE_X] / 1e3, style, lw=1.3, label=name)
        top.plot(ours.states[0, STATE_Z] / 1e3, ours.states[0, STATE_X] / 1e3, "o", color="red", label="start")
        if task in ("position", "endpoint"):
            tz, tx = ours.target[1] / 1e3, ours.target[0] / 1e3
            top.add_patch(plt.Circle((tz, tx), params.d_min / 1e3, fill=False, ls=":", color="k", label="ring"))
            top.plot(tz, tx, "k+")
        elif task in MOVING_TARGET_TASKS:  # the target's track in each flight (an evader reacts to ours)
            for traj, style, name in ((ref, "b:", "target (point mass)"), (ours, "b-", f"target ({label})")):
                track = target_track(traj, params)
                top.plot(track[:, 1] / 1e3, track[:, 0] / 1e3, style, lw=0.9, label=name)
        top.set_aspect("equal", adjustable="datalim")
        top.set_xlabel("z (east) [km]")
        top.set_ylabel("x (north) [km]")
        verdict = {True: "success", False: "failure"}
        top.set_title(
            f"{label} {verdict[ours.success]} {len(ours.rewards)} steps\n"
            f"point mass {verdict[ref.success]} {len(ref.rewards)} steps",
            fontsize=8,
        )
        for traj, style in ((ref, "k--"), (ours, "r-")):
            bottom.plot(
                np.arange(1, len(traj.actions) + 1) * traj.dt, params.na_max * traj.actions[:, 0], style, lw=0.8
            )
        bottom.set_xlabel("time [s]")
        bottom.set_ylabel("N_a command [g]")
        twin = bottom.twinx()
        altitude = ours.states[:, 4] - ours.states[0, 4]
        twin.plot(np.arange(len(altitude)) * ours.dt, altitude, "b-", lw=0.8, alpha=0.7)
        twin.set_ylabel(f"{label} altitude change [m]", color="b")
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{task} task: the same policy and starts on {label} (solid) and the point mass (dashed)")
    fig.tight_layout()
    return fig


def histogram(values: np.ndarray, title: str, xlabel: str, reference: Optional[float] = None) -> Figure:
    """30-bin histogram of ``values``; ``reference``: a value marked with a dashed line (the optimum's 1.0)."""
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.hist(values, bins=30, color="tab:blue")
    if reference is not None:
        ax.axvline(reference, color="k", ls="--", lw=1.0)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("episodes")
    ax.set_title(title)
    fig.tight_layout()
    return fig


def save_figure(fig: Figure, path: Path) -> Path:
    """Write ``fig`` to ``path`` (its format from the suffix) atomically: a symlink there is replaced, never
    written through."""
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format=path.suffix.lstrip(".") or None)
    finally:
        plt.close(fig)
    return path
