"""``arpo solve`` with ``[refinement]``: the docking mesh refined after the solve.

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


def test_refinement_keys_are_validated() -> None:
    with pytest.raises(ScenarioError, match=r"\[refinement\] defect_tol"):
        scenario_from_dict(_table(defect_tol=-1.0), "bad.toml")
    with pytest.raises(ScenarioError, match=r"\[refinement\] strategy"):
        scenario_from_dict(_table(strategy="x"), "bad.toml")
    sc = scenario_from_dict(_table(roll_starts=3), "ok.toml")
    assert sc.refinement is not None and sc.refinement[1] == 3
