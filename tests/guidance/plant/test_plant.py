"""Physics tests of the truth plant (guidance.plant): invariants, analytic thrust responses,
relative motion against CW and the exact nonlinear model, actuator rules, sensor statistics,
docking-port geometry and the refusal of non-finite commands."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from dynamics.batched import quat_positive
from dynamics.cw import ClohessyWiltshire
from dynamics.errors import DimensionError, ModelParameterError
from dynamics.gravity import EARTH, GravityModel
from dynamics.integrators import propagate
from dynamics.quaternion import quat_conj, quat_exp, quat_log, quat_mul, quat_to_rot, rot_to_quat
from dynamics.relative_nonlinear import CircularRelativeMotion
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams, TumblingTarget
from guidance.plant import (
    ActuatorModel,
    BodyState,
    DockingPort,
    InitialConditions,
    MinImpulseRule,
    ModelMismatch,
    NonFiniteCommandError,
    PlantState,
    SensorModel,
    TruthPlant,
    TruthPlantConfig,
    circular_orbit,
)

CHASER = RigidBodyParams(150.0, (12.0, 15.0, 18.0), "chaser")
TARGET = RigidBodyParams(800.0, (300.0, 450.0, 600.0), "target")
ALT = 500e3
A = EARTH.radius + ALT
N_MEAN = EARTH.mean_motion(A)
PERIOD = 2.0 * math.pi / N_MEAN
TUMBLE = math.radians(3.0) * np.array([1.0, -2.0, 3.0]) / math.sqrt(14.0)


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.asarray(quat_to_rot(quat_exp(angle * axis)))


def _q(R: np.ndarray) -> np.ndarray:
    return np.asarray(rot_to_quat(R)).reshape(4)


def _drift_free(rho0: np.ndarray) -> InitialConditions:
    """CW drift-free relative orbit (vy = -2 n x) about an ISS-like target that tumbles."""
    return InitialConditions(
        circular_orbit(ALT, math.radians(51.6)),
        rho0,
        (0.0, -2.0 * N_MEAN * rho0[0], 0.0),
        target_rate_body_rad_s=TUMBLE,
    )


def _free_space_state(R_c: np.ndarray, v_c: np.ndarray, Om_c: np.ndarray) -> PlantState:
    """A plant state away from any attracting body (for gravity='none')."""
    b_t, v_t = np.array([7.0e6, 0.0, 0.0]), np.array([0.0, 7.5e3, 0.0])
    xc = np.concatenate([b_t + [0.0, -50.0, 0.0], _q(R_c), v_c, Om_c])
    xt = np.concatenate([b_t, [1.0, 0.0, 0.0, 0.0], v_t, np.zeros(3)])
    return PlantState.from_vector(0.0, np.concatenate([xc, xt]))


# --------------------------------------------------------------------------- model


def test_plant_ode_is_thesis_form_in_inertial_velocity() -> None:
    """The plant's inertial-velocity ODE is thesis eqs. 1-6 (equations.md §2) rewritten
    through v = R nu: b' = R nu, v' = R (nu' + Om x nu), same q' and Om', for both bodies
    under full-body + J2 gravity, chaser control and disturbances on both."""
    cfg = TruthPlantConfig(CHASER, TARGET)
    plant = TruthPlant(cfg, _drift_free(np.array([20.0, -100.0, 10.0])))
    rng = np.random.default_rng(3)
    chaser = RigidBody6DOF(CHASER, gravity=GravityModel.FULL_BODY_J2)
    target = TumblingTarget(TARGET, gravity=GravityModel.FULL_BODY_J2)
    s = plant.state
    q_c = quat_exp(rng.normal(size=3))
    s_c = s.chaser._replace(q_wxyz=q_c, R=quat_to_rot(q_c), Om=rng.normal(size=3) * 0.1)
    u, p = rng.normal(size=6), rng.normal(size=12)
    x = np.concatenate([s_c.b, q_c, s_c.v, s_c.Om, s.x[13:26]])
    xdot = np.asarray(plant.ode(x, u, p)).reshape(-1)
    cases: tuple[tuple[RigidBody6DOF, BodyState, np.ndarray, np.ndarray], ...] = (
        (chaser, s_c, u, p[0:6]), (target, s.target, np.zeros(0), p[6:12]))
    for k, (model, body, uu, pp) in enumerate(cases):
        R = quat_to_rot(body.q_wxyz)
        nu = R.T @ body.v
        xth = np.concatenate([body.b, body.q_wxyz, nu, body.Om])
        d = np.asarray(model.ode()(xth, uu, pp)).reshape(-1)
        got = xdot[13 * k : 13 * k + 13]
        np.testing.assert_allclose(got[0:3], d[0:3], rtol=1e-12, atol=1e-11)  # |v| ~ 8e3
        np.testing.assert_allclose(got[3:7], d[3:7], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(got[7:10], R @ (d[7:10] + np.cross(body.Om, nu)),
                                   rtol=1e-10, atol=1e-11)
        np.testing.assert_allclose(got[10:13], d[10:13], rtol=1e-12, atol=1e-15)


def test_energy_and_polar_momentum_conserved_over_one_orbit() -> None:
    """Zero command, no disturbance, full-body + J2 gravity (equations.md §3): each body's
    energy T + V (V with J2 and the second-order potential) and its angular momentum about
    the Earth's axis H_z (the field is axisymmetric) are first integrals.

    Measured over one orbit (95 steps of 60 s, Adams 1e-12): |dE/E| 2.4e-12 for both
    bodies; asserted 1e-10. Also with 10 s steps (570 CVODES restarts), asserted 1e-9."""
    g = GravityModel.FULL_BODY_J2
    Hf = (RigidBody6DOF(CHASER, gravity=g).inertial_angular_momentum(),
          TumblingTarget(TARGET, gravity=g).inertial_angular_momentum())

    def hz(s: PlantState) -> np.ndarray:
        return np.array([float(Hf[0](s.chaser.thesis_state())[2]),
                         float(Hf[1](s.target.thesis_state())[2])])

    for n_steps, tol in ((95, 1e-10), (570, 1e-9)):
        plant = TruthPlant(TruthPlantConfig(CHASER, TARGET),
                           _drift_free(np.array([20.0, -100.0, 10.0])))
        E0 = np.array(plant.energies())
        H0 = hz(plant.state)
        e_max, h_max = 0.0, 0.0
        for _ in range(n_steps):
            s = plant.step(np.zeros(6), PERIOD / n_steps)
            e_max = max(e_max, float(np.max(np.abs(np.array(plant.energies()) / E0 - 1.0))))
            h_max = max(h_max, float(np.max(np.abs(hz(s) / H0 - 1.0))))
        assert e_max < tol
        assert h_max < tol
        assert plant.t == pytest.approx(PERIOD)
        # the target really tumbles: its attitude moved far from LVLH
        assert np.linalg.norm(quat_log(plant.relative_state().q_target_to_lvlh)) > 0.5


def test_relative_motion_cw_and_exact_nonlinear() -> None:
    """Chaser 100 m from the target on a CW drift-free ellipse (equations.md §4), one orbit.

    - Point-mass gravity: the plant (two inertial integrations, differenced in LVLH) equals
      the exact nonlinear relative motion (Curtis 7.33) to < 1e-5 m (measured 7.5e-7 m),
      and departs from CW by the nonlinearity only (measured 2.7 cm).
    - Full-body + J2: departs from CW by the differential J2 effect, metre level
      (measured 0.90 m); asserted 0.2 .. 2 m."""
    rho0 = np.array([20.0, -100.0, 10.0])
    ic = _drift_free(rho0)
    x0 = np.concatenate([rho0, ic.chaser_velocity_lvlh_m_s])
    n_steps = 95
    t = np.arange(n_steps + 1) * PERIOD / n_steps
    cw = ClohessyWiltshire(N_MEAN)
    rho_cw = np.array([cw.propagate(x0, tk)[:3] for tk in t])
    _, X_nl = propagate(CircularRelativeMotion(A).ode(), x0, t, u=np.zeros(3),
                        abstol=1e-12, reltol=1e-12)
    dev = {}
    for grav in (GravityModel.POINT_MASS, GravityModel.FULL_BODY_J2):
        plant = TruthPlant(TruthPlantConfig(CHASER, TARGET, gravity=grav), ic)
        rho = [plant.relative_state().rho]
        for _ in range(n_steps):
            plant.step(np.zeros(6), PERIOD / n_steps)
            rho.append(plant.relative_state().rho)
        R = np.array(rho)
        np.testing.assert_allclose(R[0], rho0, atol=1e-6)
        dev[grav] = (float(np.max(np.linalg.norm(R - rho_cw, axis=1))),
                     float(np.max(np.linalg.norm(R - X_nl[:, :3], axis=1))))
    assert dev[GravityModel.POINT_MASS][1] < 1e-5
    assert 1e-3 < dev[GravityModel.POINT_MASS][0] < 0.1
    assert 0.2 < dev[GravityModel.FULL_BODY_J2][0] < 2.0


# --------------------------------------------------------------------------- thrust


def test_constant_body_thrust_free_space_is_analytic() -> None:
    """Gravity off, non-rotating chaser (Om = 0), constant body force F held over 10
    samples (thesis eqs. 1, 3 with F_g = 0): v(T) = v0 + R F T / m_true and
    b(T) = b0 + v0 T + R F T^2 / (2 m_true), R the fixed attitude. The controller's mass
    is mismatched by 20 %; the plant must use the true mass. A body-frame disturbance on
    the (non-rotating, identity-attitude) target gives it F_d T / m_t (thesis eq. 5)."""
    cfg = TruthPlantConfig(CHASER, TARGET, gravity=GravityModel.NONE,
                           mismatch=ModelMismatch(chaser_mass_factor=1.2))
    assert cfg.controller_params().chaser.mass_kg == pytest.approx(180.0)
    R = _rot(np.array([0.3, -1.0, 0.4]), 0.9)
    v0 = np.array([7.3e3, -0.4, 1.1])
    plant = TruthPlant(cfg, _free_space_state(R, v0, np.zeros(3)))
    s0 = plant.state
    F = np.array([0.3, -0.2, 0.5])
    F_d = np.array([0.0, 0.0, 0.5])  # body-frame disturbance force on the target
    dt, n = 2.0, 10
    for _ in range(n):
        s = plant.step(np.concatenate([F, np.zeros(3)]), dt,
                       disturbance=np.concatenate([np.zeros(6), F_d, np.zeros(3)]))
    T = n * dt
    a = R @ F / CHASER.mass_kg
    np.testing.assert_allclose(s.chaser.v - v0, a * T, rtol=1e-10, atol=1e-11)  # |v0| 7 km/s
    np.testing.assert_allclose(s.chaser.b - s0.chaser.b, v0 * T + 0.5 * a * T**2,
                               rtol=1e-11, atol=1e-9)
    np.testing.assert_allclose(s.chaser.R, R, atol=1e-14)
    np.testing.assert_allclose(s.target.v - s0.target.v, F_d * T / TARGET.mass_kg,
                               atol=1e-12)
    assert s.applied is not None
    np.testing.assert_array_equal(s.applied.u_applied, np.concatenate([F, np.zeros(3)]))


def test_body_thrust_on_spinning_chaser_rotates_with_the_body() -> None:
    """Gravity off, chaser spinning about its principal z axis at w (torque-free: Om stays
    constant, Euler's equations), body force F = f e_x held: the inertial force turns with
    the body, so dv = R0 f/m [sin(wT)/w, (1 - cos(wT))/w, 0] (integral of R0 Rz(wt) e_x)."""
    cfg = TruthPlantConfig(CHASER, TARGET, gravity=GravityModel.NONE)
    R0 = _rot(np.array([1.0, 2.0, -0.5]), 0.7)
    w, f = 0.2, 0.8
    plant = TruthPlant(cfg, _free_space_state(R0, np.zeros(3), np.array([0.0, 0.0, w])))
    T, n = 12.0, 4
    for _ in range(n):
        s = plant.step([f, 0.0, 0.0, 0.0, 0.0, 0.0], T / n)
    dv = R0 @ np.array([math.sin(w * T) / w, (1.0 - math.cos(w * T)) / w, 0.0]) * f / 150.0
    np.testing.assert_allclose(s.chaser.v, dv, rtol=1e-9, atol=1e-10)  # |dv| = 0.05
    np.testing.assert_allclose(s.chaser.Om, [0.0, 0.0, w], atol=1e-13)
    np.testing.assert_allclose(s.chaser.R, R0 @ _rot(np.array([0.0, 0.0, 1.0]), w * T),
                               atol=1e-11)


# --------------------------------------------------------------------------- actuators


def test_saturation_clips_per_axis_and_by_norm() -> None:
    """Per-axis limits clip each body axis (sign kept); a norm limit scales the vector
    down to the limit, direction kept (guidance.plant.actuators, steps 2-3)."""
    act = ActuatorModel(force_max_N=(1.0, 2.0, 3.0), torque_max_Nm=0.1)
    out = act.apply([5.0, -5.0, 1.0, 0.3, -0.05, -1.0], 1.0)
    np.testing.assert_array_equal(out.u_limited, [1.0, -2.0, 1.0, 0.1, -0.05, -0.1])
    np.testing.assert_array_equal(out.u_applied, out.u_limited)
    np.testing.assert_array_equal(out.saturated, [True, True, False, True, False, True])
    np.testing.assert_array_equal(out.u_commanded, [5.0, -5.0, 1.0, 0.3, -0.05, -1.0])
    norm = ActuatorModel(force_norm_max_N=1.0, torque_norm_max_Nm=0.5)
    out = norm.apply([3.0, 4.0, 0.0, 0.0, 0.0, 0.2], 1.0)
    np.testing.assert_allclose(out.u_limited, [0.6, 0.8, 0.0, 0.0, 0.0, 0.2], rtol=1e-15)
    np.testing.assert_array_equal(out.saturated, [True, True, False, False, False, False])


def test_minimum_impulse_drop_and_round_rules() -> None:
    """Minimum impulse bit I = 0.02 N s per axis (actuators step 4). DROP: |F| dt < I -> 0,
    at or above the bit unchanged. ROUND: below I/2 -> 0, in [I/2, I) -> sign * I / dt."""
    drop = ActuatorModel(min_impulse_bit_Ns=0.02)
    out = drop.apply([0.01, -0.0199, 0.02, 0.0, 0.0, 0.0], 1.0)
    np.testing.assert_array_equal(out.u_limited, [0.0, 0.0, 0.02, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(out.min_impulse, [True, True, False, False, False, False])
    rnd = ActuatorModel(min_impulse_bit_Ns=0.02, min_impulse_rule=MinImpulseRule.ROUND,
                        min_angular_impulse_bit_Nms=1e-3)
    assert MinImpulseRule.parse("round") is MinImpulseRule.ROUND
    out = rnd.apply([0.019, -0.02, 0.05, 1e-3, 4e-4, -1.5e-3], 0.5)
    # impulses 0.0095 (< I/2) -> 0; 0.01 (= I/2) -> -I/dt; 0.025 (>= I) unchanged
    np.testing.assert_array_equal(out.u_limited, [0.0, -0.04, 0.05, 2e-3, 0.0, -2e-3])
    # the plant integrates the applied command: a dropped pulse changes nothing
    cfg = TruthPlantConfig(CHASER, TARGET, gravity=GravityModel.NONE, actuators=drop)
    plant = TruthPlant(cfg, _free_space_state(np.eye(3), np.zeros(3), np.zeros(3)))
    s = plant.step([0.015, 0.0, 0.0, 0.0, 0.0, 0.0], 1.0)
    np.testing.assert_array_equal(s.chaser.v, np.zeros(3))
    assert s.applied is not None and s.applied.min_impulse[0]
    with pytest.raises(ModelParameterError, match="shorter than the minimum force pulse"):
        ActuatorModel(force_max_N=0.1, min_impulse_bit_Ns=0.02).apply(np.zeros(6), 0.1)


def test_misalignment_rotates_force_and_lever_arm_adds_torque() -> None:
    """A misaligned thruster produces exp(theta^) F; a thrust line offset d from the
    centre of mass adds d x F_applied to the torque (actuators step 5)."""
    theta = np.array([0.0, 0.0, 0.01])
    d = np.array([0.0, 0.05, 0.0])
    act = ActuatorModel(force_misalignment_rad=theta, thrust_lever_arm_m=d)
    F = np.array([1.0, 0.0, 0.0])
    out = act.apply(np.concatenate([F, [0.0, 0.0, 0.1]]), 1.0)
    Fa = np.array([math.cos(0.01), math.sin(0.01), 0.0])
    np.testing.assert_allclose(out.u_applied[:3], Fa, atol=1e-15)
    np.testing.assert_allclose(out.u_applied[3:], [0.0, 0.0, 0.1] + np.cross(d, Fa),
                               atol=1e-15)
    np.testing.assert_array_equal(out.u_limited, np.concatenate([F, [0.0, 0.0, 0.1]]))


def test_non_finite_command_refused_and_state_unchanged() -> None:
    """The plant never integrates NaN/inf: NonFiniteCommandError, before any change."""
    plant = TruthPlant(TruthPlantConfig(CHASER, TARGET), _drift_free(np.array([0.0, -100, 0])))
    s0 = plant.state
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(NonFiniteCommandError, match="NaN or inf"):
            plant.step([0.0, bad, 0.0, 0.0, 0.0, 0.0], 1.0)
    assert plant.state is s0
    with pytest.raises(DimensionError, match="expected 6 entries"):
        plant.step(np.zeros(3), 1.0)
    with pytest.raises(ModelParameterError, match="dt"):
        plant.step(np.zeros(6), 0.0)
    assert isinstance(NonFiniteCommandError("x"), ValueError)


def test_integrator_built_once_per_sample_period() -> None:
    """step() reuses one CVODES Function per distinct dt."""
    plant = TruthPlant(TruthPlantConfig(CHASER, TARGET), _drift_free(np.array([0.0, -100, 0])))
    F = plant.integrator(1.0)
    plant.step(np.zeros(6), 1.0)
    plant.step(np.zeros(6), 1.0)
    assert plant.integrator(1.0) is F
    assert plant.integrator(2.0) is not F
    assert isinstance(F, ca.Function)


# --------------------------------------------------------------------------- initial state


def test_initial_conditions_round_trip_in_lvlh() -> None:
    """The initial relative state built from LVLH inputs is read back exactly by
    relative_state() (frames: dynamics.frames, transport theorem with the true target
    acceleration); chaser_rate None means LVLH-holding (rate relative to LVLH zero)."""
    q_cl = quat_exp(np.array([0.1, -0.3, 0.2]))
    q_tl = quat_exp(np.array([-0.5, 0.2, 0.9]))
    ic = InitialConditions(
        circular_orbit(ALT, 0.9, raan_rad=0.3, arg_latitude_rad=1.1),
        (5.0, -30.0, 2.0), (0.01, 0.02, -0.03), chaser_q_lvlh_wxyz=q_cl,
        target_q_lvlh_wxyz=q_tl, target_rate_body_rad_s=TUMBLE,
    )
    plant = TruthPlant(TruthPlantConfig(CHASER, TARGET), ic)
    rs = plant.relative_state()
    np.testing.assert_allclose(rs.rho, [5.0, -30.0, 2.0], atol=1e-8)
    np.testing.assert_allclose(rs.rho_dot, [0.01, 0.02, -0.03], atol=1e-11)
    np.testing.assert_allclose(rs.q_chaser_to_lvlh, quat_positive(q_cl), atol=1e-14)
    np.testing.assert_allclose(rs.q_target_to_lvlh, quat_positive(q_tl), atol=1e-14)
    np.testing.assert_allclose(rs.Om_target, TUMBLE, atol=1e-16)
    C, w = plant.lvlh_frame()
    assert abs(w[0]) > 0.0  # J2 tilts the frame: true (non-Keplerian) LVLH rate
    np.testing.assert_allclose(rs.Om_chaser, quat_to_rot(q_cl).T @ w, atol=1e-17)
    np.testing.assert_allclose(np.linalg.norm(plant.state.target.v), math.sqrt(EARTH.mu / A),
                               rtol=1e-14)
    # a bare altitude is a circular equatorial orbit
    plant2 = TruthPlant(TruthPlantConfig(CHASER, TARGET), InitialConditions(ALT, (0, -50, 0)))
    assert abs(plant2.state.target.b[2]) < 1e-9
    assert np.linalg.norm(plant2.state.target.b) == pytest.approx(A)


# --------------------------------------------------------------------------- sensors


def test_sensor_noise_statistics_and_reproducibility() -> None:
    """Measured - true over 20000 seeded draws: mean = bias within 5 standard errors and
    std = sigma within 3 % per axis (sensors module: additive noise + bias; attitude error
    as the body-frame rotation vector log(q^-1 q_m)). Same seed, same sequence."""
    sens = SensorModel(
        position_sigma_m=(0.1, 0.2, 0.05), position_bias_m=(0.3, -0.1, 0.0),
        velocity_sigma_m_s=1e-3, velocity_bias_m_s=(0.0, 2e-3, 0.0),
        attitude_sigma_rad=math.radians(0.5), attitude_bias_rad=(0.0, 0.0, math.radians(1.0)),
        rate_sigma_rad_s=1e-4, rate_bias_rad_s=(-5e-5, 0.0, 5e-5), seed=42,
    )
    cfg = TruthPlantConfig(CHASER, TARGET, sensors=sens)
    plant = TruthPlant(cfg, _drift_free(np.array([20.0, -100.0, 10.0])))
    truth = plant.relative_state()
    rng = sens.rng()
    M = 20000
    err = np.empty((M, 18))
    for k in range(M):
        m = sens.measure(truth, rng)
        err[k] = np.concatenate([
            m.rho - truth.rho, m.rho_dot - truth.rho_dot,
            quat_log(quat_mul(quat_conj(truth.q_chaser_to_lvlh), m.q_chaser_to_lvlh)),
            quat_log(quat_mul(quat_conj(truth.q_target_to_lvlh), m.q_target_to_lvlh)),
            m.Om_chaser - truth.Om_chaser, m.Om_target - truth.Om_target,
        ])
    bias = np.concatenate([sens.position_bias_m, sens.velocity_bias_m_s,
                           sens.attitude_bias_rad, sens.attitude_bias_rad,
                           sens.rate_bias_rad_s, sens.rate_bias_rad_s])
    sigma = np.concatenate([sens.position_sigma_m, sens.velocity_sigma_m_s,
                            sens.attitude_sigma_rad, sens.attitude_sigma_rad,
                            sens.rate_sigma_rad_s, sens.rate_sigma_rad_s])
    assert np.all(np.abs(err.mean(axis=0) - bias) < 5.0 * sigma / math.sqrt(M))
    np.testing.assert_allclose(err.std(axis=0), sigma, rtol=0.03)
    # independent draws for the chaser and the target attitude
    assert abs(np.corrcoef(err[:, 6], err[:, 9])[0, 1]) < 0.05
    # reproducible: same seed -> same measurements; another seed -> different ones
    a = TruthPlant(cfg, _drift_free(np.array([20.0, -100.0, 10.0])))
    b = TruthPlant(cfg, _drift_free(np.array([20.0, -100.0, 10.0])))
    ma, mb = [a.measure() for _ in range(3)], [b.measure() for _ in range(3)]
    for x, y in zip(ma, mb, strict=True):
        np.testing.assert_array_equal(x.rho, y.rho)
        np.testing.assert_array_equal(x.q_target_to_lvlh, y.q_target_to_lvlh)
    other = SensorModel(position_sigma_m=0.1, seed=43).measure(truth, np.random.default_rng(43))
    assert not np.array_equal(other.rho, ma[0].rho)
    perfect = TruthPlant(TruthPlantConfig(CHASER, TARGET),
                         _drift_free(np.array([20.0, -100.0, 10.0]))).measure()
    np.testing.assert_array_equal(perfect.rho, truth.rho)


# --------------------------------------------------------------------------- docking ports


PORT_T = DockingPort((0.0, 0.0, 1.5), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0), "target port")
PORT_C = DockingPort((0.8, 0.1, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), "chaser port")


def _docked(plant: TruthPlant, extra_rot: np.ndarray | None = None,
            offset_target: np.ndarray | None = None, rel_v_target: np.ndarray | None = None,
            rel_w_target: np.ndarray | None = None) -> PlantState:
    """Chaser placed on the target's port (p_c = p_t, a_c = -a_t, e_c = e_t), rigidly moving
    with the tumbling target, then perturbed: rotated by extra_rot (inertial, about the
    port point), shifted by offset_target, given a relative velocity / rate (target frame)."""
    z = np.zeros(3)
    extra_rot = np.eye(3) if extra_rot is None else extra_rot
    offset_target = z if offset_target is None else offset_target
    rel_v_target = z if rel_v_target is None else rel_v_target
    rel_w_target = z if rel_w_target is None else rel_w_target
    tg = plant.state.target
    a_t, e_t = np.array(PORT_T.axis), np.array(PORT_T.roll_reference)
    a_c, e_c = np.array(PORT_C.axis), np.array(PORT_C.roll_reference)
    B_t = np.column_stack([-a_t, e_t, np.cross(-a_t, e_t)])
    A_c = np.column_stack([a_c, e_c, np.cross(a_c, e_c)])
    R_c = extra_rot @ tg.R @ B_t @ A_c.T
    p_t = tg.b + tg.R @ np.array(PORT_T.position_m)
    b_c = p_t + tg.R @ offset_target - R_c @ np.array(PORT_C.position_m)
    w_in = tg.R @ (tg.Om + rel_w_target)  # chaser inertial rate
    p_c = b_c + R_c @ np.array(PORT_C.position_m)
    # rigid-body motion with the target, then the relative port velocity
    v_pt = tg.v + np.cross(tg.R @ tg.Om, p_t - tg.b)
    v_pc = v_pt + np.cross(tg.R @ tg.Om, p_c - p_t) + tg.R @ rel_v_target
    v_c = v_pc - np.cross(w_in, p_c - b_c)
    xc = np.concatenate([b_c, _q(R_c), v_c, R_c.T @ w_in])
    return PlantState.from_vector(plant.t, np.concatenate([xc, plant.state.x[13:26]]))


def test_docking_errors_zero_when_docked_on_a_tumbling_target() -> None:
    """Ports coincident, axes anti-parallel, roll markers parallel, chaser rigidly moving
    with the tumbling target (ports module): every error is zero (transport-theorem terms
    cancel the rigid rotation)."""
    cfg = TruthPlantConfig(CHASER, TARGET)
    plant = TruthPlant(cfg, _drift_free(np.array([0.0, -10.0, 0.0])))
    plant.reset(_docked(plant))
    e = plant.docking_errors(PORT_C, PORT_T)
    assert e.position_error_m < 1e-8
    assert e.relative_speed_m_s < 1e-10  # differences of 7.6 km/s inertial velocities
    np.testing.assert_allclose(e.velocity_lvlh_m_s, 0.0, atol=1e-10)
    assert e.axis_misalignment_rad < 1e-12
    assert abs(e.roll_error_rad) < 1e-12
    assert e.angular_rate_rad_s < 1e-15


def test_docking_errors_known_offsets_and_rotations() -> None:
    """Known perturbations of the docked pose give their values back (ports module):
    an offset in the target frame, a roll phi about the target port axis, a tilt theta
    about the roll marker, a relative velocity and a relative rate."""
    cfg = TruthPlantConfig(CHASER, TARGET)
    plant = TruthPlant(cfg, _drift_free(np.array([0.0, -10.0, 0.0])))
    tg = plant.state.target
    a_in, e_in = tg.R @ np.array(PORT_T.axis), tg.R @ np.array(PORT_T.roll_reference)
    C, _ = plant.lvlh_frame()

    off = np.array([0.02, -0.03, 0.4])
    plant.reset(_docked(plant, offset_target=off))
    e = plant.docking_errors(PORT_C, PORT_T)
    np.testing.assert_allclose(e.position_target_m, off, atol=1e-8)
    np.testing.assert_allclose(e.position_lvlh_m, C.T @ tg.R @ off, atol=1e-8)
    assert e.axis_misalignment_rad < 1e-12 and abs(e.roll_error_rad) < 1e-12

    for phi in (0.1, -0.7, 3.0):
        plant.reset(_docked(plant, extra_rot=_rot(a_in, phi)))
        e = plant.docking_errors(PORT_C, PORT_T)
        assert e.roll_error_rad == pytest.approx(phi, abs=1e-12)
        assert e.axis_misalignment_rad < 1e-12 and e.position_error_m < 1e-8

    theta = 0.05
    plant.reset(_docked(plant, extra_rot=_rot(e_in, theta)))
    e = plant.docking_errors(PORT_C, PORT_T)
    assert e.axis_misalignment_rad == pytest.approx(theta, abs=1e-12)
    assert abs(e.roll_error_rad) < 1e-12

    dv, dw = np.array([0.0, 0.01, -0.05]), np.array([1e-3, 0.0, -2e-3])
    plant.reset(_docked(plant, rel_v_target=dv, rel_w_target=dw))
    e = plant.docking_errors(PORT_C, PORT_T)
    np.testing.assert_allclose(e.velocity_target_m_s, dv, atol=1e-11)
    np.testing.assert_allclose(e.velocity_lvlh_m_s, C.T @ tg.R @ dv, atol=1e-11)
    np.testing.assert_allclose(e.angular_rate_target_rad_s, dw, atol=1e-15)
    assert e.relative_speed_m_s == pytest.approx(float(np.linalg.norm(dv)))


def test_docking_port_validation() -> None:
    """A roll reference off the port face is refused with a fix suggestion."""
    with pytest.raises(ModelParameterError, match="not perpendicular"):
        DockingPort((0, 0, 0), (0, 0, 1), (0, 0.6, 0.8))
    with pytest.raises(ModelParameterError, match="unit vector"):
        DockingPort((0, 0, 0), (0, 0, 2), (1, 0, 0))


# --------------------------------------------------------------------------- config


def test_config_validation_and_controller_params() -> None:
    """Bad config fields are refused by name; controller_params() perturbs the true mass
    properties by the mismatch factors (m f_m, S J S with S = diag(sqrt f_J))."""
    with pytest.raises(ModelParameterError, match="TruthPlantConfig.target"):
        TruthPlantConfig(CHASER, "target")  # type: ignore[arg-type]
    with pytest.raises(ModelParameterError, match="gravity"):
        TruthPlantConfig(CHASER, TARGET, gravity="moon")  # type: ignore[arg-type]
    with pytest.raises(ModelParameterError, match="method"):
        TruthPlantConfig(CHASER, TARGET, method="rk4")  # type: ignore[arg-type]
    with pytest.raises(ModelParameterError, match="force_max_N"):
        ActuatorModel(force_max_N=(1.0, -1.0, 1.0))
    with pytest.raises(ModelParameterError, match="attitude_sigma_rad"):
        SensorModel(attitude_sigma_rad=-1.0)
    cfg = TruthPlantConfig(CHASER, TARGET, mismatch=ModelMismatch(
        chaser_mass_factor=0.9, chaser_inertia_factor=(1.1, 1.0, 0.95),
        target_inertia_factor=1.3))
    ctrl = cfg.controller_params()
    assert ctrl.chaser.mass_kg == pytest.approx(135.0)
    np.testing.assert_allclose(np.diag(ctrl.chaser.inertia_kgm2), [13.2, 15.0, 17.1])
    np.testing.assert_allclose(ctrl.target.inertia_kgm2, 1.3 * TARGET.inertia_kgm2)
    assert ctrl.target.mass_kg == TARGET.mass_kg
    plant = TruthPlant(cfg, _drift_free(np.array([0.0, -100.0, 0.0])))
    assert plant.config.chaser is CHASER
    assert plant.controller_params().chaser.mass_kg == pytest.approx(135.0)
    with pytest.raises(ModelParameterError, match="impossible inertia"):
        ModelMismatch(chaser_inertia_factor=(0.1, 0.1, 5.0)).controller_params(CHASER, TARGET)
