"""The fault-tolerant hold's thrust steering (guidance.control.fault_hold): the stuck axis is
turned to the direction nearest its present one in which the stuck force plus the healthy
axes make exactly the wanted force."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from dynamics.errors import ModelParameterError
from dynamics.rigid_body import RigidBodyParams
from guidance.control.fault_hold import FaultHold, FaultHoldConfig, HoldMode, steer_direction
from guidance.plant import ActuatorModel, RelativeState
from guidance.plant.actuator_faults import StuckThruster
from guidance.plant.ports import DockingPort
from guidance.plant.thruster_health import ThrusterFdir


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


@pytest.mark.parametrize("force", [0.0, 0.3, -0.9, 2.0])
def test_the_steered_axis_makes_the_wanted_force_with_the_healthy_axes(force: float) -> None:
    """For random present directions ``c`` and wanted forces ``v`` (|v| > |F|): ``u`` is a
    unit vector with ``u . v = |F|``, so ``v - |F| u`` is perpendicular to ``u`` (the two
    healthy axes make it up exactly); among 400 directions on the same cone about ``v`` none
    is closer to ``c`` (the smallest slew)."""
    rng = np.random.default_rng(11)
    for _ in range(25):
        c = _unit(rng.normal(size=3))
        v = _unit(rng.normal(size=3)) * (abs(force) + rng.uniform(0.1, 4.0))
        u = steer_direction(c, v, force)
        assert np.linalg.norm(u) == pytest.approx(1.0, abs=1e-12)
        assert u @ v == pytest.approx(abs(force), abs=1e-9)
        rest = v - abs(force) * u
        assert abs(rest @ u) < 1e-9
        vh = _unit(v)
        cos_t = abs(force) / np.linalg.norm(v)
        a = np.cross(vh, [1.0, 0.0, 0.0])
        a = _unit(a) if np.linalg.norm(a) > 1e-6 else _unit(np.cross(vh, [0.0, 1.0, 0.0]))
        b = np.cross(vh, a)
        phis = np.linspace(0.0, 2.0 * np.pi, 400, endpoint=False)
        cone = (cos_t * vh[None, :] + np.sqrt(1 - cos_t**2)
                * (np.cos(phis)[:, None] * a + np.sin(phis)[:, None] * b))  # fmt: skip
        assert c @ u >= np.max(cone @ c) - 1e-9


def test_a_wanted_force_below_the_stuck_force_points_the_axis_along_it() -> None:
    """|v| < |F|: the best the chaser can do is the stuck force along v (u = v / |v|)."""
    u = steer_direction(np.array([0.0, 0.0, 1.0]), np.array([0.1, 0.2, 0.0]), 0.8)
    np.testing.assert_allclose(u, _unit(np.array([0.1, 0.2, 0.0])))


def test_the_retreat_must_end_before_the_hold_point() -> None:
    with pytest.raises(ModelParameterError, match="exit_margin_m = 5 m must be below"):
        FaultHoldConfig(8.0, clearance_m=4.0, exit_margin_m=5.0)


def _hold_at(rho: np.ndarray, rho_dot: np.ndarray) -> tuple[Any, Any]:
    """A FaultHold with the y pair stuck at +0.5 N (limits 5 N, 0.5 N m), reset at ``rho``
    [m] moving at ``rho_dot`` [m/s] (LVLH), and its first decision."""
    chaser = RigidBodyParams(200.0, (30.0, 35.0, 25.0), "chaser")
    port = DockingPort((0.0, 1.5, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    act = ActuatorModel(force_max_N=5.0, torque_max_Nm=0.5,
                        faults=(StuckThruster(1, 0.0, 0.5),))  # fmt: skip
    hold = FaultHold(chaser, port, FaultHoldConfig(8.0), 0.0011, 1.0)
    hold.set_health(ThrusterFdir(act, 0.0).report(0.0))
    m = RelativeState(0.0, rho, rho_dot, np.array([1.0, 0, 0, 0]), np.array([1.0, 0, 0, 0]),
                      np.zeros(3), np.zeros(3))  # fmt: skip
    hold.reset(0.0, m)
    return hold, hold.step(0.0, m)


def test_the_hold_brakes_when_it_could_not_stop_outside_the_sphere() -> None:
    """15 m out on -x, closing at 0.8 m/s: braking radially at half the 5 N / 200 kg of a
    healthy axis needs 0.64 / 0.025 = 25.6 m > 15 - 9 m, so the hold brakes at the full
    limit against the velocity (body x, healthy: -5 N); closing at 0.1 m/s (0.4 m) or
    moving out it does not. Every command holds the stuck force on y."""
    rho = np.array([-15.0, 0.0, 0.0])
    hold, d = _hold_at(rho, np.array([0.8, 0.0, 0.0]))
    assert hold.mode is HoldMode.HOLD and d.stats["fault_hold_braking"] == 1.0
    assert d.u_body[0] == -5.0 and d.u_body[1] == 0.5 and abs(d.u_body[2]) < 1e-9
    for v in ((0.1, 0.0, 0.0), (-0.5, 0.0, 0.0)):
        _, d = _hold_at(rho, np.array(v))
        assert d.stats["fault_hold_braking"] == 0.0 and d.u_body[1] == 0.5
