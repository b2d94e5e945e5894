"""The NMPC on the VSCMG chaser model (way a) against the ideal-torque NMPC + steering law
(way b): NMPC step times in the same run, and the docking of the shipped scenario.

Run from the repository root (``PYTHONPATH=.``)::

    python benchmarks/bench_vscmg_nmpc.py [--steps K] [--N N] [--closed-loop] [--t-final S]

1. Step time: both NMPCs (``DockingNmpc`` on the 13-state rigid chaser with ``[F, tau]``,
   ``VscmgDockingNmpc`` on the 25-state VSCMG chaser with ``[F, alpha'', Omega']``), RTI,
   ``N`` intervals of 1 s, built on the controller model of ``scenarios/docking_vscmg.toml``,
   each flown ``K`` samples on its own prediction model from the scenario's start towards
   the hold point, the two interleaved sample by sample (so both see the same load of a
   shared machine); prints the median and p95 of the step (preparation + feedback) and of
   the feedback (the latency), and their ratios.
2. ``--closed-loop``: ``arpo nmpc`` on the shipped scenario both ways on the VSCMG truth
   plant (full Euler-Poincare units, rotor offset, friction): ``model = "vscmg"`` (way a)
   and the default ``"ideal_torque"`` (way b: steering law + gimbal servo on board); prints
   docked, time to dock, delta-v, the smallest singularity measure, the peak wheel speed,
   the peak stored momentum and the controller's step time.

Measured on the shared 2-core machine (load average 8-11 from other jobs, so the absolute
times are high; the step times interleaved, N = 40, 80 samples): ideal torque 43.0 ms median
/ 60.1 ms p95 per step (feedback 12.3 ms), VSCMG 170.0 / 232.9 ms (feedback 46.0 ms): 3.95 x
the median, 3.87 x the p95, 3.74 x the feedback (stage nx 13 -> 25, nu 8 -> 15, rows 2 ->
20); both reach 8.5 m from the target in the 80 samples. Closed loop (the default
``[closed_loop]``, seed of the file): (a) docked at 227 s, delta-v 4.390 m/s, port error
0.74 cm, no fallback, smallest singularity measure 1.071, peak wheel speed 310.4 rad/s, peak
stored momentum 2.59 N m s, controller step 103 / 169 ms (median / p95); (b) docked at 235 s,
4.459 m/s, 0.83 cm, no fallback, 0.966, 300.0 rad/s, 4.73 N m s, 27.8 / 51.6 ms. About
4 min of CPU in all.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from guidance.apps.missions.run import run_closed_loop_scenario
from guidance.apps.solve.vscmg_docking import vscmg_docking_spec
from guidance.control.phases import ApproachPlan, ApproachScheduler
from guidance.plant.vscmg_truth import VscmgTruthPlant
from guidance.scenario import read_toml, scenario_from_dict
from guidance.scenario.closed_loop import closed_loop_config, with_closed_loop_values
from ocp.problems.docking.nmpc import DockingNmpc, NmpcConfig, NmpcMode
from ocp.problems.docking.nmpc_stage import CHASER_SLICE, NX, NX_MODEL, TARGET_SLICE
from ocp.problems.docking.problem import docking_model
from ocp.problems.docking.vscmg_nmpc import VscmgDockingNmpc

SCENARIO = "scenarios/docking_vscmg.toml"


def _fly(nmpc: Any, x: np.ndarray,
         sched: ApproachScheduler) -> Iterator[tuple[float, float, float]]:  # fmt: skip
    """Samples of ``nmpc`` on its own prediction model: yields ``(step, feedback, range)``
    [s, s, m] of each sample after the first (the cold start)."""
    nmpc.reset()
    sched.reset()
    t = 0.0
    while True:
        sched.update(t, x[:NX_MODEL])
        sol = nmpc.step(x, sched.goal(t))
        xc = nmpc.chaser_state(x) if isinstance(nmpc, VscmgDockingNmpc) else x[CHASER_SLICE]
        P = nmpc.prepared_parameters
        lay = nmpc.layout
        xn = np.asarray(nmpc.stages.step(xc, sol.u, lay.node_parameters(P)[0],
                                         P[: lay.n_global]), dtype=float).ravel()  # fmt: skip
        xn[3:7] /= np.linalg.norm(xn[3:7])
        xt = nmpc.predict_target(x[TARGET_SLICE])[1]
        x = np.concatenate([xn[:NX], xt, xn[NX:]])
        if t > 0.0:
            yield sol.solve_time_s, sol.feedback_time_s, float(np.linalg.norm(x[:3]))
        t += nmpc.sample_time_s


def step_times(N: int, steps: int) -> None:
    raw = read_toml(SCENARIO)
    sc = scenario_from_dict(raw, "docking_vscmg.toml")
    spec: Any = sc.spec
    units = sc.actuators
    if units is None:
        raise SystemExit(f"{SCENARIO} has no [actuators] type = \"vscmg\"")
    cfg = closed_loop_config(sc)
    model = docking_model(spec)
    vspec = vscmg_docking_spec(sc, units)
    nc = NmpcConfig(N=N, sample_time_s=1.0, mode=NmpcMode.RTI)
    t0 = time.perf_counter()
    ideal = DockingNmpc(model, spec.actuators, spec.constraints, nc)
    t1 = time.perf_counter()
    vnmpc = VscmgDockingNmpc(model, vspec, nc)
    t2 = time.perf_counter()
    print(f"build: ideal torque {t1 - t0:.1f} s, VSCMG {t2 - t1:.1f} s "
          f"(stage: nx {ideal.stages.nx} / {vnmpc.stages.nx}, nu {ideal.stages.nu} / "
          f"{vnmpc.stages.nu}, rows {ideal.stages.nc} / {vnmpc.stages.nc})")
    cs, ts = spec.chaser_state, spec.target_state
    nu = spec.orbit.true_anomaly_rad
    x0 = np.concatenate([cs.position_lvlh_m, cs.velocity_lvlh_m_s, cs.q_lvlh_wxyz,
                         model.state_rate(cs.q_lvlh_wxyz, cs.omega_body_rad_s, cs.rates_frame, nu),
                         ts.q_lvlh_wxyz,
                         model.state_rate(ts.q_lvlh_wxyz, ts.omega_body_rad_s, ts.rates_frame,
                                          nu)])  # fmt: skip
    unit0 = np.concatenate([units.gimbal0_rad, np.zeros(units.spacecraft.n),
                            units.wheel_speed0_rad_s])  # fmt: skip
    cons = spec.constraints
    plan = ApproachPlan(hold_standoff_m=cfg.nmpc.plan.hold_standoff_m)
    flights = {}
    for name, nm, x in (("ideal torque", ideal, x0), ("VSCMG", vnmpc,
                                                       np.concatenate([x0, unit0]))):
        sched = ApproachScheduler(plan, model, N, 1.0, cons.keep_out,
                                  cons.approach_cone.half_angle_rad)  # fmt: skip
        flights[name] = _fly(nm, x, sched)
    samples: dict[str, list[tuple[float, float, float]]] = {k: [] for k in flights}
    for _ in range(steps):  # interleaved: both see the same machine load
        for name, flight in flights.items():
            samples[name].append(next(flight))
    res = {}
    for name, rows in samples.items():
        a = np.array(rows)
        res[name] = r = {"median": float(np.median(a[:, 0])),
                         "p95": float(np.percentile(a[:, 0], 95)),
                         "fb_median": float(np.median(a[:, 1])),
                         "fb_p95": float(np.percentile(a[:, 1], 95)), "range": float(a[-1, 2])}
        print(f"{name:13s} step median {r['median'] * 1e3:7.2f} ms, p95 {r['p95'] * 1e3:7.2f} ms;"
              f" feedback median {r['fb_median'] * 1e3:6.2f} ms, p95 "
              f"{r['fb_p95'] * 1e3:6.2f} ms; range after {steps} samples {r['range']:.2f} m")
    a, b = res["VSCMG"], res["ideal torque"]
    print(f"ratio VSCMG / ideal torque: step median {a['median'] / b['median']:.2f}, p95 "
          f"{a['p95'] / b['p95']:.2f}; feedback median {a['fb_median'] / b['fb_median']:.2f}")


def closed_loop(t_final: float | None) -> None:
    raw = read_toml(SCENARIO)
    base = scenario_from_dict(raw, "docking_vscmg.toml")
    for name, model in (("(a) NMPC on the VSCMG model", "vscmg"),
                        ("(b) ideal-torque NMPC + steering", "ideal_torque")):
        sc = with_closed_loop_values(base, {"nmpc.model": model})
        t0 = time.perf_counter()
        out = run_closed_loop_scenario(sc, None, "nmpc", progress=False, t_final_s=t_final,
                                       compare_optimal=False)  # fmt: skip
        m = out.metrics()
        plant = out.plant
        print(f"{name}: docked {out.docked} ({out.result.reason}); wall "
              f"{time.perf_counter() - t0:.1f} s")
        print(f"  time to dock {m['time_to_dock_s']:.1f} s, delta-v {m['delta_v_m_s']:.3f} m/s,"
              f" port error {m['terminal_position_error_m'] * 100:.2f} cm, fallbacks "
              f"{m['fallback_count']}")
        print(f"  controller step median {m['solve_time_median_s'] * 1e3:.2f} ms, p95 "
              f"{m['solve_time_p95_s'] * 1e3:.2f} ms")
        if isinstance(plant, VscmgTruthPlant):
            print(f"  min singularity measure {plant.singularity_min:.4f}, peak wheel speed "
                  f"{plant.wheel_speed_peak:.2f} rad/s, peak stored momentum "
                  f"{plant.stored_momentum_max:.3f} N m s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=60, help="samples per NMPC (step times)")
    ap.add_argument("--N", type=int, default=40, help="horizon intervals (step times)")
    ap.add_argument("--closed-loop", action="store_true", help="dock both ways on the truth")
    ap.add_argument("--t-final", type=float, default=None, help="closed loop time limit [s]")
    args = ap.parse_args()
    step_times(args.N, args.steps)
    if args.closed_loop:
        closed_loop(args.t_final)


if __name__ == "__main__":
    main()
