"""rockit (``rockit-meco``): the OCP declared in rockit, transcribed by its MultipleShooting.

``MultipleShooting(N, M=n_substeps, intg='rk')`` is rockit's own classic RK4 with ``M``
steps per interval (the same map as the other peers), ``expand=True`` on the discretised
system and on the NLP (nlpsol ``expand``). Same scaling: ``ocp.state(scale=)``,
``ocp.control(scale=)`` (rockit declares ``scale * opti.variable()`` and divides the
defects by the state scale), terminal residuals ``scale=``, objective divided by the cost
scale. ``x0`` and the terminal parameter are ``ocp.parameter``; the per-node phase
switches are ``ocp.parameter(grid='control', include_last=True)`` multiplying the path
constraints exactly as in the toolkit. The running cost is ``ocp.integral(L,
grid='control')`` (``sum_k h L(u_k)``). Control bounds are constraints on the control grid
(rows of ``g`` through Opti); ``detect_simple_bounds`` makes them variable bounds again,
as for casadi.Opti (without it IPOPT needs 167 instead of 45 iterations on the docking
case). rockit builds on casadi.Opti, and transcribes and creates the solver in the first
``solve()``.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import casadi as ca
import numpy as np

from peers.common import OcpCase, PeerSolution, ipopt_stats


def available() -> str | None:
    """``None`` if rockit imports, else why not."""
    try:
        import rockit  # noqa: F401
    except ImportError as exc:
        return f"rockit is not installed ({exc}); pip install 'rockit-meco==0.6.7'"
    return None


class Rockit:
    """The rockit OCP (module docstring)."""

    name = "rockit"
    note = "MultipleShooting rk, expand, detect_simple_bounds"

    def __init__(self, case: OcpCase) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from rockit import MultipleShooting, Ocp
        c = case
        ocp = Ocp(T=c.T)
        x = ocp.state(c.nx, scale=ca.DM(c.x_scale))
        u = ocp.control(c.nu, scale=ca.DM(c.u_scale))
        ocp.set_der(x, c.ode(x, u, ca.MX(0, 1)))
        x0 = ocp.parameter(c.nx)
        ocp.set_value(x0, c.x0)
        pT: Any = ca.MX(0, 1)
        if c.terminal_param.size:
            pT = ocp.parameter(c.terminal_param.size)
            ocp.set_value(pT, c.terminal_param)
        ocp.subject_to(ocp.at_t0(x) == x0, scale=ca.DM(c.x_scale))
        for pc in c.path:
            on = ocp.parameter(1, grid="control", include_last=True)
            ocp.set_value(on, pc.active.reshape(1, -1))
            ocp.subject_to(pc.fn(x, on) >= pc.lb, grid="control")
        if np.any(np.isfinite(c.u_lb)) or np.any(np.isfinite(c.u_ub)):
            ocp.subject_to(c.u_lb <= (u <= c.u_ub), grid="control", include_last=False)
        ocp.subject_to(ocp.at_tf(c.terminal(x, pT)) == 0, scale=ca.DM(c.terminal_scale))
        ocp.add_objective(ocp.integral(c.stage_cost(u), grid="control") / c.cost_scale)
        ocp.method(MultipleShooting(N=c.N, M=c.n_substeps, intg="rk", expand=True))
        ocp.solver("ipopt", {"print_time": False, "expand": True, "detect_simple_bounds": True,
                             "ipopt": dict(c.ipopt)})  # fmt: skip
        ocp.set_initial(x, c.X_guess)
        ocp.set_initial(u, c.U_guess)
        self.ocp, self.x, self.u, self.case = ocp, x, u, c

    def solve(self) -> PeerSolution:
        """One cold solve from the common guess (the first one also transcribes)."""
        c = self.case
        t0 = time.perf_counter()
        try:
            sol = self.ocp.solve()
        except RuntimeError:
            sol = self.ocp.non_converged_solution
        dt = time.perf_counter() - t0
        X = np.asarray(sol.sample(self.x, grid="control")[1], dtype=float).reshape(c.N + 1, c.nx)
        U = np.asarray(sol.sample(self.u, grid="control")[1], dtype=float).reshape(c.N + 1, c.nu)
        it, ok, st = ipopt_stats(sol.stats)
        return PeerSolution(X.T, U[: c.N].T, it, ok, st, dt)


def build(case: OcpCase) -> Rockit:
    """Declare the OCP (timed by the benchmark; the solver is created in the first solve)."""
    return Rockit(case)
