"""Campaign statistics: success rate with a Wilson interval, metric distributions, tables.

Generic over the numeric metrics the run function returns (booleans count as 0/1), with
the names of :data:`NAMED_METRICS` listed first and plotted. A run that raised counts as
*unsuccessful* in the success rate (it is also counted apart as failed); metric statistics
use the runs that returned (status ``ok``) and skip NaN values (counted as ``nan_count``,
e.g. the time to dock of a run that never docked). Percentiles are numpy's default linear
interpolation (Hyndman & Fan 1996, definition 7).

Wilson score interval (E. B. Wilson, JASA 22, 1927; recommended over the Wald interval by
L. D. Brown, T. T. Cai, A. DasGupta, Statistical Science 16, 2001): for ``k`` successes in
``n`` runs, ``p = k/n`` and ``z = Phi^-1(1 - alpha/2)``::

    (p + z^2/(2n) -+ z sqrt(p(1-p)/n + z^2/(4n^2))) / (1 + z^2/n)

Tables: ``summary.csv`` has one row per finished run sorted by run index (index, sweep
point, replicate, status, success, parameters, metrics, error; deterministic content only,
no timings, so two back ends produce identical files); ``stats.csv`` has one row per
(scope, metric) with count, NaN count, mean, std, min, p05, p50, p95, p99, max, and for the
``success`` rows the number of successes and the 95 % Wilson bounds; scope is ``all`` and,
with a sweep, each sweep point.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from statistics import NormalDist
from typing import Any

import numpy as np

from guidance.io.atomic import atomic_open

__all__ = [
    "NAMED_METRICS",
    "CampaignSummary",
    "MetricStats",
    "PointStats",
    "summarize_rows",
    "summary_csv_text",
    "stats_csv_text",
    "wilson_interval",
]

#: Metrics the summary and the plots know by name: name -> description with unit. Run
#: functions should use these names when they report these quantities.
NAMED_METRICS: dict[str, str] = {
    "delta_v_m_s": "delta-v, integral of |F|/m dt [m/s]",
    "fuel_kg": "propellant used [kg]",
    "time_to_dock_s": "time to dock / converge [s] (NaN if never)",
    "terminal_position_error_m": "terminal position error [m]",
    "terminal_velocity_error_m_s": "terminal velocity error [m/s]",
    "terminal_attitude_error_deg": "terminal attitude error [deg]",
    "terminal_rate_error_deg_s": "terminal angular-rate error [deg/s]",
    "solve_time_mean_s": "mean controller solve time per step [s]",
    "solve_time_median_s": "median controller solve time per step [s]",
    "solve_time_p95_s": "95th percentile of the controller solve time per step [s]",
    "solve_time_max_s": "longest controller solve time [s]",
    "fallback_count": "steps on the fallback controller [-]",
    "optimal_delta_v_m_s": "open-loop minimum-fuel delta-v, same start and docking time [m/s]",
    "delta_v_ratio_to_optimal": "delta-v / open-loop minimum-fuel delta-v (optimality gap) [-]",
    "min_singularity_measure": "VSCMG: smallest singularity measure det(C C^T) of the run [-]",
    "peak_wheel_speed_rpm": "VSCMG: largest wheel speed |Omega_i| of the run [rpm]",
    "peak_stored_momentum_Nms": "VSCMG: largest stored momentum |h| of the run [N m s]",
}

_PERCENTILES = (5.0, 50.0, 95.0, 99.0)


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (module docstring); ``(0, 1)`` if n = 0."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence = {confidence!r} must be in (0, 1)")
    if n < 0 or not 0 <= successes <= max(n, 0):
        raise ValueError(f"need 0 <= successes <= n, got successes = {successes}, n = {n}")
    if n == 0:
        return 0.0, 1.0
    z = NormalDist().inv_cdf(0.5 + confidence / 2.0)
    p = successes / n
    denom = 1.0 + z * z / n
    center = (p + z * z / (2.0 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n)) / denom
    return max(0.0, center - half), min(1.0, center + half)


@dataclass(frozen=True)
class MetricStats:
    """Distribution of one metric over the runs that returned it (NaN skipped)."""

    name: str
    count: int
    nan_count: int
    mean: float
    std: float
    min: float
    p05: float
    p50: float
    p95: float
    p99: float
    max: float

    @classmethod
    def of(cls, name: str, values: Sequence[float]) -> MetricStats:
        """Statistics of ``values`` (std with ``ddof = 1``; NaN where undefined)."""
        a = np.asarray(values, dtype=float)
        finite = a[~np.isnan(a)]
        n = int(finite.size)
        if n == 0:
            nan = math.nan
            return cls(name, 0, int(a.size), nan, nan, nan, nan, nan, nan, nan, nan)
        pct = np.percentile(finite, _PERCENTILES)
        return cls(
            name,
            n,
            int(a.size - n),
            float(np.mean(finite)),
            float(np.std(finite, ddof=1)) if n > 1 else math.nan,
            float(np.min(finite)),
            float(pct[0]),
            float(pct[1]),
            float(pct[2]),
            float(pct[3]),
            float(np.max(finite)),
        )


@dataclass(frozen=True)
class PointStats:
    """Success at one sweep point."""

    point: int
    values: dict[str, Any]
    runs: int
    successes: int
    failed: int
    success_rate: float
    ci95: tuple[float, float]


@dataclass(frozen=True)
class CampaignSummary:
    """What a campaign found (module docstring for the definitions).

    Attributes:
        name: campaign name.
        total_runs: runs requested.
        completed: runs finished (ok or failed).
        missing: indices of requested runs not finished (interrupted campaign).
        ok: runs whose function returned.
        failed: runs whose function raised (or whose worker died).
        successes: runs that returned with ``success = True``.
        success_rate: ``successes / completed`` (NaN if nothing finished).
        ci95: 95 % Wilson interval of the success rate.
        metrics: statistics of each numeric metric, named metrics first.
        points: success per sweep point (one entry without a sweep).
        sweep_keys: the swept keys.
        failures: ``(run, error)`` of the failed runs.
        fallback_total: sum of ``fallback_count`` (None if no run reports it).
        runs_with_fallback: runs with ``fallback_count > 0`` (None if not reported).
        compute_time_s: sum of the runs' wall times in the workers [s].
    """

    name: str
    total_runs: int
    completed: int
    missing: tuple[int, ...]
    ok: int
    failed: int
    successes: int
    success_rate: float
    ci95: tuple[float, float]
    metrics: dict[str, MetricStats] = field(default_factory=dict)
    points: tuple[PointStats, ...] = ()
    sweep_keys: tuple[str, ...] = ()
    failures: tuple[tuple[int, str], ...] = ()
    fallback_total: int | None = None
    runs_with_fallback: int | None = None
    compute_time_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict (NaN as None)."""
        return _nan_to_none(asdict(self))

    def format(self) -> str:
        """A short human-readable report."""
        lo, hi = self.ci95
        lines = [
            f"campaign {self.name!r}: {self.completed}/{self.total_runs} runs finished "
            f"({self.ok} returned, {self.failed} failed)",
            f"success rate {self.success_rate:.1%} ({self.successes}/{self.completed}), "
            f"95% Wilson CI [{lo:.1%}, {hi:.1%}]",
        ]
        if self.missing:
            lines.append(f"{len(self.missing)} runs missing (interrupted): rerun to resume")
        if self.fallback_total is not None:
            lines.append(
                f"fallbacks: {self.fallback_total} steps in {self.runs_with_fallback} runs"
            )
        if self.metrics:
            w = max(len(n) for n in self.metrics)
            lines.append(
                f"{'metric':<{w}}  {'n':>5}  {'p5':>11}  {'p50':>11}  {'p95':>11}  "
                f"{'max':>11}"
            )
            for m in self.metrics.values():
                lines.append(
                    f"{m.name:<{w}}  {m.count:>5}  {m.p05:>11.4g}  {m.p50:>11.4g}  "
                    f"{m.p95:>11.4g}  {m.max:>11.4g}"
                )
        sing, wheel = self.metrics.get("min_singularity_measure"), self.metrics.get(
            "peak_wheel_speed_rpm")
        if sing is not None and wheel is not None and sing.count:
            lines.append(
                f"VSCMG: smallest singularity measure of a run: min {sing.min:.4g}, p5 "
                f"{sing.p05:.4g}, p50 {sing.p50:.4g}; largest wheel speed of a run: p50 "
                f"{wheel.p50:.1f}, p95 {wheel.p95:.1f}, max {wheel.max:.1f} rpm"
            )
        if len(self.points) > 1:
            for ps in self.points:
                vals = ", ".join(f"{k}={v}" for k, v in ps.values.items())
                lines.append(
                    f"point {ps.point} ({vals}): {ps.successes}/{ps.runs} "
                    f"[{ps.ci95[0]:.0%}, {ps.ci95[1]:.0%}]"
                )
        for run, err in self.failures[:5]:
            lines.append(f"run {run} failed: {err}")
        if len(self.failures) > 5:
            lines.append(f"... and {len(self.failures) - 5} more failures (see summary.csv)")
        return "\n".join(lines)

    def write_json(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`to_dict` as JSON (atomically)."""
        import json

        with atomic_open(path) as fh:
            json.dump(self.to_dict(), fh, indent=2, allow_nan=False)
            fh.write("\n")
        return Path(path)


def _nan_to_none(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _nan_to_none(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_nan_to_none(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float | bool) and not isinstance(v, str)


def metric_names(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Numeric metric names present in ``rows``: named ones first, the others sorted."""
    names: set[str] = set()
    for r in rows:
        names.update(k for k, v in r["metrics"].items() if _is_number(v))
    return [n for n in NAMED_METRICS if n in names] + sorted(names - set(NAMED_METRICS))


def _point_values(rows: Sequence[Mapping[str, Any]], sweep_keys: Sequence[str]) -> dict[int, dict]:
    out: dict[int, dict] = {}
    for r in rows:
        out.setdefault(int(r["point"]), {k: r["params"].get(k) for k in sweep_keys})
    return out


def summarize_rows(
    rows: Sequence[Mapping[str, Any]],
    total_runs: int | None = None,
    sweep_keys: Sequence[str] = (),
    name: str = "campaign",
    n_points: int | None = None,
) -> CampaignSummary:
    """Summary of the finished runs' ``rows`` (as stored by the campaign store)."""
    rows = sorted(rows, key=lambda r: int(r["run"]))
    n = len(rows)
    total = n if total_runs is None else int(total_runs)
    done = {int(r["run"]) for r in rows}
    missing = tuple(i for i in range(total) if i not in done)
    ok_rows = [r for r in rows if r["status"] == "ok"]
    k = sum(1 for r in rows if r["success"])
    metrics = {
        m: MetricStats.of(
            m,
            [
                float(r["metrics"][m]) if _is_number(r["metrics"].get(m)) else math.nan
                for r in ok_rows
                if m in r["metrics"]
            ],
        )
        for m in metric_names(ok_rows)
    }
    by_point: dict[int, list[Mapping[str, Any]]] = {}
    for r in rows:
        by_point.setdefault(int(r["point"]), []).append(r)
    pvals = _point_values(rows, sweep_keys)
    points = []
    for pt in range(n_points if n_points is not None else (max(by_point, default=-1) + 1)):
        prs = by_point.get(pt, [])
        kp = sum(1 for r in prs if r["success"])
        points.append(
            PointStats(
                point=pt,
                values=pvals.get(pt, {}),
                runs=len(prs),
                successes=kp,
                failed=sum(1 for r in prs if r["status"] != "ok"),
                success_rate=kp / len(prs) if prs else math.nan,
                ci95=wilson_interval(kp, len(prs)),
            )
        )
    fb = [
        r["metrics"]["fallback_count"]
        for r in ok_rows
        if _is_number(r["metrics"].get("fallback_count"))
    ]
    fb = [x for x in fb if not (isinstance(x, float) and math.isnan(x))]
    return CampaignSummary(
        name=name,
        total_runs=total,
        completed=n,
        missing=missing,
        ok=len(ok_rows),
        failed=n - len(ok_rows),
        successes=k,
        success_rate=k / n if n else math.nan,
        ci95=wilson_interval(k, n),
        metrics=metrics,
        points=tuple(points),
        sweep_keys=tuple(sweep_keys),
        failures=tuple((int(r["run"]), str(r["error"])) for r in rows if r["status"] != "ok"),
        fallback_total=int(sum(fb)) if fb else None,
        runs_with_fallback=sum(1 for x in fb if x > 0) if fb else None,
        compute_time_s=float(sum(float(r.get("duration_s") or 0.0) for r in rows)),
    )


# --------------------------------------------------------------------------- CSV


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)  # shortest round-trip text: identical on every back end
    return str(v)


def summary_csv_text(
    rows: Sequence[Mapping[str, Any]], param_keys: Sequence[str] | None = None
) -> str:
    """``summary.csv`` content: one line per run, sorted by run index (module docstring)."""
    rows = sorted(rows, key=lambda r: int(r["run"]))
    if param_keys is None:
        param_keys = sorted({k for r in rows for k in r["params"]})
    mnames: list[str] = []
    for r in rows:
        mnames.extend(k for k in r["metrics"] if k not in mnames)
    named = [m for m in NAMED_METRICS if m in mnames]
    mnames = named + sorted(set(mnames) - set(named))
    pcols = list(param_keys)
    mcols = [m if m not in pcols else f"metric:{m}" for m in mnames]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["run", "point", "replicate", "status", "success", *pcols, *mcols, "error"])
    for r in rows:
        w.writerow(
            [r["run"], r["point"], r["replicate"], r["status"], _cell(bool(r["success"]))]
            + [_cell(r["params"].get(k)) for k in pcols]
            + [_cell(r["metrics"].get(m)) for m in mnames]
            + [_cell(r.get("error"))]
        )
    return buf.getvalue()


_STATS_COLS = (
    "scope",
    "metric",
    "count",
    "nan_count",
    "successes",
    "mean",
    "std",
    "min",
    "p05",
    "p50",
    "p95",
    "p99",
    "max",
    "ci95_low",
    "ci95_high",
)


def stats_csv_text(summary: CampaignSummary, rows: Sequence[Mapping[str, Any]]) -> str:
    """``stats.csv`` content (module docstring)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(_STATS_COLS)

    def success_row(scope: str, n: int, k: int, ci: tuple[float, float]) -> list[str]:
        rate = k / n if n else math.nan
        return [
            scope,
            "success",
            str(n),
            "0",
            str(k),
            _cell(rate),
            "",
            "",
            "",
            "",
            "",
            "",
            "",
            _cell(ci[0]),
            _cell(ci[1]),
        ]

    def metric_rows(scope: str, stats: Mapping[str, MetricStats]) -> list[list[str]]:
        return [
            [
                scope,
                m.name,
                str(m.count),
                str(m.nan_count),
                "",
                _cell(m.mean),
                _cell(m.std),
                _cell(m.min),
                _cell(m.p05),
                _cell(m.p50),
                _cell(m.p95),
                _cell(m.p99),
                _cell(m.max),
                "",
                "",
            ]
            for m in stats.values()
        ]

    w.writerow(success_row("all", summary.completed, summary.successes, summary.ci95))
    w.writerows(metric_rows("all", summary.metrics))
    if len(summary.points) > 1:
        for ps in summary.points:
            vals = ", ".join(f"{k}={_cell(v)}" for k, v in ps.values.items())
            scope = f"point {ps.point} ({vals})"
            w.writerow(success_row(scope, ps.runs, ps.successes, ps.ci95))
            prs = [r for r in rows if int(r["point"]) == ps.point]
            sub = summarize_rows(prs, sweep_keys=summary.sweep_keys)
            w.writerows(metric_rows(scope, sub.metrics))
    return buf.getvalue()


def write_tables(
    summary: CampaignSummary,
    rows: Sequence[Mapping[str, Any]],
    out_dir: str | os.PathLike[str],
    param_keys: Sequence[str] | None = None,
) -> list[Path]:
    """Write ``summary.csv``, ``stats.csv`` and ``summary.json`` into ``out_dir`` (atomic)."""
    root = Path(out_dir)
    paths = []
    for fname, text in (
        ("summary.csv", summary_csv_text(rows, param_keys)),
        ("stats.csv", stats_csv_text(summary, rows)),
    ):
        with atomic_open(root / fname) as fh:
            fh.write(text)
        paths.append(root / fname)
    paths.append(summary.write_json(root / "summary.json"))
    return paths
