"""Results: sampling consistent with the transcription, cost breakdown, free horizon,
solver agreement (IPOPT / fatrop / SQP-HPIPM) and the custom-step hook."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from ocp_cases import STATE_SCALE, T_TRANSFER, X0, XF, double_integrator, min_energy_problem

from dynamics.cw import ClohessyWiltshire
from dynamics.integrators import rk_integrator
from ocp.collocation import DirectCollocation
from ocp.errors import OcpDefinitionError
from ocp.initial_guess import linear_guess
from ocp.multiple_shooting import MultipleShooting
from ocp.problem import OptimalControlProblem
from ocp.solvers import QpSolver, SolverConfig

PARAMS = {"x0": X0, "xf": XF}


@pytest.fixture(scope="module")
def energy_prob(cw: ClohessyWiltshire) -> OptimalControlProblem:
    return min_energy_problem(cw, cw.min_energy_transfer(X0, XF, T_TRANSFER).cost)


def _closed_form(cw: ClohessyWiltshire, res, t: np.ndarray) -> np.ndarray:
    """CW state at t from the node before it with that interval's constant control."""
    h = res.T / res.nlp.N
    out = []
    for ti in t:
        k = min(int(ti // h), res.nlp.N - 1)
        out.append(cw.propagate(res.X[k], ti - k * h, res.U[k]))
    return np.array(out)


def test_sample_multiple_shooting_matches_closed_form(cw, energy_prob) -> None:
    """MS sampling re-integrates from the node: equals Phi(dt) x_k + Gamma(dt) u_k.

    CW closed form (dynamics.cw STM and constant-input response); RK4 error over <= 60 s
    is < 1e-9 of the state scale. Controls are the interval values (piecewise constant).
    """
    res = MultipleShooting(N=40, n_substeps=2).transcribe(energy_prob).solve(PARAMS)
    t = np.linspace(0.0, T_TRANSFER, 97)
    smp = res.sample(t)
    err = np.abs(smp.states - _closed_form(cw, res, t)) / STATE_SCALE
    assert np.max(err) < 1e-8
    k = np.minimum((t // (T_TRANSFER / 40)).astype(int), 39)
    np.testing.assert_array_equal(smp.controls, res.U[k])
    np.testing.assert_allclose(res.sample([0.0, T_TRANSFER]).states,
                               res.X[[0, -1]], atol=1e-9)  # fmt: skip
    with pytest.raises(OcpDefinitionError, match=r"sample times must lie in \[0, T\]"):
        res.sample([T_TRANSFER + 10.0])


@pytest.mark.parametrize(("scheme", "degree"), [("legendre", 3), ("radau", 3)])
def test_sample_collocation_polynomial(cw, energy_prob, scheme: str, degree: int) -> None:
    """Collocation sampling evaluates the interval polynomial: exact at the nodes and
    within the polynomial's accuracy (n h = 0.066 rad) of the closed form between them."""
    res = DirectCollocation(N=40, degree=degree, scheme=scheme).transcribe(energy_prob).solve(
        PARAMS
    )
    np.testing.assert_allclose(res.sample(res.t).states, res.X, atol=1e-9)
    t = np.linspace(0.0, T_TRANSFER, 161)
    err = np.abs(res.sample(t).states - _closed_form(cw, res, t)) / STATE_SCALE
    assert np.max(err) < 1e-6


@pytest.mark.parametrize(
    "cfg",
    [SolverConfig.fatrop(), SolverConfig.sqp(QpSolver.HPIPM)],
    ids=["fatrop", "sqp-hpipm"],
)
def test_structured_solvers_agree_with_ipopt(energy_prob, cfg: SolverConfig) -> None:
    """fatrop (structure detection 'auto') and SQP with HPIPM solve the same stage-ordered
    NLP to the same optimum as IPOPT, for multiple shooting and collocation.

    Measured at N = 40: all 1 iteration (convex QP); fatrop 1-2 ms, IPOPT 2-5 ms.
    """
    for tr in (MultipleShooting(N=40, n_substeps=2), DirectCollocation(N=20, degree=2)):
        ref = tr.transcribe(energy_prob).solve(PARAMS)
        res = tr.transcribe(energy_prob, cfg).solve(PARAMS)
        assert res.success
        np.testing.assert_allclose(res.cost, ref.cost, rtol=1e-8)
        np.testing.assert_allclose(res.X, ref.X, atol=1e-5)


def test_free_horizon_minimum_time_double_integrator() -> None:
    """Rest-to-rest, 1 m, |u| <= 1 m/s^2, |v| <= 0.8 m/s: T* = 0.8 + 0.45 + 0.8 = 2.05 s.

    Piecewise-constant controls are admissible and RK4 is exact for a double integrator,
    and v is linear on each interval (so the node constraint bounds it everywhere): the
    discrete optimum satisfies T_N >= T* and tends to it. Measured at N = 20: 2.05213 s
    (IPOPT 12 iterations, fatrop 12).
    """
    prob = OptimalControlProblem(double_integrator(), state_names=("pos", "vel"))
    prob.set_free_horizon(0.5, 5.0, 1.0)
    prob.set_initial_state([0.0, 0.0])
    prob.set_control_bounds(-1.0, 1.0)
    prob.add_terminal_constraint("goal", prob.x - ca.DM([1.0, 0.0]), 0.0, 0.0)
    prob.add_path_constraint("speed_limit", prob.x[1], ub=0.8)
    prob.add_minimum_time()
    times = []
    for cfg in (SolverConfig.ipopt(), SolverConfig.fatrop()):
        for tr in (MultipleShooting(N=20), DirectCollocation(N=20, degree=3)):
            res = tr.transcribe(prob, cfg).solve(guess=linear_guess([0, 0], [1, 0], 2.0))
            assert res.success
            assert res.violations["horizon_continuity"] < 1e-9
            assert 2.05 - 1e-7 <= res.T <= 2.05 * 1.01
            assert res.cost_terms == {"time": pytest.approx(res.T)}
            times.append(res.T)
    np.testing.assert_allclose(times, times[0], rtol=1e-6)


def test_cost_breakdown_sums_to_total(energy_prob, cw) -> None:
    """Per-term costs (weighted) add up to the total; violations list every group."""
    prob = OptimalControlProblem(cw.ode(), state_names=cw.state_names)
    prob.set_horizon(T_TRANSFER)
    prob.set_initial_state(X0)
    prob.add_lagrange_term("energy", ca.sumsqr(prob.u), weight=1e3)
    prob.add_mayer_term("miss", ca.sumsqr((prob.x - XF) / STATE_SCALE), weight=2.0)
    prob.set_scaling(states=STATE_SCALE, controls=1e-3)
    res = MultipleShooting(N=20, n_substeps=2).transcribe(prob).solve()
    assert set(res.cost_terms) == {"energy", "miss"}
    np.testing.assert_allclose(sum(res.cost_terms.values()), res.cost, rtol=1e-12)
    h = T_TRANSFER / 20
    np.testing.assert_allclose(res.cost_terms["energy"], 1e3 * h * np.sum(res.U**2), rtol=1e-9)
    assert {"dynamics", "initial_state", "state_bounds", "control_bounds"} <= set(res.violations)


def test_custom_step_hook(cw, energy_prob) -> None:
    """A user step Function (x0, u, p, dt) -> xf replaces the built-in RK map.

    Here the step is dynamics.integrators' RK4 with 8 substeps; the Lagrange integrand
    u^T u is constant on an interval, so the hook's trapezoid rule is exact and the optimum
    must equal the built-in MS with 8 substeps.
    """
    F = rk_integrator("cw_step", cw.ode(), None, 8, "rk4")
    x0, u, p, dt = ca.SX.sym("x0", 6), ca.SX.sym("u", 3), ca.SX.sym("p", 0), ca.SX.sym("dt")
    step = ca.Function("step", [x0, u, p, dt], [F(x0=x0, u=u, p=p, tf=dt)["xf"]],
                       ["x0", "u", "p", "dt"], ["xf"])  # fmt: skip
    hooked = MultipleShooting(N=20, step=step).transcribe(energy_prob).solve(PARAMS)
    builtin = MultipleShooting(N=20, n_substeps=8).transcribe(energy_prob).solve(PARAMS)
    np.testing.assert_allclose(hooked.cost, builtin.cost, rtol=1e-10)
    assert "custom step" in hooked.nlp.transcription.describe()


def test_result_as_guess_for_finer_grid(energy_prob) -> None:
    """A coarse result re-interpolated as the guess of a finer NLP converges (mesh refinement)."""
    coarse = MultipleShooting(N=10, n_substeps=2).transcribe(energy_prob).solve(PARAMS)
    fine = MultipleShooting(N=40, n_substeps=2).transcribe(energy_prob)
    res = fine.solve(PARAMS, guess=coarse)
    assert res.success and res.cost < coarse.cost
