"""Verified optimality: CW fixed-time minimum-energy transfer against the analytic optimum.

Reference (independent of the OCP engine): for x' = A x + B u, the minimum of
J = int_0^T u^T u dt subject to x(0) = x0, x(T) = xf is J* = d^T W(T)^-1 d with
d = xf - Phi(T) x0 and the controllability Gramian W (Bryson & Ho 1975, sec. 5.2; computed
in closed form by dynamics.cw.ClohessyWiltshire.min_energy_transfer).
"""

from __future__ import annotations

import numpy as np
import pytest
from ocp_cases import T_TRANSFER, X0, XF, min_energy_problem

from dynamics.cw import ClohessyWiltshire
from ocp.collocation import DirectCollocation
from ocp.multiple_shooting import MultipleShooting


@pytest.fixture(scope="module")
def reference(cw: ClohessyWiltshire) -> float:
    return cw.min_energy_transfer(X0, XF, T_TRANSFER).cost


def test_multiple_shooting_converges_to_analytic_min_energy(
    cw: ClohessyWiltshire, reference: float
) -> None:
    """OCP cost -> d^T W^-1 d with error O(1/N^2) (piecewise-constant controls, RK4).

    Restricting u to N constant pieces can only raise the cost (J_N >= J*, RK4 error is
    ~1e-9 relative here), and the best piecewise-constant approximation of the smooth
    optimal control u*(t) = B^T Phi(T-t)^T W^-1 d costs J* + O(h^2): the error ratio between
    N and 2N must approach 4. Measured: relative errors 1.9e-2, 4.7e-3, 1.2e-3, 2.9e-4,
    7.3e-5 for N = 10 .. 160 (ratios 4.03, 4.01, 4.00, 4.00), IPOPT 1 iteration each (the
    NLP is a convex QP), solve 2-15 ms.
    """
    prob = min_energy_problem(cw, reference)
    errors = []
    for N in (10, 20, 40, 80, 160):
        res = MultipleShooting(N=N, n_substeps=2).transcribe(prob).solve(
            parameters={"x0": X0, "xf": XF}
        )
        assert res.success
        assert res.violations["rendezvous"] < 1e-6
        assert res.violations["dynamics"] < 1e-6
        errors.append((res.cost - reference) / reference)
    errors_arr = np.array(errors)
    assert np.all(errors_arr > 0.0), "a restricted control set cannot beat the optimum"
    ratios = errors_arr[:-1] / errors_arr[1:]
    np.testing.assert_allclose(ratios, 4.0, rtol=0.02)
    assert errors_arr[-1] <= 1e-4  # N = 160


def test_collocation_and_shooting_agree(cw: ClohessyWiltshire, reference: float) -> None:
    """MS (RK4) and Legendre/Radau collocation give the same optimum at equal N.

    All discretisations optimise over the same piecewise-constant controls, so they must
    agree with each other to their integration accuracy (collocation of degree d has order
    2d (Legendre) / 2d-1 (Radau) at the nodes; Biegler 2010, sec. 10.2), far closer than
    any of them is to the continuous optimum J* (1.2e-3 relative at N = 40). Measured
    spread: 2e-8 relative for Legendre d = 2, 3 and Radau d = 3, 2.3e-6 for Radau d = 2.
    """
    prob = min_energy_problem(cw, reference)
    params = {"x0": X0, "xf": XF}
    N = 40
    ms = MultipleShooting(N=N, n_substeps=2).transcribe(prob).solve(params).cost
    for scheme, degree, tol in (("legendre", 2, 1e-6), ("legendre", 3, 1e-6),
                                ("radau", 2, 1e-5), ("radau", 3, 1e-6)):  # fmt: skip
        res = DirectCollocation(N=N, degree=degree, scheme=scheme).transcribe(prob).solve(params)
        assert res.success
        assert res.violations["collocation"] < 1e-6
        assert abs(res.cost - ms) / ms < tol, (scheme, degree, res.cost, ms)
    # and all are above the continuous optimum by the piecewise-constant penalty
    assert 1e-3 < (ms - reference) / reference < 1.5e-3


def test_optimal_control_matches_analytic_profile(cw: ClohessyWiltshire, reference: float) -> None:
    """The discrete optimal control approximates u*(t) = B^T Phi(T-t)^T W^-1 d.

    Piecewise-constant optimum vs. the smooth analytic one sampled at interval midpoints:
    the mismatch is O(h^2) (midpoint rule); at N = 80 it must be below 0.1 % of max|u*|.
    """
    me = cw.min_energy_transfer(X0, XF, T_TRANSFER)
    N = 80
    res = MultipleShooting(N=N, n_substeps=2).transcribe(min_energy_problem(cw, reference)).solve(
        {"x0": X0, "xf": XF}
    )
    t_mid = (np.arange(N) + 0.5) * T_TRANSFER / N
    u_ref = me.control(t_mid)
    err = np.max(np.abs(res.U - u_ref)) / np.max(np.abs(u_ref))
    assert err < 1e-3
