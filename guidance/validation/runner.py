"""``run_validation``: run the registered cases and write the report (``arpo validate``)."""

from __future__ import annotations

import importlib.metadata
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from guidance.validation.basilisk_sim import BASILISK_MISSING, basilisk_version, module_available
from guidance.validation.registry import Case, CaseResult, Status, all_cases, get_case
from guidance.validation.report import ValidationReport, write_report

__all__ = ["run_case", "run_validation"]


def _versions() -> dict[str, str]:
    from dynamics import __version__

    out: dict[str, str] = {"arpo": __version__}
    for dist, label in (("casadi", "casadi"), ("numpy", "numpy")):
        try:
            out[label] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[label] = "unknown"
    out["Basilisk (bsk)"] = basilisk_version() or "not installed"
    return out


def _missing(case: Case) -> list[str]:
    return [m for m in case.requires if not module_available(m)]


def run_case(case: Case, quick: bool = False) -> CaseResult:
    """Run one case: SKIPPED if a required module is missing, ERROR if it raises."""
    t0 = time.perf_counter()
    missing = _missing(case)
    if missing:
        msg = BASILISK_MISSING if missing == ["Basilisk"] else f"missing modules: {missing}"
        res = CaseResult(case.name, case.title, status=Status.SKIPPED, message=msg)
    else:
        try:
            res = case.run(quick)
        except Exception as exc:  # a broken case must not hide the others' results
            res = CaseResult(
                case.name, case.title, status=Status.ERROR, message=f"{type(exc).__name__}: {exc}"
            )
    res.group = case.group
    res.elapsed_s = time.perf_counter() - t0
    return res


def run_validation(
    out_dir: Path,
    cases: list[str] | None = None,
    progress: Callable[[str], None] | None = None,
    *,
    quick: bool = False,
    extra: Sequence[Case] = (),
) -> ValidationReport:
    """Run the validation cases and write ``validation.md`` and the plots into ``out_dir``.

    Args:
        out_dir: report folder (created if needed); files are written atomically.
        cases: case names to run, in this order (default: every registered case, see
            ``guidance.validation.all_cases``); unknown names raise ``ModelParameterError``
            listing the valid ones, before anything runs.
        progress: called with one line of text before and after each case.
        quick: shortened durations (the test suite's setting); tolerances are unchanged.
        extra: unregistered cases to run after the named ones (a scenario's case, built by
            ``arpo validate --scenario``); with ``extra`` and no ``cases`` only they run.

    Returns:
        The report; ``report.passed`` is False when a case failed or raised, and cases
        needing Basilisk are SKIPPED (not failed) when it is not installed.
    """
    selected: Sequence[Case]
    if cases is None:
        selected = [] if extra else all_cases()
    else:
        selected = list({name: get_case(name) for name in cases}.values())
    selected = [*selected, *extra]
    say = progress or (lambda _msg: None)
    t0 = time.perf_counter()
    results = []
    for k, case in enumerate(selected, start=1):
        say(f"[validate] {k}/{len(selected)} {case.name}: {case.title} ...")
        res = run_case(case, quick)
        ratio = "" if res.status is Status.SKIPPED else f", worst/tolerance {res.worst_ratio:.2e}"
        tail = f" ({res.message})" if res.message and res.status is not Status.PASS else ""
        say(
            f"[validate] {case.name}: {res.status.value.upper()}{ratio} in "
            f"{res.elapsed_s:.1f} s{tail}"
        )
        results.append(res)
    report = ValidationReport(
        cases=results,
        out_dir=Path(out_dir),
        versions=_versions(),
        elapsed_s=time.perf_counter() - t0,
        quick=quick,
    )
    path = write_report(report)
    say(f"[validate] {report.summary()}; wrote {path}")
    return report
