"""Fault injection (guidance.sim.faults, guidance.plant.actuator_faults,
guidance.scenario.faults): what each fault does to the measurement, the decision and the
actuator output; the guard catches a controller without its own fallback chain; the
seeded random draw stays in its documented ranges and is reproducible."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dynamics.batched import quat_conj, quat_exp, quat_log, quat_mul
from dynamics.errors import ModelParameterError
from dynamics.gravity import EARTH
from dynamics.rigid_body import RigidBodyParams
from guidance.control.pd import HoldPose, PDGains, PDRegulator
from guidance.plant import (
    ActuatorModel,
    InitialConditions,
    RelativeState,
    TruthPlant,
    TruthPlantConfig,
    circular_orbit,
)
from guidance.plant.actuator_faults import ActuatorDerating, StuckThruster
from guidance.scenario.faults import read_faults
from guidance.scenario.sections import FAULT_KINDS
from guidance.sim.faults import (
    BiasJump,
    FaultPlan,
    FaultWindow,
    InjectedFault,
    MeasurementFaults,
    fault_counts,
)
from guidance.sim.loop import PlantInputs, run_closed_loop
from guidance.sim.options import GuardOptions, RecordOptions
from guidance.sim.status import CommandSource, GuardCause, code_of

ORBIT = circular_orbit(500e3, math.radians(51.6))
CHASER = RigidBodyParams(150.0, (12.0, 15.0, 18.0), "chaser")
TARGET = RigidBodyParams(800.0, (300.0, 450.0, 600.0), "target")


def _m(t: float, k: float = 0.0) -> RelativeState:
    q = quat_exp(np.array([0.1, -0.2, 0.3]) * (1.0 + k))
    return RelativeState(t, np.array([1.0, -20.0, 2.0]) + k, np.array([0.01, 0.02, 0.0]), q,
                         quat_exp(np.array([0.0, 0.4, 0.1])), np.array([1e-3, 0, 0]),
                         np.array([0.0, 0.01, 0.04]))  # fmt: skip


def test_stuck_thruster_replaces_the_applied_force_only_after_its_start() -> None:
    """A thruster pair stuck at 0.7 N on body y from t = 10 s: before, the command passes;
    after, u_applied[1] = 0.7 N whatever was commanded, while u_limited (what the flight
    computer knows) keeps the saturated command; the misalignment rotates the stuck force
    like any other (step 5 of the actuator model)."""
    theta = np.array([0.0, 0.0, 0.02])
    act = ActuatorModel(force_max_N=5.0, force_misalignment_rad=theta,
                        faults=(StuckThruster(1, 10.0, 0.7),))  # fmt: skip
    u = np.array([1.0, -3.0, 2.0, 0.0, 0.0, 0.0])
    before = act.apply(u, 1.0, 9.0)
    after = act.apply(u, 1.0, 10.0)
    R = act.misalignment_rotation
    np.testing.assert_allclose(before.u_applied[0:3], R @ u[0:3])
    np.testing.assert_allclose(after.u_limited, u)
    np.testing.assert_allclose(after.u_applied[0:3], R @ np.array([1.0, 0.7, 2.0]))
    # without a time (API calls of old) no fault acts
    np.testing.assert_allclose(act.apply(u, 1.0).u_applied[0:3], R @ u[0:3])


def test_derating_scales_the_per_axis_and_norm_limits() -> None:
    """From t = 5 s 60 % of the force limits and 50 % of the torque limit remain: a 5 N
    per-axis box clips at 3 N, a 0.4 N m norm limit at 0.2 N m (direction kept); two
    deratings: the smaller fraction applies."""
    act = ActuatorModel(force_max_N=5.0, torque_norm_max_Nm=0.4,
                        faults=(ActuatorDerating(5.0, 0.6, 0.5), ActuatorDerating(8.0, 0.8)))
    u = np.array([4.0, -4.5, 1.0, 0.3, 0.4, 0.0])
    out = act.apply(u, 1.0, 6.0)
    np.testing.assert_allclose(out.u_limited[0:3], [3.0, -3.0, 1.0])
    np.testing.assert_allclose(out.u_limited[3:6], np.array([0.3, 0.4, 0.0]) * 0.2 / 0.5)
    assert list(out.saturated) == [True, True, False, True, True, False]
    np.testing.assert_allclose(act.apply(u, 1.0, 4.9).u_limited[0:3], [4.0, -4.5, 1.0])
    with pytest.raises(ModelParameterError, match="needs a torque limit"):
        ActuatorModel(force_max_N=5.0, faults=(ActuatorDerating(1.0, 1.0, 0.5),))
    with pytest.raises(ModelParameterError, match=r"must be in \(0, 1\]"):
        ActuatorDerating(1.0, 0.0)
    with pytest.raises(ModelParameterError, match="axis 0 \\(x\\), 1 \\(y\\) or 2"):
        StuckThruster(3, 1.0)


def test_measurement_faults_dropout_frozen_and_bias() -> None:
    """Dropout: every field NaN inside the window (time kept), never at k = 0; frozen: the
    last value before the window is repeated with the current time; bias jumps add up from
    their time on, the attitude one on the right (quat_log(q^-1 q_m) = the bias, in the
    body frame, as the sensor model's bias)."""
    b1 = BiasJump(3.0, [0.1, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 1e-3])
    b2 = BiasJump(4.0, [0.0, -0.2, 0.0], [0.0, 0.01, 0.0])
    plan = FaultPlan(dropout=(FaultWindow(0.0, 1.0),), frozen=(FaultWindow(6.0, 7.0),),
                     bias=(b1, b2))  # fmt: skip
    hook = MeasurementFaults(plan)
    m0 = hook(0, _m(0.0))
    assert np.all(np.isfinite(m0.rho))  # the first measurement initialises the controllers
    m1 = hook(1, _m(1.0))
    assert m1.t == 1.0 and all(np.all(np.isnan(np.asarray(getattr(m1, f)))) for f in
                               ("rho", "rho_dot", "q_chaser_to_lvlh", "Om_target"))
    assert np.array_equal(hook(2, _m(2.0)).rho, _m(2.0).rho)
    m4 = hook(4, _m(4.0))
    np.testing.assert_allclose(m4.rho - _m(4.0).rho, [0.1, -0.2, 0.0])
    np.testing.assert_allclose(m4.Om_chaser - _m(4.0).Om_chaser, [0.0, 0.0, 1e-3])
    dq = quat_mul(quat_conj(_m(4.0).q_chaser_to_lvlh), m4.q_chaser_to_lvlh)
    np.testing.assert_allclose(quat_log(dq), [0.0, 0.02, 0.0], atol=1e-12)
    m5 = hook(5, _m(5.0, k=1.0))
    frozen = [hook(k, _m(float(k), k=float(k))) for k in (6, 7)]
    for k, m in zip((6, 7), frozen, strict=True):
        assert m.t == float(k) and np.array_equal(m.rho, m5.rho)
    assert not np.array_equal(hook(8, _m(8.0, k=8.0)).rho, m5.rho)


def _pd_loop(plan: FaultPlan, guard: GuardOptions) -> object:
    ic = InitialConditions(ORBIT, (0.0, -5.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    plant = TruthPlant(TruthPlantConfig(CHASER, TARGET, actuators=ActuatorModel(force_max_N=2.0,
                       torque_max_Nm=0.2)), ic)  # fmt: skip
    n = EARTH.mean_motion(EARTH.radius + 500e3)
    pd = PDRegulator(CHASER, HoldPose((0.0, -5.0, 0.0)), PDGains(0.05, 1.0, 0.3, 1.0), n, 1.0)
    return run_closed_loop(plant, pd, 8.0, 1.0, guard=guard,
                           record=RecordOptions(progress=False),
                           inputs=PlantInputs(faults=plan))  # fmt: skip


def test_a_controller_without_a_fallback_chain_is_replaced_by_the_guard() -> None:
    """A PD regulator has no inject_failure: in a solver-failure window its step raises
    InjectedFault inside the loop's guard, which applies the guard's fallback (here a second
    PD) and logs the cause; the window's start and end are fault events, counted once."""
    plan = FaultPlan(solver_failure=(FaultWindow(2.0, 3.0),))
    fb = PDRegulator(CHASER, HoldPose((0.0, -5.0, 0.0)), PDGains(0.05, 1.0, 0.3, 1.0))
    res = _pd_loop(plan, GuardOptions(fallback=fb))
    log = res.log  # type: ignore[attr-defined]
    rows = log.commanded_rows
    src = log["source"][rows].astype(int)
    guard = log["guard"][rows].astype(int)
    assert list(np.nonzero(src == code_of(CommandSource.FALLBACK_CONTROLLER))[0]) == [2, 3]
    assert set(guard[[2, 3]]) == {code_of(GuardCause.CONTROLLER_EXCEPTION)}
    assert np.all(np.isfinite(log["u_command"][rows]))
    msgs = [e["message"] for e in log.events if e["kind"] == "guard"]
    assert len(msgs) == 2 and all(InjectedFault.__name__ in m for m in msgs)
    assert fault_counts(log.events) == {"solver_failure": 1}
    phases = [(e["t_s"], e["phase"]) for e in log.events if e["kind"] == "fault"]
    assert phases == [(2.0, "start"), (4.0, "end")]


def test_random_draw_is_seeded_and_within_the_documented_ranges() -> None:
    """200 drawn faults (seeds 0-3, 50 each, the table's maximum): every kind appears,
    start times in [10, 200] s, window lengths in [1, 10] s, bias components within
    +-0.05 m / 0.5 deg / 0.01 deg/s, stuck forces within 20 % of the 5 N axis limit (half
    failed off), derating fractions in [0.5, 0.9]; the same seed gives the same plan,
    another seed another."""
    table = {"random_count": 50}

    def draw(seed: int) -> FaultPlan:
        return read_faults(table, "t.toml", seed=seed, duration_s=600.0,
                           thrust_axis_limits_N=(5.0, 5.0, 5.0))  # fmt: skip

    plans = [draw(s) for s in range(4)]
    assert plans[0].windows() == draw(0).windows() != plans[1].windows()
    windows = [w for p in plans for w in p.windows()]
    assert len(windows) == 200 and {w[0].value for w in windows} == set(FAULT_KINDS)
    for _, t0, t1, _ in windows:
        assert 10.0 <= t0 <= 200.0
        if t1 is not None:
            assert 1.0 <= t1 - t0 <= 10.0
    for b in (b for p in plans for b in p.bias):
        assert np.all(np.abs(b.position_m) <= 0.05)
        assert np.all(np.abs(b.attitude_rad) <= math.radians(0.5) + 1e-15)
        assert np.all(np.abs(b.rate_rad_s) <= math.radians(0.01) + 1e-15)
    act = [a for p in plans for a in p.actuators]
    stuck = [a for a in act if isinstance(a, StuckThruster)]
    assert stuck and all(abs(a.force_N) <= 1.0 for a in stuck)
    assert any(a.force_N == 0.0 for a in stuck) and any(a.force_N != 0.0 for a in stuck)
    der = [a for a in act if isinstance(a, ActuatorDerating)]
    assert der and all(0.5 <= a.force_fraction <= 0.9 and 0.5 <= a.torque_fraction <= 0.9
                       for a in der)
