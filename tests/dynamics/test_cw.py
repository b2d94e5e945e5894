"""Tests of dynamics.cw: Clohessy-Wiltshire STM, Gramian and analytic transfers."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import quad, solve_ivp

from dynamics.cw import ClohessyWiltshire
from dynamics.errors import ModelParameterError

CW = ClohessyWiltshire.from_radius(6.878e6)  # 500 km circular LEO, n ~ 1.1e-3 rad/s
X0 = np.array([-300.0, 1200.0, 80.0, 0.2, -0.1, 0.05])
XF = np.array([0.0, 50.0, 0.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("frac", [0.01, 0.37, 1.0, 2.6, -0.8])
def test_stm_equals_matrix_exponential(frac: float) -> None:
    """Closed-form CW STM (Clohessy & Wiltshire 1960, Vallado eq. 6-15/6-16) equals
    expm(A t) to 1e-12 relative, for t from 1 % to 2.6 orbits and backwards."""
    t = frac * CW.period
    Phi = CW.stm(t)
    E = scipy.linalg.expm(CW.A * t)
    # compare dimensionless matrices D^-1 Phi D (D = diag(1, 1, 1, n, n, n)): positions in
    # metres and velocities in m/s have entries differing by powers of n ~ 1e-3
    D = np.diag([1, 1, 1, CW.n, CW.n, CW.n])
    Phi_d, E_d = np.linalg.solve(D, Phi @ D), np.linalg.solve(D, E @ D)
    assert np.max(np.abs(Phi_d - E_d)) < 1e-12 * np.max(np.abs(E_d))
    np.testing.assert_allclose(np.asarray(CW.stm_function()(t)), Phi, rtol=1e-14, atol=1e-12)


def test_stm_composition_and_ode() -> None:
    """Semigroup property Phi(t1 + t2) = Phi(t1) Phi(t2), Phi(0) = I, and d/dt Phi = A Phi
    (the ode() Function's Jacobian is A, its input Jacobian B: equations.md §4)."""
    t1, t2 = 1234.5, 0.8 * CW.period
    np.testing.assert_allclose(CW.stm(t1 + t2), CW.stm(t1) @ CW.stm(t2), rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(CW.stm(0.0), np.eye(6), atol=0)
    h = 1e-3
    dPhi = (CW.stm(t1 + h) - CW.stm(t1 - h)) / (2 * h)
    np.testing.assert_allclose(dPhi, CW.A @ CW.stm(t1), rtol=1e-7, atol=1e-12)
    f = CW.ode()
    assert f.name_in() == ["x", "u", "p"] and f.name_out() == ["xdot"]
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 3)
    xd = f(x, u, ca.SX(0, 1))
    np.testing.assert_array_equal(np.asarray(ca.evalf(ca.jacobian(xd, x))), CW.A)
    np.testing.assert_array_equal(np.asarray(ca.evalf(ca.jacobian(xd, u))), CW.B)
    # the three scalar equations of equations.md §4
    n = CW.n
    xdv = np.asarray(f(X0, [1e-4, 2e-4, 3e-4], [])).ravel()
    assert xdv[3] == pytest.approx(3 * n**2 * X0[0] + 2 * n * X0[4] + 1e-4, rel=1e-14)
    assert xdv[4] == pytest.approx(-2 * n * X0[3] + 2e-4, rel=1e-14)
    assert xdv[5] == pytest.approx(-(n**2) * X0[2] + 3e-4, rel=1e-14)


def test_input_response_constant_input() -> None:
    """Gamma(t) = integral_0^t Phi(s) B ds equals the augmented matrix exponential
    expm([[A, B], [0, 0]] t)[:6, 6:] (Van Loan 1978), for short and multi-orbit t."""
    M = np.zeros((9, 9))
    M[:6, :6], M[:6, 6:] = CW.A, CW.B
    for t in (30.0, 0.6 * CW.period, 2.2 * CW.period):
        ref = scipy.linalg.expm(M * t)[:6, 6:]
        np.testing.assert_allclose(CW.input_response(t), ref, rtol=1e-10,
                                   atol=1e-12 * np.max(np.abs(ref)))


@pytest.mark.parametrize("frac", [0.02, 0.5, 1.0, 3.3])
def test_gramian_symmetric_pd_and_van_loan(frac: float) -> None:
    """W(T) is symmetric positive definite (CW is controllable) and equals Van Loan's
    expm([[-A, B B^T], [0, A^T]] T) formula (Van Loan 1978, thm. 1); out-of-plane block
    in closed form: W_zz = (T/2 - sin 2nT / 4n)/n^2, W_zvz = sin^2(nT)/(2 n^2)."""
    T = frac * CW.period
    W = CW.gramian(T)
    np.testing.assert_array_equal(W, W.T)
    assert np.linalg.eigvalsh(W)[0] > 0
    M = np.zeros((12, 12))
    M[:6, :6], M[:6, 6:], M[6:, 6:] = -CW.A, CW.B @ CW.B.T, CW.A.T
    E = scipy.linalg.expm(M * T)
    W_vl = E[6:, 6:].T @ E[:6, 6:]
    np.testing.assert_allclose(W, W_vl, rtol=1e-8, atol=1e-10 * np.max(np.abs(W)))
    n = CW.n
    assert W[2, 2] == pytest.approx((T / 2 - math.sin(2 * n * T) / (4 * n)) / n**2, rel=1e-12)
    assert W[2, 5] == pytest.approx(math.sin(n * T) ** 2 / (2 * n**2),
                                    rel=1e-10, abs=1e-12 * math.sqrt(W[2, 2] * W[5, 5]))
    assert W[5, 5] == pytest.approx(T / 2 + math.sin(2 * n * T) / (4 * n), rel=1e-12)


def test_gramian_short_horizon_limit() -> None:
    """For n T -> 0 the CW Gramian tends to the double integrator's,
    W = [[T^3/3, T^2/2], [T^2/2, T]] per axis (relative correction O((nT)^2))."""
    T = 1e-3 / CW.n
    W = CW.gramian(T)
    di = np.array([[T**3 / 3, T**2 / 2], [T**2 / 2, T]])
    for k in range(3):
        blk = W[np.ix_([k, k + 3], [k, k + 3])]
        np.testing.assert_allclose(blk, di, rtol=1e-5)


@pytest.mark.parametrize("frac", [0.3, 1.4])
def test_min_energy_transfer_closed_loop(frac: float) -> None:
    """u*(t) = B^T Phi(T-t)^T W^-1 d integrated through the CW ODE (DOP853, rtol 1e-12) reaches
    xf, independently of the Gramian formula; its cost integral_0^T |u*|^2 dt (adaptive
    quadrature) equals d^T W^-1 d (minimum-energy control, e.g. Lewis, Optimal Control §4.1)."""
    T = frac * CW.period
    tr = CW.min_energy_transfer(X0, XF, T)
    A, B = CW.A, CW.B
    sol = solve_ivp(lambda t, x: A @ x + B @ tr.control(t), (0.0, T), X0, method="DOP853",
                    rtol=1e-12, atol=1e-10)
    xT = sol.y[:, -1]
    assert np.max(np.abs(xT[:3] - XF[:3])) < 1e-6  # m
    assert np.max(np.abs(xT[3:] - XF[3:])) < 1e-9  # m/s
    J, _ = quad(lambda t: float(tr.control(t) @ tr.control(t)), 0.0, T, epsabs=0,
                epsrel=1e-12, limit=200)
    assert tr.cost == pytest.approx(J, rel=1e-9)
    assert tr.control(np.array([0.0, T])).shape == (2, 3)


def test_min_energy_is_minimal() -> None:
    """Adding any admissible perturbation (a control whose response vanishes at T) can only
    increase the cost: J(u* + delta) = J* + |delta|^2 since u* is orthogonal to it."""
    T = 0.7 * CW.period
    tr = CW.min_energy_transfer(X0, XF, T)
    # delta(t) = c(t) - B^T Phi(T-t)^T W^-1 (integral Phi(T-s) B c(s) ds): zero net response
    c = lambda t: np.array([np.sin(3 * t / T), 0.0, t / T]) * 1e-4  # noqa: E731
    resp = np.array([quad(lambda s, i=i: (CW.stm(T - s) @ CW.B @ c(s))[i], 0, T,
                          epsrel=1e-12)[0] for i in range(6)])
    corr = np.linalg.solve(tr.gramian, resp)

    def delta(t: float) -> np.ndarray:
        return c(t) - CW.B.T @ CW.stm(T - t).T @ corr

    J = quad(lambda t: float(np.sum((tr.control(t) + delta(t)) ** 2)), 0, T, epsrel=1e-12)[0]
    Jd = quad(lambda t: float(delta(t) @ delta(t)), 0, T, epsrel=1e-12)[0]
    assert Jd > 0
    assert J == pytest.approx(tr.cost + Jd, rel=1e-8)


@pytest.mark.parametrize("frac", [0.25, 0.6, 1.3])
def test_two_impulse_reaches_target(frac: float) -> None:
    """Delta-v1 at t = 0, STM coast (checked against expm), Delta-v2 at T lands exactly on
    xf (two-impulse CW targeting, Vallado §6.8)."""
    T = frac * CW.period
    tr = CW.two_impulse_transfer(X0, XF, T)
    x = X0.copy()
    x[3:] += tr.dv1
    x = scipy.linalg.expm(CW.A * T) @ x
    x[3:] += tr.dv2
    np.testing.assert_allclose(x, XF, atol=1e-8)
    assert tr.total_dv == pytest.approx(np.linalg.norm(tr.dv1) + np.linalg.norm(tr.dv2))


def test_two_impulse_against_scalar_cw_solution() -> None:
    """From rest at (0, -y0) to the origin in about half an orbit: the first impulse makes
    the written-out scalar CW position solution (Vallado eq. 6-15, in-plane, from rest
    after the impulse) vanish at T; an in-plane problem needs no out-of-plane impulse."""
    T = math.pi / CW.n * 0.999  # avoid the out-of-plane singularity at exactly pi
    y0 = 1000.0
    tr = CW.two_impulse_transfer([0, -y0, 0, 0, 0, 0], np.zeros(6), T)
    n, s, c = CW.n, math.sin(CW.n * T), math.cos(CW.n * T)
    vx, vy = tr.dv1[0], tr.dv1[1]
    x_T = s / n * vx + 2 * (1 - c) / n * vy
    y_T = -y0 - 2 * (1 - c) / n * vx + (4 * s - 3 * n * T) / n * vy
    assert abs(x_T) < 1e-9 and abs(y_T) < 1e-9
    assert tr.dv1[2] == 0.0


def test_bad_parameters_raise() -> None:
    """Non-positive n, radius or T, and singular two-impulse times raise
    ModelParameterError with an explanatory message."""
    with pytest.raises(ModelParameterError, match="mean motion"):
        ClohessyWiltshire(0.0)
    with pytest.raises(ModelParameterError, match="mean motion"):
        ClohessyWiltshire(-1e-3)
    with pytest.raises(ModelParameterError, match="radius"):
        ClohessyWiltshire.from_radius(-7e6)
    with pytest.raises(ModelParameterError, match="transfer time"):
        CW.gramian(0.0)
    with pytest.raises(ModelParameterError, match="singular two-impulse"):
        CW.two_impulse_transfer(X0, XF, CW.period)
    with pytest.raises(ModelParameterError, match="singular two-impulse"):
        CW.two_impulse_transfer(X0, XF, 0.5 * CW.period)
