"""The covariance-driven hold of ``arpo track`` (guidance.apps.missions.track_hold): the
standoff pose on the tumbling target's port axis is kinematically consistent (thesis eqs.
7-8), the reference is left only where it is inside the keep-out sphere, and the shipped
docking through a pose-sensor outage in its final phase holds outside the keep-out zone,
then docks along the port axis once the estimate has converged."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from dynamics.batched import quat_to_rot
from guidance.apps.missions.run import MissionOutcome, build_plant, run_closed_loop_scenario
from guidance.apps.missions.track import target_hold_sample
from guidance.apps.missions.track_hold import StandoffRamp, TrackerHold
from guidance.control.nav_hold import CovarianceHold
from guidance.control.pd import docking_hold_pose
from guidance.navigation.config import CovarianceHoldSettings
from guidance.plant import RelativeState, SensorModel
from guidance.reference.protocol import ReferenceSample
from guidance.reference.trajectory import TargetOrbit
from guidance.scenario import Scenario, load_scenario, scenario_from_dict
from guidance.scenario.closed_loop import closed_loop_config, with_closed_loop_values

SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "docking_tumbling.toml"
#: s: in the final phase of the shipped minimum-fuel plan (N = 20: its CM inside the 8 m
#: keep-out sphere from 143 s, docking at 200 s).
OUTAGE = (150.0, 180.0)


@pytest.fixture(scope="module")
def keplerian() -> tuple[Scenario, object, TargetOrbit]:
    """The shipped scenario on a Keplerian truth with a perfect sensor, its plant after
    20 s of drift, and the target orbit."""
    sc = with_closed_loop_values(load_scenario(SCENARIO), {"truth_gravity": "point_mass"})
    cfg = dataclasses.replace(closed_loop_config(sc), sensors=SensorModel())
    plant = build_plant(cfg, sc)
    for _ in range(20):
        plant.step(np.zeros(6), 1.0)
    return sc, plant, TargetOrbit(sc.orbit_elements)  # type: ignore[arg-type]


def test_standoff_pose_moves_along_the_port_axis_consistently(keplerian: tuple) -> None:
    """The pose ``s`` out on the target port axis, moving out at ``s'``: the chaser port is
    ``s a_t`` from the target port (inertial, ``a_t`` rotated by the target), and the
    sample is consistent over ``[t, t + h]``: ``b_r' = R_r nu_r`` and
    ``(R_r nu_r)' = R_r (nu_r' + Om_r x nu_r)`` by central differences (thesis eqs. 7-8),
    including the ``s'`` terms (without them the velocity misses ``s'`` = 5 cm/s)."""
    sc, plant, orbit = keplerian
    pc, pt = closed_loop_config(sc).ports
    target = sc.spec.target  # type: ignore[attr-defined]
    s, sd, h = 3.0, 0.05, 0.05
    m0 = plant.measure()
    a = target_hold_sample(m0, orbit, target, pc, pt, s, sd)
    r_t = orbit.kinematics(float(m0.t))[0][0]
    R_t = orbit.kinematics(float(m0.t))[3][0] @ quat_to_rot(m0.q_target_to_lvlh)
    gap = (a.b_r + a.R_r @ np.asarray(pc.position_m)) - (r_t + R_t @ np.asarray(pt.position_m))
    assert np.allclose(gap, s * R_t @ np.asarray(pt.axis), atol=1e-9)
    plant.step(np.zeros(6), h)
    m1 = plant.measure()
    b = target_hold_sample(m1, orbit, target, pc, pt, s + sd * h, sd)
    fd = (b.b_r - a.b_r) / h
    assert np.linalg.norm(fd - 0.5 * (a.R_r @ a.nu_r + b.R_r @ b.nu_r)) < 1e-4
    acc = [x.R_r @ (x.nu_r_dot + np.cross(x.Om_r, x.nu_r)) for x in (a, b)]
    fd_v = (b.R_r @ b.nu_r - a.R_r @ a.nu_r) / h
    assert np.linalg.norm(fd_v - 0.5 * (acc[0] + acc[1])) < 1e-4
    still = target_hold_sample(m0, orbit, target, pc, pt, s, 0.0)
    assert np.linalg.norm(a.R_r @ a.nu_r - still.R_r @ still.nu_r) == pytest.approx(sd)


def test_reference_is_left_only_inside_the_keep_out_sphere(keplerian: tuple) -> None:
    """Raised while the plan is 12 m out: the plan is kept. Raised with the plan 6 m from
    the target (inside the 8 m sphere): the standoff pose takes over from the chaser's own
    standoff, ramps to the 7 m hold point at 5 cm/s and stays; lifted: down to the port at
    5 cm/s. The ramp itself is piecewise linear at that speed."""
    ramp = StandoffRamp(10.0, 2.0, 7.0, 0.05)
    assert ramp.at(5.0) == (2.0, 0.05) and ramp.at(30.0) == pytest.approx((3.0, 0.05))
    assert ramp.at(200.0) == (7.0, 0.0)
    assert StandoffRamp(0.0, 7.0, 0.0, 0.05).at(40.0) == pytest.approx((5.0, -0.05))
    sc, plant, orbit = keplerian
    cfg = closed_loop_config(sc)
    sig = [0.01]
    hold = CovarianceHold(CovarianceHoldSettings(0.05, None, 0.5), lambda: (sig[0], 0.0))
    th = TrackerHold(hold, 8.0, 7.0, 0.05, cfg.ports, sc.spec.target)  # type: ignore[attr-defined]
    m0 = plant.measure()  # the chaser's CM put 3 m out on the port axis (standoff 3 m)
    R_tl = quat_to_rot(m0.q_target_to_lvlh)
    m = RelativeState(m0.t, R_tl @ docking_hold_pose(*cfg.ports, 3.0).position_m, m0.rho_dot,
                      m0.q_chaser_to_lvlh, m0.q_target_to_lvlh, m0.Om_chaser, m0.Om_target)
    t = float(m.t)
    r_t, C = orbit.kinematics(t)[0][0], orbit.kinematics(t)[3][0]

    def planned(range_m: float) -> ReferenceSample:
        return ReferenceSample(np.eye(3), r_t + C @ np.array([0.0, -range_m, 0.0]),
                               np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))

    far = planned(12.0)
    out, ev = th.reference(t, m, far, orbit)
    assert out is far and ev == []
    sig[0] = 0.08
    out, ev = th.reference(t, m, far, orbit)
    assert out is far and not th.departed and "navigation hold:" in ev[0]
    assert th.standoff(m) == pytest.approx(3.0)
    out, ev = th.reference(t, m, planned(6.0), orbit)
    assert th.departed and "leaving the reference" in ev[0]
    assert th.ramp is not None and th.ramp.at(t)[0] == pytest.approx(3.0)
    ref = target_hold_sample(m, orbit, th.target, *th.ports, 3.0, 0.05)
    assert np.allclose(out.b_r, ref.b_r) and np.allclose(out.nu_r, ref.nu_r)
    assert th.ramp.at(t + 80.0) == (7.0, 0.0)
    sig[0] = 0.02  # below half the threshold: lifted
    _, ev = th.reference(t + 400.0, m, planned(6.0), orbit)
    assert "lifted" in ev[0] and "glide slope from 7.00 m" in ev[1]
    assert th.ramp.at(t + 440.0) == pytest.approx((5.0, -0.05))
    assert th.ramp.at(t + 600.0) == (0.0, 0.0)


@pytest.fixture(scope="module")
def outage_track(tmp_path_factory: pytest.TempPathFactory) -> MissionOutcome:
    """``arpo track`` on the shipped scenario (plan on N = 20, as the track tests) with a
    pose-sensor outage in the final phase and ``[navigation.hold]`` thresholds (5 cm
    position, 1 deg target attitude, 1-sigma), into a run folder."""
    raw = copy.deepcopy(load_scenario(SCENARIO).raw)
    raw["discretisation"]["N"] = 20
    raw["navigation"]["pose"]["outages_s"] = [list(OUTAGE)]
    raw["navigation"]["hold"] = {"position_sigma_m": 0.05, "attitude_sigma_deg": 1.0}
    out = tmp_path_factory.mktemp("track_outage") / "run"
    return run_closed_loop_scenario(scenario_from_dict(raw, "track_outage.toml"), out,
                                    "track", progress=False)  # fmt: skip


def test_track_holds_outside_the_keep_out_through_an_outage_then_docks(
        outage_track: MissionOutcome) -> None:
    """The outage starts with the plan inside the keep-out sphere: the position 1-sigma
    (predict only) crosses 5 cm, the tracker leaves the reference and retreats along the
    port axis towards the hold point (7 m out, CM 9.3 m from the target's), the hold is
    lifted after the outage once the pose updates have shrunk the covariance, with the CM
    outside the 8 m sphere, and the glide slope at 5 cm/s docks, with no truth keep-out
    violation outside the corridor and the run folder's manifest naming the navigation.
    Measured: left at 154 s (plan CM 6.7 m out, chaser port 4.4 m), lifted at 182 s (port
    5.8 m, CM 8.3 m), docked at 308 s with 3.0 m/s of delta-v."""
    out = outage_track
    assert out.docked, out.result.reason
    ev = [e for e in out.result.log.events if e.get("kind") == "controller_event"]
    left = [e["t_s"] for e in ev if "leaving the reference" in e["message"]]
    lifts = [e["t_s"] for e in ev if e["message"].startswith("navigation hold lifted")
             and e["t_s"] > OUTAGE[0]]
    assert len(left) == 1 and OUTAGE[0] <= left[0] <= OUTAGE[0] + 10.0
    assert lifts and lifts[0] > OUTAGE[1]
    log = out.result.log
    k = int(np.argmin(np.abs(log["t_s"] - lifts[0])))
    assert np.linalg.norm(log["rel_truth"][k, 0:3]) > 8.0
    glide = [e for e in ev if "glide slope from" in e["message"]]
    assert len(glide) == 1 and glide[0]["t_s"] == lifts[0]
    s_lift = float(glide[0]["message"].split("glide slope from ")[1].split(" m")[0])
    assert 0.0 < s_lift <= 7.0  # on its way back to (or at) the hold point
    assert out.result.t_end >= lifts[0] + (s_lift - 0.05) / 0.05  # down at 5 cm/s
    m = out.metrics()
    assert m["keep_out_violations"] == 0
    assert out.navigation_hold is not None
    assert out.navigation_hold.summary(out.result.t_end)["holds"] >= 1
    assert any("the reference was left 1 time" in n for n in out.notes)
    assert math.isfinite(m["terminal_position_error_m"])
    assert out.out_dir is not None  # the manifest records what the controller was fed
    meta = json.loads((out.out_dir / "manifest.json").read_text(encoding="utf-8"))["metadata"]
    assert meta["navigation"]["mode"] == "ekf" and meta["navigation"]["covariance_hold"]
    assert meta["navigation"]["table"]["pose"]["outages_s"] == [list(OUTAGE)]
