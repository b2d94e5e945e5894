"""One stage of a transcribed OCP as SX Functions, with the NLP layout they imply.

Every interval of a transcription is the same function of its own variables, so the engine
builds it ONCE: :class:`StageModel` holds

* ``stage(z, sn, pi, k, grid, scales) -> (g, q)``: the scaled constraint rows of interval ``k``
  (``g = [gap_k; horizon continuity; interval equations; path rows at node k]``) and its
  weighted Lagrange quadratures ``q`` (one entry per cost term, zero for the others, SI);
* ``final(s, pi, grid, scales) -> (g, m)``: the rows of node ``N`` (state-only path rows,
  terminal rows) and its weighted Mayer / minimum-time terms ``m``;
* their derivatives, block by block: ``stage_jac(...) -> (g, J, l, dl)`` with
  ``J = dg / d(z, sn)`` and the scaled stage cost ``l = sum(q) / cost_scale`` with
  ``dl = dl/dz``; ``stage_hess(..., sigma, lam) -> triu(H)``, the upper triangle
  of ``d^2 (sigma l + lam' g) / dz^2``; ``final_jac`` and ``final_hess`` alike.

Here ``z_k = [s_k; c_k]`` (stage state ``s = [x; T]`` and stage control ``c = [u; aux; v]``,
scaled) is the contiguous block of interval ``k`` in the NLP vector
``w = [z_0, ..., z_{N-1}, s_N]`` of :mod:`ocp.transcription`, ``sn = s_{k+1}``, ``pi`` the
node's parameter vector, ``k`` the interval index and ``grid = [1 / N, T_fixed]`` numbers
(``t_k = k T / N``) and ``scales`` the nominal scales (numbers too), so the stage does not
change with the grid, a fixed horizon or the scaling.

The Hessian of the NLP Lagrangian is block diagonal in these blocks because ``s_{k+1}``
enters interval ``k`` only through the gap rows, linearly with constant coefficients
(``x_{k+1} - F_k`` and ``T_{k+1} - T_k``); :func:`build_stage_model` checks that, so the
exact Hessian is the ``N + 1`` blocks (Betts, *Practical Methods for Optimal Control*, 2nd
ed., SIAM 2010, sec. 4.6: sparsity of the discretised problem). The numeric layout
(bounds, scales, group names of every entry of ``w`` and ``g``) comes with it and is the
same whichever way the NLP is assembled (:mod:`ocp.assembly`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError
from ocp.problem import ConstraintKind, CostKind, FixedHorizon, FreeHorizon, OptimalControlProblem

if TYPE_CHECKING:
    from ocp.transcription import Transcription


@dataclass(frozen=True)
class Entries:
    """Bounds, scales and group names of a run of NLP entries (scaled bounds)."""

    lb: Arr
    ub: Arr
    scale: Arr
    group: tuple[str, ...]

    @staticmethod
    def join(parts: list[Entries]) -> Entries:
        """Concatenate runs in order."""
        if not parts:
            return Entries(np.zeros(0), np.zeros(0), np.zeros(0), ())
        return Entries(
            np.concatenate([p.lb for p in parts]),
            np.concatenate([p.ub for p in parts]),
            np.concatenate([p.scale for p in parts]),
            tuple(g for p in parts for g in p.group),
        )

    @staticmethod
    def block(size: int, lb: Arr | float, ub: Arr | float, scale: Arr, group: str) -> Entries:
        """``size`` entries of one group; bounds divided by the scale (what the NLP sees)."""
        if size == 0:
            return Entries(np.zeros(0), np.zeros(0), np.zeros(0), ())
        lb_a = np.broadcast_to(np.asarray(lb, dtype=float), (size,))
        ub_a = np.broadcast_to(np.asarray(ub, dtype=float), (size,))
        sc = np.broadcast_to(np.asarray(scale, dtype=float), (size,))
        return Entries(lb_a / sc, ub_a / sc, sc.copy(), (group,) * size)

    def __len__(self) -> int:
        return len(self.group)


@dataclass(frozen=True)
class StageModel:
    """The stage Functions of a transcribed OCP and the layout of its NLP (module docstring).

    Attributes:
        N: number of intervals.
        nx, nu, na, nv: states, controls, aux controls, interval variables per stage.
        free_T: whether ``T`` is a stage state.
        n_p: length of a node's parameter vector.
        stage, final: the stage and final-node Functions.
        stage_jac, final_jac, stage_hess, final_hess: their block derivatives.
        s_entries, c_entries: layout of ``s_k`` and ``c_k`` in ``w``.
        gap_entries: the first rows of ``g_k`` (gap and horizon continuity).
        init_entries: the initial-state rows (after the gap rows of stage 0).
        rest_entries: the other rows of ``g_k`` (interval equations, path rows).
        final_entries: the rows of node ``N``.
        x0_fn: ``x_init(p) -> x0`` of the declared initial state (``None``: free start).
        p_ode_fn: ``p_ode(p) -> p_ode``.
        cost_scale: the objective is ``sum(terms) / cost_scale``.
        grid: the stage Functions' ``grid`` input, ``[1 / N, T]`` (``T`` of a fixed
            horizon, else 0): numbers, so one compiled stage serves every ``N`` and ``T``.
        scales: the stage Functions' ``scales`` input: the nominal scales of the cost
            (first), states, controls, aux controls, time and of each constraint group.
    """

    N: int
    nx: int
    nu: int
    na: int
    nv: int
    free_T: bool
    n_p: int
    stage: ca.Function
    final: ca.Function
    s_entries: Entries
    c_entries: Entries
    gap_entries: Entries
    init_entries: Entries
    rest_entries: Entries
    final_entries: Entries
    x0_fn: ca.Function | None
    p_ode_fn: ca.Function
    cost_scale: float
    grid: Arr
    scales: Arr

    # the derivative Functions are built on first use: a build that loads them compiled
    # from the cache never needs them
    @cached_property
    def derivatives(self) -> tuple[ca.Function, ca.Function, ca.Function, ca.Function]:
        """``(stage_jac, final_jac, stage_hess, final_hess)`` (:func:`stage_derivatives`)."""
        return stage_derivatives(self.stage, self.final)

    @cached_property
    def serialized(self) -> str:
        """``stage`` and ``final`` serialised: what determines the derived Functions."""
        return self.stage.serialize() + "\0" + self.final.serialize()

    @property
    def stage_jac(self) -> ca.Function:
        """``(z, sn, pi, k) -> (g, J = dg/d(z, sn), l, dl = dl/dz)``."""
        return self.derivatives[0]

    @property
    def final_jac(self) -> ca.Function:
        """``(s, pi) -> (g, J = dg/ds, l, dl = dl/ds)`` of node ``N``."""
        return self.derivatives[1]

    @property
    def stage_hess(self) -> ca.Function:
        """``(z, sn, pi, k, sigma, lam) -> triu(d^2 (sigma l + lam' g) / dz^2)``."""
        return self.derivatives[2]

    @property
    def final_hess(self) -> ca.Function:
        """``(s, pi, sigma, lam) -> triu(d^2 (sigma l + lam' g) / ds^2)`` of node ``N``."""
        return self.derivatives[3]

    @property
    def ns(self) -> int:
        """Size of a stage state ``s_k``."""
        return self.nx + int(self.free_T)

    @property
    def nc(self) -> int:
        """Size of a stage control ``c_k``."""
        return self.nu + self.na + self.nv

    @property
    def nz(self) -> int:
        """Size of a stage block ``z_k = [s_k; c_k]``."""
        return self.ns + self.nc

    @property
    def ng(self) -> int:
        """Rows of ``g_k`` (without the initial-state rows of stage 0)."""
        return len(self.gap_entries) + len(self.rest_entries)

    @property
    def n_gap(self) -> int:
        """Gap and horizon-continuity rows at the top of ``g_k``."""
        return len(self.gap_entries)

    @property
    def n_init(self) -> int:
        """Initial-state rows (inserted in ``g_0`` after its gap rows)."""
        return len(self.init_entries)

    @property
    def n_final(self) -> int:
        """Rows of node ``N``."""
        return len(self.final_entries)

    @property
    def n_w(self) -> int:
        """Length of the NLP vector ``w``."""
        return self.N * self.nz + self.ns

    @property
    def n_g(self) -> int:
        """Number of NLP constraint rows."""
        return self.N * self.ng + self.n_init + self.n_final

    def w_entries(self) -> Entries:
        """Layout of ``w = [s_0, c_0, ..., s_{N-1}, c_{N-1}, s_N]``."""
        z = Entries.join([self.s_entries, self.c_entries])
        return Entries.join([z] * self.N + [self.s_entries])

    def g_entries(self) -> Entries:
        """Layout of ``g = [gap_0, init, rest_0, g_1, ..., g_{N-1}, g_N]``."""
        gk = Entries.join([self.gap_entries, self.rest_entries])
        first = Entries.join([self.gap_entries, self.init_entries, self.rest_entries])
        return Entries.join([first] + [gk] * (self.N - 1) + [self.final_entries])


def _weighted_terms(prob: OptimalControlProblem, kind: CostKind, values: list[ca.SX]) -> ca.SX:
    """The cost vector (one entry per declared term) with ``values`` in the ``kind`` slots."""
    it = iter(values)
    out = [term.weight * next(it) if term.kind is kind else ca.SX(0) for term in prob.costs]
    return ca.vertcat(*out) if out else ca.SX(0, 1)


def build_stage_model(prob: OptimalControlProblem, tr: Transcription) -> StageModel:
    """Build the stage Functions of ``prob`` under transcription ``tr`` (module docstring).

    Raises:
        OcpDefinitionError: a stage couples to the next one other than through the gap
            rows (the block-diagonal Hessian would be wrong).
    """
    N = tr.N
    sc = prob.scaling()
    nx, nu, na = prob.nx, prob.nu, prob.n_aux
    nv = tr._n_interval_vars(nx)
    free_T = isinstance(prob.horizon, FreeHorizon)
    hz = prob.horizon
    T_fixed = hz.T if isinstance(hz, FixedHorizon) else None
    ns, nc = nx + int(free_T), nu + na + nv
    n_p = int(prob.p.numel())
    Dx, Du, Da, Ts = sc.states, sc.controls, sc.aux, sc.time
    Dv = np.tile(Dx, nv // nx) if nv else np.zeros(0)

    # the nominal scales are an input (numbers), not constants of the graph: a problem
    # whose scales follow the scenario's numbers keeps its stage when they change
    sym_parts: list[ca.SX] = []
    num_parts: list[Arr] = []

    def scale(name: str, values: Arr) -> ca.SX:
        sym = ca.SX.sym(f"scale_{name}", len(values))
        sym_parts.append(sym)
        num_parts.append(np.asarray(values, dtype=float).reshape(-1))
        return sym

    scale("cost", np.array([sc.cost]))  # first: stage_derivatives divides the cost by it
    Dx_s, Du_s, Da_s = scale("x", Dx), scale("u", Du), scale("a", Da)
    Ts_s = scale("T", np.array([Ts]))[0]
    Dv_s = ca.repmat(Dx_s, nv // nx, 1) if nv else ca.SX(0, 1)

    # symbols of one stage (scaled)
    z = ca.SX.sym("z", ns + nc)
    sn = ca.SX.sym("sn", ns)
    pi = ca.SX.sym("pi", n_p)
    kf = ca.SX.sym("k")
    grid = ca.SX.sym("grid", 2)  # [1 / N, T of a fixed horizon]: inputs, not constants
    xk = Dx_s * z[:nx]
    Tk: ca.SX = Ts_s * z[nx] if free_T else grid[1]
    c0 = ns
    uk = Du_s * z[c0 : c0 + nu]
    ak = Da_s * z[c0 + nu : c0 + nu + na]
    vk = Dv_s * z[c0 + nu + na :]
    h = Tk * grid[0]
    tk = kf * h

    path_in = [prob.x, prob.u, prob.aux, prob.t, prob.T, prob.p]
    path_names = ["x", "u", "aux", "t", "T", "p"]
    lag_terms = [c for c in prob.costs if c.kind is CostKind.LAGRANGE]
    lagrange = ca.Function(
        "lagrange", path_in,
        [ca.vertcat(*[c.expr for c in lag_terms]) if lag_terms else ca.SX(0, 1)],
        path_names, ["L"],
    )  # fmt: skip
    p_ode_fn = ca.Function("p_ode", [prob.p], [prob.ode_parameter], ["p"], ["p_ode"])
    x0_fn = (
        ca.Function("x_init", [prob.p], [prob.initial_state], ["p"], ["x0"])
        if prob.initial_state is not None
        else None
    )
    pieces = tr._interval(prob, lagrange, xk, vk, uk, ak, p_ode_fn(pi), pi, tk, h, Tk)

    # rows of the stage: gap, horizon continuity | interval equations, path rows
    g_top: list[ca.SX] = [sn[:nx] - pieces.x_end / Dx_s]
    gap_parts = [Entries.block(nx, 0.0, 0.0, Dx, "dynamics")]
    if free_T:
        g_top.append(sn[nx] - z[nx])  # Ts (T_{k+1} - T_k) / Ts
        gap_parts.append(Entries.block(1, 0.0, 0.0, np.array([Ts]), "horizon_continuity"))
    neq = int(pieces.equations.numel())
    g_rest: list[ca.SX] = []
    rest_parts: list[Entries] = []
    if neq:
        g_rest.append(pieces.equations / scale("collocation", pieces.equation_scale))
        rest_parts.append(Entries.block(neq, 0.0, 0.0, pieces.equation_scale, "collocation"))
    path_groups = [c for c in prob.constraints if c.kind is ConstraintKind.PATH]
    ua = ca.vertcat(prob.u, prob.aux)
    path_scale = {c.name: scale(c.name, c.scale) for c in path_groups}
    for c in path_groups:
        fn = ca.Function(c.name, path_in, [c.expr], path_names, ["g"])
        g_rest.append(fn(xk, uk, ak, tk, Tk, pi) / path_scale[c.name])
        rest_parts.append(Entries.block(int(c.expr.numel()), c.lb, c.ub, c.scale, c.name))
    g_k = ca.vertcat(*g_top, *g_rest)
    lag_pos = iter(range(len(lag_terms)))
    q = _weighted_terms(prob, CostKind.LAGRANGE,
                        [pieces.quadratures[next(lag_pos)] for _ in lag_terms])  # fmt: skip

    # the final node: state-only path rows, terminal rows, Mayer and time terms
    s = ca.SX.sym("s", ns)
    xN = Dx_s * s[:nx]
    TN: ca.SX = Ts_s * s[nx] if free_T else grid[1]
    g_fin: list[ca.SX] = []
    fin_parts: list[Entries] = []
    for c in path_groups:
        if ua.numel() and ca.depends_on(c.expr, ua):
            continue
        fn = ca.Function(c.name, path_in, [c.expr], path_names, ["g"])
        g_fin.append(fn(xN, ca.DM.zeros(nu), ca.DM.zeros(na), TN, TN, pi) / path_scale[c.name])
        fin_parts.append(Entries.block(int(c.expr.numel()), c.lb, c.ub, c.scale, c.name))
    term_in = [prob.x, prob.T, prob.p]
    for c in prob.constraints:
        if c.kind is ConstraintKind.TERMINAL:
            fn = ca.Function(c.name, term_in, [c.expr], ["x", "T", "p"], ["g"])
            g_fin.append(fn(xN, TN, pi) / scale(c.name, c.scale))
            fin_parts.append(Entries.block(int(c.expr.numel()), c.lb, c.ub, c.scale, c.name))
    m_vals: list[ca.SX] = []
    for term in prob.costs:
        if term.kind is CostKind.MAYER:
            fn = ca.Function(term.name, term_in, [term.expr], ["x", "T", "p"], ["m"])
            m_vals.append(term.weight * fn(xN, TN, pi))
        elif term.kind is CostKind.TIME:
            m_vals.append(term.weight * ca.SX(TN))
        else:
            m_vals.append(ca.SX(0))
    m = ca.vertcat(*m_vals) if m_vals else ca.SX(0, 1)
    g_N = ca.vertcat(*g_fin) if g_fin else ca.SX(0, 1)

    # the only coupling to the next stage must be linear with constant coefficients
    sv = ca.vertcat(*sym_parts)
    d_sn = ca.jacobian(g_k, sn)
    if ca.depends_on(d_sn, ca.vertcat(z, sn, pi, kf, grid, sv)):
        raise OcpDefinitionError(
            f"{tr.describe()}: interval k depends nonlinearly on the state of node k+1; the "
            "stage-wise build needs the gap x_{k+1} - F_k; use build='flat'"
        )

    stage = ca.Function(f"{prob.name}_stage", [z, sn, pi, kf, grid, sv], [g_k, q],
                        ["z", "sn", "pi", "k", "grid", "scales"], ["g", "q"])  # fmt: skip
    final = ca.Function(f"{prob.name}_final", [s, pi, grid, sv], [g_N, m],
                        ["s", "pi", "grid", "scales"], ["g", "m"])  # fmt: skip

    T_lb = hz.lb if isinstance(hz, FreeHorizon) else 0.0
    T_ub = hz.ub if isinstance(hz, FreeHorizon) else 0.0
    s_parts = [Entries.block(nx, prob.state_lb, prob.state_ub, Dx, "state_bounds")]
    if free_T:
        s_parts.append(Entries.block(1, T_lb, T_ub, np.array([Ts]), "horizon_bounds"))
    c_entries = Entries.join([
        Entries.block(nu, prob.control_lb, prob.control_ub, Du, "control_bounds"),
        Entries.block(na, prob.aux_lb, prob.aux_ub, Da, "aux_bounds"),
        Entries.block(nv, -np.inf, np.inf, Dv, "interval_variables"),
    ])  # fmt: skip
    init = (Entries.block(nx, 0.0, 0.0, Dx, "initial_state") if x0_fn is not None
            else Entries.block(0, 0.0, 0.0, Dx, "initial_state"))  # fmt: skip
    return StageModel(
        N=N, nx=nx, nu=nu, na=na, nv=nv, free_T=free_T, n_p=n_p,
        stage=stage, final=final,
        s_entries=Entries.join(s_parts), c_entries=c_entries,
        gap_entries=Entries.join(gap_parts), init_entries=init,
        rest_entries=Entries.join(rest_parts), final_entries=Entries.join(fin_parts),
        x0_fn=x0_fn, p_ode_fn=p_ode_fn, cost_scale=float(sc.cost),
        grid=np.array([1.0 / N, float(T_fixed) if T_fixed is not None else 0.0]),
        scales=np.concatenate(num_parts),
    )  # fmt: skip


def stage_derivatives(
    stage: ca.Function, final: ca.Function
) -> tuple[ca.Function, ca.Function, ca.Function, ca.Function]:
    """``(stage_jac, final_jac, stage_hess, final_hess)`` of the stage Functions.

    Derived from the Functions alone (not from the expressions they were made of), so a
    process that only has the serialised ``stage`` and ``final`` (the background compiler
    of :mod:`ocp.assembly`) derives the same ones.
    """
    z, sn, pi, kf, grid, sv = stage.sx_in()
    g_k, q = stage(z, sn, pi, kf, grid, sv)
    l_k = ca.sum1(q) / sv[0]
    s, pi_N, grid_N, sv_N = final.sx_in()
    g_N, m = final(s, pi_N, grid_N, sv_N)
    m_sum = ca.sum1(m) / sv_N[0]
    st, fi = stage.name(), final.name()
    stage_jac = ca.Function(
        f"{st}_jac", [z, sn, pi, kf, grid, sv],
        [g_k, ca.jacobian(g_k, ca.vertcat(z, sn)), l_k, ca.gradient(l_k, z)],
        ["z", "sn", "pi", "k", "grid", "scales"], ["g", "J", "l", "dl"],
    )  # fmt: skip
    final_jac = ca.Function(
        f"{fi}_jac", [s, pi_N, grid_N, sv_N],
        [g_N, ca.jacobian(g_N, s), m_sum, ca.gradient(m_sum, s)],
        ["s", "pi", "grid", "scales"], ["g", "J", "l", "dl"],
    )  # fmt: skip
    sigma = ca.SX.sym("sigma")
    lam, lam_N = ca.SX.sym("lam", g_k.numel()), ca.SX.sym("lam", g_N.numel())
    H_k = ca.triu(ca.hessian(sigma * l_k + ca.dot(lam, g_k), z)[0])
    H_N = ca.triu(ca.hessian(sigma * m_sum + ca.dot(lam_N, g_N), s)[0])
    stage_hess = ca.Function(f"{st}_hess", [z, sn, pi, kf, grid, sv, sigma, lam], [H_k],
                             ["z", "sn", "pi", "k", "grid", "scales", "sigma", "lam"],
                             ["H"])  # fmt: skip
    final_hess = ca.Function(f"{fi}_hess", [s, pi_N, grid_N, sv_N, sigma, lam_N], [H_N],
                             ["s", "pi", "grid", "scales", "sigma", "lam"], ["H"])  # fmt: skip
    return stage_jac, final_jac, stage_hess, final_hess


def index_table(start: int, stride: int, count: int, size: int) -> NDArray[np.int64]:
    """Indices ``start + i * stride + j`` for ``i < count``, ``j < size``: shape (count, size)."""
    return (start + stride * np.arange(count)[:, None] + np.arange(size)[None, :]).astype(np.int64)


__all__ = [
    "Entries",
    "StageModel",
    "build_stage_model",
    "index_table",
    "stage_derivatives",
]
