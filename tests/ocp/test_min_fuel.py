"""Verified optimality: CW minimum fuel against the two-impulse transfer, with proofs.

What is provable, and what each test asserts (case in ocp_cases.py: n T = 2.64 rad):

* Lower bound (duality / primer vector; Lawden 1963, Prussing in "Spacecraft Trajectory
  Optimization" 2010, ch. 2). For ANY lam in R^6 and any control u (finite or impulsive),
  int lam^T Phi(T-t) B u dt = lam^T d with d = xf - Phi(T) x0, hence
  int |u|_2 dt >= lam^T d / max_t |p(t)|_2 with the primer p(t) = B^T Phi(T-t)^T lam.
  Choosing lam so that p(0) = dv1/|dv1| and p(T) = dv2/|dv2| (the two-impulse transfer of
  dynamics.cw, an independent computation) gives lam^T d = |dv1| + |dv2| =: DV2. If also
  max_t |p(t)| <= 1 (checked here numerically on a fine grid: it is 1.0 at the ends), the
  two-impulse transfer is the global Euclidean fuel optimum and DV2 is a lower bound for
  every solution of every discretisation.
  The two-impulse solution is optimal only among impulsive solutions in general; without
  the primer check, a continuous-thrust or 3-impulse solution could be cheaper.
* Upper bound (a feasible point of the discrete problem, built from the CW closed form):
  burn only on the first and last of the N intervals, with constant accelerations a, b
  solving [Phi(T-h) Gamma(h), Gamma(h)] [a; b] = d. Its cost h(|a| + |b|) =: UB_N bounds
  the discrete optimum from above and -> DV2 as h -> 0 (finite-burn loss O(h)).
* Per-axis L1 fuel: sum_i |u_i| >= |u|_2, so the L1 optimum is >= DV2 too; it is <= the
  L1 cost of the two burns above. It is NOT bounded by the two-impulse L1 cost
  sum |dv|_1 (other directions can be cheaper per axis), and the test does not claim it.
* A smaller thrust bound shrinks the feasible set: the optimum cannot decrease.
"""

from __future__ import annotations

import numpy as np
import pytest
from ocp_cases import T_TRANSFER, X0, XF, certified_two_impulse_dv, min_fuel_problem

from dynamics.cw import ClohessyWiltshire
from ocp.multiple_shooting import MultipleShooting
from ocp.solvers import SolverConfig

U_LARGE = 0.05  # m/s^2: never active except on the burn intervals at N = 40, 80
U_SMALL = 0.002  # m/s^2: active during long arcs
#: IPOPT relaxes every inequality by bound_relax_factor (1e-8) by default; the squared cone
#: u^T u <= s^2 then lets |u| ~ 1e-4 u_max leak on coast arcs where s = 0 (0.9 % of the
#: delta-v at N = 40). With 0 the fuel reported equals int |u| dt to 3e-6.
EXACT_BOUNDS = SolverConfig.ipopt({"bound_relax_factor": 0.0})


def _two_burn_feasible(cw: ClohessyWiltshire, N: int) -> tuple[np.ndarray, np.ndarray, float]:
    h = T_TRANSFER / N
    G = cw.input_response(h)
    d = XF - cw.stm(T_TRANSFER) @ X0
    M = np.hstack([cw.stm(T_TRANSFER - h) @ G, G])
    ab = np.linalg.solve(M, d)
    return ab[:3], ab[3:], h


@pytest.fixture(scope="module")
def dv2(cw: ClohessyWiltshire) -> float:
    """Two-impulse Euclidean delta-v, after certifying its optimality by the primer."""
    return certified_two_impulse_dv(cw)


def test_euclidean_fuel_approaches_two_impulse_from_above(
    cw: ClohessyWiltshire, dv2: float
) -> None:
    """DV2 <= J_N <= UB_N, the gap shrinks ~O(h) (N = 40 -> 80), bound-active costs more.

    Measured (IPOPT, bound_relax_factor 0): J_40 = 1.26480, J_80 = 1.24047 m/s vs
    DV2 = 1.21721 m/s (gaps 3.9 %, 1.9 %; ratio 0.49), 60 / 49 iterations, 70 ms at N = 80.
    J_N equals UB_N to 2e-6: the discrete optimum is the first/last-interval two-burn
    solution, as the primer predicts (observed, not asserted). With u_max = 0.002 m/s^2:
    1.5699 m/s (50 iterations).
    """
    costs = {}
    for N in (40, 80):
        a, b, h = _two_burn_feasible(cw, N)
        assert np.all(np.abs(np.concatenate([a, b])) <= U_LARGE), "UB point must be feasible"
        ub = h * (np.linalg.norm(a) + np.linalg.norm(b))
        res = MultipleShooting(N=N, n_substeps=2).transcribe(
            min_fuel_problem(cw, U_LARGE, "l2"), EXACT_BOUNDS
        ).solve()
        assert res.success
        assert res.violations["rendezvous"] < 1e-6
        assert res.violations["thrust_cone"] < 1e-6
        # s >= |u| holds to the solver tolerance, so fuel is an honest delta-v
        dv_actual = float(np.sum(np.linalg.norm(res.U, axis=1)) * h)
        np.testing.assert_allclose(dv_actual, res.cost, rtol=1e-5)
        assert dv2 * (1 - 1e-6) <= res.cost <= ub * (1 + 1e-6), (dv2, res.cost, ub)
        costs[N] = res.cost
    gap40, gap80 = costs[40] - dv2, costs[80] - dv2
    assert 0.3 < gap80 / gap40 < 0.7  # finite-burn loss ~ O(h)
    small = MultipleShooting(N=40, n_substeps=2).transcribe(
        min_fuel_problem(cw, U_SMALL, "l2"), EXACT_BOUNDS
    ).solve()
    assert small.success
    assert small.cost > costs[40] * 1.05  # a binding thrust bound costs more fuel


def test_per_axis_l1_fuel_is_bracketed(cw: ClohessyWiltshire, dv2: float) -> None:
    """DV2 (Euclidean) <= J_L1,N <= h(|a|_1 + |b|_1); a smaller bound costs more.

    Measured at N = 40: J_L1 = 1.4588 m/s (IPOPT 16 iterations, 15 ms), below the
    two-impulse per-axis cost 1.6122 m/s (allowed: see the module docstring) and above the
    Euclidean 1.2172 m/s; with u_max = 0.002 m/s^2: 1.7843 m/s.
    """
    N = 40
    a, b, h = _two_burn_feasible(cw, N)
    ub1 = h * (np.abs(a).sum() + np.abs(b).sum())
    large = MultipleShooting(N=N, n_substeps=2).transcribe(min_fuel_problem(cw, U_LARGE, "l1"))
    res = large.solve()
    assert res.success
    assert dv2 * (1 - 1e-6) <= res.cost <= ub1 * (1 + 1e-6)
    l1_actual = float(np.abs(res.U).sum() * h)
    np.testing.assert_allclose(l1_actual, res.cost, rtol=1e-5)  # slacks are tight
    small = MultipleShooting(N=N, n_substeps=2).transcribe(
        min_fuel_problem(cw, U_SMALL, "l1")
    ).solve()
    assert small.cost > res.cost * 1.05
