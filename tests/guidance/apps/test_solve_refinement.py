"""``arpo solve`` with ``[refinement]``: the mesh refined after the solve (docking, transfer).

The shipped docking scenario, as minimum energy over a fixed 120 s, on a coarse mesh (12
intervals, 1 RK4 step each: CVODES defects ~1.5e-3 of the state scales) with refinement
enabled: the run prints the
``[refine]`` history and records it in the manifest; the refined mesh's largest defect
is below the first mesh's, and the CVODES verification on the refined (non-uniform) mesh
is recorded with it. A bad key fails with one line naming it.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomllib

from dynamics.errors import ScenarioError
from guidance.apps.solve import solve_scenario
from guidance.io.export import read_manifest
from guidance.scenario.loader import scenario_from_dict

ROOT = Path(__file__).resolve().parents[3]


def _table(**refinement: Any) -> dict[str, Any]:
    with open(ROOT / "scenarios" / "docking_tumbling.toml", "rb") as fh:
        raw = tomllib.load(fh)
    raw = copy.deepcopy(raw)
    raw["discretisation"] = {"N": 12, "method": "multiple_shooting", "n_substeps": 1,
                             "build": "stages"}  # fmt: skip
    raw["output"] = {"plots": False, "ccsds": False}
    # minimum energy on a fixed horizon: one NLP, no homotopy (keeps the test short)
    raw["objective"] = {"type": "minimum_energy"}
    raw["horizon"] = {"fixed_s": 120.0}
    raw["refinement"] = {"enabled": True, **refinement}
    return raw


def test_solve_prints_and_records_the_refinement_history(tmp_path: Path) -> None:
    lines: list[str] = []
    sc = scenario_from_dict(_table(max_iterations=1, defect_tol=1e-3, strategy="h"),
                            "refine.toml")  # fmt: skip
    oc = solve_scenario(sc, tmp_path / "out", progress=lines.append, cache=False)
    assert oc.success, oc.failure
    refine = [ln for ln in lines if ln.startswith("[refine]")]
    assert refine and "N 12 ->" in refine[0]
    man = read_manifest(tmp_path / "out" / "manifest.json")
    rec = man["refinement"]
    hist = rec["history"]
    assert hist[0]["N"] == 12 and rec["N"] > 12 and len(rec["node_fractions"]) == rec["N"] + 1
    assert hist[-1]["max_defect"] < hist[0]["max_defect"] and hist[0]["max_defect"] > 1e-3
    assert "keep_out_margin_m" in rec["verification"]
    assert any(h["action"].startswith("split") for h in hist)
    # the exported reference and the target's attitude are the refined solve's, on its mesh
    from guidance.io.export import read_npz
    from guidance.io.export.refinement import read_refinement_npz

    out = tmp_path / "out"
    mesh = read_refinement_npz(out / "refinement.npz")
    assert mesh.defects.size == rec["N"] and mesh.initial_defects.size == 12
    ref = read_npz(out / "reference.npz")
    k = man["reference"]["knots_per_interval"]
    np.testing.assert_allclose(ref.t[::k], mesh.node_times_s, rtol=0, atol=1e-9)
    assert man["horizon_s"] == rec["horizon_s"] and man["costs"]["total"] == rec["cost"]
    assert man["verification"]["passed"] in (True, False) and "terminal_position_error" in (
        man["verification"]["checks"])  # fmt: skip


def test_refinement_keys_are_validated() -> None:
    with pytest.raises(ScenarioError, match=r"\[refinement\] defect_tol"):
        scenario_from_dict(_table(defect_tol=-1.0), "bad.toml")
    with pytest.raises(ScenarioError, match=r"\[refinement\] strategy"):
        scenario_from_dict(_table(strategy="x"), "bad.toml")
    sc = scenario_from_dict(_table(roll_starts=3), "ok.toml")
    assert sc.refinement is not None and sc.refinement[1] == 3


def _slew_table(**refinement: Any) -> dict[str, Any]:
    """The shipped minimum-time slew on 12 intervals of one RKMK step, refined."""
    with open(ROOT / "scenarios" / "min_time_slew.toml", "rb") as fh:
        raw = copy.deepcopy(tomllib.load(fh))
    raw["discretisation"] = {"N": 12, "method": "multiple_shooting", "n_substeps": 1,
                             "build": "stages", "integrator": "rkmk"}  # fmt: skip
    raw["output"] = {"plots": False, "ccsds": False, "knots_per_interval": 2}
    raw["refinement"] = {"enabled": True, **refinement}
    return raw


def test_refined_rkmk_slew_keeps_the_exported_attitude_unit(tmp_path: Path) -> None:
    """A slew refined from ``arpo solve`` with the RKMK step: the refined mesh re-solves the
    Lie-group map time-warped, so the node quaternions stay unit up to the solver's gap
    residual (measured 3.5e-12), and the exported reference sits on the refined mesh."""
    from guidance.io.export import read_npz
    from guidance.io.export.refinement import read_refinement_npz

    sc = scenario_from_dict(_slew_table(max_iterations=2, objective_rtol=1e-3), "slew.toml")
    out = tmp_path / "out"
    oc = solve_scenario(sc, out, progress=lambda _m: None, cache=False)
    assert oc.success and oc.result is not None, oc.failure
    assert "rkmk" in oc.result.nlp.transcription.describe()
    rec = read_refinement_npz(out / "refinement.npz")
    assert rec.defects.size > 12
    q = oc.result.X[:, 0:4]
    gap = oc.result.violations["dynamics"]
    assert float(np.max(np.abs(np.linalg.norm(q, axis=1) - 1.0))) <= 2.0 * gap + 1e-12
    ref = read_npz(out / "reference.npz")
    np.testing.assert_allclose(ref.t[::2], rec.node_times_s, rtol=0, atol=1e-9)


def _transfer_table(**refinement: Any) -> dict[str, Any]:
    """The shipped CW transfer as minimum energy on 6 intervals of one RK4 step (thrust
    bound inactive), refined."""
    with open(ROOT / "scenarios" / "cw_transfer.toml", "rb") as fh:
        raw = copy.deepcopy(tomllib.load(fh))
    raw["discretisation"] = {"N": 6, "method": "multiple_shooting", "n_substeps": 1,
                             "build": "stages"}  # fmt: skip
    raw["objective"] = {"type": "minimum_energy"}
    raw["actuators"] = {"thrust_max_N": 10.0, "thrust_limit": "per_axis"}
    raw["output"] = {"plots": True, "ccsds": False, "knots_per_interval": 3}
    raw["refinement"] = {"enabled": True, **refinement}
    return raw


def test_refined_transfer_is_exported_on_its_mesh_with_the_history(tmp_path: Path) -> None:
    """A transfer (no docking) refined from ``arpo solve``: the reference's knots sit on the
    refined, non-uniform mesh (``knots_per_interval`` per interval), the NPZ carries the mesh
    and the defects before and after, the history tables have one row per solve, the
    figure is drawn, and ``arpo export`` writes the history again."""
    from guidance.apps.cli import main
    from guidance.io.export import read_npz
    from guidance.io.export.refinement import read_refinement_npz

    lines: list[str] = []
    sc = scenario_from_dict(_transfer_table(defect_tol=1e-9, objective_rtol=1e-3,
                                            max_iterations=6), "transfer.toml")  # fmt: skip
    out = tmp_path / "out"
    oc = solve_scenario(sc, out, progress=lines.append, cache=False)
    assert oc.success and oc.verified, (oc.failure, oc.checks)
    assert any(ln.startswith("[refine] converged") for ln in lines), lines
    rec = read_refinement_npz(out / "refinement.npz")
    assert rec.converged and rec.initial_defects.size == 6 and rec.defects.size > 6
    assert float(np.max(rec.defects)) <= 1e-9 < float(np.max(rec.initial_defects))
    # h-refinement only splits: the first mesh's nodes are nodes of the refined one
    assert np.all(np.min(np.abs(rec.initial_node_fractions[:, None]
                                - rec.node_fractions[None, :]), axis=1) < 1e-12)
    ref = read_npz(out / "reference.npz")
    np.testing.assert_allclose(ref.t[::3], rec.node_times_s, rtol=0, atol=1e-9)
    man = read_manifest(out / "manifest.json")
    assert man["costs"]["total"] == rec.history["objective"][-1]
    assert man["refinement"]["N"] == rec.defects.size
    for name in ("refinement.npz", "refinement.csv", "refinement.md", "refinement.png"):
        assert name in man["checksums"] and (out / name).stat().st_size > 0
    md = (out / "refinement.md").read_text(encoding="utf-8")
    assert md.count("\n| ") == rec.rows + 1 and "converged" in md
    csv_rows = (out / "refinement.csv").read_text(encoding="utf-8").splitlines()
    assert len(csv_rows) == rec.rows + 1 and csv_rows[0].startswith("iteration,N,degree")
    assert main(["export", str(out), "--to", "refinement-csv", "--out",
                 str(tmp_path / "h.csv")]) == 0  # fmt: skip
    assert (tmp_path / "h.csv").read_text(encoding="utf-8").splitlines() == csv_rows
    assert main(["export", str(out), "--to", "refinement-md", "--out",
                 str(tmp_path / "h.md")]) == 0  # fmt: skip
    assert (tmp_path / "h.md").read_text(encoding="utf-8") == md


def test_refinement_of_other_families_is_read_and_roll_starts_stays_docking() -> None:
    sc = scenario_from_dict(_transfer_table(max_iterations=2), "t.toml")
    assert sc.refinement is not None and sc.refinement[0].max_iterations == 2
    with pytest.raises(ScenarioError, match=r"\[refinement\] roll_starts = 3 .*docking"):
        scenario_from_dict(_transfer_table(roll_starts=3), "t.toml")


def test_free_switch_solves_two_phases_and_exports_them_on_their_mesh(tmp_path: Path) -> None:
    """``[approach_cone] switch = "free"``: ``arpo solve`` flies the approach and the final
    approach as two phases of free durations (``ocp.problems.docking.phased``), from the
    single-grid solve; the single-grid optimum is a feasible point of the two-phase NLP,
    so the two-phase cost is not higher. The two phases are then one solve on their
    non-uniform mesh (the same NLP: it converges at once to the same cost). With
    ``[refinement]`` the two phases are refined as a multi-phase problem, each on its own
    mesh with the switching time still free (``ocp.refinement_phases``), put on one grid
    again (the same NLP with the durations' ratio fixed: the same cost), verified with the
    switch at the junction, exported and plotted."""
    from guidance.io.export import read_npz
    from guidance.io.export.refinement import read_refinement_npz

    raw = _table(max_iterations=1, defect_tol=1e-3, strategy="h")
    raw["approach_cone"]["switch"] = "free"
    lines: list[str] = []
    out = tmp_path / "out"
    oc = solve_scenario(scenario_from_dict(raw, "free.toml"), out, progress=lines.append,
                        cache=False)  # fmt: skip
    assert oc.success, oc.failure
    assert any(ln.startswith("[phases] approach and final approach") for ln in lines), lines
    man = read_manifest(out / "manifest.json")
    ph = man["phases"]
    assert ph["two_phase_cost"] <= ph["single_grid_cost"] * (1 + 1e-6)
    assert sum(ph["durations_s"]) == pytest.approx(120.0, rel=1e-9)
    assert abs(ph["switch_time_s"] - 0.7 * 120.0) > 1.0  # not the node fraction's 84 s
    frac = np.asarray(ph["node_fractions"])
    f_s = ph["switch_time_s"] / 120.0
    assert frac[ph["N_approach"]] == pytest.approx(f_s, rel=1e-9)
    rec = read_refinement_npz(out / "refinement.npz")
    np.testing.assert_allclose(rec.initial_node_fractions, frac, rtol=0, atol=1e-12)
    assert rec.history["objective"][0] == pytest.approx(ph["two_phase_cost"], rel=1e-6)
    # the phases refined on their own meshes, the switching time still free: the record
    # has both phases, the junction is the node after the approach's intervals
    rp = man["refinement"]["phases"]
    assert rec.phase_names == ("approach", "final") == tuple(rp["names"])
    assert rec.initial_phase_intervals == (ph["N_approach"], ph["N_final"])
    assert sum(rec.phase_intervals) == rec.defects.size > frac.size - 1
    f_r = rp["switch_time_s"] / 120.0
    assert rec.node_fractions[rec.phase_intervals[0]] == pytest.approx(f_r, rel=1e-9)
    assert rp["grid_cost"] == pytest.approx(rp["multi_phase_cost"], rel=1e-5)
    assert rec.phase_history["N"].shape == (rec.rows, 2)
    assert "max_defect (approach)" in (out / "refinement.csv").read_text().splitlines()[0]
    ref = read_npz(out / "reference.npz")
    k = man["reference"]["knots_per_interval"]
    np.testing.assert_allclose(ref.t[::k], rec.node_times_s, rtol=0, atol=1e-9)
    assert {"keep_out_margin", "cone_margin"} <= set(man["verification"]["checks"])


def test_free_switch_refuses_what_the_phases_do_not_take() -> None:
    raw = _table(roll_starts=2)
    raw["approach_cone"]["switch"] = "free"
    with pytest.raises(ScenarioError, match=r"\[approach_cone\] switch = 'free' .*roll_starts"):
        scenario_from_dict(raw, "free.toml")
    del raw["refinement"]
    raw["objective"] = {"type": "minimum_fuel"}
    with pytest.raises(ScenarioError, match=r"\[approach_cone\] switch = 'free' .*fuel"):
        scenario_from_dict(raw, "free.toml")


def test_the_papers_attitude_model_is_read_for_solve_and_refused_in_closed_loop() -> None:
    """``[model] attitude_frame_rotation = false``: the attitudes move as if LVLH were
    inertial (Michael et al. 2013's model); the OCP takes it, a closed loop against the
    (inertial) truth plant cannot."""
    from guidance.scenario.closed_loop import closed_loop_config

    raw = _table()
    raw["model"] = {"attitude_frame_rotation": False}
    sc = scenario_from_dict(raw, "paper.toml")
    assert sc.spec.attitude_frame_rotation is False
    with pytest.raises(ScenarioError, match=r"\[model\] attitude_frame_rotation = false"):
        closed_loop_config(sc)


def test_refinement_files_of_a_multi_phase_problem_show_its_phases(tmp_path: Path) -> None:
    """Any multi-phase refinement (``ocp.refinement_phases``) writes the same files: the
    phases end to end as the mesh, with their names, intervals and per-phase history."""
    import casadi as ca

    from guidance.apps.solve.refine import write_refinement_files
    from guidance.io.export.refinement import read_refinement_npz
    from ocp import DirectCollocation, MultipleShooting, OptimalControlProblem
    from ocp.phases import MultiPhaseProblem, Phase
    from ocp.refinement import RefinementOptions
    from ocp.refinement_phases import refine_multiphase_result

    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)  # the double integrator x'' = u
    ode = ca.Function("di", [x, u, ca.SX(0, 1)], [ca.vertcat(x[1], u)], ["x", "u", "p"],
                      ["xdot"])  # fmt: skip
    legs = []
    for T in (1.0, 1.5):  # s: to a waypoint at x = 2 m, then to (1 m, -0.5 m/s)
        prob = OptimalControlProblem(ode, name=f"leg_{len(legs)}")
        prob.set_horizon(T)
        prob.add_lagrange_term("energy", ca.sumsqr(prob.u))
        legs.append(prob)
    legs[0].set_initial_state(np.array([0.0, 1.0]))
    legs[0].add_terminal_constraint("waypoint", legs[0].x[0], 2.0, 2.0)
    legs[1].add_terminal_constraint("arrive", legs[1].x - np.array([1.0, -0.5]), 0.0, 0.0)
    mp = MultiPhaseProblem([Phase(legs[0], MultipleShooting(4), "a"),
                            Phase(legs[1], DirectCollocation(6, degree=3), "b")])  # fmt: skip
    start = mp.transcribe().solve()
    ref = refine_multiphase_result(start, RefinementOptions(defect_tol=1e-8, max_iterations=2))
    files = write_refinement_files(ref, tmp_path, "waypoint", plots=True)
    assert files["refinement_png"].stat().st_size > 0
    rec = read_refinement_npz(files["refinement_npz"])
    assert rec.phase_names == ("a", "b") and rec.phase_intervals == ref.phase_intervals
    assert rec.initial_phase_intervals == (4, 6) and rec.defects.size == sum(ref.phase_intervals)
    np.testing.assert_allclose(rec.node_fractions, ref.mesh.fractions, rtol=0, atol=0)
    np.testing.assert_allclose(rec.phase_history["objective"].sum(axis=1),
                               rec.history["objective"], rtol=1e-9)  # fmt: skip
    assert "Phases (intervals, first mesh -> refined): a 4 -> 16, b 6 -> 24." in (
        files["refinement_md"].read_text())  # fmt: skip
