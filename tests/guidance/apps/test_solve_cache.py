"""``arpo solve`` reports how each NLP solver was obtained: built, or loaded from the cache.

The CW transfer scenario: the first run builds interpreted stages and compiles their
library in the background; once it is in the store, the second run loads it, says so on
the build line and in the manifest, and reaches the same optimum; ``--no-cache`` builds
afresh. The flat build's serialised solver goes through the same cache (forced in: the
store-or-not estimate is a time trade-off).
"""

from __future__ import annotations

import time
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
    monkeypatch.delenv("ARPO_COMPILE", raising=False)
    runs = []
    for k in range(2):
        lines: list[str] = []
        oc = solve_scenario(load_scenario(SCENARIO), tmp_path / f"run{k}", progress=lines.append,
                            plots=False, cache=True)  # fmt: skip
        runs.append((oc, next(m for m in lines if m.startswith("[build]"))))
        if k == 0:
            _wait_for_background_compilation(tmp_path / "cache" / "jit")
    (first, line1), (second, line2) = runs
    assert "built in" in line1 and "compiling in the background" in line1
    assert "loaded from cache in" in line2 and "stage library loaded" in line2
    doc = read_manifest(second.out_dir / "manifest.json")
    assert doc["build"]["cache"] is True
    assert [s["source"] for s in doc["build"]["solvers"]] == ["cache"]
    first_doc = read_manifest(first.out_dir / "manifest.json")
    assert "background" in first_doc["build"]["solvers"][0]["note"]
    assert second.result is not None and first.result is not None
    assert second.result.cost == pytest.approx(first.result.cost, rel=1e-9)
    assert second.exit_code == 0

    code = main(["solve", str(SCENARIO), "--out", str(tmp_path / "run2"), "--no-plots",
                 "--no-cache"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0
    assert "cache off" in next(m for m in out.splitlines() if m.startswith("[build]"))


def test_flat_build_stores_and_loads_the_serialised_solver(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ARPO_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(nlp_cache, "LOAD_S_PER_INSTRUCTION", 0.0)
    flat = tmp_path / "flat.toml"
    text = SCENARIO.read_text()
    assert "[discretisation]\n" in text
    flat.write_text(text.replace("[discretisation]\n", '[discretisation]\nbuild = "flat"\n'))
    runs = [solve_scenario(load_scenario(flat), tmp_path / f"flat{k}", progress=print,
                           plots=False, cache=True) for k in range(2)]  # fmt: skip
    docs = [read_manifest(r.out_dir / "manifest.json")["build"]["solvers"][0] for r in runs]
    assert docs[0]["source"] == "built" and docs[0]["stored"]
    assert docs[1]["source"] == "cache"


def _wait_for_background_compilation(jit: Path, timeout_s: float = 180.0) -> None:
    """Until the stage library is in the store and no compilation lock is left."""
    deadline = time.monotonic() + timeout_s
    while not list(jit.glob("*.so")) or list(jit.glob("*.so.lock")):
        assert time.monotonic() < deadline, sorted(p.name for p in jit.iterdir())
        time.sleep(0.2)
