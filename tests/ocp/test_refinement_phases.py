"""Mesh refinement of multi-phase problems (ocp.refinement_phases) against closed forms.

* Minimum energy of the double integrator ``x'' = u`` through a waypoint at a fixed time
  (the case of ``test_phases.py``): the optimum is the clamped cubic spline through the
  data (Holladay's theorem; de Boor, *A Practical Guide to Splines*, rev. ed. 2001,
  ch. V), ``J* = int (s'')^2 dt``. Both schemes integrate ``x'' = u`` with ``u`` constant
  on an interval exactly (RK4 and collocation of degree 3 are exact for quadratics), so
  every discrete solution is a continuous one with piecewise-constant controls: its cost
  is ``>= J*``, and a split mesh holds every control of the mesh it splits (nested
  feasible sets), so the cost is non-increasing under h-refinement; its error is
  ``O(h^2)`` (ratio 4 per halving), so once the meshes halve, ``J - J*`` is about a third
  of the last change (Richardson).
* CW minimum-energy transfer through a waypoint, the two legs with different mean motions
  (their own dynamics): RK4's local error is ``O(h^5)``, so under uniform halving of ONE
  phase its largest interval defect falls by ``2^5 = 32`` and the sum of its defects (a
  bound on the accumulated error, ``O(h^4)``) by ``2^4 = 16``, while the other phase's
  defects stay: the per-phase bookkeeping is checked phase by phase.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from test_phases import END, START, T1, T2, X_WP, _spline_cost, _waypoint_problem

from dynamics.cw import ClohessyWiltshire
from ocp import MultipleShooting, OcpDefinitionError, OptimalControlProblem
from ocp.mesh import Mesh
from ocp.phases import MultiPhaseProblem, Phase
from ocp.refinement import RefinementOptions
from ocp.refinement_phases import (
    joined_mesh,
    phase_defects,
    refine_multiphase_result,
    refine_phases,
)


def test_waypoint_min_energy_refined_from_a_coarse_mesh_reaches_the_spline() -> None:
    """From 4 + 6 intervals, tolerances 1e-8 (defect) and 1e-3 (objective change):
    converged at 64 + 96 intervals in 4 refinements; the cost falls monotonically to
    1.64e-4 above J* and the remaining error is a third of the last change. Measured
    (2.3 s): costs 20.831, 20.167, 20.008, 19.969, 19.959 against J* = 19.956; defects
    at CVODES's floor (< 1e-9) in both phases."""
    s = CubicSpline([0.0, T1, T1 + T2], [START[0], X_WP, END[0]],
                    bc_type=((1, START[1]), (1, END[1])))  # fmt: skip
    J_star = _spline_cost(s)
    start = _waypoint_problem(4, 6).transcribe().solve()
    opts = RefinementOptions(defect_tol=1e-8, objective_rtol=1e-3, max_iterations=8)
    ref = refine_multiphase_result(start, opts)
    assert ref.converged, ref.summary()
    J = np.array([st.objective for st in ref.history])
    assert np.all(J >= J_star * (1.0 - 1e-9))
    assert np.all(np.diff(J) <= 1e-9 * J_star), J  # nested meshes, exact integration
    assert 0.0 < (ref.cost - J_star) / J_star <= 2e-4
    assert ref.cost - J_star == pytest.approx((J[-2] - J[-1]) / 3.0, rel=0.1)
    for d in ref.phase_defects:
        assert float(np.max(d)) <= opts.defect_tol
    # the history, per phase: names, intervals adding up, the phases' objectives summing
    for st in ref.history:
        assert [p.name for p in st.phases] == ["a", "b"]
        assert sum(p.N for p in st.phases) == st.N
        assert sum(p.objective for p in st.phases) == pytest.approx(st.objective, rel=1e-9)
        assert st.phases[1].degree == 3 and st.phases[0].degree is None
    assert ref.phase_intervals == (64, 96) and ref.history[0].phases[0].N == 4
    # the junction stays a node, at the waypoint time; the phases' samples are physical
    assert ref.mesh.fractions[ref.meshes[0].N] == pytest.approx(T1 / (T1 + T2), abs=1e-12)
    t = np.linspace(0.0, T1 + T2, 41)
    np.testing.assert_allclose(ref.sample(t).states[:, 0], s(t), atol=5e-3)
    assert "phase a" in ref.summary() and "phase b" in ref.summary()


def _cw_leg(n: float, T: float, name: str) -> OptimalControlProblem:
    cw = ClohessyWiltshire(n=n)
    prob = OptimalControlProblem(cw.ode(), name=name)
    prob.set_horizon(T)
    prob.add_lagrange_term("energy", ca.sumsqr(prob.u))
    prob.set_scaling(states=_S, controls=1e-3, cost=1e-3)
    return prob


_S = np.array([1000.0, 1000.0, 1000.0, 1.0, 1.0, 1.0])  # m, m/s
_X0 = np.array([100.0, -1500.0, 50.0, 0.0, 0.0, 0.0])
_XF = np.array([0.0, -100.0, 0.0, 0.0, 0.0, 0.0])
_WP = np.array([0.0, -600.0, 0.0])  # m, the waypoint (velocity free there)


def _cw_two_legs(na: int, nb: int) -> MultiPhaseProblem:
    a = _cw_leg(0.0011, 1500.0, "leo")  # rad/s, s
    a.set_initial_state(_X0)
    a.add_terminal_constraint("waypoint", a.x[0:3] - _WP, 0.0, 0.0, scale=1000.0)
    b = _cw_leg(0.0030, 1500.0, "faster")  # another mean motion: another ODE
    b.add_terminal_constraint("arrive", b.x - _XF, 0.0, 0.0, scale=_S)
    return MultiPhaseProblem([Phase(a, MultipleShooting(na), "a"),
                              Phase(b, MultipleShooting(nb), "b")])  # fmt: skip


def test_defect_order_under_uniform_halving_is_rk4s_phase_by_phase() -> None:
    """Halving phase a only, then phase b only. Measured: a's largest defect 6.93e-8 ->
    2.28e-9 (ratio 30.4), its sum ratio 15.1, b's ratios 1.002; then b's 2.46e-6 ->
    9.84e-8 (24.9, pre-asymptotic: n h = 0.56), sum ratio 15.3, a's 0.99. Bands: largest
    defect [20, 40] around 32, sum [12, 20] around 16, the phase left alone [0.95, 1.05]."""
    runs = {}
    for na, nb in ((8, 8), (16, 8), (16, 16)):
        res = _cw_two_legs(na, nb).transcribe().solve()
        assert res.success
        runs[(na, nb)] = phase_defects(res)

    def ratios(before: tuple[int, int], after: tuple[int, int], i: int) -> tuple[float, float]:
        d0, d1 = runs[before][i], runs[after][i]
        return float(np.max(d0) / np.max(d1)), float(np.sum(d0) / np.sum(d1))

    for (before, after), halved in ((((8, 8), (16, 8)), 0), (((16, 8), (16, 16)), 1)):
        mx, total = ratios(before, after, halved)
        assert 20.0 <= mx <= 40.0 and 12.0 <= total <= 20.0, (before, after, mx, total)
        mx, total = ratios(before, after, 1 - halved)
        assert 0.95 <= mx <= 1.05 and 0.95 <= total <= 1.05, (before, after, mx, total)


def test_only_the_phase_over_the_tolerance_is_split() -> None:
    """At 8 + 8 intervals phase a's defects (<= 6.9e-8) are within 1e-6 and seven of phase
    b's (up to 2.5e-6) are not: the refinement splits those seven into two each (RK4,
    ``(e / tol)^(1/5) < 2``) and leaves a's mesh, and b's defects fall below the tolerance
    (measured 9.6e-7); the re-solve is warm (one IPOPT iteration: a QP)."""
    start = _cw_two_legs(8, 8).transcribe().solve()
    ref = refine_multiphase_result(start, RefinementOptions(defect_tol=1e-6, strategy="h",
                                                            max_iterations=1))  # fmt: skip
    first, last = ref.history
    assert first.phases[0].intervals_over == 0 and first.phases[1].intervals_over == 7
    assert first.action.startswith("a: unchanged; b: split 7 intervals -> N = 15")
    assert ref.meshes[0].N == 8 and ref.meshes[0].is_uniform
    assert ref.meshes[1].N == 15 and not ref.meshes[1].is_uniform
    assert last.phases[1].max_defect <= 1e-6 < first.phases[1].max_defect
    assert last.solver_iterations <= 3
    assert ref.result.link_violations["continuity_0_1"] < 1e-9
    # the joined mesh: phase a's nodes over the first half, b's over the second
    np.testing.assert_allclose(ref.mesh.fractions[:9], np.linspace(0.0, 0.5, 9), atol=1e-12)


def test_refinement_of_phases_is_validated() -> None:
    start = _cw_two_legs(4, 4).transcribe().solve()
    with pytest.raises(OcpDefinitionError, match=r"meshes have \[5, 4\] intervals"):
        refine_phases(start.nlp.problem, lambda i, m: {}, start,
                      meshes=[Mesh.uniform(5), Mesh.uniform(4)])  # fmt: skip
    with pytest.raises(OcpDefinitionError, match="one duration > 0 per mesh"):
        joined_mesh([Mesh.uniform(2)], [0.0])
    mp = _waypoint_problem(4, 4)
    mp.phases[0].problem.parameter("weight", per_node=True, default=np.ones(1))
    res = mp.transcribe().solve()
    with pytest.raises(OcpDefinitionError, match=r"phase 'a' has per-node parameters \['weight'\]"):
        refine_multiphase_result(res)
