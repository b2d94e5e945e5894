"""Tests of the docking NMPC (ocp.problems.docking.nmpc):
docking on its own prediction model, the fixed point
of the real-time iteration, warm starts, failure handling, the authority check, JIT cache.

The plant of these tests is the NMPC's own model (its RK4 map and target prediction), so
they check the controller's logic and numerics; the closed loop against the truth plant is
in tests/guidance/test_nmpc_closed_loop.py.
"""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from dynamics.rigid_body import RigidBodyParams
from guidance.control.phases import ApproachPlan, ApproachScheduler, DockingPhase
from ocp.errors import OcpDefinitionError
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.nmpc import (
    DockingNmpc,
    InfeasibleConfigurationError,
    NmpcConfig,
    NmpcGoal,
    NmpcMode,
    RtiFeedback,
    SolveStatus,
)
from ocp.problems.docking.spec import ActuatorLimits, ApproachCone, KeepOutZone, PathConstraints
from ocp.rhc.jit import JitOptions, compile_function

CHASER = RigidBodyParams(150.0, (12.0, 15.0, 18.0), "chaser")
TARGET = RigidBodyParams(800.0, (300.0, 450.0, 600.0), "target")
RADIUS = 6378137.0 + 500e3
MU = 3.986004418e14
PORT_C = (np.array([0.8, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))
PORT_T = (np.array([0.0, -1.5, 0.0]), np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0]))
MODEL = DockingModel(RADIUS, 0.0, MU, CHASER, TARGET, PORT_C, PORT_T)
ACT = ActuatorLimits(5.0, 0.5)
KEEP_OUT = KeepOutZone(5.0, margin_fraction=0.15)
CONE = ApproachCone(math.radians(25.0), math.radians(5.0))
CONS = PathConstraints(KEEP_OUT, CONE)
TUMBLE = np.radians([0.5, 1.0, 2.0])  # |Om_t| = 2.3 deg/s
N = 30


def _x0(rho: tuple[float, float, float] = (10.0, -30.0, 5.0)) -> np.ndarray:
    n = MODEL.mean_motion
    return np.concatenate([rho, np.zeros(3), [1.0, 0, 0, 0], [0, 0, n], [1.0, 0, 0, 0], TUMBLE])


@pytest.fixture(scope="module")
def rti() -> DockingNmpc:
    """RTI NMPC, N = 30 intervals of 1 s."""
    return DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=N, sample_time_s=1.0, mode=NmpcMode.RTI))


def _advance(nmpc: DockingNmpc, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """One sample of the NMPC's own model: chaser RK4 map, target prediction."""
    xc = np.asarray(nmpc.sf.chaser_step(x[:13], u)).reshape(-1)
    xc[6:10] /= np.linalg.norm(xc[6:10])
    return np.concatenate([xc, nmpc.predict_target(x[13:20])[:, 1]])


def _errors(x: np.ndarray) -> tuple[float, float, float]:
    g = MODEL.geometry_function(x=x)
    d = float(np.linalg.norm(np.asarray(g["d"])))
    a_c, a_t = (np.asarray(g[k]).reshape(3) for k in ("a_c", "a_t"))
    axis = math.degrees(math.acos(float(np.clip(-a_c @ a_t, -1.0, 1.0))))
    return d, float(np.linalg.norm(np.asarray(g["d_dot"]))), axis


def test_rti_docks_on_its_own_model(rti: DockingNmpc) -> None:
    """Open-loop sanity: on its own model (no mismatch, no noise) the RTI NMPC flies from
    31 m to the rotating hold point, switches to the glide slope and docks with the target
    tumbling at 2.3 deg/s: port error < 2 cm, closing speed < 2 cm/s, axis error < 0.5 deg;
    the chaser's centre of mass never enters the TRUE keep-out sphere (5 m) except inside
    the corridor, every sample is a converged QP and no slack is needed."""
    sch = ApproachScheduler(ApproachPlan(hold_standoff_m=6.0), MODEL, N, 1.0, KEEP_OUT,
                            CONE.half_angle_rad)  # fmt: skip
    x = _x0()
    rti.reset()
    t = 0.0
    docked = False
    for _ in range(400):
        sch.update(t, x)
        sol = rti.step(x, sch.goal(t))
        assert np.all(np.isfinite(sol.u))
        assert sol.status is SolveStatus.CONVERGED
        x = _advance(rti, x, sol.u)
        t += 1.0
        d, speed, axis = _errors(x)
        r = float(np.linalg.norm(x[:3]))
        if sch.phase is DockingPhase.APPROACH:
            assert r > KEEP_OUT.semi_axes_m[0]
        if d < 0.02 and sch.phase is DockingPhase.FINAL:
            docked = True
            break
    assert docked, f"not docked after {t} s: port distance {d:.3g} m"
    assert speed < 0.02 and axis < 0.5
    assert sol.max_slack < 1e-6


def test_rti_fixed_point_is_the_full_solution() -> None:
    """Regulation at a fixed state: repeated real-time iterations (each one Gauss-Newton step,
    no shift), started from a perturbed plan, converge to the KKT point that IPOPT finds for
    the same NLP (Diehl et al. 2005: RTI is a Newton-type method on the same optimality
    conditions). With HPIPM in 'robust' mode at 1e-8 the controls agree to 1e-3 of the
    actuator limits and the cost to 1e-5 (the QP's interior-point tolerance sets that floor;
    the default 'speed_abs' settings leave ~1 % of the limit)."""
    tight = {"mode": "robust", "res_g_max": 1e-8, "res_b_max": 1e-8, "res_d_max": 1e-8,
             "res_m_max": 1e-8, "iter_max": 100}  # fmt: skip
    rti = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=N, mode=NmpcMode.RTI, hpipm_options=tight))
    x = _x0((3.0, -12.0, 2.0))
    goal = NmpcGoal.constant(N, 6.0, keep_out=True, cone=False)
    full = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=N, mode=NmpcMode.IPOPT))
    ref = full.initialize(x, goal)
    assert ref.success
    first = rti.initialize(x, goal)
    # perturb the plan: RTI iterations must bring it back to the same fixed point
    rti._w = rti._w + 0.01 * np.sin(np.arange(rti.layout.nw))  # type: ignore[operator]
    costs = []
    for _ in range(30):
        rti.prepare(goal, x[13:20], shift=False)
        sol = rti.feedback(x)
        assert sol.success
        costs.append(sol.cost)
    lim = np.concatenate([ACT.thrust_max_N, ACT.torque_max_Nm])[:, None]
    assert np.max(np.abs(sol.U - ref.U) / lim) < 1e-3
    assert np.max(np.abs(sol.X[0:3] - ref.X[0:3])) < 1e-3  # m
    assert abs(sol.cost - ref.cost) < 1e-5 * ref.cost
    assert abs(costs[-1] - costs[-2]) < 1e-9 * ref.cost  # a fixed point
    assert first.success


def test_warm_start_reduces_iterations() -> None:
    """IPOPT warm-started from the shifted previous primal-dual solution (adaptive barrier)
    needs far fewer iterations than the cold solve of the same sample."""
    nmpc = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=N, mode=NmpcMode.IPOPT))
    goal = NmpcGoal.constant(N, 6.0, keep_out=True, cone=False)
    x = _x0()
    cold = nmpc.initialize(x, goal)
    x1 = _advance(nmpc, x, cold.u)
    warm = nmpc.step(x1, goal)
    cold_again = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=N, mode=NmpcMode.IPOPT))
    c1 = cold_again.initialize(x1, goal)
    assert warm.success and c1.success and warm.status is SolveStatus.CONVERGED
    assert warm.iterations <= c1.iterations // 3, (warm.iterations, c1.iterations)
    # a local optimum at least as good as the cold one, with the same first command (the
    # NLP is non-convex: the tails of the two plans may sit in different local minima)
    assert warm.cost <= c1.cost * 1.01
    assert np.allclose(warm.u, c1.u, atol=1e-3)


def test_forced_failure_returns_the_shifted_plan_never_nan(rti: DockingNmpc) -> None:
    """A QP limited to one interior-point iteration cannot converge: the sample reports
    FAILED, the command is the shifted previous plan's (finite, within limits), the plan
    age grows, and after N samples the plan is exhausted."""
    bad = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=N, mode=NmpcMode.RTI,
                                                   hpipm_options={"iter_max": 1}))  # fmt: skip
    goal = NmpcGoal.constant(N, 6.0, keep_out=True, cone=False)
    x = _x0()
    init = bad.initialize(x, goal)
    assert init.success
    plan_U = init.U.copy()
    for k in range(1, 4):
        x = _advance(bad, x, bad.plan[1][:, 0])  # type: ignore[index]
        sol = bad.step(x, goal)
        assert not sol.success and sol.status is SolveStatus.FAILED
        assert np.all(np.isfinite(sol.u))
        lim = np.concatenate([ACT.thrust_max_N, ACT.torque_max_Nm])
        assert np.allclose(sol.u, np.clip(plan_U[:, k], -lim, lim), rtol=0.0, atol=1e-12)
        assert np.all(np.abs(sol.u[:3]) <= 5.0 + 1e-9) and np.all(np.abs(sol.u[3:]) <= 0.5)
        assert sol.plan_age == k
    assert np.allclose(bad.plan[1][:, 0], plan_U[:, 3])  # type: ignore[index]
    for _ in range(N):
        bad.prepare(goal, x[13:20])
    assert not bad.has_plan


def test_nonfinite_state_is_a_failed_sample(rti: DockingNmpc) -> None:
    """A NaN state never reaches the solver: FAILED, finite command."""
    goal = NmpcGoal.constant(N, 6.0, keep_out=True, cone=False)
    rti.reset()
    rti.initialize(_x0(), goal)
    rti.prepare(goal, _x0()[13:20])
    x = _x0()
    x[2] = np.nan
    sol = rti.feedback(x)
    assert not sol.success and np.all(np.isfinite(sol.u))


def test_reachability_check() -> None:
    """Authority check (centripetal + Euler acceleration of the hold point on the tumbling
    target vs the thrust; horizon vs the rest-to-rest time of the final approach)."""
    nmpc = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=N))
    rep = nmpc.check_reachability(_x0(), 6.0)
    # |Om|^2 |c| with |c| ~ 8.3 m: about 1.4e-2 m/s^2, well below 5 N / 150 kg
    assert 0.005 < rep.required_acceleration_m_s2 < 0.02
    assert rep.available_acceleration_m_s2 == pytest.approx(5.0 / 150.0)
    weak = DockingNmpc(MODEL, ActuatorLimits(0.5, 0.5), CONS, NmpcConfig(N=N))
    with pytest.raises(InfeasibleConfigurationError, match="cannot follow the tumbling"):
        weak.check_reachability(_x0(), 6.0)
    short = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=4, sample_time_s=1.0))
    with pytest.raises(InfeasibleConfigurationError, match="shorter than the rest-to-rest"):
        short.check_reachability(_x0(), 6.0)


def test_bad_configuration_raises() -> None:
    """Validation with messages that name the field."""
    with pytest.raises(OcpDefinitionError, match="N = 1"):
        NmpcConfig(N=1)
    with pytest.raises(OcpDefinitionError, match="sample_time_s"):
        NmpcConfig(sample_time_s=0.0)
    with pytest.raises(OcpDefinitionError, match="mode"):
        NmpcConfig(mode="newton")  # type: ignore[arg-type]
    ecc = DockingModel(RADIUS, 0.01, MU, CHASER, TARGET, PORT_C, PORT_T)
    with pytest.raises(OcpDefinitionError, match="circular"):
        DockingNmpc(ecc, ACT, CONS, NmpcConfig(N=N))
    with pytest.raises(OcpDefinitionError, match="hold point"):
        ApproachScheduler(ApproachPlan(hold_standoff_m=1.0), MODEL, N, 1.0, KEEP_OUT)
    nmpc = DockingNmpc(MODEL, ACT, None, NmpcConfig(N=N))
    with pytest.raises(OcpDefinitionError, match="entries"):
        nmpc.parameters(np.zeros((7, N + 1)), NmpcGoal.constant(N - 1, 1.0, False, False))


def test_jit_compiles_once_and_matches(tmp_path: Path) -> None:
    """The JIT layer compiles a function once per hash (second build loads from the cache)
    and gives the same numbers as the interpreted function."""
    x = ca.SX.sym("x", 3)
    f = ca.Function("jit_probe", [x], [ca.sin(x) * ca.sumsqr(x)])
    opts = JitOptions(cache_dir=tmp_path)
    a = compile_function(f, opts)
    b = compile_function(f, opts)
    assert not a.cached and b.cached and a.library == b.library
    v = np.array([0.3, -1.2, 2.0])
    assert np.allclose(np.asarray(b.function(v)), np.asarray(f(v)), rtol=1e-14, atol=0.0)


def test_sensitivity_feedback_is_the_qp_solution_to_first_order() -> None:
    """The RTI sensitivity feedback u*(x_pred) + K_0 (x - x_pred) (Riccati gains of the QP
    with its active set frozen: the tangential predictor, Diehl et al. 2005) equals the QP
    solved at the measured state while the active set does not change: the QP is then
    linear-quadratic in the perturbation, so for state errors of 10 cm / 2 mm/s and 1 cm /
    0.2 mm/s the commands agree to 1e-6 N (measured 6e-8 and 4e-9: solver tolerance), and
    no QP runs in the latency path."""
    tight = {"mode": "robust", "res_g_max": 1e-8, "res_b_max": 1e-8, "res_d_max": 1e-8,
             "res_m_max": 1e-8, "iter_max": 100}  # fmt: skip
    cfg = dict(N=N, mode=NmpcMode.RTI, hpipm_options=tight)
    qp_nmpc = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(**cfg))  # type: ignore[arg-type]
    sens = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(rti_feedback=RtiFeedback.SENSITIVITY,
                                                    **cfg))  # type: ignore[arg-type]
    goal = NmpcGoal.constant(N, 6.0, keep_out=True, cone=False)
    x = _x0((2.0, -9.0, 1.0))
    qp_nmpc.initialize(x, goal)
    sens.initialize(x, goal)
    diffs = []
    direction = np.zeros(20)
    direction[0:3] = [1.0, -0.5, 0.3]  # position error [m]
    direction[3:6] = [0.02, 0.01, -0.01]  # velocity error [m/s]
    for eps in (1e-1, 1e-2):
        for nm in (qp_nmpc, sens):
            nm.prepare(goal, x[13:20], shift=False)
        xm = x.copy()
        xm[:13] = qp_nmpc.plan[0][:, 0] + eps * direction[:13]  # type: ignore[index]
        a = qp_nmpc.feedback(xm)
        b = sens.feedback(xm)
        assert a.success and b.success
        assert b.feedback_time_s < a.feedback_time_s  # no QP in the latency path
        diffs.append(float(np.max(np.abs(a.u - b.u))))
    assert max(diffs) < 1e-6, diffs
