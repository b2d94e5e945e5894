"""``arpo track`` with a VSCMG chaser: the shipped docking against the ideal-torque plant,
and the shipped VSCMG docking tracked on the VSCMG docking OCP's reference.

Run from the repository root (``PYTHONPATH=.``)::

    python benchmarks/bench_vscmg_track.py [--t-final S] [--only ideal|vscmg|vscmg_plan]

Flies ``scenarios/docking_tumbling.toml`` under ``arpo track`` twice: as shipped (the truth
plant's chaser has an ideal body torque) and with ``[actuators] type = "vscmg"`` (a 4-unit
pyramid of the SMALLSAT units at 2865 rpm, rotor offset 2 mm, gimbal-angle noise 0.01 deg;
``[chaser]`` mass and inertia are the whole vehicle's), where the tracker's body torque is
realised by the steering law and the gimbal servo on the full VSCMG dynamics
(``guidance.plant.vscmg_truth``); both track the same ideal-torque plan
(``[closed_loop.track] reference_ocp = "ideal_torque"``). Then ``vscmg_plan``: the shipped
``scenarios/docking_vscmg.toml`` as ``arpo track`` flies it, its reference planned by the
VSCMG docking OCP on 80 % of the limits and re-simulated through the full model, followed
on the VSCMG truth plant. Prints, for both: docked or not, docking time, final
port errors, the smallest keep-out margin, wall time; for the VSCMG run also the smallest
singularity measure ``m = det(C C^T)`` and the final gimbal angles and wheel speeds.
Takes a few minutes of CPU (the docking OCP is solved for each run). Measured (shared
2-core machine): both dock at t = 117 s with delta-v 3.961 m/s and keep-out margin 0.252 m;
terminal port errors 18.3 / 18.4 mm, axis 0.37 / 0.49 deg, roll 0.084 / 0.095 deg, rate
0.093 / 0.135 deg/s (ideal / VSCMG); the VSCMG run's singularity measure stays >= 0.751
(start 1.185), its gimbals end at (-13.9, 10.3, 2.1, 4.5) deg; wall 58.7 s and 71.4 s.
``--only vscmg_plan`` (measured on the loaded machine, 94 s of CPU, 524 s wall): the VSCMG
plan T = 118.1 s (197 iterations; re-simulated 0.67 mm from the port, smallest singularity
measure 0.867), docked at t = 148 s, port error 4.75 mm, closing speed 0.82 mm/s, axis
0.086 deg, roll 0.71 deg, rate 0.247 deg/s, delta-v 4.146 m/s, keep-out margin 0.329 m;
singularity measure >= 0.807 on the truth, peak stored momentum 5.4 N m s, wheels at
2865 rpm throughout (the steering law stayed in its gimbal mode).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from guidance.apps.missions.run import run_closed_loop_scenario
from guidance.plant.vscmg_truth import VscmgTruthPlant
from guidance.scenario import load_scenario, read_toml, scenario_from_dict

UNITS = {"type": "vscmg", "wheel_speeds_rpm": 2865.0, "wheel_speed_min_rpm": 1000.0,
         "wheel_speed_max_rpm": 5000.0, "gimbal_angle_sigma_deg": 0.01,
         "rotor_offset_m": 0.002, "singularity_floor": 0.3}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, default=None, help="simulated time limit [s]")
    ap.add_argument("--only", choices=("ideal", "vscmg", "vscmg_plan"), default=None,
                    help="fly one of the three runs only")
    args = ap.parse_args()
    raw = read_toml("scenarios/docking_tumbling.toml")
    runs = {"ideal": scenario_from_dict(raw, "docking_tumbling.toml")}
    raw["actuators"].update(UNITS)
    raw["closed_loop"]["track"]["reference_ocp"] = "ideal_torque"
    runs["vscmg"] = scenario_from_dict(raw, "docking_tumbling_vscmg.toml")
    runs["vscmg_plan"] = load_scenario("scenarios/docking_vscmg.toml")
    for name, sc in runs.items():
        if args.only is not None and name != args.only:
            continue
        t0 = time.perf_counter()
        c0 = time.process_time()
        out = run_closed_loop_scenario(sc, None, "track", progress=False, t_final_s=args.t_final)
        m = out.metrics()
        print(f"{name}: docked {out.docked} ({out.result.reason}); wall "
              f"{time.perf_counter() - t0:.1f} s, CPU {time.process_time() - c0:.1f} s")
        for note in out.notes:
            print(f"  note: {note}")
        for key in ("time_to_dock_s", "terminal_position_error_m",
                    "terminal_velocity_error_m_s", "terminal_axis_misalignment_deg",
                    "terminal_roll_error_deg", "terminal_rate_error_deg_s",
                    "min_keep_out_margin_m", "delta_v_m_s", "min_singularity_measure",
                    "peak_wheel_speed_rpm", "min_wheel_speed_rpm", "peak_stored_momentum_Nms"):
            if key in m:
                print(f"  {key} = {m[key]:.4g}")
        plant = out.plant
        if isinstance(plant, VscmgTruthPlant):
            n = plant.units.n
            internal = plant.internal
            print(f"  singularity measure min = {plant.singularity_min:.4g} (start "
                  f"{32 / 27:.4g})")
            print(f"  final gimbal angles [deg] = {np.round(np.degrees(internal[:n]), 2)}")
            rpm = 60.0 / (2.0 * math.pi)
            print(f"  final wheel speeds [rpm] = {np.round(internal[2 * n:] * rpm, 1)}")


if __name__ == "__main__":
    main()
