"""Re-fly runs of the envelope campaign (``scenarios/docking_envelope.toml``) one by one, each
with its own draws and seed, and print what each did: docked, time to dock, delta-v, truth
keep-out violations and the smallest keep-out margin, why it did not dock, CPU time.

The campaign's marginal runs (5.0-5.3 deg/s, 0.84-0.88 of the axis' limit) take 5-20 s of
CPU each; a closed loop that long does not fit the test budget, so the corridor guard's
check on them (run 141 must not violate the keep-out rule, run 82 and the fastest runs
must still dock) is this script::

    PYTHONPATH=. python benchmarks/refly_envelope_runs.py 141 82 125 83 89 65 199 187 169 25 102
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from guidance.apps.campaign.docking_run import docking_campaign

ENVELOPE = Path(__file__).resolve().parents[1] / "scenarios" / "docking_envelope.toml"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", type=int, nargs="+", help="campaign run indices (0-based)")
    ap.add_argument("--scenario", type=Path, default=ENVELOPE, help="the campaign scenario")
    args = ap.parse_args(argv)
    spec, run = docking_campaign(args.scenario)
    violated = 0
    for i in args.runs:
        t0 = time.process_time()
        res = run(spec.run_params(i))
        m = res.metrics
        violated += int(m.get("keep_out_violations", 0) or 0) > 0
        print(f"run {i:3d}: docked {res.success!s:5s}  time to dock {m.get('time_to_dock_s')} s  "
              f"delta-v {float(m.get('delta_v_m_s', float('nan'))):.2f} m/s  keep-out "
              f"violations {m.get('keep_out_violations')}  min margin "
              f"{float(m.get('min_keep_out_margin_m', float('nan'))):.2f} m  "
              f"cpu {time.process_time() - t0:.1f} s  {m.get('not_docked_cause') or ''}",
              flush=True)  # fmt: skip
    print(f"{violated} of {len(args.runs)} runs violated the truth keep-out rule")
    return 1 if violated else 0


if __name__ == "__main__":
    raise SystemExit(main())
