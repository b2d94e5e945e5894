"""Compile once, solve many times: warm starts, new parameters, the exported Function.

Cases from ocp_cases.py. The per-axis L1 fuel problem is used for warm starts because
IPOPT needs many iterations on it cold; the minimum-energy problem because its optimum
is known in closed form (d^T W^-1 d, Bryson & Ho 1975 sec. 5.2) for any target.
"""

from __future__ import annotations

import numpy as np
import pytest
from ocp_cases import T_TRANSFER, X0, XF, min_energy_problem, min_fuel_problem

from dynamics.cw import ClohessyWiltshire
from ocp.collocation import DirectCollocation
from ocp.multiple_shooting import MultipleShooting


@pytest.fixture(scope="module")
def fuel_nlp(cw: ClohessyWiltshire):
    return MultipleShooting(N=40, n_substeps=2).transcribe(min_fuel_problem(cw, 0.002, "l1"))


def test_warm_start_takes_fewer_iterations(fuel_nlp) -> None:
    """Primal-dual warm start: same problem -> ~0 iterations; new target -> fewer than cold.

    Measured (IPOPT, N = 40): cold 18-19 iterations (13-15 ms); warm from the solution of
    the same problem 0 iterations (1 ms); target moved 20 m along-track: warm 6 vs cold 19
    iterations (6 vs 15 ms). The optimum is the same either way.
    """
    cold = fuel_nlp.solve()
    again = fuel_nlp.solve(warm_start=cold)
    assert again.success
    assert again.iterations < cold.iterations
    assert again.iterations <= 2
    np.testing.assert_allclose(again.cost, cold.cost, rtol=1e-8)
    moved = {"xf": XF + np.array([0.0, 20.0, 0.0, 0.0, 0.0, 0.0])}
    cold_moved = fuel_nlp.solve(moved)
    warm_moved = fuel_nlp.solve(moved, warm_start=cold)
    assert warm_moved.success and cold_moved.success
    assert warm_moved.iterations < cold_moved.iterations
    np.testing.assert_allclose(warm_moved.cost, cold_moved.cost, rtol=1e-6)


def test_new_parameters_without_rebuilding(cw: ClohessyWiltshire) -> None:
    """One NLP, several targets: each cost matches the analytic min-energy optimum.

    At N = 80 the piecewise-constant penalty is ~3e-4 relative (test_min_energy.py), the
    same for every target to within its O(h^2) constant: require 0 < error < 1e-3. The
    NLP object (and its solver) is built once; build_time does not change between solves.
    """
    ref = cw.min_energy_transfer(X0, XF, T_TRANSFER).cost
    nlp = MultipleShooting(N=80, n_substeps=2).transcribe(min_energy_problem(cw, ref))
    solver_before = nlp._solver
    for dx0, dxf in (
        (np.zeros(6), np.zeros(6)),
        (np.array([50.0, 300.0, -20.0, 0.01, 0.0, 0.0]), np.array([0.0, 80.0, 0.0, 0, 0, 0])),
        (np.array([-100.0, 0.0, 0.0, 0.0, 0.2, 0.0]), np.array([0.0, 0.0, 30.0, 0, 0, 0])),
    ):
        x0, xf = X0 + dx0, XF + dxf
        res = nlp.solve({"x0": x0, "xf": xf})
        exact = cw.min_energy_transfer(x0, xf, T_TRANSFER).cost
        assert 0.0 < (res.cost - exact) / exact < 1e-3
        np.testing.assert_allclose(res.X[0], x0, atol=1e-8)
        np.testing.assert_allclose(res.X[-1], xf, atol=1e-6)
    assert nlp._solver is solver_before


def test_to_function_reproduces_solve(cw: ClohessyWiltshire) -> None:
    """The exported casadi.Function (parameters, guess) -> (states, controls, T, cost).

    Same numbers as solve() for the same parameters (collocation, so the guess of the
    interval variables is built inside the Function).
    """
    ref = cw.min_energy_transfer(X0, XF, T_TRANSFER).cost
    nlp = DirectCollocation(N=20, degree=3, scheme="legendre").transcribe(
        min_energy_problem(cw, ref)
    )
    fn = nlp.to_function("cw_transfer")
    assert fn.name() == "cw_transfer"
    assert fn.name_in() == ["x0", "xf", "x_guess", "u_guess", "aux_guess", "T_guess"]
    assert fn.name_out() == ["states", "controls", "aux", "T", "cost"]
    xf2 = XF + np.array([0.0, 50.0, 10.0, 0.0, 0.0, 0.0])
    out = fn(x0=X0, xf=xf2, x_guess=np.zeros((21, 6)), u_guess=np.zeros((20, 3)),
             aux_guess=np.zeros((20, 0)), T_guess=T_TRANSFER)  # fmt: skip
    res = nlp.solve({"x0": X0, "xf": xf2})
    np.testing.assert_allclose(float(out["cost"]), res.cost, rtol=1e-9)
    np.testing.assert_allclose(np.asarray(out["states"]), res.X, atol=1e-6)
    np.testing.assert_allclose(np.asarray(out["controls"]), res.U, atol=1e-12)
    assert float(out["T"]) == T_TRANSFER
