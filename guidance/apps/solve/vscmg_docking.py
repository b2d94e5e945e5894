"""``arpo solve`` of a docking scenario with ``[actuators] type = "vscmg"``
(:class:`~ocp.problems.docking.vscmg.VscmgDockingProblem`): spec, checks, plot.

- :func:`vscmg_docking_spec`: the scenario's docking spec and units as a
  :class:`~ocp.problems.docking.vscmg.VscmgDockingSpec` (the NLP's units without mounting
  offsets, the verification's with them: ``MomentumActuators.nlp_spacecraft`` /
  ``spacecraft``);
- :func:`plan_scenario`: the scenario a plan is solved on, with a share of the actuator
  limits (``[actuators] plan_limit_fraction`` for ``arpo solve``'s VSCMG docking,
  ``[closed_loop.track] ocp_limit_fraction`` for ``arpo track``'s plans): the one place
  where a plan's limits are scaled;
- :func:`vscmg_docking_checks`: the VSCMG figures of the CVODES re-simulation through the
  full Euler-Poincare model against the TRUE limits: gimbal rates, wheel speeds, gimbal and
  wheel motor torques, the singularity floor on ``m = det(C C^T)`` and the stored-momentum
  bound (the docking margins, the body torque's included, are the pipeline's);
- :func:`plot_vscmg_docking`: ``vscmg.png``: singularity measure with its floor, gimbal
  angles, gimbal rates and wheel speeds with their limits, motor torques over their limits
  and the stored momentum against its bound.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from dynamics.errors import ScenarioError
from dynamics.hints import Arr
from guidance.apps.solve.vscmg_slew import RPM, UnitLimits, unit_panels
from guidance.io.atomic import save_figure
from guidance.scenario import Scenario
from guidance.scenario.actuators import MomentumActuators
from ocp.problems import ActuatorLimits, LimitKind
from ocp.problems.bounds import ControlLimit
from ocp.problems.docking.problem import DockingVerification
from ocp.problems.docking.vscmg import VscmgDockingMargins, VscmgDockingProblem, VscmgDockingSpec
from ocp.result import OcpResult

__all__ = [
    "plan_scenario",
    "plot_vscmg_docking",
    "vscmg_docking_checks",
    "vscmg_docking_control_limits",
    "vscmg_docking_spec",
]



def _scaled_limits(limits: ActuatorLimits, factor: float, thrust: bool) -> ActuatorLimits:
    """``limits`` with the torque [N m] bound (and with ``thrust`` the thrust [N] bound)
    multiplied by ``factor`` (validated again by :class:`~ocp.problems.ActuatorLimits`)."""

    def scale(values: Arr, kind: LimitKind) -> Arr | float:
        # a 'norm' limit is stored as 3 equal entries but given as one number
        return float(values[0]) * factor if kind is LimitKind.NORM else values * factor

    out = replace(limits, torque_max_Nm=scale(limits.torque_max_Nm,
                                              LimitKind.parse(limits.torque_limit)))
    if thrust:
        out = replace(out, thrust_max_N=scale(limits.thrust_max_N,
                                              LimitKind.parse(limits.thrust_limit)))
    return out


def plan_scenario(scenario: Scenario, fraction: float, *, thrust: bool = False) -> Scenario:
    """The scenario a plan is solved on: its body-torque bound ``torque_max_Nm`` (with
    ``thrust``, its ``thrust_max_N`` too) and, with momentum-exchange units, their
    gimbal-rate and motor-torque limits multiplied by ``fraction`` in ``(0, 1]``
    (:meth:`~guidance.scenario.actuators.MomentumActuators.plan_share`); the rest of the
    authority is the tracking feedback's. ``fraction = 1`` returns ``scenario`` itself.

    Raises:
        ScenarioError: ``fraction`` outside ``(0, 1]``.
    """
    units = scenario.actuators
    if units is not None:
        units = units.plan_share(fraction)  # validates the fraction
    elif not (0.0 < float(fraction) <= 1.0):
        raise ScenarioError(f"the plan's share of the actuator limits is {fraction!r}; it "
                            "must be in (0, 1]")  # fmt: skip
    if float(fraction) == 1.0:
        return scenario
    spec: Any = scenario.spec
    spec = replace(spec, actuators=_scaled_limits(spec.actuators, float(fraction), thrust))
    return replace(scenario, spec=spec, actuators=units)


def vscmg_docking_spec(scenario: Scenario, units: MomentumActuators) -> VscmgDockingSpec:
    """The VSCMG docking specification of a docking scenario with VSCMG units."""
    spec: Any = scenario.spec
    return VscmgDockingSpec(
        docking=spec, spacecraft=units.nlp_spacecraft, gimbal0_rad=units.gimbal0_rad,
        wheel_speed0_rad_s=units.wheel_speed0_rad_s,
        gimbal_rate_max_rad_s=units.gimbal_rate_max_rad_s,
        wheel_speed_bounds_rad_s=units.wheel_speed_bounds_rad_s,
        gimbal_torque_max_Nm=units.gimbal_torque_max_Nm,
        wheel_torque_max_Nm=units.wheel_torque_max_Nm,
        gimbal_accel_max_rad_s2=units.gimbal_accel_max_rad_s2,
        wheel_accel_max_rad_s2=units.wheel_accel_max_rad_s2,
        singularity_floor=units.singularity_floor,
        stored_momentum_max_Nms=units.stored_momentum_max_Nms,
        limit_backoff=units.limit_backoff, truth_spacecraft=units.spacecraft,
        torque_backoff=units.torque_backoff,
    )  # fmt: skip


def vscmg_docking_control_limits(problem: VscmgDockingProblem) -> tuple[ControlLimit, ...]:
    """The thrust and servo acceleration limits by key, on the columns of ``OcpResult.U``."""
    s, n = problem.vspec, problem.n
    act = problem.spec.actuators
    return (
        ControlLimit("[actuators] thrust_max_N", slice(0, 3), np.asarray(act.thrust_max_N)),
        ControlLimit("[actuators] gimbal_accel_max_deg_s2", slice(3, 3 + n),
                     np.full(n, s.gimbal_accel_max_rad_s2)),
        ControlLimit("[actuators] wheel_accel_max_rpm_s", slice(3 + n, 3 + 2 * n),
                     np.full(n, s.wheel_accel_max_rad_s2)),
    )  # fmt: skip


def vscmg_docking_checks(problem: VscmgDockingProblem, margins: VscmgDockingMargins,
                         scenario: Scenario, check: Any) -> dict[str, Any]:  # fmt: skip
    """The VSCMG checks (module docstring); ``check`` builds one ``Check(value, bound,
    kind, unit)`` of the pipeline."""
    tol = scenario.verification.constraint_tolerance
    s = problem.vspec
    w = max(abs(v) for v in s.wheel_speed_bounds_rad_s)
    return {
        "gimbal_rate_margin": check(margins.gimbal_rate_margin_rad_s,
                                    -tol * s.gimbal_rate_max_rad_s, "margin", "rad/s"),
        "wheel_speed_margin": check(margins.wheel_speed_margin_rad_s * RPM, -tol * w * RPM,
                                    "margin", "rpm"),
        "gimbal_torque_margin": check(margins.gimbal_torque_margin_Nm,
                                      -tol * s.gimbal_torque_max_Nm, "margin", "N m"),
        "wheel_torque_margin": check(margins.wheel_torque_margin_Nm,
                                     -tol * s.wheel_torque_max_Nm, "margin", "N m"),
        "singularity_margin": check(margins.singularity_margin, -tol, "margin", ""),
        "stored_momentum_margin": check(margins.stored_momentum_margin_Nms,
                                        -tol * s.momentum_capacity_Nms, "margin", "N m s"),
    }  # fmt: skip


def plot_vscmg_docking(problem: VscmgDockingProblem, result: OcpResult,
                       v: DockingVerification, scenario: Scenario,
                       out: Path) -> dict[str, Path]:  # fmt: skip
    """``vscmg.png`` (module docstring), from the CVODES re-simulation of the full model."""
    s, nxd = problem.vspec, problem.model.nx
    mg = problem.unit_margins(v, result)
    t, X = v.t, v.X
    fig = Figure(figsize=(10.0, 13.0))
    axs = [fig.add_subplot(6, 1, i + 1) for i in range(6)]
    axs[0].plot(t, mg.singularity_t, color="tab:purple", label="m = det(C C^T)")
    axs[0].axhline(s.singularity_floor, color="0.3", lw=3.0, alpha=0.3,
                   label=f"floor {s.singularity_floor:g}")  # fmt: skip
    axs[0].set_ylabel("singularity measure")
    axs[0].set_title(f"{scenario.name}: T = {result.T:.4g} s; min m = {mg.singularity_min:.3g} "
                     "(CVODES, full model)")
    unit_panels(axs[1:5], t, X[:, nxd:], mg.motor_torques_t, UnitLimits(
        s.gimbal_rate_max_rad_s, s.wheel_speed_bounds_rad_s, s.gimbal_torque_max_Nm,
        s.wheel_torque_max_Nm))  # fmt: skip
    axs[5].plot(t, mg.stored_momentum_t, color="tab:green", label="|h|")
    axs[5].axhline(s.momentum_capacity_Nms, color="0.3", lw=3.0, alpha=0.3,
                   label=f"bound {s.momentum_capacity_Nms:g} N m s")  # fmt: skip
    axs[5].set_ylabel("stored momentum [N m s]")
    axs[5].set_xlabel("time [s]")
    for a_ in axs:
        a_.set_xlim(0.0, result.T)
        a_.grid(alpha=0.3)
        a_.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return {"vscmg": save_figure(fig, out / "vscmg.png")}
