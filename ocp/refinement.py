"""Mesh refinement driven by the CVODES defect of every interval (h, p or hp).

After a solve, each interval's controls are re-simulated with CVODES from the NLP's own
node ``x_k`` over the interval (tolerances 1e-10), and the interval's *defect* is

    e_k = max_i |x_CVODES(t_{k+1}; x_k, u_k)_i - x_{k+1,i}| / s_i

with ``s`` the problem's state scaling (:meth:`ocp.problem.OptimalControlProblem.scaling`):
the local error of the discretisation, in the NLP's own units; the path constraints are
checked between the nodes too (:func:`interval_violations`). While ``max_k e_k`` exceeds
:attr:`RefinementOptions.defect_tol` or a path constraint is violated between the nodes by
more than :attr:`RefinementOptions.constraint_tol`, the mesh is refined and the problem
re-solved from the previous solution interpolated onto it. Once both are within tolerance
the objective is checked: the intervals next to a control switch are split (the error of
piecewise-constant controls sits there; every interval when nothing switches) and the
loop ends when the objective changed by at most :attr:`RefinementOptions.objective_rtol`
(relative) in that step (Betts,
*Practical Methods for Optimal Control*, 2nd ed., SIAM 2010, sec. 4.7.5-4.7.6; Patterson &
Rao, "A ph mesh refinement method for optimal control", OCAM 36 (2015) 398-421):

* ``h``: interval ``k`` with ``e_k > tol`` is cut into
  ``n_k = ceil((e_k / tol)^(1 / (q + 1)))`` equal parts (``2 <= n_k <= max_split``), ``q``
  the scheme's order (RK: its classical order; collocation: Radau ``2d - 1``, Legendre
  ``2d``): the local error of an order-``q`` step scales with ``h^(q+1)``;
* ``p`` (collocation): the degree is raised by one on the same mesh (the engine's
  collocation has one degree for every interval, so p acts on the whole mesh);
* ``hp`` (default): ``p`` when a collocation scheme below degree 5 has at least
  :attr:`RefinementOptions.p_fraction` of its intervals over the tolerance (smooth error
  spread over the horizon), ``h`` otherwise (localised error: switches, corners).

A refined mesh is non-uniform; the engine's grid is uniform, so each re-solve transcribes
the problem time-warped onto the mesh (:mod:`ocp.mesh`). A split mesh is re-solved from a
primal-dual start (the previous solution and its multipliers carried onto the new
intervals, :func:`_dual_start`; IPOPT in warm-start mode): without the multipliers IPOPT
restarts from the interior and, on non-convex problems, may end in another local minimum
(measured on Michael et al.'s docking: 171.94 s -> 173.26 s on one split; with them it
stays, 171.85 s). A re-solve whose objective rises above the coarser mesh's by more than
:attr:`RefinementOptions.basin_rtol` is retried from the primal alone, then with a small
initial barrier, and the previous solution is kept if every attempt does. Every solve of
the loop is one row of :attr:`RefinedSolution.history`.

The loop (:func:`_refinement_loop`) runs over phases: one here, every phase of a
:class:`~ocp.phases.MultiPhaseProblem` in :mod:`ocp.refinement_phases` (each phase with its
own mesh, scheme, dynamics, defects and violations; a history row then carries one
:class:`PhaseStep` per phase).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from dynamics.hints import Arr, ParseableEnum
from dynamics.integrators import cvodes_integrator
from ocp.collocation import CollocationScheme, DirectCollocation
from ocp.errors import OcpDefinitionError
from ocp.initial_guess import InitialGuess
from ocp.mesh import MESH_OFFSET, MESH_STRETCH, Mesh, warp_time
from ocp.multiple_shooting import MultipleShooting
from ocp.problem import ConstraintKind, OptimalControlProblem
from ocp.result import OcpResult
from ocp.solvers import SolverConfig, SolverKind
from ocp.transcription import BuildMode, TranscribedOcp, Transcription


class RefinementStrategy(ParseableEnum, error=OcpDefinitionError, label="refinement strategy"):
    """How intervals over the defect tolerance are refined (module docstring)."""

    H = "h"  #: split the intervals over the tolerance
    P = "p"  #: raise the collocation degree (multiple shooting: falls back to h)
    HP = "hp"  #: p when the error is spread over the mesh, h when it is localised


@dataclass(frozen=True)
class RefinementOptions:
    """Tolerances and limits of :func:`refine_mesh`.

    Attributes:
        defect_tol: largest accepted interval defect ``e_k`` (dimensionless: states
            divided by their scaling), > 0.
        constraint_tol: largest accepted path-constraint violation between the nodes
            (scaled like the NLP's rows, :func:`interval_violations`), > 0.
        objective_rtol: largest accepted relative change of the objective between the
            last two meshes, > 0.
        max_iterations: re-solves at most (>= 1).
        max_intervals: the mesh never grows beyond this many intervals.
        strategy: :class:`RefinementStrategy` or its name.
        max_split: an interval is cut into at most this many parts per iteration (>= 2).
        p_fraction: ``hp``: share of intervals over the tolerance above which the degree
            is raised instead (0 < p_fraction <= 1).
        switch_fraction: with every defect within the tolerance but the objective still
            changing, the intervals next to a control jump larger than this fraction of
            the control's bound range are split (0 < switch_fraction <= 1).
        basin_rtol: a re-solve whose objective exceeds the previous mesh's by more than
            this (relative) left the previous solution's basin (a minimum over a refined
            mesh is not above the coarse one by more than what the discretisation error
            and the path constraints newly enforced between the old nodes add: keep it
            above that; measured: 1.8e-3 when a keep-out violated by 4e-2 between two
            nodes was resolved, 7.7e-3 and 1.2e-2 for jumps to other minima): it
            is retried once with IPOPT's barrier started small (:data:`STAY_IPOPT`), and if
            it still does the previous solution is kept and the loop stops.
    """

    defect_tol: float = 1e-6
    constraint_tol: float = 1e-6
    objective_rtol: float = 1e-5
    max_iterations: int = 4
    max_intervals: int = 2000
    strategy: RefinementStrategy | str = RefinementStrategy.HP
    max_split: int = 4
    p_fraction: float = 0.5
    switch_fraction: float = 0.1
    basin_rtol: float = 5e-3

    def __post_init__(self) -> None:
        for name in ("defect_tol", "constraint_tol", "objective_rtol", "basin_rtol"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0.0):
                raise OcpDefinitionError(
                    f"RefinementOptions.{name} = {getattr(self, name)!r} must be a finite "
                    "number > 0 (e.g. 1e-6)"
                )
        for name, lo in (("max_iterations", 1), ("max_intervals", 2), ("max_split", 2)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise OcpDefinitionError(
                    f"RefinementOptions.{name} = {v!r} must be an integer >= {lo}"
                )
        for name in ("p_fraction", "switch_fraction"):
            if not 0.0 < float(getattr(self, name)) <= 1.0:
                raise OcpDefinitionError(
                    f"RefinementOptions.{name} = {getattr(self, name)!r} must lie in (0, 1]"
                )
        object.__setattr__(self, "strategy", RefinementStrategy.parse(self.strategy))


@dataclass(frozen=True)
class RefinementStep:
    """One solve of the refinement loop and what it led to.

    Attributes:
        iteration: 0 for the solve the loop started from.
        N: intervals of the mesh; degree: collocation degree (``None``: multiple shooting).
        max_defect: ``max_k e_k`` of this solution; worst_interval: its ``k``.
        max_violation: largest path-constraint violation between the nodes (scaled).
        intervals_over: how many intervals exceed the defect or constraint tolerance.
        objective: the solve's objective (SI); T: its horizon [s].
        solver_iterations, solve_time_s: the NLP solver's iterations and wall time [s].
        success: whether the solver converged.
        action: what was done next (``"split 12 intervals -> N = 60"``, ``"degree 3 -> 4"``,
            ``"converged"``, or why the loop stopped).
        phases: one :class:`PhaseStep` per phase of a multi-phase refinement (empty for a
            single phase; then ``N`` is the phases' total, ``degree`` the largest, the
            defect, violation and worst interval over every phase end to end, ``action``
            one clause per phase).
    """

    iteration: int
    N: int
    degree: int | None
    max_defect: float
    max_violation: float
    worst_interval: int
    intervals_over: int
    objective: float
    T: float
    solver_iterations: int
    solve_time_s: float
    success: bool
    action: str
    phases: tuple[PhaseStep, ...] = ()

    def line(self) -> str:
        """One row of :meth:`RefinedSolution.summary` (and one indented row per phase)."""
        deg = "-" if self.degree is None else str(self.degree)
        head = (f"{self.iteration:4d} {self.N:6d} {deg:>3s} {self.max_defect:10.3e} "
                f"{self.max_violation:9.2e} "
                f"{self.intervals_over:5d} {self.objective:16.10g} {self.T:12.6f} "
                f"{self.solver_iterations:5d} {self.solve_time_s:8.2f}  {self.action}")  # fmt: skip
        return "\n".join([head] + [p.line() for p in self.phases])


@dataclass(frozen=True)
class PhaseStep:
    """One phase of a multi-phase solve in the refinement history (:func:`refine_phases`).

    Attributes:
        name: the phase's name.
        N: its intervals; degree: its collocation degree (``None``: multiple shooting).
        max_defect: its largest interval defect ``e_k`` (scaled states, dimensionless).
        max_violation: its largest path-constraint violation between the nodes (scaled).
        intervals_over: its intervals over the defect or constraint tolerance.
        objective: its share of the objective (SI); T: its duration [s].
    """

    name: str
    N: int
    degree: int | None
    max_defect: float
    max_violation: float
    intervals_over: int
    objective: float
    T: float

    def line(self) -> str:
        """The phase's row under its solve's row of the history table."""
        deg = "-" if self.degree is None else str(self.degree)
        return (f"     {self.N:6d} {deg:>3s} {self.max_defect:10.3e} {self.max_violation:9.2e} "
                f"{self.intervals_over:5d} {self.objective:16.10g} {self.T:12.6f}"
                f"                  phase {self.name}")  # fmt: skip


HISTORY_HEADER = ("iter      N deg max defect violation  over        objective          T s  iter"
                  "  solve s  next")  # fmt: skip


@dataclass(frozen=True, eq=False)
class RefinedSolution:
    """The last solution of a refinement loop, on its (possibly non-uniform) mesh.

    Attributes:
        result: the last successful solve (its NLP is time-warped unless the mesh never
            changed: then ``result.t`` is physical; use :attr:`t` in any case).
        mesh: its mesh (node fractions of the horizon).
        history: every solve of the loop, first to last (:class:`RefinementStep`).
        converged: whether the defect and objective tolerances were met.
        defects: ``e_k`` per interval of :attr:`result`, ``(N,)``.
        initial_mesh: the mesh the loop started from (``None``: not recorded).
        initial_defects: ``e_k`` per interval of the solve it started from (``None``: not
            recorded), so that the defects before and after can be compared.
        phase_names, phase_intervals: when the mesh is the phases of a multi-phase problem
            placed end to end (:meth:`ocp.refinement_phases.RefinedPhases.on_one_grid`),
            the phases' names and their intervals on :attr:`mesh`, in order (empty for a
            single phase).
    """

    result: OcpResult
    mesh: Mesh
    history: tuple[RefinementStep, ...]
    converged: bool
    defects: Arr
    initial_mesh: Mesh | None = None
    initial_defects: Arr | None = None
    phase_names: tuple[str, ...] = ()
    phase_intervals: tuple[int, ...] = ()

    @property
    def T(self) -> float:
        """Horizon [s]."""
        return self.result.T

    @property
    def t(self) -> Arr:
        """Physical node times [s], ``(N + 1,)``."""
        return self.mesh.times(self.result.T)

    @property
    def X(self) -> Arr:
        """Node states ``(N + 1, nx)``."""
        return self.result.X

    @property
    def U(self) -> Arr:
        """Controls per interval ``(N, nu)``, held on ``[t_k, t_{k+1})``."""
        return self.result.U

    @property
    def cost(self) -> float:
        """Objective (SI)."""
        return self.result.cost

    def sample(self, t: Any) -> tuple[Arr, Arr, Arr]:
        """``(states, controls, aux)`` at physical times ``t`` [s] in ``[0, T]``."""
        s = self.result.sample(self.mesh.uniform_time(np.asarray(t, dtype=float), self.T))
        return s.states, s.controls, s.aux

    def as_guess(self) -> InitialGuess:
        """This trajectory as an :class:`InitialGuess` in physical time (nodes and the
        interval midpoints, controls held)."""
        return _guess_in(self, self.mesh, physical=True)

    def summary(self) -> str:
        """The refinement history as a table, one solve per row."""
        state = "converged" if self.converged else "NOT converged"
        rows = [HISTORY_HEADER] + [s.line() for s in self.history]
        return (f"mesh refinement {state}: N = {self.mesh.N}, max defect "
                f"{float(np.max(self.defects)):.3e}\n" + "\n".join(rows))  # fmt: skip


def interval_defects(result: OcpResult, abstol: float = 1e-10, reltol: float = 1e-10) -> Arr:
    """``e_k`` of the module docstring for every interval of ``result``, ``(N,)``.

    CVODES integrates the NLP's own ODE (time-warped ones included) from each node with the
    interval's control and ODE parameter, all intervals in one mapped call.
    """
    nlp = result.nlp
    prob, N = nlp.problem, nlp.N
    h = result.T / N
    Pi = nlp._node_param_matrix(result.parameters)
    P = np.column_stack([np.asarray(nlp._p_ode_fn(Pi[:, k]), dtype=float).reshape(-1)
                         for k in range(N)]) if prob.np_ode else np.zeros((0, N))  # fmt: skip
    F = cvodes_integrator("interval_defect", prob.ode, h, abstol=abstol, reltol=reltol)
    U = result.U.T if prob.nu else np.zeros((0, N))
    xf = np.asarray(F.map(N)(x0=result.X[:-1].T, u=U, p=P)["xf"], dtype=float)
    scale = nlp.scaling.states
    return np.asarray(np.max(np.abs(xf.T - result.X[1:]) / scale, axis=1), dtype=float)


def interval_violations(result: OcpResult, points: int = 4, abstol: float = 1e-10,
                        reltol: float = 1e-10) -> Arr:
    """Largest scaled path-constraint violation inside each interval, ``(N,)`` (>= 0).

    Each interval's controls are re-simulated with CVODES from its node to ``points``
    equally spaced interior times (the nodes themselves are the NLP's rows); every path
    group is evaluated there with the interval's control and the parameters of each of its
    two nodes, and the smaller violation ``max(lb - g, g - ub, 0) / scale`` of the two is
    kept (a group switched off at one node is off inside): what the nodes alone miss.
    """
    nlp = result.nlp
    prob, N = nlp.problem, nlp.N
    groups = [c for c in prob.constraints if c.kind is ConstraintKind.PATH]
    if not groups:
        return np.zeros(N)
    h = result.T / N
    frac = np.arange(1, points + 1) / (points + 1)
    Pi = nlp._node_param_matrix(result.parameters)
    P = np.column_stack([np.asarray(nlp._p_ode_fn(Pi[:, k]), dtype=float).reshape(-1)
                         for k in range(N)]) if prob.np_ode else np.zeros((0, N))  # fmt: skip
    F = cvodes_integrator("interval_path", prob.ode, np.concatenate([[0.0], frac * h]),
                          abstol=abstol, reltol=reltol)  # fmt: skip
    U = result.U.T if prob.nu else np.zeros((0, N))
    Xs = np.asarray(F.map(N)(x0=result.X[:-1].T, u=np.repeat(U, points, axis=1),
                             p=P)["xf"], dtype=float)  # fmt: skip
    expr = ca.vertcat(*[c.expr for c in groups])
    lb = np.concatenate([c.lb for c in groups])
    ub = np.concatenate([c.ub for c in groups])
    sc = np.concatenate([c.scale for c in groups])
    g = ca.Function("path", [prob.x, prob.u, prob.aux, prob.t, prob.T, prob.p], [expr])
    M = N * points
    kk = np.repeat(np.arange(N), points)
    tt = (kk + np.tile(frac, N)) * h
    Um = result.U[kk].T if prob.nu else np.zeros((0, M))
    Am = result.aux[kk].T if prob.n_aux else np.zeros((0, M))
    gm = g.map(M)
    viol = np.full(M, np.inf)
    # a group counts inside the interval where both of its nodes enforce it (a per-node
    # switch that turns it off at node k + 1 turns it off inside)
    for node in (kk, kk + 1):
        gv = np.asarray(gm(Xs, Um, Am, tt, result.T, Pi[:, node]), dtype=float)
        over = np.maximum(np.maximum(lb[:, None] - gv, gv - ub[:, None]), 0.0) / sc[:, None]
        viol = np.minimum(viol, np.max(over, axis=0))
    out = np.zeros(N)
    np.maximum.at(out, kk, viol)
    return out


def scheme_order(tr: Transcription) -> int:
    """Order ``q`` at the nodes of a scheme (module docstring); custom steps count as 2."""
    if isinstance(tr, DirectCollocation):
        return 2 * tr.degree - (1 if tr.scheme is CollocationScheme.RADAU else 0)
    if isinstance(tr, MultipleShooting) and tr.step is None:
        return int(tr.method.tableau.order)
    return 2


def warped_step(step: ca.Function) -> ca.Function:
    """A custom one-step map ``step(x0, u, p, dt)`` of an ODE ``f`` as the map of the
    time-warped ODE ``sigma f`` (:func:`ocp.mesh.warp_time`, ``p_w = [p; sigma]``):
    ``step(x0, u, p, sigma dt)``, exact because the ODE contract has no explicit time
    (the same flow over the physical length ``sigma dt``). A Lie-group step stays one."""
    sym: Any = ca.SX if step.is_a("SXFunction") else ca.MX
    x0, u = sym.sym("x0", step.numel_in("x0")), sym.sym("u", step.numel_in("u"))
    p, dt = sym.sym("p", step.numel_in("p") + 1), sym.sym("dt")
    xf = step(x0=x0, u=u, p=p[:-1], dt=p[-1] * dt)["xf"]
    return ca.Function(f"{step.name()}_warped", [x0, u, p, dt], [xf],
                       ["x0", "u", "p", "dt"], ["xf"])  # fmt: skip


def resized(tr: Transcription, N: int, degree: int | None = None) -> Transcription:
    """A transcription like ``tr`` on ``N`` intervals (collocation: of ``degree``) for the
    time-warped problem every re-solve transcribes (:func:`prob_copy`): a custom step
    (a Lie-group map) is :func:`warped_step` of ``tr``'s own unwarped one."""
    if isinstance(tr, DirectCollocation):
        return DirectCollocation(N, degree=degree or tr.degree, scheme=tr.scheme)
    if isinstance(tr, MultipleShooting):
        base = tr._unwarped_step if tr._unwarped_step is not None else tr.step
        step = None if base is None else warped_step(base)
        out = MultipleShooting(N, n_substeps=tr.n_substeps, method=tr.method, step=step)
        out._lie = tr._lie
        out._unwarped_step = base
        return out
    raise OcpDefinitionError(
        f"mesh refinement knows MultipleShooting and DirectCollocation, got {type(tr).__name__}"
    )


def _guess_in(sol: RefinedSolution, mesh: Mesh, *, physical: bool) -> InitialGuess:
    """``sol`` sampled on ``mesh``'s nodes and midpoints; the time axis is physical or the
    uniform time of a problem warped onto ``mesh``."""
    T, N = sol.T, mesh.N
    tau = mesh.fractions
    mid = 0.5 * (tau[:-1] + tau[1:])
    frac = np.sort(np.concatenate([tau, mid]))
    X, U, A = sol.sample(frac * T)
    k = np.clip(np.searchsorted(tau, frac, side="right") - 1, 0, N - 1)
    # each sample's control is that of the NEW interval holding it (a split never straddles
    # an old interval, so this is the old interval's control)
    U = np.asarray(U, dtype=float)[np.searchsorted(frac, mid[k])]
    A = np.asarray(A, dtype=float)[np.searchsorted(frac, mid[k])]
    if physical:
        t = frac * T
    else:
        u_nodes = np.linspace(0.0, 1.0, N + 1)
        t = np.interp(frac, tau, u_nodes) * T
    return InitialGuess(t, X, U if U.shape[1] else None, A if A.shape[1] else None)


def _next(tr: Transcription, mesh: Mesh, d: Arr, v: Arr, opts: RefinementOptions
          ) -> tuple[Mesh, int | None, str]:  # fmt: skip
    """The refined mesh and degree, and the action's description (an interval violating a
    path constraint between its nodes is split in two at least)."""
    tol = opts.defect_tol
    over = (d > tol) | (v > opts.constraint_tol)
    deg = tr.degree if isinstance(tr, DirectCollocation) else None
    p_ok = deg is not None and deg < 5
    strat = RefinementStrategy.parse(opts.strategy)
    if p_ok and deg is not None and (strat is RefinementStrategy.P or (
            strat is RefinementStrategy.HP and np.mean(over) >= opts.p_fraction)):  # fmt: skip
        return mesh, deg + 1, f"degree {deg} -> {deg + 1}"
    q = scheme_order(tr)
    pieces = np.ones(mesh.N, dtype=int)
    ratio = np.maximum(d[over] / tol, 1.0 + 1e-12)
    pieces[over] = np.clip(np.ceil(ratio ** (1.0 / (q + 1))), 2, opts.max_split).astype(int)
    new = mesh.split(pieces)
    return new, deg, f"split {int(np.sum(over))} intervals -> N = {new.N}"


#: IPOPT options of the retry of a re-solve that left the previous solution's basin: the
#: barrier starts small and the start is barely pushed off its bounds, so IPOPT begins at
#: the previous solution interpolated instead of deep in the interior.
STAY_IPOPT: dict[str, Any] = {"mu_init": 1e-5, "bound_push": 1e-8, "bound_frac": 1e-8}


def _left_basin(obj: float, prev: float, opts: RefinementOptions) -> bool:
    """A refined mesh holds the coarse mesh's controls, so its optimum is not above the
    coarse one by more than the discretisation error: a larger rise is another basin."""
    return obj > prev + opts.basin_rtol * max(abs(prev), 1e-12)


def prob_copy(declare: Callable[[], OptimalControlProblem]) -> OptimalControlProblem:
    """A fresh declaration, time-warped (what every re-solve transcribes)."""
    prob = declare()
    warp_time(prob)
    return prob


def _rel(obj: float, prev: float | None) -> str:
    if prev is None:
        return "not measured yet"
    return f"{abs(obj - prev) / max(abs(obj), 1e-12):.2e}"


def _split_switches(res: OcpResult, mesh: Mesh, opts: RefinementOptions) -> Mesh:
    """Every interval next to a control switch cut in two (all of them when the controls
    do not switch): the objective error of piecewise-constant controls is where they jump.

    A switch: a control component changes between neighbouring intervals by more than
    :attr:`RefinementOptions.switch_fraction` of its bound range (of its scaling when
    unbounded).
    """
    prob = res.nlp.problem
    U = res.U
    if U.shape[0] < 2 or not prob.nu:
        return mesh.split(np.full(mesh.N, 2))
    span = prob.control_ub - prob.control_lb
    span = np.where(np.isfinite(span) & (span > 0.0), span, res.nlp.scaling.controls)
    jump = np.any(np.abs(np.diff(U, axis=0)) > opts.switch_fraction * span, axis=1)
    near = np.zeros(mesh.N, dtype=bool)
    near[:-1] |= jump
    near[1:] |= jump
    if not near.any():
        near[:] = True
    return mesh.split(np.where(near, 2, 1))


def _dual_start(old: OcpResult, old_mesh: Mesh, new_mesh: Mesh, nlp: TranscribedOcp,
                w0: Arr) -> OcpResult:
    """A primal-dual start of ``nlp`` (``new_mesh`` splits ``old_mesh``, same scheme) from
    ``old``'s multipliers, as :meth:`~ocp.transcription.TranscribedOcp.solve` takes a warm
    start: the gap rows' (the costate at the interval ends) interpolated in time, the path
    rows' and the controls' bound multipliers of each new interval its parent's times the
    width ratio (they weight ``h_k`` terms of the Lagrangian), the initial and terminal rows
    copied, the state bounds' at new interior nodes zero."""
    nm = nlp._model
    N0, N1 = old_mesh.N, new_mesh.N
    ng, n_gap, n_init, nz, ns = nm.ng, nm.n_gap, nm.n_init, nm.nz, nm.ns

    def rest(k: int) -> slice:
        start = k * ng + n_init
        return slice(start + n_gap, start + ng) if k else slice(n_gap + n_init, ng + n_init)

    def gap(k: int) -> slice:
        start = k * ng + (n_init if k else 0)
        return slice(start, start + n_gap)

    tau0, tau1 = old_mesh.fractions, new_mesh.fractions
    parent = np.clip(np.searchsorted(tau0, tau1[:-1], side="right") - 1, 0, N0 - 1)
    ratio = new_mesh.widths / old_mesh.widths[parent]
    lg0, lx0 = old.lam_g, old.lam_x
    lg = np.zeros(nm.n_g)
    lx = np.zeros(nm.n_w)
    lg[n_gap : n_gap + n_init] = lg0[n_gap : n_gap + n_init]
    lg[N1 * ng + n_init :] = lg0[N0 * ng + n_init :]
    for j in range(N1):
        k = int(parent[j])
        end = tau1[j + 1]
        phi = (end - tau0[k]) / (tau0[k + 1] - tau0[k])
        before = lg0[gap(k - 1)] if k else lg0[gap(0)]
        lg[gap(j)] = (1.0 - phi) * before + phi * lg0[gap(k)]
        lg[rest(j)] = ratio[j] * lg0[rest(k)]
        lx[j * nz + ns : (j + 1) * nz] = ratio[j] * lx0[k * nz + ns : (k + 1) * nz]
        at_old = np.isclose(tau0, tau1[j]).nonzero()[0]
        if at_old.size:
            m = int(at_old[0])
            lx[j * nz : j * nz + ns] = lx0[m * nz : m * nz + ns]
    lx[N1 * nz :] = lx0[N0 * nz :]
    return replace(old, nlp=nlp, w_scaled=w0, lam_x=lx, lam_g=lg)


def _outcome(label: str, res: OcpResult) -> str:
    return f"{label} -> {res.cost:.10g}" if res.success else f"{label} failed ({res.status})"


def _attempts(tries: list[tuple[str, Callable[[], Any], bool]], obj: float,
              opts: RefinementOptions) -> tuple[Any, str]:  # fmt: skip
    """Run the solve attempts in order; the first that converges without leaving the
    basin (:func:`_left_basin`) wins, except a last resort (third entry true), which ends
    the attempts either way. ``(result, note for the history)``."""
    notes: list[str] = []
    res: Any = None
    for label, solve, last_resort in tries:
        res = solve()
        if not last_resort and res.success and not _left_basin(res.cost, obj, opts):
            return res, ("; " + ", ".join(notes) + f", {label} used") if notes else ""
        notes.append(_outcome(label, res))
        if last_resort:
            break
    return res, "; " + ", ".join(notes)


def _resolve(
    declare: Callable[[], OptimalControlProblem], tr: Transcription, cfg: SolverConfig,
    build: BuildMode | str, nlp: TranscribedOcp, vals: Mapping[str, Any], guess: InitialGuess,
    old: OcpResult, old_mesh: Mesh, new_mesh: Mesh, same_scheme: bool, obj: float,
    opts: RefinementOptions,
) -> tuple[OcpResult, str]:
    """Solve the refined NLP; ``(result, note for the history)``.

    Attempts, the first that converges without leaving the basin (:func:`_left_basin`)
    wins: the primal-dual warm start of :func:`_dual_start` (same scheme and degree), the
    interpolated primal alone, and that with :data:`STAY_IPOPT`.
    """
    tries: list[tuple[str, Callable[[], Any], bool]] = []
    if same_scheme:
        w0 = nlp.guess_vector(guess)
        tries.append(("primal-dual warm start", lambda: nlp.solve(
            vals, warm_start=_dual_start(old, old_mesh, new_mesh, nlp, w0),
            allow_failure=True), False))  # fmt: skip
    tries.append(("primal start", lambda: nlp.solve(vals, guess=guess, allow_failure=True),
                  False))  # fmt: skip
    if cfg.kind is SolverKind.IPOPT:
        stay = replace(cfg, options={**dict(cfg.options), **STAY_IPOPT})
        tries.append(("small initial barrier", lambda: tr.transcribe(
            prob_copy(declare), stay, build=build).solve(vals, guess=guess,
                                                         allow_failure=True), True))  # fmt: skip
    return _attempts(tries, obj, opts)


class _Target:
    """What the refinement loop refines: one phase (:class:`_OnePhase`) or the phases of a
    multi-phase problem (:class:`_Phases`). ``cur`` is the target's solve: an
    :class:`~ocp.result.OcpResult`, or a :class:`~ocp.phases.MultiPhaseResult`."""

    names: tuple[str, ...] = ()

    def results(self, cur: Any) -> list[OcpResult]:
        """The phases' results of ``cur`` (one for a single phase)."""
        raise NotImplementedError

    def resolve(self, cur: Any, old: list[Mesh], new: list[Mesh], trs: list[Transcription],
                same_scheme: bool, obj: float, opts: RefinementOptions,
                ) -> tuple[Any, str]:  # fmt: skip
        """Transcribe on the meshes ``new`` with the schemes ``trs`` and solve warm."""
        raise NotImplementedError


class _OnePhase(_Target):
    def __init__(self, declare: Callable[[], OptimalControlProblem], cfg: SolverConfig,
                 parameters: Callable[[Mesh], Mapping[str, Any]],
                 build: BuildMode | str) -> None:  # fmt: skip
        self.declare, self.cfg, self.parameters, self.build = declare, cfg, parameters, build

    def results(self, cur: Any) -> list[OcpResult]:
        return [cur]

    def resolve(self, cur: Any, old: list[Mesh], new: list[Mesh], trs: list[Transcription],
                same_scheme: bool, obj: float, opts: RefinementOptions,
                ) -> tuple[Any, str]:  # fmt: skip
        tr, mesh = trs[0], new[0]
        nlp = tr.transcribe(prob_copy(self.declare), self.cfg, build=self.build)
        vals = dict(self.parameters(mesh))
        vals.update(mesh.warp_parameters())
        guess = _guess_in(RefinedSolution(cur, old[0], (), False, np.zeros(0)), mesh,
                          physical=False)  # fmt: skip
        return _resolve(self.declare, tr, self.cfg, self.build, nlp, vals, guess, cur, old[0],
                        mesh, same_scheme, obj, opts)  # fmt: skip


def _phase_label(names: tuple[str, ...], i: int) -> str:
    return f"{names[i]}: " if names else ""


def _refinement_loop(target: _Target, start: Any, meshes: list[Mesh],
                     trs: list[Transcription], opts: RefinementOptions,
                     ) -> tuple[Any, list[Mesh], tuple[RefinementStep, ...], bool,
                                list[Arr], list[Arr]]:  # fmt: skip
    """The one refinement loop of :func:`refine_mesh` and :func:`refine_phases` (module
    docstring), over the phases of ``target`` (each with its own mesh, scheme, defects and
    violations); ``(last solve, its meshes, history, converged, first defects, last
    defects)``, the defects one array per phase."""
    names = target.names
    cur = start
    history: list[RefinementStep] = []
    prev_obj: float | None = None
    checking = False  # whether the last re-solve was the objective check
    converged = False
    first_d = [interval_defects(r) for r in target.results(cur)]
    last_d = first_d
    for it in range(opts.max_iterations + 1):
        parts = target.results(cur)
        ds = first_d if it == 0 else [interval_defects(r) for r in parts]
        last_d = ds
        vs = [interval_violations(r) for r in parts]
        overs = [(d > opts.defect_tol) | (v > opts.constraint_tol)
                 for d, v in zip(ds, vs, strict=True)]  # fmt: skip
        over = int(sum(int(np.sum(o)) for o in overs))
        obj = cur.cost
        # the objective test compares the solves before and after a refinement aimed at
        # the controls (every defect and violation within tolerance, the intervals at the
        # control switches split): the error of piecewise-constant controls shows there
        settled = checking and prev_obj is not None and abs(obj - prev_obj) <= (
            opts.objective_rtol * max(abs(obj), 1e-12))  # fmt: skip
        degs = [tr.degree if isinstance(tr, DirectCollocation) else None for tr in trs]
        row = _step(it, meshes, degs, ds, vs, overs, obj, cur, parts, names)
        if over == 0 and settled:
            history.append(dataclasses.replace(row, action="converged"))
            converged = True
            break
        if it == opts.max_iterations:
            history.append(dataclasses.replace(row, action="stopped: max_iterations reached"))
            break
        checking = not over
        new_meshes, new_degs, acts = [], [], []
        for i, (tr, mesh, d, v) in enumerate(zip(trs, meshes, ds, vs, strict=True)):
            if over and not overs[i].any():
                new_meshes.append(mesh)
                new_degs.append(degs[i])
                acts.append(f"{_phase_label(names, i)}unchanged")
            elif over:
                m, g, a = _next(tr, mesh, d, v, opts)
                new_meshes.append(m)
                new_degs.append(g)
                acts.append(_phase_label(names, i) + a)
            else:
                new_meshes.append(_split_switches(parts[i], mesh, opts))
                new_degs.append(degs[i])
        N_old, N_new = sum(m.N for m in meshes), sum(m.N for m in new_meshes)
        if over:
            action = "; ".join(acts)
        else:
            action = (f"within tolerance, objective change {_rel(obj, prev_obj)}: check by "
                      f"splitting {N_new - N_old} intervals at the control switches "
                      f"-> N = {N_new}")
        if N_new > opts.max_intervals:
            stop = f"stopped: N = {N_new} would exceed max_intervals {opts.max_intervals}"
            history.append(dataclasses.replace(row, action=stop))
            break
        history.append(dataclasses.replace(row, action=action))
        new_trs = [resized(tr, m.N, g) for tr, m, g in zip(trs, new_meshes, new_degs, strict=True)]
        t0 = time.perf_counter()
        same = all(g == d for g, d in zip(new_degs, degs, strict=True))
        nxt, note = target.resolve(cur, meshes, new_meshes, new_trs, same, obj, opts)
        history[-1] = replace(history[-1], action=history[-1].action + note)
        if not nxt.success or _left_basin(nxt.cost, obj, opts):
            why = (f"the re-solve failed ({nxt.status})" if not nxt.success else
                   "every re-solve on this mesh left the basin")  # fmt: skip
            nparts = target.results(nxt)
            d_new = [interval_defects(r) for r in nparts]
            v_new = [interval_violations(r) for r in nparts]
            o_new = [d > opts.defect_tol for d in d_new]
            failed = _step(it + 1, new_meshes, new_degs, d_new, v_new, o_new, nxt.cost, nxt,
                           nparts, names)  # fmt: skip
            history.append(replace(failed, solve_time_s=time.perf_counter() - t0,
                                   action=f"stopped: {why}; kept the previous mesh"))
            break
        prev_obj = obj
        cur, meshes, trs = nxt, new_meshes, new_trs
    # ``cur`` changes only at the end of an iteration, whose successor measures it again,
    # so the last defects measured are the last solve's
    return cur, meshes, tuple(history), converged, first_d, last_d


def _step(it: int, meshes: list[Mesh], degs: list[int | None], ds: list[Arr],
          vs: list[Arr], overs: list[Any], obj: float, cur: Any, parts: list[OcpResult],
          names: tuple[str, ...]) -> RefinementStep:  # fmt: skip
    """The history row of one solve (``action`` set by the caller); with named phases, one
    :class:`PhaseStep` per phase too."""
    d_all = np.concatenate(ds)
    known = [g for g in degs if g is not None]
    phases = tuple(
        PhaseStep(names[i], meshes[i].N, degs[i], float(np.max(ds[i])), float(np.max(vs[i])),
                  int(np.sum(overs[i])), float(parts[i].cost), float(parts[i].T))
        for i in range(len(parts))) if names else ()  # fmt: skip
    return RefinementStep(it, sum(m.N for m in meshes), max(known) if known else None,
                          float(np.max(d_all)), float(np.max(np.concatenate(vs))),
                          int(np.argmax(d_all)), int(sum(int(np.sum(o)) for o in overs)), obj,
                          cur.T, cur.iterations, cur.solve_time, cur.success, "",
                          phases)  # fmt: skip


def refine_mesh(
    declare: Callable[[], OptimalControlProblem],
    transcription: Transcription,
    parameters: Callable[[Mesh], Mapping[str, Any]],
    start: OcpResult,
    *,
    solver: SolverConfig | None = None,
    options: RefinementOptions | None = None,
    mesh: Mesh | None = None,
    build: BuildMode | str = BuildMode.STAGES,
) -> RefinedSolution:
    """Refine the mesh of a solved problem until its defects and objective settle.

    Args:
        declare: returns a FRESH declaration of the problem at each call (it is
            time-warped in place for the refined meshes, :func:`ocp.mesh.warp_time`).
        transcription: the scheme of ``start`` (its type, RK method, substeps or
            collocation points and degree are kept; ``N`` and the degree change).
        parameters: the parameter values of a solve on a mesh (per-node ones with one row
            per node of that mesh); the mesh's own warp parameters are added.
        start: a solved result (any NLP whose problem has ``declare``'s dynamics).
        solver: the NLP solver of the re-solves (default: ``start``'s).
        options: tolerances and limits.
        mesh: ``start``'s mesh (default: uniform with ``start``'s ``N``).
        build: build mode of the re-solves' NLPs.

    Returns:
        The last successful solution with the history of every solve. A failed re-solve
        ends the loop (recorded in the history; the previous solution is returned).
    """
    opts = options if options is not None else RefinementOptions()
    cur_mesh = mesh if mesh is not None else Mesh.uniform(start.nlp.N)
    if cur_mesh.N != start.nlp.N:
        raise OcpDefinitionError(
            f"refine_mesh: the mesh has {cur_mesh.N} intervals, the start solution {start.nlp.N}"
        )
    cfg = solver if solver is not None else start.nlp.solver_config
    target = _OnePhase(declare, cfg, parameters, build)
    cur, meshes, history, converged, first_d, final_d = _refinement_loop(
        target, start, [cur_mesh], [resized(transcription, cur_mesh.N)], opts)
    return RefinedSolution(cur, meshes[0], history, converged, final_d[0], cur_mesh,
                           first_d[0])  # fmt: skip


def solved_parameters(result: OcpResult) -> dict[str, Arr]:
    """The values of ``result``'s parameters by name (node 0 of the stacked vector)."""
    P = result.nlp._node_params(result.parameters, 0)
    out: dict[str, Arr] = {}
    k = 0
    for par in result.nlp.problem.parameters:
        out[par.name] = np.asarray(P[k : k + par.size], dtype=float).reshape(-1)
        k += par.size
    return out


def refine_result(
    result: OcpResult,
    options: RefinementOptions | None = None,
    *,
    parameters: Callable[[Mesh], Mapping[str, Any]] | None = None,
    solver: SolverConfig | None = None,
    build: BuildMode | str = BuildMode.STAGES,
) -> RefinedSolution:
    """:func:`refine_mesh` of a solved single-phase problem of any family, from its NLP.

    Each re-solve transcribes a copy of ``result.nlp.problem``
    (:meth:`~ocp.problem.OptimalControlProblem.copy`, then time-warped) with
    ``result.nlp.transcription``'s scheme on the refined mesh; the parameters are the ones
    ``result`` was solved with (``parameters(mesh)`` when the problem has per-node
    parameters: their rows follow the mesh).

    Raises:
        OcpDefinitionError: the problem has per-node parameters and ``parameters`` is
            ``None``, or its mesh is already refined (a warped NLP: refine from the
            original solve).
    """
    prob = result.nlp.problem
    if any(par.name in (MESH_STRETCH, MESH_OFFSET) for par in prob.parameters):
        raise OcpDefinitionError(
            f"refine_result: problem '{prob.name}' is already time-warped (a refined "
            "solution); refine the original solve, or call refine_mesh with its mesh"
        )
    if parameters is None:
        per_node = [par.name for par in prob.parameters if par.per_node]
        if per_node:
            raise OcpDefinitionError(
                f"refine_result: problem '{prob.name}' has per-node parameters {per_node}, "
                "whose rows depend on the mesh: pass parameters=lambda mesh: {...} with one "
                "row per node of that mesh"
            )
        values = solved_parameters(result)

        def parameters(mesh: Mesh) -> Mapping[str, Any]:
            del mesh
            return values

    return refine_mesh(prob.copy, result.nlp.transcription, parameters, result,
                       solver=solver, options=options, build=build)  # fmt: skip


__all__ = [
    "HISTORY_HEADER",
    "PhaseStep",
    "RefinedSolution",
    "RefinementOptions",
    "RefinementStep",
    "RefinementStrategy",
    "interval_defects",
    "refine_mesh",
    "refine_result",
    "resized",
    "scheme_order",
    "solved_parameters",
    "warped_step",
]
