"""Frames of a flight. Plan views as the Fig. 8 / Fig. 9 figures draw them: east to the right, north up.

One renderer per env keeps a matplotlib figure (Agg canvas, no display needed): the axes and the target are drawn
once per episode and cached, and each frame draws only the track, the aircraft and the title over that background
(blitting). :class:`TopDownRenderer`, the planar tasks: position task, the arena, the target and its success ring
D_min, the track so far, the aircraft pointing along its heading; attitude task, the track around the start
point, the current heading and the target heading psi_T as arrows from the start. :class:`ClimbRenderer`, the
3-D tasks: that plan view over a side view, altitude against the horizontal distance flown, between the ground
and the ceiling. :func:`make_renderer` picks one for an env's ``render_task``.
"""

from __future__ import annotations

import math
from typing import Any, Optional, Protocol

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
PLANAR_VIEWS = ("position", "attitude", "endpoint")  # drawn by TopDownRenderer (the moving targets as endpoint)
CLIMB_VIEWS = ("position3d", "endpoint3d")  # the 3-D tasks, drawn by ClimbRenderer
CLIMB_PIXELS = (400, 600)  # (width, height) of a 3-D frame: the square plan view over the side view
VIEW_GROWTH = 1.5  # a 3-D frame's view grows by this factor, in steps, when the flight would leave it
VIEW_EDGE = 1.05  # ... so that the aircraft keeps this much room (as a factor of its distance) to the edge
SIDE_LEAD = 0.03  # the side view starts this fraction of its length before the start: the marker there shows whole


class FlightRenderer(Protocol):
    """What an env needs of a renderer: a frame of the flight so far, and letting go of the figure."""

    def track_frame(self, states: np.ndarray, target: np.ndarray, time_s: float) -> np.ndarray:
        """The frame (H, W, 3) uint8 after ``states`` (k, 6) rows (v, theta, psi, x, y, z), oldest first."""
        ...

    def close(self) -> None:
        """Free the figure."""
        ...


def draw_ring(ax: Any, tx: float, tz: float, d_min: float, psi_t: Optional[float]) -> list[Any]:
    """The target as a plan view draws it on ``ax`` (east [km] right, north [km] up): its success ring of radius
    ``d_min`` [m] around (tx, tz) [m], a cross at its centre and, if ``psi_t`` is given, the entry heading as an
    arrow through the ring; the artists drawn."""
    km = 1e-3
    artists: list[Any] = [
        ax.add_patch(Circle((tz * km, tx * km), d_min * km, fill=False, color="tab:red", lw=1)),
        ax.plot([tz * km], [tx * km], "x", color="tab:red", ms=8)[0],
    ]
    if psi_t is not None:  # the entry heading psi_T, drawn through the ring
        reach = 2.0 * d_min * km
        start_xy = (tz * km + reach * math.sin(psi_t), tx * km - reach * math.cos(psi_t))
        tip = (tz * km - reach * math.sin(psi_t), tx * km + reach * math.cos(psi_t))
        arrowprops = {"arrowstyle": "->", "color": "tab:red", "lw": 1.5}
        artists.append(ax.annotate("", xy=tip, xytext=start_xy, arrowprops=arrowprops, annotation_clip=False))
    return artists


def grown_span(base: float, needed: float) -> float:
    """base VIEW_GROWTH^k [m] for the least k >= 0 that reaches ``needed`` (``base`` if ``needed`` is not finite).
    A view sized so is a function of the track so far alone: an env's frame k and an animation's frame k are the
    same picture whichever frames were drawn before."""
    if not (base > 0.0 and math.isfinite(base)):
        raise ValueError(f"a view's base span must be finite and > 0, got {base}")
    span = base
    while math.isfinite(needed) and span < needed:
        span *= VIEW_GROWTH
    return span


class TopDownRenderer:
    """Frames (H, W, 3) uint8 of one aircraft; ``task`` is ``"position"``, ``"attitude"`` or ``"endpoint"`` (the
    view drawn: the moving-target tasks draw theirs as the endpoint task's, a ring and a heading, at the target's
    pose of the frame), ``name`` the task named in each frame's title (``task`` if None)."""

    def __init__(self, task: str, params: Any, pixels: int = FRAME_PIXELS, name: Optional[str] = None) -> None:
        if task not in PLANAR_VIEWS:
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
            psi_t = float(target[2]) if self.task == "endpoint" else None
            self._target_artists = draw_ring(self.ax, tx, tz, p.d_min, psi_t)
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

    def track_frame(self, states: np.ndarray, target: np.ndarray, time_s: float) -> np.ndarray:
        """:meth:`frame` of the flight ``states`` (k, 6) rows (v, theta, psi, x, y, z), oldest first."""
        return self.frame(states[:, 3], states[:, 5], float(states[-1, 2]), target, time_s)

    def close(self) -> None:
        """Free the figure."""
        self.fig.clear()


class ClimbRenderer:
    """Frames (H, W, 3) uint8 of one aircraft of a 3-D task, ``task`` ``"position3d"`` or ``"endpoint3d"``.

    The plan view (:class:`TopDownRenderer`'s position or endpoint view: the track so far, the aircraft along its
    heading, the target's ring d_min and, for ``endpoint3d``, its entry heading psi_T) over the side view: altitude
    y [km] against the horizontal distance flown [km], the aircraft along its flight path, the target's altitude
    and the sphere's height d_min around it, the ground (y = 0) and the ceiling (``arena_height``). Each view
    grows in steps (:func:`grown_span`) where the flight would leave it. ``name``: the task named in each frame's
    title (``task`` if None).
    """

    def __init__(
        self, task: str, params: Any, pixels: tuple[int, int] = CLIMB_PIXELS, name: Optional[str] = None
    ) -> None:
        if task not in CLIMB_VIEWS:
            raise ValueError(f"task must be one of {CLIMB_VIEWS}, got {task!r}")
        self.task, self.params, self.name = task, params, name or task
        self.target_width = 3 if task == "position3d" else 4  # [x, y, z] or [x, y, z, psi_T]
        width, height = pixels
        self.fig = Figure(figsize=(width / 100, height / 100), dpi=100)
        self.canvas = FigureCanvasAgg(self.fig)
        self.plan = self.fig.add_axes((0.15, 0.40, 0.80, 0.54))
        self.plan.set_aspect("equal")
        self.plan.set_xlabel("east [km]", fontsize=8)
        self.plan.set_ylabel("north [km]", fontsize=8)
        self.side = self.fig.add_axes((0.15, 0.075, 0.80, 0.22))
        self.side.set_xlabel("horizontal distance flown [km]", fontsize=8)
        self.side.set_ylabel("altitude y [km]", fontsize=8)
        for ax in (self.plan, self.side):
            ax.tick_params(labelsize=7)
        self._draw_ground_and_ceiling()
        (self.plan_track,) = self.plan.plot([], [], color="tab:blue", lw=1.2)
        (self.plan_aircraft,) = self.plan.plot([], [], ls="", marker=MarkerStyle(AIRCRAFT), ms=14, color="tab:blue")
        (self.side_track,) = self.side.plot([], [], color="tab:blue", lw=1.2)
        (self.side_aircraft,) = self.side.plot([], [], ls="", marker=MarkerStyle(AIRCRAFT), ms=12, color="tab:blue")
        self.title = self.fig.text(0.5, 0.985, "", ha="center", va="top", fontsize=8)
        self._animated = (self.plan_track, self.plan_aircraft, self.side_track, self.side_aircraft, self.title)
        for artist in self._animated:
            artist.set_animated(True)  # drawn over a cached background: a frame redraws only these
        self._background: Any = None
        self._view_key: Optional[tuple[float, ...]] = None
        self._target_artists: list[Any] = []
        self._side_scale = (1.0, 1.0)  # display pixels per km along the side view's axes

    def _draw_ground_and_ceiling(self) -> None:
        """The side view's fixed parts: its altitude range, the ground below y = 0 and the ceiling above
        ``arena_height`` (leaving through either ends an episode), each named inside the view."""
        top = self.params.arena_height * 1e-3
        pad = 0.06 * top
        self.side.set_ylim(-pad, top + pad)
        self.side.axhspan(-pad, 0.0, color="tan", lw=0)
        self.side.axhspan(top, top + pad, color="0.75", lw=0)
        along = self.side.get_yaxis_transform()  # x in axes fractions, y in km
        self.side.text(0.01, top, "ceiling", transform=along, fontsize=6, color="0.35", va="top")
        self.side.text(0.01, 0.0, "ground", transform=along, fontsize=6, color="saddlebrown", va="bottom")

    def _draw_views(self, target: np.ndarray, half: float, reach: float) -> None:
        """The background of the frames: the target in both views, the plan view ``half`` [m] around the target,
        the side view to ``reach`` [m] flown; then cached."""
        for artist in self._target_artists:
            artist.remove()
        km, d_min = 1e-3, self.params.d_min
        tx, ty, tz = (float(v) for v in target[:3])
        psi_t = float(target[3]) if self.target_width == 4 else None
        self._target_artists = draw_ring(self.plan, tx, tz, d_min, psi_t)
        self._target_artists += [
            self.side.axhspan((ty - d_min) * km, (ty + d_min) * km, color="tab:red", alpha=0.15, lw=0),
            self.side.axhline(ty * km, color="tab:red", ls="--", lw=1),
        ]
        self.plan.set_xlim((tz - half) * km, (tz + half) * km)
        self.plan.set_ylim((tx - half) * km, (tx + half) * km)
        self.side.set_xlim(-SIDE_LEAD * reach * km, reach * km)
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(self.fig.bbox)
        box = self.side.get_window_extent()
        (left, right), (low, high) = self.side.get_xlim(), self.side.get_ylim()
        self._side_scale = (box.width / (right - left), box.height / (high - low))

    def track_frame(self, states: np.ndarray, target: np.ndarray, time_s: float) -> np.ndarray:
        """The frame after the flight ``states`` (k >= 1, 6) rows (v, theta, psi, x, y, z) [m, rad], oldest first
        (the last row is now), to ``target`` (3,) [x, y, z] (``position3d``) or (4,) [x, y, z, psi_T]
        (``endpoint3d``) at ``time_s`` [s]."""
        s = np.asarray(states, dtype=np.float64)
        if s.ndim != 2 or s.shape[0] < 1 or s.shape[1] != 6:
            raise ValueError(f"states must have shape (k >= 1, 6) (v, theta, psi, x, y, z), got {s.shape}")
        t = np.asarray(target, dtype=np.float64).reshape(-1)
        if t.shape != (self.target_width,):
            names = "[x, y, z]" if self.target_width == 3 else "[x, y, z, psi_T]"
            raise ValueError(f"{self.task}'s target must have shape ({self.target_width},) {names}, got {t.shape}")
        p, km = self.params, 1e-3
        x, y, z = s[:, 3], s[:, 4], s[:, 5]
        tx, ty, tz = float(t[0]), float(t[1]), float(t[2])
        flown = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(z)))])
        # the views: the planar one's around the target, the side one the least path that makes the height up,
        # each grown where the flight so far would leave it
        start = math.hypot(float(x[0]) - tx, float(z[0]) - tz)
        climb = abs(ty - float(y[0])) / math.sin(p.theta_max)
        farthest = float(np.max(np.maximum(np.abs(x - tx), np.abs(z - tz))))
        half = grown_span(max(POSITION_MARGIN * start, 2.0 * p.d_min), VIEW_EDGE * farthest)
        reach = grown_span(POSITION_MARGIN * max(start, climb, p.d_min), VIEW_EDGE * float(flown[-1]))
        key = (*t.tolist(), half, reach)
        if key != self._view_key:
            self._draw_views(t, half, reach)
            self._view_key = key
        psi, theta = float(s[-1, 2]), float(s[-1, 1])
        self.plan_track.set_data(z * km, x * km)
        self.plan_aircraft.set_data([z[-1] * km], [x[-1] * km])
        # marker angle counter-clockwise on the plot = psi_c counter-clockwise from north (north up, east right)
        self.plan_aircraft.set_marker(MarkerStyle(AIRCRAFT).rotated(deg=math.degrees(psi)))
        self.side_track.set_data(flown * km, y * km)
        self.side_aircraft.set_data([flown[-1] * km], [y[-1] * km])
        # the side view's km are not the same length across and up: the flight path's angle on the screen
        sx, sy = self._side_scale
        on_screen = math.atan2(math.sin(theta) * sy, math.cos(theta) * sx)
        self.side_aircraft.set_marker(MarkerStyle(AIRCRAFT).rotated(deg=math.degrees(on_screen) - 90.0))
        heading = math.degrees(-psi) % 360.0
        self.title.set_text(
            f"{self.name} task   t = {time_s:5.1f} s   heading {heading:5.1f} deg   altitude {y[-1] * km:4.2f} km"
        )
        self.canvas.restore_region(self._background)
        for artist in self._animated:
            self.fig.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        """Free the figure."""
        self.fig.clear()


def make_renderer(view: str, params: Any, name: Optional[str] = None) -> FlightRenderer:
    """The renderer of an env's ``render_task`` ``view``: :class:`ClimbRenderer` for the 3-D tasks
    (:data:`CLIMB_VIEWS`), :class:`TopDownRenderer` for the planar views (:data:`PLANAR_VIEWS`)."""
    if view in CLIMB_VIEWS:
        return ClimbRenderer(view, params, name=name)
    if view in PLANAR_VIEWS:
        return TopDownRenderer(view, params, name=name)
    raise ValueError(f"view must be one of {PLANAR_VIEWS + CLIMB_VIEWS}, got {view!r}")


def fleet_frames(
    renderers: list[FlightRenderer],
    task: str,
    params: Any,
    state: np.ndarray,
    target: np.ndarray,
    steps: np.ndarray,
    name: Optional[str] = None,
) -> tuple[np.ndarray, ...]:
    """One frame per aircraft of a vector env, of where each is now (``state`` (6, N), no track: the
    one-aircraft env keeps it), ``renderers`` made as more aircraft need one (``task``, ``name``: as
    :func:`make_renderer`'s)."""
    while len(renderers) < state.shape[1]:
        renderers.append(make_renderer(task, params, name=name))
    return tuple(
        renderers[i].track_frame(state[:, i : i + 1].T, target[i], steps[i] * params.dt) for i in range(state.shape[1])
    )
