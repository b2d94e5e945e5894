"""``arpo solve`` of a docking with ``[[phases]]`` and ``[refinement]``: every phase refined
on its own mesh (``ocp.refinement_phases``), its per-node masks and hold recomputed on it
(``PhaseSequenceDocking.phase_parameters``), the refined phases put on one grid and
verified with CVODES, each phase's constraints between its own nodes.

The shipped ``scenarios/docking_phases.toml`` (approach / hold / final, the 8 m sphere, the
solar-array ellipsoid, the 20 deg cone, the 15 deg attitude-error limit) from 18 m, on
6 + 2 + 4 intervals of 2 RK4 steps so that the test stays short (19 s measured). Measured:
largest CVODES defect 1.06e-3 of the state scales on the first mesh (in the final
approach), 4.6e-5 after two refinements on 12 + 7 + 13 intervals, T = 93.50 s; the loop
stops on its iteration limit (the hold's between-node deviation is still over the
constraint tolerance: recorded in the history), the verification between the nodes
passes.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path
from types import SimpleNamespace
from typing import Any, cast

import numpy as np
import pytest
import tomllib

from guidance.apps.solve import solve_scenario
from guidance.apps.solve.pipeline import build_problem
from guidance.apps.solve.plots import phase_marks
from guidance.io.export import read_manifest
from guidance.io.export.refinement import read_refinement_npz
from guidance.scenario.loader import scenario_from_dict
from ocp.problems import DockingProblem
from ocp.result import OcpResult

ROOT = Path(__file__).resolve().parents[3]
DEFECT_TOL = 1e-4


def small_phases(**refinement: Any) -> dict[str, Any]:
    """``docking_phases.toml`` from (3, -18, 1.5) m on 6 + 2 + 4 intervals (RK4 x 2)."""
    with open(ROOT / "scenarios" / "docking_phases.toml", "rb") as fh:
        raw = copy.deepcopy(tomllib.load(fh))
    raw["chaser"]["position_lvlh_m"] = [3.0, -18.0, 1.5]
    for ph, n in zip(raw["phases"], (6, 2, 4), strict=True):
        ph["N"] = n
    raw["discretisation"] = {"method": "multiple_shooting", "n_substeps": 2}
    raw["attitude_error"]["margin_deg"] = 3.0  # the tightening covers the coarse final mesh
    raw["output"] = {"plots": False, "ccsds": False}
    # 2 RK4 steps per interval: the CVODES port error accumulates to ~7 mm (measured 6.6)
    raw["verification"]["position_tolerance_m"] = 0.01
    if refinement:
        raw["refinement"] = {"enabled": True, **refinement}
    return raw


def test_phases_are_refined_each_on_its_mesh_and_verified(tmp_path: Path) -> None:
    out = tmp_path / "out"
    sc = scenario_from_dict(small_phases(defect_tol=DEFECT_TOL, max_iterations=2),
                            "phases.toml")  # fmt: skip
    lines: list[str] = []
    oc = solve_scenario(sc, out, progress=lines.append, cache=False)
    assert oc.success, oc.failure
    man = read_manifest(out / "manifest.json")
    rec = man["refinement"]
    names = ["approach", "hold", "final"]
    assert rec["phases"]["names"] == names
    first, last = rec["history"][0]["phases"], rec["history"][-1]["phases"]
    assert [p["N"] for p in first] == [6, 2, 4]
    for p0, p1, name in zip(first, last, names, strict=True):
        # every phase refined: its largest CVODES defect below the tolerance, or the
        # history says why the loop stopped
        assert p1["max_defect"] < DEFECT_TOL or not rec["converged"], (name, p1)
        assert p1["max_defect"] <= p0["max_defect"] * 1.05, (name, p0, p1)
    assert max(rec["phases"]["max_defects"]) < DEFECT_TOL < rec["initial_max_defect"]
    assert rec["history"][-1]["action"] and (rec["converged"] or "stopped" in
                                             rec["history"][-1]["action"])  # fmt: skip
    # the phases on one grid: the refined intervals, each phase's masks on them
    sizes = rec["phases"]["intervals"]
    assert sum(sizes) == rec["N"] and all(n >= n0 for n, n0 in zip(sizes, (6, 2, 4),
                                                                   strict=True))  # fmt: skip
    assert abs(rec["phases"]["grid_cost"] - rec["phases"]["multi_phase_cost"]) < 1e-6 * (
        rec["phases"]["multi_phase_cost"])  # fmt: skip
    # verified between the nodes on the refined mesh, each phase's constraints on its own
    checks = man["verification"]["checks"]
    for key in ("keep_out_margin", "keep_out_margin_solar_array", "cone_margin",
                "attitude_error_margin", "hold_position_error", "hold_velocity_error",
                "terminal_position_error"):  # fmt: skip
        assert checks[key]["ok"], (key, checks[key])
    assert man["verification"]["passed"], checks
    # the refinement files: one row per solve, with each phase's own columns
    npz = read_refinement_npz(out / "refinement.npz")
    assert list(npz.phase_names) == names and list(npz.phase_intervals) == sizes
    assert npz.phase_history["max_defect"].shape == (len(rec["history"]), 3)
    np.testing.assert_allclose(npz.phase_history["max_defect"][-1],
                               [p["max_defect"] for p in last], rtol=1e-12)  # fmt: skip
    md = (out / "refinement.md").read_text(encoding="utf-8")
    csv_rows = (out / "refinement.csv").read_text(encoding="utf-8").splitlines()
    assert len(csv_rows) == len(rec["history"]) + 1
    for text in (md, csv_rows[0]):
        assert all(f"max_defect ({n})" in text for n in names), text
    # the exported reference is the refined solution's, on its mesh
    assert man["horizon_s"] == rec["horizon_s"]
    np.testing.assert_allclose(npz.node_times_s[-1], rec["horizon_s"], rtol=1e-12)
    # the plots mark each phase's start at the refined phases' boundaries (the durations'
    # partial sums), not at k / N of the horizon
    assert isinstance(oc.problem, DockingProblem) and oc.result is not None
    shown = dataclasses.replace(oc.result, t=npz.node_times_s)
    marks = phase_marks(oc.problem, shown, phase_intervals=tuple(sizes))
    starts = np.cumsum(rec["phases"]["durations_s"])[:-1]
    assert [m[0] for m in marks] == ["hold", "final"]
    np.testing.assert_allclose([m[1] for m in marks], starts, rtol=1e-7)  # to ~5 us


def test_plots_mark_the_phase_boundaries_of_a_non_uniform_grid() -> None:
    """The node times of a non-uniform grid (the phases' own steps: 16 approach intervals
    over 75.6 s, 4 hold over 10 s, 10 final over 35.5 s, the shipped solve's durations):
    the marks are the times of nodes 16 and 20, not 16 / 30 and 20 / 30 of the horizon
    (64.6 s and 80.7 s)."""
    with open(ROOT / "scenarios" / "docking_phases.toml", "rb") as fh:
        raw = tomllib.load(fh)
    sc = scenario_from_dict(raw, "docking_phases.toml")
    problem = build_problem(sc)
    assert isinstance(problem, DockingProblem)
    t = np.concatenate([np.linspace(0.0, 75.6, 17), 75.6 + np.linspace(0.0, 10.0, 5)[1:],
                        85.6 + np.linspace(0.0, 35.5, 11)[1:]])  # fmt: skip
    shown = cast(OcpResult, SimpleNamespace(t=t))
    marks = phase_marks(problem, shown)
    assert marks == [("hold", pytest.approx(75.6)), ("final", pytest.approx(85.6))]
    # the same phases refined to 20 + 6 + 14 intervals: the boundaries move with the mesh
    t2 = np.concatenate([np.linspace(0.0, 75.0, 21), 75.0 + np.linspace(0.0, 12.0, 7)[1:],
                         87.0 + np.linspace(0.0, 30.0, 15)[1:]])  # fmt: skip
    marks2 = phase_marks(problem, cast(OcpResult, SimpleNamespace(t=t2)),
                         phase_intervals=(20, 6, 14))  # fmt: skip
    assert [m[1] for m in marks2] == [pytest.approx(75.0), pytest.approx(87.0)]


def test_a_refined_single_grid_keeps_each_phase_on_its_nodes() -> None:
    """``DockingProblem.mesh_parameters`` with phases: the shipped 16 + 4 + 10 intervals,
    one interval of each phase split in two (33 intervals): the boundaries stay at the
    nodes of fractions 16 / 30 and 20 / 30, so the phases own 17 + 5 + 11 intervals and
    the masks (the hold's station too) follow them, not the node-fraction split."""
    with open(ROOT / "scenarios" / "docking_phases.toml", "rb") as fh:
        raw = tomllib.load(fh)
    problem = build_problem(scenario_from_dict(raw, "docking_phases.toml"))
    assert isinstance(problem, DockingProblem)
    tau = np.linspace(0.0, 1.0, 31)
    tau = np.sort(np.concatenate([tau, 0.5 * (tau[[3, 17, 25]] + tau[[4, 18, 26]])]))
    assert problem.mesh_phase_intervals(tau) == (17, 5, 11)
    vals = problem.mesh_parameters(np.zeros(3), tau)
    hold = vals["hold_active"].ravel()
    assert hold.tolist() == [0.0] * 17 + [1.0] * 6 + [0.0] * 11
    assert vals["cone_active"].ravel().tolist() == [0.0] * 22 + [1.0] * 11 + [0.0]
    assert np.allclose(vals["hold_station"][17:23], [0.0, 10.0, 0.0])
    assert vals["keep_out_active"].ravel().tolist() == [0.0] + [1.0] * 22 + [0.0] * 11
