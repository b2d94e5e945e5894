"""Minimum-fuel terms shared by the families: the norm, a leak-free slack, the homotopy.

The fuel of piecewise-constant controls ``u_k`` held for ``h`` seconds is
``sum_k h |u_k|`` with

- ``FuelNorm.EUCLIDEAN``: ``|u|_2`` (the delta-v of one steerable thruster; the quantity the
  two-impulse and primer-vector bounds are stated for, Lawden 1963);
- ``FuelNorm.PER_AXIS``: ``sum_i |u_i|`` (pairs of thrusters fixed along each axis).

Formulation (:func:`add_fuel_term`). Both norms are written with slack controls so the
NLP stays smooth and the slack equals the norm exactly:

- per axis: ``-s <= u <= s`` (linear; at the optimum ``s_i = |u_i|``);
- Euclidean: magnitude and direction, ``u = s d`` with ``|d|^2 = 1`` and ``s >= 0``, so
  ``|u|_2 = s`` identically (no inequality between them).

The Euclidean slack is NOT the squared cone ``|u|^2 <= s^2``: that constraint's gradient
vanishes at ``u = s = 0`` (no constraint qualification on coast arcs: IPOPT reports
"infeasible" with every group met, or runs to its iteration limit), and an interior-point
solver's relaxation ``r`` of it (IPOPT ``bound_relax_factor``, 1e-8 by default) reads
``|u| <= sqrt(s^2 + r)``: thrust of ``sqrt(r) = 1e-4`` times the scale is free on every
coast interval, which let a reported fuel fall below the impulsive lower bound. Nor is it
the smoothed cone ``sqrt(|u|^2 + delta^2) - delta <= s``: its cost of a small thrust is
``|u|^2 / (2 delta)``, so the optimum spreads thrust of order ``delta`` over the coasts and
under-reports by up to ``delta T`` (measured: 0.2 % at ``delta = 1e-5`` times the bound;
smaller ``delta`` does not converge). In ``u = s d`` the relaxation can only act on
``s >= 0`` (a relaxed ``s = -r`` costs ``-r`` and buys ``|u| = r``: linear, 1e-8 of the
scale) whatever the solver options, and the Jacobian of ``u - s d`` has the identity in
``u`` (constraint qualification everywhere). Its price is that the sphere makes the NLP
non-convex, so a solve certifies a KKT point, not the global optimum; started from the
minimum-energy solution (directions ``d = u / |u|``, never 0) the homotopy below reached,
on the CW sweep of benchmarks/bench_min_fuel.py (35 cases), the known discrete optima at
N = 40, 80, costs that never increase from a grid to a multiple of it, and never fall
below the two-impulse bound (non-nested refinements rose by up to 0.2 % in 3 cases).
:func:`fuel_check` compares the reported fuel with the controls' after every solve.

Homotopy (:func:`solve_fuel_homotopy`). The integrand is Bertrand & Epenoy's quadratic
smoothing (Bertrand, R. and Epenoy, R., "New smoothing techniques for solving bang-bang
optimal control problems", Optimal Control Appl. Methods 23 (2002) 171-197):
``(1 - eps) s + eps |u|^2 / u_scale``, from minimum energy (``eps = 1``, strictly convex,
continuous controls) to minimum fuel (``eps = 0``). ``eps`` is a parameter of the one NLP
(``fuel_homotopy``), so the path re-solves with primal-dual warm starts and never rebuilds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from dynamics.hints import Arr, ParseableEnum
from ocp.errors import OcpDefinitionError, OcpSolveError
from ocp.initial_guess import InitialGuess
from ocp.problem import OptimalControlProblem
from ocp.result import OcpResult
from ocp.transcription import TranscribedOcp

#: Homotopy parameter values, minimum energy (1) to minimum fuel (0).
DEFAULT_SCHEDULE: tuple[float, ...] = (1.0, 0.1, 0.01, 0.0)
#: Name of the homotopy parameter in the NLP.
HOMOTOPY_PARAMETER = "fuel_homotopy"
#: Tolerance of :func:`fuel_check`: relative to the recomputed fuel, and of ``u_scale T``
#: (IPOPT meets ``u = s d`` to its constraint tolerance, not exactly: measured <= 6e-6).
CHECK_RTOL = 1e-5
CHECK_ATOL = 1e-9

_RENAMED = {"l1": "per_axis", "l2": "euclidean"}


class FuelNorm(ParseableEnum, error=OcpDefinitionError, label="fuel_norm"):
    """Which norm of the control the fuel integrates."""

    EUCLIDEAN = "euclidean"  #: ``|u|_2``: the delta-v (one steerable thruster)
    PER_AXIS = "per_axis"  #: ``sum_i |u_i|``: thruster pairs along fixed axes

    @classmethod
    def of(cls, value: Any, label: str = "fuel_norm") -> FuelNorm:
        """Parse ``value``; the former names ``'l1'`` / ``'l2'`` get a one-line error."""
        old = str(value).strip().lower() if isinstance(value, str) else None
        if old in _RENAMED:
            meaning = "sum_i |u_i|" if old == "l1" else "|u|_2, the delta-v"
            raise OcpDefinitionError(
                f"{label} = {value!r} is no longer accepted ({meaning}): use "
                f"'{_RENAMED[old]}' (valid: 'euclidean', 'per_axis')"
            )
        return cls.parse(value, label)


@dataclass(frozen=True)
class FuelTerm:
    """What :func:`add_fuel_term` declared: enough to recompute the fuel from ``U``.

    Attributes:
        name: the Lagrange term's name (its value in ``OcpResult.cost_terms``).
        norm: the norm.
        weight: the objective weight of the term.
        u_scale: control scale [units of u]: smoothing, homotopy and check tolerance.
        per_axis_scale: divisor of each component (``(nu,)``, e.g. ``F_max`` for a fuel in
            seconds); ones for a fuel in the units of ``u`` times seconds.
        control_slice: which controls of ``U`` are fuelled.
    """

    name: str
    norm: FuelNorm
    weight: float
    u_scale: float
    per_axis_scale: Arr
    control_slice: slice

    @property
    def aux_scale(self) -> Arr:
        """Scales of the auxiliary controls it declared, in declaration order."""
        nu = self.per_axis_scale.size
        if self.norm is FuelNorm.EUCLIDEAN:
            return np.concatenate([[self.u_scale], np.ones(nu)])
        return np.full(nu, self.u_scale)

    def aux_guess(self, U: Arr) -> Arr:
        """Slacks (and unit directions) consistent with controls ``U (m, nu)``: ``s = |u|``.

        A zero direction is a stationary point of ``u = s d`` (``d s`` cannot grow from
        ``d = 0``), so the guess never has one: where ``u = 0`` the direction is ``e_1``.
        """
        Uf = np.asarray(U, dtype=float)[:, self.control_slice] / self.per_axis_scale
        if self.norm is FuelNorm.PER_AXIS:
            return np.abs(Uf)
        mag = np.linalg.norm(Uf, axis=1)
        D = np.zeros_like(Uf)
        D[:, 0] = 1.0
        nz = mag > 0.0
        D[nz] = Uf[nz] / mag[nz, None]
        return np.hstack([mag[:, None], D])

    def from_controls(self, U: Arr, T: float, t_nodes: Arr | None = None) -> float:
        """``sum_k h_k |u_k / scale|`` of piecewise-constant controls ``U (N, nu)`` over
        ``T`` [s]; ``t_nodes``: the node times [s] of a non-uniform (refined) mesh, else
        ``h_k = T / N``."""
        Uf = np.asarray(U, dtype=float)[:, self.control_slice] / self.per_axis_scale
        h = (np.full(Uf.shape[0], float(T) / Uf.shape[0]) if t_nodes is None
             else np.diff(np.asarray(t_nodes, dtype=float).reshape(-1)))  # fmt: skip
        if self.norm is FuelNorm.EUCLIDEAN:
            return float(np.sum(np.linalg.norm(Uf, axis=1) * h))
        return float(np.sum(np.abs(Uf).sum(axis=1) * h))


def add_fuel_term(
    prob: OptimalControlProblem,
    u: ca.SX,
    norm: FuelNorm | str,
    *,
    u_scale: float,
    weight: float = 1.0,
    per_axis_scale: Any = None,
    control_slice: slice | None = None,
    name: str = "fuel",
    scale_expr: ca.SX | None = None,
) -> FuelTerm:
    """Add ``weight int [(1 - eps) |u / c| + eps |u / c|^2 c / u_scale] dt`` (module doc).

    Args:
        prob: the problem; gets the slack ``fuel_s`` (and ``fuel_direction``), the
            constraints ``fuel_magnitude``, ``fuel_direction_norm`` (Euclidean) or
            ``fuel_slack_pos``, ``fuel_slack_neg`` (per axis), the parameter
            ``fuel_homotopy`` (default 0: pure fuel) and the terms ``name`` and
            ``name + '_smoothing'``.
        u: the fuelled controls (a slice of ``prob.u``).
        norm: Euclidean or per axis.
        u_scale: a typical magnitude of ``u / c`` (the thrust bound), > 0.
        weight: objective weight, >= 0.
        per_axis_scale: ``c``, divisor of each component (default ones).
        control_slice: where ``u`` sits in ``prob.u`` (default all of it).
        scale_expr: ``c`` as an expression of the problem's parameters (its value must be
            ``per_axis_scale``, which the check uses): keeps a limit that is an NLP
            parameter out of the graph's constants.
    """
    kind = FuelNorm.of(norm) if not isinstance(norm, FuelNorm) else norm
    nu = int(u.numel())
    c = np.ones(nu) if per_axis_scale is None else np.asarray(per_axis_scale, float).reshape(-1)
    if c.size == 1:
        c = np.full(nu, float(c[0]))
    if c.size != nu or np.any(~np.isfinite(c)) or np.any(c <= 0.0):
        raise OcpDefinitionError(
            f"add_fuel_term: per_axis_scale = {per_axis_scale!r} is invalid: one number or "
            f"{nu} values, each finite and > 0"
        )
    if not (math.isfinite(u_scale) and u_scale > 0.0):
        raise OcpDefinitionError(f"add_fuel_term: u_scale = {u_scale!r} must be finite and > 0")
    v = u / (ca.DM(c) if scale_expr is None else scale_expr)
    eps = prob.parameter(HOMOTOPY_PARAMETER, 1, default=[0.0])
    if kind is FuelNorm.EUCLIDEAN:
        s = prob.auxiliary_control("fuel_s", 1, lb=0.0)
        d = prob.auxiliary_control("fuel_direction", nu, lb=-1.0, ub=1.0)
        prob.add_path_constraint("fuel_magnitude", v - s * d, lb=0.0, ub=0.0, scale=u_scale)
        prob.add_path_constraint("fuel_direction_norm", ca.sumsqr(d), lb=1.0, ub=1.0)
    else:
        s = prob.auxiliary_control("fuel_s", nu, lb=0.0)
        prob.add_path_constraint("fuel_slack_pos", v - s, ub=0.0, scale=u_scale)
        prob.add_path_constraint("fuel_slack_neg", -v - s, ub=0.0, scale=u_scale)
    prob.add_lagrange_term(name, (1.0 - eps) * ca.sum1(s), weight=weight)
    prob.add_lagrange_term(name + "_smoothing", eps * ca.sumsqr(v) / u_scale, weight=weight)
    return FuelTerm(name, kind, float(weight), float(u_scale), c,
                    control_slice if control_slice is not None else slice(0, nu))  # fmt: skip


@dataclass(frozen=True)
class FuelCheck:
    """Reported fuel against the fuel recomputed from the returned controls.

    Attributes:
        reported: the fuel term of the result divided by its weight.
        recomputed: :meth:`FuelTerm.from_controls` of the result's ``U`` and ``T``.
        tolerance: allowed ``|reported - recomputed|``:
            ``CHECK_RTOL recomputed + CHECK_ATOL u_scale T``.
        homotopy: the homotopy parameter of the solve (0 for pure fuel).
    """

    reported: float
    recomputed: float
    tolerance: float
    homotopy: float

    @property
    def ok(self) -> bool:
        """Whether the two agree within the tolerance."""
        return abs(self.reported - self.recomputed) <= self.tolerance


def fuel_check(term: FuelTerm, result: OcpResult, t_nodes: Arr | None = None) -> FuelCheck:
    """Compare the result's reported fuel with the fuel of its controls (``t_nodes``: the
    node times [s] of a refined mesh, ``None``: uniform)."""
    P = result.nlp._node_params(result.parameters, 0)
    off = 0
    eps = 0.0
    for prm in result.nlp.problem.parameters:
        if prm.name == HOMOTOPY_PARAMETER:
            eps = float(P[off])
        off += prm.size
    raw = result.cost_terms.get(term.name, 0.0) / term.weight if term.weight > 0 else 0.0
    reported = raw / (1.0 - eps) if eps < 1.0 else math.nan
    recomputed = term.from_controls(result.U, result.T, t_nodes)
    tol = CHECK_RTOL * recomputed + CHECK_ATOL * term.u_scale * result.T
    return FuelCheck(reported, recomputed, tol, eps)


def require_fuel_check(term: FuelTerm, result: OcpResult) -> FuelCheck:
    """:func:`fuel_check`, raising :class:`~ocp.errors.OcpSolveError` when it fails."""
    chk = fuel_check(term, result)
    if not chk.ok:
        raise OcpSolveError(
            f"fuel check failed: the solve reported {chk.reported:.9g} but its controls "
            f"integrate to {chk.recomputed:.9g} ({term.norm.value} norm), off by "
            f"{abs(chk.reported - chk.recomputed):.3g} > {chk.tolerance:.3g}: the slack is "
            "not tight (uncosted thrust); re-solve with a tighter solver tolerance",
            status="fuel_check_failed",
            iterations=result.iterations,
            worst_group=term.name,
            worst_violation=abs(chk.reported - chk.recomputed),
        )
    return chk


@dataclass(frozen=True, eq=False)
class HomotopyStep:
    """One solve of the homotopy: parameter value, solver iterations, status."""

    eps: float
    iterations: int
    success: bool
    status: str
    cost: float


@dataclass(frozen=True, eq=False)
class FuelHomotopy:
    """The homotopy's final result (``eps = 0``), its steps and their total iterations."""

    result: OcpResult
    steps: tuple[HomotopyStep, ...]

    @property
    def iterations(self) -> int:
        """Solver iterations summed over the steps."""
        return sum(st.iterations for st in self.steps)


def solve_fuel_homotopy(
    nlp: TranscribedOcp,
    parameters: Mapping[str, Any],
    guess: InitialGuess | OcpResult | None,
    *,
    schedule: Sequence[float] = DEFAULT_SCHEDULE,
    allow_failure: bool = False,
) -> FuelHomotopy:
    """Solve along ``schedule`` (decreasing to 0), each step warm-started from the last.

    The first step starts from ``guess``; a step that fails is the start of the next one
    only when no step has converged yet (the last converged step otherwise). Only the last
    step (``eps = schedule[-1]``, normally 0) must converge; if its warm start fails it is
    retried once from the last converged step's trajectory as a plain primal guess.

    Raises:
        OcpSolveError: the last step did not converge (unless ``allow_failure``).
    """
    sched = [float(e) for e in schedule]
    if not sched or any(not 0.0 <= e <= 1.0 for e in sched) or any(
        b > a for a, b in zip(sched, sched[1:], strict=False)
    ):
        raise OcpDefinitionError(
            f"fuel homotopy schedule = {list(schedule)!r} is invalid: give values in [0, 1], "
            "non-increasing, e.g. (1, 0.1, 0.01, 0)"
        )
    steps: list[HomotopyStep] = []
    last: OcpResult | None = None
    for i, eps in enumerate(sched):
        pars = dict(parameters)
        pars[HOMOTOPY_PARAMETER] = [eps]
        final = i == len(sched) - 1
        if last is None:
            res = nlp.solve(pars, guess=guess, allow_failure=True)
        else:
            res = nlp.solve(pars, warm_start=last, allow_failure=True)
        if not res.success and final and last is not None:
            # a warm start from a neighbouring, different problem can leave IPOPT in a bad
            # basin; the last converged step as a primal guess is the cold retry
            steps.append(HomotopyStep(eps, res.iterations, res.success, res.status, res.cost))
            res = nlp.solve(pars, guess=last, allow_failure=True)
        steps.append(HomotopyStep(eps, res.iterations, res.success, res.status, res.cost))
        if res.success or last is None:
            last = res
    if not allow_failure:
        res.raise_if_failed()
    return FuelHomotopy(res, tuple(steps))


__all__ = [
    "CHECK_ATOL",
    "CHECK_RTOL",
    "DEFAULT_SCHEDULE",
    "FuelCheck",
    "FuelHomotopy",
    "FuelNorm",
    "FuelTerm",
    "HOMOTOPY_PARAMETER",
    "HomotopyStep",
    "add_fuel_term",
    "fuel_check",
    "require_fuel_check",
    "solve_fuel_homotopy",
]
