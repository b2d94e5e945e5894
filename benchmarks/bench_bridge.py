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
   allocation continuous inside the ODE): errors, singularity measure and wheel speeds of
   both, their gaps.

Prints the bridge's summary lines and the CPU time of each part.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from guidance.apps.bridge import BridgeScenario
from guidance.apps.solve import solve_scenario
from guidance.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def _solve(name: str, folder: str | None, tmp: Path) -> Path:
    if folder is not None:
        return Path(folder)
    out = tmp / name
    if (out / "manifest.json").is_file():
        print(f"[{name}] using the solve folder {out}")
        return out
    t0 = time.process_time()
    oc = solve_scenario(load_scenario(SCENARIOS / f"{name}.toml"), out,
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


if __name__ == "__main__":
    main()
