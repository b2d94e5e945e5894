"""The docking envelope (ocp/problems/docking/envelope.py) against independent computations.

The docked-point acceleration and torque are checked against a numerical integration of
the torque-free Euler equations (Wie, *Space Vehicle Dynamics and Control*, 2nd ed., sec.
6.2: ``J Om' = (J Om) x Om``, ``R' = R Om^``) and the second difference of the inertial
position ``R(t) c`` of the body point; the largest dockable rate against the demand
ratio on both sides of it, the worst axis against random body axes, and the closed-loop
refusal against those numbers (immediately, before any build).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from guidance.scenario import load_scenario
from ocp.errors import InfeasibleSpecError
from ocp.problems.docking.envelope import (
    docked_point,
    docked_point_acceleration,
    docking_envelope,
    rest_to_rest_time,
)
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.precheck import check_closed_loop
from ocp.problems.docking.problem import docking_model
from ocp.problems.docking.spec import TargetInitialState

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


@pytest.fixture(scope="module")
def spec() -> Any:
    return load_scenario(SCENARIOS / "docking_tumbling.toml").spec


def _hat(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _euler_rhs(J: np.ndarray, y: np.ndarray) -> np.ndarray:
    R, Om = y[:9].reshape(3, 3), y[9:]
    dOm = np.linalg.solve(J, np.cross(J @ Om, Om))
    return np.concatenate([(R @ _hat(Om)).reshape(9), dOm])


def _torque_free(J: np.ndarray, Om0: np.ndarray, t: np.ndarray) -> tuple[list[Any], list[Any]]:
    """RK4 of the torque-free rigid body from ``R = I``; ``(R(t), Om(t))`` at ``t``."""
    y = np.concatenate([np.eye(3).reshape(9), Om0])
    Rs, Oms, tc, dt = [], [], 0.0, 1e-4
    for tk in t:
        while tc < tk - 1e-12:
            h = min(dt, tk - tc)
            k1 = _euler_rhs(J, y)
            k2 = _euler_rhs(J, y + 0.5 * h * k1)
            k3 = _euler_rhs(J, y + 0.5 * h * k2)
            k4 = _euler_rhs(J, y + h * k3)
            y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            tc += h
        Rs.append(y[:9].reshape(3, 3).copy())
        Oms.append(y[9:].copy())
    return Rs, Oms


def _far_orbit_model(spec: Any) -> DockingModel:
    """The shipped model on an orbit so wide that the LVLH rate (~1e-13 rad/s) vanishes:
    LVLH is then inertial and the integration above is the exact reference."""
    return DockingModel(1e13, 0.0, spec.orbit.mu_m3_s2, spec.chaser, spec.target,
                        spec.chaser_port.as_tuple(), spec.target_port.as_tuple())  # fmt: skip


def test_docked_point_acceleration_and_torque_match_the_euler_equations(spec: Any) -> None:
    """Centripetal + Euler acceleration of the docked point and the docked chaser's torque
    equal the second difference of ``R(t) c`` and ``J_c dOm_c + Om_c x J_c Om_c`` with
    ``Om_c = R*^T Om_t(t)`` differenced along the integrated tumble (4.5 deg/s about the
    shipped off-principal axis, where the Euler term dominates)."""
    m = _far_orbit_model(spec)
    u = np.array([0.5, 2.0, 1.0]) / np.linalg.norm([0.5, 2.0, 1.0])
    Om0 = math.radians(4.5) * u
    c = docked_point(m)
    h = 0.05
    Rs, Oms = _torque_free(np.asarray(m.target.inertia_kgm2), Om0, np.array([0.0, h, 2 * h]))
    p = [R @ c for R in Rs]
    a_fd = (p[2] - 2 * p[1] + p[0]) / h**2  # at t = h, inertial = body axes at t = 0 ...
    a_fd = Rs[1].T @ a_fd  # ... expressed in the body axes at t = h
    acc, tau = docked_point_acceleration(m, np.array([1.0, 0.0, 0.0, 0.0]), Oms[1], c)
    assert np.linalg.norm(acc - a_fd) < 1e-4 * np.linalg.norm(acc)
    Rst = m.docked_rotation
    Jc = np.asarray(m.chaser.inertia_kgm2)
    Om_c = [Rst.T @ w for w in Oms]
    dOm_c = (Om_c[2] - Om_c[0]) / (2 * h)
    tau_ref = Jc @ dOm_c + np.cross(Om_c[1], Jc @ Om_c[1])
    assert np.linalg.norm(tau - tau_ref) < 1e-4 * np.linalg.norm(tau)
    # the Euler term matters off the principal axes: it adds over a third here
    centripetal = np.linalg.norm(np.cross(Oms[1], np.cross(Oms[1], c)))
    assert np.linalg.norm(acc) > 1.3 * centripetal


def test_largest_rates_bracket_the_limit_and_the_worst_axis_is_the_worst(spec: Any) -> None:
    """Demand ratio <= 1 just below ``max_rate`` and > 1 just above it (actual axis); no
    random body axis has a smaller limit than the reported worst one, and the worst axis
    reaches the limit; the limit is the rate where the ratio, quadratic in the rate, is 1."""
    m = docking_model(spec)
    ts = spec.target_state
    u = ts.omega_body_rad_s / np.linalg.norm(ts.omega_body_rad_s)
    t0 = time.perf_counter()
    env = docking_envelope(m, spec.actuators, ts.q_lvlh_wxyz, ts.omega_body_rad_s)
    assert time.perf_counter() - t0 < 0.5
    assert env.feasible
    for f, ok in ((0.999, True), (1.001, False)):
        e = docking_envelope(m, spec.actuators, ts.q_lvlh_wxyz, f * env.max_rate_rad_s * u)
        assert e.feasible is ok
    # quadratic in the rate (the LVLH rate 1.1e-3 rad/s aside): ratio(w) ~ (w / w_max)^2
    assert env.ratio == pytest.approx((env.rate_rad_s / env.max_rate_rad_s) ** 2, rel=0.05)
    w_worst = env.max_rate_worst_rad_s
    assert math.degrees(w_worst) == pytest.approx(5.97, abs=0.02)  # 5 N / 200 kg, c = 2.3 m
    rng = np.random.default_rng(1)
    axes = rng.standard_normal((300, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    fm = _far_orbit_model(spec)
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    a_lim = np.asarray(spec.actuators.thrust_max_N) / spec.chaser.mass_kg
    t_lim = np.asarray(spec.actuators.torque_max_Nm)

    def ratio(om: np.ndarray) -> float:  # per chaser body axis, written out
        acc, tau = docked_point_acceleration(fm, q0, om, docked_point(fm))
        acc_c = fm.docked_rotation.T @ acc
        return float(max(np.max(np.abs(acc_c) / a_lim), np.max(np.abs(tau) / t_lim)))

    assert max(ratio(w_worst * a) for a in axes) <= 1.0 + 1e-6
    assert ratio(w_worst * env.worst_axis) == pytest.approx(1.0, abs=1e-6)


def test_a_tumble_just_above_the_limit_is_refused_at_once_with_the_limits(spec: Any) -> None:
    """1 % above the largest dockable rate about the worst body axis: the closed-loop check
    refuses before any build and names both limits; 1 % below passes."""
    import dataclasses

    m = docking_model(spec)
    env = docking_envelope(m, spec.actuators, spec.target_state.q_lvlh_wxyz,
                           spec.target_state.omega_body_rad_s)  # fmt: skip
    w = env.max_rate_worst_rad_s

    def at(f: float) -> Any:
        ts = TargetInitialState(q_lvlh_wxyz=spec.target_state.q_lvlh_wxyz,
                                omega_body_rad_s=f * w * env.worst_axis)  # fmt: skip
        return dataclasses.replace(spec, target_state=ts)

    s = at(1.01)
    t0 = time.perf_counter()
    with pytest.raises(InfeasibleSpecError) as info:
        check_closed_loop(s, docking_model(s))
    assert time.perf_counter() - t0 < 0.5
    msg = str(info.value)
    assert "\n" not in msg and "beyond the docking envelope" in msg
    limit = f"{math.degrees(w):.3g} deg/s about any axis"
    assert limit in msg and f"{math.degrees(1.01 * w):.3g} deg/s" in msg, msg
    assert "[target] tumble_rate_deg_s" in info.value.keys
    check_closed_loop(at(0.99), docking_model(at(0.99)))


def test_rest_to_rest_time_is_the_bang_bang_closed_form() -> None:
    """``2 sqrt(d / a)``: 60 m at 0.025 m/s^2 take 97.98 s (accelerate half, brake half)."""
    assert rest_to_rest_time(60.0, 0.025) == pytest.approx(2.0 * math.sqrt(2400.0))
    assert rest_to_rest_time(0.0, 0.025) == 0.0
