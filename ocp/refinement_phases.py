"""Mesh refinement of a multi-phase problem (:mod:`ocp.phases`), every phase on its own mesh.

The loop is :mod:`ocp.refinement`'s (one loop for one phase and for many): after each
solve, every phase's controls are re-simulated with CVODES from its own nodes with its own
dynamics, giving the defect ``e_k`` of each of its intervals (states divided by the phase's
scaling) and its path-constraint violations between the nodes; the intervals of a phase
over the tolerances are split (``h``) or its collocation degree raised (``p``); phases
with nothing over keep their mesh. The whole multi-phase NLP is transcribed again, each
phase time-warped onto its new mesh (:func:`ocp.mesh.warp_time`: a phase's duration, free
or fixed, and its links are unchanged by the warp: they see its end states and ``T``), and
re-solved warm: from the previous solution's primal and dual (each phase's multipliers
carried onto its new intervals as in the single-phase loop, the links' copied), then the
primal alone, then with a small initial barrier. It stops on the same tolerances (every
phase's defects and violations within them, then the objective change after splitting
every phase at its control switches). Every solve is one row of the history, with one
:class:`~ocp.refinement.PhaseStep` per phase (its intervals, degree, largest defect and
violation, share of the objective, duration).

(Betts, *Practical Methods for Optimal Control*, 2nd ed., SIAM 2010, sec. 4.7: mesh
refinement per phase; Patterson & Rao, GPOPS-II, ACM TOMS 41(1), 2014, sec. 4: the
mesh of each phase refined from its own error estimate.)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError
from ocp.mesh import MESH_OFFSET, MESH_STRETCH, Mesh, warp_time
from ocp.phases import MultiPhaseProblem, MultiPhaseResult, Phase, TranscribedMultiPhase
from ocp.refinement import (
    HISTORY_HEADER,
    STAY_IPOPT,
    RefinedSolution,
    RefinementOptions,
    RefinementStep,
    _attempts,
    _dual_start,
    _guess_in,
    _refinement_loop,
    _Target,
    interval_defects,
    resized,
    solved_parameters,
)
from ocp.result import OcpResult, SampledTrajectory
from ocp.solvers import SolverConfig, SolverKind
from ocp.transcription import Transcription

#: ``parameters(i, mesh)``: the parameter values of phase ``i`` on ``mesh`` (per-node ones
#: with one row per node of that mesh).
PhaseParameters = Callable[[int, Mesh], Mapping[str, Any]]


def joined_mesh(meshes: Sequence[Mesh], durations: Sequence[float] | Arr) -> Mesh:
    """The phases' meshes placed end to end on the concatenated time axis, as fractions of
    the total duration (each junction one node). ``durations`` [s], one per phase, > 0."""
    Ts = np.asarray(durations, dtype=float).reshape(-1)
    if Ts.size != len(meshes) or np.any(~np.isfinite(Ts)) or np.any(Ts <= 0.0):
        raise OcpDefinitionError(
            f"joined_mesh: need one duration > 0 per mesh ({len(meshes)}), got {Ts.tolist()}"
        )
    T = float(np.sum(Ts))
    t0 = np.concatenate([[0.0], np.cumsum(Ts)[:-1]])
    parts = [(t0[i] + m.fractions[:-1] * Ts[i]) / T for i, m in enumerate(meshes)]
    tau = np.concatenate(parts + [np.ones(1)])
    tau[0] = 0.0
    return Mesh(tau)


@dataclass(frozen=True, eq=False)
class RefinedPhases:
    """The last solution of a multi-phase refinement, every phase on its own mesh.

    Attributes:
        result: the last successful multi-phase solve (each phase's NLP time-warped onto
            its mesh unless that mesh never changed; use :meth:`phase` for physical times).
        meshes: each phase's mesh (node fractions of the phase's duration).
        history: every solve of the loop (:class:`~ocp.refinement.RefinementStep`, with
            one :class:`~ocp.refinement.PhaseStep` per phase).
        converged: whether the defect, constraint and objective tolerances were met.
        phase_defects: ``e_k`` per interval of each phase of :attr:`result`.
        initial_meshes, initial_phase_defects, initial_durations: the meshes, defects and
            durations [s] of the solve the loop started from.
    """

    result: MultiPhaseResult
    meshes: tuple[Mesh, ...]
    history: tuple[RefinementStep, ...]
    converged: bool
    phase_defects: tuple[Arr, ...]
    initial_meshes: tuple[Mesh, ...]
    initial_phase_defects: tuple[Arr, ...]
    initial_durations: Arr

    @property
    def phase_names(self) -> tuple[str, ...]:
        """The phases' names, in order."""
        return tuple(p.name for p in self.result.nlp.problem.phases)

    @property
    def phase_intervals(self) -> tuple[int, ...]:
        """Each phase's intervals."""
        return tuple(m.N for m in self.meshes)

    @property
    def durations(self) -> Arr:
        """Each phase's duration [s]."""
        return self.result.durations

    @property
    def T(self) -> float:
        """Total duration [s]."""
        return self.result.T

    @property
    def cost(self) -> float:
        """Objective (SI): the sum of the phases'."""
        return self.result.cost

    @property
    def mesh(self) -> Mesh:
        """The phases' meshes end to end, as fractions of the total duration."""
        return joined_mesh(self.meshes, self.durations)

    @property
    def t(self) -> Arr:
        """Physical node times of every phase on the concatenated axis [s] (each junction
        once)."""
        return self.mesh.times(self.T)

    @property
    def defects(self) -> Arr:
        """Every phase's ``e_k`` end to end, ``(sum N_i,)``."""
        return np.concatenate(self.phase_defects)

    @property
    def initial_mesh(self) -> Mesh:
        """The first solve's meshes end to end (:func:`joined_mesh`)."""
        return joined_mesh(self.initial_meshes, self.initial_durations)

    @property
    def initial_defects(self) -> Arr:
        """The first solve's ``e_k``, end to end."""
        return np.concatenate(self.initial_phase_defects)

    def phase(self, phase: int | str) -> RefinedSolution:
        """One phase (index or name) as a :class:`~ocp.refinement.RefinedSolution` (its
        ``t``, ``sample`` and ``as_guess`` in the phase's physical time [s])."""
        i = self.result.nlp.problem.index(phase)
        return RefinedSolution(self.result.phases[i], self.meshes[i], self.history,
                               self.converged, self.phase_defects[i], self.initial_meshes[i],
                               self.initial_phase_defects[i])  # fmt: skip

    def sample(self, t: Any) -> SampledTrajectory:
        """States, controls and aux at physical times ``t`` [s] of the concatenated axis
        ``[0, T]`` (at a junction, the later phase's values)."""
        ts = np.atleast_1d(np.asarray(t, dtype=float)).reshape(-1)
        t0 = self.result.t0
        which = np.clip(np.searchsorted(t0, ts, side="right") - 1, 0, len(self.meshes) - 1)
        X, U, A = [], [], []
        for i in range(len(self.meshes)):
            sel = which == i
            if not sel.any():
                continue
            x, u, a = self.phase(i).sample(np.clip(ts[sel] - t0[i], 0.0, self.durations[i]))
            X.append((np.flatnonzero(sel), x))
            U.append(u)
            A.append(a)
        order = np.argsort(np.concatenate([idx for idx, _ in X]))
        return SampledTrajectory(ts, np.vstack([x for _, x in X])[order],
                                 np.vstack(U)[order], np.vstack(A)[order])  # fmt: skip

    def on_one_grid(self, result: OcpResult) -> RefinedSolution:
        """This refinement as a single-phase :class:`~ocp.refinement.RefinedSolution`
        whose last solve is ``result``: a single-grid NLP solved on :attr:`mesh` (the
        phases end to end; e.g. :meth:`ocp.problems.docking.phased.PhasedDocking.
        single_grid`). Its defects are ``result``'s own (CVODES); the history, the first
        mesh and its defects are this refinement's; :attr:`phase_names` and
        :attr:`phase_intervals` say where the phases lie on the mesh."""
        mesh = self.mesh
        if result.nlp.N != mesh.N:
            raise OcpDefinitionError(
                f"on_one_grid: the result has {result.nlp.N} intervals, the phases' mesh "
                f"{mesh.N} ({dict(zip(self.phase_names, self.phase_intervals, strict=True))})"
            )
        return RefinedSolution(result, mesh, self.history, self.converged,
                               interval_defects(result), self.initial_mesh,
                               self.initial_defects, self.phase_names,
                               self.phase_intervals)  # fmt: skip

    def summary(self) -> str:
        """The refinement history as a table, one solve per row and one row per phase."""
        state = "converged" if self.converged else "NOT converged"
        per = ", ".join(f"{n} N = {m.N} (max defect {float(np.max(d)):.3e})" for n, m, d in
                        zip(self.phase_names, self.meshes, self.phase_defects, strict=True))
        rows = [HISTORY_HEADER] + [s.line() for s in self.history]
        return f"mesh refinement of {len(self.meshes)} phases {state}: {per}\n" + "\n".join(rows)


def phase_defects(result: MultiPhaseResult) -> list[Arr]:
    """The CVODES defect ``e_k`` per interval of each phase of ``result``
    (:func:`ocp.refinement.interval_defects` with the phase's own dynamics and scaling)."""
    return [interval_defects(r) for r in result.phases]


class _Phases(_Target):
    """The refinement loop's view of a multi-phase problem (module docstring)."""

    def __init__(self, problem: MultiPhaseProblem, cfg: SolverConfig,
                 parameters: PhaseParameters) -> None:  # fmt: skip
        self.problem, self.cfg, self.parameters = problem, cfg, parameters
        self.names = tuple(p.name for p in problem.phases)

    def results(self, cur: Any) -> list[OcpResult]:
        return list(cur.phases)

    def _transcribe(self, trs: list[Transcription], cfg: SolverConfig) -> TranscribedMultiPhase:
        phases = []
        for ph, tr in zip(self.problem.phases, trs, strict=True):
            prob = ph.problem.copy()
            warp_time(prob)
            phases.append(Phase(prob, tr, ph.name))
        mp = MultiPhaseProblem(phases, list(self.problem.links), name=self.problem.name)
        return mp.transcribe(cfg)

    def resolve(self, cur: Any, old: list[Mesh], new: list[Mesh], trs: list[Transcription],
                same_scheme: bool, obj: float, opts: RefinementOptions,
                ) -> tuple[Any, str]:  # fmt: skip
        nlp = self._transcribe(trs, self.cfg)
        vals = {}
        for i, (name, mesh) in enumerate(zip(self.names, new, strict=True)):
            vals[name] = {**self.parameters(i, mesh), **mesh.warp_parameters()}
        guesses = [_guess_in(RefinedSolution(r, m, (), False, np.zeros(0)), mesh,
                             physical=False)
                   for r, m, mesh in zip(cur.phases, old, new, strict=True)]  # fmt: skip
        tries: list[tuple[str, Callable[[], Any], bool]] = []
        if same_scheme:
            tries.append(("primal-dual warm start",
                          lambda: nlp.solve(vals, warm_start=_dual_starts(cur, old, new, nlp,
                                                                          guesses),
                                            allow_failure=True), False))  # fmt: skip
        tries.append(("primal start", lambda: nlp.solve(vals, guess=guesses,
                                                        allow_failure=True), False))  # fmt: skip
        if self.cfg.kind is SolverKind.IPOPT:
            stay = replace(self.cfg, options={**dict(self.cfg.options), **STAY_IPOPT})
            tries.append(("small initial barrier", lambda: self._transcribe(trs, stay).solve(
                vals, guess=guesses, allow_failure=True), True))  # fmt: skip
        return _attempts(tries, obj, opts)


def _dual_starts(old: MultiPhaseResult, old_meshes: list[Mesh], new_meshes: list[Mesh],
                 nlp: TranscribedMultiPhase, guesses: list[Any]) -> MultiPhaseResult:  # fmt: skip
    """A primal-dual start of ``nlp``: each phase's guess and multipliers carried onto its
    new mesh (:func:`ocp.refinement._dual_start`), the links' multipliers copied (the
    links are the same rows)."""
    ws, lxs, lgs = [], [], []
    for i, ph in enumerate(nlp.phases):
        w0 = ph.guess_vector(guesses[i])
        start = _dual_start(old.phases[i], old_meshes[i], new_meshes[i], ph, w0)
        ws.append(w0)
        lxs.append(start.lam_x)
        lgs.append(start.lam_g)
    links = old.lam_g[int(old.nlp._g_off[-1]):]
    return replace(old, nlp=nlp, w_scaled=np.concatenate(ws), lam_x=np.concatenate(lxs),
                   lam_g=np.concatenate(lgs + [links]))  # fmt: skip


def refine_phases(
    problem: MultiPhaseProblem,
    parameters: PhaseParameters,
    start: MultiPhaseResult,
    *,
    solver: SolverConfig | None = None,
    options: RefinementOptions | None = None,
    meshes: Sequence[Mesh] | None = None,
) -> RefinedPhases:
    """Refine every phase's mesh of a solved multi-phase problem (module docstring).

    Args:
        problem: the declaration ``start`` was solved from (its phases' problems are
            copied and time-warped for each re-solve, never changed; its schemes are kept,
            their ``N`` and degree change per phase; its links are kept).
        parameters: ``parameters(i, mesh)``: phase ``i``'s parameter values on ``mesh``
            (the mesh's warp parameters are added).
        start: a solve of ``problem`` (``problem.transcribe().solve(...)``).
        solver: the NLP solver of the re-solves (default: ``start``'s).
        options: tolerances and limits (:class:`~ocp.refinement.RefinementOptions`;
            ``max_intervals`` bounds the phases' intervals together).
        meshes: ``start``'s meshes (default: uniform, each phase's ``N``).

    Returns:
        The last successful solution with the history of every solve; a failed re-solve
        ends the loop (recorded; the previous solution is returned).

    Raises:
        OcpDefinitionError: ``meshes`` does not match the phases of ``start``.
    """
    opts = options if options is not None else RefinementOptions()
    Ns = [ph.N for ph in start.nlp.phases]
    cur = list(meshes) if meshes is not None else [Mesh.uniform(n) for n in Ns]
    if [m.N for m in cur] != Ns:
        raise OcpDefinitionError(
            f"refine_phases: the meshes have {[m.N for m in cur]} intervals, the start "
            f"solution's phases {Ns}"
        )
    cfg = solver if solver is not None else start.nlp.solver_config
    trs = [resized(ph.transcription, m.N) for ph, m in zip(problem.phases, cur, strict=True)]
    last, out_meshes, history, converged, first_d, final_d = _refinement_loop(
        _Phases(problem, cfg, parameters), start, cur, trs, opts)
    return RefinedPhases(last, tuple(out_meshes), history, converged, tuple(final_d),
                         tuple(cur), tuple(first_d), start.durations)  # fmt: skip


def refine_multiphase_result(
    result: MultiPhaseResult,
    options: RefinementOptions | None = None,
    *,
    parameters: PhaseParameters | None = None,
    solver: SolverConfig | None = None,
) -> RefinedPhases:
    """:func:`refine_phases` of a solved multi-phase problem, from its NLP.

    The parameters are the ones ``result`` was solved with (``parameters(i, mesh)`` when a
    phase has per-node parameters: their rows follow the mesh).

    Raises:
        OcpDefinitionError: a phase has per-node parameters and ``parameters`` is
            ``None``, or a phase is already time-warped (refine the original solve).
    """
    problem = result.nlp.problem
    for ph in problem.phases:
        names = [par.name for par in ph.problem.parameters]
        if MESH_STRETCH in names or MESH_OFFSET in names:
            raise OcpDefinitionError(
                f"refine_multiphase_result: phase {ph.name!r} is already time-warped (a "
                "refined solution); refine the original solve"
            )
        per_node = [par.name for par in ph.problem.parameters if par.per_node]
        if parameters is None and per_node:
            raise OcpDefinitionError(
                f"refine_multiphase_result: phase {ph.name!r} has per-node parameters "
                f"{per_node}, whose rows depend on the mesh: pass parameters=lambda i, mesh: "
                "{...} with one row per node of phase i's mesh"
            )
    if parameters is None:
        values = [solved_parameters(r) for r in result.phases]

        def parameters(i: int, mesh: Mesh) -> Mapping[str, Any]:
            del mesh
            return values[i]

    return refine_phases(problem, parameters, result, solver=solver, options=options)


__all__ = [
    "PhaseParameters",
    "RefinedPhases",
    "joined_mesh",
    "phase_defects",
    "refine_multiphase_result",
    "refine_phases",
]
