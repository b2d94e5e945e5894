"""Group axioms over SO(3) and SE(3), and SE(3)-specific tests (equations.md §1).

Each property is written once and run over both groups (as jaxlie's test_group_axioms).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from dynamics.se3 import (
    V_so3,
    ad_se3,
    adjoint_se3,
    exp_se3,
    hat_se3,
    log_se3,
    se3_compose,
    se3_from_rb,
    se3_inverse,
    vee_se3,
)
from dynamics.so3 import exp_so3, hat, left_jacobian_so3, log_so3, vee

PROPS = settings(max_examples=50, deadline=None)


@dataclass(frozen=True)
class Group:
    """A matrix Lie group as seen by the tests."""

    name: str
    dim: int
    identity: np.ndarray
    exp: Callable[[Any], Any]
    log: Callable[[Any], Any]
    compose: Callable[[Any, Any], Any]
    inverse: Callable[[Any], Any]
    adjoint: Callable[[Any], Any]
    hat: Callable[[Any], Any]
    vee: Callable[[Any], Any]


SO3 = Group(
    "SO3", 3, np.eye(3), exp_so3, log_so3, lambda a, b: a @ b, lambda a: a.T, lambda R: R, hat, vee
)
SE3 = Group(
    "SE3",
    6,
    np.eye(4),
    exp_se3,
    log_se3,
    se3_compose,
    se3_inverse,
    adjoint_se3,
    hat_se3,
    vee_se3,
)
GROUPS = pytest.mark.parametrize("group", [SO3, SE3], ids=lambda g: g.name)

finite = st.floats(-5.0, 5.0, allow_nan=False)
unit3 = (
    st.tuples(finite, finite, finite)
    .map(np.array)
    .filter(lambda v: np.linalg.norm(v) > 1e-3)
    .map(lambda v: v / np.linalg.norm(v))
)
angle = st.one_of(
    st.floats(0.0, math.pi - 1e-3), st.floats(0.0, 1e-4), st.floats(math.pi - 1e-3, math.pi - 1e-9)
)
translation = st.tuples(finite, finite, finite).map(np.array)


def tangents(group: Group) -> st.SearchStrategy[np.ndarray]:
    """Tangent vectors with rotation angle in [0, pi) (near 0 and near pi included)."""
    rot = st.builds(lambda a, t: a * t, unit3, angle)
    if group.dim == 3:
        return rot
    return st.builds(lambda w, v: np.concatenate([w, v]), rot, translation)


def elements(group: Group) -> st.SearchStrategy[np.ndarray]:
    return tangents(group).map(group.exp)


def _close(a: Any, b: Any, atol: float = 1e-12) -> None:
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=atol)


@GROUPS
@settings(max_examples=50, deadline=None)
@given(data=st.data())
def test_identity(group: Group, data: st.DataObject) -> None:
    """exp(0) = e and e g = g e = g."""
    g = data.draw(elements(group))
    _close(group.exp(np.zeros(group.dim)), group.identity, 0.0)
    _close(group.compose(g, group.identity), g, 0.0)
    _close(group.compose(group.identity, g), g, 0.0)


@GROUPS
@PROPS
@given(data=st.data())
def test_inverse(group: Group, data: st.DataObject) -> None:
    """g g^-1 = g^-1 g = e and exp(-xi) = exp(xi)^-1."""
    xi = data.draw(tangents(group))
    g = group.exp(xi)
    _close(group.compose(g, group.inverse(g)), group.identity, 1e-12)
    _close(group.compose(group.inverse(g), g), group.identity, 1e-12)
    _close(group.exp(-xi), group.inverse(g), 1e-12)


@GROUPS
@PROPS
@given(data=st.data())
def test_associativity(group: Group, data: st.DataObject) -> None:
    """(a b) c = a (b c)."""
    a, b, c = (data.draw(elements(group)) for _ in range(3))
    _close(group.compose(group.compose(a, b), c), group.compose(a, group.compose(b, c)), 1e-11)


@GROUPS
@PROPS
@given(data=st.data())
def test_exp_is_a_group_element_and_the_matrix_exponential(
    group: Group, data: st.DataObject
) -> None:
    """exp(xi) has R^T R = I, det R = 1 (and last row (0,0,0,1) on SE(3)); it equals scipy's
    expm(hat(xi)), an independent algorithm, to 1e-12 (equations.md §1)."""
    xi = data.draw(tangents(group))
    g = group.exp(xi)
    R = g[:3, :3]
    _close(R.T @ R, np.eye(3), 1e-14)
    assert abs(np.linalg.det(R) - 1.0) < 1e-14
    if group.dim == 6:
        np.testing.assert_array_equal(g[3], [0.0, 0.0, 0.0, 1.0])
    _close(g, scipy.linalg.expm(group.hat(xi)), 1e-12)


@GROUPS
@PROPS
@given(data=st.data())
def test_log_exp_round_trip(group: Group, data: st.DataObject) -> None:
    """log(exp(xi)) = xi to 1e-11 for rotation angles < pi, including within 1e-9 of pi
    (|nu| up to ~9 m/s; measured worst case 5e-15); exp(log(g)) = g to 1e-12."""
    xi = data.draw(tangents(group))
    g = group.exp(xi)
    _close(group.log(g), xi, 1e-11)
    _close(group.exp(group.log(g)), g, 1e-12)


@GROUPS
@PROPS
@given(data=st.data())
def test_hat_vee_round_trip(group: Group, data: st.DataObject) -> None:
    """vee(hat(xi)) = xi exactly."""
    xi = data.draw(tangents(group))
    np.testing.assert_array_equal(group.vee(group.hat(xi)), xi)


@GROUPS
@PROPS
@given(data=st.data())
def test_adjoint(group: Group, data: st.DataObject) -> None:
    """g exp(xi) g^-1 = exp(Ad_g xi) and g hat(xi) g^-1 = hat(Ad_g xi)."""
    g = data.draw(elements(group))
    xi = data.draw(tangents(group))
    Ad = group.adjoint(g)
    lhs = group.compose(group.compose(g, group.exp(xi)), group.inverse(g))
    _close(lhs, group.exp(Ad @ xi), 1e-10)
    _close(g @ group.hat(xi) @ group.inverse(g), group.hat(Ad @ xi), 1e-11)


@GROUPS
def test_exp_is_smooth_at_zero(group: Group) -> None:
    """CasADi AD of exp at 0 is finite and d exp / d xi_i = hat(e_i) (series branch)."""
    x = ca.SX.sym("x", group.dim)
    J = np.asarray(ca.Function("exp_jac", [x], [ca.jacobian(ca.vec(group.exp(x)), x)])(0))
    assert np.all(np.isfinite(J))
    n = group.identity.shape[0]
    for i, e in enumerate(np.eye(group.dim)):
        np.testing.assert_array_equal(J[:, i].reshape(n, n, order="F"), group.hat(e))


@PROPS
@given(tangents(SE3), tangents(SE3))
def test_ad_is_the_lie_bracket_and_the_derivative_of_Ad(xi: np.ndarray, eta: np.ndarray) -> None:
    """ad_xi eta = vee([hat xi, hat eta]) and d/ds Ad_{exp(s xi)} |_0 = ad_xi (CasADi AD)."""
    X, Y = hat_se3(xi), hat_se3(eta)
    _close(ad_se3(xi) @ eta, vee_se3(X @ Y - Y @ X), 1e-11)
    s = ca.SX.sym("s")
    dAd = ca.Function("dAd", [s], [ca.jacobian(ca.vec(adjoint_se3(exp_se3(s * xi))), s)])
    _close(np.asarray(dAd(0.0)).reshape(6, 6, order="F"), ad_se3(xi), 1e-12)


@PROPS
@given(tangents(SE3), st.floats(-2.0, 2.0))
def test_one_parameter_subgroup_solves_the_kinematics(xi: np.ndarray, t: float) -> None:
    """g(t) = g0 exp(t xi) satisfies g' = g hat(xi), i.e. R' = R Om^, b' = R nu (thesis
    eqs. 7-8), with g' computed by CasADi AD in t."""
    g0 = exp_se3(np.array([0.3, -0.2, 1.0, 4.0, -1.0, 2.0]))
    ts = ca.SX.sym("t")
    g = se3_compose(g0, exp_se3(ts * xi))
    f = ca.Function("kin", [ts], [g, ca.reshape(ca.jacobian(ca.vec(g), ts), 4, 4)])
    gn, dg = (np.asarray(v) for v in f(t))
    _close(dg, gn @ hat_se3(xi), 1e-10)


@PROPS
@given(tangents(SO3))
def test_V_is_the_left_jacobian_and_the_integral_of_exp(w: np.ndarray) -> None:
    """V(w) (equations.md §1) = J_l(w) = integral_0^1 exp(s w^) ds (Gauss-Legendre, 30 nodes)."""
    V = V_so3(w)
    _close(V, left_jacobian_so3(w), 0.0)
    nodes, weights = np.polynomial.legendre.leggauss(30)
    integral = sum(
        0.5 * c * exp_so3(0.5 * (x + 1) * w) for x, c in zip(nodes, weights, strict=True)
    )
    _close(V, integral, 1e-13)


def test_pose_constructor_and_symbolic_use() -> None:
    """se3_from_rb builds [R b; 0 1]; exp/log/compose work on SX and MX as on numpy."""
    R = exp_so3(np.array([0.1, 0.2, -0.3]))
    b = np.array([1.0, -2.0, 3.0])
    g = se3_from_rb(R, b)
    np.testing.assert_array_equal(g[:3, :3], R)
    np.testing.assert_array_equal(g[:3, 3], b)
    xi = np.array([0.4, -1.0, 2.0, 1.0, 2.0, 3.0])
    for kind in (ca.SX, ca.MX):
        x = kind.sym("xi", 6)
        f = ca.Function("f", [x], [log_se3(se3_compose(exp_se3(x), se3_inverse(exp_se3(x))))])
        _close(np.asarray(f(xi)).ravel(), np.zeros(6), 1e-13)
