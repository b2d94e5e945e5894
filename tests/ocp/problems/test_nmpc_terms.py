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


def test_corridor_row_is_the_signed_distance_to_the_truth_corridor() -> None:
    """The soft corridor on the chaser's centre of mass (``NmpcConfig.corridor_half_angle_rad``)
    is, with its slack at 0, the distance ``|r| sin(th - angle)`` of the CM inside the
    corridor (apex at the target port, about its axis; negative outside), so its sign is
    the truth safety monitor's corridor test on the same cone; it is 1 (inactive) where the
    cone is switched off, and the slack relaxes it one for one."""
    import math

    from guidance.sim.safety import ApproachCone as SafetyCone
    from ocp.errors import OcpDefinitionError
    from ocp.problems.docking.nmpc import NmpcConfig
    from ocp.problems.docking.nmpc_stage import declare_problem
    from tests.ocp.problems.test_nmpc import ACT, CONS

    th = math.radians(25.0)
    prob = declare_problem(MODEL, ACT, CONS, 0.2, corridor_half_angle_rad=th)
    row = next(c for c in prob.constraints if c.name == "corridor")
    assert row.lb.tolist() == [0.0] and row.ub.tolist() == [math.inf]
    syms = ca.symvar(row.expr)
    names = [str(s) for s in syms]
    f = ca.Function("corridor", syms, [row.expr])
    apex, axis = MODEL.target_port[0], MODEL.target_port[1]
    truth = SafetyCone(apex, axis, th)
    side_dir = np.cross(axis, [0.0, 0.0, 1.0])
    rng = np.random.default_rng(7)

    def value(r_target: np.ndarray, active: float = 1.0, slack: float = 0.0) -> float:
        vals = {"cone_active": active, "corridor_slack": slack, "q_t_0": 1.0, "q_t_1": 0.0,
                "q_t_2": 0.0, "q_t_3": 0.0}  # fmt: skip
        vals.update({f"x_{i}": r_target[i] for i in range(3)})  # target at the LVLH axes
        return float(f(*[vals[n] for n in names]))

    for _ in range(40):
        ang = rng.uniform(0.0, math.radians(60.0))
        dist = rng.uniform(1.0, 9.0)
        r = apex + dist * (math.cos(ang) * axis + math.sin(ang) * side_dir)
        g = value(r)
        exact = dist * math.sin(th - ang)
        assert exact - 0.01 <= g <= exact  # the side distance is smoothed by at most 1 cm
        if abs(exact) > 0.01:
            assert (g >= 0.0) == truth.contains(r)
    outside = apex + 5.0 * (math.cos(0.8) * axis + math.sin(0.8) * side_dir)
    assert value(outside, active=0.0) == 1.0
    assert value(outside, slack=0.5) == pytest.approx(value(outside) + 0.5)
    with pytest.raises(OcpDefinitionError, match="corridor_half_angle_rad"):
        NmpcConfig(corridor_half_angle_rad=math.radians(95.0))


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf")])
def test_both_nmpc_weight_sets_refuse_a_negative_or_non_finite_weight(bad: float) -> None:
    # a weight multiplies a squared residual or an L1 slack: negative or non-finite values
    # make the QP non-convex or undefined, so both weight vectors refuse them by name
    from ocp.errors import OcpDefinitionError
    from ocp.problems.docking.nmpc_stage import NmpcWeights
    from ocp.problems.docking.vscmg_nmpc import VscmgNmpcWeights

    with pytest.raises(OcpDefinitionError, match=r"NmpcWeights\.cone_l1 = .* finite and >= 0"):
        NmpcWeights(cone_l1=bad)
    with pytest.raises(OcpDefinitionError, match=r"VscmgNmpcWeights\.servo_effort = "):
        VscmgNmpcWeights(servo_effort=bad)
    w = VscmgNmpcWeights(servo_effort=2)
    assert w.servo_effort == 2.0 and isinstance(w.servo_effort, float)
    assert w.vector().shape == (VscmgNmpcWeights.size(),) and w.vector()[0] == 2.0
