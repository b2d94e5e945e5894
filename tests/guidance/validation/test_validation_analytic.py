"""Analytic validation cases (guidance.validation.cases_analytic): no Basilisk needed.

- CW (equations.md §4) is the linearisation of the exact relative motion: the one-orbit
  difference scales as separation^2 (Clohessy & Wiltshire 1960; Alfriend et al. eq. 4.12);
- the Gramian minimum-energy transfer, integrated through its costate p' = -A^T p
  (Pontryagin), reaches the target state at the cost d^T W^-1 d;
- a torque-free axisymmetric body nutates at lam = (I3 - I1)/I1 Om3 with attitude
  R(t) = exp(t |H|/I1 h^) R0 exp(-lam t e3^) (thesis eqs. 2 and 4 without moments);
- energy and angular momentum are conserved (torque-free; full-body gravity).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from guidance.validation.cases_analytic import (
    axisymmetric_closed_form,
    case_axisymmetric_nutation,
    case_conservation,
    case_cw_linearization,
    case_cw_min_energy,
)
from guidance.validation.registry import CaseResult, Status


def _ok(res: CaseResult) -> None:
    assert res.status is Status.PASS, [(c.quantity, c.worst, c.tolerance) for c in res.comparisons]


def test_closed_form_nutation_solves_the_kinematics() -> None:
    """The closed form itself (independently of the model): R' = R Om^ and Euler's
    equations J Om' = (J Om) x Om, checked with scipy's RK45 on the same initial state."""
    I1, I3 = 10.0, 16.0
    Om0 = np.array([0.05, 0.02, 0.3])
    R0 = np.eye(3)
    t = np.linspace(0.0, 60.0, 7)
    R, Om = axisymmetric_closed_form(I1, I3, R0, Om0, t)
    J = np.diag([I1, I1, I3])

    def f(_t: float, y: np.ndarray) -> np.ndarray:
        Rm, w = y[:9].reshape(3, 3), y[9:]
        W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        return np.concatenate([(Rm @ W).ravel(), np.linalg.solve(J, np.cross(J @ w, w))])

    sol = solve_ivp(f, (0, 60), np.concatenate([R0.ravel(), Om0]), t_eval=t, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(sol.y[9:].T, Om, atol=1e-10)
    np.testing.assert_allclose(sol.y[:9].T.reshape(-1, 3, 3), R, atol=1e-9)


def test_cw_linearization_error_is_second_order() -> None:
    """Jacobian at the origin = CW's A; e(rho) ~ rho^2 with order 2 +- 1e-3."""
    res = case_cw_linearization(quick=True)
    _ok(res)
    order = next(c for c in res.comparisons if "order" in c.quantity)
    assert order.worst < 1e-3


def test_cw_min_energy_transfer_reaches_target_at_optimal_cost() -> None:
    """u*(t) = B^T Phi(T-t)^T W^-1 d drives x0 to xf; integral |u*|^2 = d^T W^-1 d."""
    res = case_cw_min_energy(quick=True)
    _ok(res)
    miss = next(c for c in res.comparisons if "position miss" in c.quantity)
    assert miss.worst < 1e-9


def test_axisymmetric_nutation_matches_closed_form() -> None:
    """RigidBody6DOF (no gravity) reproduces the closed-form nutation and attitude."""
    _ok(case_axisymmetric_nutation(quick=True))


def test_energy_and_momentum_are_conserved() -> None:
    """Torque-free: E and R J Om constant; full-body gravity: E and b x m v + R J Om."""
    _ok(case_conservation(quick=True))
