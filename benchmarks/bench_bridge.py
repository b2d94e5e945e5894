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
   DIR``, else solved: about 1.5 min of CPU) is flown with Basilisk's
   ``vscmgStateEffector`` carrying the scenario's four units (no rotor offset and
   friction: Basilisk's balanced model), the bridge module running the tracker every 0.1 s
   and the steering law + gimbal servo allocation every 0.01 s, and by the own loop (the
   allocation on the same steps): errors, singularity measure and wheel speeds of both,
   their gaps.
3. **VSCMG, plan within what the steering law delivers.** Through the steering law the
   units deliver less body torque than the OCP's own gimbal motion (section "Inside
   Basilisk" of the user guide), so docking_vscmg is solved again with ``[actuators]
   torque_max_Nm = --plan-torque`` (0.15 N m per axis) and flown with the shipped units.
   ``--plan-fraction F`` instead scales every limit (thrust, body torque, gimbal rate,
   motor torques) by ``F``, as ``arpo track`` plans on a fraction of the limits.

Prints the bridge's summary lines and the CPU time of each part. Measured (loaded 2-core
machine, CPU: about 11 s for part 1, 83 s solve + 83 s flight for part 2, 87 + 96 s for
part 3):

- part 1: worst position error 5.65 cm (bound 33.7 cm), attitude 5.75 mrad; Basilisk and
  the own loop 16 um and 3.4e-10 rad apart;
- part 2: position 5.59 cm (bound 33.3 cm), attitude lost (3.14 rad) in both, 8e-8 m and
  2.0e-5 rad apart, singularity measure >= 0.891 in both, wheel speeds 6e-8 rad/s apart;
- part 3 with ``--plan-fraction 0.8`` (T = 118.1 s): position 5.59 cm, attitude 0.90 rad
  in both (the same reference flown with an ideal torque: 0.80 mrad), 9e-8 m and 2.0e-5
  rad apart, singularity >= 0.471: the steering law does not deliver the plans' body
  torques (user guide, "Inside Basilisk");
- part 3 (default, ``torque_max_Nm = 0.15``; T = 105.6 s, 127 s of CPU to solve): position
  5.59 cm (bound 28.5 cm), attitude 0.70 mrad, gimbal rates below 0.04 rad/s; Basilisk and
  the own loop 8e-8 m and 1.7e-8 rad apart, singularity >= 1.147 in both, wheel speeds
  5e-8 rad/s apart (89 s of CPU for the flight).
"""

from __future__ import annotations

import argparse
import copy
import tempfile
import time
from pathlib import Path

from guidance.apps.bridge import BridgeScenario
from guidance.apps.solve import solve_scenario
from guidance.scenario import load_scenario, read_toml, scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


#: The ``[actuators]`` limits a plan with margin scales (``--plan-fraction``).
_SCALED = ("thrust_max_N", "torque_max_Nm", "gimbal_rate_max_deg_s", "gimbal_torque_max_Nm",
           "wheel_torque_max_Nm")  # fmt: skip


def _solve(name: str, folder: str | None, tmp: Path, fraction: float = 1.0,
           torque_Nm: float | None = None) -> Path:  # fmt: skip
    if folder is not None:
        return Path(folder)
    tag = "" if fraction == 1.0 else f"_{fraction:g}"
    tag += "" if torque_Nm is None else f"_torque_{torque_Nm:g}"
    out = tmp / f"{name}{tag}"
    if (out / "manifest.json").is_file():
        print(f"[{name}] using the solve folder {out}")
        return out
    raw = copy.deepcopy(read_toml(SCENARIOS / f"{name}.toml"))
    for key in _SCALED if fraction != 1.0 else ():
        raw["actuators"][key] = fraction * float(raw["actuators"][key])
    if torque_Nm is not None:
        raw["actuators"]["torque_max_Nm"] = torque_Nm
    t0 = time.process_time()
    oc = solve_scenario(scenario_from_dict(raw, f"{name}.toml"), out,
                        progress=lambda m: None, plots=False)  # fmt: skip
    if not oc.success:
        raise SystemExit(f"{name}: the solve failed: {oc.failure}")
    print(f"[{name}] solved in {time.process_time() - t0:.1f} s of CPU into {out}")
    return out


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
    ap.add_argument("--plan-torque", type=float, default=0.15, metavar="NM",
                    help="part 3: the body-torque bound [N m] the VSCMG plan is solved with")
    ap.add_argument("--plan-fraction", type=float, default=None, metavar="F",
                    help="part 3: scale every limit of the plan by F instead")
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
            units = load_scenario(SCENARIOS / "docking_vscmg.toml").actuators
            if args.plan_fraction is not None:
                plan = _solve("docking_vscmg", None, work, fraction=args.plan_fraction)
                label = f"vscmg, plan on {args.plan_fraction:.0%} of the limits"
            else:
                plan = _solve("docking_vscmg", None, work, torque_Nm=args.plan_torque)
                label = f"vscmg, plan with torque_max_Nm = {args.plan_torque:g}"
            _fly(label, base.with_options(solve_dir=plan, duration_s=args.duration,
                                          attitude_actuator="vscmg", units=units))  # fmt: skip


if __name__ == "__main__":
    main()
