"""How one sample of a receding-horizon controller is solved: one strategy per :class:`NmpcMode`.

Every strategy implements :class:`SolveStrategy`: :meth:`~SolveStrategy.prepare` runs
before the measurement arrives (at the shifted plan), :meth:`~SolveStrategy.feedback` once
it is known, and :meth:`~SolveStrategy.invalidate` drops what was prepared (new weights, a
new plan). The controller (:class:`~ocp.rhc.controller.RecedingHorizonController`) owns the
receding-horizon state (plan, shift, parameters) and hands it to the strategy; a strategy
returns an :class:`Outcome` (the new primal-dual iterate, or ``None``: the plan is not
updated) and never raises on a solver failure.

* :class:`RealTimeIteration` (``RTI``, ``RtiFeedback.QP``): ONE Gauss-Newton SQP step per
  sample (Diehl, Bock, Schloeder 2005): linearise in the preparation, one HPIPM QP with the
  measured initial state in the feedback;
* :class:`SensitivityRti` (``RTI``, ``RtiFeedback.SENSITIVITY``): the QP is solved in the
  preparation for the predicted initial state; the feedback is its Riccati correction
  ``du = K (x - x_pred)`` (tangential predictor, active set frozen);
* :class:`SequentialQp` (``SQP``): the same Gauss-Newton SQP iterated to convergence with
  backtracking on the exact L1 merit function (Nocedal & Wright, sec. 18.3);
* :class:`WarmNlpsol` (``IPOPT``, ``FATROP``): the NLP solver of the mode's
  :class:`~ocp.solvers.SolverConfig`, warm-started in primal and dual variables.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any, Protocol

import casadi as ca
import numpy as np

from dynamics.hints import Arr
from ocp.cache import cache_enabled
from ocp.errors import OcpDefinitionError
from ocp.rhc.config import (
    NmpcMode,
    QpBackend,
    RhcConfig,
    RtiFeedback,
    SolveStatus,
)
from ocp.rhc.declared import RecedingHorizonStages
from ocp.rhc.gauss_newton import (
    BufferedFunction,
    GaussNewtonQp,
    QpData,
    QpSolution,
    gauss_newton_hessian,
    l1_merit_function,
    riccati_gains,
)
from ocp.rhc.layout import PrimalDual, StageLayout
from ocp.rhc.riccati_qp import riccati_qp_available
from ocp.solvers import SolverKind

__all__ = [
    "NlpBounds",
    "Outcome",
    "RealTimeIteration",
    "SensitivityRti",
    "SequentialQp",
    "SolveStrategy",
    "WarmNlpsol",
    "make_strategy",
    "step_scale",
]

@dataclass(frozen=True, eq=False)
class NlpBounds:
    """Bounds of the NLP (``x_0``'s are set per solve)."""

    lbx: Arr
    ubx: Arr
    lbg: Arr
    ubg: Arr


@dataclass(frozen=True, eq=False)
class Outcome:
    """What one feedback produced.

    Attributes:
        status: :class:`SolveStatus`; message: the solver's own status text.
        iterate: the new primal-dual iterate (``None``: failed, the plan is not updated).
        preparation_s: preparation done inside this feedback (nothing was prepared) [s].
        feedback_s: time of the feedback [s].
        latency_s: time from the measurement to the command [s] (the feedback's, unless
            the command is known before the feedback ends).
        iterations, qp_iterations: SQP / IPOPT / fatrop and QP iterations.
    """

    status: SolveStatus
    message: str
    iterate: PrimalDual | None = None
    preparation_s: float = 0.0
    feedback_s: float = 0.0
    latency_s: float | None = None
    iterations: int = 0
    qp_iterations: int = 0

    @property
    def latency(self) -> float:
        """:attr:`latency_s`, or the feedback time."""
        return self.feedback_s if self.latency_s is None else self.latency_s


class SolveStrategy(Protocol):
    """One sample's solve, split into preparation and feedback (module docstring)."""

    def prepare(self, plan: PrimalDual, P: Arr, shifted: bool = True) -> None:
        """Work that needs the plan and the parameters but not the measurement
        (``shifted``: the plan was shifted by one interval since the last sample)."""
        ...

    def feedback(self, plan: PrimalDual, P: Arr, x0: Arr) -> Outcome:
        """Solve with the measured state ``x0`` (the stage state)."""
        ...

    def invalidate(self) -> None:
        """Forget what :meth:`prepare` computed."""
        ...


class RealTimeIteration:
    """RTI with QP feedback: one full Gauss-Newton step per sample (module docstring).

    Args:
        qp: the Gauss-Newton QP of the NLP.
    """

    def __init__(self, qp: GaussNewtonQp) -> None:
        self.qp = qp
        self._prepared: QpData | None = None

    def prepare(self, plan: PrimalDual, P: Arr, shifted: bool = True) -> None:
        """Linearise at the (shifted) plan; with the Riccati backend also solve the QP for
        the predicted state (:meth:`GaussNewtonQp.presolve`)."""
        self._prepared = self.qp.prepare(plan.w, P)
        self.qp.presolve(self._prepared, shifted)

    def invalidate(self) -> None:
        """Drop the linearisation."""
        self._prepared = None

    def _linearisation(self, plan: PrimalDual, P: Arr) -> tuple[QpData, float]:
        """The prepared QP, or one prepared now (and the time it took) [s]."""
        if self._prepared is not None:
            return self._prepared, 0.0
        tp = time.perf_counter()
        data = self.qp.prepare(plan.w, P)
        return data, time.perf_counter() - tp

    def _solve(self, data: QpData, x0: Arr, lam_x: Arr, lam_a: Arr) -> QpSolution | str:
        """One QP, or the reason it failed."""
        try:
            s = self.qp.feedback(data, x0, lam_x, lam_a)
        except RuntimeError as exc:  # a solver exception is a failed sample, not a crash
            return f"QP solver raised: {exc}"
        return s

    def feedback(self, plan: PrimalDual, P: Arr, x0: Arr) -> Outcome:
        """One QP with the measured ``x0``; the plan takes the full step."""
        data, prep = self._linearisation(plan, P)
        t0 = time.perf_counter()
        s = self._solve(data, x0, plan.lam_x, plan.lam_g)
        fb = time.perf_counter() - t0
        if isinstance(s, str):
            return Outcome(SolveStatus.FAILED, s, None, prep, fb)
        msg = f"{self.qp.solver_name} status {s.status}"
        if not s.success:
            return Outcome(SolveStatus.FAILED, f"QP failed: {msg}", None, prep, fb, None, 1,
                           max(s.iterations, 0))  # fmt: skip
        return Outcome(SolveStatus.CONVERGED, msg, PrimalDual(plan.w + s.dw, s.lam_x, s.lam_a),
                       prep, fb, None, 1, max(s.iterations, 0))  # fmt: skip


class SequentialQp(RealTimeIteration):
    """Gauss-Newton SQP to convergence, warm-started (module docstring).

    Args:
        qp: the Gauss-Newton QP; merit: ``phi(w, P, x0, mu)`` (exact L1).
        step_scale: nominal magnitude of every entry of ``w`` (the step test).
        max_iter, tol: iteration limit and tolerance of the scaled step's max-norm.
        deadline_s: stop iterating past this solve time (``MAX_ITER``) [s].
    """

    def __init__(
        self,
        qp: GaussNewtonQp,
        merit: ca.Function,
        step_scale: Arr,
        max_iter: int,
        tol: float,
        deadline_s: float,
    ) -> None:
        super().__init__(qp)
        self.merit, self.step_scale = BufferedFunction(merit), step_scale
        self.max_iter, self.tol, self.deadline_s = int(max_iter), float(tol), float(deadline_s)

    def feedback(self, plan: PrimalDual, P: Arr, x0: Arr) -> Outcome:
        """SQP iterations from the prepared linearisation."""
        t_start = time.perf_counter()
        data, prep = self._linearisation(plan, P)
        w, lam_x, lam_a = plan.w, plan.lam_x, plan.lam_g
        it, qp_it, mu = 0, 0, 0.0
        status, msg = SolveStatus.MAX_ITER, ""
        t_fb0 = time.perf_counter()
        while True:
            s = self._solve(data, x0, lam_x, lam_a)
            it += 1
            if isinstance(s, str):
                return Outcome(SolveStatus.FAILED, s, None, prep, time.perf_counter() - t_fb0,
                               None, it - 1, qp_it)  # fmt: skip
            qp_it += max(s.iterations, 0)
            msg = f"{self.qp.solver_name} status {s.status}"
            if not s.success:
                return Outcome(SolveStatus.FAILED, f"QP failed: {msg}", None, prep,
                               time.perf_counter() - t_fb0, None, it, qp_it)  # fmt: skip
            mu = max(mu, 2.0 * float(np.max(np.abs(s.lam_a), initial=0.0)), 1.0)
            phi0 = float(self.merit(w, P, x0, mu)[0][0])
            alpha = 1.0
            for _ in range(6):
                if float(self.merit(w + alpha * s.dw, P, x0, mu)[0][0]) < phi0:
                    break
                alpha *= 0.5
            w = w + alpha * s.dw
            lam_x = lam_x + alpha * (s.lam_x - lam_x)
            lam_a = lam_a + alpha * (s.lam_a - lam_a)
            step = float(np.max(np.abs(alpha * s.dw) / self.step_scale))
            if step < self.tol:
                status = SolveStatus.CONVERGED
                break
            if it >= self.max_iter or time.perf_counter() - t_start > self.deadline_s:
                break
            data = self.qp.prepare(w, P)
        return Outcome(status, msg, PrimalDual(w, lam_x, lam_a), prep,
                       time.perf_counter() - t_fb0, None, it, qp_it)  # fmt: skip


class SensitivityRti:
    """RTI with sensitivity feedback (module docstring).

    Args:
        qp: the Gauss-Newton QP; lay: the NLP layout.
        u_lb, u_ub: bounds of the stage control (actuator limits, slacks).
        nu_ode: the entries of the stage control that are the model's control (the
            command; the slacks follow).
    """

    def __init__(self, qp: GaussNewtonQp, lay: StageLayout, u_lb: Arr, u_ub: Arr,
                 nu_ode: int) -> None:  # fmt: skip
        self.qp, self.lay, self.u_lb, self.u_ub = qp, lay, u_lb, u_ub
        self.nu_ode = int(nu_ode)
        self._sens: tuple[QpSolution, Arr, QpData] | None = None
        self._status = ""

    def invalidate(self) -> None:
        """Drop the prepared QP solution and gains."""
        self._sens = None

    def prepare(self, plan: PrimalDual, P: Arr, shifted: bool = True) -> None:
        """Linearise, solve the QP for the predicted initial state, Riccati gains with the
        active set frozen."""
        self._sens = None
        qp, lay = self.qp, self.lay
        data = qp.prepare(plan.w, P, blocks=True)
        try:
            sol = qp.feedback(data, plan.w[lay.x_index(0)], plan.lam_x, plan.lam_g)
        except RuntimeError:
            return
        if not sol.success or data.blocks is None:
            self._status = f"QP at the predicted state failed: {qp.solver_name} status {sol.status}"
            return
        _, U = lay.split(plan.w + sol.dw)
        lo, hi = self.u_lb, self.u_ub
        tol = 1e-4 * np.where(np.isfinite(hi), np.abs(hi), 1.0) + 1e-8
        active = (U <= lo + tol) | (U >= hi - tol)
        K = riccati_gains(data.blocks, lay.nx, ~active)
        self._sens = (sol, K, data)

    def feedback(self, plan: PrimalDual, P: Arr, x0: Arr) -> Outcome:
        """``u = u*(x_pred) + K_0 (x0 - x_pred)``, then the plan corrected along the horizon
        by the same linear feedback (``dx_{k+1} = A_k dx_k + B_k K_k dx_k``)."""
        prep = 0.0
        if self._sens is None:  # not prepared for this plan (e.g. after an initialisation)
            tp = time.perf_counter()
            self.prepare(plan, P)
            prep = time.perf_counter() - tp
        if self._sens is None:
            return Outcome(SolveStatus.FAILED, self._status or "QP failed", None, prep)
        t0 = time.perf_counter()
        sol, K, data = self._sens
        lay, w = self.lay, plan.w
        dx = x0 - w[lay.x_index(0)]
        lo, hi = self.u_lb, self.u_ub
        w_star = w + sol.dw
        u0 = np.clip(w_star[lay.u_index(0)] + K[0] @ dx, lo, hi)[: self.nu_ode]
        latency = time.perf_counter() - t0
        A, B = data.blocks[0], data.blocks[1]  # type: ignore[index]
        dX = np.zeros((lay.N + 1, lay.nx))
        dU = np.zeros((lay.N, lay.nu))
        for k in range(lay.N):
            dX[k] = dx
            dU[k] = K[k] @ dx
            dx = A[k] @ dx + B[k] @ dU[k]
        dX[lay.N] = dx
        X, U = lay.split(w_star + lay.join(dX, dU))
        U = np.clip(U, lo, hi)
        w_new = lay.join(X, U)
        w_new[lay.u_index(0)][: self.nu_ode] = u0
        fb = time.perf_counter() - t0
        self._sens = None
        return Outcome(SolveStatus.CONVERGED,
                       f"{self.qp.solver_name} status {sol.status} (at the predicted state)",
                       PrimalDual(w_new, sol.lam_x, sol.lam_a), prep, fb, latency, 1,
                       max(sol.iterations, 0))  # fmt: skip


class WarmNlpsol:
    """A full NLP solve per sample (IPOPT or fatrop), warm-started in primal and dual
    variables; a CPU-time stop is a ``TIMEOUT``.

    Args:
        solver: the ``casadi.nlpsol`` of the NLP; name: its name in messages.
        lay: the NLP layout; bounds: the NLP bounds.
    """

    def __init__(self, solver: ca.Function, name: str, lay: StageLayout, bounds: NlpBounds):
        self.solver, self.name, self.lay, self.bounds = solver, name, lay, bounds

    def prepare(self, plan: PrimalDual, P: Arr, shifted: bool = True) -> None:
        """Nothing to prepare: the whole solve needs the measurement."""

    def invalidate(self) -> None:
        """Nothing prepared."""

    def feedback(self, plan: PrimalDual, P: Arr, x0: Arr) -> Outcome:
        """The warm-started solve with ``x_0 = x0``."""
        lay, b = self.lay, self.bounds
        w0 = plan.w.copy()
        w0[lay.x_index(0)] = x0
        lbx, ubx = lay.bounds_x0(b.lbx, b.ubx, x0)
        t0 = time.perf_counter()
        try:
            sol = self.solver(x0=w0, p=P, lbx=lbx, ubx=ubx, lbg=b.lbg, ubg=b.ubg,
                              lam_x0=plan.lam_x, lam_g0=plan.lam_g)  # fmt: skip
        except RuntimeError as exc:
            return Outcome(SolveStatus.FAILED, f"{self.name} raised: {exc}", None, 0.0,
                           time.perf_counter() - t0)  # fmt: skip
        fb = time.perf_counter() - t0
        st = self.solver.stats()
        w = np.asarray(sol["x"], dtype=float).reshape(-1)
        text = str(st.get("return_status", "unknown"))
        it = int(st.get("iter_count", -1))
        lower = text.lower()
        if not st.get("success", False) and ("cpu" in lower or "time" in lower):
            return Outcome(SolveStatus.TIMEOUT, text, None, 0.0, fb, None, it)
        if not st.get("success", False) or not np.all(np.isfinite(w)):
            return Outcome(SolveStatus.FAILED, text, None, 0.0, fb, None, it)
        lam = PrimalDual(w, np.asarray(sol["lam_x"]).reshape(-1),
                         np.asarray(sol["lam_g"]).reshape(-1))  # fmt: skip
        return Outcome(SolveStatus.CONVERGED, text, lam, 0.0, fb, None, it)


def step_scale(stages: RecedingHorizonStages, lay: StageLayout, state_scale: Arr) -> Arr:
    """Nominal magnitude of every entry of ``w`` for the SQP step test: ``state_scale`` for
    the states, the upper limits of the model's control (1 where unbounded) and 1 for the
    slacks."""
    lim = np.asarray(stages.u_ub[: stages.nu_ode], dtype=float)
    us = np.concatenate([np.where(np.isfinite(lim) & (lim > 0), lim, 1.0),
                         np.ones(stages.nu - stages.nu_ode)])  # fmt: skip
    xs = np.asarray(state_scale, dtype=float).reshape(lay.nx)
    return lay.join(np.repeat(xs[None, :], lay.N + 1, axis=0),
                    np.repeat(us[None, :], lay.N, axis=0))  # fmt: skip


def make_strategy(
    config: RhcConfig,
    sf: RecedingHorizonStages,
    lay: StageLayout,
    nlp: dict[str, ca.SX],
    bounds: NlpBounds,
    state_scale: Arr,
) -> tuple[SolveStrategy, float]:
    """The strategy of ``config.mode`` and the JIT build time of its functions [s]
    (``state_scale``: nominal state magnitudes of the SQP step test, :func:`step_scale`)."""
    mode = config.mode
    if mode in (NmpcMode.RTI, NmpcMode.SQP):
        backend = config.qp_backend
        if backend is QpBackend.AUTO:
            backend = (QpBackend.RICCATI if riccati_qp_available(config.jit_options)
                       else QpBackend.HPIPM)  # fmt: skip
        qp = GaussNewtonQp(sf, lay, config.qp, config.jit_options if config.jit else None,
                           riccati=backend is QpBackend.RICCATI,
                           cached=cache_enabled())  # fmt: skip
        jit_s = sum(c.build_time_s for c in qp.compiled)
        if mode is NmpcMode.SQP:
            merit = l1_merit_function(nlp, lay, bounds.lbg, bounds.ubg)
            return SequentialQp(qp, merit, step_scale(sf, lay, state_scale), config.sqp_max_iter,
                                config.sqp_tol, config.deadline), jit_s  # fmt: skip
        if config.rti_feedback is RtiFeedback.SENSITIVITY:
            return SensitivityRti(qp, lay, sf.u_lb, sf.u_ub, sf.nu_ode), jit_s
        return RealTimeIteration(qp), jit_s
    solver = config.sample_solver
    if solver is None:
        raise OcpDefinitionError(f"internal: no solver configured for mode {mode.value!r}")
    equality: list[bool] | None = None
    extra: dict[str, Any] = {}
    if solver.kind is SolverKind.IPOPT:
        solver = dataclasses.replace(
            solver, options={**dict(solver.options), "max_cpu_time": config.deadline}
        )
        if config.ipopt_gauss_newton:
            extra["hess_lag"] = gauss_newton_hessian(sf, lay, nlp)
    else:
        equality = [bool(a == b) for a, b in zip(bounds.lbg, bounds.ubg, strict=True)]
    opts = {**solver.nlpsol_options(equality), **extra}
    name = f"nmpc_{mode.value}"
    return WarmNlpsol(ca.nlpsol(name, solver.plugin, nlp, opts), mode.value, lay, bounds), 0.0
