"""How should the engine build a large NLP? Flat SX against a mapped stage Function.

Run from the repository root (the toolkit importable: ``pip install -e ".[bench]"`` or
``PYTHONPATH=.``)::

    python benchmarks/bench_build_modes.py [--N 40,80] [--problems docking,cw]
                                           [--variants flat-sx,mx-serial,...] [--repeat 3]

The default run leaves out the fatrop rows (``--variants`` names them).

The problem is the docking case of ``bench_ocp.py`` (``docking_case``: the
``DockingProblem`` spec of tests/ocp/problems/test_docking.py, 20 states, RK4 x 2 per interval) and,
optionally, its CW transfer. Every variant solves the SAME NLP: multiple shooting in the
toolkit's layout and scaling (``peers/casadi_sx.py``: ``w = [x_0, u_0, ..., x_N]`` scaled,
``g = [gap_0, x_0 - x0, c_0, gap_1, c_1, ..., gap_{N-1}, c_{N-1}, c_N, g_T]``), from the
same guess with the same IPOPT options. Only how the NLP is built differs:

* ``flat-sx``: one flat SX graph (today's engine): the stage Function below is called on
  SX symbols, so its N copies are inlined, and ``nlpsol`` differentiates the flat graph.
* ``mx-serial`` / ``mx-unroll``: an MX NLP whose intervals are ONE SX stage Function
  ``S(x_k, u_k, p_k) -> (x_next, c_k, l_k)`` applied with ``S.map(N, mode)``; IPOPT's
  exact Hessian by CasADi's AD over the map.
* ``mx-serial-expand``: the same with ``expand=True`` (the MX graph turned back into SX
  before the derivatives are generated).
* ``mx-serial-jit``: the stage Function JIT-compiled by the system C compiler
  (``jit=True, compiler="shell", jit_options={"flags": ["-O1"]}``); CasADi passes these
  options on to the derivative Functions it creates, so every stage derivative the NLP
  needs is compiled too (inside ``nlpsol`` creation).
* ``hess-blocks`` (``-jit``): the exact Hessian of the Lagrangian assembled block by
  block: ``H_k = hess_{(x_k, u_k)} (sigma l_k - lam_gap_k' x_next_k + lam_c_k' c_k)``,
  one SX Function mapped over the N stages, plus the terminal block, given to IPOPT as
  ``hess_lag``; gradient and constraint Jacobian by AD over the map as above.
* ``fatrop-flat-sx``, ``fatrop-mx-serial`` (``-jit``): the flat and the mapped NLP solved by
  fatrop (``structure_detection: auto``, the ``lbg == ubg`` rows as equalities, the same
  tolerance); another solver, so other iterates, but the same NLP and optimum. Its
  ``t_wall_*`` stats are read like IPOPT's.

Every variant runs in its own child process (one after the other), so its peak resident
memory (``VmHWM``, see ``_peak_rss_mb``) and its timings are its own: ``graph`` (building
the NLP expressions; the JIT rows compile their stage Functions here), ``nlpsol`` (solver
creation: derivative generation, and for the JIT rows the compilation of the derivative
Functions), ``--repeat`` cold solves from the same guess (median wall and process CPU
time, iteration count), and per iteration the time IPOPT spent in CasADi's function
evaluations (the sum of ``t_wall_nlp_*`` of ``solver.stats()``) vs the rest (IPOPT
itself: linear algebra with MUMPS, mostly). ``compile`` of a JIT row is its build time
(graph + nlpsol) minus that of the same row without JIT (an estimate).
Costs must agree with ``flat-sx``'s to 1e-6 relative. The machine is shared: figures are
noisy (+-30 %); compare ratios within one run.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from peers.common import OcpCase

#: Relative cost agreement required with the flat SX variant.
COST_RTOL = 1e-6
#: C compiler options of the JIT variants.
JIT_OPTIONS: dict[str, Any] = {"jit": True, "compiler": "shell",
                               "jit_options": {"flags": ["-O1"]}}  # fmt: skip


@dataclass(frozen=True)
class Variant:
    """One way of building the NLP (module docstring)."""

    symbolic: Any  # the class ca.SX (flat) or ca.MX (mapped stage)
    map_mode: str
    expand: bool = False
    jit: bool = False
    block_hessian: bool = False
    solver: str = "ipopt"  # or "fatrop" (structure detection "auto")


VARIANTS: dict[str, Variant] = {
    "flat-sx": Variant(ca.SX, "serial"),
    "mx-serial": Variant(ca.MX, "serial"),
    "mx-unroll": Variant(ca.MX, "unroll"),
    "mx-serial-expand": Variant(ca.MX, "serial", expand=True),
    "mx-serial-jit": Variant(ca.MX, "serial", jit=True),
    "hess-blocks": Variant(ca.MX, "serial", block_hessian=True),
    "hess-blocks-jit": Variant(ca.MX, "serial", jit=True, block_hessian=True),
    "fatrop-flat-sx": Variant(ca.SX, "serial", solver="fatrop"),
    "fatrop-mx-serial": Variant(ca.MX, "serial", solver="fatrop"),
    "fatrop-mx-serial-jit": Variant(ca.MX, "serial", jit=True, solver="fatrop"),
}
#: For the compile-time estimate: JIT row -> the same row without JIT.
JIT_BASE = {"mx-serial-jit": "mx-serial", "hess-blocks-jit": "hess-blocks",
            "fatrop-mx-serial-jit": "fatrop-mx-serial"}


# ------------------------------------------------------------------------ stage functions
def stage_functions(case: OcpCase, jit: bool) -> tuple[ca.Function, ca.Function]:
    """The stage and terminal Functions of the scaled multiple-shooting NLP.

    ``S(xs, us, on) -> (x_next, c, l)``: scaled state and control of node k, its phase
    switches; the scaled RK4 end state ``F(Dx xs, Du us) / Dx``, the path rows at node k
    and the scaled running cost ``h L(Du us) / cost_scale``.
    ``T(xs, on) -> (c, gT)``: the path rows at node N and the scaled terminal residual.
    """
    nx, nu, n_sw = case.nx, case.nu, len(case.path)
    Dx, Du = ca.DM(case.x_scale), ca.DM(case.u_scale)
    F = case.rk4_step()
    xs, us, on = ca.SX.sym("xs", nx), ca.SX.sym("us", nu), ca.SX.sym("on", n_sw)
    x, u = Dx * xs, Du * us
    c = ca.vertcat(*[pc.fn(x, on[j]) for j, pc in enumerate(case.path)])
    l_k = case.h * case.stage_cost(u) / case.cost_scale
    opts = dict(JIT_OPTIONS) if jit else {}
    S = ca.Function("stage", [xs, us, on], [F(x, u) / Dx, c, l_k],
                    ["xs", "us", "on"], ["x_next", "c", "l"], opts)  # fmt: skip
    gT = case.terminal(x, ca.DM(case.terminal_param)) / ca.DM(case.terminal_scale)
    T = ca.Function("terminal", [xs, on], [c, gT], ["xs", "on"], ["c", "gT"], opts)
    return S, T


def hessian_functions(S: ca.Function, T: ca.Function, jit: bool) -> tuple[ca.Function,
                                                                          ca.Function]:
    """Exact Hessian blocks of the NLP Lagrangian (upper triangle, as IPOPT takes it).

    The rows ``gap_k = x_{k+1} - x_next_k`` enter the Lagrangian as ``-lam_gap' x_next``
    (``x_{k+1}`` is linear); ``H_k(xs, us, on, sigma, lam_gap, lam_c)`` is the Hessian of
    ``sigma l_k - lam_gap' x_next_k + lam_c' c_k`` w.r.t. ``(xs, us)``; ``H_N(xs, on,
    lam_c, lam_T)`` that of ``lam_c' c_N + lam_T' g_T`` w.r.t. ``xs``.
    """
    nx, nu, n_sw = S.numel_in(0), S.numel_in(1), S.numel_in(2)
    nc, nT = S.numel_out(1), T.numel_out(1)
    xs, us, on = ca.SX.sym("xs", nx), ca.SX.sym("us", nu), ca.SX.sym("on", n_sw)
    sigma, lg, lc, lT = (ca.SX.sym("sigma"), ca.SX.sym("lam_gap", nx), ca.SX.sym("lam_c", nc),
                         ca.SX.sym("lam_T", nT))  # fmt: skip
    xn, c, l_k = S(xs, us, on)
    z = ca.vertcat(xs, us)
    Hk = ca.triu(ca.hessian(sigma * l_k - ca.dot(lg, xn) + ca.dot(lc, c), z)[0])
    cN, gT = T(xs, on)
    HN = ca.triu(ca.hessian(ca.dot(lc, cN) + ca.dot(lT, gT), xs)[0])
    opts = dict(JIT_OPTIONS) if jit else {}
    Hs = ca.Function("stage_hess", [xs, us, on, sigma, lg, lc], [Hk], opts)
    Ht = ca.Function("terminal_hess", [xs, on, lc, lT], [HN], opts)
    return Hs, Ht


# ------------------------------------------------------------------------------- the NLP
@dataclass
class Built:
    """A built solver with its bounds, parameters and guess, and its build timings [s]."""

    solver: ca.Function
    args: dict[str, np.ndarray]
    graph_s: float
    nlpsol_s: float


def build(case: OcpCase, v: Variant) -> Built:
    """Build the NLP of ``case`` the way ``v`` says (module docstring)."""
    t0 = time.perf_counter()
    N, nx, nu, n_sw = case.N, case.nx, case.nu, len(case.path)
    S, T = stage_functions(case, v.jit)
    nc = S.numel_out(1)
    sym = v.symbolic
    blk = nx + nu
    w = sym.sym("w", blk * N + nx)
    P = sym.sym("P", nx + n_sw * (N + 1))
    x0, on = P[:nx], ca.reshape(P[nx:], N + 1, n_sw).T  # on: (n_sw, N+1)
    WU = ca.reshape(w[: blk * N], blk, N)
    Xs, Us, xN = WU[:nx, :], WU[nx:, :], w[blk * N :]
    Xnext, C, L = S.map(N, v.map_mode)(Xs, Us, on[:, :N])
    Xs1 = ca.horzcat(Xs[:, 1:], xN)
    G = ca.vertcat(Xs1 - Xnext, C)  # per stage: [gap_k; c_k]
    cN, gT = T(xN, on[:, N])
    g = ca.vertcat(G[:nx, 0], Xs[:, 0] - x0 / ca.DM(case.x_scale), G[nx:, 0],
                   ca.vec(G[:, 1:]), cN, gT)  # fmt: skip
    nlp = {"x": w, "p": P, "f": ca.sum2(L), "g": g}
    opts: dict[str, Any] = {"print_time": False, "ipopt": dict(case.ipopt)}
    if v.expand:
        opts["expand"] = True
    if v.block_hessian:
        Hs, Ht = hessian_functions(S, T, v.jit)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
        wm, Pm = ca.MX.sym("w", w.numel()), ca.MX.sym("P", P.numel())
        onm = ca.reshape(Pm[nx:], N + 1, n_sw).T
        Wm = ca.reshape(wm[: blk * N], blk, N)
        # multipliers in the order of g
        n0 = 2 * nx + nc
        tail = n0 + (nx + nc) * (N - 1)
        lam_stages = ca.reshape(lam_g[n0:tail], nx + nc, N - 1)  # [gap_k; c_k], k = 1..N-1
        lam_gap = ca.horzcat(lam_g[:nx], lam_stages[:nx, :])
        lam_c = ca.horzcat(lam_g[2 * nx : n0], lam_stages[nx:, :])
        Hb = Hs.map(N, v.map_mode)(Wm[:nx, :], Wm[nx:, :], onm[:, :N], lam_f, lam_gap, lam_c)
        HT = Ht(wm[blk * N :], onm[:, N], lam_g[tail : tail + nc], lam_g[tail + nc :])
        blocks = [Hb[:, k * blk : (k + 1) * blk] for k in range(N)] + [HT]
        H = ca.diagcat(*blocks)
        names = (["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
        opts["hess_lag"] = ca.Function("nlp_hess_l", [wm, Pm, lam_f, lam_g], [H], *names)
    t_nlp = time.perf_counter()  # the NLP's expressions are built
    lbw = np.concatenate([np.tile(np.concatenate([np.full(nx, -np.inf), case.u_lb / case.u_scale]),
                                  N), np.full(nx, -np.inf)])  # fmt: skip
    ubw = np.concatenate([np.tile(np.concatenate([np.full(nx, np.inf), case.u_ub / case.u_scale]),
                                  N), np.full(nx, np.inf)])  # fmt: skip
    lb_c = np.array([pc.lb for pc in case.path])
    lbg = np.concatenate([np.zeros(2 * nx), lb_c, np.tile(np.concatenate([np.zeros(nx), lb_c]),
                          N - 1), lb_c, np.zeros(T.numel_out(1))])  # fmt: skip
    ubg = np.where(np.isin(np.arange(lbg.size), _inequality_rows(nx, nc, N)), np.inf, 0.0)
    wg = np.concatenate([np.concatenate([case.X_guess[:, :N] / case.x_scale[:, None],
                                         case.U_guess / case.u_scale[:, None]]).T.reshape(-1),
                         case.X_guess[:, N] / case.x_scale])  # fmt: skip
    Pv = np.concatenate([case.x0, *[pc.active for pc in case.path]])
    args = {"x0": np.clip(wg, lbw, ubw), "p": Pv, "lbx": lbw, "ubx": ubw, "lbg": lbg,
            "ubg": ubg}  # fmt: skip
    if v.solver == "fatrop":
        opts = {"print_time": False, "structure_detection": "auto",
                "equality": [bool(e) for e in lbg == ubg],
                "fatrop": {"print_level": 0, "tol": case.ipopt.get("tol", 1e-8)}}  # fmt: skip
    t1 = time.perf_counter()
    solver = ca.nlpsol("nlp", v.solver, nlp, opts)
    t2 = time.perf_counter()
    return Built(solver, args, t_nlp - t0, t2 - t1)  # bounds and guess (numpy) not counted


def _inequality_rows(nx: int, nc: int, N: int) -> np.ndarray:
    """Indices of the path rows ``c_k`` in ``g`` (module docstring's order)."""
    rows = [np.arange(2 * nx, 2 * nx + nc)]
    n0 = 2 * nx + nc
    for k in range(N - 1):
        s = n0 + k * (nx + nc) + nx
        rows.append(np.arange(s, s + nc))
    tail = n0 + (nx + nc) * (N - 1)
    rows.append(np.arange(tail, tail + nc))
    return np.concatenate(rows)


# ---------------------------------------------------------------------------- child side
def run_child(case_file: str, variant: str, repeat: int) -> dict[str, Any]:
    """Build one variant, solve it ``repeat`` times cold; the figures as a JSON-ready dict.

    Solve figures are medians over the solves (wall and process CPU time [s], IPOPT's
    ``t_wall_*`` stats); the solution and iteration count are the last solve's (every
    solve starts from the same point, so they are the same).
    """
    with open(case_file, "rb") as fh:
        case: OcpCase = pickle.load(fh)
    b = build(case, VARIANTS[variant])
    walls, cpus, totals, funs = [], [], [], []
    per_fun: dict[str, list[float]] = {}
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        sol = b.solver(**b.args)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        st = b.solver.stats()
        nlp_t = {key[len("t_wall_nlp_"):]: float(val) for key, val in st.items()
                 if key.startswith("t_wall_nlp_") and isinstance(val, float)}  # fmt: skip
        for key, val in nlp_t.items():
            per_fun.setdefault(key, []).append(val)
        funs.append(sum(nlp_t.values()))
        totals.append(float(st.get("t_wall_total", walls[-1])))
    w = np.asarray(sol["x"], dtype=float).reshape(-1)
    W = np.concatenate([w, np.zeros(case.nu)]).reshape(case.N + 1, case.nx + case.nu).T
    X = W[: case.nx] * case.x_scale[:, None]
    U = W[case.nx :, : case.N] * case.u_scale[:, None]
    med = statistics.median
    return {"rss_mb": _peak_rss_mb(), "graph_s": b.graph_s, "nlpsol_s": b.nlpsol_s,
            "solve_s": med(walls), "first_solve_s": walls[0], "cpu_s": med(cpus),
            "ipopt_s": med(totals), "fun_s": med(funs),
            "per_fun_s": {key: med(val) for key, val in per_fun.items()},
            "iter": int(st.get("iter_count", -1)), "status": str(st.get("return_status")),
            "success": bool(st.get("success")), "cost": case.cost(U),
            "viol": case.violation(X, U)}  # fmt: skip


def _peak_rss_mb() -> float:
    """Peak resident memory of this process since its ``exec`` [MB] (``VmHWM``).

    Not ``getrusage``/``wait4``: Linux carries the parent's peak over into a forked
    child's ``ru_maxrss`` through ``exec``, so a child of a large parent reports at least
    the parent's size. ``VmHWM`` belongs to the child's own address space (C compiler
    processes of the JIT rows not included).
    """
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0
    return float("nan")


# --------------------------------------------------------------------------- parent side
def run_variant(case_file: str, variant: str, repeat: int) -> dict[str, Any]:
    """Run one variant in a child process; its figures and peak RSS [MB]."""
    cmd = [sys.executable, os.path.abspath(__file__), "--child", variant, "--case-file",
           case_file, "--repeat", str(repeat)]  # fmt: skip
    with tempfile.TemporaryFile() as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.PIPE)
        _, status, ru = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        err = proc.stderr.read().decode() if proc.stderr else ""
        out.seek(0)
        lines = out.read().decode().strip().splitlines()
    if proc.returncode != 0 or not lines:
        return {"error": (err.strip().splitlines() or ["no output"])[-1]}
    res: dict[str, Any] = json.loads(lines[-1])
    res["tree_rss_mb"] = ru.ru_maxrss / 1024.0  # child and its compilers, parent's included
    return res


def _ratio(a: float, b: float) -> str:
    return f"{a / b:.2f}" if b > 0 else "-"


def print_table(title: str, rows: dict[str, dict[str, Any]]) -> None:
    """One table per problem and N, with ratios to ``flat-sx``."""
    ref = rows.get("flat-sx", {})
    print(f"\n{title}")
    head = (f"{'variant':<20} {'graph s':>7} {'nlpsol s':>8} {'compile s':>9} {'build s':>7} "
            f"{'solve s':>7} {'cpu s':>6} {'iter':>4} {'ms/it':>6} {'fun ms/it':>9} "
            f"{'ipopt ms/it':>11} "
            f"{'MB':>6} {'x build':>7} {'x solve':>7} {'x cpu':>5} {'x total':>7} {'x MB':>5}  "
            "cost rel.diff")
    print(head)
    print("-" * len(head))
    for name, r in rows.items():
        if "error" in r:
            print(f"{name:<20} FAILED: {r['error']}")
            continue
        build_s = r["graph_s"] + r["nlpsol_s"]
        it = max(r["iter"], 1)
        comp = "-"
        base = rows.get(JIT_BASE.get(name, ""), {})
        if "nlpsol_s" in base:
            comp = f"{build_s - base['graph_s'] - base['nlpsol_s']:.2f}"
        fun_ms = 1e3 * r["fun_s"] / it
        rest_ms = 1e3 * (r["ipopt_s"] - r["fun_s"]) / it
        line = (f"{name:<20} {r['graph_s']:7.2f} {r['nlpsol_s']:8.2f} {comp:>9} {build_s:7.2f} "
                f"{r['solve_s']:7.3f} {r['cpu_s']:6.3f} {r['iter']:4d} "
                f"{1e3 * r['solve_s'] / it:6.1f} "
                f"{fun_ms:9.1f} {rest_ms:11.1f} {r['rss_mb']:6.0f}")
        if "graph_s" in ref:
            rb = ref["graph_s"] + ref["nlpsol_s"]
            d = abs(r["cost"] - ref["cost"]) / abs(ref["cost"])
            line += (f" {_ratio(build_s, rb):>7} {_ratio(r['solve_s'], ref['solve_s']):>7} "
                     f"{_ratio(r['cpu_s'], ref['cpu_s']):>5} "
                     f"{_ratio(build_s + r['solve_s'], rb + ref['solve_s']):>7} "
                     f"{_ratio(r['rss_mb'], ref['rss_mb']):>5}  {d:.1e}"
                     + ("" if d <= COST_RTOL and r["success"] else f" DISAGREES ({r['status']})"))
        print(line)
    funs = sorted({f for r in rows.values() for f in r.get("per_fun_s", {})})
    print(f"\nfunction evaluations, ms per IPOPT iteration: {', '.join(funs)}")
    for name, r in rows.items():
        if "per_fun_s" in r:
            it = max(r["iter"], 1)
            vals = " ".join(f"{f}={1e3 * r['per_fun_s'].get(f, 0.0) / it:.1f}" for f in funs)
            print(f"  {name:<20} {vals}")


def main(argv: list[str] | None = None) -> None:
    """Parse the command line, run every variant for every N (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--N", default="40,80", help="comma-separated interval counts")
    ap.add_argument("--problems", default="docking", help="docking,cw")
    ap.add_argument("--variants", default=",".join(v for v in VARIANTS if "fatrop" not in v),
                    help=",".join(VARIANTS))  # fmt: skip
    ap.add_argument("--repeat", type=int, default=3, help="cold solves per variant (median)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--case-file", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        print(json.dumps(run_child(a.case_file, a.child, a.repeat)))
        return
    from bench_ocp import cw_case, docking_case

    cases: dict[str, Callable[[int], Any]] = {"docking": docking_case, "cw": cw_case}
    variants = [v for v in a.variants.split(",") if v]
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        ap.error(f"unknown variants {unknown}; valid: {', '.join(VARIANTS)}")
    for prob in a.problems.split(","):
        for N in [int(n) for n in a.N.split(",")]:
            case, _ = cases[prob](N)
            with tempfile.TemporaryDirectory() as tmp:
                case_file = os.path.join(tmp, "case.pkl")
                with open(case_file, "wb") as fh:
                    pickle.dump(case, fh)
                rows: dict[str, dict[str, Any]] = {}
                for v in variants:
                    rows[v] = run_variant(case_file, v, a.repeat)
                    print(f"  {prob} N={N} {v}: done", file=sys.stderr, flush=True)
            print_table(f"{case.name}: RK4 x {case.n_substeps}, {case.nx} states, "
                        f"{case.nu} controls (ratios x to flat-sx)", rows)  # fmt: skip
    print(f"\ncosts must agree with flat-sx's to {COST_RTOL:g} relative; 'fun' is the time in "
          "CasADi's function evaluations (t_wall_nlp_*), 'ipopt' the rest of the solver's "
          "(IPOPT's or fatrop's) time")


if __name__ == "__main__":
    main()
