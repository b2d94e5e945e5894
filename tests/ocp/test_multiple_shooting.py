"""Multiple shooting's quadrature of the Lagrange terms (ocp.multiple_shooting).

Terms that depend on neither the state nor the time are constant on an interval (zero-order
hold of the controls) and are integrated exactly as ``h L``; state- or time-dependent terms
go through the RK map as quadrature states. Checked against closed-form integrals of a
double integrator ``p'' = u`` with piecewise-constant ``u``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from ocp_cases import double_integrator

from ocp.multiple_shooting import MultipleShooting
from ocp.problem import OptimalControlProblem

T_FINAL = 6.0  # s
N = 6


def _problem() -> OptimalControlProblem:
    prob = OptimalControlProblem(double_integrator(), name="quad")
    prob.set_horizon(T_FINAL)
    prob.set_initial_state([0.3, -0.2])
    prob.add_terminal_constraint("stop", prob.x, 0.0, 0.0)
    prob.add_lagrange_term("energy", prob.u[0] ** 2)  # control only: h L exactly
    prob.add_lagrange_term("position", prob.x[0])  # through the RK map
    prob.add_lagrange_term("clock", prob.t, weight=0.5)  # time only: through the RK map
    return prob


def test_every_lagrange_term_equals_its_closed_form_integral() -> None:
    """With ``u`` constant on each interval the exact integrals are
    ``int u^2 = h sum u_k^2``, ``int p dt = sum (h p_k + h^2 v_k / 2 + h^3 u_k / 6)`` (the
    position is quadratic in t on each interval; RK4 integrates this polynomial system
    exactly) and ``int t dt = T^2 / 2``. Evaluated at an arbitrary (not optimal) point whose nodes
    follow the exact motion; each named term must match to rounding (1e-12 relative),
    which also checks that the rows split between exact and RK quadrature keep their
    names and order.
    """
    nlp = MultipleShooting(N=N, n_substeps=2).transcribe(_problem())
    h = T_FINAL / N
    rng = np.random.default_rng(7)
    U = rng.uniform(-1.0, 1.0, N)
    X = np.zeros((2, N + 1))
    X[:, 0] = [0.3, -0.2]
    for k in range(N):
        p, v = X[:, k]
        X[:, k + 1] = [p + h * v + 0.5 * h**2 * U[k], v + h * U[k]]
    lay = nlp._layout
    w = np.zeros(len(nlp._w_lb))
    for k in range(N + 1):
        w[lay.x_idx[k]] = X[:, k]
    for k in range(N):
        w[lay.u_idx[k]] = U[k]
    w /= lay.w_scale
    terms = nlp.cost_terms(w, np.zeros(0))
    exact_pos = sum(h * X[0, k] + 0.5 * h**2 * X[1, k] + h**3 * U[k] / 6.0 for k in range(N))
    np.testing.assert_allclose(terms["energy"], h * np.sum(U**2), rtol=1e-12)
    np.testing.assert_allclose(terms["position"], exact_pos, rtol=1e-12)
    np.testing.assert_allclose(terms["clock"], 0.5 * T_FINAL**2 / 2.0, rtol=1e-12)


def test_control_only_cost_is_not_carried_through_the_rk_stages() -> None:
    """A control-only running cost is ``sum_k h L(u_k)``: O(1) operations per interval for
    ``L = u^2``, and its Hessian is the constant diagonal ``2 h`` on the controls (the
    exact second derivative of ``h u_k^2``). Measured: 18 SX instructions at N = 6; carried
    through the RK4 stages (4 substeps, as before the exact integration) it took 321."""
    prob = OptimalControlProblem(double_integrator(), name="energy_only")
    prob.set_horizon(T_FINAL)
    prob.set_initial_state([0.3, -0.2])
    prob.add_terminal_constraint("stop", prob.x, 0.0, 0.0)
    prob.add_lagrange_term("energy", prob.u[0] ** 2)
    nlp = MultipleShooting(N=N, n_substeps=4).transcribe(prob, build="flat")
    w, f = nlp.nlp["x"], nlp.nlp["f"]
    f_fn = ca.Function("f", [w], [f])
    assert f_fn.n_instructions() <= 4 * N  # u, u^2, h u^2, sum per interval
    H = np.asarray(ca.evalf(ca.substitute(ca.hessian(f, w)[0], w, ca.DM.zeros(w.shape))))
    u_idx = np.concatenate(nlp._layout.u_idx)
    h = T_FINAL / N
    expected = np.zeros_like(H)
    expected[u_idx, u_idx] = 2.0 * h / nlp.scaling.cost
    np.testing.assert_allclose(H, expected, atol=1e-14)
