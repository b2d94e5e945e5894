"""Per-solve bookkeeping of the transcribed NLP (ocp.transcription): violation report by
group, unpacking and guesses, against values derived by hand for a double integrator.

The double integrator ``p'' = u`` with ``u`` constant on an interval of length ``h`` moves
exactly as ``p+ = p + h v + h^2 u / 2``, ``v+ = v + h u`` (RK4 is exact for it), so the
dynamics defects of any point are known in closed form.
"""

from __future__ import annotations

import numpy as np
from ocp_cases import double_integrator

from ocp.collocation import DirectCollocation
from ocp.initial_guess import InitialGuess
from ocp.multiple_shooting import MultipleShooting
from ocp.problem import OptimalControlProblem

N = 6
T_FINAL = 6.0
X_INIT = np.array([0.3, -0.2])


def _problem(free_horizon: bool = False) -> OptimalControlProblem:
    prob = OptimalControlProblem(double_integrator(), name="book")
    if free_horizon:
        prob.set_free_horizon(2.0, 10.0, T_FINAL)
        prob.add_minimum_time()
    else:
        prob.set_horizon(T_FINAL)
    prob.set_initial_state(X_INIT)
    prob.set_state_bounds([-1.0, -np.inf], [1.0, np.inf])
    prob.set_control_bounds(-0.5, 0.5)
    s = prob.auxiliary_control("s", 1, lb=0.0, ub=1.0)
    prob.add_path_constraint("slack", prob.u[0] - s[0], ub=0.0, scale=0.5)
    prob.add_path_constraint("speed", prob.x[1] ** 2, ub=0.16)
    prob.add_terminal_constraint("stop", prob.x, 0.0, 0.0, scale=[1.0, 0.1])
    prob.add_lagrange_term("fuel", s[0])
    prob.set_scaling(states=[2.0, 0.5], controls=0.25, aux=0.5)
    return prob


def test_violations_by_group_match_the_closed_form_defects() -> None:
    """At a deliberately infeasible point every group's maximum violation (SI, and scaled
    by the group's nominal magnitude) equals the value computed by hand: exact defects of
    the double integrator, ``|x_0 - x_init|``, the terminal state, ``v^2 - 0.16`` at the
    nodes (node N included: state only), ``u - s``, and the bound excursions."""
    nlp = MultipleShooting(N=N, n_substeps=2).transcribe(_problem())
    h = T_FINAL / N
    rng = np.random.default_rng(3)
    X = rng.uniform(-0.6, 0.6, (2, N + 1))
    X[0, 3] = 1.5  # state bound exceeded by 0.5 m
    U = rng.uniform(-0.4, 0.4, N)
    U[2] = 0.8  # control bound exceeded by 0.3
    A = np.full(N, 0.2)
    A[4] = -0.1  # aux bound exceeded by 0.1
    lay = nlp._layout
    w = np.zeros(len(nlp._w_lb))
    for k in range(N + 1):
        w[lay.x_idx[k]] = X[:, k]
    for k in range(N):
        w[lay.u_idx[k]] = U[k]
        w[lay.a_idx[k]] = A[k]
    w /= lay.w_scale
    si = nlp.violations(w, np.zeros(0))
    res = nlp._violations(w, np.zeros(0))[1]
    pos = X[0, :-1] + h * X[1, :-1] + 0.5 * h**2 * U
    vel = X[1, :-1] + h * U
    defect = np.abs(np.vstack([X[0, 1:] - pos, X[1, 1:] - vel]))
    expected = {
        "dynamics": np.max(defect),
        "initial_state": np.max(np.abs(X[:, 0] - X_INIT)),
        "stop": np.max(np.abs(X[:, -1])),
        "speed": max(0.0, np.max(X[1] ** 2 - 0.16)),
        "slack": max(0.0, np.max(U - A)),
        "state_bounds": 0.5,
        "control_bounds": 0.3,
        "aux_bounds": 0.1,
    }
    for name, value in expected.items():
        np.testing.assert_allclose(si[name], value, rtol=1e-12, atol=1e-15, err_msg=name)
    np.testing.assert_allclose(res["dynamics"], np.max(defect / np.array([[2.0], [0.5]])),
                               rtol=1e-12)  # fmt: skip
    np.testing.assert_allclose(res["stop"], np.max(np.abs(X[:, -1]) / [1.0, 0.1]), rtol=1e-12)
    np.testing.assert_allclose(res["control_bounds"], 0.3 / 0.25, rtol=1e-12)


def test_guess_and_unpack_place_every_block_where_the_layout_says() -> None:
    """An InitialGuess given at the nodes (states) and interval midpoints (controls, aux)
    comes back unchanged from ``unpack(guess_vector(...))`` in SI units, with a free
    horizon (one T per stage) and with collocation's interval states (linear in time
    between the nodes, as the guess is)."""
    t = np.linspace(0.0, T_FINAL, N + 1)
    X = np.column_stack([np.linspace(0.3, 0.0, N + 1), np.linspace(-0.2, 0.0, N + 1)])
    tm = (np.arange(N) + 0.5) * T_FINAL / N
    U = np.sin(tm)[:, None] * 0.4
    A = np.abs(U)
    tt = np.concatenate([[0.0], tm, [T_FINAL]])

    def held(M: np.ndarray) -> np.ndarray:
        return np.vstack([M[:1], M, M[-1:]])

    guess = InitialGuess(tt, np.column_stack([np.interp(tt, t, X[:, i]) for i in range(2)]),
                         held(U), held(A))  # fmt: skip
    for tr in (MultipleShooting(N=N, n_substeps=2), DirectCollocation(N=N, degree=2)):
        nlp = tr.transcribe(_problem(free_horizon=True))
        parts = nlp.unpack(nlp.guess_vector(guess, T_FINAL))
        np.testing.assert_allclose(parts["X"], X, atol=1e-14)
        np.testing.assert_allclose(parts["U"], U, atol=1e-14)
        np.testing.assert_allclose(parts["A"], A, atol=1e-14)
        assert parts["T"] == T_FINAL
        if parts["V"].size:
            taus = tr._interval_taus()
            Vk = parts["V"].reshape(N, len(taus), 2)
            for j, tau in enumerate(taus):
                mid = X[:-1] + tau * (X[1:] - X[:-1])
                np.testing.assert_allclose(Vk[:, j, :], mid, atol=1e-12)
