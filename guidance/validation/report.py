"""The validation report: ``validation.md`` plus one PNG of the differences per case.

Every file is written atomically (``guidance.io.atomic``): a reader never sees a half-written
report, and an interrupted run leaves the previous report in place.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from guidance.io.atomic import atomic_open, atomic_path
from guidance.validation.conventions import CONVERSIONS
from guidance.validation.registry import CaseResult, Status

__all__ = ["ValidationReport", "write_case_plot", "write_report"]



@dataclass
class ValidationReport:
    """Outcome of :func:`guidance.validation.run_validation`."""

    cases: list[CaseResult]
    """One result per case run, in report order."""
    out_dir: Path
    """Folder holding the report."""
    versions: dict[str, str] = field(default_factory=dict)
    """Software versions (arpo, casadi, numpy, Basilisk)."""
    elapsed_s: float = 0.0
    """Wall-clock time of the whole run [s]."""
    quick: bool = False
    """True when the cases ran with their shortened durations."""
    report_path: Path | None = None
    """``validation.md`` once written."""
    plots: list[Path] = field(default_factory=list)
    """PNG files written."""

    def by_status(self, status: Status) -> list[CaseResult]:
        """Cases with the given status."""
        return [c for c in self.cases if c.status is status]

    @property
    def passed(self) -> bool:
        """True when no case failed or raised (skipped cases do not count as failures)."""
        return not self.by_status(Status.FAIL) and not self.by_status(Status.ERROR)

    @property
    def complete(self) -> bool:
        """True when every case ran (none skipped)."""
        return not self.by_status(Status.SKIPPED)

    def summary(self) -> str:
        """One line: counts per status."""
        parts = [f"{len(self.by_status(s))} {s.value}" for s in Status if self.by_status(s)]
        return f"{len(self.cases)} cases: " + ", ".join(parts)

    def case(self, name: str) -> CaseResult:
        """The result of the case called ``name`` (``KeyError`` if it was not run)."""
        for c in self.cases:
            if c.name == name:
                return c
        raise KeyError(name)


def _cell(text: str) -> str:
    """Escape ``|`` for a Markdown table cell (GFM honours ``\\|`` in code spans too)."""
    return text.replace("|", "\\|")


def _num(x: float | None) -> str:
    if x is None:
        return "n/a"
    if not math.isfinite(x):
        return str(x)
    return f"{x:.3e}"


def write_case_plot(case: CaseResult, out_dir: Path) -> Path | None:
    """Plot every comparison of ``case`` that has a series (log scale, tolerance dashed).

    Writes ``<case.name>.png`` into ``out_dir`` atomically and returns its path, or None
    when the case has nothing to plot.
    """
    series = [(c, c.series) for c in case.comparisons if c.series is not None]
    if not series:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(series)
    ncol = 2 if n > 1 else 1
    nrow = math.ceil(n / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.0 * ncol, 3.2 * nrow), squeeze=False)
    for ax, (comp, s) in zip(axes.flat, series, strict=False):
        x = np.asarray(s.x, dtype=float)
        y = np.asarray(s.y, dtype=float)
        keep = y > 0.0  # exact zeros (e.g. the shared initial state) have no logarithm
        marker = "o-" if s.log_x else "-"
        ax.plot(x[keep], y[keep], marker, lw=1.2, label="difference")
        if s.show_tolerance:
            ax.axhline(comp.tolerance, color="r", ls="--", lw=1.0, label="tolerance")
        if s.reference_y is not None:
            ax.plot(x, s.reference_y, "k:", lw=1.0, label=s.reference_label or "reference")
        ax.set_yscale("log")
        if s.log_x:
            ax.set_xscale("log")
        ax.set_xlabel(s.x_label)
        ax.set_ylabel(s.y_label or f"[{comp.unit}]")
        ax.set_title("\n".join(textwrap.wrap(comp.quantity, 55)), fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(f"{case.title} [{case.status.value}]", fontsize=10)
    fig.tight_layout()
    path = out_dir / f"{case.name}.png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)
    return path


def _markdown(report: ValidationReport) -> str:
    lines: list[str] = ["# Validation report", ""]
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    ver = ", ".join(f"{k} {v}" for k, v in report.versions.items())
    lines += [
        f"Generated {stamp} in {report.elapsed_s:.1f} s"
        + (" (quick mode: shortened durations, same tolerances)" if report.quick else "")
        + f". Software: {ver}.",
        "",
        f"**{report.summary()}** - overall: {'PASS' if report.passed else 'FAIL'}"
        + ("" if report.complete else " (some cases skipped)"),
        "",
        "Each case builds the same physical situation twice (the project's models and "
        "Basilisk, or a closed form) and compares the results sample by sample. "
        "*worst* is the largest difference over the run; *integrator estimate* is Basilisk's "
        "own RK4 error from a second run at twice the step (Richardson, `|x(2h) - x(h)| / "
        "15`); *effect* is the size of the physical effect under test (the difference the "
        "project's model shows when that effect is switched off), so a pass is meaningful "
        "only when *effect* >> *tolerance*.",
        "",
        "## Summary",
        "",
        "| case | group | result | worst / tolerance | time [s] |",
        "| --- | --- | --- | --- | --- |",
    ]
    for c in report.cases:
        ratio = "n/a" if math.isnan(c.worst_ratio) else f"{c.worst_ratio:.2e}"
        lines.append(
            f"| [{_cell(c.title)}](#{c.name}) | {c.group} | {c.status.value.upper()} | {ratio} | "
            f"{c.elapsed_s:.2f} |"
        )
    lines += ["", "## Conventions: Basilisk -> project", ""]
    lines += ["| Basilisk | project | mapping |", "| --- | --- | --- |"]
    lines += [
        f"| {_cell(r.basilisk)} | {_cell(r.ours)} | {_cell(r.mapping)} |" for r in CONVERSIONS
    ]
    lines += [
        "",
        "The mapping is itself tested (case `conventions` and "
        "`tests/guidance/validation/test_validation_conventions.py`): "
        "`R(mrp_to_quat(sigma))` equals "
        "Basilisk's `MRP2C(sigma)` transposed, to round-off.",
        "",
        "## Cases",
        "",
    ]
    for c in report.cases:
        lines += _case_markdown(c)
    return "\n".join(lines) + "\n"


def _case_markdown(c: CaseResult) -> list[str]:
    out = [
        f'<a id="{c.name}"></a>',
        "",
        f"### {c.title} (`{c.name}`): {c.status.value.upper()}",
        "",
    ]
    if c.message:
        out += [f"> {c.message}", ""]
    if c.setup:
        out += ["Setup:", ""] + [f"- {s}" for s in c.setup] + [""]
    if c.comparisons:
        out += [
            "| quantity | unit | worst | tolerance | integrator estimate | effect | result |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        for k in c.comparisons:
            out.append(
                f"| {_cell(k.quantity)} | {k.unit} | {_num(k.worst)} | {_num(k.tolerance)} | "
                f"{_num(k.estimate)} | {_num(k.effect)} | {'pass' if k.passed else 'FAIL'} |"
            )
        out += ["", "Tolerances:", ""]
        groups: dict[str, list[str]] = {}  # same reason for several quantities: one bullet
        for k in c.comparisons:
            groups.setdefault(k.justification, []).append(f"*{k.quantity}*")
        out += [f"- {', '.join(names)}: {why}" for why, names in groups.items()]
        out.append("")
    if c.plot:
        out += [f"![{c.name}]({c.plot})", ""]
    return out


def write_report(report: ValidationReport) -> Path:
    """Write the case plots and ``validation.md`` into ``report.out_dir`` (atomically).

    Sets ``report.report_path``, ``report.plots`` and each case's ``plot``; returns the
    report's path.
    """
    out = Path(report.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report.plots = []
    for c in report.cases:
        path = write_case_plot(c, out)
        c.plot = path.name if path is not None else None
        if path is not None:
            report.plots.append(path)
    md = out / "validation.md"
    with atomic_open(md, "w") as fh:
        fh.write(_markdown(report))
    report.report_path = md
    return md
