"""Non-uniform meshes by time warp (ocp.mesh) and CVODES-driven mesh refinement (ocp.refinement).

Physics checked: a double integrator with piecewise-constant control has a quadratic state
on each interval, which RK4 integrates exactly, so on ANY mesh the warped NLP's nodes equal
the exact flow (CVODES defect at its own 1e-10 tolerance) and its control energy is
``sum u_k^2 h_k`` with the mesh's own widths; ``int_0^T t dt = T^2 / 2`` through the
warped explicit time. The Van der Pol problem (CasADi's ``direct_multiple_shooting.py``
example, ``|u| <= 1``) refined from 10 intervals reaches the objective of a uniform
800-interval, 4-substep reference.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from ocp import DirectCollocation, MultipleShooting, OptimalControlProblem
from ocp.errors import OcpDefinitionError
from ocp.mesh import Mesh, warp_time
from ocp.problems._common import default_solver
from ocp.refinement import RefinementOptions, interval_defects, refine_mesh


def _double_integrator() -> OptimalControlProblem:
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u")
    ode = ca.Function("di", [x, u, ca.SX(0, 1)], [ca.vertcat(x[1], u)], ["x", "u", "p"],
                      ["xdot"])  # fmt: skip
    prob = OptimalControlProblem(ode, name="di")
    prob.set_horizon(2.0)
    prob.set_initial_state([0.0, 0.0])
    prob.add_terminal_constraint("target", prob.x - ca.DM([1.0, 0.0]), 0.0, 0.0)
    prob.add_lagrange_term("energy", prob.u**2)
    prob.add_lagrange_term("time_integral", prob.t, weight=1e-3)
    prob.add_least_squares_term("ls", prob.u, weight=1e-2)  # 1e-2 int u^2 / 2 dt
    return prob


def _vdp() -> OptimalControlProblem:
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u")
    xdot = ca.vertcat((1 - x[1] ** 2) * x[0] - x[1] + u, x[0])
    ode = ca.Function("vdp", [x, u, ca.SX(0, 1)], [xdot], ["x", "u", "p"], ["xdot"])
    prob = OptimalControlProblem(ode, name="vdp")
    prob.set_horizon(10.0)
    prob.set_initial_state([0.0, 1.0])
    prob.set_control_bounds(-1.0, 1.0)
    prob.add_lagrange_term("l", ca.sumsqr(prob.x) + ca.sumsqr(prob.u))
    return prob


def test_warped_problem_on_a_non_uniform_mesh_is_the_exact_discretisation() -> None:
    mesh = Mesh(np.array([0.0, 0.05, 0.1, 0.3, 0.35, 0.6, 0.9, 1.0]))
    prob = _double_integrator()
    warp_time(prob)
    nlp = MultipleShooting(mesh.N, n_substeps=1).transcribe(prob, default_solver(),
                                                            build="stages")  # fmt: skip
    res = nlp.solve(mesh.warp_parameters())
    assert res.success
    assert np.max(interval_defects(res)) < 1e-8  # RK4 exact on quadratics: CVODES 1e-10 tol
    h = mesh.widths * 2.0
    assert res.cost_terms["energy"] == pytest.approx(float(np.sum(res.U[:, 0] ** 2 * h)),
                                                     rel=1e-12)  # fmt: skip
    assert res.cost_terms["time_integral"] == pytest.approx(1e-3 * 2.0**2 / 2, rel=1e-12)
    assert res.cost_terms["ls"] == pytest.approx(0.5e-2 * float(np.sum(res.U[:, 0] ** 2 * h)),
                                                 rel=1e-12)  # fmt: skip
    # the warped least-squares residual still squares to the warped integrand
    ls = next(c for c in prob.costs if c.name == "ls")
    if getattr(ls, "residual", None) is not None:
        diff = ca.simplify(0.5 * ca.sumsqr(ls.residual) - ls.expr)
        f = ca.Function("d", [prob.u, prob.p], [diff])
        assert abs(float(f(0.7, np.full(prob.p.numel(), 1.3)))) < 1e-12
    # the same flow at the physical node times: x(t_k) by the exact update per interval
    x = np.zeros(2)
    for k in range(mesh.N):
        uk = res.U[k, 0]
        x = np.array([x[0] + h[k] * x[1] + 0.5 * h[k] ** 2 * uk, x[1] + h[k] * uk])
        np.testing.assert_allclose(res.X[k + 1], x, atol=1e-12)


def test_warp_on_a_uniform_mesh_changes_nothing() -> None:
    plain = MultipleShooting(12).transcribe(_vdp(), default_solver(), build="stages").solve()
    prob = _vdp()
    warp_time(prob)
    warped = MultipleShooting(12).transcribe(prob, default_solver(), build="stages").solve(
        Mesh.uniform(12).warp_parameters())  # fmt: skip
    assert warped.cost == pytest.approx(plain.cost, rel=1e-9)
    np.testing.assert_allclose(warped.U, plain.U, atol=1e-7)
    with pytest.raises(OcpDefinitionError, match="already time-warped"):
        warp_time(prob)


@pytest.fixture(scope="module")
def vdp_reference() -> float:
    fine = MultipleShooting(800, n_substeps=4).transcribe(_vdp(), default_solver(),
                                                          build="stages").solve()  # fmt: skip
    return fine.cost


def test_h_refinement_reaches_the_fine_reference(vdp_reference: float) -> None:
    tr = MultipleShooting(10, n_substeps=1)
    start = tr.transcribe(_vdp(), default_solver(), build="stages").solve()
    opts = RefinementOptions(defect_tol=1e-6, objective_rtol=1e-4, max_iterations=8)
    sol = refine_mesh(_vdp, tr, lambda m: {}, start, options=opts)
    assert sol.converged, sol.summary()
    assert sol.history[0].N == 10 and sol.history[0].max_defect > 1e-3
    assert np.max(sol.defects) <= 1e-6
    assert not sol.mesh.is_uniform  # only the intervals over the tolerance were split
    assert sol.mesh.N < 800
    # the objective error of piecewise-constant controls is O(h): 1e-4 of the reference
    assert abs(sol.cost / vdp_reference - 1.0) < 1e-3
    assert abs(start.cost / vdp_reference - 1.0) > 5e-2
    assert "converged" in sol.summary() and len(sol.summary().splitlines()) == len(sol.history) + 2


def test_hp_refinement_raises_the_collocation_degree() -> None:
    tr = DirectCollocation(10, degree=2, scheme="radau")
    start = tr.transcribe(_vdp(), default_solver(), build="stages").solve()
    opts = RefinementOptions(defect_tol=1e-6, objective_rtol=1e-3, max_iterations=3)
    sol = refine_mesh(_vdp, tr, lambda m: {}, start, options=opts)
    assert sol.history[0].action == "degree 2 -> 3"
    assert sol.history[1].degree == 3 and sol.history[1].max_defect < sol.history[0].max_defect


def test_refinement_options_are_validated() -> None:
    with pytest.raises(OcpDefinitionError, match="defect_tol"):
        RefinementOptions(defect_tol=0.0)
    with pytest.raises(OcpDefinitionError, match="refinement strategy"):
        RefinementOptions(strategy="q")
    with pytest.raises(OcpDefinitionError, match="increase strictly"):
        Mesh(np.array([0.0, 0.5, 0.5, 1.0]))
