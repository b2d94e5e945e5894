"""Closed-loop tests of the docking NMPC (guidance.control.nmpc) against the truth plant:
docking with a tumbling target under noise and model mismatch, the fallback chain
(shifted plan, then the safe PD hold) never passing NaN, sensor dropouts, setup errors."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from dynamics.batched import quat_to_rot
from dynamics.layout import layout_slices
from dynamics.rigid_body import RigidBodyParams
from guidance.control.base import MEASUREMENT_FIELDS, ControlStatus
from guidance.control.nmpc import (
    FallbackPolicy,
    NmpcDockingController,
    model_state,
)
from guidance.control.phases import ApproachPlan
from guidance.plant import (
    ActuatorModel,
    DockingPort,
    InitialConditions,
    ModelMismatch,
    RelativeState,
    SensorModel,
    TruthPlant,
    TruthPlantConfig,
    circular_orbit,
)
from guidance.sim.loop import DockingChecks, PlantInputs, run_closed_loop
from guidance.sim.options import GuardOptions, RecordOptions
from guidance.sim.safety import ApproachCone as SafetyCone
from guidance.sim.safety import SafetyMonitor
from guidance.sim.status import TerminationStatus, code_of
from guidance.sim.success import DockingSuccessCriteria
from ocp.problems.docking.nmpc import (
    InfeasibleConfigurationError,
    NmpcConfig,
    NmpcMode,
    RtiFeedback,
    rti_qp,
    same_hemisphere,
)
from ocp.problems.docking.nmpc_stage import MODEL_STATE
from ocp.problems.docking.nmpc_types import QpBackend
from ocp.problems.docking.spec import ActuatorLimits, ApproachCone, KeepOutZone, PathConstraints

CHASER = RigidBodyParams(150.0, (12.0, 15.0, 18.0), "chaser")
TARGET = RigidBodyParams(800.0, (300.0, 450.0, 600.0), "target")
PORT_C = DockingPort((0.8, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), "chaser port")
PORT_T = DockingPort((0.0, -1.5, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0), "target port")
ORBIT = circular_orbit(500e3, math.radians(51.6))
TUMBLE = np.radians([0.5, 1.0, 2.0])  # 2.3 deg/s
KEEP_OUT_R = 5.0
LIMITS = ActuatorLimits(5.0, 0.5)
CONS = PathConstraints(KeepOutZone(KEEP_OUT_R, margin_fraction=0.15),
                       ApproachCone(math.radians(25.0), math.radians(5.0)))  # fmt: skip
PLAN = ApproachPlan(hold_standoff_m=6.0, approach_speed_m_s=0.05)
CRITERIA = DockingSuccessCriteria(0.05, 0.03, math.radians(3.0), math.radians(3.0),
                                  math.radians(1.0), dwell_time_s=3.0)  # fmt: skip
SAFETY = SafetyMonitor(KEEP_OUT_R, SafetyCone.from_port(PORT_T, math.radians(30.0)), 300.0)
QUIET = RecordOptions(progress=False)
SENSORS = SensorModel(position_sigma_m=0.01, velocity_sigma_m_s=1e-3, attitude_sigma_rad=1e-3,
                      rate_sigma_rad_s=1e-4, seed=3)  # fmt: skip
#: 5 % chaser mass, 5-7 % inertia errors on both bodies (the target's tumble prediction too)
MISMATCH = ModelMismatch(1.05, (0.93, 1.06, 0.95), 1.0, (1.07, 0.95, 1.04))
#: Slices of the logged relative state (``rel_truth``: the measurement layout).
_REL = layout_slices(MEASUREMENT_FIELDS)


def _plant(rho: Any = (10.0, -40.0, 5.0), **cfg: Any) -> TruthPlant:
    ic = InitialConditions(ORBIT, rho, target_rate_body_rad_s=TUMBLE)
    base: dict[str, Any] = dict(actuators=ActuatorModel(force_max_N=5.0, torque_max_Nm=0.5),
                                sensors=SENSORS, mismatch=MISMATCH)  # fmt: skip
    base.update(cfg)
    return TruthPlant(TruthPlantConfig(CHASER, TARGET, **base), ic)


def _controller(plant: TruthPlant, **cfg: Any) -> NmpcDockingController:
    policy = cfg.pop("policy", None)
    return NmpcDockingController.for_plant(
        plant, PORT_C, PORT_T, LIMITS, CONS,
        NmpcConfig(**{"N": 40, "sample_time_s": 1.0, "mode": NmpcMode.RTI, **cfg}), PLAN,
        policy,
    )  # fmt: skip


def _cm_outside_corridor(rel: np.ndarray) -> np.ndarray:
    """Per logged truth row: chaser CM inside the keep-out sphere and outside the 30 deg
    cone (what SafetyMonitor forbids), recomputed independently from the logged truth."""
    out = np.zeros(len(rel), dtype=bool)
    apex, axis = np.asarray(PORT_T.position_m), np.asarray(PORT_T.axis)
    for i, row in enumerate(rel):
        rho, q_t = row[_REL["rho"]], row[_REL["q_target_to_lvlh"]]
        r = quat_to_rot(q_t).T @ rho
        d = r - apex
        inside_cone = d @ axis >= np.linalg.norm(d) * math.cos(math.radians(30.0))
        out[i] = np.linalg.norm(rho) < KEEP_OUT_R and not inside_cone
    return out


@pytest.mark.parametrize("feedback", [RtiFeedback.QP, RtiFeedback.SENSITIVITY])
def test_nmpc_docks_with_tumbling_target_on_truth_plant(feedback: RtiFeedback) -> None:
    """THE headline case: the target tumbles at 2.3 deg/s (full-body gravity gradient, J2),
    the chaser starts 41 m away; 5 N / 0.5 N m per-axis saturation, sensor noise (1 cm,
    1 mm/s, 1 mrad, 1e-4 rad/s), 5 % mass and 5-7 % inertia mismatch of BOTH bodies in the
    controller. The RTI NMPC (N = 40 x 1 s) reaches the hold point, switches to the glide
    slope and docks: every capture criterion (port error < 5 cm, speed < 3 cm/s,
    misalignment < 3 deg, rate < 1 deg/s) holds for 3 s on the TRUE plant; the truth never
    violates the hard keep-out/corridor rule (re-derived from the logged truth here).
    Both RTI feedbacks: the QP at the measured state, and the Riccati sensitivity of the QP
    solved for the predicted state (measured: 0.65 cm / 8.6 mm/s / 0.06 deg at 256 s,
    delta-v 6.2 m/s; and 1.0 cm / 6.1 mm/s / 0.16 deg at 181 s, delta-v 4.0 m/s; most of
    the delta-v holds the chaser on the hold point that turns with the target)."""
    plant = _plant()
    ctrl = _controller(plant, rti_feedback=feedback)
    res = run_closed_loop(plant, ctrl, 600.0,
                          checks=DockingChecks((PORT_C, PORT_T), CRITERIA, SAFETY),
                          record=QUIET)  # fmt: skip
    assert res.status is TerminationStatus.DOCKED, res.reason
    e = res.final_errors
    assert e is not None
    assert e.position_error_m < 0.05 and e.relative_speed_m_s < 0.03
    assert e.axis_misalignment_rad < math.radians(3.0)
    assert not np.any(_cm_outside_corridor(res.log["rel_truth"]))
    assert res.t_end < 400.0
    # delta-v: at least the straight-line transfer, and bounded (measured: 4.0-6.2 m/s)
    assert 0.5 < res.delta_v_m_s < 10.0
    assert res.fallbacks["guard"] == {}
    statuses = res.fallbacks["controller_status"]
    assert statuses.get("ok", 0) >= 0.95 * res.steps
    assert "fallback_safe" not in statuses


def test_failing_solver_uses_shifted_plan_then_safe_fallback() -> None:
    """A QP that can never converge (one interior-point iteration): after the cold start the
    command comes from the shifted plan for exactly max_shifted_steps samples
    (FALLBACK_SHIFTED_PLAN), then from the safe PD hold (FALLBACK_SAFE), with the cause in
    the events; no NaN ever reaches the plant and the loop's guard never fires."""
    plant = _plant(rho=(6.0, -25.0, 3.0))
    ctrl = _controller(plant, qp=rti_qp({"iter_max": 1}),
                       policy=FallbackPolicy(max_shifted_steps=4, retry_every=1000))
    res = run_closed_loop(plant, ctrl, 20.0, checks=DockingChecks((PORT_C, PORT_T), safety=SAFETY),
                          record=QUIET)  # fmt: skip
    log = res.log
    st = log["controller_status"][log.commanded_rows].astype(int)
    shifted = code_of(ControlStatus.FALLBACK_SHIFTED_PLAN)
    safe = code_of(ControlStatus.FALLBACK_SAFE)
    assert list(st[:4]) == [shifted] * 4
    assert np.all(st[4:] == safe) and len(st) == 20
    assert np.all(np.isfinite(log["u_command"][log.commanded_rows]))
    assert res.fallbacks["guard"] == {}
    msgs = [ev["message"] for ev in log.events if ev["kind"] == "controller_event"]
    assert any("QP failed" in m and "shifted previous plan" in m for m in msgs)
    assert any("SAFE FALLBACK" in m for m in msgs)


def test_nan_measurement_falls_back_to_the_shifted_plan_and_recovers() -> None:
    """A 3-sample sensor dropout (NaN measurement forwarded to the controller): the shifted
    plan flies those samples (stated cause), then the NMPC resumes (OK)."""
    plant = _plant(rho=(6.0, -25.0, 3.0))
    ctrl = _controller(plant)

    def dropout(k: int, m: RelativeState) -> RelativeState:
        if 5 <= k < 8:
            return m._replace(rho=np.full(3, np.nan))
        return m

    res = run_closed_loop(plant, ctrl, 15.0, checks=DockingChecks((PORT_C, PORT_T)),
                          record=QUIET, inputs=PlantInputs(measurement_hook=dropout),
                          guard=GuardOptions(forward_nonfinite_measurements=True))
    st = res.log["controller_status"][res.log.commanded_rows].astype(int)
    assert list(st[5:8]) == [code_of(ControlStatus.FALLBACK_SHIFTED_PLAN)] * 3
    assert np.all(st[8:] == code_of(ControlStatus.OK))
    assert np.all(np.isfinite(res.log["u_command"][res.log.commanded_rows]))
    msgs = [ev["message"] for ev in res.log.events if ev["kind"] == "controller_event"]
    assert sum("measurement has NaN/inf" in m for m in msgs) == 3


def test_impossible_configuration_is_refused_before_the_first_step() -> None:
    """0.1 N on 150 kg cannot hold even the docked point 2.3 m from a target tumbling at
    2.3 deg/s (needs ~4e-3 m/s^2, has 6.7e-4): reset raises InfeasibleConfigurationError,
    so the run stops before any command is applied."""
    plant = _plant()
    ctrl = NmpcDockingController.for_plant(plant, PORT_C, PORT_T, ActuatorLimits(0.1, 0.5),
                                           CONS, NmpcConfig(N=20), PLAN)  # fmt: skip
    with pytest.raises(InfeasibleConfigurationError, match="cannot follow the tumbling"):
        run_closed_loop(plant, ctrl, 10.0, record=QUIET)
    assert plant.t == 0.0


def test_model_state_is_a_reordering() -> None:
    """The measurement's fields map one-to-one onto the DockingModel layout."""
    m = RelativeState(0.0, np.arange(3.0), np.arange(3.0, 6.0), np.array([1.0, 0, 0, 0]),
                      np.array([0.0, 1, 0, 0]), np.arange(6.0, 9.0), np.arange(9.0, 12.0))
    x = model_state(m)
    assert np.array_equal(x, np.concatenate([np.arange(6.0), [1, 0, 0, 0], np.arange(6.0, 9.0),
                                             [0, 1, 0, 0], np.arange(9.0, 12.0)]))


def test_sample_time_shorter_than_the_solver_is_reported() -> None:
    """A deadline no solver can meet (1 us): every RTI sample still commands its QP step
    (the step is usable) but is flagged: ``deadline_missed`` = 1 in the stats and a
    'deadline missed' event with the measured solve time."""
    plant = _plant(rho=(6.0, -25.0, 3.0))
    ctrl = _controller(plant, deadline_s=1e-6)
    res = run_closed_loop(plant, ctrl, 5.0, checks=DockingChecks((PORT_C, PORT_T)), record=QUIET)
    st = res.log["controller_status"][res.log.commanded_rows].astype(int)
    assert np.all(st == code_of(ControlStatus.OK))
    msgs = [ev["message"] for ev in res.log.events if ev["kind"] == "controller_event"]
    assert sum("deadline missed" in m for m in msgs) == 5
    assert ctrl.last_solution is not None and ctrl.last_solution.deadline_missed


def test_a_measured_quaternion_of_the_other_sign_gives_the_same_command() -> None:
    """``q`` and ``-q`` are one attitude: the measurement is canonical (``w >= 0``) while
    the plan's quaternions are continuous, so a chaser turning past 180 deg is measured
    with the sign opposite to its plan. Two controllers on the same plant state, one fed
    both quaternions negated at its second sample, must command the same (to the QP's
    round-off); without the hemisphere alignment the initial-state constraint asked the
    linearised dynamics for a jump of 2 in the quaternion and the RTI's QP saturated
    every actuator."""
    m0 = _plant().measure()
    ctrl = _controller(_plant(), qp_backend=QpBackend.HPIPM)  # no QP compilation
    same = m0._replace(t=1.0)
    flipped = same._replace(q_chaser_to_lvlh=-np.asarray(same.q_chaser_to_lvlh),
                            q_target_to_lvlh=-np.asarray(same.q_target_to_lvlh))  # fmt: skip
    u = []
    for m in (same, flipped):  # the same cold start (IPOPT is deterministic), then one RTI
        ctrl.reset(0.0, m0)
        u.append(ctrl.step(1.0, m).u_body)
    u_same, u_flip = u
    assert np.all(np.isfinite(u_same))
    assert np.allclose(u_flip, u_same, rtol=0.0, atol=1e-9)
    # the alignment itself: negates only the quaternion blocks in the other hemisphere
    x = model_state(same)
    xf = model_state(flipped)
    q_c, q_t = MODEL_STATE["q_c"], MODEL_STATE["q_t"]
    assert np.array_equal(same_hemisphere(xf, x[q_c], x[q_t]), x)
    assert np.array_equal(same_hemisphere(x, x[q_c], None), x)
    assert np.array_equal(same_hemisphere(xf, None, None), xf)
