"""The problem data every peer solves, the RK4 map they share, and the uniform checks.

An :class:`OcpCase` is the OCP after the modelling decisions and before any transcription
choice of a tool: ``x' = ode(x, u)`` on ``[0, T]`` with ``N`` uniform intervals and
piecewise-constant controls, ``x(0) = x0``, terminal equalities ``g_T(x(T), p_T) = 0``,
path inequalities ``c(x_k, on_k) >= lb`` at the nodes with a 0/1 switch per node (phase
switches), control bounds, and a control-only running cost, so that the discrete objective
is exactly ``J = sum_k h L(u_k)`` for every transcription. The nominal scales are those
the toolkit chose for the same problem; every peer divides its variables, defects,
terminal residuals and objective by them, so IPOPT sees the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import casadi as ca
import numpy as np
from numpy.typing import NDArray

Arr = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class PathConstraint:
    """``fn(x, on) >= lb`` at every node ``k = 0..N`` with ``on = active[k]``.

    ``fn`` is written so that ``on = 0`` makes the row a constant that satisfies the
    bound (the toolkit's per-node phase switches), e.g. ``on (level - 1) + (1 - on)``.
    """

    name: str
    fn: ca.Function
    lb: float
    active: Arr


@dataclass(frozen=True, eq=False)
class OcpCase:
    """One benchmark problem as plain data (module docstring). SI units.

    Attributes:
        name: short label.
        ode: ``ode(x, u, p) -> xdot`` (the project contract, ``p`` empty).
        N, n_substeps, T: intervals, RK4 steps per interval, horizon [s].
        x0: initial state (an NLP parameter in every peer).
        x_scale, u_scale, cost_scale: nominal magnitudes (the toolkit's).
        u_lb, u_ub: control bounds.
        stage_cost: ``L(u)`` [1/s of the objective]; ``J = sum_k h L(u_k)``.
        terminal: ``g_T(x, p_T)``; ``terminal_param`` its ``p_T``; ``terminal_scale``
            the residual's nominal magnitude (the NLP sees ``g_T / scale = 0``).
        path: path inequalities with per-node switches.
        X_guess, U_guess: the common initial guess, ``(nx, N+1)`` and ``(nu, N)``.
        ipopt: IPOPT's own options (identical for every peer).
    """

    name: str
    ode: ca.Function
    N: int
    n_substeps: int
    T: float
    x0: Arr
    x_scale: Arr
    u_scale: Arr
    cost_scale: float
    u_lb: Arr
    u_ub: Arr
    stage_cost: ca.Function
    terminal: ca.Function
    terminal_param: Arr
    terminal_scale: Arr
    path: tuple[PathConstraint, ...]
    X_guess: Arr
    U_guess: Arr
    ipopt: dict[str, Any] = field(default_factory=dict)

    @property
    def nx(self) -> int:
        """State dimension."""
        return int(self.ode.numel_in(0))

    @property
    def nu(self) -> int:
        """Control dimension."""
        return int(self.ode.numel_in(1))

    @property
    def h(self) -> float:
        """Interval length [s]."""
        return self.T / self.N

    def rk4_step(self) -> ca.Function:
        """``F(x, u) -> x(t + h)``: ``n_substeps`` classic RK4 steps (SX)."""
        x = ca.SX.sym("x", self.nx)
        u = ca.SX.sym("u", self.nu)
        p = ca.SX(0, 1)
        dt = self.h / self.n_substeps
        xe = x
        for _ in range(self.n_substeps):
            k1 = self.ode(xe, u, p)
            k2 = self.ode(xe + dt / 2 * k1, u, p)
            k3 = self.ode(xe + dt / 2 * k2, u, p)
            k4 = self.ode(xe + dt * k3, u, p)
            xe = xe + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function("F", [x, u], [xe], ["x", "u"], ["xf"])

    def cost(self, U: Arr) -> float:
        """``sum_k h L(u_k)`` of a control sequence ``(nu, N)``."""
        L = np.asarray(self.stage_cost.map(self.N)(U), dtype=float).reshape(-1)
        return float(self.h * np.sum(L))

    def violation(self, X: Arr, U: Arr) -> float:
        """Largest SCALED violation of any constraint (what IPOPT's tolerance refers to)."""
        F = self.rk4_step().map(self.N)
        Dx = self.x_scale[:, None]
        gaps = (X[:, 1:] - np.asarray(F(X[:, :-1], U), dtype=float)) / Dx
        worst = [np.max(np.abs(gaps)), np.max(np.abs(X[:, 0] - self.x0) / self.x_scale)]
        gT = np.asarray(self.terminal(X[:, -1], self.terminal_param), dtype=float).reshape(-1)
        worst.append(float(np.max(np.abs(gT) / self.terminal_scale)))
        Du = self.u_scale[:, None]
        worst.append(float(np.max(np.maximum(U - self.u_ub[:, None], self.u_lb[:, None] - U)
                                  / Du)))  # fmt: skip
        for pc in self.path:
            c = np.asarray(pc.fn.map(self.N + 1)(X, pc.active[None, :]), dtype=float)
            worst.append(float(np.max(pc.lb - c)))
        return max(0.0, *[float(w) for w in worst])


@dataclass(frozen=True)
class PeerSolution:
    """What every peer returns from one solve (SI units).

    ``solve_s`` is the wall time of the tool's solve call (what a user waits for before
    the solution is available in the tool's own form); reading the trajectory out of it
    into the arrays ``X``, ``U`` here is not counted when the tool makes that a separate
    step (rockit's ``sample``, Opti's ``value``, do-mpc's ``opt_x_num``).
    """

    X: Arr
    U: Arr
    iterations: int
    success: bool
    status: str
    solve_s: float


class PeerSolver(Protocol):
    """A built peer: ``solve()`` re-solves from the case's initial guess (cold)."""

    name: str
    note: str

    def solve(self) -> PeerSolution:
        """One cold solve from the common initial guess."""
        ...


def ipopt_stats(stats: dict[str, Any]) -> tuple[int, bool, str]:
    """``(iterations, success, status)`` from an nlpsol ``stats()``."""
    return (int(stats.get("iter_count", -1)), bool(stats.get("success", False)),
            str(stats.get("return_status", "?")))  # fmt: skip


__all__ = ["OcpCase", "PathConstraint", "PeerSolution", "PeerSolver", "ipopt_stats"]
