"""Multi-phase optimal control: a sequence of phases joined by linkage constraints, ONE NLP.

A multi-phase problem (the notion of Dymos, ASSET and rockit's stages) is a sequence of
:class:`Phase` objects, each an ordinary :class:`~ocp.problem.OptimalControlProblem` with
its own grid (``N``, multiple shooting or collocation), duration (fixed, or free within
bounds), dynamics, bounds, path and terminal constraints and costs, and a list of
:class:`Link` constraints between the end of one phase and the start of another (state
continuity by default; a waypoint, a jump in a state such as an impulsive ``delta-v``, or
any expression of both ends and both durations)::

    coast = Phase(prob_a, MultipleShooting(N=20), "approach")
    hold = Phase(prob_b, MultipleShooting(N=4), "hold")
    mp = MultiPhaseProblem([coast, hold])             # links: x continuous at the junction
    nlp = mp.transcribe()                             # one parametric NLP, IPOPT
    res = nlp.solve(parameters={"approach": {"x0": x0}})
    res.phase("hold").X                               # an OcpResult per phase
    t, X = res.t, res.X                               # the whole trajectory

Each phase is transcribed by the single-phase engine (:mod:`ocp.transcription`: the same
stage functions, layout, scaling, guesses, unpacking and violation bookkeeping) with the
flat assembly (:func:`ocp.assembly.assemble_flat`), and the phases' NLPs are stacked into
one ``nlpsol`` problem:

    w = [w_1; ...; w_m]    p = [P_1; ...; P_m]    g = [g_1; ...; g_m; links]
    f = sum_i f_i c_i / c                          (c_i: phase i's cost scale, c = max c_i)

so the NLP keeps every phase's block structure and adds the link rows, which couple only
the last stage state of one phase to the first of another (Betts, *Practical Methods for
Optimal Control*, 2nd ed., SIAM 2010, sec. 4.7, "multiple phases"; Patterson & Rao,
GPOPS-II, ACM TOMS 41(1), 2014, sec. 2: phases linked by event constraints).

Times: inside a phase, ``t`` and ``T`` are the phase's own (``t = 0`` at its start, ``T``
its duration), as in a single-phase problem; the result places phase ``i`` at
``t_0,i = T_1 + ... + T_{i-1}`` on the concatenated time axis.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from dynamics.hints import Arr
from ocp.cache import cache_enabled
from ocp.errors import OcpDefinitionError, OcpSolveError, SolverOptionError
from ocp.initial_guess import InitialGuess
from ocp.nlp_cache import BuildReport, cached_nlpsol
from ocp.problem import OptimalControlProblem, _check_name
from ocp.result import OcpResult, SampledTrajectory, _hint, _status_string
from ocp.solvers import SolverConfig, _raise_if_option_error
from ocp.transcription import BuildMode, TranscribedOcp, Transcription

#: Names of the symbols a link expression may use.
LINK_INPUTS = ("xf", "x0", "Tf", "T0")


# --------------------------------------------------------------------------- declaration
@dataclass(frozen=True, eq=False)
class Phase:
    """One phase: a single-phase problem and the transcription of its own grid.

    Attributes:
        problem: the phase's :class:`~ocp.problem.OptimalControlProblem` (its ``t`` runs
            from 0 at the phase's start; its horizon is the phase's duration [s]).
        transcription: its grid and scheme (``MultipleShooting(N)``,
            ``DirectCollocation(N, ...)``).
        name: identifier of the phase (keys of ``parameters=`` and :meth:`phase`).
    """

    problem: OptimalControlProblem
    transcription: Transcription
    name: str

    def __post_init__(self) -> None:
        if not isinstance(self.problem, OptimalControlProblem):
            raise OcpDefinitionError(
                f"Phase {self.name!r}: problem must be an OptimalControlProblem, got "
                f"{type(self.problem).__name__}"
            )
        if not isinstance(self.transcription, Transcription):
            raise OcpDefinitionError(
                f"Phase {self.name!r}: transcription must be a Transcription "
                f"(MultipleShooting(N) or DirectCollocation(N)), got "
                f"{type(self.transcription).__name__}"
            )
        _check_name(self.name, set())


@dataclass(frozen=True, eq=False)
class Link:
    """A linkage constraint ``lb <= expr(xf, x0, Tf, T0) <= ub`` between two phases.

    ``xf`` is the final state of phase ``before``, ``x0`` the initial state of phase
    ``after``, ``Tf`` and ``T0`` their durations [s]. Build links with the factories
    (:meth:`continuity`, :meth:`jump`, :meth:`custom`).

    Attributes:
        name: identifier of the constraint group in results.
        before, after: indices of the two phases in the problem's sequence.
        function: ``casadi.Function`` with inputs ``xf``, ``x0``, ``Tf``, ``T0`` and one
            column output.
        lb, ub: bounds (equal for an equality).
        scale: the NLP sees ``expr / scale``.
    """

    name: str
    before: int
    after: int
    function: ca.Function
    lb: Arr
    ub: Arr
    scale: Arr

    @staticmethod
    def custom(
        name: str,
        before: int,
        after: int,
        expr: Callable[[ca.SX, ca.SX, ca.SX, ca.SX], ca.SX],
        sizes: tuple[int, int],
        lb: Any,
        ub: Any,
        *,
        scale: Any = 1.0,
    ) -> Link:
        """Any link: ``expr(xf, x0, Tf, T0) -> SX column``; ``sizes = (nx_before, nx_after)``."""
        nxf, nx0 = (int(s) for s in sizes)
        syms = (ca.SX.sym("xf", nxf), ca.SX.sym("x0", nx0), ca.SX.sym("Tf"), ca.SX.sym("T0"))
        out = ca.SX(expr(*syms))
        if out.size2() != 1 and out.size1() == 1:
            out = out.T
        if out.size2() != 1 or out.numel() == 0:
            raise OcpDefinitionError(
                f"link {name!r}: the expression must be a non-empty column, got {out.shape}"
            )
        fn = ca.Function(f"link_{name}", list(syms), [out], list(LINK_INPUTS), ["g"])
        n = int(out.numel())

        def vec(v: Any, default: float, label: str) -> Arr:
            arr = np.full(n, default) if v is None else np.asarray(v, dtype=float).reshape(-1)
            if arr.size == 1:
                arr = np.full(n, float(arr[0]))
            if arr.size != n or np.any(np.isnan(arr)):
                raise OcpDefinitionError(
                    f"link {name!r} {label}: expected {n} number(s) (or one), got {v!r}"
                )
            return arr

        lbv, ubv = vec(lb, -np.inf, "lb"), vec(ub, np.inf, "ub")
        sc = vec(scale, 1.0, "scale")
        if np.any(lbv > ubv):
            raise OcpDefinitionError(f"link {name!r}: lb > ub ({lbv} > {ubv})")
        if np.any(~np.isfinite(sc)) or np.any(sc <= 0.0):
            raise OcpDefinitionError(f"link {name!r}: scale must be finite and > 0, got {sc}")
        return Link(name, int(before), int(after), fn, lbv, ubv, sc)

    @staticmethod
    def jump(
        before: int,
        after: int,
        delta: Any,
        indices: Sequence[int],
        sizes: tuple[int, int],
        *,
        name: str | None = None,
        scale: Any = 1.0,
    ) -> Link:
        """``x0[indices] - xf[indices] = delta`` (an impulsive change, e.g. a ``delta-v``)."""
        idx = [int(i) for i in indices]
        dv = np.asarray(delta, dtype=float).reshape(-1)
        return Link.custom(
            name or f"jump_{before}_{after}", before, after,
            lambda xf, x0, Tf, T0: x0[idx] - xf[idx], sizes, dv, dv, scale=scale,
        )  # fmt: skip

    @staticmethod
    def continuity(
        before: int,
        after: int,
        sizes: tuple[int, int],
        indices: Sequence[int] | None = None,
        *,
        name: str | None = None,
        scale: Any = 1.0,
    ) -> Link:
        """``x0[indices] = xf[indices]`` (all states by default: equal sizes needed)."""
        if indices is None:
            if sizes[0] != sizes[1]:
                raise OcpDefinitionError(
                    f"continuity between phases {before} and {after}: their states have "
                    f"{sizes[0]} and {sizes[1]} entries; give indices= (the shared states) "
                    "or a Link.custom mapping"
                )
            indices = range(sizes[0])
        idx = list(indices)
        return Link.jump(before, after, np.zeros(len(idx)), idx, sizes,
                         name=name or f"continuity_{before}_{after}", scale=scale)  # fmt: skip


class _PhaseNlp(TranscribedOcp):
    """A phase's NLP built by the single-phase engine (flat), with no solver of its own.

    Everything but the solver comes from :class:`~ocp.transcription.TranscribedOcp`
    (layout, scaling, parameters, guesses, unpacking, violations, sampling), so a phase's
    :class:`~ocp.result.OcpResult` is the same object as a single-phase solve's.
    """

    def __init__(self, phase: Phase, solver: SolverConfig) -> None:
        t0 = time.perf_counter()
        phase.problem.check_complete()
        self.problem = phase.problem
        self.transcription = phase.transcription
        self.solver_config = solver
        self.N = phase.transcription.N
        self.scaling = phase.problem.scaling()
        self._cache = False
        self.build = BuildMode.FLAT
        self.compile_report = None
        self.compiling_in_background = False
        self._build_nlp()
        self._warm_solver = None
        self.warm_build_time = 0.0
        self.build_report = BuildReport(phase.name, "built", 0.0, None, False, "phase")
        self.phase_name = phase.name
        self.build_time = time.perf_counter() - t0

    def solve(self, *args: Any, **kwargs: Any) -> OcpResult:  # noqa: D102
        raise OcpDefinitionError(
            f"phase {self.phase_name!r} is part of a multi-phase NLP: solve the "
            "TranscribedMultiPhase (MultiPhaseProblem.transcribe().solve(...))"
        )

    def to_function(self, name: str | None = None) -> ca.Function:  # noqa: D102
        raise OcpDefinitionError(
            f"phase {self.phase_name!r} has no solver of its own; a multi-phase NLP has no "
            "to_function export yet"
        )


class MultiPhaseProblem:
    """A sequence of phases and their links (declaration; :meth:`transcribe` builds the NLP).

    Args:
        phases: the phases in time order (at least one; unique names).
        links: the linkage constraints; ``None`` joins every consecutive pair by full
            state continuity (:meth:`Link.continuity`). A given list replaces that
            default (add the continuity links you want with it).
        name: used to name the NLP.

    Raises:
        OcpDefinitionError: no phase, duplicate names, a link naming a phase that does
            not exist or linking a phase to itself, or link sizes that do not match the
            phases' states.
    """

    def __init__(
        self, phases: Sequence[Phase], links: Sequence[Link] | None = None,
        *, name: str = "multiphase",
    ) -> None:  # fmt: skip
        self.phases = tuple(phases)
        if not self.phases or not all(isinstance(p, Phase) for p in self.phases):
            raise OcpDefinitionError(
                f"MultiPhaseProblem needs a non-empty sequence of Phase objects, got {phases!r}"
            )
        names = [p.name for p in self.phases]
        if len(set(names)) != len(names):
            raise OcpDefinitionError(f"phase names must be unique, got {names}")
        if links is None:
            pairs = zip(self.phases[:-1], self.phases[1:], strict=True)
            links = [Link.continuity(i, i + 1, (a.problem.nx, b.problem.nx))
                     for i, (a, b) in enumerate(pairs)]  # fmt: skip
        self.links = tuple(links)
        taken: set[str] = set()
        m = len(self.phases)
        for ln in self.links:
            if not isinstance(ln, Link):
                raise OcpDefinitionError(f"links must be Link objects, got {type(ln).__name__}")
            _check_name(ln.name, taken)
            taken.add(ln.name)
            if not (0 <= ln.before < m and 0 <= ln.after < m) or ln.before == ln.after:
                raise OcpDefinitionError(
                    f"link {ln.name!r} joins phases {ln.before} -> {ln.after}: use two "
                    f"different indices in 0 .. {m - 1}"
                )
            want = (self.phases[ln.before].problem.nx, self.phases[ln.after].problem.nx)
            got = (int(ln.function.numel_in(0)), int(ln.function.numel_in(1)))
            if want != got:
                raise OcpDefinitionError(
                    f"link {ln.name!r}: built for states of sizes {got}, the phases "
                    f"{ln.before} and {ln.after} have {want}; pass sizes={want}"
                )
        self.name = name

    def index(self, phase: int | str) -> int:
        """The index of a phase given by index or name."""
        if isinstance(phase, str):
            for i, p in enumerate(self.phases):
                if p.name == phase:
                    return i
            raise OcpDefinitionError(
                f"no phase named {phase!r}; the phases are {[p.name for p in self.phases]}"
            )
        i = int(phase)
        if not 0 <= i < len(self.phases):
            raise OcpDefinitionError(
                f"phase index {phase} is out of range 0 .. {len(self.phases) - 1}"
            )
        return i

    def transcribe(
        self, solver: SolverConfig | None = None, *, cache: bool | None = None
    ) -> TranscribedMultiPhase:
        """Build the one parametric NLP of every phase and link, and its solver."""
        return TranscribedMultiPhase(self, solver or SolverConfig.ipopt(), cache=cache)


# --------------------------------------------------------------------------- the NLP
class TranscribedMultiPhase:
    """The transcribed multi-phase problem: one parametric NLP and its ``nlpsol`` solver.

    Attributes:
        problem: the declaration.
        phases: the phases' NLPs (:class:`~ocp.transcription.TranscribedOcp`, no solver).
        nlp: ``{'x', 'p', 'f', 'g'}`` (SX, scaled variables).
        build_time: seconds to build the phases, the links and the solver.
        build_report: how the solver was obtained (:class:`~ocp.nlp_cache.BuildReport`).
    """

    def __init__(
        self, problem: MultiPhaseProblem, solver: SolverConfig, *, cache: bool | None = None
    ) -> None:
        if not isinstance(solver, SolverConfig):
            raise SolverOptionError(
                f"solver must be a SolverConfig (e.g. SolverConfig.ipopt()), got {solver!r}"
            )
        t0 = time.perf_counter()
        self.problem = problem
        self.solver_config = solver
        self.phases = tuple(_PhaseNlp(ph, solver) for ph in problem.phases)
        self.cost_scale = max(p.scaling.cost for p in self.phases)
        self._w_off = np.cumsum([0] + [len(p._w_lb) for p in self.phases])
        self._p_off = np.cumsum([0] + [p.n_parameters for p in self.phases])
        self._g_off = np.cumsum([0] + [len(p._g_lb) for p in self.phases])
        w = ca.vertcat(*[p.nlp["x"] for p in self.phases])
        P = ca.vertcat(*[p.nlp["p"] for p in self.phases])
        f = sum((p.nlp["f"] * (p.scaling.cost / self.cost_scale) for p in self.phases),
                ca.SX(0))  # fmt: skip
        rows = [self._link_rows(ln) for ln in problem.links]
        g = ca.vertcat(*[p.nlp["g"] for p in self.phases], *rows)
        self.nlp = {"x": w, "p": P, "f": f, "g": g}
        self._w_lb = np.concatenate([p._w_lb for p in self.phases])
        self._w_ub = np.concatenate([p._w_ub for p in self.phases])
        lk_lb = [ln.lb / ln.scale for ln in problem.links]
        lk_ub = [ln.ub / ln.scale for ln in problem.links]
        self._g_lb = np.concatenate([p._g_lb for p in self.phases] + lk_lb)
        self._g_ub = np.concatenate([p._g_ub for p in self.phases] + lk_ub)
        self._link_fn = ca.Function("links", [w, P], [ca.vertcat(*rows) if rows else ca.SX(0, 1)])
        opts = solver.nlpsol_options(None)
        try:
            self._solver, self.build_report = cached_nlpsol(
                f"{problem.name}_nlp", solver.plugin, self.nlp, opts,
                enabled=cache_enabled() if cache is None else bool(cache),
            )  # fmt: skip
        except RuntimeError as exc:
            _raise_if_option_error(exc, solver.kind, solver.qpsol)
            raise OcpDefinitionError(
                f"building the {solver.plugin} solver of the multi-phase problem failed: "
                f"{str(exc).strip().splitlines()[-1]}"
            ) from exc
        self.build_time = time.perf_counter() - t0

    def _end(self, i: int, first: bool) -> tuple[ca.SX, ca.SX]:
        """Unscaled ``(x, T)`` at the first or last node of phase ``i`` (NLP symbols)."""
        ph = self.phases[i]
        w = ph.nlp["x"]
        lay = ph._layout
        idx = lay.x_idx[0] if first else lay.x_idx[-1]
        x = ca.vertcat(*[w[int(j)] * float(lay.w_scale[int(j)]) for j in idx])
        if lay.free_T:
            j = lay.T_idx[-1]
            T = w[j] * float(lay.w_scale[j])
        else:
            T = ca.SX(ph.horizon_guess())
        return x, T

    def _link_rows(self, ln: Link) -> ca.SX:
        xf, Tf = self._end(ln.before, first=False)
        x0, T0 = self._end(ln.after, first=True)
        return ln.function(xf, x0, Tf, T0) / ca.DM(ln.scale)

    # ------------------------------------------------------------------ solving
    def pack_parameters(self, parameters: Mapping[str, Mapping[str, Any]] | None) -> Arr:
        """``p`` from ``{phase name: {parameter: value}}`` (defaults fill in)."""
        given = dict(parameters or {})
        names = [ph.name for ph in self.problem.phases]
        unknown = set(given) - set(names)
        if unknown:
            raise OcpDefinitionError(
                f"parameters for unknown phase(s) {sorted(unknown)}; the phases are {names} "
                "(pass {phase name: {parameter: value}})"
            )
        parts = [p.pack_parameters(given.get(n)) for p, n in zip(self.phases, names, strict=True)]
        return np.concatenate(parts) if parts else np.zeros(0)

    def _split(self, v: Arr, off: Arr, i: int) -> Arr:
        return v[int(off[i]) : int(off[i + 1])]

    def _guess(self, guess: Any, P: Arr) -> Arr:
        if isinstance(guess, MultiPhaseResult):
            guess = list(guess.phases)
        if guess is None:
            guess = [None] * len(self.phases)
        if not isinstance(guess, Sequence) or len(guess) != len(self.phases):
            raise OcpDefinitionError(
                f"guess must be a MultiPhaseResult or a sequence of {len(self.phases)} "
                "InitialGuess / OcpResult / None (one per phase)"
            )
        parts: list[Arr] = []
        prev_end: Arr | None = None
        for i, (ph, g) in enumerate(zip(self.phases, guess, strict=True)):
            Pi = self._split(P, self._p_off, i)
            if g is None:
                dg = ph.default_guess(Pi)
                if ph._x0_fn is None and prev_end is not None:
                    dg = InitialGuess(dg.t, np.vstack([prev_end, prev_end]))
                g = dg
            if isinstance(g, OcpResult):
                w = ph.guess_vector(g.as_guess(), g.T)
            elif isinstance(g, InitialGuess):
                w = ph.guess_vector(g)
            else:
                raise OcpDefinitionError(
                    f"guess of phase {i}: expected an InitialGuess, an OcpResult or None, "
                    f"got {type(g).__name__}"
                )
            prev_end = ph.unpack(w)["X"][-1]
            parts.append(w)
        return np.concatenate(parts)

    def solve(
        self,
        parameters: Mapping[str, Mapping[str, Any]] | None = None,
        guess: MultiPhaseResult | Sequence[InitialGuess | OcpResult | None] | None = None,
        *,
        warm_start: MultiPhaseResult | None = None,
        allow_failure: bool = False,
    ) -> MultiPhaseResult:
        """Solve the NLP; ``parameters`` maps each phase's name to its parameter values.

        ``guess``: one :class:`~ocp.initial_guess.InitialGuess`, :class:`OcpResult` or
        ``None`` per phase (``None``: the phase's default guess, a phase without an
        initial state starting where the previous guess ends), or a
        :class:`MultiPhaseResult`. ``warm_start``: a result of this NLP (primal and dual).

        Raises:
            OcpSolveError: the solver failed and ``allow_failure`` is false (the message
                names the phase and constraint group most violated).
        """
        P = self.pack_parameters(parameters)
        lam_x0 = np.zeros(len(self._w_lb))
        lam_g0 = np.zeros(len(self._g_lb))
        if warm_start is not None:
            if guess is not None:
                raise OcpDefinitionError("give either guess= or warm_start=, not both")
            if not isinstance(warm_start, MultiPhaseResult) or warm_start.nlp is not self:
                raise OcpDefinitionError("warm_start must be a MultiPhaseResult of this NLP")
            w0, lam_x0, lam_g0 = warm_start.w_scaled, warm_start.lam_x, warm_start.lam_g
        else:
            w0 = self._guess(guess, P)
        w0 = np.clip(w0, self._w_lb, self._w_ub)
        t0 = time.perf_counter()
        try:
            sol = self._solver(x0=w0, p=P, lbx=self._w_lb, ubx=self._w_ub, lbg=self._g_lb,
                               ubg=self._g_ub, lam_x0=lam_x0, lam_g0=lam_g0)  # fmt: skip
        except RuntimeError as exc:
            raise OcpSolveError(
                f"{self.solver_config.plugin} raised during the multi-phase solve: "
                f"{str(exc).strip().splitlines()[-1]}",
                status="exception", iterations=0, worst_group=None,
                worst_violation=float("nan"),
            ) from exc  # fmt: skip
        solve_time = time.perf_counter() - t0
        res = MultiPhaseResult.from_solution(self, sol, self._solver.stats(), P, solve_time)
        if not res.success and not allow_failure:
            res.raise_if_failed()
        return res


# --------------------------------------------------------------------------- the result
@dataclass(frozen=True, eq=False)
class MultiPhaseResult:
    """One solve of a :class:`TranscribedMultiPhase` (SI units).

    Attributes:
        nlp: the transcribed problem.
        phases: one :class:`~ocp.result.OcpResult` per phase (times local to the phase).
        success, status, iterations, solve_time: the solver's outcome.
        cost: total objective (sum of the phases' costs).
        link_violations: maximum violation per link (SI units of the link).
        t0: start time of each phase on the concatenated time axis [s].
        w_scaled, lam_x, lam_g: raw scaled primal and dual solution (warm starts).
    """

    nlp: TranscribedMultiPhase
    phases: tuple[OcpResult, ...]
    success: bool
    status: str
    iterations: int
    solve_time: float
    cost: float
    link_violations: dict[str, float]
    t0: Arr
    w_scaled: Arr
    lam_x: Arr
    lam_g: Arr
    _names: tuple[str, ...] = field(default=(), repr=False)

    @classmethod
    def from_solution(
        cls, nlp: TranscribedMultiPhase, sol: Mapping[str, Any], stats: Mapping[str, Any],
        P: Arr, solve_time: float,
    ) -> MultiPhaseResult:  # fmt: skip
        """Split an ``nlpsol`` output into the phases' results."""
        w = np.asarray(sol["x"], dtype=float).reshape(-1)
        lam_x = np.asarray(sol["lam_x"], dtype=float).reshape(-1)
        lam_g = np.asarray(sol["lam_g"], dtype=float).reshape(-1)
        results = []
        for i, ph in enumerate(nlp.phases):
            wi, Pi = nlp._split(w, nlp._w_off, i), nlp._split(P, nlp._p_off, i)
            fi = sum(ph.cost_terms(wi, Pi).values()) / ph.scaling.cost
            part = {"x": wi, "f": fi, "lam_x": nlp._split(lam_x, nlp._w_off, i),
                    "lam_g": nlp._split(lam_g, nlp._g_off, i)}  # fmt: skip
            results.append(OcpResult.from_solution(ph, part, stats, Pi, solve_time))
        gl = np.asarray(nlp._link_fn(w, P), dtype=float).reshape(-1)
        links: dict[str, float] = {}
        off = 0
        for ln in nlp.problem.links:
            n = ln.lb.size
            v = gl[off : off + n] * ln.scale
            links[ln.name] = float(np.max(np.maximum(np.maximum(ln.lb - v, v - ln.ub), 0.0)))
            off += n
        Ts = np.array([r.T for r in results])
        return cls(
            nlp=nlp, phases=tuple(results), success=bool(stats.get("success", False)),
            status=_status_string(stats, nlp.solver_config.plugin),
            iterations=int(stats.get("iter_count", -1)), solve_time=float(solve_time),
            cost=float(sol["f"]) * nlp.cost_scale, link_violations=links,
            t0=np.concatenate([[0.0], np.cumsum(Ts)[:-1]]), w_scaled=w, lam_x=lam_x,
            lam_g=lam_g, _names=tuple(p.name for p in nlp.problem.phases),
        )  # fmt: skip

    def phase(self, phase: int | str) -> OcpResult:
        """The result of one phase (index or name): an :class:`~ocp.result.OcpResult`."""
        return self.phases[self.nlp.problem.index(phase)]

    @property
    def durations(self) -> Arr:
        """Each phase's duration [s]."""
        return np.array([r.T for r in self.phases])

    @property
    def T(self) -> float:
        """Total duration [s]."""
        return float(np.sum(self.durations))

    @property
    def t(self) -> Arr:
        """Node times of every phase on the concatenated axis, ``(sum (N_i + 1),)`` [s];
        a junction appears twice (the end of one phase, the start of the next)."""
        return np.concatenate([t0 + r.t for t0, r in zip(self.t0, self.phases, strict=True)])

    @property
    def X(self) -> Arr:
        """States at those nodes, ``(sum (N_i + 1), nx)`` (phases with equal ``nx``)."""
        sizes = {r.X.shape[1] for r in self.phases}
        if len(sizes) != 1:
            raise OcpDefinitionError(
                f"the phases have states of different sizes {sorted(sizes)}: use phase(i).X"
            )
        return np.vstack([r.X for r in self.phases])

    @property
    def violations(self) -> dict[str, float]:
        """Maximum violation per group, keyed ``'phase.group'``, and per link."""
        out = {f"{n}.{k}": v for n, r in zip(self._names, self.phases, strict=True)
               for k, v in r.violations.items()}  # fmt: skip
        out.update(self.link_violations)
        return out

    def sample(self, t: Any) -> SampledTrajectory:
        """States and controls at times ``t`` [s] of the concatenated axis ``[0, T]``
        (at a junction time, the later phase's values)."""
        ts = np.atleast_1d(np.asarray(t, dtype=float)).reshape(-1)
        if np.any(ts < -1e-9 * self.T) or np.any(ts > self.T * (1 + 1e-9)):
            raise OcpDefinitionError(
                f"sample times must lie in [0, {self.T:.6g}] s; got [{ts.min():.6g}, "
                f"{ts.max():.6g}]"
            )
        which = np.clip(np.searchsorted(self.t0, ts, side="right") - 1, 0, len(self.phases) - 1)
        parts = [self.phases[int(i)].sample(
            float(np.clip(ti - self.t0[int(i)], 0.0, self.phases[int(i)].T)))
            for ti, i in zip(ts, which, strict=True)]  # fmt: skip
        return SampledTrajectory(ts, np.vstack([p.states for p in parts]),
                                 np.vstack([p.controls for p in parts]),
                                 np.vstack([p.aux for p in parts]))  # fmt: skip

    def raise_if_failed(self) -> MultiPhaseResult:
        """Raise :class:`~ocp.errors.OcpSolveError` if the solve failed; else ``self``."""
        if self.success:
            return self
        worst, val, rank = None, 0.0, 0.0
        for n, r in zip(self._names, self.phases, strict=True):
            g, v = r.worst_violation
            if g is not None and r.violations_scaled[g] > rank:
                worst, val, rank = f"{n}.{g}", v, r.violations_scaled[g]
        if worst is None and self.link_violations:  # no phase group: the worst link
            worst = max(self.link_violations, key=lambda k: self.link_violations[k])
            val = self.link_violations[worst]
            worst = worst if val > 0.0 else None
        raise OcpSolveError(
            f"{self.nlp.solver_config.plugin} failed on the multi-phase problem "
            f"{self.nlp.problem.name!r} ({len(self.phases)} phases): status {self.status!r} "
            f"after {self.iterations} iterations; " + _hint(self.status, worst, val),
            status=self.status, iterations=self.iterations, worst_group=worst,
            worst_violation=val,
        )  # fmt: skip


__all__ = [
    "Link",
    "MultiPhaseProblem",
    "MultiPhaseResult",
    "Phase",
    "TranscribedMultiPhase",
]
