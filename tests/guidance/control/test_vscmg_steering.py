"""VSCMG steering law, gimbal servo and closed loop (Schaub, Vadali & Junkins 1998,
J. Astronaut. Sci. 46(3); equations.md §7).

The realised torque is always measured from the full Lagrangian dynamics
(``VscmgSpacecraft.ode``) through (★) of ``guidance.control.steering.vscmg_steering``:
``L = J_lock Om' + Om × Π − τ_ext`` (thesis eq. 63), never from the steering's own Jacobians.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import minimize

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.integrators import cvodes_integrator
from dynamics.vscmg import VscmgMode, VscmgSpacecraft
from dynamics.vscmg_geometry import SMALLSAT_UNIT, orthogonal_wheels, pyramid_array
from guidance.control.attitude import QuaternionPD
from guidance.control.steering.gimbal_servo import GimbalRateServo
from guidance.control.steering.vscmg_steering import SteeringLaw, VscmgSteering
from guidance.sim.steering_loop import actuator_torque, simulate_steering

HUB_J = np.array([[10.0, 0.2, -0.1], [0.2, 12.0, 0.3], [-0.1, 0.3, 8.0]])
RPM = 100.0  # rotor speed [rad/s]; I_s = 0.02 kg m^2 -> h = 2 N m s per unit
H = SMALLSAT_UNIT.rotor_spin_inertia * RPM
P0 = np.zeros(3)


@pytest.fixture(scope="module")
def pyramid() -> VscmgSpacecraft:
    return VscmgSpacecraft(hub_mass=50.0, hub_inertia=HUB_J, units=pyramid_array())


@pytest.fixture(scope="module")
def general() -> VscmgSpacecraft:
    """Pyramid of non-classical units: gimbal inertia not symmetric about g, rotor offset
    along the spin axis, gimbals mounted away from the hub centre of mass."""
    unit = dataclasses.replace(
        SMALLSAT_UNIT,
        gimbal_inertia=np.array(
            [[0.012, 0.001, -0.0008], [0.001, 0.009, 0.0005], [-0.0008, 0.0005, 0.008]]
        ),
        rotor_offset=0.04,
    )
    return VscmgSpacecraft(
        hub_mass=50.0, hub_inertia=HUB_J, units=pyramid_array(unit, mount_radius_m=0.3)
    )


def _realised(model: VscmgSpacecraft, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    return np.asarray(actuator_torque(model)(x, u, P0), dtype=float).reshape(-1)


def _settle_rates(steer: VscmgSteering, x: np.ndarray, L: np.ndarray) -> np.ndarray:
    """State whose gimbal rates equal the command computed at that state (fixed point)."""
    x = x.copy()
    sl = steer.model.state_slice("alpha_dot")
    for _ in range(6):
        x[sl] = steer.command(x, L).gimbal_rate
    return x


# ------------------------------------------------------------------ Jacobians and exactness
def test_jacobians_reduce_to_classical_columns(pyramid: VscmgSpacecraft) -> None:
    """Classical unit at Om = 0 (Schaub et al. 1998, equations of motion): D = [I_s β_i] (wheel
    Jacobian), C = [I_s γ'_i g_i × β_i] (CMG Jacobian) — from the AD momentum map."""
    alpha = np.array([0.3, -0.7, 1.1, 0.2])
    x = pyramid.state(alpha=alpha, gamma_dot=RPM)
    _, C, D, _ = (np.asarray(v) for v in VscmgSteering(pyramid).jacobians(x, P0))
    i_s = SMALLSAT_UNIT.rotor_spin_inertia
    for i, unit in enumerate(pyramid.units):
        beta = np.asarray(unit.spin_axis(alpha[i])).reshape(-1)
        np.testing.assert_allclose(D[:, i], i_s * beta, atol=1e-14)
        np.testing.assert_allclose(C[:, i], H * np.cross(unit.gimbal_axis, beta), atol=1e-13)


@pytest.mark.parametrize("which", ["pyramid", "general"])
def test_weighted_inverse_realises_torque_through_full_dynamics(
    which: str, request: pytest.FixtureRequest
) -> None:
    """Away from singularity Q η = −L_r exactly, and with α' = α'_cmd and γ'' = γ''_cmd
    imposed by the computed-torque servo the full ODE realises L = L_r (★, thesis eq. 63),
    also for non-classical units (offset rotor, asymmetric gimbal, mounted off-CM)."""
    model: VscmgSpacecraft = request.getfixturevalue(which)
    steer = VscmgSteering(model, rotor_weight=0.5, singularity_gain=1.0)
    servo = GimbalRateServo(model, bandwidth_rad_s=30.0)
    x = model.state(
        omega=[0.01, -0.02, 0.005],
        alpha=[0.1, 0.4, -0.3, 0.6],
        gamma_dot=[100.0, 110.0, 90.0, 105.0],
    )
    L = np.array([0.01, -0.02, 0.015])
    x = _settle_rates(steer, x, L)
    cmd = steer.command(x, L)
    assert cmd.singularity > 0.1
    assert np.all(np.abs(cmd.rotor_acceleration) > 0.0)  # both unit rates are used
    np.testing.assert_allclose(cmd.torque, L, rtol=0, atol=1e-15)
    np.testing.assert_allclose(
        x[model.state_slice("alpha_dot")], cmd.gimbal_rate, rtol=1e-12, atol=1e-16
    )
    sc = servo.command(x, cmd.gimbal_rate, cmd.rotor_acceleration)
    xdot = np.asarray(model.ode(x, sc.u, P0)).reshape(-1)
    np.testing.assert_allclose(xdot[model.state_slice("alpha_dot")], 0.0, atol=1e-12)
    np.testing.assert_allclose(
        xdot[model.state_slice("gamma_dot")], cmd.rotor_acceleration, rtol=1e-10, atol=1e-14
    )
    err = np.linalg.norm(_realised(model, x, sc.u) - L) / np.linalg.norm(L)
    assert err < 1e-10, err


def test_constant_speed_cmg_law_realises_torque() -> None:
    """Classical constant-speed CMG (VscmgMode.CONSTANT_SPEED_CMG, ideal rotor loop): the
    CMG law with α' = α'_cmd realises L_r through the full ODE (★); p without the rotor
    speeds is refused."""
    cs = VscmgSpacecraft(50.0, HUB_J, pyramid_array(), mode=VscmgMode.CONSTANT_SPEED_CMG)
    steer = VscmgSteering(cs, law=SteeringLaw.CMG)
    p = cs.parameters(rotor_speed=RPM)
    x = cs.state(alpha=[0.1, 0.2, 0.3, 0.4], omega=[0.01, 0.0, -0.02])
    L = np.array([0.01, 0.0, -0.01])
    sl = cs.state_slice("alpha_dot")
    for _ in range(4):
        x[sl] = steer.command(x, L, p).gimbal_rate
    cmd = steer.command(x, L, p)
    assert np.all(cmd.rotor_acceleration == 0.0) and np.all(cmd.rotor_weights == 0.0)
    u = GimbalRateServo(cs).command(x, cmd.gimbal_rate, cmd.rotor_acceleration, p).u
    realised = np.asarray(actuator_torque(cs)(x, u, p)).reshape(-1)
    np.testing.assert_allclose(realised, L, rtol=0, atol=1e-12)
    with pytest.raises(DimensionError, match="rotor speeds"):
        steer.command(x, L)


def test_quaternion_pd_uses_rotor_speeds_in_cmg_mode() -> None:
    """In constant-speed-CMG mode the rotor speeds are parameters and enter Π, hence the
    PD's gyroscopic term Om × Π: called as a TorqueLaw with ``parameters`` it must equal the
    symbolic law at the same p (and differ from p = 0 by Om × Π_rotors)."""
    cs = VscmgSpacecraft(50.0, HUB_J, pyramid_array(), mode=VscmgMode.CONSTANT_SPEED_CMG)
    p = cs.parameters(rotor_speed=RPM)
    x = cs.state(alpha=[0.1, 0.2, 0.3, 0.4], omega=[0.01, 0.0, -0.02])
    pd = QuaternionPD(cs, kp_Nm=0.1, kd_Nms=1.0, parameters=p)
    ref = np.asarray(pd.function(x, p)).reshape(-1)
    np.testing.assert_allclose(pd(0.0, x), ref, rtol=0, atol=1e-15)
    zero_p = QuaternionPD(cs, kp_Nm=0.1, kd_Nms=1.0)
    assert np.linalg.norm(zero_p(0.0, x) - ref) > 1e-6


def test_reaction_wheel_law_reduces_to_wheel_torques() -> None:
    """Three orthogonal wheels (REACTION_WHEEL mode): γ''_cmd = −L_r / I_s, and the servo's
    wheel torques satisfy the classical equation (J − Σ I_s β βᵀ) Om' + Om × H = −Σ τ_i β_i
    (Wie, Space Vehicle Dynamics and Control, ch. 7) with Om' from the full ODE; the VSCMG
    model under the REACTION_WHEEL law keeps its gimbals still."""
    rw = VscmgSpacecraft(
        hub_mass=50.0, hub_inertia=HUB_J, units=orthogonal_wheels(), mode=VscmgMode.REACTION_WHEEL
    )
    steer = VscmgSteering(rw, law=SteeringLaw.REACTION_WHEEL)
    servo = GimbalRateServo(rw)
    om = np.array([0.02, -0.01, 0.03])
    x = rw.state(omega=om, gamma_dot=[50.0, -20.0, 80.0])
    L = np.array([0.02, -0.05, 0.01])
    cmd = steer.command(x, L)
    i_s = SMALLSAT_UNIT.rotor_spin_inertia
    np.testing.assert_allclose(cmd.rotor_acceleration, -L / i_s, rtol=1e-13)
    np.testing.assert_allclose(cmd.gimbal_rate, 0.0, atol=0.0)
    tau = servo.command(x, cmd.gimbal_rate, cmd.rotor_acceleration).u
    wd = np.asarray(rw.ode(x, tau, P0)).reshape(-1)[rw.state_slice("omega")]
    Pi = np.asarray(rw.momenta(x, P0)[0]).reshape(-1)
    Jl = np.asarray(VscmgSteering(rw, law=SteeringLaw.REACTION_WHEEL).jacobians(x, P0)[0])
    np.testing.assert_allclose((Jl - i_s * np.eye(3)) @ wd + np.cross(om, Pi), -tau, atol=1e-14)
    np.testing.assert_allclose(_realised(rw, x, tau), L, rtol=1e-12)

    pyr = VscmgSpacecraft(hub_mass=50.0, hub_inertia=HUB_J, units=pyramid_array())
    c = VscmgSteering(pyr, law=SteeringLaw.REACTION_WHEEL).command(
        pyr.state(alpha=[0.2, 0.5, -0.4, 0.1], gamma_dot=RPM), L
    )
    assert np.all(c.gimbal_rate == 0.0)
    np.testing.assert_allclose(c.torque, L, atol=1e-15)


# ---------------------------------------------------------------------------- singularity
def _singular_pyramid(model: VscmgSpacecraft) -> tuple[np.ndarray, float]:
    steer = VscmgSteering(model)

    def delta(a: np.ndarray) -> float:
        return float(steer.singularity(model.state(alpha=a, gamma_dot=RPM), P0))

    res = minimize(delta, np.radians([80.0, 10.0, -80.0, 10.0]), method="BFGS",
                   options={"gtol": 1e-14})
    return res.x, float(res.fun)


def test_pyramid_singularity_blended_vs_pseudo_inverse(pyramid: VscmgSpacecraft) -> None:
    """Near a CMG singularity of the 54.74° pyramid (found by minimising δ = det(C Cᵀ)/h⁶
    from near the α = (90, 0, −90, 0)° family; Wie §7.7; Schaub et al. 1998), a torque
    of 0.01 N m along the singular direction. Measured (offset of α_1 from the singular
    point: 0, 0.01°, 0.1°, 0.3°, 1°, 3°): blended VSCMG law max|α'| = 2e-8, 5.9e-4, 5.9e-3,
    0.018, 0.053, 0.086 rad/s (bounded, asserted <= 0.1) with the torque realised exactly by
    the wheels (|γ''| <= 0.19 rad/s^2); CMG-only Moore–Penrose Cᵀ(C Cᵀ)⁻¹: 8.4e5, 49, 4.9,
    1.6, 0.49, 0.16 rad/s (blows up like 1/offset; ratios 4e13, 8e4, 840, 94, 9.3, 1.9). The
    SR inverse (λ₀ = 0.01) stays bounded but drops the torque along the singular direction."""
    alpha_s, delta_s = _singular_pyramid(pyramid)
    x_s = pyramid.state(alpha=alpha_s, gamma_dot=RPM)
    blend = VscmgSteering(pyramid)
    pinv = VscmgSteering(pyramid, law=SteeringLaw.CMG)
    sr = VscmgSteering(pyramid, law=SteeringLaw.CMG, damping=0.01)
    C = np.asarray(blend.jacobians(x_s, P0)[1])
    U, s, _ = np.linalg.svd(C)
    assert s[2] / H < 1e-6 and delta_s < 1e-12  # rank loss of the CMG Jacobian
    assert s[1] / H > 0.5  # rank exactly 2
    u = U[:, 2]
    L0 = 0.01
    ratios = {}
    for offset_deg in (0.0, 0.01, 0.1, 0.3, 1.0, 3.0):
        x = pyramid.state(alpha=alpha_s + np.radians([offset_deg, 0, 0, 0]), gamma_dot=RPM)
        Cx = np.asarray(blend.jacobians(x, P0)[1])
        ux = u if offset_deg == 0.0 else np.linalg.svd(Cx)[0][:, 2]
        cb, cp = blend.command(x, L0 * ux), pinv.command(x, L0 * ux)
        rate_b = np.max(np.abs(cb.gimbal_rate))
        rate_p = np.max(np.abs(cp.gimbal_rate))
        assert rate_b <= 0.1, (offset_deg, rate_b)
        np.testing.assert_allclose(cb.torque, L0 * ux, atol=1e-12)
        ratios[offset_deg] = rate_p / max(rate_b, 1e-300)
        if offset_deg == 0.0:
            assert cb.singularity < 1e-12
            np.testing.assert_allclose(cb.rotor_weights, 2.0, rtol=1e-9)  # full wheel mode
            assert rate_b < 1e-6 and rate_p > 1e4, (rate_b, rate_p)
            csr = sr.command(x, L0 * ux)
            assert np.max(np.abs(csr.gimbal_rate)) < 1e-6
            assert abs(csr.torque @ ux) < 1e-3 * L0  # SR: bounded, torque along u lost
    assert ratios[0.1] > 100.0 and ratios[0.01] > 1e4, ratios
    assert ratios[0.3] > 10.0, ratios


# ----------------------------------------------------------------------------------- servo
def test_servo_rate_loop_bandwidth(pyramid: VscmgSpacecraft) -> None:
    """Computed torque on the full dynamics, step in α'_cmd from rest (k = 20 rad/s): each
    sample-and-hold step contracts the gimbal-rate error by 1 − k Δt at the start
    (measured 0.9000 ± 2e-4 over the first steps at Δt = 5 ms), and over 3 time constants
    (0.15 s) the decay converges to the continuous first-order loop e^{−k t} = e^{−3} at
    first order in Δt (measured errors 10 % at 5 ms and 2.1 % at 1 ms: the held torques drift
    with the gyroscopic coupling within a step). With γ''_cmd = 0 the rotor speeds stay within 1e-6
    relative (exact at the update instants)."""
    k = 20.0
    servo = GimbalRateServo(pyramid, bandwidth_rad_s=k)
    assert servo.time_constant_s == pytest.approx(1.0 / k)
    target = np.array([0.05, -0.03, 0.02, 0.04])
    decay = {}
    for dt in (0.005, 0.001):
        F = cvodes_integrator("step", pyramid.ode, dt, 1e-12, 1e-12)
        x = pyramid.state(alpha=[0.2, -0.1, 0.3, 0.0], gamma_dot=RPM)
        errs = []
        for _ in range(round(0.15 / dt) + 1):
            errs.append(target - x[pyramid.state_slice("alpha_dot")])
            u = servo.command(x, target, np.zeros(4)).u
            x = np.asarray(F(x0=x, p=P0, u=u)["xf"]).reshape(-1)
        E = np.array(errs)
        np.testing.assert_allclose(E[1:4] / E[:3], 1.0 - k * dt, rtol=3e-4)
        decay[dt] = np.linalg.norm(E[-1]) / np.linalg.norm(E[0])
        np.testing.assert_allclose(x[pyramid.state_slice("gamma_dot")], RPM, rtol=1e-6)
    dev = {dt: abs(d / np.exp(-3.0) - 1.0) for dt, d in decay.items()}
    assert dev[0.001] < 0.03 and dev[0.005] > 3.0 * dev[0.001], dev


def _profile(t: float, x: np.ndarray) -> np.ndarray:
    w = 2 * np.pi * 0.2
    return 0.02 * np.array([np.sin(w * t), np.cos(w * t) - 1.0, 0.5 * np.sin(2 * w * t)])


def test_torque_profile_tracking_through_full_dynamics(pyramid: VscmgSpacecraft) -> None:
    """Torque profile (0.2 Hz, 0.04 N m peak) through steering → servo (k = 20 rad/s,
    Δt = 10 ms, backward-difference feed-forward) → CVODES on the full ODE. Classical law:
    the realised torque matches L_r within 2.5 % of the peak (measured 1.5 %), and the
    residual is exactly the neglected gimbal-lag and gimbal-acceleration torque
    −(C e + G α'') (★); with wheel compensation the error at the update instants drops to
    < 1e-6 of the peak (measured 3.5e-8) and the torque at the end of each held interval
    is within 1 % of the next command (measured 0.19 %)."""
    steer = VscmgSteering(pyramid)
    x0 = pyramid.state(alpha=np.radians([20.0, -15.0, 25.0, 10.0]), gamma_dot=RPM)
    t = np.arange(0.0, 3.0 + 1e-9, 0.01)
    peak = 0.04
    skip = 50  # first 0.5 s: the rate loop settles from zero feed-forward
    run = simulate_steering(steer, GimbalRateServo(pyramid, 20.0), _profile, x0, t)
    err = np.linalg.norm(run.torque_realised - run.torque_command, axis=1)[skip:] / peak
    assert 0.005 < err.max() < 0.025, err.max()
    jac = steer.jacobians
    for k in range(skip, len(t) - 1, 37):
        _, C, _, G = (np.asarray(v) for v in jac(run.x[k], P0))
        e = run.gimbal_rate_cmd[k] - run.x[k][pyramid.state_slice("alpha_dot")]
        add = np.asarray(pyramid.ode(run.x[k], run.u[k], P0)).reshape(-1)[
            pyramid.state_slice("alpha_dot")
        ]
        predicted = run.torque_command[k] - C @ (-e) - G @ add
        np.testing.assert_allclose(run.torque_realised[k], predicted, atol=1e-10)
    assert run.singularity.min() > 0.5

    comp = simulate_steering(
        steer, GimbalRateServo(pyramid, 20.0, wheel_compensation=True), _profile, x0, t
    )
    e0 = np.linalg.norm(comp.torque_realised - comp.torque_command, axis=1)[skip:] / peak
    e1 = np.linalg.norm(comp.torque_realised_end[:-1] - comp.torque_command[1:], axis=1)
    assert e0.max() < 1e-6, e0.max()
    assert (e1[skip:] / peak).max() < 0.01, (e1[skip:] / peak).max()


def test_quaternion_pd_slew_conserves_inertial_momentum(pyramid: VscmgSpacecraft) -> None:
    """Rest-to-rest 20° slew: quaternion PD → blended steering → servo → full ODE. The
    units' torques are internal, so the inertial angular momentum R Π is conserved
    (thesis eq. 63, equations.md §7) to the CVODES tolerance (measured 1.1e-9 N m s), and
    the attitude settles as J Om' = −k_p δq_v − k_d Om predicts (slowest pole
    ζ ω_n ≈ 0.22 1/s: 20° e^{−0.22·30} ≈ 0.03°; measured 0.033° after 30 s)."""
    steer = VscmgSteering(pyramid)
    servo = GimbalRateServo(pyramid, 10.0)
    axis = np.array([1.0, 2.0, -1.0]) / np.sqrt(6.0)
    q0 = np.concatenate([[np.cos(np.radians(10.0))], np.sin(np.radians(10.0)) * axis])
    x0 = pyramid.state(q_wxyz=q0, gamma_dot=RPM)
    pd = QuaternionPD(pyramid, kp_Nm=1.8, kd_Nms=5.4)
    run = simulate_steering(steer, servo, pd, x0, np.arange(0.0, 30.0 + 1e-9, 0.05))
    H = np.array([np.asarray(pyramid.momenta(x, P0)[1]).reshape(-1) for x in run.x])
    assert np.max(np.abs(H - H[0])) < 1e-8
    qf = run.x[-1][:4]
    angle = 2 * np.arccos(min(1.0, abs(qf[0])))
    assert angle < np.radians(0.1), np.degrees(angle)
    assert np.linalg.norm(run.x[-1][4:7]) < 1e-3
    assert run.singularity.min() > 0.1


# ------------------------------------------------------------------------------- bad input
def test_bad_input_raises_named_errors(pyramid: VscmgSpacecraft) -> None:
    """Mismatched sizes and invalid weights/gains are refused with the project's errors."""
    steer = VscmgSteering(pyramid)
    x = pyramid.state(gamma_dot=RPM)
    with pytest.raises(DimensionError, match="torque"):
        steer.command(x, [0.1, 0.2])
    with pytest.raises(DimensionError, match="x: expected a vector of length 19"):
        steer.command(x[:-1], [0.1, 0.2, 0.3])
    with pytest.raises(DimensionError, match="rotor_weight"):
        VscmgSteering(pyramid, rotor_weight=[1.0, 2.0])
    with pytest.raises(ModelParameterError, match=r"gimbal_weight\[2\].*>= 0"):
        VscmgSteering(pyramid, gimbal_weight=[1.0, 1.0, -1.0, 1.0])
    with pytest.raises(ModelParameterError, match="singularity_gain.*>= 0"):
        VscmgSteering(pyramid, singularity_gain=-1.0)
    with pytest.raises(ModelParameterError, match="every weight"):
        VscmgSteering(pyramid, law=SteeringLaw.CMG, gimbal_weight=0.0)
    with pytest.raises(ModelParameterError, match="law"):
        VscmgSteering(pyramid, law="vscmg")  # type: ignore[arg-type]
    rw = VscmgSpacecraft(50.0, HUB_J, orthogonal_wheels(), mode=VscmgMode.REACTION_WHEEL)
    with pytest.raises(ModelParameterError, match="cannot steer a model in mode"):
        VscmgSteering(rw)
    with pytest.raises(ModelParameterError, match="bandwidth_rad_s.*> 0"):
        GimbalRateServo(pyramid, bandwidth_rad_s=0.0)
    with pytest.raises(ModelParameterError, match="wheel_compensation"):
        GimbalRateServo(rw, wheel_compensation=True)
    servo = GimbalRateServo(pyramid, bandwidth_rad_s=50.0)
    with pytest.raises(DimensionError, match="gimbal_rate"):
        servo.command(x, np.zeros(3), np.zeros(4))
    with pytest.raises(ModelParameterError, match=r"k Δt = 2.5 > 1"):
        simulate_steering(steer, servo, _profile, x, [0.0, 0.05])
    other = GimbalRateServo(VscmgSpacecraft(50.0, HUB_J, pyramid_array()))
    with pytest.raises(ModelParameterError, match="same"):
        simulate_steering(steer, other, _profile, x, [0.0, 0.01])
    with pytest.raises(ModelParameterError, match="kp_Nm"):
        QuaternionPD(pyramid, kp_Nm=-1.0, kd_Nms=1.0)
