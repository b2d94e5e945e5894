"""Closed loop on the navigation estimate against ideal knowledge: two paired campaigns.

Run: ``python benchmarks/bench_nav_campaign.py --runs 200 --out out/nav_campaign
[--chunk 10] [--workers 1]`` (``--runs 0`` only reads ``--out``).

Flies the shipped ``scenarios/docking_tumbling.toml`` dispersion (tumble rate and axis,
start, true mass properties, model mismatch, sensor noise levels; the NMPC on the truth
plant) twice, on the same seeds, so run ``i`` of both campaigns has the same draws and the
same closed-loop seed:

- ``navigation/``: the scenario as shipped, ``[navigation] mode = "ekf"``: the NMPC flies
  on the multiplicative EKF's estimate from the lidar pose, gyro and star tracker;
- ``ideal/``: ``[navigation] mode = "ideal"``: the NMPC is fed the plant's relative-state
  sensor (truth plus the dispersed ``[closed_loop.sensors]`` noise).

The two are flown in alternating chunks of ``--chunk`` runs (both folders resume), so an
interrupted pair is still two campaigns of (nearly) equal size on the same runs. It prints,
over the runs both campaigns have finished (paired):

- docked runs out of all with the 95 % Wilson score interval (E. B. Wilson, JASA 22,
  1927) for each, and the check that the navigation-on rate is at least the ideal
  campaign's Wilson lower bound minus 2 points;
- the terminal port error (true port-to-port distance at the last sample) of the docked
  runs, side by side: p50, p90, p95, max; and the runs that docked in one only;
- the docked runs' median time to dock and delta-v;
- the runs that did not dock, with ``not_docked_cause``;

and writes ``port_errors.png`` (the two distributions as histograms and empirical CDFs).
A run took about 12 s of CPU (NMPC build from the cache, 200-300 samples).
"""

from __future__ import annotations

import argparse
import copy
import math
from pathlib import Path
from typing import Any

import numpy as np

from guidance.apps.campaign import SerialExecutor, run_campaign, wilson_interval
from guidance.apps.campaign.docking_run import docking_campaign
from guidance.apps.campaign.store import read_rows
from guidance.scenario import read_toml

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "docking_tumbling.toml"
#: Campaign folders under ``--out`` and their ``[navigation] mode``.
MODES = {"navigation": "ekf", "ideal": "ideal"}
#: The navigation-on rate may be below the ideal campaign's Wilson lower bound by this much.
TOLERANCE = 0.02


def campaign_table(mode: str) -> dict[str, Any]:
    """The shipped scenario (with its ``[dispersion]``) with ``[navigation] mode``."""
    raw = copy.deepcopy(read_toml(SCENARIO))
    raw.setdefault("navigation", {})["mode"] = mode
    return raw


def _port_error(row: dict[str, Any]) -> float:
    v = row["metrics"].get("terminal_position_error_m")
    return float(v) if isinstance(v, int | float) else math.nan


def _percentiles(values: list[float]) -> str:
    if not values:
        return "no docked run"
    p = np.percentile(np.asarray(values) * 100.0, [50, 90, 95, 100])
    return "p50 {:.2f}, p90 {:.2f}, p95 {:.2f}, max {:.2f} cm".format(*p)


def paired(out: Path) -> dict[str, dict[int, dict[str, Any]]]:
    """The finished runs of each campaign by run index, restricted to the runs both have."""
    rows = {name: {int(r["run"]): r for r in read_rows(out / name)} if (out / name).is_dir()
            else {} for name in MODES}  # fmt: skip
    common = set.intersection(*(set(r) for r in rows.values()))
    return {name: {i: r[i] for i in sorted(common)} for name, r in rows.items()}


def report(out: Path) -> str:
    """The figures of the module docstring for the campaigns in ``out``."""
    runs = paired(out)
    n = len(runs["navigation"])
    lines = [f"paired runs finished in both campaigns: {n}"]
    rate: dict[str, tuple[int, float, float]] = {}
    for name, rows in runs.items():
        k = sum(1 for r in rows.values() if r["status"] == "ok" and r["success"])
        lo, hi = wilson_interval(k, n) if n else (0.0, 1.0)
        rate[name] = (k, lo, hi)
        errs = [_port_error(r) for r in rows.values() if r["success"]]
        lines.append(f"{name:10s} ({MODES[name]}): docked {k}/{n} ({100.0 * k / max(n, 1):.1f} %), "
                     f"95 % Wilson [{100 * lo:.1f} %, {100 * hi:.1f} %]; terminal port error "
                     f"of the docked runs {_percentiles([e for e in errs if math.isfinite(e)])}")
    if n:
        k_nav, k_id, lo_id = rate["navigation"][0], rate["ideal"][0], rate["ideal"][1]
        ok = k_nav / n >= lo_id - TOLERANCE
        lines.append(f"check: navigation-on rate {100.0 * k_nav / n:.1f} % >= ideal lower bound "
                     f"{100 * lo_id:.1f} % - {100 * TOLERANCE:.0f} points: "
                     f"{'PASS' if ok else 'FAIL'} (ideal {k_id}/{n})")
    nav, ideal = runs["navigation"], runs["ideal"]
    only = {name: [i for i in nav if bool(runs[name][i]["success"])
                   and not bool(runs[other][i]["success"])]
            for name, other in (("navigation", "ideal"), ("ideal", "navigation"))}
    lines.append(f"docked with navigation only: {only['navigation']}; with ideal knowledge "
                 f"only: {only['ideal']}")
    both = [i for i in nav if nav[i]["success"] and ideal[i]["success"]]
    if both:
        d = np.array([_port_error(nav[i]) - _port_error(ideal[i]) for i in both]) * 100.0
        lines.append(f"port error navigation - ideal, same run, both docked ({len(both)}): "
                     f"median {np.nanmedian(d):+.2f} cm, p5 {np.nanpercentile(d, 5):+.2f}, "
                     f"p95 {np.nanpercentile(d, 95):+.2f} cm")
    for name, rows in runs.items():
        docked = [r["metrics"] for r in rows.values() if r["success"]]
        if docked:
            t = np.nanmedian([float(m.get("time_to_dock_s", math.nan)) for m in docked])
            dv = np.nanmedian([float(m.get("delta_v_m_s", math.nan)) for m in docked])
            lines.append(f"{name}: docked runs' time to dock p50 {t:.0f} s, delta-v p50 "
                         f"{dv:.2f} m/s")
    for name, rows in runs.items():
        for i, r in rows.items():
            if not r["success"]:
                cause = r["metrics"].get("not_docked_cause") or r.get("error", "")
                lines.append(f"  {name} run {i}: not docked: {cause}")
    return "\n".join(lines)


def plot(out: Path) -> Path | None:
    """``port_errors.png``: the docked runs' terminal port errors of both campaigns."""
    from matplotlib.figure import Figure

    from guidance.io.atomic import save_figure

    runs = paired(out)
    data = {name: np.array([_port_error(r) for r in rows.values() if r["success"]]) * 100.0
            for name, rows in runs.items()}  # fmt: skip
    if not any(v.size for v in data.values()):
        return None
    fig = Figure(figsize=(9.0, 3.4), layout="constrained")
    ax_h, ax_c = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    top = max(float(np.nanmax(v)) for v in data.values() if v.size)
    bins = np.linspace(0.0, max(top, 1e-3) * 1.05, 25)
    for name, v in data.items():
        label = f"{name} ({MODES[name]}, {v.size} docked)"
        ax_h.hist(v, bins=bins, alpha=0.55, label=label)
        ax_c.step(np.sort(v), np.arange(1, v.size + 1) / max(v.size, 1), where="post",
                  label=label)  # fmt: skip
    ax_h.set_xlabel("terminal port error [cm]")
    ax_h.set_ylabel("runs")
    ax_c.set_xlabel("terminal port error [cm]")
    ax_c.set_ylabel("fraction of the docked runs")
    ax_h.legend(fontsize=8)
    ax_c.grid(alpha=0.3)
    return save_figure(fig, out / "port_errors.png", tight_layout=False)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200, help="runs per campaign (0: only read)")
    ap.add_argument("--out", type=Path, required=True, help="folder of the two campaigns")
    ap.add_argument("--chunk", type=int, default=10, help="runs per campaign between switches")
    args = ap.parse_args()
    if args.runs < 0 or args.chunk < 1:
        ap.error(f"--runs {args.runs} must be >= 0 and --chunk {args.chunk} >= 1")
    if args.runs > 0:
        campaigns = {name: docking_campaign(campaign_table(mode)) for name, mode in MODES.items()}
        executor = SerialExecutor()  # one worker: this process (run it under nice)
        for upto in [*range(args.chunk, args.runs, args.chunk), args.runs]:
            for name, (spec, run_fn) in campaigns.items():
                run_campaign(spec, run_fn, args.out / name, upto, executor=executor,
                             plots=False)  # fmt: skip
                print(report(args.out).splitlines()[0], flush=True)
    print(report(args.out))
    png = plot(args.out)
    if png is not None:
        print(f"wrote {png}")


if __name__ == "__main__":
    main()
