"""The VSCMG docking OCP against the ideal-torque one: minimum times and their gap.

Run from the repository root (``PYTHONPATH=.``)::

    python benchmarks/bench_vscmg_docking.py [SCENARIO]

Solves the docking of ``SCENARIO`` (default ``scenarios/docking_vscmg.toml``, a docking
with ``[actuators] type = "vscmg"``) twice on the same grid: with the VSCMG chaser
(:class:`ocp.problems.VscmgDockingProblem`: gimbal angles, gimbal rates and wheel speeds as
states, the units' equivalent body torque bounded by ``torque_max_Nm``) and with the ideal
body torque of the same bound (:class:`ocp.problems.DockingProblem`). The ideal problem is
a relaxation of the VSCMG one, so its minimum time is a lower bound: prints both times, the
gap, the CVODES verification of the VSCMG optimum through the full Euler-Poincare model
(the docking margins and the VSCMG margins against the true limits) and the CPU times.
Takes a few minutes of CPU (interpreted stages; less once the compiled stages are cached).
Measured on the shipped scenario (N = 30, 3 RK4 substeps; shared 2-core machine): VSCMG
103.573 s against ideal torque 101.048 s, gap +2.50 % (2.52 s); CPU 8.1 s ideal, 84.9 s
VSCMG (194 IPOPT iterations); CVODES through the full model: terminal position error
1.87 mm, body-torque margin +0.0152 N m, motor-torque margins 0.128 (gimbal) / 0.0059
(wheel) N m, singularity measure >= 0.85 (floor 0.3), stored momentum 6.9 N m s below its
12 N m s bound, gimbal rates on their 0.05 rad/s limit (margin -1e-10 rad/s).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from guidance.apps.solve.vscmg_docking import vscmg_docking_spec
from guidance.scenario import load_scenario
from ocp.problems import DockingProblem, VscmgDockingProblem

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios" / "docking_vscmg.toml"))
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    if sc.actuators is None:
        raise SystemExit(f"{args.scenario}: [actuators] type is not 'vscmg'")
    t0 = time.process_time()
    ideal = DockingProblem(sc.spec).solve()  # type: ignore[arg-type]
    t_ideal = time.process_time() - t0
    t0 = time.process_time()
    prob = VscmgDockingProblem(vscmg_docking_spec(sc, sc.actuators), sc.solver)
    res = prob.solve()
    t_vscmg = time.process_time() - t0
    v = prob.verify(res, per_interval=sc.verification.per_interval)
    m = prob.unit_margins(v, res)
    print(f"minimum time: VSCMG {res.T:.4f} s, ideal torque {ideal.T:.4f} s, "
          f"gap {res.T / ideal.T - 1.0:+.2%} ({res.T - ideal.T:.3f} s)")
    print(f"CPU: ideal {t_ideal:.1f} s, VSCMG {t_vscmg:.1f} s "
          f"({sum(r.iterations for r in prob.last_stages)} IPOPT iterations)")
    print("docking margins (CVODES, full model):", v.summary())
    print("VSCMG margins:", m.summary())


if __name__ == "__main__":
    main()
