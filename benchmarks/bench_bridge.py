"""The Basilisk bridge on the shipped dockings: Basilisk against the toolkit's own loop.

Run from the repository root (``PYTHONPATH=.``; needs Basilisk, the ``validation`` extra)::

    python benchmarks/bench_bridge.py [--docking DIR] [--vscmg DIR] [--duration S]

1. **Ideal torque.** The reference of ``arpo solve scenarios/docking_tumbling.toml``
   (solved into a temporary folder unless ``--docking DIR`` names an existing solve
   folder) is flown with the SE(3) tracker inside Basilisk (``extForceTorque``, point mass
   + J2) with the bridge's shipped settings (``scenarios/basilisk_bridge.toml``: tracker
   every 0.1 s, uncompensated J2) and by the toolkit's own loop (the same tracker on
   ``RigidBody6DOF``, CVODES): the stated bound, both flights' worst errors, their gap.
2. **VSCMG.** The reference of ``arpo solve scenarios/docking_vscmg.toml`` (``--vscmg
   DIR``, else solved: its plan on ``[actuators] plan_limit_fraction = 0.3`` of the units'
   body torque, gimbal rate and motor torques) is flown with Basilisk's
   ``vscmgStateEffector`` carrying the scenario's four units with their TRUE limits (no
   rotor offset and friction: Basilisk's balanced model), the bridge module running the
   tracker every 0.1 s and the steering law + gimbal servo allocation every 0.01 s, and by
   the own loop (the allocation on the same steps): errors, singularity measure and wheel
   speeds of both, their gaps. The plan's largest gimbal rate and body torque at its
   nodes are printed against the true limits.
3. **VSCMG, another share.** docking_vscmg solved again with ``plan_limit_fraction =
   --plan-fraction`` (default 1: the plan on the units' full limits) and flown the same way.

Prints the bridge's summary lines and the CPU time of each part. Measured (loaded 2-core
machine):

- part 1: worst position error 5.65 cm (bound 33.7 cm), attitude 5.75 mrad; Basilisk and
  the own loop 16 um and 3.4e-10 rad apart (11 s of CPU);
- part 2 (the shipped plan, T = 107.4 s, gimbal rates within 30 % of the limit, body
  torque 0.142 N m of 0.5 re-simulated; 400 s of wall time to solve on the loaded
  machine): position 6.02 cm (bound 30.4 cm), attitude 0.30 mrad; Basilisk and the own
  loop 6.2e-8 m and 1.6e-8 rad apart, singularity measure >= 1.179 in both, gimbal angles
  1.1e-8 rad and wheel speeds 1.5e-8 rad/s apart (97 s of CPU for the flight);
- part 3 with the default ``--plan-fraction 1`` (T = 103.6 s, the gimbal rates on their
  0.05 rad/s limit; measured before plan_limit_fraction existed, same allocation):
  position 5.59 cm (bound 33.3 cm), attitude lost (3.14 rad) in both, 8e-8 m and 2.0e-5
  rad apart: the feedback has no authority left; on ``--plan-fraction 0.8`` of every limit
  (thrust included, T = 118.1 s) the attitude was lost too (0.90 rad), and with the body
  torque alone bounded at 0.15 N m (T = 105.6 s) it was tracked to 0.70 mrad.
"""

from __future__ import annotations

import argparse
import copy
import tempfile
import time
from pathlib import Path

import numpy as np

from guidance.apps.bridge import BridgeScenario
from guidance.apps.solve import solve_scenario
from guidance.scenario import read_toml, scenario_from_dict
from ocp.problems.docking.vscmg import VscmgDockingProblem

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def _solve(name: str, folder: str | None, tmp: Path,
           plan_fraction: float | None = None) -> Path:  # fmt: skip
    """The solve folder of scenario ``name`` (solved into ``tmp`` unless ``folder`` is
    given), with ``[actuators] plan_limit_fraction = plan_fraction`` when given (the
    folder's scenario keeps the units' true limits: the bridge flies those)."""
    if folder is not None:
        return Path(folder)
    tag = "" if plan_fraction is None else f"_plan_{plan_fraction:g}"
    out = tmp / f"{name}{tag}"
    if (out / "manifest.json").is_file():
        print(f"[{name}] using the solve folder {out}")
        return out
    raw = copy.deepcopy(read_toml(SCENARIOS / f"{name}.toml"))
    if plan_fraction is not None:
        raw["actuators"]["plan_limit_fraction"] = plan_fraction
    t0 = time.process_time()
    oc = solve_scenario(scenario_from_dict(raw, f"{name}.toml"), out,
                        progress=lambda m: None, plots=False)  # fmt: skip
    if not oc.success or oc.result is None:
        raise SystemExit(f"{name}: the solve failed: {oc.failure}")
    print(f"[{name}] solved in {time.process_time() - t0:.1f} s of CPU into {out}: "
          f"T = {oc.result.T:.4g} s, verified: {'yes' if oc.verified else 'no'}")
    _node_margins(name, oc)
    return out


def _node_margins(name: str, oc: object) -> None:
    """The plan's largest gimbal rate and body torque over its nodes against the units'
    TRUE limits: what it leaves to the tracking feedback."""
    problem = getattr(oc, "problem", None)
    result = getattr(oc, "result", None)
    scenario = getattr(oc, "scenario", None)
    if not isinstance(problem, VscmgDockingProblem) or result is None or scenario is None:
        return
    units = scenario.actuators
    n, nxd = problem.n, problem.model.nx
    rate = float(np.max(np.abs(result.X[:, nxd + n : nxd + 2 * n])))
    torque = float(np.max(np.abs(problem.body_torque(result.X[:-1], result.U))))
    tau_max = float(np.max(scenario.spec.actuators.torque_max_Nm))
    gr = units.gimbal_rate_max_rad_s
    print(f"[{name}] plan nodes: gimbal rate <= {rate:.4g} rad/s of {gr:.4g} "
          f"({rate / gr:.0%}), body torque <= {torque:.4g} N m of {tau_max:g} "
          f"({torque / tau_max:.0%})")


def _fly(label: str, scen: BridgeScenario) -> None:
    t0 = time.process_time()
    res = scen.run()
    print(f"[{label}] flown in {time.process_time() - t0:.1f} s of CPU "
          f"(Basilisk and the own loop, {res.run.t[-1]:.4g} s simulated)")  # fmt: skip
    for line in res.summary():
        print(f"[{label}] {line}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--docking", default=None, metavar="DIR",
                    help="an arpo solve folder of docking_tumbling (default: solve it)")
    ap.add_argument("--vscmg", default=None, metavar="DIR",
                    help="an arpo solve folder of docking_vscmg (default: solve it)")
    ap.add_argument("--duration", type=float, default=None, metavar="S",
                    help="fly only the first S seconds of each reference")
    ap.add_argument("--skip-vscmg", action="store_true", help="only the ideal-torque part")
    ap.add_argument("--work", default=None, metavar="DIR",
                    help="solve into (or reuse the solve folders of) DIR instead of a "
                    "temporary folder")
    ap.add_argument("--plan-fraction", type=float, default=1.0, metavar="F",
                    help="part 3: the VSCMG plan solved with [actuators] plan_limit_fraction "
                    "= F (default 1: on the units' full limits)")
    ap.add_argument("--allocation-step", type=float, default=None, metavar="S",
                    help="Basilisk task step of the VSCMG allocation [s] (default: the "
                    "bridge scenario's 0.01 s)")
    args = ap.parse_args()
    base = BridgeScenario.from_toml(SCENARIOS / "basilisk_bridge.toml")
    if args.allocation_step is not None:
        base = base.with_options(allocation_step_s=args.allocation_step)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.work) if args.work else Path(tmp)
        docking = _solve("docking_tumbling", args.docking, work)
        _fly("ideal", base.with_options(solve_dir=docking, duration_s=args.duration))
        if not args.skip_vscmg:
            vscmg = _solve("docking_vscmg", args.vscmg, work)
            _fly("vscmg", base.with_options(solve_dir=vscmg, duration_s=args.duration,
                                            attitude_actuator="vscmg"))  # fmt: skip
            plan = _solve("docking_vscmg", None, work, plan_fraction=args.plan_fraction)
            label = f"vscmg, plan on {args.plan_fraction:.0%} of the units' limits"
            _fly(label, base.with_options(solve_dir=plan, duration_s=args.duration,
                                          attitude_actuator="vscmg"))  # fmt: skip

if __name__ == "__main__":
    main()
