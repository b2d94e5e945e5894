"""Minimum-time docking to a tumbling target: this toolkit against ASSET on ASSET's problem.

Run from the repository root (the toolkit importable: ``pip install -e ".[bench]"`` or
``PYTHONPATH=.``)::

    python benchmarks/bench_asset_docking.py [--variants ms,legendre2,...]
                                             [--asset-forms 1,2] [--asset-threads 1,2]
                                             [--N 384] [--no-asset]

The problem is ASSET's ``OptimalDocking`` example (Michael, Chudej, Gerdts & Pannek, IFAC
ACA 2013; the data and ASSET's set-up are in ``benchmarks/peers/asset_peer.py``): CW
translation with body-fixed thrust, both attitudes with Euler's equations and quaternion
kinematics, box bounds on thrust and torque, a keep-out sphere, the paper's terminal set
(docking ports coincide and move together) and minimum final time.

* ASSET row(s): ``asset_peer.run`` (model, guess, phase, ``phase.optimize()``), in a child
  process per run so that its peak memory (``ru_maxrss`` of that child) is its own; with 1
  and 2 threads (``phase.setThreads`` and ``MKL_NUM_THREADS``).
* Toolkit rows: the same problem through the generic public API only
  (``ocp.OptimalControlProblem``, a ``Transcription``, ``ocp.SolverConfig``), with the
  toolkit's models (``ClohessyWiltshire``, ``RigidBody6DOF`` / ``TumblingTarget`` attitude
  rows, ``dynamics.quaternion``), ASSET's nondimensional units as scaling, the same initial
  guess (the ODE integrated with the same constant control for 200 s, CVODES) and the
  same tolerances (1e-6 on the scaled KKT conditions, constraint violation and
  complementarity). One child process per variant, timed in two parts: ``build``
  (declaration + transcription + solver creation) and ``solve``.
* Every solution, ASSET's included, is re-simulated with CVODES
  (``dynamics.integrators.propagate``, tolerances 1e-10) from the initial state with its
  piecewise-constant controls on a grid 8x finer than its own: the terminal residual of the
  docking conditions, the worst distance to the keep-out sphere between nodes and the drift
  from the solver's own nodes are printed next to ``t_f``.

The table has, per row: ``t_f`` and its difference in % to ASSET's of the same form (1
thread), iterations, build / solve / total wall seconds and the total's ratio to that ASSET
row, the process's CPU seconds and their ratio, its peak memory, and the CVODES checks.
The machine is shared: compare ratios within one run, and prefer the CPU ratio when other
processes compete for the cores. Without ``asset_asrl`` the ASSET rows say how to install
it (``pip install asset-asrl``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from peers import asset_peer
from peers.asset_peer import TumblingDockingCase

from dynamics.cw import ClohessyWiltshire
from dynamics.integrators import propagate
from dynamics.quaternion import quat_normalize, quat_to_rot
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams, TumblingTarget
from ocp import (
    DirectCollocation,
    InitialGuess,
    MultipleShooting,
    OptimalControlProblem,
    SolverConfig,
    Transcription,
)

Arr = np.ndarray
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

#: PSIOPT's default tolerances (KKT, equality, inequality, barrier), nondimensional.
TOL = 1e-6
IPOPT_OPTIONS = {"tol": TOL, "constr_viol_tol": TOL, "compl_inf_tol": TOL,
                 "dual_inf_tol": TOL, "max_iter": 1000, "mu_strategy": "adaptive"}  # fmt: skip
FATROP_OPTIONS = {"tol": TOL, "constr_viol_tol": TOL, "max_iter": 1000}


# --------------------------------------------------------------------------- the model
def _attitude_rates(model: RigidBody6DOF, q: ca.SX, w: ca.SX, u: ca.SX) -> ca.SX:
    """``[q', w']`` (7) of ``model`` (no gravity) at unit ``q``, body rate ``w``, control ``u``.

    ``RigidBody6DOF``'s state is ``[b, q, nu, Om]``: rows 3:7 are ``q'``, rows 10:13 ``Om'``.
    """
    z3 = ca.SX.zeros(3)
    xdot = model.ode()(ca.vertcat(z3, q, z3, w), u, ca.SX(0, 1))
    return ca.vertcat(xdot[3:7], xdot[10:13])


def _target_model(case: TumblingDockingCase) -> TumblingTarget:
    return TumblingTarget(RigidBodyParams(1.0, case.target_inertia_kgm2, "target"),
                          disturbance=False)  # fmt: skip


def docking_ode(case: TumblingDockingCase, form: int = 1) -> ca.Function:
    """``ode(x, u, p) -> xdot``, ``x = [r, v, q_wxyz, w, p_wxyz, phi]`` (form 1: 20 states;
    form 2: the chaser's 13 only), ``u = [F [N], tau [N m]]`` in the chaser's body frame.

    ``r, v`` chaser position and velocity in the target's LVLH frame [m, m/s] (CW,
    ``ClohessyWiltshire.ode`` driven by the body thrust rotated to LVLH, ``R(q) F / m``);
    ``q, w`` chaser attitude (body -> LVLH) and body rate [rad/s]; ``p, phi`` the target's.
    The attitude rows are those of ``RigidBody6DOF`` (chaser, torque ``tau``) and
    ``TumblingTarget`` (torque free) without gravity. Quaternions are normalised before
    use, as in ASSET's model, so the kinematics are ``q' = q/|q| (x) (0, w) / 2``.
    """
    cw = ClohessyWiltshire.from_radius(case.orbit_radius_m, case.mu_m3s2)
    chaser = RigidBody6DOF(RigidBodyParams(case.chaser_mass_kg, case.chaser_inertia_kgm2,
                                           "chaser"), disturbance=False)  # fmt: skip
    nx = 20 if form == 1 else 13
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", 6)
    none = ca.SX(0, 1)
    qn = quat_normalize(x[6:10])
    accel = ca.mtimes(quat_to_rot(qn), u[0:3]) / case.chaser_mass_kg
    parts = [cw.ode()(x[0:6], accel, none), _attitude_rates(chaser, qn, x[10:13], u)]
    if form == 1:
        parts.append(_attitude_rates(_target_model(case), quat_normalize(x[13:17]),
                                     x[17:20], none))  # fmt: skip
    xdot = ca.vertcat(*parts)
    return ca.Function("docking_ode", [x, u, none], [xdot], ["x", "u", "p"], ["xdot"])


def target_motion(case: TumblingDockingCase, samples: int = 2001) -> ca.Function:
    """``target(T) -> [p_wxyz, phi]`` (7): the target's torque-free motion as a cubic B-spline
    of time [s] on ``[0, horizon_max_s]`` through ``samples`` CVODES states (form 2; the
    counterpart of ASSET's interpolation table)."""
    model = _target_model(case)
    x = ca.SX.sym("x", 7)
    none = ca.SX(0, 1)
    ode = ca.Function("target_ode", [x, none, none],
                      [_attitude_rates(model, quat_normalize(x[0:4]), x[4:7], none)],
                      ["x", "u", "p"], ["xdot"])  # fmt: skip
    t = np.linspace(0.0, case.horizon_max_s, samples)
    _, X = propagate(ode, case.x0[13:20], t)
    return ca.interpolant("target", "bspline", [t], X.reshape(-1))


def ports_residual(case: TumblingDockingCase) -> ca.Function:
    """``residual(x) -> g`` (6): the paper's terminal set ``g = 0``.

    ``g[0:3] = r + R(q) d - R(p) d`` [m] (the chaser's port at the target's) and
    ``g[3:6] = v + (R(q) w) x (R(q) d) - (R(p) phi) x (R(p) d)`` [m/s] (both ports move
    alike), ``d`` the port in each body frame; LVLH frame.
    """
    x = ca.SX.sym("x", 20)
    d = ca.DM(case.port_body_m)
    Rq, Rp = quat_to_rot(quat_normalize(x[6:10])), quat_to_rot(quat_normalize(x[13:17]))
    dq, dp = ca.mtimes(Rq, d), ca.mtimes(Rp, d)
    vq = ca.cross(ca.mtimes(Rq, x[10:13]), dq)
    vp = ca.cross(ca.mtimes(Rp, x[17:20]), dp)
    g = ca.vertcat(x[0:3] + dq - dp, x[3:6] + vq - vp)
    return ca.Function("ports_residual", [x], [g], ["x"], ["g"])


def declare(case: TumblingDockingCase, form: int = 1) -> OptimalControlProblem:
    """The docking OCP through the generic API (module docstring); ``form`` as ASSET's."""
    un = case.units
    prob = OptimalControlProblem(docking_ode(case, form), name="asset_docking")
    prob.set_free_horizon(1.0, case.horizon_max_s, case.guess_horizon_s)
    prob.set_initial_state(case.x0 if form == 1 else case.x0[0:13])
    F, tau = case.thrust_max_N, case.torque_max_Nm
    prob.set_control_bounds([-F] * 3 + [-tau] * 3, [F] * 3 + [tau] * 3)
    prob.add_path_constraint("keep_out", ca.norm_2(prob.x[0:3]), lb=case.keep_out_radius_m,
                             scale=un["L"])  # fmt: skip
    x_end = prob.x if form == 1 else ca.vertcat(prob.x, target_motion(case)(prob.T))
    prob.add_terminal_constraint("ports", ports_residual(case)(x_end), 0.0, 0.0,
                                 scale=[un["L"]] * 3 + [un["V"]] * 3)  # fmt: skip
    prob.add_minimum_time()
    rate = 1.0 / un["T"]
    chaser = [un["L"]] * 3 + [un["V"]] * 3 + [1.0] * 4 + [rate] * 3
    prob.set_scaling(
        states=chaser + ([1.0] * 4 + [rate] * 3 if form == 1 else []),
        controls=[un["F"]] * 3 + [un["tau"]] * 3,
        time=un["T"],
        cost=un["T"],
    )
    return prob


def initial_guess(case: TumblingDockingCase, form: int = 1) -> InitialGuess:
    """ASSET's guess: the ODE under the constant control for 200 s, 1000 samples (CVODES)."""
    t = np.linspace(0.0, case.guess_horizon_s, 1000)
    ug = np.asarray(case.guess_control, dtype=float)
    _, X = propagate(docking_ode(case), case.x0, t, ug)
    nx = 20 if form == 1 else 13
    return InitialGuess(t, X[:, :nx], np.repeat(ug[None, :], t.size, axis=0))


# --------------------------------------------------------------------------- verification
@dataclass(frozen=True)
class Check:
    """CVODES re-simulation of a solution (SI units).

    Attributes:
        ports_pos_m, ports_vel_m_s: norm of the terminal residual's position and velocity
            parts at the simulated ``x(t_f)``.
        keep_out_margin_m: ``min |r| - R_keep_out`` over the fine grid (< 0: violated).
        drift_m: largest distance between the simulated and the solver's chaser positions
            at the solver's nodes.
    """

    ports_pos_m: float
    ports_vel_m_s: float
    keep_out_margin_m: float
    drift_m: float


def verify(case: TumblingDockingCase, t: Arr, X: Arr, U: Arr, refine: int = 8) -> Check:
    """Re-simulate the controls ``U`` ``(N, 6)`` held on ``[t_k, t_{k+1}]`` (``t`` ``(N+1,)``).

    ``X`` ``(N+1, >= 3)`` are the solver's node states (chaser position first).
    """
    ode = docking_ode(case)
    tau = np.linspace(0.0, 1.0, refine + 1)[:-1]
    fine = np.concatenate([t[k] + tau * (t[k + 1] - t[k]) for k in range(len(t) - 1)] + [t[-1:]])
    Uf = np.repeat(U, refine, axis=0)
    _, Xf = propagate(ode, case.x0, fine, Uf)
    g = np.asarray(ports_residual(case)(Xf[-1]), dtype=float).reshape(-1)
    rng = np.linalg.norm(Xf[:, 0:3], axis=1)
    drift = np.linalg.norm(Xf[::refine, 0:3] - X[:, 0:3], axis=1)
    return Check(
        ports_pos_m=float(np.linalg.norm(g[0:3])),
        ports_vel_m_s=float(np.linalg.norm(g[3:6])),
        keep_out_margin_m=float(rng.min() - case.keep_out_radius_m),
        drift_m=float(drift.max()),
    )


# --------------------------------------------------------------------------- variants
@dataclass(frozen=True)
class Variant:
    """One toolkit configuration: transcription, solver, intervals ``N``, ASSET's form."""

    key: str
    label: str
    transcription: Callable[[int], Transcription]
    solver: Callable[[], SolverConfig]
    N: int
    form: int = 1


def _variants() -> dict[str, Variant]:
    ipopt = lambda: SolverConfig.ipopt(IPOPT_OPTIONS)  # noqa: E731
    fatrop = lambda: SolverConfig.fatrop(FATROP_OPTIONS)  # noqa: E731
    leg2 = lambda N: DirectCollocation(N, degree=2, scheme="legendre")  # noqa: E731
    rad3 = lambda N: DirectCollocation(N, degree=3, scheme="radau")  # noqa: E731
    ms = lambda N: MultipleShooting(N, n_substeps=1)  # noqa: E731
    seg = TumblingDockingCase().segments
    table = [
        Variant("ms", "MS RK4 + IPOPT", ms, ipopt, seg),
        Variant("legendre2", "Legendre d=2 + IPOPT", leg2, ipopt, 80),
        # N = 80 converges to another local minimum (t_f 173.30 s, 0.7 % above ASSET's; a
        # CVODES drift of 1e-6 m and mesh refinement from it staying at 173.25 s show it is
        # not discretisation error); from N = 96 IPOPT reaches ASSET's (172.11 s)
        Variant("legendre2-96", "Legendre d=2 + IPOPT", leg2, ipopt, 96),
        Variant("radau3", "Radau d=3 + IPOPT", rad3, ipopt, 80),
        Variant("ms-fatrop", "MS RK4 + fatrop", ms, fatrop, seg),
        Variant("legendre2-fatrop", "Legendre d=2 + fatrop", leg2, fatrop, 80),
        Variant("ms-form2", "MS RK4 + IPOPT, form 2", ms, ipopt, seg, form=2),
        Variant("legendre2-form2", "Legendre d=2 + IPOPT, form 2", leg2, ipopt, 80, form=2),
    ]
    return {v.key: v for v in table}


VARIANTS = _variants()
#: The default run: every transcription and solver once, each form; ``ms-form2`` (the
#: slowest, ~3 min on the 2 shared cores) only when asked for.
DEFAULT = ("ms", "legendre2", "radau3", "ms-fatrop", "legendre2-fatrop", "legendre2-form2")


def run_toolkit(case: TumblingDockingCase, variant: Variant, N: int,
                build: str = "stages") -> dict[str, Any]:  # fmt: skip
    """Declare, transcribe (in build mode ``build``) and solve one variant; timings, ``t_f``,
    trajectory (lists)."""
    t0 = time.perf_counter()
    prob = declare(case, variant.form)
    nlp = variant.transcription(N).transcribe(prob, variant.solver(), build=build)
    t1 = time.perf_counter()
    guess = initial_guess(case, variant.form)
    t2 = time.perf_counter()
    res = nlp.solve(guess=guess, allow_failure=True)
    t3 = time.perf_counter()
    return {
        "tf": res.T, "iterations": res.iterations, "status": res.status,
        "success": res.success, "build_s": t1 - t0, "guess_s": t2 - t1, "solve_s": t3 - t2,
        "solver_s": res.solve_time, "t": res.t.tolist(), "X": res.X.tolist(),
        "U": res.U.tolist(),
    }  # fmt: skip


# --------------------------------------------------------------------------- child processes
def _child(cmd: list[str], threads: int) -> tuple[int, float, float]:
    """Run ``cmd``; ``(exit code, peak RSS [MB], CPU s)`` of that child alone (``wait4``).

    The CPU time (user + system, all threads) is what the run costs on a loaded machine,
    where wall time also counts the other processes' turns.
    """
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads),
               OPENBLAS_NUM_THREADS=str(threads))  # fmt: skip
    env["PYTHONPATH"] = os.pathsep.join(p for p in (ROOT, env.get("PYTHONPATH", "")) if p)
    proc = subprocess.Popen(cmd, env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, usage.ru_maxrss / 1024.0, usage.ru_utime + usage.ru_stime


@dataclass(frozen=True)
class Row:
    """One line of the table."""

    label: str
    form: int
    tf: float
    iterations: int
    status: str
    build_s: float
    solve_s: float
    peak_mb: float
    cpu_s: float
    check: Check | None
    note: str = ""

    @property
    def total_s(self) -> float:
        """Build + solve [s]."""
        return self.build_s + self.solve_s


def asset_row(case: TumblingDockingCase, form: int, threads: int) -> Row | str:
    """ASSET in a child process, checked with CVODES; or why it could not run."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "asset.npz")
        cmd = [sys.executable, os.path.join(HERE, "peers", "asset_peer.py"), "--form",
               str(form), "--threads", str(threads), "--out", out]  # fmt: skip
        code, peak, cpu = _child(cmd, threads)
        if code != 0 or not os.path.exists(out):
            return f"ASSET form {form}, {threads} thread(s): child exited with {code}"
        r = asset_peer.load(out)
    # Block-constant controls: the control stored at point k is held on segment k.
    X = r.X
    check = verify(case, r.t, X, r.U[:-1])
    note = "target in the state" if form == 1 else "target interpolated (13 states)"
    return Row(f"ASSET LGL3 form {form}, {threads} thr", form, r.tf, r.iterations, r.status,
               r.import_s + r.build_s, r.solve_s, peak, cpu, check,
               f"{note}; import {r.import_s:.2f} s in build")  # fmt: skip


def toolkit_row(case: TumblingDockingCase, key: str, N: int, build: str = "stages") -> Row | str:
    """One toolkit variant in a child process, checked with CVODES. ``build='compiled'`` is
    timed with its stage library cached: a first, untimed child compiles it."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "toolkit.json")
        cmd = [sys.executable, os.path.abspath(__file__), "--child", key, "--N", str(N),
               "--out", out, "--build", build]  # fmt: skip
        compile_s = 0.0
        if build == "compiled":
            t0 = time.perf_counter()
            _child(cmd, 1)
            compile_s = time.perf_counter() - t0
        code, peak, cpu = _child(cmd, 1)
        if code != 0 or not os.path.exists(out):
            return f"{VARIANTS[key].label}: child exited with {code}"
        with open(out, encoding="utf-8") as fh:
            r = json.load(fh)
    t, X, U = (np.asarray(r[k], dtype=float) for k in ("t", "X", "U"))
    check = verify(case, t, X, U)
    status = r["status"] if r["success"] else f"FAILED: {r['status']}"
    v = VARIANTS[key]
    primed = f"; compiled before, {compile_s:.0f} s" if build == "compiled" else ""
    return Row(f"{v.label}, N={N} [{build}]", v.form, r["tf"], r["iterations"], status,
               r["build_s"] + r["guess_s"], r["solve_s"], peak, cpu, check,
               f"guess {r['guess_s']:.2f} s in build; in nlpsol {r['solver_s']:.2f} s"
               + primed)  # fmt: skip


# --------------------------------------------------------------------------- the table
def print_table(rows: list[Row], missing: list[str]) -> None:
    """One table: t_f and its difference to ASSET's in %, times and their ratios, checks."""
    refs: dict[int, Row] = {}
    for r in rows:
        if r.label.startswith("ASSET"):
            refs.setdefault(r.form, r)
    head = (
        f"{'solver':34s} {'t_f s':>8s} {'dt_f %':>7s} {'iter':>4s} {'build s':>7s} "
        f"{'solve s':>7s} {'total s':>7s} {'x ASSET':>7s} {'cpu s':>6s} {'x cpu':>5s} "
        f"{'MB':>4s} {'port m':>7s} {'port m/s':>8s} {'keep-out':>8s} {'drift m':>7s}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        ref = refs.get(r.form) or next(iter(refs.values()), None)
        dtf = f"{100 * (r.tf / ref.tf - 1):+.3f}" if ref else "-"
        ratio = f"{r.total_s / ref.total_s:.2f}" if ref else "-"
        cpu_ratio = f"{r.cpu_s / ref.cpu_s:.2f}" if ref else "-"
        c = r.check
        checks = (
            (
                f"{c.ports_pos_m:7.1e} {c.ports_vel_m_s:8.1e} {c.keep_out_margin_m:8.1e} "
                f"{c.drift_m:7.1e}"
            )
            if c
            else ""
        )
        print(
            f"{r.label:34s} {r.tf:8.3f} {dtf:>7s} {r.iterations:4d} {r.build_s:7.2f} "
            f"{r.solve_s:7.2f} {r.total_s:7.2f} {ratio:>7s} {r.cpu_s:6.1f} {cpu_ratio:>5s} "
            f"{r.peak_mb:4.0f} {checks}"
        )
    for line in missing:
        print(f"  not run: {line}")
    print()
    for r in rows:
        print(f"  {r.label}: {r.status}; {r.note}")
    if refs:
        names = ", ".join(r.label for r in refs.values())
        print(
            f"\nReferences (the same form, else the first): {names}.\n"
            "dt_f: t_f / t_f(ref) - 1; x ASSET: total wall time / the reference's; cpu s: "
            "user + system CPU of the whole process (import included), x cpu: its ratio; "
            "MB: peak resident memory of the process.\nCVODES checks: port m, m/s: "
            "|terminal residual| at the simulated x(t_f); keep-out: min |r| - 2 m [m] on the "
            "fine grid (< 0: inside between nodes); drift m: simulated vs the solver's "
            "positions at its nodes."
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", default=",".join(DEFAULT),
                    help=f"comma-separated, of {','.join(VARIANTS)}")  # fmt: skip
    ap.add_argument(
        "--N",
        type=int,
        default=None,
        help="toolkit intervals for every variant (default: each variant's own)",
    )
    ap.add_argument("--asset-forms", default="1,2", help="ASSET forms: 1 (paper's), 2")
    ap.add_argument("--asset-threads", default="1,2")
    ap.add_argument("--no-asset", action="store_true")
    ap.add_argument("--builds", default="stages,compiled",
                    help="the toolkit's build modes (ocp.transcription.BuildMode), one row "
                    "each: stages, compiled (timed with its library cached), flat; modes "
                    "a variant's solver cannot take are skipped")  # fmt: skip
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    ap.add_argument("--build", default="stages", help=argparse.SUPPRESS)
    args = ap.parse_args()
    case = TumblingDockingCase()
    if args.child:
        result = run_toolkit(case, VARIANTS[args.child], args.N or VARIANTS[args.child].N,
                             args.build)  # fmt: skip
        with open(args.out, "w", encoding="utf-8") as fh:
            json.dump(result, fh)
        return
    keys = [k for k in args.variants.split(",") if k]
    unknown = [k for k in keys if k not in VARIANTS]
    if unknown:
        ap.error(f"unknown variant(s) {unknown}; choose from {list(VARIANTS)}")
    rows: list[Row] = []
    missing: list[str] = []
    reason = asset_peer.available()
    if args.no_asset:
        missing.append("ASSET rows skipped (--no-asset)")
    elif reason:
        missing.append(f"ASSET: {reason}")
    else:
        for form in (int(f) for f in args.asset_forms.split(",")):
            for threads in (int(n) for n in args.asset_threads.split(",")):
                print(f"... ASSET form {form}, {threads} thread(s)", flush=True)
                row = asset_row(case, form, threads)
                (rows if isinstance(row, Row) else missing).append(row)  # type: ignore[arg-type]
    # a private build cache for this run (the compiled rows are timed after one compilation)
    os.environ.pop("ARPO_NO_CACHE", None)
    os.environ["ARPO_CACHE"] = tempfile.mkdtemp(prefix="arpo-bench-asset-")
    builds = [b for b in args.builds.split(",") if b]
    for key in keys:
        N = args.N or VARIANTS[key].N
        for build in builds:
            if build == "compiled" and "fatrop" in key:
                continue  # fatrop differentiates the NLP itself (no compiled blocks)
            print(f"... toolkit {VARIANTS[key].label}, N={N}, {build}", flush=True)
            row = toolkit_row(case, key, N, build)
            (rows if isinstance(row, Row) else missing).append(row)  # type: ignore[arg-type]
    print()
    print(f"Minimum-time docking to a tumbling target (ASSET's OptimalDocking; "
          f"{os.cpu_count()} cores)")  # fmt: skip
    print_table(rows, missing)


if __name__ == "__main__":
    main()
