"""Monte-Carlo consistency of the navigation MEKF: NEES and NIS against their chi-square
regions (Bar-Shalom, Li & Kirubarajan 2001, §5.4), the long version of
``tests/guidance/navigation/test_ekf.py::test_monte_carlo_nees_and_nis_are_consistent``.

Run from the repository root::

    PYTHONPATH=. python benchmarks/bench_navigation.py [--runs 500] [--steps 60]
                                                              [--seed 1000]

Prints the run- and time-averaged NIS (6 dof) with its 95 % region, the time-averaged
N-run NEES (18 dof) with the per-step 95 % region, the fraction of steps inside it, and
the worst run.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from dynamics.rigid_body import RigidBodyParams
from guidance.navigation.config import EstimatorSettings, GyroModel
from guidance.navigation.consistency import ConsistencyCase, monte_carlo, nominal_state
from guidance.navigation.models import NavigationModel


def _case() -> ConsistencyCase:
    x = nominal_state()
    return ConsistencyCase(x, np.array([0.5, 1.0, -0.3, 0.01, -0.005, 0.002]),
                           np.array([0.002, -0.001, 0.003]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=500)
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--seed", type=int, default=1000)
    args = ap.parse_args(argv)
    n = float(np.sqrt(3.986004418e14 / (6378137.0 + 400e3) ** 3))
    model = NavigationModel(n, RigidBodyParams(200.0, np.diag([30.0, 35.0, 25.0])),
                            RigidBodyParams(800.0, np.diag([600.0, 800.0, 500.0])), 2)
    settings = EstimatorSettings(accel_psd_m2_s3=1e-6, target_alpha_psd_rad2_s3=1e-8,
                                 chaser_alpha_psd_rad2_s3=1e-8, n_substeps=2)
    gyro = GyroModel(1e-5, 1e-7)
    t0 = time.perf_counter()
    res = monte_carlo(model, settings, gyro, _case(), args.runs, args.steps, args.seed)
    wall = time.perf_counter() - t0
    lo, hi = res.nis_region()
    print(f"{args.runs} runs x {args.steps} steps in {wall:.1f} s "
          f"({1e3 * wall / (args.runs * args.steps):.2f} ms per run-step)")
    print(f"NIS  (6 dof):  mean {res.nis.mean():.3f}   95 % region [{lo:.3f}, {hi:.3f}]")
    lo, hi = res.nees_region()
    per_run = res.nees.mean(axis=1)
    print(f"NEES (18 dof): mean {res.nees.mean():.3f}   per-step 95 % region [{lo:.3f}, "
          f"{hi:.3f}], {100 * res.nees_fraction_inside():.1f} % of the steps inside; "
          f"worst run mean {per_run.max():.1f} (seed {args.seed + int(per_run.argmax())})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
