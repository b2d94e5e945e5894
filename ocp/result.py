"""The result of one solve: trajectory, solver statistics, cost breakdown, violations.

An :class:`OcpResult` is never a silent garbage trajectory: :meth:`TranscribedOcp.solve`
raises :class:`~ocp.errors.OcpSolveError` on failure unless ``allow_failure=True``, and a
failed result says so (``success=False``) and raises on :meth:`OcpResult.raise_if_failed`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from dynamics.hints import Arr
from ocp.errors import OcpSolveError
from ocp.initial_guess import InitialGuess

if TYPE_CHECKING:
    from ocp.transcription import TranscribedOcp


_INFEASIBLE = ("infeasib", "restoration", "local_infeasibility", "search_direction")
_ITERATIONS = ("maximum_iterations", "max_iter", "cputime", "wall")
_NUMERIC = ("invalid_number", "nan", "inf")


class SampledTrajectory(NamedTuple):
    """States and controls sampled on a time grid ``t`` [s], one row per sample.

    Attributes:
        t: sample times, shape ``(m,)`` [s].
        states: shape ``(m, nx)``.
        controls: shape ``(m, nu)`` (piecewise constant: the interval's value).
        aux: shape ``(m, n_aux)``.
    """

    t: Arr
    states: Arr
    controls: Arr
    aux: Arr


def _status_string(stats: Mapping[str, Any], plugin: str) -> str:
    status = stats.get("return_status", "unknown")
    if isinstance(status, (int, np.integer)):
        return f"{plugin} return flag {int(status)}" + (" (success)" if status == 0 else "")
    return str(status)


def _hint(status: str, worst: str | None, worst_val: float) -> str:
    s = status.lower()
    where = f"constraint group '{worst}' is violated by {worst_val:.3g}" if worst else (
        "no constraint group is violated at the last iterate"
    )
    if any(key in s for key in _INFEASIBLE):
        return (
            f"{where}. The constraints look incompatible: relax that group's bounds, "
            "lengthen the horizon or raise the actuator limits (a thrust bound too small for "
            "the transfer is the usual cause); a better initial guess can also help"
        )
    if any(key in s for key in _ITERATIONS):
        return (
            f"{where}. Raise the iteration limit (options={{'max_iter': ...}}), give a better "
            "initial guess, or scale the problem (prob.set_scaling) so variables are O(1)"
        )
    if any(key in s for key in _NUMERIC):
        return (
            f"{where}. A function returned NaN/inf: check the model at the initial guess "
            "(division by zero, sqrt of a negative number)"
        )
    return f"{where}. Check the scaling, the initial guess and the constraints"


@dataclass(frozen=True, eq=False)
class OcpResult:
    """One solve of a :class:`~ocp.transcription.TranscribedOcp`, in SI units.

    Attributes:
        nlp: the transcribed problem that produced it (used for warm starts and sampling).
        t: node times, shape ``(N+1,)`` [s].
        X: states at the nodes, shape ``(N+1, nx)`` (row ``k`` is node ``k``).
        U: ODE controls per interval (piecewise constant), shape ``(N, nu)``.
        aux: auxiliary controls per interval, shape ``(N, n_aux)``.
        T: horizon length [s].
        success: whether the solver reported convergence.
        status: the solver's return status.
        iterations: solver iterations.
        build_time: seconds to build the NLP and solver (once per TranscribedOcp).
        solve_time: wall-clock seconds of this solve.
        cost: total objective (SI, unscaled).
        cost_terms: weighted objective terms by name (they sum to ``cost``).
        violations: maximum violation per named group (SI units of the group):
            ``dynamics``, ``collocation``, ``initial_state``, ``horizon_continuity``,
            each path and terminal group, ``state_bounds``, ``control_bounds``,
            ``aux_bounds``, ``horizon_bounds``.
        violations_scaled: the same in the NLP's scaled units (what the solver sees).
        parameters: the NLP parameter vector used.
        w_scaled, lam_x, lam_g: the raw scaled primal and dual solution (warm starts).
        V: the transcription's interval variables (collocation states), ``(N, nv)``.
    """

    nlp: TranscribedOcp
    t: Arr
    X: Arr
    U: Arr
    aux: Arr
    T: float
    success: bool
    status: str
    iterations: int
    build_time: float
    solve_time: float
    cost: float
    cost_terms: dict[str, float]
    violations: dict[str, float]
    violations_scaled: dict[str, float]
    parameters: Arr
    w_scaled: Arr
    lam_x: Arr
    lam_g: Arr
    V: Arr

    @classmethod
    def from_solution(
        cls,
        nlp: TranscribedOcp,
        sol: Mapping[str, Any],
        stats: Mapping[str, Any],
        P: Arr,
        solve_time: float,
    ) -> OcpResult:
        """Assemble a result from an ``nlpsol`` output and its ``stats()``."""
        w = np.asarray(sol["x"], dtype=float).reshape(-1)
        parts = nlp.unpack(w)
        si, scaled = nlp._violations(w, P)
        T = float(parts["T"])
        return cls(
            nlp=nlp,
            t=np.linspace(0.0, T, nlp.N + 1),
            X=parts["X"],
            U=parts["U"],
            aux=parts["A"],
            T=T,
            success=bool(stats.get("success", False)),
            status=_status_string(stats, nlp.solver_config.plugin),
            iterations=int(stats.get("iter_count", -1)),
            build_time=float(nlp.build_time),
            solve_time=float(solve_time),
            cost=float(sol["f"]) * nlp.scaling.cost,
            cost_terms=nlp.cost_terms(w, P),
            violations=si,
            violations_scaled=scaled,
            parameters=np.asarray(P, dtype=float),
            w_scaled=w,
            lam_x=np.asarray(sol["lam_x"], dtype=float).reshape(-1),
            lam_g=np.asarray(sol["lam_g"], dtype=float).reshape(-1),
            V=parts["V"],
        )

    # ------------------------------------------------------------------ failure path
    @property
    def worst_violation(self) -> tuple[str | None, float]:
        """``(group name, SI violation)`` of the group most violated in scaled units."""
        if not self.violations_scaled:
            return None, 0.0
        name = max(self.violations_scaled, key=lambda k: self.violations_scaled[k])
        if self.violations_scaled[name] <= 0.0:
            return None, 0.0
        return name, self.violations[name]

    def raise_if_failed(self) -> OcpResult:
        """Raise :class:`OcpSolveError` if the solve failed; return ``self`` otherwise."""
        if self.success:
            return self
        worst, val = self.worst_violation
        ranked = sorted(
            (k for k, v in self.violations_scaled.items() if v > 0.0),
            key=lambda k: -self.violations_scaled[k],
        )
        others = ", ".join(f"{k} {self.violations[k]:.3g}" for k in ranked[1:4])
        raise OcpSolveError(
            f"{self.nlp.solver_config.plugin} failed on {self.nlp.transcription.describe()}: "
            f"status {self.status!r} after {self.iterations} iterations; "
            + _hint(self.status, worst, val)
            + (f" (next most violated: {others})" if others else ""),
            status=self.status,
            iterations=self.iterations,
            worst_group=worst,
            worst_violation=val,
        )

    # ------------------------------------------------------------------ sampling
    def sample(self, t: Any) -> SampledTrajectory:
        """States and controls at times ``t`` [s] in ``[0, T]``.

        States follow the transcription: the collocation polynomial of the interval, or,
        for multiple shooting, a re-integration from the interval's node with the same RK
        scheme; controls are piecewise constant (the interval's value; ``t = T`` takes the
        last interval's).
        """
        ts = np.atleast_1d(np.asarray(t, dtype=float)).reshape(-1)
        if np.any(ts < -1e-9 * self.T) or np.any(ts > self.T * (1 + 1e-9)):
            from ocp.errors import OcpDefinitionError

            raise OcpDefinitionError(
                f"sample times must lie in [0, T] = [0, {self.T:.6g}] s; got "
                f"[{ts.min():.6g}, {ts.max():.6g}]"
            )
        ts = np.clip(ts, 0.0, self.T)
        N = self.nlp.N
        k = np.clip(np.floor(ts / (self.T / N)).astype(int), 0, N - 1)
        states = self.nlp.sample_states(self.X, self.U, self.V, self.T, self.parameters, ts)
        return SampledTrajectory(ts, states, self.U[k], self.aux[k])

    def as_guess(self) -> InitialGuess:
        """This trajectory as an :class:`InitialGuess` (for another N, scheme or problem).

        Controls are piecewise constant: each value is placed at its interval midpoint, so
        interpolating at the midpoints of the same grid reproduces it exactly.
        """
        N = self.nlp.N
        tt = np.concatenate([[0.0], (np.arange(N) + 0.5) * self.T / N, [self.T]])

        def held(M: Arr) -> Arr | None:
            return np.vstack([M[:1], M, M[-1:]]) if M.shape[1] else None

        return InitialGuess(tt, self.sample(tt).states, held(self.U), held(self.aux))

    def summary(self) -> str:
        """One paragraph: status, iterations, times, cost terms and worst violation."""
        worst, val = self.worst_violation
        terms = ", ".join(f"{k}={v:.6g}" for k, v in self.cost_terms.items())
        return (
            f"{self.nlp.transcription.describe()} with {self.nlp.solver_config.plugin}: "
            f"{'success' if self.success else 'FAILED'} ({self.status}), "
            f"{self.iterations} iterations, solve {self.solve_time * 1e3:.1f} ms, build "
            f"{self.build_time * 1e3:.0f} ms; cost {self.cost:.9g} [{terms}]; T = {self.T:.6g} s;"
            f" worst violation: {worst or 'none'} {val:.3g}"
        )


__all__ = ["OcpResult", "SampledTrajectory"]
