"""The transcription engine shared by multiple shooting and collocation.

A :class:`Transcription` (the swappable object: :class:`~ocp.multiple_shooting.MultipleShooting`,
:class:`~ocp.collocation.DirectCollocation`) turns an
:class:`~ocp.problem.OptimalControlProblem` into a :class:`TranscribedOcp`: ONE parametric
SX NLP, built once, with an ``nlpsol`` solver attached, solvable many times with new
parameter values and warm starts, and exportable as a named ``casadi.Function``
(:meth:`TranscribedOcp.to_function`) for NMPC.

NLP layout (stage order, what fatrop's and HPIPM's structure detection need). On a uniform
grid ``t_k = k T / N``, ``k = 0 .. N``, with every variable divided by its nominal scale:

    w = [ s_0, c_0,  s_1, c_1,  ...,  s_{N-1}, c_{N-1},  s_N ]
    s_k = [x_k; T_k]              ("stage state": T_k only with a free horizon)
    c_k = [u_k; aux_k; v_k]       ("stage control": v_k = transcription's interval
                                   variables, e.g. collocation states)
    g  = [ gap_0, G_0,  gap_1, G_1,  ...,  gap_{N-1}, G_{N-1},  G_N ]
    gap_k = [x_{k+1} - F_k(x_k, u_k, v_k);  T_{k+1} - T_k]          (equalities)
    G_0   = [initial state; interval equations of 0; path constraints at node 0]
    G_k   = [interval equations of k; path constraints at node k]
    G_N   = [state-only path constraints at node N; terminal constraints]

A free horizon ``T`` is a stage state constant across stages (``T_{k+1} = T_k``), so the
NLP keeps its stage structure; the time scaling is ``h = T_k / N`` inside stage ``k``.
The objective is a sum of stage terms (Lagrange quadratures) plus terminal terms.
"""

from __future__ import annotations

import os
import time
import warnings
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from dynamics.hints import Arr, ParseableEnum
from ocp.assembly import (
    StageFunctions,
    assemble_flat,
    assemble_mapped,
    compile_stage_functions,
    compile_stage_functions_later,
    engine_threads,
    load_stage_functions,
)
from ocp.cache import cache_enabled
from ocp.errors import OcpDefinitionError, OcpSolveError, SolverOptionError
from ocp.initial_guess import InitialGuess
from ocp.jit import CompiledLibrary, SourceTooLargeError, compiler_available
from ocp.nlp_cache import BuildReport, cached_nlpsol
from ocp.problem import (
    FixedHorizon,
    FreeHorizon,
    OptimalControlProblem,
    Scaling,
)
from ocp.solvers import SolverConfig, SolverKind, _raise_if_option_error
from ocp.stages import StageModel, build_stage_model, index_table

if TYPE_CHECKING:
    from ocp.result import OcpResult



#: The ``nlpsol`` options through which each solver takes the block derivatives (the
#: others differentiate the mapped NLP themselves, by CasADi's AD over the map).
_DERIVATIVE_OPTIONS: dict[SolverKind, frozenset[str]] = {
    SolverKind.IPOPT: frozenset({"grad_f", "jac_g", "hess_lag"}),
    SolverKind.FATROP: frozenset(),
    SolverKind.SQP: frozenset({"hess_lag"}),
}
_ALL_BLOCKS = frozenset({"grad_f", "jac_g", "hess_lag"})


class BuildMode(ParseableEnum):
    """How :meth:`Transcription.transcribe` builds the NLP (:mod:`ocp.assembly`).

    * ``FLAT``: one flat SX graph, derivatives by ``nlpsol`` (build time grows with N).
    * ``STAGES``: one stage Function mapped over the horizon, block derivatives,
      interpreted (build in a fraction of a second, independent of N).
    * ``COMPILED``: the same stage Functions compiled to C by the system compiler, the
      library cached in the private build cache (:mod:`ocp.jit`): the first build pays
      the compilation, later builds of the same structure load it.
    * ``AUTO``: ``COMPILED`` when its library is already cached, otherwise ``STAGES``
      while the library compiles in a detached process for the next build
      (:meth:`TranscribedOcp._stage_functions`).
    """

    FLAT = "flat"
    STAGES = "stages"
    COMPILED = "compiled"
    AUTO = "auto"


@dataclass(frozen=True)
class IntervalPieces:
    """What a transcription returns for one interval ``[t_k, t_k + h]`` (unscaled SX).

    Attributes:
        x_end: the state at the end of the interval, ``F_k``.
        equations: interval equations (= 0), e.g. collocation conditions; may be empty.
        equation_scale: nominal magnitude of each equation (the NLP sees ``eq / scale``).
        quadratures: one integral per Lagrange term over the interval.
    """

    x_end: ca.SX
    equations: ca.SX
    equation_scale: Arr
    quadratures: ca.SX


@dataclass
class _Layout:
    """Index bookkeeping of the NLP (all arrays index into w or g)."""

    N: int
    nx: int
    nu: int
    na: int
    nv: int
    free_T: bool
    x_idx: list[NDArray[np.int64]] = field(default_factory=list)
    T_idx: list[int] = field(default_factory=list)
    u_idx: list[NDArray[np.int64]] = field(default_factory=list)
    a_idx: list[NDArray[np.int64]] = field(default_factory=list)
    v_idx: list[NDArray[np.int64]] = field(default_factory=list)
    w_scale: Arr = field(default_factory=lambda: np.zeros(0))
    w_group: list[str] = field(default_factory=list)
    g_scale: Arr = field(default_factory=lambda: np.zeros(0))
    g_group: list[str] = field(default_factory=list)


class Transcription(ABC):
    """A direct transcription of an OCP on ``N`` uniform intervals (abstract).

    Subclasses implement :meth:`_interval` (the discretised dynamics and quadrature on one
    interval), :meth:`_n_interval_vars` / :meth:`_interval_taus` (their extra variables
    and the normalised times at which those variables are guessed) and
    :meth:`_state_sampler` (states inside an interval, consistent with the scheme).
    """

    def __init__(self, N: int) -> None:
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
            raise OcpDefinitionError(
                f"N = {N!r} intervals is invalid: it must be an integer >= 1 (e.g. N=40)"
            )
        self.N = int(N)

    # -- scheme-specific hooks ------------------------------------------------------
    @abstractmethod
    def _n_interval_vars(self, nx: int) -> int:
        """Number of extra variables per interval (collocation states ...)."""

    @abstractmethod
    def _interval_taus(self) -> Arr:
        """Normalised times in ``[0, 1]`` of the extra variables (one per ``nx`` block)."""

    @abstractmethod
    def _interval(
        self,
        prob: OptimalControlProblem,
        lagrange: ca.Function,
        xk: ca.SX,
        vk: ca.SX,
        uk: ca.SX,
        ak: ca.SX,
        p_ode: ca.SX,
        pik: ca.SX,
        tk: ca.SX | float,
        h: ca.SX | float,
        T: ca.SX | float,
    ) -> IntervalPieces:
        """Discretise ``[t_k, t_k + h]``; ``lagrange(x, u, aux, t, T, p) -> integrands``."""

    @abstractmethod
    def _state_sampler(self, prob: OptimalControlProblem) -> ca.Function:
        """``sampler(xk, vk, uk, p_ode, h, tau) -> x(t_k + tau h)`` for ``tau`` in [0, 1]."""

    def describe(self) -> str:
        """Short human-readable description (used in results and messages)."""
        return f"{type(self).__name__}(N={self.N})"

    # -- the engine -------------------------------------------------------------------
    def transcribe(
        self,
        problem: OptimalControlProblem,
        solver: SolverConfig | None = None,
        *,
        cache: bool | None = None,
        build: BuildMode | str = BuildMode.AUTO,
    ) -> TranscribedOcp:
        """Build the parametric NLP and its solver once (see the module docstring).

        ``cache``: use the persistent build cache (compiled stage libraries, serialised
        flat solvers); ``None`` follows :func:`ocp.cache.cache_enabled`. ``build``: how the
        NLP is assembled (:class:`BuildMode`); every mode gives the same NLP.
        """
        if not isinstance(problem, OptimalControlProblem):
            raise OcpDefinitionError(
                f"transcribe() needs an OptimalControlProblem, got {type(problem).__name__}"
            )
        cfg = solver if solver is not None else SolverConfig.ipopt()
        return TranscribedOcp(problem, self, cfg, cache=cache, build=build)


class TranscribedOcp:
    """A transcribed OCP: one parametric SX NLP with its solver, built once.

    Create it with :meth:`Transcription.transcribe`. Then :meth:`solve` as often as needed
    with new ``parameters`` and warm starts; :meth:`to_function` exports the solve as a
    named ``casadi.Function``.

    Attributes:
        problem: the declaration it was built from (do not modify it afterwards).
        transcription: the scheme.
        solver_config: the solver used.
        N: number of intervals.
        build_time: seconds spent building the NLP and the solver.
        build_report: how the solver was obtained (built or loaded from the build cache,
            :class:`~ocp.nlp_cache.BuildReport`).
        nlp: the NLP dict ``{'x', 'p', 'f', 'g'}`` (SX, scaled variables).
    """

    def __init__(
        self,
        problem: OptimalControlProblem,
        transcription: Transcription,
        solver: SolverConfig,
        *,
        cache: bool | None = None,
        build: BuildMode | str = BuildMode.AUTO,
    ) -> None:
        if not isinstance(solver, SolverConfig):
            raise SolverOptionError(
                f"solver must be a SolverConfig (e.g. SolverConfig.ipopt()), got {solver!r}"
            )
        problem.check_complete()
        t_start = time.perf_counter()
        self.problem = problem
        self.transcription = transcription
        self.solver_config = solver
        self.N = transcription.N
        self.scaling: Scaling = problem.scaling()
        # resolved now, so that a solver built later (the warm variant) follows the same choice
        self._cache = cache_enabled() if cache is None else bool(cache)
        try:
            requested = BuildMode.parse(build)
        except ValueError as exc:
            raise OcpDefinitionError(str(exc)) from exc
        #: how the NLP was built (``AUTO`` resolved to what it chose).
        self.build: BuildMode = requested
        #: the compiled stage library, when one is used.
        self.compile_report: CompiledLibrary | None = None
        #: whether this build started compiling its stage library for later builds.
        self.compiling_in_background = False
        self._build_nlp()
        self._solver, self.build_report = self._make_solver(solver)
        self._warm_solver: ca.Function | None = None
        self.warm_build_time = 0.0
        self.build_time = time.perf_counter() - t_start

    # ------------------------------------------------------------------ building
    @property
    def free_horizon(self) -> bool:
        """Whether the horizon length is a decision variable."""
        return isinstance(self.problem.horizon, FreeHorizon)

    @property
    def n_parameters(self) -> int:
        """Length of the NLP parameter vector."""
        return int(self._P.numel())

    def _build_nlp(self) -> None:
        prob, N = self.problem, self.N
        model = build_stage_model(prob, self.transcription)
        self._model = model
        n_glob = sum(p.size for p in prob.parameters if not p.per_node)
        n_node = sum(p.size * (N + 1) for p in prob.parameters if p.per_node)
        n_P = n_glob + n_node
        if self.build is BuildMode.FLAT:
            asm = assemble_flat(model, prob, n_P)
        else:
            asm = assemble_mapped(model, prob, n_P, self._stage_functions(model),
                                  threads=engine_threads())  # fmt: skip
        self._derivative_options = asm.derivative_options
        self.nlp = asm.nlp
        self._P = asm.nlp["p"]
        self._x0_fn = model.x0_fn
        self._p_ode_fn = model.p_ode_fn

        nx, nu, na, nv, ns, nz = model.nx, model.nu, model.na, model.nv, model.ns, model.nz
        lay = _Layout(N=N, nx=nx, nu=nu, na=na, nv=nv, free_T=model.free_T)
        lay.x_idx = list(index_table(0, nz, N + 1, nx))
        lay.T_idx = [k * nz + nx for k in range(N + 1)] if model.free_T else []
        lay.u_idx = list(index_table(ns, nz, N, nu))
        lay.a_idx = list(index_table(ns + nu, nz, N, na))
        lay.v_idx = list(index_table(ns + nu + na, nz, N, nv))
        we, ge = model.w_entries(), model.g_entries()
        self._w_lb, self._w_ub = we.lb, we.ub
        self._g_lb, self._g_ub = ge.lb, ge.ub
        lay.w_scale, lay.w_group = we.scale, list(we.group)
        lay.g_scale, lay.g_group = ge.scale, list(ge.group)
        self._layout = lay
        self._index_tables(lay)
        self._equality = [bool(a == b) for a, b in zip(self._g_lb, self._g_ub, strict=True)]
        wv, P = asm.nlp["x"], asm.nlp["p"]
        self._cost_fn = ca.Function(f"{prob.name}_cost_terms", [wv, P], [asm.terms],
                                    ["w", "p"], ["terms"])  # fmt: skip
        self._g_fn = ca.Function(f"{prob.name}_g", [wv, P], [asm.nlp["g"]], ["w", "p"], ["g"])
        self._pi_fn = ca.Function("node_params", [P], [asm.node_params])
        self._sampler = self.transcription._state_sampler(prob)

    def _stage_functions(self, model: StageModel) -> StageFunctions:
        """Resolve ``AUTO``; compile (or load) the stage library when asked.

        ``AUTO`` loads the library when it is cached; otherwise it builds interpreted and,
        with the cache on and a compiler present, starts the compilation in a detached
        process (``ARPO_COMPILE=0`` prevents it, ``ARPO_COMPILE=1`` compiles now instead)
        so that the next build of this structure loads it.
        """
        # compiled stage Functions are only evaluated, never differentiated: a solver must
        # take every block derivative (IPOPT), else it differentiates the NLP itself
        takes_blocks = _DERIVATIVE_OPTIONS[self.solver_config.kind] >= _ALL_BLOCKS
        if self.build is BuildMode.COMPILED:
            if not takes_blocks:
                raise OcpDefinitionError(
                    f"build='compiled' needs IPOPT (the only solver that takes the compiled "
                    f"block derivatives); {self.solver_config.plugin} differentiates the NLP "
                    "itself: use build='stages' or 'flat'"
                )
            # the cached library first: that needs no derivative Functions at all
            fns, self.compile_report = (load_stage_functions(model)
                                        or compile_stage_functions(model))  # fmt: skip
            return fns
        if self.build is BuildMode.STAGES:
            return StageFunctions.of(model)
        self.build = BuildMode.STAGES
        if not (self._cache and takes_blocks and compiler_available()):
            return StageFunctions.of(model)
        loaded = load_stage_functions(model)
        want = os.environ.get("ARPO_COMPILE", "").strip()
        if loaded is None and want == "1":
            try:
                loaded = compile_stage_functions(model)
            except SourceTooLargeError as err:
                warnings.warn(str(err), stacklevel=2)
        if loaded is not None:
            self.build = BuildMode.COMPILED
            fns, self.compile_report = loaded
            return fns
        if want != "0":
            self.compiling_in_background = compile_stage_functions_later(model)
        return StageFunctions.of(model)

    def _index_tables(self, lay: _Layout) -> None:
        """Index arrays for the per-solve bookkeeping (unpacking, guesses, violations).

        Built once so that :meth:`unpack`, :meth:`guess_vector` and :meth:`_violations`
        are a few NumPy operations per solve instead of Python loops over the nodes and
        over every NLP entry (at N = 800 those loops cost as much as a third of IPOPT's
        time on a CW transfer).
        """

        def table(idx: list[NDArray[np.int64]], n: int) -> NDArray[np.int64]:
            return np.array(idx, dtype=np.int64).reshape(len(idx), n)

        self._x_tab = table(lay.x_idx, lay.nx)  # (N+1, nx)
        self._u_tab = table(lay.u_idx, lay.nu)  # (N, nu)
        self._a_tab = table(lay.a_idx, lay.na)
        self._v_tab = table(lay.v_idx, lay.nv)
        self._T_tab = np.array(lay.T_idx, dtype=np.int64)
        order: dict[str, tuple[list[int], list[int]]] = {}
        for i, name in enumerate(lay.g_group):
            order.setdefault(name, ([], []))[0].append(i)
        for i, name in enumerate(lay.w_group):
            order.setdefault(name, ([], []))[1].append(i)
        self._groups = [
            (name, np.array(gi, dtype=np.int64), np.array(wi, dtype=np.int64))
            for name, (gi, wi) in order.items()
            if name != "interval_variables"
        ]

    def _make_solver(self, cfg: SolverConfig) -> tuple[ca.Function, BuildReport]:
        opts = cfg.nlpsol_options(self._equality if cfg.kind is SolverKind.FATROP else None)
        name = f"{self.problem.name}_nlp"
        try:
            if self.build is not BuildMode.FLAT:
                # derivatives come from the stage blocks; nothing to differentiate or cache
                t0 = time.perf_counter()
                opts.pop("jit", None)
                opts.pop("compiler", None)
                opts.pop("jit_options", None)
                opts.update({k: v for k, v in self._derivative_options.items()
                             if k in _DERIVATIVE_OPTIONS[cfg.kind]})  # fmt: skip
                solver = ca.nlpsol(name, cfg.plugin, self.nlp, opts)
                lib = self.compile_report
                source = "cache" if lib is not None and lib.cached else "built"
                seconds = time.perf_counter() - t0 + (lib.build_time_s if lib else 0.0)
                report = BuildReport(name, source, seconds, None, False, self._build_note())
                return solver, report
            return cached_nlpsol(name, cfg.plugin, self.nlp, opts, enabled=self._cache)
        except RuntimeError as exc:
            _raise_if_option_error(exc, cfg.kind, cfg.qpsol)
            raise OcpDefinitionError(
                f"building the {cfg.plugin} solver failed for {self.transcription.describe()}: "
                f"{str(exc).strip().splitlines()[-1]}"
            ) from exc

    def _build_note(self) -> str:
        """How the stage functions were obtained, for the build report and the console."""
        lib = self.compile_report
        if lib is not None:
            how = "loaded from the cache" if lib.cached else "compiled"
            return f"stage library {how} in {lib.build_time_s:.2f} s ({lib.library.name})"
        if self.build is BuildMode.FLAT:
            return "flat SX graph"
        if self.compiling_in_background:
            return ("interpreted stages; their library is compiling in the background "
                    "for the next run")
        return "interpreted stages" + ("" if self._cache else ", cache off")

    def _warm(self) -> ca.Function:
        cfg = self.solver_config.warm_variant()
        if cfg is self.solver_config:
            return self._solver
        if self._warm_solver is None:
            t0 = time.perf_counter()
            self._warm_solver, _ = self._make_solver(cfg)
            self.warm_build_time = time.perf_counter() - t0
        return self._warm_solver

    # ------------------------------------------------------------------ parameters
    def pack_parameters(self, parameters: Mapping[str, Any] | None = None) -> Arr:
        """The NLP parameter vector from ``{name: value}`` (defaults fill the rest).

        A global parameter takes ``size`` numbers; a per-node one an array of shape
        ``(N + 1, size)``, row ``k`` for node ``k`` (or ``size`` numbers, held over the
        horizon; a scalar per-node parameter also takes ``N + 1`` numbers).
        """
        given = dict(parameters or {})
        known = {p.name for p in self.problem.parameters}
        unknown = set(given) - known
        if unknown:
            raise OcpDefinitionError(
                f"unknown parameter(s) {sorted(unknown)}; this problem declares "
                f"{sorted(known) or 'none'}"
            )
        glob: list[Arr] = []
        node: list[Arr] = []
        for par in self.problem.parameters:
            val = given.get(par.name, par.default)
            if val is None:
                raise OcpDefinitionError(
                    f"parameter '{par.name}' has no value: pass parameters={{'{par.name}': ...}}"
                    " or declare it with a default"
                )
            arr = np.asarray(val, dtype=float)
            if par.per_node:
                if arr.size == par.size:
                    arr = np.repeat(arr.reshape(1, par.size), self.N + 1, axis=0)
                elif arr.ndim == 1 and par.size == 1:
                    arr = arr.reshape(-1, 1)
                if arr.shape != (self.N + 1, par.size):
                    raise OcpDefinitionError(
                        f"parameter '{par.name}' is per node: expected shape "
                        f"({self.N + 1}, {par.size}), one row per node, or {par.size} "
                        f"numbers, got {arr.shape}"
                    )
                node.append(arr.reshape(-1))
            else:
                if arr.size != par.size:
                    raise OcpDefinitionError(
                        f"parameter '{par.name}': expected {par.size} numbers, got shape "
                        f"{arr.shape}"
                    )
                glob.append(arr.reshape(-1))
            if not np.all(np.isfinite(arr)):
                raise OcpDefinitionError(f"parameter '{par.name}' contains NaN or inf")
        parts = glob + node
        return np.concatenate(parts) if parts else np.zeros(0)

    def _node_params(self, P: Arr, k: int) -> Arr:
        """The stacked parameter vector (``prob.p`` layout) of node ``k``."""
        return self._node_param_matrix(P)[:, k]

    def _node_param_matrix(self, P: Arr) -> Arr:
        """All nodes' parameter vectors as columns, shape ``(n_p, N + 1)``."""
        out = np.asarray(self._pi_fn(P), dtype=float)
        return out.reshape(-1, self.N + 1) if out.size else np.zeros((0, self.N + 1))

    # ------------------------------------------------------------------ guesses
    def horizon_guess(self) -> float:
        """The horizon used to place guesses (fixed T, or the free horizon's guess) [s]."""
        hz = self.problem.horizon
        return hz.T if isinstance(hz, FixedHorizon) else hz.guess  # type: ignore[union-attr]

    def default_guess(self, P: Arr) -> InitialGuess:
        """Constant initial state (zeros without one), controls at zero clipped to bounds."""
        T = self.horizon_guess()
        if self._x0_fn is not None:
            x0 = np.asarray(self._x0_fn(self._node_params(P, 0)), dtype=float).reshape(-1)
        else:
            x0 = np.clip(np.zeros(self.problem.nx), self.problem.state_lb, self.problem.state_ub)
        return InitialGuess(np.array([0.0, T]), np.vstack([x0, x0]))

    def guess_vector(self, guess: InitialGuess, T: float | None = None) -> Arr:
        """Scaled NLP primal vector from an :class:`InitialGuess`."""
        prob, lay, N = self.problem, self._layout, self.N
        if guess.states.shape[1] != prob.nx:
            raise OcpDefinitionError(
                f"initial guess has {guess.states.shape[1]} states (columns), the problem has "
                f"{prob.nx}"
            )
        if guess.controls is not None and guess.controls.shape[1] != prob.nu:
            raise OcpDefinitionError(
                f"initial guess has {guess.controls.shape[1]} controls (columns), the problem "
                f"has {prob.nu}"
            )
        if guess.aux is not None and guess.aux.shape[1] != prob.n_aux:
            raise OcpDefinitionError(
                f"initial guess has {guess.aux.shape[1]} aux controls (columns), the problem "
                f"has {prob.n_aux}"
            )
        if T is None:
            T = guess.horizon if self.free_horizon else self.horizon_guess()
        if self.free_horizon:
            hz = prob.horizon
            T = float(np.clip(T, hz.lb, hz.ub))  # type: ignore[union-attr]
        w = np.zeros(len(self._w_lb))
        tau_nodes = np.arange(N + 1) / N
        Xn = guess.states_at(tau_nodes)
        tau_mid = (np.arange(N) + 0.5) / N
        Un = guess.controls_at(tau_mid)
        An = guess.aux_at(tau_mid)
        if Un is None:
            Un = np.repeat(np.clip(0.0, prob.control_lb, prob.control_ub).reshape(1, -1), N, 0)
        if An is None:
            An = np.repeat(np.clip(0.0, prob.aux_lb, prob.aux_ub).reshape(1, -1), N, 0)
        taus = self.transcription._interval_taus()
        w[self._x_tab] = Xn
        if lay.free_T:
            w[self._T_tab] = T
        w[self._u_tab] = Un
        w[self._a_tab] = An
        if lay.nv:
            for k in range(N):
                Xc = guess.states_at((k + taus) / N)
                w[lay.v_idx[k]] = Xc.reshape(-1)
        return w / lay.w_scale

    # ------------------------------------------------------------------ solving
    def solve(
        self,
        parameters: Mapping[str, Any] | None = None,
        guess: InitialGuess | OcpResult | None = None,
        *,
        warm_start: OcpResult | None = None,
        allow_failure: bool = False,
    ) -> OcpResult:
        """Solve the NLP for the given parameter values.

        Args:
            parameters: ``{name: value}`` for the declared parameters (defaults fill in).
            guess: an :class:`InitialGuess` or a previous result (its trajectory is used
                as the primal guess, re-interpolated if it came from another NLP).
            warm_start: a previous result of THIS NLP: its primal and dual solution start
                the solver (``x0``, ``lam_x0``, ``lam_g0``; IPOPT in warm-start mode).
            allow_failure: return a result with ``success=False`` instead of raising.

        Raises:
            OcpSolveError: when the solver fails and ``allow_failure`` is false; the message
                has the status, the iteration count, the worst constraint group and a hint.
        """
        from ocp.result import OcpResult  # local: result imports this module

        P = self.pack_parameters(parameters)
        lam_x0 = np.zeros(len(self._w_lb))
        lam_g0 = np.zeros(len(self._g_lb))
        solver = self._solver
        if warm_start is not None:
            if guess is not None:
                raise OcpDefinitionError("give either guess= or warm_start=, not both")
            if not isinstance(warm_start, OcpResult):
                raise OcpDefinitionError(
                    f"warm_start must be an OcpResult, got {type(warm_start).__name__}"
                )
            if warm_start.nlp is self:
                w0 = warm_start.w_scaled
                lam_x0 = warm_start.lam_x
                lam_g0 = warm_start.lam_g
                solver = self._warm()
            else:
                w0 = self.guess_vector(warm_start.as_guess(), warm_start.T)
        elif guess is None:
            w0 = self.guess_vector(self.default_guess(P))
        elif isinstance(guess, OcpResult):
            w0 = self.guess_vector(guess.as_guess(), guess.T)
        elif isinstance(guess, InitialGuess):
            w0 = self.guess_vector(guess)
        else:
            raise OcpDefinitionError(
                f"guess must be an InitialGuess or an OcpResult, got {type(guess).__name__}"
            )
        w0 = np.clip(w0, self._w_lb, self._w_ub)
        t0 = time.perf_counter()
        try:
            sol = solver(
                x0=w0, p=P, lbx=self._w_lb, ubx=self._w_ub, lbg=self._g_lb, ubg=self._g_ub,
                lam_x0=lam_x0, lam_g0=lam_g0,
            )  # fmt: skip
        except RuntimeError as exc:
            _raise_if_option_error(exc, self.solver_config.kind, self.solver_config.qpsol)
            raise OcpSolveError(
                f"{self.solver_config.plugin} raised during the solve: "
                f"{str(exc).strip().splitlines()[-1]}",
                status="exception",
                iterations=0,
                worst_group=None,
                worst_violation=float("nan"),
            ) from exc
        solve_time = time.perf_counter() - t0
        stats = solver.stats()
        result = OcpResult.from_solution(self, sol, stats, P, solve_time)
        if not result.success and not allow_failure:
            result.raise_if_failed()
        return result

    # ------------------------------------------------------------------ evaluation
    def violations(self, w_scaled: Arr, P: Arr) -> dict[str, float]:
        """Maximum violation per named group at a primal point (SI units of each group)."""
        return self._violations(w_scaled, P)[0]

    def _violations(self, w_scaled: Arr, P: Arr) -> tuple[dict[str, float], dict[str, float]]:
        """(SI, scaled) maximum violation per group; the scaled one ranks groups fairly."""
        lay = self._layout
        si: dict[str, float] = {}
        scaled: dict[str, float] = {}
        w_scaled = np.asarray(w_scaled, dtype=float).reshape(-1)
        gval = np.asarray(self._g_fn(w_scaled, P), dtype=float).reshape(-1)
        vg = np.maximum(np.maximum(self._g_lb - gval, gval - self._g_ub), 0.0)
        vw = np.maximum(np.maximum(self._w_lb - w_scaled, w_scaled - self._w_ub), 0.0)
        vg_si, vw_si = vg * lay.g_scale, vw * lay.w_scale
        # fmax ignores NaN entries (a NaN never ranks as the worst violation), initial 0
        for name, gi, wi in self._groups:
            si[name] = float(max(np.fmax.reduce(vg_si[gi], initial=0.0),
                                 np.fmax.reduce(vw_si[wi], initial=0.0)))  # fmt: skip
            scaled[name] = float(max(np.fmax.reduce(vg[gi], initial=0.0),
                                     np.fmax.reduce(vw[wi], initial=0.0)))  # fmt: skip
        for c in self.problem.constraints:
            si.setdefault(c.name, 0.0)
            scaled.setdefault(c.name, 0.0)
        return si, scaled

    def cost_terms(self, w_scaled: Arr, P: Arr) -> dict[str, float]:
        """Weighted objective terms by name (they sum to the total cost)."""
        vals = np.asarray(self._cost_fn(w_scaled, P), dtype=float).reshape(-1)
        return {c.name: float(v) for c, v in zip(self.problem.costs, vals, strict=True)}

    def unpack(self, w_scaled: Arr) -> dict[str, Any]:
        """SI-unit arrays ``X (N+1, nx)``, ``U (N, nu)``, ``A (N, n_aux)``, ``V (N, nv)``, ``T``.

        One row per node (``X``) or interval (``U``, ``A``, ``V``).
        """
        lay = self._layout
        w = np.asarray(w_scaled, dtype=float).reshape(-1) * lay.w_scale
        X = w[self._x_tab]
        U = w[self._u_tab]
        A = w[self._a_tab]
        V = w[self._v_tab]
        T = float(w[lay.T_idx[-1]]) if lay.free_T else self.horizon_guess()
        return {"X": X, "U": U, "A": A, "V": V, "T": T}

    def sample_states(
        self, X: Arr, U: Arr, V: Arr, T: float, P: Arr, t: Arr
    ) -> Arr:
        """States at times ``t`` [s] consistent with the scheme (see the transcription).

        ``X (N+1, nx)``, ``U (N, nu)``, ``V (N, nv)`` as in :meth:`unpack`; returns shape
        ``(len(t), nx)``.
        """
        N = self.N
        h = T / N
        t = np.asarray(t, dtype=float).reshape(-1)
        out = np.zeros((t.size, self.problem.nx))
        Pi = self._node_param_matrix(P)
        for i, ti in enumerate(t):
            k = int(np.clip(np.floor(ti / h), 0, N - 1))
            tau = float(np.clip(ti / h - k, 0.0, 1.0))
            p_ode = np.asarray(self._p_ode_fn(Pi[:, k]), dtype=float)
            out[i] = np.asarray(
                self._sampler(X[k], V[k] if V.size else np.zeros(0), U[k]
                              if U.size else np.zeros(0), p_ode, h, tau),
                dtype=float,
            ).reshape(-1)  # fmt: skip
        return out

    # ------------------------------------------------------------------ export
    def to_function(self, name: str | None = None) -> ca.Function:
        """The solve as a named ``casadi.Function`` (for NMPC and code that owns no Python).

        Inputs: one per declared parameter (its name; per-node ones of shape
        ``(N+1, size)``), then ``x_guess (N+1, nx)``, ``u_guess (N, nu)``,
        ``aux_guess (N, n_aux)`` and ``T_guess`` (scalar; ignored with a fixed horizon).
        Interval variables (collocation states) are guessed by linear interpolation of
        ``x_guess``. Outputs: ``states (N+1, nx)``, ``controls (N, nu)``,
        ``aux (N, n_aux)``, ``T``, ``cost`` (SI units); one row per node or interval, as
        in :class:`~ocp.result.OcpResult`. The solver's status is not an
        output: check ``to_function`` results against the constraints, or use
        :meth:`solve` where failures raise.
        """
        prob, lay, N = self.problem, self._layout, self.N
        par_syms = []
        glob: list[ca.MX] = []
        node: list[ca.MX] = []
        for par in prob.parameters:
            if par.per_node:
                s = ca.MX.sym(par.name, N + 1, par.size)
                node.append(ca.vec(s.T))
            else:
                s = ca.MX.sym(par.name, par.size)
                glob.append(s)
            par_syms.append(s)
        P = ca.vertcat(*(glob + node)) if (glob or node) else ca.MX(0, 1)
        # the NLP's natural layout is one column per node: transpose once at the boundary
        xg_in = ca.MX.sym("x_guess", N + 1, prob.nx)
        ug_in = ca.MX.sym("u_guess", N, prob.nu)
        ag_in = ca.MX.sym("aux_guess", N, prob.n_aux)
        xg, ug, ag = xg_in.T, ug_in.T, ag_in.T
        Tg = ca.MX.sym("T_guess")
        taus = self.transcription._interval_taus()
        parts: list[ca.MX] = []
        for k in range(N + 1):
            parts.append(xg[:, k])
            if lay.free_T:
                parts.append(Tg)
            if k < N:
                parts.append(ug[:, k])
                parts.append(ag[:, k])
                for tau in taus:
                    parts.append((1 - tau) * xg[:, k] + tau * xg[:, k + 1])
        w0 = ca.vertcat(*parts) / ca.DM(lay.w_scale)
        w0 = ca.fmin(ca.fmax(w0, ca.DM(self._w_lb)), ca.DM(self._w_ub))
        sol = self._solver(
            x0=w0, p=P, lbx=self._w_lb, ubx=self._w_ub, lbg=self._g_lb, ubg=self._g_ub
        )
        w = sol["x"] * ca.DM(lay.w_scale)
        X = ca.horzcat(*[w[int(i[0]) : int(i[-1]) + 1] for i in lay.x_idx])
        U = (ca.horzcat(*[w[int(i[0]) : int(i[-1]) + 1] for i in lay.u_idx])
             if lay.nu else ca.MX(0, N))  # fmt: skip
        A = (ca.horzcat(*[w[int(i[0]) : int(i[-1]) + 1] for i in lay.a_idx])
             if lay.na else ca.MX(0, N))  # fmt: skip
        T = w[lay.T_idx[-1]] if lay.free_T else ca.MX(self.horizon_guess())
        cost = sol["f"] * self.scaling.cost
        names_in = [p.name for p in prob.parameters] + ["x_guess", "u_guess", "aux_guess",
                                                        "T_guess"]  # fmt: skip
        return ca.Function(
            name or f"{prob.name}_solve",
            par_syms + [xg_in, ug_in, ag_in, Tg],
            [X.T, U.T, A.T, T, cost],
            names_in,
            ["states", "controls", "aux", "T", "cost"],
        )


__all__ = ["BuildMode", "IntervalPieces", "TranscribedOcp", "Transcription"]
