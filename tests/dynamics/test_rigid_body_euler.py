"""Tests of the lecture-form 6-DOF model (lecture eqs. 19-22, equations.md §2)."""

from __future__ import annotations

import numpy as np
import pytest
from propagation import truth

from dynamics.errors import ModelParameterError, StateError
from dynamics.gravity import EARTH, GravityModel
from dynamics.quaternion import quat_from_axis_angle
from dynamics.rigid_body import Attitude, RigidBody6DOF, RigidBodyParams
from dynamics.rigid_body_euler import EulerRigidBody

J = np.array([[12.0, 0.5, -0.3], [0.5, 18.0, 0.2], [-0.3, 0.2, 22.0]])
PARAMS = RigidBodyParams(80.0, J, name="lecture craft")


def test_agrees_with_quaternion_model() -> None:
    """Lecture eqs. 19-22 (inertial v, Euler angles) and thesis eqs. 1-4 (body nu,
    quaternion) are two coordinate forms of one motion: LEO point-mass orbit, tumble with a
    body torque, 60 s, pitch stays within [-75, 75] deg (it reaches -67 deg;
    yaw winds through 600 deg).

    Observed max difference: 6e-11 in R, 1e-13 rad/s in omega, 1.8e-6 m in r, 7e-8 m/s in
    v. Asserted: 1e-9, 1e-11 rad/s, 1e-4 m, 1e-6 m/s."""
    lec = EulerRigidBody(PARAMS)
    quat = RigidBody6DOF(PARAMS, gravity=GravityModel.POINT_MASS, disturbance=False)
    rr = EARTH.radius + 600e3
    vc = np.sqrt(EARTH.mu / rr)
    x0 = lec.state_from(
        r=[rr, 0, 0],
        Theta=np.radians([20.0, -15.0, 40.0]),
        v=[0, vc * np.cos(0.5), vc * np.sin(0.5)],
        omega=[0.08, -0.05, 0.1],
    )
    tau = np.array([0.02, -0.01, 0.015])
    grid = np.linspace(0.0, 60.0, 13)
    XL = truth(lec.ode(), x0, grid, np.r_[0.0, 0.0, 0.0, tau], np.zeros(0))
    XQ = truth(quat.ode(), lec.to_6dof_state(x0, quat), grid, np.r_[0.0, 0.0, 0.0, tau], [])
    for xl, xq in zip(XL, XQ, strict=True):
        assert abs(np.degrees(xl[4])) < 75.0
        xq_from_l = lec.to_6dof_state(xl, quat)
        sl, sq = quat.unpack(xq_from_l), quat.unpack(xq)
        assert np.max(np.abs(sl.R - sq.R)) < 1e-9
        assert np.max(np.abs(sl.Om - sq.Om)) < 1e-11
        assert np.max(np.abs(sl.b - sq.b)) < 1e-4
        assert np.max(np.abs(sl.R @ sl.nu - sq.R @ sq.nu)) < 1e-6
    # and back: the Euler state recovered from the quaternion trajectory (angles mod 2 pi)
    back = lec.from_6dof_state(quat, XQ[-1])
    d_angle = np.angle(np.exp(1j * (back[3:6] - XL[-1, 3:6])))
    np.testing.assert_allclose(d_angle, 0.0, atol=1e-9)
    np.testing.assert_allclose(back[6:], XL[-1, 6:], rtol=1e-9, atol=1e-9)


def test_external_force_is_inertial() -> None:
    """f_ext is in the inertial frame (equations.md §2): v' = f_ext / m for any attitude."""
    model = EulerRigidBody(PARAMS, gms=(), positions_m=())
    f = model.ode()
    u = np.array([3.0, -2.0, 1.0, 0.0, 0.0, 0.0])
    for Theta in ([0.0, 0.0, 0.0], [0.7, -0.4, 2.0]):
        x = model.state_from(r=[1.0, 2.0, 3.0], Theta=Theta)
        xdot = np.asarray(f(x, u, [])).ravel()
        np.testing.assert_allclose(xdot[6:9], u[:3] / PARAMS.mass_kg, rtol=1e-15)


def test_energy_conserved_two_fixed_attractors() -> None:
    """Torque-free body between two fixed point masses (lecture eq. 20): T + V conserved,
    with V = -sum G m_i m / |r_i - r|. Observed relative drift 1e-15 over 200 s (inertial
    velocity: no fast rotating components, unlike the body-frame form). Asserted: 1e-11."""
    model = EulerRigidBody(
        PARAMS, gms=(EARTH.mu, 0.3 * EARTH.mu), positions_m=((0.0, 0.0, 0.0), (2e7, 5e6, 0.0))
    )
    rr = EARTH.radius + 800e3
    x0 = model.state_from(
        r=[rr, 0, 0], Theta=[0.1, 0.2, 0.3], v=[0, 7.4e3, 500.0], omega=[0.01, 0.02, -0.015]
    )
    X = truth(model.ode(), x0, np.linspace(0, 200.0, 11), np.zeros(6), np.zeros(0))
    E = np.asarray(model.energy().map(X.shape[0])(X.T, np.zeros((0, X.shape[0])))[0]).ravel()
    assert np.max(np.abs(E - E[0])) / abs(E[0]) < 1e-11


def test_attractor_positions_as_parameters() -> None:
    """positions_m=None moves r_i into p = [r_1, ..., r_n]; same dynamics as fixed ones."""
    pos = ((0.0, 0.0, 0.0), (3.8e8, 1e7, -2e6))
    gms = (EARTH.mu, 4.9028e12)
    fixed = EulerRigidBody(PARAMS, gms=gms, positions_m=pos)
    free = EulerRigidBody(PARAMS, gms=gms, positions_m=None)
    assert free.np == 6 and free.parameter_layout == (("r_1", 3), ("r_2", 3))
    x = fixed.state_from(r=[7e6, 1e5, 0], Theta=[0.2, 0.1, -0.3], v=[10, 7e3, 0])
    u = np.array([1.0, 0, 0, 0, 0.1, 0])
    a = np.asarray(fixed.ode()(x, u, [])).ravel()
    b = np.asarray(free.ode("MX")(x, u, np.ravel(pos))).ravel()
    np.testing.assert_allclose(a, b, rtol=1e-15)


def test_gimbal_lock_refused_with_pointer_to_quaternion_model() -> None:
    """Binv (lecture eq. 18) is singular at cos(theta) = 0: states within the margin raise
    StateError naming the quaternion / rotation-matrix model."""
    model = EulerRigidBody(PARAMS)
    with pytest.raises(StateError, match=r"gimbal lock.*RigidBody6DOF"):
        model.state_from(r=[7e6, 0, 0], Theta=[0.0, np.radians(89.5), 0.0])
    with pytest.raises(StateError, match="gimbal lock"):
        model.check_state(np.r_[7e6, 0, 0, 0.3, -np.radians(90.0), 0.1, np.zeros(6)])
    strict = EulerRigidBody(PARAMS, gimbal_margin_rad=np.radians(10.0))
    with pytest.raises(StateError, match="within 10 deg"):
        strict.state_from(r=[7e6, 0, 0], Theta=[0.0, np.radians(85.0), 0.0])
    # a quaternion state pitched up by 90 deg cannot be converted to Euler angles
    quat = RigidBody6DOF(PARAMS, attitude=Attitude.QUATERNION)
    q = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.pi / 2)
    with pytest.raises(StateError, match="gimbal lock"):
        model.from_6dof_state(quat, quat.state_from(b=[7e6, 0, 0], q_wxyz=q))
    assert model.check_state(np.r_[7e6, 0, 0, 0.3, np.radians(88.0), 0.1, np.zeros(6)]).size == 12


def test_parameter_validation() -> None:
    """Bad gravity data and margins raise ModelParameterError with the rule."""
    with pytest.raises(ModelParameterError, match=r"gms\[1\] = -1.0"):
        EulerRigidBody(PARAMS, gms=(EARTH.mu, -1.0), positions_m=((0, 0, 0), (1, 0, 0)))
    with pytest.raises(ModelParameterError, match="one finite 3-vector per entry of gms"):
        EulerRigidBody(PARAMS, gms=(EARTH.mu, 1.0))
    with pytest.raises(ModelParameterError, match=r"gimbal_margin_rad.*\[0, pi/2\)"):
        EulerRigidBody(PARAMS, gimbal_margin_rad=2.0)
    with pytest.raises(ModelParameterError, match="params must be a RigidBodyParams"):
        EulerRigidBody(80.0)  # type: ignore[arg-type]
    m = EulerRigidBody(PARAMS, controlled=False)
    assert (m.nx, m.nu, m.np) == (12, 0, 0)
    assert m.ode().name_in() == ["x", "u", "p"]
    assert m.state_names[3:6] == ("phi", "theta", "psi")
