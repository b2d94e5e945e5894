"""Tests of dynamics.euler: Euler 3-2-1 angles and their kinematics (lecture eqs. 9-18,
equations.md §1)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from dynamics.errors import ModelParameterError, StateError
from dynamics.euler import (
    GIMBAL_LOCK_MARGIN_RAD,
    b_321,
    binv_321,
    binv_321_function,
    binv_321_lecture,
    body_rate_matrix_function,
    check_euler_margin,
    euler321_rates,
    euler321_to_rot,
    euler_margin_constraint,
    rot_to_euler321,
    rot_x,
    rot_y,
    rot_z,
)
from dynamics.quaternion import quat_from_axis_angle, quat_mul, quat_to_rot
from dynamics.so3 import hat, vee

PROPS = settings(max_examples=60, deadline=None)
# pitch kept 2 margins away from gimbal lock
pitch_max = math.pi / 2 - 2 * GIMBAL_LOCK_MARGIN_RAD
euler = st.tuples(
    st.floats(-math.pi, math.pi), st.floats(-pitch_max, pitch_max), st.floats(-math.pi, math.pi)
).map(np.array)
rate = st.tuples(*(st.floats(-3.0, 3.0),) * 3).map(np.array)

THETA = ca.SX.sym("Theta", 3)
THETA_DOT = ca.SX.sym("Theta_dot", 3)


def _body_rate_function(R_of_theta: ca.SX) -> ca.Function:
    """(Theta, Theta') -> vee(R^T R') and the skew residual of R^T R' (R' by CasADi AD)."""
    R_dot = ca.reshape(ca.jacobian(ca.vec(R_of_theta), THETA) @ THETA_DOT, 3, 3)
    S = R_of_theta.T @ R_dot
    return ca.Function("body_rate", [THETA, THETA_DOT], [vee(S), S + S.T])


PROJECT_R = euler321_to_rot(THETA)
LECTURE_EQ9_R = rot_x(THETA[0]) @ rot_y(THETA[1]) @ rot_z(THETA[2])
BODY_RATE_ZYX = _body_rate_function(PROJECT_R)
BODY_RATE_EQ9 = _body_rate_function(LECTURE_EQ9_R)


@PROPS
@given(euler)
def test_derived_binv_equals_lecture_eq18(Theta: np.ndarray) -> None:
    """Binv derived symbolically from hat(Om) = R^T R' (R = Rz Ry Rx) equals the lecture's
    eq. 18 to 1e-12 relative to |Binv| (which grows as 1/cos theta), and B Binv = I."""
    derived = binv_321(Theta)
    lecture = binv_321_lecture(Theta)
    np.testing.assert_allclose(derived, lecture, atol=1e-12 * np.abs(lecture).max())
    np.testing.assert_allclose(b_321(Theta) @ lecture, np.eye(3), atol=1e-12 / math.cos(Theta[1]))


def test_derived_binv_is_identical_as_a_function() -> None:
    """Beyond values: the SX difference derived - eq. 18 has a zero Jacobian in Theta at
    random points (to 1e-10), i.e. the two expressions are the same function; the derived
    B does not depend on Theta' (it is linear in the rates) and det B = cos theta."""
    diff = binv_321(THETA) - binv_321_lecture(THETA)
    dd = ca.Function("dd", [THETA], [ca.vec(diff), ca.jacobian(ca.vec(diff), THETA)])
    detB = ca.Function("detB", [THETA], [ca.det(b_321(THETA))])
    rng = np.random.default_rng(7)
    for _ in range(20):
        Theta = rng.uniform([-math.pi, -1.5, -math.pi], [math.pi, 1.5, math.pi])
        value, jac = (np.asarray(v) for v in dd(Theta))
        assert np.abs(value).max() < 1e-10 and np.abs(jac).max() < 1e-10
        assert abs(float(detB(Theta)) - math.cos(Theta[1])) < 1e-14
    assert binv_321_function().free_sx() == []


@PROPS
@given(euler, rate)
def test_eq18_holds_for_rz_ry_rx(Theta: np.ndarray, om: np.ndarray) -> None:
    """With R = Rz(psi) Ry(theta) Rx(phi) and Theta' = Binv(Theta) om (eq. 18), R^T R' is
    skew and vee(R^T R') = om to 1e-12 (equations.md §1)."""
    Theta_dot = binv_321_lecture(Theta) @ om
    om_back, skew_residual = (np.asarray(v).ravel() for v in BODY_RATE_ZYX(Theta, Theta_dot))
    assert np.abs(skew_residual).max() < 1e-12
    np.testing.assert_allclose(om_back, om, atol=1e-12 / math.cos(Theta[1]))


def test_lecture_eq9_product_is_inconsistent_with_eq18() -> None:
    """Documented inconsistency of the lecture (equations.md §1): with its eq. 9,
    R = Rx(phi) Ry(theta) Rz(psi), R^T R' is still skew but vee(R^T R') != om for
    Theta' = Binv(Theta) om (eq. 18): at 20 random states the error is O(|om|) (> 0.1 rad/s
    for |om| ~ 1), while the project's Rz Ry Rx reproduces om to 1e-12."""
    rng = np.random.default_rng(11)
    worst_zyx, errors_eq9 = 0.0, []
    for _ in range(20):
        Theta = rng.uniform([-math.pi, -1.2, -math.pi], [math.pi, 1.2, math.pi])
        om = rng.normal(size=3)
        om /= np.linalg.norm(om)
        Theta_dot = binv_321_lecture(Theta) @ om
        om_eq9, skew_eq9 = (np.asarray(v).ravel() for v in BODY_RATE_EQ9(Theta, Theta_dot))
        om_zyx, _ = (np.asarray(v).ravel() for v in BODY_RATE_ZYX(Theta, Theta_dot))
        assert np.abs(skew_eq9).max() < 1e-12  # eq. 9 is a rotation; the mismatch is real
        errors_eq9.append(np.linalg.norm(om_eq9 - om))
        worst_zyx = max(worst_zyx, float(np.linalg.norm(om_zyx - om)))
    assert min(errors_eq9) > 0.1
    assert worst_zyx < 1e-12
    # and eq. 9's own (derived) matrix differs from eq. 18
    B_eq9 = body_rate_matrix_function("xyz")
    Theta = np.array([0.3, -0.4, 1.1])
    assert np.abs(np.linalg.inv(np.asarray(B_eq9(Theta))) - binv_321_lecture(Theta)).max() > 0.1


@PROPS
@given(euler)
def test_rotation_is_the_intrinsic_zyx_sequence(Theta: np.ndarray) -> None:
    """R(Theta) is the intrinsic yaw-pitch-roll sequence: composing the body-fixed rotations
    as quaternions q_z(psi) ⊗ q_y(theta) ⊗ q_x(phi) (an independent construction) gives R;
    rot_to_euler321 inverts euler321_to_rot (|theta| < pi/2)."""
    phi, theta, psi = Theta
    E = np.eye(3)
    q = quat_mul(
        quat_mul(quat_from_axis_angle(E[2], psi), quat_from_axis_angle(E[1], theta)),
        quat_from_axis_angle(E[0], phi),
    )
    R = euler321_to_rot(Theta)
    np.testing.assert_allclose(R, quat_to_rot(q), atol=1e-14)
    back = rot_to_euler321(R)
    # phi and psi are defined modulo 2 pi
    np.testing.assert_allclose(np.angle(np.exp(1j * (back - Theta))), 0.0, atol=1e-9)


def test_euler_rates_integrate_to_the_rotation_matrix_kinematics() -> None:
    """Theta' = euler321_rates(Theta, Om(t)) integrated alongside R' = R Om^ (thesis eq. 1)
    from the same initial attitude: R(Theta(T)) = R(T) to 1e-9 (scipy, rtol 1e-11, T = 3 s,
    pitch stays within +-70 deg)."""

    def om(t: float) -> np.ndarray:
        return np.array([0.5 * math.cos(t), 0.3, -0.4 * math.sin(1.5 * t)])

    Theta0 = np.array([0.2, -0.3, 0.8])
    opts = {"rtol": 1e-11, "atol": 1e-12}
    Th = solve_ivp(lambda t, x: euler321_rates(x, om(t)), (0, 3.0), Theta0, **opts).y
    R = solve_ivp(
        lambda t, y: (y.reshape(3, 3) @ hat(om(t))).ravel(),
        (0, 3.0),
        euler321_to_rot(Theta0).ravel(),
        **opts,
    ).y[:, -1]
    assert np.abs(Th[1]).max() < math.radians(70)
    np.testing.assert_allclose(euler321_to_rot(Th[:, -1]), R.reshape(3, 3), atol=1e-9)


def test_gimbal_lock_is_refused_with_a_pointer_to_quaternions() -> None:
    """Pitch within the margin of +-90 deg raises StateError naming the pitch and pointing to
    the quaternion / rotation-matrix models; just outside it passes. Default margin 1 deg."""
    assert GIMBAL_LOCK_MARGIN_RAD == pytest.approx(math.radians(1.0))
    inside = math.pi / 2 - 0.5 * GIMBAL_LOCK_MARGIN_RAD
    outside = math.pi / 2 - 1.01 * GIMBAL_LOCK_MARGIN_RAD
    with pytest.raises(StateError, match=r"gimbal lock.*quaternion.*R' = R hat\(Om\)"):
        check_euler_margin([0.1, inside, 0.2])
    with pytest.raises(StateError, match=r"Theta0 = .*theta = -89\.5"):
        check_euler_margin([0.0, -inside, 0.0], name="Theta0")
    np.testing.assert_array_equal(check_euler_margin([0.1, outside, 0.2]), [0.1, outside, 0.2])
    with pytest.raises(StateError, match="within 10 deg"):
        check_euler_margin([0.0, math.radians(85.0), 0.0], margin_rad=math.radians(10.0))
    with pytest.raises(ModelParameterError, match="margin_rad"):
        check_euler_margin([0.0, 0.0, 0.0], margin_rad=-0.1)
    with pytest.raises(TypeError, match="euler_margin_constraint"):
        check_euler_margin(ca.SX.sym("Theta", 3))
    with pytest.raises(ModelParameterError, match="order"):
        body_rate_matrix_function("zxz")


def test_margin_constraint_sign_and_symbolic_use() -> None:
    """euler_margin_constraint >= 0 exactly when check_euler_margin accepts; it and
    binv_321 evaluate on SX/MX as on numpy."""
    for pitch_deg in (0.0, 45.0, 88.0, 89.5, -89.5, 90.0):
        Theta = [0.0, math.radians(pitch_deg), 0.0]
        ok = euler_margin_constraint(Theta) >= 0
        try:
            check_euler_margin(Theta)
            accepted = True
        except StateError:
            accepted = False
        assert ok == accepted, pitch_deg
    Theta = np.array([0.4, -0.7, 2.0])
    for kind in (ca.SX, ca.MX):
        x = kind.sym("x", 3)
        f = ca.Function("f", [x], [binv_321(x), euler_margin_constraint(x)])
        Binv, c = f(Theta)
        np.testing.assert_allclose(np.asarray(Binv), binv_321_lecture(Theta), atol=1e-14)
        assert float(c) == pytest.approx(euler_margin_constraint(Theta))
