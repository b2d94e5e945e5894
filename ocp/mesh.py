"""Non-uniform meshes on the engine's uniform grid, by a piecewise-linear time warp.

The transcriptions place their nodes at ``t_k = k T / N`` (:mod:`ocp.transcription`). A mesh
with node fractions ``0 = tau_0 < tau_1 < ... < tau_N = 1`` of the horizon (intervals of
physical length ``h_k = (tau_{k+1} - tau_k) T``) is the same problem in the uniform time
``s`` with ``dt/ds = sigma_k = N (tau_{k+1} - tau_k)`` on interval ``k``:

    dx/ds = sigma_k f(x, u, p)                         (the dynamics)
    int_0^T L dt = int_0^T sigma_k L ds                (the Lagrange terms)
    t = offset_k T + sigma_k s,  offset_k = tau_k - sigma_k k / N    (explicit time)

(Betts, *Practical Methods for Optimal Control*, 2nd ed., SIAM 2010, sec. 4.7: a change of
the independent variable). ``sigma`` and ``offset`` are per-node parameters of the warped
problem (:data:`MESH_STRETCH`, :data:`MESH_OFFSET`), so one transcription serves any mesh
of the same ``N`` without a rebuild; node ``N`` takes the last interval's stretch and
``offset_N = 1 - sigma_N`` (``t = T`` there). Terminal constraints and Mayer terms are
evaluated at ``s = T`` where ``t = T``: they do not change, nor does a minimum-time term.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from dynamics.hints import Arr, frozen_array
from ocp.errors import OcpDefinitionError
from ocp.problem import CostKind, CostTerm, OptimalControlProblem

#: Per-node parameter of a warped problem: ``dt/ds`` on the node's interval.
MESH_STRETCH = "mesh_stretch"
#: Per-node parameter of a warped problem: ``t = offset T + stretch s`` on the interval.
MESH_OFFSET = "mesh_offset"


@dataclass(frozen=True, eq=False)
class Mesh:
    """Node fractions of the horizon, ``0 = tau_0 < ... < tau_N = 1``.

    Attributes:
        fractions: ``(N + 1,)`` strictly increasing, first 0, last 1 (dimensionless).
    """

    fractions: Arr

    def __post_init__(self) -> None:
        tau = np.asarray(self.fractions, dtype=float).reshape(-1)
        if tau.size < 2 or not np.all(np.isfinite(tau)):
            raise OcpDefinitionError(
                f"Mesh: need at least 2 finite node fractions, got {tau.size}: give "
                "0 = tau_0 < ... < tau_N = 1 (e.g. Mesh.uniform(40))"
            )
        if tau[0] != 0.0 or tau[-1] != 1.0 or np.any(np.diff(tau) <= 0.0):
            raise OcpDefinitionError(
                f"Mesh: node fractions must increase strictly from 0 to 1, got first "
                f"{tau[0]:g}, last {tau[-1]:g}, smallest width {np.min(np.diff(tau)):g}"
            )
        object.__setattr__(self, "fractions", frozen_array(tau))

    @classmethod
    def uniform(cls, N: int) -> Mesh:
        """``N`` equal intervals."""
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
            raise OcpDefinitionError(f"Mesh.uniform: N = {N!r} must be an integer >= 1")
        return cls(np.linspace(0.0, 1.0, int(N) + 1))

    @property
    def N(self) -> int:
        """Number of intervals."""
        return int(self.fractions.size - 1)

    @property
    def widths(self) -> Arr:
        """Interval widths as fractions of the horizon, ``(N,)``."""
        return np.diff(self.fractions)

    @property
    def is_uniform(self) -> bool:
        """Whether every interval has the same width (to 1e-12)."""
        return bool(np.allclose(self.widths, 1.0 / self.N, rtol=0.0, atol=1e-12))

    def times(self, T: float) -> Arr:
        """Node times ``tau T`` [s] for the horizon ``T`` [s]."""
        return self.fractions * float(T)

    def split(self, pieces: Sequence[int] | Arr) -> Mesh:
        """Each interval ``k`` cut into ``pieces[k] >= 1`` equal parts (h-refinement)."""
        n = np.asarray(pieces).reshape(-1)
        if n.size != self.N or np.any(n < 1) or not np.all(n == np.round(n)):
            raise OcpDefinitionError(
                f"Mesh.split: need one integer >= 1 per interval ({self.N}), got {n.tolist()}"
            )
        tau = self.fractions
        parts = [tau[k] + (tau[k + 1] - tau[k]) * np.arange(int(n[k])) / int(n[k])
                 for k in range(self.N)]  # fmt: skip
        return Mesh(np.concatenate(parts + [tau[-1:]]))

    def warp_parameters(self) -> dict[str, Arr]:
        """Values of :data:`MESH_STRETCH` and :data:`MESH_OFFSET`, each ``(N + 1, 1)``."""
        N, tau = self.N, self.fractions
        sigma = N * self.widths
        sigma = np.concatenate([sigma, sigma[-1:]])
        offset = tau - sigma * np.arange(N + 1) / N
        return {MESH_STRETCH: sigma.reshape(-1, 1), MESH_OFFSET: offset.reshape(-1, 1)}

    def uniform_time(self, t: Arr, T: float) -> Arr:
        """The warped problem's uniform time ``s`` [s] of physical times ``t`` [s]."""
        u = np.linspace(0.0, 1.0, self.N + 1)
        return np.interp(np.asarray(t, dtype=float) / float(T), self.fractions, u) * float(T)


def _warped_cost(c: CostTerm, sigma: ca.SX, sub: Callable[[ca.SX], ca.SX]) -> CostTerm:
    """A Lagrange term times ``sigma`` (a least-squares residual times ``sqrt(sigma)``, so
    that ``|r|^2 / 2`` stays the integrand); Mayer and time terms unchanged."""
    if c.kind is not CostKind.LAGRANGE:
        return c
    residual = getattr(c, "residual", None)
    if residual is None:
        return replace(c, expr=sigma * sub(c.expr))
    return replace(c, expr=sigma * sub(c.expr), residual=ca.sqrt(sigma) * sub(residual))


def warp_time(prob: OptimalControlProblem) -> None:
    """Make ``prob`` (a fresh declaration, changed in place) solvable on any :class:`Mesh`.

    Declares the per-node parameters :data:`MESH_STRETCH` and :data:`MESH_OFFSET` (values
    from :meth:`Mesh.warp_parameters`) and applies the module docstring's change of
    variable to the ODE, the Lagrange terms and every expression of ``t``. Call it after
    the problem is fully declared and before transcribing it; transcribe as usual (any
    scheme), pass the mesh's parameters at each solve.

    Raises:
        OcpDefinitionError: if ``prob`` is already warped or its ODE parameter is not set.
    """
    if any(par.name in (MESH_STRETCH, MESH_OFFSET) for par in prob.parameters):
        raise OcpDefinitionError(f"problem '{prob.name}' is already time-warped")
    if prob.ode_parameter is None:
        raise OcpDefinitionError(
            "warp_time: set the ODE parameter (prob.set_ode_parameter) before warping"
        )
    sigma = prob.parameter(MESH_STRETCH, per_node=True, default=np.ones(1))
    offset = prob.parameter(MESH_OFFSET, per_node=True, default=np.zeros(1))
    t_phys = offset * prob.T + sigma * prob.t

    def sub(e: ca.SX) -> ca.SX:
        return ca.substitute(e, prob.t, t_phys) if ca.depends_on(e, prob.t) else e

    ode = prob.ode
    x = ca.SX.sym("x", prob.nx)
    u = ca.SX.sym("u", prob.nu)
    p = ca.SX.sym("p", prob.np_ode + 1)
    xdot = p[-1] * ode(x, u, p[: prob.np_ode])
    prob.ode = ca.Function(f"{ode.name()}_warped", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])
    prob.np_ode += 1
    prob.ode_parameter = ca.vertcat(prob.ode_parameter, sigma)
    prob.constraints[:] = [replace(c, expr=sub(c.expr)) for c in prob.constraints]
    prob.costs[:] = [_warped_cost(c, sigma, sub) for c in prob.costs]


__all__ = ["MESH_OFFSET", "MESH_STRETCH", "Mesh", "warp_time"]
