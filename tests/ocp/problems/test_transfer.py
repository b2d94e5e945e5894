"""Relative-motion transfers (ocp.problems.transfer): nonlinear vs CW, eccentric vs the
Yamanaka-Ankersen linear optimum, minimum time bracketed by feasibility.

tests/ocp/test_min_energy.py and test_min_fuel.py already verify the engine on CW
(minimum energy vs d^T W^-1 d, minimum fuel vs the certified two-impulse transfer); these
tests check what the problem builder adds: the exact nonlinear models, the eccentric
orbit, and the free-time minimum-time problem, each re-simulated with CVODES.
"""

from __future__ import annotations

import numpy as np
import pytest

from dynamics.yamanaka_ankersen import YamanakaAnkersen
from ocp.errors import OcpDefinitionError
from ocp.problems import (
    Discretisation,
    Horizon,
    TargetOrbit,
    TransferObjective,
    TransferProblem,
    TransferSpec,
)

LEO = TargetOrbit.circular(6778e3)
DISC = Discretisation(N=40, n_substeps=2)


def test_nonlinear_min_energy_tends_to_cw_linearly_in_separation() -> None:
    """CW is the first-order expansion of the exact relative motion in ``|rho| / a``
    (equations.md §4), so on the same grid the nonlinear minimum-energy cost differs from
    the CW one by O(|rho| / a): scaling the transfer by 10 (150 m -> 1.5 km) scales the
    relative difference by ~10. Measured: 5.0e-5 and 5.0e-4 (|rho| / a = 2.2e-5, 2.2e-4).
    """
    x0 = np.array([10.0, -150.0, 5.0, 0.0, 0.0, 0.0])
    xf = np.array([0.0, -10.0, 0.0, 0.0, 0.0, 0.0])
    rel = []
    for scale in (1.0, 10.0):
        costs = {}
        for model in ("cw", "nonlinear"):
            spec = TransferSpec(LEO, scale * x0, scale * xf, Horizon.fixed(2400.0), model=model,
                                discretisation=DISC)  # fmt: skip
            prob = TransferProblem(spec)
            res = prob.solve()
            assert res.success
            v = prob.verify(res)
            assert v.terminal_position_error_m < 1e-4 * scale
            costs[model] = res.cost
        rel.append(abs(costs["nonlinear"] - costs["cw"]) / costs["cw"])
    assert rel[1] < 2e-3
    assert 5.0 < rel[1] / rel[0] < 20.0


def test_eccentric_min_energy_converges_to_the_linear_time_varying_optimum() -> None:
    """Eccentric target (e = 0.1): the exact nonlinear minimum energy approaches the
    optimum of its linearisation (Tschauner-Hempel), ``d^T W^-1 d`` with the Gramian
    ``W = int Phi(T, s) B B^T Phi(T, s)^T ds`` of the Yamanaka-Ankersen STM (Yamanaka &
    Ankersen, JGCD 25(1), 2002; Gauss-Legendre, 60 nodes). Piecewise-constant controls
    cost O(h^2) more: measured gaps +1.0e-3 (N = 40) and +2.6e-4 (N = 80), ratio ~4; the
    linearisation error (|rho| / a ~ 7e-5) is below both.
    """
    orbit = TargetOrbit(7500e3, 0.1, 0.3)
    x0 = np.array([50.0, -500.0, 20.0, 0.0, 0.0, 0.0])
    xf = np.array([0.0, -50.0, 0.0, 0.0, 0.0, 0.0])
    T = 2000.0
    ya = YamanakaAnkersen(orbit.semi_major_axis_m, orbit.eccentricity)
    nu0 = orbit.true_anomaly_rad
    nuT = ya.true_anomaly_after(nu0, T)
    B = np.vstack([np.zeros((3, 3)), np.eye(3)])
    W = np.zeros((6, 6))
    xg, wg = np.polynomial.legendre.leggauss(60)
    for xi, wi in zip(xg, wg, strict=True):
        s = 0.5 * T * (xi + 1.0)
        Phi = ya.stm(ya.true_anomaly_after(nu0, s), nuT)
        W += 0.5 * T * wi * Phi @ B @ B.T @ Phi.T
    d = xf - ya.stm(nu0, nuT) @ x0
    J_lin = float(d @ np.linalg.solve(W, d))
    gaps = []
    for N in (40, 80):
        spec = TransferSpec(orbit, x0, xf, Horizon.fixed(T),
                            discretisation=Discretisation(N=N, n_substeps=2))  # fmt: skip
        prob = TransferProblem(spec)
        res = prob.solve()
        assert res.success and res.X.shape[1] == 7  # true anomaly carried in the state
        assert prob.verify(res).terminal_position_error_m < 1e-4
        gaps.append((res.cost - J_lin) / J_lin)
    assert 0.0 < gaps[1] < gaps[0] < 3e-3
    assert 3.0 < gaps[0] / gaps[1] < 5.0


def test_min_time_is_bracketed_by_fixed_time_feasibility() -> None:
    """Free-time minimum time with |u_i| <= 0.01 m/s^2 (nonlinear model, 100 m approach),
    checked by its definition on the same grid: the fixed-horizon problem (here minimum L1
    fuel) is infeasible at 0.99 T* (IPOPT: Infeasible_Problem_Detected) and feasible at
    1.01 T*. Measured T* = 194.7 s, just below the decoupled double-integrator time
    2 sqrt(100 m / 0.01) = 200 s (the orbital terms help slightly at n T = 0.2);
    CVODES terminal error 1.5e-6 m.
    """
    x0 = np.array([10.0, -100.0, 5.0, 0.0, 0.0, 0.0])
    spec = TransferSpec(LEO, x0, np.zeros(6), Horizon.free(10.0, 5000.0),
                        objective=TransferObjective.minimum_time(), accel_max_m_s2=0.01,
                        discretisation=DISC)  # fmt: skip
    prob = TransferProblem(spec)
    res = prob.solve()
    assert res.success
    v = prob.verify(res)
    assert v.terminal_position_error_m < 1e-4 and v.thrust_margin_m_s2 > -1e-9
    assert 0.9 * prob.bang_bang_time() < res.T < 1.05 * prob.bang_bang_time()
    for factor, feasible in ((0.99, False), (1.01, True)):
        fixed = TransferProblem(TransferSpec(
            LEO, x0, np.zeros(6), Horizon.fixed(factor * res.T),
            objective=TransferObjective.minimum_fuel("per_axis"), accel_max_m_s2=0.01,
            discretisation=DISC))  # fmt: skip
        r = fixed.solve(allow_failure=True)
        assert r.success is feasible, (factor, r.status)
        if not feasible:
            assert "nfeasible" in r.status


def test_transfer_specs_reject_bad_input() -> None:
    """Named errors for inconsistent transfer specifications."""
    with pytest.raises(OcpDefinitionError, match="model = 'cw' needs a circular orbit"):
        TransferSpec(TargetOrbit(7000e3, 0.1), np.zeros(6), np.zeros(6), Horizon.fixed(100.0),
                     model="cw")  # fmt: skip
    with pytest.raises(OcpDefinitionError, match="accel_max_m_s2 is required"):
        TransferSpec(LEO, np.ones(6), np.zeros(6), Horizon.free(1.0, 10.0),
                     objective=TransferObjective.minimum_time())  # fmt: skip
    with pytest.raises(OcpDefinitionError, match="horizon is fixed"):
        TransferSpec(LEO, np.ones(6), np.zeros(6), Horizon.fixed(10.0),
                     objective=TransferObjective.minimum_time(), accel_max_m_s2=0.1)  # fmt: skip
    with pytest.raises(OcpDefinitionError, match="fuel_norm"):
        TransferObjective.minimum_fuel("l3")
    with pytest.raises(ValueError, match="TransferSpec.x0"):
        TransferSpec(LEO, np.zeros(5), np.zeros(6), Horizon.fixed(10.0))
