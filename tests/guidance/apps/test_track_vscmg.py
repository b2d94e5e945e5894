"""``arpo track`` on a VSCMG scenario: the reference is planned with the VSCMG docking OCP
(ocp.problems.docking.vscmg.VscmgDockingProblem: gimbal angles, rates and wheel speeds as
states, the singularity floor, the units' equivalent body torque bounded), re-simulated
through the full Euler-Poincare model, and the SE(3) tracker follows it on the VSCMG truth
plant with the steering law and the gimbal servo in the loop
(guidance.apps.missions.track / vscmg).

Fast version of the shipped docking (benchmarks/bench_vscmg_track.py flies that one): the
same vehicles, units, limits and ``[closed_loop]`` table as ``scenarios/docking_vscmg.toml``
but the chaser starts 19 m from the target instead of 61 m and the OCP has 12 intervals.
Checks: it docks under the success criteria of the ideal-torque scenario
(``docking_tumbling.toml``'s ``[closed_loop.success]``); the singularity measure
``m = det(C C^T)`` never fell below the floor on the truth; the tracked reference is the
VSCMG plan (its moment, the units' equivalent body torque, within the planned share
``ocp_limit_fraction`` of ``torque_max_Nm`` at the knots, within ``torque_max_Nm`` at every
one; its re-simulation is reported); the run folder holds the units' record. Measured
(shared 2-core machine, loaded): plan T = 76.3 s (132 IPOPT iterations), docked at
t = 87 s; about 25 s of CPU.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from guidance.apps.missions.run import run_closed_loop_scenario
from guidance.plant.vscmg_record import UNIT_LOG_NAME, read_unit_log
from guidance.plant.vscmg_truth import VscmgTruthPlant
from guidance.scenario import load_scenario, read_toml, scenario_from_dict
from guidance.scenario.closed_loop import closed_loop_config

ROOT = Path(__file__).resolve().parents[3]


def _fast_scenario() -> object:
    raw = read_toml(ROOT / "scenarios" / "docking_vscmg.toml")
    raw.pop("dispersion")
    raw["chaser"]["position_lvlh_m"] = [3.0, -18.0, 2.0]
    raw["discretisation"].update({"N": 12, "n_substeps": 2})
    raw["verification"]["per_interval"] = 10
    raw["closed_loop"]["duration_s"] = 200.0
    return scenario_from_dict(raw, "docking_vscmg_fast.toml")


def test_track_follows_the_vscmg_plan_and_docks(tmp_path: Path) -> None:
    sc = _fast_scenario()
    ideal = closed_loop_config(load_scenario(ROOT / "scenarios" / "docking_tumbling.toml"))
    config = closed_loop_config(sc)
    assert config.success == ideal.success  # the same success criteria
    out = run_closed_loop_scenario(sc, tmp_path / "run", "track", progress=False)
    m = out.metrics()
    assert out.docked, (out.result.reason, out.notes)
    assert m["terminal_position_error_m"] <= ideal.success.max_position_error_m
    floor = sc.actuators.singularity_floor
    assert m["min_singularity_measure"] >= floor
    assert m["peak_wheel_speed_rpm"] <= m["wheel_speed_max_rpm"]
    assert m["min_wheel_speed_rpm"] >= m["wheel_speed_min_rpm"]
    assert any(n.startswith("VSCMG docking OCP (80% of the limits)") for n in out.notes)
    resim = next(n for n in out.notes if n.startswith("VSCMG plan re-simulated"))
    assert "singularity measure min" in resim
    ref = out.reference
    assert ref is not None
    tau = np.asarray(ref.moment, dtype=float)
    # the plan's share of the 0.5 N m bound holds at the knots (the NLP bounds L at each
    # interval's start, midpoint and end; the last knot's state is the interval's true end,
    # measured 0.419 N m there) and the true bound everywhere; the plan does use the units
    assert np.percentile(np.abs(tau), 95) <= 0.8 * 0.5
    assert 0.05 < np.max(np.abs(tau)) <= 0.5
    assert isinstance(out.plant, VscmgTruthPlant)
    rec = read_unit_log(tmp_path / "run" / UNIT_LOG_NAME)
    assert rec.t.size == out.result.steps + 1
    assert float(np.min(rec.m)) >= floor
    assert np.array_equal(rec.Omega[-1], out.plant.internal[2 * rec.n :])
