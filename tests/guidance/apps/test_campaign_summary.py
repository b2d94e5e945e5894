"""Campaign statistics and tables: Wilson interval, percentiles, CSV, progress."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from guidance.apps.campaign import NAMED_METRICS, summarize_campaign, wilson_interval
from guidance.apps.campaign.runner import ProgressPrinter
from guidance.apps.campaign.summary import (
    MetricStats,
    stats_csv_text,
    summarize_rows,
    summary_csv_text,
)


@pytest.mark.parametrize(("k", "n"), [(0, 10), (8, 10), (10, 10), (1, 1), (37, 120), (500, 1000)])
def test_wilson_matches_scipy(k: int, n: int) -> None:
    """Wilson (1927) score interval equals scipy's independent implementation
    (BinomTestResult.proportion_ci(method='wilson'))."""
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(ci.low, abs=1e-12) and hi == pytest.approx(ci.high, abs=1e-12)


def test_wilson_properties() -> None:
    """[0, 1] without data; at k = 0 the upper bound is z^2 / (n + z^2); at p = 1/2 the
    width is z / sqrt(n + z^2) (both from the score formula, Brown, Cai & DasGupta 2001,
    eq. 4)."""
    z = 1.959963984540054
    assert wilson_interval(0, 0) == (0.0, 1.0)
    assert wilson_interval(0, 20) == pytest.approx((0.0, z * z / (20 + z * z)))
    for n in (10, 100, 400):
        lo, hi = wilson_interval(n // 2, n)
        assert hi - lo == pytest.approx(z / math.sqrt(n + z * z), rel=1e-12)
        assert lo < 0.5 < hi and 0.5 - lo == pytest.approx(hi - 0.5)
    with pytest.raises(ValueError, match="successes <= n"):
        wilson_interval(3, 2)


def test_metric_stats_match_numpy_and_skip_nan() -> None:
    rng = np.random.default_rng(0)
    v = rng.exponential(2.0, size=501)
    v[::50] = np.nan
    m = MetricStats.of("x", list(v))
    f = v[~np.isnan(v)]
    assert (m.count, m.nan_count) == (f.size, 11)
    assert m.p50 == np.median(f) and m.p99 == np.percentile(f, 99) and m.max == f.max()
    assert m.std == pytest.approx(np.std(f, ddof=1))
    empty = MetricStats.of("y", [math.nan])
    assert empty.count == 0 and math.isnan(empty.p50)


def _row(i: int, ok: bool = True, success: bool = True, point: int = 0, **metrics: float) -> dict:
    return {
        "run": i,
        "point": point,
        "replicate": i,
        "status": "ok" if ok else "failed",
        "success": success and ok,
        "params": {"a.x": 0.5 * i, "s.k": point},
        "metrics": metrics if ok else {},
        "error": None if ok else "SolverError: boom",
        "duration_s": 0.1,
    }


def test_summary_counts_failures_as_unsuccessful_and_orders_named_metrics() -> None:
    rows = [
        _row(0, delta_v_m_s=1.0, zz=3.0, fallback_count=0),
        _row(1, success=False, delta_v_m_s=3.0, zz=1.0, fallback_count=2, time_to_dock_s=math.nan),
        _row(2, ok=False),
        _row(3, delta_v_m_s=2.0, zz=2.0, fallback_count=1, time_to_dock_s=12.0),
    ]
    s = summarize_rows(rows, total_runs=6)
    assert (s.completed, s.ok, s.failed, s.successes) == (4, 3, 1, 2)
    assert s.success_rate == 0.5 and s.ci95 == wilson_interval(2, 4)
    assert s.missing == (4, 5)
    assert list(s.metrics) == ["delta_v_m_s", "time_to_dock_s", "fallback_count", "zz"]
    assert s.metrics["delta_v_m_s"].p50 == 2.0
    assert s.metrics["time_to_dock_s"].count == 1 and s.metrics["time_to_dock_s"].nan_count == 1
    assert (s.fallback_total, s.runs_with_fallback) == (3, 2)
    assert s.failures == ((2, "SolverError: boom"),)
    text = s.format()
    assert "2/4" in text and "2 runs missing" in text and "run 2 failed" in text
    # the console table gives the 5th, 50th and 95th percentiles of every metric
    head = next(ln for ln in text.splitlines() if ln.startswith("metric"))
    assert head.split()[2:6] == ["p5", "p50", "p95", "max"]
    dv = next(ln for ln in text.splitlines() if ln.startswith("delta_v_m_s"))
    assert float(dv.split()[2]) == pytest.approx(s.metrics["delta_v_m_s"].p05)
    doc = s.to_dict()
    json.dumps(doc, allow_nan=False)  # strict JSON
    for k in ("total_runs", "completed", "ok", "failed", "successes", "fallback_total"):
        assert type(doc[k]) is int, k  # counts are integers in summary.json
    assert type(doc["metrics"]["delta_v_m_s"]["count"]) is int


def test_csv_tables_are_deterministic_and_complete() -> None:
    """summary.csv: one line per run sorted by index, whatever the row order; floats in
    round-trip repr; stats.csv: success row with the Wilson bounds, then per sweep point."""
    rows = [
        _row(i, point=i % 2, success=i != 1, terminal_position_error_m=0.1 * i) for i in range(6)
    ]
    a = summary_csv_text(rows, ["s.k", "a.x"])
    b = summary_csv_text(list(reversed(rows)), ["s.k", "a.x"])
    assert a == b
    table = list(csv.DictReader(io.StringIO(a)))
    assert [int(r["run"]) for r in table] == list(range(6))
    assert float(table[3]["terminal_position_error_m"]) == 0.1 * 3  # exact round trip
    s = summarize_rows(rows, sweep_keys=("s.k",), n_points=2)
    st = list(csv.DictReader(io.StringIO(stats_csv_text(s, rows))))
    assert st[0]["scope"] == "all" and st[0]["metric"] == "success"
    assert (int(st[0]["count"]), int(st[0]["successes"])) == (6, 5)
    assert float(st[0]["ci95_low"]) == wilson_interval(5, 6)[0]
    scopes = {r["scope"] for r in st}
    assert scopes == {"all", "point 0 (s.k=0)", "point 1 (s.k=1)"}
    p1 = next(r for r in st if r["scope"] == "point 1 (s.k=1)" and r["metric"] == "success")
    assert (int(p1["count"]), int(p1["successes"])) == (3, 2)


def test_progress_printer_lines() -> None:
    buf = io.StringIO()
    pp = ProgressPrinter(10, already_done=4, stream=buf, interval_s=0.0, label="t")
    from guidance.apps.campaign import RunOutcome
    from guidance.apps.campaign.demo import demo_spec

    pp.update(RunOutcome(demo_spec(1).run_params(4), "failed", error="x"), running=2)
    pp.close()
    last = buf.getvalue().splitlines()[-1]
    assert last.startswith("[t] 5/10 (50%) ok 0 failed 1 running 2 |") and "ETA" in last


def test_progress_never_shows_more_runs_running_than_workers() -> None:
    """The executor submits up to 2 x workers runs ahead: those beyond the workers are
    queued, not running."""
    buf = io.StringIO()
    pp = ProgressPrinter(10, stream=buf, interval_s=0.0, label="t")
    pp.workers = 2
    pp.update(None, running=4)
    assert "running 2 queued 2 |" in buf.getvalue().splitlines()[-1]
    pp.update(None, running=1)
    assert "running 1 |" in buf.getvalue().splitlines()[-1]


def test_summarize_campaign_rebuilds_tables(tmp_path: Path) -> None:
    """Tables rebuilt from a folder alone equal those the run wrote."""
    from guidance.apps.campaign import SerialExecutor, run_campaign
    from guidance.apps.campaign.demo import PDRegulationRun, demo_spec

    spec = demo_spec(2, {"controller.kp_scale": [0.25, 1.0]})
    s1 = run_campaign(
        spec, PDRegulationRun(), tmp_path, 2, executor=SerialExecutor(), progress=False, plots=False
    )
    before = (tmp_path / "summary.csv").read_text(), (tmp_path / "stats.csv").read_text()
    (tmp_path / "summary.csv").unlink()
    s2 = summarize_campaign(tmp_path, plots=True)
    assert ((tmp_path / "summary.csv").read_text(), (tmp_path / "stats.csv").read_text()) == before
    assert s2.success_rate == s1.success_rate and s2.points == s1.points
    assert (tmp_path / "plots" / "success_vs_controller.kp_scale.png").stat().st_size > 1000
    assert set(NAMED_METRICS) >= {"delta_v_m_s", "time_to_dock_s", "fallback_count"}
