"""Phases of a docking approach for the NMPC: hold point, glide slope, docking point.

The receding-horizon NMPC (:mod:`ocp.problems.docking.nmpc`) tracks a time-varying goal: the
chaser port at ``s_goal(t)`` along the rotating target port axis
(:class:`~ocp.problems.docking.nmpc_types.NmpcGoal`). This module
turns a simple two-phase approach into that goal:

1. ``APPROACH``: go to the hold point ``s_goal = hold_standoff_m`` (outside the keep-out
   zone, on the port axis), keep-out enforced at every node, cone off;
2. ``FINAL``: once the chaser is settled at the hold point (port error, its rate and the
   docking-attitude error within the switch tolerances), close along the port axis on a
   glide slope ``s_goal(t) = max(0, s_hold - v_app (t - t_switch))`` with the approach
   cone enforced at every node and the keep-out off (the cone keeps the chaser on the
   corridor), then hold the docking point ``s_goal = 0``.

If, during ``FINAL``, the chaser port leaves the (true) cone by more than
``abort_cone_margin_m`` the scheduler falls back to ``APPROACH`` (back to the hold point).
All quantities are evaluated with the controller's model (:meth:`DockingModel.geometry`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from dynamics.hints import Arr
from dynamics.quaternion import quat_to_rot
from ocp.errors import OcpDefinitionError
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.nmpc_types import NmpcGoal
from ocp.problems.docking.spec import KeepOutZone


class DockingPhase(enum.Enum):
    """Phase of the approach (module docstring)."""

    APPROACH = "approach"
    FINAL = "final"


@dataclass(frozen=True)
class ApproachPlan:
    """Parameters of the two-phase approach (SI).

    Attributes:
        hold_standoff_m: hold point: chaser port this far out on the target port axis [m].
        approach_speed_m_s: closing speed of the glide slope [m/s].
        switch_position_m: port error to the hold point below which FINAL may start [m].
        switch_speed_m_s: port-error rate below which FINAL may start [m/s].
        switch_attitude_rad: docking-attitude error below which FINAL may start [rad].
        abort_cone_margin_m: leaving the true cone by more than this in FINAL goes back to
            APPROACH [m] (> 0).
    """

    hold_standoff_m: float = 6.0
    approach_speed_m_s: float = 0.05
    switch_position_m: float = 0.5
    switch_speed_m_s: float = 0.05
    switch_attitude_rad: float = math.radians(5.0)
    abort_cone_margin_m: float = 0.3

    def __post_init__(self) -> None:
        for name in ("hold_standoff_m", "approach_speed_m_s", "switch_position_m",
                     "switch_speed_m_s", "switch_attitude_rad", "abort_cone_margin_m"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v <= 0.0:
                raise OcpDefinitionError(f"ApproachPlan.{name} = {v!r} must be finite and > 0")
            object.__setattr__(self, name, v)


class ApproachScheduler:
    """The phase machine and the goal it gives the NMPC (module docstring).

    Args:
        plan: the approach parameters.
        model: the controller's model (ports, geometry).
        N, sample_time_s: the NMPC's horizon and period.
        keep_out: the keep-out zone (checked: the hold point must lie outside it).
        cone_half_angle_rad: the true approach cone, for the abort test (``None``: no test).
    """

    def __init__(
        self,
        plan: ApproachPlan,
        model: DockingModel,
        N: int,
        sample_time_s: float,
        keep_out: KeepOutZone | None = None,
        cone_half_angle_rad: float | None = None,
    ) -> None:
        self.plan, self.model, self.N, self.h = plan, model, int(N), float(sample_time_s)
        self.cone_half_angle = cone_half_angle_rad
        r_t, a_t, _ = model.target_port
        c = r_t - model.docked_rotation @ model.chaser_port[0] + plan.hold_standoff_m * a_t
        if keep_out is not None:
            lvl = float(np.sqrt(np.sum((c / keep_out.semi_axes_m) ** 2)))
            if lvl <= 1.0 + keep_out.margin_fraction:
                raise OcpDefinitionError(
                    f"ApproachPlan.hold_standoff_m = {plan.hold_standoff_m:g} m puts the hold "
                    f"point (chaser CM {np.linalg.norm(c):.3g} m from the target) inside the "
                    f"keep-out zone {keep_out.semi_axes_m.tolist()} m (inflated by "
                    f"{keep_out.margin_fraction:g}); use a larger standoff"
                )
        self.phase = DockingPhase.APPROACH
        self.t_switch: float | None = None

    def reset(self) -> None:
        """Back to APPROACH."""
        self.phase = DockingPhase.APPROACH
        self.t_switch = None

    def errors(self, x: Arr) -> tuple[float, float, float, float]:
        """``(|e_p| to the hold point [m], |e_v| its rate seen from the target [m/s],
        docking-attitude error [rad], true cone margin of the chaser port [m])`` at the model
        state ``x`` (20)."""
        g = self.model.geometry_function(x=np.asarray(x, dtype=float))
        a_t = np.asarray(g["a_t"], dtype=float).reshape(3)
        d = np.asarray(g["d"], dtype=float).reshape(3)
        d_dot = np.asarray(g["d_dot"], dtype=float).reshape(3)
        q_err = np.asarray(g["q_err"], dtype=float).reshape(4)
        xv = np.asarray(x, dtype=float)
        sl = self.model.slices
        Rt = np.asarray(quat_to_rot(xv[sl["q_t"]]), dtype=float)
        w_t = xv[sl["Om_t"]] - Rt.T @ np.array([0.0, 0.0, self.model.mean_motion])
        d_t = Rt.T @ d
        ev = float(np.linalg.norm(Rt.T @ d_dot - np.cross(w_t, d_t)))
        ep = float(np.linalg.norm(d - self.plan.hold_standoff_m * a_t))
        att = 2.0 * math.atan2(float(np.linalg.norm(q_err[1:])), abs(float(q_err[0])))
        ad = float(a_t @ d)
        perp = float(np.linalg.norm(d - ad * a_t))
        th = self.cone_half_angle if self.cone_half_angle is not None else math.pi / 2
        cone = math.sin(th) * ad - math.cos(th) * perp
        return ep, ev, att, cone

    def update(self, t: float, x: Arr) -> list[str]:
        """Advance the phase machine with the state ``x`` at ``t`` [s]; returns events."""
        p = self.plan
        ep, ev, att, cone = self.errors(x)
        if self.phase is DockingPhase.APPROACH:
            if ep < p.switch_position_m and ev < p.switch_speed_m_s and (
                att < p.switch_attitude_rad
            ):
                self.phase = DockingPhase.FINAL
                self.t_switch = float(t)
                return [f"phase final: settled at the hold point (port error {ep:.3g} m, "
                        f"attitude {math.degrees(att):.3g} deg) at t = {t:g} s"]  # fmt: skip
        elif self.cone_half_angle is not None and cone < -p.abort_cone_margin_m:
            self.phase = DockingPhase.APPROACH
            self.t_switch = None
            return [f"phase approach: chaser port {-cone:.3g} m outside the approach cone at "
                    f"t = {t:g} s; back to the hold point"]  # fmt: skip
        return []

    def goal(self, t: float) -> NmpcGoal:
        """The goal on the nodes ``t + k h``, ``k = 0 .. N``."""
        N, p = self.N, self.plan
        tk = t + self.h * np.arange(N + 1)
        first = np.arange(N + 1) >= 1
        if self.phase is DockingPhase.APPROACH:
            s = np.full(N + 1, p.hold_standoff_m)
            return NmpcGoal(s, np.zeros(N + 1), first.astype(float), np.zeros(N + 1))
        ts = self.t_switch if self.t_switch is not None else t
        s = np.maximum(0.0, p.hold_standoff_m - p.approach_speed_m_s * (tk - ts))
        rate = np.where(s > 0.0, -p.approach_speed_m_s, 0.0)
        return NmpcGoal(s, rate, np.zeros(N + 1), first.astype(float))


__all__ = ["ApproachPlan", "ApproachScheduler", "DockingPhase"]
