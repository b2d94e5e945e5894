"""Keplerian orbits: classical elements, Cartesian states, two-body ODE, Kepler propagation.

Elliptic orbits only (``0 <= e < 1``): rendezvous targets are bound. Everything is SI
(m, s, rad) and expressed in an Earth-centred inertial frame; ``mu`` is the gravitational
parameter of the central body [m^3/s^2] and is always an argument (default:
``dynamics.gravity.EARTH.mu``).

References: Vallado, *Fundamentals of Astrodynamics and Applications*, 4th ed., algorithms
9 (RV2COE), 10 (COE2RV) and 2 (KepEqtnE); Curtis, *Orbital Mechanics for Engineering
Students*, ch. 3-4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from dynamics.errors import ModelParameterError, StateError
from dynamics.gravity import EARTH
from dynamics.validation import as_vector, check_eccentricity, check_positive

#: Below this eccentricity (resp. inclination [rad]) the orbit is treated as circular
#: (resp. equatorial) when converting a Cartesian state to elements.
SINGULAR_TOL = 1e-11

_TWO_PI = 2.0 * math.pi

__all__ = [
    "OrbitElements",
    "cartesian_to_elements",
    "eccentric_to_true_anomaly",
    "elements_to_cartesian",
    "kepler_propagate",
    "mean_motion",
    "mean_to_true_anomaly",
    "orbital_period",
    "solve_kepler",
    "true_to_eccentric_anomaly",
    "true_to_mean_anomaly",
    "two_body_ode",
]


@dataclass(frozen=True)
class OrbitElements:
    """Classical (Keplerian) orbital elements of an elliptic orbit.

    Angles are radians. For a circular orbit ``argp`` is 0 and ``nu`` is the argument of
    latitude; for an equatorial orbit ``raan`` is 0 and ``argp`` is measured from the
    inertial x axis (these are the conventions :func:`cartesian_to_elements` returns).
    """

    a: float
    """Semi-major axis [m], > 0."""
    e: float
    """Eccentricity [-], in [0, 1)."""
    i: float
    """Inclination [rad], in [0, pi]."""
    raan: float
    """Right ascension of the ascending node [rad]."""
    argp: float
    """Argument of periapsis [rad]."""
    nu: float
    """True anomaly [rad]."""

    def __post_init__(self) -> None:
        check_positive(self.a, "a (semi-major axis)", "m")
        check_eccentricity(self.e)
        inc = float(self.i)
        if not math.isfinite(inc) or inc < 0.0 or inc > math.pi:
            raise ModelParameterError(
                f"i (inclination) = {self.i!r} rad is invalid: it must be in [0, pi] "
                "(angles are radians; convert degrees with math.radians)"
            )
        for name in ("raan", "argp", "nu"):
            if not math.isfinite(float(getattr(self, name))):
                raise ModelParameterError(f"{name} = {getattr(self, name)!r} must be finite")
        for name in ("a", "e", "i", "raan", "argp", "nu"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def p(self) -> float:
        """Semi-latus rectum ``a (1 - e^2)`` [m]."""
        return self.a * (1.0 - self.e**2)

    def radius(self) -> float:
        """Orbit radius at the current true anomaly, ``p / (1 + e cos nu)`` [m]."""
        return self.p / (1.0 + self.e * math.cos(self.nu))

    def mean_anomaly(self) -> float:
        """Mean anomaly [rad] in [0, 2 pi) at the current true anomaly."""
        return true_to_mean_anomaly(self.nu, self.e) % _TWO_PI

    def with_true_anomaly(self, nu: float) -> OrbitElements:
        """The same orbit at another true anomaly ``nu`` [rad]."""
        return OrbitElements(self.a, self.e, self.i, self.raan, self.argp, nu)


def mean_motion(a: float, mu: float = EARTH.mu) -> float:
    """Mean motion ``n = sqrt(mu / a^3)`` [rad/s] of an orbit of semi-major axis ``a`` [m]."""
    check_positive(a, "a (semi-major axis)", "m")
    check_positive(mu, "mu", "m^3/s^2")
    return math.sqrt(mu / a**3)


def orbital_period(a: float, mu: float = EARTH.mu) -> float:
    """Orbital period ``2 pi / n`` [s]."""
    return _TWO_PI / mean_motion(a, mu)


def true_to_eccentric_anomaly(nu: float, e: float) -> float:
    """Eccentric anomaly E [rad] of true anomaly ``nu`` [rad], continuous in ``nu``.

    ``tan(E/2) = sqrt((1-e)/(1+e)) tan(nu/2)``, unwrapped so that ``E`` and ``nu`` lie in
    the same revolution (``E = nu`` at every multiple of pi).
    """
    e = check_eccentricity(e)
    k = math.floor((nu + math.pi) / _TWO_PI)
    nu_w = nu - k * _TWO_PI  # in [-pi, pi)
    E_w = 2.0 * math.atan2(math.sqrt(1.0 - e) * math.sin(nu_w / 2.0),
                           math.sqrt(1.0 + e) * math.cos(nu_w / 2.0))
    return E_w + k * _TWO_PI


def eccentric_to_true_anomaly(E: float, e: float) -> float:
    """True anomaly [rad] of eccentric anomaly ``E`` [rad], continuous (same revolution)."""
    e = check_eccentricity(e)
    k = math.floor((E + math.pi) / _TWO_PI)
    E_w = E - k * _TWO_PI
    nu_w = 2.0 * math.atan2(math.sqrt(1.0 + e) * math.sin(E_w / 2.0),
                            math.sqrt(1.0 - e) * math.cos(E_w / 2.0))
    return nu_w + k * _TWO_PI


def true_to_mean_anomaly(nu: float, e: float) -> float:
    """Mean anomaly ``M = E - e sin E`` [rad] of true anomaly ``nu``, continuous in ``nu``."""
    E = true_to_eccentric_anomaly(nu, e)
    return E - e * math.sin(E)


def solve_kepler(M: float, e: float, tol: float = 1e-15, max_iter: int = 50) -> float:
    """Solve Kepler's equation ``M = E - e sin E`` for the eccentric anomaly E [rad].

    Newton iteration (Vallado algorithm 2) from ``E0 = M + e sin M`` on the reduced
    anomaly, converging quadratically; the result is continuous in ``M`` (same revolution).
    Raises ``StateError`` if it does not converge (it always does for ``0 <= e < 1``).
    """
    e = check_eccentricity(e)
    if not math.isfinite(M):
        raise StateError(f"mean anomaly M = {M!r} must be finite")
    k = math.floor((M + math.pi) / _TWO_PI)
    Mw = M - k * _TWO_PI  # in [-pi, pi)
    E = Mw + e * math.sin(Mw) if e < 0.8 else math.copysign(math.pi, Mw) if Mw else 0.0
    for _ in range(max_iter):
        f = E - e * math.sin(E) - Mw
        dE = f / (1.0 - e * math.cos(E))
        E -= dE
        if abs(dE) <= tol * max(1.0, abs(E)):
            return E + k * _TWO_PI
    raise StateError(  # pragma: no cover - Newton converges for every elliptic orbit
        f"Kepler's equation did not converge for M = {M!r}, e = {e!r}"
    )


def mean_to_true_anomaly(M: float, e: float) -> float:
    """True anomaly [rad] of mean anomaly ``M`` [rad] (solves Kepler's equation)."""
    return eccentric_to_true_anomaly(solve_kepler(M, e), e)


def _rot_pqw_to_eci(raan: float, i: float, argp: float) -> NDArray[np.float64]:
    """Perifocal -> inertial rotation ``R3(-raan) R1(-i) R3(-argp)``."""
    cO, sO = math.cos(raan), math.sin(raan)
    ci, si = math.cos(i), math.sin(i)
    cw, sw = math.cos(argp), math.sin(argp)
    return np.array(
        [
            [cO * cw - sO * sw * ci, -cO * sw - sO * cw * ci, sO * si],
            [sO * cw + cO * sw * ci, -sO * sw + cO * cw * ci, -cO * si],
            [sw * si, cw * si, ci],
        ]
    )


def elements_to_cartesian(
    el: OrbitElements, mu: float = EARTH.mu
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Inertial position [m] and velocity [m/s] of the orbit ``el`` (Vallado alg. 10, COE2RV).

    Returns ``(r, v)``, two 3-vectors. Stack them with ``np.concatenate`` for the
    ``x = [r, v]`` state of :func:`two_body_ode`.
    """
    check_positive(mu, "mu", "m^3/s^2")
    p = el.p
    cn, sn = math.cos(el.nu), math.sin(el.nu)
    r_pqw = np.array([p * cn, p * sn, 0.0]) / (1.0 + el.e * cn)
    v_pqw = math.sqrt(mu / p) * np.array([-sn, el.e + cn, 0.0])
    rot = _rot_pqw_to_eci(el.raan, el.i, el.argp)
    return rot @ r_pqw, rot @ v_pqw


def cartesian_to_elements(r: Any, v: Any, mu: float = EARTH.mu) -> OrbitElements:
    """Classical elements of the inertial state ``(r [m], v [m/s])`` (Vallado alg. 9, RV2COE).

    Singular cases (to :data:`SINGULAR_TOL`): circular orbits get ``argp = 0`` and ``nu`` =
    argument of latitude (inclined) or true longitude (equatorial); equatorial orbits get
    ``raan = 0`` and ``argp`` = longitude of periapsis. Angles are returned in [0, 2 pi).
    Raises ``StateError`` for an unbound (``e >= 1``) or rectilinear state.
    """
    check_positive(mu, "mu", "m^3/s^2")
    r = as_vector(r, 3, "r")
    v = as_vector(v, 3, "v")
    rn = float(np.linalg.norm(r))
    if rn == 0.0:
        raise StateError("r = 0: the position must not be the centre of attraction")
    h = np.cross(r, v)
    hn = float(np.linalg.norm(h))
    if hn <= 1e-12 * rn * max(float(np.linalg.norm(v)), 1e-300):
        raise StateError(
            "r and v are parallel (rectilinear orbit, angular momentum 0); classical "
            "elements are undefined"
        )
    energy = 0.5 * float(v @ v) - mu / rn
    if energy >= 0.0:
        raise StateError(
            f"specific energy {energy:.6g} J/kg >= 0: the state is not on a bound (elliptic) "
            "orbit; check units (m, m/s) and mu"
        )
    a = -mu / (2.0 * energy)
    e_vec = np.cross(v, h) / mu - r / rn
    e = float(np.linalg.norm(e_vec))
    if e >= 1.0:  # pragma: no cover - excluded by the energy test up to round-off
        raise StateError(f"eccentricity {e:.12g} >= 1: not an elliptic orbit")
    k_hat = h / hn
    inc = math.acos(max(-1.0, min(1.0, k_hat[2])))
    node = np.array([-h[1], h[0], 0.0])  # z x h
    nn = float(np.linalg.norm(node))
    equatorial = nn <= SINGULAR_TOL * hn
    circular = e <= SINGULAR_TOL

    def angle_between(u: NDArray[np.float64], w: NDArray[np.float64]) -> float:
        # Angle from u to w measured positively about the orbit normal, in [0, 2 pi).
        return math.atan2(float(k_hat @ np.cross(u, w)), float(u @ w)) % _TWO_PI

    x_axis = np.array([1.0, 0.0, 0.0])
    if equatorial:
        raan = 0.0
        ref = x_axis
    else:
        raan = math.atan2(node[1], node[0]) % _TWO_PI
        ref = node / nn
    if circular:
        argp = 0.0
        nu = angle_between(ref, r)
    else:
        argp = angle_between(ref, e_vec)
        nu = angle_between(e_vec, r)
    return OrbitElements(a=a, e=e if not circular else 0.0, i=inc, raan=raan, argp=argp, nu=nu)


def kepler_propagate(el: OrbitElements, dt: float, mu: float = EARTH.mu) -> OrbitElements:
    """Elements after a time ``dt`` [s] of unperturbed two-body motion (analytic).

    Advances the mean anomaly by ``n dt`` and solves Kepler's equation (Vallado alg. 8/2).
    ``dt`` may be negative or span many revolutions; the returned true anomaly is
    continuous (``nu`` grows by 2 pi per revolution, not wrapped).
    """
    dt = float(dt)
    if not math.isfinite(dt):
        raise StateError(f"dt = {dt!r} s must be finite")
    n = mean_motion(el.a, mu)
    M1 = true_to_mean_anomaly(el.nu, el.e) + n * dt
    return el.with_true_anomaly(mean_to_true_anomaly(M1, el.e))


def two_body_ode(mu: float = EARTH.mu) -> ca.Function:
    """Two-body equations of motion as ``ode(x, u, p) -> xdot``.

    ``x = [r, v]`` (6; inertial position [m] and velocity [m/s]), ``u`` = additional
    inertial acceleration [m/s^2] (3; thrust or perturbations), ``p`` empty:
    ``r' = v``, ``v' = -mu r / |r|^3 + u`` (equations.md §3, point mass).
    """
    check_positive(mu, "mu", "m^3/s^2")
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 3)
    p = ca.SX.sym("p", 0)
    r = x[0:3]
    v = x[3:6]
    rn = ca.sqrt(ca.dot(r, r))
    xdot = ca.vertcat(v, -mu * r / rn**3 + u)
    return ca.Function("two_body_ode", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])
