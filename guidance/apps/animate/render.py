"""3-D animation of an approach (matplotlib ``FuncAnimation``): GIF, or MP4 with ffmpeg.

The scene, in the display frame of the :class:`~guidance.apps.animate.approach.ApproachFrames`
(target's LVLH frame or target body frame, origin at the target's centre of mass):

* the target and the chaser as boxes with their body axes (x red, y green, z blue), their
  docking ports (a ring on the port face, a short stalk along the port axis);
* the approach cone (apex at the target port, opening along its axis, turning with the
  target) and the keep-out sphere;
* the chaser's travelled path (trail) and the path still to come (faint, dashed);
* the force acting on the chaser as an arrow from its centre of mass, its length
  ``fraction * view half-width * |F| / F_max`` so it stays readable at every zoom;
* a text overlay: time, playback speed-up, port distance (port to port; the CM range when
  the ports are unknown), speed seen in the display
  frame, thrust, and the run's outcome on the last frames;
* with VSCMG units (a run's ``vscmg.csv``), an inset: the gimbal angles of every unit over
  the run, the stored momentum ``|h|`` and the singularity measure ``m = det(C C^T)``, with
  a cursor at the frame's time.

Equal axis scaling (a cubic view box). The camera follows the pair and zooms in as the
range shrinks (view half-width smoothed over a few frames so it never jumps), or, with
``zoom=False``, shows the whole approach in one fixed view. Frames are the samples nearest
to ``n`` times spaced evenly over the run (``n = min(max_frames, samples)``), then
``hold_s`` seconds on the last state with the camera swinging round. The writer follows
the output's suffix: ``.gif`` (Pillow, always available), ``.mp4``/``.mov``/``.mkv``
(ffmpeg, when it is on ``PATH``). Files are written atomically.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from mpl_toolkits.mplot3d import proj3d
from mpl_toolkits.mplot3d.art3d import Line3D, Poly3DCollection
from mpl_toolkits.mplot3d.axes3d import Axes3D
from numpy.typing import NDArray
from PIL import Image

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.validation import check_nonnegative, check_positive
from guidance.apps.animate.approach import ApproachFrames, DisplayFrame
from guidance.apps.animate.scene import (
    arrow_head,
    body_axes,
    box_faces,
    cone_surface,
    port_axis,
    port_disc,
    sphere_wireframe,
)
from guidance.io.atomic import atomic_path

__all__ = [
    "GIF_SUFFIXES",
    "VIDEO_SUFFIXES",
    "AnimationOptions",
    "AnimationResult",
    "animate",
    "camera_path",
    "ffmpeg_available",
    "frame_indices",
    "render_still",
]


#: Output suffixes written with Pillow.
GIF_SUFFIXES = (".gif",)
#: Output suffixes written with ffmpeg.
VIDEO_SUFFIXES = (".mp4", ".m4v", ".mov", ".mkv")

_TARGET_FACE = "#d8b75a"  # gold foil
_TARGET_EDGE = "#6b5416"
_CHASER_FACE = "#7fa7d6"
#: Opacity of the target's faces while the chaser is behind it.
_SEE_THROUGH = 0.3
_CHASER_EDGE = "#1f3f66"
_AXIS_COLOURS = ("#d62728", "#2ca02c", "#1f77b4")
_CONE = "#2ca02c"
_KEEP_OUT = "#d62728"
_TRAIL = "#1f4e9c"
_THRUST = "#ff7f0e"
_PORT_T = "#b22222"
_PORT_C = "#e07b00"
_STATUS_COLOURS = {"docked": "#1a7f37", "safety_abort": "#c62828", "timed_out": "#b26a00"}

_LABELS = {
    DisplayFrame.LVLH: ("x radial [m]", "y along-track [m]", "z orbit normal [m]"),
    DisplayFrame.TARGET: ("x target [m]", "y target [m]", "z target [m]"),
}


@dataclass(frozen=True)
class AnimationOptions:
    """How the animation is rendered.

    Attributes:
        fps: frames per second of the output (integer: GIF frame times are whole ms).
        max_frames: most frames drawn for the motion (the hold frames come on top).
        dpi: dots per inch (the pixel size is ``size_in * dpi``, rounded to even numbers).
        size_in: figure width and height [inch].
        zoom: camera follows the pair and zooms in with the range; ``False``: one fixed
            view of the whole approach.
        hold_s: seconds on the final state at the end, the camera swinging round by
            ``hold_sweep_deg``.
        hold_sweep_deg: azimuth swept over the hold [deg].
        trail_s: length of the drawn trail [s] (``None``: the whole path so far).
        show_future: draw the path still to come (faint, dashed).
        elev_deg: camera elevation [deg].
        azim_deg: camera azimuth [deg] (``None``: a side view of the initial approach
            direction, 55 deg off it).
        vertical_axis: display axis drawn upwards (``None``: radial x in LVLH, the
            target's z in the target frame).
        thrust_arrow_fraction: longest thrust arrow as a fraction of the view half-width.
    """

    fps: int = 20
    max_frames: int = 200
    dpi: int = 100
    size_in: tuple[float, float] = (8.0, 6.0)
    zoom: bool = True
    hold_s: float = 1.5
    hold_sweep_deg: float = 40.0
    trail_s: float | None = None
    show_future: bool = True
    elev_deg: float = 22.0
    azim_deg: float | None = None
    vertical_axis: str | None = None
    thrust_arrow_fraction: float = 0.35

    def __post_init__(self) -> None:
        s = object.__setattr__
        for name, lo, hi in (("fps", 1, 120), ("dpi", 10, 600)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or not lo <= v <= hi:
                raise ModelParameterError(f"{name} = {v!r} must be an integer in [{lo}, {hi}]")
            s(self, name, int(v))
        n = self.max_frames
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ModelParameterError(f"max_frames = {n!r} must be an integer >= 1")
        if len(self.size_in) != 2:
            raise ModelParameterError(f"size_in = {self.size_in!r} must be (width, height)")
        s(self, "size_in", (check_positive(self.size_in[0], "size_in[0]", "inch"),
                            check_positive(self.size_in[1], "size_in[1]", "inch")))
        s(self, "hold_s", check_nonnegative(self.hold_s, "hold_s", "s"))
        s(self, "hold_sweep_deg", float(self.hold_sweep_deg))
        if self.trail_s is not None:
            s(self, "trail_s", check_positive(self.trail_s, "trail_s", "s"))
        s(self, "elev_deg", float(self.elev_deg))
        if self.vertical_axis is not None and self.vertical_axis not in ("x", "y", "z"):
            raise ModelParameterError(
                f"vertical_axis = {self.vertical_axis!r} must be 'x', 'y', 'z' or None"
            )
        s(self, "thrust_arrow_fraction",
          check_positive(self.thrust_arrow_fraction, "thrust_arrow_fraction"))

    @property
    def hold_frames(self) -> int:
        """Number of hold frames at the end."""
        return int(round(self.hold_s * self.fps))

    def pixel_size(self) -> tuple[int, int]:
        """Output width and height [px], even (video encoders need even sizes)."""
        w, h = (2 * max(8, int(round(x * self.dpi / 2))) for x in self.size_in)
        return w, h


@dataclass(frozen=True)
class AnimationResult:
    """What :func:`animate` wrote.

    Attributes:
        path: the output file.
        frames: frames written (motion + hold).
        motion_frames: frames showing the motion.
        fps: frames per second.
        writer: ``"pillow"`` or ``"ffmpeg"``.
        wall_s: wall time of the rendering [s].
        speedup: simulated seconds per second of playback.
    """

    path: Path
    frames: int
    motion_frames: int
    fps: int
    writer: str
    wall_s: float
    speedup: float


def ffmpeg_available() -> bool:
    """True when matplotlib finds the ``ffmpeg`` program (``PATH`` or
    ``rcParams['animation.ffmpeg_path']``)."""
    return bool(FFMpegWriter.isAvailable())


def frame_indices(t: Any, max_frames: int) -> NDArray[np.intp]:
    """Sample indices of the frames: the samples nearest to ``min(max_frames, N)`` times
    spaced evenly over ``[t_0, t_N-1]``, increasing, first and last sample included."""
    ts = np.asarray(t, dtype=float).reshape(-1)
    n = ts.size
    if n == 0:
        raise ModelParameterError("frame_indices: no samples")
    m = min(int(max_frames), n)
    if m <= 1 or ts[-1] <= ts[0]:
        return np.unique(np.linspace(0, n - 1, max(m, 1)).round().astype(np.intp))
    times = np.linspace(ts[0], ts[-1], m)
    idx = np.interp(times, ts, np.arange(n)).round().astype(np.intp)
    return np.unique(np.concatenate([[0], idx, [n - 1]]))


def _running_max(x: Arr, half: int) -> Arr:
    if half <= 0 or x.size <= 1:
        return x.copy()
    pad = np.pad(x, half, mode="edge")
    win = np.lib.stride_tricks.sliding_window_view(pad, 2 * half + 1)
    return np.asarray(win.max(axis=1))


def _smooth(x: Arr, half: int) -> Arr:
    """Moving average over ``2 half + 1`` samples (edges padded), along axis 0."""
    if half <= 0 or x.shape[0] <= 1:
        return x.copy()
    k = np.ones(2 * half + 1) / (2 * half + 1)
    pad = np.pad(x, [(half, half)] + [(0, 0)] * (x.ndim - 1), mode="edge")
    if x.ndim == 1:
        return np.convolve(pad, k, mode="valid")
    return np.stack([np.convolve(pad[:, j], k, mode="valid") for j in range(x.shape[1])],
                    axis=1)


def camera_path(frames: ApproachFrames, indices: Any, zoom: bool = True,
                margin: float = 1.25) -> tuple[Arr, Arr]:
    """View centre ``(n, 3)`` [m] and half-width ``(n,)`` [m] of the cubic view box at the
    frames ``indices``.

    Each frame's box holds both bodies (the bounding box of their corners, ``margin``
    times its half-extent, at least the larger body's size). With ``zoom`` the half-width
    is the running maximum over a window of about a tenth of the frames, then averaged in
    log space over the same window, and the centre averaged over it: the camera never
    jumps and, since the half-width is never below the running maximum's average, the
    bodies stay in view. Without ``zoom`` every frame gets the box of the whole approach.
    """
    idx = np.asarray(indices, dtype=np.intp)
    hc = 0.5 * float(np.linalg.norm(frames.chaser_box_m))
    ht = 0.5 * float(np.linalg.norm(frames.target_box_m))
    pos = frames.chaser_pos_m[idx]
    lo = np.minimum(pos - hc, -ht)
    hi = np.maximum(pos + hc, ht)
    floor = 1.2 * max(hc, ht)
    if not zoom:
        lo_all, hi_all = lo.min(axis=0), hi.max(axis=0)
        c = 0.5 * (lo_all + hi_all)
        w = max(margin * 0.5 * float(np.max(hi_all - lo_all)), floor)
        return np.broadcast_to(c, pos.shape).copy(), np.full(idx.size, w)
    c = 0.5 * (lo + hi)
    w = np.maximum(margin * 0.5 * np.max(hi - lo, axis=1), floor)
    half = max(1, idx.size // 20)
    w_max = _running_max(np.log(w), half)
    w_s = np.exp(_smooth(w_max, half))
    w_s = np.maximum(w_s, w)  # never cut a body off (smoothing can undershoot a spike)
    return _smooth(c, half), w_s


def _auto_azim(frames: ApproachFrames, vertical: str) -> float:
    """Azimuth [deg] 55 deg off the initial direction target -> chaser (horizontal part)."""
    d = frames.chaser_pos_m[0]
    i = "xyz".index(vertical)
    h1, h2 = d[(i + 1) % 3], d[(i + 2) % 3]
    if math.hypot(h1, h2) < 1e-9:
        return -60.0
    return math.degrees(math.atan2(h2, h1)) - 55.0


def _line(ax: Axes3D, pts: Arr | None = None, **kw: Any) -> Line3D:
    p = np.zeros((1, 3)) if pts is None else pts
    (ln,) = ax.plot(p[:, 0], p[:, 1], p[:, 2], axlim_clip=True, **kw)
    return ln


def _set_line(ln: Line3D, pts: Arr) -> None:
    if pts.shape[0] == 0:
        pts = np.full((1, 3), np.nan)
    ln.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])


class _Scene:
    """The figure and the artists of one animation, updated in place for each frame."""

    def __init__(self, frames: ApproachFrames, options: AnimationOptions,
                 indices: NDArray[np.intp]) -> None:
        self.f = frames
        self.o = options
        self.idx = indices
        self.n_motion = int(indices.size)
        self.n_hold = options.hold_frames
        self.center, self.half = camera_path(frames, indices, options.zoom)
        self.vertical = options.vertical_axis or (
            "x" if frames.frame is DisplayFrame.LVLH else "z")
        self.azim = (options.azim_deg if options.azim_deg is not None
                     else _auto_azim(frames, self.vertical))
        self.range = frames.port_distance_m
        # "range" is the distance between the centres of mass everywhere in the toolkit;
        # port to port it is the "port distance"
        self.range_label = "port dist" if frames.has_ports else "CM range"
        self.closing = (-np.gradient(self.range, frames.t) if len(frames) > 1
                        and frames.t[-1] > frames.t[0] else np.zeros(len(frames)))
        self.sphere: list[Line3D] = []
        self.speed = frames.speed_m_s
        self.thrust_mag = np.linalg.norm(frames.thrust_body_N, axis=1)
        t = frames.t
        playback = max(self.n_motion - 1, 1) / options.fps
        self.speedup = float((t[-1] - t[0]) / playback) if t[-1] > t[0] else 1.0
        self.cone_len = self._cone_length()

        w_px, h_px = options.pixel_size()
        fig = Figure(figsize=(w_px / options.dpi, h_px / options.dpi), dpi=options.dpi)
        FigureCanvasAgg(fig)
        self.fig = fig
        ax: Axes3D = fig.add_axes((0.0, 0.0, 1.0, 0.93), projection="3d",
                                  computed_zorder=False)
        self.ax = ax
        ax.set_box_aspect((1.0, 1.0, 1.0))
        ax.set_proj_type("persp", focal_length=1.6)
        labels = _LABELS[frames.frame]
        ax.set_xlabel(labels[0], fontsize=8, labelpad=-2)
        ax.set_ylabel(labels[1], fontsize=8, labelpad=-2)
        ax.set_zlabel(labels[2], fontsize=8, labelpad=-2)
        ax.tick_params(labelsize=7, pad=0)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_pane_color((0.95, 0.96, 0.98, 1.0))
            axis._axinfo["grid"]["color"] = (0.8, 0.8, 0.85, 1.0)
            axis._axinfo["grid"]["linewidth"] = 0.5

        self._static()
        self._dynamic()
        self._overlay()
        self._units_inset()
        self.update(0)

    # -- construction ---------------------------------------------------------------

    def _cone_length(self) -> float:
        """Largest cone length [m]: 1.5 keep-out radii (40 % of the largest range without
        a keep-out sphere), at least twice the target's size; each frame shortens it to fit
        the view."""
        f = self.f
        if not f.has_cone:
            return 0.0
        if f.keep_out_radius_m is not None:
            base = 1.5 * f.keep_out_radius_m
        else:
            base = 0.4 * float(np.max(np.linalg.norm(f.chaser_pos_m, axis=1)))
        return max(base, 2.0 * float(np.max(f.target_box_m)))

    def _static(self) -> None:
        f, ax = self.f, self.ax
        if f.keep_out_radius_m is not None:
            self.sphere = [
                _line(ax, pts, color=_KEEP_OUT, lw=0.6, alpha=0.4, zorder=1.0)
                for pts in sphere_wireframe(f.keep_out_radius_m, n_lat=3, n_lon=4,
                                            pole=self.vertical)
            ]
        path = f.chaser_pos_m
        self.future = _line(ax, path, color="0.45", lw=0.9, ls=(0, (3, 3)), zorder=1.5,
                            alpha=0.7 if self.o.show_future else 0.0)
        self.trail = _line(ax, path[:1], color=_TRAIL, lw=1.8, zorder=2.0)

    def _dynamic(self) -> None:
        f, ax = self.f, self.ax
        self.cone = Poly3DCollection(np.zeros((1, 3, 3)), facecolor=_CONE, alpha=0.12,
                                     edgecolor="none", zorder=1.2)
        self.cone_rim = _line(ax, None, color=_CONE, lw=0.9, alpha=0.8, zorder=1.3)
        self.cone_gens = [_line(ax, None, color=_CONE, lw=0.6, alpha=0.6, zorder=1.3)
                          for _ in range(4)]
        if f.has_cone:
            ax.add_collection3d(self.cone)
        self.target_box = Poly3DCollection(np.zeros((6, 4, 3)), edgecolor=_TARGET_EDGE,
                                           linewidth=0.7, zorder=3.0)
        self.chaser_box = Poly3DCollection(np.zeros((6, 4, 3)), edgecolor=_CHASER_EDGE,
                                           linewidth=0.7, zorder=3.1)
        for box, face, port, colour in ((self.target_box, _TARGET_FACE, f.target_port,
                                         _PORT_T),
                                        (self.chaser_box, _CHASER_FACE, f.chaser_port,
                                         _PORT_C)):
            colours = [face] * 6 + ([colour, "white"] if port is not None else [])
            box.set_facecolor(colours)
            ax.add_collection3d(box)
        self.t_axes = [_line(ax, None, color=c, lw=1.3, zorder=5.0) for c in _AXIS_COLOURS]
        self.c_axes = [_line(ax, None, color=c, lw=1.3, zorder=5.0) for c in _AXIS_COLOURS]
        self.t_port = _line(ax, None, color=_PORT_T, lw=1.8, zorder=5.0)
        self.c_port = _line(ax, None, color=_PORT_C, lw=1.8, zorder=5.0)
        self.thrust = _line(ax, None, color=_THRUST, lw=2.4, zorder=6.0)
        self.thrust_head = Poly3DCollection(np.zeros((8, 3, 3)), facecolor=_THRUST,
                                            edgecolor=_THRUST, linewidth=0.3, zorder=6.1)
        ax.add_collection3d(self.thrust_head)

    def _overlay(self) -> None:
        f, fig = self.f, self.fig
        head = f.title or "approach"
        frame = "target LVLH frame" if f.frame is DisplayFrame.LVLH else "target body frame"
        fig.text(0.012, 0.975, head, fontsize=10, fontweight="bold", va="top")
        fig.text(0.012, 0.935, frame, fontsize=8, color="0.35", va="top")
        self.info = fig.text(0.012, 0.03, "", fontsize=8.5, family="monospace", va="bottom",
                             bbox={"boxstyle": "round,pad=0.4", "fc": "white", "ec": "0.7",
                                   "alpha": 0.85})
        self.status = fig.text(0.5, 0.965, "", fontsize=13, fontweight="bold", ha="center",
                               va="top")
        handles: list[Artist] = [
            Patch(fc=_CHASER_FACE, ec=_CHASER_EDGE, label="chaser"),
            Patch(fc=_TARGET_FACE, ec=_TARGET_EDGE, label="target"),
            Line2D([], [], color=_TRAIL, lw=1.8, label="path"),
            Line2D([], [], color=_THRUST, lw=2.4, label="thrust"),
        ]
        if f.has_cone:
            handles.append(Patch(fc=_CONE, alpha=0.3, label="approach cone"))
        if f.keep_out_radius_m is not None:
            handles.append(Line2D([], [], color=_KEEP_OUT, lw=0.8, alpha=0.6,
                                  label=f"keep-out {f.keep_out_radius_m:g} m"))
        fig.legend(handles=handles, loc="upper right", fontsize=7.5, frameon=True,
                   framealpha=0.85, bbox_to_anchor=(0.995, 0.985))

    def _units_inset(self) -> None:
        """With VSCMG units: gimbal angles [deg] over the run (top) and the stored momentum
        |h| [N m s] with the singularity measure m (bottom), a cursor at the frame's time."""
        u = self.f.units
        self.cursors: list[Any] = []
        self.unit_dots: list[Any] = []
        if u is None:
            return
        tt = self.f.t - self.f.t[0]
        top = self.fig.add_axes((0.63, 0.30, 0.27, 0.17))
        bottom = self.fig.add_axes((0.63, 0.09, 0.27, 0.17), sharex=top)
        for i in range(u.n):
            top.plot(tt, np.degrees(u.alpha[:, i]), lw=0.9, label=f"unit {i}")
        top.set_ylabel("gimbal [deg]", fontsize=7)
        top.legend(fontsize=5.5, ncol=u.n, loc="upper left", frameon=False)
        hn = np.linalg.norm(u.h, axis=1)
        bottom.plot(tt, hn, color="tab:green", lw=1.0)
        bottom.set_ylabel("|h| [N m s]", fontsize=7, color="tab:green")
        twin = bottom.twinx()
        twin.plot(tt, u.m, color="tab:purple", lw=1.0)
        twin.set_ylabel("m = det(C C^T)", fontsize=7, color="tab:purple")
        bottom.set_xlabel("t [s]", fontsize=7)
        for a in (top, bottom, twin):
            a.tick_params(labelsize=6)
            a.patch.set_alpha(0.85)
        top.tick_params(labelbottom=False)
        self.cursors = [a.axvline(0.0, color="0.3", lw=0.8) for a in (top, bottom)]
        (dot,) = bottom.plot([tt[0]], [hn[0]], "o", color="tab:green", ms=3)
        (mdot,) = twin.plot([tt[0]], [u.m[0]], "o", color="tab:purple", ms=3)
        self.unit_dots = [(dot, hn), (mdot, u.m)]

    def _update_units(self, k: int) -> None:
        if self.f.units is None:
            return
        x = float(self.f.t[k] - self.f.t[0])
        for c in self.cursors:
            c.set_xdata([x, x])
        for dot, y in self.unit_dots:
            dot.set_data([x], [float(y[k])])

    # -- per frame ------------------------------------------------------------------

    @property
    def n_frames(self) -> int:
        return self.n_motion + self.n_hold

    def update(self, j: int) -> list[Artist]:
        """Draw frame ``j`` (``j >= n_motion``: the hold frames)."""
        f, ax, o = self.f, self.ax, self.o
        jm = min(j, self.n_motion - 1)
        k = int(self.idx[jm])
        c, w = self.center[jm], float(self.half[jm])
        ax.set_xlim3d(c[0] - w, c[0] + w)
        ax.set_ylim3d(c[1] - w, c[1] + w)
        ax.set_zlim3d(c[2] - w, c[2] + w)
        hold = max(j - self.n_motion + 1, 0)
        sweep = o.hold_sweep_deg * hold / max(self.n_hold, 1)
        ax.view_init(elev=o.elev_deg, azim=self.azim + sweep, vertical_axis=self.vertical)

        Rt, Rc, pc = f.target_R[k], f.chaser_R[k], f.chaser_pos_m[k]
        origin = np.zeros(3)
        for box, pose, size, port, port_line in (
            (self.target_box, (origin, Rt), f.target_box_m, f.target_port, self.t_port),
            (self.chaser_box, (pc, Rc), f.chaser_box_m, f.chaser_port, self.c_port),
        ):
            polys: list[Arr] = list(box_faces(pose[0], pose[1], size))
            if port is not None:
                r = 0.25 * float(np.min(size))
                polys.extend(port_disc(pose[0], pose[1], port, r, 0.01 * float(np.min(size))))
                _set_line(port_line, port_axis(pose[0], pose[1], port,
                                               0.35 * float(np.max(size))))
            box.set_verts(polys)
        # the farther body first (painter's order between the two bodies)
        M = ax.get_proj()
        _, _, zs = proj3d.proj_transform(np.array([0.0, pc[0]]), np.array([0.0, pc[1]]),
                                         np.array([0.0, pc[2]]), M)
        self.target_box.set_zorder(3.0 if zs[0] >= zs[1] else 3.2)
        # a chaser behind the target (docked on its far side) would be hidden by the opaque
        # target: the target turns see-through while the two overlap on the screen
        reach = 0.5 * float(np.linalg.norm(f.target_box_m) + np.linalg.norm(f.chaser_box_m))
        behind = zs[1] > zs[0] and float(np.linalg.norm(pc)) < reach
        self.target_box.set_alpha(_SEE_THROUGH if behind else 1.0)
        lt = 0.8 * float(np.max(f.target_box_m))
        lc = 0.8 * float(np.max(f.chaser_box_m))
        for ln, seg in zip(self.t_axes, body_axes(origin, Rt, lt), strict=True):
            _set_line(ln, seg)
        for ln, seg in zip(self.c_axes, body_axes(pc, Rc, lc), strict=True):
            _set_line(ln, seg)

        if f.has_cone and f.cone_half_angle_rad is not None:
            apex = Rt @ f.cone_apex_body_m
            axis = Rt @ f.cone_axis_body
            a = f.cone_half_angle_rad
            room = max(0.95 * w - float(np.linalg.norm(apex - c)), 0.0) * math.cos(a)
            length = min(self.cone_len, max(room, 0.3 * w))
            X, Y, Z = cone_surface(apex, axis, a, length, 33, 2)
            P = np.stack([X, Y, Z], axis=-1)
            quads = np.stack([P[:-1, :-1], P[:-1, 1:], P[1:, 1:], P[1:, :-1]], axis=2)
            self.cone.set_verts(quads.reshape(-1, 4, 3))
            _set_line(self.cone_rim, P[-1])
            for g, jj in zip(self.cone_gens, (0, 8, 16, 24), strict=True):
                _set_line(g, P[:, jj])

        if f.keep_out_radius_m is not None:
            # fade the sphere out once the view is well inside it (arcs would clutter it)
            r0 = f.keep_out_radius_m
            alpha = 0.4 * float(np.clip((w - 0.8 * r0) / (0.4 * r0), 0.0, 1.0))
            for ln in self.sphere:
                ln.set_alpha(alpha)

        t = f.t
        lo = 0 if o.trail_s is None else int(np.searchsorted(t, t[k] - o.trail_s))
        _set_line(self.trail, f.chaser_pos_m[lo : k + 1])
        if o.show_future:
            _set_line(self.future, f.chaser_pos_m[k:])

        F = f.thrust_body_N[k]
        mag = float(self.thrust_mag[k])
        if np.isfinite(mag) and mag > 1e-3 * f.thrust_scale_N:
            L = o.thrust_arrow_fraction * w * min(mag / f.thrust_scale_N, 1.5)
            d = Rc @ F / mag
            tip = pc + L * d
            _set_line(self.thrust, np.stack([pc, tip - 0.25 * L * d]))
            self.thrust_head.set_verts(arrow_head(tip, d, 0.3 * L))
            self.thrust_head.set_visible(True)
        else:
            _set_line(self.thrust, np.full((1, 3), np.nan))
            self.thrust_head.set_visible(False)

        thrust_txt = f"{mag:8.3f} N" if np.isfinite(mag) else "       -"
        self.info.set_text(
            f"t       = {t[k] - t[0]:8.1f} s  (x{self.speedup:.3g})\n"
            f"{self.range_label:<9}= {self.range[k]:8.3f} m\n"
            f"closing = {self.closing[k]:8.4f} m/s\n"
            f"speed   = {self.speed[k]:8.4f} m/s\n"
            f"thrust  = {thrust_txt}\n"
            f"view    = {2 * w:8.2f} m across"
        )
        self._update_units(k)
        if jm == self.n_motion - 1 and f.status:
            self.status.set_text(f.status.replace("_", " ").upper())
            self.status.set_color(_STATUS_COLOURS.get(f.status, "0.2"))
        else:
            self.status.set_text("")
        return []


def _share(path: Path) -> None:
    """Give ``path`` the permissions of a newly created file (``atomic_path``'s temporary
    is private, 0600; a video is meant to be shown)."""
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(path, 0o666 & ~umask)
    except OSError:  # pragma: no cover - e.g. a file system without permissions
        pass


class _PaletteGifWriter(PillowWriter):
    """Pillow GIF writer that keeps each frame as a 256-colour palette image as soon as it
    is grabbed (what GIF stores anyway): a third of the memory of the RGB frames that
    ``PillowWriter`` holds until the end (~110 MB instead of ~330 MB for 230 frames of
    800 x 600 px)."""

    _frames: list[Image.Image]  # PillowWriter's frame list (set in setup)

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        super().grab_frame(**savefig_kwargs)
        im = self._frames[-1]
        if im.mode == "RGB":
            self._frames[-1] = im.quantize(256, method=Image.Quantize.MEDIANCUT,
                                           dither=Image.Dither.NONE)


def _writer(path: Path, fps: int) -> tuple[Any, str]:
    suffix = path.suffix.lower()
    if suffix in GIF_SUFFIXES:
        return _PaletteGifWriter(fps=fps), "pillow"
    if suffix in VIDEO_SUFFIXES:
        if not ffmpeg_available():
            raise ModelParameterError(
                f"{path}: writing {suffix} needs the ffmpeg program, which is not on PATH; "
                "install it (e.g. apt-get install ffmpeg) or write a .gif instead"
            )
        return FFMpegWriter(fps=fps, codec="libx264", bitrate=-1,
                            extra_args=["-pix_fmt", "yuv420p", "-crf", "20"]), "ffmpeg"
    raise ModelParameterError(
        f"{path}: unknown animation format {suffix or '(no suffix)'!r}; use one of "
        f"{list(GIF_SUFFIXES + VIDEO_SUFFIXES)}"
    )


def _progress_printer(progress: Callable[[str], None] | None, n: int,
                      t0: float) -> Callable[[int, int], None]:
    step = max(1, n // 10)

    def cb(i: int, total: int) -> None:
        if progress is None:
            return
        done = i + 1
        if done % step == 0 or done == n:
            el = time.perf_counter() - t0
            eta = el / done * (n - done)
            progress(f"[animate] frame {done}/{n} ({100.0 * done / n:3.0f} %)  "
                     f"{el:5.1f} s elapsed, ~{eta:4.1f} s left")
    return cb


def animate(
    frames: ApproachFrames,
    out: str | os.PathLike[str],
    options: AnimationOptions | None = None,
    progress: Callable[[str], None] | None = None,
) -> AnimationResult:
    """Render ``frames`` to ``out`` (module docstring); the suffix picks the format.

    Args:
        frames: the approach (:class:`~guidance.apps.animate.approach.ApproachFrames`).
        out: output file, ``.gif`` or (with ffmpeg) ``.mp4``/``.mov``/``.mkv``/``.m4v``;
            written atomically (the temporary keeps the suffix).
        options: rendering options (defaults: 20 fps, at most 200 motion frames, 100 dpi,
            8 x 6 inch, zooming camera, 1.5 s hold).
        progress: called with a progress line about every tenth of the frames.

    Raises:
        ModelParameterError: unknown suffix, or a video suffix without ffmpeg.
    """
    if not isinstance(frames, ApproachFrames):
        raise ModelParameterError(f"frames must be ApproachFrames, got {type(frames).__name__}")
    opts = options if options is not None else AnimationOptions()
    dest = Path(out)
    writer, name = _writer(dest, opts.fps)
    t0 = time.perf_counter()
    idx = frame_indices(frames.t, opts.max_frames)
    scene = _Scene(frames, opts, idx)
    n = scene.n_frames
    if progress is not None:
        progress(f"[animate] {len(frames)} samples -> {scene.n_motion} frames + "
                 f"{scene.n_hold} hold at {opts.fps:g} fps, writing {dest}")
    anim = FuncAnimation(scene.fig, scene.update, frames=n, blit=False, repeat=False,
                         cache_frame_data=False)
    with atomic_path(dest) as tmp:
        anim.save(str(tmp), writer=writer, dpi=opts.dpi,
                  progress_callback=_progress_printer(progress, n, t0))
    _share(dest)
    wall = time.perf_counter() - t0
    if progress is not None:
        progress(f"[animate] wrote {dest} ({n} frames, {wall:.1f} s)")
    return AnimationResult(dest, n, scene.n_motion, opts.fps, name, wall, scene.speedup)


def render_still(
    frames: ApproachFrames,
    out: str | os.PathLike[str],
    at: float | None = None,
    options: AnimationOptions | None = None,
) -> Path:
    """Write one frame of the animation as an image (PNG by ``out``'s suffix), atomically.

    ``at`` is the time [s] of the sample shown (nearest; ``None``: the last sample); the
    camera is the animation's at that frame (hold frames not included).
    """
    opts = options if options is not None else AnimationOptions()
    idx = frame_indices(frames.t, opts.max_frames)
    scene = _Scene(frames, opts, idx)
    j = scene.n_motion - 1 if at is None else int(np.argmin(np.abs(frames.t[idx] - at)))
    scene.update(j)
    dest = Path(out)
    with atomic_path(dest) as tmp:
        scene.fig.savefig(tmp, dpi=opts.dpi)
    _share(dest)
    return dest
