"""Declaration checks: bad horizons, N, sizes, names and symbol use fail with named errors."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from ocp_cases import double_integrator

from ocp.collocation import DirectCollocation
from ocp.errors import OcpDefinitionError
from ocp.multiple_shooting import MultipleShooting
from ocp.problem import OptimalControlProblem


def _prob() -> OptimalControlProblem:
    prob = OptimalControlProblem(double_integrator())
    prob.set_horizon(1.0)
    prob.set_initial_state([0.0, 0.0])
    return prob


@pytest.mark.parametrize("N", [0, -3, 2.5, True, "10"])
def test_invalid_number_of_intervals(N: object) -> None:
    """N must be an integer >= 1 for every transcription."""
    with pytest.raises(OcpDefinitionError, match="N = .* must be an integer >= 1"):
        MultipleShooting(N=N)  # type: ignore[arg-type]
    with pytest.raises(OcpDefinitionError, match="must be an integer >= 1"):
        DirectCollocation(N=N)  # type: ignore[arg-type]


@pytest.mark.parametrize("T", [0.0, -5.0, float("nan"), float("inf")])
def test_non_positive_horizon(T: float) -> None:
    """A fixed horizon must be finite and > 0; a free one needs 0 < lb <= ub < inf."""
    prob = OptimalControlProblem(double_integrator())
    with pytest.raises(OcpDefinitionError, match="horizon T = .* must be a finite number > 0"):
        prob.set_horizon(T)
    with pytest.raises(OcpDefinitionError, match="free horizon bounds"):
        prob.set_free_horizon(T, 10.0)
    with pytest.raises(ValueError):  # the builtin base is catchable too
        prob.set_horizon(T)


def test_transcription_options_checked() -> None:
    """Collocation degree 1..5, scheme names, RK substeps and method are validated."""
    with pytest.raises(OcpDefinitionError, match="degree"):
        DirectCollocation(N=5, degree=6)
    with pytest.raises(OcpDefinitionError, match="degree"):
        DirectCollocation(N=5, degree=0)
    with pytest.raises(OcpDefinitionError, match="'legendre' or 'radau'"):
        DirectCollocation(N=5, scheme="lobatto")
    with pytest.raises(OcpDefinitionError, match="n_substeps"):
        MultipleShooting(N=5, n_substeps=0)
    with pytest.raises(OcpDefinitionError, match="unknown Runge-Kutta method"):
        MultipleShooting(N=5, method="rk7")


def test_ode_contract_enforced() -> None:
    """The ODE must be ode(x, u, p) -> xdot with those names."""
    x = ca.SX.sym("x", 2)
    bad = ca.Function("f", [x], [x], ["state"], ["rate"])
    with pytest.raises(OcpDefinitionError, match=r"inputs \('x', 'u', 'p'\)"):
        OptimalControlProblem(bad)
    with pytest.raises(OcpDefinitionError, match="casadi.Function"):
        OptimalControlProblem(lambda x: x)  # type: ignore[arg-type]


def test_names_sizes_and_symbols_checked() -> None:
    """Duplicate/reserved names, wrong sizes, forbidden symbols are rejected by name."""
    prob = _prob()
    prob.add_path_constraint("speed", prob.x[1], ub=1.0)
    with pytest.raises(OcpDefinitionError, match="already used"):
        prob.add_path_constraint("speed", prob.x[1], ub=2.0)
    with pytest.raises(OcpDefinitionError, match="reserved"):
        prob.add_path_constraint("dynamics", prob.x[0], ub=2.0)
    with pytest.raises(OcpDefinitionError, match="identifier"):
        prob.add_lagrange_term("my cost", prob.u[0] ** 2)
    with pytest.raises(OcpDefinitionError, match=r"terminal constraint 'final_u' depends"):
        prob.add_terminal_constraint("final_u", prob.u, 0.0, 0.0)
    stray = ca.SX.sym("stray")
    with pytest.raises(OcpDefinitionError, match="stray"):
        prob.add_lagrange_term("bad", stray * prob.u[0])
    with pytest.raises(OcpDefinitionError, match="must be scalar"):
        prob.add_mayer_term("miss", prob.x)
    with pytest.raises(OcpDefinitionError, match="expected 2 values"):
        prob.set_initial_state([0.0, 0.0, 0.0])
    with pytest.raises(OcpDefinitionError, match="lower bound exceeds upper bound"):
        prob.set_control_bounds(1.0, -1.0)
    with pytest.raises(OcpDefinitionError, match="give lb and/or ub"):
        prob.add_path_constraint("nothing", prob.x[0])
    with pytest.raises(OcpDefinitionError, match="free horizon"):
        prob.add_minimum_time()
        MultipleShooting(N=4).transcribe(prob)


def test_function_constraints_are_called_by_input_name() -> None:
    """A casadi.Function (inputs named after problem symbols) works like an expression."""
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 1)
    speed = ca.Function("speed", [u, x], [x[1] + 0 * u], ["u", "x"], ["v"])
    prob = _prob()
    prob.add_path_constraint("speed_limit", speed, ub=0.5)
    prob.add_terminal_constraint("goal", prob.x - ca.DM([0.3, 0.0]), 0.0, 0.0)
    prob.add_lagrange_term("energy", prob.u[0] ** 2)
    res = MultipleShooting(N=10).transcribe(prob).solve()
    assert res.success
    assert np.max(res.X[:, 1]) <= 0.5 + 1e-7
    with pytest.raises(OcpDefinitionError, match="not one of"):
        prob.add_path_constraint("bad", ca.Function("f", [x], [x], ["state"], ["o"]), ub=1.0)


def test_parameter_values_checked_at_solve() -> None:
    """Missing, unknown and mis-shaped parameter values are rejected by name."""
    prob = _prob()
    goal = prob.parameter("goal", 2)
    ref = prob.parameter("ref", 1, per_node=True, default=0.0)
    prob.add_terminal_constraint("reach", prob.x - goal, 0.0, 0.0)
    prob.add_lagrange_term("track", (prob.x[0] - ref) ** 2 + prob.u[0] ** 2)
    nlp = MultipleShooting(N=4).transcribe(prob)
    with pytest.raises(OcpDefinitionError, match="parameter 'goal' has no value"):
        nlp.solve()
    with pytest.raises(OcpDefinitionError, match=r"unknown parameter\(s\) \['gaol'\]"):
        nlp.solve({"goal": [1.0, 0.0], "gaol": 1.0})
    with pytest.raises(OcpDefinitionError, match=r"expected shape \(5, 1\)"):
        nlp.solve({"goal": [1.0, 0.0], "ref": np.zeros((3, 1))})
    res = nlp.solve({"goal": [1.0, 0.0], "ref": np.linspace(0.0, 1.0, 5).reshape(5, 1)})
    assert res.success


def test_incomplete_problem_rejected_at_transcription() -> None:
    """No horizon (or an unfed ODE parameter) is reported with the call that fixes it."""
    prob = OptimalControlProblem(double_integrator())
    with pytest.raises(OcpDefinitionError, match=r"prob.set_horizon\(T\)"):
        MultipleShooting(N=4).transcribe(prob)
    x = ca.SX.sym("x", 1)
    u = ca.SX.sym("u", 1)
    k = ca.SX.sym("p", 1)
    decay = ca.Function("decay", [x, u, k], [-k * x + u], ["x", "u", "p"], ["xdot"])
    prob2 = OptimalControlProblem(decay)
    prob2.set_horizon(1.0)
    with pytest.raises(OcpDefinitionError, match="set_ode_parameter"):
        MultipleShooting(N=4).transcribe(prob2)


def test_ode_parameter_fed_from_a_problem_parameter() -> None:
    """The ODE's p comes from a declared parameter: x' = -k x with u = 0 gives x0 e^{-kT}.

    RK4 (4 substeps of 0.05 s) and Radau d = 3 (order 5 at the nodes, k h <= 0.3) are
    accurate to a few 1e-7 relative here; sample() follows the same law between nodes.
    k changes between solves without rebuilding.
    """
    x = ca.SX.sym("x", 1)
    u = ca.SX.sym("u", 1)
    k = ca.SX.sym("p", 1)
    decay = ca.Function("decay", [x, u, k], [-k * x + u], ["x", "u", "p"], ["xdot"])
    for tr in (MultipleShooting(N=10), DirectCollocation(N=10, degree=3)):
        prob = OptimalControlProblem(decay)
        prob.set_horizon(2.0)
        rate = prob.parameter("rate", 1)
        prob.set_ode_parameter(rate)
        prob.set_initial_state([3.0])
        prob.set_control_bounds(0.0, 0.0)
        nlp = tr.transcribe(prob)
        for kv in (0.5, 1.5):
            res = nlp.solve({"rate": kv})
            t = np.linspace(0.0, 2.0, 9)
            np.testing.assert_allclose(res.sample(t).states[:, 0], 3.0 * np.exp(-kv * t), rtol=1e-5)


def test_adopt_moves_a_declaration_onto_a_refined_model() -> None:
    """``adopt`` (ocp.problem): a double integrator's terms (least-squares tracking of a
    parameter goal, a soft speed limit, a terminal term) on a triple integrator whose
    acceleration is a state (the jerk is the control): every adopted expression equals the
    original at the mapped arguments ``x_old = x[:2]``, ``u_old = x[2]``; the parameters and
    the slack are the same symbols in the same order; names may not clash; a terminal term
    may not come to depend on the control."""
    x2, u1 = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    old = OptimalControlProblem(ca.Function("di", [x2, u1, ca.SX(0, 1)],
                                            [ca.vertcat(x2[1], u1)], ["x", "u", "p"], ["xdot"]))
    goal = old.parameter("goal", 1)
    old.add_least_squares_term("track", ca.vertcat(old.x[0] - goal, 0.1 * old.u))
    old.add_soft_path_constraint("speed", old.x[1], ub=2.0, l1=10.0, l2=1.0)
    old.add_least_squares_terminal_term("end", old.x - ca.vertcat(goal, 0.0))
    x3, j = ca.SX.sym("x", 3), ca.SX.sym("u", 1)
    new = OptimalControlProblem(ca.Function("ti", [x3, j, ca.SX(0, 1)],
                                            [ca.vertcat(x3[1], x3[2], j)], ["x", "u", "p"],
                                            ["xdot"]))  # fmt: skip
    new.adopt(old, new.x[:2], new.x[2])
    assert [p.name for p in new.parameters] == ["goal"] and new.parameters[0].symbol is goal
    assert new.aux_names == old.aux_names and new.soft_constraints == old.soft_constraints
    rng = np.random.default_rng(1)
    xv, jv, g, s = rng.normal(size=3), rng.normal(size=1), rng.normal(size=1), rng.random(1)
    for a, b in zip(old.costs, new.costs, strict=True):
        assert a.name == b.name and a.kind is b.kind and a.weight == b.weight
        fa = ca.Function("a", [old.x, old.u, goal, old.aux], [a.expr])
        fb = ca.Function("b", [new.x, new.u, goal, new.aux], [b.expr])
        assert float(fa(xv[:2], xv[2], g, s)) == pytest.approx(float(fb(xv, jv, g, s)), rel=1e-14)
    (ca_, cb), = zip(old.constraints, new.constraints, strict=True)
    fa = ca.Function("a", [old.x, old.aux], [ca_.expr])
    fb = ca.Function("b", [new.x, new.aux], [cb.expr])
    assert float(fa(xv[:2], s)) == pytest.approx(float(fb(xv, s)), rel=1e-14)
    assert np.array_equal(ca_.ub, cb.ub)
    with pytest.raises(OcpDefinitionError, match=r"adopt: \['end', 'goal'"):
        new.adopt(old, new.x[:2], new.x[2])
    other = OptimalControlProblem(new.ode)
    with pytest.raises(OcpDefinitionError, match="adopted cost term 'end'"):
        other.adopt(old, ca.vertcat(other.x[0], other.u), other.x[2])
    assert not other.parameters and not other.costs and other.n_aux == 0  # nothing taken
    with pytest.raises(OcpDefinitionError, match="need 2 / 1 entries"):
        OptimalControlProblem(new.ode).adopt(old, other.x, other.x[2])
