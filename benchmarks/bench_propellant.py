"""Propellant of the closed-loop docking against the open-loop minimum fuel: the designs.

``python benchmarks/bench_propellant.py [--scenario PATH] [--skip-designs] [--skip-impulse]
[--runs R] [--out DIR]``

1. The designs on the shipped scenario (same start, tumble, noise seed, mismatch), each
   with and without sensor noise and mass-property mismatch: the least-squares RTI NMPC
   (``arpo nmpc``), the SE(3) tracker on the minimum-fuel plan without a dead band, with
   the scenario's dead band, and with low-rate re-planning on top
   (``[closed_loop.track] replan_period_s``, :mod:`guidance.apps.missions.replan`).
   Every run's delta-v is set against the open-loop Euclidean minimum-fuel docking from the
   same start in the achieved docking time (``[closed_loop] compare_optimal``;
   ``guidance.apps.missions.optimal``); the delta-v that went into noise rejection is the
   noisy run's minus the quiet run's (:func:`quiet`: the exact state fed to the
   controller, no mismatch).
2. The thrusters' minimum impulse bit (``[closed_loop.actuators] min_impulse_bit_Ns``) on
   the shipped design: the plant's own drop rule against the controller's rules
   (``[closed_loop.track] impulse_rule`` drop / accumulate, :mod:`guidance.control.impulse`),
   with and without an impulse quantum, noisy and quiet; ``plant`` counts the samples x
   axes whose command the plant's rule had to change.
3. With ``--runs R``: a campaign of the scenario's ``[dispersion]`` (``--mode track``, one
   worker) with the gap computed in every docked run: success rate, and the ratio's p50 /
   p95 (``summary.csv``, ``stats.csv`` in ``--out``; an interrupted campaign resumes
   there).

Printed, never asserted (tests/guidance/apps/test_missions.py and
tests/guidance/apps/test_replan.py have the fast checks).
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path
from typing import Any

import numpy as np

from guidance.apps.missions.run import run_closed_loop_scenario
from guidance.scenario import Scenario, load_scenario, scenario_from_dict
from guidance.scenario.closed_loop import with_closed_loop_values

ROOT = Path(__file__).resolve().parents[1]
QUIET = {
    "sensors.position_sigma_m": 0.0, "sensors.velocity_sigma_m_s": 0.0,
    "sensors.attitude_sigma_deg": 0.0, "sensors.rate_sigma_deg_s": 0.0,
    "mismatch.chaser_mass_factor": 1.0, "mismatch.chaser_inertia_factor": [1.0, 1.0, 1.0],
    "mismatch.target_mass_factor": 1.0, "mismatch.target_inertia_factor": [1.0, 1.0, 1.0],
}  # fmt: skip


#: (label, mode, [closed_loop] values) of section 1.
DESIGNS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("NMPC, least squares (RTI)", "nmpc", {}),
    ("tracker + minimum-fuel plan", "track", {"track.dead_band_N": 0.0}),
    ("  + dead band (scenario's)", "track", {}),
    ("  + re-planning every 40 s", "track", {"track.replan_period_s": 40.0}),
)
#: (label, [closed_loop] values) of section 2 (track mode).
IMPULSE: tuple[tuple[str, dict[str, Any]], ...] = (
    ("bit 0.05 N s, plant drops", {"actuators.min_impulse_bit_Ns": 0.05}),
    ("bit 0.05 N s, controller drops", {"actuators.min_impulse_bit_Ns": 0.05,
                                        "track.impulse_rule": "drop"}),
    ("bit 0.05 N s, controller accumulates", {"actuators.min_impulse_bit_Ns": 0.05,
                                              "track.impulse_rule": "accumulate"}),
    ("bit 0.5 N s, plant drops", {"actuators.min_impulse_bit_Ns": 0.5}),
    ("bit 0.5 N s + quantum 0.1, accumulates", {"actuators.min_impulse_bit_Ns": 0.5,
                                                "track.impulse_rule": "accumulate",
                                                "track.impulse_quantum_Ns": 0.1}),
)
HEADER = (f"{'run':<40} {'T [s]':>7} {'dv':>7} {'dv_opt':>7} {'ratio':>6} {'port':>6} "
          f"{'plant':>6} {'wall':>6}")


def _row(scenario: Scenario, mode: str, label: str) -> float:
    t0 = time.perf_counter()
    out = run_closed_loop_scenario(scenario, None, mode, progress=False, compare_optimal=True)
    m = out.metrics()
    log = out.result.log
    flags = np.asarray(log["min_impulse"], dtype=float)[log.commanded_rows, 0:3] > 0.5
    print(f"{label:<40} {m['time_to_dock_s']:>7.1f} {m['delta_v_m_s']:>7.3f} "
          f"{m['optimal_delta_v_m_s']:>7.3f} {m['delta_v_ratio_to_optimal']:>6.3f} "
          f"{m['terminal_position_error_m'] * 100:>5.2f}c {int(flags.sum()):>6d} "
          f"{time.perf_counter() - t0:>6.1f}", flush=True)  # fmt: skip
    for note in out.notes:
        if note.startswith(("re-planning", "impulse rule")):
            print(f"{'':<4}{note}", flush=True)
    return float(m["delta_v_m_s"])


def quiet(scenario: Scenario) -> Scenario:
    """``scenario`` without noise and mismatch: the controller fed the exact relative state
    (``[navigation] mode = "ideal"`` with zero ``[closed_loop.sensors]`` noise: under the
    EKF the navigation sensors would still be noisy) and the true mass properties."""
    raw = copy.deepcopy(scenario.raw)
    if "navigation" in raw:
        raw["navigation"]["mode"] = "ideal"
    return with_closed_loop_values(scenario_from_dict(raw, scenario.source), QUIET)


def _pair(sc: Scenario, mode: str, label: str, values: dict[str, Any]) -> None:
    noisy = _row(with_closed_loop_values(sc, values), mode, f"{label}, noise")
    quiet_ = _row(with_closed_loop_values(quiet(sc), values), mode, f"{label}, quiet")
    print(f"{'':<4}noise rejection: {noisy - quiet_:+.3f} m/s", flush=True)


def designs_table(path: Path) -> None:
    """Section 1 of the module docstring."""
    sc = load_scenario(path)
    print(HEADER)
    for label, mode, values in DESIGNS:
        _pair(sc, mode, label, values)


def impulse_table(path: Path) -> None:
    """Section 2 of the module docstring."""
    sc = load_scenario(path)
    print(HEADER)
    for label, values in IMPULSE:
        _pair(sc, "track", label, values)


def campaign(path: Path, runs: int, out: Path) -> None:
    """Section 3 of the module docstring."""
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
    ap.add_argument("--skip-designs", action="store_true", help="no section 1")
    ap.add_argument("--skip-impulse", action="store_true", help="no section 2")
    ap.add_argument("--runs", type=int, default=0, help="campaign runs (0: none)")
    ap.add_argument("--out", type=Path, default=Path("bench-propellant-campaign"))
    args = ap.parse_args()
    if not args.skip_designs:
        designs_table(args.scenario)
    if not args.skip_impulse:
        impulse_table(args.scenario)
    if args.runs > 0:
        campaign(args.scenario, args.runs, args.out)


if __name__ == "__main__":
    main()
