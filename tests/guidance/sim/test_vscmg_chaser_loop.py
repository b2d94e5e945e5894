"""The VSCMG chaser truth in closed loop (guidance.plant.vscmg_chaser, .sim.vscmg_chaser_loop).

- First integrals: with zero thrust, no gravity and no disturbance every motor torque is
  internal, so the Euler-Poincare equations of hub + gimbals + wheels conserve the inertial
  angular momentum R Pi (thesis eq. 66; the reduced Lagrangian is SO(3)-invariant, Noether)
  and the linear momentum M R nu, whatever the units do: here random gimbal and wheel
  torques on a pyramid with rotor offset 1 cm, gimbals 0.2 m off the hub centre of mass and
  bearing friction. Measured: |R Pi - R Pi_0| <= 1.8e-8 N m s over 10 s (|R Pi| = 1.5 N m s,
  CVODES rtol 1e-10), linear momentum 4e-11 relative.
- A tracked slew: a quaternion PD torque command realised by the singularity-robust
  steering law and the gimbal servo, through the drive limits and noisy gimbal angles:
  the attitude converges and the singularity measure m = det(C C^T) of the gimbal-torque
  directions never falls below the floor 0.3 (it starts at 32/27).
- The drive limits: a wheel at its speed bound gets no torque driving it further out, a
  gimbal at its rate limit none speeding it up; thrust and motor torques are clipped.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dynamics.errors import ModelParameterError
from dynamics.vscmg import Friction, VscmgMode, VscmgSpacecraft
from dynamics.vscmg_chaser import VscmgChaser
from dynamics.vscmg_geometry import SMALLSAT_UNIT, pyramid_array
from guidance.control.attitude import QuaternionPD
from guidance.control.base import ControlDecision
from guidance.control.steering import GimbalRateServo, VscmgSteering
from guidance.control.vscmg_realisation import VscmgChaserController, VscmgTorqueRealisation
from guidance.plant.vscmg_chaser import VscmgChaserTruth, VscmgDriveLimits
from guidance.sim.vscmg_chaser_loop import simulate_vscmg_chaser

FLOOR = 0.3


def _chaser() -> VscmgChaser:
    unit = dataclasses.replace(SMALLSAT_UNIT, rotor_offset=0.01)
    sc = VscmgSpacecraft(hub_mass=50.0, hub_inertia=np.diag([10.0, 12.0, 8.0]),
                         units=pyramid_array(unit, mount_radius_m=0.2),
                         friction=Friction(0.001, 0.0, 1e-5, 0.0))  # fmt: skip
    return VscmgChaser(sc)


def _limits(sigma: float = 0.0) -> VscmgDriveLimits:
    return VscmgDriveLimits(thrust_max_N=1.0, gimbal_torque_max_Nm=1.0,
                            wheel_torque_max_Nm=0.05, gimbal_rate_max_rad_s=1.0,
                            wheel_speed_bounds_rad_s=(200.0, 400.0),
                            gimbal_angle_sigma_rad=sigma)  # fmt: skip


class _RandomMotors:
    """Random gimbal and wheel torques, zero thrust (internal torques only)."""

    sample_time = None

    def __init__(self, nx: int) -> None:
        self.measurement_size, self.control_size = nx, 11
        self.rng = np.random.default_rng(1)

    def reset(self, t0: float, measurement: np.ndarray) -> None:
        pass

    def step(self, t: float, measurement: np.ndarray) -> ControlDecision:
        u = np.concatenate([np.zeros(3), self.rng.uniform(-0.2, 0.2, 4),
                            self.rng.uniform(-0.05, 0.05, 4)])  # fmt: skip
        return ControlDecision(u, control_size=11)


def test_internal_torques_conserve_the_inertial_momenta_of_hub_gimbals_and_wheels() -> None:
    ch = _chaser()
    truth = VscmgChaserTruth(ch, _limits())
    x0 = ch.state(b=[7e6, 0.0, 0.0], v=[0.0, 7500.0, 0.0], Om=[0.01, -0.02, 0.005],
                  alpha=[0.1, -0.2, 0.3, 0.0], gamma_dot=300.0)  # fmt: skip
    run = simulate_vscmg_chaser(_RandomMotors(ch.nx), truth, x0, np.arange(0.0, 10.0 + 1e-9, 0.1))
    # the units did move: momentum went back and forth between hub and units
    Om = run.x[:, ch.state_slices["Om"]]
    assert np.ptp(Om, axis=0).max() > 1e-3
    H, P = run.H_inertial, run.p_inertial
    assert np.linalg.norm(H[0]) > 1.0
    assert np.abs(H - H[0]).max() < 1e-7  # N m s, integrator tolerance
    assert np.abs(P - P[0]).max() < 1e-9 * np.linalg.norm(P[0])


def test_tracked_slew_realised_by_steering_and_servo_stays_above_the_singularity_floor() -> None:
    ch = _chaser()
    sc = ch.spacecraft
    truth = VscmgChaserTruth(ch, _limits(sigma=1e-4))
    half = math.radians(15.0)
    axis = np.array([0.0, 0.6, 0.8])
    qf = np.concatenate([[math.cos(half)], math.sin(half) * axis])
    pd = QuaternionPD(sc, kp_Nm=6.0, kd_Nms=15.0, q_ref_wxyz=qf)

    def law(t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(3), pd(t, np.asarray(ch.vscmg_state(x), dtype=float).ravel())

    real = VscmgTorqueRealisation(ch, VscmgSteering(sc), GimbalRateServo(sc, bandwidth_rad_s=5.0),
                                  gimbal_rate_max_rad_s=1.0)  # fmt: skip
    run = simulate_vscmg_chaser(VscmgChaserController(law, real), truth,
                                ch.state(gamma_dot=300.0), np.arange(0.0, 24.0 + 1e-9, 0.1))
    q = run.x[:, 3:7]
    err = np.degrees(2.0 * np.arccos(np.clip(np.abs(q @ qf), 0.0, 1.0)))
    assert err[0] == pytest.approx(30.0)
    assert err[-1] < 1.0, err[-1]
    assert np.min(run.singularity) >= FLOOR
    ad = np.abs(run.x[:, ch.state_slices["alpha_dot"]])
    assert ad.max() <= 1.0 + 0.05  # the realisation keeps the commanded rates in the limit
    assert np.abs(run.H_inertial - run.H_inertial[0]).max() < 1e-7


def test_drive_limits_saturate_wheels_gimbals_thrust_and_torques() -> None:
    ch = _chaser()
    truth = VscmgChaserTruth(ch, _limits())
    x = ch.state(alpha_dot=[1.2, -1.2, 0.5, 0.0], gamma_dot=[400.0, 200.0, 300.0, 300.0])
    u = np.concatenate([[2.0, -0.5, -3.0], [0.5, -0.5, 0.5, 5.0], [0.01, -0.01, 0.2, -0.01]])
    out = truth.apply_limits(x, u)
    np.testing.assert_allclose(out.u_applied[0:3], [1.0, -0.5, -1.0])
    # gimbals 0 and 1 at their rate limit, pushed further: no torque; gimbal 3 clipped
    np.testing.assert_allclose(out.u_applied[3:7], [0.0, 0.0, 0.5, 1.0])
    # wheel 0 at its top speed, wheel 1 at its lowest, pushed out: no torque; wheel 2 clipped
    np.testing.assert_allclose(out.u_applied[7:11], [0.0, 0.0, 0.05, -0.01])
    assert out.wheel_speed_limited.tolist() == [True, True, False, False]
    assert out.gimbal_rate_limited.tolist() == [True, True, False, False]
    # torques that bring a saturated unit back are applied
    back = truth.apply_limits(x, np.concatenate([[0.0] * 3, [-0.5, 0.5, 0, 0],
                                                 [-0.01, 0.01, 0, 0]]))
    np.testing.assert_allclose(back.u_applied[3:], [-0.5, 0.5, 0, 0, -0.01, 0.01, 0, 0])
    # gimbal-angle noise: zero-mean with the stated sigma, nothing else touched
    sigma = 1e-3
    noisy = VscmgChaserTruth(ch, _limits(sigma))
    rng = np.random.default_rng(5)
    d = np.array([noisy.measure(x, rng) - x for _ in range(2000)])
    a = ch.state_slices["alpha"]
    assert np.abs(np.delete(d, np.r_[a], axis=1)).max() == 0.0
    assert abs(np.std(d[:, a]) / sigma - 1.0) < 0.05 and abs(np.mean(d[:, a])) < 1e-4
    with pytest.raises(ModelParameterError, match="VscmgMode.VSCMG"):
        wheels = VscmgSpacecraft(50.0, np.eye(3), pyramid_array(), mode=VscmgMode.REACTION_WHEEL)
        VscmgChaserTruth(VscmgChaser(wheels), _limits())
