"""A receding-horizon controller for any declared problem: one parametric NLP, shifted and
warm-started, solved each sample by the strategy of its :class:`~ocp.rhc.config.NmpcMode`.

:class:`RecedingHorizonController` owns the NLP of the receding-horizon stages of a
declared :class:`~ocp.problem.OptimalControlProblem` (:mod:`ocp.rhc.declared`), laid out
stage by stage (:mod:`ocp.rhc.layout`), and the state of the receding horizon: the plan
(primal-dual iterate), its age and the parameters of the prepared sample. Every sample::

    ctrl.prepare(P)          # before the measurement: shift the plan, linearise (RTI)
    out = ctrl.feedback(x0)  # the measured state: the solve; out.iterate is the new plan

``P = [w; p_0; ...; p_N]`` are the global and per-node parameters
(:meth:`~ocp.rhc.layout.StageLayout.join_parameters`). The first solve, and any after the
plan is exhausted (``N`` samples without a good solve), is a cold IPOPT solve from a
free-drift guess over one mapped stage with block derivatives (:mod:`ocp.rhc.mapped_nlp`).
A failed or timed-out solve never returns garbage: the outcome has no iterate and the plan
is the shifted previous one (:attr:`plan_age` counts the samples since the last good
solve). The command limits can change per solve without a rebuild
(:meth:`set_input_bounds`: a stuck or derated actuator).

A problem's own controller (the docking NMPC, :class:`~ocp.problems.docking.nmpc.DockingNmpc`)
extends this class with what turns its measurements and goals into ``P`` and its plans into
commands.
"""

from __future__ import annotations

import dataclasses
import time

import casadi as ca
import numpy as np

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError
from ocp.rhc.config import RhcConfig, SolveStatus
from ocp.rhc.declared import RecedingHorizonStages
from ocp.rhc.gauss_newton import build_nlp, nlp_bounds
from ocp.rhc.layout import PrimalDual
from ocp.rhc.mapped_nlp import build_mapped_nlp
from ocp.rhc.strategies import (
    NlpBounds,
    Outcome,
    RealTimeIteration,
    SensitivityRti,
    WarmNlpsol,
    make_strategy,
)

__all__ = ["RecedingHorizonController"]


class RecedingHorizonController:
    """Receding-horizon control of declared stages (module docstring).

    Args:
        stages: :func:`~ocp.rhc.declared.receding_horizon_stages` of the problem, on
            ``config.N`` intervals of ``config.sample_time_s``.
        config: :class:`~ocp.rhc.config.RhcConfig`.
        state_scale: nominal magnitude of each state [SI] for the SQP step test (default 1).

    Attributes:
        stages, layout, nlp, bounds: the stages, their NLP layout, the NLP and its bounds.
        strategy: the :class:`~ocp.rhc.strategies.SolveStrategy` of the mode.
        jit_build_time_s: compilation (or cache load) time of the JIT functions [s].
        plan_age: samples since the last successful solve.
    """

    def __init__(
        self,
        stages: RecedingHorizonStages,
        config: RhcConfig,
        state_scale: Arr | None = None,
    ) -> None:
        self.stages = stages
        self.config = config
        self.N = config.N
        self.layout = stages.layout(config.N)
        self.nlp = build_nlp(stages, self.layout)
        self.bounds = NlpBounds(*nlp_bounds(stages, self.layout))
        nu = stages.nu_ode
        self._design_bounds = (stages.u_lb[:nu].copy(), stages.u_ub[:nu].copy())
        scale = np.ones(stages.nx) if state_scale is None else np.asarray(state_scale, float)
        mapped, derivatives = build_mapped_nlp(stages, self.layout)
        self._cold = ca.nlpsol(f"{stages.stage.name()}_cold", config.cold_solver.plugin, mapped,
                               {**config.cold_solver.nlpsol_options(), **derivatives})  # fmt: skip
        self.strategy, self.jit_build_time_s = make_strategy(
            config, stages, self.layout, self.nlp, self.bounds, scale)  # fmt: skip
        self._plan: PrimalDual | None = None
        self._P: Arr | None = None
        self._prep_time = 0.0
        self.plan_age = 0

    # ------------------------------------------------------------------ limits
    @property
    def input_bounds(self) -> tuple[Arr, Arr]:
        """Current limits ``(lower, upper)`` of the model's control (the command)."""
        nu = self.stages.nu_ode
        return self.stages.u_lb[:nu], self.stages.u_ub[:nu]

    @property
    def design_input_bounds(self) -> tuple[Arr, Arr]:
        """The limits of the model's control the controller was built with."""
        return self._design_bounds

    def set_input_bounds(self, lower: Arr, upper: Arr) -> None:
        """Per-solve limits of the model's control within the design limits, from the next
        sample on, without a rebuild (a stuck actuator: ``lower = upper``; a derating). The
        slacks keep their bounds.

        Raises:
            OcpDefinitionError: wrong sizes, NaN, a lower bound above its upper bound, or
                outside :attr:`design_input_bounds`.
        """
        nu = self.stages.nu_ode
        lo = np.asarray(lower, dtype=float).reshape(-1)
        hi = np.asarray(upper, dtype=float).reshape(-1)
        d_lo, d_hi = self._design_bounds
        if lo.size != nu or hi.size != nu:
            raise OcpDefinitionError(
                f"input bounds need {nu} entries each, got {lo.size} and {hi.size}")
        tol = 1e-12 * (1.0 + np.abs(d_hi))
        if (np.isnan(lo).any() or np.isnan(hi).any() or np.any(lo > hi)
                or np.any(lo < d_lo - tol) or np.any(hi > d_hi + tol)):  # fmt: skip
            raise OcpDefinitionError(
                f"input bounds {lo} .. {hi} must satisfy {d_lo} <= lower <= upper <= {d_hi} "
                "(the design limits)"
            )
        u_lb, u_ub = self.stages.u_lb.copy(), self.stages.u_ub.copy()
        u_lb[:nu], u_ub[:nu] = lo, hi
        self.stages = dataclasses.replace(self.stages, u_lb=u_lb, u_ub=u_ub)
        self.bounds = NlpBounds(*nlp_bounds(self.stages, self.layout))
        strategy = self.strategy
        if isinstance(strategy, (RealTimeIteration, SensitivityRti)):  # SQP is an RTI
            strategy.qp.set_input_bounds(u_lb, u_ub)
        if isinstance(strategy, SensitivityRti):  # its feedback clips with them
            strategy.u_lb, strategy.u_ub = u_lb, u_ub
        if isinstance(strategy, WarmNlpsol):
            strategy.bounds = self.bounds
        strategy.invalidate()

    # ------------------------------------------------------------------ plan
    @property
    def has_plan(self) -> bool:
        """Whether a plan (from a successful solve, possibly shifted) is available."""
        return self._plan is not None and self.plan_age < self.N

    @property
    def iterate(self) -> PrimalDual | None:
        """The current (possibly shifted) primal-dual plan, or ``None``."""
        return self._plan

    @property
    def command(self) -> Arr | None:
        """The first control of the current plan (the model's control, slacks dropped): the
        command to apply after a feedback, which after a failed solve is the shifted previous
        plan's; ``None`` without a plan."""
        if self._plan is None:
            return None
        return self.layout.split(self._plan.w)[1][0, : self.stages.nu_ode].copy()

    @property
    def prepared_parameters(self) -> Arr | None:
        """``P`` of the prepared sample, or ``None``."""
        return self._P

    def reset(self) -> None:
        """Forget the plan (the next feedback starts cold)."""
        self._plan = None
        self.strategy.invalidate()
        self.plan_age = 0

    def _step(self, x: Arr, u: Arr, k: int, P: Arr) -> Arr:
        """``x_{k+1}`` from ``x_k`` under the model's control ``u`` with node ``k``'s
        parameters of ``P``."""
        lay = self.layout
        pk = lay.node_parameters(P)[min(k, self.N)] if lay.n_node else np.zeros(0)
        out = self.stages.step(x, u, pk, np.asarray(P, dtype=float)[: lay.n_global])
        return np.asarray(out, dtype=float).reshape(-1)

    def _shift(self) -> None:
        if self._plan is None or self._P is None:
            return
        X, U = self.layout.split(self._plan.w)
        x_last = self._step(X[-1], U[-1, : self.stages.nu_ode], self.N, self._P)
        self._plan = self._plan.shifted(self.layout, x_last)

    def free_drift_guess(self, x0: Arr, P: Arr) -> Arr:
        """``w`` of the plan that applies no control from ``x0`` (the cold solve's guess)."""
        X = np.zeros((self.N + 1, self.stages.nx))
        X[0] = x0
        u0 = np.zeros(self.stages.nu_ode)
        for k in range(self.N):
            X[k + 1] = self._step(X[k], u0, k, P)
        return self.layout.join(X, np.zeros((self.N, self.stages.nu)))

    # ------------------------------------------------------------------ solving
    def initialize(self, x0: Arr, P: Arr) -> Outcome:
        """Cold solve (IPOPT from the free-drift guess) at the state ``x0`` with ``P``; a
        successful one becomes the plan."""
        t0 = time.perf_counter()
        x0 = np.asarray(x0, dtype=float).reshape(-1)
        w0 = self.free_drift_guess(x0, P)
        b = self.bounds
        lbx, ubx = self.layout.bounds_x0(b.lbx, b.ubx, x0)
        try:
            sol = self._cold(x0=w0, p=P, lbx=lbx, ubx=ubx, lbg=b.lbg, ubg=b.ubg)
        except RuntimeError as exc:
            return Outcome(SolveStatus.FAILED, f"ipopt raised: {exc}", None, 0.0,
                           time.perf_counter() - t0)  # fmt: skip
        st = self._cold.stats()
        w = np.asarray(sol["x"], dtype=float).reshape(-1)
        ok = bool(st.get("success", False)) and bool(np.all(np.isfinite(w)))
        iterate = None
        if ok:
            iterate = PrimalDual(w, np.asarray(sol["lam_x"]).reshape(-1),
                                 np.asarray(sol["lam_g"]).reshape(-1))  # fmt: skip
            self._plan, self._P = iterate, np.asarray(P, dtype=float)
            self.plan_age = 0
            self.strategy.invalidate()
        status = SolveStatus.CONVERGED if ok else SolveStatus.FAILED
        return Outcome(status, str(st.get("return_status")), iterate, 0.0,
                       time.perf_counter() - t0, None, int(st.get("iter_count", -1)))  # fmt: skip

    def prepare(self, P: Arr, *, shift: bool = True) -> None:
        """Preparation for the next sample (before its measurement): shift the plan by one
        interval (``shift=False``: keep it, e.g. a new goal for the sample already
        prepared), take its parameters ``P`` and let the strategy prepare (RTI / SQP:
        linearise). Without a plan this only records ``P``."""
        t0 = time.perf_counter()
        self.strategy.invalidate()
        if self._plan is not None:
            if shift:
                self._shift()
                self.plan_age += 1
            if self.plan_age >= self.N:
                self._plan = None  # exhausted
        self._P = np.asarray(P, dtype=float)
        if self._plan is not None:
            self.strategy.prepare(self._plan, self._P, shifted=shift)
        self._prep_time = time.perf_counter() - t0

    def feedback(self, x0: Arr) -> Outcome:
        """Solve the prepared sample at the measured state ``x0`` (a cold solve without a
        plan). A successful outcome's iterate becomes the plan; ``preparation_s`` includes
        the preparation of this sample.

        Raises:
            OcpDefinitionError: no sample was prepared.
        """
        if self._P is None:
            raise OcpDefinitionError("feedback() before prepare(): call prepare(P) first")
        x0 = np.asarray(x0, dtype=float).reshape(-1)
        if self._plan is None:
            out = self.initialize(x0, self._P)
        else:
            out = self.strategy.feedback(self._plan, self._P, x0)
            if out.iterate is not None:
                self._plan = out.iterate
                self.plan_age = 0
        prep = self._prep_time + out.preparation_s
        self._prep_time = 0.0
        return Outcome(out.status, out.message, out.iterate, prep, out.feedback_s,
                       out.latency_s, out.iterations, out.qp_iterations)  # fmt: skip
