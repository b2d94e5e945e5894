"""Why a closed-loop run did not dock (guidance.apps.missions.verdict): the approach-time
bound against the duration, else the phase the run timed out in; in summary.json and on
the summary's console line."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from guidance.apps.missions.run import run_closed_loop_scenario
from guidance.apps.missions.verdict import approach_time_bound_s, not_docked_cause
from guidance.control.phases import GAVE_UP
from guidance.scenario import load_scenario
from ocp.problems.docking.spec import ActuatorLimits

SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "docking_tumbling.toml"


def test_a_run_shorter_than_the_approach_time_bound_says_so(tmp_path: Path) -> None:
    """8 s from 61 m: the bound is the rest-to-rest 2 sqrt(d/a) over 58.7 m at 0.025 m/s^2
    (96.9 s) plus the glide slope 7 m at 0.05 m/s with half the 10 s braking (145 s): the
    cause names both and the fix; summary.json and the console summary carry it. With
    5 kN of thrust and no glide slope (track mode) the bound is 3 s: the cause is then the
    phase the run ended in."""
    sc = load_scenario(SCENARIO)
    out = run_closed_loop_scenario(sc, tmp_path / "run", "nmpc", progress=False,
                                   t_final_s=8.0)  # fmt: skip
    assert not out.docked
    bound, how = approach_time_bound_s(sc.spec, out.config, "nmpc")
    d = math.sqrt(10.0**2 + 60.0**2 + 5.0**2) - 2.3
    assert bound == 2.0 * math.sqrt(d / 0.025) + 7.0 / 0.05 + 5.0
    cause = out.not_docked_cause
    assert cause is not None and "less than the approach-time bound" in cause
    assert f"{bound:.4g} s" in cause and "duration_s" in cause and "\n" not in cause
    doc = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert doc["not_docked_cause"] == cause
    assert f"  why not docked    {cause}" in out.summary_text().splitlines()
    strong = dataclasses.replace(sc.spec, actuators=ActuatorLimits(5000.0, 0.5))
    assert approach_time_bound_s(strong, out.config, "track")[0] < 8.0
    phase = not_docked_cause(out.result, strong, out.config, "track")
    assert phase is not None and "timed out after 8 s in the approach phase" in phase
    # a run whose corridor guard used up its retreats (guidance.control.phases) says so
    given_up = f"{GAVE_UP}: 5 retreats out of the keep-out zone used up; holding outside it"
    log = dataclasses.replace(out.result.log, events=out.result.log.events + (
        {"kind": "controller_event", "message": given_up},))  # fmt: skip
    held = not_docked_cause(dataclasses.replace(out.result, log=log), strong, out.config,
                            "track")  # fmt: skip
    assert held is not None and "holding outside the keep-out zone" in held
    assert given_up in held and "timed out after 8 s" in held
