"""Physics tests of the thesis-form 6-DOF rigid body (thesis eqs. 1-6, equations.md §2-3)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from propagation import truth
from scipy.spatial.transform import Rotation

from dynamics.errors import DimensionError, ModelParameterError, StateError
from dynamics.gravity import EARTH, CentralBody, GravityModel
from dynamics.rigid_body import (
    Attitude,
    RigidBody6DOF,
    RigidBodyParams,
    TumblingTarget,
)

# Asymmetric inertia with products of inertia (principal moments ~ 9.3, 21.0, 26.7 kg m^2)
J_ASYM = np.array([[10.0, 1.2, -0.8], [1.2, 20.0, 0.5], [-0.8, 0.5, 26.0]])
PARAMS = RigidBodyParams(mass_kg=150.0, inertia_kgm2=J_ASYM, name="chaser")
R0 = Rotation.from_rotvec([0.3, -0.5, 0.9]).as_matrix()
OM0 = np.array([0.2, -0.3, 0.15])  # |Om| = 0.39 rad/s, near the unstable middle axis mix

BOTH = [Attitude.QUATERNION, Attitude.ROTATION_MATRIX]


def _series(f: ca.Function, X: np.ndarray, out: str | None = None) -> np.ndarray:
    """Evaluate a one-input Function (output ``out``, default the first) on every row of X."""
    res = f.map(X.shape[0])(x=X.T)
    return np.asarray(res[out or f.name_out(0)]).T.squeeze()


def _rel_drift(series: np.ndarray) -> float:
    ref = series[0]
    scale = np.linalg.norm(ref) if np.ndim(ref) else abs(ref)
    return float(np.max(np.abs(series - ref)) / scale)


# ----------------------------------------------------------------------------- validation


def test_params_validation_messages() -> None:
    """Non-physical mass properties raise ModelParameterError naming value and rule."""
    with pytest.raises(ModelParameterError, match=r"mass_kg = 0.0 kg is invalid.*> 0"):
        RigidBodyParams(0.0, np.eye(3))
    with pytest.raises(ModelParameterError, match=r"mass_kg = -5"):
        RigidBodyParams(-5.0, np.eye(3))
    with pytest.raises(ModelParameterError, match="not symmetric"):
        RigidBodyParams(1.0, [[1.0, 0.1, 0], [0, 1.0, 0], [0, 0, 1.0]])
    with pytest.raises(ModelParameterError, match="not positive definite"):
        RigidBodyParams(1.0, [1.0, 2.0, -0.5])
    with pytest.raises(ModelParameterError, match="triangle inequality"):
        RigidBodyParams(1.0, [1.0, 1.0, 3.0])
    with pytest.raises(ModelParameterError, match="attitude = 'euler'"):
        RigidBody6DOF(PARAMS, attitude="euler")  # type: ignore[arg-type]
    with pytest.raises(ModelParameterError, match="not a gravity model"):
        RigidBody6DOF(PARAMS, gravity="newton")  # type: ignore[arg-type]
    with pytest.raises(ModelParameterError, match="sym = 'DM'"):
        RigidBody6DOF(PARAMS).ode("DM")
    with pytest.raises(ModelParameterError, match="controlled must be False"):
        TumblingTarget(PARAMS, controlled=True)
    assert PARAMS.inertia_kgm2.flags.writeable is False


def test_state_validation_messages() -> None:
    """state_from rejects non-unit quaternions and non-orthogonal R (StateError)."""
    model = RigidBody6DOF(PARAMS)
    with pytest.raises(StateError, match="unit quaternion"):
        model.state_from(np.zeros(3), q_wxyz=[1.0, 0.1, 0.0, 0.0])
    with pytest.raises(StateError, match="not a rotation matrix"):
        model.state_from(np.zeros(3), R=1.01 * np.eye(3))
    with pytest.raises(StateError, match="not a rotation matrix.*det"):
        model.state_from(np.zeros(3), R=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(DimensionError, match="exactly one of R"):
        model.state_from(np.zeros(3))
    with pytest.raises(DimensionError, match="length 3"):
        model.state_from(np.zeros(2), R=np.eye(3))


def test_layout_and_function_contract() -> None:
    """State/control layout by name and the ode(x, u, p) -> xdot contract (equations.md §0)."""
    mq = RigidBody6DOF(PARAMS, attitude=Attitude.QUATERNION)
    mr = RigidBody6DOF(PARAMS, attitude="rotation_matrix")  # type: ignore[arg-type]
    assert (mq.nx, mq.nu, mq.np) == (13, 6, 6)
    assert (mr.nx, mr.nu, mr.np) == (18, 6, 6)
    assert mq.state_slices["q_wxyz"] == slice(3, 7)
    assert mr.state_slices["R"] == slice(3, 12) and mr.state_slices["Om"] == slice(15, 18)
    assert mr.state_names[3:6] == ("R_00", "R_10", "R_20")  # column-major vec(R)
    x = mr.state_from([1.0, 2.0, 3.0], R=R0)
    np.testing.assert_array_equal(x[3:12], R0.flatten(order="F"))
    st = mr.unpack(x)
    np.testing.assert_allclose(st.R, R0, atol=0.0)
    np.testing.assert_allclose(mq.unpack(mq.state_from([1, 2, 3], R=R0)).R, R0, atol=1e-15)
    for sym in ("SX", "MX"):
        f = mq.ode(sym)
        assert f.name_in() == ["x", "u", "p"] and f.name_out() == ["xdot"]
        assert f.is_a("SXFunction") == (sym == "SX")
    tgt = TumblingTarget(PARAMS, disturbance=False)
    assert (tgt.nu, tgt.np) == (0, 0)
    assert tgt.ode().size_in("u") == (0, 1)


def test_sx_and_mx_ode_and_jacobian_agree() -> None:
    """The SX and MX builds of the full-body ODE are the same function (and Jacobian)."""
    model = RigidBody6DOF(PARAMS, gravity=GravityModel.FULL_BODY_J2)
    x = model.state_from([7.0e6, 1.0e5, -2.0e5], R=R0, nu=[10.0, 7.5e3, 3.0], Om=OM0)
    u = np.array([1.0, -2.0, 0.5, 0.01, 0.02, -0.03])
    p = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 1e-3])
    fs, fm = model.ode("SX"), model.ode("MX")
    np.testing.assert_allclose(np.asarray(fs(x, u, p)), np.asarray(fm(x, u, p)), rtol=1e-14)
    js, jm = fs.jacobian(), fm.jacobian()
    a = np.asarray(js(x, u, p, 0)[0])
    b = np.asarray(jm(x, u, p, 0)[0])
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-18)


def test_controls_and_disturbances_enter_newton_euler() -> None:
    """At rest without gravity: nu' = (phi_c + phi_d)/m, Om' = J^-1 (tau_c + tau_d)
    (thesis eqs. 3-4); control and disturbance enter identically."""
    model = RigidBody6DOF(PARAMS)
    x = model.state_from(np.zeros(3), R=R0)
    w = np.array([3.0, -1.5, 0.6, 0.2, -0.1, 0.05])
    f = model.ode()
    xd_u = np.asarray(f(x, w, np.zeros(6))).ravel()
    xd_p = np.asarray(f(x, np.zeros(6), w)).ravel()
    np.testing.assert_allclose(xd_u, xd_p, rtol=0, atol=0)
    sl = model.state_slices
    np.testing.assert_allclose(xd_u[sl["nu"]], w[:3] / PARAMS.mass_kg, rtol=1e-15)
    np.testing.assert_allclose(xd_u[sl["Om"]], np.linalg.solve(J_ASYM, w[3:]), rtol=1e-13)


# ----------------------------------------------------------------------------- torque-free


@pytest.mark.parametrize("attitude", BOTH)
def test_torque_free_conservation(attitude: Attitude) -> None:
    """Torque-free tumbling body (thesis eqs. 5-6 without gravity): R J Om, the kinetic
    energy and m R nu are first integrals (Euler's equations; Goldstein ch. 5).

    Observed with CVODES (Adams) abstol = reltol = 1e-12 over 300 s, |Om| = 0.39 rad/s:
    relative drift of H_spin 1.5e-10, of T 1.5e-9 (quaternion) / 3.5e-10 (rotation
    matrix), of p 9e-10; |q| - 1 stays below 5e-11 and |R^T R - I| below 7e-10.
    Asserted bound: 5e-9.
    """
    model = TumblingTarget(PARAMS, attitude=attitude, disturbance=False)
    x0 = model.state_from([10.0, -5.0, 2.0], R=R0, nu=[0.3, -0.1, 0.2], Om=OM0)
    t = np.linspace(0.0, 300.0, 31)
    X = truth(model.ode(), x0, t)
    H = _series(model.spin_angular_momentum_inertial(), X)
    E = _series(model.energy(), X, "E")
    p = _series(model.linear_momentum_inertial(), X)
    drifts = (_rel_drift(H), _rel_drift(E), _rel_drift(p))
    assert max(drifts) < 5e-9, drifts
    # the tumble is real: body rates change by O(1) relative
    assert np.max(np.abs(X[:, model.state_slices["Om"]] - OM0)) > 0.1
    # the centre of mass moves on a straight line: b(t) = b0 + R0 nu0 t
    b_exact = x0[:3] + np.outer(t, R0 @ np.array([0.3, -0.1, 0.2]))
    np.testing.assert_allclose(X[:, :3], b_exact, atol=1e-8)


def test_axisymmetric_free_precession_analytic() -> None:
    """Axisymmetric body J = diag(I, I, I3): Om_3 is constant and (Om_1, Om_2) rotates at
    the body-cone rate lambda = (I3 - I) Om_3 / I (Goldstein, Classical Mechanics, §5.6)."""
    I, I3 = 10.0, 16.0
    model = RigidBody6DOF(RigidBodyParams(50.0, [I, I, I3]), disturbance=False)
    Om0 = np.array([0.1, 0.0, 0.4])
    x0 = model.state_from(np.zeros(3), q_wxyz=[1, 0, 0, 0], Om=Om0)
    t = np.linspace(0, 100.0, 11)
    X = truth(model.ode(), x0, t, u=np.zeros(6), p=np.zeros(0))
    lam = (I3 - I) * Om0[2] / I
    # sign: Om1' = -lam Om2, Om2' = lam Om1 with J Om' = (J Om) x Om
    expected = np.column_stack([0.1 * np.cos(lam * t), 0.1 * np.sin(lam * t), 0.4 + 0 * t])
    np.testing.assert_allclose(X[:, 10:13], expected, atol=1e-10)


def test_rotation_matrix_and_quaternion_models_agree() -> None:
    """The R' = R Om^ and q' = 1/2 q (x) (0, Om) forms of thesis eq. 2 give one trajectory
    (coupled orbit-attitude, full-body gravity, 1000 s of LEO, tumbling).

    Observed max difference: 1.2e-9 in R, 1.5e-10 rad/s in Om, 4.3e-4 m in b (6e-11
    relative), 5e-6 m/s in nu (7e-10 relative). Asserted: 1e-8, 1e-9 rad/s, 1e-9 and 1e-8
    relative."""
    kw = dict(params=PARAMS, gravity=GravityModel.FULL_BODY, disturbance=False)
    mq = RigidBody6DOF(attitude=Attitude.QUATERNION, **kw)  # type: ignore[arg-type]
    mr = RigidBody6DOF(attitude=Attitude.ROTATION_MATRIX, **kw)  # type: ignore[arg-type]
    r = EARTH.radius + 900e3
    v = np.sqrt(EARTH.mu / r)
    args = dict(
        b=[r, 0, 0], R=R0, nu=R0.T @ np.array([0, v * np.cos(0.8), v * np.sin(0.8)]), Om=OM0
    )
    grid = np.linspace(0.0, 1000.0, 11)
    u = np.array([0.5, 0.0, -0.2, 1e-3, 0.0, 2e-3])
    Xq = truth(mq.ode(), mq.state_from(**args), grid, u=u)
    Xr = truth(mr.ode(), mr.state_from(**args), grid, u=u)
    for k in range(grid.size):
        sq, sr = mq.unpack(Xq[k]), mr.unpack(Xr[k])
        assert np.max(np.abs(sq.R - sr.R)) < 1e-8
        assert np.max(np.abs(sq.Om - sr.Om)) < 1e-9
        assert np.linalg.norm(sq.b - sr.b) < 1e-9 * np.linalg.norm(sr.b)
        assert np.linalg.norm(sq.nu - sr.nu) < 1e-8 * np.linalg.norm(sr.nu)


# ----------------------------------------------------------------------------- gravity


def test_coupled_orbit_attitude_conservation_strong_coupling() -> None:
    """Full-body gravity (equations.md §3): total energy T + V(b, R) and total angular
    momentum b x m v + R J Om are conserved, while spin and orbital angular momentum are
    exchanged (V is invariant under rotations about the centre: Noether).

    Non-dimensional (mu = m = 1, r ~ 3, J ~ 0.1-0.3) so that the coupling is strong; for a
    spacecraft in LEO the exchange is ~1e-13 of the orbital momentum. Observed with
    CVODES 1e-12 over ~1.2 orbits (period ~33): relative drift of E 1e-10, of H 7e-11
    (both models), while the spin momentum changes by 2e-2 of |H|. Asserted bound: 1e-9.
    """
    body = CentralBody(mu=1.0, radius=0.1, name="unit")
    params = RigidBodyParams(
        1.0, np.array([[0.12, 0.02, 0.0], [0.02, 0.2, -0.01], [0.0, -0.01, 0.29]])
    )
    for attitude in BOTH:
        model = TumblingTarget(
            params,
            attitude=attitude,
            gravity="full_body",  # type: ignore
            central_body=body,
            disturbance=False,
        )
        x0 = model.state_from(
            [3.0, 0.0, 0.0], R=R0, nu=R0.T @ np.array([0.0, 0.55, 0.1]), Om=[0.05, -0.1, 0.2]
        )
        X = truth(model.ode(), x0, np.linspace(0.0, 40.0, 41))
        E = _series(model.energy(), X, "E")
        H = _series(model.inertial_angular_momentum(), X)
        Hs = _series(model.spin_angular_momentum_inertial(), X)
        assert _rel_drift(E) < 1e-9
        assert _rel_drift(H) < 1e-9
        assert np.max(np.abs(Hs - Hs[0])) / np.linalg.norm(H[0]) > 1e-3  # exchange happens


def test_full_body_energy_conserved_in_leo() -> None:
    """Spacecraft in LEO with full-body gravity and J2 (equations.md §3): the energy
    T + V (V = full-body potential + m V_J2) is conserved, and so is H_z (the J2 field is
    axisymmetric about z) while H_x, H_y are not.

    Observed with CVODES 1e-12 over 2000 s (~1/3 orbit): relative drift of E 5e-10, of
    H_z 2e-10 (relative to |H|); H_x changes by 1e-3 of |H|. Asserted: 2e-9 and 1e-9.
    (The body-frame velocity of the thesis form rotates with the 0.39 rad/s tumble at
    7.5 km/s, which is what limits the accuracy here, not the gravity model.)"""
    model = RigidBody6DOF(PARAMS, gravity=GravityModel.FULL_BODY_J2, disturbance=False)
    r = EARTH.radius + 700e3
    v = np.sqrt(EARTH.mu / r)
    x0 = model.state_from(
        [r, 0, 0], R=R0, nu=R0.T @ np.array([0, v * np.cos(1.2), v * np.sin(1.2)]), Om=OM0
    )
    X = truth(model.ode(), x0, np.linspace(0.0, 2000.0, 21), u=np.zeros(6))
    E = _series(model.energy(), X, "E")
    H = _series(model.inertial_angular_momentum(), X)
    assert _rel_drift(E) < 2e-9
    assert np.max(np.abs(H[:, 2] - H[0, 2])) / np.linalg.norm(H[0]) < 1e-9
    assert np.max(np.abs(H[:, 0] - H[0, 0])) / np.linalg.norm(H[0]) > 1e-6


def test_point_mass_orbit_is_keplerian() -> None:
    """Point-mass gravity with body-frame velocity (thesis eqs. 1, 3) reproduces a circular
    Kepler orbit while the body tumbles: |b| constant, back to start after one period.
    Observed: |b| constant to 2.6e-9 relative, closure 8 cm after one period (5677 s).
    Asserted: 1e-8 and 0.5 m."""
    model = RigidBody6DOF(PARAMS, gravity=GravityModel.POINT_MASS, disturbance=False)
    r = EARTH.radius + 500e3
    v = np.sqrt(EARTH.mu / r)
    period = 2 * np.pi / EARTH.mean_motion(r)
    x0 = model.state_from([r, 0, 0], R=R0, nu=R0.T @ np.array([0.0, v, 0.0]), Om=OM0)
    X = truth(model.ode(), x0, np.linspace(0.0, period, 9), u=np.zeros(6))
    np.testing.assert_allclose(np.linalg.norm(X[:, :3], axis=1), r, rtol=1e-8)
    assert np.linalg.norm(X[-1, :3] - x0[:3]) < 0.5


def test_quaternion_norm_stabilisation() -> None:
    """With k > 0 the term k (1 - |q|^2) q drives |q| back to 1 (d|q|^2/dt = 2k(1-|q|^2)|q|^2),
    leaving the unit-sphere dynamics unchanged."""
    model = RigidBody6DOF(PARAMS, quaternion_norm_gain=0.5, disturbance=False)
    x0 = model.state_from(np.zeros(3), R=R0, Om=OM0)
    x0[3:7] *= 1.05
    X = truth(model.ode(), x0, np.linspace(0.0, 30.0, 4), u=np.zeros(6))
    assert abs(np.linalg.norm(X[-1, 3:7]) - 1.0) < 1e-5
    with pytest.raises(ModelParameterError, match="quaternion_norm_gain"):
        RigidBody6DOF(PARAMS, quaternion_norm_gain=-1.0)
