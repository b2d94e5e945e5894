"""Values of the docking NMPC: its configuration, goal, per-sample solution and statuses.

:class:`NmpcConfig` is the receding-horizon configuration of :mod:`ocp.rhc.config` (how each
sample's NLP is solved: :class:`NmpcMode`, the QP and NLP solvers; the statuses and presets
are re-exported from there) with the docking NMPC's own fields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import casadi as ca
import numpy as np

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError

# The annotations of the fields NmpcConfig inherits from RhcConfig, resolvable here for
# documentation tools (with QpConfig, SolverConfig of ocp.solvers, imported below).
from ocp.jit import JitOptions  # noqa: F401
from ocp.problems.docking.nmpc_stage import NODE, NODE_GOAL, NmpcWeights
from ocp.rhc.config import (
    FATROP_WARM,
    IPOPT_COLD,
    IPOPT_WARM,
    RTI_HPIPM,
    NmpcMode,
    QpBackend,
    RhcConfig,
    RtiFeedback,
    SolveStatus,
    rti_qp,
)
from ocp.solvers import QpConfig, SolverConfig  # noqa: F401

if TYPE_CHECKING:
    from ocp.rhc.declared import RecedingHorizonStages
    from ocp.rhc.layout import PrimalDual, StageLayout

__all__ = [
    "FATROP_WARM",
    "IPOPT_COLD",
    "IPOPT_WARM",
    "RTI_HPIPM",
    "InfeasibleConfigurationError",
    "NmpcConfig",
    "NmpcGoal",
    "NmpcMode",
    "NmpcSolution",
    "QpBackend",
    "RtiFeedback",
    "SolveStatus",
    "nmpc_solution",
    "rti_qp",
]


class InfeasibleConfigurationError(OcpDefinitionError):
    """The requested NMPC cannot dock: e.g. the thrust cannot follow the tumbling port."""


@dataclass(frozen=True)
class NmpcConfig(RhcConfig):
    """Configuration of :class:`~ocp.problems.docking.nmpc.DockingNmpc` (SI units): the
    receding-horizon solve of :class:`~ocp.rhc.config.RhcConfig` plus

    Attributes:
        target_substeps: RK4 steps per interval of the target-tumble prediction.
        weights: cost weights (an NLP parameter; ``DockingNmpc.set_weights``).
        cone_apex_offset_m: the NMPC's cone apex sits this far behind the target port, so
            the docking point is strictly inside it [m] (>= 0).
        propellant_l1: build the per-axis L1 propellant term into the NLP (three more
            stage controls and six rows; its price is ``NmpcWeights.propellant``).
        corridor_half_angle_rad: the approach corridor of the chaser's CENTRE OF MASS as a
            soft constraint at the nodes where the cone is enforced: the CM within this
            half-angle [rad] of the target port axis, apex at the target port (the truth
            safety corridor of the closed loop, tightened by the caller; one more slack per
            stage); ``None``: not built. The cone constrains the chaser's port; a chaser
            turned off its docking attitude can keep its port in the cone while its CM, 0.8
            m behind it in the shipped scenarios, leaves the corridor.
        rti_gap_tol: RTI mode with QP feedback: when the plan after the sample's one
            Gauss-Newton step still has a shooting gap (the largest multiple-shooting
            defect, in the units of the chaser state) above this, the same sample goes on
            with SQP iterations from it (``sqp_max_iter``, ``sqp_tol``, within the
            deadline), so the command comes from a dynamically consistent plan; ``None``:
            pure RTI. One Gauss-Newton step leaves a gap of second order in the step: it
            stays below 5e-4 while the plan only shifts, and grows to 0.01-0.2 where the
            plan turns over within a few samples (a direct approach through the band
            where the chaser cannot stay synchronised with a fast tumble: the attitude
            swings by tens of degrees to put the thrust diagonals on the centripetal
            demand); there the linearised plan promised a closer approach than the
            chaser can fly, and the chaser lagged the cone until its centre of mass left
            the corridor.
    """

    target_substeps: int = 4
    weights: NmpcWeights = field(default_factory=NmpcWeights)
    cone_apex_offset_m: float = 0.2
    propellant_l1: bool = False
    corridor_half_angle_rad: float | None = None
    rti_gap_tol: float | None = 1.0e-3

    def __post_init__(self) -> None:
        super().__post_init__()
        v = self.target_substeps
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise OcpDefinitionError(f"NmpcConfig.target_substeps = {v!r} must be an integer >= 1")
        if not isinstance(self.weights, NmpcWeights):
            raise OcpDefinitionError("NmpcConfig.weights must be NmpcWeights")
        off = float(self.cone_apex_offset_m)
        if not math.isfinite(off) or off < 0.0:
            raise OcpDefinitionError(f"NmpcConfig.cone_apex_offset_m = {off!r} must be >= 0")
        th = self.corridor_half_angle_rad
        if th is not None:
            if not (math.isfinite(float(th)) and 0.0 < float(th) < 0.5 * math.pi):
                raise OcpDefinitionError(
                    f"NmpcConfig.corridor_half_angle_rad = {th!r} must be in (0, pi/2) rad, "
                    "or None for no corridor constraint"
                )
            object.__setattr__(self, "corridor_half_angle_rad", float(th))
        tol = self.rti_gap_tol
        if tol is not None:
            if isinstance(tol, bool) or not (math.isfinite(float(tol)) and float(tol) > 0.0):
                raise OcpDefinitionError(
                    f"NmpcConfig.rti_gap_tol = {tol!r} must be finite and > 0, or None for "
                    "the pure real-time iteration"
                )
            object.__setattr__(self, "rti_gap_tol", float(tol))


#: The goal rows of ``p_k`` in the order of :class:`NmpcGoal`'s fields.
_GOAL_ROWS = ("standoff", "standoff_rate", "keep_out_active", "cone_active")


@dataclass(frozen=True, eq=False)
class NmpcGoal:
    """The time-varying goal on the ``N + 1`` nodes of a horizon (arrays of shape (N+1,)).

    Attributes:
        standoff_m: goal distance of the chaser port from the target port along the target
            port axis [m] (0: docked).
        standoff_rate_m_s: its time derivative [m/s] (negative on a closing glide slope).
        keep_out_active: 1 where the keep-out zone is enforced (node 0 is never constrained).
        cone_active: 1 where the approach cone is enforced.
    """

    standoff_m: Arr
    standoff_rate_m_s: Arr
    keep_out_active: Arr
    cone_active: Arr

    @classmethod
    def constant(cls, N: int, standoff_m: float, keep_out: bool, cone: bool) -> NmpcGoal:
        """The same goal at every node."""
        one = np.ones(N + 1)
        return cls(standoff_m * one, 0.0 * one, float(keep_out) * one, float(cone) * one)

    @classmethod
    def from_node_parameters(cls, Pn: Arr) -> NmpcGoal:
        """The goal held in the per-node parameters ``Pn (N + 1, n_node)`` (``PER_NODE_LAYOUT``)."""
        return cls(*(np.asarray(Pn[:, NODE[name]], dtype=float).reshape(-1)
                     for name in _GOAL_ROWS))  # fmt: skip

    def rows(self, N: int) -> Arr:
        """The goal entries of ``p_k`` (``PER_NODE_LAYOUT``), shape ``(N + 1, 4)``, one row
        per node."""
        out = np.column_stack([np.asarray(a, dtype=float).reshape(-1) for a in
                               (self.standoff_m, self.standoff_rate_m_s, self.keep_out_active,
                                self.cone_active)])  # fmt: skip
        if out.shape != (N + 1, NODE_GOAL.stop - NODE_GOAL.start) or not np.all(
            np.isfinite(out)
        ):
            raise OcpDefinitionError(
                f"NmpcGoal arrays must be finite with {N + 1} entries (the nodes), got shape "
                f"{out.shape}"
            )
        return out


@dataclass(frozen=True, eq=False)
class NmpcSolution:
    """One NMPC sample.

    Attributes:
        u: the command ``[F (3) N, tau (3) N m]``, chaser body frame, for the next sample
            (finite, within the actuator limits; the shifted previous plan's on failure).
        success: the plan was updated by this solve (``CONVERGED`` or ``MAX_ITER``).
        status: :class:`SolveStatus`; message: the solver's own status text.
        solve_time_s: preparation (when done in this call) + feedback [s].
        preparation_time_s, feedback_time_s: the two RTI phases [s] (feedback = latency).
        iterations: SQP / IPOPT / fatrop iterations; qp_iterations: HPIPM iterations (sum).
        cost: objective of the plan; max_gap: largest shooting gap of the plan [SI].
        keep_out_margin_m, cone_margin_m: smallest predicted margins at the active nodes to
            the TRUE keep-out zone / cone [m] (``inf`` when inactive).
        max_slack: largest soft-constraint slack of the plan.
        plan_age: samples since the last successful solve (0 after a success).
        X, U: the plan, chaser states ``(N+1, 13)`` and controls ``(N, 6)``, one row per
            node / interval; XT: target prediction ``(N+1, 7)``.
        deadline_missed: ``solve_time_s`` exceeded the deadline.
    """

    u: Arr
    success: bool
    status: SolveStatus
    message: str
    solve_time_s: float
    preparation_time_s: float
    feedback_time_s: float
    iterations: int
    qp_iterations: int
    cost: float
    max_gap: float
    keep_out_margin_m: float
    cone_margin_m: float
    max_slack: float
    plan_age: int
    X: Arr
    U: Arr
    XT: Arr
    deadline_missed: bool

    def stats(self) -> dict[str, float]:
        """Scalar statistics (for ``ControlDecision.stats``)."""
        return {
            "solve_time_s": self.solve_time_s,
            "preparation_time_s": self.preparation_time_s,
            "feedback_time_s": self.feedback_time_s,
            "iterations": float(self.iterations),
            "qp_iterations": float(self.qp_iterations),
            "cost": self.cost,
            "constraint_violation": self.max_gap,
            "keep_out_margin_m": self.keep_out_margin_m,
            "cone_margin_m": self.cone_margin_m,
            "max_slack": self.max_slack,
            "plan_age": float(self.plan_age),
            "deadline_missed": float(self.deadline_missed),
        }


class SampleSource(Protocol):
    """What :func:`nmpc_solution` reads of a docking NMPC (a
    :class:`~ocp.rhc.controller.RecedingHorizonController` with a command clip)."""

    N: int
    plan_age: int

    @property
    def layout(self) -> StageLayout: ...  # noqa: D102

    @property
    def stages(self) -> RecedingHorizonStages: ...  # noqa: D102

    @property
    def config(self) -> RhcConfig: ...  # noqa: D102

    @property
    def iterate(self) -> PrimalDual | None: ...  # noqa: D102

    def clip_command(self, u: Arr) -> Arr: ...  # noqa: D102


def nmpc_solution(
    nmpc: SampleSource,
    evaluate: ca.Function,
    n_target: int,
    w: Arr | None,
    P: Arr | None,
    XT: Arr | None,
    status: SolveStatus,
    message: str,
    times: tuple[float, float, float],
    iterations: tuple[int, int],
) -> NmpcSolution:
    """The :class:`NmpcSolution` of one sample of a docking NMPC (the rigid chaser's and the
    VSCMG chaser's build it the same way).

    Args:
        nmpc: the controller (its layout, stages, current plan, command clipping, deadline).
        evaluate: ``evaluate(w, P)``, whose first five outputs are the plan's cost, largest
            shooting gap, keep-out and cone margins [m] and largest slack.
        n_target: entries of the target state per node (the rows of ``XT``).
        w: the new plan's primal variables; ``None`` (failed): the command, states and
            figures are the current (shifted) plan's, or NaN (and a zero command)
            without one.
        P: the sample's parameters; XT: the target prediction ``(N + 1, n_target)``.
        status, message: the solve's outcome.
        times: ``(total, preparation, feedback)`` [s]; iterations: ``(solver, QP)``.
    """
    lay, st = nmpc.layout, nmpc.stages
    nu = st.nu_ode
    current = nmpc.iterate
    plan = w if w is not None else (current.w if current is not None else None)
    nan = math.nan
    if plan is not None and P is not None:
        X, U = lay.split(plan)
        u = nmpc.clip_command(U[0, :nu])
        f, gap, ko, cone, slack = (float(v) for v in evaluate(plan, P)[:5])
    else:
        X = np.full((nmpc.N + 1, st.nx), nan)
        U = np.full((nmpc.N, st.nu), nan)
        u = np.zeros(nu)
        f = gap = ko = cone = slack = nan
    total, prep, fb = times
    return NmpcSolution(
        u=u, success=w is not None, status=status, message=message, solve_time_s=total,
        preparation_time_s=prep, feedback_time_s=fb, iterations=iterations[0],
        qp_iterations=iterations[1], cost=f, max_gap=gap, keep_out_margin_m=ko,
        cone_margin_m=cone, max_slack=slack, plan_age=nmpc.plan_age, X=X, U=U[:, :nu],
        XT=XT if XT is not None else np.full((nmpc.N + 1, n_target), nan),
        deadline_missed=total > nmpc.config.deadline,
    )  # fmt: skip
