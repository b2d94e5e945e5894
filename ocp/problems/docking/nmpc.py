"""Nonlinear model-predictive docking controller: one parametric NLP, shifted and warm-started.

:class:`DockingNmpc` owns ONE parametric NLP of the receding-horizon docking problem,
built once: ``N`` multiple-shooting intervals of the sample period ``h`` (RK4,
``n_substeps`` steps; the stage functions of :mod:`ocp.problems.docking.nmpc_stage`, laid
out stage by stage by :mod:`ocp.rhc.layout` and :mod:`ocp.rhc.gauss_newton`), chaser state
``[rho, v, q_c, Om_c]`` of :class:`~ocp.problems.docking.model.DockingModel`, the target's
tumble predicted over the horizon from its measured state and given to the NLP as per-node
parameters, a least-squares tracking cost on the port-to-port error towards a time-varying
goal (the chaser port at ``s_goal(t)`` along the rotating target port axis: a hold point
outside the keep-out zone, a glide slope, the docking point), a terminal cost, and the
keep-out zone and approach cone of :class:`~ocp.problems.docking.spec.PathConstraints` as
SOFT constraints (exact L1 penalty with slacks: a disturbed state never makes the NLP
infeasible; the truth check of the closed loop stays hard).

Every sample: the previous plan is shifted by one interval (primal and dual variables), the
goal and target prediction are set, and the NLP is solved with the measured state as the
bounds of ``x_0`` by the strategy of the :class:`NmpcMode`
(:mod:`ocp.problems.docking.nmpc_strategies`):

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
compiled once and cached by a hash of its C code (:mod:`ocp.jit`); one stage function
mapped over the horizon, so the build time does not grow with ``N``.

The first solve (:meth:`DockingNmpc.initialize`) and any re-initialisation after the plan is
exhausted is a cold IPOPT solve from a free-drift guess. A failed or timed-out solve never
returns garbage: the returned command is the shifted previous plan's (``success=False``), and
:attr:`DockingNmpc.plan_age` counts the samples since the last good solve.

The configuration, goal and solution types are in :mod:`ocp.problems.docking.nmpc_types`
and the authority check in :mod:`ocp.problems.docking.nmpc_reachability`; both are
re-exported here.
"""

from __future__ import annotations

import dataclasses
import math
import time

import casadi as ca
import numpy as np

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.nmpc_reachability import (
    ReachabilityReport,
    check_model_state,
    check_reachability,
)
from ocp.problems.docking.nmpc_stage import (
    CHASER_SLICE,
    NODE,
    NU_PHYS,
    NX,
    NXT,
    TARGET_SLICE,
    NmpcWeights,
    build_stage_functions,
)
from ocp.problems.docking.nmpc_strategies import (
    NlpBounds,
    Outcome,
    RealTimeIteration,
    SensitivityRti,
    WarmNlpsol,
    make_strategy,
)
from ocp.problems.docking.nmpc_types import (
    FATROP_WARM,
    IPOPT_COLD,
    IPOPT_WARM,
    RTI_HPIPM,
    InfeasibleConfigurationError,
    NmpcConfig,
    NmpcGoal,
    NmpcMode,
    NmpcSolution,
    RtiFeedback,
    SolveStatus,
    rti_qp,
)
from ocp.problems.docking.spec import ActuatorLimits, PathConstraints
from ocp.rhc.gauss_newton import build_nlp, nlp_bounds
from ocp.rhc.layout import PrimalDual
from ocp.rhc.mapped_nlp import build_mapped_nlp

__all__ = [
    "FATROP_WARM",
    "IPOPT_COLD",
    "IPOPT_WARM",
    "RTI_HPIPM",
    "DockingNmpc",
    "InfeasibleConfigurationError",
    "NmpcConfig",
    "NmpcGoal",
    "NmpcMode",
    "NmpcSolution",
    "ReachabilityReport",
    "RtiFeedback",
    "SolveStatus",
    "rti_qp",
]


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
        strategy: the :class:`~ocp.problems.docking.nmpc_strategies.SolveStrategy` of the
            mode.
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
        self.layout = self.sf.layout(cfg.N)
        self.nlp = build_nlp(self.sf, self.layout)
        self.bounds = NlpBounds(*nlp_bounds(self.sf, self.layout))
        self._design_bounds = (self.sf.u_lb[:NU_PHYS].copy(), self.sf.u_ub[:NU_PHYS].copy())
        self._weights = cfg.weights.vector()
        # the cold solve's NLP over one mapped stage with block derivatives: the same NLP,
        # built in ~0.2 s instead of ~6 s for nlpsol's exact Hessian over N SX copies
        mapped, derivatives = build_mapped_nlp(self.sf, self.layout)
        self._cold = ca.nlpsol("nmpc_cold", cfg.cold_solver.plugin, mapped,
                               {**cfg.cold_solver.nlpsol_options(), **derivatives})  # fmt: skip
        self.strategy, self.jit_build_time_s = make_strategy(cfg, self.sf, self.layout,
                                                             self.nlp, self.bounds)  # fmt: skip
        self._eval = self._evaluation_function()
        # state of the receding horizon
        self._plan: PrimalDual | None = None
        self._P: Arr | None = None
        self._XT: Arr | None = None
        self._prep_time = 0.0
        self.plan_age = 0
        self.build_time_s = time.perf_counter() - t0

    def _evaluation_function(self) -> ca.Function:
        lay, sf = self.layout, self.sf
        w, P = self.nlp["x"], self.nlp["p"]
        _, Pn = lay.split_parameters(P)
        gaps = ca.reshape(self.nlp["g"], lay.nx + lay.nc, lay.N)[: lay.nx, :]
        on_ko, on_cone = NODE["keep_out_active"], NODE["cone_active"]
        ko, cone = [], []
        for k in range(1, lay.N + 1):
            a, b = sf.margins(w[lay.x_index(k)], Pn[:, k])
            ko.append(ca.if_else(Pn[on_ko, k] > 0.5, a, ca.inf))
            cone.append(ca.if_else(Pn[on_cone, k] > 0.5, b, ca.inf))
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
        self.strategy.invalidate()

    def predict_target(self, xt: Arr) -> Arr:
        """Target ``[q_t, Om_t]`` on the nodes, ``(N + 1, 7)``, from its state ``xt`` now."""
        XT = self.sf.target_prediction(np.asarray(xt, dtype=float))  # CasADi: (7, N + 1)
        return np.asarray(XT, dtype=float).T

    def parameters(self, XT: Arr, goal: NmpcGoal) -> Arr:
        """The NLP parameter vector for a target prediction ``XT (N + 1, 7)`` and a goal."""
        return self.layout.join_parameters(self._weights, np.hstack([XT, goal.rows(self.N)]))

    @property
    def command_bounds(self) -> tuple[Arr, Arr]:
        """Actuator limits ``(lower, upper)`` of the command ``[F (3) N, tau (3) N m]``."""
        return self.sf.u_lb[:NU_PHYS], self.sf.u_ub[:NU_PHYS]

    def set_command_bounds(self, lower: Arr, upper: Arr) -> None:
        """Per-solve limits of the command ``[F (3) N, tau (3) N m]`` (body axes) within the
        design limits, from the next sample on, without a rebuild: e.g. a thruster stuck at
        a force (``lower = upper`` = that force on its axis) or a derated actuator, as a
        thruster-health report gives them. The slacks keep their bounds.

        Raises:
            OcpDefinitionError: not 6 numbers each, a lower bound above its upper bound, or
                outside the design limits :attr:`design_command_bounds`.
        """
        lo = np.asarray(lower, dtype=float).reshape(-1)
        hi = np.asarray(upper, dtype=float).reshape(-1)
        d_lo, d_hi = self.design_command_bounds
        if lo.size != NU_PHYS or hi.size != NU_PHYS:
            raise OcpDefinitionError(
                f"command bounds need {NU_PHYS} entries each ([F (3) N, tau (3) N m]), got "
                f"{lo.size} and {hi.size}"
            )
        tol = 1e-12 * (1.0 + np.abs(d_hi))
        if (np.isnan(lo).any() or np.isnan(hi).any() or np.any(lo > hi)
                or np.any(lo < d_lo - tol) or np.any(hi > d_hi + tol)):  # fmt: skip
            raise OcpDefinitionError(
                f"command bounds {lo} .. {hi} must satisfy {d_lo} <= lower <= upper <= "
                f"{d_hi} (the design limits)"
            )
        u_lb, u_ub = self.sf.u_lb.copy(), self.sf.u_ub.copy()
        u_lb[:NU_PHYS], u_ub[:NU_PHYS] = lo, hi
        self.sf = dataclasses.replace(self.sf, u_lb=u_lb, u_ub=u_ub)
        self.bounds = NlpBounds(*nlp_bounds(self.sf, self.layout))
        strategy = self.strategy
        if isinstance(strategy, (RealTimeIteration, SensitivityRti)):  # SQP is an RTI
            strategy.qp.set_input_bounds(u_lb, u_ub)
        if isinstance(strategy, SensitivityRti):  # its feedback clips with them
            strategy.u_lb, strategy.u_ub = u_lb, u_ub
        if isinstance(strategy, WarmNlpsol):
            strategy.bounds = self.bounds
        strategy.invalidate()

    @property
    def design_command_bounds(self) -> tuple[Arr, Arr]:
        """The actuator limits the NMPC was built with (``(lower, upper)`` of ``[F, tau]``)."""
        return self._design_bounds

    def clip_command(self, u: Arr) -> Arr:
        """``u = [F, tau]`` within the actuator limits (NaN -> 0)."""
        return np.clip(np.nan_to_num(np.asarray(u, dtype=float), nan=0.0), *self.command_bounds)

    # ------------------------------------------------------------------ plan
    @property
    def has_plan(self) -> bool:
        """Whether a plan (from a successful solve, possibly shifted) is available."""
        return self._plan is not None and self.plan_age < self.N

    @property
    def plan(self) -> tuple[Arr, Arr] | None:
        """The current (possibly shifted) plan ``(X (N + 1, 13), U (N, 6))``, or ``None``."""
        if self._plan is None:
            return None
        X, U = self.layout.split(self._plan.w)
        return X, U[:, :NU_PHYS]

    @property
    def plan_target(self) -> Arr | None:
        """The target prediction ``(N + 1, 7)`` of the prepared sample, or ``None``."""
        return self._XT

    def reset(self) -> None:
        """Forget the plan (the next :meth:`step` or :meth:`feedback` starts cold)."""
        self._plan = None
        self.strategy.invalidate()
        self.plan_age = 0

    def _shift(self) -> None:
        if self._plan is None:
            return
        X, U = self.layout.split(self._plan.w)
        x_last = np.asarray(self.sf.chaser_step(X[-1], U[-1, :NU_PHYS])).reshape(-1)
        self._plan = self._plan.shifted(self.layout, x_last)

    # ------------------------------------------------------------------ solving
    def _free_drift_guess(self, x0: Arr) -> Arr:
        X = np.zeros((self.N + 1, NX))
        X[0] = x0
        for k in range(self.N):
            X[k + 1] = np.asarray(self.sf.chaser_step(X[k], np.zeros(NU_PHYS))).reshape(-1)
        return self.layout.join(X, np.zeros((self.N, self.sf.nu)))

    def initialize(self, x: Arr, goal: NmpcGoal) -> NmpcSolution:
        """Cold solve (IPOPT from a free-drift guess) at state ``x`` (20, DockingModel layout)."""
        xv = check_model_state(x)
        t0 = time.perf_counter()
        XT = self.predict_target(xv[TARGET_SLICE])
        P = self.parameters(XT, goal)
        x0 = xv[CHASER_SLICE]
        w0 = self._free_drift_guess(x0)
        b = self.bounds
        lbx, ubx = self.layout.bounds_x0(b.lbx, b.ubx, x0)
        try:
            sol = self._cold(x0=w0, p=P, lbx=lbx, ubx=ubx, lbg=b.lbg, ubg=b.ubg)
        except RuntimeError as exc:
            elapsed = time.perf_counter() - t0
            return self._solution(None, P, XT, SolveStatus.FAILED, f"ipopt raised: {exc}",
                                  elapsed, 0.0, elapsed, 0, 0)  # fmt: skip
        st = self._cold.stats()
        w = np.asarray(sol["x"], dtype=float).reshape(-1)
        ok = bool(st.get("success", False)) and bool(np.all(np.isfinite(w)))
        elapsed = time.perf_counter() - t0
        if ok:
            self._plan = PrimalDual(w, np.asarray(sol["lam_x"]).reshape(-1),
                                    np.asarray(sol["lam_g"]).reshape(-1))  # fmt: skip
            self._P, self._XT = P, XT
            self.plan_age = 0
            self.strategy.invalidate()
        status = SolveStatus.CONVERGED if ok else SolveStatus.FAILED
        return self._solution(w if ok else None, P, XT, status, str(st.get("return_status")),
                              elapsed, 0.0, elapsed, int(st.get("iter_count", -1)), 0)

    def prepare(self, goal: NmpcGoal, target_state: Arr, *, shift: bool = True) -> None:
        """Preparation for the NEXT sample (before its measurement): shift the plan by one
        interval (``shift=False``: keep it, e.g. to change the goal of the sample already
        prepared), set the goal and the target prediction from ``target_state`` (``[q_t,
        Om_t]`` at that sample), and let the strategy prepare (RTI/SQP: linearise).

        Without a plan this only records the parameters; the next :meth:`feedback` then
        initialises cold.
        """
        t0 = time.perf_counter()
        XT = self.predict_target(np.asarray(target_state, dtype=float).reshape(NXT))
        self._P = self.parameters(XT, goal)
        self._XT = XT
        self.strategy.invalidate()
        if self._plan is not None:
            if shift:
                self._shift()
                self.plan_age += 1
            if self.plan_age >= self.N:
                self._plan = None  # exhausted
            else:
                self.strategy.prepare(self._plan, self._P, shifted=shift)
        self._prep_time = time.perf_counter() - t0

    def step(self, x: Arr, goal: NmpcGoal) -> NmpcSolution:
        """Prepare (from the measured target in ``x``) and solve in one call.

        The first call (no plan) initialises cold. Equivalent to :meth:`prepare` with
        ``x``'s target state followed by :meth:`feedback` (a plan from the previous call is
        shifted first).
        """
        xv = check_model_state(x)
        if self._plan is None:
            return self.initialize(xv, goal)
        self.prepare(goal, xv[TARGET_SLICE])
        return self.feedback(xv)

    def feedback(self, x: Arr) -> NmpcSolution:
        """Solve the prepared problem with the measured state ``x`` (20 entries; its target
        part was used at preparation). Never raises on solver failure: see the module
        docstring."""
        xv = check_model_state(x)
        if not np.all(np.isfinite(xv)):
            return self._solution(None, self._P, self._XT, SolveStatus.FAILED,
                                  "non-finite state given to the NMPC", 0.0, 0.0, 0.0, 0,
                                  0)  # fmt: skip
        if self._P is None or self._XT is None:
            raise OcpDefinitionError("feedback() before prepare(): call prepare(goal, xt) first")
        if self._plan is None:
            goal = NmpcGoal.from_node_parameters(self.layout.node_parameters(self._P))
            return self.initialize(xv, goal)
        out = self.strategy.feedback(self._plan, self._P, xv[CHASER_SLICE])
        return self._apply(out)

    def _apply(self, out: Outcome) -> NmpcSolution:
        """Store a successful outcome's plan; the sample's solution either way."""
        self._prep_time += out.preparation_s
        prep = self._prep_time
        if out.iterate is not None:
            self._plan = out.iterate
            self.plan_age = 0
        w = out.iterate.w if out.iterate is not None else None
        return self._solution(w, self._P, self._XT, out.status, out.message,
                              prep + out.feedback_s, prep, out.latency, out.iterations,
                              out.qp_iterations)  # fmt: skip

    # ------------------------------------------------------------------ results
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
        """The sample's solution; without ``w`` (failed) the command is the current
        (shifted) plan's."""
        lay = self.layout
        success = w is not None
        plan = w if w is not None else (self._plan.w if self._plan is not None else None)
        nan = math.nan
        if plan is not None and P is not None:
            X, U = lay.split(plan)
            u = self.clip_command(U[0, :NU_PHYS])
            f, gap, ko, cone, slack = (float(v) for v in self._eval(plan, P))
        else:
            X = np.full((self.N + 1, NX), nan)
            U = np.full((self.N, self.sf.nu), nan)
            u = np.zeros(NU_PHYS)
            f = gap = ko = cone = slack = nan
        return NmpcSolution(
            u=u, success=success, status=status, message=message, solve_time_s=total,
            preparation_time_s=prep, feedback_time_s=fb, iterations=it, qp_iterations=qp_it,
            cost=f, max_gap=gap, keep_out_margin_m=ko, cone_margin_m=cone, max_slack=slack,
            plan_age=self.plan_age, X=X, U=U[:, :NU_PHYS],
            XT=XT if XT is not None else np.full((self.N + 1, NXT), nan),
            deadline_missed=total > self.config.deadline,
        )  # fmt: skip

    # ------------------------------------------------------------------ reachability
    def check_reachability(
        self, x: Arr, hold_standoff_m: float, margin: float = 0.5
    ) -> ReachabilityReport:
        """:func:`~ocp.problems.docking.nmpc_reachability.check_reachability` with this
        NMPC's model, actuators and horizon."""
        return check_reachability(self.model, self.actuators, self.config.horizon_s, x,
                                  hold_standoff_m, margin)  # fmt: skip
