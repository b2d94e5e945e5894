"""Tests of dynamics.yamanaka_ankersen: Tschauner-Hempel model and the YA STM."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from propagation import dop853

from dynamics.cw import ClohessyWiltshire
from dynamics.errors import ModelParameterError
from dynamics.orbits import orbital_period
from dynamics.relative_nonlinear import EllipticRelativeMotion
from dynamics.yamanaka_ankersen import YamanakaAnkersen, th_fundamental_matrix, ya_stm

X0 = np.array([-300.0, 1200.0, 80.0, 0.2, -0.1, 0.05])


@pytest.mark.parametrize(("e", "nu0", "frac"), [(0.3, 0.7, 1.4), (0.05, 4.0, 0.3),
                                                (0.7, 3.0, 2.2)])
def test_stm_equals_integrated_linear_model(e: float, nu0: float, frac: float) -> None:
    """The YA STM (closed-form TH fundamental solution, Yamanaka & Ankersen 2002) equals the
    numerical integration of the linearised time-domain equations (same linear ODE, written
    independently), over up to 2.2 orbits and e up to 0.7."""
    ya = YamanakaAnkersen(a=8e6, e=e)
    T = frac * orbital_period(ya.a)
    xT = dop853(ya.ode(), np.append(X0, nu0), [0.0, T])[-1]
    X1, nu1 = ya.propagate(X0, nu0, T)
    assert nu1 == pytest.approx(xT[6], abs=1e-10)
    np.testing.assert_allclose(X1[:3], xT[:3], rtol=0, atol=1e-6)
    np.testing.assert_allclose(X1[3:], xT[3:6], rtol=0, atol=1e-9)


def test_linear_model_is_jacobian_of_nonlinear() -> None:
    """The Tschauner-Hempel (time-domain) right-hand side is the Jacobian at rho = 0 of the
    exact relative motion (its first-order expansion) for every true anomaly."""
    e = 0.4
    ya, nl = YamanakaAnkersen(8e6, e), EllipticRelativeMotion(8e6, e)
    x, u = ca.SX.sym("x", 7), ca.SX.sym("u", 3)
    p = ca.SX(0, 1)
    Jl = ca.Function("Jl", [x], [ca.jacobian(ya.ode()(x, u, p)[:6], x[:6])])
    Jn = ca.Function("Jn", [x], [ca.jacobian(nl.ode()(x, u, p)[:6], x[:6])])
    for nu in np.linspace(0, 2 * np.pi, 7):
        x0 = np.r_[np.zeros(6), nu]
        np.testing.assert_allclose(np.asarray(Jl(x0)), np.asarray(Jn(x0)), rtol=1e-12,
                                   atol=1e-20)


def test_fundamental_matrix_solves_tschauner_hempel() -> None:
    """Each column of the TH fundamental matrix satisfies x~'' = 3 x~/rho + 2 y~',
    y~'' = -2 x~' (d/dnu, J' = 1/rho^2), checked by central differences in nu."""
    e, h = 0.35, 1e-4

    def psi(nu: float) -> np.ndarray:
        # J(nu) - J(0) via the exact mean-anomaly relation used by ya_stm
        Phi = ya_stm(e, 0.0, nu)  # Psi(nu) Psi(0)^-1; multiply back by Psi(0)
        return Phi[np.ix_([0, 1, 3, 4], [0, 1, 3, 4])] @ th_fundamental_matrix(e, 0.0, 0.0)

    for nu in (0.4, 2.0, 5.5, 8.0):
        P, Pp, Pm = psi(nu), psi(nu + h), psi(nu - h)
        d1 = (Pp - Pm) / (2 * h)
        d2 = (Pp - 2 * P + Pm) / h**2
        rho = 1 + e * np.cos(nu)
        np.testing.assert_allclose(d1[0:2], P[2:4], rtol=1e-6, atol=1e-6)  # x~' = column rows
        np.testing.assert_allclose(d2[0], 3 * P[0] / rho + 2 * P[3], rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(d2[1], -2 * P[2], rtol=1e-5, atol=1e-5)


def test_reduces_to_cw_for_circular_orbit() -> None:
    """With e = 0 the YA STM in LVLH time-domain variables equals the closed-form CW STM
    (nu - nu0 = n t), over more than one orbit."""
    ya = YamanakaAnkersen(a=6.878e6, e=0.0)
    cw = ClohessyWiltshire.from_radius(6.878e6)
    for t in (100.0, 0.6 * cw.period, 1.7 * cw.period):
        np.testing.assert_allclose(ya.stm(0.9, 0.9 + cw.n * t), cw.stm(t), rtol=1e-11,
                                   atol=1e-11 * np.max(np.abs(cw.stm(t))))


def test_stm_composition_and_transform_round_trip() -> None:
    """Phi(nu0 -> nu2) = Phi(nu1 -> nu2) Phi(nu0 -> nu1) (several revolutions), Phi(nu, nu) = I,
    and the TH change of variables is invertible."""
    e = 0.25
    P02 = ya_stm(e, 0.3, 9.0)
    P12, P01 = ya_stm(e, 4.0, 9.0), ya_stm(e, 0.3, 4.0)
    np.testing.assert_allclose(P02, P12 @ P01, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(ya_stm(e, 1.0, 1.0), np.eye(6), atol=1e-14)
    ya = YamanakaAnkersen(8e6, e)
    Xt = ya.to_transformed(X0, 2.0)
    np.testing.assert_allclose(ya.from_transformed(Xt, 2.0), X0, rtol=1e-14)


def test_error_against_nonlinear_is_second_order() -> None:
    """YA is the first-order model of the exact relative motion on an eccentric orbit
    (e = 0.2): its error after one orbit scales as separation^2 (ratio ~4 on halving)."""
    e = 0.2
    ya, nl = YamanakaAnkersen(8e6, e), EllipticRelativeMotion(8e6, e)
    T = orbital_period(ya.a)
    nu0 = 1.0
    errs = []
    for s in (1.0, 0.5, 0.25):
        xnl = dop853(nl.ode(), np.append(s * X0, nu0), [0.0, T])[-1]
        xya, _ = ya.propagate(s * X0, nu0, T)
        errs.append(float(np.linalg.norm(xnl[:3] - xya[:3])))
    assert errs[0] > 1e-3
    for r in (errs[0] / errs[1], errs[1] / errs[2]):
        assert 3.8 < r < 4.2, errs


def test_bad_parameters_raise() -> None:
    """Eccentricity outside [0, 1) and non-positive a raise ModelParameterError."""
    with pytest.raises(ModelParameterError, match="eccentricity"):
        YamanakaAnkersen(a=8e6, e=1.2)
    with pytest.raises(ModelParameterError, match="eccentricity"):
        ya_stm(-0.1, 0.0, 1.0)
    with pytest.raises(ModelParameterError, match="semi-major axis"):
        YamanakaAnkersen(a=0.0, e=0.1)
