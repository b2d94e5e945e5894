"""acados (SQP_RTI / SQP, HPIPM) on the toolkit's own docking NMPC, flown in closed loop.

Runs INSIDE the acados environment (``comma-deps-acados``: acados 0.2.x, its own slim
casadi without IPOPT), launched by ``benchmarks/bench_nmpc.py`` as::

    ARPO_ACADOS_PYTHON benchmarks/peers/acados_peer.py IN.npz OUT.npz

with the repository and ``benchmarks/`` on ``PYTHONPATH`` and the acados variables of
``benchmarks/README.md`` set. ``IN.npz`` holds the horizon, the NMPC configuration the
toolkit used, the number of samples and the cold plan (the toolkit's IPOPT solution: IPOPT
is not available here); ``OUT.npz`` gets, per variant, the per-sample timings [s], QP
iterations, solver status and the closed-loop states.

The OCP is built from the toolkit's OWN stage functions
(:func:`ocp.problems.docking.nmpc_stage.build_stage_functions`, the scenario of
``bench_nmpc.py``), so both controllers solve the same NLP:

* state ``x_k`` (13, ``CHASER_LAYOUT``), control ``u_k = [F, tau]`` (6, body axes), discrete
  dynamics ``disc_dyn_expr = x_next`` of ``StageFunctions.stage`` (RK4);
* acados parameters per stage ``[p_k, p_{k+1}]`` (``PER_NODE_LAYOUT`` twice: target
  prediction and goal at the node and at the next one; node N: ``[p_N, p_N]``); the weights
  are numbers (``NmpcWeights``, fixed for the run);
* ``NONLINEAR_LS`` cost with ``W = I`` and ``y_ref = 0``: ``y`` is the toolkit's residual
  ``r_k`` without its slack rows (the weights are inside ``r_k``), ``y_e = r_N``; acados'
  least-squares cost is ``1/2 |y|^2`` and its stage costs are multiplied by the interval
  length, ``h = 1 s`` here;
* the soft keep-out and cone rows ``c_k`` (evaluated at ``x_next`` with ``p_{k+1}``) as
  ``con_h_expr`` with the slack set to 0, ``0 <= h`` softened (``idxsh``) with
  ``zl = keep_out_l1 / cone_l1`` and ``Zl = keep_out_l2 / cone_l2``: acados' slack cost
  ``zl s + 1/2 Zl s^2`` is the toolkit's ``l_k + 1/2 (sqrt(w_l2) s)^2``;
* thrust/torque boxes on ``u``; ``x_0`` fixed to the measurement.

Variants: ``rti`` (SQP_RTI, partial-condensing HPIPM with acados' default condensing
horizon), ``rti-tuned`` (condensing horizon 10, QP warm start), ``sqp`` (SQP to acados'
default tolerances). Every sample: shift the primal iterate by one interval (last control
repeated, last state = the RK map of the last node), predict the target, set the
parameters, then (RTI) ``rti_phase = 1`` (preparation), set ``x_0`` and ``rti_phase = 2``
(feedback), or (SQP) one ``solve()``. The plant is the NMPC's own RK4 map
(``bench_nmpc.advance``).
"""

from __future__ import annotations

import importlib.util
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver
from bench_nmpc import ACT, CONS, KO, MODEL, X0, advance

from guidance.control.phases import ApproachPlan, ApproachScheduler
from ocp.problems.docking.nmpc_stage import (
    CHASER_SLICE,
    N_PER_NODE,
    NU_PHYS,
    NX,
    TARGET_SLICE,
    NmpcWeights,
    StageFunctions,
    build_stage_functions,
)

#: acados variant -> (nlp_solver_type, qp_solver_cond_N (None: acados' default), warm start).
VARIANTS: dict[str, tuple[str, int | None, int]] = {
    "rti": ("SQP_RTI", None, 0),
    "rti-tuned": ("SQP_RTI", 10, 1),
    "sqp": ("SQP", None, 0),
}
#: SQP variant: the toolkit's iteration cap (``NmpcConfig.sqp_max_iter``) and a stationarity
#: tolerance (acados' default ``1e-6`` is out of reach of Gauss-Newton's linear rate within
#: the cap; equality, inequality and complementarity keep acados' ``1e-6``).
SQP_MAX_ITER = 10
SQP_TOL_STAT = 1e-2
#: Upper bound of the one-sided soft rows ``h >= 0``: acados needs a finite one. With
#: ``1e9`` (its ``ACADOS_POS_INFTY``) or ``1e12`` HPIPM stalls at its 50-iteration limit on
#: this problem; with ``1e4`` or ``1e6`` it converges in 10-13 iterations. ``1e4`` is far
#: above the rows' range (``level ~ (|rho| / r)^2``, at most ~51 in the 40-sample run).
H_UPPER = 1.0e4


@dataclass(frozen=True)
class PeerCase:
    """What the toolkit passes (``IN.npz``)."""

    N: int
    steps: int
    dt_s: float
    n_substeps: int
    target_substeps: int
    cone_apex_offset_m: float
    weights: np.ndarray
    X_plan: np.ndarray
    U_plan: np.ndarray
    variants: tuple[str, ...]

    @classmethod
    def load(cls, path: str) -> PeerCase:
        """The case file holds the plan one row per node (the toolkit's convention); here it
        is kept one column per node, as acados' per-stage ``set``/``get`` reads it."""
        d = np.load(path)
        return cls(int(d["N"]), int(d["steps"]), float(d["dt_s"]), int(d["n_substeps"]),
                   int(d["target_substeps"]), float(d["cone_apex_offset_m"]), d["weights"],
                   d["X_plan"].T, d["U_plan"].T, tuple(str(v) for v in d["variants"]))  # fmt: skip


def stage_functions(case: PeerCase) -> StageFunctions:
    """The toolkit's stage functions of the scenario, on acados' casadi."""
    return build_stage_functions(MODEL, ACT, CONS, case.N, case.dt_s, case.n_substeps,
                                 case.target_substeps, case.cone_apex_offset_m)  # fmt: skip


def acados_ocp(case: PeerCase, sf: StageFunctions, variant: str, export_dir: str) -> AcadosOcp:
    """The acados OCP of the toolkit's NLP (module docstring)."""
    nlp_type, cond_N, warm = VARIANTS[variant]
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU_PHYS)
    p = ca.SX.sym("p", 2 * N_PER_NODE)
    pk, pk1 = p[:N_PER_NODE], p[N_PER_NODE:]
    w = ca.DM(case.weights)
    x_next, c, r, _ = sf.stage(x, ca.vertcat(u, ca.DM.zeros(sf.ns)), pk, pk1, w)
    ns = sf.ns
    model = AcadosModel()
    model.name = "arpo_dock_" + variant.replace("-", "_")
    model.x, model.u, model.p = x, u, p
    model.disc_dyn_expr = x_next
    model.cost_y_expr = r[: sf.nr - ns]
    model.cost_y_expr_e = sf.terminal(x, pk, w)
    ocp = AcadosOcp()
    ocp.model = model
    ocp.dims.N = case.N
    ny, ny_e = sf.nr - ns, sf.nr_terminal
    ocp.cost.cost_type = ocp.cost.cost_type_e = "NONLINEAR_LS"
    ocp.cost.W, ocp.cost.yref = np.eye(ny), np.zeros(ny)
    ocp.cost.W_e, ocp.cost.yref_e = np.eye(ny_e), np.zeros(ny_e)
    con = ocp.constraints
    con.idxbu = np.arange(NU_PHYS)
    con.lbu, con.ubu = sf.u_lb[:NU_PHYS].copy(), sf.u_ub[:NU_PHYS].copy()
    con.x0 = case.X_plan[:, 0].copy()
    if sf.nc != ns:
        raise SystemExit("acados peer: hard norm-limit rows are not mapped (box limits only)")
    if ns:
        model.con_h_expr = c
        con.lh, con.uh = np.zeros(ns), np.full(ns, H_UPPER)
        con.idxsh = np.arange(ns)
        con.lsh, con.ush = np.zeros(ns), np.zeros(ns)
        wv = NmpcWeights(*case.weights)
        l1 = np.array([wv.keep_out_l1, wv.cone_l1][:ns])
        l2 = np.array([wv.keep_out_l2, wv.cone_l2][:ns])
        # upper slacks: same weights, never active (h <= 1e9)
        ocp.cost.zl, ocp.cost.Zl, ocp.cost.zu, ocp.cost.Zu = l1, l2, l1.copy(), l2.copy()
    ocp.parameter_values = np.zeros(2 * N_PER_NODE)
    so = ocp.solver_options
    so.tf = case.N * case.dt_s
    so.integrator_type = "DISCRETE"
    so.hessian_approx = "GAUSS_NEWTON"
    so.qp_solver = "PARTIAL_CONDENSING_HPIPM"
    so.nlp_solver_type = nlp_type
    if cond_N is not None:
        so.qp_solver_cond_N = cond_N
    so.qp_solver_warm_start = warm
    if nlp_type == "SQP":
        so.globalization = "MERIT_BACKTRACKING"
        so.nlp_solver_max_iter = SQP_MAX_ITER
        so.nlp_solver_tol_stat = SQP_TOL_STAT
    ocp.code_export_directory = export_dir
    return ocp


def link_cython_interface() -> None:
    """The link ``make ocp_cython`` expects (``benchmarks/README.md``): the wheel ships
    ``acados_template`` next to ``install/``, the Makefile looks under
    ``install/interfaces/``."""
    src = os.environ.get("ACADOS_PYTHON_INTERFACE_PATH", "")
    root = os.environ.get("ACADOS_SOURCE_DIR", "")
    if not (src and root):
        raise SystemExit("acados peer: ACADOS_SOURCE_DIR / ACADOS_PYTHON_INTERFACE_PATH unset")
    link = os.path.join(root, "interfaces", "acados_template", "acados_template")
    if not os.path.exists(link):
        os.makedirs(os.path.dirname(link), exist_ok=True)
        os.symlink(src, link)


def build_solver(ocp: AcadosOcp, export_dir: str) -> Any:
    """Generate, compile (``make ocp_cython``) and load the Cython solver."""
    json_file = os.path.join(export_dir, ocp.model.name + ".json")
    AcadosOcpSolver.generate(ocp, json_file=json_file)
    AcadosOcpSolver.build(export_dir, with_cython=True, verbose=False)
    so_path = os.path.join(export_dir, "acados_ocp_solver_pyx.so")
    if not os.path.isfile(so_path):
        raise SystemExit(
            f"acados peer: `make ocp_cython` built no {so_path} (cython and the "
            "acados interpreter must be first on PATH)"
        )
    spec = importlib.util.spec_from_file_location("acados_ocp_solver_pyx", so_path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"acados peer: cannot load {so_path}")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.AcadosOcpSolverCython(ocp.model.name, ocp.solver_options.nlp_solver_type,
                                     ocp.dims.N)  # fmt: skip


def _scalar(v: Any) -> float:
    """A statistic of ``get_stats`` (a number or a 1-element array) as a float."""
    return float(np.asarray(v, dtype=float).reshape(-1)[0])


def fly(case: PeerCase, sf: StageFunctions, solver: Any, rti: bool) -> dict[str, np.ndarray]:
    """The closed loop of ``bench_nmpc.run_ours`` with acados as the controller."""
    N = case.N
    sch = ApproachScheduler(ApproachPlan(), MODEL, N, case.dt_s, KO, math.radians(25.0))
    X, U = case.X_plan.copy(), case.U_plan[:NU_PHYS].copy()
    for k in range(N):
        solver.set(k, "x", X[:, k])
        solver.set(k, "u", U[:, k])
    solver.set(N, "x", X[:, N])
    xs, t = X0.copy(), 0.0
    sch.update(t, xs)
    u = U[:, 0].copy()
    out: dict[str, list[float]] = {k: [] for k in ("latency", "step", "lin", "qp", "qp_iter",
                                                    "status", "sqp_iter")}  # fmt: skip
    states = [xs.copy()]
    lb, ub = sf.u_lb[:NU_PHYS], sf.u_ub[:NU_PHYS]
    for _ in range(case.steps):
        xs = advance(sf, xs, u)
        t += case.dt_s
        sch.update(t, xs)
        goal = sch.goal(t)
        t0 = time.perf_counter()
        # preparation: shift, target prediction, parameters (and, RTI, linearisation)
        Xs = np.empty_like(X)
        Xs[:, :N] = X[:, 1:]
        Xs[:, N] = np.asarray(sf.chaser_step(X[:, N], U[:, N - 1])).reshape(-1)
        Us = np.concatenate([U[:, 1:], U[:, -1:]], axis=1)
        XT = np.asarray(sf.target_prediction(xs[TARGET_SLICE]))
        Pn = np.vstack([XT, goal.rows(N).T])  # one column per node
        for k in range(N):
            solver.set(k, "x", Xs[:, k])
            solver.set(k, "u", Us[:, k])
            solver.set(k, "p", np.concatenate([Pn[:, k], Pn[:, k + 1]]))
        solver.set(N, "x", Xs[:, N])
        solver.set(N, "p", np.concatenate([Pn[:, N], Pn[:, N]]))
        x0 = xs[CHASER_SLICE]
        if rti:
            solver.options_set("rti_phase", 1)
            solver.solve()
            lin = _scalar(solver.get_stats("time_lin"))  # not reset by phase 2
        # feedback: the measured state, the QP (RTI) or the whole SQP, the command
        t1 = time.perf_counter()
        solver.set(0, "lbx", x0)
        solver.set(0, "ubx", x0)
        if rti:
            solver.options_set("rti_phase", 2)
        status = solver.solve()
        u = np.clip(solver.get(0, "u"), lb, ub)
        t2 = time.perf_counter()
        for k in range(N):  # the plan, for the next shift (part of the step)
            X[:, k] = solver.get(k, "x")
            U[:, k] = solver.get(k, "u")
        X[:, N] = solver.get(N, "x")
        t3 = time.perf_counter()
        if not rti:
            lin = _scalar(solver.get_stats("time_lin"))
        qp = _scalar(solver.get_stats("time_qp"))
        qpi = np.atleast_1d(solver.get_stats("qp_iter"))
        out["latency"].append(t2 - t1)
        out["step"].append(t3 - t0)
        out["lin"].append(lin)
        out["qp"].append(qp)
        out["qp_iter"].append(float(np.sum(qpi)))
        out["status"].append(float(status))
        out["sqp_iter"].append(_scalar(solver.get_stats("sqp_iter")))
        states.append(xs.copy())
    res = {k: np.asarray(v) for k, v in out.items()}
    res["states"] = np.asarray(states)
    res["cost_rel_diff"] = np.asarray(cost_rel_diff(case, sf, solver, Pn))
    return res


def cost_rel_diff(case: PeerCase, sf: StageFunctions, solver: Any, Pn: np.ndarray) -> float:
    """Relative difference between acados' cost of its last iterate and the toolkit's NLP
    objective ``sum_k 1/2 |r_k|^2 + l_k + 1/2 |r_N|^2`` (``ocp.rhc.gauss_newton.build_nlp``)
    at the same point, its slacks ``s_k`` = acados' lower slacks: the check that both
    solve the same NLP (weights, the 1/2 of the least squares, the slack penalties)."""
    N, w = case.N, case.weights
    J = 0.0
    for k in range(N):
        uk = np.concatenate([solver.get(k, "u"), solver.get(k, "sl")])
        _, _, r, lin = sf.stage(solver.get(k, "x"), uk, Pn[:, k], Pn[:, k + 1], w)
        J += 0.5 * float(ca.sumsqr(r)) + float(lin)
    J += 0.5 * float(ca.sumsqr(sf.terminal(solver.get(N, "x"), Pn[:, N], w)))
    ref = float(solver.get_cost())
    return abs(ref - J) / max(abs(J), 1e-12)


def main(argv: list[str]) -> None:
    """``acados_peer.py IN.npz OUT.npz``: build every variant, fly it, write the results."""
    if len(argv) != 2:
        raise SystemExit("usage: acados_peer.py IN.npz OUT.npz")
    case = PeerCase.load(argv[0])
    link_cython_interface()
    sf = stage_functions(case)
    results: dict[str, np.ndarray] = {}
    with tempfile.TemporaryDirectory(prefix="arpo_acados_") as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)  # acados writes its json and build files next to the export dirs
        try:
            for v in case.variants:
                t0 = time.perf_counter()
                export_dir = os.path.join(tmp, v)
                solver = build_solver(acados_ocp(case, sf, v, export_dir), export_dir)
                build = time.perf_counter() - t0
                res = fly(case, sf, solver, VARIANTS[v][0] == "SQP_RTI")
                res["build_s"] = np.asarray(build)
                results.update({f"{v}/{k}": a for k, a in res.items()})
        finally:
            os.chdir(cwd)
    np.savez(argv[1], **results)


if __name__ == "__main__":
    main(sys.argv[1:])
