"""Plain CasADi: the NLP written by hand over SX and solved with ``nlpsol`` (the floor).

Multiple shooting with the case's RK4 map, in the toolkit's layout (stage order
``w = [x_0, u_0, x_1, u_1, ..., x_N]``, ``g = [gap_0, x_0 - x0, c(x_0), gap_1, c(x_1), ...,
c(x_N), g_T]``), every variable divided by its nominal scale, defects by the state scale,
terminal residuals by their scale and the objective by the cost scale; ``x0``, the
terminal parameter and the per-node switches are NLP parameters (a re-solve for a new
state does not rebuild), control bounds are variable bounds. What a careful user writes
directly in CasADi: the toolkit's engine should cost nothing on top of it.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from peers.common import OcpCase, PeerSolution, ipopt_stats


def available() -> str | None:
    """Always available (CasADi is a dependency of the toolkit)."""
    return None


class CasadiSx:
    """The hand-written SX NLP (module docstring)."""

    name = "casadi nlpsol SX"
    note = "hand-written, same layout"

    def __init__(self, case: OcpCase) -> None:
        c = case
        N, nx, nu = c.N, c.nx, c.nu
        Dx, Du = ca.DM(c.x_scale), ca.DM(c.u_scale)
        F = c.rk4_step()
        n_sw = len(c.path)
        P = ca.SX.sym("P", nx + c.terminal_param.size + n_sw * (N + 1))
        x0 = P[:nx]
        pT = P[nx : nx + c.terminal_param.size]
        sw = ca.reshape(P[nx + c.terminal_param.size :], N + 1, n_sw) if n_sw else None
        w: list[ca.SX] = []
        g: list[ca.SX] = []
        lbw: list[np.ndarray] = []
        ubw: list[np.ndarray] = []
        lbg: list[np.ndarray] = []
        ubg: list[np.ndarray] = []
        J = ca.SX(0)
        xs = ca.SX.sym("x_0", nx)
        w.append(xs)
        lbw.append(np.full(nx, -np.inf))
        ubw.append(np.full(nx, np.inf))
        for k in range(N):
            us = ca.SX.sym(f"u_{k}", nu)
            w.append(us)
            lbw.append(c.u_lb / c.u_scale)
            ubw.append(c.u_ub / c.u_scale)
            xk, uk = Dx * xs, Du * us
            J += c.h * c.stage_cost(uk)
            xn = ca.SX.sym(f"x_{k + 1}", nx)
            w.append(xn)
            lbw.append(np.full(nx, -np.inf))
            ubw.append(np.full(nx, np.inf))
            g.append((Dx * xn - F(xk, uk)) / Dx)
            lbg.append(np.zeros(nx))
            ubg.append(np.zeros(nx))
            if k == 0:
                g.append((xk - x0) / Dx)
                lbg.append(np.zeros(nx))
                ubg.append(np.zeros(nx))
            for j, pc in enumerate(c.path):
                g.append(pc.fn(xk, sw[k, j]))  # type: ignore[index]
                lbg.append(np.array([pc.lb]))
                ubg.append(np.array([np.inf]))
            xs = xn
        xN = Dx * xs
        for j, pc in enumerate(c.path):
            g.append(pc.fn(xN, sw[N, j]))  # type: ignore[index]
            lbg.append(np.array([pc.lb]))
            ubg.append(np.array([np.inf]))
        nT = c.terminal_scale.size
        g.append(c.terminal(xN, pT) / ca.DM(c.terminal_scale))
        lbg.append(np.zeros(nT))
        ubg.append(np.zeros(nT))
        nlp = {"x": ca.vertcat(*w), "p": P, "f": J / c.cost_scale, "g": ca.vertcat(*g)}
        self.solver = ca.nlpsol("hand_sx", "ipopt", nlp, {"print_time": False, "ipopt": c.ipopt})
        self.lbx, self.ubx = np.concatenate(lbw), np.concatenate(ubw)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        sws = [pc.active for pc in c.path]
        self.P = np.concatenate([c.x0, c.terminal_param, *sws])
        wg = np.zeros(len(self.lbx))
        blk = nx + nu
        for k in range(N + 1):
            wg[k * blk : k * blk + nx] = c.X_guess[:, k] / c.x_scale
            if k < N:
                wg[k * blk + nx : (k + 1) * blk] = c.U_guess[:, k] / c.u_scale
        self.w0 = np.clip(wg, self.lbx, self.ubx)
        self.case = c

    def solve(self) -> PeerSolution:
        """One cold solve from the common guess."""
        c = self.case
        t0 = time.perf_counter()
        sol = self.solver(x0=self.w0, p=self.P, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg,
                          ubg=self.ubg)  # fmt: skip
        w = np.asarray(sol["x"], dtype=float).reshape(-1)
        W = np.concatenate([w, np.zeros(c.nu)]).reshape(c.N + 1, c.nx + c.nu).T
        X = W[: c.nx] * c.x_scale[:, None]
        U = W[c.nx :, : c.N] * c.u_scale[:, None]
        dt = time.perf_counter() - t0
        it, ok, st = ipopt_stats(self.solver.stats())
        return PeerSolution(X, U, it, ok, st, dt)


def build(case: OcpCase) -> CasadiSx:
    """Build the solver (timed by the benchmark)."""
    return CasadiSx(case)
