"""Shared problem data for the OCP tests (imported by the test modules).

A LEO Clohessy-Wiltshire rendezvous case.

The case (equations.md §4): target in a circular LEO orbit, n = 0.0011 rad/s (period
5712 s); the chaser starts 1.5 km behind, 100 m above and 50 m out of plane at rest in LVLH
and must reach a hold point 100 m behind the target at rest in T = 2400 s (0.42 orbit,
n T = 2.64 rad, away from the singular two-impulse times n T = pi, 2 pi).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from dynamics.cw import ClohessyWiltshire
from ocp.problem import OptimalControlProblem

N_MEAN_MOTION = 0.0011  # rad/s
X0 = np.array([100.0, -1500.0, 50.0, 0.0, 0.0, 0.0])  # m, m/s (LVLH)
XF = np.array([0.0, -100.0, 0.0, 0.0, 0.0, 0.0])
T_TRANSFER = 2400.0  # s
STATE_SCALE = np.array([1000.0, 1000.0, 1000.0, 1.0, 1.0, 1.0])


def min_energy_problem(cw: ClohessyWiltshire, J_nominal: float) -> OptimalControlProblem:
    """J = int u^T u dt, x(0) = x0 and x(T) = xf given as parameters (fixed T)."""
    prob = OptimalControlProblem(
        cw.ode(), state_names=cw.state_names, control_names=cw.control_names, name="cw_energy"
    )
    prob.set_horizon(T_TRANSFER)
    x0 = prob.parameter("x0", 6)
    xf = prob.parameter("xf", 6)
    prob.set_initial_state(x0)
    prob.add_terminal_constraint("rendezvous", prob.x - xf, 0.0, 0.0, scale=STATE_SCALE)
    prob.add_lagrange_term("energy", ca.sumsqr(prob.u))
    prob.set_scaling(states=STATE_SCALE, controls=1e-3, cost=J_nominal)
    return prob


def certified_two_impulse_dv(cw: ClohessyWiltshire) -> float:
    """Two-impulse delta-v of the case, certified the Euclidean fuel optimum by the primer.

    Lawden's primer (Prussing, "Spacecraft Trajectory Optimization" 2010, ch. 2): with
    ``lam`` such that ``p(0) = dv1 / |dv1|`` and ``p(T) = dv2 / |dv2|``, every control
    (finite or impulsive) has ``int |u|_2 dt >= lam^T d / max_t |p(t)|``; the returned
    ``|dv1| + |dv2|`` is a lower bound of every discretisation once ``max |p| <= 1`` is
    checked (here on 4001 points; it raises otherwise).
    """
    ti = cw.two_impulse_transfer(X0, XF, T_TRANSFER)
    B = cw.B
    M = np.vstack([B.T, B.T @ cw.stm(T_TRANSFER).T])
    rhs = np.concatenate([ti.dv2 / np.linalg.norm(ti.dv2), ti.dv1 / np.linalg.norm(ti.dv1)])
    lam = np.linalg.solve(M, rhs)
    t = np.linspace(0.0, T_TRANSFER, 4001)
    p_max = max(np.linalg.norm(B.T @ cw.stm(T_TRANSFER - ti_).T @ lam) for ti_ in t)
    if p_max > 1.0 + 1e-9:
        raise AssertionError(f"two-impulse transfer not certified optimal: max |p| = {p_max}")
    d = XF - cw.stm(T_TRANSFER) @ X0
    np.testing.assert_allclose(lam @ d, ti.total_dv, rtol=1e-9)
    return float(ti.total_dv)


def double_integrator() -> ca.Function:
    """x = (position, velocity), u = acceleration: the textbook minimum-time example."""
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 1)
    p = ca.SX.sym("p", 0)
    return ca.Function("double_integrator", [x, u, p], [ca.vertcat(x[1], u)],
                       ["x", "u", "p"], ["xdot"])  # fmt: skip


def min_fuel_problem(
    cw: ClohessyWiltshire, u_max: float, norm: str
) -> OptimalControlProblem:
    """Minimum fuel x0 -> xf in T with |u_i| <= u_max [m/s^2] per axis.

    ``x0`` and ``xf`` are parameters (defaults: the test case's X0, XF).

    ``norm = 'l2'``: J = int |u|_2 dt (the Euclidean delta-v, the definition used by the
    two-impulse total |dv1| + |dv2|), as a slack s >= |u|_2 written u^T u <= s^2, s >= 0.
    ``norm = 'l1'``: J = int sum_i |u_i| dt (per-axis delta-v, e.g. body-fixed thruster
    pairs), as slacks -s <= u <= s.
    """
    prob = OptimalControlProblem(
        cw.ode(), state_names=cw.state_names, control_names=cw.control_names, name="cw_fuel"
    )
    prob.set_horizon(T_TRANSFER)
    x0 = prob.parameter("x0", 6, default=X0)
    xf = prob.parameter("xf", 6, default=XF)
    prob.set_initial_state(x0)
    prob.add_terminal_constraint("rendezvous", prob.x - xf, 0.0, 0.0, scale=STATE_SCALE)
    prob.set_control_bounds(-u_max, u_max)
    if norm == "l1":
        s = prob.auxiliary_control("s", 3, lb=0.0, ub=u_max)
        prob.add_path_constraint("slack_pos", prob.u - s, ub=0.0, scale=u_max)
        prob.add_path_constraint("slack_neg", -prob.u - s, ub=0.0, scale=u_max)
        prob.add_lagrange_term("fuel", ca.sum1(s))
    elif norm == "l2":
        s = prob.auxiliary_control("s", 1, lb=0.0, ub=np.sqrt(3.0) * u_max)
        prob.add_path_constraint("thrust_cone", (ca.sumsqr(prob.u) - s**2) / u_max**2, ub=0.0)
        prob.add_lagrange_term("fuel", s)
    else:
        raise ValueError(norm)
    prob.set_scaling(states=STATE_SCALE, controls=u_max, aux=u_max, cost=1.0)
    return prob
