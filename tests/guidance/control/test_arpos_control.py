"""Closed-loop tests of the ARPOS control laws (thesis Theorem 1 and eqs. 21-26,
equations.md §6): rates measured from simulations and compared with the stated bounds."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from dynamics.arpos import ArposModel, ArposParams
from dynamics.errors import DimensionError, ModelParameterError
from dynamics.gravity import EARTH, GravityModel
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams
from guidance.control.arpos import (
    ArposAttitudeLaw,
    ArposHeadingLaw,
    ArposTranslationLaw,
    TargetMotion,
    spacecraft_rate_derivative,
)
from guidance.control.attitude import attitude_hold_torque
from guidance.sim.arpos_loop import simulate_arpos_mimicking

J_S = np.array([[1.2, 0.05, 0.0], [0.05, 1.5, 0.02], [0.0, 0.02, 1.8]])  # spacecraft, about CM
RHO = np.array([0.002, -0.001, 0.01])
L_GAIN = np.array([[2.0, 0.3, 0.0], [0.3, 3.0, -0.2], [0.0, -0.2, 4.0]])
R_ORBIT = EARTH.radius + 500e3


def spacecraft(disturbance: bool = False) -> RigidBody6DOF:
    return RigidBody6DOF(
        RigidBodyParams(100.0, J_S), gravity=GravityModel.FULL_BODY, disturbance=disturbance
    )


def spacecraft_state(sc: RigidBody6DOF, Om: tuple[float, float, float] = (0.05, -0.03, 0.04)):
    v = np.sqrt(EARTH.mu / R_ORBIT)
    q = Rotation.from_rotvec([0.4, 0.1, -0.3]).as_quat()[[3, 0, 1, 2]]
    return sc.state_from([R_ORBIT, 0, 0], q_wxyz=q, nu=[0, v, 0], Om=Om)


def arpos(J_b: np.ndarray = J_S, **kw: bool) -> ArposModel:
    # J_b is the inertia about the centre of support (= J_s for exact mimicking, Theorem 1)
    return ArposModel(ArposParams(J_b, 20.0, 50.0, 5.0, cm_offset_m=RHO), **kw)


def torque_profile(t: ca.SX, x: ca.SX) -> ca.SX:
    return 0.02 * ca.vertcat(ca.sin(0.7 * t), ca.cos(0.5 * t), 0.5)


def settle_rate(t: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Pointwise measured decay rate -ln(V(t)/V(0)) / (2 t) of a Lyapunov function."""
    return -np.log(V[1:] / V[0]) / (2.0 * (t[1:] - t[0]))


@pytest.mark.parametrize(
    "J_b, heading, torque",
    [
        (J_S, None, "profile"),  # Theorem 1 as stated: J_b = J_s, psi' = 0
        (np.diag([1.0, 1.3, 1.6]), "turning", "hold"),  # generalised: J_b != J_s, psi' != 0
    ],
)
def test_rate_error_decays_exactly_as_linear_system(J_b, heading, torque) -> None:
    """Theorem 1 (equations.md §6): J_b e' = -L e with e = Om_g + psi' Gamma - Om_s, for a
    tumbling spacecraft under gravity gradient (FULL_BODY gravity), rho != 0. Measured: e(t)
    equals expm(-J_b^-1 L t) e(0); V = 1/2 e^T J_b e decays at least at 2 lam,
    lam = lambda_min(L)/lambda_max(J_b); |e(t)| <= sqrt(kappa(J_b)) |e(0)| exp(-lam t)."""
    sc = spacecraft(disturbance=True)
    m = arpos(J_b)
    law = ArposAttitudeLaw(m, L_GAIN)
    tr = ArposTranslationLaw(m, 0.8, 0.5)
    xs0 = spacecraft_state(sc)
    xa0 = m.state_from(Om_g=[0.0, 0.1, -0.05], psi_dot=0.2 if heading else 0.0)
    tau = (
        torque_profile if torque == "profile" else attitude_hold_torque(sc, [1, 0, 0, 0], 0.1, 0.3)
    )
    t = np.linspace(0.0, 8.0, 161)
    res = simulate_arpos_mimicking(
        law,
        tr,
        sc,
        xs0,
        xa0,
        t,
        spacecraft_torque=tau,
        spacecraft_disturbance=[0, 0, 0, 1e-3, -2e-3, 5e-4],
        heading_rate_ref=(lambda tt: 0.3 * ca.sin(0.5 * tt)) if heading else None,
    )
    e = res.rate_error
    A = -np.linalg.solve(J_b, L_GAIN)
    e_lin = np.array([expm(A * tk) @ e[0] for tk in t])
    # measured: 1.1e-8 / 1.3e-8 relative at CVODES tol 1e-10 (1.4e-10 at 1e-12)
    assert np.max(np.abs(e - e_lin)) < 5e-8 * np.linalg.norm(e[0])
    lam = law.rate_bound
    V = res.lyapunov
    ok = V > 1e-20
    assert np.all(settle_rate(t[ok], V[ok]) >= lam * (1.0 - 1e-6))
    en = np.linalg.norm(e, axis=1)
    assert np.all(en <= law.condition_factor * en[0] * np.exp(-lam * t) * (1 + 1e-6) + 1e-12)
    # the bound without sqrt(kappa) is not guaranteed in general; measured here it holds
    assert np.all(en <= en[0] * np.exp(-lam * t) * (1 + 1e-6) + 1e-12)
    # the late-time slope of log|e| is the slowest mode min eig(J_b^-1 L) >= lam
    late = (t > 4.0) & (en > 1e-12)
    slope = -np.polyfit(t[late], np.log(en[late]), 1)[0]
    assert slope == pytest.approx(law.asymptotic_rate, rel=2e-2)
    assert law.asymptotic_rate >= lam
    # the mimicked spacecraft did tumble and was torqued
    assert np.linalg.norm(res.x_spacecraft[-1, -3:] - xs0[-3:]) > 1e-3
    if heading:
        assert np.max(np.abs(res.x_arpos[:, m.state_slices["psi_dot"]])) > 0.2


def _literal_equations_md_torque(m, L, xa, Om_s, M_g, tau_c, tau_d) -> ca.SX:
    """equations.md §6 law, written out independently (psi' = 0, J_b = J_s)."""
    P = m.params
    J = ca.DM(np.asarray(P.inertia_support_kgm2))
    Om_g = xa[m.state_slices["Om_g"]]
    Gam = m.gravity_direction(xa)
    e = Om_g - Om_s
    return (
        -ca.mtimes(ca.DM(L), e)
        - ca.cross(ca.mtimes(J, Om_g), Om_g)
        - P.body_mass_kg * P.gravity_m_s2 * ca.cross(ca.DM(RHO), Gam)
        + ca.cross(ca.mtimes(ca.DM(J_S), Om_s), Om_s)
        + M_g
        + tau_c
        + tau_d
    )


@pytest.mark.parametrize("base_acc", [False, True])
def test_error_dynamics_pointwise_and_literal_law(base_acc: bool) -> None:
    """At random states and inputs, J_b e' + L e = 0 with e' from the chain rule on the two
    ODEs (thesis eqs. 11, 14) — also with psi'' != 0 and with the base-acceleration moment.
    The literal equations.md §6 formula equals the law when psi' = 0 and J_b = J_s, and
    violates J_b e' = -L e when the base turns (its missing terms are O(psi'))."""
    sc = spacecraft(disturbance=True)
    m = arpos(base_acceleration_torque=base_acc)
    law = ArposAttitudeLaw(m, L_GAIN)
    xa, xs = ca.SX.sym("xa", m.nx), ca.SX.sym("xs", sc.nx)
    tau_c, tau_d = ca.SX.sym("tau_c", 3), ca.SX.sym("tau_d", 3)
    f, tau_psi = ca.SX.sym("f", 3), ca.SX.sym("tau_psi")
    sls = sc.state_slices
    xs_dot = sc.xdot(xs, ca.vertcat(ca.SX.zeros(3), tau_c), ca.vertcat(ca.SX.zeros(3), tau_d))
    Om_s = xs[sls["Om"]]
    _, M_g, _ = sc.gravity_terms(xs[sls["b"]], sc.rotation(xs))
    Om_s_dot = spacecraft_rate_derivative(J_S, Om_s, M_g, tau_c, tau_d)
    e = law.rate_error(xa, Om_s)

    def residual(tau_u: ca.SX) -> ca.Function:
        xa_dot = m.xdot(xa, ca.vertcat(tau_u, f, tau_psi), ca.DM(0, 1))
        e_dot = ca.mtimes(ca.jacobian(e, xa), xa_dot) + ca.mtimes(ca.jacobian(e, xs), xs_dot)
        r = ca.mtimes(ca.DM(J_S), e_dot) + ca.mtimes(ca.DM(L_GAIN), e)
        return ca.Function("r", [xa, xs, tau_c, tau_d, f, tau_psi], [r])

    law_tau = law.torque(xa, Om_s, Om_s_dot, f=f)
    lit_tau = _literal_equations_md_torque(m, L_GAIN, xa, Om_s, M_g, tau_c, tau_d)
    r_law, r_lit = residual(law_tau), residual(lit_tau)
    diff = ca.Function("d", [xa, xs, tau_c, tau_d, f], [law_tau - lit_tau])
    rng = np.random.default_rng(7)
    xs0 = spacecraft_state(sc)
    for _ in range(5):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        args = (rng.normal(size=3), rng.normal(size=3), rng.normal(size=3) * 20, rng.normal())
        for psi_dot in (0.0, 0.5):
            xa0 = m.state_from(q, 0.3 * rng.normal(size=3), rng.normal(), psi_dot)
            xs_ = xs0.copy()
            xs_[sls["Om"]] = 0.1 * rng.normal(size=3)
            assert np.max(np.abs(np.asarray(r_law(xa0, xs_, *args)))) < 1e-12
            lit = np.max(np.abs(np.asarray(r_lit(xa0, xs_, *args))))
            d = np.max(np.abs(np.asarray(diff(xa0, xs_, *args[:3]))))
            if psi_dot == 0.0 and not base_acc:
                assert lit < 1e-12 and d < 1e-12
            else:  # the literal law misses the psi' terms / the base-acceleration moment
                assert lit > 1e-3


def test_attitude_term_removes_drift() -> None:
    """Om_s is a rate only: with e(0) != 0 the rate-only law leaves a constant attitude
    offset of the ARPOS body relative to R_d = R_off R_s. With attitude_gain > 0 (geometric
    law, module docstring) V = 1/2 e_W^T J_b e_W + k_R Psi is non-increasing (V' = -e_W^T L
    e_W, derived) and the attitude error decays, also from a 0.5 rad initial offset."""
    sc = spacecraft()
    m = arpos()
    tr = ArposTranslationLaw(m, 0.8, 0.5)
    xs0 = spacecraft_state(sc)
    xa0 = m.state_from(Om_g=[0.0, 0.1, -0.05])
    t = np.linspace(0.0, 15.0, 301)
    rate_only = simulate_arpos_mimicking(
        ArposAttitudeLaw(m, L_GAIN), tr, sc, xs0, xa0, t, spacecraft_torque=torque_profile
    )
    drift = rate_only.attitude_error_rad
    assert drift[-1] > 0.03 and abs(drift[-1] - drift[-50]) < 1e-6  # settles at an offset
    law = ArposAttitudeLaw(m, L_GAIN, attitude_gain=3.0)
    R_a0 = np.array(ca.DM(m.attitude_lab(ca.DM(xa0))))
    R_s0 = Rotation.from_quat(xs0[[4, 5, 6, 3]]).as_matrix()
    for R_off in (None, Rotation.from_rotvec([0.3, -0.4, 0.0]).as_matrix() @ R_a0 @ R_s0.T):
        res = simulate_arpos_mimicking(
            law,
            tr,
            sc,
            xs0,
            xa0,
            t,
            spacecraft_torque=torque_profile,
            attitude_offset=R_off,
            abstol=1e-12,
            reltol=1e-12,
        )
        V = res.lyapunov
        # measured max increase per sample: 2.6e-11 V(0) at tol 1e-12 (integrator noise)
        assert np.all(np.diff(V) <= 1e-9 * V[0])
        assert res.attitude_error_rad[-1] < 1e-3 * max(res.attitude_error_rad.max(), 1e-2)
        assert np.linalg.norm(res.rate_error[-1]) < 1e-5


def _underdamped(t, y0, yd0, c, k):
    wn = np.sqrt(k)
    z = c / (2 * wn)
    wd = wn * np.sqrt(1 - z * z)
    env = np.exp(-z * wn * t)[:, None]
    return env * (np.outer(np.cos(wd * t), y0) + np.outer(np.sin(wd * t), (yd0 + z * wn * y0) / wd))


def test_translation_law_second_order_response_moving_target() -> None:
    """Thesis eqs. 23-24: with an accelerating target simulator b0_g(t) and a turning base,
    x_g - p obeys y'' + c y' + k y = 0: the simulated y matches the analytic underdamped
    solution, and the damping ratio (log decrement) and damped frequency (zero crossings)
    measured from the response match zeta = c / (2 sqrt k), omega_d = sqrt(k (1 - zeta^2))."""
    sc = spacecraft()
    m = arpos()
    c, k = 0.4, 1.0
    p = np.array([1.0, -0.5, 0.1])
    tr = ArposTranslationLaw(m, c, k, p)

    def target(tt: ca.SX) -> ca.SX:
        return ca.vertcat(0.2 * ca.sin(0.3 * tt), 0.02 * tt**2, 0.05 * ca.sin(0.2 * tt))

    xa0 = m.state_from(b_g=[1.6, 0.0, 0.0], nu_g=[0.0, 0.1, 0.0], psi_dot=0.1)
    t = np.linspace(0.0, 30.0, 3001)
    res = simulate_arpos_mimicking(
        ArposAttitudeLaw(m, L_GAIN),
        tr,
        sc,
        spacecraft_state(sc),
        xa0,
        t,
        target_position=target,
        heading_rate_ref=lambda tt: 0.2 * ca.cos(0.4 * tt),
    )
    y = res.position_error
    y0 = np.array([1.6, 0.0, 0.0]) - p
    yd0 = np.array([0.0, 0.1, 0.0]) - np.array([0.2 * 0.3, 0.0, 0.05 * 0.2])
    # measured: 1.4e-8 m at CVODES tol 1e-10 (initial error 0.6 m)
    assert np.max(np.abs(y - _underdamped(t, y0, yd0, c, k))) < 5e-8
    yx = y[:, 0]
    i = np.nonzero(np.diff(np.sign(yx)) != 0)[0]
    tz = t[i] - yx[i] * (t[i + 1] - t[i]) / (yx[i + 1] - yx[i])
    wd_meas = np.pi / np.mean(np.diff(tz))
    pk = [
        j
        for j in range(1, t.size - 1)
        if abs(yx[j]) >= abs(yx[j - 1]) and abs(yx[j]) >= abs(yx[j + 1])
    ]
    # parabolic refinement of |y| peaks, then log decrement per half period
    amps = []
    for j in pk[:6]:
        a, b, cc = abs(yx[j - 1]), abs(yx[j]), abs(yx[j + 1])
        amps.append(b - 0.25 * (a - cc) ** 2 / (a - 2 * b + cc))
    delta = np.mean(np.diff(np.log(amps))) * -2.0  # per full period
    zeta_meas = delta / np.sqrt(4 * np.pi**2 + delta**2)
    assert wd_meas == pytest.approx(np.sqrt(k * (1 - tr.damping_ratio**2)), rel=1e-4)
    assert zeta_meas == pytest.approx(tr.damping_ratio, rel=1e-3)
    assert tr.decay_rate == pytest.approx(c / 2)


def test_special_cases_25_26() -> None:
    """Eq. 25 (assumes v0_g' = 0) against a target at constant acceleration a0 leaves the
    steady offset x_g - p = -a0 / k (from y'' + c y' + k y = -a0); eq. 26 (v0_g = 0) with a
    stationary target converges to p at the rate (c - sqrt(c^2 - 4k))/2 (overdamped)."""
    sc = spacecraft()
    m = arpos()
    a0 = np.array([0.004, -0.002, 0.0])
    law25 = ArposTranslationLaw(m, 1.5, 0.5, target_motion=TargetMotion.CONSTANT_VELOCITY)
    t = np.linspace(0.0, 40.0, 81)
    res = simulate_arpos_mimicking(
        ArposAttitudeLaw(m, L_GAIN),
        law25,
        sc,
        spacecraft_state(sc),
        m.state_from(),
        t,
        target_position=lambda tt: ca.DM(0.5 * a0) * tt**2,
    )
    assert np.allclose(res.position_error[-1], -a0 / 0.5, atol=1e-7)
    law26 = ArposTranslationLaw(m, 3.0, 1.0, [0.5, 0.2, 0.0], target_motion="stationary")
    res26 = simulate_arpos_mimicking(
        ArposAttitudeLaw(m, L_GAIN),
        law26,
        sc,
        spacecraft_state(sc),
        m.state_from(b_g=[1.0, 0.0, 0.0]),
        t,
        target_position=lambda tt: ca.DM([0.0, 0.0, 0.0]),
    )
    n = np.linalg.norm(res26.position_error, axis=1)
    late = (t > 10) & (n > 1e-12)
    slope = -np.polyfit(t[late], np.log(n[late]), 1)[0]
    assert slope == pytest.approx(law26.decay_rate, rel=1e-3)


def test_plot_and_heading_law(tmp_path: Path) -> None:
    """The plot helper writes a figure atomically; the heading law holds psi' -> 0 (thesis
    eq. 16) at its gain."""
    sc = spacecraft()
    m = arpos()
    t = np.linspace(0.0, 5.0, 51)
    res = simulate_arpos_mimicking(
        ArposAttitudeLaw(m, L_GAIN),
        ArposTranslationLaw(m, 1.0, 1.0),
        sc,
        spacecraft_state(sc),
        m.state_from(psi_dot=0.3),
        t,
        heading_law=ArposHeadingLaw(m, 2.0),
    )
    psi_dot = res.x_arpos[:, m.state_slices["psi_dot"]].ravel()
    assert np.allclose(psi_dot, 0.3 * np.exp(-2.0 * t), atol=1e-9)
    out = res.plot(tmp_path / "arpos.png")
    assert out.exists() and out.stat().st_size > 1000


def test_bad_inputs_raise_named_errors() -> None:
    """Named errors with messages (style.md rule 6)."""
    m = arpos()
    with pytest.raises(ModelParameterError, match="not positive definite"):
        ArposAttitudeLaw(m, np.diag([1.0, -1.0, 2.0]))
    with pytest.raises(ModelParameterError, match="not symmetric"):
        ArposAttitudeLaw(m, [[1.0, 0.5, 0], [0, 1.0, 0], [0, 0, 1.0]])
    with pytest.raises(DimensionError, match="3x3"):
        ArposAttitudeLaw(m, np.eye(2))
    with pytest.raises(ModelParameterError, match="attitude_gain"):
        ArposAttitudeLaw(m, np.eye(3), attitude_gain=-1.0)
    with pytest.raises(ModelParameterError, match="ArposModel"):
        ArposAttitudeLaw("m", np.eye(3))  # type: ignore[arg-type]
    with pytest.raises(ModelParameterError, match="damping_c"):
        ArposTranslationLaw(m, -0.1, 1.0)
    with pytest.raises(ModelParameterError, match="stiffness_k"):
        ArposTranslationLaw(m, 0.1, 0.0)
    with pytest.raises(DimensionError, match="offset_p_m"):
        ArposTranslationLaw(m, 0.1, 1.0, [1.0, 2.0])
    with pytest.raises(ModelParameterError, match="target_motion"):
        ArposTranslationLaw(m, 0.1, 1.0, target_motion="ballistic")
    with pytest.raises(ModelParameterError, match="gain_k"):
        ArposHeadingLaw(m, 0.0)
    x = ca.SX.sym("x", m.nx)
    with pytest.raises(ModelParameterError, match="R_d"):
        ArposAttitudeLaw(m, np.eye(3), attitude_gain=1.0).torque(x, ca.DM.zeros(3), ca.DM.zeros(3))
    with pytest.raises(ModelParameterError, match="base force f"):
        ArposAttitudeLaw(arpos(base_acceleration_torque=True), np.eye(3)).torque(
            x, ca.DM.zeros(3), ca.DM.zeros(3)
        )
    sc = spacecraft()
    law = ArposAttitudeLaw(m, np.eye(3))
    with pytest.raises(ModelParameterError, match="share one ArposModel"):
        simulate_arpos_mimicking(
            law,
            ArposTranslationLaw(arpos(), 1.0, 1.0),
            sc,
            spacecraft_state(sc),
            m.state_from(),
            [0, 1],
        )
    with pytest.raises(DimensionError, match="x_arpos0"):
        simulate_arpos_mimicking(
            law, ArposTranslationLaw(m, 1.0, 1.0), sc, spacecraft_state(sc), np.zeros(14), [0, 1]
        )
    with pytest.raises(DimensionError, match="target_position"):
        simulate_arpos_mimicking(
            law,
            ArposTranslationLaw(m, 1.0, 1.0),
            sc,
            spacecraft_state(sc),
            m.state_from(),
            [0, 1],
            target_position=lambda tt: ca.vertcat(tt, tt),
        )
