"""casadi.Opti: the same multiple-shooting transcription written with the Opti stack.

Same layout and scaling as :mod:`peers.casadi_sx` (variables declared in stage order as
``scale * opti.variable()``, defects, terminal residuals and objective divided by their
scales; ``x0``, the terminal parameter and the per-node switches as ``opti.parameter``),
the RK4 map called as a Function on the MX variables, control bounds written
``opti.bounded(lb, u, ub)``. Opti puts every constraint in ``g`` (it passes no
``lbx``/``ubx``): with ``simple_bounds=True`` nlpsol's ``detect_simple_bounds`` turns the
bound rows back into variable bounds, which is the NLP every other peer solves; without
it IPOPT treats them as general inequalities (slacks) and takes other, more iterations.
``expand=True`` is nlpsol's ``expand`` (the MX graph becomes SX once, at build time).
``opti.solve()`` starts from the values of ``opti.set_initial``, which are left untouched
between solves: every solve is cold. Opti creates its nlpsol in the first solve.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from peers.common import OcpCase, PeerSolution, ipopt_stats


def available() -> str | None:
    """Always available (part of CasADi)."""
    return None


class CasadiOpti:
    """The Opti transcription (module docstring)."""

    def __init__(self, case: OcpCase, expand: bool = True, simple_bounds: bool = True) -> None:
        c = case
        self.name = "casadi.Opti " + ("expand" if expand else "MX") + (
            "" if simple_bounds else " g-bnd")
        self.note = ("detect_simple_bounds" if simple_bounds else "bounds as rows of g") + (
            ", expand" if expand else ", MX (no expand)")
        N, nx, nu = c.N, c.nx, c.nu
        Dx, Du = ca.DM(c.x_scale), ca.DM(c.u_scale)
        F = c.rk4_step()
        opti = ca.Opti()
        x0 = opti.parameter(nx)
        pT = opti.parameter(c.terminal_param.size) if c.terminal_param.size else ca.MX(0, 1)
        sw = [opti.parameter(N + 1) for _ in c.path]
        X = [Dx * opti.variable(nx)]
        U: list[ca.MX] = []
        J: ca.MX = ca.MX(0)
        for k in range(N):
            U.append(Du * opti.variable(nu))
            X.append(Dx * opti.variable(nx))
            opti.subject_to((X[k + 1] - F(X[k], U[k])) / Dx == 0)
            if k == 0:
                opti.subject_to((X[0] - x0) / Dx == 0)
            for j, pc in enumerate(c.path):
                opti.subject_to(pc.fn(X[k], sw[j][k]) >= pc.lb)
            opti.subject_to(opti.bounded(c.u_lb, U[k], c.u_ub))
            J = J + c.h * c.stage_cost(U[k])
        for j, pc in enumerate(c.path):
            opti.subject_to(pc.fn(X[N], sw[j][N]) >= pc.lb)
        opti.subject_to(c.terminal(X[N], pT) / ca.DM(c.terminal_scale) == 0)
        opti.minimize(J / c.cost_scale)
        opti.set_value(x0, c.x0)
        if c.terminal_param.size:
            opti.set_value(pT, c.terminal_param)
        for s, pc in zip(sw, c.path, strict=True):
            opti.set_value(s, pc.active)
        for k in range(N + 1):
            opti.set_initial(X[k], c.X_guess[:, k])
            if k < N:
                opti.set_initial(U[k], c.U_guess[:, k])
        opti.solver("ipopt", {"print_time": False, "expand": expand,
                              "detect_simple_bounds": simple_bounds}, c.ipopt)  # fmt: skip
        self.opti, self.X, self.U, self.case = opti, ca.horzcat(*X), ca.horzcat(*U), c

    def solve(self) -> PeerSolution:
        """One cold solve from the common guess (the first one also creates the nlpsol)."""
        t0 = time.perf_counter()
        try:
            sol = self.opti.solve()
            val, stats = sol.value, sol.stats()
        except RuntimeError:  # Opti raises on a failed solve: report it as not converged
            val, stats = self.opti.debug.value, self.opti.stats()
        dt = time.perf_counter() - t0
        it, ok, st = ipopt_stats(stats)
        Xv = np.asarray(val(self.X), dtype=float).reshape(self.case.nx, -1)
        Uv = np.asarray(val(self.U), dtype=float).reshape(self.case.nu, -1)
        return PeerSolution(Xv, Uv, it, ok, st, dt)


def build(case: OcpCase, expand: bool = True, simple_bounds: bool = True) -> CasadiOpti:
    """Declare the Opti problem (timed by the benchmark; the solver comes with solve 1)."""
    return CasadiOpti(case, expand, simple_bounds)
