"""Tests of ocp.rhc.controller: the receding-horizon controller of a declared problem.

Checked against the closed form of the linear-quadratic case: for Clohessy-Wiltshire
dynamics (linear) with a quadratic cost and no active constraint, every strategy's command
is the finite-horizon discrete LQR law ``u = -K_0 x`` of the backward Riccati recursion
(Bertsekas, Dynamic Programming and Optimal Control, vol. I, sec. 4.1) on the same
discretisation: one Gauss-Newton step solves a linear-quadratic problem exactly, so the
real-time iteration is exact from the first sample on.
"""

from __future__ import annotations

import numpy as np
import pytest

from dynamics.cw import ClohessyWiltshire
from ocp.errors import OcpDefinitionError
from ocp.problem import OptimalControlProblem
from ocp.rhc.config import NmpcMode, QpBackend, RhcConfig, SolveStatus
from ocp.rhc.controller import RecedingHorizonController
from ocp.rhc.declared import RecedingHorizonStages, receding_horizon_stages

CW = ClohessyWiltshire.from_radius(6378137.0 + 500e3)
N, H = 20, 30.0
Q = np.diag([1.0, 1.0, 1.0, 100.0, 100.0, 100.0])
R = np.diag([1e4, 1e4, 1e4])
QN = 10.0 * Q


def _stages() -> RecedingHorizonStages:
    prob = OptimalControlProblem(CW.ode(), name="cw_lq")
    prob.add_least_squares_term("state", np.sqrt(np.diag(Q)) * prob.x)
    prob.add_least_squares_term("effort", np.sqrt(np.diag(R)) * prob.u)
    prob.add_least_squares_terminal_term("final", np.sqrt(np.diag(QN)) * prob.x)
    prob.set_control_bounds(-1.0, 1.0)  # never active below
    return receding_horizon_stages(prob, N, H, 2)


def _lqr_gain(st: RecedingHorizonStages) -> np.ndarray:
    """K_0 of the backward Riccati recursion on the stage's own (linear) RK map, with the
    rectangle-rule stage cost h (x'Qx + u'Ru) / 2 and the terminal cost x'QN x / 2."""
    zero_x, zero_u = np.zeros(6), np.zeros(3)

    def step(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.asarray(st.step(x, u, [], [])).ravel()

    A = np.column_stack([step(e, zero_u) for e in np.eye(6)])
    B = np.column_stack([step(zero_x, e) for e in np.eye(3)])
    P = QN
    K = np.zeros((3, 6))
    for _ in range(N):
        K = np.linalg.solve(H * R + B.T @ P @ B, B.T @ P @ A)
        P = H * Q + A.T @ P @ (A - B @ K)
    return K


@pytest.mark.parametrize(
    ("mode", "backend"),
    [(NmpcMode.RTI, QpBackend.AUTO), (NmpcMode.RTI, QpBackend.HPIPM),
     (NmpcMode.SQP, QpBackend.AUTO), (NmpcMode.IPOPT, QpBackend.AUTO)],
)  # fmt: skip
def test_every_strategy_commands_the_lqr_law(mode: NmpcMode, backend: QpBackend) -> None:
    st = _stages()
    K = _lqr_gain(st)
    ctrl = RecedingHorizonController(st, RhcConfig(N=N, sample_time_s=H, mode=mode,
                                                   qp_backend=backend))  # fmt: skip
    P = np.zeros(0)
    x = np.array([200.0, -500.0, 50.0, 0.1, 0.2, -0.05])
    ctrl.prepare(P)
    tol = 1e-6 * np.abs(K @ x).max()  # the QP solvers' tolerances, on the first command
    for k in range(6):
        out = ctrl.feedback(x)
        assert out.status is SolveStatus.CONVERGED, out.message
        assert out.iterate is not None
        u = ctrl.command
        assert u is not None
        np.testing.assert_allclose(u, -K @ x, rtol=1e-5, atol=tol, err_msg=f"sample {k}")
        x = CW.propagate(x, H, u)  # the exact plant (zero-order hold)
        ctrl.prepare(P)
    assert ctrl.plan_age == 1 and ctrl.has_plan


def test_input_bounds_follow_a_stuck_actuator_without_a_rebuild() -> None:
    """A thruster stuck at 2e-3 m/s^2 on x (lower = upper): the next plan has it (to the
    interior point's relative width of a fixed range, 1e-9)."""
    st = _stages()
    ctrl = RecedingHorizonController(st, RhcConfig(N=N, sample_time_s=H))
    x = np.array([200.0, -500.0, 50.0, 0.1, 0.2, -0.05])
    ctrl.prepare(np.zeros(0))
    ctrl.feedback(x)
    ctrl.set_input_bounds([2e-3, -1.0, -1.0], [2e-3, 1.0, 1.0])
    ctrl.prepare(np.zeros(0))
    out = ctrl.feedback(x)
    assert out.iterate is not None
    U = ctrl.layout.split(out.iterate.w)[1]
    np.testing.assert_allclose(U[:, 0], 2e-3, atol=1e-9)
    with pytest.raises(OcpDefinitionError, match="design limits"):
        ctrl.set_input_bounds([-2.0, -1.0, -1.0], [1.0, 1.0, 1.0])
    with pytest.raises(OcpDefinitionError, match="before prepare"):
        RecedingHorizonController(st, RhcConfig(N=N, sample_time_s=H)).feedback(x)
