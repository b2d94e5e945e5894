"""The docking's approach and final approach refined as two phases, each on its own mesh
(ocp.problems.docking.refined.solve_refined_phased, through ocp.refinement_phases).

Minimum time with free phase durations on a coarse mesh (6 + 2 intervals, the case of
``test_docking_phased.py`` at N = 8): the CVODES defect of every interval of BOTH phases
(each re-simulated with its own controls from its own nodes) must fall below the
tolerance; the refined phases are then one solve of the single-grid NLP on their meshes
end to end (the two-phase NLP with the durations' ratio fixed, so the same optimum), whose
CVODES re-simulation (8 points per interval, against the true keep-out and cone) checks the
constraints between the nodes; the history records every solve phase by phase.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_docking import make_spec

from ocp.problems import Discretisation, DockingObjective, Horizon
from ocp.problems.docking.phased import PhasedDocking
from ocp.problems.docking.refined import solve_refined_phased
from ocp.refinement import RefinementOptions


def test_two_phase_docking_refined_phase_by_phase() -> None:
    """One refinement (tolerance 5e-4; the full loop to the objective check takes about a
    minute: ``benchmarks/bench_phased_refinement.py``). Measured: largest defects
    approach / final 2.67e-3 / 1.62e-3 on 6 + 2 intervals -> 1.78e-4 / 1.20e-4 on 12 + 4;
    T 101.70 s (switch at 76.70 s) -> 98.77 s (74.78 s), the grid solve 98.77 s too (1e-7
    apart); between the nodes: cone margin -0.150 m -> -0.005 m, keep-out +0.48 -> +0.25 m,
    CVODES drift at docking 0.321 m -> 0.021 m; 23 s in all (builds of the flat NLPs)."""
    spec = make_spec(horizon=Horizon.free(20.0, 1000.0),
                     objective=DockingObjective.minimum_time(),
                     discretisation=Discretisation(N=8, n_substeps=2))  # fmt: skip
    pd = PhasedDocking(spec)
    sol = pd.solve()
    opts = RefinementOptions(defect_tol=5e-4, constraint_tol=1e-3, strategy="h",
                             max_iterations=1)  # fmt: skip
    out = solve_refined_phased(pd, sol, opts, per_interval=8)
    ph = out.phases
    first, last = ph.history
    # the coarse mesh is over the tolerance in both phases, the refined one in neither
    assert [p.name for p in first.phases] == ["approach", "final"]
    assert min(p.max_defect for p in first.phases) > opts.defect_tol
    assert max(float(np.max(d)) for d in ph.phase_defects) <= opts.defect_tol
    assert last.phases[0].max_defect == pytest.approx(float(np.max(ph.phase_defects[0])))
    assert all(sum(p.N for p in st.phases) == st.N for st in ph.history)
    assert ph.phase_intervals[0] > first.phases[0].N and ph.phase_intervals[1] > first.phases[1].N
    # the durations stay free: the switch moves; the grid solve is the same optimum
    assert sum(ph.durations) == pytest.approx(ph.T)
    assert abs(ph.durations[0] - sol.result.durations[0]) > 1e-3
    assert out.grid.result.cost == pytest.approx(ph.cost, rel=1e-5)
    assert out.grid.switch_node == ph.meshes[0].N == out.refined.phase_intervals[0]
    # between the nodes (CVODES, 8 points per interval, the true keep-out and cone),
    # against the unrefined phases on their grid
    coarse = pd.single_grid(sol)
    v0 = pd.single.verify(coarse.result, per_interval=8, t_nodes=coarse.t_nodes,
                          switch_node=coarse.switch_node)  # fmt: skip
    v = out.verification
    assert v.keep_out_margin_m > 0.0 and v.cone_margin_m > -1e-2, v.summary()
    assert v.cone_margin_m > 0.1 * v0.cone_margin_m
    # the drift of the re-simulation from the plan at docking shrinks with the defects
    assert v.terminal_position_error_m < 0.5 * v0.terminal_position_error_m
