"""``arpo validate --scenario``: a scenario's case runs alone (or after the named cases) and
is reported like a registered one; a scenario that is not a VSCMG slew is refused in one
line (tests/guidance/apps/test_bad_inputs.py). The Basilisk comparison itself
(guidance.validation.cases_vscmg_slew) takes ~40 s and is run by ``arpo validate
--scenario slew_vscmg`` (measured: attitude 1.1e-10 rad, gimbal rate 2.7e-8 rad/s, each
about half Basilisk's step-halving estimate)."""

from __future__ import annotations

from pathlib import Path

from guidance.scenario import load_scenario
from guidance.validation.cases_vscmg_slew import vscmg_slew_case
from guidance.validation.registry import Case, CaseResult, Comparison, Status
from guidance.validation.runner import run_validation
from ocp.problems import VscmgSlewSpec

ROOT = Path(__file__).resolve().parents[3]


def _case(worst: float) -> Case:
    def run(quick: bool) -> CaseResult:
        comp = Comparison("difference", "-", worst, 1.0, "a unit bound")
        return CaseResult("extra_case", "an extra case", comparisons=[comp]).finalize()

    return Case("extra_case", "an extra case", run)


def test_extra_case_runs_alone_and_its_verdict_counts(tmp_path: Path) -> None:
    ok = run_validation(tmp_path / "ok", extra=[_case(0.5)])
    assert [c.name for c in ok.cases] == ["extra_case"] and ok.passed
    bad = run_validation(tmp_path / "bad", extra=[_case(2.0)])
    assert [c.name for c in bad.cases] == ["extra_case"]
    assert bad.cases[0].status is Status.FAIL and not bad.passed
    assert "extra_case" in (tmp_path / "bad" / "validation.md").read_text()


def test_the_shipped_vscmg_slew_builds_its_basilisk_case() -> None:
    sc = load_scenario(ROOT / "scenarios" / "slew_vscmg.toml")
    assert isinstance(sc.spec, VscmgSlewSpec)
    case = vscmg_slew_case(sc.spec, sc.solver, sc.name)
    assert case.name == "vscmg_slew_scenario" and case.requires == ("Basilisk",)
    assert "slew_vscmg" in case.title
