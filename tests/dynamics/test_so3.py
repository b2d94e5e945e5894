"""Tests of dynamics.so3: hat/vee, Rodrigues exp, log, Jacobians, dispatch (equations.md §1).

The group axioms (identity, inverse, associativity, exp/log, adjoint) are written once for
SO(3) and SE(3) in test_se3.py.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from dynamics.errors import DimensionError, StateError
from dynamics.so3 import (
    SERIES_T2,
    dexp_inv_so3,
    exp_so3,
    hat,
    left_jacobian_so3,
    log_so3,
    project_to_so3,
    right_jacobian_inv_so3,
    right_jacobian_so3,
    vee,
)

PROPS = settings(max_examples=60, deadline=None)
finite = st.floats(-10.0, 10.0, allow_nan=False)
vec3 = st.tuples(finite, finite, finite).map(np.array)
unit3 = vec3.filter(lambda v: np.linalg.norm(v) > 1e-3).map(lambda v: v / np.linalg.norm(v))
# angles in [0, pi): generic, tiny (series branch), around the series threshold, near pi
angle = st.one_of(
    st.floats(0.0, math.pi - 1e-3),
    st.floats(0.0, 1e-3),
    st.floats(0.5 * math.sqrt(SERIES_T2), 2.0 * math.sqrt(SERIES_T2)),
    st.floats(math.pi - 1e-3, math.pi - 1e-9),
)
rotvec = st.builds(lambda a, t: a * t, unit3, angle)

W_SYM = ca.SX.sym("w", 3)


def _jacobian_function(expr_of_w: ca.SX) -> ca.Function:
    return ca.Function("exp_jac", [W_SYM], [ca.jacobian(ca.vec(expr_of_w), W_SYM)])


EXP_JAC = _jacobian_function(exp_so3(W_SYM))


@PROPS
@given(vec3, vec3)
def test_hat_is_cross_product_and_vee_inverts_it(a: np.ndarray, b: np.ndarray) -> None:
    """hat(a) b = a x b, hat(a) is skew, vee(hat(a)) = a (equations.md §0)."""
    A = hat(a)
    np.testing.assert_allclose(A @ b, np.cross(a, b), atol=1e-12)
    np.testing.assert_array_equal(A, -A.T)
    np.testing.assert_array_equal(vee(A), a)


@PROPS
@given(rotvec)
def test_exp_is_a_rotation_and_equals_matrix_exponential(w: np.ndarray) -> None:
    """Rodrigues (equations.md §1) gives R^T R = I, det R = 1 and equals expm(w^) (scipy
    Pade, an independent algorithm) to 1e-13, including near 0, the series threshold and pi."""
    R = exp_so3(w)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert abs(np.linalg.det(R) - 1.0) < 1e-14
    np.testing.assert_allclose(R, scipy.linalg.expm(hat(w)), atol=1e-13)


@PROPS
@given(rotvec)
def test_log_inverts_exp_near_zero_and_near_pi(w: np.ndarray) -> None:
    """log(exp(w)) = w to 1e-12 for |w| < pi, also within 1e-9 of pi where the axis comes
    from the symmetric part (measured worst case over 8000 samples: 9e-16)."""
    np.testing.assert_allclose(log_so3(exp_so3(w)), w, atol=1e-12)


@pytest.mark.parametrize("axis", [(1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0), (1.0, -2.0, 2.0)])
@pytest.mark.parametrize("eps", [0.0, 1e-14, 1e-9, 1e-6])
def test_log_at_and_near_pi(axis: tuple[float, float, float], eps: float) -> None:
    """At angle pi - eps, log returns (pi - eps) a up to the sign ambiguity at exactly pi,
    and exp(log(R)) = R to 1e-14 (robust symmetric-part branch, equations.md §1)."""
    a = np.asarray(axis) / np.linalg.norm(axis)
    R = exp_so3((math.pi - eps) * a)
    w = log_so3(R)
    np.testing.assert_allclose(exp_so3(w), R, atol=1e-14)
    assert abs(np.linalg.norm(w) - (math.pi - eps)) < 1e-14
    if eps >= 1e-9:
        np.testing.assert_allclose(w, (math.pi - eps) * a, atol=1e-13)


def test_exp_jacobian_at_zero_is_finite_and_equals_hat_of_basis() -> None:
    """CasADi AD of exp at w = 0: d exp / d w_i = hat(e_i) exactly, and the second
    derivative is the symmetrised (hat(e_i) hat(e_j) + hat(e_j) hat(e_i)) / 2, both finite
    (series branch; no sqrt is differentiated at 0)."""
    J = np.asarray(EXP_JAC(np.zeros(3)))
    assert np.all(np.isfinite(J))
    E = np.eye(3)
    for i in range(3):
        np.testing.assert_array_equal(J[:, i].reshape(3, 3, order="F"), hat(E[i]))
    H = ca.Function(
        "exp_hess", [W_SYM], [ca.jacobian(ca.jacobian(ca.vec(exp_so3(W_SYM)), W_SYM), W_SYM)]
    )
    Hn = np.asarray(H(np.zeros(3)))  # rows: (entry, i), cols: j
    assert np.all(np.isfinite(Hn))
    for i in range(3):
        for j in range(3):
            want = 0.5 * (hat(E[i]) @ hat(E[j]) + hat(E[j]) @ hat(E[i]))
            got = Hn[i * 9 : (i + 1) * 9, j].reshape(3, 3, order="F")
            np.testing.assert_allclose(got, want, atol=1e-15)


@PROPS
@given(rotvec)
def test_exp_ad_jacobian_matches_central_differences(w: np.ndarray) -> None:
    """CasADi AD Jacobian of exp_so3 equals central differences (h = 1e-6, error O(h^2))
    to 1e-8, also across the series/closed-form switch at t^2 = SERIES_T2."""
    J = np.asarray(EXP_JAC(w))
    h = 1e-6
    fd = np.column_stack(
        [
            (exp_so3(w + h * e) - exp_so3(w - h * e)).reshape(-1, order="F") / (2 * h)
            for e in np.eye(3)
        ]
    )
    np.testing.assert_allclose(J, fd, atol=1e-8)


def test_log_is_smooth_at_identity() -> None:
    """d log(exp(w)) / dw = I at w = 0 and d log(R)/dR is finite at R = I (CasADi AD)."""
    log_of_exp = ca.Function("le", [W_SYM], [ca.jacobian(log_so3(exp_so3(W_SYM)), W_SYM)])
    np.testing.assert_allclose(np.asarray(log_of_exp(np.zeros(3))), np.eye(3), atol=1e-15)
    R = ca.SX.sym("R", 3, 3)
    dlog = ca.Function("dlog", [R], [ca.jacobian(log_so3(R), ca.vec(R))])
    assert np.all(np.isfinite(np.asarray(dlog(np.eye(3)))))


@PROPS
@given(rotvec, unit3)
def test_left_and_right_jacobians_are_the_derivative_of_exp(w: np.ndarray, d: np.ndarray) -> None:
    """d/ds exp(w + s d) exp(w)^T |_0 = hat(J_l(w) d) and exp(w)^T d/ds exp(w + s d) |_0 =
    hat(J_r(w) d) (definitions of the trivialised differential of exp), via CasADi AD."""
    R = exp_so3(w)
    dR = (np.asarray(EXP_JAC(w)) @ d).reshape(3, 3, order="F")
    np.testing.assert_allclose(dR @ R.T, hat(left_jacobian_so3(w) @ d), atol=1e-12)
    np.testing.assert_allclose(R.T @ dR, hat(right_jacobian_so3(w) @ d), atol=1e-12)


@PROPS
@given(rotvec)
def test_dexp_inv_inverts_the_jacobians(w: np.ndarray) -> None:
    """dexp_inv_so3(w) J_l(w) = I and right_jacobian_inv_so3(w) J_r(w) = I (|w| < pi)."""
    np.testing.assert_allclose(dexp_inv_so3(w) @ left_jacobian_so3(w), np.eye(3), atol=1e-11)
    np.testing.assert_allclose(
        right_jacobian_inv_so3(w) @ right_jacobian_so3(w), np.eye(3), atol=1e-11
    )


def _omega(t: float) -> np.ndarray:
    return np.array([0.3 + 0.2 * math.sin(2 * t), -0.5 * math.cos(t), 0.4 + 0.1 * t])


def test_dexp_inv_integrates_body_and_inertial_kinematics() -> None:
    """RKMK convention check: with R = R0 exp(u), u' = J_r(u)^-1 Om(t) reproduces the body
    kinematics R' = R Om^ (thesis eq. 1), and with R = exp(u) R0, u' = dexp_inv_so3(u) om(t)
    reproduces R' = om^ R; both integrated by scipy (rtol 1e-11) to t = 2 s, |u| ~ 1.3 rad."""
    R0 = exp_so3(np.array([0.2, -0.7, 1.1]))
    T = 2.0
    opts = {"rtol": 1e-11, "atol": 1e-12}

    def body(t: float, y: np.ndarray) -> np.ndarray:
        return (y.reshape(3, 3) @ hat(_omega(t))).reshape(-1)

    def inertial(t: float, y: np.ndarray) -> np.ndarray:
        return (hat(_omega(t)) @ y.reshape(3, 3)).reshape(-1)

    R_body = solve_ivp(body, (0, T), R0.reshape(-1), **opts).y[:, -1].reshape(3, 3)
    R_inertial = solve_ivp(inertial, (0, T), R0.reshape(-1), **opts).y[:, -1].reshape(3, 3)
    u_r = solve_ivp(
        lambda t, u: right_jacobian_inv_so3(u) @ _omega(t), (0, T), np.zeros(3), **opts
    ).y[:, -1]
    u_l = solve_ivp(lambda t, u: dexp_inv_so3(u) @ _omega(t), (0, T), np.zeros(3), **opts).y[:, -1]
    assert 1.0 < np.linalg.norm(u_r) < math.pi
    np.testing.assert_allclose(R0 @ exp_so3(u_r), R_body, atol=1e-9)
    np.testing.assert_allclose(exp_so3(u_l) @ R0, R_inertial, atol=1e-9)


def test_project_to_so3_is_the_polar_factor() -> None:
    """For M = R S with S symmetric positive definite, the nearest rotation is R (polar
    decomposition); a reflected input still returns det = +1."""
    rng = np.random.default_rng(3)
    R = exp_so3(np.array([0.4, 1.9, -0.8]))
    A = rng.normal(size=(3, 3))
    S = A @ A.T + 3 * np.eye(3)
    np.testing.assert_allclose(project_to_so3(R @ S), R, atol=1e-13)
    P = project_to_so3(-np.eye(3))
    assert abs(np.linalg.det(P) - 1.0) < 1e-14


def test_every_casadi_type_and_numpy_give_the_same_values() -> None:
    """The one formula evaluates on SX, MX, DM and numpy; each returns its input's kind."""
    w = np.array([0.3, -1.2, 2.0])
    ref = exp_so3(w)
    assert isinstance(ref, np.ndarray) and ref.shape == (3, 3)
    assert isinstance(exp_so3(ca.DM(w)), ca.DM)
    np.testing.assert_array_equal(np.asarray(exp_so3(ca.DM(w))), ref)
    for kind in (ca.SX, ca.MX):
        x = kind.sym("x", 3)
        out = exp_so3(x)
        assert isinstance(out, kind)
        np.testing.assert_allclose(np.asarray(ca.Function("f", [x], [out])(w)), ref, atol=1e-15)
    np.testing.assert_array_equal(exp_so3(w.reshape(1, 3)), ref)  # row vector accepted
    np.testing.assert_array_equal(exp_so3(list(w)), ref)
    assert vee(ca.SX.sym("W", 3, 3)).shape == (3, 1)


def test_bad_inputs_raise_project_errors() -> None:
    """Wrong sizes raise DimensionError naming the function and argument; NaN -> StateError."""
    with pytest.raises(DimensionError, match="exp_so3: w"):
        exp_so3(np.zeros(4))
    with pytest.raises(DimensionError, match=r"log_so3: R.*\(3, 3\)"):
        log_so3(np.eye(4))
    with pytest.raises(DimensionError, match="hat: w"):
        hat(ca.SX.sym("x", 2))
    with pytest.raises(StateError, match="NaN"):
        exp_so3(np.array([0.0, np.nan, 0.0]))
