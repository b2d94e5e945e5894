"""run_validation and the report writer (guidance.validation.runner / report).

The contract ``arpo validate`` relies on: ``run_validation(out_dir, cases, progress)``
writes ``validation.md`` (setup, quantity, worst difference, tolerance, pass/fail per case,
the conventions table) and one PNG per case atomically, and returns a report with per-case
status; Basilisk cases are SKIPPED, not failed, without Basilisk; a failing or raising case
is reported, never hidden.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from dynamics.errors import ModelParameterError
from guidance.validation import (
    Case,
    CaseResult,
    Comparison,
    Series,
    Status,
    ValidationReport,
    all_cases,
    register,
    run_case,
    run_validation,
)
from guidance.validation.basilisk_sim import module_available
from guidance.validation.report import write_report

HAVE_BSK = module_available("Basilisk")


PROGRESS: list[str] = []


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> ValidationReport:
    out = tmp_path_factory.mktemp("validate")
    return run_validation(out, progress=PROGRESS.append, quick=True)


def test_every_case_runs_and_passes(report: ValidationReport) -> None:
    """All registered cases pass (Basilisk ones are skipped when bsk is missing)."""
    names = [c.name for c in report.cases]
    assert names == [c.name for c in all_cases()]
    for c in report.cases:
        if c.group == "basilisk" and not HAVE_BSK:
            assert c.status is Status.SKIPPED and "pip install" in c.message
        else:
            assert c.status is Status.PASS, (c.name, c.message, c.worst_ratio)
    assert report.passed
    assert report.complete is HAVE_BSK
    assert any("[validate]" in s and "PASS" in s for s in PROGRESS)


def test_markdown_has_cases_tolerances_and_conventions(report: ValidationReport) -> None:
    """validation.md: summary, conversions table, per-case table rows and plots."""
    assert report.report_path is not None
    text = report.report_path.read_text(encoding="utf-8")
    assert text.startswith("# Validation report")
    assert "## Conventions: Basilisk -> project" in text
    assert "`R = [BN]^T = [NB]`" in text
    for c in report.cases:
        assert f'<a id="{c.name}"></a>' in text
        for k in c.comparisons:
            assert f"{k.tolerance:.3e}" in text
        if c.plot:
            assert f"![{c.name}]({c.plot})" in text
    # Table cells escape the pipes of |x| so the tables keep their columns.
    for line in text.splitlines():
        if line.startswith("| ") and "\\|" in line:
            assert line.replace("\\|", "").count("|") in (4, 6, 8)
    leftovers = [p for p in report.out_dir.iterdir() if p.name.startswith(".")]
    assert leftovers == []  # atomic writes leave no temporary files


def test_plots_are_png_files(report: ValidationReport) -> None:
    """One PNG per case that has a difference history."""
    assert report.plots
    for p in report.plots:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_missing_basilisk_skips_instead_of_failing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without Basilisk a Basilisk case is SKIPPED with the install hint; others still run."""
    monkeypatch.setitem(sys.modules, "Basilisk", None)  # import Basilisk now fails
    rep = run_validation(tmp_path, cases=["conventions", "cw_min_energy"])
    assert [c.status for c in rep.cases] == [Status.SKIPPED, Status.PASS]
    assert "arpo-toolkit[validation]" in rep.cases[0].message
    assert rep.passed and not rep.complete
    assert "SKIPPED" in (tmp_path / "validation.md").read_text(encoding="utf-8")


def test_unknown_case_is_rejected_before_running(tmp_path: Path) -> None:
    with pytest.raises(ModelParameterError, match="valid cases: .*torque_free"):
        run_validation(tmp_path, cases=["cw_min_energy", "no_such_case"])
    assert not (tmp_path / "validation.md").exists()


def test_failing_and_raising_cases_are_reported(tmp_path: Path) -> None:
    """A comparison over tolerance makes the case FAIL; an exception makes it ERROR; both
    make report.passed False and appear in the markdown."""

    def failing(quick: bool) -> CaseResult:
        t = np.linspace(0.0, 1.0, 5)
        comp = Comparison("x", "m", 2.0, 1.0, "test", series=Series(t, t + 1.0))
        return CaseResult("failing", "Failing case", comparisons=[comp]).finalize()

    def raising(quick: bool) -> CaseResult:
        raise RuntimeError("boom")

    results = [
        run_case(Case("failing", "Failing", failing)),
        run_case(Case("raising", "R", raising)),
    ]
    assert [r.status for r in results] == [Status.FAIL, Status.ERROR]
    assert results[1].message == "RuntimeError: boom"
    rep = ValidationReport(cases=results, out_dir=tmp_path)
    assert not rep.passed
    text = write_report(rep).read_text(encoding="utf-8")
    assert "overall: FAIL" in text and "RuntimeError: boom" in text
    assert (tmp_path / "failing.png").exists()


def test_case_names_are_unique() -> None:
    existing = all_cases()[0]
    with pytest.raises(ModelParameterError, match="already registered"):
        register(existing)
