"""Exact two-body relative motion of a chaser in the target's LVLH frame.

Frame (equations.md §0, §4): ``x`` radial outward, ``y`` along-track, ``z`` orbit normal,
rotating with the target at ``omega = theta' z_hat`` (``theta`` = argument of latitude,
``theta' = nu'`` on a Keplerian orbit). Newton's law for the chaser at ``r_t + rho``, written
in the rotating frame (transport theorem) with point-mass gravity on both bodies:

    x'' = 2 theta' y' + theta'' y + theta'^2 x - mu (r_t + x) / r_c^3 + mu / r_t^2 + u_x
    y'' = -2 theta' x' - theta'' x + theta'^2 y - mu y / r_c^3 + u_y
    z'' = -mu z / r_c^3 + u_z,          r_c = sqrt((r_t + x)^2 + y^2 + z^2)

(Curtis eq. 7.33 generalised; Alfriend et al., *Spacecraft Formation Flying*, eq. 4.12),
``u`` the chaser's non-gravitational acceleration in LVLH [m/s^2]. No linearisation: the
right-hand side is exact for unperturbed two-body motion of both spacecraft.

Two models:

- :class:`CircularRelativeMotion`: circular target (``r_t = a``, ``theta' = n``,
  ``theta'' = 0``); state ``[x, y, z, vx, vy, vz]`` (6).
- :class:`EllipticRelativeMotion`: eccentric target. The target's motion is carried by
  one extra state, its true anomaly ``nu``: with ``p = a (1 - e^2)``,
  ``r_t = p / (1 + e cos nu)``, ``nu' = sqrt(mu / p^3) (1 + e cos nu)^2``,
  ``theta'' = nu'' = -2 r_t' nu' / r_t``, ``r_t' = sqrt(mu / p) e sin nu``. State
  ``[x, y, z, vx, vy, vz, nu]`` (7); the system stays autonomous, so OCPs can use it
  directly (the final true anomaly follows from the initial one and the time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca

from dynamics.gravity import EARTH
from dynamics.orbits import mean_motion
from dynamics.validation import check_eccentricity, check_positive

__all__ = ["CircularRelativeMotion", "EllipticRelativeMotion", "relative_acceleration"]


def relative_acceleration(
    rho: Any, rho_dot: Any, r_t: Any, th_dot: Any, th_ddot: Any, mu: float
) -> Any:
    """Exact LVLH relative acceleration (module docstring), without the control.

    ``rho``, ``rho_dot``: relative position [m] and rotating-frame velocity [m/s];
    ``r_t`` target radius [m]; ``th_dot``, ``th_ddot`` frame rate [rad/s] and its
    derivative [rad/s^2]. Symbolic (SX/MX) or numeric.
    """
    x, y, z = rho[0], rho[1], rho[2]
    vx, vy = rho_dot[0], rho_dot[1]
    rc3 = ((r_t + x) ** 2 + y**2 + z**2) ** 1.5
    ax = 2 * th_dot * vy + th_ddot * y + th_dot**2 * x - mu * (r_t + x) / rc3 + mu / r_t**2
    ay = -2 * th_dot * vx - th_ddot * x + th_dot**2 * y - mu * y / rc3
    az = -mu * z / rc3
    return ca.vertcat(ax, ay, az)


@dataclass(frozen=True)
class CircularRelativeMotion:
    """Nonlinear relative motion about a circular target orbit of radius ``a`` [m]."""

    a: float
    """Radius of the target's circular orbit [m], > 0."""
    mu: float = EARTH.mu
    """Gravitational parameter [m^3/s^2], > 0."""

    state_names = ("x", "y", "z", "vx", "vy", "vz")
    control_names = ("ux", "uy", "uz")

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", check_positive(self.a, "a (target orbit radius)", "m"))
        object.__setattr__(self, "mu", check_positive(self.mu, "mu", "m^3/s^2"))

    @property
    def n(self) -> float:
        """Mean motion of the target ``sqrt(mu / a^3)`` [rad/s]."""
        return mean_motion(self.a, self.mu)

    def ode(self) -> ca.Function:
        """``ode(x, u, p) -> xdot``: ``x`` LVLH state (6), ``u`` LVLH accel. (3), ``p`` empty."""
        x = ca.SX.sym("x", 6)
        u = ca.SX.sym("u", 3)
        p = ca.SX.sym("p", 0)
        acc = relative_acceleration(x[0:3], x[3:6], self.a, self.n, 0.0, self.mu)
        xdot = ca.vertcat(x[3:6], acc + u)
        return ca.Function("relative_circular_ode", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])


@dataclass(frozen=True)
class EllipticRelativeMotion:
    """Nonlinear relative motion about an eccentric target orbit (``a`` [m], ``e``).

    State ``[x, y, z, vx, vy, vz, nu]``: LVLH relative position/velocity and the target's
    true anomaly [rad] (module docstring). ``e = 0`` is allowed (then ``nu' = n``).
    """

    a: float
    """Semi-major axis of the target's orbit [m], > 0."""
    e: float
    """Eccentricity of the target's orbit, in [0, 1)."""
    mu: float = EARTH.mu
    """Gravitational parameter [m^3/s^2], > 0."""

    state_names = ("x", "y", "z", "vx", "vy", "vz", "nu")
    control_names = ("ux", "uy", "uz")

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", check_positive(self.a, "a (semi-major axis)", "m"))
        object.__setattr__(self, "mu", check_positive(self.mu, "mu", "m^3/s^2"))
        object.__setattr__(self, "e", check_eccentricity(self.e))

    @property
    def p(self) -> float:
        """Semi-latus rectum ``a (1 - e^2)`` [m]."""
        return self.a * (1.0 - self.e**2)

    @property
    def n(self) -> float:
        """Mean motion ``sqrt(mu / a^3)`` [rad/s]."""
        return mean_motion(self.a, self.mu)

    def target_motion(self) -> ca.Function:
        """``target(nu) -> (r_t, r_t_dot, nu_dot, nu_ddot)`` of the Keplerian target [SI]."""
        nu = ca.SX.sym("nu")
        r_t, r_dot, nu_dot, nu_ddot = self._target(nu)
        return ca.Function(
            "target_motion", [nu], [r_t, r_dot, nu_dot, nu_ddot],
            ["nu"], ["r_t", "r_t_dot", "nu_dot", "nu_ddot"],
        )

    def _target(self, nu: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        p, e, mu = self.p, self.e, self.mu
        k = 1 + e * ca.cos(nu)
        r_t = p / k
        nu_dot = math.sqrt(mu / p**3) * k**2
        r_dot = math.sqrt(mu / p) * e * ca.sin(nu)
        nu_ddot = -2 * r_dot * nu_dot / r_t
        return r_t, r_dot, nu_dot, nu_ddot

    def ode(self) -> ca.Function:
        """``ode(x, u, p) -> xdot``: ``x`` = [LVLH state, nu] (7), ``u`` accel. (3), ``p`` empty."""
        x = ca.SX.sym("x", 7)
        u = ca.SX.sym("u", 3)
        p = ca.SX.sym("p", 0)
        r_t, _, nu_dot, nu_ddot = self._target(x[6])
        acc = relative_acceleration(x[0:3], x[3:6], r_t, nu_dot, nu_ddot, self.mu)
        xdot = ca.vertcat(x[3:6], acc + u, nu_dot)
        return ca.Function("relative_elliptic_ode", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])
