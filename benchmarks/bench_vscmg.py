"""Evaluation cost of the n-VSCMG spacecraft dynamics ``ode(x, u, p)``: SX vs JIT, n = 1, 4, 8.

Run: ``python benchmarks/bench_vscmg.py [--repeat N] [--no-jit]``. Prints one table with the
median time per call of the ODE (single call, and per state when batched with
``Function.map`` over 1000 states) and the ratio to the SX Function, plus the cost of one
steering-law + gimbal-servo evaluation (what the closed loop pays per sample). Models: one
``SMALLSAT_UNIT``, the 54.74° pyramid, and two pyramids 45° apart (``VscmgMode.VSCMG``,
quaternion attitude, equations.md §7). JIT compiles the SX Function with the system C
compiler (casadi ``jit=True``, compiler ``shell``, ``-O3``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from typing import Any

import casadi as ca
import numpy as np
from timing import median_us

from dynamics.vscmg import VscmgSpacecraft, VscmgUnit
from dynamics.vscmg_geometry import SMALLSAT_UNIT, pyramid_array
from guidance.control.steering.gimbal_servo import GimbalRateServo
from guidance.control.steering.vscmg_steering import VscmgSteering

JIT_OPTS: dict[str, Any] = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O3"]}}


def _units(n: int) -> tuple[VscmgUnit, ...]:
    if n == 1:
        return (SMALLSAT_UNIT,)
    pyr = pyramid_array()
    if n == 4:
        return pyr
    c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    turned = tuple(
        dataclasses.replace(u, gimbal_axis=Rz @ u.gimbal_axis, spin_axis0=Rz @ u.spin_axis0)
        for u in pyr
    )
    return pyr + turned


Row = tuple[int, int, str, float, float, float]


def _bench(n: int, repeat: int, jit: bool, rng: np.random.Generator, nb: int) -> list[Row]:
    """Rows ``(n, nx, variant, single_us, batched_us_per_state, jit_build_s)``."""
    model = VscmgSpacecraft(50.0, np.diag([10.0, 12.0, 8.0]), _units(n))
    q = rng.normal(size=4)
    x = model.state(
        q_wxyz=q / np.linalg.norm(q),
        omega=rng.normal(scale=0.02, size=3),
        alpha=rng.uniform(-1.0, 1.0, n),
        alpha_dot=rng.normal(scale=0.05, size=n),
        gamma_dot=rng.uniform(80.0, 120.0, n),
    )
    u = rng.normal(scale=0.01, size=model.nu)
    p = np.zeros(model.np)
    f_sx = model.ode
    variants: dict[str, ca.Function] = {"SX": f_sx}
    build_s = float("nan")
    if jit:
        t0 = time.perf_counter()
        ins = [f_sx.sx_in(i) for i in range(3)]
        f_jit = ca.Function("ode_jit", ins, f_sx.call(ins), ["x", "u", "p"], ["xdot"], JIT_OPTS)
        f_jit(x, u, p)
        build_s = time.perf_counter() - t0
        variants["SX + JIT"] = f_jit
    ref = np.array(f_sx(x, u, p))
    X = x[:, None] + rng.normal(scale=1e-3, size=(model.nx, nb))
    U = np.tile(u[:, None], (1, nb))
    P = np.zeros((model.np, nb))
    rows: list[Row] = []
    for name, f in variants.items():
        if not np.allclose(np.array(f(x, u, p)), ref, rtol=1e-12, atol=1e-12):
            raise SystemExit(f"n={n}: variant {name} disagrees with SX: benchmark invalid")
        fm = f.map(nb)

        def single(f: ca.Function = f) -> object:
            return f(x, u, p)

        def batched(fm: ca.Function = fm) -> object:
            return fm(X, U, P)

        t_single = median_us(single, repeat)
        t_batch = median_us(batched, max(20, repeat // 100)) / nb
        rows.append((n, model.nx, name, t_single, t_batch, 0.0 if name == "SX" else build_s))
    steer, servo = VscmgSteering(model), GimbalRateServo(model)
    L = np.array([0.01, -0.02, 0.005])
    ff = np.zeros(n)

    def control() -> None:
        ad, gdd = steer.function(x, p, L)[:2]
        servo.function(x, p, ad, gdd, ff)

    rows.append((n, model.nx, "steer+servo", median_us(control, repeat // 4), math.nan, 0.0))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--repeat", type=int, default=4000, help="calls per variant")
    ap.add_argument("--no-jit", action="store_true", help="skip the JIT variant")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    nb = 1000
    rows = [r for n in (1, 4, 8) for r in _bench(n, args.repeat, not args.no_jit, rng, nb)]

    print("n-VSCMG spacecraft ode(x, u, p) (VscmgMode.VSCMG, quaternion attitude); median "
          f"of {args.repeat} calls, batched = Function.map over {nb} states")
    print(f"{'n':>2} {'nx':>3} {'variant':<12} {'single [us]':>12} {'ratio':>6} "
          f"{'batched [us/state]':>19} {'ratio':>6} {'JIT build [s]':>14}")
    base: dict[int, tuple[float, float]] = {}
    for n, nx, name, ts, tb, bs in rows:
        if name == "SX":
            base[n] = (ts, tb)
        b_s, b_b = base[n]
        if name == "steer+servo":
            print(f"{n:>2} {nx:>3} {name:<12} {ts:>12.2f} {'':>6} {'(SX, 2 calls)':>19}")
            continue
        build = f"{bs:>14.1f}" if name != "SX" else f"{'':>14}"
        print(f"{n:>2} {nx:>3} {name:<12} {ts:>12.2f} {ts / b_s:>6.2f} {tb:>19.3f} "
              f"{tb / b_b:>6.2f} {build}")


if __name__ == "__main__":
    main()
