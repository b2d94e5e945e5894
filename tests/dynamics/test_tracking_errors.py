"""Tests of dynamics.tracking_errors: thesis Table 3 and the error kinematics h' = h eta (eq. 9)."""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from dynamics.errors import DimensionError, StateError
from dynamics.so3 import hat
from dynamics.tracking_errors import (
    error_pose_h,
    error_twist_eta,
    tracking_error_function,
    tracking_errors,
)

Traj = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


def _random_velocity(rng: np.random.Generator, scale: float) -> Callable[[float], np.ndarray]:
    """A smooth random 3-vector signal: constant + three random sinusoids per axis."""
    c = rng.normal(size=3) * scale
    amp = rng.normal(size=(3, 3)) * scale
    freq = rng.uniform(0.2, 1.5, size=(3, 3))
    ph = rng.uniform(0, 2 * np.pi, size=(3, 3))
    return lambda t: c + np.sum(amp * np.sin(freq * t + ph), axis=1)


def _trajectory(seed: int, T: float) -> Traj:
    """Rigid-body trajectory with R' = R Om^, b' = R nu (thesis eqs. 7-8) for random smooth
    nu(t), Om(t), integrated with DOP853 (rtol 1e-13); returns t -> (b, R, nu, Om)."""
    rng = np.random.default_rng(seed)
    nu_f, om_f = _random_velocity(rng, 0.5), _random_velocity(rng, 0.3)
    R0 = Rotation.random(random_state=seed).as_matrix()
    b0 = rng.normal(size=3) * 10

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        R = y[3:].reshape(3, 3)
        return np.concatenate((R @ nu_f(t), (R @ hat(om_f(t))).ravel()))

    sol = solve_ivp(rhs, (0, T), np.concatenate((b0, R0.ravel())), method="DOP853",
                    rtol=1e-13, atol=1e-13, dense_output=True)

    def at(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        y = sol.sol(t)
        return y[:3], y[3:].reshape(3, 3), nu_f(t), om_f(t)

    return at


CHASER, REFERENCE = _trajectory(1, 12.0), _trajectory(2, 12.0)


def _h(t: float) -> np.ndarray:
    x, Q, _, _ = tracking_errors(*CHASER(t), *REFERENCE(t))
    return np.asarray(error_pose_h(x, Q))


@pytest.mark.parametrize("t", [1.0, 4.3, 7.7, 11.0])
def test_error_kinematics_finite_differences(t: float) -> None:
    """h' = h eta (thesis eq. 9) along random chaser and reference trajectories: 4th-order
    central differences of h(t) (step 1e-2 s, truncation ~1e-9) equal h eta to 1e-7;
    hence x' = Q upsilon (the Om_r x x sign derived in the module docstring) and
    Q' = Q omega^."""
    d = 1e-2
    dh = (8 * (_h(t + d) - _h(t - d)) - (_h(t + 2 * d) - _h(t - 2 * d))) / (12 * d)
    x, Q, ups, om = tracking_errors(*CHASER(t), *REFERENCE(t))
    h = error_pose_h(x, Q)
    eta = error_twist_eta(ups, om)
    np.testing.assert_allclose(dh, h @ eta, rtol=0, atol=1e-7)
    np.testing.assert_allclose(dh[:3, 3], Q @ ups, atol=1e-7)
    np.testing.assert_allclose(dh[:3, :3], Q @ hat(om), atol=1e-7)
    assert np.linalg.norm(Q @ ups) > 0.1  # a nontrivial rate was tested


def test_wrong_sign_would_fail() -> None:
    """Control experiment: with the opposite sign of Om_r x x in upsilon the identity
    x' = Q upsilon fails by ~|2 Om_r x x| (far above the finite-difference error)."""
    t, d = 5.0, 1e-2
    dx = (_h(t + d) - _h(t - d))[:3, 3] / (2 * d)
    b, R, nu, Om = CHASER(t)
    b_r, R_r, nu_r, Om_r = REFERENCE(t)
    x, Q, _, _ = tracking_errors(b, R, nu, Om, b_r, R_r, nu_r, Om_r)
    ups_wrong = nu - Q.T @ (nu_r - np.cross(Om_r, x))
    assert np.linalg.norm(dx - Q @ ups_wrong) == pytest.approx(
        2 * np.linalg.norm(np.cross(Om_r, x)), rel=1e-3)


def test_integrated_error_kinematics_reproduce_errors() -> None:
    """Integrating x' = Q upsilon, Q' = Q omega^ from the initial errors, with upsilon(t),
    omega(t) from Table 3, reproduces x(t), Q(t) over 10 s (independent of differences)."""
    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        _, _, ups, om = tracking_errors(*CHASER(t), *REFERENCE(t))
        Q = y[3:].reshape(3, 3)
        return np.concatenate((Q @ ups, (Q @ hat(om)).ravel()))

    x0, Q0, _, _ = tracking_errors(*CHASER(0.0), *REFERENCE(0.0))
    sol = solve_ivp(rhs, (0, 10.0), np.concatenate((x0, Q0.ravel())), method="DOP853",
                    rtol=1e-11, atol=1e-11)
    x1, Q1, _, _ = tracking_errors(*CHASER(10.0), *REFERENCE(10.0))
    np.testing.assert_allclose(sol.y[:3, -1], x1, atol=1e-8)
    np.testing.assert_allclose(sol.y[3:, -1].reshape(3, 3), Q1, atol=1e-9)


def test_zero_when_on_reference_and_left_invariance() -> None:
    """Errors vanish when the chaser is on the reference; they are left-invariant: moving
    both by the same inertial rigid motion (R -> G R, b -> G b + p) leaves them unchanged."""
    b, R, nu, Om = CHASER(3.0)
    x, Q, ups, om = tracking_errors(b, R, nu, Om, b, R, nu, Om)
    # R comes from an integration: orthogonal to ~1e-13
    np.testing.assert_allclose(x, 0, atol=1e-14)
    np.testing.assert_allclose(Q, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(ups, 0, atol=1e-12)
    np.testing.assert_allclose(om, 0, atol=1e-12)
    G = Rotation.random(random_state=7).as_matrix()
    p = np.array([1.0, -2.0, 3.0])
    b_r, R_r, nu_r, Om_r = REFERENCE(3.0)
    e1 = tracking_errors(b, R, nu, Om, b_r, R_r, nu_r, Om_r)
    e2 = tracking_errors(G @ b + p, G @ R, nu, Om, G @ b_r + p, G @ R_r, nu_r, Om_r)
    for u, v in zip(e1, e2, strict=True):
        np.testing.assert_allclose(u, v, atol=1e-12)
    # h equals g_r^-1 g (thesis eq. 9)
    g = np.block([[R, b[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]])
    g_r = np.block([[R_r, b_r[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]])
    np.testing.assert_allclose(error_pose_h(e1.x, e1.Q), np.linalg.solve(g_r, g), atol=1e-12)


def test_symbolic_and_function_agree_with_numeric() -> None:
    """SX and MX inputs give expressions that evaluate to the numeric result; the builder's
    Function has named inputs/outputs; eta is [omega^ upsilon; 0 0]."""
    num = tracking_errors(*CHASER(2.0), *REFERENCE(2.0))
    f = tracking_error_function()
    assert f.name_in() == ["b", "R", "nu", "Om", "b_r", "R_r", "nu_r", "Om_r"]
    assert f.name_out() == ["x", "Q", "upsilon", "omega"]
    b = ca.SX.sym("b", 3)
    c = CHASER(2.0)
    sx = tracking_errors(b, *c[1:], *REFERENCE(2.0))
    ev = ca.Function("ev", [b], list(sx))(c[0])
    for u, v in zip(num, ev, strict=True):
        np.testing.assert_allclose(np.asarray(v).reshape(np.shape(u)), u, atol=1e-13)
    Om = ca.MX.sym("Om", 3)
    mx = tracking_errors(*c[:3], Om, *REFERENCE(2.0))
    ev = ca.Function("ev", [Om], list(mx))(c[3])
    for u, v in zip(num, ev, strict=True):
        np.testing.assert_allclose(np.asarray(v).reshape(np.shape(u)), u, atol=1e-13)
    eta = error_twist_eta(num.upsilon, num.omega)
    np.testing.assert_allclose(eta[:3, :3], hat(num.omega), atol=0)
    np.testing.assert_allclose(eta[:3, 3], num.upsilon, atol=0)
    np.testing.assert_array_equal(eta[3], 0.0)
    eta_sx = error_twist_eta(ca.SX.sym("u", 3), ca.SX.sym("w", 3))
    assert isinstance(eta_sx, ca.SX) and eta_sx.shape == (4, 4)


def test_bad_input_raises() -> None:
    """Non-rotation attitude matrices and wrong-size vectors raise the project's errors."""
    b, R, nu, Om = CHASER(1.0)
    with pytest.raises(StateError, match="not a rotation matrix"):
        tracking_errors(b, 2 * R, nu, Om, b, R, nu, Om)
    with pytest.raises(DimensionError, match="b_r"):
        tracking_errors(b, R, nu, Om, b[:2], R, nu, Om)
