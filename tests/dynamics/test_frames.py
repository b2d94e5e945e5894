"""Tests of dynamics.frames: the target's LVLH frame and relative states."""

from __future__ import annotations

import numpy as np
import pytest

from dynamics.errors import DimensionError, StateError
from dynamics.frames import (
    inertial_to_lvlh,
    inertial_to_lvlh_function,
    lvlh_angular_velocity,
    lvlh_rotation,
    lvlh_to_inertial,
    lvlh_to_inertial_function,
)
from dynamics.orbits import OrbitElements, elements_to_cartesian, kepler_propagate

TARGET = OrbitElements(a=7.2e6, e=0.2, i=0.9, raan=0.4, argp=1.1, nu=0.6)
CHASER = OrbitElements(a=7.2003e6, e=0.2001, i=0.9001, raan=0.4, argp=1.1, nu=0.6002)


def _states(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r_t, v_t = elements_to_cartesian(kepler_propagate(TARGET, t))
    r_c, v_c = elements_to_cartesian(kepler_propagate(CHASER, t))
    return r_t, v_t, r_c, v_c


def test_lvlh_axes_orthonormal_and_convention() -> None:
    """C = [x_hat, y_hat, z_hat] is a proper rotation with x radial outward, z along
    r x v and y in the direction of motion (equations.md §0)."""
    r, v, _, _ = _states(0.0)
    C = lvlh_rotation(r, v)
    np.testing.assert_allclose(C.T @ C, np.eye(3), atol=1e-15)
    assert np.linalg.det(C) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(C[:, 0], r / np.linalg.norm(r), atol=1e-16)
    h = np.cross(r, v)
    np.testing.assert_allclose(C[:, 2], h / np.linalg.norm(h), atol=1e-16)
    assert C[:, 1] @ v > 0
    # target at the origin of its own frame; its velocity in LVLH is [r', r theta', 0]
    rho, rho_dot = inertial_to_lvlh(r, v, r, v)
    np.testing.assert_array_equal(rho, 0.0)
    np.testing.assert_array_equal(rho_dot, 0.0)


def test_angular_velocity_matches_frame_derivative() -> None:
    """Poisson's equation C' = C omega^ (omega in LVLH): central differences of C(t) along a
    Kepler orbit give omega = [0, 0, |h| / r^2]."""
    h = 0.02  # s; truncation error ~ (omega h)^2 / 6 ~ 1e-10 relative
    C0 = lvlh_rotation(*_states(100.0)[:2])
    Cp, Cm = lvlh_rotation(*_states(100.0 + h)[:2]), lvlh_rotation(*_states(100.0 - h)[:2])
    W = C0.T @ (Cp - Cm) / (2 * h)
    w = lvlh_angular_velocity(*_states(100.0)[:2])
    w_hat = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    np.testing.assert_allclose(W, w_hat, rtol=1e-9, atol=1e-12)
    assert w[0] == 0.0 and w[1] == 0.0


def test_angular_velocity_out_of_plane_acceleration() -> None:
    """An out-of-plane acceleration a_z tilts the orbit plane: omega_x = r a_z / |h|, checked by
    finite differences of C along r(t) = r + v t + a t^2 / 2 (second order in t)."""
    r, v, _, _ = _states(0.0)
    C = lvlh_rotation(r, v)
    a = C @ np.array([0.3, -0.2, 0.5])  # arbitrary, with a normal component 0.5 m/s^2
    hs = 1e-3
    Cp = lvlh_rotation(r + v * hs + 0.5 * a * hs**2, v + a * hs)
    Cm = lvlh_rotation(r - v * hs + 0.5 * a * hs**2, v - a * hs)
    W = C.T @ (Cp - Cm) / (2 * hs)
    w = lvlh_angular_velocity(r, v, a)
    assert w[0] == pytest.approx(np.linalg.norm(r) * 0.5 / np.linalg.norm(np.cross(r, v)))
    np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], w, rtol=1e-6, atol=1e-12)


def test_relative_velocity_is_derivative_of_relative_position() -> None:
    """rho_dot returned by inertial_to_lvlh (transport theorem, -omega x rho term) equals the
    time derivative of rho(t) = C(t)^T (r_c - r_t) along two Kepler orbits."""
    h = 0.25
    t = 300.0
    rho_p, _ = inertial_to_lvlh(*_states(t + h))
    rho_m, _ = inertial_to_lvlh(*_states(t - h))
    rho, rho_dot = inertial_to_lvlh(*_states(t))
    assert np.linalg.norm(rho) > 100.0  # a genuine separation (~km)
    np.testing.assert_allclose((rho_p - rho_m) / (2 * h), rho_dot, rtol=1e-7, atol=1e-8)


def test_round_trip_numeric_and_symbolic() -> None:
    """lvlh_to_inertial inverts inertial_to_lvlh, and the CasADi Functions equal the numpy
    versions."""
    r_t, v_t, r_c, v_c = _states(1000.0)
    rho, rho_dot = inertial_to_lvlh(r_t, v_t, r_c, v_c)
    r2, v2 = lvlh_to_inertial(r_t, v_t, rho, rho_dot)
    np.testing.assert_allclose(r2, r_c, rtol=0, atol=1e-8)
    np.testing.assert_allclose(v2, v_c, rtol=0, atol=1e-11)
    f = inertial_to_lvlh_function()
    out = f(r_t=r_t, v_t=v_t, r_c=r_c, v_c=v_c)
    np.testing.assert_allclose(np.asarray(out["rho"]).ravel(), rho, atol=1e-8)
    np.testing.assert_allclose(np.asarray(out["rho_dot"]).ravel(), rho_dot, atol=1e-11)
    np.testing.assert_allclose(np.asarray(out["C"]), lvlh_rotation(r_t, v_t), atol=1e-15)
    g = lvlh_to_inertial_function()
    back = g(r_t=r_t, v_t=v_t, rho=rho, rho_dot=rho_dot)
    np.testing.assert_allclose(np.asarray(back["r_c"]).ravel(), r_c, atol=1e-8)
    np.testing.assert_allclose(np.asarray(back["v_c"]).ravel(), v_c, atol=1e-11)


def test_bad_input_raises() -> None:
    """Degenerate target states (r x v = 0) and wrong shapes raise the project's errors."""
    with pytest.raises(StateError, match="LVLH frame is undefined"):
        lvlh_rotation([7e6, 0, 0], [1e3, 0, 0])
    with pytest.raises(StateError, match="LVLH frame is undefined"):
        lvlh_rotation([0, 0, 0], [0, 7e3, 0])
    with pytest.raises(DimensionError, match="length 3"):
        lvlh_rotation([7e6, 0], [0, 7e3, 0])
