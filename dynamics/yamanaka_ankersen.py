"""Tschauner-Hempel linear relative motion and the Yamanaka-Ankersen state-transition matrix.

Linearising the exact relative motion (:mod:`dynamics.relative_nonlinear`) for
``|rho| << r_t`` about a Keplerian target of eccentricity ``e`` gives the linear
time-varying equations (LVLH: ``x`` radial, ``y`` along-track, ``z`` normal)

    x'' = 2 nu' y' + nu'' y + (nu'^2 + 2 mu / r_t^3) x + u_x
    y'' = -2 nu' x' - nu'' x + (nu'^2 - mu / r_t^3) y + u_y
    z'' = -(mu / r_t^3) z + u_z

With the true anomaly ``nu`` as independent variable and the Tschauner-Hempel (1965)
variables ``x~ = rho_e x`` (same for ``y, z``), ``rho_e = 1 + e cos nu``, ``()' = d/dnu``:

    x~'' - 3 x~ / rho_e - 2 y~' = 0,    y~'' + 2 x~' = 0,    z~'' + z~ = 0

Yamanaka & Ankersen (2002, J. Guid. Control Dyn. 25(1), 60-66) give its fundamental
solution; rewritten in this project's frame (theirs has ``x`` along-track and ``z``
radially *inward*), with ``s = rho_e sin nu``, ``c = rho_e cos nu``,
``s' = cos nu + e cos 2 nu``, ``c' = -(sin nu + e sin 2 nu)`` and
``J = k^2 (t - t0) = integral dnu / rho_e^2``, ``k^2 = sqrt(mu / p^3)``, the columns of
the in-plane fundamental matrix on ``[x~, y~, x~', y~']`` are

    [0, 1, 0, 0]
    [s, c (1 + 1/rho_e), s', -2 s]
    [c, -s (1 + 1/rho_e), c', -(2 c - e)]
    [2 - 3 e s J, -3 rho_e^2 J, -3 e (s' J + s / rho_e^2), -3 (1 - 2 e s J)]

and the out-of-plane motion is a rotation by ``nu - nu0``. The state-transition matrix is
``Psi(nu1) Psi(nu0)^-1`` (the 4x4 inverse is taken numerically; it is well conditioned
for ``e < 1``). Conversions to/from LVLH time-domain states:
``x~' = -e sin nu x + x_dot / (k^2 rho_e)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from dynamics.gravity import EARTH
from dynamics.hints import Arr
from dynamics.orbits import (
    mean_motion,
    mean_to_true_anomaly,
    true_to_mean_anomaly,
)
from dynamics.validation import as_vector, check_eccentricity, check_positive

__all__ = ["YamanakaAnkersen", "th_fundamental_matrix", "ya_stm"]



def th_fundamental_matrix(e: float, nu: float, J: float) -> Arr:
    """In-plane Tschauner-Hempel fundamental matrix (4x4) on ``[x~, y~, x~', y~']``.

    ``nu`` true anomaly [rad], ``J = integral_{nu_ref}^{nu} dnu / (1 + e cos nu)^2`` (any
    fixed reference); module docstring, after Yamanaka & Ankersen (2002).
    """
    e = check_eccentricity(e)
    rho = 1.0 + e * math.cos(nu)
    s = rho * math.sin(nu)
    c = rho * math.cos(nu)
    ds = math.cos(nu) + e * math.cos(2 * nu)
    dc = -(math.sin(nu) + e * math.sin(2 * nu))
    return np.array(
        [
            [0.0, s, c, 2 - 3 * e * s * J],
            [1.0, c * (1 + 1 / rho), -s * (1 + 1 / rho), -3 * rho**2 * J],
            [0.0, ds, dc, -3 * e * (ds * J + s / rho**2)],
            [0.0, -2 * s, -(2 * c - e), -3 * (1 - 2 * e * s * J)],
        ]
    )


def ya_stm(e: float, nu0: float, nu1: float) -> Arr:
    """Yamanaka-Ankersen STM (6x6) of the Tschauner-Hempel variables from ``nu0`` to ``nu1``.

    State order ``[x~, y~, z~, x~', y~', z~']`` (``' = d/dnu``, LVLH axes). ``nu1 - nu0`` may
    exceed 2 pi (several revolutions) or be negative. ``J`` is obtained exactly from the
    mean-anomaly difference, ``J = (M1 - M0) / (1 - e^2)^(3/2)``.
    """
    e = check_eccentricity(e)
    nu0, nu1 = float(nu0), float(nu1)
    J = (true_to_mean_anomaly(nu1, e) - true_to_mean_anomaly(nu0, e)) / (1 - e**2) ** 1.5
    P1 = th_fundamental_matrix(e, nu1, J)
    P0 = th_fundamental_matrix(e, nu0, 0.0)
    ip = np.linalg.solve(P0.T, P1.T).T  # P1 @ inv(P0)
    d = nu1 - nu0
    cd, sd = math.cos(d), math.sin(d)
    Phi = np.zeros((6, 6))
    idx = [0, 1, 3, 4]  # in-plane positions in the 6-state
    Phi[np.ix_(idx, idx)] = ip
    Phi[2, 2], Phi[2, 5], Phi[5, 2], Phi[5, 5] = cd, sd, -sd, cd
    return Phi


@dataclass(frozen=True)
class YamanakaAnkersen:
    """Linear relative motion about an eccentric Keplerian target (``a`` [m], ``e``).

    ``e = 0`` reduces to Clohessy-Wiltshire. LVLH states are ``[x, y, z, vx, vy, vz]``
    [m, m/s] with time derivatives; the target's position on its orbit is given by its
    true anomaly ``nu`` [rad].
    """

    a: float
    """Semi-major axis of the target's orbit [m], > 0."""
    e: float
    """Eccentricity, in [0, 1)."""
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
        """Mean motion [rad/s]."""
        return mean_motion(self.a, self.mu)

    @property
    def k2(self) -> float:
        """``k^2 = sqrt(mu / p^3)`` [rad/s] so that ``nu' = k^2 (1 + e cos nu)^2``."""
        return math.sqrt(self.mu / self.p**3)

    def true_anomaly_after(self, nu0: float, dt: float) -> float:
        """Target true anomaly [rad] a time ``dt`` [s] after ``nu0`` (Kepler's equation).

        Continuous: grows by 2 pi per revolution.
        """
        M1 = true_to_mean_anomaly(float(nu0), self.e) + self.n * float(dt)
        return mean_to_true_anomaly(M1, self.e)

    def to_transformed(self, X: Any, nu: float) -> Arr:
        """LVLH state ``[rho, rho_dot]`` at true anomaly ``nu`` -> ``[rho~, rho~']``."""
        X = as_vector(X, 6, "X (LVLH state)")
        rho_e = 1.0 + self.e * math.cos(nu)
        pos = rho_e * X[:3]
        vel = -self.e * math.sin(nu) * X[:3] + X[3:] / (self.k2 * rho_e)
        return np.concatenate((pos, vel))

    def from_transformed(self, Xt: Any, nu: float) -> Arr:
        """Inverse of :meth:`to_transformed`."""
        Xt = as_vector(Xt, 6, "Xt (transformed state)")
        rho_e = 1.0 + self.e * math.cos(nu)
        pos = Xt[:3] / rho_e
        vel = self.k2 * (rho_e * Xt[3:] + self.e * math.sin(nu) * Xt[:3])
        return np.concatenate((pos, vel))

    def _transform_matrix(self, nu: float) -> Arr:
        rho_e = 1.0 + self.e * math.cos(nu)
        T = np.zeros((6, 6))
        T[:3, :3] = rho_e * np.eye(3)
        T[3:, :3] = -self.e * math.sin(nu) * np.eye(3)
        T[3:, 3:] = np.eye(3) / (self.k2 * rho_e)
        return T

    def stm(self, nu0: float, nu1: float) -> Arr:
        """STM (6x6) of the LVLH state ``[rho, rho_dot]`` from true anomaly ``nu0`` to ``nu1``."""
        T0 = self._transform_matrix(nu0)
        T1 = self._transform_matrix(nu1)
        return np.asarray(np.linalg.solve(T1, ya_stm(self.e, nu0, nu1) @ T0), dtype=float)

    def propagate(self, X0: Any, nu0: float, dt: float) -> tuple[Arr, float]:
        """Propagate the LVLH state ``X0`` at true anomaly ``nu0`` for ``dt`` [s].

        Returns ``(X1, nu1)``.
        """
        X0 = as_vector(X0, 6, "X0 (LVLH state)")
        nu1 = self.true_anomaly_after(nu0, dt)
        return self.stm(nu0, nu1) @ X0, nu1

    def ode(self) -> ca.Function:
        """Linearised (Tschauner-Hempel, time domain) ``ode(x, u, p) -> xdot``.

        ``x = [x, y, z, vx, vy, vz, nu]`` (7; LVLH and the target's true anomaly),
        ``u`` LVLH acceleration (3) [m/s^2], ``p`` empty. Equations in the module docstring.
        """
        x = ca.SX.sym("x", 7)
        u = ca.SX.sym("u", 3)
        p = ca.SX.sym("p", 0)
        nu = x[6]
        k = 1 + self.e * ca.cos(nu)
        r_t = self.p / k
        nu_dot = self.k2 * k**2
        r_dot = math.sqrt(self.mu / self.p) * self.e * ca.sin(nu)
        nu_ddot = -2 * r_dot * nu_dot / r_t
        g = self.mu / r_t**3
        X, Y, Z, VX, VY = x[0], x[1], x[2], x[3], x[4]
        acc = ca.vertcat(
            2 * nu_dot * VY + nu_ddot * Y + (nu_dot**2 + 2 * g) * X,
            -2 * nu_dot * VX - nu_ddot * X + (nu_dot**2 - g) * Y,
            -g * Z,
        )
        xdot = ca.vertcat(x[3:6], acc + u, nu_dot)
        return ca.Function("tschauner_hempel_ode", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])
