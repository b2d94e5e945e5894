"""The docking envelope campaign: success over tumble rates up to 0.9 x the physical limit.

Run: ``python benchmarks/bench_envelope.py --runs 200 --out out/envelope [--workers 1]``.
Flies (or resumes, or only reads with ``--runs 0``) the campaign of the shipped
``scenarios/docking_envelope.toml`` (tumble rate uniform in [0.5, 5.37] deg/s about
uniformly random body axes, starts +-10 m per axis; the NMPC on the truth plant) and prints:

- docked runs out of all, with the 95 % Wilson score interval (the lower bound is the
  claim: E. B. Wilson, JASA 22, 1927);
- refusals inside the envelope (runs that raised, and runs whose tumble is within the
  physical limit of its own axis but were refused): must be 0;
- truth keep-out violations (``min_keep_out_margin_m < 0``: the CM inside the keep-out
  sphere outside the corridor, recomputed from the logged truth) and safety aborts;
- success, time to dock and delta-v per tumble-rate bin;
- why the runs that did not dock did not (``not_docked_cause``).

One run takes about 6 s of CPU (18 s of wall time on a loaded 2-core machine, measured
over the 200 runs with the direct approach's 0.1 m/s glide); a figure of 200 runs is about
20 min of CPU with one worker.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from guidance.apps.campaign import run_campaign, wilson_interval
from guidance.apps.campaign.docking_run import docking_campaign
from guidance.apps.campaign.store import read_rows

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "docking_envelope.toml"


def _m(row: dict[str, Any], key: str) -> float:
    v = row["metrics"].get(key)
    if v is None and key == "tumble_rate_deg_s":  # the drawn value (older run rows)
        v = row["params"].get("target.tumble_rate_deg_s")
    return float(v) if isinstance(v, int | float) else math.nan


def report(rows: list[dict[str, Any]]) -> str:
    """The figures of the module docstring for the campaign rows."""
    ok = [r for r in rows if r["status"] == "ok"]
    n, k = len(rows), sum(1 for r in ok if r["success"])
    lo, hi = wilson_interval(k, n) if n else (0.0, 1.0)
    lines = [f"docked {k}/{n} ({100.0 * k / max(n, 1):.1f} %), 95 % Wilson CI "
             f"[{100 * lo:.1f} %, {100 * hi:.1f} %]"]  # fmt: skip
    raised = [r for r in rows if r["status"] != "ok"]
    inside = [r for r in raised if "beyond the docking envelope" in str(r.get("error", ""))]
    lines.append(f"runs that raised: {len(raised)} (refused as beyond the envelope: "
                 f"{len(inside)})")  # fmt: skip
    ko = [r for r in ok if _m(r, "min_keep_out_margin_m") < 0.0]
    aborts = [r for r in ok if r["metrics"].get("termination") == "safety_abort"]
    lines.append(f"truth keep-out violations: {len(ko)} runs (safety aborts: {len(aborts)})")
    limit = min((_m(r, "max_tumble_rate_worst_axis_deg_s") for r in ok), default=math.nan)
    lines.append(f"physical limit (worst axis): {limit:.3g} deg/s")
    rate = np.array([_m(r, "tumble_rate_deg_s") for r in ok])
    if rate.size:
        edges = np.linspace(0.5, 5.37, 6)
        lines.append("tumble [deg/s]   docked    time to dock median [s]   delta-v median [m/s]")
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            sel = [r for r, x in zip(ok, rate, strict=True) if a <= x < b or (b == edges[-1]
                                                                              and x == b)]
            kd = [r for r in sel if r["success"]]
            t = np.nanmedian([_m(r, "time_to_dock_s") for r in kd]) if kd else math.nan
            dv = np.nanmedian([_m(r, "delta_v_m_s") for r in kd]) if kd else math.nan
            lines.append(f"{a:5.2f}-{b:5.2f}      {len(kd):3d}/{len(sel):<3d}   {t:10.0f}"
                         f"                {dv:8.2f}")  # fmt: skip
    for r in ok:
        if not r["success"]:
            lines.append(f"  run {r['run']}: tumble {_m(r, 'tumble_rate_deg_s'):.2f} deg/s "
                         f"(limit of its axis {_m(r, 'max_tumble_rate_deg_s'):.2f}): "
                         f"{r['metrics'].get('not_docked_cause', '')}")  # fmt: skip
    for r in raised:
        lines.append(f"  run {r['run']} raised: {r.get('error', '')}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200, help="runs (0: only read --out)")
    ap.add_argument("--out", type=Path, required=True, help="campaign folder (resumed)")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()
    if args.runs > 0:
        spec, run_fn = docking_campaign(SCENARIO)
        run_campaign(spec, run_fn, args.out, args.runs, workers=args.workers)
    print(report(read_rows(args.out)))


if __name__ == "__main__":
    main()
