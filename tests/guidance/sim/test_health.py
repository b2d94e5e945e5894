"""The thruster-health report in the closed loop (guidance.sim.health) and the
fault-tolerant hold, on a case of the fault campaign that violated the keep-out sphere:
the shipped docking with a thruster pair stuck at +0.509 N on body z from 23.1 s
(campaign run 6, seed 362818508: without the report the NMPC flew the stuck force as an
unknown disturbance and the truth entered the 8 m sphere outside the corridor at 62 s, a
safety abort); with it the NMPC's bounds pin z at the stuck force from the declaration on,
the hold takes over, keeps out of the sphere, and the summary says why it did not dock.
The retreat from inside the sphere (the glide slope) is flown without the NMPC, on the
truth plant with a PD hold as the controller before the declaration: with the PD alone
the stuck force drives the chaser out of the corridor inside the sphere (a safety abort);
with the report the hold backs out along the rotating port axis and holds outside."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dynamics.batched import quat_mul, quat_to_rot
from guidance.apps.missions.run import run_closed_loop_scenario
from guidance.control.fault_hold import FaultHold, FaultHoldConfig, HoldMode
from guidance.control.pd import PDGains, PDRegulator, docking_hold_pose
from guidance.plant import TruthPlant, TruthPlantConfig
from guidance.plant.thruster_health import ThrusterFdir
from guidance.scenario import read_toml, scenario_from_dict
from guidance.scenario.closed_loop import closed_loop_config
from guidance.sim.health import HealthAwareController
from guidance.sim.loop import DockingChecks, run_closed_loop
from guidance.sim.options import RecordOptions
from guidance.sim.status import TerminationStatus

ROOT = Path(__file__).resolve().parents[3]
SEED = 362818508
ONSET, FORCE = 23.1108, 0.508774


def _scenario(axis: str = "z", onset: float = ONSET, force: float = FORCE) -> Any:
    raw = read_toml(ROOT / "scenarios" / "docking_faults.toml")
    raw.pop("dispersion")
    faults = raw["closed_loop"]["faults"]
    faults["random_count"] = 0
    faults["stuck_thruster"] = [{"axis": axis, "t_start_s": onset, "force_N": force}]
    return scenario_from_dict(raw, f"docking_faults (stuck {axis})")


@pytest.mark.parametrize(("axis", "force", "standoff"), [("x", 0.8, 2.5), ("y", -0.9, 4.0)])
def test_the_retreat_backs_out_along_the_corridor(axis: str, force: float,
                                                  standoff: float) -> None:  # fmt: skip
    """The chaser on the glide slope, co-rotating with the port axis ``standoff`` m out
    (CM 4.8 m / 6.3 m from the target's, inside the 8 m sphere), the pair on ``axis``
    stuck at ``force`` from t = 0 (x: pushing towards the target). The PD hold alone ends
    in a keep-out abort; with the report (declared at 3 s) the hold keeps in the corridor
    while inside, leaves the sphere and holds: 120 s without a violation, the chaser more
    than 8 m + the 1 m exit margin out at the end."""
    sc = _scenario(axis, 0.0, force)
    cfg = closed_loop_config(sc)
    ic, (pc, pt) = cfg.initial, cfg.ports
    q_t = np.asarray(ic.target_q_lvlh_wxyz)
    R_t, om_t = quat_to_rot(q_t), np.asarray(ic.target_rate_body_rad_s)
    pose = docking_hold_pose(pc, pt, standoff)
    tcfg = TruthPlantConfig(sc.spec.chaser, sc.spec.target, gravity=cfg.gravity,
                            actuators=cfg.actuators, sensors=cfg.sensors,
                            mismatch=cfg.mismatch)  # fmt: skip
    n = math.sqrt(tcfg.central_body.mu / np.linalg.norm(TruthPlant(tcfg, ic).state.target.b) ** 3)
    rho0 = R_t @ pose.position_m
    init = replace(ic, chaser_position_lvlh_m=rho0,
                   chaser_velocity_lvlh_m_s=np.cross(R_t @ om_t - [0.0, 0.0, n], rho0),
                   chaser_q_lvlh_wxyz=quat_mul(q_t, pose.q_wxyz),
                   chaser_rate_body_rad_s=quat_to_rot(pose.q_wxyz).T @ om_t)  # fmt: skip
    chaser = tcfg.controller_params().chaser
    for with_report in (False, True):
        pd = PDRegulator(chaser, pose, PDGains(0.05, 1.0, 0.3, 1.0), n)
        hold = FaultHold(chaser, pt, FaultHoldConfig(8.0), n, 1.0)
        ctrl = HealthAwareController(pd, ThrusterFdir(cfg.actuators, 3.0), hold)
        res = run_closed_loop(TruthPlant(tcfg, init), ctrl if with_report else pd, 120.0, 1.0,
                              checks=DockingChecks(cfg.ports, None, cfg.safety),
                              record=RecordOptions(None, progress=False))  # fmt: skip
        r = np.linalg.norm(np.asarray(res.log["rel_truth"])[:, 0:3], axis=1)
        assert r[0] < 8.0
        if not with_report:
            assert res.status is TerminationStatus.SAFETY_ABORT and "keep_out" in res.reason
            continue
        assert res.status is TerminationStatus.TIMED_OUT, res.reason
        assert r[-1] > 9.0 and hold.mode is HoldMode.HOLD
        holds = [e["message"] for e in res.log.events if "FAULT HOLD" in e["message"]]
        assert len(holds) == 1 and "retreat along the target port axis" in holds[0]


@pytest.fixture(scope="module")
def held() -> Any:
    return run_closed_loop_scenario(_scenario(), None, seed=SEED, progress=False,
                                    t_final_s=70.0)  # fmt: skip


def test_the_hold_keeps_out_and_the_summary_says_why(held: Any) -> None:
    """With the report: no keep-out violation on the truth (the run passes 62 s and times
    out at 70 s, still far outside the sphere, near the point held), and the cause names
    the fault and the hold."""
    m = held.metrics()
    assert held.result.status is TerminationStatus.TIMED_OUT and held.result.t_end == 70.0
    assert m["keep_out_violations"] == 0 and m["nonfinite_commands"] == 0
    r = np.linalg.norm(np.asarray(held.result.log["rel_truth"])[:, 0:3], axis=1)
    assert r.min() > 12.0
    cause = held.not_docked_cause
    assert cause.startswith("safely held after a thruster fault: thruster axis z stuck at "
                            "+0.509 N (onset 23.1 s, declared 26.1 s)")  # fmt: skip
    assert "docking abandoned" in cause and "hold at" in cause


def test_the_nmpc_bounds_and_every_command_follow_the_declared_health(held: Any) -> None:
    """The report is declared at the first sample >= 23.1 + 3 s: the events give it and the
    NMPC's new bounds (z pinned at +0.509 N); from then on every command's z force is the
    stuck force; before it the commanded z force is free (not pinned)."""
    log = held.result.log
    notes = [(e["t_s"], e["message"]) for e in log.events if e["kind"] == "controller_event"]
    health = [t for t, msg in notes if msg.startswith("thruster health: thruster axis z")]
    assert health == [27.0]
    bounds = [msg for _, msg in notes if msg.startswith("NMPC command bounds")]
    assert len(bounds) == 1 and "force [-5.0, -5.0, 0.509] .. [5.0, 5.0, 0.509] N" in bounds[0]
    assert any(msg.startswith("FAULT HOLD: ") for _, msg in notes)
    t, src, fz = (log.column(c) for c in ("t_s", "source", "u_command.phi_N_z"))
    after, before = (src >= 0) & (t >= 27.0), (src >= 0) & (t < ONSET)
    np.testing.assert_allclose(fz[after], FORCE)
    assert np.ptp(fz[before]) > 0.1
