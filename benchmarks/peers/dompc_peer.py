"""do-mpc: its MPC object used as a one-shot OCP on the same horizon.

How it is made comparable (do-mpc has no continuous-time multiple shooting: a
continuous model is discretised by orthogonal collocation):

* the model is ``discrete`` (SX) with ``x+ = F(x, u)``, the case's RK4 map (n_substeps
  steps per interval), ``t_step = h``, ``n_horizon = N``; do-mpc then writes exactly the
  multiple-shooting equalities ``x_{k+1} = F(x_k, u_k)`` (its variable order is all states,
  then all controls);
* scaling through ``mpc.scaling`` (do-mpc divides the states, controls and the dynamics
  by it), objective ``lterm = h L(u) / cost_scale``, ``mterm = 0``, ``rterm`` 0;
* control bounds with ``mpc.bounds`` (variable bounds), ``x0`` is do-mpc's own initial
  condition (an equality row, as in the toolkit);
* the per-node phase switches are time-varying parameters (``_tvp``, one value per node)
  and the path inequalities ``c(x_k, on_k) >= lb`` are ``set_nl_cons`` rows ``-c <= -lb``
  at k = 0..N-1 (do-mpc evaluates them there); the node-N row is appended below;
* do-mpc has no nonlinear terminal constraint: the terminal equalities are appended with
  its documented low-level interface (``prepare_nlp()``, then ``nlp_cons`` /
  ``nlp_cons_lb`` / ``nlp_cons_ub``, then ``create_nlp()``), scaled like the others (for
  the CW case ``terminal_bounds`` would also do: the same constraint as fixed variables);
* every timed ``make_step(x0)`` starts from the common guess (``opt_x_num`` is reset:
  do-mpc otherwise warm-starts from its last solution). do-mpc passes the previous
  multipliers too, which IPOPT ignores without ``warm_start_init_point``.
"""

from __future__ import annotations

import io
import time
import warnings
from contextlib import redirect_stdout
from typing import Any

import casadi as ca
import numpy as np

from peers.common import OcpCase, PeerSolution, ipopt_stats


def available() -> str | None:
    """``None`` if do-mpc imports, else why not."""
    try:
        with warnings.catch_warnings(), redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            import do_mpc  # noqa: F401
    except ImportError as exc:
        return f"do-mpc is not installed ({exc}); pip install 'do-mpc==5.1.2'"
    return None


class DoMpc:
    """The do-mpc MPC as a one-shot OCP (module docstring)."""

    name = "do-mpc"
    note = "discrete RK4 model, MPC.make_step"

    def __init__(self, case: OcpCase) -> None:
        with warnings.catch_warnings(), redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            import do_mpc
        c = case
        N = c.N
        F = c.rk4_step()
        model = do_mpc.model.Model("discrete", "SX")
        x = model.set_variable("_x", "x", (c.nx, 1))
        u = model.set_variable("_u", "u", (c.nu, 1))
        on = [model.set_variable("_tvp", f"on{j}") for j in range(len(c.path))]
        model.set_rhs("x", F(x, u))
        model.setup()
        mpc = do_mpc.controller.MPC(model)
        mpc.settings.n_horizon = N
        mpc.settings.t_step = c.h
        mpc.settings.store_full_solution = False
        mpc.settings.nlpsol_opts = {"print_time": False, "ipopt": dict(c.ipopt)}
        mpc.set_objective(lterm=c.h * c.stage_cost(u) / c.cost_scale, mterm=ca.DM(0))
        mpc.set_rterm(u=0.0)
        mpc.scaling["_x", "x"] = c.x_scale
        mpc.scaling["_u", "u"] = c.u_scale
        if np.any(np.isfinite(c.u_lb)):
            mpc.bounds["lower", "_u", "u"] = c.u_lb
        if np.any(np.isfinite(c.u_ub)):
            mpc.bounds["upper", "_u", "u"] = c.u_ub
        for j, pc in enumerate(c.path):
            mpc.set_nl_cons(pc.name, -pc.fn(x, on[j]), ub=-pc.lb)
        tvp = mpc.get_tvp_template()
        for k in range(N + 1):
            for j, pc in enumerate(c.path):
                tvp["_tvp", k, f"on{j}"] = pc.active[k]
        mpc.set_tvp_fun(lambda _t: tvp)
        mpc.prepare_nlp()
        xN = mpc.opt_x["_x", N, 0, -1] * ca.DM(c.x_scale)
        for j, pc in enumerate(c.path):
            row = pc.fn(xN, mpc.opt_p["_tvp", N, f"on{j}"])
            mpc.nlp_cons.append(row)
            mpc.nlp_cons_lb.append(np.array([pc.lb]))
            mpc.nlp_cons_ub.append(np.array([np.inf]))
        gT = c.terminal(xN, ca.DM(c.terminal_param)) / ca.DM(c.terminal_scale)
        mpc.nlp_cons.append(gT)
        mpc.nlp_cons_lb.append(np.zeros(gT.shape[0]))
        mpc.nlp_cons_ub.append(np.zeros(gT.shape[0]))
        mpc.create_nlp()
        for k in range(N + 1):
            mpc.opt_x_num["_x", k, 0, -1] = c.X_guess[:, k] / c.x_scale
            if k < N:
                mpc.opt_x_num["_u", k, 0] = c.U_guess[:, k] / c.u_scale
        mpc.x0 = c.x0
        mpc.u0 = c.U_guess[:, 0]
        mpc.flags["set_initial_guess"] = True
        self.w0 = ca.DM(mpc.opt_x_num.cat)
        self.mpc, self.case = mpc, c

    def solve(self) -> PeerSolution:
        """One cold ``make_step`` from the common guess."""
        c, mpc = self.case, self.mpc
        mpc.opt_x_num.master = ca.DM(self.w0)
        x0 = c.x0.reshape(-1, 1)
        t0 = time.perf_counter()
        mpc.make_step(x0)
        dt = time.perf_counter() - t0
        w: Any = mpc.opt_x_num
        X = np.column_stack([np.asarray(w["_x", k, 0, -1], dtype=float).reshape(-1)
                             for k in range(c.N + 1)]) * c.x_scale[:, None]  # fmt: skip
        U = np.column_stack([np.asarray(w["_u", k, 0], dtype=float).reshape(-1)
                             for k in range(c.N)]) * c.u_scale[:, None]  # fmt: skip
        it, ok, st = ipopt_stats(mpc.solver_stats)
        return PeerSolution(X, U, it, ok, st, dt)


def build(case: OcpCase) -> DoMpc:
    """Set up the MPC and its solver (timed by the benchmark)."""
    return DoMpc(case)
