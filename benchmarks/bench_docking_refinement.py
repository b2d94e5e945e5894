"""Michael et al. 2013 docking from a cold start: roll multi-start + mesh refinement vs ASSET.

Run from the repository root (``PYTHONPATH=.``)::

    python benchmarks/bench_docking_refinement.py [--N 24] [--roll-starts 4]
        [--defect-tol 1e-7] [--constraint-tol 1e-6] [--objective-rtol 1e-4]
        [--max-iterations 8] [--asset]

The problem is ASSET's ``OptimalDocking`` example through the docking family
(``tests/ocp/problems/test_docking_asset.py::paper_spec``: the paper's terminal set
``port``, keep-out ``|r| >= 2 m`` on every node). No ASSET data enter the solve:
``ocp.problems.docking.refined.solve_refined`` tries ``--roll-starts`` guessed docked
rolls on a ``--N``-interval mesh and refines the best by the CVODES defect per interval,
the keep-out between the nodes and the objective change (``ocp.refinement``). Printed: the
starts, the refinement history (one row per solve), the CVODES verification on the refined
mesh and ``t_f`` against ASSET's two values: 172.0979 s from its own cold guess and
171.8267 s, the lower minimum it converges to from this toolkit's cold solution.
``--asset`` (needs ``asset_asrl``) re-runs that check: ASSET (LGL3, 384 segments, PSIOPT
defaults) started from the refined solution's nodes, in this process.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tests", "ocp", "problems"))

from peers import asset_peer  # noqa: E402
from test_docking_asset import T_F_ASSET, T_F_ASSET_BEST, paper_spec  # noqa: E402

from ocp.problems import DockingProblem  # noqa: E402
from ocp.problems.docking.refined import solve_refined  # noqa: E402
from ocp.refinement import RefinementOptions  # noqa: E402


def asset_from(t: np.ndarray, X: np.ndarray, U: np.ndarray) -> tuple[str, float, int, float]:
    """ASSET started from node times ``t`` [s], states ``X (N+1, 20)``, controls ``U (N, 6)``:
    ``(flag, t_f [s], iterations, solve seconds)``."""
    case = asset_peer.TumblingDockingCase()
    un = case.units
    uscale = np.array([un["F"]] * 3 + [un["tau"]] * 3)
    rows = [np.concatenate([asset_peer._to_asset(case, X[k], 1), [t[k] / un["T"]],
                            U[min(k, U.shape[0] - 1)] / uscale]) for k in range(t.size)]
    phase = asset_peer._build_phase(case, 1)
    phase.setTraj(rows, case.segments)
    phase.setThreads(1, 1)
    t0 = time.perf_counter()
    flag = phase.optimize()
    traj = np.asarray(phase.returnTraj(), dtype=float)
    tt, _, _ = asset_peer._from_asset(case, traj, 1)
    return (str(flag).split(".")[-1], float(tt[-1]), int(phase.optimizer.LastIterNum),
            time.perf_counter() - t0)  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=24, help="intervals of the coarse mesh")
    ap.add_argument("--roll-starts", type=int, default=4)
    ap.add_argument("--defect-tol", type=float, default=1e-7)
    ap.add_argument("--constraint-tol", type=float, default=1e-6)
    ap.add_argument("--objective-rtol", type=float, default=1e-4)
    ap.add_argument("--max-iterations", type=int, default=8)
    ap.add_argument("--asset", action="store_true", help="ASSET from the refined solution")
    args = ap.parse_args()
    t0 = time.perf_counter()
    prob = DockingProblem(paper_spec(args.N))
    opts = RefinementOptions(defect_tol=args.defect_tol, constraint_tol=args.constraint_tol,
                             objective_rtol=args.objective_rtol,
                             max_iterations=args.max_iterations)  # fmt: skip
    out = solve_refined(prob, opts, roll_starts=args.roll_starts)
    wall = time.perf_counter() - t0
    print(out.summary())
    print(f"\nt_f = {out.T:.6f} s: {100 * (out.T / T_F_ASSET - 1):+.3f} % vs ASSET's cold "
          f"{T_F_ASSET:.4f} s, {100 * (out.T / T_F_ASSET_BEST - 1):+.3f} % vs ASSET's "
          f"{T_F_ASSET_BEST:.4f} s from this toolkit's solution; wall {wall:.1f} s")
    if args.asset:
        reason = asset_peer.available()
        if reason:
            print(f"ASSET not run: {reason}")
            return
        flag, tf, it, sec = asset_from(out.refined.t, out.refined.X, out.refined.U)
        print(f"ASSET (LGL3, 384 segments) from the refined solution: {flag}, t_f = {tf:.6f} s"
              f" ({100 * (tf / T_F_ASSET - 1):+.3f} % vs its cold value), {it} iterations, "
              f"{sec:.1f} s")


if __name__ == "__main__":
    main()
