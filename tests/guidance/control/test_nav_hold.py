"""The covariance-driven hold (guidance.control.nav_hold): its hysteresis, the approach
scheduler leaving its final phase for the hold point, and the shipped docking through a
40 s pose-sensor outage from the scenario file: held outside the keep-out zone while the
estimate's covariance is too large, resumed and docked once it shrinks."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from dynamics.errors import ModelParameterError
from guidance.apps.missions.run import MissionOutcome, run_closed_loop_scenario
from guidance.control.nav_hold import CovarianceHold
from guidance.navigation.config import CovarianceHoldSettings
from guidance.scenario import load_scenario, scenario_from_dict

SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "docking_tumbling.toml"
OUTAGE = (130.0, 170.0)  # s: during the glide slope of the shipped run (final from 85 s)


def test_hold_has_hysteresis_and_counts_the_time_held() -> None:
    """Raised above a threshold, kept until both sigmas are below ``resume_fraction`` of
    theirs, so a covariance between the two never chatters; the time held is summed."""
    sig = {"p": 0.01, "a": 0.001}
    hold = CovarianceHold(CovarianceHoldSettings(0.05, math.radians(1.0), 0.5),
                          lambda: (sig["p"], sig["a"]))
    assert hold.update(0.0) == [] and hold.reason is None
    sig["p"] = 0.06
    assert "position 1-sigma" in hold.update(1.0)[0] and hold.reason is not None
    sig["p"] = 0.04  # below the threshold, above half of it: still held
    assert hold.update(2.0) == [] and hold.reason is not None
    sig["p"] = 0.02
    assert "lifted" in hold.update(5.0)[0] and hold.reason is None
    sig["a"] = math.radians(2.0)
    assert "attitude" in hold.update(7.0)[0]
    assert hold.summary(10.0) == {"holds": 2, "held_s": 7.0, "active_at_end": True}
    with pytest.raises(ModelParameterError, match="resume_fraction"):
        CovarianceHoldSettings(0.05, None, 1.5)
    assert not CovarianceHoldSettings().enabled


@pytest.fixture(scope="module")
def outage_run() -> MissionOutcome:
    """The shipped docking with ``[navigation.pose] outages_s`` and ``[navigation.hold]``
    thresholds (5 cm position, 1 deg target attitude, 1-sigma), in memory."""
    raw = copy.deepcopy(load_scenario(SCENARIO).raw)
    raw["navigation"]["pose"]["outages_s"] = [list(OUTAGE)]
    raw["navigation"]["hold"] = {"position_sigma_m": 0.05, "attitude_sigma_deg": 1.0}
    return run_closed_loop_scenario(scenario_from_dict(raw, "outage.toml"), None, "nmpc",
                                    progress=False)


def test_pose_outage_holds_outside_the_keep_out_then_docks(outage_run: MissionOutcome) -> None:
    """The outage starts in the final phase: the position 1-sigma (predict only) crosses
    5 cm within a few seconds, the approach leaves its final phase and flies back to the
    hold point; the final phase does not start again while held, the hold is lifted after
    the outage once the pose updates have shrunk the covariance, and the run docks. At the
    lift the chaser's CM is outside the 8 m keep-out sphere (truth). Measured: held from
    134 s to 172 s, CM 9.3 m from the target at the lift, docked at 323 s (231 s without
    the outage)."""
    out = outage_run
    assert out.docked
    ev = [e for e in out.result.log.events if e.get("kind") == "controller_event"]
    starts = [e["t_s"] for e in ev if e["message"].startswith("navigation hold:")
              and e["t_s"] > 10.0]
    lifts = [e["t_s"] for e in ev if e["message"].startswith("navigation hold lifted")
             and e["t_s"] > 10.0]
    finals = [e["t_s"] for e in ev if e["message"].startswith("phase final")]
    backs = [e["t_s"] for e in ev if e["message"].startswith("phase approach: hold")]
    assert len(starts) == 1 and OUTAGE[0] <= starts[0] <= OUTAGE[0] + 10.0
    assert backs == starts  # it was in the final phase and left it at once
    assert len(lifts) == 1 and lifts[0] > OUTAGE[1]
    assert not [t for t in finals if starts[0] <= t <= lifts[0]]
    assert [t for t in finals if t > lifts[0]]  # resumed
    log = out.result.log
    k = int(np.argmin(np.abs(log["t_s"] - lifts[0])))
    assert np.linalg.norm(log["rel_truth"][k, 0:3]) > 8.0
    nav = out.navigation.summary()
    assert nav["pose_outage_samples"] == int(OUTAGE[1] - OUTAGE[0]) + 1
    assert out.navigation_hold is not None
    assert out.navigation_hold.summary(out.result.t_end)["holds"] >= 1
