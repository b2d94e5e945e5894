"""Attitude slews: rigid body with per-axis torques, and a spacecraft with VSCMGs.

:class:`RigidBodySlew` — state ``[q (4), Om (3)]`` (``q`` body -> inertial, scalar first;
``Om`` body rate [rad/s]), control ``tau`` (3) [N m] per-axis bounded:

    q' = 1/2 q (x) (0, Om),        J Om' = (J Om) x Om + tau          (equations.md §2)

Terminal attitude ``vec(q_f^-1 (x) q(T)) = 0`` (``q = +-q_f``) and terminal rates (rest to
rest by default, or free). Objectives: minimum time (free ``T``), minimum energy
``int sum_i (tau_i / tau_max_i)^2 dt`` [s], or a weighted sum. The rest-to-rest minimum-time
solve starts from the eigenaxis bang-bang manoeuvre (:func:`ocp.problems.guesses.eigenaxis_slew`),
a feasible point; for an inertially symmetric body the time-optimal manoeuvre is strictly
faster than it (Bilimoria & Wie, "Time-optimal three-axis reorientation of a rigid
spacecraft", JGCD 16(3), 1993).

:class:`VscmgSlew` — a hub with ``n`` VSCMG units (a 4-unit pyramid in the tests): state
``[q, Om, alpha (n), alpha' (n), Omega (n)]`` (``Omega = gamma'`` rotor speeds [rad/s]),
control ``[tau_gimbal (n), tau_rotor (n)]`` [N m]; gimbal-rate and rotor-speed bounds, and a
singularity measure ``m(alpha) = det(C C^T)``, ``C = [t_1 .. t_n]``, ``t_i = g_i x beta_i(alpha_i)``
(the unit output-torque directions of the gimbals; ``m = 0`` at a CMG singularity) kept
above a floor (constraint) and/or rewarded (cost ``w int 1 / (m + eps) dt``).

The OCP uses a compact, hand-reduced form of the VSCMG equations (:func:`vscmg_compact_ode`,
valid for units with a diagonal gimbal inertia and no mounting offsets, the classical
VSCMG): building the NLP from the generic Euler-Poincare model (11x11 symbolic mass-matrix
solve) takes minutes; the compact form is tested equal to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from dynamics.attitude import Attitude
from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.quaternion import quat_conj, quat_kinematics, quat_mul
from dynamics.validation import as_vector, check_inertia, check_unit_quaternion
from dynamics.vscmg import VscmgMode, VscmgSpacecraft
from ocp.errors import OcpDefinitionError
from ocp.initial_guess import InitialGuess
from ocp.problem import OptimalControlProblem
from ocp.problems._common import Discretisation, Horizon, default_solver, resimulate
from ocp.problems.guesses import (
    EigenaxisSlew,
    attitude_slerp_guess,
    eigenaxis_slew,
    slerp,
    smoothstep,
)
from ocp.result import OcpResult
from ocp.solvers import SolverConfig
from ocp.transcription import TranscribedOcp


def _frozen(a: Any) -> Arr:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


def _per_axis(value: Any, label: str, unit: str, size: int = 3) -> Arr:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.full(size, float(arr[0]))
    if arr.size != size or np.any(~np.isfinite(arr)) or np.any(arr <= 0.0):
        raise OcpDefinitionError(
            f"{label} = {value!r} is invalid: give one number or {size} values, each finite "
            f"and > 0 [{unit}]"
        )
    return arr


def attitude_error(qf: Any, q: Any) -> Any:
    """Vector part of ``q_f^-1 (x) q`` (zero iff ``q = +-q_f``); SX or numeric."""
    return quat_mul(quat_conj(qf), q)[1:4]


def rotation_angle(qa: Arr, qb: Arr) -> float:
    """Angle [rad] of the rotation between two (not necessarily unit) quaternions."""
    c = abs(float(qa @ qb)) / (np.linalg.norm(qa) * np.linalg.norm(qb))
    return 2.0 * math.acos(min(1.0, c))


@dataclass(frozen=True)
class SlewObjective:
    """``J = time_weight T + energy_weight int sum_i (tau_i / tau_max_i)^2 dt`` (terms in s).

    Attributes:
        time_weight, energy_weight: >= 0, at least one > 0.
    """

    time_weight: float = 1.0
    energy_weight: float = 0.0

    def __post_init__(self) -> None:
        for name in ("time_weight", "energy_weight"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0.0:
                raise OcpDefinitionError(f"objective.{name} = {v!r} must be finite and >= 0")
            object.__setattr__(self, name, v)
        if self.time_weight == 0.0 and self.energy_weight == 0.0:
            raise OcpDefinitionError("objective: all weights are 0")

    @classmethod
    def minimum_time(cls) -> SlewObjective:
        """Minimum time."""
        return cls(1.0, 0.0)

    @classmethod
    def minimum_energy(cls) -> SlewObjective:
        """Minimum normalised control energy."""
        return cls(0.0, 1.0)


def _check_objective_horizon(obj: SlewObjective, hz: Horizon, label: str) -> None:
    if obj.time_weight > 0.0 and not hz.is_free:
        raise OcpDefinitionError(
            f"{label}.objective has a time term but the horizon is fixed: use Horizon.free"
        )


# =========================================================================== rigid body
@dataclass(frozen=True, eq=False)
class RigidSlewSpec:
    """A rigid-body slew (module docstring). SI units; attitudes body -> inertial.

    Attributes:
        inertia_kgm2: inertia about the CM, body axes (3x3 or 3 principal moments).
        q0_wxyz, qf_wxyz: initial and final attitude (unit quaternions).
        torque_max_Nm: per-axis torque bound (one number or 3) [N m].
        horizon: fixed or free.
        omega0_rad_s: initial body rate [rad/s].
        omegaf_rad_s: final body rate [rad/s], or ``None`` (free).
        objective: time / energy weights.
        discretisation: N, method.
    """

    inertia_kgm2: Any
    q0_wxyz: Any
    qf_wxyz: Any
    torque_max_Nm: Any
    horizon: Horizon
    omega0_rad_s: Any = field(default_factory=lambda: np.zeros(3))
    omegaf_rad_s: Any = field(default_factory=lambda: np.zeros(3))
    objective: SlewObjective = field(default_factory=SlewObjective.minimum_time)
    discretisation: Discretisation = field(default_factory=Discretisation)

    def __post_init__(self) -> None:
        object.__setattr__(self, "inertia_kgm2",
                           _frozen(check_inertia(self.inertia_kgm2, "RigidSlewSpec.inertia_kgm2")))
        object.__setattr__(self, "q0_wxyz",
                           _frozen(check_unit_quaternion(self.q0_wxyz, "RigidSlewSpec.q0_wxyz")))
        object.__setattr__(self, "qf_wxyz",
                           _frozen(check_unit_quaternion(self.qf_wxyz, "RigidSlewSpec.qf_wxyz")))
        object.__setattr__(self, "torque_max_Nm",
                           _frozen(_per_axis(self.torque_max_Nm, "RigidSlewSpec.torque_max_Nm",
                                             "N m")))  # fmt: skip
        object.__setattr__(self, "omega0_rad_s",
                           _frozen(as_vector(self.omega0_rad_s, 3, "RigidSlewSpec.omega0_rad_s")))
        if self.omegaf_rad_s is not None:
            object.__setattr__(self, "omegaf_rad_s", _frozen(
                as_vector(self.omegaf_rad_s, 3, "RigidSlewSpec.omegaf_rad_s")))  # fmt: skip
        if not isinstance(self.horizon, Horizon):
            raise OcpDefinitionError("RigidSlewSpec.horizon must be a Horizon")
        if not isinstance(self.discretisation, Discretisation):
            raise OcpDefinitionError("RigidSlewSpec.discretisation must be a Discretisation")
        _check_objective_horizon(self.objective, self.horizon, "RigidSlewSpec")

    @property
    def rest_to_rest(self) -> bool:
        """Zero initial and final rates."""
        return bool(
            np.all(self.omega0_rad_s == 0.0)
            and self.omegaf_rad_s is not None
            and np.all(self.omegaf_rad_s == 0.0)
        )


def rigid_attitude_ode(inertia: Any) -> ca.Function:
    """``ode(x, u, p) -> xdot`` of ``x = [q, Om]``, ``u = tau`` (module docstring)."""
    J = check_inertia(inertia, "inertia")
    x = ca.SX.sym("x", 7)
    u = ca.SX.sym("u", 3)
    p = ca.SX.sym("p", 0)
    q, Om = x[0:4], x[4:7]
    Jd = ca.DM(J)
    dOm = ca.mtimes(ca.DM(np.linalg.inv(J)), ca.cross(ca.mtimes(Jd, Om), Om) + u)
    xdot = ca.vertcat(quat_kinematics(q, Om), dOm)
    return ca.Function("rigid_attitude_ode", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])


@dataclass(frozen=True, eq=False)
class SlewVerification:
    """A slew re-simulated with CVODES (sample-and-hold controls).

    Attributes:
        t, X: refined grid [s] and CVODES states.
        attitude_error_rad: rotation angle between ``q(T)`` and ``q_f``.
        rate_error_rad_s: ``|Om(T) - Om_f|`` (0 when the final rate is free).
        torque_margin: min of ``limit - |u|`` over the control components with bounds.
        node_deviation: max ``|x_CVODES - x_NLP|`` over the nodes (all components).
        extra: problem-specific margins (VSCMG: gimbal rate, rotor speed, singularity).
    """

    t: Arr
    X: Arr
    attitude_error_rad: float
    rate_error_rad_s: float
    torque_margin: float
    node_deviation: float
    extra: dict[str, float]


class RigidBodySlew:
    """Rigid-body slew: the NLP (built once; ``q0``, ``Om0``, ``qf``, ``Omf`` are parameters).

    Attributes:
        spec, ode, nlp, build_time; ``eigenaxis`` (rest-to-rest only) the eigenaxis
        bang-bang manoeuvre used as the minimum-time guess.
    """

    def __init__(self, spec: RigidSlewSpec, solver: SolverConfig | None = None) -> None:
        if not isinstance(spec, RigidSlewSpec):
            raise OcpDefinitionError(f"RigidBodySlew needs a RigidSlewSpec, got {type(spec)}")
        self.spec = spec
        self.ode = rigid_attitude_ode(spec.inertia_kgm2)
        self.eigenaxis: EigenaxisSlew | None = None
        if spec.rest_to_rest:
            self.eigenaxis = eigenaxis_slew(spec.q0_wxyz, spec.qf_wxyz, spec.inertia_kgm2,
                                            spec.torque_max_Nm)  # fmt: skip
        self.T_guess = self._horizon_guess()
        prob = OptimalControlProblem(
            self.ode, state_names=("qw", "qx", "qy", "qz", "Om_x", "Om_y", "Om_z"),
            control_names=("tau_x", "tau_y", "tau_z"), name="rigid_slew",
        )  # fmt: skip
        q0 = prob.parameter("q0", 4, default=spec.q0_wxyz)
        w0 = prob.parameter("omega0", 3, default=spec.omega0_rad_s)
        qf = prob.parameter("qf", 4, default=spec.qf_wxyz)
        prob.set_initial_state(ca.vertcat(q0, w0))
        spec.horizon.apply(prob, self.T_guess)
        tm = spec.torque_max_Nm
        prob.set_control_bounds(-tm, tm)
        prob.add_terminal_constraint("attitude", attitude_error(qf, prob.x[0:4]), 0.0, 0.0,
                                     scale=1e-2)  # fmt: skip
        if spec.omegaf_rad_s is not None:
            wf = prob.parameter("omegaf", 3, default=spec.omegaf_rad_s)
            prob.add_terminal_constraint("final_rate", prob.x[4:7] - wf, 0.0, 0.0, scale=1e-2)
        obj = spec.objective
        if obj.time_weight > 0.0:
            prob.add_minimum_time("time", weight=obj.time_weight)
        if obj.energy_weight > 0.0:
            prob.add_lagrange_term("energy", ca.sumsqr(prob.u / ca.DM(tm)),
                                   weight=obj.energy_weight)  # fmt: skip
        w_nom = self._rate_scale()
        prob.set_scaling(states=[1, 1, 1, 1, w_nom, w_nom, w_nom], controls=tm,
                         time=self.T_guess, cost=self.T_guess)  # fmt: skip
        self.problem = prob
        self.nlp: TranscribedOcp = spec.discretisation.transcription().transcribe(
            prob, solver if solver is not None else default_solver()
        )
        self.build_time = self.nlp.build_time

    def _horizon_guess(self) -> float:
        hz = self.spec.horizon
        if hz.fixed_s is not None:
            return hz.fixed_s
        if hz.guess_s is not None:
            return hz.guess_s
        if self.eigenaxis is not None:
            return self.eigenaxis.T
        return eigenaxis_slew(self.spec.q0_wxyz, self.spec.qf_wxyz, self.spec.inertia_kgm2,
                              self.spec.torque_max_Nm).T  # fmt: skip

    def _rate_scale(self) -> float:
        ax = self.eigenaxis
        if ax is not None:
            return max(ax.alpha * ax.T / 2.0, 1e-3)
        return max(float(np.linalg.norm(self.spec.omega0_rad_s)), 0.05)

    def guess(self, symmetry_breaking: float = 0.05) -> InitialGuess:
        """Eigenaxis bang-bang (rest-to-rest) or a SLERP at the horizon guess.

        The eigenaxis manoeuvre of a symmetric body about a symmetry axis is a stationary
        point of the minimum-time NLP (every off-axis perturbation has a mirror image), so
        IPOPT started exactly there stays there. The rest-to-rest guess therefore adds an
        off-axis torque ``symmetry_breaking * tau_max * sin(2 pi k t / T)`` (``k = 1, 2``
        on the two axes least aligned with the eigenaxis), clipped to the bounds.
        """
        if self.eigenaxis is None:
            return attitude_slerp_guess(self.spec.q0_wxyz, self.spec.qf_wxyz, self.T_guess)
        g = self.eigenaxis.guess
        if symmetry_breaking == 0.0 or g.controls is None:
            return g
        tm = self.spec.torque_max_Nm
        U = g.controls.copy()
        T = g.horizon
        off = np.argsort(np.abs(self.eigenaxis.axis))[:2]
        for k, i in enumerate(off):
            U[i] += symmetry_breaking * tm[i] * np.sin(2.0 * np.pi * (k + 1) * g.t / T)
        U = np.clip(U, -tm[:, None], tm[:, None])
        return InitialGuess(g.t, g.states, U)

    def solve(
        self,
        *,
        guess: InitialGuess | OcpResult | None = None,
        warm_start: OcpResult | None = None,
        parameters: dict[str, Any] | None = None,
        allow_failure: bool = False,
    ) -> OcpResult:
        """Solve (``parameters`` may override ``q0``, ``omega0``, ``qf``, ``omegaf``)."""
        if warm_start is not None:
            return self.nlp.solve(parameters, warm_start=warm_start, allow_failure=allow_failure)
        return self.nlp.solve(parameters, guess=guess if guess is not None else self.guess(),
                              allow_failure=allow_failure)  # fmt: skip

    def verify(self, result: OcpResult, per_interval: int = 10) -> SlewVerification:
        """Re-simulate with CVODES; terminal attitude/rate errors and torque margin."""
        t, X, _ = resimulate(self.ode, result.X[:, 0], result.T, result.U,
                             per_interval=per_interval)  # fmt: skip
        P = result.nlp._node_params(result.parameters, 0)
        pars = {p.name: P[i: i + p.size] for p, i in _offsets(result.nlp.problem)}
        qf = pars["qf"]
        rate_err = 0.0
        if "omegaf" in pars:
            rate_err = float(np.linalg.norm(X[4:7, -1] - pars["omegaf"]))
        idx = np.arange(result.nlp.N + 1) * per_interval
        tm = self.spec.torque_max_Nm
        return SlewVerification(
            t=t, X=X,
            attitude_error_rad=rotation_angle(X[0:4, -1], qf),
            rate_error_rad_s=rate_err,
            torque_margin=float(np.min(tm[:, None] - np.abs(result.U))),
            node_deviation=float(np.max(np.abs(X[:, idx] - result.X))),
            extra={},
        )  # fmt: skip


def _offsets(prob: OptimalControlProblem) -> list[tuple[Any, int]]:
    """``(parameter, offset in prob.p)`` pairs."""
    out, k = [], 0
    for par in prob.parameters:
        out.append((par, k))
        k += par.size
    return out


# =========================================================================== VSCMG
def _check_compact(sc: VscmgSpacecraft) -> None:
    if sc.mode is not VscmgMode.VSCMG or sc.attitude is not Attitude.QUATERNION:
        raise ModelParameterError(
            "the VSCMG slew needs VscmgMode.VSCMG and Attitude.QUATERNION (got "
            f"{sc.mode.value}, {sc.attitude.value})"
        )
    if sc.include_rotor_angles:
        raise ModelParameterError("the VSCMG slew needs include_rotor_angles=False")
    for i, unit in enumerate(sc.units):
        Jg = unit.gimbal_inertia
        if np.max(np.abs(Jg - np.diag(np.diag(Jg)))) > 1e-12 * np.max(np.abs(Jg)):
            raise ModelParameterError(
                f"VSCMG slew: units[{i}].gimbal_inertia must be diagonal in the gimbal frame "
                "(g, beta, g x beta) for the compact model"
            )
        if np.any(unit.gimbal_position != 0.0) or unit.rotor_offset != 0.0:
            raise ModelParameterError(
                f"VSCMG slew: units[{i}] has a mounting offset (gimbal_position or "
                "rotor_offset != 0), which the compact model does not include"
            )


def vscmg_servo_model(sc: VscmgSpacecraft) -> ca.Function:
    """Compact VSCMG dynamics driven by gimbal and rotor ACCELERATIONS (servo model).

    Inputs ``x = [q, Om, alpha, alpha', Omega]`` (``sc``'s state layout), ``u = [alpha''
    (n), Omega' (n)]`` [rad/s^2], ``p = tau_ext`` (3) [N m]; outputs ``xdot`` and the motor
    torques ``tau = [tau_gimbal (n), tau_rotor (n)]`` [N m] that produce them (friction of
    ``sc.friction`` included). From the Lagrangian of equations.md §7 with zero mounting
    offsets and a diagonal gimbal inertia (gimbal frame ``g, beta, t = g x beta``;
    ``G_g = J_gg + I_t``, ``G_s = J_gs + I_s``, ``G_t = J_gt + I_t``):

        H = J(alpha) Om + sum_i [G_g alpha'_i g_i + I_s Omega_i beta_i]
        J(alpha) = J_b + sum_i [G_g g g^T + G_s beta beta^T + G_t t t^T]
        d/dt H|body = H x Om + tau_ext                                   (thesis eq. 63)
        tau_g = G_g (g.Om' + alpha'') - (G_s - G_t)(beta.Om)(t.Om) - I_s Omega (t.Om)  (64)
        tau_r = I_s (beta.Om' + alpha' (t.Om) + Omega')                            (65)

    so ``J Om' = H x Om + tau_ext - sum_i [alpha' (G_s - G_t)(t beta^T + beta t^T) Om
    + G_g alpha'' g + I_s Omega' beta + I_s Omega alpha' t]``. Holding the accelerations
    (a gimbal-rate servo) instead of the torques removes the fast, lightly damped gimbal
    nutation (frequency ``~ I_s Omega / sqrt(G_g J)``, about 13 rad/s for the tests' array)
    that makes the torque-driven form stiff. :func:`vscmg_servo_model_full` builds the same
    map from the generic Euler-Poincare model (tested equal).
    """
    _check_compact(sc)
    n = sc.n
    x = ca.SX.sym("x", sc.nx)
    u = ca.SX.sym("u", 2 * n)
    p = ca.SX.sym("p", sc.np)
    q, Om = x[0:4], x[4:7]
    al, ald, Og = x[7 : 7 + n], x[7 + n : 7 + 2 * n], x[7 + 2 * n : 7 + 3 * n]
    add, Ogd = u[0:n], u[n : 2 * n]
    Jb = ca.DM(sc.hub_inertia)
    J = ca.SX(Jb)
    H = ca.mtimes(Jb, Om)
    rhs = ca.SX.zeros(3)
    units = []
    for i, unit in enumerate(sc.units):
        Jg = np.diag(unit.gimbal_inertia)
        Is, It = unit.rotor_spin_inertia, unit.rotor_transverse_inertia
        Gg, Gs, Gt = Jg[0] + It, Jg[1] + Is, Jg[2] + It
        g = ca.DM(unit.gimbal_axis)
        b = unit.spin_axis(al[i])
        t = ca.cross(g, b)
        bO, tO, gO = ca.dot(b, Om), ca.dot(t, Om), ca.dot(g, Om)
        J = J + Gg * ca.mtimes(g, g.T) + Gs * ca.mtimes(b, b.T) + Gt * ca.mtimes(t, t.T)
        H = H + Gg * gO * g + Gs * bO * b + Gt * tO * t + Gg * ald[i] * g + Is * Og[i] * b
        rhs = rhs - (ald[i] * (Gs - Gt) * (t * bO + b * tO) + Gg * add[i] * g
                     + Is * Ogd[i] * b + Is * Og[i] * ald[i] * t)  # fmt: skip
        units.append((Gg, Gs, Gt, Is, g, b, t, bO, tO))
    dOm = ca.solve(J, rhs + ca.cross(H, Om) + p[0:3])
    fr = sc.friction
    tau_g, tau_r = [], []
    for i, (Gg, Gs, Gt, Is, g, b, _t, bO, tO) in enumerate(units):
        tau_g.append(Gg * (ca.dot(g, dOm) + add[i]) - (Gs - Gt) * bO * tO - Is * Og[i] * tO
                     + fr.gimbal_torque(ald[i]))  # fmt: skip
        tau_r.append(Is * (ca.dot(b, dOm) + ald[i] * tO + Ogd[i]) + fr.rotor_torque(Og[i]))
    xdot = ca.vertcat(quat_kinematics(q, Om), dOm, ald, add, Ogd)
    tau = ca.vertcat(*tau_g, *tau_r)
    return ca.Function("vscmg_servo", [x, u, p], [xdot, tau], ["x", "u", "p"], ["xdot", "tau"])


def vscmg_servo_model_full(sc: VscmgSpacecraft) -> ca.Function:
    """:func:`vscmg_servo_model` from the generic Euler-Poincare model of ``sc``.

    ``M(alpha) v' = r(x) + B tau`` (thesis eqs. 63-69; the motor torques enter only the
    shape rows): with the shape accelerations ``s'' = u`` given, the hub rows give
    ``M_OO Om' = r_O - M_Os s''`` and the shape rows the torques
    ``tau = M_sO Om' + M_ss s'' - r_s``. Used to verify OCP solutions independently.
    """
    if sc.mode is not VscmgMode.VSCMG or sc.include_rotor_angles:
        raise ModelParameterError("vscmg_servo_model_full needs VscmgMode.VSCMG, no rotor angles")
    n = sc.n
    sysm = sc.system
    x = ca.SX.sym("x", sc.nx)
    u = ca.SX.sym("u", 2 * n)
    p = ca.SX.sym("p", sc.np)
    att = sc.attitude.size
    al = x[att + 3 : att + 3 + n]
    M = sysm.mass_matrix(ca.vertcat(al, ca.SX.zeros(n)), p)
    r = sysm.rhs(x, ca.SX.zeros(2 * n), p)
    dOm = ca.solve(M[0:3, 0:3], r[0:3] - ca.mtimes(M[0:3, 3:], u))
    tau = ca.mtimes(M[3:, 0:3], dOm) + ca.mtimes(M[3:, 3:], u) - r[3:]
    Om = x[att : att + 3]
    xdot = ca.vertcat(quat_kinematics(x[0:4], Om), dOm, x[att + 3 + n : att + 3 + 2 * n], u)
    return ca.Function("vscmg_servo_full", [x, u, p], [xdot, tau], ["x", "u", "p"],
                       ["xdot", "tau"])  # fmt: skip


def _rk4_step(ode: ca.Function, x: ca.SX, u: ca.SX, h: ca.SX) -> ca.SX:
    """One classic RK4 step of ``ode`` (empty parameter) from ``x`` over ``h``."""
    p = ca.DM.zeros(ode.numel_in(2))
    k1 = ode(x, u, p)
    k2 = ode(x + 0.5 * h * k1, u, p)
    k3 = ode(x + 0.5 * h * k2, u, p)
    k4 = ode(x + h * k3, u, p)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def _xdot_only(model: ca.Function) -> ca.Function:
    x, u, p = (ca.SX.sym(nm, model.size_in(i)) for i, nm in enumerate(("x", "u", "p")))
    return ca.Function("ode", [x, u, p], [model(x, u, p)[0]], ["x", "u", "p"], ["xdot"])


def vscmg_singularity_measure(sc: VscmgSpacecraft) -> ca.Function:
    """``m(alpha) = det(C C^T)``, ``C = [g_i x beta_i(alpha_i)]`` (3 x n unit columns).

    ``C`` holds the directions of the gimbal output torques (``-h_i alpha'_i t_i``); with
    unit columns ``m`` is scale-free: ``m = 0`` at a singular gimbal configuration, where no
    gimbal motion produces torque along some direction.
    """
    al = ca.SX.sym("alpha", sc.n)
    cols = [ca.cross(ca.DM(u.gimbal_axis), u.spin_axis(al[i])) for i, u in enumerate(sc.units)]
    C = ca.horzcat(*cols)
    return ca.Function("singularity_measure", [al], [ca.det(ca.mtimes(C, C.T))],
                       ["alpha"], ["m"])  # fmt: skip


@dataclass(frozen=True, eq=False)
class VscmgSlewSpec:
    """A rest-to-rest VSCMG slew (module docstring); attitudes hub body -> inertial.

    Attributes:
        spacecraft: the hub and its units (VSCMG mode, quaternion attitude, no offsets,
            diagonal gimbal inertias).
        q0_wxyz, qf_wxyz: initial / final hub attitude.
        rotor_speed0_rad_s: initial rotor speeds (one number or n) [rad/s].
        gimbal_rate_max_rad_s: ``|alpha'_i| <=`` this [rad/s].
        rotor_speed_bounds_rad_s: ``(min, max)`` of every rotor speed [rad/s].
        gimbal_torque_max_Nm, rotor_torque_max_Nm: motor torque bounds [N m].
        horizon: fixed or free.
        gimbal0_rad: initial gimbal angles (one number or n) [rad].
        gimbal_accel_max_rad_s2: servo limit on ``|alpha''|`` [rad/s^2].
        rotor_accel_max_rad_s2: servo limit on ``|Omega'|`` [rad/s^2].
        singularity_floor: lower bound on ``m(alpha)`` at the nodes, or ``None``.
        singularity_weight: weight ``w`` of ``int 1 / (m + 0.01) dt`` (0: none).
        objective: time / energy weights; the energy is the normalised effort of the
            motor torques and the servo accelerations,
            ``int [sum (tau / tau_max)^2 + sum (u / u_max)^2] dt`` [s].
        discretisation: N, method.
    """

    spacecraft: VscmgSpacecraft
    q0_wxyz: Any
    qf_wxyz: Any
    rotor_speed0_rad_s: Any
    gimbal_rate_max_rad_s: float
    rotor_speed_bounds_rad_s: tuple[float, float]
    gimbal_torque_max_Nm: float
    rotor_torque_max_Nm: float
    horizon: Horizon
    gimbal0_rad: Any = 0.0
    gimbal_accel_max_rad_s2: float = 10.0
    rotor_accel_max_rad_s2: float = 100.0
    singularity_floor: float | None = None
    singularity_weight: float = 0.0
    objective: SlewObjective = field(default_factory=SlewObjective.minimum_energy)
    discretisation: Discretisation = field(default_factory=lambda: Discretisation(N=30))

    def __post_init__(self) -> None:
        if not isinstance(self.spacecraft, VscmgSpacecraft):
            raise OcpDefinitionError("VscmgSlewSpec.spacecraft must be a VscmgSpacecraft")
        _check_compact(self.spacecraft)
        n = self.spacecraft.n
        object.__setattr__(self, "q0_wxyz",
                           _frozen(check_unit_quaternion(self.q0_wxyz, "VscmgSlewSpec.q0_wxyz")))
        object.__setattr__(self, "qf_wxyz",
                           _frozen(check_unit_quaternion(self.qf_wxyz, "VscmgSlewSpec.qf_wxyz")))
        w0 = np.broadcast_to(np.asarray(self.rotor_speed0_rad_s, dtype=float), (n,))
        a0 = np.broadcast_to(np.asarray(self.gimbal0_rad, dtype=float), (n,))
        object.__setattr__(self, "rotor_speed0_rad_s",
                           _frozen(as_vector(w0, n, "VscmgSlewSpec.rotor_speed0_rad_s")))
        object.__setattr__(self, "gimbal0_rad",
                           _frozen(as_vector(a0, n, "VscmgSlewSpec.gimbal0_rad")))
        for name, unit in (("gimbal_rate_max_rad_s", "rad/s"), ("gimbal_torque_max_Nm", "N m"),
                           ("rotor_torque_max_Nm", "N m"), ("gimbal_accel_max_rad_s2", "rad/s^2"),
                           ("rotor_accel_max_rad_s2", "rad/s^2")):  # fmt: skip
            val = _per_axis(getattr(self, name), f"VscmgSlewSpec.{name}", unit, 1)[0]
            object.__setattr__(self, name, float(val))
        lo, hi = (float(v) for v in self.rotor_speed_bounds_rad_s)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise OcpDefinitionError(
                f"VscmgSlewSpec.rotor_speed_bounds_rad_s = {self.rotor_speed_bounds_rad_s!r} "
                "is invalid: need finite min < max [rad/s]"
            )
        if np.any(w0 < lo) or np.any(w0 > hi):
            raise OcpDefinitionError(
                f"VscmgSlewSpec.rotor_speed0_rad_s = {w0.tolist()} is outside "
                f"rotor_speed_bounds_rad_s = ({lo:g}, {hi:g})"
            )
        object.__setattr__(self, "rotor_speed_bounds_rad_s", (lo, hi))
        if self.singularity_floor is not None:
            f = float(self.singularity_floor)
            if not math.isfinite(f) or f < 0.0:
                raise OcpDefinitionError(
                    f"VscmgSlewSpec.singularity_floor = {self.singularity_floor!r} must be >= 0"
                )
            object.__setattr__(self, "singularity_floor", f)
        sw = float(self.singularity_weight)
        if not math.isfinite(sw) or sw < 0.0:
            raise OcpDefinitionError(
                f"VscmgSlewSpec.singularity_weight = {self.singularity_weight!r} must be >= 0"
            )
        object.__setattr__(self, "singularity_weight", sw)
        if not isinstance(self.horizon, Horizon):
            raise OcpDefinitionError("VscmgSlewSpec.horizon must be a Horizon")
        _check_objective_horizon(self.objective, self.horizon, "VscmgSlewSpec")


class VscmgSlew:
    """VSCMG slew: NLP built once (``x0`` and ``qf`` are parameters), solve, verify.

    The NLP's controls are the servo accelerations ``[alpha'', Omega']``
    (:func:`vscmg_servo_model`); the motor torques are path constraints
    ``motor_torques`` (``|tau| <= tau_max`` at each interval's start) and
    ``motor_torques_end`` (at its end, state predicted by one RK4 step), since the torque
    depends on the state. Gimbal rates and rotor speeds are state
    bounds; with piecewise-constant accelerations they are piecewise linear, so the node
    bounds hold between the nodes too.
    """

    def __init__(self, spec: VscmgSlewSpec, solver: SolverConfig | None = None) -> None:
        if not isinstance(spec, VscmgSlewSpec):
            raise OcpDefinitionError(f"VscmgSlew needs a VscmgSlewSpec, got {type(spec)}")
        self.spec = spec
        sc = spec.spacecraft
        n = sc.n
        self.n = n
        self.model = vscmg_servo_model(sc)
        self.ode = _xdot_only(self.model)
        self.measure = vscmg_singularity_measure(sc)
        self.T_guess = self._horizon_guess()
        controls = tuple(f"alpha_ddot{i}" for i in range(n)) + tuple(
            f"Omega_dot{i}" for i in range(n))  # fmt: skip
        prob = OptimalControlProblem(self.ode, control_names=controls, name="vscmg_slew")
        x0 = prob.parameter("x0", sc.nx, default=self.initial_state())
        qf = prob.parameter("qf", 4, default=spec.qf_wxyz)
        prob.set_initial_state(x0)
        prob.set_ode_parameter(np.zeros(sc.np))
        spec.horizon.apply(prob, self.T_guess)
        lo, hi = spec.rotor_speed_bounds_rad_s
        gr = spec.gimbal_rate_max_rad_s
        lb = np.concatenate([np.full(7 + n, -np.inf), np.full(n, -gr), np.full(n, lo)])
        ub = np.concatenate([np.full(7 + n, np.inf), np.full(n, gr), np.full(n, hi)])
        prob.set_state_bounds(lb, ub)
        amax = np.concatenate([np.full(n, spec.gimbal_accel_max_rad_s2),
                               np.full(n, spec.rotor_accel_max_rad_s2)])  # fmt: skip
        prob.set_control_bounds(-amax, amax)
        self.torque_max = np.concatenate([np.full(n, spec.gimbal_torque_max_Nm),
                                          np.full(n, spec.rotor_torque_max_Nm)])  # fmt: skip
        tau = self.model(prob.x, prob.u, ca.DM.zeros(sc.np))[1]
        prob.add_path_constraint("motor_torques", tau / ca.DM(self.torque_max), -1.0, 1.0)
        # the torque depends on the state, which moves inside an interval: bound it at the
        # interval's end too (state predicted by one RK4 step over h = T / N)
        x_end = _rk4_step(self.ode, prob.x, prob.u, prob.T / spec.discretisation.N)
        tau_end = self.model(x_end, prob.u, ca.DM.zeros(sc.np))[1]
        prob.add_path_constraint("motor_torques_end", tau_end / ca.DM(self.torque_max),
                                 -1.0, 1.0)  # fmt: skip
        prob.add_terminal_constraint("attitude", attitude_error(qf, prob.x[0:4]), 0.0, 0.0,
                                     scale=1e-2)  # fmt: skip
        prob.add_terminal_constraint("hub_rest", prob.x[4:7], 0.0, 0.0, scale=1e-2)
        prob.add_terminal_constraint("gimbals_rest", prob.x[7 + n : 7 + 2 * n], 0.0, 0.0,
                                     scale=1e-2)  # fmt: skip
        m = self.measure(prob.x[7 : 7 + n])
        if spec.singularity_floor is not None:
            prob.add_path_constraint("singularity", m, lb=spec.singularity_floor)
        obj = spec.objective
        if obj.time_weight > 0.0:
            prob.add_minimum_time("time", weight=obj.time_weight)
        if obj.energy_weight > 0.0:
            effort = ca.sumsqr(tau / ca.DM(self.torque_max)) + ca.sumsqr(prob.u / ca.DM(amax))
            prob.add_lagrange_term("energy", effort, weight=obj.energy_weight)
        if spec.singularity_weight > 0.0:
            prob.add_lagrange_term("singularity_penalty", 1.0 / (m + 0.01),
                                   weight=spec.singularity_weight)  # fmt: skip
        w_rot = max(abs(lo), abs(hi))
        xs = np.concatenate([np.ones(4), np.full(3, 0.05), np.ones(n), np.full(n, gr),
                             np.full(n, w_rot)])  # fmt: skip
        prob.set_scaling(states=xs, controls=amax / 10.0, time=self.T_guess, cost=self.T_guess)
        self.problem = prob
        self.nlp: TranscribedOcp = spec.discretisation.transcription().transcribe(
            prob, solver if solver is not None else default_solver()
        )
        self.build_time = self.nlp.build_time

    def initial_state(self) -> Arr:
        """``[q0, 0, alpha0, 0, Omega0]``."""
        s = self.spec
        return np.concatenate([s.q0_wxyz, np.zeros(3), s.gimbal0_rad, np.zeros(self.n),
                               s.rotor_speed0_rad_s])  # fmt: skip

    def _horizon_guess(self) -> float:
        hz = self.spec.horizon
        if hz.fixed_s is not None:
            return hz.fixed_s
        if hz.guess_s is not None:
            return hz.guess_s
        return 0.5 * (float(hz.lower_s) + float(hz.upper_s))  # type: ignore[arg-type]

    def guess(self) -> InitialGuess:
        """Hub attitude SLERP (smoothstep), gimbals and rotor speeds held."""
        s = self.spec
        T = self.T_guess
        t = np.linspace(0.0, T, 101)
        Q = slerp(s.q0_wxyz, s.qf_wxyz, smoothstep(t / T))
        X = np.repeat(self.initial_state()[:, None], t.size, axis=1)
        X[0:4] = Q.T
        return InitialGuess(t, X)

    def solve(
        self,
        *,
        guess: InitialGuess | OcpResult | None = None,
        warm_start: OcpResult | None = None,
        parameters: dict[str, Any] | None = None,
        allow_failure: bool = False,
    ) -> OcpResult:
        """Solve (``parameters`` may override ``x0`` and ``qf``)."""
        if warm_start is not None:
            return self.nlp.solve(parameters, warm_start=warm_start, allow_failure=allow_failure)
        return self.nlp.solve(parameters, guess=guess if guess is not None else self.guess(),
                              allow_failure=allow_failure)  # fmt: skip

    def verify(self, result: OcpResult, per_interval: int = 10) -> SlewVerification:
        """Re-simulate with CVODES through the FULL Euler-Poincare model.

        The accelerations are held per interval; the motor torques follow from
        :func:`vscmg_servo_model_full` (the generic model, not the NLP's compact one).
        ``torque_margin`` is ``min(tau_max - |tau|)`` on the refined grid [N m];
        ``extra``: ``gimbal_rate_margin`` [rad/s], ``rotor_speed_margin`` [rad/s],
        ``singularity_min`` (min of ``m`` on the refined grid), ``momentum_drift``
        (max ``|R Pi - R0 Pi0|`` [N m s]: zero without external moment, thesis eq. 66),
        ``hub_rate_error`` [rad/s], ``gimbal_rate_error`` [rad/s] at ``T``.
        """
        s, n = self.spec, self.n
        sc = s.spacecraft
        p = np.zeros(sc.np)
        full = vscmg_servo_model_full(sc)
        t, X, Uf = resimulate(_xdot_only(full), result.X[:, 0], result.T, result.U, p=p,
                              per_interval=per_interval)  # fmt: skip
        Pv = result.nlp._node_params(result.parameters, 0)
        qf = Pv[sc.nx : sc.nx + 4]
        idx = np.arange(result.nlp.N + 1) * per_interval
        lo, hi = s.rotor_speed_bounds_rad_s
        ald, Og = X[7 + n : 7 + 2 * n], X[7 + 2 * n :]
        ms = np.array([float(self.measure(X[7 : 7 + n, k])) for k in range(X.shape[1])])
        mom = sc.momenta
        H = np.array([np.asarray(mom(X[:, k], p)[1], dtype=float).reshape(3)
                      for k in range(X.shape[1])])  # fmt: skip
        taus = np.array([np.asarray(full(X[:, k], Uf[:, min(k, Uf.shape[1] - 1)], p)[1],
                                    dtype=float).reshape(-1) for k in range(X.shape[1])])
        extra = {
            "gimbal_rate_margin": float(s.gimbal_rate_max_rad_s - np.max(np.abs(ald))),
            "rotor_speed_margin": float(min(np.min(Og - lo), np.min(hi - Og))),
            "singularity_min": float(np.min(ms)),
            "momentum_drift": float(np.max(np.linalg.norm(H - H[0], axis=1))),
            "hub_rate_error": float(np.linalg.norm(X[4:7, -1])),
            "gimbal_rate_error": float(np.max(np.abs(ald[:, -1]))),
        }
        return SlewVerification(
            t=t, X=X,
            attitude_error_rad=rotation_angle(X[0:4, -1], qf),
            rate_error_rad_s=float(np.linalg.norm(X[4:7, -1])),
            torque_margin=float(np.min(self.torque_max[None, :] - np.abs(taus))),
            node_deviation=float(np.max(np.abs(X[:, idx] - result.X))),
            extra=extra,
        )  # fmt: skip


__all__ = [
    "RigidBodySlew",
    "RigidSlewSpec",
    "SlewObjective",
    "SlewVerification",
    "VscmgSlew",
    "VscmgSlewSpec",
    "attitude_error",
    "rigid_attitude_ode",
    "rotation_angle",
    "vscmg_servo_model",
    "vscmg_servo_model_full",
    "vscmg_singularity_measure",
]
