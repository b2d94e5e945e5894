"""Fault campaign: seeded random faults injected into the closed-loop docking NMPC.

Run: ``python benchmarks/fault_campaign.py [--runs 100] [--out DIR] [--workers 1]
[--t-final S]``. It runs ``arpo campaign scenarios/docking_faults.toml`` (the shipped
docking to a target tumbling at 2.3 deg/s with one fault per run drawn from the run's seed:
kind uniform among dropout, frozen measurement, bias jump, solver failure, deadline miss,
stuck or failed thruster, derated limits; time and size within the ranges of the file's
``[closed_loop.faults]`` table), resumable in ``--out``, then prints the figures of the
fault campaign from the runs' rows:

* non-finite commands sent to the plant, summed over the runs (must be 0);
* keep-out violations on the TRUE trajectory (logged states inside the keep-out sphere
  outside the approach corridor), summed (must be 0);
* how each run ended: docked; or safely held = not docked, ended by the time limit (no
  safety abort) with no keep-out violation; anything else is listed;

and the runs by fault kind. Each run costs about 8 s of CPU on the 2-core reference
machine (NMPC build ~2.5 s, ~230 samples), so 100 runs take ~13 min of CPU with one worker
(774 s measured; 46 min of wall time on the shared, loaded machine); a held run stops
calling the NMPC once the hold takes over.

Measured with the shipped seed (100 runs), before the thruster-health report: keep-out
violations 10, all stuck or failed thrusters (docked 84, held 6, other 10). With the
report and the fault-tolerant hold (``guidance.sim.health``): non-finite commands 0;
keep-out violations 0; docked 85, safely held 15, other 0. By kind: bias 18/18 docked,
deadline miss 17/17, dropout 15/15, frozen 9/9, solver failure 8/8, saturation 18/18
(the NMPC flies the derated bounds), stuck thruster 15/15 held (stuck at 0.13 - 0.95 N or
failed off, from 23 s to 199 s; 7 of them backed out of the keep-out sphere along the
corridor, the other 8 held a point 12 - 48 m out). Smallest keep-out margin on
the truth 0.18 m (the NMPC's corridor entry, before any fault). 2212 s in the worker
(22 s a run) on the shared machine at a load average of about 12. The hold's braking
(a chaser closing too fast to stop outside the sphere) came after that campaign; the 15
stuck-thruster runs re-flown with it: all held, 0 violations, 0 non-finite commands; the
closest call, run 54 (stuck at 50.7 s while closing at about 16 m), keeps 1.23 m out of
the sphere (0.97 m without the braking); 78 s of CPU for the 15 runs.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from collections import Counter
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "docking_faults.toml"


def classify(metrics: dict[str, Any]) -> str:
    """``docked``, ``held`` (safely held: timed out, no keep-out violation) or ``other``."""
    if metrics.get("docked") == 1:
        return "docked"
    violations = metrics.get("keep_out_violations", math.nan)
    if metrics.get("termination") == "timed_out" and violations == 0:
        return "held"
    return "other"


def figures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The campaign's figures (module docstring) from the stored run rows."""
    ok = [r for r in rows if r.get("status") == "ok"]
    m = [r["metrics"] for r in ok]
    outcome = Counter(classify(x) for x in m)
    kinds: Counter[str] = Counter()
    by_kind: dict[str, Counter[str]] = {}
    for x in m:
        for part in str(x.get("fault_kinds", "none")).split():
            kind = part.split(":")[0]
            kinds[kind] += 1
            by_kind.setdefault(kind, Counter())[classify(x)] += 1
    return {
        "runs": len(rows),
        "raised": len(rows) - len(ok),
        "nonfinite_commands": int(sum(int(x.get("nonfinite_commands", 0)) for x in m)),
        "keep_out_violations": int(sum(int(x.get("keep_out_violations", 0)) for x in m)),
        "outcome": dict(outcome),
        "by_kind": {k: dict(v) for k, v in sorted(by_kind.items())},
        "other_runs": [(int(r["run"]), str(r["metrics"].get("termination")),
                        str(r["metrics"].get("fault_kinds")),
                        int(r["metrics"].get("keep_out_violations", 0)))
                       for r in ok if classify(r["metrics"]) == "other"],
        "fallback_steps": int(sum(int(x.get("fallback_count", 0)) for x in m)),
    }


def main(argv: list[str] | None = None) -> int:
    """Run (or resume) the campaign, print its figures; exit 1 if a figure fails."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--out", type=Path, default=None, help="campaign folder (resumable)")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--t-final", type=float, default=None, help="time limit per run [s]")
    args = p.parse_args(argv)
    from guidance.apps.campaign.store import read_rows
    from guidance.apps.cli import main as arpo

    out = args.out or Path(tempfile.mkdtemp(prefix="fault-campaign-"))
    cmd = ["campaign", str(SCENARIO), "--runs", str(args.runs), "--out", str(out),
           "--workers", str(args.workers), "--no-plots", "--no-progress"]
    if args.t_final is not None:
        cmd += ["--t-final", str(args.t_final)]
    code = arpo(cmd)
    if code != 0:
        return code
    f = figures(read_rows(out))
    print(f"[fault campaign] {f['runs']} runs ({f['raised']} raised) in {out}")
    print(f"  non-finite commands sent to the plant: {f['nonfinite_commands']} (must be 0)")
    print(f"  keep-out violations on the truth:      {f['keep_out_violations']} (must be 0)")
    print(f"  outcome: docked {f['outcome'].get('docked', 0)}, safely held "
          f"{f['outcome'].get('held', 0)}, other {f['outcome'].get('other', 0)}")
    for run, term, kinds, ko in f["other_runs"]:
        print(f"    run {run}: {term}, faults {kinds}, keep-out violations {ko}")
    print(f"  fallback steps in all runs: {f['fallback_steps']}")
    for kind, c in f["by_kind"].items():
        print(f"  {kind:<16} {sum(c.values()):3d} runs: " + ", ".join(
            f"{k} {v}" for k, v in sorted(c.items())))
    bad = f["nonfinite_commands"] or f["keep_out_violations"] or f["raised"] or (
        f["outcome"].get("other", 0))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
