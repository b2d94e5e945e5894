"""Tests of dynamics.relative_nonlinear against two independently propagated Kepler orbits."""

from __future__ import annotations

import numpy as np
import pytest
from propagation import dop853
from scipy.integrate import solve_ivp

from dynamics.cw import ClohessyWiltshire
from dynamics.errors import ModelParameterError
from dynamics.frames import inertial_to_lvlh, lvlh_rotation, lvlh_to_inertial
from dynamics.gravity import EARTH
from dynamics.orbits import (
    OrbitElements,
    cartesian_to_elements,
    elements_to_cartesian,
    kepler_propagate,
    orbital_period,
    two_body_ode,
)
from dynamics.relative_nonlinear import CircularRelativeMotion, EllipticRelativeMotion

X0 = np.array([-300.0, 1200.0, 80.0, 0.2, -0.1, 0.05])  # LVLH [m, m/s]


def _kepler_truth(target: OrbitElements, rel0: np.ndarray, ts: np.ndarray) -> np.ndarray:
    """LVLH relative states from two Kepler-propagated orbits (frames.py transformations)."""
    r_t, v_t = elements_to_cartesian(target)
    r_c, v_c = lvlh_to_inertial(r_t, v_t, rel0[:3], rel0[3:])
    chaser = cartesian_to_elements(r_c, v_c)
    out = []
    for t in ts:
        rt, vt = elements_to_cartesian(kepler_propagate(target, t))
        rc, vc = elements_to_cartesian(kepler_propagate(chaser, t))
        out.append(np.concatenate(inertial_to_lvlh(rt, vt, rc, vc)))
    return np.array(out)


def test_circular_matches_two_kepler_orbits() -> None:
    """Exact relative motion about a circular target (Curtis eq. 7.33 form) equals the
    difference of two Kepler orbits seen in LVLH, to < 1e-6 m over one orbit."""
    target = OrbitElements(a=6.878e6, e=0.0, i=0.9, raan=0.3, argp=0.0, nu=0.2)
    model = CircularRelativeMotion(a=target.a)
    ts = np.linspace(0.0, orbital_period(target.a), 13)
    truth = _kepler_truth(target, X0, ts)
    sim = dop853(model.ode(), X0, ts)
    assert np.max(np.abs(sim[:, :3] - truth[:, :3])) < 1e-6
    assert np.max(np.abs(sim[:, 3:] - truth[:, 3:])) < 1e-9


@pytest.mark.parametrize("e", [0.1, 0.3])
def test_elliptic_matches_two_kepler_orbits(e: float) -> None:
    """Eccentric target (state augmented with the true anomaly): the model equals the
    difference of two Kepler orbits in LVLH to < 1e-6 m over one orbit, and its nu(t) equals
    Kepler's equation's."""
    target = OrbitElements(a=8.0e6, e=e, i=1.2, raan=2.0, argp=0.7, nu=2.5)
    model = EllipticRelativeMotion(a=target.a, e=e)
    ts = np.linspace(0.0, orbital_period(target.a), 13)
    truth = _kepler_truth(target, X0, ts)
    sim = dop853(model.ode(), np.append(X0, target.nu), ts)
    assert np.max(np.abs(sim[:, :3] - truth[:, :3])) < 1e-6
    assert np.max(np.abs(sim[:, 3:6] - truth[:, 3:])) < 1e-9
    nus = np.array([kepler_propagate(target, t).nu for t in ts])
    np.testing.assert_allclose(sim[:, 6], nus, atol=1e-10)


def test_elliptic_with_thrust_matches_inertial_integration() -> None:
    """A constant LVLH acceleration u: the model equals the chaser integrated in inertial
    space (two_body_ode with u_inertial = C(t) u, target on its Kepler orbit), half an
    orbit, e = 0.2."""
    target = OrbitElements(a=8.0e6, e=0.2, i=0.5, raan=0.1, argp=0.2, nu=0.3)
    u = np.array([2e-4, -1e-4, 3e-4])
    model = EllipticRelativeMotion(a=target.a, e=target.e)
    T = 0.5 * orbital_period(target.a)
    ts = np.linspace(0.0, T, 5)
    sim = dop853(model.ode(), np.append(X0, target.nu), ts, u)
    r_t, v_t = elements_to_cartesian(target)
    xc0 = np.concatenate(lvlh_to_inertial(r_t, v_t, X0[:3], X0[3:]))
    f = two_body_ode().expand()

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        rt, vt = elements_to_cartesian(kepler_propagate(target, t))
        return np.asarray(f(x, lvlh_rotation(rt, vt) @ u, [])).ravel()

    sol = solve_ivp(rhs, (0.0, T), xc0, t_eval=ts, method="DOP853", rtol=1e-13, atol=1e-8)
    for k, t in enumerate(ts):
        rt, vt = elements_to_cartesian(kepler_propagate(target, t))
        rho, rho_dot = inertial_to_lvlh(rt, vt, sol.y[:3, k], sol.y[3:, k])
        assert np.max(np.abs(sim[k, :3] - rho)) < 1e-4  # m; inertial integration of 8e6 m
        assert np.max(np.abs(sim[k, 3:6] - rho_dot)) < 1e-7


def test_circular_equals_elliptic_with_zero_eccentricity() -> None:
    """With e = 0 the elliptic model's first six rates equal the circular model's and
    nu' = n (Keplerian circular orbit)."""
    circ = CircularRelativeMotion(a=7e6)
    ell = EllipticRelativeMotion(a=7e6, e=0.0)
    u = np.array([1e-3, 2e-3, -1e-3])
    fc = np.asarray(circ.ode()(X0, u, [])).ravel()
    fe = np.asarray(ell.ode()(np.append(X0, 1.234), u, [])).ravel()
    np.testing.assert_allclose(fe[:6], fc, rtol=1e-12, atol=1e-18)
    assert fe[6] == pytest.approx(np.sqrt(EARTH.mu / 7e6**3), rel=1e-14)


def test_cw_error_is_second_order_in_separation() -> None:
    """CW is the first-order expansion of the exact relative motion (equations.md §4): the
    CW-vs-nonlinear error over one orbit scales as separation^2, so halving the initial
    state divides it by ~4 (convergence-order test)."""
    model = CircularRelativeMotion(a=6.878e6)
    cw = ClohessyWiltshire(model.n)
    T = 2 * np.pi / model.n
    ts = np.linspace(0.0, T, 9)
    errs = []
    for scale in (1.0, 0.5, 0.25):
        x0 = scale * X0
        sim = dop853(model.ode(), x0, ts)
        lin = np.array([cw.stm(t) @ x0 for t in ts])
        errs.append(np.max(np.linalg.norm(sim[:, :3] - lin[:, :3], axis=1)))
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert errs[0] > 1e-3  # the nonlinearity is resolved well above integration error
    for r in ratios:
        assert 3.8 < r < 4.2, (errs, ratios)


def test_target_motion_function() -> None:
    """target_motion(nu) returns the Keplerian radius p/(1+e cos nu), r' = sqrt(mu/p) e sin nu,
    nu' = h/r^2 (Curtis eqs. 2.45, 2.49) and nu'' = -2 r' nu'/r (conservation of h)."""
    m = EllipticRelativeMotion(a=8e6, e=0.25)
    nu = 1.1
    r, rd, nd, ndd = (float(v) for v in m.target_motion()(nu))
    p = m.p
    assert r == pytest.approx(p / (1 + 0.25 * np.cos(nu)), rel=1e-15)
    assert rd == pytest.approx(np.sqrt(EARTH.mu / p) * 0.25 * np.sin(nu), rel=1e-14)
    assert nd == pytest.approx(np.sqrt(EARTH.mu * p) / r**2, rel=1e-14)
    h = 1e-3
    nd_p = float(m.target_motion()(nu + h * nd)[2])
    nd_m = float(m.target_motion()(nu - h * nd)[2])
    assert ndd == pytest.approx((nd_p - nd_m) / (2 * h), rel=1e-6)


def test_layout_and_bad_parameters() -> None:
    """State/control names, ODE contract names, and ModelParameterError on bad a, e, mu."""
    m = EllipticRelativeMotion(a=8e6, e=0.1)
    assert m.state_names[-1] == "nu" and len(m.state_names) == 7
    f = m.ode()
    assert f.name_in() == ["x", "u", "p"] and f.name_out() == ["xdot"]
    assert CircularRelativeMotion(a=7e6).ode().size1_in(0) == 6
    with pytest.raises(ModelParameterError, match="eccentricity"):
        EllipticRelativeMotion(a=8e6, e=1.0)
    with pytest.raises(ModelParameterError, match="eccentricity"):
        EllipticRelativeMotion(a=8e6, e=-0.01)
    with pytest.raises(ModelParameterError, match="semi-major axis"):
        EllipticRelativeMotion(a=-8e6, e=0.1)
    with pytest.raises(ModelParameterError, match="orbit radius"):
        CircularRelativeMotion(a=0.0)
    with pytest.raises(ModelParameterError, match="mu"):
        CircularRelativeMotion(a=7e6, mu=0.0)
