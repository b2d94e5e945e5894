"""Tests of dynamics.gravity against independent derivations (equations.md §3)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.gravity import (
    EARTH,
    CentralBody,
    GravityModel,
    full_body_force_moment,
    full_body_force_moment_eq49,
    full_body_gravity_body_frame,
    full_body_gravity_function,
    full_body_potential,
    gravity_gradient_moment_closed_form,
    j2_acceleration,
    j2_potential,
    n_body_acceleration,
    n_body_potential,
    point_mass_acceleration,
    point_mass_gravity_function,
    point_mass_potential,
)

RNG_SEED = 20240613


def _random_cases(n: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Random LEO-like positions, random attitudes, random physical inertias."""
    rng = np.random.default_rng(RNG_SEED)
    cases = []
    for _ in range(n):
        d = rng.normal(size=3)
        b = d / np.linalg.norm(d) * rng.uniform(6.7e6, 4.2e7)
        R = Rotation.random(random_state=rng).as_matrix()
        principal = rng.uniform(50.0, 500.0, size=3)
        principal[2] = min(principal[2], principal[0] + principal[1])  # triangle inequality
        Q = Rotation.random(random_state=rng).as_matrix()
        J = Q @ np.diag(principal) @ Q.T
        cases.append((b, R, 0.5 * (J + J.T)))
    return cases


def _scaled_cases(n: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Non-dimensional cases (mu = 1, m = 1, r in [2, 5], J ~ 0.05-0.5) in which the
    attitude-dependent part of V is ~1e-2 of the total, so it is not lost to round-off."""
    rng = np.random.default_rng(RNG_SEED + 1)
    cases = []
    for _ in range(n):
        d = rng.normal(size=3)
        b = d / np.linalg.norm(d) * rng.uniform(2.0, 5.0)
        R = Rotation.random(random_state=rng).as_matrix()
        principal = rng.uniform(0.05, 0.5, size=3)
        principal[2] = min(principal[2], principal[0] + principal[1])
        Q = Rotation.random(random_state=rng).as_matrix()
        J = Q @ np.diag(principal) @ Q.T
        cases.append((b, R, 0.5 * (J + J.T)))
    return cases


def _np(x: ca.DM) -> np.ndarray:
    return np.asarray(ca.DM(x)).reshape(-1)


def test_earth_constants() -> None:
    """EARTH holds the WGS-84/EGM constants of equations.md §3."""
    assert EARTH.mu == 3.986004418e14
    assert EARTH.radius == 6378137.0
    assert EARTH.j2 == 1.08262668e-3
    # geostationary radius 42164.17 km gives one sidereal day, 86164.09 s (Vallado, 2-body)
    period = 2 * np.pi / EARTH.mean_motion(42164.17e3)
    assert period == pytest.approx(86164.09, rel=1e-6)


def test_central_body_validation() -> None:
    """Non-physical central-body constants raise ModelParameterError naming the field."""
    with pytest.raises(ModelParameterError, match=r"CentralBody\.mu = -1.*> 0"):
        CentralBody(mu=-1.0, radius=1.0)
    with pytest.raises(ModelParameterError, match=r"CentralBody\.radius = 0"):
        CentralBody(mu=1.0, radius=0.0)
    with pytest.raises(ModelParameterError, match=r"CentralBody\.j2"):
        CentralBody(mu=1.0, radius=1.0, j2=-1e-3)
    with pytest.raises(ModelParameterError, match="not a gravity model.*'full_body'"):
        GravityModel.parse("fullbody")
    assert GravityModel.parse("J2") is GravityModel.J2


def test_point_mass_force_is_minus_gradient() -> None:
    """Point mass (equations.md §3): a = -grad(V/m) = -mu b / r^3, by AD of V = -mu/r."""
    b = ca.SX.sym("b", 3)
    f = ca.Function("f", [b], [-ca.gradient(point_mass_potential(b, EARTH.mu), b)])
    for b0, _, _ in _random_cases(5):
        a_ad = _np(f(b0))
        a = _np(point_mass_acceleration(b0, EARTH.mu))
        np.testing.assert_allclose(a_ad, a, rtol=1e-13)
        np.testing.assert_allclose(a, -EARTH.mu * b0 / np.linalg.norm(b0) ** 3, rtol=1e-13)


def test_j2_acceleration_is_gradient_of_j2_potential() -> None:
    """The closed-form J2 acceleration (equations.md §3) equals -grad V_J2 by AD."""
    b = ca.SX.sym("b", 3)
    f = ca.Function("f", [b], [-ca.gradient(j2_potential(b, EARTH), b)])
    for b0, _, _ in _random_cases(20):
        np.testing.assert_allclose(_np(f(b0)), _np(j2_acceleration(b0, EARTH)), rtol=1e-12)


def test_j2_equator_and_pole_values() -> None:
    """On the equator a_J2 = -(3/2) J2 mu Re^2/r^4 e_r; at the pole +3 J2 mu Re^2/r^4 e_z.

    Both follow from the zonal potential V_J2 = mu J2 Re^2 (3 z^2/r^2 - 1)/(2 r^3)
    (Vallado, Fundamentals of Astrodynamics, eq. 8-22 with P2): radially inward extra pull
    at the equator, outward push at the poles.
    """
    r = EARTH.radius + 500e3
    k = EARTH.j2 * EARTH.mu * EARTH.radius**2 / r**4
    np.testing.assert_allclose(_np(j2_acceleration([r, 0, 0])), [-1.5 * k, 0, 0], rtol=1e-14)
    np.testing.assert_allclose(_np(j2_acceleration([0, 0, r])), [0, 0, 3.0 * k], rtol=1e-14)
    # magnitude ~ 1e-2 m/s^2 in LEO, about 1e-3 of the point-mass term
    assert 1e-3 < 1.5 * k / (EARTH.mu / r**2) < 2e-3


def test_gravity_gradient_moment_ad_equals_closed_form() -> None:
    """M_g by AD of V (thesis eq. 49, sign of equations.md §3) = 3 mu/r^3 e_b x J e_b, for
    the literal 12-variable AD and for the chain-rule form used by the models.

    Observed worst relative error over 50 random cases: ~1e-15 (both). Asserted: 1e-10."""
    worst = 0.0
    cases = [(c, EARTH.mu) for c in _random_cases(25)] + [(c, 1.0) for c in _scaled_cases(25)]
    for (b, R, J), mu in cases:
        M_cf = _np(gravity_gradient_moment_closed_form(b, R, J, mu))
        for fm in (full_body_force_moment, full_body_force_moment_eq49):
            _, M_ad, _ = fm(b, R, 1.0, J, mu)
            worst = max(worst, np.linalg.norm(_np(M_ad) - M_cf) / np.linalg.norm(M_cf))
    assert worst < 1e-10


def test_chain_rule_form_equals_literal_eq49() -> None:
    """full_body_force_moment (AD in r and c = R^T b, chain rule exact) equals the literal
    AD of V over all entries of (b, R) (thesis eq. 49); the body-frame variant is R^T F."""
    for b, R, J in _scaled_cases(10) + _random_cases(10):
        F1, M1, V1 = full_body_force_moment(b, R, 2.0, J, 1.0)
        F2, M2, V2 = full_body_force_moment_eq49(b, R, 2.0, J, 1.0)
        Fb, Mb, Vb = full_body_gravity_body_frame(b, R, 2.0, J, 1.0)
        np.testing.assert_allclose(_np(F1), _np(F2), rtol=1e-13)
        atol = 1e-15 * np.linalg.norm(_np(M2))
        np.testing.assert_allclose(_np(M1), _np(M2), rtol=1e-12, atol=atol)
        np.testing.assert_allclose(_np(Fb), R.T @ _np(F1), rtol=1e-12)
        np.testing.assert_allclose(_np(Mb), _np(M1), rtol=0, atol=0)
        assert float(V1) == float(Vb) == pytest.approx(float(V2), rel=1e-15)


def test_gravity_gradient_moment_sign_by_finite_difference() -> None:
    """Independent of eq. 49: the moment M satisfies dV/ds (R exp(s eta^)) = -M . eta.

    Central finite differences of the potential along body-frame rotations give the
    physical moment (the work done by M over a small rotation eta is M . eta).
    """
    for b, R, J in _scaled_cases(5):
        M = _np(gravity_gradient_moment_closed_form(b, R, J, 1.0))
        h = 1e-4
        fd = np.zeros(3)
        for k in range(3):
            eta = np.zeros(3)
            eta[k] = h
            Rp = R @ Rotation.from_rotvec(eta).as_matrix()
            Rm = R @ Rotation.from_rotvec(-eta).as_matrix()
            Vp = float(full_body_potential(b, Rp, 1.0, J, 1.0))
            Vm = float(full_body_potential(b, Rm, 1.0, J, 1.0))
            fd[k] = -(Vp - Vm) / (2 * h)
        # central differences: truncation error O(h^2) ~ 1e-8 relative
        np.testing.assert_allclose(fd, M, rtol=1e-6, atol=1e-7 * np.linalg.norm(M))


def test_full_body_force_isotropic_is_point_mass() -> None:
    """With J = j I the attitude term tr J - 3 e^T J e = 3j - 3j vanishes: F = -mu m b/r^3."""
    m = 250.0
    for b, R, _ in _random_cases(10):
        F, M, V = full_body_force_moment(b, R, m, 80.0 * np.eye(3), EARTH.mu)
        r = np.linalg.norm(b)
        np.testing.assert_allclose(_np(F), -EARTH.mu * m * b / r**3, rtol=1e-13)
        # round-off only: compare with the scale 3 mu j / r^3 of a gravity-gradient moment
        np.testing.assert_allclose(_np(M), 0.0, atol=1e-13 * 3 * EARTH.mu * 80.0 / r**3)
        assert float(V) == pytest.approx(-EARTH.mu * m / r, rel=1e-14)


def test_full_body_force_second_order_correction() -> None:
    """AD force = point mass + hand-derived second-order term (equations.md §3).

    Differentiating V_2 = -(mu/2)(tr J r^-3 - 3 b^T J_I b r^-5), J_I = R J R^T, e = b/r:
    F_2 = -grad V_2 = -(3 mu / (2 r^4)) [(tr J - 5 e^T J_I e) e + 2 J_I e]
    (e.g. Schaub & Junkins, Analytical Mechanics of Space Systems, sec. 4.5, for the
    gravity-gradient force). Derived in this test, not in the module. Non-dimensional
    cases (mu = m = 1) so that F_2 is ~1e-2 of the total and not lost to round-off (for a
    spacecraft in LEO it is ~1e-14 of the point-mass force).
    """
    for b, R, J in _scaled_cases(20):
        r = np.linalg.norm(b)
        e = b / r
        JI = R @ J @ R.T
        F2 = -(3.0 / (2 * r**4)) * ((np.trace(J) - 5 * e @ JI @ e) * e + 2 * JI @ e)
        F, _, _ = full_body_force_moment(b, R, 1.0, J, 1.0)
        F_corr = _np(F) + b / r**3
        assert np.linalg.norm(F2) > 1e-3 * np.linalg.norm(b / r**3)
        np.testing.assert_allclose(F_corr, F2, rtol=1e-11, atol=1e-13)


def test_full_body_potential_rotational_invariance() -> None:
    """V(Q b, Q R) = V(b, R) for any rotation Q: the reason total angular momentum about
    the attracting centre is conserved under full-body gravity (Noether)."""
    rng = np.random.default_rng(1)
    for b, R, J in _random_cases(5):
        Q = Rotation.random(random_state=rng).as_matrix()
        V1 = float(full_body_potential(b, R, 10.0, J, EARTH.mu))
        V2 = float(full_body_potential(Q @ b, Q @ R, 10.0, J, EARTH.mu))
        assert V2 == pytest.approx(V1, rel=1e-14)


def test_gravity_functions_signature_and_frames() -> None:
    """Named Functions: F_body = R^T F_inertial; point-mass variant has zero moment."""
    b, R, J = _random_cases(1)[0]
    g = full_body_gravity_function(EARTH, 120.0, J)
    assert g.name_in() == ["b", "R"]
    assert g.name_out() == ["F_inertial", "F_body", "M_body", "V"]
    out = g(b=b, R=R)
    np.testing.assert_allclose(_np(out["F_body"]), R.T @ _np(out["F_inertial"]), rtol=1e-14)
    M_cf = _np(gravity_gradient_moment_closed_form(b, R, J, EARTH.mu))
    np.testing.assert_allclose(_np(out["M_body"]), M_cf, rtol=1e-10)
    gp = point_mass_gravity_function(EARTH, 120.0, include_j2=True)
    outp = gp(b=b, R=R)
    a = _np(point_mass_acceleration(b, EARTH.mu) + j2_acceleration(b, EARTH))
    np.testing.assert_allclose(_np(outp["F_inertial"]), 120.0 * a, rtol=1e-14)
    np.testing.assert_allclose(_np(outp["M_body"]), 0.0, atol=0.0)
    with pytest.raises(ModelParameterError, match="not positive definite"):
        full_body_gravity_function(EARTH, 120.0, np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(DimensionError, match="expected 3 entries"):
        point_mass_acceleration([1.0, 2.0], EARTH.mu)


def test_full_body_works_on_mx_and_symbolic_inertia() -> None:
    """The AD force/moment can be embedded in MX graphs and with symbolic m, J, mu."""
    b, R, J = _random_cases(1)[0]
    bs, Rs = ca.MX.sym("b", 3), ca.MX.sym("R", 3, 3)
    F, M, V = full_body_force_moment(bs, Rs, 5.0, J, EARTH.mu)
    f = ca.Function("f", [bs, Rs], [M])
    M_cf = _np(gravity_gradient_moment_closed_form(b, R, J, EARTH.mu))
    np.testing.assert_allclose(_np(f(b, R)), M_cf, rtol=1e-10)
    Js, ms = ca.SX.sym("J", 3, 3), ca.SX.sym("m")
    F, M, V = full_body_force_moment(b, R, ms, Js, EARTH.mu)
    g = ca.Function("g", [ms, Js], [M])
    np.testing.assert_allclose(_np(g(5.0, J)), M_cf, rtol=1e-10)


def test_n_body_acceleration() -> None:
    """Lecture eq. 20: one body at the origin is the point mass; two equal masses cancel at
    the midpoint; the acceleration is -grad of the n-body potential."""
    b = _random_cases(1)[0][0]
    np.testing.assert_allclose(
        _np(n_body_acceleration(b, [[0.0, 0.0, 0.0]], [EARTH.mu])),
        _np(point_mass_acceleration(b, EARTH.mu)),
        rtol=1e-14,
    )
    P = [[1e7, 0, 0], [-1e7, 0, 0]]
    a_mid = _np(n_body_acceleration([0, 0, 0], P, [1e14, 1e14]))
    np.testing.assert_allclose(a_mid, 0.0, atol=1e-12)
    r = ca.SX.sym("r", 3)
    P3 = np.array([[0.0, 0, 0], [3.8e8, 0, 0], [0, 1.5e11, 0]])
    gms = [EARTH.mu, 4.9028e12, 1.32712440018e20]
    f = ca.Function("f", [r], [-ca.gradient(n_body_potential(r, P3, gms), r)])
    np.testing.assert_allclose(_np(f(b)), _np(n_body_acceleration(b, P3, gms)), rtol=1e-12)
    with pytest.raises(DimensionError, match="expected 3 gravitational parameters"):
        n_body_acceleration(b, P3, gms[:2])
