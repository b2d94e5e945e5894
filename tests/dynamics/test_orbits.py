"""Tests of dynamics.orbits: elements <-> Cartesian, Kepler's equation, two-body ODE."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dynamics.errors import ModelParameterError, StateError
from dynamics.gravity import EARTH
from dynamics.orbits import (
    OrbitElements,
    cartesian_to_elements,
    elements_to_cartesian,
    kepler_propagate,
    mean_motion,
    mean_to_true_anomaly,
    orbital_period,
    solve_kepler,
    true_to_mean_anomaly,
    two_body_ode,
)

MU_KM = 398600.4418  # km^3/s^2, Vallado's value


def _angle_diff(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def test_vallado_example_2_5_rv2coe() -> None:
    """Vallado 4th ed. Example 2-5 (RV2COE): p = 11067.790 km, a = 36127.343 km,
    e = 0.832853, i = 87.870 deg, raan = 227.89 deg, argp = 53.38 deg, nu = 92.335 deg."""
    r = np.array([6524.834, 6862.875, 6448.296]) * 1e3
    v = np.array([4.901327, 5.533756, -1.976341]) * 1e3
    el = cartesian_to_elements(r, v, MU_KM * 1e9)
    assert el.p / 1e3 == pytest.approx(11067.790, abs=0.02)
    assert el.a / 1e3 == pytest.approx(36127.343, abs=0.02)
    assert el.e == pytest.approx(0.832853, abs=1e-6)
    assert math.degrees(el.i) == pytest.approx(87.870, abs=1e-3)
    assert math.degrees(el.raan) == pytest.approx(227.89, abs=0.01)
    assert math.degrees(el.argp) == pytest.approx(53.38, abs=0.01)
    assert math.degrees(el.nu) == pytest.approx(92.335, abs=1e-3)


def test_vallado_example_2_4_kepler() -> None:
    """Vallado 4th ed. Example 2-4 (KEPLER), 40 min: r = [-4219.7527, 4363.0292, -3958.7666] km,
    v = [3.689866, -1.916735, -6.112511] km/s."""
    r0 = np.array([1131.340, -2282.343, 6672.423]) * 1e3
    v0 = np.array([-5.64305, 4.30333, 2.42879]) * 1e3
    mu = MU_KM * 1e9
    el1 = kepler_propagate(cartesian_to_elements(r0, v0, mu), 2400.0, mu)
    r1, v1 = elements_to_cartesian(el1, mu)
    np.testing.assert_allclose(r1 / 1e3, [-4219.7527, 4363.0292, -3958.7666], atol=2e-4)
    np.testing.assert_allclose(v1 / 1e3, [3.689866, -1.916735, -6.112511], atol=2e-6)


@pytest.mark.parametrize("seed", range(5))
def test_elements_cartesian_round_trip(seed: int) -> None:
    """COE2RV then RV2COE recovers the elements (Vallado alg. 9/10 are inverses)."""
    rng = np.random.default_rng(seed)
    el = OrbitElements(
        a=rng.uniform(6.8e6, 4.2e7), e=rng.uniform(0.01, 0.9), i=rng.uniform(0.05, 3.0),
        raan=rng.uniform(0, 2 * np.pi), argp=rng.uniform(0, 2 * np.pi),
        nu=rng.uniform(0, 2 * np.pi),
    )
    r, v = elements_to_cartesian(el)
    back = cartesian_to_elements(r, v)
    assert back.a == pytest.approx(el.a, rel=1e-11)
    assert back.e == pytest.approx(el.e, abs=1e-12)
    assert back.i == pytest.approx(el.i, abs=1e-12)
    for name in ("raan", "argp", "nu"):
        assert _angle_diff(getattr(back, name), getattr(el, name)) < 1e-10
    # vis-viva and angular momentum as independent checks of elements_to_cartesian
    rn = np.linalg.norm(r)
    assert float(v @ v) == pytest.approx(EARTH.mu * (2 / rn - 1 / el.a), rel=1e-13)
    assert np.linalg.norm(np.cross(r, v)) == pytest.approx(math.sqrt(EARTH.mu * el.p), rel=1e-13)


def test_circular_and_equatorial_conventions() -> None:
    """Singular orbits: circular -> argp = 0, nu = argument of latitude; equatorial ->
    raan = 0, argp from the x axis (Vallado alg. 9 special cases)."""
    el = OrbitElements(a=7e6, e=0.0, i=0.9, raan=1.0, argp=0.0, nu=2.0)
    back = cartesian_to_elements(*elements_to_cartesian(el))
    assert back.e == 0.0 and back.argp == 0.0
    assert _angle_diff(back.raan, 1.0) < 1e-12 and _angle_diff(back.nu, 2.0) < 1e-12
    el = OrbitElements(a=7e6, e=0.1, i=0.0, raan=0.0, argp=0.7, nu=1.1)
    back = cartesian_to_elements(*elements_to_cartesian(el))
    assert back.raan == 0.0 and back.i == pytest.approx(0.0, abs=1e-12)
    assert _angle_diff(back.argp, 0.7) < 1e-10 and _angle_diff(back.nu, 1.1) < 1e-10


@pytest.mark.parametrize("e", [0.0, 0.3, 0.7, 0.95, 0.999])
def test_kepler_equation_residual(e: float) -> None:
    """Solution of Kepler's equation M = E - e sin E (Vallado alg. 2) to round-off, and
    mean <-> true anomaly inverse, continuous over several revolutions."""
    for M in np.linspace(-15.0, 15.0, 61):
        E = solve_kepler(M, e)
        assert abs(E - e * math.sin(E) - M) < 4e-15 * max(1.0, abs(M))
        nu = mean_to_true_anomaly(M, e)
        assert true_to_mean_anomaly(nu, e) == pytest.approx(M, abs=1e-11)
        assert abs(nu - M) < math.pi  # same revolution


def test_kepler_propagate_matches_two_body_integration() -> None:
    """Analytic Kepler propagation equals numerical integration of r'' = -mu r / r^3
    (two_body_ode with DOP853, rtol 1e-13) over 2.5 revolutions of an e = 0.3 orbit; the
    ODE also conserves energy and angular momentum."""
    el = OrbitElements(a=9e6, e=0.3, i=0.8, raan=0.3, argp=1.2, nu=0.4)
    f = two_body_ode()
    assert f.name_in() == ["x", "u", "p"] and f.name_out() == ["xdot"]
    x0 = np.concatenate(elements_to_cartesian(el))
    T = 2.5 * orbital_period(el.a)
    rhs = f.expand()
    sol = solve_ivp(lambda t, x: np.asarray(rhs(x, np.zeros(3), [])).ravel(), (0, T), x0,
                    method="DOP853", rtol=1e-13, atol=1e-9)
    xT = sol.y[:, -1]
    r1, v1 = elements_to_cartesian(kepler_propagate(el, T))
    assert np.linalg.norm(xT[:3] - r1) < 1e-3  # m, over ~2e5 s and 6e7 m of arc
    assert np.linalg.norm(xT[3:] - v1) < 1e-6
    energy = [0.5 * x[3:] @ x[3:] - EARTH.mu / np.linalg.norm(x[:3]) for x in sol.y.T]
    assert np.ptp(energy) / abs(energy[0]) < 1e-11


def test_two_body_ode_with_thrust_and_casadi_integrator() -> None:
    """A constant inertial acceleration u enters v' additively: CVODES integration of
    two_body_ode over 60 s equals the Keplerian arc plus u t^2/2 to O(u t^2 * n t)."""
    el = OrbitElements(a=7e6, e=0.01, i=0.5, raan=0.0, argp=0.0, nu=0.0)
    f = two_body_ode()
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 3)
    F = ca.integrator("F", "cvodes", {"x": x, "p": u, "ode": f(x, u, ca.SX(0, 1))}, 0.0, 60.0,
                      {"abstol": 1e-10, "reltol": 1e-12})
    x0 = np.concatenate(elements_to_cartesian(el))
    ua = np.array([1e-3, -2e-3, 5e-4])
    xf = np.asarray(F(x0=x0, p=ua)["xf"]).ravel()
    r1, _ = elements_to_cartesian(kepler_propagate(el, 60.0))
    shift = xf[:3] - r1
    n = mean_motion(el.a)
    assert np.linalg.norm(shift - 0.5 * ua * 60**2) < 4 * np.linalg.norm(ua) * 60**2 * (n * 60)


def test_default_mu_is_wgs84_earth() -> None:
    """The default gravitational parameter is Earth's, 3.986004418e14 m^3/s^2 (equations.md
    §3): a 7000 km orbit has the period 2 pi sqrt(a^3 / mu) = 5828.52 s."""
    assert mean_motion(7e6) == math.sqrt(3.986004418e14 / 7e6**3)
    assert orbital_period(7e6) == pytest.approx(5828.516, abs=1e-3)


def test_bad_elements_raise() -> None:
    """Invalid elements raise ModelParameterError naming the parameter."""
    with pytest.raises(ModelParameterError, match="eccentricity"):
        OrbitElements(a=7e6, e=1.0, i=0, raan=0, argp=0, nu=0)
    with pytest.raises(ModelParameterError, match="eccentricity"):
        OrbitElements(a=7e6, e=-0.1, i=0, raan=0, argp=0, nu=0)
    with pytest.raises(ModelParameterError, match="semi-major axis"):
        OrbitElements(a=0.0, e=0.1, i=0, raan=0, argp=0, nu=0)
    with pytest.raises(ModelParameterError, match="inclination"):
        OrbitElements(a=7e6, e=0.1, i=4.0, raan=0, argp=0, nu=0)
    with pytest.raises(ModelParameterError, match="nu"):
        OrbitElements(a=7e6, e=0.1, i=0, raan=0, argp=0, nu=float("nan"))
    with pytest.raises(ModelParameterError, match="mu"):
        mean_motion(7e6, mu=-1.0)
    with pytest.raises(StateError, match="not on a bound"):
        cartesian_to_elements([7e6, 0, 0], [0, 2e4, 0])
    with pytest.raises(StateError, match="parallel"):
        cartesian_to_elements([7e6, 0, 0], [1e3, 0, 0])
