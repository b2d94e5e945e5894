"""Multi-phase OCPs (ocp.phases) against closed-form optima.

* Minimum energy of the double integrator ``x'' = u`` through a waypoint at a fixed time:
  among all functions with square-integrable second derivative that interpolate the data
  and the end slopes, the clamped cubic spline minimises ``int (x'')^2 dt`` (Holladay's
  theorem; de Boor, *A Practical Guide to Splines*, rev. ed. 2001, ch. V), so the optimum
  is the piecewise cubic with position, velocity and acceleration continuous at the
  waypoint (the velocity is free there, so its costate is continuous).
* CW transfer, fixed-time hold, CW transfer: every junction state is fixed, so the cost
  is the sum of the two Gramian minimum-energy costs ``d^T W(T)^-1 d`` (Bryson & Ho,
  *Applied Optimal Control* 1975, sec. 5.2; ``dynamics.cw``) and the hold on the V-bar
  (an equilibrium of CW) costs nothing.
* Minimum time of the double integrator with ``|u| <= 1`` from ``(x0, v0)`` to rest at the
  origin: bang-bang, ``u = -1`` for ``t_s = v0 + sqrt(x0 + v0^2 / 2)``, then ``u = +1`` for
  ``sqrt(x0 + v0^2 / 2)`` (Kirk, *Optimal Control Theory* 1970, sec. 5.3); posed as two
  phases of free durations, one per arc.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from ocp_cases import STATE_SCALE, X0, XF
from scipy.interpolate import CubicSpline

from dynamics.cw import ClohessyWiltshire
from ocp import DirectCollocation, MultipleShooting, OcpDefinitionError, OptimalControlProblem
from ocp.phases import Link, MultiPhaseProblem, Phase


def _double_integrator() -> ca.Function:
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    return ca.Function("di", [x, u, ca.SX(0, 1)], [ca.vertcat(x[1], u)],
                       ["x", "u", "p"], ["xdot"])  # fmt: skip


def _energy_phase(T: float, name: str) -> OptimalControlProblem:
    prob = OptimalControlProblem(_double_integrator(), name=name)
    prob.set_horizon(T)
    prob.add_lagrange_term("energy", ca.sumsqr(prob.u))
    return prob


def _spline_cost(s: CubicSpline) -> float:
    """``int (s'')^2 dt`` exactly: ``s''`` is linear on each piece."""
    a = s(s.x[:-1], 2)
    b = s(s.x[1:], 2)
    return float(np.sum(np.diff(s.x) * (a * a + a * b + b * b) / 3.0))


T1, T2, X_WP = 1.0, 1.5, 2.0  # s, s, m
START, END = np.array([0.0, 1.0]), np.array([1.0, -0.5])  # (m, m/s)


def _waypoint_problem(n1: int, n2: int) -> MultiPhaseProblem:
    p1 = _energy_phase(T1, "to_waypoint")
    p1.set_initial_state(START)
    p1.add_terminal_constraint("waypoint", p1.x[0], X_WP, X_WP)
    p2 = _energy_phase(T2, "from_waypoint")
    p2.add_terminal_constraint("arrive", p2.x - END, 0.0, 0.0)
    return MultiPhaseProblem([Phase(p1, MultipleShooting(n1), "a"),
                              Phase(p2, DirectCollocation(n2, degree=3), "b")])  # fmt: skip


def test_waypoint_min_energy_is_the_clamped_cubic_spline() -> None:
    """Cost -> the spline's ``int (x'')^2``, from above, error O(h^2) (ratio 4 when every
    grid halves: piecewise-constant controls); the node states lie on the spline; the
    junction is continuous and at the waypoint. Measured: relative errors 1.68e-3 and
    4.20e-4 (ratio 4.005), 1 IPOPT iteration (a convex QP), build 0.10-0.17 s."""
    s = CubicSpline([0.0, T1, T1 + T2], [START[0], X_WP, END[0]],
                    bc_type=((1, START[1]), (1, END[1])))  # fmt: skip
    J_star = _spline_cost(s)
    errors = []
    for n1, n2 in ((20, 30), (40, 60)):
        res = _waypoint_problem(n1, n2).transcribe().solve()
        assert res.success
        assert res.link_violations["continuity_0_1"] < 1e-9
        assert abs(res.phase("a").X[-1, 0] - X_WP) < 1e-9
        np.testing.assert_allclose(res.phase(0).X[-1], res.phase(1).X[0], atol=1e-9)
        np.testing.assert_allclose(res.cost, sum(r.cost for r in res.phases), rtol=1e-12)
        errors.append((res.cost - J_star) / J_star)
        # node states on the spline (O(h^2) from the piecewise-constant control)
        np.testing.assert_allclose(res.X[:, 0], s(res.t), atol=5e-3 * (20 / n1) ** 2)
        np.testing.assert_allclose(res.X[:, 1], s(res.t, 1), atol=2e-2 * (20 / n1) ** 2)
    assert all(e > 0.0 for e in errors), "a restricted control set cannot beat the optimum"
    assert errors[0] < 3e-3
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.05)


def test_cw_transfer_hold_transfer_is_two_gramian_transfers(cw: ClohessyWiltshire) -> None:
    """Each transfer phase's cost equals its own ``d^T W^-1 d`` to O(h^2) (relative error
    in (0, 1e-3]); the hold phase's control and cost are zero; the total is their sum.
    Measured: relative errors 3.1e-4 and 4.0e-4, 2 IPOPT iterations."""
    hold = np.array([0.0, -500.0, 0.0, 0.0, 0.0, 0.0])
    Ta, Th, Tb = 1500.0, 600.0, 1200.0
    Ja = cw.min_energy_transfer(X0, hold, Ta).cost
    Jb = cw.min_energy_transfer(hold, XF, Tb).cost

    def leg(T: float, name: str) -> OptimalControlProblem:
        prob = OptimalControlProblem(cw.ode(), state_names=cw.state_names, name=name)
        prob.set_horizon(T)
        prob.add_lagrange_term("energy", ca.sumsqr(prob.u))
        prob.set_scaling(states=STATE_SCALE, controls=1e-3, cost=Ja)
        return prob

    a, h, b = leg(Ta, "approach"), leg(Th, "hold"), leg(Tb, "final")
    a.set_initial_state(X0)
    a.add_terminal_constraint("at_hold", a.x - hold, 0.0, 0.0, scale=STATE_SCALE)
    h.add_path_constraint("hold_point", h.x[0:3] - hold[0:3], 0.0, 0.0, scale=1000.0)
    b.add_terminal_constraint("rendezvous", b.x - XF, 0.0, 0.0, scale=STATE_SCALE)
    mp = MultiPhaseProblem([Phase(a, MultipleShooting(60, n_substeps=2), "approach"),
                            Phase(h, MultipleShooting(4), "hold"),
                            Phase(b, MultipleShooting(50, n_substeps=2), "final")])  # fmt: skip
    res = mp.transcribe().solve()
    assert res.success
    ea = (res.phase("approach").cost - Ja) / Ja
    eb = (res.phase("final").cost - Jb) / Jb
    assert 0.0 < ea <= 1e-3 and 0.0 < eb <= 1e-3, (ea, eb)
    assert np.max(np.abs(res.phase("hold").U)) < 1e-9
    np.testing.assert_allclose(res.phase("hold").X, np.repeat(hold[None], 5, 0), atol=1e-6)
    assert res.cost == pytest.approx(sum(r.cost for r in res.phases), rel=1e-12)
    assert res.T == pytest.approx(Ta + Th + Tb)
    assert max(res.violations.values()) < 1e-6


@pytest.mark.parametrize("x0, v0", [(1.0, 0.0), (1.0, 0.5)])
def test_min_time_phases_end_at_the_bang_bang_switch(x0: float, v0: float) -> None:
    """Two free-duration phases, ``u in [-1, 0]`` then ``[0, 1]``, minimum total time:
    each phase lasts exactly its analytic arc (piecewise-constant controls and RK4
    represent the bang-bang arcs exactly, so only the solver tolerance remains)."""
    ts = v0 + math.sqrt(x0 + v0**2 / 2.0)
    t2 = math.sqrt(x0 + v0**2 / 2.0)

    def arc(lb: float, ub: float, name: str) -> OptimalControlProblem:
        prob = OptimalControlProblem(_double_integrator(), name=name)
        prob.set_free_horizon(0.05, 5.0, 1.0)
        prob.set_control_bounds(lb, ub)
        prob.add_minimum_time()
        return prob

    p1, p2 = arc(-1.0, 0.0, "brake"), arc(0.0, 1.0, "return")
    p1.set_initial_state([x0, v0])
    p2.add_terminal_constraint("at_rest", p2.x, 0.0, 0.0)
    mp = MultiPhaseProblem([Phase(p1, MultipleShooting(10), "brake"),
                            Phase(p2, MultipleShooting(12), "return")])  # fmt: skip
    res = mp.transcribe().solve()
    assert res.success
    np.testing.assert_allclose(res.durations, [ts, t2], rtol=1e-6)
    assert res.cost == pytest.approx(ts + t2, rel=1e-6)
    np.testing.assert_allclose(res.phase("brake").U, -1.0, atol=1e-6)
    np.testing.assert_allclose(res.phase("return").U, 1.0, atol=1e-6)
    # the concatenated trajectory on the global time axis: the switch at t_s
    mid = res.sample([0.5 * ts, ts + 0.5 * t2])
    np.testing.assert_allclose(mid.controls.reshape(-1), [-1.0, 1.0], atol=1e-6)
    xs = x0 + v0 * ts - ts**2 / 2.0
    np.testing.assert_allclose(res.sample(ts).states[0], [xs, v0 - ts], atol=1e-6)


def test_jump_link_and_parameters_per_phase() -> None:
    """A velocity jump between phases (an impulse ``dv``), per-phase parameters: the state
    after the junction is the state before plus ``dv``; minimum energy with the impulse
    doing part of the work costs what the spline through the shifted data costs
    (measured: 5.6e-4 above it at N = 40 per phase)."""
    dv = 0.8
    p1 = _energy_phase(T1, "before")
    x_start = p1.parameter("x_start", 2)
    p1.set_initial_state(x_start)
    p1.add_terminal_constraint("waypoint", p1.x[0], X_WP, X_WP)
    p2 = _energy_phase(T2, "after")
    p2.add_terminal_constraint("arrive", p2.x - END, 0.0, 0.0)
    links = [Link.continuity(0, 1, (2, 2), indices=[0]),
             Link.jump(0, 1, [dv], [1], (2, 2), name="impulse")]  # fmt: skip
    mp = MultiPhaseProblem([Phase(p1, MultipleShooting(40), "a"),
                            Phase(p2, MultipleShooting(40), "b")], links)  # fmt: skip
    res = mp.transcribe().solve(parameters={"a": {"x_start": START}})
    assert res.success
    xa, xb = res.phase("a").X[-1], res.phase("b").X[0]
    assert xb[1] - xa[1] == pytest.approx(dv, abs=1e-9)
    assert xb[0] == pytest.approx(xa[0], abs=1e-9)
    assert res.link_violations["impulse"] < 1e-9
    # y(t) = x(t) - dv (t - T1)_+ has y'' = x'' and no jump: the clamped spline of the
    # shifted data is the optimum
    shift = CubicSpline([0.0, T1, T1 + T2], [START[0], X_WP, END[0] - dv * T2],
                        bc_type=((1, START[1]), (1, END[1] - dv)))  # fmt: skip
    J_star = _spline_cost(shift)
    assert 0.0 < (res.cost - J_star) / J_star < 2e-3
    with pytest.raises(OcpDefinitionError, match="unknown phase"):
        mp.transcribe().solve(parameters={"c": {}})


def test_declaration_errors_name_the_fix() -> None:
    p1, p2 = _energy_phase(1.0, "one"), _energy_phase(1.0, "two")
    a, b = Phase(p1, MultipleShooting(4), "a"), Phase(p2, MultipleShooting(4), "b")
    with pytest.raises(OcpDefinitionError, match="unique"):
        MultiPhaseProblem([a, Phase(p2, MultipleShooting(4), "a")])
    with pytest.raises(OcpDefinitionError, match="different indices"):
        MultiPhaseProblem([a, b], [Link.continuity(0, 0, (2, 2))])
    with pytest.raises(OcpDefinitionError, match="sizes"):
        MultiPhaseProblem([a, b], [Link.continuity(0, 1, (3, 3))])
    with pytest.raises(OcpDefinitionError, match="give indices="):
        Link.continuity(0, 1, (2, 3))
    with pytest.raises(OcpDefinitionError, match="no phase named"):
        MultiPhaseProblem([a, b]).index("c")
    with pytest.raises(OcpDefinitionError, match="multi-phase NLP"):
        MultiPhaseProblem([a, b]).transcribe().phases[0].solve()
