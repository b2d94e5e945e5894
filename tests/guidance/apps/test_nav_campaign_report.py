"""The paired navigation / ideal-knowledge campaign report (``benchmarks/bench_nav_campaign.py``)
on two small campaigns of the demo run function: only the runs both campaigns finished
are compared, each rate comes with its Wilson interval (E. B. Wilson, JASA 22, 1927) and
the navigation-on rate is checked against the ideal campaign's lower bound minus 2 points;
the docked runs' terminal port errors are reported side by side and plotted."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from guidance.apps.campaign import SerialExecutor, run_campaign, wilson_interval
from guidance.apps.campaign.demo import PDRegulationRun, demo_spec
from guidance.apps.campaign.store import read_rows

ROOT = Path(__file__).resolve().parents[3]


def test_report_pairs_the_runs_and_checks_the_wilson_bound(tmp_path: Path) -> None:
    """``navigation``: 5 runs of 40 s; ``ideal``: 4 runs of 3 s (too short to settle, so
    none succeeds). The report pairs runs 0-3, gives 4/4 against 0/4 with their Wilson
    intervals, passes the check (the ideal lower bound is 0) and names the runs that
    succeeded only on one side; the percentiles are the docked runs' port errors."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_nav_campaign import plot, report

    spec = demo_spec(seed=7)
    with SerialExecutor() as ex:
        run_campaign(spec, PDRegulationRun(t_final_s=40.0), tmp_path / "navigation", 5,
                     executor=ex, progress=False, plots=False)  # fmt: skip
        run_campaign(spec, PDRegulationRun(t_final_s=3.0), tmp_path / "ideal", 4,
                     executor=ex, progress=False, plots=False)  # fmt: skip
    nav = {r["run"]: r for r in read_rows(tmp_path / "navigation")}
    assert len(nav) == 5 and all(nav[i]["success"] for i in range(4))
    assert not any(r["success"] for r in read_rows(tmp_path / "ideal"))
    text = report(tmp_path)
    lines = text.splitlines()
    assert lines[0] == "paired runs finished in both campaigns: 4"
    lo, hi = wilson_interval(4, 4)
    assert f"docked 4/4 (100.0 %), 95 % Wilson [{100 * lo:.1f} %, {100 * hi:.1f} %]" in lines[1]
    e = np.array([nav[i]["metrics"]["terminal_position_error_m"] for i in range(4)]) * 100.0
    assert f"p50 {np.percentile(e, 50):.2f}" in lines[1] and f"max {e.max():.2f} cm" in lines[1]
    assert "docked 0/4 (0.0 %), 95 % Wilson [0.0 %" in lines[2] and "no docked run" in lines[2]
    assert lines[3].startswith("check: navigation-on rate 100.0 % >= ideal lower bound 0.0 %")
    assert lines[3].endswith("PASS (ideal 0/4)")
    assert "docked with navigation only: [0, 1, 2, 3]; with ideal knowledge only: []" in text
    assert sum("ideal run" in line and "not docked" in line for line in lines) == 4
    png = plot(tmp_path)
    assert png is not None and png.stat().st_size > 1000
