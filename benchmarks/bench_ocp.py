"""OCP solve cost: this toolkit against hand-written CasADi, casadi.Opti, rockit and do-mpc.

Run from the repository root (the toolkit importable: ``pip install -e ".[bench]"`` or
``PYTHONPATH=.``)::

    python benchmarks/bench_ocp.py [--problems cw,docking]
                                   [--peers sx,opti,opti-mx,opti-g,rockit,dompc]
                                   [--repeat 5] [--N 40] [--sweep 50,100,200,400,800]
                                   [--no-sweep] [--profile]

Problems (the same data as the tests):

* ``cw``: fixed-time minimum-energy CW transfer (``ocp.problems.TransferProblem``,
  ``model='cw'``): 1.5 km behind, 100 m above, 50 m out of plane -> 100 m behind, at rest,
  T = 2400 s, 400 km circular orbit; N = 40, RK4 x 2 per interval; a convex QP (IPOPT: one
  iteration), so the figures measure per-solve overhead.
* ``docking``: the main case of tests/ocp/problems/test_docking.py (``DockingProblem``): 20 states
  (chaser and tumbling target, quaternions, body-fixed thrust coupling attitude and
  translation, exact nonlinear relative motion), fixed T = 200 s minimum energy, keep-out
  sphere for the first 70 % of the nodes, approach cone for the last 30 % (per-node phase
  switches), port-to-port terminal conditions; N = 40, RK4 x 2.

Every peer gets the same ODE Function (``DockingModel.ode()`` / ``ClohessyWiltshire.ode()``),
the same constraint expressions, the same nominal scales (the toolkit's), the same initial
guess (the toolkit's, as node arrays) and the same IPOPT options; see benchmarks/README.md
for how each peer is set up. Every solve is cold from that guess. All solvers are built,
solve once, then take turns for ``--repeat`` rounds (round robin, garbage collection off
inside the timed solves as in ``timeit``); the median is reported. ``build`` is the
construction time plus the first solve's excess over the median (Opti and rockit create
their nlpsol in the first solve). The toolkit's warm re-solve (``warm_start=`` the previous
result: primal-dual start, IPOPT warm-start mode) is a second column. Costs must agree to
1e-6 relative with the toolkit's (the run says which one does not, and why); every
solution is re-checked with the same scaled constraint residuals (``viol``). The sweep
times the CW transfer against N for the toolkit and the hand-written SX. The machine is
shared: figures are noisy (+-30 %); compare ratios within one run.
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import importlib
import io
import math
import os
import pstats
import statistics
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from peers.common import OcpCase, PathConstraint, PeerSolution

from dynamics.quaternion import quat_from_axis_angle
from dynamics.rigid_body import RigidBodyParams
from ocp import OcpResult
from ocp.problems import (
    ActuatorLimits,
    ApproachCone,
    ChaserInitialState,
    Discretisation,
    DockingObjective,
    DockingProblem,
    DockingSpec,
    Horizon,
    KeepOutZone,
    PathConstraints,
    PortGeometry,
    TargetInitialState,
    TargetOrbit,
    TransferProblem,
    TransferSpec,
)
from ocp.problems._common import DEFAULT_IPOPT
from ocp.problems.docking.problem import cone_expression, keep_out_level
from ocp.solvers import IPOPT_DEFAULTS

#: Relative cost agreement required between a peer and the toolkit.
COST_RTOL = 1e-6
#: Peers in the default run: key -> (module in benchmarks/peers, label, build kwargs).
PEERS: dict[str, tuple[str, str, dict[str, Any]]] = {
    "sx": ("casadi_sx", "casadi nlpsol SX", {}),
    "opti": ("casadi_opti", "casadi.Opti expand", {"expand": True}),
    "opti-mx": ("casadi_opti", "casadi.Opti MX", {"expand": False}),
    "opti-g": ("casadi_opti", "casadi.Opti g-bnd", {"expand": True, "simple_bounds": False}),
    "rockit": ("rockit_peer", "rockit", {}),
    "dompc": ("dompc_peer", "do-mpc", {}),
}

# ---------------------------------------------------------------------------- problem data
LEO = TargetOrbit.circular(6778e3)
CW_X0 = np.array([100.0, -1500.0, 50.0, 0.0, 0.0, 0.0])  # m, m/s (tests/ocp/ocp_cases.py)
CW_XF = np.array([0.0, -100.0, 0.0, 0.0, 0.0, 0.0])
CW_T = 2400.0  # s

# tests/ocp/problems/test_docking.py make_spec()
TUMBLE = np.deg2rad([0.5, 2.0, 1.0])  # rad/s, target body axes
Q_TARGET = np.asarray(quat_from_axis_angle(np.array([0.6, 0.0, 0.8]), 0.4), dtype=float)
R_START = np.array([10.0, -60.0, 5.0])  # m, LVLH


def ipopt_options() -> dict[str, Any]:
    """The IPOPT options the toolkit's problem builders use (IPOPT_DEFAULTS + DEFAULT_IPOPT)."""
    return {**IPOPT_DEFAULTS, **DEFAULT_IPOPT}


def cw_spec(N: int = 40, build: str = "stages") -> TransferSpec:
    """The CW fixed-time minimum-energy transfer."""
    return TransferSpec(LEO, CW_X0, CW_XF, Horizon.fixed(CW_T), model="cw",
                        discretisation=Discretisation(N=N, n_substeps=2, build=build))  # fmt: skip


def docking_spec(N: int = 40, build: str = "stages") -> DockingSpec:
    """The main docking case of tests/ocp/problems/test_docking.py."""
    return DockingSpec(
        orbit=LEO,
        chaser=RigidBodyParams(200.0, np.diag([30.0, 35.0, 25.0]), "chaser"),
        target=RigidBodyParams(800.0, np.diag([600.0, 800.0, 500.0]), "target"),
        chaser_state=ChaserInitialState(R_START),
        target_state=TargetInitialState(Q_TARGET, TUMBLE),
        chaser_port=PortGeometry([0.8, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], "chaser_port"),
        target_port=PortGeometry([0.0, 1.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], "target_port"),
        actuators=ActuatorLimits(thrust_max_N=5.0, torque_max_Nm=0.5),
        horizon=Horizon.fixed(200.0),
        objective=DockingObjective.minimum_energy(),
        constraints=PathConstraints(KeepOutZone(8.0), ApproachCone(math.radians(20.0))),
        discretisation=Discretisation(N=N, n_substeps=2, build=build),
    )


@dataclass
class Ours:
    """The toolkit's side of one problem: build (in a build mode of
    ``ocp.transcription.BuildMode``), cold solve, warm re-solve."""

    build: Callable[[str], Any]
    solve: Callable[[Any], OcpResult]
    warm: Callable[[Any, OcpResult], OcpResult]


def _guess_arrays(nlp: Any, guess: Any) -> tuple[np.ndarray, np.ndarray]:
    """The toolkit's initial guess as node arrays (exactly the primal point it starts from),
    one column per node as the peers' common case takes them (``OcpCase``)."""
    w0 = np.clip(nlp.guess_vector(guess), nlp._w_lb, nlp._w_ub)
    parts = nlp.unpack(w0)
    return parts["X"].T, parts["U"].T


def cw_case(N: int = 40) -> tuple[OcpCase, Ours]:
    """The CW transfer as an OcpCase (data read from a TransferProblem) and the toolkit side."""
    spec = cw_spec(N)
    ref = TransferProblem(spec)
    sc = ref.problem.scaling()
    guess = ref.guess()
    X, U = _guess_arrays(ref.nlp, guess)
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 3)
    xf = ca.SX.sym("xf", 6)
    pos_s, vel_s = ref._scales()
    case = OcpCase(
        name=f"cw N={N}",
        ode=ref.ode,
        N=N,
        n_substeps=2,
        T=CW_T,
        x0=CW_X0.copy(),
        x_scale=sc.states,
        u_scale=sc.controls,
        cost_scale=sc.cost,
        u_lb=np.full(3, -np.inf),
        u_ub=np.full(3, np.inf),
        stage_cost=ca.Function("L", [u], [ca.sumsqr(u)]),
        terminal=ca.Function("gT", [x, xf], [x - xf]),
        terminal_param=CW_XF.copy(),
        terminal_scale=np.array([pos_s] * 3 + [vel_s] * 3),
        path=(),
        X_guess=X,
        U_guess=U,
        ipopt=ipopt_options(),
    )
    ours = Ours(
        build=lambda mode: TransferProblem(cw_spec(N, mode)),
        solve=lambda p: p.solve(guess=guess),
        warm=lambda p, r: p.solve(warm_start=r),
    )
    return case, ours


def docking_case(N: int = 40) -> tuple[OcpCase, Ours]:
    """The docking problem as an OcpCase (model, constraints, scales of a DockingProblem)."""
    spec = docking_spec(N)
    ref = DockingProblem(spec)
    model, sc = ref.model, ref.nlp.scaling
    x0 = ref.initial_state()
    guess = ref.guess(x0, 200.0)
    X, U = _guess_arrays(ref.nlp, guess)
    x = ca.SX.sym("x", model.nx)
    u = ca.SX.sym("u", 6)
    on = ca.SX.sym("on")
    pT = ca.SX.sym("pT", 0)
    geo = model.geometry(x)
    ko, cone = spec.constraints.keep_out, spec.constraints.approach_cone
    assert ko is not None and cone is not None
    lvl = keep_out_level(ko, x[model.slices["rho"]], geo["rho_t"], ko.margin_fraction)
    cone_e = cone_expression(cone, geo["a_t"], geo["d"])
    ko_on, cone_on = ref.default_switches()
    Fm, Tm = spec.actuators.thrust_max_N, spec.actuators.torque_max_Nm
    lim = np.concatenate([Fm, Tm])
    case = OcpCase(
        name=f"docking N={N}",
        ode=ref.ode,
        N=N,
        n_substeps=2,
        T=200.0,
        x0=x0,
        x_scale=sc.states,
        u_scale=sc.controls,
        cost_scale=sc.cost,
        u_lb=-lim,
        u_ub=lim,
        stage_cost=ca.Function("L", [u], [ca.sumsqr(u[0:3] / ca.DM(Fm))
                                          + ca.sumsqr(u[3:6] / ca.DM(Tm))]),  # fmt: skip
        terminal=ca.Function("gT", [x, pT], [ca.vertcat(geo["d"], geo["d_dot"], geo["att_err"],
                                                        geo["rate_err"])]),  # fmt: skip
        terminal_param=np.zeros(0),
        terminal_scale=np.array([0.1] * 3 + [0.01] * 9),
        path=(
            PathConstraint("keep_out", ca.Function("c_ko", [x, on], [on * (lvl - 1.0) + 1 - on]),
                           0.0, ko_on.reshape(-1)),
            PathConstraint("approach_cone", ca.Function("c_cone", [x, on],
                                                        [on * cone_e + 1 - on]),
                           0.0, cone_on.reshape(-1)),
        ),  # fmt: skip
        X_guess=X,
        U_guess=U,
        ipopt=ipopt_options(),
    )
    ours = Ours(
        build=lambda mode: DockingProblem(docking_spec(N, mode)),
        solve=lambda p: p.solve(guess=guess),
        warm=lambda p, r: p.solve(warm_start=r),
    )
    return case, ours


CASES: dict[str, Callable[[int], tuple[OcpCase, Ours]]] = {"cw": cw_case, "docking": docking_case}
#: Timed solves per solver = ``--repeat`` x this (the CW QP solves in milliseconds).
REPEAT_FACTOR = {"cw": 5, "docking": 1}


# ---------------------------------------------------------------------------- measuring
@dataclass
class Row:
    """One solver's figures on one problem."""

    name: str
    build_s: float
    solve_s: list[float]
    iterations: int
    cost: float
    violation: float
    success: bool
    warm_s: list[float] = field(default_factory=list)
    warm_iterations: int = -1
    note: str = ""

    @property
    def median(self) -> float:
        """Median solve time [s]."""
        return statistics.median(self.solve_s)


def _timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


class Toolkit:
    """The toolkit behind the peers' interface: ``solve()`` is ``problem.solve(guess=...)``
    timed end to end (the OcpResult, violations and cost terms included)."""

    note = "ocp.problems"

    def __init__(self, ours: Ours, mode: str) -> None:
        self.ours = ours
        self.name = f"arpo toolkit ({mode})"
        self.prob = ours.build(mode)
        self.note = self.prob.nlp.build_report.note
        self.last: OcpResult | None = None
        self.outside: list[float] = []  # end-to-end minus the nlpsol call, per solve [s]

    def solve(self) -> PeerSolution:
        """One cold solve from the toolkit's guess."""
        dt, r = _timed(lambda: self.ours.solve(self.prob))
        self.last = r
        self.outside.append(dt - r.solve_time)
        return PeerSolution(r.X.T, r.U.T, r.iterations, r.success, r.status, dt)  # peers' layout

    def warm(self, repeat: int) -> tuple[list[float], int]:
        """``repeat`` timed warm re-solves from the last result (after one untimed one,
        which builds the warm-start solver)."""
        assert self.last is not None
        res = self.last
        self.ours.warm(self.prob, res)
        times, it = [], -1
        for _ in range(repeat):
            dt, w = _timed(lambda: self.ours.warm(self.prob, res))
            times.append(dt)
            it = w.iterations
        return times, it


def _peer(key: str, case: OcpCase) -> tuple[float, Any] | None:
    """Build one peer (timed); ``None`` with a printed reason if it cannot run."""
    module, label, kwargs = PEERS[key]
    try:
        mod = importlib.import_module(f"peers.{module}")
        reason = mod.available()
    except ImportError as exc:
        reason = f"cannot import peers.{module}: {exc}"
    if reason is not None:
        print(f"  [skip] {label}: {reason}")
        return None
    try:
        return _timed(lambda: mod.build(case, **kwargs))
    except Exception as exc:  # a peer's failure must not stop the benchmark
        print(f"  [fail] {label}: build: {type(exc).__name__}: "
              f"{str(exc).strip().splitlines()[-1]}")  # fmt: skip
        return None


def prime_compiled(ours: Ours) -> float:
    """Compile the stage library of ``ours`` into the cache (untimed by the tables) [s]."""
    t0 = time.perf_counter()
    ours.build("compiled")
    return time.perf_counter() - t0


def run_problem(
    case: OcpCase, ours: Ours, peers: list[str], repeat: int, builds: list[str]
) -> list[Row]:
    """Build every solver, solve each once (untimed but for the build's share), then
    ``repeat`` rounds in which every solver solves once (round robin: a change of machine
    load hits all of them alike), then the toolkit's warm re-solves (first build mode).

    The ``compiled`` build is timed with its library already in the cache (a second run:
    :func:`prime_compiled` compiled it before), the compilation reported in its note."""
    built: list[tuple[float, Any]] = []
    for mode in builds:
        compile_s = prime_compiled(ours) if mode == "compiled" else 0.0
        b = _timed(lambda m=mode: Toolkit(ours, m))  # type: ignore[misc]
        if mode == "compiled":
            b[1].note += f"; compiled once before: {compile_s:.1f} s"
        built.append(b)
    for key in peers:
        b = _peer(key, case)
        if b is not None:
            built.append(b)
    alive: list[tuple[float, Any, PeerSolution]] = []
    for build_s, solver in built:
        try:
            alive.append((build_s, solver, solver.solve()))
        except Exception as exc:  # a peer's failure must not stop the benchmark
            print(f"  [fail] {solver.name}: solve: {type(exc).__name__}: "
                  f"{str(exc).strip().splitlines()[-1]}")  # fmt: skip
    times: list[list[float]] = [[] for _ in alive]
    last: list[PeerSolution] = [a[2] for a in alive]
    # as timeit does: no garbage collection inside the timed solves (the peers' cyclic
    # garbage would otherwise be collected inside whichever solve happens to trigger it)
    gc.collect()
    gc.disable()
    try:
        for _ in range(repeat):
            for i, (_, solver, _) in enumerate(alive):
                last[i] = solver.solve()
                times[i].append(last[i].solve_s)
    finally:
        gc.enable()
    rows = []
    for (build_s, solver, first), ts, sol in zip(alive, times, last, strict=True):
        # Opti and rockit create the nlpsol in their first solve: that share is build time
        build = build_s + max(0.0, first.solve_s - statistics.median(ts))
        rows.append(Row(solver.name, build, ts, sol.iterations, case.cost(sol.U),
                        case.violation(sol.X, sol.U), sol.success, note=solver.note))  # fmt: skip
    tk = alive[0][1] if alive else None
    if isinstance(tk, Toolkit):
        rows[0].note += (f" (outside nlpsol: "
                         f"{statistics.median(tk.outside[1:]) * 1e3:.2f} ms/solve)")  # fmt: skip
        gc.collect()
        gc.disable()
        try:
            rows[0].warm_s, rows[0].warm_iterations = tk.warm(repeat)
        finally:
            gc.enable()
    return rows


def _ms(s: float) -> str:
    return f"{s * 1e3:9.2f}"


def print_table(title: str, rows: list[Row]) -> None:
    """The per-problem table and the cost-agreement verdicts."""
    ref = rows[0]
    print(f"\n{title}")
    head = (f"{'solver':<24} {'build s':>8} {'solve ms':>9} {'warm ms':>9} {'iter':>5} "
            f"{'cost':>16} {'rel.diff':>9} {'viol':>8} {'x solve':>8} {'x build':>8}  "
            "note")  # fmt: skip
    print(head)
    print("-" * len(head))
    for r in rows:
        warm = _ms(statistics.median(r.warm_s)) if r.warm_s else f"{'-':>9}"
        it = f"{r.iterations}" + (f"/{r.warm_iterations}" if r.warm_iterations >= 0 else "")
        rel = (r.cost - ref.cost) / abs(ref.cost)
        flag = "" if r.success else " NOT CONVERGED"
        print(f"{r.name:<24} {r.build_s:>8.3f} {_ms(r.median)} {warm} {it:>5} "
              f"{r.cost:>16.10g} {rel:>9.1e} {r.violation:>8.1e} {r.median / ref.median:>8.2f} "
              f"{r.build_s / ref.build_s:>8.2f}  {r.note}{flag}")  # fmt: skip
    peers = [r for r in rows if not r.name.startswith("arpo toolkit")]
    for r in rows:
        if r.name.startswith("arpo toolkit") and peers:
            total = r.build_s + r.median
            vs = ", ".join(f"{p.name} {(p.build_s + p.median) / total:.1f}x" for p in peers)
            print(f"{r.name}: build + one solve {total:.2f} s; the peers take: {vs}")
    bad = [r for r in rows if abs(r.cost - ref.cost) > COST_RTOL * abs(ref.cost) or not r.success]
    if not bad:
        print(f"all costs agree with the toolkit's to {COST_RTOL:g} relative")
    for r in bad:
        why = "did not converge" if not r.success else (
            "converged to a different point" if r.violation < 1e-6
            else f"its solution violates a constraint by {r.violation:.2g} (scaled)")
        print(f"DISAGREES: {r.name}: cost {r.cost:.10g} vs {ref.cost:.10g} ({why})")


def sweep(Ns: list[int], repeat: int, builds: list[str]) -> None:
    """CW solve time against N: toolkit and hand-written SX."""
    print("\nCW transfer, solve time vs N (median of cold solves; RK4 x 2; IPOPT 1 iteration)")
    head = (f"{'N':>5} {'build ours s':>12} {'build SX s':>10} {'ours ms':>9} {'SX ms':>9} "
            f"{'ours/N us':>10} {'SX/N us':>9} {'ours/SX':>8}")  # fmt: skip
    print(head)
    print("-" * len(head))
    ours_t, sx_t = [], []
    for N in Ns:
        case, ours = cw_case(N)
        rows = run_problem(case, ours, ["sx"], repeat, builds[:1])
        o, x = rows[0], rows[1]
        ours_t.append(o.median)
        sx_t.append(x.median)
        print(f"{N:>5} {o.build_s:>12.3f} {x.build_s:>10.3f} {_ms(o.median)} {_ms(x.median)} "
              f"{o.median / N * 1e6:>10.1f} {x.median / N * 1e6:>9.1f} "
              f"{o.median / x.median:>8.2f}")  # fmt: skip
    if len(Ns) > 1:
        lN = np.log(np.asarray(Ns, dtype=float))
        k_o = np.polyfit(lN, np.log(ours_t), 1)[0]
        k_x = np.polyfit(lN, np.log(sx_t), 1)[0]
        print(f"solve time ~ N^k, least squares over N = {Ns[0]}..{Ns[-1]}: toolkit "
              f"({builds[0]}) k = {k_o:.2f}, hand-written SX k = {k_x:.2f}")


def profile(case: OcpCase, ours: Ours, repeat: int) -> None:
    """cProfile of the toolkit's cold solves: where the time outside IPOPT goes."""
    prob = ours.build("stages")
    ours.solve(prob)
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(repeat):
        ours.solve(prob)
    pr.disable()
    buf = io.StringIO()
    pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(12)
    print(f"\nprofile of {repeat} toolkit solves, {case.name} (sorted by own time)")
    print("\n".join(buf.getvalue().splitlines()[:40]))


def main(argv: list[str] | None = None) -> None:
    """Parse the options, run the tables and the sweep."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", default="cw,docking", help="comma list of: cw, docking")
    ap.add_argument("--peers", default=",".join(PEERS), help=f"comma list of: {', '.join(PEERS)}")
    ap.add_argument("--repeat", type=int, default=5,
                    help="timed solves per solver (docking; the CW problem does 5x as many)")
    ap.add_argument("--N", type=int, default=40, help="intervals of the comparison tables")
    ap.add_argument("--sweep", default="50,100,200,400,800", help="N values of the CW sweep")
    ap.add_argument("--no-sweep", action="store_true")
    ap.add_argument("--profile", action="store_true", help="cProfile the toolkit's solves")
    ap.add_argument("--builds", default="stages,compiled,flat",
                    help="the toolkit's build modes, one row each (first: warm re-solves, "
                    "sweep): stages, compiled, flat")  # fmt: skip
    args = ap.parse_args(argv)
    builds = [b.strip() for b in args.builds.split(",") if b.strip()]
    if "compiled" in builds:
        # a private cache of this run: 'compiled' is timed after one compilation here
        os.environ.pop("ARPO_NO_CACHE", None)
        os.environ["ARPO_CACHE"] = tempfile.mkdtemp(prefix="arpo-bench-cache-")
    # casadi 3.8 announces a numpy-interop change once when rockit / do-mpc call numpy on it
    warnings.filterwarnings("ignore", message=r"(?s).*setNumpyMode", category=FutureWarning)
    problems = [p.strip() for p in args.problems.split(",") if p.strip()]
    peers = [p.strip() for p in args.peers.split(",") if p.strip()]
    for name in problems:
        if name not in CASES:
            ap.error(f"unknown problem {name!r}; choose from {sorted(CASES)}")
    for key in peers:
        if key not in PEERS:
            ap.error(f"unknown peer {key!r}; choose from {sorted(PEERS)}")
    print(f"casadi {ca.CasadiMeta.version()}, python {sys.version.split()[0]}; IPOPT options "
          f"{ipopt_options()}")  # fmt: skip
    t_start = time.perf_counter()
    for name in problems:
        case, ours = CASES[name](args.N)
        print(f"\n== {case.name}: nx = {case.nx}, nu = {case.nu}, T = {case.T:g} s, RK4 x "
              f"{case.n_substeps}, {args.repeat * REPEAT_FACTOR[name]} timed solves")  # fmt: skip
        rows = run_problem(case, ours, peers, args.repeat * REPEAT_FACTOR[name], builds)
        print_table(f"{case.name}: cold solves from the same guess (warm: toolkit re-solve "
                    "from its own solution)", rows)  # fmt: skip
        if args.profile:
            profile(case, ours, args.repeat)
    if not args.no_sweep:
        sweep([int(n) for n in args.sweep.split(",")], args.repeat * REPEAT_FACTOR["cw"], builds)
    print(f"\ntotal wall time {time.perf_counter() - t_start:.0f} s")


if __name__ == "__main__":
    main()
