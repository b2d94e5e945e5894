"""Nonlinear model-predictive docking controller: one parametric NLP, shifted and warm-started.

:class:`DockingNmpc` owns ONE parametric NLP of the receding-horizon docking problem
(:mod:`ocp.problems.docking.nmpc_stage`, :mod:`ocp.problems.docking.nmpc_qp`), built once:
``N`` multiple-shooting intervals
of the sample period ``h`` (RK4, ``n_substeps`` steps), chaser state ``[rho, v, q_c, Om_c]``
of :class:`~ocp.problems.docking.model.DockingModel`, the target's tumble predicted over the
horizon from its measured state and given to the NLP as per-node parameters, a
least-squares tracking cost on the port-to-port error towards a time-varying goal (the
chaser port at ``s_goal(t)`` along the rotating target port axis: a hold point outside the
keep-out zone, a glide slope, the docking point), a terminal cost, and the keep-out zone and
approach cone of :class:`~ocp.problems.docking.spec.PathConstraints` as SOFT constraints
(exact L1 penalty with slacks: a disturbed state never makes the NLP infeasible; the truth
check of the closed loop stays hard).

Every sample: the previous plan is shifted by one interval (primal and dual variables), the
goal and target prediction are set, and the NLP is solved with the measured state as the
bounds of ``x_0``, in one of the :class:`NmpcMode` modes:

* ``RTI``: real-time iteration, ONE Gauss-Newton SQP step per sample: the preparation
  (linearisation at the shifted plan, :meth:`DockingNmpc.prepare`) runs before the
  measurement arrives, the feedback (:meth:`DockingNmpc.feedback`) is one HPIPM QP solve
  with the measured initial state, or (``RtiFeedback.SENSITIVITY``) the QP is solved in the
  preparation for the predicted state and the feedback is its Riccati correction;
* ``SQP``: the same Gauss-Newton SQP iterated to convergence (warm-started; backtracking
  on the exact L1 merit function);
* ``IPOPT``: IPOPT warm-started in primal and dual variables, adaptive barrier, CPU-time
  limit = the deadline, exact Hessian (Gauss-Newton optional: ``ipopt_gauss_newton``);
* ``FATROP``: fatrop with automatic structure detection, warm-started.

Optional JIT (``NmpcConfig.jit``): the per-stage linearisation of the RTI/SQP preparation is
compiled once and cached by a hash of its C code (:mod:`ocp.rhc.jit`); one stage function
mapped over the horizon, so the build time does not grow with ``N``.

The first solve (:meth:`DockingNmpc.initialize`) and any re-initialisation after the plan is
exhausted is a cold IPOPT solve from a free-drift guess. A failed or timed-out solve never
returns garbage: the returned command is the shifted previous plan's (``success=False``), and
:attr:`DockingNmpc.plan_age` counts the samples since the last good solve.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import casadi as ca
import numpy as np

from dynamics.hints import Arr
from dynamics.quaternion import quat_to_rot
from ocp.errors import OcpDefinitionError
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.nmpc_qp import (
    GaussNewtonQp,
    QpData,
    build_nlp,
    gauss_newton_hessian,
    nlp_bounds,
    nlp_layout,
    riccati_gains,
)
from ocp.problems.docking.nmpc_stage import (
    N_PER_NODE,
    NU_PHYS,
    NX,
    TARGET_SLICE,
    NmpcWeights,
    build_stage_functions,
)
from ocp.problems.docking.spec import ActuatorLimits, DockingSpec, PathConstraints
from ocp.rhc.jit import JitOptions


class InfeasibleConfigurationError(OcpDefinitionError):
    """The requested NMPC cannot dock: e.g. the thrust cannot follow the tumbling port."""


class NmpcMode(Enum):
    """How each sample's NLP is solved (module docstring)."""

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


class SolveStatus(Enum):
    """Outcome of one NMPC solve."""

    CONVERGED = "converged"  #: converged (RTI: the QP was solved)
    MAX_ITER = "max_iter"  #: iteration limit at a usable iterate (a suboptimal plan)
    TIMEOUT = "timeout"  #: deadline exceeded; the plan was not updated
    FAILED = "failed"  #: solver failure or non-finite result; the plan was not updated


#: IPOPT options of the warm-started per-sample solve (merged under ``ipopt_options``).
IPOPT_WARM: dict[str, Any] = {
    "print_level": 0, "sb": "yes", "tol": 1e-6, "max_iter": 100,
    "mu_strategy": "adaptive", "warm_start_init_point": "yes", "mu_init": 1e-4,
    "warm_start_bound_push": 1e-6, "warm_start_bound_frac": 1e-6,
    "warm_start_slack_bound_push": 1e-6, "warm_start_slack_bound_frac": 1e-6,
    "warm_start_mult_bound_push": 1e-6, "linear_solver": "mumps",
}  # fmt: skip
#: IPOPT options of a cold (re-)initialisation.
IPOPT_COLD: dict[str, Any] = {
    "print_level": 0, "sb": "yes", "tol": 1e-7, "max_iter": 500, "mu_strategy": "adaptive",
    "linear_solver": "mumps",
}  # fmt: skip


@dataclass(frozen=True)
class NmpcConfig:
    """Configuration of :class:`DockingNmpc` (SI units).

    Attributes:
        N: horizon intervals (>= 2); the horizon is ``N * sample_time_s``.
        sample_time_s: interval length = controller sample period [s] (zero-order hold).
        n_substeps: RK4 steps per interval in the prediction model (1-2).
        target_substeps: RK4 steps per interval of the target-tumble prediction.
        mode: :class:`NmpcMode`.
        weights: cost weights (an NLP parameter; :meth:`DockingNmpc.set_weights`).
        cone_apex_offset_m: the NMPC's cone apex sits this far behind the target port, so
            the docking point is strictly inside it [m] (>= 0).
        sqp_max_iter, sqp_tol: SQP mode: iteration limit and step tolerance (max-norm of
            the step scaled by nominal magnitudes: 1 m, 0.1 m/s, 1, 0.01 rad/s, the limits).
        rti_feedback: :class:`RtiFeedback` (RTI mode only).
        hpipm_options: HPIPM options overriding :data:`ocp.problems.docking.nmpc_qp.HPIPM_DEFAULTS`.
        ipopt_options: IPOPT options overriding :data:`IPOPT_WARM` for the per-sample solve.
        ipopt_gauss_newton: the per-sample IPOPT solve uses the Gauss-Newton Hessian of the
            least-squares cost
            (:func:`ocp.problems.docking.nmpc_qp.gauss_newton_hessian`: 0.16 ms per
            evaluation at N = 40 instead of 6.8 ms for the exact SX Hessian, but it converges
            only linearly where the residuals are large: in the closed-loop docking case 11
            samples hit IPOPT's iteration limit, none with the exact Hessian, the default).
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
    hpipm_options: Mapping[str, Any] = field(default_factory=dict)
    ipopt_options: Mapping[str, Any] = field(default_factory=dict)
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
        if not isinstance(self.weights, NmpcWeights):
            raise OcpDefinitionError("NmpcConfig.weights must be NmpcWeights")
        off = float(self.cone_apex_offset_m)
        if not math.isfinite(off) or off < 0.0:
            raise OcpDefinitionError(f"NmpcConfig.cone_apex_offset_m = {off!r} must be >= 0")
        if self.deadline_s is not None and not float(self.deadline_s) > 0.0:
            raise OcpDefinitionError(f"NmpcConfig.deadline_s = {self.deadline_s!r} must be > 0")

    @property
    def horizon_s(self) -> float:
        """``N * sample_time_s`` [s]."""
        return self.N * self.sample_time_s

    @property
    def deadline(self) -> float:
        """The solve-time budget [s]."""
        return float(self.deadline_s) if self.deadline_s is not None else self.sample_time_s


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

    def rows(self, N: int) -> Arr:
        """The four goal rows, shape ``(4, N + 1)``."""
        out = np.vstack([np.asarray(a, dtype=float).reshape(-1) for a in
                         (self.standoff_m, self.standoff_rate_m_s, self.keep_out_active,
                          self.cone_active)])  # fmt: skip
        if out.shape != (4, N + 1) or not np.all(np.isfinite(out)):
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
        X, U: the plan (13 x (N+1) chaser states, 6 x N controls); XT: target prediction.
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


@dataclass(frozen=True)
class ReachabilityReport:
    """Rough authority check of a docking configuration (:meth:`DockingNmpc.check_reachability`).

    Attributes:
        required_acceleration_m_s2: acceleration to hold the chaser at the hold point
            rigidly attached to the tumbling target [m/s^2].
        available_acceleration_m_s2: smallest per-axis thrust acceleration [m/s^2].
        required_torque_Nm: torque to rotate with the target at the docked attitude [N m].
        available_torque_Nm: smallest per-axis torque [N m].
        final_approach_time_s: rest-to-rest time over the hold standoff with the thrust [s].
        approach_time_s: rest-to-rest time over the current port distance [s].
        horizon_s: the NMPC horizon [s].
        warnings: texts of the non-fatal findings.
    """

    required_acceleration_m_s2: float
    available_acceleration_m_s2: float
    required_torque_Nm: float
    available_torque_Nm: float
    final_approach_time_s: float
    approach_time_s: float
    horizon_s: float
    warnings: tuple[str, ...]


class DockingNmpc:
    """The docking NMPC (module docstring).

    Args:
        model: the controller's model (its mass properties may differ from the truth).
        actuators: thrust/torque limits.
        constraints: keep-out zone and approach cone (soft in the NLP).
        config: :class:`NmpcConfig`.

    Attributes:
        build_time_s: time to build the NLP, the QP and the solvers [s] (JIT included).
        jit_build_time_s: compilation (or cache load) time of the JIT functions [s].
    """

    def __init__(
        self,
        model: DockingModel,
        actuators: ActuatorLimits,
        constraints: PathConstraints | None = None,
        config: NmpcConfig | None = None,
    ) -> None:
        t0 = time.perf_counter()
        if not isinstance(model, DockingModel):
            raise OcpDefinitionError(f"model must be a DockingModel, got {type(model).__name__}")
        if not isinstance(actuators, ActuatorLimits):
            raise OcpDefinitionError("actuators must be an ActuatorLimits")
        self.model = model
        self.actuators = actuators
        self.constraints = constraints if constraints is not None else PathConstraints()
        self.config = config if config is not None else NmpcConfig()
        cfg = self.config
        self.N = cfg.N
        self.sf = build_stage_functions(model, actuators, self.constraints, cfg.N,
                                        cfg.sample_time_s, cfg.n_substeps, cfg.target_substeps,
                                        cfg.cone_apex_offset_m)  # fmt: skip
        self.layout = nlp_layout(self.sf, cfg.N)
        self.nlp = build_nlp(self.sf, self.layout)
        self._lbx, self._ubx, self._lbg, self._ubg = nlp_bounds(self.sf, self.layout)
        self._weights = cfg.weights.vector()
        self._cold = ca.nlpsol("nmpc_cold", "ipopt", self.nlp,
                               {"ipopt": dict(IPOPT_COLD), "print_time": False})  # fmt: skip
        self._solver: ca.Function | None = None
        self._qp: GaussNewtonQp | None = None
        self.jit_build_time_s = 0.0
        if cfg.mode in (NmpcMode.RTI, NmpcMode.SQP):
            self._qp = GaussNewtonQp(self.sf, self.layout, dict(cfg.hpipm_options),
                                     cfg.jit_options if cfg.jit else None)  # fmt: skip
            self.jit_build_time_s = sum(c.build_time_s for c in self._qp.compiled)
        elif cfg.mode is NmpcMode.IPOPT:
            opts = dict(IPOPT_WARM)
            opts.update(cfg.ipopt_options)
            opts["max_cpu_time"] = cfg.deadline
            plugin: dict[str, Any] = {"ipopt": opts, "print_time": False}
            if cfg.ipopt_gauss_newton:
                plugin["hess_lag"] = gauss_newton_hessian(self.sf, self.layout, self.nlp)
            self._solver = ca.nlpsol("nmpc_ipopt", "ipopt", self.nlp, plugin)
        else:
            eq = [bool(a == b) for a, b in zip(self._lbg, self._ubg, strict=True)]
            self._solver = ca.nlpsol("nmpc_fatrop", "fatrop", self.nlp, {
                "structure_detection": "auto", "equality": eq, "print_time": False,
                "fatrop": {"print_level": 0, "tol": 1e-6, "max_iter": 100,
                           "mu_init": 1e-4, "warm_start_init_point": True},
            })  # fmt: skip
        self._eval = self._evaluation_function()
        self._merit = self._merit_function()
        self._w_scale = self._step_scale()
        # state of the receding horizon
        self._w: Arr | None = None
        self._lam_x = np.zeros(self.layout.nw)
        self._lam_g = np.zeros(self.layout.ng)
        self._P: Arr | None = None
        self._XT: Arr | None = None
        self._prepared: QpData | None = None
        self._sens: tuple[Any, Arr, QpData] | None = None
        self._sens_status = ""
        self._prep_time = 0.0
        self.plan_age = 0
        self.build_time_s = time.perf_counter() - t0

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_spec(cls, spec: DockingSpec, config: NmpcConfig | None = None) -> DockingNmpc:
        """From a :class:`DockingSpec`: its model, actuators and constraints."""
        model = DockingModel(
            semi_major_axis_m=spec.orbit.semi_major_axis_m, eccentricity=spec.orbit.eccentricity,
            mu=spec.orbit.mu_m3_s2, chaser=spec.chaser, target=spec.target,
            chaser_port=spec.chaser_port.as_tuple(), target_port=spec.target_port.as_tuple(),
            translation=spec.model,  # type: ignore[arg-type]
            target_gravity_gradient=spec.target_gravity_gradient,
            chaser_gravity_gradient=spec.chaser_gravity_gradient,
        )  # fmt: skip
        return cls(model, spec.actuators, spec.constraints, config)

    def _merit_function(self) -> ca.Function:
        """``phi(w, P, x0, mu) = f + mu (|gaps|_1 + |x_0 - x0|_1 + soft-row violations)``."""
        w, P, g = self.nlp["x"], self.nlp["p"], self.nlp["g"]
        x0 = ca.SX.sym("x0", NX)
        mu = ca.SX.sym("mu")
        viol = ca.sum1(ca.fmax(ca.DM(self._lbg) - g, 0) + ca.fmax(g - ca.DM(self._ubg), 0))
        viol = viol + ca.sum1(ca.fabs(w[:NX] - x0))
        return ca.Function("nmpc_merit", [w, P, x0, mu], [self.nlp["f"] + mu * viol])

    def _step_scale(self) -> Arr:
        """Nominal magnitudes of the variables for the SQP step test (SI)."""
        xs = np.concatenate([np.ones(3), 0.1 * np.ones(3), np.ones(4), 0.01 * np.ones(3)])
        us = np.concatenate([self.sf.u_ub[:NU_PHYS], np.ones(self.sf.ns)])
        X = np.repeat(xs[:, None], self.N + 1, axis=1)
        U = np.repeat(us[:, None], self.N, axis=1)
        return self.layout.join(X, U)

    def _evaluation_function(self) -> ca.Function:
        lay, sf = self.layout, self.sf
        w, P = self.nlp["x"], self.nlp["p"]
        nwt = NmpcWeights.size()
        Pn = ca.reshape(P[nwt:], N_PER_NODE, lay.N + 1)
        gaps = ca.reshape(self.nlp["g"], lay.nx + lay.nc, lay.N)[: lay.nx, :]
        ko, cone = [], []
        for k in range(1, lay.N + 1):
            a, b = sf.margins(w[lay.x_index(k)], Pn[:, k])
            ko.append(ca.if_else(Pn[9, k] > 0.5, a, ca.inf))
            cone.append(ca.if_else(Pn[10, k] > 0.5, b, ca.inf))
        slack = ca.vertcat(*[w[lay.u_index(k)][NU_PHYS:] for k in range(lay.N)])
        return ca.Function("nmpc_evaluate", [w, P], [
            self.nlp["f"], ca.mmax(ca.fabs(gaps)), ca.mmin(ca.vertcat(*ko)),
            ca.mmin(ca.vertcat(*cone)), ca.mmax(slack) if slack.numel() else ca.SX(0),
        ])  # fmt: skip

    # ------------------------------------------------------------------ parameters
    @property
    def sample_time_s(self) -> float:
        """The sample period [s]."""
        return self.config.sample_time_s

    def set_weights(self, weights: NmpcWeights) -> None:
        """New cost weights (an NLP parameter: no rebuild)."""
        if not isinstance(weights, NmpcWeights):
            raise OcpDefinitionError("set_weights needs NmpcWeights")
        self._weights = weights.vector()
        self._prepared = None

    def predict_target(self, xt: Arr) -> Arr:
        """Target ``[q_t, Om_t]`` on the nodes, ``(7, N + 1)``, from its state ``xt`` now."""
        return np.asarray(self.sf.target_prediction(np.asarray(xt, dtype=float)), dtype=float)

    def parameters(self, XT: Arr, goal: NmpcGoal) -> Arr:
        """The NLP parameter vector for a target prediction and a goal."""
        Pn = np.vstack([XT, goal.rows(self.N)])
        return np.concatenate([self._weights, Pn.reshape(-1, order="F")])

    @staticmethod
    def _check_state(x: Arr) -> Arr:
        xv = np.asarray(x, dtype=float).reshape(-1)
        if xv.size != 20:
            raise OcpDefinitionError(
                f"state: expected the 20 DockingModel entries [rho, v, q_c, Om_c, q_t, Om_t], "
                f"got {xv.size}"
            )
        return xv

    # ------------------------------------------------------------------ solving
    def _free_drift_guess(self, x: Arr) -> Arr:
        X = np.zeros((NX, self.N + 1))
        X[:, 0] = x[:NX]
        for k in range(self.N):
            X[:, k + 1] = np.asarray(self.sf.chaser_step(X[:, k], np.zeros(NU_PHYS))).reshape(-1)
        return self.layout.join(X, np.zeros((self.sf.nu, self.N)))

    def _bounds_x0(self, x0: Arr) -> tuple[Arr, Arr]:
        lbx, ubx = self._lbx.copy(), self._ubx.copy()
        lbx[:NX] = x0
        ubx[:NX] = x0
        return lbx, ubx

    def initialize(self, x: Arr, goal: NmpcGoal) -> NmpcSolution:
        """Cold solve (IPOPT from a free-drift guess) at state ``x`` (20, DockingModel layout)."""
        xv = self._check_state(x)
        t0 = time.perf_counter()
        XT = self.predict_target(xv[TARGET_SLICE])
        P = self.parameters(XT, goal)
        w0 = self._free_drift_guess(xv)
        lbx, ubx = self._bounds_x0(xv[:NX])
        try:
            sol = self._cold(x0=w0, p=P, lbx=lbx, ubx=ubx, lbg=self._lbg, ubg=self._ubg)
        except RuntimeError as exc:
            elapsed = time.perf_counter() - t0
            return self._solution(None, P, XT, SolveStatus.FAILED, f"ipopt raised: {exc}",
                                  elapsed, 0.0, elapsed, 0, 0)  # fmt: skip
        st = self._cold.stats()
        w = np.asarray(sol["x"], dtype=float).reshape(-1)
        ok = bool(st.get("success", False)) and bool(np.all(np.isfinite(w)))
        elapsed = time.perf_counter() - t0
        if ok:
            self._store(w, np.asarray(sol["lam_x"]).reshape(-1),
                        np.asarray(sol["lam_g"]).reshape(-1), P, XT)  # fmt: skip
        status = SolveStatus.CONVERGED if ok else SolveStatus.FAILED
        return self._solution(w if ok else None, P, XT, status, str(st.get("return_status")),
                              elapsed, 0.0, elapsed, int(st.get("iter_count", -1)), 0)

    @property
    def has_plan(self) -> bool:
        """Whether a plan (from a successful solve, possibly shifted) is available."""
        return self._w is not None and self.plan_age < self.N

    @property
    def plan(self) -> tuple[Arr, Arr] | None:
        """The current (possibly shifted) plan ``(X, U)``, or ``None``."""
        if self._w is None:
            return None
        X, U = self.layout.split(self._w)
        return X, U[:NU_PHYS]

    @property
    def plan_target(self) -> Arr | None:
        """The target prediction ``(7, N + 1)`` of the prepared sample, or ``None``."""
        return self._XT

    def _store(self, w: Arr, lam_x: Arr, lam_g: Arr, P: Arr, XT: Arr) -> None:
        self._w, self._lam_x, self._lam_g, self._P, self._XT = w, lam_x, lam_g, P, XT
        self.plan_age = 0

    def reset(self) -> None:
        """Forget the plan (the next :meth:`step` or :meth:`feedback` starts cold)."""
        self._w = None
        self._prepared = None
        self._sens = None
        self.plan_age = 0

    def _shift(self) -> None:
        lay = self.layout
        if self._w is None:
            return
        X, U = lay.split(self._w)
        x_last = np.asarray(self.sf.chaser_step(X[:, -1], U[:NU_PHYS, -1])).reshape(-1)
        self._w = lay.shift_w(self._w, x_last)
        self._lam_x = lay.shift_lam_x(self._lam_x)
        self._lam_g = lay.shift_lam_g(self._lam_g)

    def prepare(self, goal: NmpcGoal, target_state: Arr, *, shift: bool = True) -> None:
        """Preparation for the NEXT sample (before its measurement): shift the plan by one
        interval (``shift=False``: keep it, e.g. to change the goal of the sample already
        prepared), set the goal and the target prediction from ``target_state`` (``[q_t,
        Om_t]`` at that sample), and (RTI/SQP) linearise.

        Without a plan this only records the parameters; the next :meth:`feedback` then
        initialises cold.
        """
        t0 = time.perf_counter()
        XT = self.predict_target(np.asarray(target_state, dtype=float).reshape(7))
        self._P = self.parameters(XT, goal)
        self._XT = XT
        self._prepared = None
        if self._w is not None:
            if shift:
                self._shift()
                self.plan_age += 1
            if self.plan_age >= self.N:
                self._w = None  # exhausted
            elif self._qp is not None:
                if self._sensitivity_mode:
                    self._prepare_sensitivity()
                else:
                    self._prepared = self._qp.prepare(self._w, self._P)
        self._prep_time = time.perf_counter() - t0

    @property
    def _sensitivity_mode(self) -> bool:
        return (self.config.mode is NmpcMode.RTI
                and self.config.rti_feedback is RtiFeedback.SENSITIVITY)  # fmt: skip

    def _prepare_sensitivity(self) -> None:
        """RTI preparation of the sensitivity feedback: linearise, solve the QP for the
        predicted initial state, Riccati gains with the active set frozen."""
        qp, w, P = self._qp, self._w, self._P
        if qp is None or w is None or P is None:
            return
        self._sens = None
        data = qp.prepare(w, P, blocks=True)
        try:
            sol = qp.feedback(data, w[:NX], self._lam_x, self._lam_g)
        except RuntimeError:
            return
        if not sol.success or data.blocks is None:
            self._sens_status = f"QP at the predicted state failed: hpipm status {sol.status}"
            return
        _, U = self.layout.split(w + sol.dw)
        lo, hi = self.sf.u_lb, self.sf.u_ub
        tol = 1e-4 * np.where(np.isfinite(hi), np.abs(hi), 1.0)[:, None] + 1e-8
        active = (U <= lo[:, None] + tol) | (U >= hi[:, None] - tol)
        K = riccati_gains(data.blocks, NX, ~active.T)
        self._sens = (sol, K, data)

    def step(self, x: Arr, goal: NmpcGoal) -> NmpcSolution:
        """Prepare (from the measured target in ``x``) and solve in one call.

        The first call (no plan) initialises cold. Equivalent to :meth:`prepare` with
        ``x``'s target state followed by :meth:`feedback` (a plan from the previous call is
        shifted first).
        """
        xv = self._check_state(x)
        if self._w is None:
            return self.initialize(xv, goal)
        self.prepare(goal, xv[TARGET_SLICE])
        return self.feedback(xv)

    def feedback(self, x: Arr) -> NmpcSolution:
        """Solve the prepared problem with the measured state ``x`` (20 entries; its target
        part was used at preparation). Never raises on solver failure: see the module
        docstring."""
        xv = self._check_state(x)
        if not np.all(np.isfinite(xv)):
            return self._fail(SolveStatus.FAILED, "non-finite state given to the NMPC", 0.0)
        if self._P is None or self._XT is None:
            raise OcpDefinitionError("feedback() before prepare(): call prepare(goal, xt) first")
        if self._w is None:
            goal_rows = self._P[NmpcWeights.size():].reshape(N_PER_NODE, -1, order="F")[7:]
            goal = NmpcGoal(*goal_rows)
            sol = self.initialize(xv, goal)
            return sol
        mode = self.config.mode
        if self._sensitivity_mode:
            return self._feedback_sensitivity(xv[:NX])
        if mode is NmpcMode.RTI or mode is NmpcMode.SQP:
            return self._feedback_sqp(xv[:NX], 1 if mode is NmpcMode.RTI else
                                      self.config.sqp_max_iter)  # fmt: skip
        return self._feedback_nlpsol(xv[:NX])

    def _feedback_sqp(self, x0: Arr, max_iter: int) -> NmpcSolution:
        qp = self._qp
        if qp is None or self._w is None or self._P is None:
            raise OcpDefinitionError("internal: SQP feedback without QP, plan or parameters")
        prep = self._prep_time
        t_start = time.perf_counter()
        data = self._prepared
        if data is None:
            tp = time.perf_counter()
            data = qp.prepare(self._w, self._P)
            prep += time.perf_counter() - tp
        w = self._w
        lam_x, lam_a = self._lam_x, self._lam_g
        it, qp_it = 0, 0
        mu = 0.0
        status, msg = SolveStatus.MAX_ITER, ""
        t_fb0 = time.perf_counter()
        while True:
            try:
                s = qp.feedback(data, x0, lam_x, lam_a)
            except RuntimeError as exc:  # a solver exception is a failed sample, not a crash
                fb = time.perf_counter() - t_fb0
                return self._fail(SolveStatus.FAILED, f"QP solver raised: {exc}", prep, fb, it,
                                  qp_it)  # fmt: skip
            it += 1
            qp_it += max(s.iterations, 0)
            msg = f"hpipm status {s.status}"
            if not s.success:
                fb = time.perf_counter() - t_fb0
                return self._fail(SolveStatus.FAILED, f"QP failed: {msg}", prep, fb, it, qp_it)
            if max_iter == 1:  # RTI: one full Gauss-Newton step
                w = w + s.dw
                lam_x, lam_a = s.lam_x, s.lam_a
                status = SolveStatus.CONVERGED
                break
            # SQP: backtracking on the exact L1 merit (Nocedal & Wright, sec. 18.3)
            mu = max(mu, 2.0 * float(np.max(np.abs(s.lam_a), initial=0.0)), 1.0)
            phi0 = float(self._merit(w, self._P, x0, mu))
            alpha = 1.0
            for _ in range(6):
                if float(self._merit(w + alpha * s.dw, self._P, x0, mu)) < phi0:
                    break
                alpha *= 0.5
            w = w + alpha * s.dw
            lam_x = lam_x + alpha * (s.lam_x - lam_x)
            lam_a = lam_a + alpha * (s.lam_a - lam_a)
            step = float(np.max(np.abs(alpha * s.dw) / self._w_scale))
            if step < self.config.sqp_tol:
                status = SolveStatus.CONVERGED
                break
            if it >= max_iter or time.perf_counter() - t_start > self.config.deadline:
                break
            data = qp.prepare(w, self._P)
        fb = time.perf_counter() - t_fb0
        self._w, self._lam_x, self._lam_g = w, lam_x, lam_a
        self.plan_age = 0
        return self._solution(w, self._P, self._XT, status, msg, prep + fb, prep, fb, it, qp_it)

    def _feedback_sensitivity(self, x0: Arr) -> NmpcSolution:
        """``u = u*(x_pred) + K_0 (x0 - x_pred)``, then the plan corrected along the horizon
        by the same linear feedback (``dx_{k+1} = A_k dx_k + B_k K_k dx_k``)."""
        if self._w is None or self._P is None:
            raise OcpDefinitionError("internal: sensitivity feedback without a plan")
        if self._sens is None:  # not prepared for this plan (e.g. after an initialisation)
            tp = time.perf_counter()
            self._prepare_sensitivity()
            self._prep_time += time.perf_counter() - tp
        if self._sens is None:
            return self._fail(SolveStatus.FAILED, self._sens_status or "QP failed",
                              self._prep_time)  # fmt: skip
        t0 = time.perf_counter()
        sol, K, data = self._sens
        lay, w = self.layout, self._w
        dx = x0 - w[:NX]
        lo, hi = self.sf.u_lb, self.sf.u_ub
        w_star = w + sol.dw
        u0 = np.clip(w_star[lay.u_index(0)] + K[0] @ dx, lo, hi)[:NU_PHYS]
        latency = time.perf_counter() - t0
        A, B = data.blocks[0], data.blocks[1]  # type: ignore[index]
        dX = np.zeros((NX, self.N + 1))
        dU = np.zeros((self.sf.nu, self.N))
        for k in range(self.N):
            dX[:, k] = dx
            dU[:, k] = K[k] @ dx
            dx = A[k] @ dx + B[k] @ dU[:, k]
        dX[:, self.N] = dx
        w_new = w_star + lay.join(dX, dU)
        X, U = lay.split(w_new)
        U = np.clip(U, lo[:, None], hi[:, None])
        w_new = lay.join(X, U)
        w_new[lay.u_index(0)][:NU_PHYS] = u0
        fb = time.perf_counter() - t0
        self._w, self._lam_x, self._lam_g = w_new, sol.lam_x, sol.lam_a
        self._sens = None
        self.plan_age = 0
        prep = self._prep_time
        out = self._solution(w_new, self._P, self._XT, SolveStatus.CONVERGED,
                             f"hpipm status {sol.status} (at the predicted state)", prep + fb,
                             prep, latency, 1, max(sol.iterations, 0))  # fmt: skip
        return out

    def _feedback_nlpsol(self, x0: Arr) -> NmpcSolution:
        solver = self._solver
        if solver is None or self._w is None or self._P is None:
            raise OcpDefinitionError("internal: NLP feedback without solver, plan or parameters")
        w0 = self._w.copy()
        w0[:NX] = x0
        lbx, ubx = self._bounds_x0(x0)
        t0 = time.perf_counter()
        try:
            sol = solver(x0=w0, p=self._P, lbx=lbx, ubx=ubx, lbg=self._lbg, ubg=self._ubg,
                         lam_x0=self._lam_x, lam_g0=self._lam_g)  # fmt: skip
        except RuntimeError as exc:
            return self._fail(SolveStatus.FAILED, f"{self.config.mode.value} raised: {exc}",
                              self._prep_time, time.perf_counter() - t0)  # fmt: skip
        fb = time.perf_counter() - t0
        st = solver.stats()
        w = np.asarray(sol["x"], dtype=float).reshape(-1)
        text = str(st.get("return_status", "unknown"))
        it = int(st.get("iter_count", -1))
        lower = text.lower()
        if not st.get("success", False) and ("cpu" in lower or "time" in lower):
            return self._fail(SolveStatus.TIMEOUT, text, self._prep_time, fb, it)
        if not st.get("success", False) or not np.all(np.isfinite(w)):
            return self._fail(SolveStatus.FAILED, text, self._prep_time, fb, it)
        self._w = w
        self._lam_x = np.asarray(sol["lam_x"]).reshape(-1)
        self._lam_g = np.asarray(sol["lam_g"]).reshape(-1)
        self.plan_age = 0
        return self._solution(w, self._P, self._XT, SolveStatus.CONVERGED, text,
                              self._prep_time + fb, self._prep_time, fb, it, 0)  # fmt: skip

    # ------------------------------------------------------------------ results
    def _clip(self, u: Arr) -> Arr:
        lo, hi = self.sf.u_lb[:NU_PHYS], self.sf.u_ub[:NU_PHYS]
        return np.clip(np.nan_to_num(u, nan=0.0), lo, hi)

    def _fail(
        self,
        status: SolveStatus,
        message: str,
        prep: float,
        fb: float = 0.0,
        it: int = 0,
        qp_it: int = 0,
    ) -> NmpcSolution:
        """A failed sample: the plan is not updated; the command is the shifted plan's."""
        return self._solution(None, self._P, self._XT, status, message, prep + fb, prep, fb,
                              it, qp_it)  # fmt: skip

    def _solution(
        self,
        w: Arr | None,
        P: Arr | None,
        XT: Arr | None,
        status: SolveStatus,
        message: str,
        total: float,
        prep: float,
        fb: float,
        it: int,
        qp_it: int,
    ) -> NmpcSolution:
        lay = self.layout
        success = w is not None
        plan = w if w is not None else self._w
        nan = math.nan
        if plan is not None and P is not None:
            X, U = lay.split(plan)
            u = self._clip(U[:NU_PHYS, 0])
            f, gap, ko, cone, slack = (float(v) for v in self._eval(plan, P))
        else:
            X = np.full((NX, self.N + 1), nan)
            U = np.full((self.sf.nu, self.N), nan)
            u = np.zeros(NU_PHYS)
            f = gap = ko = cone = slack = nan
        return NmpcSolution(
            u=u, success=success, status=status, message=message, solve_time_s=total,
            preparation_time_s=prep, feedback_time_s=fb, iterations=it, qp_iterations=qp_it,
            cost=f, max_gap=gap, keep_out_margin_m=ko, cone_margin_m=cone, max_slack=slack,
            plan_age=self.plan_age, X=X, U=U[:NU_PHYS],
            XT=XT if XT is not None else np.full((7, self.N + 1), nan),
            deadline_missed=total > self.config.deadline,
        )  # fmt: skip

    # ------------------------------------------------------------------ reachability
    def check_reachability(
        self, x: Arr, hold_standoff_m: float, margin: float = 0.5
    ) -> ReachabilityReport:
        """Rough authority check at state ``x`` for a hold point ``hold_standoff_m`` out.

        Raises :class:`InfeasibleConfigurationError` when the thrust (or torque) cannot even
        hold the chaser at the hold point rigidly attached to the tumbling target
        (centripetal + Euler acceleration of that point, gyroscopic torque of the docked
        rotation), or when the horizon is shorter than the rest-to-rest time of the final
        approach (the plan could not stop at the port: it would overshoot). Returns the
        figures and warnings (required > ``margin`` x available; horizon shorter than the
        rest-to-rest time over the current port distance: the terminal cost must carry the
        approach).
        """
        xv = self._check_state(x)
        m = self.model
        q_t, Om_t = xv[13:17], xv[17:20]
        Rs = m.docked_rotation
        r_t, a_t, _ = m.target_port
        c = r_t - Rs @ m.chaser_port[0] + hold_standoff_m * a_t
        Jt = np.asarray(m.target.inertia_kgm2)
        dOm_t = np.linalg.solve(Jt, np.cross(Jt @ Om_t, Om_t))
        Rt = np.asarray(quat_to_rot(q_t), dtype=float)
        w_t = Om_t - Rt.T @ np.array([0.0, 0.0, m.mean_motion])
        acc = float(np.linalg.norm(np.cross(w_t, np.cross(w_t, c)) + np.cross(dOm_t, c)))
        acc += 3.0 * m.mean_motion**2 * float(np.linalg.norm(c))  # orbital differential
        a_av = float(np.min(self.actuators.thrust_max_N)) / m.chaser.mass_kg
        Jc = np.asarray(m.chaser.inertia_kgm2)
        Om_c = Rs.T @ Om_t
        torque = float(np.linalg.norm(Jc @ (Rs.T @ dOm_t) + np.cross(Om_c, Jc @ Om_c)))
        t_av = float(np.min(self.actuators.torque_max_Nm))
        T = self.config.horizon_s
        t_final = 2.0 * math.sqrt(max(hold_standoff_m, 1e-9) / a_av)
        g = m.geometry_function(x=np.concatenate([xv[:13], q_t, Om_t]))
        D = float(np.linalg.norm(np.asarray(g["d"])))
        t_app = 2.0 * math.sqrt(D / a_av)
        if acc > a_av:
            raise InfeasibleConfigurationError(
                f"the thrust cannot follow the tumbling target: holding the point "
                f"{hold_standoff_m:g} m out on the port axis needs {acc:.3g} m/s^2, the thrust "
                f"gives at most {a_av:.3g} m/s^2 per axis (|Om_t| = {np.linalg.norm(Om_t):.3g} "
                "rad/s); raise thrust_max_N, shorten the standoff or wait for a slower tumble"
            )
        if torque > t_av:
            raise InfeasibleConfigurationError(
                f"the torque cannot rotate the chaser with the target: {torque:.3g} N m needed, "
                f"{t_av:.3g} N m available per axis; raise torque_max_Nm"
            )
        if T < t_final:
            raise InfeasibleConfigurationError(
                f"horizon N * h = {T:g} s is shorter than the rest-to-rest time {t_final:.3g} s "
                f"of the final approach ({hold_standoff_m:g} m at {a_av:.3g} m/s^2): the plan "
                "could not stop at the port; raise N or the sample time"
            )
        warns: list[str] = []
        if acc > margin * a_av:
            warns.append(f"little thrust margin: holding the tumbling hold point needs "
                         f"{acc:.3g} of {a_av:.3g} m/s^2")  # fmt: skip
        if torque > margin * t_av:
            warns.append(f"little torque margin: {torque:.3g} of {t_av:.3g} N m")
        if T < t_app:
            warns.append(f"horizon {T:g} s < rest-to-rest time {t_app:.3g} s over the current "
                         f"port distance {D:.3g} m: the goal lies beyond the horizon and the "
                         "terminal cost carries the approach")  # fmt: skip
        return ReachabilityReport(acc, a_av, torque, t_av, t_final, t_app, T, tuple(warns))


__all__ = [
    "IPOPT_COLD",
    "IPOPT_WARM",
    "DockingNmpc",
    "InfeasibleConfigurationError",
    "NmpcConfig",
    "NmpcGoal",
    "NmpcMode",
    "NmpcSolution",
    "ReachabilityReport",
    "RtiFeedback",
    "SolveStatus",
]
