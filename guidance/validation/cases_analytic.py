"""Cases checked against closed forms and conservation laws (no Basilisk needed).

- ``cw_linearization``: Clohessy-Wiltshire STM (equations.md §4) against the exact
  nonlinear relative motion: CW is the linearisation at the origin (Jacobians equal) and
  its one-orbit error grows as the square of the separation;
- ``cw_min_energy``: the Gramian minimum-energy transfer ``u*(t) = B^T Phi(T-t)^T W^-1 d``
  reproduced by integrating the dynamics with the costate ODE ``p' = -A^T p`` (Pontryagin):
  it reaches ``xf`` and costs ``J* = d^T W^-1 d``;
- ``axisymmetric_nutation``: torque-free axisymmetric body against the closed-form
  nutation ``Om = (Om_t cos(lam t + phi0), Om_t sin(lam t + phi0), Om_3)``,
  ``lam = (I3 - I1)/I1 Om_3``, and attitude ``R(t) = exp(t |H|/I1 h_N^) R0 exp(-lam t e3^)``;
- ``conservation``: energy and angular momentum of the rigid-body models over time.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
from scipy.spatial.transform import Rotation

from dynamics.cw import ClohessyWiltshire
from dynamics.gravity import EARTH, GravityModel
from dynamics.hints import Arr
from dynamics.orbits import elements_to_cartesian, orbital_period
from dynamics.quaternion import quat_to_rot, rot_to_quat
from dynamics.relative_nonlinear import CircularRelativeMotion
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams
from guidance.validation.conventions import attitude_error_angle, quat_from_sigma_bn
from guidance.validation.propagation import DEFAULT_ABSTOL, DEFAULT_RELTOL, propagate_adams
from guidance.validation.registry import Case, CaseResult, Comparison, Series, register
from guidance.validation.setups import GG_INERTIA, LEO, TUMBLE_INERTIA, fmt_mat, fmt_vec

__all__ = [
    "axisymmetric_closed_form",
    "case_axisymmetric_nutation",
    "case_conservation",
    "case_cw_linearization",
    "case_cw_min_energy",
]

_PROJECT = f"CVODES Adams, reltol {DEFAULT_RELTOL:g}, abstol {DEFAULT_ABSTOL:g}"


# --------------------------------------------------------------------------- CW


def case_cw_linearization(quick: bool = False) -> CaseResult:
    """CW vs exact nonlinear relative motion about a circular orbit: error ~ separation^2."""
    a = LEO.a
    nl = CircularRelativeMotion(a, EARTH.mu)
    cw = ClohessyWiltshire.from_radius(a, EARTH.mu)
    n = cw.n
    T = cw.period
    t = np.linspace(0.0, T, 61 if quick else 241)
    direction = np.array([0.6, -0.8, 0.3, 0.2 * n, -0.5 * n, 0.1 * n])
    scales = np.array([1.0, 10.0, 100.0, 1000.0])
    ode = nl.ode()
    errs = []
    for rho in scales:
        x0 = rho * direction
        X = propagate_adams(ode, x0, t)
        lin = np.array([cw.stm(tk) @ x0 for tk in t])
        errs.append(float(np.max(np.linalg.norm(X[:, :3] - lin[:, :3], axis=1))))
    e = np.array(errs)
    slope = float(np.polyfit(np.log(scales), np.log(e), 1)[0])
    coef = float(np.max(e * a / scales**2))
    # Linearisation: Jacobian of the nonlinear ODE at the origin equals CW's A.
    xs = ca.SX.sym("x", 6)
    jac = ca.Function(
        "cw_jacobian", [xs], [ca.jacobian(ode(xs, ca.DM.zeros(3), ca.DM.zeros(0)), xs)]
    )
    A_nl = np.asarray(jac(np.zeros(6)), dtype=float)
    jac_err = float(np.max(np.abs(A_nl - cw.A)) / n**2)
    comps = [
        Comparison(
            "Jacobian of the nonlinear ODE at 0 vs CW A, max entry / n^2",
            "-",
            jac_err,
            1e-9,
            "CW is by definition the linearisation; entries are O(n^2) = 1.3e-6 s^-2 built "
            "from mu / r^3 differences, so relative round-off ~1e-10 of n^2 is expected",
        ),
        Comparison(
            "order p of the one-orbit CW error e(rho) ~ rho^p, |p - 2|",
            "-",
            abs(slope - 2.0),
            1e-3,
            "the neglected terms are quadratic in rho/a; the cubic ones shift the fitted "
            "order by ~rho/a = 1.5e-4 at 1 km; the integrator floor (~1e-8 m) is far below "
            "e(1 m) = 1.5e-5 m",
            series=Series(
                scales,
                e,
                "initial separation scale rho [m]",
                "max |r_nl - r_CW| over one orbit [m]",
                log_x=True,
                show_tolerance=False,
                reference_y=180.0 * scales**2 / a,
                reference_label="bound 180 rho^2 / a",
            ),
        ),
        Comparison(
            "normalised coefficient max e(rho) a / rho^2 over one orbit",
            "-",
            coef,
            180.0,
            "second-order accelerations are ~3 n^2 rho^2 / a; a constant along-track "
            "acceleration f drifts (3/2) f t^2, i.e. (3/2)(2 pi)^2 f / n^2 after one period: "
            "e < 180 rho^2 / a (order-of-magnitude bound)",
        ),
    ]
    return CaseResult(
        name="cw_linearization",
        title="Clohessy-Wiltshire STM vs nonlinear relative motion (error scaling)",
        setup=[
            f"circular target orbit a = {a:.7g} m (n = {n:.6g} rad/s), one period {T:.1f} s",
            "initial LVLH states rho * (0.6, -0.8, 0.3 [m]; 0.2 n, -0.5 n, 0.1 n [m/s]), "
            f"rho = {', '.join(f'{s:g}' for s in scales)} m",
            f"nonlinear: `CircularRelativeMotion.ode()` ({_PROJECT}); linear: "
            "`ClohessyWiltshire.stm(t) @ x0`",
            "errors e(rho): "
            + ", ".join(f"{s:g} m -> {v:.3e} m" for s, v in zip(scales, e, strict=True))
            + f"; fitted order {slope:.4f}",
        ],
        comparisons=comps,
    ).finalize()


def case_cw_min_energy(quick: bool = False) -> CaseResult:
    """Minimum-energy CW transfer: integrate the dynamics driven by ``u*(t)``."""
    cw = ClohessyWiltshire.from_radius(LEO.a, EARTH.mu)
    x0 = np.array([100.0, -200.0, 30.0, 0.05, 0.1, -0.02])
    xf = np.array([0.0, -10.0, 0.0, 0.0, 0.0, 0.0])
    T = 0.6 * cw.period
    tr = cw.min_energy_transfer(x0, xf, T)
    A, B = cw.A, cw.B
    # z = [X(6), p(6), c(1)]: X' = A X + B B^T p, p' = -A^T p, c' = |B^T p|^2, u = B^T p.
    z = ca.SX.sym("x", 13)
    u = ca.SX.sym("u", 0)
    prm = ca.SX.sym("p", 0)
    X, p = z[0:6], z[6:12]
    uu = ca.mtimes(ca.DM(B.T), p)
    zdot = ca.vertcat(
        ca.mtimes(ca.DM(A), X) + ca.mtimes(ca.DM(B), uu), -ca.mtimes(ca.DM(A.T), p), ca.dot(uu, uu)
    )
    ode = ca.Function("min_energy", [z, u, prm], [zdot], ["x", "u", "p"], ["xdot"])
    p0 = cw.stm(T).T @ tr.costate
    t = np.linspace(0.0, T, 41 if quick else 201)
    Z = propagate_adams(ode, np.concatenate([x0, p0, [0.0]]), t)
    u_costate = Z[:, 6:12] @ B
    u_star = tr.control(t)
    u_scale = float(np.max(np.linalg.norm(u_star, axis=1)))
    u_err = np.linalg.norm(u_costate - u_star, axis=1) / u_scale
    miss_r = float(np.linalg.norm(Z[-1, 0:3] - xf[0:3]))
    miss_v = float(np.linalg.norm(Z[-1, 3:6] - xf[3:6]))
    cost_err = abs(float(Z[-1, 12]) - tr.cost) / tr.cost
    why = (
        f"linear ODE integrated at reltol {DEFAULT_RELTOL:g} from states ~200 m, 0.1 m/s: "
        "~1e-12 m, 1e-15 m/s; the Gramian (24-node Gauss-Legendre, exact to round-off) is "
        "solved after diagonal scaling; 1e-9 m, 1e-12 m/s, 1e-12 relative leave x100"
    )
    comps = [
        Comparison("terminal position miss |r(T) - r_f|", "m", miss_r, 1e-9, why),
        Comparison("terminal velocity miss |v(T) - v_f|", "m/s", miss_v, 1e-12, why),
        Comparison("cost |integral |u|^2 dt - d^T W^-1 d| / J*", "-", cost_err, 1e-12, why),
        Comparison(
            "|u*(t) (MinEnergyTransfer.control) - B^T p(t)| / max |u*|",
            "-",
            float(np.max(u_err)),
            1e-12,
            "closed-form STM vs integrated costate; same integrator floor",
            series=Series(t, u_err, y_label="relative control difference [-]"),
        ),
    ]
    return CaseResult(
        name="cw_min_energy",
        title="CW Gramian minimum-energy transfer reproduced by integrating u*(t)",
        setup=[
            f"n = {cw.n:.6g} rad/s, T = {T:.1f} s (0.6 orbit)",
            f"x0 = {fmt_vec(x0)}, xf = {fmt_vec(xf)} (m, m/s)",
            f"J* = d^T W(T)^-1 d = {tr.cost:.6e} m^2/s^3 (`ClohessyWiltshire.min_energy_transfer`)",
            "integrated: X' = A X + B u, u = B^T p, p' = -A^T p, p(0) = Phi(T)^T W^-1 d, "
            f"c' = |u|^2 ({_PROJECT})",
        ],
        comparisons=comps,
    ).finalize()


# --------------------------------------------------------------------------- nutation


def axisymmetric_closed_form(I1: float, I3: float, R0: Arr, Om0: Arr, t: Arr) -> tuple[Arr, Arr]:
    """Closed-form torque-free motion of an axisymmetric body (``I1 = I2``, axis ``e3``).

    Returns ``(R, Om)``: rotations body -> inertial (N, 3, 3) and body rates (N, 3) [rad/s]
    at times ``t`` [s]. With ``lam = (I3 - I1)/I1 Om3`` the body rate's transverse part
    turns at ``lam`` about ``e3`` and ``Om = H_b/I1 - lam e3``, so (check by
    differentiation) ``R(t) = exp(t |H|/I1 h_N^) R0 exp(-lam t e3^)``, ``H_N = R0 J Om0``.
    Uses scipy's rotation-vector exponential (independent of ``dynamics.so3``).
    """
    lam = (I3 - I1) / I1 * Om0[2]
    Om_t = math.hypot(Om0[0], Om0[1])
    phi0 = math.atan2(Om0[1], Om0[0])
    Om = np.column_stack(
        [Om_t * np.cos(lam * t + phi0), Om_t * np.sin(lam * t + phi0), np.full_like(t, Om0[2])]
    )
    J = np.diag([I1, I1, I3])
    H = R0 @ J @ Om0
    h = H / np.linalg.norm(H)
    rate = float(np.linalg.norm(H)) / I1
    prec = Rotation.from_rotvec(np.outer(t * rate, h)).as_matrix()
    spin = Rotation.from_rotvec(np.outer(-lam * t, [0.0, 0.0, 1.0])).as_matrix()
    R = np.einsum("nij,jk,nkl->nil", prec, R0, spin)
    return R, Om


def case_axisymmetric_nutation(quick: bool = False) -> CaseResult:
    """Torque-free axisymmetric body vs the closed-form nutation and attitude."""
    I1, I3 = 10.0, 16.0
    Om0 = np.array([0.05, 0.02, 0.3])
    q0 = quat_from_sigma_bn(np.array([0.3, -0.1, 0.2]))
    R0 = np.asarray(quat_to_rot(q0), dtype=float)
    T = 200.0 if quick else 600.0
    t = np.arange(0.0, T + 0.5, 1.0, dtype=np.float64)
    model = RigidBody6DOF(
        RigidBodyParams(50.0, np.diag([I1, I1, I3])),
        gravity=GravityModel.NONE,
        controlled=False,
        disturbance=False,
    )
    X = propagate_adams(model.ode(), model.state_from(np.zeros(3), q_wxyz=q0, Om=Om0), t)
    R_cf, Om_cf = axisymmetric_closed_form(I1, I3, R0, Om0, t)
    q_cf = np.array([np.asarray(rot_to_quat(R), dtype=float).reshape(4) for R in R_cf])
    att = np.asarray(attitude_error_angle(X[:, 3:7], q_cf), dtype=float)
    rate = np.linalg.norm(X[:, 10:13] - Om_cf, axis=1)
    # Nutation angle between the symmetry axis R e3 and H_N: arccos(I3 Om3 / |H|), constant.
    H = R0 @ np.diag([I1, I1, I3]) @ Om0
    theta_cf = math.acos(I3 * Om0[2] / float(np.linalg.norm(H)))
    axis = np.array([np.asarray(quat_to_rot(x[3:7]), dtype=float)[:, 2] for x in X])
    theta = np.arccos(np.clip(axis @ H / np.linalg.norm(H), -1.0, 1.0))
    lam = (I3 - I1) / I1 * Om0[2]
    why = (
        f"{_PROJECT}; |Om| T ~ 180 rad of rotation, relative error per radian ~1e-13 "
        "(~1e-11 rad, ~1e-13 rad/s on |Om| = 0.3 rad/s): tolerance 1e-10 rad, 1e-11 rad/s"
    )
    comps = [
        Comparison(
            "attitude angle of R_ours^T R_closed-form",
            "rad",
            float(att.max()),
            1e-10,
            why,
            series=Series(t, att, y_label="attitude difference [rad]"),
        ),
        Comparison(
            "body rate |Om_ours - Om_closed-form|",
            "rad/s",
            float(rate.max()),
            1e-11,
            why,
            series=Series(t, rate, y_label="rate difference [rad/s]"),
        ),
        Comparison(
            "nutation angle |theta(t) - arccos(I3 Om3/|H|)|",
            "rad",
            float(np.max(np.abs(theta - theta_cf))),
            1e-11,
            "arccos near theta = 0.26 rad: condition ~4, same floor",
            series=Series(t, np.abs(theta - theta_cf), y_label="nutation difference [rad]"),
        ),
    ]
    return CaseResult(
        name="axisymmetric_nutation",
        title="Torque-free axisymmetric body vs closed-form nutation",
        setup=[
            f"I1 = I2 = {I1:g}, I3 = {I3:g} kg m^2; Om0 = {fmt_vec(Om0)} rad/s; "
            f"lam = (I3 - I1)/I1 Om3 = {lam:.6g} rad/s; T = {T:g} s",
            "closed form: Om = (Om_t cos(lam t + phi0), Om_t sin(lam t + phi0), Om3), "
            "R(t) = exp(t |H|/I1 h_N^) R0 exp(-lam t e3^) (scipy rotation vectors)",
            f"project: `RigidBody6DOF(gravity='none')`, quaternion, {_PROJECT}",
        ],
        comparisons=comps,
    ).finalize()


# --------------------------------------------------------------------------- conservation


def _invariant_drift(model: RigidBody6DOF, X: Arr, total_momentum: bool) -> tuple[Arr, Arr]:
    E = model.energy()
    H = (
        model.inertial_angular_momentum()
        if total_momentum
        else (model.spin_angular_momentum_inertial())
    )
    e = np.array([float(E(x)[0]) for x in X])
    h = np.array([np.asarray(H(x), dtype=float).reshape(3) for x in X])
    de = np.abs(e - e[0]) / abs(e[0])
    dh = np.linalg.norm(h - h[0], axis=1) / np.linalg.norm(h[0])
    return de, dh


def case_conservation(quick: bool = False) -> CaseResult:
    """Energy and angular momentum of the rigid-body models (CVODES)."""
    free = RigidBody6DOF(
        RigidBodyParams(100.0, TUMBLE_INERTIA),
        gravity=GravityModel.NONE,
        controlled=False,
        disturbance=False,
    )
    q0 = quat_from_sigma_bn(np.array([0.1, 0.2, -0.3]))
    t1 = np.arange(0.0, (200.0 if quick else 600.0) + 0.5, 1.0, dtype=np.float64)
    X1 = propagate_adams(
        free.ode(), free.state_from(np.zeros(3), q_wxyz=q0, Om=(0.1, 0.3, -0.05)), t1
    )
    de1, dh1 = _invariant_drift(free, X1, total_momentum=False)

    orbit = RigidBody6DOF(
        RigidBodyParams(100.0, GG_INERTIA),
        gravity=GravityModel.FULL_BODY,
        controlled=False,
        disturbance=False,
    )
    r0, v0 = elements_to_cartesian(LEO, EARTH.mu)
    R0 = np.asarray(quat_to_rot(q0), dtype=float)
    period = orbital_period(LEO.a, EARTH.mu)
    t2 = np.arange(0.0, (0.25 if quick else 1.0) * period, 10.0, dtype=np.float64)
    X2 = propagate_adams(
        orbit.ode(), orbit.state_from(r0, q_wxyz=q0, nu=R0.T @ v0, Om=(0.001, -0.002, 0.0015)), t2
    )
    de2, dh2 = _invariant_drift(orbit, X2, total_momentum=True)
    free_why = (
        "CVODES Adams at reltol 1e-14 (not a symplectic method) over 600 s, ~190 rad of "
        "tumbling: drift ~1e-14 per radian, tolerance 1e-11 (E), 1e-10 (H)"
    )
    orb_why = (
        "orbital energy (-2.9e9 J) and momentum dominate; reltol 1e-14 drift over one "
        "orbit ~1e-13; the GG exchange between spin and orbit is ~1e-4 J"
    )
    comps = [
        Comparison(
            "torque-free: |E - E0| / |E0|",
            "-",
            float(de1.max()),
            1e-11,
            free_why,
            series=Series(t1, de1, y_label="relative energy change [-]"),
        ),
        Comparison(
            "torque-free: |H_spin - H0| / |H0| (inertial)",
            "-",
            float(dh1.max()),
            1e-10,
            free_why,
            series=Series(t1, dh1, y_label="relative momentum change [-]"),
        ),
        Comparison(
            "full-body gravity orbit: |E - E0| / |E0|",
            "-",
            float(de2.max()),
            1e-11,
            orb_why,
            series=Series(t2, de2, y_label="relative energy change [-]"),
        ),
        Comparison(
            "full-body gravity orbit: |H - H0| / |H0| (about the origin)",
            "-",
            float(dh2.max()),
            1e-11,
            orb_why,
            series=Series(t2, dh2, y_label="relative momentum change [-]"),
        ),
    ]
    return CaseResult(
        name="conservation",
        title="Energy and angular momentum conservation (rigid-body models)",
        setup=[
            f"torque-free body: inertia {fmt_mat(TUMBLE_INERTIA)} kg m^2, Om0 = (0.1, 0.3, "
            f"-0.05) rad/s, {t1[-1]:g} s; invariants `energy()`, "
            "`spin_angular_momentum_inertial()`",
            f"orbiting body: `full_body` gravity (MacCullagh potential: gravity-gradient "
            f"torque couples spin and orbit), LEO 500 km, {t2[-1]:g} s; invariants `energy()`, "
            "`inertial_angular_momentum()` (about the Earth's centre)",
            f"both propagated with {_PROJECT}",
        ],
        comparisons=comps,
    ).finalize()


register(Case("cw_linearization", "CW vs nonlinear relative motion", case_cw_linearization))
register(Case("cw_min_energy", "CW minimum-energy transfer", case_cw_min_energy))
register(Case("axisymmetric_nutation", "Axisymmetric nutation", case_axisymmetric_nutation))
register(Case("conservation", "Energy and momentum conservation", case_conservation))
