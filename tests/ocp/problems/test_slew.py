"""Attitude slews (ocp.problems.slew): verified optimality against the eigenaxis manoeuvre
and the Riemannian-cubic minimum-energy slew, and a 4-unit pyramid VSCMG slew.

Every solution is re-simulated with CVODES (sample-and-hold controls): the terminal
attitude and rates are those of the continuous dynamics under the NLP's controls, so a
"faster than eigenaxis" claim is about a real manoeuvre, not a discretisation artefact.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dynamics.quaternion import quat_from_axis_angle
from dynamics.vscmg import Friction, VscmgSpacecraft
from dynamics.vscmg_geometry import pyramid_array
from ocp import OcpResult
from ocp.errors import OcpDefinitionError
from ocp.problems import Discretisation, Horizon, RigidBodySlew, RigidSlewSpec, SlewObjective
from ocp.problems.slew import (
    VscmgSlew,
    VscmgSlewSpec,
    vscmg_servo_model,
    vscmg_servo_model_full,
    vscmg_singularity_measure,
)

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _q(axis: tuple[float, float, float], angle_rad: float) -> np.ndarray:
    e = np.asarray(axis, dtype=float)
    return np.asarray(quat_from_axis_angle(e / np.linalg.norm(e), angle_rad), dtype=float)


def _min_time_slew(axis: tuple[float, float, float], angle: float, J: float, tau: float,
                   N: int = 40) -> tuple[RigidBodySlew, OcpResult]:  # fmt: skip
    spec = RigidSlewSpec(J * np.eye(3), IDENTITY, _q(axis, angle), tau, Horizon.free(0.01, 1e4),
                         discretisation=Discretisation(N=N, n_substeps=2))  # fmt: skip
    slew = RigidBodySlew(spec)
    return slew, slew.solve()


def test_time_optimal_180_deg_roll_beats_eigenaxis_bilimoria_wie() -> None:
    """Bilimoria & Wie (JGCD 16(3), 1993): for an inertially symmetric body with per-axis
    torque bounds, the rest-to-rest eigenaxis bang-bang manoeuvre (time
    ``2 sqrt(theta J / tau)`` about a body axis) is NOT time-optimal; the optimum uses all
    three torques and is about 8.5 % faster for a 180 deg roll.

    Normalised case J = 1, tau = 1, theta = pi: eigenaxis 3.5449; measured T* = 3.2442
    (N = 40, 60 IPOPT iterations, 0.2 s), 8.5 % faster, verified by CVODES (terminal
    attitude error 1e-7 rad); 97 % of the torque samples saturated. (N = 80: 3.2431.)
    """
    slew, res = _min_time_slew((1.0, 0.0, 0.0), math.pi, 1.0, 1.0)
    T_eig = 2.0 * math.sqrt(math.pi * 1.0 / 1.0)
    assert slew.eigenaxis is not None
    np.testing.assert_allclose(slew.eigenaxis.T, T_eig, rtol=1e-12)
    assert res.success
    assert res.T < 0.93 * T_eig, (res.T, T_eig)  # strictly (and substantially) faster
    v = slew.verify(res)
    assert v.attitude_error_rad < 1e-5 and v.rate_error_rad_s < 1e-5
    assert v.torque_margin > -1e-7
    # bang-bang on every axis: nearly all torque samples saturated
    assert np.mean(np.abs(res.U) > 0.99) > 0.8


def test_time_optimal_slew_about_a_skew_axis_beats_eigenaxis() -> None:
    """150 deg about e = (1, 2, 3)/sqrt(14) (no body axis), J = 50 kg m^2 I, tau = 0.5 N m.

    Two eigenaxis benchmarks: the body-axis formula ``2 sqrt(theta J / tau)`` = 32.36 s and
    the eigenaxis manoeuvre about ``e`` itself with the largest feasible torque along it
    (``tau / max|e_i|``: the z torque saturates), ``2 sqrt(theta J max|e_i| / tau)`` =
    28.98 s. Measured T* = 26.685 s (N = 40, 28 iterations), 7.9 % faster than the latter;
    CVODES verified (attitude error 1e-7 rad).
    """
    J, tau, theta = 50.0, 0.5, math.radians(150.0)
    e = np.array([1.0, 2.0, 3.0]) / math.sqrt(14.0)
    slew, res = _min_time_slew((1.0, 2.0, 3.0), theta, J, tau)
    T_body = 2.0 * math.sqrt(theta * J / tau)
    T_axis = 2.0 * math.sqrt(theta * J * np.max(np.abs(e)) / tau)
    assert slew.eigenaxis is not None
    np.testing.assert_allclose(slew.eigenaxis.T, T_axis, rtol=1e-9)
    assert res.success
    assert res.T < 0.95 * T_axis < T_body
    v = slew.verify(res)
    assert v.attitude_error_rad < 1e-5 and v.rate_error_rad_s < 1e-6


def test_min_energy_rest_to_rest_slew_is_the_cubic_geodesic() -> None:
    """For a symmetric body (``Om' = tau / j``) the rest-to-rest minimum of
    ``int |tau|^2 dt`` over a fixed T is the geodesic (eigenaxis) rotation with a cubic
    angle profile (a Riemannian cubic: Noakes, Heinzinger & Paden, IMA J. Math. Control
    Inf. 6, 1989; Crouch & Silva Leite, J. Dyn. Control Syst. 1, 1995), with cost
    ``12 j^2 theta^2 / T^3``. The NLP normalises by tau_max^2; piecewise-constant torques
    can only cost more, by O(h^2): measured +6.3e-4 at N = 40, +1.6e-4 at N = 80 (ratio
    4.0), 6 IPOPT iterations each.
    """
    j, tau, theta, T = 20.0, 1.0, math.radians(90.0), 30.0
    J_star = 12.0 * j**2 * theta**2 / T**3 / tau**2
    gaps = []
    for N in (40, 80):
        spec = RigidSlewSpec(j * np.eye(3), IDENTITY, _q((0.3, -0.5, 0.8), theta), tau,
                             Horizon.fixed(T), objective=SlewObjective.minimum_energy(),
                             discretisation=Discretisation(N=N, n_substeps=2))  # fmt: skip
        slew = RigidBodySlew(spec)
        res = slew.solve()
        assert res.success
        gaps.append((res.cost - J_star) / J_star)
        v = slew.verify(res)
        assert v.attitude_error_rad < 1e-6
    assert 0.0 < gaps[1] < gaps[0] < 2e-3
    assert 3.0 < gaps[0] / gaps[1] < 5.0  # O(h^2)


def test_slew_specs_reject_bad_input() -> None:
    """Named errors: non-unit quaternion, non-positive torque, time objective on a fixed
    horizon, free-horizon bounds."""
    with pytest.raises(ValueError, match="RigidSlewSpec.qf_wxyz"):
        RigidSlewSpec(np.eye(3), IDENTITY, [1.0, 1.0, 0.0, 0.0], 1.0, Horizon.free(1, 10))
    with pytest.raises(OcpDefinitionError, match="RigidSlewSpec.torque_max_Nm"):
        RigidSlewSpec(np.eye(3), IDENTITY, IDENTITY, 0.0, Horizon.free(1, 10))
    with pytest.raises(OcpDefinitionError, match="objective has a time term"):
        RigidSlewSpec(np.eye(3), IDENTITY, IDENTITY, 1.0, Horizon.fixed(10.0))


# ------------------------------------------------------------------ VSCMG
def _pyramid(friction: Friction | None = None) -> VscmgSpacecraft:
    return VscmgSpacecraft(hub_mass=50.0, hub_inertia=np.diag([10.0, 12.0, 8.0]),
                           units=pyramid_array(), friction=friction or Friction())  # fmt: skip


def test_vscmg_servo_model_equals_the_euler_poincare_model() -> None:
    """The compact servo model (hand-reduced, equations.md §7 with zero offsets) equals the
    generic Euler-Poincare model built by automatic differentiation (thesis eqs. 63-69):
    same state rates and motor torques at random states (full hub inertia, friction), and
    feeding those torques to ``VscmgSpacecraft.ode`` gives the same rates (it is the same
    dynamics with the accelerations as inputs)."""
    rng = np.random.default_rng(7)
    sc = VscmgSpacecraft(
        hub_mass=50.0,
        hub_inertia=np.array([[10.0, 0.3, -0.2], [0.3, 12.0, 0.1], [-0.2, 0.1, 8.0]]),
        units=pyramid_array(), friction=Friction(0.01, 0.002, 0.001, 0.0005),
    )  # fmt: skip
    compact, full = vscmg_servo_model(sc), vscmg_servo_model_full(sc)
    for _ in range(10):
        q = rng.normal(size=4)
        x = np.concatenate([q / np.linalg.norm(q), 0.1 * rng.normal(size=3), rng.normal(size=4),
                            0.5 * rng.normal(size=4), 300.0 + 50.0 * rng.normal(size=4)])
        u, p = rng.normal(size=8), rng.normal(size=3)
        xd_c, tau_c = (np.asarray(v, dtype=float).ravel() for v in compact(x, u, p))
        xd_f, tau_f = (np.asarray(v, dtype=float).ravel() for v in full(x, u, p))
        np.testing.assert_allclose(xd_c, xd_f, rtol=1e-9, atol=1e-9 * np.max(np.abs(xd_f)))
        np.testing.assert_allclose(tau_c, tau_f, rtol=1e-9, atol=1e-9 * np.max(np.abs(tau_f)))
        xd_torque = np.asarray(sc.ode(x, tau_c, p), dtype=float).ravel()
        np.testing.assert_allclose(xd_torque, xd_c, rtol=1e-9, atol=1e-9 * np.max(np.abs(xd_c)))


@pytest.mark.slow
def test_vscmg_pyramid_min_time_slew_verified_and_transcriptions_agree() -> None:
    """30 deg slew of a hub with a 4-unit pyramid (SMALLSAT units, rotors at 300 rad/s,
    h = 6 N m s each), gimbal rates <= 1 rad/s, rotor speeds in [200, 400] rad/s, motor
    torques <= 1 N m (gimbal) / 0.05 N m (rotor), singularity measure det(C C^T) >= 0.3
    (1.185 at the zero-momentum start).

    Verified with CVODES through the FULL Euler-Poincare model: terminal attitude and rest,
    gimbal-rate bound (exact between nodes: rates are piecewise linear), the inertial
    angular momentum stays zero (no external moment, thesis eq. 66), and multiple shooting
    and Radau collocation (both cold, from the SLERP guess) give the same minimum time.
    Measured: T* = 2.8217 s (N = 20; MS 30 iterations, DC 28; relative difference 1.5e-5),
    terminal attitude error 3e-5 rad (MS) / 3e-7 rad (DC), momentum drift 5e-7 N m s;
    the motor torques, bounded at both ends of each interval, exceed 1 N m between them by
    at most 0.027 N m (2.7 %).
    """
    sc = _pyramid()
    spec = VscmgSlewSpec(
        sc, IDENTITY, _q((0.0, 0.6, 0.8), math.radians(30.0)), rotor_speed0_rad_s=300.0,
        gimbal_rate_max_rad_s=1.0, rotor_speed_bounds_rad_s=(200.0, 400.0),
        gimbal_torque_max_Nm=1.0, rotor_torque_max_Nm=0.05, gimbal_accel_max_rad_s2=4.0,
        rotor_accel_max_rad_s2=2.0, horizon=Horizon.free(0.5, 60.0, 10.0),
        objective=SlewObjective.minimum_time(), singularity_floor=0.3,
        discretisation=Discretisation(N=20, n_substeps=1),
    )  # fmt: skip
    ms = VscmgSlew(spec)
    r_ms = ms.solve()
    assert r_ms.success
    v = ms.verify(r_ms)
    assert v.attitude_error_rad < 1e-4 and v.extra["hub_rate_error"] < 1e-4
    assert v.extra["gimbal_rate_margin"] > -1e-6 and v.extra["rotor_speed_margin"] > 0.0
    assert v.extra["momentum_drift"] < 1e-5  # N m s, of h = 6 N m s per rotor
    m_nodes = np.array([float(ms.measure(xk[7:11])) for xk in r_ms.X])
    assert np.min(m_nodes) > 0.3 - 1e-6 and v.extra["singularity_min"] > 0.25
    assert v.torque_margin > -0.05  # between-node excursion of the state-dependent torque
    dc = VscmgSlew(dataclasses.replace(spec, discretisation=Discretisation(N=20,
                                                                           method="collocation")))
    r_dc = dc.solve()
    assert r_dc.success
    np.testing.assert_allclose(r_dc.T, r_ms.T, rtol=1e-4)
    assert dc.verify(r_dc).attitude_error_rad < 1e-5


def test_singularity_measure_vanishes_at_the_saturation_singularity() -> None:
    """m = det(C C^T) is 0 at a singular gimbal configuration: at the momentum-envelope
    (saturation) singularity along a direction u every rotor axis beta_i is the projection
    of u on the plane normal to g_i, so every torque direction t_i = g_i x beta_i is normal
    to u and C has rank 2 (Margulies & Aubrun, J. Astronaut. Sci. 26, 1978; Wie, *Space
    Vehicle Dynamics and Control*, sec. 7.7). Elsewhere m equals det(C C^T) of C built by
    hand from the unit geometry."""
    sc = _pyramid()
    m = vscmg_singularity_measure(sc)
    assert float(m(np.zeros(4))) > 1.0
    for u in (np.array([1.0, 0.0, 0.0]), np.array([0.3, -0.4, 0.866])):
        u = u / np.linalg.norm(u)
        al = np.array([math.atan2(float(u @ np.cross(un.gimbal_axis, un.spin_axis0)),
                                  float(u @ un.spin_axis0)) for un in sc.units])  # fmt: skip
        assert abs(float(m(al))) < 1e-12
    rng = np.random.default_rng(3)
    for _ in range(5):
        al = rng.uniform(-math.pi, math.pi, 4)
        C = np.column_stack([np.cross(un.gimbal_axis, np.asarray(un.spin_axis(a)).ravel())
                             for un, a in zip(sc.units, al, strict=True)])  # fmt: skip
        np.testing.assert_allclose(float(m(al)), np.linalg.det(C @ C.T), rtol=1e-10)
