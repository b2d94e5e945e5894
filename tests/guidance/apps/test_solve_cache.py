"""``arpo solve`` reports how each NLP solver was obtained: built, or loaded from the cache.

The CW transfer scenario, its solver forced into the cache (the store-or-not estimate is a
time trade-off): the second run loads it, says so on the build line and in the manifest,
and reaches the same optimum; ``--no-cache`` builds afresh.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import ocp.nlp_cache as nlp_cache
from guidance.apps.cli import main
from guidance.apps.solve import solve_scenario
from guidance.io.export import read_manifest
from guidance.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "cw_transfer.toml"


def test_second_solve_loads_the_solver_and_says_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("ARPO_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(nlp_cache, "LOAD_S_PER_INSTRUCTION", 0.0)
    runs = []
    for k in range(2):
        lines: list[str] = []
        oc = solve_scenario(load_scenario(SCENARIO), tmp_path / f"run{k}", progress=lines.append,
                            plots=False, cache=True)  # fmt: skip
        runs.append((oc, next(m for m in lines if m.startswith("[build]"))))
    (first, line1), (second, line2) = runs
    assert "built in" in line1 and "loaded from cache" not in line1
    assert "loaded from cache in" in line2
    doc = read_manifest(second.out_dir / "manifest.json")
    assert doc["build"]["cache"] is True
    assert [s["source"] for s in doc["build"]["solvers"]] == ["cache"]
    assert read_manifest(first.out_dir / "manifest.json")["build"]["solvers"][0]["stored"]
    assert second.result is not None and first.result is not None
    assert second.result.cost == pytest.approx(first.result.cost, rel=1e-9)
    assert second.exit_code == 0

    code = main(["solve", str(SCENARIO), "--out", str(tmp_path / "run2"), "--no-plots",
                 "--no-cache"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0
    assert "cache off" in next(m for m in out.splitlines() if m.startswith("[build]"))
