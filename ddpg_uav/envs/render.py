"""Top-down frames of a flight, as the Fig. 8 / Fig. 9 figures draw it: east to the right, north up.

One :class:`TopDownRenderer` per env keeps a matplotlib figure (Agg canvas, no display needed): the axes and
the target are drawn once per episode and cached, and each frame draws only the track, the aircraft and the
title over that background (blitting). Position task: the arena, the target and its
success ring D_min, the track so far, the aircraft pointing along its heading. Attitude task: the track around
the start point, the current heading and the target heading psi_T as arrows from the start.
"""

from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.markers import MarkerStyle
from matplotlib.patches import Circle
from matplotlib.path import Path

FRAME_PIXELS = 400  # square frames: 4 in at 100 dpi
ATTITUDE_VIEW = 3_000.0  # [m] half-width of the attitude task's view around the start point
POSITION_MARGIN = 1.3  # the position view spans the start-target distance this many times, around the target
# an arrowhead pointing north (up): a triangle alone does not show which way it points
AIRCRAFT = Path([(0.0, 1.0), (-0.5, -0.6), (0.0, -0.3), (0.5, -0.6), (0.0, 1.0)], closed=True)


class TopDownRenderer:
    """Frames (H, W, 3) uint8 of one aircraft; ``task`` is ``"position"``, ``"attitude"`` or ``"endpoint"`` (the
    view drawn: the moving-target tasks draw theirs as the endpoint task's, a ring and a heading, at the target's
    pose of the frame), ``name`` the task named in each frame's title (``task`` if None)."""

    def __init__(self, task: str, params: Any, pixels: int = FRAME_PIXELS, name: Optional[str] = None) -> None:
        if task not in ("position", "attitude", "endpoint"):
            raise ValueError(f"task must be 'position', 'attitude' or 'endpoint', got {task!r}")
        self.task, self.params, self.name = task, params, name or task
        self.fig = Figure(figsize=(pixels / 100, pixels / 100), dpi=100)
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes((0.14, 0.11, 0.82, 0.82))
        self.ax.set_aspect("equal")
        self.ax.set_xlabel("east [km]", fontsize=8)
        self.ax.set_ylabel("north [km]", fontsize=8)
        self.ax.tick_params(labelsize=7)
        (self.track,) = self.ax.plot([], [], color="tab:blue", lw=1.2)
        (self.aircraft,) = self.ax.plot([], [], ls="", marker=MarkerStyle(AIRCRAFT), ms=14, color="tab:blue")
        self.title = self.ax.set_title("", fontsize=8)
        for artist in (self.track, self.aircraft, self.title):
            artist.set_animated(True)  # drawn over a cached background: a frame redraws only these three
        self._background: Any = None
        self._target_key: Optional[tuple[float, ...]] = None
        self._target_artists: list[Any] = []
        self._origin: Optional[tuple[float, float]] = None

    def _draw_target(self, target: np.ndarray, start: tuple[float, float]) -> None:
        for artist in self._target_artists:
            artist.remove()
        p, km = self.params, 1e-3
        if self.task in ("position", "endpoint"):
            tx, tz = float(target[0]), float(target[1])
            self._target_artists = [
                self.ax.add_patch(Circle((tz * km, tx * km), p.d_min * km, fill=False, color="tab:red", lw=1)),
                self.ax.plot([tz * km], [tx * km], "x", color="tab:red", ms=8)[0],
            ]
            if self.task == "endpoint":  # the entry heading psi_T, drawn through the ring
                psi_t, reach = float(target[2]), 2.0 * p.d_min * km
                start_xy = (tz * km + reach * math.sin(psi_t), tx * km - reach * math.cos(psi_t))
                tip = (tz * km - reach * math.sin(psi_t), tx * km + reach * math.cos(psi_t))
                arrowprops = {"arrowstyle": "->", "color": "tab:red", "lw": 1.5}
                arrow = self.ax.annotate("", xy=tip, xytext=start_xy, arrowprops=arrowprops, annotation_clip=False)
                self._target_artists.append(arrow)
            half = max(POSITION_MARGIN * math.hypot(start[0] - tx, start[1] - tz), 2.0 * p.d_min)
            self.ax.set_xlim((tz - half) * km, (tz + half) * km)
            self.ax.set_ylim((tx - half) * km, (tx + half) * km)
        else:
            x0, z0 = start
            psi_t = float(np.asarray(target).reshape(-1)[0])
            reach = 0.8 * ATTITUDE_VIEW * km
            dx, dz = reach * math.cos(psi_t), -reach * math.sin(psi_t)
            arrow = self.ax.annotate(
                "",
                xy=(z0 * km + dz, x0 * km + dx),
                xytext=(z0 * km, x0 * km),
                arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 1.5},
            )
            self._target_artists = [arrow]
            self.ax.set_xlim((z0 - ATTITUDE_VIEW) * km, (z0 + ATTITUDE_VIEW) * km)
            self.ax.set_ylim((x0 - ATTITUDE_VIEW) * km, (x0 + ATTITUDE_VIEW) * km)

    def frame(
        self, track_x: np.ndarray, track_z: np.ndarray, psi: float, target: np.ndarray, time_s: float
    ) -> np.ndarray:
        """The frame after ``track`` (local north x, east z [m], oldest first; the last point is now)."""
        start = (float(track_x[0]), float(track_z[0]))
        key = (*np.asarray(target, dtype=np.float64).reshape(-1).tolist(), *start)
        if key != self._target_key:
            self._draw_target(np.asarray(target), start)
            self._target_key = key
            self.canvas.draw()
            self._background = self.canvas.copy_from_bbox(self.fig.bbox)
        km = 1e-3
        self.track.set_data(np.asarray(track_z) * km, np.asarray(track_x) * km)
        self.aircraft.set_data([track_z[-1] * km], [track_x[-1] * km])
        # marker angle counter-clockwise on the plot = psi_c counter-clockwise from north (north up, east right)
        self.aircraft.set_marker(MarkerStyle(AIRCRAFT).rotated(deg=math.degrees(psi)))
        heading = math.degrees(-psi) % 360.0
        self.title.set_text(f"{self.name} task   t = {time_s:5.1f} s   heading {heading:5.1f} deg")
        self.canvas.restore_region(self._background)
        for artist in (self.track, self.aircraft, self.title):
            self.fig.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        self.fig.clear()


def fleet_frames(
    renderers: list[TopDownRenderer],
    task: str,
    params: Any,
    state: np.ndarray,
    target: np.ndarray,
    steps: np.ndarray,
    name: Optional[str] = None,
) -> tuple[np.ndarray, ...]:
    """One frame per aircraft of a vector env, of where each is now (``state`` (6, N), no track: the
    one-aircraft env keeps it), ``renderers`` made as more aircraft need one (``task``, ``name``: as
    :class:`TopDownRenderer`'s)."""
    while len(renderers) < state.shape[1]:
        renderers.append(TopDownRenderer(task, params, name=name))
    return tuple(
        renderers[i].frame(
            state[3, i : i + 1], state[5, i : i + 1], float(state[2, i]), target[i], steps[i] * params.dt
        )
        for i in range(state.shape[1])
    )
