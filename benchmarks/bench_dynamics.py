"""Evaluation cost of the 6-DOF rigid-body dynamics and its Jacobian: SX vs MX vs JIT.

Run: ``python benchmarks/bench_dynamics.py [--repeat N] [--no-jit]``. Prints one table with
the median time per call and the ratio to the SX Function. The model is the thesis-form
quaternion chaser (thesis eqs. 1-6) under full-body gravity (point mass + J2 + gravity-
gradient moment by automatic differentiation), i.e. what the docking OCP evaluates.
JIT compiles the SX Function with the system C compiler (casadi ``jit=True``, ``-O3``).
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np
from timing import median_us

from dynamics.gravity import GravityModel
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=4000, help="calls per variant")
    ap.add_argument("--no-jit", action="store_true", help="skip the JIT variant")
    args = ap.parse_args()

    model = RigidBody6DOF(
        RigidBodyParams(150.0, np.diag([12.0, 15.0, 18.0]), "chaser"),
        gravity=GravityModel.FULL_BODY_J2,
    )
    rng = np.random.default_rng(0)
    q = rng.normal(size=4)
    x = np.concatenate(
        [[7.0e6, 1e3, -2e3], q / np.linalg.norm(q), [10, 7500, 3], [0.01, -0.02, 0.03]]
    )
    u, p = rng.normal(size=6), np.zeros(model.np)

    def jac_of(f: ca.Function) -> ca.Function:
        xs = ca.SX.sym("x", model.nx) if f.is_a("SXFunction") else ca.MX.sym("x", model.nx)
        us = type(xs).sym("u", model.nu)
        ps = type(xs).sym("p", model.np)
        xdot = f(xs, us, ps)
        J = ca.jacobian(xdot, ca.vertcat(xs, us))
        return ca.Function("ode_jac", [xs, us, ps], [xdot, J], ["x", "u", "p"], ["xdot", "J"])

    variants: dict[str, tuple[ca.Function, ca.Function]] = {}
    f_sx = model.ode("SX")
    variants["SX"] = (f_sx, jac_of(f_sx))
    f_mx = model.ode("MX")
    variants["MX"] = (f_mx, jac_of(f_mx))
    build_s = float("nan")
    if not args.no_jit:
        opts = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O3"]}}
        t0 = time.perf_counter()
        j_sx = variants["SX"][1]
        f_jit = ca.Function(
            "ode_jit",
            [f_sx.sx_in(i) for i in range(3)],
            f_sx.call([f_sx.sx_in(i) for i in range(3)]),
            ["x", "u", "p"],
            ["xdot"],
            opts,
        )
        j_jit = ca.Function(
            "jac_jit",
            [j_sx.sx_in(i) for i in range(3)],
            j_sx.call([j_sx.sx_in(i) for i in range(3)]),
            ["x", "u", "p"],
            ["xdot", "J"],
            opts,
        )
        f_jit(x, u, p)
        j_jit(x, u, p)
        build_s = time.perf_counter() - t0
        variants["SX + JIT"] = (f_jit, j_jit)

    # Reference values: every variant must agree with SX before it is timed.
    ref_f, ref_J = (np.array(v) for v in variants["SX"][1](x, u, p))
    rows = []
    for name, (f, jac) in variants.items():
        fv, Jv = (np.array(v) for v in jac(x, u, p))
        if not (
            np.allclose(fv, ref_f, rtol=1e-12, atol=1e-12)
            and np.allclose(Jv, ref_J, rtol=1e-10, atol=1e-12)
        ):
            raise SystemExit(f"variant {name} disagrees with SX: benchmark invalid")
        t_f = median_us(lambda f=f: f(x, u, p), args.repeat)
        t_j = median_us(lambda jac=jac: jac(x, u, p), args.repeat)
        rows.append((name, t_f, t_j))

    print(f"6-DOF quaternion chaser, full-body + J2 gravity: nx={model.nx}, nu={model.nu}")
    print(
        f"Jacobian d xdot / d(x, u): {ref_J.shape[0]}x{ref_J.shape[1]}, "
        f"{int(np.count_nonzero(ref_J))} non-zeros; median of {args.repeat} calls"
    )
    print(f"{'variant':<10} {'ode [us]':>10} {'ratio':>7} {'jac [us]':>10} {'ratio':>7}")
    base_f, base_j = rows[0][1], rows[0][2]
    for name, t_f, t_j in rows:
        print(f"{name:<10} {t_f:>10.2f} {t_f / base_f:>7.2f} {t_j:>10.2f} {t_j / base_j:>7.2f}")
    # Batched evaluation amortises the Python call: one map over 1000 states.
    nb = 1000
    X = np.tile(x[:, None], (1, nb))
    U = np.tile(u[:, None], (1, nb))
    P = np.zeros((model.np, nb))
    print(f"batched over {nb} states with Function.map (per state):")
    for name, (_, jac) in variants.items():
        jm = jac.map(nb)
        t = median_us(lambda jm=jm: jm(X, U, P), max(20, args.repeat // 100)) / nb
        print(f"{name:<10} jac {t:>8.3f} us/state")
    if not args.no_jit:
        print(f"JIT build (ode + jac): {build_s:.1f} s")


if __name__ == "__main__":
    main()
