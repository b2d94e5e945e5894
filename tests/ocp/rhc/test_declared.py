"""Tests of ocp.rhc.declared: receding-horizon stages derived from a declared OCP.

Checked against physics and closed forms: the stage's RK map against the Clohessy-Wiltshire
state transition with a held input (Clohessy & Wiltshire 1960) at fourth order; the soft
constraint as an exact penalty (Fletcher, Practical Methods of Optimization, 2nd ed., sec.
14.3: the constraint holds exactly iff the price exceeds the multiplier, else the
stationarity condition fixes the violation); the rectangle rule of the cost; where each row
is imposed; and the refusals of what the stage form cannot express.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from dynamics.cw import ClohessyWiltshire
from ocp.errors import OcpDefinitionError
from ocp.problem import OptimalControlProblem
from ocp.problems.docking.nmpc_stage import NmpcWeights, build_stage_functions, declare_problem
from ocp.rhc.declared import receding_horizon_stages
from ocp.rhc.gauss_newton import build_nlp, nlp_bounds
from tests.ocp.problems.test_nmpc import ACT, CONS, MODEL, TUMBLE, _x0

CW = ClohessyWiltshire.from_radius(6378137.0 + 500e3)


def _cw_problem() -> OptimalControlProblem:
    prob = OptimalControlProblem(CW.ode(), name="cw")
    prob.add_least_squares_term("effort", prob.u)
    return prob


def test_stage_map_is_the_cw_transition_to_fourth_order() -> None:
    """x_next = Phi(h) x + Gamma(h) u (zero-order hold) up to the RK4 error, which falls
    16x when the substeps double (global order 4)."""
    x0 = np.array([100.0, -300.0, 40.0, 0.2, -0.1, 0.05])
    u = np.array([1e-3, -2e-3, 5e-4])
    h = 300.0  # n h = 0.33 rad: a visible RK4 error
    exact = CW.propagate(x0, h, u)
    errors = []
    for n_sub in (1, 2, 4):
        st = receding_horizon_stages(_cw_problem(), 10, h, n_sub)
        errors.append(np.linalg.norm(np.asarray(st.step(x0, u, [], [])).ravel() - exact))
    assert errors[0] > 1e-4  # the test can see the error
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert coarse / fine == pytest.approx(16.0, rel=0.1)


def _soft_problem() -> tuple[OptimalControlProblem, ca.SX]:
    """x' = u, cost |x(h) - 2|^2 / 2, soft x <= 1 with the price a global parameter."""
    ode = ca.Function("ode", [x := ca.SX.sym("x"), u := ca.SX.sym("u"), ca.SX(0, 1)], [u],
                      ["x", "u", "p"], ["xdot"])  # fmt: skip
    del x
    prob = OptimalControlProblem(ode, name="soft")
    price = prob.parameter("price")
    prob.add_soft_path_constraint("ceiling", prob.x, ub=1.0, l1=price)
    prob.add_least_squares_terminal_term("target", prob.x - 2.0)
    return prob, price


@pytest.mark.parametrize(("price", "x_end", "violation"), [(2.0, 1.0, 0.0), (0.5, 1.5, 0.5)])
def test_soft_constraint_is_an_exact_penalty(price: float, x_end: float, violation: float) -> None:
    """min |x1 - 2|^2 / 2 + l1 s, x1 - s <= 1, s >= 0, x1 = u (h = 1): the multiplier of
    the hard constraint is 1, so l1 = 2 keeps x1 = 1 exactly and l1 = 0.5 gives the
    stationary point x1 - 2 + l1 = 0, i.e. x1 = 1.5 with the slack equal to the violation."""
    prob, _ = _soft_problem()
    st = receding_horizon_stages(prob, 1, 1.0)
    assert (st.nu, st.ns, st.soft_names, st.row_names) == (2, 1, ("ceiling",), ("ceiling",))
    lay = st.layout(1)
    solver = ca.nlpsol("s", "ipopt", build_nlp(st, lay),
                       {"print_time": False, "ipopt.print_level": 0, "ipopt.tol": 1e-12})
    lbx, ubx, lbg, ubg = nlp_bounds(st, lay)
    lbx, ubx = lay.bounds_x0(lbx, ubx, np.zeros(1))
    P = lay.join_parameters([price], np.zeros((2, 0)))
    sol = solver(x0=np.zeros(lay.nw), p=P, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    X, U = lay.split(np.asarray(sol["x"]).ravel())
    assert solver.stats()["success"]
    assert X[1, 0] == pytest.approx(x_end, abs=1e-7)
    assert U[0, 1] == pytest.approx(violation, abs=1e-7)  # the slack


def test_rows_sit_at_the_end_node_and_control_rows_at_the_node() -> None:
    """A state row uses x_{k+1} and node k+1's parameters; a control row node k's."""
    ode = ca.Function("ode", [ca.SX.sym("x"), u := ca.SX.sym("u"), ca.SX(0, 1)], [u],
                      ["x", "u", "p"], ["xdot"])  # fmt: skip
    prob = OptimalControlProblem(ode, name="rows")
    ref = prob.parameter("ref", per_node=True)
    prob.add_path_constraint("floor", prob.x - ref, lb=0.0)
    prob.add_path_constraint("throttle", prob.u - ref, ub=0.0, scale=2.0)
    prob.set_state_bounds(lb=-5.0)
    prob.add_least_squares_term("effort", prob.u)
    st = receding_horizon_stages(prob, 4, 0.5)
    x, u, p, p1 = 1.0, 0.4, 0.3, 0.7
    _, c, _, _ = st.stage(x, u, p, p1, [])
    x_next = x + 0.5 * u
    np.testing.assert_allclose(np.asarray(c).ravel(), [x_next - p1, (u - p) / 2.0, x_next])
    assert st.row_names == ("floor", "throttle", "state_bounds")
    np.testing.assert_allclose(st.c_lb, [0.0, -np.inf, -5.0])


def test_cost_is_the_rectangle_rule_of_the_integrand() -> None:
    """h * weight * |r|^2 / 2 from a least-squares term, h * weight * l from a linear one."""
    prob = _cw_problem()
    prob.add_lagrange_term("fuel", ca.sum1(prob.u), weight=3.0)
    st = receding_horizon_stages(prob, 5, 20.0)
    u = np.array([0.1, -0.2, 0.3])
    _, _, r, lin = st.stage(np.zeros(6), u, [], [], [])
    assert 0.5 * float(ca.sumsqr(r)) == pytest.approx(20.0 * 0.5 * u @ u)
    assert float(lin) == pytest.approx(20.0 * 3.0 * u.sum())


def _refused(prob: OptimalControlProblem, match: str) -> None:
    with pytest.raises(OcpDefinitionError, match=match):
        receding_horizon_stages(prob, 5, 1.0)


def test_what_the_stage_form_cannot_express_is_refused_by_name() -> None:
    prob = _cw_problem()
    prob.set_initial_state(np.zeros(6))
    _refused(prob, "takes x_0 from the measurement")
    prob = _cw_problem()
    prob.add_terminal_constraint("dock", prob.x, 0.0, 0.0)
    _refused(prob, "terminal constraint 'dock'.*add_least_squares_terminal_term")
    prob = _cw_problem()
    prob.add_lagrange_term("energy", ca.sumsqr(prob.u))
    _refused(prob, "'energy' is neither a least-squares term nor linear")
    prob = _cw_problem()
    prob.add_mayer_term("miss", ca.sumsqr(prob.x))
    _refused(prob, "Mayer term 'miss'")
    prob = _cw_problem()
    prob.add_least_squares_term("clock", prob.t * prob.u)
    _refused(prob, "'clock' depends on the time t")
    prob = _cw_problem()
    prob.set_free_horizon(10.0, 100.0)
    prob.add_minimum_time()
    _refused(prob, "minimum-time term")
    with pytest.raises(OcpDefinitionError, match="sample_time_s"):
        receding_horizon_stages(_cw_problem(), 5, math.nan)
    with pytest.raises(OcpDefinitionError, match="exactly one finite bound"):
        _cw_problem().add_soft_path_constraint("band", _cw_problem().x[0], -1.0, 1.0, l1=1.0)


def test_docking_nmpc_is_a_declared_problem() -> None:
    """The docking NMPC's stage comes from its OptimalControlProblem: soft keep-out and cone
    with one slack each (u = [F, tau, s_ko, s_cone]), rows named after the groups, and a
    keep-out row violated 2 m from the target that its slack restores one for one."""
    prob = declare_problem(MODEL, ACT, CONS, 0.05)
    assert [s.name for s in prob.soft_constraints] == ["keep_out", "approach_cone"]
    sf = build_stage_functions(MODEL, ACT, CONS, 10, 1.0, 2, 4, 0.05)
    assert sf.row_names == ("keep_out", "approach_cone") and sf.nu == 8
    x = _x0((0.0, -2.0, 0.0))[:13]
    p = np.concatenate([[1.0, 0.0, 0.0, 0.0], TUMBLE, [7.0, 0.0, 1.0, 0.0]])
    w = NmpcWeights().vector()
    u = np.zeros(8)
    c0 = float(sf.stage(x, u, p, p, w)[1][0])
    u[6] = 0.25
    c1 = float(sf.stage(x, u, p, p, w)[1][0])
    assert c0 < 0.0 and c1 - c0 == pytest.approx(0.25)


def test_the_same_declaration_transcribes_one_shot() -> None:
    """A soft constraint and a least-squares term through the one-shot engine: with a price
    above the multiplier the state stays at its ceiling on the constrained nodes 0 .. N-1
    (the exact penalty), and the least-squares term's cost is its integrand's."""
    from ocp.multiple_shooting import MultipleShooting

    ode = ca.Function("ode", [ca.SX.sym("x"), u := ca.SX.sym("u"), ca.SX(0, 1)], [u],
                      ["x", "u", "p"], ["xdot"])  # fmt: skip
    prob = OptimalControlProblem(ode, name="one_shot")
    prob.set_horizon(10.0)
    prob.set_initial_state([0.0])
    prob.set_control_bounds(-1.0, 1.0)
    prob.add_soft_path_constraint("ceiling", prob.x, ub=1.0, l1=5.0, l2=1.0)
    prob.add_least_squares_term("track", prob.x - 2.0)
    res = MultipleShooting(N=20).transcribe(prob).solve()
    assert res.success
    assert res.X[:-1, 0].max() == pytest.approx(1.0, abs=1e-6)
    assert abs(res.cost_terms["ceiling_l1"]) < 1e-5
    assert res.cost_terms["track"] > 0.5 * 1.0**2 * 9.0  # x <= 1 for t <= 9.5 s: |x - 2| >= 1
