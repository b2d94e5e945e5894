"""ASSET (``asset-asrl``, PSIOPT): minimum-time docking to an uncontrolled tumbling target.

The problem of Michael, Chudej, Gerdts & Pannek, "Optimal rendezvous path planning to an
uncontrolled tumbling target", IFAC ACA 2013, in the form of ASSET's example
``examples/OptimalDocking.py`` (quaternions body -> LVLH, thrust in the chaser's body frame):

* chaser translation: Clohessy-Wiltshire in the target's LVLH frame (``x`` radial, ``y``
  along-track, ``z`` orbit normal) about a circular orbit of radius 7071 km,
  ``r'' = CW(r, r') + R(q) F / m``, ``m = 100 kg``;
* chaser attitude: ``q' = q (x) (0, w) / 2``, ``J w' = (J w) x w + tau``; the target's
  attitude ``p``, ``phi`` the same equations without torque; both ``J = diag(1000, 2000,
  1000) kg m^2``, propagated as if the LVLH frame did not rotate (as in ASSET's example);
* controls: body-frame thrust ``|F_i| <= 0.1 N`` and torque ``|tau_i| <= 1 N m`` per axis;
* keep-out: ``|r| >= 2 m`` on the whole path;
* terminal set (6 equalities, the paper's): the chaser's docking port ``r + R(q) d``
  coincides with the target's ``R(p) d`` and moves with it,
  ``r' + (R(q) w) x (R(q) d) = (R(p) phi) x (R(p) d)``, ``d = (0, 1.01, 0) m`` in both body
  frames; nothing else (the ports end up facing each other because of the keep-out);
* objective: minimum final time ``t_f``.

ASSET solves it with its LGL3 collocation (third-order Legendre-Gauss-Lobatto, i.e.
compressed Hermite-Simpson: a cubic per segment, states at the segment ends, the defect at
the mid-point) on 384 segments, block-constant controls (one per segment),
PSIOPT's default tolerances (KKT, equality, inequality and barrier tolerance 1e-6 in its
nondimensional units ``L* = 10 m``, ``T* = 30 s``, ``M* = 10 kg``) and bound fraction
0.995, from the trajectory integrated (ASSET's adaptive integrator; the example's form 1
uses its fixed step) with a constant control for 200 s. Two forms, as in
the example: ``form=1`` keeps the target in the state (20 states, the paper's), ``form=2``
removes it and interpolates its precomputed motion in the terminal condition (13 states,
``t_f <= 600 s``).

This module only needs numpy and ``asset_asrl``: the benchmark runs it in a child process
(``python benchmarks/peers/asset_peer.py --form 1 --threads 1 --out run.npz``) to measure
its peak memory apart from CasADi's. ASSET's own code is not copied here: the model is
written again from the data above with ASSET's public vector-function API.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

Arr = NDArray[np.float64]

INSTALL_HINT = "pip install asset-asrl  (or pip install -e '.[bench]')"


def available() -> str | None:
    """``None`` if ``asset_asrl`` imports, else why not and how to install it."""
    try:
        import asset_asrl  # noqa: F401
    except ImportError as exc:
        return f"ASSET is not installed ({exc}); {INSTALL_HINT}"
    return None


@dataclass(frozen=True)
class TumblingDockingCase:
    """The problem data (module docstring), SI units; quaternions scalar first ``(w, x, y, z)``.

    Attributes:
        orbit_radius_m, mu_m3s2: circular target orbit (mean motion ``sqrt(mu / a^3)``).
        chaser_mass_kg: chaser mass.
        chaser_inertia_kgm2, target_inertia_kgm2: principal moments (body frames).
        thrust_max_N: bound on each body-frame thrust component.
        torque_max_Nm: bound on each body-frame torque component.
        keep_out_radius_m: ``|r| >= keep_out_radius_m`` on the path.
        port_body_m: docking-port position in each body frame (the same for both).
        r0_m, v0_m_s: chaser LVLH position and velocity at ``t = 0``.
        q0_wxyz, w0_rad_s: chaser attitude (body -> LVLH) and body rate at ``t = 0``.
        target_q0_wxyz, target_w0_rad_s: the target's, at ``t = 0``.
        guess_control: constant ``(F [N], tau [N m])`` integrated for the initial guess.
        guess_horizon_s: length of that guess.
        horizon_max_s: upper bound on ``t_f`` (ASSET's form 2).
        segments: ASSET's number of LGL3 segments.
        length_unit_m, time_unit_s, mass_unit_kg: ASSET's nondimensional units.
    """

    orbit_radius_m: float = 7.071e6
    mu_m3s2: float = 3.986e14
    chaser_mass_kg: float = 100.0
    chaser_inertia_kgm2: tuple[float, float, float] = (1000.0, 2000.0, 1000.0)
    target_inertia_kgm2: tuple[float, float, float] = (1000.0, 2000.0, 1000.0)
    thrust_max_N: float = 0.1
    torque_max_Nm: float = 1.0
    keep_out_radius_m: float = 2.0
    port_body_m: tuple[float, float, float] = (0.0, 1.01, 0.0)
    r0_m: tuple[float, float, float] = (0.0, -10.0, 0.0)
    v0_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    q0_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    w0_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    target_q0_wxyz: tuple[float, float, float, float] = (math.sqrt(1.0 - 0.05**2), 0.05, 0.0, 0.0)
    target_w0_rad_s: tuple[float, float, float] = (0.0, 0.0349, 0.017453)
    guess_control: tuple[float, ...] = (-0.1, 0.1, 0.0, 0.0, 0.0, -0.25)
    guess_horizon_s: float = 200.0
    horizon_max_s: float = 600.0
    segments: int = 384
    length_unit_m: float = 10.0
    time_unit_s: float = 30.0
    mass_unit_kg: float = 10.0

    @property
    def mean_motion(self) -> float:
        """Mean motion of the target orbit [rad/s]."""
        return math.sqrt(self.mu_m3s2 / self.orbit_radius_m**3)

    @property
    def units(self) -> dict[str, float]:
        """ASSET's units: ``L`` [m], ``T`` [s], ``V`` [m/s], ``F`` [N], ``tau`` [N m],
        ``J`` [kg m^2], ``mu`` [m^3/s^2] (the toolkit's scaling uses the same)."""
        L, T, M = self.length_unit_m, self.time_unit_s, self.mass_unit_kg
        return {"L": L, "T": T, "V": L / T, "F": M * L / T**2, "tau": M * L**2 / T**2,
                "J": M * L**2, "mu": L**3 / T**2}  # fmt: skip

    @property
    def x0(self) -> Arr:
        """Initial state ``[r, v, q_wxyz, w, p_wxyz, phi]`` (20), the paper's order."""
        return np.concatenate(
            [self.r0_m, self.v0_m_s, self.q0_wxyz, self.w0_rad_s, self.target_q0_wxyz,
             self.target_w0_rad_s]
        )  # fmt: skip


# ------------------------------------------------------------------------- ASSET model
# Index maps between our state order (quaternions scalar first) and ASSET's (scalar last).
_CHASER_ASSET = [0, 1, 2, 3, 4, 5, 7, 8, 9, 6, 10, 11, 12]  # ASSET[i] = ours[_CHASER_ASSET[i]]
_TARGET_ASSET = [14, 15, 16, 13, 17, 18, 19]


def _to_asset(case: TumblingDockingCase, x: Arr, form: int) -> Arr:
    """Our SI state (20) -> ASSET's nondimensional state (20 or 13), scalar-last quaternions."""
    u = case.units
    scale = np.array([u["L"]] * 3 + [u["V"]] * 3 + [1.0] * 4 + [1 / u["T"]] * 3)
    chaser = x[_CHASER_ASSET] / scale
    if form == 2:
        return chaser
    target = x[_TARGET_ASSET] / np.array([1.0] * 4 + [1 / u["T"]] * 3)
    return np.concatenate([chaser, target])


def _from_asset(case: TumblingDockingCase, traj: Arr, form: int) -> tuple[Arr, Arr, Arr]:
    """ASSET's trajectory rows ``[x, t, u]`` -> ``(t [s], X (n, 13 or 20), U (n, 6))`` in SI."""
    u = case.units
    nx = 13 if form == 2 else 20
    t = traj[:, nx] * u["T"]
    a = traj[:, :nx]
    chaser = np.column_stack(
        [a[:, 0:3] * u["L"], a[:, 3:6] * u["V"], a[:, 9:10], a[:, 6:9], a[:, 10:13] / u["T"]]
    )
    X = chaser
    if form == 1:
        X = np.column_stack([chaser, a[:, 16:17], a[:, 13:16], a[:, 17:20] / u["T"]])
    U = np.column_stack([traj[:, nx + 1 : nx + 4] * u["F"], traj[:, nx + 4 : nx + 7] * u["tau"]])
    return t, X, U


def _build_phase(case: TumblingDockingCase, form: int) -> Any:
    """The ASSET phase of the case (module docstring); nothing is solved yet."""
    import asset_asrl as ast

    vf = ast.VectorFunctions
    oc = ast.OptimalControl
    u = case.units
    n = math.sqrt(case.mu_m3s2 / u["mu"] / (case.orbit_radius_m / u["L"]) ** 3)
    m = case.chaser_mass_kg / case.mass_unit_kg
    Jc = np.array(case.chaser_inertia_kgm2) / u["J"]
    Jt = np.array(case.target_inertia_kgm2) / u["J"]
    Fmax = case.thrust_max_N / u["F"]
    Tmax = case.torque_max_Nm / u["tau"]
    d = np.array(case.port_body_m) / u["L"]
    nx_chaser = 13

    def chaser_rates(X: Any, U: Any) -> list[Any]:
        r, v = X.head3(), X.segment3(3)
        q, w = X.segment(6, 4).normalized(), X.segment3(10)
        F, tau = U.head3(), U.tail3()
        cw = vf.stack([2 * n * v[1] + 3 * n**2 * r[0], -2 * n * v[0], -(n**2) * r[2]])
        return [
            v,
            cw + vf.quatRotate(q, F) / m,
            vf.quatProduct(q, w.padded_lower(1)) / 2.0,
            ((w.cwiseProduct(Jc)).cross(w) + tau).cwiseQuotient(Jc),
        ]

    def target_rates(P: Any) -> list[Any]:
        p, phi = P.head(4).normalized(), P.segment3(4)
        return [
            vf.quatProduct(p, phi.padded_lower(1)) / 2.0,
            ((phi.cwiseProduct(Jt)).cross(phi)).cwiseQuotient(Jt),
        ]

    class Docking(oc.ODEBase):  # type: ignore[misc]
        def __init__(self, nx: int) -> None:
            args = oc.ODEArguments(nx, 6)
            X, U = args.XVec(), args.UVec()
            rates = chaser_rates(X, U)
            if nx == 20:
                rates += target_rates(X.segment(13, 7))
            super().__init__(vf.stack(rates), nx, 6)

    class TorqueFree(oc.ODEBase):  # type: ignore[misc]
        def __init__(self) -> None:
            args = oc.ODEArguments(7, 0)
            super().__init__(vf.stack(target_rates(args.XVec())), 7, 0)

    def ports_match(state: Any) -> Any:
        """The 6 terminal residuals of ``[r, v, q, w, p, phi]`` (ASSET order, 20)."""
        r, v, q, w, p, phi = state.tolist([(0, 3), (3, 3), (6, 4), (10, 3), (13, 4), (17, 3)])
        q, p = q.normalized(), p.normalized()
        dq, dp = vf.quatRotate(q, d), vf.quatRotate(p, d)
        vq = vf.quatRotate(q, w).cross(dq)
        vp = vf.quatRotate(p, phi).cross(dp)
        return vf.stack([r + dq - dp, v + vq - vp])

    x0 = _to_asset(case, case.x0, form)
    nx = 20 if form == 1 else nx_chaser
    ode = Docking(nx)
    ug = np.array(case.guess_control) / np.array([u["F"]] * 3 + [u["tau"]] * 3)
    integ = ode.integrator(0.01)
    integ.Adaptive = True
    guess = integ.integrate_dense(np.concatenate([x0, [0.0], ug]), case.guess_horizon_s / u["T"],
                                  1000)  # fmt: skip
    phase = ode.phase("LGL3", guess, case.segments)
    phase.setControlMode("BlockConstant")
    phase.addBoundaryValue("Front", range(0, nx + 1), np.concatenate([x0, [0.0]]))
    # Phase variables are [x (nx), t, u (6)]: the controls start at nx + 1.
    phase.addLUVarBounds("Path", [nx + 1, nx + 2, nx + 3], -Fmax, Fmax, 0.1)
    phase.addLUVarBounds("Path", [nx + 4, nx + 5, nx + 6], -Tmax, Tmax, 1.0)
    phase.addLowerNormBound("Path", [0, 1, 2], case.keep_out_radius_m / u["L"], 1.0)
    rendezvous = ports_match(vf.Arguments(20))
    if form == 1:
        phase.addEqualCon("Back", rendezvous, range(0, 20))
    else:
        target = TorqueFree()
        tinteg = target.integrator(0.01)
        tinteg.Adaptive = True
        p0 = np.concatenate([_to_asset(case, case.x0, 1)[13:], [0.0]])
        span = case.horizon_max_s / u["T"]
        table = oc.LGLInterpTable(target.vf(), 7, 0, tinteg.integrate_dense(p0, span, 2000))
        target_at = oc.InterpFunction(table, range(0, 7)).vf()
        args = vf.Arguments(14)
        chaser, t = args.head(13), args[13]
        phase.addEqualCon("Last", rendezvous(chaser, target_at(t)), range(0, 14))
        phase.addUpperDeltaTimeBound(span)
    phase.addDeltaTimeObjective(1.0)
    phase.optimizer.set_BoundFraction(0.995)
    phase.optimizer.set_PrintLevel(3)
    return phase


@dataclass(frozen=True)
class AssetRun:
    """One end-to-end ASSET run (SI units).

    Attributes:
        form: 1 (target in the state) or 2 (target interpolated).
        threads: ASSET's function and QP threads.
        tf: optimal final time [s].
        iterations: PSIOPT iterations.
        status: PSIOPT's convergence flag.
        import_s, build_s, solve_s: wall time of ``import asset_asrl``, of the model, guess
            and phase construction, and of ``phase.optimize()``.
        t, X, U: the trajectory at ASSET's LGL3 points (nodes and mid-points): times
            ``(n,)``, states ``(n, 13 or 20)`` in our order, controls ``(n, 6)``.
    """

    form: int
    threads: int
    tf: float
    iterations: int
    status: str
    import_s: float
    build_s: float
    solve_s: float
    t: Arr
    X: Arr
    U: Arr


def run(case: TumblingDockingCase, form: int, threads: int) -> AssetRun:
    """Build and solve the case with ASSET, timed (see :class:`AssetRun`)."""
    t0 = time.perf_counter()
    import asset_asrl  # noqa: F401

    t1 = time.perf_counter()
    phase = _build_phase(case, form)
    phase.setThreads(threads, threads)
    t2 = time.perf_counter()
    flag = phase.optimize()
    t3 = time.perf_counter()
    traj = np.asarray(phase.returnTraj(), dtype=float)
    t, X, U = _from_asset(case, traj, form)
    return AssetRun(
        form=form, threads=threads, tf=float(t[-1]),
        iterations=int(phase.optimizer.LastIterNum), status=str(flag).split(".")[-1],
        import_s=t1 - t0, build_s=t2 - t1, solve_s=t3 - t2, t=t, X=X, U=U,
    )  # fmt: skip


def save(result: AssetRun, path: str) -> None:
    """Write ``result`` to an ``.npz`` file (what the child process hands back)."""
    np.savez(path, **{k: np.asarray(v) for k, v in result.__dict__.items()})


def load(path: str) -> AssetRun:
    """Read an :class:`AssetRun` written by :func:`save`."""
    with np.load(path) as data:
        f = {k: data[k] for k in data.files}
    return AssetRun(
        form=int(f["form"]), threads=int(f["threads"]), tf=float(f["tf"]),
        iterations=int(f["iterations"]), status=str(f["status"]), import_s=float(f["import_s"]),
        build_s=float(f["build_s"]), solve_s=float(f["solve_s"]), t=f["t"], X=f["X"], U=f["U"],
    )  # fmt: skip


def main() -> None:
    """Child-process entry point: one ASSET run written to ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--form", type=int, choices=(1, 2), default=1)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    save(run(TumblingDockingCase(), args.form, args.threads), args.out)


if __name__ == "__main__":
    main()
