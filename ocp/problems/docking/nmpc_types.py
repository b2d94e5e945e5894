"""Values of the docking NMPC: its configuration, goal, per-sample solution and statuses.

:class:`NmpcConfig` selects how each sample's NLP is solved (:class:`NmpcMode`; the
strategies are in :mod:`ocp.problems.docking.nmpc_strategies`) and carries the typed solver
configurations (:class:`ocp.solvers.SolverConfig` for IPOPT / fatrop,
:class:`ocp.solvers.QpConfig` for the HPIPM QP of the real-time iteration and the SQP), all
validated on construction (unknown option names are rejected).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError
from ocp.jit import JitOptions
from ocp.problems.docking.nmpc_stage import NODE, NODE_GOAL, NmpcWeights
from ocp.solvers import QpConfig, SolverConfig, SolverKind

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
    "rti_qp",
]


class InfeasibleConfigurationError(OcpDefinitionError):
    """The requested NMPC cannot dock: e.g. the thrust cannot follow the tumbling port."""


class NmpcMode(Enum):
    """How each sample's NLP is solved (:mod:`ocp.problems.docking.nmpc`)."""

    RTI = "rti"
    SQP = "sqp"
    IPOPT = "ipopt"
    FATROP = "fatrop"


class RtiFeedback(Enum):
    """What the RTI's feedback phase computes once the measurement is known."""

    QP = "qp"  #: solve the prepared QP with the measured initial state (HPIPM)
    SENSITIVITY = "sensitivity"
    """The QP is solved in the PREPARATION for the predicted initial state; the feedback is
    its first-order correction ``du = K (x_meas - x_pred)`` from the Riccati gains of the
    QP with its active set frozen (tangential predictor): microseconds of latency, exact to
    first order while the active set does not change."""


class QpBackend(Enum):
    """Which solver takes the Gauss-Newton QP of the RTI / SQP modes."""

    AUTO = "auto"  #: ``riccati`` where a C compiler exists, else ``hpipm``
    RICCATI = "riccati"
    """The compiled Riccati interior point on the stage blocks
    (:class:`ocp.rhc.riccati_qp.RiccatiQp`), warm-started from the previous QP."""
    HPIPM = "hpipm"  #: HPIPM through ``casadi.conic`` on the sparse QP (``NmpcConfig.qp``)


class SolveStatus(Enum):
    """Outcome of one NMPC solve."""

    CONVERGED = "converged"  #: converged (RTI: the QP was solved)
    MAX_ITER = "max_iter"  #: iteration limit at a usable iterate (a suboptimal plan)
    TIMEOUT = "timeout"  #: deadline exceeded; the plan was not updated
    FAILED = "failed"  #: solver failure or non-finite result; the plan was not updated


#: IPOPT options of the warm-started per-sample solve (``NmpcMode.IPOPT``).
IPOPT_WARM: Mapping[str, Any] = {
    "print_level": 0, "sb": "yes", "tol": 1e-6, "max_iter": 100,
    "mu_strategy": "adaptive", "warm_start_init_point": "yes", "mu_init": 1e-4,
    "warm_start_bound_push": 1e-6, "warm_start_bound_frac": 1e-6,
    "warm_start_slack_bound_push": 1e-6, "warm_start_slack_bound_frac": 1e-6,
    "warm_start_mult_bound_push": 1e-6, "linear_solver": "mumps",
}  # fmt: skip
#: IPOPT options of a cold (re-)initialisation.
IPOPT_COLD: Mapping[str, Any] = {
    "print_level": 0, "sb": "yes", "tol": 1e-7, "max_iter": 500, "mu_strategy": "adaptive",
    "linear_solver": "mumps",
}  # fmt: skip
#: fatrop options of the warm-started per-sample solve (``NmpcMode.FATROP``): a small
#: initial barrier so the solve starts near the shifted plan (casadi 3.8's fatrop interface
#: has no ``warm_start_init_point`` option: it rejects it at the first solve).
FATROP_WARM: Mapping[str, Any] = {"print_level": 0, "tol": 1e-6, "max_iter": 100, "mu_init": 1e-4}
#: HPIPM settings of the RTI / SQP QP: 'speed_abs' mode (absolute tolerances, no residual
#: recomputation) and moderate tolerances; the RTI only needs a step accurate to the
#: linearisation error.
RTI_HPIPM: Mapping[str, Any] = {
    "mode": "speed_abs",
    "iter_max": 40,
    "res_g_max": 1e-6,
    "res_b_max": 1e-7,
    "res_d_max": 1e-7,
    "res_m_max": 1e-7,
}


def rti_qp(overrides: Mapping[str, Any] | None = None) -> QpConfig:
    """The HPIPM QP of the RTI / SQP: :data:`RTI_HPIPM` overridden by ``overrides``
    (HPIPM's own option names)."""
    return QpConfig.hpipm({**RTI_HPIPM, **dict(overrides or {})})


def _default_solver(mode: NmpcMode) -> SolverConfig | None:
    if mode is NmpcMode.IPOPT:
        return SolverConfig.ipopt(IPOPT_WARM)
    if mode is NmpcMode.FATROP:
        return SolverConfig.fatrop(FATROP_WARM)
    return None


#: The NLP solver each full-solve mode takes.
_KIND = {NmpcMode.IPOPT: SolverKind.IPOPT, NmpcMode.FATROP: SolverKind.FATROP}


@dataclass(frozen=True)
class NmpcConfig:
    """Configuration of :class:`~ocp.problems.docking.nmpc.DockingNmpc` (SI units).

    Attributes:
        N: horizon intervals (>= 2); the horizon is ``N * sample_time_s``.
        sample_time_s: interval length = controller sample period [s] (zero-order hold).
        n_substeps: RK4 steps per interval in the prediction model (1-2).
        target_substeps: RK4 steps per interval of the target-tumble prediction.
        mode: :class:`NmpcMode`.
        weights: cost weights (an NLP parameter; ``DockingNmpc.set_weights``).
        cone_apex_offset_m: the NMPC's cone apex sits this far behind the target port, so
            the docking point is strictly inside it [m] (>= 0).
        sqp_max_iter, sqp_tol: SQP mode: iteration limit and step tolerance (max-norm of
            the step scaled by nominal magnitudes: 1 m, 0.1 m/s, 1, 0.01 rad/s, the limits).
        rti_feedback: :class:`RtiFeedback` (RTI mode only).
        qp: the QP solver of the RTI / SQP modes (:func:`rti_qp` by default: HPIPM with
            :data:`RTI_HPIPM`; for the Riccati backend only its ``iter_max`` and
            ``res_g_max`` count).
        qp_backend: :class:`QpBackend` of the RTI / SQP QP.
        solver: the per-sample NLP solver of the IPOPT / fatrop modes (its kind must match
            the mode; ``None``: IPOPT with :data:`IPOPT_WARM` or fatrop with
            :data:`FATROP_WARM`). IPOPT's ``max_cpu_time`` is set to the deadline.
        cold_solver: the IPOPT solve of a (re-)initialisation (:data:`IPOPT_COLD`).
        ipopt_gauss_newton: the per-sample IPOPT solve uses the Gauss-Newton Hessian of the
            least-squares cost (:func:`ocp.rhc.gauss_newton.gauss_newton_hessian`: 0.16 ms
            per evaluation at N = 40 instead of 6.8 ms for the exact SX Hessian, but it
            converges only linearly where the residuals are large: in the closed-loop
            docking case 11 samples hit IPOPT's iteration limit, none with the exact
            Hessian, the default).
        deadline_s: solve-time budget per sample [s] (``None``: the sample time). IPOPT and
            fatrop stop at it (``TIMEOUT``); SQP stops iterating (``MAX_ITER``); an RTI
            over the deadline is reported (``deadline_missed``), its command still used.
        jit: compile the per-stage functions of the RTI/SQP preparation (C compiler
            needed; cached by hash in ``jit_options.cache_dir``).
        jit_options: compiler and cache.
    """

    N: int = 40
    sample_time_s: float = 1.0
    n_substeps: int = 1
    target_substeps: int = 4
    mode: NmpcMode = NmpcMode.RTI
    weights: NmpcWeights = field(default_factory=NmpcWeights)
    cone_apex_offset_m: float = 0.2
    sqp_max_iter: int = 10
    sqp_tol: float = 1e-4
    rti_feedback: RtiFeedback = RtiFeedback.QP
    qp: QpConfig = field(default_factory=rti_qp)
    qp_backend: QpBackend = QpBackend.AUTO
    solver: SolverConfig | None = None
    cold_solver: SolverConfig = field(default_factory=lambda: SolverConfig.ipopt(IPOPT_COLD))
    ipopt_gauss_newton: bool = False
    deadline_s: float | None = None
    jit: bool = False
    jit_options: JitOptions = field(default_factory=JitOptions)

    def __post_init__(self) -> None:
        if isinstance(self.N, bool) or not isinstance(self.N, (int, np.integer)) or self.N < 2:
            raise OcpDefinitionError(f"NmpcConfig.N = {self.N!r} must be an integer >= 2")
        h = float(self.sample_time_s)
        if not math.isfinite(h) or h <= 0.0:
            raise OcpDefinitionError(
                f"NmpcConfig.sample_time_s = {self.sample_time_s!r} s must be finite and > 0"
            )
        object.__setattr__(self, "sample_time_s", h)
        for name in ("n_substeps", "target_substeps", "sqp_max_iter"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise OcpDefinitionError(f"NmpcConfig.{name} = {v!r} must be an integer >= 1")
        if not isinstance(self.mode, NmpcMode):
            try:
                object.__setattr__(self, "mode", NmpcMode(str(self.mode).lower()))
            except ValueError:
                raise OcpDefinitionError(
                    f"NmpcConfig.mode = {self.mode!r} is invalid: use one of "
                    f"{[m.value for m in NmpcMode]}"
                ) from None
        if not isinstance(self.rti_feedback, RtiFeedback):
            try:
                object.__setattr__(self, "rti_feedback", RtiFeedback(str(self.rti_feedback)))
            except ValueError:
                raise OcpDefinitionError(
                    f"NmpcConfig.rti_feedback = {self.rti_feedback!r} is invalid: use one of "
                    f"{[b.value for b in RtiFeedback]}"
                ) from None
        if not isinstance(self.qp_backend, QpBackend):
            try:
                object.__setattr__(self, "qp_backend", QpBackend(str(self.qp_backend)))
            except ValueError:
                raise OcpDefinitionError(
                    f"NmpcConfig.qp_backend = {self.qp_backend!r} is invalid: use one of "
                    f"{[b.value for b in QpBackend]}"
                ) from None
        if not isinstance(self.weights, NmpcWeights):
            raise OcpDefinitionError("NmpcConfig.weights must be NmpcWeights")
        off = float(self.cone_apex_offset_m)
        if not math.isfinite(off) or off < 0.0:
            raise OcpDefinitionError(f"NmpcConfig.cone_apex_offset_m = {off!r} must be >= 0")
        if self.deadline_s is not None and not float(self.deadline_s) > 0.0:
            raise OcpDefinitionError(f"NmpcConfig.deadline_s = {self.deadline_s!r} must be > 0")
        self._check_solvers()

    def _check_solvers(self) -> None:
        if not isinstance(self.qp, QpConfig):
            raise OcpDefinitionError(
                f"NmpcConfig.qp must be a QpConfig (e.g. rti_qp({{'iter_max': 20}})), got "
                f"{type(self.qp).__name__}"
            )
        if not isinstance(self.cold_solver, SolverConfig) or (
            self.cold_solver.kind is not SolverKind.IPOPT
        ):
            raise OcpDefinitionError("NmpcConfig.cold_solver must be an IPOPT SolverConfig")
        if self.solver is None:
            return
        kind = _KIND.get(self.mode)
        if kind is None:
            raise OcpDefinitionError(
                f"NmpcConfig.solver is used by the ipopt and fatrop modes only; mode "
                f"{self.mode.value!r} solves QPs: configure them with `qp=` (rti_qp(...))"
            )
        if not isinstance(self.solver, SolverConfig) or self.solver.kind is not kind:
            raise OcpDefinitionError(
                f"NmpcConfig.solver must be a SolverConfig of kind {kind.name} for mode "
                f"{self.mode.value!r}, got {self.solver!r}"
            )

    @property
    def sample_solver(self) -> SolverConfig | None:
        """The per-sample NLP solver of the IPOPT / fatrop modes: :attr:`solver`, or the
        mode's default (``None`` for the RTI / SQP modes, which solve QPs)."""
        return self.solver if self.solver is not None else _default_solver(self.mode)

    @property
    def horizon_s(self) -> float:
        """``N * sample_time_s`` [s]."""
        return self.N * self.sample_time_s

    @property
    def deadline(self) -> float:
        """The solve-time budget [s]."""
        return float(self.deadline_s) if self.deadline_s is not None else self.sample_time_s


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
