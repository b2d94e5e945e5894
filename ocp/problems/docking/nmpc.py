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
(:mod:`ocp.rhc.strategies`):

* ``RTI``: real-time iteration, ONE Gauss-Newton SQP step per sample: the preparation
  (linearisation at the shifted plan, :meth:`DockingNmpc.prepare`) runs before the
  measurement arrives, the feedback (:meth:`DockingNmpc.feedback`) is one HPIPM QP solve
  with the measured initial state, or (``RtiFeedback.SENSITIVITY``) the QP is solved in the
  preparation for the predicted state and the feedback is its Riccati correction. With QP
  feedback, a step that leaves the plan's shooting gaps above ``NmpcConfig.rti_gap_tol``
  (the linearisation did not hold over the step: the plan turned over within a sample) is
  followed by SQP iterations in the same sample (the ``SQP`` mode's, from the RTI's
  iterate);
* ``SQP``: the same Gauss-Newton SQP iterated to convergence (warm-started; backtracking
  on the exact L1 merit function);
* ``IPOPT``: IPOPT warm-started in primal and dual variables, adaptive barrier, CPU-time
  limit = the deadline, exact Hessian (Gauss-Newton optional: ``ipopt_gauss_newton``);
* ``FATROP``: fatrop with automatic structure detection, warm-started.

Optional JIT (``NmpcConfig.jit``): the per-stage linearisation of the RTI/SQP preparation is
compiled once and cached by a hash of its C code (:mod:`ocp.jit`); one stage function
mapped over the horizon, so the build time does not grow with ``N``.

The problem is declared as an :class:`~ocp.problem.OptimalControlProblem`
(:func:`~ocp.problems.docking.nmpc_stage.declare_problem`) and the engine's generic
:class:`~ocp.rhc.controller.RecedingHorizonController` solves it; this class adds what is
docking: the target prediction and the goal as parameters, the 20-entry model state, the
margins of the plan. The first solve (:meth:`DockingNmpc.initialize`) and any
re-initialisation after the plan is exhausted is a cold IPOPT solve from a free-drift guess.
A failed or timed-out solve never returns garbage: the returned command is the shifted
previous plan's (``success=False``), and :attr:`DockingNmpc.plan_age` counts the samples
since the last good solve.

The configuration, goal and solution types are in :mod:`ocp.problems.docking.nmpc_types`,
the solve strategies in :mod:`ocp.rhc.strategies` and the authority check in
:mod:`ocp.problems.docking.nmpc_reachability`; they are re-exported here.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import casadi as ca
import numpy as np

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError

# The annotations of the fields NmpcConfig inherits from RhcConfig, resolvable here for
# documentation tools (with QpConfig, SolverConfig of ocp.solvers, imported below).
from ocp.jit import JitOptions  # noqa: F401
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.nmpc_reachability import (
    ReachabilityReport,
    check_model_state,
    check_reachability,
)
from ocp.problems.docking.nmpc_stage import (
    CHASER_SLICE,
    CHASER_STATE,
    MODEL_STATE,
    NODE,
    NU_PHYS,
    NX,
    NXT,
    TARGET_SLICE,
    TARGET_STATE,
    NmpcWeights,
    StageFunctions,
    build_stage_functions,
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
    nmpc_solution,
    rti_qp,
)
from ocp.problems.docking.spec import ActuatorLimits, PathConstraints
from ocp.rhc.controller import RecedingHorizonController
from ocp.rhc.gauss_newton import l1_merit_function
from ocp.rhc.strategies import Outcome, RealTimeIteration, SequentialQp, step_scale
from ocp.solvers import QpConfig, SolverConfig  # noqa: F401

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
    "same_hemisphere",
]


#: Nominal magnitudes of the chaser state blocks for the SQP step test (SI).
STEP_SCALE: dict[str, float] = {"rho": 1.0, "v": 0.1, "q_c": 1.0, "Om_c": 0.01}


def same_hemisphere(x: Arr, q_c_ref: Arr | None, q_t_ref: Arr | None = None) -> Arr:
    """``x`` (DockingModel state, 20) with its chaser (and target) quaternion negated where
    it lies in the other hemisphere than ``q_c_ref`` (``q_t_ref``): ``q`` and ``-q`` are the
    same attitude, but a measurement is usually canonical (``w >= 0``) while a plan's
    quaternions are continuous in time. Fed the other sign, the NMPC's initial-state
    constraint ``x_0 = x_meas`` asks the linearised dynamics for a jump of 2 in the
    quaternion: the real-time iteration's QP then returns a step that saturates every
    actuator (it did so 0.2 m from the port of a 3.9 deg/s tumble, once the chaser, turning
    with the target, passed 180 deg from the LVLH axes). ``None``: no reference."""
    out = np.array(x, dtype=float, copy=True)
    for name, ref in (("q_c", q_c_ref), ("q_t", q_t_ref)):
        sl = MODEL_STATE[name]
        if ref is not None and float(np.dot(out[sl], np.asarray(ref, dtype=float))) < 0.0:
            out[sl] = -out[sl]
    return out


def _state_scale() -> Arr:
    xs = np.zeros(NX)
    for name, sl in CHASER_STATE.items():
        xs[sl] = STEP_SCALE[name]
    return xs


class DockingSampleController(RecedingHorizonController):
    """What both docking NMPCs (:class:`DockingNmpc` and the VSCMG one) do with a sample
    around the engine's controller: refuse a non-finite state, align the measured
    quaternions with the plan and turn a feedback's outcome into an
    :class:`~ocp.problems.docking.nmpc_types.NmpcSolution`. A subclass sets ``_eval`` (the
    plan evaluation of :func:`~ocp.problems.docking.nmpc_types.nmpc_solution`) and
    ``_XT`` (the target prediction of the prepared sample)."""

    _eval: ca.Function
    _XT: Arr | None
    clip_command: Callable[[Arr], Arr]

    def _rejected(self, xv: Arr) -> NmpcSolution | None:
        """The failed solution for a non-finite measured state ``xv`` (no solve), else
        ``None``; raises before the first ``prepare``."""
        if not np.all(np.isfinite(xv)):
            return self._solution(None, self._P, self._XT, SolveStatus.FAILED,
                                  "non-finite state given to the NMPC", 0.0, 0.0, 0.0, 0,
                                  0)  # fmt: skip
        if self._P is None or self._XT is None:
            raise OcpDefinitionError("feedback() before prepare(): call prepare(goal, xt) first")
        return None

    def _prepared_goal(self) -> NmpcGoal:
        """The goal of the prepared sample, read back from its node parameters."""
        if self._P is None:
            raise OcpDefinitionError("feedback() before prepare(): call prepare(goal, xt) first")
        return NmpcGoal.from_node_parameters(self.layout.node_parameters(self._P))

    def aligned(self, x: Arr) -> Arr:
        """The model state ``x`` (20) with its quaternions in the hemisphere of the current
        plan's first node and of the target prediction (:func:`same_hemisphere`; unchanged
        without a plan)."""
        X0 = self.layout.split(self._plan.w)[0][0] if self._plan is not None else None
        q_c = X0[CHASER_STATE["q_c"]] if X0 is not None else None
        q_t = self._XT[0, TARGET_STATE["q_t"]] if self._XT is not None else None
        return same_hemisphere(x, q_c, q_t)

    def _apply(self, out: Outcome) -> NmpcSolution:
        """The sample's solution of a feedback's outcome."""
        w = out.iterate.w if out.iterate is not None else None
        prep = out.preparation_s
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
        """The sample's solution (:func:`~ocp.problems.docking.nmpc_types.nmpc_solution`);
        without ``w`` (failed) the command is the current (shifted) plan's."""
        return nmpc_solution(self, self._eval, NXT, w, P, XT, status, message,
                             (total, prep, fb), (it, qp_it))  # fmt: skip


class DockingNmpc(DockingSampleController):
    """The docking NMPC (module docstring).

    Args:
        model: the controller's model (its mass properties may differ from the truth).
        actuators: thrust/torque limits.
        constraints: keep-out zone and approach cone (soft in the NLP).
        config: :class:`NmpcConfig`.

    Attributes:
        build_time_s: time to build the NLP, the QP and the solvers [s] (JIT included).
        jit_build_time_s: compilation (or cache load) time of the JIT functions [s].
        strategy: the :class:`~ocp.rhc.strategies.SolveStrategy` of the mode.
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
        cfg = config if config is not None else NmpcConfig()
        if not isinstance(cfg, NmpcConfig):
            raise OcpDefinitionError(f"config must be an NmpcConfig, got {type(cfg).__name__}")
        stages = build_stage_functions(model, actuators, self.constraints, cfg.N,
                                       cfg.sample_time_s, cfg.n_substeps, cfg.target_substeps,
                                       cfg.cone_apex_offset_m, cfg.propellant_l1,
                                       cfg.corridor_half_angle_rad)  # fmt: skip
        super().__init__(stages, cfg, _state_scale())
        self.config: NmpcConfig = cfg
        self._weights = cfg.weights.vector()
        self._eval = self._evaluation_function()
        self._XT: Arr | None = None
        #: Scale ``s`` of the target's principal moments in the tumble prediction
        #: (:meth:`set_target_inertia`; ones: the model's inertia).
        self.target_inertia_scale = np.ones(3)
        #: The SQP that continues an RTI step whose plan has gaps above
        #: ``NmpcConfig.rti_gap_tol`` (``None``: pure RTI, or not the RTI mode); it shares
        #: the RTI's QP.
        self.gap_refinement: SequentialQp | None = None
        if (cfg.rti_gap_tol is not None and type(self.strategy) is RealTimeIteration):
            merit = l1_merit_function(self.nlp, self.layout, self.bounds.lbg, self.bounds.ubg)
            self.gap_refinement = SequentialQp(
                self.strategy.qp, merit, step_scale(stages, self.layout, _state_scale()),
                cfg.sqp_max_iter, cfg.sqp_tol, cfg.deadline)  # fmt: skip
        #: Whether :attr:`gap_refinement` acts (a caller may keep it for some phases of a
        #: mission: the docking controller refines in the final approach only).
        self.refine_gaps = True
        #: Samples whose RTI step was continued by SQP iterations (since construction).
        self.gap_refinements = 0
        self.build_time_s = time.perf_counter() - t0

    @property
    def sf(self) -> StageFunctions:
        """The stage functions (:class:`~ocp.problems.docking.nmpc_stage.StageFunctions`)."""
        assert isinstance(self.stages, StageFunctions)
        return self.stages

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
        soft = slice(NU_PHYS, NU_PHYS + sf.ns)  # the soft-constraint slacks
        slack = ca.vertcat(*[w[lay.u_index(k)][soft] for k in range(lay.N)])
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
        """Target ``[q_t, Om_t]`` on the nodes, ``(N + 1, 7)``, from its state ``xt`` now
        (with the inertia of :meth:`set_target_inertia`)."""
        XT = self.sf.scaled_target_prediction(np.asarray(xt, dtype=float),
                                              self.target_inertia_scale)  # (7, N + 1)
        return np.asarray(XT, dtype=float).T

    @property
    def target_inertia_kgm2(self) -> Arr:
        """The target inertia the tumble prediction uses [kg m^2] (target body axes)."""
        d = np.sqrt(self.target_inertia_scale)
        return d[:, None] * np.asarray(self.model.target.inertia_kgm2, dtype=float) * d[None, :]

    def set_target_inertia(self, inertia_kgm2: Arr) -> None:
        """Predict the target's tumble with ``inertia_kgm2`` (3x3 [kg m^2], target body
        axes; e.g. a navigation filter's estimate) from the next :meth:`prepare` on, without
        a rebuild (an input of the prediction,
        :attr:`~ocp.problems.docking.nmpc_stage.StageFunctions.scaled_target_prediction`).
        It must be the model's inertia ``J_t`` with its principal moments rescaled, ``D J_t
        D`` for a positive diagonal ``D`` (for a diagonal ``J_t``: any diagonal inertia):
        the estimate of the ratios of a torque-free tumble. The cost's feed-forward thrust
        (``NmpcWeights.thrust_feedforward``) keeps the model's inertia.

        Raises:
            OcpDefinitionError: not a finite 3x3 (or 3 principal moments) > 0, or not of
                that form.
        """
        J = np.asarray(inertia_kgm2, dtype=float)
        J = np.diag(J) if J.shape == (3,) else J
        J0 = np.asarray(self.model.target.inertia_kgm2, dtype=float)
        if J.shape != (3, 3) or not np.all(np.isfinite(J)) or np.any(np.diag(J) <= 0.0):
            raise OcpDefinitionError(
                f"target inertia = {np.asarray(inertia_kgm2).tolist()} kg m^2 must be 3 "
                "principal moments or a 3x3 matrix, finite, with a positive diagonal")
        scale = np.diag(J) / np.diag(J0)
        d = np.sqrt(scale)
        if not np.allclose(J, d[:, None] * J0 * d[None, :], rtol=1e-9,
                           atol=1e-12 * float(np.trace(J0))):  # fmt: skip
            raise OcpDefinitionError(
                f"target inertia = {J.round(6).tolist()} kg m^2 is not the model's "
                f"{J0.round(6).tolist()} kg m^2 with its principal moments rescaled (D J D, "
                "D diagonal > 0): give the model's inertia axes")
        self.target_inertia_scale = scale

    def parameters(self, XT: Arr, goal: NmpcGoal) -> Arr:
        """The NLP parameter vector for a target prediction ``XT (N + 1, 7)`` and a goal."""
        return self.layout.join_parameters(self._weights, np.hstack([XT, goal.rows(self.N)]))

    @property
    def command_bounds(self) -> tuple[Arr, Arr]:
        """Actuator limits ``(lower, upper)`` of the command ``[F (3) N, tau (3) N m]``."""
        return self.input_bounds

    def set_command_bounds(self, lower: Arr, upper: Arr) -> None:
        """Per-solve limits of the command ``[F (3) N, tau (3) N m]`` (body axes) within the
        design limits, from the next sample on, without a rebuild: e.g. a thruster stuck at
        a force (``lower = upper`` = that force on its axis) or a derated actuator, as a
        thruster-health report gives them. The slacks keep their bounds.

        Raises:
            OcpDefinitionError: not 6 numbers each, a lower bound above its upper bound, or
                outside the design limits :attr:`design_command_bounds`.
        """
        try:
            self.set_input_bounds(lower, upper)
        except OcpDefinitionError as exc:
            raise OcpDefinitionError(f"command bounds ([F (3) N, tau (3) N m]): {exc}") from None

    @property
    def design_command_bounds(self) -> tuple[Arr, Arr]:
        """The actuator limits the NMPC was built with (``(lower, upper)`` of ``[F, tau]``)."""
        return self.design_input_bounds

    def clip_command(self, u: Arr) -> Arr:
        """``u = [F, tau]`` within the actuator limits (NaN -> 0)."""
        return np.clip(np.nan_to_num(np.asarray(u, dtype=float), nan=0.0), *self.command_bounds)

    # ------------------------------------------------------------------ plan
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

    # ------------------------------------------------------------------ solving
    def initialize(self, x: Arr, goal: NmpcGoal) -> NmpcSolution:  # type: ignore[override]
        """Cold solve (IPOPT from a free-drift guess) at state ``x`` (20, DockingModel layout)."""
        xv = check_model_state(x)
        t0 = time.perf_counter()
        XT = self.predict_target(xv[TARGET_SLICE])
        P = self.parameters(XT, goal)
        out = super().initialize(xv[CHASER_SLICE], P)
        if out.iterate is not None:
            self._XT = XT
        elapsed = time.perf_counter() - t0
        return self._solution(out.iterate.w if out.iterate is not None else None, P, XT,
                              out.status, out.message, elapsed, 0.0, elapsed, out.iterations,
                              0)  # fmt: skip

    def prepare(  # type: ignore[override]
        self, goal: NmpcGoal, target_state: Arr, *, shift: bool = True
    ) -> None:
        """Preparation for the NEXT sample (before its measurement): shift the plan by one
        interval (``shift=False``: keep it, e.g. to change the goal of the sample already
        prepared), set the goal and the target prediction from ``target_state`` (``[q_t,
        Om_t]`` at that sample), and let the strategy prepare (RTI/SQP: linearise).

        Without a plan this only records the parameters; the next :meth:`feedback` then
        initialises cold.
        """
        t0 = time.perf_counter()
        XT = self.predict_target(np.asarray(target_state, dtype=float).reshape(NXT))
        self._XT = XT
        super().prepare(self.parameters(XT, goal), shift=shift)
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

    def feedback(self, x: Arr) -> NmpcSolution:  # type: ignore[override]
        """Solve the prepared problem with the measured state ``x`` (20 entries; its target
        part was used at preparation). Its quaternions may have either sign: they are taken
        in the hemisphere of the prepared plan's first node (:func:`same_hemisphere`), so
        ``q`` and ``-q`` give the same command. Never raises on solver failure: see the
        module docstring."""
        xv = check_model_state(x)
        rejected = self._rejected(xv)
        if rejected is not None:
            return rejected
        if self._plan is None:
            return self.initialize(xv, self._prepared_goal())
        x0 = self.aligned(xv)[CHASER_SLICE]
        out = super().feedback(x0)
        return self._apply(self._refine_gaps(out, x0))

    def _refine_gaps(self, out: Outcome, x0: Arr) -> Outcome:
        """``out`` of an RTI step, continued by :attr:`gap_refinement`'s SQP iterations
        from its iterate (which is the plan) when the plan's largest shooting gap exceeds
        ``NmpcConfig.rti_gap_tol``, within what is left of the deadline. The RTI step's
        status stands (its QP was solved); the iterations and times add up, and the
        latency is the whole feedback's (the command waits for the iterations)."""
        sqp, tol = self.gap_refinement, self.config.rti_gap_tol
        if (sqp is None or tol is None or not self.refine_gaps or out.iterate is None
                or self._P is None):
            return out
        gap = float(self._eval(out.iterate.w, self._P)[1])
        left = self.config.deadline - (out.preparation_s + out.feedback_s)
        if not gap > tol or left <= 0.0:
            return out
        sqp.deadline_s = left
        sqp.invalidate()
        more = sqp.feedback(out.iterate, self._P, x0)
        if more.iterate is None:  # a failed QP: keep the RTI step
            return out
        self._plan = more.iterate
        self.gap_refinements += 1
        return Outcome(out.status, f"{out.message}; gap {gap:.2g} > {tol:g}: "
                       f"{more.iterations} SQP iterations", more.iterate,
                       out.preparation_s + more.preparation_s,
                       out.feedback_s + more.feedback_s, None,
                       out.iterations + more.iterations,
                       out.qp_iterations + more.qp_iterations)  # fmt: skip

    # ------------------------------------------------------------------ reachability
    def check_reachability(
        self, x: Arr, hold_standoff_m: float, margin: float = 0.5
    ) -> ReachabilityReport:
        """:func:`~ocp.problems.docking.nmpc_reachability.check_reachability` with this
        NMPC's model, actuators and horizon."""
        return check_reachability(self.model, self.actuators, self.config.horizon_s, x,
                                  hold_standoff_m, margin)  # fmt: skip
