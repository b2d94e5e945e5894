"""Minimum fuel under mesh refinement: nested meshes, costs non-increasing, above DV2.

The CW case of ``ocp_cases.py`` with the family's Euclidean fuel term
(:func:`ocp.problems.fuel.add_fuel_term`: ``u = s d``, ``|d| = 1``) and a per-axis bound
of 0.02 m/s^2 (active on its burns). ``refine_mesh`` only splits intervals, so each mesh
contains the previous one's piecewise-constant controls: the discrete optimum cannot
increase from one solve of the history to the next (to the solver tolerance), and every
solve's fuel stays above the two-impulse delta-v DV2 (certified by Lawden's primer,
``ocp_cases.certified_two_impulse_dv``). On every solve the reported fuel equals
``sum_k h_k |u_k|`` on the solve's own (non-uniform) mesh. Uniform grids that do not nest
carry no such guarantee: ``benchmarks/bench_min_fuel.py`` measured at 0.02 m/s^2 1.241412
m/s at N = 80 but 1.243554 m/s at N = 100.
"""

from __future__ import annotations

import numpy as np
from ocp_cases import STATE_SCALE, T_TRANSFER, X0, XF, certified_two_impulse_dv

from dynamics.cw import ClohessyWiltshire
from ocp import MultipleShooting, OptimalControlProblem
from ocp.problems._common import default_solver
from ocp.problems.fuel import FuelNorm, add_fuel_term, solve_fuel_homotopy
from ocp.refinement import RefinementOptions, refine_mesh

N_MEAN_MOTION = 0.0011  # rad/s, as ocp_cases
AMAX = 0.02  # m/s^2 per axis


def _declare() -> OptimalControlProblem:
    cw = ClohessyWiltshire(N_MEAN_MOTION)
    prob = OptimalControlProblem(cw.ode(), name="cw_fuel_refined")
    prob.set_horizon(T_TRANSFER)
    prob.set_initial_state(X0)
    prob.add_terminal_constraint("rendezvous", prob.x - XF, 0.0, 0.0, scale=STATE_SCALE)
    prob.set_control_bounds(-AMAX, AMAX)
    term = add_fuel_term(prob, prob.u, FuelNorm.EUCLIDEAN, u_scale=AMAX)
    prob.set_scaling(states=STATE_SCALE, controls=AMAX, aux=term.aux_scale, cost=1.0)
    return prob


def test_refined_min_fuel_costs_do_not_increase_and_stay_above_two_impulse() -> None:
    dv2 = certified_two_impulse_dv(ClohessyWiltshire(N_MEAN_MOTION))
    tr = MultipleShooting(40, n_substeps=2)
    nlp = tr.transcribe(_declare(), default_solver(), build="stages")
    start = solve_fuel_homotopy(nlp, {}, None).result
    opts = RefinementOptions(defect_tol=1e-8, objective_rtol=1e-4, max_iterations=2)
    sol = refine_mesh(_declare, tr, lambda mesh: {}, start, options=opts)
    costs = [s.objective for s in sol.history if s.success]
    assert len(costs) >= 3 and sol.mesh.N > 40
    for coarse, fine in zip(costs, costs[1:], strict=False):
        assert fine <= coarse * (1 + 1e-6), costs
    assert min(costs) >= dv2 * (1 - 1e-9)
    h = sol.mesh.widths * sol.T
    recomputed = float(np.sum(h * np.linalg.norm(sol.U, axis=1)))
    np.testing.assert_allclose(sol.result.cost_terms["fuel"], recomputed, rtol=1e-5)
    assert sol.result.violations["rendezvous"] < 1e-6
