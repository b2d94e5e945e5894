"""Tests of the docking NMPC (ocp.problems.docking.nmpc):
docking on its own prediction model, the fixed point
of the real-time iteration, warm starts, failure handling, the authority check, JIT cache.

The plant of these tests is the NMPC's own model (its RK4 map and target prediction), so
they check the controller's logic and numerics; the closed loop against the truth plant is
in tests/guidance/control/test_nmpc_closed_loop.py.
"""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from dynamics.quaternion import rot_to_quat
from dynamics.rigid_body import RigidBodyParams
from guidance.control.phases import ApproachPlan, ApproachScheduler, DockingPhase, hold_point
from ocp.errors import OcpDefinitionError, SolverOptionError
from ocp.jit import JitOptions, compile_function
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.nmpc import (
    DockingNmpc,
    InfeasibleConfigurationError,
    NmpcConfig,
    NmpcGoal,
    NmpcMode,
    RtiFeedback,
    SolveStatus,
    rti_qp,
)
from ocp.problems.docking.nmpc_stage import CHASER_SLICE, CHASER_STATE, MODEL_STATE, TARGET_SLICE
from ocp.problems.docking.spec import ActuatorLimits, ApproachCone, KeepOutZone, PathConstraints
from ocp.rhc.controller import RecedingHorizonController
from ocp.rhc.layout import PrimalDual, StageLayout
from ocp.rhc.strategies import (
    RealTimeIteration,
    SensitivityRti,
    SequentialQp,
    WarmNlpsol,
)
from ocp.solvers import SolverConfig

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
    xc = np.asarray(nmpc.sf.chaser_step(x[CHASER_SLICE], u)).reshape(-1)
    xc[CHASER_STATE["q_c"]] /= np.linalg.norm(xc[CHASER_STATE["q_c"]])
    out = x.copy()
    out[CHASER_SLICE] = xc
    out[TARGET_SLICE] = nmpc.predict_target(x[TARGET_SLICE])[1]
    return out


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
        r = float(np.linalg.norm(x[MODEL_STATE["rho"]]))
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
    rti = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=N, mode=NmpcMode.RTI, qp=rti_qp(tight)))
    x = _x0((3.0, -12.0, 2.0))
    goal = NmpcGoal.constant(N, 6.0, keep_out=True, cone=False)
    full = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=N, mode=NmpcMode.IPOPT))
    ref = full.initialize(x, goal)
    assert ref.success
    first = rti.initialize(x, goal)
    # perturb the plan: RTI iterations must bring it back to the same fixed point
    it = rti._plan
    assert it is not None
    rti._plan = PrimalDual(it.w + 0.01 * np.sin(np.arange(rti.layout.nw)), it.lam_x, it.lam_g)
    costs = []
    for _ in range(30):
        rti.prepare(goal, x[TARGET_SLICE], shift=False)
        sol = rti.feedback(x)
        assert sol.success
        costs.append(sol.cost)
    lim = np.concatenate([ACT.thrust_max_N, ACT.torque_max_Nm])
    assert np.max(np.abs(sol.U - ref.U) / lim) < 1e-3
    rho = CHASER_STATE["rho"]
    assert np.max(np.abs(sol.X[:, rho] - ref.X[:, rho])) < 1e-3  # m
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
                                                   qp=rti_qp({"iter_max": 1})))  # fmt: skip
    goal = NmpcGoal.constant(N, 6.0, keep_out=True, cone=False)
    x = _x0()
    init = bad.initialize(x, goal)
    assert init.success
    plan_U = init.U.copy()
    for k in range(1, 4):
        x = _advance(bad, x, bad.plan[1][0])  # type: ignore[index]
        sol = bad.step(x, goal)
        assert not sol.success and sol.status is SolveStatus.FAILED
        assert np.all(np.isfinite(sol.u))
        lim = np.concatenate([ACT.thrust_max_N, ACT.torque_max_Nm])
        assert np.allclose(sol.u, np.clip(plan_U[k], -lim, lim), rtol=0.0, atol=1e-12)
        assert np.all(np.abs(sol.u[:3]) <= 5.0 + 1e-9) and np.all(np.abs(sol.u[3:]) <= 0.5)
        assert sol.plan_age == k
    assert np.allclose(bad.plan[1][0], plan_U[3])  # type: ignore[index]
    for _ in range(N):
        bad.prepare(goal, x[TARGET_SLICE])
    assert not bad.has_plan


def test_nonfinite_state_is_a_failed_sample(rti: DockingNmpc) -> None:
    """A NaN state never reaches the solver: FAILED, finite command."""
    goal = NmpcGoal.constant(N, 6.0, keep_out=True, cone=False)
    rti.reset()
    rti.initialize(_x0(), goal)
    rti.prepare(goal, _x0()[TARGET_SLICE])
    x = _x0()
    x[MODEL_STATE["rho"].start + 2] = np.nan
    sol = rti.feedback(x)
    assert not sol.success and np.all(np.isfinite(sol.u))


def test_feedback_takes_either_quaternion_sign_of_the_measured_state(rti: DockingNmpc) -> None:
    """``q`` and ``-q`` are one attitude: a plan whose quaternions are in the ``w < 0``
    hemisphere (a chaser turned past 180 deg, continuous in time) fed the canonical
    measurement (``w >= 0``) gives the same command as fed its own sign, because
    :meth:`DockingNmpc.feedback` aligns the measured quaternions with the prepared plan.
    The same QP fed the opposite sign unaligned (the engine's feedback directly) is asked
    for a jump of 2 in ``q_c`` and commands something else."""
    goal = NmpcGoal.constant(N, 6.0, keep_out=True, cone=False)
    x0 = _x0()  # the target at the LVLH axes; the chaser held at the goal, synchronised
    x0[MODEL_STATE["rho"]] = hold_point(MODEL, 6.0)
    w_rel = TUMBLE - np.array([0.0, 0.0, MODEL.mean_motion])
    x0[MODEL_STATE["v"]] = np.cross(w_rel, x0[MODEL_STATE["rho"]])
    x0[MODEL_STATE["q_c"]] = np.asarray(rot_to_quat(MODEL.docked_rotation)).reshape(4)
    x0[MODEL_STATE["Om_c"]] = MODEL.docked_rotation.T @ TUMBLE
    for name in ("q_c", "q_t"):
        x0[MODEL_STATE[name]] *= -1.0  # the plan's hemisphere: w < 0
    u = []
    for flip in (False, True, None):
        rti.reset()
        init = rti.initialize(x0, goal)
        assert init.success
        x1 = _advance(rti, x0, init.u)
        rti.prepare(goal, x1[TARGET_SLICE])
        xm = x1.copy()
        if flip is not False:
            for name in ("q_c", "q_t"):
                xm[MODEL_STATE[name]] *= -1.0  # the other sign
        if flip is None:  # the engine's feedback, without the alignment
            out = RecedingHorizonController.feedback(rti, xm[CHASER_SLICE])
            assert out.iterate is not None
            u.append(rti.layout.split(out.iterate.w)[1][0, :6])
        else:
            sol = rti.feedback(xm)
            assert sol.success
            u.append(sol.u)
    u_plan_sign, u_canonical, u_unaligned = u
    # equal to the QP's tolerance (each QP is warm-started from the one before)
    assert np.allclose(u_canonical, u_plan_sign, rtol=0.0, atol=1e-3), (u_canonical, u_plan_sign)
    assert np.max(np.abs(u_unaligned - u_plan_sign)) > 0.1, (u_unaligned, u_plan_sign)


def test_reachability_check() -> None:
    """Authority check (centripetal + Euler acceleration of the hold point on the tumbling
    target vs the thrust; horizon vs the rest-to-rest time of the final approach)."""
    nmpc = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=N))
    rep = nmpc.check_reachability(_x0(), 6.0)
    # |Om|^2 |c| with |c| ~ 8.3 m: about 1.4e-2 m/s^2, well below 5 N / 150 kg
    assert 0.005 < rep.required_acceleration_m_s2 < 0.02
    assert rep.available_acceleration_m_s2 == pytest.approx(5.0 / 150.0)
    # the synchronised docked state (c ~ 2.3 m: ~4e-3 m/s^2) is the hard limit
    weak = DockingNmpc(MODEL, ActuatorLimits(0.05, 0.5), CONS, NmpcConfig(N=N))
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
    for tol in (0.0, -1e-3, math.nan, math.inf, True):
        with pytest.raises(OcpDefinitionError, match="rti_gap_tol"):
            NmpcConfig(rti_gap_tol=tol)  # type: ignore[arg-type]
    nmpc = DockingNmpc(MODEL, ACT, None, NmpcConfig(N=N))
    with pytest.raises(OcpDefinitionError, match="entries"):
        nmpc.parameters(np.zeros((7, N + 1)), NmpcGoal.constant(N - 1, 1.0, False, False))


def test_an_rti_step_that_leaves_shooting_gaps_goes_on_with_sqp_iterations() -> None:
    """A goal that turns the plan over within one sample (the hold point 6 m out, then the
    docking point with the cone) is beyond one Gauss-Newton step: the pure RTI's plan keeps
    shooting gaps of second order in its step, well above ``rti_gap_tol``; with the
    tolerance the same sample goes on with SQP iterations (on the RTI's QP) to a plan whose
    gaps are within it: the solution that repeated real-time iterations of that sample
    reach (the command to 1e-3 of the limits, the planned positions to 1 mm). A sample
    whose RTI step keeps the gaps small is not refined, nor is any while ``refine_gaps``
    is off."""
    x = _x0((3.0, -12.0, 2.0))
    hold = NmpcGoal.constant(N, 6.0, keep_out=True, cone=False)
    dock = NmpcGoal.constant(N, 0.0, keep_out=False, cone=True)
    rti = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=N, rti_gap_tol=None))
    refined = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=N, rti_gap_tol=1e-3))
    assert rti.gap_refinement is None and refined.gap_refinement is not None
    sols = []
    for nm in (rti, refined):
        assert nm.initialize(x, hold).success
        nm.prepare(hold, x[TARGET_SLICE], shift=False)
        assert nm.feedback(x).max_gap < 1e-3  # a settled plan: nothing to refine
        assert nm.gap_refinements == 0
        nm.prepare(dock, x[TARGET_SLICE], shift=False)
        sols.append(nm.feedback(x))
    one, ref = sols
    assert one.success and one.iterations == 1
    assert one.max_gap > 5e-3  # the linearisation did not hold over the step
    assert ref.success and ref.status is SolveStatus.CONVERGED
    assert refined.gap_refinements == 1 and ref.iterations > 1
    assert ref.max_gap <= 1e-3
    for _ in range(15):  # the RTI's own iterations on the same sample
        rti.prepare(dock, x[TARGET_SLICE], shift=False)
        fixed = rti.feedback(x)
    lim = np.concatenate([ACT.thrust_max_N, ACT.torque_max_Nm])
    assert np.max(np.abs(ref.u - fixed.u) / lim) < 1e-3
    rho = CHASER_STATE["rho"]
    assert np.max(np.abs(ref.X[:, rho] - fixed.X[:, rho])) < 1e-3  # m
    assert np.max(np.abs(one.X[:, rho] - fixed.X[:, rho])) > 1e-2  # one step was not there
    refined.refine_gaps = False
    refined.prepare(hold, x[TARGET_SLICE], shift=False)
    assert refined.feedback(x).max_gap > 1e-3 and refined.gap_refinements == 1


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


def test_sensitivity_feedback_is_the_qp_solution_to_first_order(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The RTI sensitivity feedback u*(x_pred) + K_0 (x - x_pred) (Riccati gains of the QP
    with its active set frozen: the tangential predictor, Diehl et al. 2005) equals the QP
    solved at the measured state while the active set does not change: the QP is then
    linear-quadratic in the perturbation, so for state errors of 10 cm / 2 mm/s and 1 cm /
    0.2 mm/s the commands agree to 1e-6 N (measured 6e-8 and 4e-9: solver tolerance), and
    no QP runs in the latency path (the QP solver is disabled during the feedback)."""
    tight = {"mode": "robust", "res_g_max": 1e-8, "res_b_max": 1e-8, "res_d_max": 1e-8,
             "res_m_max": 1e-8, "iter_max": 100}  # fmt: skip
    cfg = dict(N=N, mode=NmpcMode.RTI, qp=rti_qp(tight))
    qp_nmpc = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(**cfg))  # type: ignore[arg-type]
    sens = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(rti_feedback=RtiFeedback.SENSITIVITY,
                                                    **cfg))  # type: ignore[arg-type]
    assert isinstance(sens.strategy, SensitivityRti)
    goal = NmpcGoal.constant(N, 6.0, keep_out=True, cone=False)
    x = _x0((2.0, -9.0, 1.0))
    qp_nmpc.initialize(x, goal)
    sens.initialize(x, goal)
    diffs = []
    direction = np.zeros(20)
    direction[MODEL_STATE["rho"]] = [1.0, -0.5, 0.3]  # position error [m]
    direction[MODEL_STATE["v"]] = [0.02, 0.01, -0.01]  # velocity error [m/s]

    def no_qp(*args: object, **kwargs: object) -> None:
        raise AssertionError("a QP was solved in the sensitivity feedback")

    for eps in (1e-1, 1e-2):
        for nm in (qp_nmpc, sens):
            nm.prepare(goal, x[TARGET_SLICE], shift=False)
        xm = x.copy()
        xm[CHASER_SLICE] = qp_nmpc.plan[0][0] + eps * direction[CHASER_SLICE]  # type: ignore[index]
        a = qp_nmpc.feedback(xm)
        with monkeypatch.context() as mp:
            mp.setattr(sens.strategy.qp, "feedback", no_qp)
            b = sens.feedback(xm)
        assert a.success and b.success
        diffs.append(float(np.max(np.abs(a.u - b.u))))
    assert max(diffs) < 1e-6, diffs


@pytest.mark.parametrize(
    ("mode", "feedback", "strategy"),
    [
        (NmpcMode.RTI, RtiFeedback.QP, RealTimeIteration),
        (NmpcMode.RTI, RtiFeedback.SENSITIVITY, SensitivityRti),
        (NmpcMode.SQP, RtiFeedback.QP, SequentialQp),
        (NmpcMode.IPOPT, RtiFeedback.QP, WarmNlpsol),
        (NmpcMode.FATROP, RtiFeedback.QP, WarmNlpsol),
    ],
)
def test_each_mode_has_its_strategy(mode: NmpcMode, feedback: RtiFeedback, strategy: type) -> None:
    """The controller picks one strategy object per mode at construction."""
    nmpc = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=4, mode=mode, rti_feedback=feedback))
    assert isinstance(nmpc.strategy, strategy)


def test_solver_options_are_typed_and_checked() -> None:
    """Solver options go through SolverConfig / QpConfig: an unknown HPIPM option is
    rejected by name, a solver of the wrong kind for the mode is refused."""
    with pytest.raises(SolverOptionError, match="iter_maxx"):
        rti_qp({"iter_maxx": 3})
    with pytest.raises(OcpDefinitionError, match="FATROP"):
        NmpcConfig(mode=NmpcMode.FATROP, solver=SolverConfig.ipopt())
    with pytest.raises(OcpDefinitionError, match="qp="):
        NmpcConfig(mode=NmpcMode.RTI, solver=SolverConfig.ipopt())
    cfg = NmpcConfig(mode=NmpcMode.IPOPT, solver=SolverConfig.ipopt({"max_iter": 7}))
    assert cfg.solver is not None and cfg.solver.options["max_iter"] == 7


def test_fatrop_mode_solves_the_same_sample_as_ipopt() -> None:
    """The FATROP strategy (structure detection 'auto', warm start from the shifted plan)
    converges on a warm sample to the same first command as the IPOPT strategy: both solve
    the same NLP to a KKT tolerance of 1e-6 from the same start."""
    goal = NmpcGoal.constant(15, 6.0, keep_out=True, cone=False)
    x = _x0()
    sols = []
    for mode in (NmpcMode.IPOPT, NmpcMode.FATROP):
        nmpc = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=15, mode=mode))
        assert nmpc.initialize(x, goal).success
        sols.append(nmpc.step(x, goal))
    ipopt, fatrop = sols
    assert fatrop.success and fatrop.status is SolveStatus.CONVERGED, fatrop.message
    assert np.allclose(fatrop.u, ipopt.u, atol=1e-3)


def test_stage_layout_shift_moves_every_block_one_interval() -> None:
    """The generic receding-horizon layout (ocp.rhc.layout): split/join are inverse, and the
    shift moves x_{k+1}, u_{k+1} to stage k, repeats the last control, appends the new
    x_N; the row multipliers move by one stage and the last stage's is repeated."""
    lay = StageLayout(N=4, nx=2, nu=3, nc=1, n_node=2, n_global=1)
    X = np.arange(2.0 * 5).reshape(5, 2)
    U = 100.0 + np.arange(3.0 * 4).reshape(4, 3)
    w = lay.join(X, U)
    assert lay.nw == w.size == 4 * 5 + 2
    X2, U2 = lay.split(w)
    assert np.array_equal(X2, X) and np.array_equal(U2, U)
    x_new = np.array([-1.0, -2.0])
    Xs, Us = lay.split(lay.shift_w(w, x_new))
    assert np.array_equal(Xs[:4], X[1:]) and np.array_equal(Xs[4], x_new)
    assert np.array_equal(Us[:3], U[1:]) and np.array_equal(Us[3], U[3])
    lam_g = np.arange(float(lay.ng))
    shifted = lay.shift_lam_g(lam_g)
    m = lay.nx + lay.nc
    assert np.array_equal(shifted[:-m], lam_g[m:]) and np.array_equal(shifted[-m:], lam_g[-m:])
    nodes = np.arange(2.0 * 5).reshape(5, 2)
    P = lay.join_parameters([7.0], nodes)
    assert P.size == lay.npar and P[0] == 7.0
    assert np.array_equal(lay.node_parameters(P), nodes)


@pytest.mark.parametrize("backend", ["riccati", "hpipm"])
def test_command_bounds_per_solve_pin_a_stuck_thruster(backend: str) -> None:
    """A thruster stuck at 0.4 N on the body z axis, reported to the NMPC as the bounds
    F_z in [0.4, 0.4] (``set_command_bounds``, no rebuild): from the next sample every
    command has F_z = 0.4 N exactly (to the QP's tolerance) and the others stay within the
    design limits, with either QP backend; bounds outside the design limits are refused."""
    nmpc = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=20, mode=NmpcMode.RTI,
                                                    qp_backend=backend))  # fmt: skip
    goal = NmpcGoal.constant(20, 6.0, keep_out=True, cone=False)
    x = _x0((3.0, -12.0, 2.0))
    sol = nmpc.initialize(x, goal)
    lo, hi = nmpc.design_command_bounds
    stuck_lo, stuck_hi = lo.copy(), hi.copy()
    stuck_lo[2] = stuck_hi[2] = 0.4
    nmpc.set_command_bounds(stuck_lo, stuck_hi)
    for _ in range(6):
        x = _advance(nmpc, x, sol.u)
        nmpc.prepare(goal, x[TARGET_SLICE])
        sol = nmpc.feedback(x)
        assert sol.success, sol.status
        assert abs(sol.u[2] - 0.4) < 1e-5
        assert np.all(sol.u >= lo - 1e-6) and np.all(sol.u <= hi + 1e-6)
    assert np.all(np.abs(sol.U[:, 2] - 0.4) < 1e-5)  # the whole plan knows it
    with pytest.raises(OcpDefinitionError, match="design limits"):
        nmpc.set_command_bounds(lo - 1.0, hi)
    with pytest.raises(OcpDefinitionError, match="6 entries"):
        nmpc.set_command_bounds(lo[:3], hi[:3])
