"""Lie-group interval maps in a generic OCP: a rotation-matrix rigid-body slew.

State ``[vec(R), Om]`` (``R' = R Om^``, ``J Om' = (J Om) x Om + tau``, thesis eqs. 2, 4
without gravity), minimum energy rest to rest through 90 deg about a skew axis in 30 s.
With the LGVI step (Lee, Leok & McClamroch 2007) or RKMK on ``vec(R)`` (Munthe-Kaas 1998)
every interval ends at ``R_k exp(theta^)``, orthogonal to round-off; the RK4 map drifts off
SO(3) by its local error. The three minimise the same continuous problem to their order.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from dynamics.so3 import exp_so3, hat, vee
from ocp import MultipleShooting, OptimalControlProblem
from ocp.errors import OcpDefinitionError
from ocp.initial_guess import InitialGuess
from ocp.problems._common import default_solver

J = np.diag([10.0, 15.0, 20.0])  # kg m^2
AXIS = np.array([1.0, 2.0, 2.0]) / 3.0
R_F = np.asarray(exp_so3(ca.DM(0.5 * np.pi * AXIS)), dtype=float)


def _ode() -> ca.Function:
    x, u = ca.SX.sym("x", 12), ca.SX.sym("u", 3)
    R, Om = ca.reshape(x[0:9], 3, 3), x[9:12]
    Jd = ca.DM(J)
    dOm = ca.solve(Jd, ca.cross(ca.mtimes(Jd, Om), Om) + u)
    xdot = ca.vertcat(ca.vec(ca.mtimes(R, hat(Om))), dOm)
    return ca.Function("rigid_R", [x, u, ca.SX(0, 1)], [xdot], ["x", "u", "p"], ["xdot"])


def _solve(tr: MultipleShooting) -> np.ndarray:
    prob = OptimalControlProblem(_ode(), name="slew_R")
    prob.set_horizon(30.0)
    prob.set_initial_state(np.concatenate([np.eye(3).reshape(-1, order="F"), np.zeros(3)]))
    R = ca.reshape(prob.x[0:9], 3, 3)
    err = vee(ca.mtimes(ca.DM(R_F).T, R) - ca.mtimes(R.T, ca.DM(R_F))) / 2.0
    prob.add_terminal_constraint("attitude", err, 0.0, 0.0)
    prob.add_terminal_constraint("at_rest", prob.x[9:12], 0.0, 0.0)
    prob.add_lagrange_term("energy", ca.sumsqr(prob.u))
    # the eigenaxis path at constant rate as the guess (the LGVI's implicit step is solved
    # by unrolled Newton steps: it wants iterates with h |Om| well below 1)
    t = np.linspace(0.0, 30.0, 31)
    w = 0.5 * np.pi / 30.0
    Rg = [np.asarray(exp_so3(ca.DM(w * tk * AXIS)), dtype=float).reshape(-1, order="F")
          for tk in t]  # fmt: skip
    guess = InitialGuess(t, np.column_stack([np.array(Rg), np.tile(w * AXIS, (t.size, 1))]))
    res = tr.transcribe(prob, default_solver(), build="stages").solve(guess=guess)
    assert res.success
    return res.X


def _orthogonality(X: np.ndarray) -> float:
    return max(float(np.max(np.abs(x[0:9].reshape(3, 3, order="F").T
                                   @ x[0:9].reshape(3, 3, order="F") - np.eye(3))))
               for x in X)  # fmt: skip


def test_lie_group_steps_keep_R_orthogonal_along_the_solved_slew_while_rk4_drifts() -> None:
    N = 15
    rk = _solve(MultipleShooting(N, n_substeps=1))
    lgvi = _solve(MultipleShooting.lgvi(N, J))
    rkmk = _solve(MultipleShooting.lie_group(N, _ode(), attitude="rotation_matrix",
                                             attitude_at=0, rate_at=9))  # fmt: skip
    assert _orthogonality(lgvi) < 1e-12 and _orthogonality(rkmk) < 1e-12
    assert _orthogonality(rk) > 1e-8
    # the same slew: final attitude R_F (RK4's drifted R meets the skew-part condition
    # only up to its drift), and the paths agree to the schemes' accuracy
    for X, tol in ((rk, 1e-5), (lgvi, 1e-9), (rkmk, 1e-9)):
        np.testing.assert_allclose(X[-1, 0:9].reshape(3, 3, order="F"), R_F, atol=tol)
    assert np.max(np.abs(lgvi[:, 9:12] - rkmk[:, 9:12])) < 1e-3


def test_lie_group_step_errors_name_the_problem() -> None:
    with pytest.raises(OcpDefinitionError, match="lie_group"):
        MultipleShooting.lie_group(10, _ode(), attitude="quaternion", attitude_at=10)
