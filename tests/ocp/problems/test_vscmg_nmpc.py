"""NMPC on the VSCMG chaser model (ocp.problems.docking.vscmg_nmpc).

The case: the VSCMG docking of ``test_docking_vscmg`` (200 kg chaser with a 4-unit pyramid
of small-satellite VSCMGs, I_s = 0.02 kg m^2 at 300 rad/s, gimbal rates <= 0.05 rad/s,
singularity floor 0.3), N = 20 intervals of 1 s.

- Physics of the first command: at the synchronised docked equilibrium (target at rest in
  LVLH, i.e. spinning at the orbital rate n about its principal z axis; the chaser mated
  to its port, 2.3 m along-track from the target's centre of mass, turning with it about its
  own principal y axis; gimbals at rest at alpha = 0, where the four 6 N m s wheels cancel:
  h = 0) nothing has to act: F = 0, alpha'' = 0, Omega' = 0 is an equilibrium of the
  prediction model and zeroes every residual, so it is the optimum; the motor torques that
  hold it are zero on the wheels and, on the gimbals, the gyroscopic reaction of thesis
  eq. 64 with Om' = alpha'' = 0: ``tau_g = -(G_s - G_t)(beta.Om)(t.Om) - I_s Omega (t.Om)``,
  computed here by hand. Moved 0.3 m out along the port axis, the chaser's first thrust
  points back to the port.
- A short closed loop on the NMPC's own model with a floor the docking has to respect
  (m >= 1.0 at a start of 32/27 = 1.185): every sample's gimbal angles stay above it.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from dynamics.quaternion import quat_to_rot
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.nmpc_stage import CHASER_SLICE, MODEL_STATE, NX, NX_MODEL, TARGET_SLICE
from ocp.problems.docking.nmpc_types import NmpcConfig, NmpcGoal, NmpcMode, SolveStatus
from ocp.problems.docking.problem import docking_model
from ocp.problems.docking.spec import DockingSpec
from ocp.problems.docking.vscmg_model import stored_momentum
from ocp.problems.docking.vscmg_nmpc import VscmgDockingNmpc

sys.path.insert(0, str(Path(__file__).parent))
from test_docking_vscmg import vscmg_spec  # noqa: E402

N = 20


def _rot_to_quat(R: np.ndarray) -> np.ndarray:
    """Scalar-first unit quaternion of a proper rotation (Shepperd, trace branch and the
    largest-diagonal branches)."""
    t = np.trace(R)
    if t > 0:
        w = math.sqrt(1.0 + t) / 2.0
        return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
                         (R[1, 0] - R[0, 1]) / (4 * w)])  # fmt: skip
    i = int(np.argmax(np.diag(R)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k]) * 2.0
    q = np.zeros(4)
    q[0] = (R[k, j] - R[j, k]) / s
    q[1 + i] = s / 4.0
    q[1 + j] = (R[j, i] + R[i, j]) / s
    q[1 + k] = (R[k, i] + R[i, k]) / s
    return q if q[0] >= 0 else -q


@pytest.fixture(scope="module")
def case() -> tuple[VscmgDockingNmpc, np.ndarray]:
    """The RTI NMPC and the synchronised docked equilibrium (module docstring)."""
    spec = vscmg_spec(singularity_floor=1.0)  # m(0) = 32/27 = 1.185
    model = docking_model(spec.docking)
    nmpc = VscmgDockingNmpc(model, spec, NmpcConfig(N=N, sample_time_s=1.0, mode=NmpcMode.RTI))
    n = model.mean_motion
    pc, pt = spec.docking.chaser_port, spec.docking.target_port
    a_c, e_c = np.asarray(pc.axis), np.asarray(pc.roll_reference)
    a_t, e_t = np.asarray(pt.axis), np.asarray(pt.roll_reference)
    # mated: a_c = -a_t, e_c = e_t (chaser -> target rotation of the two port triads)
    R_ct = (np.column_stack([-a_t, e_t, np.cross(-a_t, e_t)])
            @ np.column_stack([a_c, e_c, np.cross(a_c, e_c)]).T)  # fmt: skip
    rho = np.asarray(pt.position_m) - R_ct @ np.asarray(pc.position_m)
    Om_lvlh = np.array([0.0, 0.0, n])  # LVLH w.r.t. inertial space
    x = np.concatenate([rho, np.zeros(3), _rot_to_quat(R_ct), R_ct.T @ Om_lvlh,
                        [1.0, 0.0, 0.0, 0.0], Om_lvlh, np.zeros(4), np.zeros(4),
                        np.full(4, 300.0)])  # fmt: skip
    return nmpc, x


def test_zero_command_at_the_synchronised_docked_equilibrium(
    case: tuple[VscmgDockingNmpc, np.ndarray],
) -> None:
    nmpc, x = case
    spec = nmpc.spec
    sc = spec.spacecraft
    h = np.asarray(stored_momentum(sc)(np.zeros(4), np.zeros(4), np.full(4, 300.0))).ravel()
    assert np.linalg.norm(h) < 1e-12  # the pyramid's wheels cancel at alpha = 0
    assert abs(x[MODEL_STATE["rho"]][1]) == pytest.approx(2.3) and abs(x[0]) < 1e-12
    goal = NmpcGoal.constant(N, 0.0, keep_out=False, cone=True)
    nmpc.reset()
    sols = [nmpc.initialize(x, goal), nmpc.step(x, goal)]  # cold SQP, then one RTI
    Fm = np.asarray(spec.docking.actuators.thrust_max_N)
    amax = np.concatenate([np.full(4, spec.gimbal_accel_max_rad_s2),
                           np.full(4, spec.wheel_accel_max_rad_s2)])  # fmt: skip
    for sol in sols:
        assert sol.success and sol.status is SolveStatus.CONVERGED  # zero step: converged
        assert np.max(np.abs(sol.u[:3]) / Fm) < 1e-6, sol.u
        assert np.max(np.abs(sol.u[3:]) / amax) < 1e-6, sol.u
        # the plan stays docked: the chaser does not move in LVLH
        assert np.max(np.abs(sol.X[:, :3] - x[:3])) < 1e-5
    # the motor torques holding it (thesis eqs. 64-65 with Om' = alpha'' = Omega' = 0)
    xs = np.concatenate([x[CHASER_SLICE], x[NX_MODEL:]])
    tau = nmpc.motor_torques(xs, np.zeros(3 + 8))
    Om = x[MODEL_STATE["Om_c"]]
    expected = []
    for u in sc.units:
        g = np.asarray(u.gimbal_axis)
        b = np.asarray(u.spin_axis0)
        t = np.cross(g, b)
        Jg = np.diag(u.gimbal_inertia)
        Gs, Gt = Jg[1] + u.rotor_spin_inertia, Jg[2] + u.rotor_transverse_inertia
        expected.append(-(Gs - Gt) * (b @ Om) * (t @ Om) - u.rotor_spin_inertia * 300.0 * (t @ Om))
    assert np.max(np.abs(np.asarray(expected))) > 1e-3  # the reaction is not trivial
    np.testing.assert_allclose(tau[:4], expected, rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(tau[4:], 0.0, atol=1e-14)
    assert np.allclose(nmpc.body_torque(xs, np.zeros(11)), 0.0, atol=1e-12)


def test_first_thrust_points_back_to_the_port(case: tuple[VscmgDockingNmpc, np.ndarray]) -> None:
    nmpc, x = case
    a_t = np.asarray(nmpc.spec.docking.target_port.axis)  # out of the target, target body
    xo = x.copy()
    xo[MODEL_STATE["rho"]] += 0.3 * a_t  # q_t = identity: target body = LVLH
    nmpc.reset()
    sol = nmpc.initialize(xo, NmpcGoal.constant(N, 0.0, keep_out=False, cone=True))
    assert sol.success
    R_c = np.asarray(quat_to_rot(xo[MODEL_STATE["q_c"]]), dtype=float)
    F_lvlh = R_c @ sol.u[:3]
    assert float(F_lvlh @ a_t) < -0.1 * float(np.linalg.norm(F_lvlh))


def test_short_closed_loop_stays_above_the_singularity_floor(
    case: tuple[VscmgDockingNmpc, np.ndarray],
) -> None:
    nmpc = case[0]
    spec = nmpc.spec
    model = nmpc.model
    x = np.concatenate([_start(spec.docking, model), np.zeros(4), np.zeros(4),
                        np.full(4, 300.0)])  # fmt: skip
    goal = NmpcGoal.constant(N, 12.0, keep_out=True, cone=False)
    ms, alphas = [], []
    nmpc.reset()
    for _ in range(15):
        sol = nmpc.step(x, goal)
        assert sol.success
        xc = np.asarray(nmpc.stages.step(nmpc.chaser_state(x), sol.u,
                                         nmpc.layout.node_parameters(nmpc.prepared_parameters)[0],
                                         nmpc.prepared_parameters[: nmpc.layout.n_global]),
                        dtype=float).ravel()  # fmt: skip
        xc[3:7] /= np.linalg.norm(xc[3:7])
        x = np.concatenate([xc[:NX], nmpc.predict_target(x[TARGET_SLICE])[1], xc[NX:]])
        ms.append(nmpc.singularity(x[NX_MODEL : NX_MODEL + 4]))
        alphas.append(x[NX_MODEL : NX_MODEL + 4])
    print(f"min m = {min(ms):.4f}, max |alpha| = {np.max(np.abs(alphas)):.3f} rad")
    assert min(ms) >= spec.singularity_floor
    assert np.max(np.abs(alphas)) > 0.05  # the gimbals did move


def _start(spec: DockingSpec, model: DockingModel) -> np.ndarray:
    """The DockingModel state of ``spec``'s initial states (rates as the model's)."""
    cs, ts = spec.chaser_state, spec.target_state
    nu = spec.orbit.true_anomaly_rad
    w_c = model.state_rate(cs.q_lvlh_wxyz, cs.omega_body_rad_s, cs.rates_frame, nu)
    w_t = model.state_rate(ts.q_lvlh_wxyz, ts.omega_body_rad_s, ts.rates_frame, nu)
    return np.concatenate([np.asarray(p, dtype=float).reshape(-1) for p in (
        cs.position_lvlh_m, cs.velocity_lvlh_m_s, cs.q_lvlh_wxyz, w_c, ts.q_lvlh_wxyz, w_t)])
