"""Plots of a closed-loop docking run (matplotlib, Agg backend, PNG written atomically).

Every curve comes from the run's log (``guidance.sim.log``): the TRUE state and
port errors at the samples, the commands and the actuator outputs held over each sample.

- ``trajectory.png``: left, the chaser's centre of mass in the target's LVLH frame (3-D)
  with the keep-out sphere of the safety monitor, start and end marked (and, in track
  mode, the OCP reference it tracked); right, the same
  path seen in the TARGET BODY frame (where the keep-out sphere and the docking corridor
  are fixed), projected on the plane of the target port axis;
- ``docking_errors.png``: port-to-port distance, closing speed, axis misalignment and
  roll, and the relative angular rate vs time (log scale) with the success thresholds;
  the samples where every criterion held are shaded and the docking instant marked;
- ``commands.png``: body-frame force and torque per axis: the controller's command
  (``u_controller``) and what acted (``u_applied``, after saturation, minimum impulse and
  misalignment), with the actuator limits;
- ``solve_times.png``: wall time of the controller call per step with its median and
  95th percentile, the sample time, and the steps whose command was a fallback (shifted
  plan, safe fallback, or replaced by the loop's guard) marked;
- ``navigation.png`` (runs on the EKF's estimate, ``[navigation] mode = "ekf"``): the
  estimation errors with their 3-sigma bounds, NIS and NEES
  (:mod:`guidance.apps.missions.nav_plots`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from dynamics.batched import quat_to_rot
from dynamics.hints import Arr
from guidance.apps.solve.plots import equal_3d
from guidance.control.base import ControlStatus
from guidance.io.atomic import save_figure
from guidance.reference.trajectory import ReferenceFrame
from guidance.sim.status import GuardCause, code_of

__all__ = [
    "PLOT_NAMES",
    "plot_commands",
    "plot_docking_errors",
    "plot_mission",
    "plot_solve_times",
    "plot_trajectory",
]

AXES = ("x", "y", "z")
COLORS = ("tab:blue", "tab:orange", "tab:green")

#: File names of :func:`plot_mission`, by role.
PLOT_NAMES = {
    "trajectory": "trajectory.png",
    "docking_errors": "docking_errors.png",
    "commands": "commands.png",
    "solve_times": "solve_times.png",
}


def _title(outcome: Any) -> str:
    r = outcome.result
    verdict = (f"docked at t = {r.t_end:.0f} s" if outcome.docked
               else f"{r.status.value} at t = {r.t_end:.0f} s")  # fmt: skip
    return f"{outcome.scenario.name} — {outcome.mode}: {verdict}"


def _sphere(ax: Any, radius: float, color: str = "tab:red") -> None:
    u = np.linspace(0.0, 2.0 * math.pi, 37)
    v = np.linspace(0.0, math.pi, 19)
    x = radius * np.outer(np.cos(u), np.sin(v))
    y = radius * np.outer(np.sin(u), np.sin(v))
    z = radius * np.outer(np.ones_like(u), np.cos(v))
    ax.plot_wireframe(x, y, z, color=color, alpha=0.25, lw=0.5, rstride=2, cstride=2)


def plot_trajectory(outcome: Any, path: Path) -> Path:
    """``trajectory.png`` (module docstring)."""
    log = outcome.result.log
    rel = log["rel_truth"]
    ok = np.all(np.isfinite(rel[:, 0:3]), axis=1) & np.all(np.isfinite(rel[:, 10:14]), axis=1)
    rho = rel[ok, 0:3]
    q_t = rel[ok, 10:14]
    safety = outcome.config.safety
    radius = None if safety is None else safety.keep_out_radius_m
    fig = Figure(figsize=(13.0, 6.0))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot(rho[:, 0], rho[:, 1], rho[:, 2], color="tab:blue", lw=1.5, label="chaser CM (truth)")
    ref = getattr(outcome, "reference", None)
    if ref is not None and ref.frame is ReferenceFrame.TARGET_LVLH:
        rb = np.asarray(ref.b)
        ax.plot(rb[:, 0], rb[:, 1], rb[:, 2], "--", color="0.4", lw=1.0,
                label="OCP reference (tracked)")  # fmt: skip
    ax.scatter(*rho[0], color="tab:green", s=30, label="start")
    ax.scatter(*rho[-1], color="k", marker="x", s=40, label="end")
    ax.scatter(0.0, 0.0, 0.0, color="tab:red", marker="*", s=60, label="target CM")
    pts = np.vstack([rho, np.zeros((1, 3))])
    if radius is not None:
        _sphere(ax, radius)
        ax.plot([], [], color="tab:red", alpha=0.5, lw=1.0, label=f"keep-out {radius:g} m")
        pts = np.vstack([pts, radius * np.eye(3), -radius * np.eye(3)])
    equal_3d(ax, pts)
    ax.set_xlabel("x radial [m]")
    ax.set_ylabel("y along-track [m]")
    ax.set_zlabel("z orbit normal [m]")
    ax.set_title("LVLH frame of the target")
    ax.legend(loc="upper left", fontsize=8)

    # target body frame: path projected on (port axis, perpendicular distance)
    ax2 = fig.add_subplot(1, 2, 2)
    pc, pt = outcome.config.ports
    a = np.asarray(pt.axis)
    apex = np.asarray(pt.position_m)
    r_b = np.einsum("nji,nj->ni", quat_to_rot(q_t / np.linalg.norm(q_t, axis=1)[:, None]), rho)
    along = r_b @ a
    perp = np.linalg.norm(r_b - along[:, None] * a, axis=1)
    ax2.plot(along, perp, color="tab:blue", lw=1.5, label="chaser CM (truth)")
    ax2.scatter(along[0], perp[0], color="tab:green", s=30, label="start", zorder=3)
    ax2.scatter(along[-1], perp[-1], color="k", marker="x", s=40, label="end", zorder=3)
    ax2.scatter([apex @ a], [np.linalg.norm(apex - (apex @ a) * a)], color="tab:red",
                marker="s", s=30, label="target port", zorder=3)  # fmt: skip
    lo = min(0.0, float(along.min()))
    hi = max(float(along.max()), 1.0)
    if radius is not None:
        th = np.linspace(0.0, math.pi, 181)
        ax2.fill(radius * np.cos(th), radius * np.sin(th), color="tab:red", alpha=0.12,
                 label=f"keep-out sphere {radius:g} m")  # fmt: skip
        lo, hi = min(lo, -radius), max(hi, radius)
    if safety is not None and safety.approach_cone is not None:
        cone = safety.approach_cone
        s0 = float(apex @ a)
        length = max(hi - s0, 1.0)
        ax2.plot([s0, s0 + length], [0.0, length * math.tan(cone.half_angle_rad)], "--",
                 color="tab:purple", lw=1.0,
                 label=f"corridor {math.degrees(cone.half_angle_rad):g} deg")  # fmt: skip
    ax2.set_xlim(lo - 0.03 * (hi - lo), hi + 0.03 * (hi - lo))
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel("along the target port axis [m] (target body)")
    ax2.set_ylabel("distance from the port axis [m]")
    ax2.set_title("target body frame (keep-out and corridor fixed)")
    ax2.grid(True, alpha=0.3)
    ax2.legend(loc="upper left", fontsize=8)
    fig.suptitle(_title(outcome))
    return save_figure(fig, path)


def _met_spans(t: Arr, met: Arr) -> list[tuple[float, float]]:
    spans: list[tuple[float, float]] = []
    start = None
    for i, m in enumerate(met):
        if m > 0.5 and start is None:
            start = t[i]
        elif m <= 0.5 and start is not None:
            spans.append((start, t[i]))
            start = None
    if start is not None:
        spans.append((start, t[-1]))
    return spans


#: Controller events that start a new phase of the approach (drawn as vertical lines).
_PHASE_EVENTS = (("phase final", "final approach"), ("phase approach", "back to hold"),
                 ("reference ended", "docked hold"))


def _phase_lines(ax: Any, outcome: Any) -> None:
    seen: set[str] = set()
    for ev in outcome.result.log.events:
        if ev.get("kind") != "controller_event":
            continue
        msg = str(ev.get("message", ""))
        for start, label in _PHASE_EVENTS:
            if msg.startswith(start):
                ax.axvline(float(ev["t_s"]), color="tab:purple", lw=1.0, ls=":",
                           label=label if label not in seen else None)  # fmt: skip
                seen.add(label)


def plot_docking_errors(outcome: Any, path: Path) -> Path:
    """``docking_errors.png`` (module docstring)."""
    log = outcome.result.log
    t = log["t_s"]
    c = outcome.config.success
    deg = 180.0 / math.pi
    panels = (
        ("port-to-port distance [m]", (("dock.position_error_m", 1.0, "tab:blue", None),),
         c.max_position_error_m),
        ("closing speed seen from the target [m/s]",
         (("dock.relative_speed_m_s", 1.0, "tab:blue", None),), c.max_relative_speed_m_s),
        ("port misalignment [deg]",
         (("dock.axis_misalignment_rad", deg, "tab:blue", "axis"),
          ("dock.roll_error_rad", deg, "tab:orange", "|roll|")),
         c.max_axis_misalignment_rad * deg),
        ("relative angular rate [deg/s]", (("dock.angular_rate_rad_s", deg, "tab:blue", None),),
         c.max_angular_rate_rad_s * deg),
    )  # fmt: skip
    fig = Figure(figsize=(10.0, 9.5))
    axs = [fig.add_subplot(4, 1, i + 1) for i in range(4)]
    spans = _met_spans(t, np.nan_to_num(log["criteria_met"]))
    for ax, (label, curves, limit) in zip(axs, panels, strict=True):
        for name, scale, color, lab in curves:
            y = np.abs(log.column(name)) * scale
            ax.semilogy(t, np.maximum(y, 1e-6), color=color, lw=1.3, label=lab)
        ax.axhline(limit, color="tab:red", ls="--", lw=1.2, label=f"limit {limit:.3g}")
        if label.startswith("port misalignment") and abs(
                c.max_roll_error_rad * deg - limit) > 1e-9:
            ax.axhline(c.max_roll_error_rad * deg, color="tab:red", ls=":", lw=1.2,
                       label=f"roll limit {c.max_roll_error_rad * deg:.3g}")
        for i, (a, b) in enumerate(spans):
            ax.axvspan(a, b, color="tab:green", alpha=0.15,
                       label="all criteria met" if i == 0 else None)  # fmt: skip
        if outcome.docked:
            ax.axvline(outcome.result.t_end, color="k", lw=1.0, ls="-.",
                       label=f"docked {outcome.result.t_end:.0f} s")  # fmt: skip
        _phase_lines(ax, outcome)
        ax.set_ylabel(label, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axs[-1].set_xlabel("t [s]")
    fig.suptitle(_title(outcome) + " — TRUE port errors")
    return save_figure(fig, path)


def _limit_lines(ax: Any, lim: Arr | float | None, color: str) -> None:
    if lim is None:
        return
    ax.axhline(float(lim), color=color, lw=3.0, alpha=0.25, zorder=0)
    ax.axhline(-float(lim), color=color, lw=3.0, alpha=0.25, zorder=0)


def plot_commands(outcome: Any, path: Path) -> Path:
    """``commands.png`` (module docstring)."""
    log = outcome.result.log
    rows = log.commanded_rows
    t = log["t_s"][rows]
    uc = log["u_controller"][rows]
    ua = log["u_applied"][rows]
    dt = outcome.result.sample_time
    act = outcome.config.actuators
    fig = Figure(figsize=(13.0, 7.0))
    for j, (what, unit, lim, nlim) in enumerate((
        ("force", "N", act.force_max_N, act.force_norm_max_N),
        ("torque", "N m", act.torque_max_Nm, act.torque_norm_max_Nm),
    )):  # fmt: skip
        for i in range(3):
            ax = fig.add_subplot(2, 3, 3 * j + i + 1)
            k = 3 * j + i
            edges = np.append(t, t[-1] + dt) if t.size else np.array([0.0])
            ax.stairs(uc[:, k], edges, color="0.35", lw=2.6, alpha=0.45, baseline=None,
                      label="commanded")
            ax.stairs(ua[:, k], edges, color=COLORS[i], lw=1.0, baseline=None, label="applied")
            axis_lim = None if lim is None else lim[i]
            _limit_lines(ax, axis_lim if axis_lim is not None else nlim, "tab:red")
            bound = axis_lim if axis_lim is not None else nlim
            if bound is not None:
                ax.plot([], [], color="tab:red", alpha=0.4, lw=3.0,
                        label=f"limit ±{float(bound):g} {unit}")  # fmt: skip
                peak = float(np.nanmax(np.abs(uc[:, k]))) if t.size else 0.0
                top = 1.15 * max(float(bound), min(peak, 3.0 * float(bound)))
                ax.set_ylim(-top, top)
            ax.set_title(f"{what} {AXES[i]} (body) [{unit}]", fontsize=10)
            ax.grid(True, alpha=0.3)
            if j == 1:
                ax.set_xlabel("t [s]")
            if i == 0:
                ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(_title(outcome) + " — chaser commands (zero-order hold)")
    return save_figure(fig, path)


def plot_solve_times(outcome: Any, path: Path) -> Path:
    """``solve_times.png`` (module docstring)."""
    log = outcome.result.log
    rows = log.commanded_rows
    t = log["t_s"][rows]
    ms = 1e3 * log["time_controller_s"][rows]
    status = log["controller_status"][rows]
    guard = log["guard"][rows]
    fb_codes = (code_of(ControlStatus.FALLBACK_SHIFTED_PLAN), code_of(ControlStatus.FALLBACK_SAFE))
    fb = np.isin(status, fb_codes) | (guard != code_of(GuardCause.NONE))
    fig = Figure(figsize=(11.0, 5.0))
    ax = fig.add_subplot(1, 1, 1)
    ax.semilogy(t, np.maximum(ms, 1e-3), ".", ms=3, color="tab:blue", label="controller call")
    lat = 1e3 * log.stat("feedback_time_s")[rows]
    if np.any(np.isfinite(lat)):
        ax.semilogy(t, np.maximum(lat, 1e-3), ".", ms=2, color="tab:purple",
                    label="of which feedback (latency)")  # fmt: skip
    good = ms[np.isfinite(ms)]
    if good.size:
        med, p95 = float(np.median(good)), float(np.percentile(good, 95.0))
        ax.axhline(med, color="tab:green", lw=1.3, label=f"median {med:.3g} ms")
        ax.axhline(p95, color="tab:orange", lw=1.3, ls="--", label=f"p95 {p95:.3g} ms")
        ax.axhline(float(good.max()), color="0.5", lw=1.0, ls=":",
                   label=f"max {float(good.max()):.3g} ms")  # fmt: skip
    dt_ms = 1e3 * outcome.result.sample_time
    ax.axhline(dt_ms, color="tab:red", lw=1.3, ls="-.", label=f"sample time {dt_ms:g} ms")
    if np.any(fb):
        ax.plot(t[fb], np.maximum(ms[fb], 1e-3), "v", color="tab:red", ms=6,
                label=f"fallback command ({int(fb.sum())} steps)")  # fmt: skip
    else:
        ax.plot([], [], "v", color="tab:red", label="fallback command (none)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("wall time per step [ms]")
    ax.grid(True, which="both", alpha=0.3)
    _phase_lines(ax, outcome)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.suptitle(_title(outcome) + " — controller time per step")
    return save_figure(fig, path)


def plot_mission(outcome: Any, out_dir: Path | None = None) -> dict[str, Path]:
    """Write every figure of the module docstring into ``out_dir`` (default: the run's
    folder); returns the paths by role (:data:`PLOT_NAMES`)."""
    folder = out_dir if out_dir is not None else outcome.out_dir
    if folder is None:
        from dynamics.errors import ModelParameterError

        raise ModelParameterError("plot_mission: the run has no folder; give out_dir")
    folder = Path(folder)
    fns = {"trajectory": plot_trajectory, "docking_errors": plot_docking_errors,
           "commands": plot_commands, "solve_times": plot_solve_times}  # fmt: skip
    out = {k: fn(outcome, folder / PLOT_NAMES[k]) for k, fn in fns.items()}
    nav = getattr(outcome, "navigation", None)
    if nav is not None:  # the run flew on the EKF's estimate: navigation.png too
        from guidance.apps.missions.nav_plots import (
            NAVIGATION_PLOT,
            navigation_windows,
            plot_navigation,
        )
        from guidance.navigation.ekf import chi2_gate

        dof = 3 if nav.config.pose.kind.value == "range_bearing" else 6
        log = outcome.result.log
        windows = navigation_windows(nav.config.pose, log.events, float(log["t_s"][-1]))
        out["navigation"] = plot_navigation(
            nav.table(), folder / NAVIGATION_PLOT, _title(outcome),
            chi2_gate(nav.config.estimator.gate_probability, dof), windows)
    return out
