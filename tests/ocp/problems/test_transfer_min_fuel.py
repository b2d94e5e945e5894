"""Minimum fuel through the transfer family: converged, honest and bounded by physics.

The CW case of ``ocp_cases.py`` (n T = 2.64 rad). What each test asserts and why it holds:

* Lower bound: the two-impulse delta-v DV2 = 1.2172 m/s is certified the Euclidean fuel
  optimum by Lawden's primer (``ocp_cases.certified_two_impulse_dv``), so the fuel of every
  feasible control of every grid is >= DV2; ``sum_i |u_i| >= |u|_2`` extends it to the
  per-axis fuel.
* Grid refinement: N -> 2N (40 -> 80) nests the piecewise-constant control spaces (a
  control on N intervals is one on 2N), so the discrete optimum cannot increase (to the
  solver tolerance; RK4 with 2 substeps per interval is exact to ~1e-9 on CW here).
* Honesty: the fuel the solve reports equals ``sum_k h |u_k|`` of the returned controls
  (with the family's default IPOPT options, bound relaxation 1e-8 included).
* A smaller thrust bound shrinks the feasible set: the optimum cannot decrease.

The sweep (2 grids x 3 bounds, each a 4-step homotopy) takes 2.4 s on the project's
2-core machine with the stage-wise build (5.6 s with the flat build, of which 0.3-0.5 s
per case was building the NLP and its warm-start solver); benchmarks/bench_min_fuel.py
runs N in 40..300 x five bounds.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from ocp_cases import (
    N_MEAN_MOTION,
    T_TRANSFER,
    X0,
    XF,
    certified_two_impulse_dv,
    min_fuel_problem,
)

from dynamics.cw import ClohessyWiltshire
from ocp.errors import OcpDefinitionError, OcpSolveError
from ocp.multiple_shooting import MultipleShooting
from ocp.problems import Discretisation, Horizon, TargetOrbit, TransferProblem, TransferSpec
from ocp.problems.fuel import FuelNorm, FuelTerm, fuel_check, require_fuel_check
from ocp.problems.transfer import TransferObjective

MU = 3.986004418e14
ORBIT = TargetOrbit.circular((MU / N_MEAN_MOTION**2) ** (1.0 / 3.0), MU)
GRIDS = (40, 80)
BOUNDS = (0.002, 0.02, 0.2)  # m/s^2 per axis: two decades, active on long arcs at 0.002


def _problem(N: int, amax: float, norm: str = "euclidean") -> TransferProblem:
    return TransferProblem(TransferSpec(
        orbit=ORBIT, x0=X0, xf=XF, horizon=Horizon.fixed(T_TRANSFER),
        objective=TransferObjective.minimum_fuel(norm), accel_max_m_s2=amax, model="cw",
        discretisation=Discretisation(N=N, n_substeps=2),
    ))  # fmt: skip


@pytest.fixture(scope="module")
def dv2() -> float:
    return certified_two_impulse_dv(ClohessyWiltshire(N_MEAN_MOTION))


@pytest.fixture(scope="module")
def sweep() -> dict[tuple[int, float], tuple[float, float, float]]:
    """(N, bound) -> (reported fuel, recomputed fuel, solve seconds), default solver."""
    out = {}
    for N in GRIDS:
        for amax in BOUNDS:
            prob = _problem(N, amax)
            t0 = time.perf_counter()
            res = prob.solve()  # raises unless converged and the fuel check passes
            dt = time.perf_counter() - t0
            assert res.success
            assert res.violations["rendezvous"] < 1e-6
            assert np.max(np.abs(res.U)) <= amax * (1 + 1e-8)
            h = T_TRANSFER / N
            out[N, amax] = (res.cost, float(np.sum(np.linalg.norm(res.U, axis=1)) * h), dt)
    return out


def test_reported_fuel_is_the_fuel_of_the_controls(sweep: dict) -> None:
    """On every solve of the sweep the cost is ``sum_k h |u_k|_2`` (no uncosted thrust).

    Before the slack was written ``u = s d, |d| <= 1`` the squared cone under IPOPT's
    default bound relaxation reported down to 3.9 % less than this (N = 300, 0.2 m/s^2).
    """
    for key, (cost, dv, _) in sweep.items():
        np.testing.assert_allclose(cost, dv, rtol=1e-5, err_msg=str(key))


def test_fuel_is_never_below_the_impulsive_optimum(sweep: dict, dv2: float) -> None:
    for key, (cost, _, _) in sweep.items():
        assert cost >= dv2 * (1 - 1e-9), (key, cost, dv2)


def test_fuel_does_not_increase_under_refinement(sweep: dict) -> None:
    for amax in BOUNDS:
        costs = [sweep[N, amax][0] for N in GRIDS]
        for coarse, fine in zip(costs, costs[1:], strict=False):
            assert fine <= coarse * (1 + 1e-6), (amax, costs)


def test_smaller_thrust_bound_costs_more(sweep: dict) -> None:
    for N in GRIDS:
        costs = [sweep[N, amax][0] for amax in BOUNDS]
        assert costs[0] > costs[1] * 1.05 and costs[1] >= costs[2] * (1 - 1e-6), (N, costs)


def test_per_axis_fuel_is_checked_and_above_euclidean(dv2: float) -> None:
    """``sum_i |u_i|`` >= ``|u|_2``: its optimum is above DV2 and the Euclidean optimum."""
    prob = _problem(40, 0.02, "per_axis")
    res = prob.solve()
    chk = prob.fuel_check(res)
    assert chk.ok
    np.testing.assert_allclose(res.cost, float(np.abs(res.U).sum()) * T_TRANSFER / 40, rtol=1e-5)
    euclid = _problem(40, 0.02).solve().cost
    assert res.cost > euclid * (1 + 1e-3) and euclid >= dv2 * (1 - 1e-9)


def test_homotopy_starts_at_minimum_energy_and_ends_at_fuel() -> None:
    """The first step (eps = 1) is the minimum-energy problem: its cost is the CW
    minimum-energy cost d^T W(T)^-1 d divided by the control scale (equations.md §4);
    the path re-solves one NLP (no rebuild) and ends with eps = 0."""
    prob = _problem(80, 0.02)
    nlp = prob.nlp
    hom = prob.solve_fuel_homotopy()
    assert prob.nlp is nlp and hom.steps[0].eps == 1.0 and hom.steps[-1].eps == 0.0
    cw = ClohessyWiltshire(N_MEAN_MOTION)
    J_energy = cw.min_energy_transfer(X0, XF, T_TRANSFER).cost / 0.02
    # the continuous optimum bounds the piecewise-constant one from below, O(h^2) gap
    assert J_energy * (1 - 1e-9) <= hom.steps[0].cost <= J_energy * 1.01
    assert hom.steps[-1].success and hom.result.cost == hom.steps[-1].cost


def test_fuel_check_catches_the_squared_cone_leak(cw: ClohessyWiltshire) -> None:
    """The squared cone ``|u|^2 <= s^2`` under IPOPT's default bound relaxation (1e-8)
    lets ``|u| ~ 1e-4 u_max`` go uncosted on coast arcs (0.9 % of the delta-v at N = 40,
    test_min_fuel.py): the check sees it and raises, naming both numbers."""
    res = MultipleShooting(N=40, n_substeps=2).transcribe(min_fuel_problem(cw, 0.05, "l2"))
    res = res.solve(allow_failure=True)
    term = FuelTerm("fuel", FuelNorm.EUCLIDEAN, 1.0, 0.05, np.ones(3), slice(0, 3))
    chk = fuel_check(term, res)
    assert chk.recomputed > chk.reported + chk.tolerance, chk
    with pytest.raises(OcpSolveError, match="fuel check failed: the solve reported"):
        require_fuel_check(term, res)


def test_former_norm_names_are_refused_naming_the_new_ones() -> None:
    with pytest.raises(OcpDefinitionError, match="'l2' is no longer accepted.*'euclidean'"):
        TransferObjective.minimum_fuel("l2")
    with pytest.raises(OcpDefinitionError, match="'l1' is no longer accepted.*'per_axis'"):
        TransferObjective(fuel_weight=1.0, fuel_norm="l1")
