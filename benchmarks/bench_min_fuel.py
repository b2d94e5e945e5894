"""Minimum-fuel CW transfer sweep: N x thrust bound, through the transfer family.

``python benchmarks/bench_min_fuel.py [--N 40,60,80,100,150,200,300]
[--bounds 0.002,0.005,0.02,0.05,0.2] [--norm euclidean]``

The case of ``tests/ocp/ocp_cases.py`` (n = 0.0011 rad/s, 1.5 km behind to a hold point
100 m behind, T = 2400 s). Each row: convergence, IPOPT iterations summed over the
minimum-energy -> fuel homotopy (and per step), the reported fuel, the fuel recomputed from
the returned controls, and the ratio to the two-impulse delta-v DV2 (the Euclidean lower
bound of every solution, certified by the primer vector in tests/ocp/test_min_fuel.py).
Printed, never asserted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from dynamics.cw import ClohessyWiltshire
from ocp.problems import Discretisation, Horizon, TargetOrbit
from ocp.problems.transfer import TransferObjective, TransferProblem, TransferSpec

N_MEAN_MOTION = 0.0011  # rad/s
MU = 3.986004418e14  # m^3/s^2
X0 = np.array([100.0, -1500.0, 50.0, 0.0, 0.0, 0.0])
XF = np.array([0.0, -100.0, 0.0, 0.0, 0.0, 0.0])
T_TRANSFER = 2400.0


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", default="40,60,80,100,150,200,300")
    ap.add_argument("--bounds", default="0.002,0.005,0.02,0.05,0.2", help="m/s^2 per axis")
    ap.add_argument("--norm", default="euclidean", choices=("euclidean", "per_axis"))
    args = ap.parse_args()
    orbit = TargetOrbit.circular((MU / N_MEAN_MOTION**2) ** (1.0 / 3.0), MU)
    dv2 = ClohessyWiltshire(N_MEAN_MOTION).two_impulse_transfer(X0, XF, T_TRANSFER).total_dv
    print(f"two-impulse DV2 = {dv2:.6f} m/s")
    print("   N  bound   ok  iter  (per step)                 fuel      recomputed  /DV2     ms")
    for N in (int(v) for v in _floats(args.N)):
        for amax in _floats(args.bounds):
            spec = TransferSpec(
                orbit=orbit, x0=X0, xf=XF, horizon=Horizon.fixed(T_TRANSFER),
                objective=TransferObjective.minimum_fuel(args.norm), accel_max_m_s2=amax,
                model="cw", discretisation=Discretisation(N=N, n_substeps=2),
            )  # fmt: skip
            prob = TransferProblem(spec)
            t0 = time.perf_counter()
            hom = prob.solve_fuel_homotopy(allow_failure=True)
            ms = (time.perf_counter() - t0) * 1e3
            r = hom.result
            chk = prob.fuel_check(r)
            steps = "/".join(str(s.iterations) for s in hom.steps)
            print(f"{N:4d} {amax:6.3f} {r.success!s:5} {hom.iterations:5d}  ({steps:24s}) "
                  f"{r.cost:.6f}  {chk.recomputed:.6f}  {r.cost / dv2:.5f} {ms:6.0f}",
                  flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
