"""The two-phase docking refined phase by phase, run to the objective check.

Run from the repository root (``PYTHONPATH=.``)::

    python benchmarks/bench_phased_refinement.py [--N 8] [--defect-tol 1e-3]
        [--constraint-tol 1e-3] [--objective-rtol 1e-2] [--max-iterations 6]

The case of ``tests/ocp/problems/test_docking_phased_refinement.py`` (minimum time, free
horizon 20 ... 1000 s, approach and final approach as two phases of free durations on the
single grid's split of ``--N`` intervals), refined by
``ocp.problems.docking.refined.solve_refined_phased`` (``ocp.refinement_phases``) until
every phase's CVODES defects and between-node violations are within the tolerances and
the objective changed by at most ``--objective-rtol`` after splitting every phase at its
control switches. Printed: the history (one row per solve, one per phase), the refined
phases' durations, the single-grid solve on their meshes and its CVODES verification,
against the unrefined phases' verification. The test runs one refinement only (CI time).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tests", "ocp", "problems"))

from test_docking import make_spec  # noqa: E402

from ocp.problems import Discretisation, DockingObjective, Horizon  # noqa: E402
from ocp.problems.docking.phased import PhasedDocking  # noqa: E402
from ocp.problems.docking.refined import solve_refined_phased  # noqa: E402
from ocp.refinement import RefinementOptions  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=8)
    ap.add_argument("--defect-tol", type=float, default=1e-3)
    ap.add_argument("--constraint-tol", type=float, default=1e-3)
    ap.add_argument("--objective-rtol", type=float, default=1e-2)
    ap.add_argument("--max-iterations", type=int, default=6)
    a = ap.parse_args(argv)
    spec = make_spec(horizon=Horizon.free(20.0, 1000.0),
                     objective=DockingObjective.minimum_time(),
                     discretisation=Discretisation(N=a.N, n_substeps=2))  # fmt: skip
    t0 = time.perf_counter()
    pd = PhasedDocking(spec)
    sol = pd.solve()
    print(f"two phases on {pd.N_approach} + {pd.N_final} intervals: T = {sol.result.T:.6f} s, "
          f"switch at {sol.switch_time_s:.4f} s ({time.perf_counter() - t0:.1f} s)")
    coarse = pd.single_grid(sol)
    v0 = pd.single.verify(coarse.result, per_interval=8, t_nodes=coarse.t_nodes,
                          switch_node=coarse.switch_node)  # fmt: skip
    print("unrefined, CVODES: " + v0.summary())
    opts = RefinementOptions(defect_tol=a.defect_tol, constraint_tol=a.constraint_tol,
                             objective_rtol=a.objective_rtol, strategy="h",
                             max_iterations=a.max_iterations)  # fmt: skip
    out = solve_refined_phased(pd, sol, opts, per_interval=8)
    ph = out.phases
    print(ph.summary())
    print(f"refined: durations {ph.durations.round(6).tolist()} s, T = {ph.T:.6f} s; the grid "
          f"solve on the {ph.mesh.N} intervals: T = {out.grid.result.T:.6f} s "
          f"({out.grid.result.iterations} iterations); {out.time_s:.1f} s")
    print("refined, CVODES: " + out.verification.summary())
    return 0 if ph.converged else 1


if __name__ == "__main__":
    sys.exit(main())
