"""Failure reporting: an infeasible transfer fails loudly, naming the worst constraint group.

The case: the CW rendezvous of ocp_cases.py (1.5 km in 2400 s) with |u_i| <= 1e-5 m/s^2.
Such a bound can change the velocity by at most 1e-5 * 2400 = 0.024 m/s per axis over the
whole horizon, while any transfer needs at least the certified two-impulse 1.217 m/s
(test_min_fuel.py): the problem is provably infeasible.
"""

from __future__ import annotations

import pytest
from ocp_cases import T_TRANSFER, X0, XF, min_energy_problem

from dynamics.cw import ClohessyWiltshire
from dynamics.errors import SolverError
from ocp.errors import OcpSolveError
from ocp.multiple_shooting import MultipleShooting
from ocp.solvers import SolverConfig

GROUPS = {"initial_state", "rendezvous", "dynamics", "control_bounds"}


@pytest.fixture(scope="module")
def infeasible_nlp(cw: ClohessyWiltshire):
    prob = min_energy_problem(cw, cw.min_energy_transfer(X0, XF, T_TRANSFER).cost)
    prob.set_control_bounds(-1e-5, 1e-5)
    return MultipleShooting(N=20, n_substeps=2).transcribe(prob)


def test_infeasible_solve_raises_with_status_iterations_and_group(infeasible_nlp) -> None:
    """solve() raises OcpSolveError (a SolverError) carrying status, iterations, group.

    Measured: IPOPT 'Infeasible_Problem_Detected' after 54 iterations (23 ms), worst group
    'initial_state' (restoration spreads the infeasibility over x(0) and x(T)).
    """
    with pytest.raises(OcpSolveError, match=r"Infeasible_Problem_Detected.*iterations.*"
                       r"constraint group '\w+'") as info:  # fmt: skip
        infeasible_nlp.solve({"x0": X0, "xf": XF})
    err = info.value
    assert isinstance(err, SolverError)
    assert err.status == "Infeasible_Problem_Detected"
    assert err.iterations > 0
    assert err.worst_group in GROUPS
    assert err.worst_violation > 1.0  # metres or m/s: far from a rounding issue
    assert "thrust bound" in str(err)  # the hint names the usual fix


def test_allow_failure_returns_flagged_result(infeasible_nlp) -> None:
    """With allow_failure=True the result says success=False and raise_if_failed raises."""
    res = infeasible_nlp.solve({"x0": X0, "xf": XF}, allow_failure=True)
    assert not res.success
    assert res.status == "Infeasible_Problem_Detected"
    name, value = res.worst_violation
    assert name in GROUPS and value > 1.0
    assert max(res.violations[g] for g in ("initial_state", "rendezvous")) > 1.0
    assert "FAILED" in res.summary()
    with pytest.raises(OcpSolveError, match="after [0-9]+ iterations"):
        res.raise_if_failed()


@pytest.mark.parametrize("cfg", [SolverConfig.fatrop(), SolverConfig.sqp()],
                         ids=["fatrop", "sqp-hpipm"])  # fmt: skip
def test_other_solvers_fail_loudly_too(cw: ClohessyWiltshire, cfg: SolverConfig) -> None:
    """fatrop and SQP(HPIPM) on the same infeasible problem: success False, group named.

    Measured: fatrop return flag 1 after 28 iterations; sqpmethod
    'Maximum_Iterations_Exceeded' after 50 iterations, worst group 'rendezvous'.
    """
    prob = min_energy_problem(cw, cw.min_energy_transfer(X0, XF, T_TRANSFER).cost)
    prob.set_control_bounds(-1e-5, 1e-5)
    res = MultipleShooting(N=20, n_substeps=2).transcribe(prob, cfg).solve(
        {"x0": X0, "xf": XF}, allow_failure=True
    )
    assert not res.success
    name, value = res.worst_violation
    assert name in GROUPS and value > 1.0
    assert GROUPS <= set(res.violations)  # every group is reported, violated or not
