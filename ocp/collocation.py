"""Direct collocation (orthogonal collocation on finite elements): Legendre and Radau.

On interval ``k`` the state is the degree-``d`` polynomial through the node ``x_k`` at
``tau_0 = 0`` and the collocation states ``X_1 .. X_d`` at the roots ``tau_1 .. tau_d`` of
``casadi.collocation_points(d, scheme)``; the control is constant. The NLP enforces the ODE
at the roots and continuity at the end of the interval (Biegler, *Nonlinear Programming*,
SIAM 2010, sec. 10.2; the CasADi example ``direct_collocation.py``)::

    h f(X_r, u_k, p) = sum_j C[j, r] X_j,   r = 1 .. d      (collocation equations)
    x_{k+1} = sum_j D[j] X_j                                (continuity: the gap)

with ``C[j, r] = l_j'(tau_r)``, ``D[j] = l_j(1)`` from the Lagrange basis ``l_j`` on
``tau_0 .. tau_d``. Lagrange terms use the interpolatory quadrature on the roots
(Gauss-Legendre: exact to degree ``2d - 1``; Gauss-Radau: ``2d - 2``). With Radau the last
root is ``tau_d = 1``, so ``x_{k+1} = X_d`` (stiffly accurate); Legendre's order at the nodes
is ``2d``, Radau's ``2d - 1``.
"""

from __future__ import annotations

from enum import Enum
from typing import Any

import casadi as ca
import numpy as np

from ocp.errors import OcpDefinitionError
from ocp.problem import OptimalControlProblem
from ocp.transcription import Arr, IntervalPieces, Transcription


class CollocationScheme(Enum):
    """Collocation points (value = name for ``casadi.collocation_points``)."""

    LEGENDRE = "legendre"
    RADAU = "radau"


def collocation_coefficients(
    degree: int, scheme: CollocationScheme
) -> tuple[Arr, Arr, Arr, Arr]:
    """``(tau, C, D, b)``: roots ``tau_1..tau_d``, derivative matrix ``C`` ((d+1) x d),
    continuity weights ``D`` (d+1) and quadrature weights ``b`` (d) on the roots."""
    roots = np.asarray(ca.collocation_points(degree, scheme.value), dtype=float)
    tau = np.concatenate([[0.0], roots])
    d = degree
    C = np.zeros((d + 1, d))
    D = np.zeros(d + 1)
    for j in range(d + 1):
        others = np.delete(tau, j)
        basis = np.poly1d(np.poly(others)) / np.prod(tau[j] - others)
        D[j] = basis(1.0)
        dbasis = np.polyder(basis)
        for r in range(1, d + 1):
            C[j, r - 1] = dbasis(tau[r])
    b = np.zeros(d)
    for j in range(d):
        others = np.delete(roots, j)
        basis = np.poly1d(np.poly(others)) / np.prod(roots[j] - others) if d > 1 else (
            np.poly1d([1.0])
        )
        integ = np.polyint(basis)
        b[j] = integ(1.0) - integ(0.0)
    return roots, C, D, b


class DirectCollocation(Transcription):
    """Direct collocation on ``N`` uniform intervals.

    Args:
        N: number of intervals (>= 1).
        degree: polynomial degree ``d`` in 1 .. 5.
        scheme: :class:`CollocationScheme` or its name (``'legendre'`` / ``'radau'``).
    """

    def __init__(
        self, N: int, *, degree: int = 3, scheme: CollocationScheme | str = CollocationScheme.RADAU
    ) -> None:
        super().__init__(N)
        if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) or not (
            1 <= degree <= 5
        ):
            raise OcpDefinitionError(f"collocation degree = {degree!r} must be an integer 1..5")
        if isinstance(scheme, str):
            try:
                scheme = CollocationScheme(scheme.lower())
            except ValueError as exc:
                raise OcpDefinitionError(
                    f"collocation scheme {scheme!r} unknown; use 'legendre' or 'radau'"
                ) from exc
        if not isinstance(scheme, CollocationScheme):
            raise OcpDefinitionError(f"scheme must be a CollocationScheme, got {scheme!r}")
        self.degree = int(degree)
        self.scheme = scheme
        self.tau, self.C, self.D, self.b = collocation_coefficients(self.degree, scheme)

    def describe(self) -> str:
        """E.g. ``DirectCollocation(N=40, radau d=3)``."""
        return f"DirectCollocation(N={self.N}, {self.scheme.value} d={self.degree})"

    def _n_interval_vars(self, nx: int) -> int:
        return self.degree * nx

    def _interval_taus(self) -> Arr:
        return self.tau

    def _interval(
        self,
        prob: OptimalControlProblem,
        lagrange: ca.Function,
        xk: ca.SX,
        vk: ca.SX,
        uk: ca.SX,
        ak: ca.SX,
        p_ode: ca.SX,
        pik: ca.SX,
        tk: ca.SX | float,
        h: ca.SX | float,
        T: ca.SX | float,
    ) -> IntervalPieces:
        nx, d = prob.nx, self.degree
        Xs = [xk] + [vk[j * nx : (j + 1) * nx] for j in range(d)]
        eqs = []
        quad = ca.SX.zeros(lagrange.numel_out(0))
        for r in range(1, d + 1):
            xp = sum(self.C[j, r - 1] * Xs[j] for j in range(d + 1))
            eqs.append(h * prob.ode(Xs[r], uk, p_ode) - xp)
            if lagrange.numel_out(0):
                quad = quad + self.b[r - 1] * h * lagrange(
                    Xs[r], uk, ak, tk + self.tau[r - 1] * h, T, pik
                )
        x_end: Any = sum(self.D[j] * Xs[j] for j in range(d + 1))
        scale = np.tile(prob.scaling().states, d)
        return IntervalPieces(x_end, ca.vertcat(*eqs), scale, quad)

    def _state_sampler(self, prob: OptimalControlProblem) -> ca.Function:
        """The collocation polynomial through ``x_k, X_1 .. X_d`` evaluated at ``tau``."""
        nx, d = prob.nx, self.degree
        xk = ca.SX.sym("xk", nx)
        vk = ca.SX.sym("vk", d * nx)
        uk = ca.SX.sym("uk", prob.nu)
        p = ca.SX.sym("p_ode", prob.np_ode)
        h = ca.SX.sym("h")
        tau = ca.SX.sym("tau")
        nodes = np.concatenate([[0.0], self.tau])
        Xs = [xk] + [vk[j * nx : (j + 1) * nx] for j in range(d)]
        x = ca.SX.zeros(nx)
        for j in range(d + 1):
            lj = ca.SX(1.0)
            for m in range(d + 1):
                if m != j:
                    lj = lj * (tau - nodes[m]) / (nodes[j] - nodes[m])
            x = x + lj * Xs[j]
        return ca.Function("collocation_sampler", [xk, vk, uk, p, h, tau], [x])


__all__ = ["CollocationScheme", "DirectCollocation", "collocation_coefficients"]
