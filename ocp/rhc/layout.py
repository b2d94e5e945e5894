"""Stage-ordered layout of a receding-horizon NLP and the shift of its primal-dual iterate.

The decision vector and the constraint rows of a multiple-shooting NLP on ``N`` intervals
are laid out stage by stage (what HPIPM's and fatrop's structure detection need),
``k = 0 .. N-1``::

    w = [x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, x_N]
    g = [gap_0, c_0, gap_1, c_1, ..., gap_{N-1}, c_{N-1}],   gap_k = x_{k+1} - F(x_k, u_k)

and the parameter vector is ``P = [global (n_global); p_0; p_1; ...; p_N]`` with ``p_k``
the ``n_node`` per-node parameters of node ``k``. The numeric boundary follows the project's
convention (one row per node: plans ``X (N+1, nx)``, ``U (N, nu)``, per-node parameters
``(N+1, n_node)``); the symbolic split keeps CasADi's column per node. The initial state
is imposed through the bounds of ``x_0``. Between two samples the plan is shifted by one
interval (Diehl, Bock, Schloeder 2005, sec. 4: the "shift" initialisation of the real-time
iteration).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

import casadi as ca
import numpy as np

from dynamics.hints import Arr

__all__ = ["PrimalDual", "StageLayout"]

#: A symbolic CasADi type (the parameter split keeps it).
Sym = TypeVar("Sym", ca.SX, ca.MX)


@dataclass(frozen=True)
class StageLayout:
    """Indices of the stage blocks in ``w``, ``g`` and ``P`` (module docstring).

    Attributes:
        N: horizon intervals.
        nx, nu, nc: state, control and path-constraint rows of one stage.
        n_node: per-node parameters (``n_node`` numbers for each node ``0 .. N``).
        n_global: global parameters (ahead of the per-node blocks in ``P``).
    """

    N: int
    nx: int
    nu: int
    nc: int
    n_node: int = 0
    n_global: int = 0

    @property
    def nz(self) -> int:
        """``nx + nu``: one stage's variables."""
        return self.nx + self.nu

    @property
    def nw(self) -> int:
        """Length of ``w``."""
        return self.N * self.nz + self.nx

    @property
    def ng(self) -> int:
        """Length of ``g``."""
        return self.N * (self.nx + self.nc)

    @property
    def npar(self) -> int:
        """Length of ``P``."""
        return self.n_global + self.n_node * (self.N + 1)

    def x_index(self, k: int) -> slice:
        """Slice of ``x_k`` in ``w``."""
        return slice(k * self.nz, k * self.nz + self.nx)

    def u_index(self, k: int) -> slice:
        """Slice of ``u_k`` in ``w``."""
        return slice(k * self.nz + self.nx, (k + 1) * self.nz)

    def split(self, w: Arr) -> tuple[Arr, Arr]:
        """``(X (N+1, nx), U (N, nu))`` from ``w``: one row per node / interval."""
        w = np.asarray(w, dtype=float).reshape(-1)
        stages = w[: self.N * self.nz].reshape(self.N, self.nz)
        X = np.vstack([stages[:, : self.nx], w[self.N * self.nz :]])
        return X, stages[:, self.nx :]

    def join(self, X: Arr, U: Arr) -> Arr:
        """Inverse of :meth:`split`: ``w`` from ``X (N+1, nx)`` and ``U (N, nu)``."""
        stages = np.hstack([X[: self.N], U]).reshape(-1)
        return np.concatenate([stages, X[self.N]])

    def split_parameters(self, P: Sym) -> tuple[Sym, Sym]:
        """``(global (n_global), P_nodes (n_node, N + 1))`` of a symbolic ``P``.

        Symbolic (inside the NLP): column ``k`` of ``P_nodes`` is node ``k``.
        """
        return P[: self.n_global], ca.reshape(P[self.n_global :], self.n_node, self.N + 1)

    def join_parameters(self, glob: Arr, nodes: Arr) -> Arr:
        """``P`` from the global parameters and the per-node rows ``(N + 1, n_node)``."""
        return np.concatenate([np.asarray(glob, dtype=float).reshape(-1),
                               np.asarray(nodes, dtype=float).reshape(-1)])  # fmt: skip

    def node_parameters(self, P: Arr) -> Arr:
        """The per-node rows ``(N + 1, n_node)`` of a numeric ``P`` (row ``k``: node ``k``)."""
        return np.asarray(P, dtype=float)[self.n_global :].reshape(-1, self.n_node)

    def shift_w(self, w: Arr, x_last: Arr) -> Arr:
        """Stage blocks moved one stage earlier; the last control repeated, ``x_N = x_last``."""
        out = np.empty_like(w)
        nz, N = self.nz, self.N
        out[: (N - 1) * nz] = w[nz : N * nz]
        out[(N - 1) * nz : (N - 1) * nz + self.nx] = w[N * nz :]
        out[(N - 1) * nz + self.nx : N * nz] = w[(N - 1) * nz + self.nx : N * nz]
        out[N * nz :] = x_last
        return out

    def shift_lam_x(self, lam: Arr) -> Arr:
        """Bound multipliers shifted like ``w`` (the last node's repeated)."""
        return self.shift_w(lam, lam[self.N * self.nz :])

    def shift_lam_g(self, lam: Arr) -> Arr:
        """Constraint multipliers moved one stage earlier; the last stage's repeated."""
        m = self.nx + self.nc
        out = np.empty_like(lam)
        out[:-m] = lam[m:]
        out[-m:] = lam[-m:]
        return out

    def bounds_x0(self, lbx: Arr, ubx: Arr, x0: Arr) -> tuple[Arr, Arr]:
        """Copies of the bounds with ``x_0`` fixed to ``x0`` (the measured state)."""
        lo, hi = lbx.copy(), ubx.copy()
        lo[self.x_index(0)] = x0
        hi[self.x_index(0)] = x0
        return lo, hi


@dataclass(frozen=True, eq=False)
class PrimalDual:
    """A primal-dual iterate of the NLP: ``w``, bound multipliers ``lam_x``, row
    multipliers ``lam_g`` (lengths ``nw``, ``nw``, ``ng`` of a :class:`StageLayout`)."""

    w: Arr
    lam_x: Arr
    lam_g: Arr

    def shifted(self, lay: StageLayout, x_last: Arr) -> PrimalDual:
        """The iterate one interval later, ``x_N = x_last`` (module docstring)."""
        return PrimalDual(lay.shift_w(self.w, x_last), lay.shift_lam_x(self.lam_x),
                          lay.shift_lam_g(self.lam_g))  # fmt: skip
