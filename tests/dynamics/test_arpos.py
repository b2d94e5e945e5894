"""Physics tests of the ARPOS ground-simulator model (thesis eqs. 10-13, equations.md §6)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from propagation import truth
from scipy.spatial.transform import Rotation

from dynamics.arpos import ArposModel, ArposParams, heading_rotation, parallel_axis_term
from dynamics.errors import DimensionError, ModelParameterError, StateError
from dynamics.so3 import hat

J_CM = np.array([[1.2, 0.05, -0.02], [0.05, 1.5, 0.03], [-0.02, 0.03, 1.8]])
RHO = np.array([0.003, -0.002, 0.012])
Q0 = Rotation.from_rotvec([0.3, -0.2, 0.4]).as_quat()[[3, 0, 1, 2]]  # scalar first
OM0 = np.array([0.3, -0.2, 0.5])


def params(rho: np.ndarray = RHO, **kw: float) -> ArposParams:
    return ArposParams.from_cm_inertia(J_CM, 20.0, rho, 50.0, 5.0, **kw)


def invariants(model: ArposModel, X: np.ndarray) -> tuple[np.ndarray, ...]:
    F = model.invariants().map(X.shape[0])
    E, Pi, Gam, w = (np.asarray(v, dtype=float) for v in F(X.T))
    return E.reshape(-1), Pi.T, Gam.T, w.T


@pytest.mark.parametrize("psi_dot0, tau_psi", [(0.0, 0.0), (0.4, 0.3)])
def test_balanced_body_conserves_lab_momentum_and_energy(psi_dot0: float, tau_psi: float) -> None:
    """rho = 0, tau_u = 0 (thesis eq. 11): the frictionless bearing transmits no moment, so
    the lab-frame angular momentum R Pi_g = R J_b (Om_g + psi' Gamma) and the kinetic energy
    1/2 w^T J_b w are conserved, with psi' = 0 and also while the base spins up (psi'' != 0);
    Gamma stays unit."""
    m = ArposModel(params(np.zeros(3)))
    x0 = m.state_from(q_g=Q0, Om_g=OM0, psi=0.2, psi_dot=psi_dot0)
    t = np.linspace(0.0, 20.0, 41)
    u = np.r_[np.zeros(6), tau_psi]
    X = truth(m.ode(), x0, t, u)
    E, Pi, Gam, w = invariants(m, X)
    # measured (abstol = reltol = 1e-12, 20 s): ~1e-12 / 3e-11 with psi' = 0, ~1e-9 while
    # the base spins up to 1.6 rad/s
    assert np.max(np.abs(E / E[0] - 1.0)) < 1e-8
    assert np.max(np.abs(Pi - Pi[0])) < 1e-8 * np.linalg.norm(Pi[0])
    assert np.max(np.abs(np.linalg.norm(Gam, axis=1) - 1.0)) < 1e-10
    # the base did turn, and Om_g (relative to the base) differs from w when it does
    psi_dot = X[:, m.state_slices["psi_dot"]].ravel()
    assert np.allclose(psi_dot, psi_dot0 + tau_psi / 5.0 * t, atol=1e-9)
    if psi_dot0:
        assert np.max(np.abs(w - X[:, m.state_slices["Om_g"]])) > 0.1


@pytest.mark.parametrize("tau_psi", [0.0, 0.3])
def test_pendulum_energy_conserved_with_cm_offset(tau_psi: float) -> None:
    """rho != 0 (thesis eq. 11 with the gravity moment m_b g rho x Gamma, e3 down): the
    energy E = 1/2 w^T J_b w - m_b g rho . Gamma and the vertical momentum e3 . R Pi_g are
    conserved (derived in dynamics.arpos), for any heading motion; the horizontal
    components of R Pi_g are not (gravity torques the body)."""
    m = ArposModel(params())
    x0 = m.state_from(q_g=Q0, Om_g=OM0, psi_dot=0.2)
    t = np.linspace(0.0, 20.0, 41)
    X = truth(m.ode(), x0, t, np.r_[np.zeros(6), tau_psi])
    E, Pi, Gam, _ = invariants(m, X)
    scale = 0.5 * OM0 @ J_CM @ OM0 + 20.0 * 9.80665 * np.linalg.norm(RHO)
    # measured: ~2e-11 (relative) for both
    assert np.max(np.abs(E - E[0])) < 1e-9 * scale
    assert np.max(np.abs(Pi[:, 2] - Pi[0, 2])) < 1e-9 * np.linalg.norm(Pi[0])
    assert np.max(np.abs(Pi[:, :2] - Pi[0, :2])) > 1e-3
    assert np.max(np.abs(np.linalg.norm(Gam, axis=1) - 1.0)) < 1e-10


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_small_oscillation_frequency_and_inverted_growth(sign: float) -> None:
    """Compound pendulum about the centre of support: rho = s d e3_body at the upright
    attitude Gamma = e3. s = +1 (CM below the support) oscillates at
    omega = sqrt(m_b g d / J_b,xx) with J_b,xx = J_cm,xx + m_b d^2 (parallel axis);
    s = -1 (CM above) diverges at that rate. Checks the sign of the gravity moment and the
    meaning of J_b (about the support)."""
    d, mb, g = 0.02, 20.0, 9.80665
    P = ArposParams.from_cm_inertia(np.diag([1.0, 1.3, 1.6]), mb, [0, 0, sign * d], 50.0, 5.0)
    m = ArposModel(P)
    omega = np.sqrt(mb * g * d / (1.0 + mb * d * d))
    t = np.linspace(0.0, 6.0 * 2 * np.pi / omega, 3001)
    X = truth(m.ode(), m.state_from(Om_g=[1e-4, 0, 0]), t, np.zeros(7))
    wx = X[:, m.state_slices["Om_g"]][:, 0]
    if sign > 0:
        k = np.nonzero(np.diff(np.sign(wx)) != 0)[0]
        tz = t[k] - wx[k] * (t[k + 1] - t[k]) / (wx[k + 1] - wx[k])
        measured = np.pi / np.mean(np.diff(tz))
        assert abs(measured / omega - 1.0) < 1e-5
    else:
        t2 = np.linspace(0.0, 8.0 / omega, 401)
        X2 = truth(m.ode(), m.state_from(Om_g=[1e-6, 0, 0]), t2, np.zeros(7))
        wx2 = X2[:, m.state_slices["Om_g"]][:, 0]
        # w_x = w0 cosh(omega t) for the linearised inverted pendulum
        assert np.allclose(wx2, 1e-6 * np.cosh(omega * t2), rtol=1e-4)


def test_kinematics_total_rate_is_lab_rate() -> None:
    """R = R_psi R_g (thesis, before eq. 12) satisfies R' = R w^ with w = Om_g + psi' Gamma
    (thesis eq. 17): the chain rule dR/dt = dR/dx x' matches at random states and inputs."""
    m = ArposModel(params())
    x = ca.SX.sym("x", m.nx)
    u = ca.SX.sym("u", m.nu)
    Rv = ca.vec(m.attitude_lab(x))
    lhs = ca.mtimes(ca.jacobian(Rv, x), m.xdot(x, u, ca.DM(0, 1)))
    rhs = ca.vec(ca.mtimes(m.attitude_lab(x), hat(m.total_rate(x))))
    F = ca.Function("chk", [x, u], [lhs - rhs])
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.normal(size=4)
        x0 = m.state_from(q / np.linalg.norm(q), rng.normal(size=3), *rng.normal(size=2))
        assert np.max(np.abs(np.asarray(F(x0, rng.normal(size=7))))) < 1e-12


def test_base_translation_quadratic_and_rotating_frame() -> None:
    """Thesis eqs. 12-13: with psi' = 0 and constant base-frame force, b_g(t) =
    b0 + v0 t + 1/2 R_psi M^-1 f t^2 (m_xy = base + body, m_z = vertical stage + body); with
    f = 0 and a spinning base, the lab velocity R_psi nu_g stays constant (the
    -psi' e3 x nu_g term)."""
    P = params(vertical_stage_mass_kg=10.0)
    m = ArposModel(P)
    f = np.array([3.0, -2.0, 1.5])
    x0 = m.state_from(q_g=Q0, Om_g=OM0, psi=0.7, b_g=[1, 2, 0], nu_g=[0.1, -0.05, 0.02])
    t = np.linspace(0.0, 5.0, 11)
    X = truth(m.ode(), x0, t, np.r_[0, 0, 0, f, 0])
    Rpsi = np.array(ca.DM(heading_rotation(0.7)))
    assert np.allclose(P.translational_mass_kg, [70.0, 70.0, 30.0])
    v0 = Rpsi @ x0[m.state_slices["nu_g"]]
    expect = (
        x0[m.state_slices["b_g"]]
        + np.outer(t, v0)
        + 0.5 * np.outer(t**2, Rpsi @ (f / P.translational_mass_kg))
    )
    assert np.max(np.abs(X[:, m.state_slices["b_g"]] - expect)) < 1e-9
    x1 = m.state_from(psi_dot=0.8, nu_g=[0.1, -0.05, 0.02])
    X1 = truth(m.ode(), x1, t, np.zeros(7))
    vlab = np.array([np.array(ca.DM(m.lab_velocity(ca.DM(xk)))).ravel() for xk in X1])
    assert np.max(np.abs(vlab - vlab[0])) < 1e-10
    assert np.max(np.abs(X1[:, m.state_slices["nu_g"]] - x1[m.state_slices["nu_g"]])) > 0.05


def test_base_acceleration_moment_effective_gravity() -> None:
    """With base_acceleration_torque=True and a constant lab acceleration a = R_psi M^-1 f
    (psi' = 0), the body is a pendulum in the effective gravity g e3 - a: the energy
    1/2 w^T J_b w - m_b rho . R^T (g e3 - a) is conserved, while the thesis-form E (which
    ignores the acceleration) is not; without the option the thesis-form E is conserved."""
    P = params()
    f = np.array([60.0, -40.0, 10.0])
    u = np.r_[0, 0, 0, f, 0]
    t = np.linspace(0.0, 10.0, 21)
    mA = ArposModel(P, base_acceleration_torque=True)
    x0 = mA.state_from(q_g=Q0, Om_g=OM0, psi=0.4)
    X = truth(mA.ode(), x0, t, u)
    E, _, Gam, w = invariants(mA, X)
    a_lab = np.array(ca.DM(heading_rotation(0.4))) @ (f / P.translational_mass_kg)
    Rlab = [np.array(ca.DM(mA.attitude_lab(ca.DM(xk)))) for xk in X]
    E_eff = np.array(
        [
            0.5 * wk @ P.inertia_support_kgm2 @ wk
            - 20.0 * RHO @ (Rk.T @ (9.80665 * np.array([0, 0, 1.0]) - a_lab))
            for wk, Rk in zip(w, Rlab, strict=True)
        ]
    )
    assert np.max(np.abs(E_eff - E_eff[0])) < 1e-9 * abs(E_eff[0])
    assert np.max(np.abs(E - E[0])) > 1e-4
    X0 = truth(ArposModel(P).ode(), x0, t, u)
    E0 = invariants(ArposModel(P), X0)[0]
    assert np.max(np.abs(E0 - E0[0])) < 1e-9 * abs(E0[0])


def test_parallel_axis_round_trip_and_layout() -> None:
    """J_b = J_cm + m_b (|rho|^2 I - rho rho^T) (parallel-axis theorem) round-trips; the
    state layout is as documented (15 states, 7 inputs, named ode(x, u, p) -> xdot)."""
    P = params()
    assert np.allclose(P.inertia_cm_kgm2, J_CM, atol=1e-14)
    assert np.allclose(P.inertia_support_kgm2 - J_CM, parallel_axis_term(20.0, RHO))
    m = ArposModel(P, disturbance=True)
    f = m.ode()
    assert f.name_in() == ["x", "u", "p"] and f.name_out() == ["xdot"]
    assert (m.nx, m.nu, m.np) == (15, 7, 6)
    assert len(m.state_names) == 15
    assert [n for n, _ in m.state_layout] == ["q_g", "Om_g", "psi", "psi_dot", "b_g", "nu_g"]
    st = m.unpack(m.state_from(q_g=Q0, psi=0.3))
    assert np.allclose(st.R_g, Rotation.from_quat(Q0[[1, 2, 3, 0]]).as_matrix())
    assert st.psi == pytest.approx(0.3)


def test_bad_parameters_raise_named_errors() -> None:
    """Validation at the API boundary (style.md rule 6)."""
    with pytest.raises(ModelParameterError, match="body_mass_kg"):
        ArposParams(J_CM, -1.0, 50.0, 5.0)
    with pytest.raises(DimensionError, match="cm_offset_m"):
        ArposParams(J_CM, 20.0, 50.0, 5.0, cm_offset_m=[0.0, 0.1])
    with pytest.raises(ModelParameterError, match="exceeds base_mass_kg"):
        ArposParams(J_CM, 20.0, 50.0, 5.0, vertical_stage_mass_kg=60.0)
    with pytest.raises(ModelParameterError, match="gravity_m_s2"):
        ArposParams(J_CM, 20.0, 50.0, 5.0, gravity_m_s2=-9.8)
    with pytest.raises(ModelParameterError, match="base_yaw_inertia_kgm2"):
        ArposParams(J_CM, 20.0, 50.0, 0.0)
    with pytest.raises(ModelParameterError, match="centre of support"):
        # J_b too small for a 1 m offset of 20 kg: the implied CM inertia is not physical
        ArposParams(J_CM, 20.0, 50.0, 5.0, cm_offset_m=[0.0, 0.0, 1.0])
    with pytest.raises(ModelParameterError, match="not positive definite"):
        ArposParams(-J_CM, 20.0, 50.0, 5.0)
    with pytest.raises(ModelParameterError, match="ArposParams"):
        ArposModel("not params")  # type: ignore[arg-type]
    m = ArposModel(params())
    with pytest.raises(StateError, match="unit quaternion"):
        m.state_from(q_g=[1.0, 1.0, 0.0, 0.0])
    with pytest.raises(DimensionError, match="Om_g"):
        m.state_from(Om_g=[0.0, 0.0])
    with pytest.raises(ModelParameterError, match="sym"):
        m.ode(sym="DM")
