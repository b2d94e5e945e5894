"""Optional cost terms of the docking NMPC (ocp.problems.docking.nmpc_stage).

The synchronised thrust, a physics check: a chaser at rest in the tumbling target's body
frame, thrusting ``synchronised_thrust`` (held over each step, zero-order hold) on the full
DockingModel (torque-free Euler tumble of the target, translational relative dynamics),
stays at its point of the target frame; the drift is the hold's first-order error (halves
with the step), while the free chaser drifts metres away. The per-axis L1 propellant term:
its epigraph variables are tight at the optimum.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from dynamics.integrators import rk_integrator
from dynamics.quaternion import quat_to_rot
from ocp.problems.docking.nmpc_stage import (
    CHASER_SLICE,
    TARGET_SLICE,
    synchronised_thrust,
)
from tests.ocp.problems.test_nmpc import MODEL, _x0

HORIZON_S = 30.0


def _drift(dt: float, thrust: bool) -> float:
    """|c(T) - c(0)| [m] of the chaser CM in target axes after HORIZON_S."""
    x, xt = ca.SX.sym("x", 13), ca.SX.sym("xt", 7)
    sync = ca.Function("sync", [x, xt], [synchronised_thrust(MODEL, x, xt)])
    step = rk_integrator("step", MODEL.ode(), dt, 1)
    X = _x0((0.0, -9.0, 0.0))
    Rt = np.asarray(quat_to_rot(X[13:17]))
    w_t = X[17:20] - Rt.T @ np.array([0.0, 0.0, MODEL.mean_motion])
    c0 = Rt.T @ X[0:3]
    X[3:6] = Rt @ np.cross(w_t, c0)  # at rest in the target frame
    for _ in range(int(round(HORIZON_S / dt))):
        F = np.asarray(sync(X[CHASER_SLICE], X[TARGET_SLICE])).ravel() if thrust else np.zeros(3)
        X = np.asarray(step(x0=X, u=np.concatenate([F, np.zeros(3)]), p=[])["xf"]).ravel()
    return float(np.linalg.norm(np.asarray(quat_to_rot(X[13:17])).T @ X[0:3] - c0))


def test_synchronised_thrust_holds_the_point_of_the_target_frame() -> None:
    coarse, fine = _drift(0.1, True), _drift(0.05, True)
    free = _drift(0.1, False)
    assert free > 1.0  # 2.3 deg/s about a non-principal axis, 9 m out
    assert fine < 5e-3 * free
    assert coarse / fine == pytest.approx(2.0, rel=0.05)  # zero-order hold: first order


def test_propellant_term_prices_the_per_axis_thrust() -> None:
    """With the L1 propellant term built in and priced, its auxiliary controls are tight at
    the optimum: p_i = |F_i| / F_max,i on every interval (an exact L1 epigraph), so the cost
    the NLP minimises is the per-axis propellant integral."""
    from ocp.problems.docking.nmpc import DockingNmpc, NmpcConfig, NmpcGoal
    from ocp.problems.docking.nmpc_stage import NU_PHYS, NmpcWeights
    from tests.ocp.problems.test_nmpc import ACT, CONS

    cfg = NmpcConfig(N=20, propellant_l1=True, weights=NmpcWeights(propellant=0.1))
    nmpc = DockingNmpc(MODEL, ACT, CONS, cfg)
    assert nmpc.sf.nu == NU_PHYS + nmpc.sf.ns + 3
    sol = nmpc.initialize(_x0(), NmpcGoal.constant(20, 7.0, True, False))
    assert sol.success
    _, U = nmpc.layout.split(nmpc.iterate.w)  # type: ignore[union-attr]
    F = U[:, :3] / np.asarray(ACT.thrust_max_N, dtype=float)
    p = U[:, NU_PHYS + nmpc.sf.ns :]
    assert np.abs(F).max() > 0.05  # it thrusts
    np.testing.assert_allclose(p, np.abs(F), atol=1e-6)
