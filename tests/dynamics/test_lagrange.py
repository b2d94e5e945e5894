"""Euler–Lagrange and Euler–Poincaré builders (equations.md §8, lecture eqs. 23–38; thesis 63).

The Lagrangians are written from Cartesian positions of the bodies, so the mass matrices,
Coriolis and gravity terms the builder derives are compared against independent textbook
closed forms, and against conservation laws integrated with CVODES.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from propagation import truth

from dynamics.attitude import Attitude
from dynamics.errors import DimensionError, ModelParameterError
from dynamics.lagrange import EulerPoincareSystem, LagrangianSystem
from dynamics.quaternion import quat_to_rot

GRAV = 9.81
RNG = np.random.default_rng(20240607)


# ----------------------------------------------------------------------- double pendulum
M1, M2, L1, L2 = 1.3, 0.7, 0.9, 0.6


def _double_pendulum() -> LagrangianSystem:
    """Point masses on massless rods, absolute angles from the downward vertical."""
    q = ca.SX.sym("th", 2)
    qd = ca.SX.sym("thd", 2)
    p1 = ca.vertcat(L1 * ca.sin(q[0]), -L1 * ca.cos(q[0]))
    p2 = p1 + ca.vertcat(L2 * ca.sin(q[1]), -L2 * ca.cos(q[1]))
    v1, v2 = ca.jtimes(p1, q, qd), ca.jtimes(p2, q, qd)
    T = 0.5 * M1 * ca.dot(v1, v1) + 0.5 * M2 * ca.dot(v2, v2)
    V = GRAV * (M1 * p1[1] + M2 * p2[1])
    return LagrangianSystem(q=q, qdot=qd, lagrangian=T - V, coordinate_names=("th1", "th2"))


def test_double_pendulum_matches_textbook_closed_form() -> None:
    """Double pendulum (Goldstein, *Classical Mechanics*, 3rd ed., §1.6; Taylor §11.4):

    M = [[(m1+m2) l1², m2 l1 l2 c12], [m2 l1 l2 c12, m2 l2²]],  c12 = cos(θ1 − θ2)
    G = [(m1+m2) g l1 sin θ1, m2 g l2 sin θ2]
    C q' = [m2 l1 l2 s12 θ2'², −m2 l1 l2 s12 θ1'²]
    """
    sys = _double_pendulum()
    for _ in range(5):
        th = RNG.uniform(-np.pi, np.pi, 2)
        thd = RNG.uniform(-3, 3, 2)
        c12, s12 = np.cos(th[0] - th[1]), np.sin(th[0] - th[1])
        M = np.array([[(M1 + M2) * L1**2, M2 * L1 * L2 * c12], [M2 * L1 * L2 * c12, M2 * L2**2]])
        G = np.array([(M1 + M2) * GRAV * L1 * np.sin(th[0]), M2 * GRAV * L2 * np.sin(th[1])])
        Cqd = M2 * L1 * L2 * s12 * np.array([thd[1] ** 2, -thd[0] ** 2])
        np.testing.assert_allclose(np.array(sys.mass_matrix(th, [])), M, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(np.array(sys.gravity(th, [])).ravel(), G, rtol=1e-13)
        C = np.array(sys.coriolis(th, thd, []))
        np.testing.assert_allclose(C @ thd, Cqd, rtol=1e-12, atol=1e-13)
        qdd = np.linalg.solve(M, -Cqd - G)
        out = np.array(sys.forward_dynamics(th, thd, [], [], [])).ravel()
        np.testing.assert_allclose(out, qdd, rtol=1e-11, atol=1e-12)


def _two_link_arm() -> tuple[LagrangianSystem, dict[str, float]]:
    """Planar 2-link arm, relative joint angles from the horizontal, links with inertia."""
    par = {"m1": 2.0, "m2": 1.2, "l1": 1.0, "lc1": 0.45, "lc2": 0.35, "I1": 0.17, "I2": 0.06}
    q = ca.SX.sym("q", 2)
    qd = ca.SX.sym("qd", 2)
    u = ca.SX.sym("tau", 2)
    c1 = par["lc1"] * ca.vertcat(ca.cos(q[0]), ca.sin(q[0]))
    c2 = par["l1"] * ca.vertcat(ca.cos(q[0]), ca.sin(q[0])) + par["lc2"] * ca.vertcat(
        ca.cos(q[0] + q[1]), ca.sin(q[0] + q[1])
    )
    v1, v2 = ca.jtimes(c1, q, qd), ca.jtimes(c2, q, qd)
    T = (
        0.5 * par["m1"] * ca.dot(v1, v1)
        + 0.5 * par["m2"] * ca.dot(v2, v2)
        + 0.5 * par["I1"] * qd[0] ** 2
        + 0.5 * par["I2"] * (qd[0] + qd[1]) ** 2
    )
    V = GRAV * (par["m1"] * c1[1] + par["m2"] * c2[1])
    damping = ca.SX(np.diag([0.3, 0.1]))
    return LagrangianSystem(q=q, qdot=qd, lagrangian=T - V, u=u, damping=damping), par


def test_two_link_arm_matches_spong() -> None:
    """Spong, Hutchinson & Vidyasagar, *Robot Modeling and Control*, §7.4.2 (eqs. 7.82-7.88):

    d11 = m1 lc1² + m2 (l1² + lc2² + 2 l1 lc2 cos q2) + I1 + I2,
    d12 = m2 (lc2² + l1 lc2 cos q2) + I2,  d22 = m2 lc2² + I2,  h = −m2 l1 lc2 sin q2,
    C = [[h q2', h (q1' + q2')], [−h q1', 0]]  (the Christoffel C),
    G = [(m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1+q2), m2 lc2 g cos(q1+q2)].
    """
    sys, par = _two_link_arm()
    m1, m2, l1, lc1, lc2, I1, I2 = (par[k] for k in ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2"))
    for _ in range(5):
        q = RNG.uniform(-np.pi, np.pi, 2)
        qd = RNG.uniform(-2, 2, 2)
        c2 = np.cos(q[1])
        d11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2
        d12 = m2 * (lc2**2 + l1 * lc2 * c2) + I2
        d22 = m2 * lc2**2 + I2
        h = -m2 * l1 * lc2 * np.sin(q[1])
        C = np.array([[h * qd[1], h * (qd[0] + qd[1])], [-h * qd[0], 0.0]])
        c12 = np.cos(q[0] + q[1])
        G = np.array([(m1 * lc1 + m2 * l1) * GRAV * np.cos(q[0]) + m2 * lc2 * GRAV * c12,
                      m2 * lc2 * GRAV * c12])
        np.testing.assert_allclose(
            np.array(sys.mass_matrix(q, [])), [[d11, d12], [d12, d22]], rtol=1e-13
        )
        np.testing.assert_allclose(np.array(sys.coriolis(q, qd, [])), C, atol=1e-13)
        np.testing.assert_allclose(np.array(sys.gravity(q, [])).ravel(), G, rtol=1e-13)
        np.testing.assert_allclose(
            np.array(sys.bias(q, qd, [])).ravel(), C @ qd + G, rtol=1e-12, atol=1e-13
        )


@pytest.mark.parametrize("which", ["double_pendulum", "two_link_arm"])
def test_mass_matrix_spd_and_skew_property(which: str) -> None:
    """M = Mᵀ ≻ 0 and Ṁ − 2C skew-symmetric (lecture eq. 38 and its properties), with Ṁ
    computed here by AD of M along q' (independent of the builder's Christoffel code)."""
    sys = _double_pendulum() if which == "double_pendulum" else _two_link_arm()[0]
    q, qd = sys.q, sys.qdot
    M = sys.mass_matrix(q, [])
    mdot = ca.reshape(ca.jtimes(ca.vec(M), q, qd), 2, 2)
    S = ca.Function("S", [q, qd], [mdot - 2 * sys.coriolis(q, qd, [])])
    for _ in range(10):
        qv, qdv = RNG.uniform(-np.pi, np.pi, 2), RNG.uniform(-3, 3, 2)
        Mv = np.array(sys.mass_matrix(qv, []))
        np.testing.assert_allclose(Mv, Mv.T, atol=0)
        assert np.linalg.eigvalsh(Mv)[0] > 0
        Sv = np.array(S(qv, qdv))
        np.testing.assert_allclose(Sv + Sv.T, 0, atol=1e-12)
        assert np.max(np.abs(Sv)) > 1e-3  # non-trivial


def test_double_pendulum_conserves_energy_chaotic_run() -> None:
    """Unforced, undamped: E = T + V constant (Jacobi integral). Chaotic initial condition
    (both links horizontal-ish, 10 s); CVODES at 1e-12 keeps |ΔE|/|E-scale| < 1e-8."""
    sys = _double_pendulum()
    x0 = np.array([2.0, -1.5, 0.5, 1.0])
    t = np.linspace(0.0, 10.0, 41)
    X = truth(sys.ode, x0, t)
    E = np.array([float(sys.energy(xk, [])) for xk in X])
    E0 = float(sys.energy(x0, []))
    scale = (M1 + M2) * GRAV * (L1 + L2)
    assert np.max(np.abs(E - E0)) / scale < 1e-8
    assert np.max(np.abs(np.diff(X[:, 0]))) > 0.1  # it moved


def test_power_balance_with_input_and_damping() -> None:
    """dE/dt = q'ᵀ (B u − D q') along the flow (work–energy theorem, lecture eq. 31-32):
    the time derivative of E by AD along ode(x, u) equals the power of the applied forces."""
    sys, _ = _two_link_arm()
    x = ca.vertcat(sys.q, sys.qdot)
    dE = ca.jtimes(sys.energy(x, []), x, sys.ode(x, sys.u, []))
    f = ca.Function("dE", [x, sys.u], [dE])
    D = np.diag([0.3, 0.1])
    for _ in range(5):
        xv = RNG.uniform(-2, 2, 4)
        uv = RNG.uniform(-1, 1, 2)
        power = xv[2:] @ (uv - D @ xv[2:])
        assert abs(float(f(xv, uv)) - power) < 1e-11


def test_constrained_point_mass_is_a_pendulum() -> None:
    """A point mass in the plane with the constraint x² + y² = l² (J = [x, y]) moves as the
    simple pendulum θ'' = −(g/l) sin θ, and λ l = tension/l: λ = −m (g cos θ + l θ'²)/l
    (Jᵀλ is the rod force; lecture eq. 38 with contact Jᵀλ)."""
    m, ell = 0.8, 1.3
    q = ca.SX.sym("r", 2)
    qd = ca.SX.sym("rd", 2)
    L = 0.5 * m * ca.dot(qd, qd) - m * GRAV * q[1]
    sys = LagrangianSystem(q=q, qdot=qd, lagrangian=L, constraint_jacobian=q.T)
    for th, thd in [(0.4, 0.0), (-1.2, 0.7), (2.5, -1.1)]:
        r = ell * np.array([np.sin(th), -np.cos(th)])
        v = ell * thd * np.array([np.cos(th), np.sin(th)])
        qdd, lam = (np.array(a).ravel() for a in sys.constrained_dynamics(r, v, [], []))
        thdd = (r[0] * qdd[1] - r[1] * qdd[0]) / ell**2
        assert abs(thdd + GRAV / ell * np.sin(th)) < 1e-12
        assert abs(lam[0] + m * (GRAV * np.cos(th) + ell * thd**2) / ell) < 1e-12
        # forward_dynamics with that λ gives the same acceleration
        qdd2 = np.array(sys.forward_dynamics(r, v, [], [], lam)).ravel()
        np.testing.assert_allclose(qdd2, qdd, atol=1e-12)


def test_general_lagrangian_charged_particle() -> None:
    """Non-natural L = ½ m |v|² + e A(r)·v with A = ½ B × r (uniform field B): the builder's
    general Euler–Lagrange form gives the Lorentz force m r'' = e v × B (Jackson §12.1);
    the Jacobi integral is the kinetic energy."""
    m, e = 1.7, 0.9
    Bf = np.array([0.2, -0.4, 1.1])
    q = ca.SX.sym("r", 3)
    qd = ca.SX.sym("v", 3)
    A = 0.5 * ca.cross(ca.DM(Bf), q)
    sys = LagrangianSystem(q=q, qdot=qd, lagrangian=0.5 * m * ca.dot(qd, qd) + e * ca.dot(A, qd))
    for _ in range(3):
        r, v = RNG.normal(size=3), RNG.normal(size=3)
        qdd = np.array(sys.forward_dynamics(r, v, [], [], [])).ravel()
        np.testing.assert_allclose(qdd, e / m * np.cross(v, Bf), atol=1e-13)
        assert abs(float(sys.energy(np.r_[r, v], [])) - 0.5 * m * v @ v) < 1e-13


def test_mass_matrix_refuses_non_quadratic_lagrangian() -> None:
    """M(q) = ∂²L/∂q'² must not depend on q' (lecture eq. 33); a relativistic-like L has no M."""
    q, qd = ca.SX.sym("q"), ca.SX.sym("qd")
    sys = LagrangianSystem(q=q, qdot=qd, lagrangian=-ca.sqrt(1 - qd**2))
    with pytest.raises(ModelParameterError, match="not quadratic"):
        _ = sys.mass_matrix
    # forward dynamics of the free particle still work: q'' = 0
    assert abs(float(sys.forward_dynamics(0.3, 0.5, [], [], []))) < 1e-15


def test_lagrangian_bad_inputs() -> None:
    """Named errors for mis-declared symbols and shapes."""
    q, qd = ca.SX.sym("q", 2), ca.SX.sym("qd", 2)
    k = ca.SX.sym("k")
    L = 0.5 * ca.dot(qd, qd)
    with pytest.raises(DimensionError, match="qdot has 1 entries but q has 2"):
        LagrangianSystem(q=q, qdot=qd[0], lagrangian=L)
    with pytest.raises(ModelParameterError, match="purely symbolic"):
        LagrangianSystem(q=2 * q, qdot=qd, lagrangian=L)
    with pytest.raises(ModelParameterError, match=r"unknown symbols \['k'\]"):
        LagrangianSystem(q=q, qdot=qd, lagrangian=L - k * q[0])
    with pytest.raises(DimensionError, match="give input_matrix"):
        LagrangianSystem(q=q, qdot=qd, lagrangian=L, u=ca.SX.sym("u", 3))
    with pytest.raises(DimensionError, match=r"input_matrix: expected shape \(2, 3\)"):
        LagrangianSystem(
            q=q, qdot=qd, lagrangian=L, u=ca.SX.sym("u", 3), input_matrix=ca.SX.zeros(3, 2)
        )
    with pytest.raises(DimensionError, match="damping"):
        LagrangianSystem(q=q, qdot=qd, lagrangian=L, damping=ca.SX.zeros(3, 3))
    with pytest.raises(DimensionError, match="lagrangian: expected shape"):
        LagrangianSystem(q=q, qdot=qd, lagrangian=qd)


# ------------------------------------------------------------------- Euler–Poincaré
J_TOP = np.array([[0.9, 0.05, -0.02], [0.05, 1.1, 0.03], [-0.02, 0.03, 0.6]])
COM = np.array([0.02, -0.01, 0.35])
MASS = 2.0


def _heavy_top(attitude: Attitude) -> EulerPoincareSystem:
    """Heavy top about a fixed pivot: ℓ = ½ Omᵀ J Om, potential V(R) = m g e3ᵀ R c enters as
    the moment τ = −m g c × (Rᵀ e3) (gravity force −m g e3 applied at R c)."""
    om = ca.SX.sym("om", 3)
    R = ca.SX.sym("R", 3, 3)
    ell = 0.5 * ca.dot(om, ca.mtimes(ca.DM(J_TOP), om))
    tau = -MASS * GRAV * ca.cross(ca.DM(COM), ca.mtimes(R.T, ca.DM([0, 0, 1])))
    return EulerPoincareSystem(
        omega=om, shape=ca.SX(0, 1), shape_rate=ca.SX(0, 1), lagrangian=ell,
        body_moment=tau, rotation=R, attitude=attitude,
    )


def test_potential_moment_equals_explicit_gravity_moment() -> None:
    """The moment the builder derives from V(R) = m g e3ᵀ R c, M_V = vee((∂V/∂R)ᵀR − Rᵀ∂V/∂R)
    (thesis eq. 49, sign of equations.md §3), is the moment of the weight about the pivot,
    −m g c × (Rᵀ e3): both heavy-top models have the same ode; energy() includes V."""
    om = ca.SX.sym("om", 3)
    R = ca.SX.sym("R", 3, 3)
    ell = 0.5 * ca.dot(om, ca.mtimes(ca.DM(J_TOP), om))
    V = MASS * GRAV * ca.mtimes(ca.DM([[0, 0, 1]]), ca.mtimes(R, ca.DM(COM)))
    pot = EulerPoincareSystem(omega=om, shape=ca.SX(0, 1), shape_rate=ca.SX(0, 1),
                              lagrangian=ell, potential=V, rotation=R)
    ref = _heavy_top(Attitude.QUATERNION)
    for _ in range(5):
        q = RNG.normal(size=4)
        q /= np.linalg.norm(q)
        x = np.r_[q, RNG.normal(size=3)]
        np.testing.assert_allclose(np.array(pot.ode(x, [], [])), np.array(ref.ode(x, [], [])),
                                   rtol=1e-13, atol=1e-13)
        Rv = np.array(quat_to_rot(q))
        E = 0.5 * x[4:] @ J_TOP @ x[4:] + MASS * GRAV * (Rv @ COM)[2]
        assert abs(float(pot.energy(x, [])) - E) < 1e-13
        rhs = np.array(pot.rhs(x, [], [])).ravel()
        np.testing.assert_allclose(J_TOP @ np.array(pot.ode(x, [], [])).ravel()[4:], rhs,
                                   atol=1e-13)


def test_euler_poincare_free_rigid_body_is_euler() -> None:
    """With ℓ = ½ Omᵀ J Om and no moment, thesis eq. (63) is Euler's J Om' = (J Om) × Om."""
    sys = _heavy_top(Attitude.QUATERNION)
    om = ca.SX.sym("om", 3)
    free = EulerPoincareSystem(
        omega=om, shape=ca.SX(0, 1), shape_rate=ca.SX(0, 1),
        lagrangian=0.5 * ca.dot(om, ca.mtimes(ca.DM(J_TOP), om)),
    )
    np.testing.assert_allclose(np.array(free.mass_matrix([], [])), J_TOP, atol=0)
    for _ in range(3):
        w = RNG.normal(size=3)
        x = np.r_[1.0, 0, 0, 0, w]
        xd = np.array(free.ode(x, [], [])).ravel()
        np.testing.assert_allclose(xd[4:], np.linalg.solve(J_TOP, np.cross(J_TOP @ w, w)),
                                   atol=1e-14)
        np.testing.assert_allclose(xd[:4], 0.5 * np.r_[0.0, w], atol=1e-15)
    assert sys.nx == 7


@pytest.mark.parametrize("attitude", [Attitude.QUATERNION, Attitude.ROTATION_MATRIX])
def test_heavy_top_conserves_energy_and_vertical_momentum(attitude: Attitude) -> None:
    """Lagrange–Euler heavy top: E = ½ Omᵀ J Om + m g e3ᵀ R c and e3ᵀ R J Om are conserved
    (Marsden & Ratiu, *Intro. to Mechanics and Symmetry*, §15.10). Checks the attitude
    kinematics and the R-dependent moment path; 8 s, CVODES 1e-12: relative drift < 1e-8
    (measured ≈ 1e-10 in E and ≈ 2e-9 in the vertical momentum)."""
    sys = _heavy_top(attitude)
    q0 = np.array([np.cos(0.3), np.sin(0.3), 0.0, 0.0])
    R0 = np.array(quat_to_rot(q0))
    w0 = np.array([0.4, -0.3, 6.0])
    att0 = q0 if attitude is Attitude.QUATERNION else R0.reshape(-1, order="F")
    x0 = np.r_[att0, w0]
    t = np.linspace(0.0, 8.0, 33)
    X = truth(sys.ode, x0, t)

    def invariants(xk: np.ndarray) -> tuple[float, float]:
        R = np.array(sys.rotation_matrix(xk))
        w = xk[-3:]
        E = 0.5 * w @ J_TOP @ w + MASS * GRAV * (R @ COM)[2]
        return E, (R @ J_TOP @ w)[2]

    E0, h0 = invariants(x0)
    errs = np.array([np.subtract(invariants(xk), (E0, h0)) for xk in X])
    assert np.max(np.abs(errs[:, 0])) / abs(E0) < 1e-8
    assert np.max(np.abs(errs[:, 1])) / abs(h0) < 1e-8
    Pi = np.array(sys.momenta(X[-1], [])[0]).ravel()
    np.testing.assert_allclose(Pi, J_TOP @ X[-1, -3:], rtol=1e-14)


def test_quaternion_and_rotation_matrix_agree() -> None:
    """Both attitude parameterisations (equations.md §1: q' = ½ q ⊗ (0, Om), R' = R Om^)
    give the same R(t) for the heavy top to the integration tolerance (3 s, CVODES 1e-12)."""
    t = np.array([0.0, 3.0])
    q0 = np.array([0.9, 0.1, -0.3, 0.2])
    q0 /= np.linalg.norm(q0)
    w0 = np.array([1.0, -0.5, 3.0])
    Xq = truth(_heavy_top(Attitude.QUATERNION).ode, np.r_[q0, w0], t)
    R0 = np.array(quat_to_rot(q0)).reshape(-1, order="F")
    sysR = _heavy_top(Attitude.ROTATION_MATRIX)
    XR = truth(sysR.ode, np.r_[R0, w0], t)
    Rq = np.array(_heavy_top(Attitude.QUATERNION).rotation_matrix(Xq[-1]))
    RR = np.array(sysR.rotation_matrix(XR[-1]))
    assert np.max(np.abs(Rq - RR)) < 5e-8  # measured ≈ 6e-9
    assert np.max(np.abs(RR.T @ RR - np.eye(3))) < 1e-9


def test_euler_poincare_bad_inputs() -> None:
    """Named errors: wrong omega size, mismatched shape rates, bogus cyclic coordinates."""
    om = ca.SX.sym("om", 3)
    s, sd = ca.SX.sym("s", 2), ca.SX.sym("sd", 2)
    ell = 0.5 * ca.dot(om, om) + 0.5 * ca.dot(sd, sd) * (2 + ca.cos(s[0]))
    with pytest.raises(DimensionError, match="omega must have 3 entries"):
        EulerPoincareSystem(omega=om[:2], shape=s, shape_rate=sd, lagrangian=ell)
    with pytest.raises(DimensionError, match="shape_rate has 1 entries but shape has 2"):
        EulerPoincareSystem(omega=om, shape=s, shape_rate=sd[0], lagrangian=ell)
    with pytest.raises(ModelParameterError, match="declared cyclic but"):
        EulerPoincareSystem(omega=om, shape=s, shape_rate=sd, lagrangian=ell, cyclic=(0,))
    with pytest.raises(ModelParameterError, match=r"indices must be distinct and in \[0, 2\)"):
        EulerPoincareSystem(omega=om, shape=s, shape_rate=sd, lagrangian=ell, cyclic=(2,))
    R = ca.SX.sym("R", 3, 3)
    with pytest.raises(ModelParameterError, match="attitude-dependent potentials"):
        EulerPoincareSystem(omega=om, shape=s, shape_rate=sd, lagrangian=ell + R[0, 0])
    ok = EulerPoincareSystem(omega=om, shape=s, shape_rate=sd, lagrangian=ell, cyclic=(1,))
    assert ok.state_layout == (("q_wxyz", 4), ("omega", 3), ("shape", 1), ("shape_rate", 2))
    assert ok.state_names[7:] == ("s0", "s0_dot", "s1_dot")
