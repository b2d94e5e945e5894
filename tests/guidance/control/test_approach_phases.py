"""The approach scaled to the tumble (guidance.control.phases): hold, shorter hold or direct
approach from the hold-point demand; the braking glide slope; a fast tumble inside the
docking envelope docks in closed loop on the truth plant."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dynamics.errors import ModelParameterError
from dynamics.quaternion import rot_to_quat
from guidance.apps.campaign.docking_run import docking_campaign, override_scenario
from guidance.apps.missions.run import run_closed_loop_scenario
from guidance.control.nmpc import CORRIDOR_MARGIN_RAD, nmpc_corridor
from guidance.control.phases import (
    DIRECT_APPROACH_SPEED_M_S,
    GAVE_UP,
    HOLD_THRUST_FRACTION,
    ApproachPlan,
    ApproachScheduler,
    DockingPhase,
    docking_weights,
    glide_slope,
    hold_point,
    plan_for_tumble,
)
from guidance.scenario import read_toml, scenario_from_dict
from ocp.problems.docking.envelope import docking_envelope
from ocp.problems.docking.nmpc_reachability import hold_point_demand
from ocp.problems.docking.nmpc_stage import NmpcWeights
from ocp.problems.docking.problem import docking_model

SHIPPED = Path(__file__).resolve().parents[3] / "scenarios" / "docking_tumbling.toml"
ENVELOPE = SHIPPED.with_name("docking_envelope.toml")
AXIS = np.array([0.5, 2.0, 1.0]) / np.linalg.norm([0.5, 2.0, 1.0])


def _scenario(**values: Any) -> Any:
    raw = read_toml(SHIPPED)
    raw.pop("dispersion")
    return scenario_from_dict(override_scenario(raw, values), str(SHIPPED))


@pytest.fixture(scope="module")
def shipped() -> Any:
    sc = _scenario()
    return sc.spec, docking_model(sc.spec)


def test_the_plan_scales_hold_shorter_hold_direct(shipped: Any) -> None:
    """2.3 deg/s: the 7 m hold needs 9.6e-3 of 2.5e-2 m/s^2: kept. 3.1 deg/s: 7 m needs more
    than 70 %, a shorter standoff outside the keep-out zone does not: shortened to where
    the demand is at most 70 %. 4.5 deg/s: no standoff outside the keep-out zone: direct."""
    spec, m = shipped
    q = spec.target_state.q_lvlh_wxyz
    ko = spec.constraints.keep_out
    plan = ApproachPlan(hold_standoff_m=7.0)
    a = 5.0 / 200.0
    kept, why = plan_for_tumble(plan, m, a, q, math.radians(2.3) * AXIS, ko)
    assert kept == plan and "hold 7 m" in why
    w = math.radians(3.1) * AXIS
    assert hold_point_demand(m, q, w, 7.0)[0] > HOLD_THRUST_FRACTION * a
    short, why = plan_for_tumble(plan, m, a, q, w, ko)
    assert not short.direct and short.hold_standoff_m < 7.0 and "shortened" in why
    assert hold_point_demand(m, q, w, short.hold_standoff_m)[0] <= HOLD_THRUST_FRACTION * a
    c = np.linalg.norm(hold_point(m, short.hold_standoff_m))
    assert c > ko.semi_axes_m[0] * (1.0 + ko.margin_fraction)  # still outside the keep-out
    assert c == pytest.approx(short.hold_standoff_m + 2.3)  # on the port axis, 2.3 m + s
    direct, why = plan_for_tumble(plan, m, a, q, math.radians(4.5) * AXIS, ko)
    assert direct.direct and direct.hold_standoff_m == 7.0 and "direct approach" in why
    # a direct approach glides at least at 0.1 m/s (a faster given speed is kept)
    assert direct.approach_speed_m_s == DIRECT_APPROACH_SPEED_M_S
    assert kept.approach_speed_m_s == 0.05
    fast = ApproachPlan(hold_standoff_m=7.0, approach_speed_m_s=0.2)
    fast_direct = plan_for_tumble(fast, m, a, q, math.radians(4.5) * AXIS, ko)[0]
    assert fast_direct.direct and fast_direct.approach_speed_m_s == 0.2


def test_the_plan_refuses_non_physical_parameters_by_name() -> None:
    """Every length, speed, angle and time of the plan is finite and > 0 (the braking time
    and the cone release >= 0); the message names the field, its value and unit."""
    for name, bad in (("hold_standoff_m", 0.0), ("approach_speed_m_s", math.nan),
                      ("settle_timeout_s", -1.0), ("docking_bias_m", math.inf)):
        with pytest.raises(ModelParameterError, match=rf"ApproachPlan\.{name} = .* > 0"):
            ApproachPlan(**{name: bad})
    for name in ("brake_time_s", "cone_off_m"):
        with pytest.raises(ModelParameterError, match=rf"ApproachPlan\.{name} = .* >= 0"):
            ApproachPlan(**{name: -0.1})
        assert getattr(ApproachPlan(**{name: 0}), name) == 0.0
    assert isinstance(ApproachPlan(hold_standoff_m=7).hold_standoff_m, float)


def test_glide_slope_closes_at_the_speed_then_brakes_to_rest_at_the_port() -> None:
    """Constant speed, then constant deceleration v / t_b to s = 0 with zero rate; s is
    continuous and its rate is the derivative of s (central differences)."""
    tau = np.linspace(0.0, 200.0, 20001)
    s, rate = glide_slope(7.0, 0.05, 10.0, tau)
    assert s[0] == 7.0 and s[-1] == 0.0 and rate[-1] == 0.0
    assert np.max(np.abs(np.diff(s))) < 0.05 * 0.01 + 1e-12  # continuous
    ds = np.gradient(s, tau)
    assert np.max(np.abs(ds[1:-1] - rate[1:-1])) < 1e-3
    t_end = 7.0 / 0.05 + 5.0  # the braking adds half its time
    assert s[np.searchsorted(tau, t_end - 1e-9) - 1] > 0.0 and np.all(s[tau >= t_end] == 0.0)
    assert np.min(rate) == -0.05 and np.all(np.diff(rate[tau > t_end - 10.0]) >= -1e-12)


def test_a_fast_tumble_inside_the_envelope_docks_in_closed_loop() -> None:
    """4.5 deg/s about the shipped off-principal axis (75 % of the 5.97 deg/s worst-axis
    limit; no hold point outside the 8 m keep-out zone can be held: 7 m needs 3.8e-2
    m/s^2 of 2.4e-2): the direct approach docks on the truth plant (J2, gravity gradient,
    noise, mismatch) with the keep-out/corridor rule never violated on the truth. The
    shipped scenario flies on the EKF estimate, whose first tumble estimate is far too
    slow (the plan starts as a hold): the plan is re-scaled while the estimate converges
    (measured: docked at 322 s, delta-v 9.5 m/s, keep-out margin 1.0 m; on the ideal
    measurement 267 s, 8.2 m/s)."""
    sc = _scenario(**{"target.tumble_rate_deg_s": 4.5, "closed_loop.duration_s": 330.0})
    env = docking_envelope(docking_model(sc.spec), sc.spec.actuators,
                           sc.spec.target_state.q_lvlh_wxyz,
                           sc.spec.target_state.omega_body_rad_s)  # fmt: skip
    assert 0.7 < math.radians(4.5) / env.max_rate_worst_rad_s < 0.8
    out = run_closed_loop_scenario(sc, None, progress=False)
    assert out.docked, out.result.reason
    msgs = [e.get("message", "") for e in out.result.log.events]
    assert any("direct approach" in m for m in msgs)
    assert any("phase final (direct approach)" in m for m in msgs)
    assert out.metrics()["min_keep_out_margin_m"] > 0.0
    assert out.not_docked_cause is None


def test_the_envelope_campaigns_intermediate_axis_run_docks_inside_the_corridor() -> None:
    """Run 82 of scenarios/docking_envelope.toml's campaign (its own draws and seed): 5.24
    deg/s about the target's intermediate principal axis, perpendicular to the port axis
    (0.88 of that axis' limit). Crossing the band where the chaser cannot stay synchronised
    (CM 8 m to about 4.9 m from the target: omega^2 r above the 0.041 m/s^2 of the
    thrust-box diagonal), the plan turns over within a sample; one real-time iteration per
    sample left its shooting gaps at 0.01-0.2, the plan promised an approach the chaser
    could not fly, and the chaser lagged the rotating cone until its centre of mass left
    the 30 deg truth corridor inside the 8 m sphere (safety abort at 96 s, 4.2 m out).
    With the final approach's gap-triggered SQP iterations (``NmpcConfig.rti_gap_tol``) it
    docks, the keep-out rule never violated on the truth (measured: docked at 135 s,
    delta-v 5.2 m/s, 19 samples refined)."""
    spec, run = docking_campaign(ENVELOPE, t_final_s=200.0)
    params = spec.run_params(82)
    sc = run.scenario_for(params)
    env = docking_envelope(docking_model(sc.spec), sc.spec.actuators,
                           sc.spec.target_state.q_lvlh_wxyz,
                           sc.spec.target_state.omega_body_rad_s)  # fmt: skip
    w = np.asarray(sc.spec.target_state.omega_body_rad_s)
    assert abs(w[0]) / np.linalg.norm(w) > 0.99  # about the intermediate axis (J = 600)
    assert 0.85 < np.linalg.norm(w) / env.max_rate_rad_s < 0.9
    res = run(params)
    m = res.metrics
    assert res.success, m["not_docked_cause"]
    assert m["keep_out_violations"] == 0 and m["min_keep_out_margin_m"] > 0.0
    assert m["terminal_position_error_m"] < 0.05  # the capture envelope: 5 cm


def _state_with_port_at(m: Any, d_target: Any) -> np.ndarray:
    """The DockingModel state (target at rest along LVLH, chaser at rest at the docked
    attitude) whose chaser port is ``d_target`` [m] from the target port."""
    x = np.zeros(20)
    x[:3] = hold_point(m, 0.0) + np.asarray(d_target, dtype=float)
    x[6:10] = np.asarray(rot_to_quat(m.docked_rotation), dtype=float).reshape(4)
    x[13] = 1.0
    return x


@pytest.mark.parametrize("direct", [False, True])
def test_a_direct_approach_starts_the_glide_slope_where_the_chaser_port_is(
    shipped: Any, direct: bool
) -> None:
    """A direct approach (no hold point can be held) whose chaser settles short of the
    entry point, riding the keep-out boundary inside the approach cone (measured: 5.7-6 m
    out on the port axis, 1.2-2.4 m off it, 2.4 m from the 7 m entry point, for 600 s on a
    4.2 deg/s tumble), starts the glide slope from there, at its axial distance: the goal
    never pulls the chaser back out. A hold plan waits for the hold point; outside the cone
    neither switches."""
    spec, m = shipped
    cone = spec.constraints.approach_cone.half_angle_rad
    sch = ApproachScheduler(ApproachPlan(hold_standoff_m=7.0, direct=direct), m, 40, 1.0,
                            spec.constraints.keep_out, cone)  # fmt: skip
    a_t = m.target_port[1]
    off = np.cross(a_t, [0.0, 0.0, 1.0])
    off /= np.linalg.norm(off)
    outside = _state_with_port_at(m, 5.8 * a_t + 5.8 * math.tan(cone + 0.05) * off)
    assert sch.update(10.0, outside) == [] and sch.phase is DockingPhase.APPROACH
    inside = _state_with_port_at(m, 5.8 * a_t + 1.6 * off)
    ep = sch.errors(inside)[0]
    assert ep > sch.plan.direct_switch_m  # not near the entry point
    events = sch.update(11.0, inside)
    if not direct:
        assert events == [] and sch.phase is DockingPhase.APPROACH
        assert np.all(sch.goal(11.0).standoff_m == 7.0)
        return
    assert sch.phase is DockingPhase.FINAL and "5.8 m out on the port axis" in events[0]
    g = sch.goal(11.0)
    assert g.standoff_m[0] == pytest.approx(5.8)
    assert g.standoff_rate_m_s[0] == pytest.approx(-0.05)
    assert np.all(np.diff(g.standoff_m) <= 0.0)  # closing from there, never back out


def test_docking_weights_bound_the_offset_of_the_docked_equilibrium(shipped: Any) -> None:
    """The least-squares thrust term holds the docked chaser short of the port by
    ``e = r (F_ss / F_max) (m w^2 / F_max)``: the minimiser of the horizon's cost
    ``sum_k [w_p e^2 + w_F ((F_ss - m w^2 e) / F_max)^2] / 2 + w_pN e^2 / 2`` (checked here
    against the exact minimiser of that quadratic: they differ by the relative term
    ``r k^2``, ``k = m w^2 / F_max``, 2 % here). At 2.3 deg/s about the shipped axis the
    weights stay; at 4.5 deg/s the offset is 3.1 cm, and the lowered thrust weight
    (nothing else changed) brings it to the bound."""
    spec, m = shipped
    q = spec.target_state.q_lvlh_wxyz
    a_max = 5.0 / m.chaser.mass_kg
    w = NmpcWeights()
    same, e_slow = docking_weights(w, 40, m, a_max, q, math.radians(2.3) * AXIS, 0.005)
    assert same is w and e_slow < 0.005
    Om = math.radians(4.5) * AXIS
    low, e = docking_weights(w, 40, m, a_max, q, Om, 0.005)
    assert 0.03 < e < 0.06 and low.thrust < w.thrust
    assert {f: getattr(low, f) for f in vars(w) if f != "thrust"} == {
        f: getattr(w, f) for f in vars(w) if f != "thrust"}
    assert docking_weights(low, 40, m, a_max, q, Om, 0.005)[1] == pytest.approx(0.005)
    # the exact minimiser of the quadratic (m = F_max / a_max cancels in the ratios)
    f_ss = hold_point_demand(m, q, Om, 0.0)[0] / a_max  # F_ss / F_max
    k = float(Om @ Om) / a_max  # m w^2 / F_max
    n, wp, wf, wpn = 40, w.position, w.thrust, w.terminal_position
    e_exact = n * wf * f_ss * k / (n * wp + wpn + n * wf * k * k)
    assert e == pytest.approx(e_exact, rel=0.03) and e > e_exact
    # with the synchronised-thrust feed-forward b the term penalises F - b F_sync: the
    # offset is (1 - b)^2 of it (none with the full feed-forward)
    half, e_half = docking_weights(replace(w, thrust_feedforward=0.5), 40, m, a_max, q, Om,
                                   1.0)  # fmt: skip
    assert e_half == pytest.approx(0.25 * e)
    full = replace(w, thrust_feedforward=1.0)
    assert docking_weights(full, 40, m, a_max, q, Om, 0.005) == (full, 0.0)


@pytest.mark.parametrize("direct", [False, True])
def test_a_direct_approach_releases_the_cone_by_the_chaser_port_not_the_goal(
    shipped: Any, direct: bool
) -> None:
    """The glide slope is scheduled in time; a chaser that cannot stay synchronised with a
    fast tumble lags it. A direct approach keeps the cone enforced at every node while the
    chaser port is more than ``cone_off_m`` out along the port axis, even where the goal
    is already within it (released by the goal, the cone went 2.6-3.3 m out on 5-5.2
    deg/s tumbles and the chaser's CM left the truth corridor); once the port is within
    ``cone_off_m`` the goal's rule applies. A hold plan (the chaser follows its glide
    slope) releases by the goal alone."""
    spec, m = shipped
    cone = spec.constraints.approach_cone.half_angle_rad
    plan = ApproachPlan(hold_standoff_m=7.0, direct=direct)
    sch = ApproachScheduler(plan, m, 40, 1.0, spec.constraints.keep_out, cone)
    a_t = m.target_port[1]
    sch.update(0.0, _state_with_port_at(m, 7.0 * a_t))  # at the hold point, at rest
    assert sch.phase is DockingPhase.FINAL
    lagging = _state_with_port_at(m, 3.0 * a_t)  # the goal will be 0.5 m out
    t = sch.t_switch + (sch.s_start - 0.5) / plan.approach_speed_m_s
    assert sch.update(t, lagging) == [] and sch.phase is DockingPhase.FINAL
    g = sch.goal(t)
    assert g.standoff_m[0] == pytest.approx(0.5, abs=1e-9)
    released = g.cone_active[1:] == 0.0
    assert released.all() != direct and g.cone_active[0] == 0.0
    sch.update(t, _state_with_port_at(m, 0.6 * a_t))  # the port caught up: the goal's rule
    assert np.all(sch.goal(t).cone_active[1:] == 0.0)


def test_the_nmpc_corridor_is_the_truth_corridor_tightened() -> None:
    """The NMPC's soft corridor on the chaser's CM is the scenario's truth corridor
    (``[closed_loop.safety] corridor_half_angle_deg``) minus 5 deg, none without one or for
    one no wider than the margin; a docking scenario's NMPC gets it (30 deg: 25 deg)."""
    assert nmpc_corridor(math.radians(30.0)) == pytest.approx(math.radians(25.0))
    assert nmpc_corridor(None) is None and nmpc_corridor(CORRIDOR_MARGIN_RAD) is None
    assert nmpc_corridor(math.radians(90.0)) == pytest.approx(math.radians(85.0))
    from guidance.scenario.closed_loop import closed_loop_config

    cfg = closed_loop_config(_scenario())
    assert cfg.nmpc.config.corridor_half_angle_rad == pytest.approx(math.radians(25.0))
    raw = read_toml(SHIPPED)
    raw.pop("dispersion")
    raw["closed_loop"]["safety"]["keep_out"] = False  # no truth keep-out check: no corridor
    off = closed_loop_config(scenario_from_dict(raw, str(SHIPPED)))
    assert off.nmpc.config.corridor_half_angle_rad is None


def _cm_state(m: Any, cm: Any, v: Any = (0.0, 0.0, 0.0)) -> np.ndarray:
    """The DockingModel state with the chaser's CM at ``cm`` moving at ``v`` (target at rest
    along LVLH, chaser at the docked attitude)."""
    x = _state_with_port_at(m, np.zeros(3))
    x[:3], x[3:6] = np.asarray(cm, dtype=float), np.asarray(v, dtype=float)
    return x


def _corridor_angle(m: Any, cm: Any) -> float:
    """The truth rule's angle (guidance.sim.safety): from the target port, off its axis."""
    c, a_t, _ = m.target_port
    rel = np.asarray(cm, dtype=float) - c
    return math.degrees(math.acos(float(a_t @ rel) / float(np.linalg.norm(rel))))


def test_the_corridor_guard_retreats_before_the_cm_leaves_the_corridor_inside_the_zone(
    shipped: Any,
) -> None:
    """The corridor guard (guidance/control/phases.py, RETREAT): in FINAL, a CM inside the
    keep-out zone whose corridor angle, now or extrapolated 5 s ahead, passes the truth
    corridor less 2.5 deg (27.5 deg of 30) gives up the glide slope. Near the zone's
    surface it leaves radially (keep-out enforced, cone off), deeper along the corridor
    (cone and corridor enforced, keep-out off); a deep one whose angle comes back below
    25 deg closes again; outside the zone it retries the entry, and after max_retreats it
    holds outside for good. A CM on the axis, or outside the zone, is left alone."""
    spec, m = shipped
    ko, cone = spec.constraints.keep_out, spec.constraints.approach_cone.half_angle_rad
    R = float(np.max(ko.semi_axes_m))
    plan = ApproachPlan(hold_standoff_m=7.0, max_retreats=2)
    sch = ApproachScheduler(plan, m, 40, 1.0, ko, cone, math.radians(30.0))
    a_t = m.target_port[1]
    off = np.cross(a_t, [0.0, 0.0, 1.0])
    off /= np.linalg.norm(off)

    def final() -> None:
        sch.update(0.0, _state_with_port_at(m, 7.0 * a_t))  # settled at the hold point
        assert sch.phase is DockingPhase.FINAL

    def cm_at(r: float, deg: float) -> np.ndarray:  # CM r from the target CM, deg off axis
        return r * (math.cos(math.radians(deg)) * a_t + math.sin(math.radians(deg)) * off)

    final()
    deep = cm_at(5.5, 10.0)  # 2.7 m inside the inflated 8.24 m zone, the port in the cone
    assert 10.0 < _corridor_angle(m, deep) < 25.0  # inside the guard: the glide goes on
    assert sch.update(1.0, _cm_state(m, deep)) == [] and sch.phase is DockingPhase.FINAL
    # the same CM drifting across the corridor at 0.3 m/s: beyond the guard in 5 s
    assert _corridor_angle(m, deep + 5.0 * 0.3 * off) > 27.5
    ev = sch.update(2.0, _cm_state(m, deep, 0.3 * off))
    assert sch.phase is DockingPhase.RETREAT and "retreat 1 of 2" in ev[0]
    g = sch.goal(2.0)  # deep inside: out along the corridor
    assert np.all(g.cone_active[1:] == 1.0) and np.all(g.keep_out_active == 0.0)
    assert np.all(g.standoff_m == 7.0) and np.all(g.standoff_rate_m_s == 0.0)
    # still beyond: no change; the margin recovered (at rest, below 25 deg): closes again
    assert sch.update(3.0, _cm_state(m, deep, 0.3 * off)) == []
    ev = sch.update(4.0, _cm_state(m, deep))
    assert sch.phase is DockingPhase.FINAL and "closing again" in ev[0]
    assert sch.goal(4.0).standoff_m[0] < 7.0
    # near the surface (0.2 m inside the inflated zone, outside the truth sphere): radially
    near = cm_at(R * (1.0 + ko.margin_fraction) - 0.2, 30.0)
    assert _corridor_angle(m, near) > 27.5
    ev = sch.update(5.0, _cm_state(m, near))
    assert sch.phase is DockingPhase.RETREAT and "retreat 2 of 2" in ev[0]
    g = sch.goal(5.0)
    assert np.all(g.keep_out_active[1:] == 1.0) and np.all(g.cone_active == 0.0)
    # out of the zone: the retreats are used up, it holds outside for good
    out = cm_at(R * (1.0 + ko.margin_fraction) + 0.3, 40.0)
    ev = sch.update(6.0, _cm_state(m, out))
    assert sch.phase is DockingPhase.APPROACH and sch.gave_up and ev[0].startswith(GAVE_UP)
    assert sch.update(7.0, _state_with_port_at(m, 7.0 * a_t)) == []  # no FINAL any more
    assert sch.phase is DockingPhase.APPROACH
    # with retreats left, out of the zone it retries the entry
    sch.reset()
    final()
    sch.update(1.0, _cm_state(m, near))
    assert sch.phase is DockingPhase.RETREAT
    assert "retrying the entry" in sch.update(2.0, _cm_state(m, out))[0]
    assert sch.phase is DockingPhase.APPROACH and not sch.gave_up
    # on the axis deep inside, or off it outside the zone: no retreat
    sch.reset()
    final()
    assert sch.update(1.0, _cm_state(m, cm_at(4.0, 0.0))) == []
    sch.update(2.0, _cm_state(m, out))
    assert sch.phase is not DockingPhase.RETREAT


def test_the_corridor_guard_plan_fields_are_checked_by_name() -> None:
    """The guard's settings are refused by name with what is valid."""
    with pytest.raises(ValueError, match="max_retreats = -1 must be an integer >= 0"):
        ApproachPlan(max_retreats=-1)
    with pytest.raises(ValueError, match="guard_lookahead_s"):
        ApproachPlan(guard_lookahead_s=0.0)
    with pytest.raises(ValueError, match="radial_exit_m"):
        ApproachPlan(radial_exit_m=-1.0)

