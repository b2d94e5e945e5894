"""Propellant of the closed-loop docking against the open-loop minimum fuel.

``python benchmarks/bench_propellant.py [--scenario PATH] [--runs R] [--out DIR]``

1. The shipped scenario (same start, tumble, noise seed, mismatch) flown by ``arpo nmpc``
   and ``arpo track`` (its minimum-fuel plan and dead band), each with and without sensor
   noise and mass-property mismatch, and every run's delta-v against the open-loop
   Euclidean minimum-fuel docking from the same start in the achieved docking time
   (``[closed_loop] compare_optimal``; ``guidance.apps.missions.optimal``). The delta-v
   that went into noise rejection is the noisy run's minus the quiet run's.
2. With ``--runs R``: a campaign of the scenario's ``[dispersion]`` (``--mode track``, one
   worker) with the gap computed in every docked run: success rate, and the ratio's p50 /
   p95 (``summary.csv``, ``stats.csv`` in ``--out``). A run costs ~40-70 s of CPU.

Printed, never asserted (tests/guidance/apps/test_missions.py has the fast checks).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from guidance.apps.missions.run import run_closed_loop_scenario
from guidance.scenario import Scenario, load_scenario
from guidance.scenario.closed_loop import with_closed_loop_values

ROOT = Path(__file__).resolve().parents[1]
QUIET = {
    "sensors.position_sigma_m": 0.0, "sensors.velocity_sigma_m_s": 0.0,
    "sensors.attitude_sigma_deg": 0.0, "sensors.rate_sigma_deg_s": 0.0,
    "mismatch.chaser_mass_factor": 1.0, "mismatch.chaser_inertia_factor": [1.0, 1.0, 1.0],
    "mismatch.target_mass_factor": 1.0, "mismatch.target_inertia_factor": [1.0, 1.0, 1.0],
}  # fmt: skip


def _row(scenario: Scenario, mode: str, label: str) -> float:
    t0 = time.perf_counter()
    out = run_closed_loop_scenario(scenario, None, mode, progress=False, compare_optimal=True)
    m = out.metrics()
    opt = m["optimal_delta_v_m_s"]
    print(f"{label:<34} {m['time_to_dock_s']:>8.1f} {m['delta_v_m_s']:>8.3f} "
          f"{opt:>8.3f} {m['delta_v_ratio_to_optimal']:>6.2f} "
          f"{time.perf_counter() - t0:>7.1f}", flush=True)  # fmt: skip
    return float(m["delta_v_m_s"])


def shipped_table(path: Path) -> None:
    """Section 1 of the module docstring."""
    sc = load_scenario(path)
    print(f"{'run':<34} {'T [s]':>8} {'dv':>8} {'dv_opt':>8} {'ratio':>6} {'wall':>7}")
    for mode in ("nmpc", "track"):
        noisy = _row(sc, mode, f"{mode}, noise + mismatch")
        quiet = _row(with_closed_loop_values(sc, QUIET), mode, f"{mode}, no noise, no mismatch")
        print(f"{'':<34} noise rejection: {noisy - quiet:+.3f} m/s")


def campaign(path: Path, runs: int, out: Path) -> None:
    """Section 2 of the module docstring."""
    import tomllib

    from guidance.apps.campaign import run_campaign
    from guidance.apps.campaign.docking_run import docking_campaign

    table = tomllib.loads(path.read_text(encoding="utf-8"))
    table.setdefault("closed_loop", {})["compare_optimal"] = True
    spec, run_fn = docking_campaign(table, "track")
    summary = run_campaign(spec, run_fn, out, runs, workers=1, plots=False)
    ratio = summary.metrics.get("delta_v_ratio_to_optimal")
    print(summary.format())
    if ratio is not None and ratio.count:
        print(f"ratio to the open-loop minimum fuel: p50 {ratio.p50:.3f}, p95 {ratio.p95:.3f} "
              f"over {ratio.count} docked runs; success {summary.successes}/"
              f"{summary.completed}")  # fmt: skip
    else:
        print(f"no docked run (success {summary.successes}/{summary.completed})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "docking_tumbling.toml")
    ap.add_argument("--runs", type=int, default=0, help="campaign runs (0: none)")
    ap.add_argument("--out", type=Path, default=Path("bench-propellant-campaign"))
    args = ap.parse_args()
    shipped_table(args.scenario)
    if args.runs > 0:
        campaign(args.scenario, args.runs, args.out)


if __name__ == "__main__":
    main()
