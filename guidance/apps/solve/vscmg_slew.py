"""``arpo solve`` of a VSCMG slew (:class:`~ocp.problems.VscmgSlew`): checks, reference, plot.

- :func:`vscmg_slew_checks`: the CVODES re-simulation of the full Euler-Poincare model
  (``VscmgSlew.verify``: rotor offset and friction of ``[actuators]``) against the true
  limits: motor torques, gimbal rates, wheel speeds, the singularity floor on
  ``m = det(C C^T)``, the terminal attitude and rest, and the inertial angular momentum of
  hub + gimbals + wheels, a first integral of the Euler-Poincare equations without external
  moment (thesis eq. 66), conserved to the integrator's tolerance.
- :func:`reference_from_vscmg_slew`: the attitude reference (``INERTIAL``); its moment is
  the torque the units exert on the spacecraft, ``L = J_lock(alpha) Om' + Om x Pi``
  (thesis eq. 63, ``guidance.sim.steering_loop.actuator_torque``).
- :func:`plot_vscmg_slew`: ``vscmg.png``: angle to go, singularity measure with its floor,
  gimbal angles, gimbal rates and wheel speeds with their limits, motor torques over their
  limits (all from the CVODES re-simulation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from dynamics.hints import Arr
from guidance.io.atomic import save_figure
from guidance.reference.trajectory import Reference, ReferenceFrame
from guidance.scenario import Scenario
from guidance.sim.steering_loop import actuator_torque
from ocp.problems import VscmgSlew
from ocp.problems.bounds import ControlLimit
from ocp.problems.slew.common import SlewVerification
from ocp.problems.slew.vscmg_model import vscmg_servo_model_full
from ocp.result import OcpResult

__all__ = [
    "MOMENTUM_TOLERANCE",
    "UnitLimits",
    "plot_vscmg_slew",
    "reference_from_vscmg_slew",
    "unit_panels",
    "vscmg_control_limits",
    "vscmg_slew_checks",
]

#: Allowed drift of the inertial angular momentum relative to the wheels' total momentum
#: ``sum_i I_s |Omega_i(0)|`` (CVODES relative tolerance is 1e-10 in the re-simulation).
MOMENTUM_TOLERANCE = 1e-5

RPM = 60.0 / (2.0 * math.pi)


def vscmg_control_limits(problem: VscmgSlew) -> tuple[ControlLimit, ...]:
    """The servo acceleration limits by key, on the columns of ``OcpResult.U``."""
    s, n = problem.spec, problem.n
    return (
        ControlLimit("[actuators] gimbal_accel_max_deg_s2", slice(0, n),
                     np.full(n, s.gimbal_accel_max_rad_s2)),
        ControlLimit("[actuators] wheel_accel_max_rpm_s", slice(n, 2 * n),
                     np.full(n, s.rotor_accel_max_rad_s2)),
    )  # fmt: skip


def vscmg_slew_checks(
    problem: VscmgSlew, v: SlewVerification, scenario: Scenario, check: Any
) -> dict[str, Any]:
    """Verification figures of a VSCMG slew (module docstring); ``check`` builds one
    ``Check(value, bound, kind, unit)`` of the pipeline."""
    crit = scenario.verification
    tol = crit.constraint_tolerance
    s = problem.spec
    lo, hi = s.rotor_speed_bounds_rad_s
    t_min = min(s.gimbal_torque_max_Nm, s.rotor_torque_max_Nm)
    sc = s.truth_spacecraft if s.truth_spacecraft is not None else s.spacecraft
    h_total = sum(u.rotor_spin_inertia * abs(w) for u, w in
                  zip(sc.units, s.rotor_speed0_rad_s, strict=True))  # fmt: skip
    out = {
        "torque_margin": check(v.torque_margin, -tol * t_min, "margin", "N m"),
        "gimbal_rate_margin": check(v.extra["gimbal_rate_margin"],
                                    -tol * s.gimbal_rate_max_rad_s, "margin", "rad/s"),
        "wheel_speed_margin": check(v.extra["rotor_speed_margin"] * RPM,
                                    -tol * max(abs(lo), hi) * RPM, "margin", "rpm"),
    }  # fmt: skip
    if s.singularity_floor is not None:
        out["singularity_margin"] = check(v.extra["singularity_min"] - s.singularity_floor,
                                          -tol, "margin", "")  # fmt: skip
    out["momentum_drift"] = check(v.extra["momentum_drift"], MOMENTUM_TOLERANCE * h_total,
                                  "error", "N m s")  # fmt: skip
    out["terminal_attitude_error"] = check(v.attitude_error_rad, crit.angle_tolerance_rad,
                                           "error", "rad")  # fmt: skip
    out["terminal_rate_error"] = check(v.extra["hub_rate_error"], crit.rate_tolerance_rad_s,
                                       "error", "rad/s")  # fmt: skip
    return out


def _torques(problem: VscmgSlew, X: Arr, U: Arr) -> tuple[Arr, Arr]:
    """Motor torques ``(n_samples, 2n)`` and the units' torque on the spacecraft
    ``(n_samples, 3)`` [N m] along ``X`` with the accelerations ``U`` held."""
    s = problem.spec
    sc = s.truth_spacecraft if s.truth_spacecraft is not None else s.spacecraft
    full = vscmg_servo_model_full(sc)
    torque = actuator_torque(sc)
    p = np.zeros(sc.np)
    taus = np.array([np.asarray(full(x, u, p)[1], dtype=float).ravel() for x, u in
                     zip(X, U, strict=True)])  # fmt: skip
    L = np.array([np.asarray(torque(x, tau, p), dtype=float).ravel() for x, tau in
                  zip(X, taus, strict=True)])  # fmt: skip
    return taus, L


def reference_from_vscmg_slew(
    problem: VscmgSlew, result: OcpResult, scenario: Scenario, t: Arr, X: Arr, U: Arr,
    xdot: Arr, metadata: Any,
) -> Reference:  # fmt: skip
    """The hub's attitude reference (``INERTIAL``, zero position) at the knots ``t`` with
    states ``X``, held accelerations ``U`` and rates ``xdot`` (module docstring)."""
    del result, scenario
    _, L = _torques(problem, X, U)
    q = X[:, 0:4] / np.linalg.norm(X[:, 0:4], axis=1)[:, None]
    zeros = np.zeros((t.size, 3))
    return Reference.from_arrays(
        t, zeros, X[:, 4:7], zeros, q_wxyz=q, Om_dot=xdot[:, 4:7], nu_dot=zeros, force=zeros,
        moment=L, frame=ReferenceFrame.INERTIAL, metadata=metadata,
    )  # fmt: skip


@dataclass(frozen=True)
class UnitLimits:
    """The limits :func:`unit_panels` draws (SI): gimbal rate [rad/s], wheel-speed bounds
    [rad/s], gimbal and wheel motor torques [N m]."""

    gimbal_rate_rad_s: float
    wheel_speed_rad_s: tuple[float, float]
    gimbal_torque_Nm: float
    wheel_torque_Nm: float


def unit_panels(axs: Any, t: Arr, units: Arr, taus: Arr, lim: UnitLimits) -> None:
    """Four panels on ``axs``: gimbal angles, gimbal rates and wheel speeds (``units``:
    ``(len(t), 3n)`` of ``[alpha, alpha', Omega]``) and the motor torques ``taus``
    ``(len(t), 2n)`` over their limits, each with its limits drawn (shared by the slew's
    and the docking's ``vscmg.png``)."""
    n = units.shape[1] // 3
    for i in range(n):
        c = f"C{i}"
        axs[0].plot(t, np.degrees(units[:, i]), color=c, label=f"alpha_{i}")
        axs[1].plot(t, np.degrees(units[:, n + i]), color=c, label=f"alpha'_{i}")
        axs[2].plot(t, units[:, 2 * n + i] * RPM, color=c, label=f"Omega_{i}")
        axs[3].plot(t, taus[:, i] / lim.gimbal_torque_Nm, color=c, label=f"gimbal {i}")
        axs[3].plot(t, taus[:, n + i] / lim.wheel_torque_Nm, color=c, ls="--",
                    label=f"wheel {i}")  # fmt: skip
    axs[0].set_ylabel("gimbal angle [deg]")
    for sg in (1, -1):
        axs[1].axhline(sg * math.degrees(lim.gimbal_rate_rad_s), color="0.3", lw=3.0,
                       alpha=0.3)  # fmt: skip
        axs[3].axhline(sg, color="0.3", lw=3.0, alpha=0.3)
    axs[1].set_ylabel("gimbal rate [deg/s]")
    for b in lim.wheel_speed_rad_s:
        axs[2].axhline(b * RPM, color="0.3", lw=3.0, alpha=0.3)
    axs[2].set_ylabel("wheel speed [rpm]")
    axs[3].set_ylabel("motor torque / limit")


def plot_vscmg_slew(
    problem: VscmgSlew, result: OcpResult, v: SlewVerification, scenario: Scenario, out: Path
) -> dict[str, Path]:
    """``vscmg.png`` (module docstring)."""
    s, n = problem.spec, problem.n
    t, X = v.t, v.X
    k = np.minimum(np.searchsorted(result.t, t, side="right") - 1, result.U.shape[0] - 1)
    taus, _ = _torques(problem, X, result.U[k])
    q = X[:, 0:4] / np.linalg.norm(X[:, 0:4], axis=1)[:, None]
    ang = np.degrees(2.0 * np.arccos(np.clip(np.abs(q @ s.qf_wxyz), 0.0, 1.0)))
    m = np.array([float(problem.measure(x[7 : 7 + n])) for x in X])
    fig = Figure(figsize=(10.0, 13.0))
    axs = [fig.add_subplot(6, 1, i + 1) for i in range(6)]
    axs[0].plot(t, ang, color="tab:blue")
    axs[0].set_ylabel("angle to go [deg]")
    axs[0].set_title(f"{scenario.name}: T = {result.T:.4g} s; final error "
                     f"{math.degrees(v.attitude_error_rad):.2g} deg (CVODES, full model)")
    axs[1].plot(t, m, color="tab:purple", label="m = det(C C^T)")
    if s.singularity_floor is not None:
        axs[1].axhline(s.singularity_floor, color="0.3", lw=3.0, alpha=0.3,
                       label=f"floor {s.singularity_floor:g}")  # fmt: skip
    axs[1].set_ylabel("singularity measure")
    unit_panels(axs[2:6], t, X[:, 7 : 7 + 3 * n], taus, UnitLimits(
        s.gimbal_rate_max_rad_s, s.rotor_speed_bounds_rad_s, s.gimbal_torque_max_Nm,
        s.rotor_torque_max_Nm))  # fmt: skip
    axs[5].set_xlabel("time [s]")
    for a_ in axs:
        a_.set_xlim(0.0, result.T)
        a_.grid(alpha=0.3)
    for a_ in axs[1:]:
        a_.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return {"vscmg": save_figure(fig, out / "vscmg.png")}
