"""Tests of dynamics.quaternion: Hamilton algebra, rotations, exp/log, kinematics, slerp, MRPs.

Conventions: scalar-first (w, x, y, z), Hamilton product, R(q) body -> inertial
(equations.md §0).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from dynamics.errors import ModelParameterError, StateError
from dynamics.quaternion import (
    mrp_to_quat,
    quat_conj,
    quat_exp,
    quat_from_axis_angle,
    quat_kinematics,
    quat_log,
    quat_mul,
    quat_normalize,
    quat_slerp,
    quat_to_mrp,
    quat_to_rot,
    rot_to_quat,
)
from dynamics.so3 import exp_so3, hat

PROPS = settings(max_examples=60, deadline=None)
finite = st.floats(-5.0, 5.0, allow_nan=False)
unit_quat = (
    st.tuples(finite, finite, finite, finite)
    .map(np.array)
    .filter(lambda q: np.linalg.norm(q) > 1e-2)
    .map(lambda q: q / np.linalg.norm(q))
)
unit3 = (
    st.tuples(finite, finite, finite)
    .map(np.array)
    .filter(lambda v: np.linalg.norm(v) > 1e-3)
    .map(lambda v: v / np.linalg.norm(v))
)
angle = st.one_of(
    st.floats(0.0, math.pi - 1e-3), st.floats(0.0, 1e-4), st.floats(math.pi - 1e-3, math.pi)
)
rotvec = st.builds(lambda a, t: a * t, unit3, angle)


def _same_rotation(p: np.ndarray, q: np.ndarray, atol: float) -> None:
    """p = +-q (a unit quaternion and its negative are the same rotation)."""
    err = min(np.abs(p - q).max(), np.abs(p + q).max())
    assert err <= atol, f"{p} != +-{q} (error {err:.3g})"


@PROPS
@given(unit_quat, unit_quat)
def test_rotation_of_product_is_product_of_rotations(p: np.ndarray, q: np.ndarray) -> None:
    """R(p ⊗ q) = R(p) R(q) (Hamilton product, body -> inertial, equations.md §0)."""
    np.testing.assert_allclose(
        quat_to_rot(quat_mul(p, q)), quat_to_rot(p) @ quat_to_rot(q), atol=1e-14
    )


@PROPS
@given(unit_quat)
def test_conjugate_is_inverse_and_rotation_is_orthogonal(q: np.ndarray) -> None:
    """q ⊗ q* = (1, 0, 0, 0), R(q*) = R(q)^T, R(q)^T R(q) = I, det R = 1."""
    np.testing.assert_allclose(quat_mul(q, quat_conj(q)), [1.0, 0, 0, 0], atol=1e-15)
    R = quat_to_rot(q)
    np.testing.assert_allclose(quat_to_rot(quat_conj(q)), R.T, atol=1e-15)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert abs(np.linalg.det(R) - 1.0) < 1e-14


@PROPS
@given(unit_quat)
def test_matches_scipy_convention(q: np.ndarray) -> None:
    """R(q) equals scipy's Rotation.from_quat (scalar-last input there) as_matrix(): an
    independent implementation of the Hamilton, active (body -> inertial) convention."""
    ref = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    np.testing.assert_allclose(quat_to_rot(q), ref, atol=1e-14)


@PROPS
@given(unit_quat)
def test_rot_to_quat_round_trip_up_to_sign(q: np.ndarray) -> None:
    """rot_to_quat(R(q)) = +-q to 1e-14 and has w >= 0 (Shepperd/Markley, all branches)."""
    p = rot_to_quat(quat_to_rot(q))
    _same_rotation(p, q, 1e-14)
    assert p[0] >= 0.0


@pytest.mark.parametrize(
    "R",
    [
        np.eye(3),
        np.diag([1.0, -1.0, -1.0]),
        np.diag([-1.0, 1.0, -1.0]),
        np.diag([-1.0, -1.0, 1.0]),
        exp_so3(np.array([1.0, 1.0, 0.0]) / math.sqrt(2) * (math.pi - 1e-12)),
        exp_so3(np.array([1e-13, 0.0, 0.0])),
    ],
)
def test_rot_to_quat_at_half_turns_and_identity(R: np.ndarray) -> None:
    """180-degree rotations (trace -1) and near-identity: R(rot_to_quat(R)) = R to 1e-15,
    and the SX formula gives the same quaternion as numpy."""
    q = rot_to_quat(R)
    np.testing.assert_allclose(quat_to_rot(q), R, atol=1e-15)
    Rs = ca.SX.sym("R", 3, 3)
    np.testing.assert_allclose(
        np.asarray(ca.Function("r2q", [Rs], [rot_to_quat(Rs)])(R)).ravel(), q, atol=0
    )


@PROPS
@given(rotvec)
def test_quat_exp_agrees_with_exp_so3_and_log_inverts_it(w: np.ndarray) -> None:
    """R(quat_exp(w)) = exp_so3(w) (equations.md §1) and quat_log(quat_exp(w)) = w for
    |w| < pi (to 1e-11; at exactly pi the sign of w is ambiguous, checked up to exp)."""
    q = quat_exp(w)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-15
    np.testing.assert_allclose(quat_to_rot(q), exp_so3(w), atol=1e-14)
    if np.linalg.norm(w) < math.pi - 1e-9:
        np.testing.assert_allclose(quat_log(q), w, atol=1e-11)
    np.testing.assert_allclose(exp_so3(quat_log(q)), exp_so3(w), atol=1e-14)


def test_quat_exp_and_log_are_smooth_at_zero() -> None:
    """CasADi AD at w = 0: d quat_exp / dw = [0; I/2] and d quat_log / dq at (1,0,0,0) is
    [0, 2 I] (finite, series branches)."""
    w = ca.SX.sym("w", 3)
    J = np.asarray(ca.Function("qe_jac", [w], [ca.jacobian(quat_exp(w), w)])(np.zeros(3)))
    np.testing.assert_array_equal(J, np.vstack([np.zeros((1, 3)), 0.5 * np.eye(3)]))
    q = ca.SX.sym("q", 4)
    Jl = np.asarray(ca.Function("ql_jac", [q], [ca.jacobian(quat_log(q), q)])([1.0, 0, 0, 0]))
    np.testing.assert_allclose(Jl, np.hstack([np.zeros((3, 1)), 2 * np.eye(3)]), atol=1e-15)


@PROPS
@given(unit3, st.floats(-2 * math.pi, 2 * math.pi))
def test_axis_angle_is_exp_of_rotation_vector(axis: np.ndarray, a: float) -> None:
    """quat_from_axis_angle(e, a) = quat_exp(a e) (same sign convention, any a)."""
    np.testing.assert_allclose(quat_from_axis_angle(axis, a), quat_exp(a * axis), atol=1e-14)


def test_kinematics_integrates_to_the_exponential() -> None:
    """For constant body rate Om, q' = q ⊗ (0, Om)/2 integrated by scipy (DOP853, rtol 1e-12)
    from q0 gives the analytic q0 ⊗ quat_exp(Om t) to 1e-10 at t = 10 s (|Om| t ~ 12 rad)."""
    q0 = quat_normalize(np.array([0.3, -0.5, 0.7, 0.2]))
    Om = np.array([0.4, -1.0, 0.5])
    T = 10.0
    sol = solve_ivp(
        lambda t, q: quat_kinematics(q, Om), (0, T), q0, method="DOP853", rtol=1e-12, atol=1e-14
    )
    np.testing.assert_allclose(sol.y[:, -1], quat_mul(q0, quat_exp(Om * T)), atol=1e-10)


@PROPS
@given(unit_quat, st.tuples(finite, finite, finite).map(np.array))
def test_kinematics_is_consistent_with_rotation_matrix_kinematics(
    q: np.ndarray, Om: np.ndarray
) -> None:
    """d/dt R(q) along q' = quat_kinematics(q, Om) equals R Om^ (thesis eq. 1), with the
    chain rule evaluated by CasADi AD."""
    qs = ca.SX.sym("q", 4)
    dR = ca.Function("dR", [qs], [ca.jacobian(ca.vec(quat_to_rot(qs)), qs)])
    Rdot = (np.asarray(dR(q)) @ quat_kinematics(q, Om)).reshape(3, 3, order="F")
    np.testing.assert_allclose(Rdot, quat_to_rot(q) @ hat(Om), atol=1e-12)


@PROPS
@given(unit_quat, unit_quat, st.floats(0.0, 1.0))
def test_slerp_moves_at_constant_rate_on_the_shortest_arc(
    q0: np.ndarray, q1: np.ndarray, s: float
) -> None:
    """slerp(0) = q0, slerp(1) = +-q1; the rotation angle from q0 grows linearly, s theta,
    with theta <= pi (shortest arc); replacing q1 by -q1 changes nothing."""
    qs = quat_slerp(q0, q1, s)
    assert abs(np.linalg.norm(qs) - 1.0) < 1e-14
    theta = np.linalg.norm(quat_log(quat_mul(quat_conj(q0), q1)))
    assert theta <= math.pi + 1e-12
    travelled = np.linalg.norm(quat_log(quat_mul(quat_conj(q0), qs)))
    assert abs(travelled - s * theta) < 1e-9
    np.testing.assert_allclose(quat_slerp(q0, -q1, s), qs, atol=1e-12)
    ends = quat_slerp(q0, q1, [0.0, 1.0])
    np.testing.assert_allclose(ends[0], q0, atol=1e-14)
    _same_rotation(ends[1], q1, 1e-12)


@PROPS
@given(rotvec)
def test_mrp_definition_and_round_trip(w: np.ndarray) -> None:
    """sigma = axis tan(angle/4) (Schaub & Junkins; Basilisk sigma_BN), |sigma| <= 1 for the
    shortest set, and mrp_to_quat(quat_to_mrp(q)) = +-q."""
    t = np.linalg.norm(w)
    q = quat_exp(w)
    sigma = quat_to_mrp(q)
    if t > 0:
        expected = w / t * math.tan(t / 4)
        if abs(t - math.pi) < 1e-9:
            # At exactly 180 deg both MRP sets have unit norm and are the same rotation:
            # the shortest set is defined only up to sign there.
            expected = expected * np.sign(expected @ sigma)
        np.testing.assert_allclose(sigma, expected, atol=1e-14)
    assert np.linalg.norm(sigma) <= 1.0 + 1e-15
    _same_rotation(mrp_to_quat(sigma), q, 1e-14)


def test_symbolic_and_numeric_paths_agree() -> None:
    """quat_mul and quat_to_rot on SX and MX evaluate to the numpy results."""
    p = quat_normalize(np.array([1.0, 2.0, -0.5, 0.3]))
    q = quat_normalize(np.array([-0.2, 0.1, 0.9, 0.4]))
    for kind in (ca.SX, ca.MX):
        a, b = kind.sym("a", 4), kind.sym("b", 4)
        f = ca.Function("f", [a, b], [quat_mul(a, b), quat_to_rot(a)])
        pq, R = f(p, q)
        np.testing.assert_allclose(np.asarray(pq).ravel(), quat_mul(p, q), atol=1e-15)
        np.testing.assert_allclose(np.asarray(R), quat_to_rot(p), atol=1e-15)


def test_bad_inputs_raise_project_errors() -> None:
    """Non-unit axis -> ModelParameterError; non-unit slerp input -> StateError."""
    with pytest.raises(ModelParameterError, match="axis.*unit vector"):
        quat_from_axis_angle([1.0, 1.0, 0.0], 0.3)
    with pytest.raises(StateError, match="q1.*unit quaternion"):
        quat_slerp([1.0, 0, 0, 0], [2.0, 0, 0, 0], 0.5)
