"""NMPC on the VSCMG chaser model directly: the docking NMPC whose plan moves the gimbals
and the wheels.

The ideal-torque docking NMPC (:mod:`ocp.problems.docking.nmpc`) plans a body torque and
leaves its realisation to a steering law. :class:`VscmgDockingNmpc` plans the units
themselves: its prediction model is the chaser of :mod:`ocp.problems.docking.vscmg_model`
(the OCP's), state

    x = [rho, v, q_c, Om_c (13), alpha (n), alpha' (n), Omega (n)]

(LVLH of the target, chaser body -> LVLH, inertial body rates; gimbal angles [rad], gimbal
rates [rad/s], wheel speeds [rad/s]) and control ``u = [F (3) N, alpha'' (n), Omega' (n)
rad/s^2]``: body-fixed thrust and the servo accelerations of the gimbals and the wheels.
Why accelerations, not motor torques: the motor-torque form is stiff (gimbal nutation at
``~ I_s Omega / sqrt(G_g J)``, 10-15 rad/s for small-satellite units, against a 1 s sample);
the torques are a function of the state and the accelerations anyway (thesis eqs. 64-65),
so they are path rows either way; with held accelerations the gimbal rates and wheel speeds
are piecewise linear, so their bounds at the nodes hold between them
(:mod:`ocp.problems.docking.vscmg_model` states the same for the OCP).

The problem is the ideal-torque NMPC's declaration
(:func:`~ocp.problems.docking.nmpc_stage.declare_problem`: the same goal, weights,
least-squares tracking and terminal terms, soft keep-out and cone) ADOPTED onto this model
(:meth:`~ocp.problem.OptimalControlProblem.adopt`) with the rigid state the first 13
states and the rigid torque ``tau`` replaced by the equivalent body torque ``L(x, u) = J_c
Om_c' - (J_c Om_c) x Om_c - M_gg`` that the units give the vehicle (so the torque effort of
the tracking term prices ``L / tau_max``), plus

* state bounds (hard, at nodes ``1 .. N``): ``|alpha'_i| <= (1 - b) alpha'_max``,
  ``Omega_min <= Omega_i <= Omega_max`` (``b`` = ``limit_backoff``: the drives' gimbal-rate
  limiter switches the gimbal torque off AT the limit, and a plan riding it made the truth
  plant's ODE chatter until CVODES gave up, 10 s into the shipped docking);
* control bounds: ``|F_j| <= F_max``, ``|alpha''_i| <= alpha''_max``,
  ``|Omega'_i| <= Omega'_max``;
* ``motor_torques`` (hard, at node ``k`` with its control): ``|tau_gimbal| <= (1 - b)
  tau_g,max``, ``|tau_rotor| <= (1 - b) tau_r,max`` of the compact model (the thesis'
  eqs. 64-65), ``b`` = ``limit_backoff``;
* ``singularity`` (SOFT, exact L1 penalty): ``m(alpha) = det(C C^T) >= (1 + b) m_floor``,
  ``C = [g_i x beta_i(alpha_i)]`` (:func:`~ocp.problems.slew.vscmg_singularity_measure`);
  soft because the gimbal angles cannot jump: a measured state at the floor must not make
  the QP infeasible;
* ``stored_momentum`` (SOFT): ``|h|^2 / h_max^2 <= 1``;
* the least-squares ``units`` term (:class:`VscmgNmpcWeights`): servo effort, gimbal rates
  and the wheel speeds' distance to their nominal value (it damps the cluster's null
  motion and keeps the Gauss-Newton Hessian positive definite in every control).

The target prediction, the goal rows and the margins to the true keep-out zone and cone are
those of the ideal-torque NMPC (:func:`~ocp.problems.docking.nmpc_stage.
build_stage_functions`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, fields

import casadi as ca
import numpy as np

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError
from ocp.problem import OptimalControlProblem
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.nmpc import STEP_SCALE, DockingSampleController
from ocp.problems.docking.nmpc_reachability import ReachabilityReport, check_reachability
from ocp.problems.docking.nmpc_stage import (
    CHASER_LAYOUT,
    CHASER_SLICE,
    NODE,
    NX,
    NX_MODEL,
    NXT,
    TARGET_SLICE,
    NmpcWeights,
    StageFunctions,
    WeightVector,
    build_stage_functions,
    declare_problem,
    model_state,
)
from ocp.problems.docking.nmpc_types import (
    NmpcConfig,
    NmpcGoal,
    NmpcMode,
    NmpcSolution,
)
from ocp.problems.docking.spec import ActuatorLimits, PathConstraints
from ocp.problems.docking.vscmg import VscmgDockingSpec
from ocp.problems.docking.vscmg_model import vscmg_docking_functions
from ocp.problems.slew.vscmg_model import vscmg_servo_model, vscmg_singularity_measure
from ocp.rhc.declared import receding_horizon_stages
from ocp.rhc.layout import PrimalDual
from ocp.rhc.strategies import Outcome, SolveStrategy, make_strategy

__all__ = [
    "VscmgChaserFunctions",
    "VscmgDockingNmpc",
    "VscmgNmpcWeights",
    "declare_vscmg_problem",
    "vscmg_chaser_functions",
]


@dataclass(frozen=True)
class VscmgNmpcWeights(WeightVector):
    """Weights of the VSCMG NMPC's own terms (module docstring); all >= 0, per sample.

    ``servo_effort`` per unit of ``(alpha'' / alpha''_max)^2 + (Omega' / Omega'_max)^2``,
    ``gimbal_rate`` per ``(alpha' / alpha'_max)^2``, ``wheel_speed`` per ``((Omega -
    Omega_nom) / ((Omega_max - Omega_min) / 2))^2``; ``singularity_l1`` / ``_l2`` and
    ``momentum_l1`` / ``_l2`` the exact and quadratic penalties of the soft singularity
    floor and stored-momentum bound (per unit of ``m`` and of ``|h|^2 / h_max^2``).
    """

    servo_effort: float = 1.0
    gimbal_rate: float = 0.1
    wheel_speed: float = 0.1
    singularity_l1: float = 1.0e3
    singularity_l2: float = 1.0e2
    momentum_l1: float = 1.0e3
    momentum_l2: float = 1.0e2


_UW = {f.name: i for i, f in enumerate(fields(VscmgNmpcWeights))}

#: Gauss-Newton SQP iterations of the cold start (:class:`VscmgDockingNmpc`).
COLD_SQP_ITERATIONS = 30


@dataclass(frozen=True, eq=False)
class VscmgChaserFunctions:
    """The VSCMG chaser's prediction model (module docstring), target-free.

    Attributes:
        ode: ``ode(x (13 + 3n), u (3 + 2n), p) -> xdot`` (``p`` empty).
        outputs: ``outputs(x, u) -> (tau_motor (2n) N m, L (3) N m, h (3) N m s)``.
        n: number of units.
    """

    ode: ca.Function
    outputs: ca.Function
    n: int

    @property
    def nx(self) -> int:
        """``13 + 3 n``."""
        return NX + 3 * self.n

    @property
    def nu(self) -> int:
        """``3 + 2 n``."""
        return 3 + 2 * self.n


def vscmg_chaser_functions(model: DockingModel, spec: VscmgDockingSpec) -> VscmgChaserFunctions:
    """The chaser part of the VSCMG docking model of ``spec``'s units on ``model``
    (:func:`~ocp.problems.docking.vscmg_model.vscmg_docking_functions`, compact servo model),
    checked independent of the target state.

    Raises:
        OcpDefinitionError: chaser dynamics that depend on the target (the NMPC predicts
            the target outside the NLP).
    """
    sc = spec.spacecraft
    n = sc.n
    full = vscmg_docking_functions(model, sc, vscmg_servo_model(sc))
    x = ca.SX.sym("x", NX + 3 * n)
    u = ca.SX.sym("u", 3 + 2 * n)
    xt = ca.SX.sym("xt", NXT)
    xf = ca.vertcat(model_state(x[:NX], xt), x[NX:])
    xdot = full.ode(xf, u, ca.SX(0, 1))
    xd = ca.vertcat(xdot[CHASER_SLICE], xdot[NX_MODEL:])
    tau, L, h = full.outputs(xf, u)
    if any(ca.depends_on(e, xt) for e in (xd, tau, L, h)):
        raise OcpDefinitionError(
            "the VSCMG chaser dynamics of this DockingModel depend on the target state; the "
            "NMPC predicts the target outside the NLP and needs them decoupled"
        )
    ode = ca.Function("vscmg_chaser_ode", [x, u, ca.SX(0, 1)], [xd], ["x", "u", "p"], ["xdot"])
    outputs = ca.Function("vscmg_chaser_outputs", [x, u], [tau, L, h], ["x", "u"],
                          ["tau_motor", "L", "h"])  # fmt: skip
    return VscmgChaserFunctions(ode=ode, outputs=outputs, n=n)


def declare_vscmg_problem(model: DockingModel, spec: VscmgDockingSpec,
                          cone_apex_offset_m: float) -> OptimalControlProblem:  # fmt: skip
    """The VSCMG docking NMPC as an :class:`~ocp.problem.OptimalControlProblem` (module
    docstring). Parameters: ``weights`` (the ideal-torque NMPC's
    :class:`~ocp.problems.docking.nmpc_stage.NmpcWeights`), ``unit_weights``
    (:class:`VscmgNmpcWeights`), ``wheel_speed_nominal`` (n) [rad/s], then the per-node
    target prediction and goal rows of the ideal-torque NMPC.

    Raises:
        OcpDefinitionError: see :func:`~ocp.problems.docking.nmpc_stage.declare_problem`.
    """
    d = spec.docking
    f = vscmg_chaser_functions(model, spec)
    n = f.n
    rigid = declare_problem(model, d.actuators, d.constraints, cone_apex_offset_m)
    names = (*(f"{b}{i}" for b, k in CHASER_LAYOUT for i in range(k)),
             *(f"alpha{i}" for i in range(n)), *(f"alpha_dot{i}" for i in range(n)),
             *(f"Omega{i}" for i in range(n)))  # fmt: skip
    controls = ("Fx", "Fy", "Fz", *(f"alpha_ddot{i}" for i in range(n)),
                *(f"Omega_dot{i}" for i in range(n)))  # fmt: skip
    prob = OptimalControlProblem(f.ode, name="vscmg_nmpc", state_names=names,
                                 control_names=controls)  # fmt: skip
    x, u = prob.x, prob.u
    tau_motor, L, h = f.outputs(x, u)
    prob.adopt(rigid, x[:NX], ca.vertcat(u[:3], L))
    uw = prob.parameter("unit_weights", VscmgNmpcWeights.size())
    w_nom = prob.parameter("wheel_speed_nominal", n)
    al, ald, Og = x[NX : NX + n], x[NX + n : NX + 2 * n], x[NX + 2 * n :]
    add, Ogd = u[3 : 3 + n], u[3 + n :]
    Fm = np.asarray(d.actuators.thrust_max_N, dtype=float)
    ga, wa = spec.gimbal_accel_max_rad_s2, spec.wheel_accel_max_rad_s2
    amax = np.concatenate([np.full(n, ga), np.full(n, wa)])
    prob.set_control_bounds(np.concatenate([-Fm, -amax]), np.concatenate([Fm, amax]))
    lo, hi = spec.wheel_speed_bounds_rad_s
    gr = (1.0 - spec.limit_backoff) * spec.gimbal_rate_max_rad_s
    prob.set_state_bounds(np.concatenate([np.full(NX + n, -np.inf), np.full(n, -gr),
                                          np.full(n, lo)]),
                          np.concatenate([np.full(NX + n, np.inf), np.full(n, gr),
                                          np.full(n, hi)]))  # fmt: skip
    kb = 1.0 - spec.limit_backoff
    t_max = ca.DM(np.concatenate([np.full(n, spec.gimbal_torque_max_Nm),
                                  np.full(n, spec.wheel_torque_max_Nm)]))  # fmt: skip
    prob.add_path_constraint("motor_torques", tau_motor / t_max, -kb, kb)
    if spec.singularity_floor > 0.0:
        floor = (1.0 + spec.limit_backoff) * spec.singularity_floor
        prob.add_soft_path_constraint("singularity", vscmg_singularity_measure(spec.spacecraft)(al),
                                      lb=floor, l1=uw[_UW["singularity_l1"]],
                                      l2=uw[_UW["singularity_l2"]])  # fmt: skip
    h_cap = spec.momentum_capacity_Nms
    prob.add_soft_path_constraint("stored_momentum", ca.sumsqr(h) / h_cap**2, ub=1.0,
                                  l1=uw[_UW["momentum_l1"]], l2=uw[_UW["momentum_l2"]])
    span = 0.5 * (hi - lo)
    prob.add_least_squares_term("units", ca.vertcat(
        ca.sqrt(uw[_UW["servo_effort"]]) * add / ga, ca.sqrt(uw[_UW["servo_effort"]]) * Ogd / wa,
        ca.sqrt(uw[_UW["gimbal_rate"]]) * ald / spec.gimbal_rate_max_rad_s,
        ca.sqrt(uw[_UW["wheel_speed"]]) * (Og - w_nom) / span))  # fmt: skip
    return prob


class VscmgDockingNmpc(DockingSampleController):
    """The docking NMPC on the VSCMG chaser model (module docstring), on the engine's
    :class:`~ocp.rhc.controller.RecedingHorizonController`.

    The measured state is the VSCMG docking OCP's: the DockingModel state (20: ``[rho, v,
    q_c, Om_c, q_t, Om_t]``) then ``[alpha, alpha', Omega]`` (3n); the command is ``[F (3)
    N, alpha'' (n), Omega' (n) rad/s^2]`` to hold over the next sample.

    Args:
        model: the controller's docking model (its mass properties may differ from the
            truth; ``[chaser]`` inertia is the whole vehicle's).
        spec: the VSCMG docking specification: its units (the compact model), their limits,
            the singularity floor, the back-off, and ``docking``'s thrust limits, keep-out
            zone and approach cone.
        config: :class:`~ocp.problems.docking.nmpc_types.NmpcConfig` (the ideal-torque
            NMPC's; ``propellant_l1`` is not supported here).
        unit_weights: :class:`VscmgNmpcWeights`.
        wheel_speed_nominal_rad_s: the wheels' nominal speed (n or one) [rad/s] (``None``:
            the spec's initial speeds).
        cold_sqp_iterations: the cold start (first sample, and after the plan is exhausted)
            is this many Gauss-Newton SQP iterations with the L1-merit line search from the
            free-drift guess (a converged or iteration-limited plan is kept); ``None``: the
            engine's cold IPOPT solve with the exact Hessian of the Lagrangian, whose
            evaluation over the VSCMG stage made it 36 s (72 iterations) at N = 40 on the
            shipped docking, against seconds for the SQP.

    Attributes:
        build_time_s: time to build the NLP, the QP and the solvers [s].
        functions: the prediction model (:class:`VscmgChaserFunctions`).
        n: number of units.
    """

    def __init__(self, model: DockingModel, spec: VscmgDockingSpec,
                 config: NmpcConfig | None = None, unit_weights: VscmgNmpcWeights | None = None,
                 wheel_speed_nominal_rad_s: Arr | float | None = None,
                 cold_sqp_iterations: int | None = COLD_SQP_ITERATIONS) -> None:  # fmt: skip
        t0 = time.perf_counter()
        if not isinstance(model, DockingModel):
            raise OcpDefinitionError(f"model must be a DockingModel, got {type(model).__name__}")
        if not isinstance(spec, VscmgDockingSpec):
            raise OcpDefinitionError(f"spec must be a VscmgDockingSpec, got {type(spec).__name__}")
        cfg = config if config is not None else NmpcConfig()
        if not isinstance(cfg, NmpcConfig):
            raise OcpDefinitionError(f"config must be an NmpcConfig, got {type(cfg).__name__}")
        if cfg.propellant_l1:
            raise OcpDefinitionError(
                "NmpcConfig.propellant_l1 is not supported by the VSCMG NMPC: give "
                "propellant_l1=False"
            )
        uw = unit_weights if unit_weights is not None else VscmgNmpcWeights()
        if not isinstance(uw, VscmgNmpcWeights):
            raise OcpDefinitionError("unit_weights must be VscmgNmpcWeights")
        self.model, self.spec = model, spec
        self.n = spec.spacecraft.n
        nom = spec.wheel_speed0_rad_s if wheel_speed_nominal_rad_s is None else (
            wheel_speed_nominal_rad_s)  # fmt: skip
        nom_v = np.broadcast_to(np.asarray(nom, dtype=float), (self.n,)).copy()
        lo, hi = spec.wheel_speed_bounds_rad_s
        if not np.all(np.isfinite(nom_v)) or np.any(nom_v < lo) or np.any(nom_v > hi):
            raise OcpDefinitionError(
                f"wheel_speed_nominal_rad_s = {nom_v.tolist()} must be inside the wheel-speed "
                f"bounds ({lo:g}, {hi:g}) rad/s"
            )
        d = spec.docking
        self.functions = vscmg_chaser_functions(model, spec)
        prob = declare_vscmg_problem(model, spec, cfg.cone_apex_offset_m)
        stages = receding_horizon_stages(prob, cfg.N, cfg.sample_time_s, cfg.n_substeps)
        #: the ideal-torque NMPC's stage functions: target prediction and margins
        self.rigid: StageFunctions = build_stage_functions(
            model, d.actuators, d.constraints, cfg.N, cfg.sample_time_s, cfg.n_substeps,
            cfg.target_substeps, cfg.cone_apex_offset_m)  # fmt: skip
        self._slacks = _slack_indices(prob)
        super().__init__(stages, cfg, _state_scale(spec))
        self.config: NmpcConfig = cfg
        self._cold_sqp: SolveStrategy | None = None
        if cold_sqp_iterations is not None:
            k = cold_sqp_iterations
            if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
                raise OcpDefinitionError(
                    f"cold_sqp_iterations = {k!r} must be an integer >= 1, or None (IPOPT)"
                )
            sqp = dataclasses.replace(cfg, mode=NmpcMode.SQP, sqp_max_iter=int(k),
                                      deadline_s=3600.0)  # fmt: skip
            self._cold_sqp, _ = make_strategy(sqp, stages, self.layout, self.nlp, self.bounds,
                                              _state_scale(spec))  # fmt: skip
        self._globals = np.concatenate([cfg.weights.vector(), uw.vector(), nom_v])
        self._measure = vscmg_singularity_measure(spec.spacecraft)
        self._eval = self._evaluation_function()
        self._XT: Arr | None = None
        self.build_time_s = time.perf_counter() - t0

    # ------------------------------------------------------------------ sizes, params
    @property
    def actuators(self) -> ActuatorLimits:
        """The thrust (and ideal torque) limits of ``spec.docking``."""
        return self.spec.docking.actuators

    @property
    def constraints(self) -> PathConstraints:
        """The keep-out zone and approach cone of ``spec.docking`` (soft in the NLP)."""
        return self.spec.docking.constraints

    def set_weights(self, weights: NmpcWeights) -> None:
        """New weights of the docking terms (an NLP parameter: no rebuild)."""
        if not isinstance(weights, NmpcWeights):
            raise OcpDefinitionError("set_weights needs NmpcWeights")
        k = NmpcWeights.size()
        self._globals = np.concatenate([weights.vector(), self._globals[k:]])
        self.strategy.invalidate()

    @property
    def command_bounds(self) -> tuple[Arr, Arr]:
        """Limits ``(lower, upper)`` of the command ``[F (3) N, alpha'' (n), Omega' (n)]``."""
        return self.input_bounds

    @property
    def design_command_bounds(self) -> tuple[Arr, Arr]:
        """The command limits the NMPC was built with."""
        return self.design_input_bounds

    def set_command_bounds(self, lower: Arr, upper: Arr) -> None:
        """Per-solve limits of the command within the design limits, without a rebuild
        (:meth:`~ocp.rhc.controller.RecedingHorizonController.set_input_bounds`)."""
        self.set_input_bounds(lower, upper)

    def check_reachability(self, x: Arr, hold_standoff_m: float,
                           margin: float = 0.5) -> ReachabilityReport:  # fmt: skip
        """The ideal-torque NMPC's authority check
        (:func:`~ocp.problems.docking.nmpc_reachability.check_reachability`) on the docking
        part of the measured state ``x``."""
        xv = self.check_state(x)
        return check_reachability(self.model, self.actuators, self.config.horizon_s,
                                  xv[:NX_MODEL], hold_standoff_m, margin)  # fmt: skip

    @property
    def nx_measured(self) -> int:
        """Size of the measured state: 20 + 3 n."""
        return NX_MODEL + 3 * self.n

    @property
    def sample_time_s(self) -> float:
        """The sample period [s]."""
        return self.config.sample_time_s

    def check_state(self, x: Arr) -> Arr:
        """``x`` as a flat float array of the measured state (class docstring).

        Raises:
            OcpDefinitionError: the wrong size.
        """
        xv = np.asarray(x, dtype=float).reshape(-1)
        if xv.size != self.nx_measured:
            raise OcpDefinitionError(
                f"state: expected {self.nx_measured} entries (the DockingModel state, then "
                f"alpha, alpha', Omega of {self.n} units), got {xv.size}"
            )
        return xv

    def chaser_state(self, x: Arr) -> Arr:
        """The NLP state ``[rho, v, q_c, Om_c, alpha, alpha', Omega]`` of a measured state."""
        xv = self.check_state(x)
        return np.concatenate([xv[CHASER_SLICE], xv[NX_MODEL:]])

    def predict_target(self, xt: Arr) -> Arr:
        """Target ``[q_t, Om_t]`` on the nodes, ``(N + 1, 7)``, from its state ``xt`` now."""
        XT = self.rigid.target_prediction(np.asarray(xt, dtype=float))
        return np.asarray(XT, dtype=float).T

    def parameters(self, XT: Arr, goal: NmpcGoal) -> Arr:
        """The NLP parameter vector for a target prediction ``XT (N + 1, 7)`` and a goal."""
        return self.layout.join_parameters(self._globals, np.hstack([XT, goal.rows(self.N)]))

    def clip_command(self, u: Arr) -> Arr:
        """``u = [F, alpha'', Omega']`` within the limits (NaN -> 0)."""
        return np.clip(np.nan_to_num(np.asarray(u, dtype=float), nan=0.0), *self.input_bounds)

    def motor_torques(self, x: Arr, u: Arr) -> Arr:
        """``[tau_gimbal, tau_rotor]`` (2n) [N m] of the compact model at the NLP state
        ``x`` under the command ``u``."""
        return np.asarray(self.functions.outputs(x, u)[0], dtype=float).reshape(-1)

    def body_torque(self, x: Arr, u: Arr) -> Arr:
        """The equivalent ideal body torque ``L`` (3) [N m] at the NLP state ``x`` under the
        command ``u`` (module docstring)."""
        return np.asarray(self.functions.outputs(x, u)[1], dtype=float).reshape(-1)

    # ------------------------------------------------------------------ plan
    @property
    def plan(self) -> tuple[Arr, Arr] | None:
        """The current (possibly shifted) plan ``(X (N + 1, 13 + 3n), U (N, 3 + 2n))``."""
        if self._plan is None:
            return None
        X, U = self.layout.split(self._plan.w)
        return X, U[:, : self.stages.nu_ode]

    @property
    def plan_target(self) -> Arr | None:
        """The target prediction ``(N + 1, 7)`` of the prepared sample, or ``None``."""
        return self._XT

    def singularity(self, alpha: Arr) -> float:
        """``m(alpha) = det(C C^T)`` of the gimbal angles ``alpha`` (n)."""
        return float(self._measure(np.asarray(alpha, dtype=float)))

    # ------------------------------------------------------------------ solving
    def initialize(self, x: Arr, goal: NmpcGoal) -> NmpcSolution:  # type: ignore[override]
        """Cold solve (IPOPT from a free-drift guess) at the measured state ``x``."""
        xv = self.check_state(x)
        t0 = time.perf_counter()
        XT = self.predict_target(xv[TARGET_SLICE])
        P = self.parameters(XT, goal)
        xc = self.chaser_state(xv)
        out = self._sqp_cold_start(xc, P) if self._cold_sqp is not None else (
            super().initialize(xc, P))  # fmt: skip
        if out.iterate is not None:
            self._XT = XT
        elapsed = time.perf_counter() - t0
        return self._solution(out.iterate.w if out.iterate is not None else None, P, XT,
                              out.status, out.message, elapsed, 0.0, elapsed, out.iterations,
                              0)  # fmt: skip

    def _sqp_cold_start(self, x0: Arr, P: Arr) -> Outcome:
        """The cold start by Gauss-Newton SQP from the free-drift guess (class docstring):
        a converged or iteration-limited plan becomes the plan."""
        t0 = time.perf_counter()
        lay, cold = self.layout, self._cold_sqp
        if cold is None:  # pragma: no cover - initialize checks it
            raise OcpDefinitionError("internal: no cold-start SQP configured")
        plan = PrimalDual(self.free_drift_guess(x0, P), np.zeros(lay.nw), np.zeros(lay.ng))
        cold.invalidate()
        out = cold.feedback(plan, np.asarray(P, dtype=float), x0)
        if out.iterate is not None:
            self._plan, self._P = out.iterate, np.asarray(P, dtype=float)
            self.plan_age = 0
            self.strategy.invalidate()
        return Outcome(out.status, f"cold Gauss-Newton SQP: {out.message}", out.iterate, 0.0,
                       time.perf_counter() - t0, None, out.iterations,
                       out.qp_iterations)  # fmt: skip

    def prepare(  # type: ignore[override]
        self, goal: NmpcGoal, target_state: Arr, *, shift: bool = True
    ) -> None:
        """Preparation for the next sample (before its measurement): shift, the goal and the
        target prediction from ``target_state`` (``[q_t, Om_t]`` at that sample), and the
        strategy's preparation (RTI/SQP: linearise)."""
        t0 = time.perf_counter()
        XT = self.predict_target(np.asarray(target_state, dtype=float).reshape(NXT))
        self._XT = XT
        super().prepare(self.parameters(XT, goal), shift=shift)
        self._prep_time = time.perf_counter() - t0

    def feedback(self, x: Arr) -> NmpcSolution:  # type: ignore[override]
        """Solve the prepared sample at the measured state ``x``; never raises on solver
        failure (the command is then the shifted previous plan's, ``success`` False)."""
        xv = self.check_state(x)
        rejected = self._rejected(xv)
        if rejected is not None:
            return rejected
        if self._plan is None:
            return self.initialize(xv, self._prepared_goal())
        # the measured quaternions in the plan's hemisphere (the unit states unchanged)
        return self._apply(super().feedback(self.chaser_state(self.aligned(xv))))

    def step(self, x: Arr, goal: NmpcGoal) -> NmpcSolution:
        """Prepare (from the measured target in ``x``) and solve in one call; the first call
        initialises cold."""
        xv = self.check_state(x)
        if self._plan is None:
            return self.initialize(xv, goal)
        self.prepare(goal, xv[TARGET_SLICE])
        return self.feedback(xv)

    # ------------------------------------------------------------------ results
    def _evaluation_function(self) -> ca.Function:
        lay, rig = self.layout, self.rigid
        w, P = self.nlp["x"], self.nlp["p"]
        _, Pn = lay.split_parameters(P)
        gaps = ca.reshape(self.nlp["g"], lay.nx + lay.nc, lay.N)[: lay.nx, :]
        n = self.n
        ko, cone, m = [], [], []
        for k in range(1, lay.N + 1):
            xk = w[lay.x_index(k)]
            a, b = rig.margins(xk[:NX], Pn[:, k])
            ko.append(ca.if_else(Pn[NODE["keep_out_active"], k] > 0.5, a, ca.inf))
            cone.append(ca.if_else(Pn[NODE["cone_active"], k] > 0.5, b, ca.inf))
            m.append(self._measure(xk[NX : NX + n]))
        nu = self.stages.nu_ode
        slack = ca.vertcat(*[w[lay.u_index(k)][nu + i] for k in range(lay.N)
                             for i in self._slacks])  # fmt: skip
        return ca.Function("vscmg_nmpc_evaluate", [w, P], [
            self.nlp["f"], ca.mmax(ca.fabs(gaps)), ca.mmin(ca.vertcat(*ko)),
            ca.mmin(ca.vertcat(*cone)), ca.mmax(slack) if slack.numel() else ca.SX(0),
            ca.mmin(ca.vertcat(*m)),
        ])  # fmt: skip

    def plan_singularity_min(self) -> float:
        """Smallest ``m(alpha)`` over nodes ``1 .. N`` of the current plan (NaN without)."""
        if self._plan is None or self._P is None:
            return math.nan
        return float(self._eval(self._plan.w, self._P)[5])



def _slack_indices(prob: OptimalControlProblem) -> tuple[int, ...]:
    """Indices in ``aux`` of the soft constraints' slacks."""
    soft = {f"{sc.name}_slack" for sc in prob.soft_constraints}
    out: list[int] = []
    i = 0
    for name, size in prob.aux_groups:
        if name in soft:
            out += list(range(i, i + size))
        i += size
    return tuple(out)


def _state_scale(spec: VscmgDockingSpec) -> Arr:
    """Nominal magnitudes of the NLP state for the SQP step test: the ideal-torque NMPC's
    for the rigid blocks, 0.1 rad, the gimbal-rate limit and 1 % of the wheel speed."""
    n = spec.spacecraft.n
    rigid = np.concatenate([np.full(k, STEP_SCALE[b]) for b, k in CHASER_LAYOUT])
    w = max(abs(v) for v in spec.wheel_speed_bounds_rad_s)
    return np.concatenate([rigid, np.full(n, 0.1), np.full(n, spec.gimbal_rate_max_rad_s),
                           np.full(n, 0.01 * w)])  # fmt: skip
