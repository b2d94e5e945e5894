"""VSCMG slew (:class:`VscmgSlew`): a hub with ``n`` VSCMG units (a 4-unit pyramid in the
tests), rest to rest.

State ``[q, Om, alpha (n), alpha' (n), Omega (n)]`` (``Omega = gamma'`` rotor speeds
[rad/s]), motor torques ``[tau_gimbal (n), tau_rotor (n)]`` [N m] bounded; gimbal-rate and
rotor-speed bounds, and a singularity measure ``m(alpha) = det(C C^T)``,
``C = [t_1 .. t_n]``, ``t_i = g_i x beta_i(alpha_i)`` (the unit output-torque directions of
the gimbals; ``m = 0`` at a CMG singularity) kept above a floor (constraint) and/or rewarded
(cost ``w int 1 / (m + eps) dt``). The NLP uses the compact dynamics of
:mod:`ocp.problems.slew.vscmg_model`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from dynamics.hints import Arr, frozen_array
from dynamics.integrators import RKMethod, explicit_rk_step
from dynamics.validation import as_vector, check_unit_quaternion
from dynamics.vscmg import VscmgSpacecraft
from ocp.errors import InfeasibleSpecError, OcpDefinitionError
from ocp.initial_guess import InitialGuess
from ocp.problem import OptimalControlProblem
from ocp.problems._common import Discretisation, Horizon, check_speed_range
from ocp.problems.bounds import HORIZON_MARGIN, horizon_window, rate_capped_minimum_time_s
from ocp.problems.guesses import slerp, smoothstep
from ocp.problems.slew.common import (
    SlewObjective,
    SlewProblem,
    SlewVerification,
    attitude_error,
    per_axis_bound,
    rotation_angle,
)
from ocp.problems.slew.vscmg_model import (
    check_compact,
    vscmg_servo_model,
    vscmg_servo_model_full,
    vscmg_singularity_measure,
    xdot_only,
)
from ocp.result import OcpResult
from ocp.solvers import SolverConfig

__all__ = ["VscmgSlew", "VscmgSlewSpec", "check_vscmg_slew"]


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
        truth_spacecraft: the model :meth:`VscmgSlew.verify` re-simulates (``None``: the
            NLP's ``spacecraft``): the same units with their mounting offsets (rotor offset
            ``ell``, gimbal positions) and friction, which the compact NLP model omits; same
            number of units, VSCMG mode, quaternion attitude.
        midpoint_checks: also bound the motor torques at each interval's midpoint (state
            predicted by an RK4 half step) and the singularity measure at the midpoint
            gimbal angles ``alpha + h/2 alpha' + h^2/8 alpha''`` (exact: the accelerations
            are held), so that the limits hold between the nodes too.
        limit_backoff: fraction ``b`` in ``[0, 0.5)`` by which the NLP tightens its motor
            torque limits (``(1 - b) tau_max``) and raises its singularity floor
            (``(1 + b) floor``), so that the state-dependent torques and ``m(alpha)``, which
            the NLP sees only at the nodes (and midpoints), keep the true limits between
            them; :meth:`VscmgSlew.verify` measures against the true limits.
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
    truth_spacecraft: VscmgSpacecraft | None = None
    midpoint_checks: bool = False
    limit_backoff: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.spacecraft, VscmgSpacecraft):
            raise OcpDefinitionError("VscmgSlewSpec.spacecraft must be a VscmgSpacecraft")
        check_compact(self.spacecraft)
        truth = self.truth_spacecraft
        if truth is not None and not (
            isinstance(truth, VscmgSpacecraft) and truth.n == self.spacecraft.n
            and truth.mode is self.spacecraft.mode and truth.attitude is self.spacecraft.attitude
            and not truth.include_rotor_angles
        ):  # fmt: skip
            raise OcpDefinitionError(
                "VscmgSlewSpec.truth_spacecraft must be a VscmgSpacecraft with the same number "
                f"of units ({self.spacecraft.n}), VSCMG mode, quaternion attitude and no rotor "
                "angles (the state layout of the NLP); give None to verify with the NLP's model"
            )
        n = self.spacecraft.n
        w0 = np.broadcast_to(np.asarray(self.rotor_speed0_rad_s, dtype=float), (n,))
        a0 = np.broadcast_to(np.asarray(self.gimbal0_rad, dtype=float), (n,))
        checked = {
            "q0_wxyz": check_unit_quaternion(self.q0_wxyz, "VscmgSlewSpec.q0_wxyz"),
            "qf_wxyz": check_unit_quaternion(self.qf_wxyz, "VscmgSlewSpec.qf_wxyz"),
            "rotor_speed0_rad_s": as_vector(w0, n, "VscmgSlewSpec.rotor_speed0_rad_s"),
            "gimbal0_rad": as_vector(a0, n, "VscmgSlewSpec.gimbal0_rad"),
        }
        for name, value in checked.items():
            object.__setattr__(self, name, frozen_array(value))
        for name, unit in (("gimbal_rate_max_rad_s", "rad/s"), ("gimbal_torque_max_Nm", "N m"),
                           ("rotor_torque_max_Nm", "N m"), ("gimbal_accel_max_rad_s2", "rad/s^2"),
                           ("rotor_accel_max_rad_s2", "rad/s^2")):  # fmt: skip
            val = per_axis_bound(getattr(self, name), f"VscmgSlewSpec.{name}", unit, 1)[0]
            object.__setattr__(self, name, float(val))
        speeds = check_speed_range(self.rotor_speed_bounds_rad_s, w0, "VscmgSlewSpec",
                                   "rotor_speed_bounds_rad_s", "rotor_speed0_rad_s")
        object.__setattr__(self, "rotor_speed_bounds_rad_s", speeds)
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
        b = float(self.limit_backoff)
        if not (math.isfinite(b) and 0.0 <= b < 0.5):
            raise OcpDefinitionError(
                f"VscmgSlewSpec.limit_backoff = {self.limit_backoff!r} is invalid: give a "
                "fraction in [0, 0.5) (0: the NLP enforces the limits themselves)"
            )
        object.__setattr__(self, "limit_backoff", b)
        if not isinstance(self.horizon, Horizon):
            raise OcpDefinitionError("VscmgSlewSpec.horizon must be a Horizon")
        self.objective.check_horizon(self.horizon, "VscmgSlewSpec")



def check_vscmg_slew(spec: VscmgSlewSpec) -> None:
    """Refuse, before any build, a VSCMG slew whose horizon bound is shorter than the
    cluster can turn the hub through the requested angle, with
    :class:`~ocp.errors.InfeasibleSpecError` naming the bound.

    The units' momentum ``h`` is the only thing that turns the hub (no external torque), so
    with ``J`` the locked inertia, ``J Om + h = H`` is conserved (rest start:
    ``H = h_0``) and ``|Om| <= (|h_0| + h_max) / l_min`` (``l_min`` the smallest principal
    moment of the hub, a lower bound of the locked one); the kinetic energy changes only by
    ``-Om . h'`` (the change of the locked inertia with the gimbal angles neglected), so
    ``|Om(t)| <= tau_max t / l_min`` from rest, and backwards from the final rest. Per unit
    ``i`` (spin inertia ``J_s``, largest gimbal-frame inertia ``J_g``; the spec's bounds on
    the gimbal rate, the rotor speed and the servo accelerations):

        h_max   = sum_i J_s,i Omega_max + J_g,i alpha'_max
        tau_max = sum_i J_s,i (Omega'_max + Omega_max alpha'_max) + J_g,i alpha''_max

    and the minimum time is the bang-coast-bang eigenaxis bound of
    :func:`ocp.problems.bounds.rate_capped_minimum_time_s`, refused when the horizon's
    upper bound (with :data:`~ocp.problems.bounds.HORIZON_MARGIN`) is below it."""
    sc = spec.spacecraft
    angle = rotation_angle(np.asarray(spec.q0_wxyz, dtype=float),
                           np.asarray(spec.qf_wxyz, dtype=float))  # fmt: skip
    w_max = max(abs(v) for v in spec.rotor_speed_bounds_rad_s)
    js = np.array([u.rotor_spin_inertia for u in sc.units], dtype=float)
    jg = np.array([float(np.max(np.linalg.eigvalsh(u.gimbal_inertia))) for u in sc.units])
    rate, acc = spec.gimbal_rate_max_rad_s, spec.gimbal_accel_max_rad_s2
    h_max = float(np.sum(js * w_max + jg * rate))
    h0 = float(np.sum(js * np.abs(np.asarray(spec.rotor_speed0_rad_s, dtype=float))))
    tau = float(np.sum(js * (spec.rotor_accel_max_rad_s2 + w_max * rate) + jg * acc))
    l_min = float(np.min(np.linalg.eigvalsh(np.asarray(sc.hub_inertia, dtype=float))))
    omega_max = (h0 + h_max) / l_min
    t_min = rate_capped_minimum_time_s(angle, tau / l_min, omega_max)
    _, upper = horizon_window(spec.horizon)
    if upper * (1.0 + HORIZON_MARGIN) >= t_min:
        return
    key = "horizon fixed_s" if spec.horizon.fixed_s is not None else "horizon upper_s"
    raise InfeasibleSpecError(
        f"VscmgSlewSpec {key} = {upper:g} s is shorter than the minimum slew time: a "
        f"rotation of {math.degrees(angle):.4g} deg with the cluster's torque at most "
        f"{tau:.3g} N m and momentum at most {h0 + h_max:.3g} N m s (|h_0| + h_max) on the "
        f"softest hub axis ({l_min:.4g} kg m^2: {tau / l_min:.3g} rad/s^2, rate cap "
        f"{omega_max:.3g} rad/s) takes at least {t_min:.4g} s (bang-coast-bang, Wie 2008 "
        f"sec. 7.3); raise {key} above {t_min:.4g} s, or the rotor speed, gimbal rate or "
        "servo acceleration bounds",
        keys=(key, "qf_wxyz", "rotor_speed_bounds_rad_s", "gimbal_rate_max_rad_s",
              "rotor_accel_max_rad_s2"),
    )  # fmt: skip


class VscmgSlew(SlewProblem):
    """VSCMG slew: NLP built once (``x0`` and ``qf`` are parameters that :meth:`solve` may
    override by name), solve, verify.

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
        check_vscmg_slew(spec)  # before anything is built
        self.spec = spec
        sc = spec.spacecraft
        n = sc.n
        self.n = n
        self.model = vscmg_servo_model(sc)
        self.ode = xdot_only(self.model)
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
        kb = 1.0 - spec.limit_backoff
        prob.add_path_constraint("motor_torques", tau / ca.DM(self.torque_max), -kb, kb)
        # the torque depends on the state, which moves inside an interval: bound it at the
        # interval's end too (state predicted by one RK4 step over h = T / N)
        p0 = ca.DM.zeros(sc.np)
        x_end = explicit_rk_step(lambda y: self.ode(y, prob.u, p0), prob.x,
                                 prob.T / spec.discretisation.N, RKMethod.RK4.tableau)
        tau_end = self.model(x_end, prob.u, ca.DM.zeros(sc.np))[1]
        prob.add_path_constraint("motor_torques_end", tau_end / ca.DM(self.torque_max),
                                 -kb, kb)  # fmt: skip
        h = prob.T / spec.discretisation.N
        if spec.midpoint_checks:
            x_mid = explicit_rk_step(lambda y: self.ode(y, prob.u, p0), prob.x, h / 2.0,
                                     RKMethod.RK4.tableau)  # fmt: skip
            tau_mid = self.model(x_mid, prob.u, ca.DM.zeros(sc.np))[1]
            prob.add_path_constraint("motor_torques_mid", tau_mid / ca.DM(self.torque_max),
                                     -kb, kb)  # fmt: skip
        prob.add_terminal_constraint("attitude", attitude_error(qf, prob.x[0:4]), 0.0, 0.0,
                                     scale=1e-2)  # fmt: skip
        prob.add_terminal_constraint("hub_rest", prob.x[4:7], 0.0, 0.0, scale=1e-2)
        prob.add_terminal_constraint("gimbals_rest", prob.x[7 + n : 7 + 2 * n], 0.0, 0.0,
                                     scale=1e-2)  # fmt: skip
        m = self.measure(prob.x[7 : 7 + n])
        if spec.singularity_floor is not None:
            floor = (1.0 + spec.limit_backoff) * spec.singularity_floor
            prob.add_path_constraint("singularity", m, lb=floor)
            if spec.midpoint_checks:
                al = prob.x[7 : 7 + n]
                al_mid = al + h / 2.0 * prob.x[7 + n : 7 + 2 * n] + h**2 / 8.0 * prob.u[0:n]
                prob.add_path_constraint("singularity_mid", self.measure(al_mid),
                                         lb=floor)  # fmt: skip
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
        self._transcribe(prob, spec.discretisation, solver)

    def initial_state(self) -> Arr:
        """``[q0, 0, alpha0, 0, Omega0]``."""
        s = self.spec
        return np.concatenate([s.q0_wxyz, np.zeros(3), s.gimbal0_rad, np.zeros(self.n),
                               s.rotor_speed0_rad_s])  # fmt: skip

    def _horizon_guess(self) -> float:
        hz = self.spec.horizon
        given = self._horizon_guess_of(hz)
        if given is not None:
            return given
        return 0.5 * (float(hz.lower_s) + float(hz.upper_s))  # type: ignore[arg-type]

    def guess(self) -> InitialGuess:
        """Hub attitude SLERP (smoothstep), gimbals and rotor speeds held."""
        s = self.spec
        T = self.T_guess
        t = np.linspace(0.0, T, 101)
        Q = slerp(s.q0_wxyz, s.qf_wxyz, smoothstep(t / T))
        X = np.repeat(self.initial_state()[None, :], t.size, axis=0)
        X[:, 0:4] = Q
        return InitialGuess(t, X)

    def verify(self, result: OcpResult, per_interval: int = 10, *,
               t_nodes: Arr | None = None) -> SlewVerification:  # fmt: skip
        """Re-simulate with CVODES through the FULL Euler-Poincare model (of
        ``spec.truth_spacecraft`` when given: rotor offsets, gimbal positions, friction);
        ``t_nodes``: the node times [s] of a refined mesh (``None``: uniform).

        The accelerations are held per interval; the motor torques follow from
        :func:`vscmg_servo_model_full` (the generic model, not the NLP's compact one).
        ``torque_margin`` is ``min(tau_max - |tau|)`` on the refined grid [N m];
        ``extra``: ``gimbal_rate_margin`` [rad/s], ``rotor_speed_margin`` [rad/s],
        ``singularity_min`` (min of ``m`` on the refined grid), ``momentum_drift``
        (max ``|R Pi - R0 Pi0|`` [N m s]: zero without external moment, thesis eq. 66),
        ``hub_rate_error`` [rad/s], ``gimbal_rate_error`` [rad/s] at ``T``.
        """
        s, n = self.spec, self.n
        sc = s.truth_spacecraft if s.truth_spacecraft is not None else s.spacecraft
        p = np.zeros(sc.np)
        full = vscmg_servo_model_full(sc)
        sim = self.resimulate(xdot_only(full), result, per_interval, p, t_nodes)
        X, Uf = sim.X, sim.U
        lo, hi = s.rotor_speed_bounds_rad_s
        ald, Og = X[:, 7 + n : 7 + 2 * n], X[:, 7 + 2 * n :]
        ms = np.array([float(self.measure(xk[7 : 7 + n])) for xk in X])
        mom = sc.momenta
        H = np.array([np.asarray(mom(xk, p)[1], dtype=float).reshape(3) for xk in X])
        taus = np.array([np.asarray(full(xk, Uf[min(k, Uf.shape[0] - 1)], p)[1],
                                    dtype=float).reshape(-1) for k, xk in enumerate(X)])
        extra = {
            "gimbal_rate_margin": float(s.gimbal_rate_max_rad_s - np.max(np.abs(ald))),
            "rotor_speed_margin": float(min(np.min(Og - lo), np.min(hi - Og))),
            "singularity_min": float(np.min(ms)),
            "momentum_drift": float(np.max(np.linalg.norm(H - H[0], axis=1))),
            "hub_rate_error": float(np.linalg.norm(X[-1, 4:7])),
            "gimbal_rate_error": float(np.max(np.abs(ald[-1]))),
        }
        return SlewVerification(
            t=sim.t, X=X,
            attitude_error_rad=sim.attitude_error_rad(),
            rate_error_rad_s=float(np.linalg.norm(X[-1, 4:7])),
            torque_margin=float(np.min(self.torque_max[None, :] - np.abs(taus))),
            node_deviation=sim.node_deviation,
            extra=extra,
        )  # fmt: skip
