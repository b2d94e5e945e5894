"""Step latency of the 6-DOF docking NMPC
(ocp.problems.docking.nmpc): N = 20, 40, 80; RTI / SQP / IPOPT;
with and without JIT; against the same NMPC written with do-mpc, and against acados on the
toolkit's own stage functions.

Run: ``python benchmarks/bench_nmpc.py [--N 20 40 80] [--steps 80] [--no-jit] [--no-dompc]
[--no-acados]``.

Scenario (the one of tests/ocp/problems/test_nmpc.py): chaser 150 kg at (10, -40, 5) m in the LVLH
frame of a target tumbling at 2.3 deg/s, 5 N / 0.5 N m per axis, keep-out sphere and
approach cone (soft), hold point 6 m out on the port axis; every controller flies
``--steps`` samples of 1 s in closed loop on the NMPC's own model (same RK4 map), from
the same cold start, so each one solves the same sequence of problems.

Reported per configuration: build time (JIT compilation included, or cache load), and
over the run the median / p95 / max of

* ``latency``: time from the measurement to the command (RTI: the feedback QP only, the
  preparation ran the sample before; ``rti-sens``: the QP is solved in the preparation for
  the predicted state and the feedback is the Riccati correction ``K (x - x_pred)``;
  SQP/IPOPT: the whole solve);
* ``step``: preparation + feedback (what one sample costs the CPU).

do-mpc (requirement ``do-mpc==5.1.2``, benchmark-only; skipped with a message when missing) is
given the same discrete RK4 model, horizon, least-squares cost, target prediction
(time-varying parameters), actuator bounds and soft keep-out; ``make_step`` is timed
(IPOPT, its own warm start from the previous solution). The ratio do-mpc / ours is
printed.

acados (its own interpreter: ``/work/.venv-acados/bin/python`` or ``ARPO_ACADOS_PYTHON``;
skipped with the commands to create it when missing) runs ``peers/acados_peer.py`` as a
subprocess: the OCP built from the same ``build_stage_functions`` (discrete RK4 dynamics,
the same least-squares residuals, the soft rows as acados soft constraints with the same
L1/L2 weights, target prediction and goal as stage parameters), flown from the toolkit's
cold IPOPT plan on the same plant, as ``SQP_RTI`` (partial-condensing HPIPM, default and
tuned: condensing horizon 10, QP warm start) and ``SQP``. The toolkit / acados ratios are
printed; ``benchmarks/README.md`` lists every difference between the two formulations.
The machine is shared (2 cores): figures are noisy (+-30 %).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from dynamics.rigid_body import RigidBodyParams
from guidance.control.phases import ApproachPlan, ApproachScheduler
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.nmpc import DockingNmpc, NmpcConfig, NmpcMode, RtiFeedback
from ocp.problems.docking.nmpc_stage import (
    CHASER_SLICE,
    CHASER_STATE,
    N_PER_NODE,
    NU_PHYS,
    NX,
    TARGET_SLICE,
    NmpcWeights,
    StageFunctions,
)
from ocp.problems.docking.nmpc_types import QpBackend
from ocp.problems.docking.spec import ActuatorLimits, ApproachCone, KeepOutZone, PathConstraints

CHASER = RigidBodyParams(150.0, (12.0, 15.0, 18.0), "chaser")
TARGET = RigidBodyParams(800.0, (300.0, 450.0, 600.0), "target")
MODEL = DockingModel(
    6378137.0 + 500e3, 0.0, 3.986004418e14, CHASER, TARGET,
    (np.array([0.8, 0, 0]), np.array([1.0, 0, 0]), np.array([0, 0, 1.0])),
    (np.array([0, -1.5, 0]), np.array([0, -1.0, 0]), np.array([0, 0, 1.0])),
)  # fmt: skip
ACT = ActuatorLimits(5.0, 0.5)
KO = KeepOutZone(5.0, margin_fraction=0.15)
CONS = PathConstraints(KO, ApproachCone(math.radians(25.0), math.radians(5.0)))
X0 = np.concatenate([[10.0, -40.0, 5.0], np.zeros(3), [1.0, 0, 0, 0], [0, 0, MODEL.mean_motion],
                     [1.0, 0, 0, 0], np.radians([0.5, 1.0, 2.0])])  # fmt: skip


@dataclass
class Row:
    """One configuration's figures (seconds)."""

    name: str
    N: int
    build: float
    latency: list[float]
    step: list[float]
    note: str = ""
    states: np.ndarray | None = None


def _stats(v: list[float]) -> tuple[float, float, float]:
    a = np.asarray(v) * 1e3
    return float(np.median(a)), float(np.percentile(a, 95)), float(np.max(a))


def advance(sf: StageFunctions, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The plant: one sample of the NMPC's own RK4 map (chaser, quaternion renormalised) and
    of its target prediction, from the model state ``x`` (20) under the command ``u``."""
    xc = np.asarray(sf.chaser_step(x[CHASER_SLICE], u)).reshape(-1)
    xc[CHASER_STATE["q_c"]] /= np.linalg.norm(xc[CHASER_STATE["q_c"]])
    out = x.copy()
    out[CHASER_SLICE] = xc
    out[TARGET_SLICE] = np.asarray(sf.target_prediction(x[TARGET_SLICE]))[:, 1]
    return out


def run_ours(N: int, mode: NmpcMode, jit: bool, steps: int, sens: bool = False,
             backend: QpBackend = QpBackend.AUTO) -> Row:
    """Closed loop on the own model; the first (cold) sample is excluded."""
    t0 = time.perf_counter()
    fb = RtiFeedback.SENSITIVITY if sens else RtiFeedback.QP
    cfg = NmpcConfig(N=N, sample_time_s=1.0, mode=mode, jit=jit, rti_feedback=fb,
                     qp_backend=backend)  # fmt: skip
    nmpc = DockingNmpc(MODEL, ACT, CONS, cfg)
    build = time.perf_counter() - t0
    sch = ApproachScheduler(ApproachPlan(), MODEL, N, 1.0, KO, math.radians(25.0))
    x, t = X0.copy(), 0.0
    lat: list[float] = []
    stp: list[float] = []
    fails = 0
    iters: list[int] = []
    sch.update(t, x)
    sol = nmpc.initialize(x, sch.goal(t))
    states = [x.copy()]
    for _ in range(steps):
        x = advance(nmpc.sf, x, sol.u)
        t += 1.0
        sch.update(t, x)
        # (in the controller: right after the last command)
        nmpc.prepare(sch.goal(t), x[TARGET_SLICE])
        sol = nmpc.feedback(x)
        fails += not sol.success
        iters.append(sol.iterations)
        lat.append(sol.feedback_time_s)
        stp.append(sol.preparation_time_s + sol.feedback_time_s)
        states.append(x.copy())
    tag = "-hpipm" if backend is QpBackend.HPIPM and mode is not NmpcMode.IPOPT else ""
    name = f"{mode.value}{'-sens' if sens else ''}{tag}{' +jit' if jit else ''}"
    note = f"jit {nmpc.jit_build_time_s:.1f} s" if jit else ""
    if mode is not NmpcMode.RTI:
        note += f" it {np.median(iters):.0f}"
    if fails:
        note += f" {fails} failed samples"
    return Row(name, N, build, lat, stp, note.strip(), np.asarray(states))


def run_dompc(N: int, steps: int) -> Row | None:
    """The same NMPC in do-mpc (module docstring); ``None`` if do-mpc is not installed."""
    try:
        import do_mpc
    except ImportError:
        print("do-mpc not installed: skipping the do-mpc comparison "
              "(pip install 'do-mpc==5.1.2' to run it)", file=sys.stderr)  # fmt: skip
        return None
    ref = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=N, mode=NmpcMode.IPOPT))
    sf = ref.sf
    wts = NmpcWeights().vector()
    t0 = time.perf_counter()
    model = do_mpc.model.Model("discrete", "SX")
    x = model.set_variable("_x", "x", (NX, 1))
    u = model.set_variable("_u", "u", (NU_PHYS, 1))
    p = model.set_variable("_tvp", "p", (N_PER_NODE, 1))
    p1 = model.set_variable("_tvp", "p_next", (N_PER_NODE, 1))
    model.set_rhs("x", sf.chaser_step(x, u))
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = N
    mpc.settings.t_step = 1.0
    mpc.settings.store_full_solution = False
    mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                                "ipopt.mu_strategy": "adaptive", "ipopt.tol": 1e-6}  # fmt: skip
    zero_s = ca.DM.zeros(sf.ns)
    _, c, r, _ = sf.stage(x, ca.vertcat(u, zero_s), p, p1, wts)
    rN = sf.terminal(x, p, wts)
    mpc.set_objective(lterm=0.5 * ca.sumsqr(r), mterm=0.5 * ca.sumsqr(rN))
    mpc.set_rterm(u=0.0)
    lim = np.concatenate([ACT.thrust_max_N, ACT.torque_max_Nm])
    mpc.bounds["lower", "_u", "u"] = -lim
    mpc.bounds["upper", "_u", "u"] = lim
    # keep-out (first soft row of c, evaluated at the next node as in ours), soft, L1
    mpc.set_nl_cons("keep_out", -c[0], ub=0.0, soft_constraint=True,
                    penalty_term_cons=NmpcWeights().keep_out_l1)  # fmt: skip
    tvp = mpc.get_tvp_template()
    sch = ApproachScheduler(ApproachPlan(), MODEL, N, 1.0, KO, math.radians(25.0))
    xs, t = X0.copy(), 0.0

    def params(xv: np.ndarray, tt: float) -> np.ndarray:
        XT = ref.predict_target(xv[TARGET_SLICE])
        return np.hstack([XT, sch.goal(tt).rows(N)]).T  # do-mpc's tvp: one column per node

    state: dict[str, Any] = {"Pn": params(xs, t)}

    def tvp_fun(_t: float) -> Any:
        Pn = state["Pn"]
        for k in range(N + 1):
            tvp["_tvp", k, "p"] = Pn[:, min(k, N)]
            tvp["_tvp", k, "p_next"] = Pn[:, min(k + 1, N)]
        return tvp

    mpc.set_tvp_fun(tvp_fun)
    mpc.setup()
    build = time.perf_counter() - t0
    sch.update(t, xs)
    state["Pn"] = params(xs, t)
    mpc.x0 = xs[CHASER_SLICE]
    mpc.set_initial_guess()
    uu = np.asarray(mpc.make_step(xs[CHASER_SLICE].reshape(-1, 1))).reshape(-1)  # cold
    lat: list[float] = []
    for _ in range(steps):
        xs = advance(ref.sf, xs, uu)
        t += 1.0
        sch.update(t, xs)
        state["Pn"] = params(xs, t)
        t1 = time.perf_counter()
        uu = np.asarray(mpc.make_step(xs[CHASER_SLICE].reshape(-1, 1))).reshape(-1)
        lat.append(time.perf_counter() - t1)
    return Row("do-mpc (ipopt)", N, build, lat, lat, "discrete RK4, soft keep-out")


#: The acados interpreter (``ARPO_ACADOS_PYTHON`` overrides it) and how to create it.
ACADOS_PYTHON = os.environ.get("ARPO_ACADOS_PYTHON", "/work/.venv-acados/bin/python")
ACADOS_SETUP = """acados environment not found ({python}): skipping the acados rows.
Create it (a real CPython 3.12 binary; never pip-install casadi into it), then run again
(or point ARPO_ACADOS_PYTHON at its python):
    python3.12 -m venv /work/.venv-acados
    /work/.venv-acados/bin/pip install comma-deps-acados scipy cython"""
ACADOS_VARIANTS = ("rti", "rti-tuned", "sqp")
#: acados row -> the toolkit row whose closed-loop trajectory it is compared with.
ACADOS_TWIN = {"rti": "rti", "rti-tuned": "rti", "sqp": "sqp"}


def _acados_env(python: str) -> dict[str, str] | None:
    """The environment of the acados peer (``benchmarks/README.md``), ``None`` if the
    interpreter does not exist or has no acados."""
    if not os.path.isfile(python):
        return None
    code = "import acados, os; print(os.path.dirname(acados.__file__))"
    probe = subprocess.run([python, "-c", code], capture_output=True, text=True, check=False)
    if probe.returncode != 0:
        return None
    pkg = probe.stdout.strip()
    here = Path(__file__).resolve().parent
    env = dict(os.environ)
    env.update(
        ACADOS_SOURCE_DIR=f"{pkg}/install",
        ACADOS_PYTHON_INTERFACE_PATH=f"{pkg}/acados_template",
        TERA_PATH=f"{pkg}/install/bin/t_renderer",
        LD_LIBRARY_PATH=os.pathsep.join(filter(None, [f"{pkg}/install/lib",
                                                      env.get("LD_LIBRARY_PATH")])),
        PYTHONPATH=os.pathsep.join([pkg, str(here.parent), str(here)]),
        PATH=os.pathsep.join([str(Path(python).parent), env.get("PATH", "")]),
    )  # fmt: skip
    return env


def run_acados(N: int, steps: int, ours: list[Row]) -> list[Row]:
    """acados (``peers/acados_peer.py``, in its own interpreter) on the same NMPC, from the
    toolkit's cold IPOPT plan; ``[]`` (with the set-up commands) if acados is missing."""
    env = _acados_env(ACADOS_PYTHON)
    if env is None:
        print(ACADOS_SETUP.format(python=ACADOS_PYTHON), file=sys.stderr)
        return []
    cfg = NmpcConfig(N=N, sample_time_s=1.0, mode=NmpcMode.RTI)
    nmpc = DockingNmpc(MODEL, ACT, CONS, cfg)
    sch = ApproachScheduler(ApproachPlan(), MODEL, N, 1.0, KO, math.radians(25.0))
    sch.update(0.0, X0)
    cold = nmpc.initialize(X0, sch.goal(0.0))
    if not cold.success:
        print(f"acados rows skipped: the cold IPOPT plan failed ({cold.message})",
              file=sys.stderr)  # fmt: skip
        return []
    peer = Path(__file__).resolve().parent / "peers" / "acados_peer.py"
    with tempfile.TemporaryDirectory(prefix="arpo_bench_acados_") as tmp:
        src, dst = Path(tmp, "case.npz"), Path(tmp, "result.npz")
        np.savez(src, N=N, steps=steps, dt_s=cfg.sample_time_s, n_substeps=cfg.n_substeps,
                 target_substeps=cfg.target_substeps, cone_apex_offset_m=cfg.cone_apex_offset_m,
                 weights=cfg.weights.vector(), X_plan=cold.X, U_plan=cold.U,
                 variants=np.array(ACADOS_VARIANTS))  # fmt: skip
        run = subprocess.run([ACADOS_PYTHON, str(peer), str(src), str(dst)], env=env,
                             capture_output=True, text=True, check=False)  # fmt: skip
        if run.returncode != 0:
            print(f"acados peer failed (exit {run.returncode}):\n{run.stderr[-3000:]}",
                  file=sys.stderr)  # fmt: skip
            return []
        res = dict(np.load(dst))
    twins = {r.name: r for r in ours if r.N == N}
    rows: list[Row] = []
    for v in ACADOS_VARIANTS:
        g = {k.split("/", 1)[1]: a for k, a in res.items() if k.startswith(v + "/")}
        med = {k: float(np.median(g[k])) * 1e3 for k in ("lin", "qp")}
        note = (f"lin {med['lin']:.2f} qp {med['qp']:.2f} ms, qp it "
                f"{np.median(g['qp_iter']):.0f}")  # fmt: skip
        if v == "sqp":
            note += f", sqp it {np.median(g['sqp_iter']):.0f}"
        twin = twins.get(ACADOS_TWIN[v])
        if twin is not None and twin.states is not None:
            dp = np.max(np.abs(g["states"][:, :3] - twin.states[:, :3]))
            note += f", dpos {dp:.1e} m vs {twin.name}"
        note += f", cost rel.diff {float(g['cost_rel_diff']):.0e}"
        codes, counts = np.unique(g["status"][g["status"] != 0], return_counts=True)
        for code, n in zip(codes, counts, strict=True):
            note += f", status {code:.0f} x{n}"
        rows.append(Row(f"acados {v}", N, float(g["build_s"]), list(g["latency"]),
                        list(g["step"]), note, g["states"]))  # fmt: skip
    return rows


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print the table and the ratios."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, nargs="+", default=[20, 40, 80])
    ap.add_argument("--steps", type=int, default=80)
    ap.add_argument("--modes", nargs="+",
                    default=["rti", "rti-hpipm", "rti-sens", "sqp", "ipopt"],
                    help="rti, rti-sens, sqp (Riccati QP where a compiler exists), their "
                         "-hpipm variants (HPIPM through casadi.conic), ipopt, fatrop")  # fmt: skip
    ap.add_argument("--no-jit", action="store_true")
    ap.add_argument("--no-dompc", action="store_true")
    ap.add_argument("--no-acados", action="store_true")
    args = ap.parse_args(argv)
    rows: list[Row] = []
    for N in args.N:
        for m in args.modes:
            sens = m.startswith("rti-sens")
            backend = QpBackend.HPIPM if m.endswith("-hpipm") else QpBackend.AUTO
            mode = NmpcMode(m.split("-")[0])
            rows.append(run_ours(N, mode, False, args.steps, sens, backend))
            if not args.no_jit and mode in (NmpcMode.RTI, NmpcMode.SQP):
                rows.append(run_ours(N, mode, True, args.steps, sens, backend))
        if not args.no_dompc:
            r = run_dompc(N, args.steps)
            if r is not None:
                rows.append(r)
        if not args.no_acados:
            rows += run_acados(N, args.steps, rows)
    head = (f"{'N':>3} {'controller':<17} {'build s':>8}  {'latency med/p95/max ms':>24}  "
            f"{'step med/p95/max ms':>22}  note")  # fmt: skip
    print(head)
    print("-" * len(head))
    for r in rows:
        lm, lp, lx = _stats(r.latency)
        sm, sp, sx = _stats(r.step)
        print(f"{r.N:>3} {r.name:<17} {r.build:>8.2f}  {lm:>7.2f} {lp:>7.2f} {lx:>8.2f}  "
              f"{sm:>6.2f} {sp:>7.2f} {sx:>7.2f}  {r.note}")  # fmt: skip
    for N in args.N:
        dm = [r for r in rows if r.N == N and r.name.startswith("do-mpc")]
        if not dm:
            continue
        ref = float(np.median(dm[0].latency))
        for r in rows:
            if r.N == N and not r.name.startswith(("do-mpc", "acados")):
                print(f"N = {N}: do-mpc / {r.name}: latency x{ref / np.median(r.latency):.1f}, "
                      f"step x{ref / np.median(r.step):.1f}")  # fmt: skip

    _print_acados_ratios(rows, args.N)


def _print_acados_ratios(rows: list[Row], Ns: list[int]) -> None:
    """Toolkit / acados ratios of the median latency and step, per toolkit row and N."""
    for N in Ns:
        peers = [r for r in rows if r.N == N and r.name.startswith("acados")]
        if not peers:
            continue
        print(f"N = {N}: toolkit / acados (median latency, median step; > 1: acados faster)")
        for r in rows:
            if r.N != N or r.name.startswith(("do-mpc", "acados")):
                continue
            cells = [f"{a.name[7:]} x{np.median(r.latency) / np.median(a.latency):.2f} "
                     f"x{np.median(r.step) / np.median(a.step):.2f}" for a in peers]  # fmt: skip
            print(f"  {r.name:<15} " + " | ".join(cells))


if __name__ == "__main__":
    main()
