"""The NLP of a least-squares stage OCP over ONE mapped stage, with block derivatives.

:func:`ocp.rhc.gauss_newton.build_nlp` inlines ``N`` copies of the stage into one flat SX
graph, and ``nlpsol`` then generates the exact Hessian of the Lagrangian over all of it:
about 6 s for the docking NMPC at N = 40, paid by every controller built (each CLI run,
each campaign run). :func:`build_mapped_nlp` gives the same NLP (same ``w``, ``g``, ``f``,
layout) as an MX graph over the stage mapped over the horizon, with its derivatives
assembled from the stage's own blocks, as :func:`ocp.assembly.assemble_mapped` does for the
one-shot engine:

* the constraint Jacobian from the ``N`` blocks ``d g_k / d (z_k, x_{k+1})`` (the gap
  ``x_{k+1} - F(z_k)`` and the path rows ``c_k(z_k)``, ``z_k = [x_k; u_k]``);
* the gradient from ``d f_k / d z_k`` (``f_k = 1/2 |r_k|^2 + l_k``) and the terminal's;
* the exact Hessian of the Lagrangian from ``N + 1`` diagonal blocks: ``x_{k+1}`` enters
  stage ``k`` only through the gap, linearly (Betts 2010, sec. 4.6).

``nlpsol`` then differentiates nothing, and the build does not grow with ``N``.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ocp.assembly import block_triplets, gather_sparse, nonzeros
from ocp.rhc.gauss_newton import StageOcp
from ocp.rhc.layout import StageLayout

__all__ = ["build_mapped_nlp", "stage_blocks"]


def stage_blocks(
    ocp: StageOcp, lay: StageLayout
) -> tuple[ca.Function, ca.Function, ca.Function, ca.Function]:
    """The block Functions of one stage and of the terminal node:

    * ``stage_d(z, x_next, p, p_next, w) -> (g, J, f, df)``: rows, their Jacobian in
      ``(z, x_next)``, cost, its gradient in ``z``;
    * ``stage_h(z, p, p_next, w, lam_f, lam) -> H``: the upper triangle of the Hessian of
      ``lam_f f + lam' g`` in ``z`` (``x_next`` enters ``g`` linearly: no term);
    * ``terminal_d(x, p, w) -> (f, df)`` and ``terminal_h(x, p, w, lam_f) -> H``.
    """
    nx, nu = lay.nx, lay.nu
    z = ca.SX.sym("z", nx + nu)
    xn = ca.SX.sym("x_next", nx)
    p = ca.SX.sym("p", lay.n_node)
    p1 = ca.SX.sym("p_next", lay.n_node)
    w = ca.SX.sym("w", lay.n_global)
    lam_f = ca.SX.sym("lam_f")
    lam = ca.SX.sym("lam", nx + lay.nc)
    F, c, r, lin = ocp.stage(z[:nx], z[nx:], p, p1, w)
    g = ca.vertcat(xn - F, c)
    f = 0.5 * ca.sumsqr(r) + lin
    stage_d = ca.Function("nmpc_stage_d", [z, xn, p, p1, w],
                          [g, ca.jacobian(g, ca.vertcat(z, xn)), f, ca.gradient(f, z)],
                          ["z", "x_next", "p", "p_next", "w"], ["g", "J", "f", "df"])  # fmt: skip
    H = ca.triu(ca.hessian(lam_f * f + ca.dot(lam, ca.vertcat(-F, c)), z)[0])
    stage_h = ca.Function("nmpc_stage_h", [z, p, p1, w, lam_f, lam], [H],
                          ["z", "p", "p_next", "w", "lam_f", "lam"], ["H"])  # fmt: skip
    x = ca.SX.sym("x", nx)
    fN = 0.5 * ca.sumsqr(ocp.terminal(x, p, w))
    terminal_d = ca.Function("nmpc_terminal_d", [x, p, w], [fN, ca.gradient(fN, x)],
                             ["x", "p", "w"], ["f", "df"])  # fmt: skip
    terminal_h = ca.Function("nmpc_terminal_h", [x, p, w, lam_f],
                             [ca.triu(ca.hessian(lam_f * fN, x)[0])],
                             ["x", "p", "w", "lam_f"], ["H"])  # fmt: skip
    return stage_d, stage_h, terminal_d, terminal_h


def build_mapped_nlp(ocp: StageOcp, lay: StageLayout) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(nlp, options)``: the NLP ``{'x', 'p', 'f', 'g'}`` (MX, the layout of
    :func:`~ocp.rhc.gauss_newton.build_nlp`) and the ``nlpsol`` options ``grad_f``,
    ``jac_g``, ``hess_lag`` that supply its derivatives (module docstring)."""
    stage_d, stage_h, terminal_d, terminal_h = stage_blocks(ocp, lay)
    N, nx, nz = lay.N, lay.nx, lay.nz
    ng_s = nx + lay.nc
    n_w, n_g = lay.nw, lay.ng
    w = ca.MX.sym("w", n_w)
    P = ca.MX.sym("P", lay.npar)
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", n_g)
    wts, Pn = lay.split_parameters(P)
    Z = ca.reshape(w[: N * nz], nz, N)
    XN = ca.horzcat(Z[:nx, 1:], w[N * nz :])
    W = ca.repmat(wts, 1, N)
    G, J, Fk, DF = stage_d.map(N)(Z, XN, Pn[:, :N], Pn[:, 1:], W)
    fN, dfN = terminal_d(w[N * nz :], Pn[:, N], wts)
    g = ca.vec(G)
    f = ca.sum2(Fk) + fN
    grad = ca.vertcat(ca.vec(DF), dfN)
    # Jacobian: column j of block k is w[k nz + j] (j < nz: z_k; j >= nz: x_{k+1}, which
    # starts at (k + 1) nz)
    rk, ck = block_triplets(stage_d.sparsity_out(1))
    ks = np.repeat(np.arange(N), rk.size)
    jac = gather_sparse((n_g, n_w), ks * ng_s + np.tile(rk, N), ks * nz + np.tile(ck, N),
                        nonzeros(J))  # fmt: skip
    Hs = stage_h.map(N)(Z, Pn[:, :N], Pn[:, 1:], W, lam_f, ca.reshape(lam_g, ng_s, N))
    HN = terminal_h(w[N * nz :], Pn[:, N], wts, lam_f)
    rh, ch = block_triplets(stage_h.sparsity_out(0))
    rhN, chN = block_triplets(terminal_h.sparsity_out(0))
    kh = np.repeat(np.arange(N), rh.size)
    H = gather_sparse((n_w, n_w), np.concatenate([kh * nz + np.tile(rh, N), N * nz + rhN]),
                      np.concatenate([kh * nz + np.tile(ch, N), N * nz + chN]),
                      ca.vertcat(nonzeros(Hs), nonzeros(HN)))  # fmt: skip
    names = ["x", "p"]
    options = {
        "grad_f": ca.Function("nlp_grad_f", [w, P], [f, grad], names, ["f", "grad_f_x"]),
        "jac_g": ca.Function("nlp_jac_g", [w, P], [g, jac], names, ["g", "jac_g_x"]),
        "hess_lag": ca.Function("nlp_hess_l", [w, P, lam_f, lam_g], [H],
                                names + ["lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
    }  # fmt: skip
    return {"x": w, "p": P, "f": f, "g": g}, options
