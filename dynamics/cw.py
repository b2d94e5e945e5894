"""Clohessy-Wiltshire (Hill) linear relative motion about a circular target orbit.

LVLH of the target (equations.md §0 and §4): ``x`` radial outward, ``y`` along-track,
``z`` orbit normal; state ``X = [x, y, z, vx, vy, vz]`` [m, m/s], control ``u`` = chaser
acceleration in LVLH [m/s^2]:

    x'' - 3 n^2 x - 2 n y' = u_x
    y'' + 2 n x'          = u_y
    z'' + n^2 z           = u_z

i.e. ``X' = A X + B u``. This module gives the closed-form state-transition matrix
(Clohessy & Wiltshire 1960; Vallado 4th ed. eq. 6-15/6-16; Curtis eq. 7.53), the response
to a constant input, the controllability Gramian, the analytic minimum-energy transfer and
the two-impulse transfer: the analytic references for the OCP engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from dynamics.errors import ModelParameterError
from dynamics.gravity import EARTH
from dynamics.hints import Arr
from dynamics.orbits import mean_motion
from dynamics.validation import as_vector, check_positive

__all__ = [
    "ClohessyWiltshire",
    "MinEnergyTransfer",
    "TwoImpulseTransfer",
]


#: Gauss-Legendre nodes/weights on [-1, 1] for the Gramian quadrature. The integrand is a
#: trigonometric polynomial of frequency <= 2n times a polynomial of degree <= 2; on
#: pieces of at most a quarter revolution 24 nodes integrate it to round-off.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)


def _stm_blocks(n: float, t: Any, sin: Any, cos: Any) -> list[list[Any]]:
    """Entries of the CW state-transition matrix (rows/cols ordered x, y, z, vx, vy, vz)."""
    s = sin(n * t)
    c = cos(n * t)
    nt = n * t
    return [
        [4 - 3 * c, 0, 0, s / n, 2 * (1 - c) / n, 0],
        [6 * (s - nt), 1, 0, -2 * (1 - c) / n, (4 * s - 3 * nt) / n, 0],
        [0, 0, c, 0, 0, s / n],
        [3 * n * s, 0, 0, c, 2 * s, 0],
        [-6 * n * (1 - c), 0, 0, -2 * s, 4 * c - 3, 0],
        [0, 0, -n * s, 0, 0, c],
    ]


@dataclass(frozen=True)
class MinEnergyTransfer:
    """Analytic minimum-energy CW transfer ``x0 -> xf`` in a fixed time ``T``.

    Minimises ``J = integral_0^T u^T u dt`` (no 1/2 factor) subject to the CW dynamics:
    ``J* = d^T W(T)^-1 d`` with ``d = xf - Phi(T) x0`` and
    ``u*(t) = B^T Phi(T - t)^T W(T)^-1 d``. With the cost ``1/2 integral u^T u`` the
    optimal control is the same and the optimal cost is half.
    """

    model: ClohessyWiltshire
    """The CW model the transfer is computed for."""
    x0: Arr
    """Initial LVLH state [m, m/s]."""
    xf: Arr
    """Final LVLH state [m, m/s]."""
    T: float
    """Transfer time [s]."""
    d: Arr
    """Free-response defect ``xf - Phi(T) x0``."""
    gramian: Arr
    """Controllability Gramian ``W(T)``."""
    costate: Arr
    """``lam = W(T)^-1 d`` (so that ``u*(t) = B^T Phi(T-t)^T lam``)."""
    cost: float
    """``J* = d^T W^-1 d = integral |u*|^2 dt`` [m^2/s^3]."""

    def control(self, t: Any) -> Arr:
        """Optimal acceleration ``u*(t)`` [m/s^2] in LVLH; shape (3,) or (len(t), 3)."""
        ts = np.asarray(t, dtype=float)
        out = np.array(
            [self.model.B.T @ self.model.stm(self.T - ti).T @ self.costate for ti in ts.ravel()]
        )
        return out[0] if ts.ndim == 0 else out.reshape(ts.shape + (3,))


@dataclass(frozen=True)
class TwoImpulseTransfer:
    """Two-impulse CW transfer: ``dv1`` at ``t = 0``, coast ``T``, ``dv2`` at ``t = T``."""

    dv1: Arr
    """First impulse (LVLH) [m/s]."""
    dv2: Arr
    """Second impulse (LVLH) [m/s]."""
    T: float
    """Transfer time [s]."""

    @property
    def total_dv(self) -> float:
        """``|dv1| + |dv2|`` [m/s]."""
        return float(np.linalg.norm(self.dv1) + np.linalg.norm(self.dv2))


@dataclass(frozen=True)
class ClohessyWiltshire:
    """Clohessy-Wiltshire model about a circular orbit of mean motion ``n`` (equations.md §4).

    Build from the mean motion or, with :meth:`from_radius`, from the orbit radius.
    """

    n: float
    """Mean motion of the target's circular orbit [rad/s], > 0."""

    state_names = ("x", "y", "z", "vx", "vy", "vz")
    control_names = ("ux", "uy", "uz")

    def __post_init__(self) -> None:
        object.__setattr__(self, "n", check_positive(self.n, "n (mean motion)", "rad/s"))

    @classmethod
    def from_radius(cls, radius: float, mu: float = EARTH.mu) -> ClohessyWiltshire:
        """CW model for a circular orbit of radius ``radius`` [m]: ``n = sqrt(mu / r^3)``."""
        return cls(mean_motion(check_positive(radius, "radius", "m"), mu))

    @property
    def period(self) -> float:
        """Orbital period ``2 pi / n`` [s]."""
        return 2.0 * math.pi / self.n

    @property
    def A(self) -> Arr:
        """System matrix (6x6) of ``X' = A X + B u``."""
        n = self.n
        A = np.zeros((6, 6))
        A[0:3, 3:6] = np.eye(3)
        A[3, 0] = 3 * n**2
        A[3, 4] = 2 * n
        A[4, 3] = -2 * n
        A[5, 2] = -(n**2)
        return A

    @property
    def B(self) -> Arr:
        """Input matrix (6x3): the control is an acceleration."""
        return np.vstack((np.zeros((3, 3)), np.eye(3)))

    def ode(self) -> ca.Function:
        """``ode(x, u, p) -> xdot``: ``x`` LVLH state (6), ``u`` LVLH acceleration (3), ``p`` empty.

        ``xdot = A x + B u`` (equations.md §4).
        """
        x = ca.SX.sym("x", 6)
        u = ca.SX.sym("u", 3)
        p = ca.SX.sym("p", 0)
        xdot = ca.mtimes(ca.DM(self.A), x) + ca.mtimes(ca.DM(self.B), u)
        return ca.Function("cw_ode", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])

    def stm(self, t: float) -> Arr:
        """Closed-form state-transition matrix ``Phi(t) = expm(A t)`` (6x6), ``t`` [s].

        Clohessy & Wiltshire (1960); Vallado 4th ed. eqs. 6-15/6-16 in this frame order.
        ``t`` may be negative (backward propagation).
        """
        return np.array(_stm_blocks(self.n, float(t), np.sin, np.cos), dtype=float)

    def stm_function(self) -> ca.Function:
        """``stm(t) -> Phi`` as a CasADi Function (``t`` may be symbolic, e.g. free final time)."""
        t = ca.SX.sym("t")
        rows = _stm_blocks(self.n, t, ca.sin, ca.cos)
        Phi = ca.vertcat(*[ca.horzcat(*row) for row in rows])
        return ca.Function("cw_stm", [t], [Phi], ["t"], ["Phi"])

    def propagate(self, x0: Any, t: float, u: Any = None) -> Arr:
        """State at time ``t`` [s] from ``x0`` with a constant LVLH acceleration ``u`` (or 0)."""
        x0 = as_vector(x0, 6, "x0")
        xt = self.stm(t) @ x0
        if u is not None:
            xt = xt + self.input_response(t) @ as_vector(u, 3, "u")
        return xt

    def input_response(self, t: float) -> Arr:
        """``Gamma(t) = integral_0^t Phi(s) B ds`` (6x3): response to a constant input.

        ``X(t) = Phi(t) X0 + Gamma(t) u`` for ``u`` held constant on ``[0, t]`` (closed form,
        term-by-term integral of the STM's velocity columns).
        """
        n, t = self.n, float(t)
        s, c, nt = math.sin(n * t), math.cos(n * t), n * t
        G = np.zeros((6, 3))
        # position rows: integral of Phi_rv
        G[0, 0] = (1 - c) / n**2
        G[0, 1] = 2 * (nt - s) / n**2
        G[1, 0] = -2 * (nt - s) / n**2
        G[1, 1] = 4 * (1 - c) / n**2 - 1.5 * t**2
        G[2, 2] = (1 - c) / n**2
        # velocity rows: integral of Phi_vv
        G[3, 0] = s / n
        G[3, 1] = 2 * (1 - c) / n
        G[4, 0] = -2 * (1 - c) / n
        G[4, 1] = 4 * s / n - 3 * t
        G[5, 2] = s / n
        return G

    def gramian(self, T: float) -> Arr:
        """Controllability Gramian ``W(T) = integral_0^T Phi(T-s) B B^T Phi(T-s)^T ds`` (6x6).

        Composite Gauss-Legendre quadrature (24 nodes per piece of at most a quarter
        revolution) of the closed-form integrand ``Phi(tau) B B^T Phi(tau)^T``: the
        integrand is entire, so the rule is exact to round-off for every ``T`` (short
        transfers included, where a closed form would suffer cancellation).
        """
        T = check_positive(T, "T (transfer time)", "s")
        pieces = max(1, math.ceil(self.n * T / (0.5 * math.pi)))
        edges = np.linspace(0.0, T, pieces + 1)
        W = np.zeros((6, 6))
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            half = 0.5 * (hi - lo)
            for xk, wk in zip(_GL_X, _GL_W, strict=True):
                G = self.stm(lo + half * (xk + 1.0))[:, 3:6]
                W += (wk * half) * (G @ G.T)
        return 0.5 * (W + W.T)

    def min_energy_transfer(self, x0: Any, xf: Any, T: float) -> MinEnergyTransfer:
        """Minimum-energy transfer ``x0 -> xf`` in time ``T`` [s] (see :class:`MinEnergyTransfer`).

        The cost is ``J = integral_0^T u^T u dt`` [m^2/s^3]; its minimum is
        ``d^T W(T)^-1 d``. ``W`` is solved after symmetric diagonal scaling (its entries
        span ``T`` to ``T^3``).
        """
        x0 = as_vector(x0, 6, "x0")
        xf = as_vector(xf, 6, "xf")
        W = self.gramian(T)
        d = xf - self.stm(T) @ x0
        sc = 1.0 / np.sqrt(np.diag(W))
        Ws = W * np.outer(sc, sc)
        lam = sc * scipy.linalg.solve(Ws, sc * d, assume_a="pos")
        return MinEnergyTransfer(
            model=self, x0=x0, xf=xf, T=float(T), d=d, gramian=W, costate=lam,
            cost=float(d @ lam),
        )

    def two_impulse_transfer(self, x0: Any, xf: Any, T: float) -> TwoImpulseTransfer:
        """Two-impulse transfer ``x0 -> xf`` in time ``T`` [s] (Vallado 4th ed. §6.8).

        With ``Phi = [[Phi_rr, Phi_rv], [Phi_vr, Phi_vv]]``:
        ``v0+ = Phi_rv^-1 (rf - Phi_rr r0)``, ``dv1 = v0+ - v0``,
        ``dv2 = vf - (Phi_vr r0 + Phi_vv v0+)``. Raises ``ModelParameterError`` when
        ``Phi_rv(T)`` is singular (e.g. ``n T`` a multiple of pi for the out-of-plane motion,
        or near a whole number of revolutions in-plane).
        """
        x0 = as_vector(x0, 6, "x0")
        xf = as_vector(xf, 6, "xf")
        T = check_positive(T, "T (transfer time)", "s")
        Phi = self.stm(T)
        Prr, Prv, Pvr, Pvv = Phi[:3, :3], Phi[:3, 3:], Phi[3:, :3], Phi[3:, 3:]
        # Phi_rv is block diagonal: in-plane 2x2 and out-of-plane sin(nT)/n.
        cond = np.linalg.cond(Prv * self.n)
        if not np.isfinite(cond) or cond > 1e10:
            raise ModelParameterError(
                f"T = {T!r} s (n T = {self.n * T:.6g} rad) is a singular two-impulse transfer "
                f"time: Phi_rv(T) has condition number {cond:.3g}. Avoid n T near multiples "
                "of pi (out-of-plane) and of 2 pi (in-plane); shift T slightly"
            )
        v0p = np.linalg.solve(Prv, xf[:3] - Prr @ x0[:3])
        vf_minus = Pvr @ x0[:3] + Pvv @ v0p
        return TwoImpulseTransfer(dv1=v0p - x0[3:], dv2=xf[3:] - vf_minus, T=T)

