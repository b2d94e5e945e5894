"""Plots of a solved scenario (matplotlib, Agg backend, PNG written atomically).

Every curve of a state comes from the CVODES re-simulation of the optimal controls
(``verify``), i.e. the motion between the nodes, not only the NLP's nodes; the controls are
drawn as the piecewise-constant steps the NLP optimised, with their limits.

Docking (:func:`plot_docking`):

- ``approach.png``: left, the approach in the target's LVLH frame (chaser centre of mass
  and port, the target port), with the keep-out region and the approach cone drawn at the
  final time T (both turn with the tumbling target, so in LVLH they are only right at one
  instant, which the title says); right, the same motion seen in the TARGET BODY frame,
  where the cone and a body-fixed keep-out are fixed, so the corridor can be checked by eye;
- ``controls.png``: body-fixed thrust and torque per axis with their limits;
- ``docking_errors.png``: port-to-port distance, port axis and roll misalignment, and the
  relative angular velocity vs time;
- ``margins.png``: keep-out and cone margins vs time (CVODES), the phase switch and the
  capture radius.

Every time plot marks where each phase starts (:func:`phase_marks`: the result's own node
times at the phase boundaries, so right on a non-uniform or refined mesh; with
``[[phases]]`` every boundary, named after the phase it starts).

Transfer (:func:`plot_transfer`): ``trajectory.png`` (LVLH: along-track/radial and
along-track/cross-track views), ``thrust.png`` (thrust per axis with the limits). Slew
(:func:`plot_slew`): ``slew.png`` (angle to go, body rates, torques with limits); a VSCMG
slew: ``vscmg.png`` (:func:`guidance.apps.solve.vscmg_slew.plot_vscmg_slew`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from dynamics.batched import quat_to_rot
from dynamics.hints import Arr
from guidance.io.atomic import save_figure
from guidance.reference.trajectory import Reference
from guidance.scenario import Scenario
from ocp.problems import (
    DockingProblem,
    KeepOutFrame,
    LimitKind,
    RigidBodySlew,
    TransferProblem,
    VscmgSlew,
)
from ocp.problems.docking.problem import cone_distance
from ocp.problems.docking.vscmg import VscmgDockingProblem
from ocp.result import OcpResult

__all__ = ["equal_3d", "phase_marks", "plot_docking", "plot_slew", "plot_solution",
           "plot_transfer"]

AXES = ("x", "y", "z")
COLORS = ("tab:blue", "tab:orange", "tab:green")


def _steps(ax: Any, t_nodes: Arr, U: Arr, labels: tuple[str, ...]) -> None:
    """Piecewise-constant controls ``U (N, nu)`` on the node times ``t_nodes (N+1,)``."""
    for i in range(U.shape[1]):
        ax.stairs(U[:, i], t_nodes, color=COLORS[i % 3], label=labels[i], baseline=None, lw=1.4)


def _limits(ax: Any, limit: Arr, kind: LimitKind, unit: str) -> None:
    if kind is LimitKind.NORM or np.ptp(limit) == 0.0:
        lim = float(limit[0])
        for sg in (1, -1):
            ax.axhline(sg * lim, color="0.3", lw=3.0, alpha=0.3, zorder=0,
                       label=f"limit ±{lim:g} {unit}" if sg > 0 else None)  # fmt: skip
        return
    for i, lim in enumerate(limit):
        for sg in (1, -1):
            ax.axhline(sg * lim, color=COLORS[i], lw=3.0, alpha=0.3, zorder=0,
                       label=f"{AXES[i]} limit ±{lim:g} {unit}" if sg > 0 else None)  # fmt: skip


def equal_3d(ax: Any, pts: Arr) -> None:
    """Equal, 5 % padded scales on the three axes of a 3-D ``ax`` around the points
    ``pts`` ``(N, 3)`` (so that distances read the same in every direction)."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c, r = (lo + hi) / 2.0, float(np.max(hi - lo)) / 2.0 * 1.05 + 1e-9
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1.0, 1.0, 1.0))


def _ellipsoid(ax: Any, axes: Arr, R: Arr, color: str, label: str) -> Arr:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(0, np.pi, 13))
    P = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1) * axes
    P = P @ R.T
    ax.plot_wireframe(P[..., 0], P[..., 1], P[..., 2], color=color, lw=0.4, alpha=0.5)
    ax.plot([], [], [], color=color, lw=1.0, label=label)
    return P.reshape(-1, 3)


def _cone(ax: Any, apex: Arr, axis: Arr, half_angle: float, length: float, label: str) -> Arr:
    a = axis / np.linalg.norm(axis)
    p = np.cross(a, [1.0, 0.0, 0.0])
    if np.linalg.norm(p) < 1e-6:
        p = np.cross(a, [0.0, 1.0, 0.0])
    p /= np.linalg.norm(p)
    q = np.cross(a, p)
    s, phi = np.meshgrid(np.linspace(0.0, length, 8), np.linspace(0, 2 * np.pi, 33))
    r = s * math.tan(half_angle)
    P = (apex + s[..., None] * a + r[..., None] * (np.cos(phi)[..., None] * p
                                                  + np.sin(phi)[..., None] * q))  # fmt: skip
    ax.plot_surface(P[..., 0], P[..., 1], P[..., 2], color="tab:green", alpha=0.18, lw=0)
    ax.plot_wireframe(P[..., 0], P[..., 1], P[..., 2], color="tab:green", lw=0.3, alpha=0.5,
                      rstride=4, cstride=2)  # fmt: skip
    ax.plot([], [], [], color="tab:green", lw=4, alpha=0.4, label=label)
    return P.reshape(-1, 3)


# ------------------------------------------------------------------------------ docking
def _docking_geometry(problem: DockingProblem, X: Arr) -> dict[str, Arr]:
    G = problem.model.geometry_function.map(X.shape[0])
    out = G(x=X[:, : problem.model.nx].T)  # the mapped Function takes one column per sample
    return {k: np.asarray(v, dtype=float).T for k, v in out.items()}


def phase_marks(problem: DockingProblem, result: OcpResult, *,
                phase_intervals: tuple[int, ...] | None = None,
                switch_node: int | None = None) -> list[tuple[str, float]]:
    """``(name, t [s])`` of every phase boundary of ``result`` (its ``t``: the physical node
    times, uniform or not): with ``[[phases]]`` the start of each phase after the first
    (``phase_intervals``: their intervals on a mesh refined per phase; default the spec's,
    or the boundary nodes of a refined single grid,
    :meth:`~ocp.problems.docking.problem.DockingProblem.mesh_phase_intervals`); otherwise
    the start of the final approach (``switch_node``: a free switch's node; default the
    node of the spec's fraction on this mesh)."""
    t = np.asarray(result.t, dtype=float)
    N = t.size - 1
    phases = problem.spec.phases
    if phases:
        if phase_intervals is not None:
            sizes = tuple(phase_intervals)
        elif N == problem.N:
            sizes = tuple(p.N for p in phases)
        else:
            sizes = problem.mesh_phase_intervals(t / t[-1])
        off = np.cumsum(sizes)[:-1]
        return [(p.name, float(t[k])) for p, k in zip(phases[1:], off, strict=True)]
    if problem.spec.constraints.approach_cone is None:
        return []
    k = switch_node if switch_node is not None else problem.mesh_switch_node(t / t[-1])
    return [("final approach", float(t[int(k)]))]


def _mark(ax: Any, marks: list[tuple[str, float]], label: bool = False) -> None:
    """Vertical lines at the phase boundaries ``marks`` (named in the legend when
    ``label``)."""
    for name, tm in marks:
        ax.axvline(tm, color="0.4", ls="--", lw=1.0,
                   label=f"{name} from {tm:.1f} s" if label else None)  # fmt: skip


def plot_docking(
    problem: DockingProblem,
    result: OcpResult,
    verification: Any,
    scenario: Scenario,
    out: Path,
    marks: list[tuple[str, float]] | None = None,
) -> dict[str, Path]:
    """The four docking figures (module docstring); returns ``{name: path}``. ``result``'s
    ``t``: its physical node times; ``marks``: the phase boundaries to draw (default
    :func:`phase_marks` of ``result``)."""
    spec, sl = problem.spec, problem.model.slices
    v = verification
    t, X = v.t, v.X
    g = _docking_geometry(problem, X)
    T = result.T
    bounds = phase_marks(problem, result) if marks is None else marks
    t_sw = bounds[-1][1] if bounds else 0.0  # where the last (final) phase starts
    cons = spec.constraints
    ko, cone = cons.keep_out, cons.approach_cone
    files: dict[str, Path] = {}
    Rt = quat_to_rot(X[:, sl["q_t"]] / np.linalg.norm(X[:, sl["q_t"]], axis=1)[:, None])
    rho = X[:, sl["rho"]]

    # ---------------------------------------------------------------- approach.png
    fig = Figure(figsize=(13.5, 6.4))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    pts = [rho, g["P_c"], g["P_t"]]
    ax.plot(*rho.T, color="tab:blue", lw=1.6, label="chaser centre of mass")
    ax.plot(*g["P_c"].T, color="tab:red", lw=1.0, ls="--", label="chaser port")
    ax.plot(*g["P_t"].T, color="0.4", lw=0.8, label="target port (tumbling)")
    ax.scatter(*rho[0], color="tab:blue", s=30, marker="o", label="start")
    ax.scatter(*g["P_t"][-1], color="k", s=40, marker="*", label=f"docking at T = {T:.1f} s")
    if ko is not None:
        R_ko = Rt[-1] if ko.frame is KeepOutFrame.TARGET_BODY else np.eye(3)
        pts.append(_ellipsoid(ax, ko.semi_axes_m, R_ko, "tab:purple",
                              f"keep-out {'sphere' if ko.is_sphere else 'ellipsoid'}"
                              + ("" if ko.is_sphere or ko.frame is KeepOutFrame.LVLH
                                 else " at t = T")))  # fmt: skip
    if cone is not None:
        at_T = g["a_t"][-1]
        k_sw = int(np.searchsorted(t, t_sw))
        length = max(float(np.linalg.norm(g["d"][k_sw])), 1.0)
        pts.append(_cone(ax, g["P_t"][-1], at_T, cone.half_angle_rad, length,
                         f"{math.degrees(cone.half_angle_rad):g} deg approach cone at t = T"))
    ax.set_xlabel("x radial [m]")
    ax.set_ylabel("y along-track [m]")
    ax.set_zlabel("z orbit normal [m]")
    equal_3d(ax, np.vstack(pts))
    ax.set_title("Approach in the target's LVLH frame\n(keep-out and cone drawn at t = T: "
                 "they turn with the target)", fontsize=10)  # fmt: skip
    ax.legend(loc="upper left", fontsize=7.5)
    # the corridor in the target body frame, where the cone is fixed: axial distance from
    # the target port along its axis vs distance from the axis (the cone is two lines)
    bx = fig.add_subplot(1, 2, 2)
    Pc_b = np.einsum("nji,nj->ni", Rt, g["P_c"])
    r_tp, a_tp, _ = spec.target_port.as_tuple()
    rel = Pc_b - r_tp
    s_ax = rel @ a_tp
    r_ax = np.linalg.norm(rel - s_ax[:, None] * a_tp, axis=1)
    final = t >= t_sw
    bx.plot(s_ax, r_ax, color="0.6", lw=1.0, label=f"chaser port, t < {t_sw:.1f} s")
    bx.plot(s_ax[final], r_ax[final], color="tab:red", lw=1.8,
            label=f"chaser port, final phase (t >= {t_sw:.1f} s)")  # fmt: skip
    bx.plot(s_ax[final][0], r_ax[final][0], "o", color="tab:red", ms=5)
    s_max = float(np.max(s_ax[final])) * 1.15
    r_max = float(np.max(r_ax[final])) * 1.15
    if cone is not None:
        ss = np.array([0.0, s_max])
        th = cone.half_angle_rad
        bx.plot(ss, ss * math.tan(th), color="tab:green", lw=1.6,
                label=f"approach cone, {math.degrees(th):g} deg")  # fmt: skip
        bx.plot(ss, ss * math.tan(th - cone.margin_rad), color="tab:green", lw=1.0, ls="--",
                label=f"NLP cone, {math.degrees(th - cone.margin_rad):g} deg (tightened)")
        bx.fill_between(ss, ss * math.tan(th), max(r_max, s_max * math.tan(th)) * 2,
                        color="tab:red", alpha=0.06, label="outside the cone")  # fmt: skip
        r_max = max(r_max, s_max * math.tan(th) * 1.1)
    bx.plot(0.0, 0.0, "*", color="k", ms=11, label="target port (docking point)")
    bx.set_xlim(min(0.0, float(np.min(s_ax[final]))) - 0.02 * s_max, s_max)
    bx.set_ylim(0.0, r_max)
    bx.set_xlabel("distance along the target port's axis [m]")
    bx.set_ylabel("distance from the axis [m]")
    bx.grid(alpha=0.3)
    bx.set_title("Approach corridor, target body frame (where the cone is fixed)\n"
                 "chaser port relative to the target port", fontsize=10)  # fmt: skip
    bx.legend(loc="upper left", fontsize=8)
    files["approach"] = save_figure(fig, out / "approach.png")

    # ---------------------------------------------------------------- controls.png
    act = spec.actuators
    tn = result.t
    fig = Figure(figsize=(10.5, 6.4))
    axs = [fig.add_subplot(2, 1, i + 1) for i in range(2)]
    for ax_, U, lim, kind, name, unit in (
        (axs[0], result.U[:, 0:3], act.thrust_max_N, LimitKind(act.thrust_limit), "F", "N"),
        (axs[1], problem.body_torque(result.X[:-1], result.U), act.torque_max_Nm,
         LimitKind(act.torque_limit), "tau", "N m"),
    ):
        _steps(ax_, tn, U, tuple(f"{name}_{a} (body)" for a in AXES))
        _limits(ax_, lim, kind, unit)
        _mark(ax_, bounds, label=True)
        ax_.set_ylabel(f"{'thrust' if name == 'F' else 'torque'} [{unit}]")
        ax_.set_xlim(0.0, T)
        ax_.grid(alpha=0.3)
        ax_.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ideal = not isinstance(problem, VscmgDockingProblem)
    axs[0].set_title(f"Body-fixed thrust and torque (piecewise constant on {problem.N} "
                     "intervals)" if ideal else "Body-fixed thrust (piecewise constant) and "
                     "the units' equivalent body torque at the interval starts")
    axs[1].set_xlabel("time [s]")
    files["controls"] = save_figure(fig, out / "controls.png")

    # ---------------------------------------------------------------- docking_errors.png
    def angle(u: Arr, w: Arr) -> Arr:
        return np.degrees(np.arctan2(np.linalg.norm(np.cross(u, w), axis=1),
                                     np.einsum("ij,ij->i", u, w)))  # fmt: skip

    axis_err = angle(g["a_c"], -g["a_t"])
    e_cp = g["e_c"] - np.einsum("ij,ij->i", g["e_c"], g["a_t"])[:, None] * g["a_t"]
    roll_err = angle(e_cp, g["e_t"])
    dist = np.linalg.norm(g["d"], axis=1)
    fig = Figure(figsize=(9.0, 7.6))
    axs = [fig.add_subplot(3, 1, i + 1) for i in range(3)]
    axs[0].semilogy(t, np.maximum(dist, 1e-6), color="tab:blue")
    axs[0].set_ylabel("port distance [m]")
    axs[0].set_title(f"Docking errors (CVODES between the nodes): at T, "
                     f"{v.terminal_position_error_m * 1e3:.2g} mm, "
                     f"{math.degrees(v.terminal_axis_error_rad):.2g} deg axis")  # fmt: skip
    axs[1].semilogy(t, np.maximum(axis_err, 1e-6), label="port axis misalignment")
    axs[1].semilogy(t, np.maximum(roll_err, 1e-6), label="roll error about the axis")
    axs[1].set_ylabel("angle [deg]")
    axs[1].legend(fontsize=8)
    axs[2].semilogy(t, np.maximum(np.degrees(np.linalg.norm(g["rate_err"], axis=1)), 1e-8),
                    color="tab:green")  # fmt: skip
    axs[2].set_ylabel("relative rate [deg/s]")
    axs[2].set_title("|R_c Om_c - R_t Om_t|: chaser vs target inertial angular velocity",
                     fontsize=10)  # fmt: skip
    axs[2].set_xlabel("time [s]")
    for a_ in axs:
        _mark(a_, bounds)
        a_.set_xlim(0.0, T)
        a_.grid(alpha=0.3, which="both")
    files["docking_errors"] = save_figure(fig, out / "docking_errors.png")

    # ---------------------------------------------------------------- margins.png
    cap = scenario.verification.capture_radius_m
    panels: list[tuple[str, Arr, NDArray[np.bool_]]] = []  # (label, margin [m], enforced)
    if ko is not None:
        c_ko = g["rho_t"] if ko.frame is KeepOutFrame.TARGET_BODY else rho
        raw = (np.sqrt(np.sum((c_ko / ko.semi_axes_m) ** 2, axis=1)) - 1.0) * float(
            np.min(ko.semi_axes_m))
        panels.append(("keep-out", raw, np.isfinite(v.keep_out_margin_t)))
    if cone is not None:
        raw = cone_distance(cone.half_angle_rad, g["a_t"], g["d"])
        panels.append(("cone", raw, np.isfinite(v.cone_margin_t)))
    if panels:
        fig = Figure(figsize=(10.0, 2.0 + 2.6 * len(panels)))
        axs = [fig.add_subplot(len(panels), 1, i + 1) for i in range(len(panels))]
        for a_, (label, raw, active) in zip(axs, panels, strict=True):
            a_.plot(t, np.where(active, np.nan, raw), color="0.6", lw=1.0, ls=":",
                    label="not enforced in this phase")  # fmt: skip
            a_.plot(t, np.where(active, raw, np.nan), color="tab:blue", lw=1.6,
                    label="enforced (CVODES between the nodes)")  # fmt: skip
            a_.axhline(0.0, color="tab:red", lw=1.0, label="constraint boundary")
            _mark(a_, bounds, label=True)
            a_.set_yscale("symlog", linthresh=1e-3)
            a_.set_ylabel(f"{label} margin [m]")
            a_.set_xlim(0.0, T)
            a_.grid(alpha=0.3)
            sel = np.asarray(active & (dist > cap) if label == "cone" else active, dtype=bool)
            worst = float(np.min(raw[sel])) if sel.any() else math.nan
            where = f" (ports > {cap * 1e3:g} mm apart)" if label == "cone" else ""
            a_.set_title(f"{label}: minimum {worst:+.3g} m while enforced{where}",
                         fontsize=10)  # fmt: skip
        if cone is not None:
            close = np.flatnonzero(dist <= cap)
            if close.size:
                axs[-1].axvspan(t[close[0]], T, color="0.85",
                                label=f"ports < {cap:g} m apart (capture)")  # fmt: skip
        for a_ in axs:
            a_.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        axs[-1].set_xlabel("time [s]")
        fig.suptitle("Margins to the true keep-out and cone surfaces [m] (> 0: satisfied; "
                     "symmetric log scale, linear within ±1 mm)", fontsize=10)  # fmt: skip
        files["margins"] = save_figure(fig, out / "margins.png")
    return files


# ------------------------------------------------------------------------------ transfer
def plot_transfer(
    problem: TransferProblem,
    result: OcpResult,
    verification: Any,
    scenario: Scenario,
    out: Path,
) -> dict[str, Path]:
    """``trajectory.png`` and ``thrust.png`` (module docstring)."""
    v = verification
    spec = problem.spec
    X, Xn = v.X, result.X
    files: dict[str, Path] = {}
    fig = Figure(figsize=(11.0, 5.0))
    views = ((1, 0, "y along-track [m]", "x radial [m]"),
             (1, 2, "y along-track [m]", "z orbit normal [m]"))  # fmt: skip
    for i, (h, w, xl, yl) in enumerate(views):
        ax = fig.add_subplot(1, 2, i + 1)
        ax.plot(X[:, h], X[:, w], color="tab:blue", lw=1.5, label="CVODES (optimal controls)")
        ax.plot(Xn[:, h], Xn[:, w], "o", color="tab:blue", ms=3, mfc="none", label="NLP nodes")
        ax.plot(X[0, h], X[0, w], "s", color="tab:green", label="start")
        ax.plot(spec.xf[h], spec.xf[w], "*", color="k", ms=10, label="target point")
        ax.plot(0.0, 0.0, "+", color="tab:red", ms=10, label="target (LVLH origin)")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=8)
    fig.suptitle(f"{scenario.name}: {spec.model} relative motion, T = {result.T:.4g} s, "
                 f"delta-v {v.delta_v_l2_m_s:.4g} m/s")  # fmt: skip
    files["trajectory"] = save_figure(fig, out / "trajectory.png")

    mass = scenario.chaser_mass_kg or 1.0
    fig = Figure(figsize=(10.5, 4.2))
    ax = fig.add_subplot(1, 1, 1)
    F = result.U * mass
    _steps(ax, result.t, F, tuple(f"F_{a} (LVLH)" for a in AXES))
    norm_limit = LimitKind(spec.accel_limit) is LimitKind.NORM
    if norm_limit:  # with a per-axis limit |F| may exceed the number: do not draw it there
        ax.stairs(np.linalg.norm(F, axis=1), result.t, color="k", lw=0.9, baseline=None,
                  label="|F|")  # fmt: skip
    if spec.accel_max_m_s2 is not None:
        _limits(ax, spec.accel_max_m_s2 * mass, LimitKind(spec.accel_limit), "N")
    ax.set_xlim(0.0, result.T)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("thrust [N]")
    shape = "limit on |F|" if norm_limit else "per-axis limit"
    ax.set_title(f"Thrust of the {mass:g} kg chaser ({shape}), piecewise constant on "
                 f"{problem.nlp.N} intervals")  # fmt: skip
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    files["thrust"] = save_figure(fig, out / "thrust.png")
    return files


# ------------------------------------------------------------------------------ slew
def plot_slew(
    problem: RigidBodySlew,
    result: OcpResult,
    verification: Any,
    scenario: Scenario,
    out: Path,
) -> dict[str, Path]:
    """``slew.png`` (module docstring)."""
    v = verification
    spec = problem.spec
    t, X = v.t, v.X
    q = X[:, 0:4] / np.linalg.norm(X[:, 0:4], axis=1)[:, None]
    ang = np.degrees(2.0 * np.arccos(np.clip(np.abs(q @ spec.qf_wxyz), 0.0, 1.0)))
    fig = Figure(figsize=(10.0, 8.0))
    axs = [fig.add_subplot(3, 1, i + 1) for i in range(3)]
    axs[0].plot(t, ang, color="tab:blue")
    axs[0].set_ylabel("angle to go [deg]")
    eig = f" (eigenaxis bang-bang: {problem.eigenaxis.T:.4g} s)" if problem.eigenaxis else ""
    axs[0].set_title(f"{scenario.name}: T = {result.T:.4g} s{eig}; final error "
                     f"{math.degrees(v.attitude_error_rad):.2g} deg (CVODES)")  # fmt: skip
    for i in range(3):
        axs[1].plot(t, np.degrees(X[:, 4 + i]), color=COLORS[i], label=f"Om_{AXES[i]}")
    axs[1].set_ylabel("body rate [deg/s]")
    _steps(axs[2], result.t, result.U, tuple(f"tau_{a}" for a in AXES))
    _limits(axs[2], spec.torque_max_Nm, LimitKind.PER_AXIS, "N m")
    axs[2].set_ylabel("torque [N m]")
    axs[2].set_xlabel("time [s]")
    for a_ in axs:
        a_.set_xlim(0.0, result.T)
        a_.grid(alpha=0.3)
    for a_ in axs[1:]:
        a_.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return {"slew": save_figure(fig, out / "slew.png")}


def plot_solution(
    problem: DockingProblem | TransferProblem | RigidBodySlew | VscmgSlew,
    result: OcpResult,
    verification: Any,
    reference: Reference,
    scenario: Scenario,
    out: Path,
    marks: list[tuple[str, float]] | None = None,
) -> dict[str, Path]:
    """The figures of the scenario's family into ``out``; returns ``{name: path}``
    (``marks``: a docking's phase boundaries, :func:`phase_marks`)."""
    del reference  # the figures use the CVODES re-simulation and the NLP controls
    if isinstance(problem, DockingProblem):
        figs = plot_docking(problem, result, verification, scenario, Path(out), marks)
        from guidance.apps.solve.vscmg_docking import plot_vscmg_docking

        if isinstance(problem, VscmgDockingProblem):
            figs.update(plot_vscmg_docking(problem, result, verification, scenario, Path(out)))
        return figs
    if isinstance(problem, TransferProblem):
        return plot_transfer(problem, result, verification, scenario, Path(out))
    if isinstance(problem, VscmgSlew):
        from guidance.apps.solve.vscmg_slew import plot_vscmg_slew

        return plot_vscmg_slew(problem, result, verification, scenario, Path(out))
    return plot_slew(problem, result, verification, scenario, Path(out))
