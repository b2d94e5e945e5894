"""Receding-horizon stages from a declared :class:`~ocp.problem.OptimalControlProblem`.

The NMPC's NLP and QP pieces (:mod:`ocp.rhc.gauss_newton`, :mod:`ocp.rhc.mapped_nlp`,
:mod:`ocp.rhc.riccati_qp`) work on one stage of a multiple-shooting transcription with a
least-squares cost (:class:`~ocp.rhc.gauss_newton.StageOcp`). This module derives that stage
from the same problem declaration the one-shot engine transcribes, so a controller is posed
once, as an optimal control problem, and never as a second hand-written NLP.

On a uniform grid of ``N`` intervals of the sample period ``h`` (controls held over each
interval, zero-order hold), interval ``k`` of the declared problem becomes

* ``x_next = F(x_k, u_k)``: the declared ODE integrated over ``h`` by an explicit
  Runge-Kutta map (``n_substeps`` steps; :func:`dynamics.integrators.rk_integrator`), with
  the ODE parameter of node ``k``;
* the constraint rows ``c_k``, in declaration order: a path constraint that involves the
  ODE control ``u`` (or auxiliary controls other than soft-constraint slacks) is imposed at
  node ``k`` on ``(x_k, u_k)``; one that does not (a state constraint, possibly soft) at the
  END node ``k + 1`` on ``x_{k+1}`` with node ``k + 1``'s parameters and interval ``k``'s
  slack, so nodes ``1 .. N`` are constrained while the stage structure is kept (``c_k``
  depends on ``x_k, u_k`` only through ``x_{k+1} = F(x_k, u_k)``); finite state bounds
  become such end-node rows too; ``x_0`` is the measurement (fixed by its bounds);
* the cost by the rectangle rule: ``h * weight * integrand`` at node ``k``. A least-squares
  term contributes its residual ``sqrt(h * weight) r`` to the stacked residual ``r_k`` (cost
  ``|r_k|^2 / 2``); any other Lagrange term must be linear in ``(x, u, aux)`` (an exact L1
  penalty) and goes to ``l_k``, so the Gauss-Newton Hessian ``J_r' J_r`` is the exact one
  up to the residual curvature (Bock 1983);
* the terminal residual ``r_N = sqrt(weight) r`` of the terminal least-squares terms.

The per-node parameters stack into ``p_k`` and the global ones into ``w``, each in
declaration order (``P = [w; p_0; ...; p_N]``, :class:`~ocp.rhc.layout.StageLayout`). The
stage does not depend on time: ``t`` may not appear (time-varying data is a per-node
parameter) and ``T`` is ``N h``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from dynamics.hints import Arr
from dynamics.integrators import rk_integrator
from ocp.errors import OcpDefinitionError
from ocp.problem import ConstraintKind, CostKind, OptimalControlProblem
from ocp.rhc.layout import StageLayout

__all__ = ["RecedingHorizonStages", "receding_horizon_stages"]


@dataclass(frozen=True, eq=False)
class RecedingHorizonStages:
    """One stage and the terminal node of a declared problem (module docstring); satisfies
    :class:`~ocp.rhc.gauss_newton.StageOcp`.

    Attributes:
        stage: ``stage(x, u, p, p_next, w) -> (x_next, c, r, l)``; ``u = [u_ode; aux]``.
        terminal: ``terminal(x, p, w) -> r_N``.
        step: ``step(x, u, p, w) -> x_next`` (the RK map alone, ``u`` the ODE control:
            shifting a plan, free-drift guesses).
        nx, nu, n_node, n_global: state, stage-control, per-node and global parameter sizes.
        nu_ode: the ODE control's size (the first ``nu_ode`` entries of ``u``).
        ns: number of soft-constraint slacks; soft_names: their constraints, in slack order.
        nc, nr, nr_terminal: constraint rows, stage and terminal residual sizes.
        row_names: the constraint group of every row of ``c``.
        c_lb, c_ub: bounds of ``c``; u_lb, u_ub: bounds of ``u``.
    """

    stage: ca.Function
    terminal: ca.Function
    step: ca.Function
    nx: int
    nu: int
    nu_ode: int
    n_node: int
    n_global: int
    ns: int
    nc: int
    nr: int
    nr_terminal: int
    soft_names: tuple[str, ...]
    row_names: tuple[str, ...]
    c_lb: Arr
    c_ub: Arr
    u_lb: Arr
    u_ub: Arr

    def layout(self, N: int) -> StageLayout:
        """The stage-ordered NLP layout on ``N`` intervals (:mod:`ocp.rhc.layout`)."""
        return StageLayout(N=int(N), nx=self.nx, nu=self.nu, nc=self.nc, n_node=self.n_node,
                           n_global=self.n_global)  # fmt: skip


def _linear(expr: ca.SX, z: ca.SX) -> bool:
    """Whether ``expr`` is (structurally) linear in ``z``."""
    return int(ca.jacobian(ca.gradient(expr, z), z).nnz()) == 0


def receding_horizon_stages(
    prob: OptimalControlProblem,
    N: int,
    sample_time_s: float,
    n_substeps: int = 1,
    *,
    integrator: str = "rk4",
) -> RecedingHorizonStages:
    """The receding-horizon stage functions of ``prob`` (module docstring).

    Args:
        prob: the declared problem; its horizon, if set, is ignored (it is ``N h``).
        N: horizon intervals (>= 1).
        sample_time_s: ``h`` [s] (> 0).
        n_substeps: RK steps per interval (>= 1).
        integrator: an explicit :class:`~dynamics.integrators.RKMethod` name.

    Raises:
        OcpDefinitionError: an initial state, terminal constraint, minimum-time term,
            nonlinear non-least-squares Lagrange term, non-least-squares Mayer term or a
            dependence on ``t`` in the declaration (each says what to use instead).
    """
    h = float(sample_time_s)
    if not (math.isfinite(h) and h > 0.0):
        raise OcpDefinitionError(f"sample_time_s = {sample_time_s!r} must be finite and > 0 s")
    if int(N) < 1:
        raise OcpDefinitionError(f"N = {N!r}: a receding horizon needs >= 1 interval")
    if prob.ode_parameter is None:
        raise OcpDefinitionError(
            f"the ODE takes p with {prob.np_ode} entries: call prob.set_ode_parameter(...)"
        )
    if prob.initial_state is not None:
        raise OcpDefinitionError(
            f"'{prob.name}': a receding-horizon problem takes x_0 from the measurement at "
            "each solve; do not declare an initial state"
        )
    _refuse(prob)
    glob = [par.symbol for par in prob.parameters if not par.per_node]
    node = [par.symbol for par in prob.parameters if par.per_node]
    pg = ca.vertcat(*glob) if glob else ca.SX(0, 1)
    pn = ca.vertcat(*node) if node else ca.SX(0, 1)
    # every expression as a function of (x, u, aux, p_node, p_global); T = N h
    ins = [prob.x, prob.u, prob.aux, pn, pg]

    def fn(name: str, expr: ca.SX) -> ca.Function:
        e = ca.substitute(expr, prob.T, ca.SX(int(N) * h))
        if ca.depends_on(e, prob.t):
            raise OcpDefinitionError(
                f"'{name}' depends on the time t; receding-horizon stages are time-invariant: "
                "give time-varying data as a per-node parameter"
            )
        return ca.Function(name, ins, [e])

    nu_ode, n_aux = prob.nu, prob.n_aux
    x = ca.SX.sym("x", prob.nx)
    u = ca.SX.sym("u", nu_ode + n_aux)
    p = ca.SX.sym("p", pn.numel())
    p1 = ca.SX.sym("p_next", pn.numel())
    w = ca.SX.sym("w", pg.numel())
    uo, aux = u[:nu_ode], u[nu_ode:]

    ode_p = fn("ode_parameter", prob.ode_parameter)
    rk = rk_integrator(f"{prob.name}_step", prob.ode, h, int(n_substeps), integrator)
    x_next = rk(x0=x, u=uo, p=ode_p(x, uo, aux, p, w))["xf"]

    slacks = ca.vertcat(*[sc.slack for sc in prob.soft_constraints]) if prob.soft_constraints \
        else ca.SX(0, 1)  # fmt: skip
    others = [prob.u] + [prob.aux[i] for i in range(n_aux)
                         if not ca.depends_on(slacks, prob.aux[i])]  # fmt: skip
    rows: list[ca.SX] = []
    lb: list[Arr] = []
    ub: list[Arr] = []
    names: list[str] = []
    for grp in prob.constraints:
        if grp.kind is not ConstraintKind.PATH:
            continue
        f = fn(grp.name, grp.expr / ca.DM(grp.scale))
        at_end = not any(ca.depends_on(grp.expr, o) for o in others if o.numel())
        rows.append(f(x_next, uo, aux, p1, w) if at_end else f(x, uo, aux, p, w))
        lb.append(grp.lb / grp.scale)
        ub.append(grp.ub / grp.scale)
        names += [grp.name] * int(grp.expr.numel())
    bounded = np.flatnonzero(np.isfinite(prob.state_lb) | np.isfinite(prob.state_ub))
    if bounded.size:
        rows.append(x_next[bounded.tolist()])
        lb.append(prob.state_lb[bounded])
        ub.append(prob.state_ub[bounded])
        names += ["state_bounds"] * int(bounded.size)
    c = ca.vertcat(*rows) if rows else ca.SX(0, 1)

    res: list[ca.SX] = []
    res_n: list[ca.SX] = []
    lin = ca.SX(0)
    z = ca.vertcat(prob.x, prob.u, prob.aux)
    for term in prob.costs:
        if term.kind is CostKind.LAGRANGE:
            if term.residual is not None:
                r = fn(term.name, term.residual)(x, uo, aux, p, w)
                res.append(math.sqrt(h * term.weight) * r)
            elif _linear(term.expr, z):
                lin = lin + h * term.weight * fn(term.name, term.expr)(x, uo, aux, p, w)
            else:
                raise OcpDefinitionError(
                    f"Lagrange term '{term.name}' is neither a least-squares term nor linear "
                    "in (x, u, aux); a Gauss-Newton stage needs it as "
                    "add_least_squares_term(name, r) with cost |r|^2 / 2"
                )
        elif term.kind is CostKind.MAYER:
            assert term.residual is not None  # _refuse checked it
            rN = fn(term.name, term.residual)(x, ca.SX.zeros(nu_ode), ca.SX.zeros(n_aux), p, w)
            res_n.append(math.sqrt(term.weight) * rN)
    r_all = ca.vertcat(*res) if res else ca.SX(0, 1)
    r_term = ca.vertcat(*res_n) if res_n else ca.SX(0, 1)
    stage = ca.Function(f"{prob.name}_stage", [x, u, p, p1, w], [x_next, c, r_all, lin],
                        ["x", "u", "p", "p_next", "w"], ["x_next", "c", "r", "l"])  # fmt: skip
    terminal = ca.Function(f"{prob.name}_terminal", [x, p, w], [r_term], ["x", "p", "w"], ["r"])
    step = ca.Function(f"{prob.name}_shift", [x, uo, p, w], [x_next], ["x", "u", "p", "w"],
                       ["x_next"])  # fmt: skip
    return RecedingHorizonStages(
        stage=stage, terminal=terminal, step=step, nx=prob.nx, nu=nu_ode + n_aux,
        nu_ode=nu_ode, n_node=int(pn.numel()), n_global=int(pg.numel()),
        ns=int(slacks.numel()), nc=int(c.numel()), nr=int(r_all.numel()),
        nr_terminal=int(r_term.numel()),
        soft_names=tuple(sc.name for sc in prob.soft_constraints), row_names=tuple(names),
        c_lb=np.concatenate(lb) if lb else np.zeros(0),
        c_ub=np.concatenate(ub) if ub else np.zeros(0),
        u_lb=np.concatenate([prob.control_lb, prob.aux_lb]),
        u_ub=np.concatenate([prob.control_ub, prob.aux_ub]),
    )  # fmt: skip


def _refuse(prob: OptimalControlProblem) -> None:
    """What the stage form cannot express, refused by name with the alternative."""
    for grp in prob.constraints:
        if grp.kind is ConstraintKind.TERMINAL:
            raise OcpDefinitionError(
                f"terminal constraint '{grp.name}': receding-horizon stages have no terminal "
                "rows; use add_least_squares_terminal_term (a terminal cost) instead"
            )
    for term in prob.costs:
        if term.kind is CostKind.TIME:
            raise OcpDefinitionError(
                f"minimum-time term '{term.name}': a receding horizon has the fixed length "
                "N h; drop the term"
            )
        if term.kind is CostKind.MAYER and term.residual is None:
            raise OcpDefinitionError(
                f"Mayer term '{term.name}': a Gauss-Newton terminal cost must be "
                "add_least_squares_terminal_term(name, r)"
            )
