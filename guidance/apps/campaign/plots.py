"""Campaign plots (matplotlib, Agg, written atomically as PNG).

- ``histograms.png``: histogram of each named metric present (``NAMED_METRICS``; the first
  numeric metrics otherwise), successful and unsuccessful runs stacked;
- ``terminal_errors.png``: terminal position error against terminal attitude error (or
  velocity error), one marker per run, coloured by success;
- ``success_vs_<key>.png``: for each swept key, the success rate at each of its values
  (marginal over the other swept keys) with 95 % Wilson error bars;
- ``envelope.png``: when the runs' tumble rates differ (the ``tumble_rate_deg_s`` metric of
  docking runs), the envelope map: success rate in rate bins (95 % Wilson bars), time to
  dock and delta-v of each run over the tumble rate, with the physical limit (the largest
  dockable tumble about the worst body axis, :mod:`ocp.problems.docking.envelope`) drawn
  as a vertical line;
- ``vscmg.png``: with VSCMG runs (the ``min_singularity_measure`` metric,
  :data:`guidance.apps.missions.vscmg.VSCMG_METRIC_KEYS`), the distributions of each run's
  smallest singularity measure with the floor, of its largest and smallest wheel speed
  with the bounds, and of its largest stored momentum, docked and not docked stacked.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from guidance.apps.campaign.summary import (
    NAMED_METRICS,
    CampaignSummary,
    metric_names,
    wilson_interval,
)
from guidance.io.atomic import save_figure

__all__ = ["plot_campaign"]

_OK = "tab:blue"
_BAD = "tab:red"


def _values(rows: Sequence[Mapping[str, Any]], name: str) -> tuple[np.ndarray, np.ndarray]:
    v, s = [], []
    for r in rows:
        x = r["metrics"].get(name)
        if isinstance(x, int | float) and not (isinstance(x, float) and math.isnan(x)):
            v.append(float(x))
            s.append(bool(r["success"]))
    return np.asarray(v), np.asarray(s, dtype=bool)


def _histograms(rows: Sequence[Mapping[str, Any]], path: Path) -> Path | None:
    names = [m for m in metric_names(rows) if m in NAMED_METRICS] or metric_names(rows)[:6]
    names = [m for m in names if _values(rows, m)[0].size]
    if not names:
        return None
    ncol = min(3, len(names))
    nrow = math.ceil(len(names) / ncol)
    fig = Figure(figsize=(4.2 * ncol, 3.2 * nrow), layout="constrained")
    for j, m in enumerate(names):
        ax = fig.add_subplot(nrow, ncol, j + 1)
        v, s = _values(rows, m)
        bins = np.histogram_bin_edges(v, bins=min(30, max(5, int(np.sqrt(v.size)) + 1)))
        ax.hist(
            [v[s], v[~s]],
            bins=[float(b) for b in bins],
            stacked=True,
            color=[_OK, _BAD],
            label=["success", "no success"],
        )
        ax.set_xlabel(NAMED_METRICS.get(m, m), fontsize=8)
        ax.set_ylabel("runs")
        ax.set_title(m, fontsize=9)
        if j == 0:
            ax.legend(fontsize=7)
    return save_figure(fig, path, tight_layout=False)


def _terminal_scatter(rows: Sequence[Mapping[str, Any]], path: Path) -> Path | None:
    xname = "terminal_position_error_m"
    for yname in ("terminal_attitude_error_deg", "terminal_velocity_error_m_s"):
        pairs = [
            (float(r["metrics"][xname]), float(r["metrics"][yname]), bool(r["success"]))
            for r in rows
            if isinstance(r["metrics"].get(xname), int | float)
            and isinstance(r["metrics"].get(yname), int | float)
        ]
        if pairs:
            break
    else:
        return None
    a = np.asarray([(x, y) for x, y, _ in pairs])
    s = np.asarray([k for _, _, k in pairs], dtype=bool)
    fig = Figure(figsize=(5.5, 4.2), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    ax.scatter(a[s, 0], a[s, 1], s=12, color=_OK, label="success")
    ax.scatter(a[~s, 0], a[~s, 1], s=12, color=_BAD, marker="x", label="no success")
    ax.set_xlabel(NAMED_METRICS[xname])
    ax.set_ylabel(NAMED_METRICS[yname])
    positive = bool(np.all(a > 0))
    if positive and a.size and a.max() / a.min() > 100.0:
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.legend(fontsize=8)
    ax.set_title("terminal errors")
    return save_figure(fig, path, tight_layout=False)


def _success_vs(rows: Sequence[Mapping[str, Any]], key: str, path: Path) -> Path:
    groups: dict[Any, list[bool]] = {}
    for r in rows:
        groups.setdefault(r["params"].get(key), []).append(bool(r["success"]))
    labels = list(groups)
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in labels)
    if numeric:
        labels.sort()
    x = np.asarray(labels, dtype=float) if numeric else np.arange(len(labels), dtype=float)
    n = np.asarray([len(groups[v]) for v in labels])
    k = np.asarray([sum(groups[v]) for v in labels])
    rate = k / n
    ci = np.asarray([wilson_interval(int(ki), int(ni)) for ki, ni in zip(k, n, strict=True)])
    fig = Figure(figsize=(5.5, 4.0), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    ax.errorbar(
        x,
        rate,
        yerr=[rate - ci[:, 0], ci[:, 1] - rate],
        fmt="o-" if numeric else "o",
        capsize=4,
        color=_OK,
    )
    for xi, ri, ni in zip(x, rate, n, strict=True):
        ax.annotate(f"n={ni}", (xi, ri), textcoords="offset points", xytext=(4, 4), fontsize=7)
    if not numeric:
        ax.set_xticks(x, [str(v) for v in labels])
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel(key)
    ax.set_ylabel("success rate (95% Wilson CI)")
    ax.grid(alpha=0.3)
    return save_figure(fig, path, tight_layout=False)


def _envelope_map(rows: Sequence[Mapping[str, Any]], path: Path) -> Path | None:
    rate, ok = _values(rows, "tumble_rate_deg_s")
    if rate.size < 2 or np.ptp(rate) == 0.0:
        return None
    limit, _ = _values(rows, "max_tumble_rate_worst_axis_deg_s")
    fig = Figure(figsize=(13.0, 3.8), layout="constrained")
    ax = fig.add_subplot(1, 3, 1)
    edges = np.linspace(float(rate.min()), float(rate.max()), min(8, rate.size) + 1)
    idx = np.clip(np.digitize(rate, edges) - 1, 0, edges.size - 2)
    for b in range(edges.size - 1):
        sel = idx == b
        n, k = int(sel.sum()), int(ok[sel].sum())
        if n == 0:
            continue
        lo, hi = wilson_interval(k, n)
        x, p = 0.5 * (edges[b] + edges[b + 1]), k / n
        bars = [[max(p - lo, 0.0)], [max(hi - p, 0.0)]]  # rounding: hi may be p - 1e-16
        ax.errorbar([x], [p], yerr=bars, fmt="o", capsize=4, color=_OK)
        ax.annotate(f"{k}/{n}", (x, p), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.scatter(rate, ok.astype(float), s=8, color="0.5", alpha=0.5, label="runs (1 = docked)")
    ax.set_ylim(-0.05, 1.1)
    ax.set_ylabel("success rate (95% Wilson CI)")
    panels: list[tuple[Any, str | None]] = [(ax, None)]
    for j, (name, label) in enumerate((("time_to_dock_s", "time to dock [s]"),
                                       ("delta_v_m_s", "delta-v [m/s]")), start=2):  # fmt: skip
        a = fig.add_subplot(1, 3, j)
        x, y = [], []
        for r in rows:
            v, w = r["metrics"].get("tumble_rate_deg_s"), r["metrics"].get(name)
            if isinstance(v, int | float) and isinstance(w, int | float) and math.isfinite(w):
                x.append(float(v))
                y.append(float(w))
        a.scatter(x, y, s=12, color=_OK)
        a.set_ylabel(label)
        panels.append((a, name))
    for a, _ in panels:
        if limit.size:
            a.axvline(float(np.min(limit)), color=_BAD, ls="--",
                      label=f"physical limit, worst axis ({float(np.min(limit)):.3g} deg/s)")
        a.set_xlabel("tumble rate [deg/s]")
        a.grid(alpha=0.3)
    panels[0][0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"docking envelope: {int(ok.sum())}/{ok.size} docked")
    return save_figure(fig, path, tight_layout=False)


def _stacked_hist(ax: Any, rows: Sequence[Mapping[str, Any]], name: str, color: str,
                  label: str) -> None:  # fmt: skip
    v, s = _values(rows, name)
    bins = np.histogram_bin_edges(v, bins=min(30, max(5, int(np.sqrt(v.size)) + 1)))
    ax.hist([v[s], v[~s]], bins=[float(b) for b in bins], stacked=True,
            color=[color, _BAD], label=[f"{label} (docked)", f"{label} (not docked)"])


def _vscmg_distributions(rows: Sequence[Mapping[str, Any]], path: Path) -> Path | None:
    m, ok = _values(rows, "min_singularity_measure")
    if m.size == 0:
        return None
    fig = Figure(figsize=(13.0, 3.8), layout="constrained")
    ax = fig.add_subplot(1, 3, 1)
    _stacked_hist(ax, rows, "min_singularity_measure", _OK, "runs")
    floor, _ = _values(rows, "singularity_floor")
    if floor.size:
        ax.axvline(float(np.max(floor)), color="0.2", ls="--",
                   label=f"floor {float(np.max(floor)):.3g}")
    ax.set_xlabel("smallest singularity measure det(C C^T) of the run [-]")
    ax = fig.add_subplot(1, 3, 2)
    _stacked_hist(ax, rows, "peak_wheel_speed_rpm", _OK, "largest")
    _stacked_hist(ax, rows, "min_wheel_speed_rpm", "tab:cyan", "smallest")
    for name in ("wheel_speed_max_rpm", "wheel_speed_min_rpm"):
        b, _ = _values(rows, name)
        if b.size:
            ax.axvline(float(np.median(b)), color="0.2", ls="--",
                       label=f"{name.replace('_rpm', '').replace('_', ' ')} "
                             f"{float(np.median(b)):.0f} rpm")
    ax.set_xlabel("wheel speed |Omega_i| extremes of the run [rpm]")
    ax = fig.add_subplot(1, 3, 3)
    _stacked_hist(ax, rows, "peak_stored_momentum_Nms", "tab:green", "runs")
    ax.set_xlabel("largest stored momentum |h| of the run [N m s]")
    for a in fig.axes:
        a.set_ylabel("runs")
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle(f"VSCMG units over the campaign: {int(ok.sum())}/{ok.size} docked")
    return save_figure(fig, path, tight_layout=False)


def plot_campaign(
    summary: CampaignSummary, rows: Sequence[Mapping[str, Any]], out_dir: str | os.PathLike[str]
) -> list[Path]:
    """Write the campaign plots (module docstring) into ``out_dir``; return their paths."""
    root = Path(out_dir)
    ok_rows = [r for r in rows if r["status"] == "ok"]
    out = [
        _histograms(ok_rows, root / "histograms.png"),
        _terminal_scatter(ok_rows, root / "terminal_errors.png"),
        _envelope_map(ok_rows, root / "envelope.png"),
        _vscmg_distributions(ok_rows, root / "vscmg.png"),
    ]
    for key in summary.sweep_keys:
        safe = "".join(c if c.isalnum() or c in "._-" else "_" for c in key)
        out.append(_success_vs(rows, key, root / f"success_vs_{safe}.png"))
    return [p for p in out if p is not None]
