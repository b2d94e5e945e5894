"""A least-squares stage OCP as one NLP, and its Gauss-Newton QP (real-time iteration).

The problem is given stage by stage (:class:`StageOcp`): ``stage(x, u, p, p_next, w) ->
(x_next, c, r, l)`` (the shooting map, path constraints ``c_lb <= c <= c_ub``, the
least-squares residual ``r`` with cost ``1/2 |r|^2`` and a cost ``l`` linear in the
controls, e.g. an exact penalty on slacks) and ``terminal(x, p, w) -> r_N``, with ``p`` the
per-node and ``w`` the global parameters, in the layout of :class:`ocp.rhc.layout.StageLayout`.

Real-time iteration (Diehl, Bock, Schloeder 2005; Gros et al. 2020): the QP in the step
``dw`` at a linearisation point ``w`` is

    min  1/2 dw' H dw + g' dw
    s.t. dx_{k+1} - A_k dx_k - B_k du_k = F(x_k, u_k) - x_{k+1}
         c_lb - c_k <= C_k [dx_k; du_k] <= c_ub - c_k
         u_lb - u_k <= du_k <= u_ub - u_k,     dx_0 = x_meas - x_0

with the Gauss-Newton Hessian ``H = blockdiag(J_k' J_k, J_N' J_N)`` of the least-squares
residuals (positive semi-definite by construction, no constraint curvature) and
``g = J' r + dl/du``. Everything but ``dx_0`` is known before the measurement arrives:
:meth:`GaussNewtonQp.prepare` linearises (one call of a mapped stage function and of an
assembly function), :meth:`GaussNewtonQp.feedback` sets the ``dx_0`` bounds and solves
the QP (HPIPM, Frison & Diehl 2020, through ``casadi.conic``). With ``riccati=True`` the
preparation returns the stage blocks instead and :meth:`GaussNewtonQp.presolve` solves the
QP for the predicted ``x_0`` with the compiled Riccati interior point
(:mod:`ocp.rhc.riccati_qp`); the feedback then moves that solution to the measured state by
the tangential predictor when the active set does not change (one forward pass), else
solves again, warm.
"""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass
from typing import Any, Protocol

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError
from ocp.jit import (
    CompiledFunction,
    JitOptions,
    SourceTooLargeError,
    compile_function,
    compile_in_background,
    compile_library,
    compiler_available,
    load_library,
)
from ocp.rhc.layout import StageLayout
from ocp.rhc.riccati_qp import RiccatiQp, StageQp
from ocp.solvers import QpConfig

__all__ = [
    "BufferedFunction",
    "GaussNewtonQp",
    "QpData",
    "QpSolution",
    "StageOcp",
    "build_nlp",
    "gauss_newton_hessian",
    "l1_merit_function",
    "nlp_bounds",
    "riccati_gains",
    "stage_linearisation",
]


#: Warm starts of the Riccati interior point (:meth:`~ocp.rhc.riccati_qp.RiccatiQp.solve`):
#: the preparation's QP starts from the last sample's multipliers shifted by one stage and a
#: zero primal step (4 iterations instead of 11 cold in the docking closed loop); the
#: feedback's fallback (the predictor was rejected) from the preparation's multipliers.
NEXT_SAMPLE, SAME_QP = 2, 3


#: Relative half-width given to a zero-width range (a fixed input, an equality row) in the
#: Riccati interior point, whose slacks must stay strictly positive: without it the method
#: stalls at its iteration limit (a thruster stuck at a known force, lower = upper).
INTERIOR_WIDTH = 1e-9


def _interior(lo: Arr, hi: Arr) -> tuple[Arr, Arr]:
    """``(lo, hi)`` with every range narrower than :data:`INTERIOR_WIDTH` (relative) widened
    to it about its middle."""
    half = INTERIOR_WIDTH * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
    half = np.where(np.isfinite(half), half, 0.0)
    narrow = (hi - lo) < 2.0 * half
    mid = 0.5 * (lo + hi)
    return np.where(narrow, mid - half, lo), np.where(narrow, mid + half, hi)


class BufferedFunction:
    """A CasADi Function with dense inputs and outputs called through its buffer interface:
    the arguments are copied into preallocated NumPy arrays and the results read from
    others, with no ``DM`` conversion (about 10 us per call instead of ~0.1-1 ms).

    ``fn(*args)`` returns the output arrays (flat, column-major; views into the buffers,
    overwritten by the next call)."""

    def __init__(self, fn: ca.Function) -> None:
        self.fn = fn
        self._buf, self._eval = fn.buffer()
        self._args = [np.zeros(fn.numel_in(i)) for i in range(fn.n_in())]
        self._res = [np.zeros(fn.numel_out(i)) for i in range(fn.n_out())]
        # (casadi's stubs ask for a size argument that the runtime rejects)
        for i, a in enumerate(self._args):
            self._buf.set_arg(i, memoryview(a))  # type: ignore[call-arg,arg-type]
        for i, r in enumerate(self._res):
            self._buf.set_res(i, memoryview(r))  # type: ignore[call-arg,arg-type]

    def __call__(self, *args: Arr | float) -> list[Arr]:
        for buf, a in zip(self._args, args, strict=True):
            buf[:] = np.ravel(a)
        self._eval()
        return self._res


def _linearisation_key(stage_lin: ca.Function, term_lin: ca.Function) -> str:
    return "nmpc-linearisation-1\0" + stage_lin.serialize() + "\0" + term_lin.serialize()


def _cached_linearisation(
    stage_lin: ca.Function, term_lin: ca.Function
) -> tuple[ca.Function, ca.Function] | None:
    """The compiled pair from the cache (``ARPO_COMPILE=1``: compiled now if missing)."""
    if not compiler_available():
        return None
    key = _linearisation_key(stage_lin, term_lin)
    names = [stage_lin.name(), term_lin.name()]
    lib = load_library("nmpc_linearisation", names, key)
    if lib is None and os.environ.get("ARPO_COMPILE", "").strip() == "1":
        try:
            lib = compile_library("nmpc_linearisation", [stage_lin, term_lin],
                                  key_material=key)  # fmt: skip
        except SourceTooLargeError as err:
            warnings.warn(str(err), stacklevel=2)
    return None if lib is None else (lib.functions[0], lib.functions[1])


def _compile_later(stage_lin: ca.Function, term_lin: ca.Function) -> bool:
    """Start compiling the pair for the next build (not with ``ARPO_COMPILE=0``)."""
    if os.environ.get("ARPO_COMPILE", "").strip() == "0" or not compiler_available():
        return False
    return compile_in_background("nmpc_linearisation", [stage_lin, term_lin],
                                 key_material=_linearisation_key(stage_lin, term_lin)) is not None


class StageOcp(Protocol):
    """What the generic receding-horizon pieces need of a stage-wise least-squares OCP."""

    @property
    def stage(self) -> ca.Function:
        """``stage(x, u, p, p_next, w) -> (x_next, c, r, l)``."""
        ...

    @property
    def terminal(self) -> ca.Function:
        """``terminal(x, p, w) -> r_N``."""
        ...

    @property
    def c_lb(self) -> Arr:
        """Lower bounds of ``c``."""
        ...

    @property
    def c_ub(self) -> Arr:
        """Upper bounds of ``c``."""
        ...

    @property
    def u_lb(self) -> Arr:
        """Lower bounds of ``u``."""
        ...

    @property
    def u_ub(self) -> Arr:
        """Upper bounds of ``u``."""
        ...


def build_nlp(ocp: StageOcp, lay: StageLayout) -> dict[str, ca.SX]:
    """The NLP ``{'x': w, 'p': P, 'f': J, 'g': g}`` in SX (stage order, ``x_0`` free: it is
    fixed by its bounds)."""
    w = ca.SX.sym("w", lay.nw)
    P = ca.SX.sym("P", lay.npar)
    wts, Pn = lay.split_parameters(P)
    J = ca.SX(0)
    g: list[ca.SX] = []
    for k in range(lay.N):
        xn, c, r, lin = ocp.stage(w[lay.x_index(k)], w[lay.u_index(k)], Pn[:, k], Pn[:, k + 1],
                                  wts)  # fmt: skip
        J = J + 0.5 * ca.sumsqr(r) + lin
        g.append(w[lay.x_index(k + 1)] - xn)
        g.append(c)
    rN = ocp.terminal(w[lay.x_index(lay.N)], Pn[:, lay.N], wts)
    J = J + 0.5 * ca.sumsqr(rN)
    return {"x": w, "p": P, "f": J, "g": ca.vertcat(*g)}


def gauss_newton_hessian(ocp: StageOcp, lay: StageLayout, nlp: dict[str, ca.SX]) -> ca.Function:
    """Gauss-Newton Hessian of the Lagrangian for ``nlpsol``'s ``hess_lag`` option:
    ``lam_f J_r' J_r`` (upper triangle; ``J_r`` the Jacobian of all stacked least-squares
    residuals; the constraint curvature and the residual curvature are dropped). Positive
    semi-definite, and much cheaper to evaluate than the exact SX Hessian."""
    w, P = nlp["x"], nlp["p"]
    wts, Pn = lay.split_parameters(P)
    rs = [ocp.stage(w[lay.x_index(k)], w[lay.u_index(k)], Pn[:, k], Pn[:, k + 1], wts)[2]
          for k in range(lay.N)]  # fmt: skip
    rs.append(ocp.terminal(w[lay.x_index(lay.N)], Pn[:, lay.N], wts))
    J = ca.jacobian(ca.vertcat(*rs), w)
    lam_f = ca.SX.sym("lam_f")
    lam_g = ca.SX.sym("lam_g", lay.ng)
    H = lam_f * ca.triu(ca.mtimes(J.T, J))
    return ca.Function("nlp_hess_l", [w, P, lam_f, lam_g], [H],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])  # fmt: skip


def nlp_bounds(ocp: StageOcp, lay: StageLayout) -> tuple[Arr, Arr, Arr, Arr]:
    """``(lbx, ubx, lbg, ubg)``; ``x_0``'s bounds are set per solve
    (:meth:`StageLayout.bounds_x0`)."""
    lbx = np.full(lay.nw, -np.inf)
    ubx = np.full(lay.nw, np.inf)
    for k in range(lay.N):
        lbx[lay.u_index(k)] = ocp.u_lb
        ubx[lay.u_index(k)] = ocp.u_ub
    stage_lb = np.concatenate([np.zeros(lay.nx), ocp.c_lb])
    stage_ub = np.concatenate([np.zeros(lay.nx), ocp.c_ub])
    return lbx, ubx, np.tile(stage_lb, lay.N), np.tile(stage_ub, lay.N)


def stage_linearisation(ocp: StageOcp, lay: StageLayout) -> tuple[ca.Function, ca.Function]:
    """``stage_lin(x, u, p, p_next, w) -> (x_next, A, B, c, Cx, Cu, H, h, f)`` and
    ``terminal_lin(x, p, w) -> (H_N, h_N, f_N)``: dense Jacobians and the Gauss-Newton
    Hessian / gradient of one stage (``H = J'J``, ``h = J'r + dl/dz``, ``z = [x; u]``)."""
    x = ca.SX.sym("x", lay.nx)
    u = ca.SX.sym("u", lay.nu)
    p = ca.SX.sym("p", lay.n_node)
    p1 = ca.SX.sym("p_next", lay.n_node)
    w = ca.SX.sym("w", lay.n_global)
    z = ca.vertcat(x, u)
    xn, c, r, lin = ocp.stage(x, u, p, p1, w)
    Jr = ca.jacobian(r, z)
    H = ca.densify(ca.mtimes(Jr.T, Jr))
    h = ca.densify(ca.mtimes(Jr.T, r) + ca.gradient(lin, z))
    f = 0.5 * ca.sumsqr(r) + lin
    outs = [xn, ca.densify(ca.jacobian(xn, x)), ca.densify(ca.jacobian(xn, u)), c,
            ca.densify(ca.jacobian(c, x)), ca.densify(ca.jacobian(c, u)), H, h, f]
    stage_lin = ca.Function("nmpc_stage_lin", [x, u, p, p1, w], outs,
                            ["x", "u", "p", "p_next", "w"],
                            ["x_next", "A", "B", "c", "Cx", "Cu", "H", "h", "f"])  # fmt: skip
    rN = ocp.terminal(x, p, w)
    JN = ca.jacobian(rN, x)
    term_lin = ca.Function(
        "nmpc_terminal_lin", [x, p, w],
        [ca.densify(ca.mtimes(JN.T, JN)), ca.densify(ca.mtimes(JN.T, rN)), 0.5 * ca.sumsqr(rN)],
        ["x", "p", "w"], ["H", "h", "f"],
    )  # fmt: skip
    return stage_lin, term_lin


def _assembly(ocp: StageOcp, lay: StageLayout) -> ca.Function:
    """SX data movement: per-stage blocks -> sparse QP matrices and bounds."""
    N, nx, nu, nc, nz = lay.N, lay.nx, lay.nu, lay.nc, lay.nz
    Xn = ca.SX.sym("Xn", nx, N)
    A = ca.SX.sym("A", nx, nx * N)
    B = ca.SX.sym("B", nx, nu * N)
    C = ca.SX.sym("C", nc, N)
    Cx = ca.SX.sym("Cx", nc, nx * N)
    Cu = ca.SX.sym("Cu", nc, nu * N)
    Hs = ca.SX.sym("Hs", nz, nz * N)
    hs = ca.SX.sym("hs", nz, N)
    HN = ca.SX.sym("HN", nx, nx)
    hN = ca.SX.sym("hN", nx)
    w = ca.SX.sym("w", lay.nw)
    H = ca.diagcat(*[Hs[:, k * nz : (k + 1) * nz] for k in range(N)], HN)
    g = ca.vertcat(*[hs[:, k] for k in range(N)], hN)
    Aq = ca.SX(lay.ng, lay.nw)
    lba: list[ca.SX] = []
    uba: list[ca.SX] = []
    eye = ca.SX(ca.DM.eye(nx))
    for k in range(N):
        r0 = k * (nx + nc)
        xs, us, xs1 = lay.x_index(k), lay.u_index(k), lay.x_index(k + 1)
        Aq[r0 : r0 + nx, xs] = -A[:, k * nx : (k + 1) * nx]
        Aq[r0 : r0 + nx, us] = -B[:, k * nu : (k + 1) * nu]
        Aq[r0 : r0 + nx, xs1] = eye
        gap = Xn[:, k] - w[xs1]
        lba.append(gap)
        uba.append(gap)
        if nc:
            Aq[r0 + nx : r0 + nx + nc, xs] = Cx[:, k * nx : (k + 1) * nx]
            Aq[r0 + nx : r0 + nx + nc, us] = Cu[:, k * nu : (k + 1) * nu]
            lba.append(ca.DM(ocp.c_lb) - C[:, k])
            uba.append(ca.DM(ocp.c_ub) - C[:, k])
    ins = [Xn, A, B, C, Cx, Cu, Hs, hs, HN, hN, w]
    names = ["Xn", "As", "Bs", "Cs", "Cxs", "Cus", "Hs", "hs", "HN", "hN", "w"]
    return ca.Function("nmpc_qp_assembly", ins, [H, g, Aq, ca.vertcat(*lba), ca.vertcat(*uba)],
                       names, ["H", "g", "A", "lba", "uba"])  # fmt: skip


@dataclass(eq=False)
class QpData:
    """A prepared QP: the sparse matrices for ``casadi.conic`` (CasADi DMs, passed to the
    solver without conversion), or the stage blocks for :class:`~ocp.rhc.riccati_qp.RiccatiQp`
    (``stage``; then ``H``, ``g``, ``A``, ``lba``, ``uba`` are ``None``); ``blocks`` are the
    per-stage ``(A_k, B_k, H_k, H_N)`` when asked for (:func:`riccati_gains`)."""

    H: ca.DM | None
    g: ca.DM | None
    A: ca.DM | None
    lba: ca.DM | None
    uba: ca.DM | None
    lbx: Arr
    ubx: Arr
    cost: float
    w: Arr
    blocks: tuple[Arr, Arr, Arr, Arr] | None = None
    stage: StageQp | None = None
    presolved: bool = False


def riccati_gains(
    blocks: tuple[Arr, Arr, Arr, Arr], nx: int, free: NDArray[np.bool_]
) -> NDArray[np.float64]:
    """Feedback gains ``K_k`` (``du_k = K_k dx_k``) of the QP's equality-constrained part:
    the discrete Riccati recursion (Bellman's principle on the LQ problem of the Gauss-Newton
    QP) with the inputs marked not ``free`` (``(N, nu)``: at an active bound) held fixed.

    This is the first-order sensitivity of the QP solution with respect to the initial
    state, with the active set frozen (the tangential predictor of Diehl et al. 2005,
    Zavala & Biegler 2009), exact while the active set does not change.

    Returns ``K`` of shape ``(N, nu, nx)`` (zero rows for the fixed inputs).
    """
    A, B, Hs, P = blocks
    N, nu = B.shape[0], B.shape[2]
    K = np.zeros((N, nu, nx))
    P = 0.5 * (P + P.T)
    for k in range(N - 1, -1, -1):
        f = np.nonzero(free[k])[0]
        Q, S, R = Hs[k][:nx, :nx], Hs[k][nx:, :nx], Hs[k][nx:, nx:]
        Ak = A[k]
        PA = P @ Ak
        if f.size:
            Bf = B[k][:, f]
            M = R[np.ix_(f, f)] + Bf.T @ P @ Bf + 1e-9 * np.eye(f.size)
            G = S[f] + Bf.T @ PA
            Kf = -np.linalg.solve(M, G)
            K[k][f] = Kf
            P = Q + Ak.T @ PA + G.T @ Kf
        else:
            P = Q + Ak.T @ PA
        P = 0.5 * (P + P.T)
    return K


@dataclass(frozen=True)
class QpSolution:
    """One QP solve.

    Attributes:
        dw: the step; lam_x, lam_a: multipliers of the bounds and rows.
        success: the QP solver's verdict; status: its return status text.
        iterations: interior-point iterations; time_s: wall time of the solver call [s].
        objective: QP objective at ``dw``.
    """

    dw: Arr
    lam_x: Arr
    lam_a: Arr
    success: bool
    status: str
    iterations: int
    time_s: float
    objective: float


class GaussNewtonQp:
    """Preparation (linearise, assemble) and feedback (solve) of the RTI QP.

    Args:
        ocp: the stage functions; lay: their layout.
        qp: the QP solver (a structured one: HPIPM) of the sparse path.
        jit: compile the stage linearisation (cached by hash) when given.
        riccati: solve with the compiled Riccati interior point
            (:class:`~ocp.rhc.riccati_qp.RiccatiQp`, warm-started from the last QP) on the
            stage blocks instead of ``casadi.conic`` on sparse matrices; ``qp`` then only
            gives the iteration limit (``iter_max``) and the tolerance (``res_g_max``).
        cached: without ``jit``, use the compiled linearisation from the build cache
            (:mod:`ocp.jit`, ``-O2``) if it is there, else start compiling it in a detached
            process for the next build (``ARPO_COMPILE=0`` never compiles, ``=1`` compiles
            now) and run interpreted meanwhile.

    Attributes:
        build_time_s: build time (JIT compilation included) [s].
        compiled: the compiled stage functions (empty without JIT).
    """

    def __init__(
        self,
        ocp: StageOcp,
        lay: StageLayout,
        qp: QpConfig | None = None,
        jit: JitOptions | None = None,
        riccati: bool = False,
        cached: bool = False,
    ) -> None:
        t0 = time.perf_counter()
        self.lay = lay
        qp = qp if qp is not None else QpConfig.hpipm()
        self._c_lb_ip, self._c_ub_ip = _interior(np.asarray(ocp.c_lb, dtype=float),
                                                 np.asarray(ocp.c_ub, dtype=float))  # fmt: skip
        self._set_u_bounds(np.asarray(ocp.u_lb, dtype=float), np.asarray(ocp.u_ub, dtype=float))
        self.riccati: RiccatiQp | None = None
        # the entries of w that are stage controls, and their position in u_k
        self._u_entries = np.concatenate([np.arange(lay.u_index(k).start, lay.u_index(k).stop)
                                          for k in range(lay.N)])  # fmt: skip
        self._u_pos = np.tile(np.arange(lay.nu), lay.N)
        self._plugin = qp.solver.value
        stage_lin, term_lin = stage_linearisation(ocp, lay)
        self.compiled: tuple[CompiledFunction, ...] = ()
        #: whether the linearisation runs compiled, and whether a compilation was started
        self.compiled_cached = False
        self.compiling_in_background = False
        if jit is not None:
            cs = compile_function(stage_lin, jit)
            ct = compile_function(term_lin, jit)
            self.compiled = (cs, ct)
            stage_lin, term_lin = cs.function, ct.function
        elif cached:
            found = _cached_linearisation(stage_lin, term_lin)
            if found is not None:
                stage_lin, term_lin = found
                self.compiled_cached = True
            else:
                self.compiling_in_background = _compile_later(stage_lin, term_lin)
        N = lay.N
        wv = ca.MX.sym("w", lay.nw)
        P = ca.MX.sym("P", lay.npar)
        wts, Pn = lay.split_parameters(P)
        stages = ca.reshape(wv[: N * lay.nz], lay.nz, N)
        Xs, Us = stages[: lay.nx, :], stages[lay.nx :, :]
        xN = wv[N * lay.nz :]
        lin = stage_lin.map(N)(Xs, Us, Pn[:, :N], Pn[:, 1:], ca.repmat(wts, 1, N))
        tl = term_lin(xN, Pn[:, N], wts)
        cost = ca.sum2(lin[8]) + tl[2]
        if riccati:
            hp = dict(qp.options.get("hpipm", {}))
            self.riccati = RiccatiQp(N, lay.nx, lay.nu, lay.nc,
                                     max_iter=int(hp.get("iter_max", 50)),
                                     tol=float(hp.get("res_g_max", 1e-8)),
                                     options=jit)  # fmt: skip
            parts = [*lin[:8], tl[0], tl[1], cost]
            self._sizes = [p.numel() for p in parts]
            flat = ca.vertcat(*[ca.vec(ca.densify(p)) for p in parts])
            self.stage_fn = BufferedFunction(
                ca.Function("nmpc_prepare_stages", [wv, P], [flat]))
            self.build_time_s = time.perf_counter() - t0
            return
        asm = _assembly(ocp, lay)
        out = asm(lin[0], lin[1], lin[2], lin[3], lin[4], lin[5], lin[6], lin[7], tl[0], tl[1],
                  wv)  # fmt: skip
        self.prepare_fn = ca.Function("nmpc_prepare", [wv, P], [*out, cost],
                                      ["w", "P"], ["H", "g", "A", "lba", "uba", "cost"])
        # the same plus the per-stage blocks, for the Riccati sensitivity (riccati_gains)
        self.prepare_blocks_fn = ca.Function(
            "nmpc_prepare_blocks", [wv, P], [*out, cost, lin[1], lin[2], lin[6], tl[0]],
        )  # fmt: skip
        Hsp = asm.sparsity_out(0)
        Asp = asm.sparsity_out(2)
        try:
            self.qp = ca.conic("nmpc_qp", qp.solver.value, {"h": Hsp, "a": Asp},
                               qp.conic_options())  # fmt: skip
        except RuntimeError as exc:
            raise OcpDefinitionError(
                f"building the {qp.solver.value} QP solver failed: "
                f"{str(exc).strip().splitlines()[-1]}"
            ) from exc
        self.build_time_s = time.perf_counter() - t0

    def prepare(self, w: Arr, P: Arr, blocks: bool = False) -> QpData:
        """Linearise at ``w`` (before the measurement is known); ``blocks`` also returns the
        per-stage ``A_k``, ``B_k``, Hessian blocks (for :func:`riccati_gains`)."""
        if self.riccati is not None:
            return self._prepare_stages(w, P)
        if not blocks:
            H, g, A, lba, uba, cost = self.prepare_fn(w, P)
            return self._sparse_data(H, g, A, lba, uba, cost, w)
        H, g, A, lba, uba, cost, Ab, Bb, Hb, HN = self.prepare_blocks_fn(w, P)
        lay = self.lay
        N, nx, nu, nz = lay.N, lay.nx, lay.nu, lay.nz
        data = self._sparse_data(H, g, A, lba, uba, cost, w)
        data.blocks = (
            np.asarray(Ab).reshape(nx, N, nx).transpose(1, 0, 2),
            np.asarray(Bb).reshape(nx, N, nu).transpose(1, 0, 2),
            np.asarray(Hb).reshape(nz, N, nz).transpose(1, 0, 2),
            np.asarray(HN),
        )
        return data

    def _prepare_stages(self, w: Arr, P: Arr) -> QpData:
        """The stage blocks of the QP at ``w`` (row-major per stage)."""
        lay = self.lay
        N, nx, nu, nc, nz = lay.N, lay.nx, lay.nu, lay.nc, lay.nz
        (out,) = self.stage_fn(w, P)
        parts = np.split(out, np.cumsum(self._sizes)[:-1])
        Xn, A, B, C, Cx, Cu, Hs, hs, HN, hN, cost = parts
        X, U = lay.split(w)

        def blocks(M: Arr, rows: int, cols: int) -> Arr:
            # CasADi's column-major (rows, cols * N) -> (N, rows, cols) row-major
            return M.reshape(N, cols, rows).transpose(0, 2, 1)

        stage = StageQp(
            A=blocks(A, nx, nx), B=blocks(B, nx, nu), b=Xn.reshape(N, nx) - X[1:],
            H=blocks(Hs, nz, nz), h=hs.reshape(N, nz), HN=HN.reshape(nx, nx).T,
            hN=hN.copy(), lbu=self._u_lb_ip[None, :] - U, ubu=self._u_ub_ip[None, :] - U,
            Cx=blocks(Cx, nc, nx), Cu=blocks(Cu, nc, nu),
            lg=self._c_lb_ip[None, :] - C.reshape(N, nc),
            ug=self._c_ub_ip[None, :] - C.reshape(N, nc),
        )  # fmt: skip
        data = QpData(None, None, None, None, None, np.empty(0), np.empty(0), float(cost[0]), w,
                      stage=stage)  # fmt: skip
        data.blocks = (stage.A, stage.B, stage.H, stage.HN)
        return data

    def set_input_bounds(self, u_lb: Arr, u_ub: Arr) -> None:
        """Replace the stage-control bounds (``nu`` each) for the QPs prepared from now on,
        e.g. a stuck actuator (``lb = ub``) or a derating; no rebuild.

        Raises:
            OcpDefinitionError: wrong sizes, NaN, or a lower bound above its upper bound.
        """
        lo = np.asarray(u_lb, dtype=float).reshape(-1)
        hi = np.asarray(u_ub, dtype=float).reshape(-1)
        nu = self.lay.nu
        if lo.size != nu or hi.size != nu:
            raise OcpDefinitionError(
                f"input bounds need {nu} entries each, got {lo.size} and {hi.size}")
        if np.isnan(lo).any() or np.isnan(hi).any() or np.any(lo > hi):
            raise OcpDefinitionError(
                f"input bounds must be numbers with lower <= upper, got {lo} and {hi}")
        self._set_u_bounds(lo, hi)

    def _set_u_bounds(self, lo: Arr, hi: Arr) -> None:
        self._u_lb, self._u_ub = lo, hi
        self._u_lb_ip, self._u_ub_ip = _interior(lo, hi)

    def _sparse_data(self, H: Any, g: Any, A: Any, lba: Any, uba: Any, cost: Any, w: Arr
                     ) -> QpData:  # fmt: skip
        """The sparse QP with the step bounds of the stage controls from the current input
        bounds (:meth:`set_input_bounds`); the states are free (``x_0`` is set by
        :meth:`feedback`)."""
        lbx = np.full(self.lay.nw, -np.inf)
        ubx = np.full(self.lay.nw, np.inf)
        idx = self._u_entries
        U = w[idx]
        lbx[idx] = self._u_lb[self._u_pos] - U
        ubx[idx] = self._u_ub[self._u_pos] - U
        return QpData(H, g, A, lba, uba, lbx, ubx, float(cost), w)

    @property
    def solver_name(self) -> str:
        """``'riccati'`` or the ``casadi.conic`` plugin's name (for status messages)."""
        return "riccati" if self.riccati is not None else self._plugin

    def presolve(self, data: QpData, shifted: bool = True) -> None:
        """Riccati backend, in the preparation: solve the prepared QP for the predicted
        initial state (the linearisation point's ``x_0``), so that :meth:`feedback` only
        moves that solution to the measured state by the tangential predictor
        (:meth:`~ocp.rhc.riccati_qp.RiccatiQp.predict`: one forward pass, exact while the
        active set does not change; otherwise a warm solve). Warm-started from the last
        multipliers shifted by one stage, or (``shifted=False``: the same sample prepared
        again, e.g. for a new goal) unshifted. No-op for the sparse path."""
        if self.riccati is None or data.stage is None:
            return
        s = self.riccati.solve(data.stage, np.zeros(self.lay.nx),
                               warm=NEXT_SAMPLE if shifted else SAME_QP)  # fmt: skip
        data.presolved = s.success

    def _feedback_riccati(self, data: QpData, x0: Arr) -> QpSolution:
        """The prepared stage QP at the measured state: the predictor from the presolved
        QP when it is exact, else the Riccati interior point warm-started."""
        assert self.riccati is not None and data.stage is not None
        lay = self.lay
        q = data.stage
        d0 = np.asarray(x0, dtype=float) - data.w[lay.x_index(0)]
        t0 = time.perf_counter()
        s = self.riccati.predict(q, d0) if data.presolved else None
        if s is None:
            s = self.riccati.solve(q, d0, warm=SAME_QP)
        data.presolved = False  # the stored iterate moved: predict only once per QP
        dt = time.perf_counter() - t0
        dw = lay.join(s.x, s.u)
        # multipliers in CasADi's sign convention (grad f + J_g' lam_g + lam_x = 0)
        lam_u = s.lam_u_upper - s.lam_u_lower
        lam_c = s.lam_g_upper - s.lam_g_lower
        lam_x = lay.join(np.zeros_like(s.x), lam_u)
        z0 = np.concatenate([s.x[0], s.u[0]])
        r0 = (q.H[0] @ z0 + q.h[0])[: lay.nx] + q.A[0].T @ s.pi[0] + q.Cx[0].T @ lam_c[0]
        lam_x[lay.x_index(0)] = -r0
        lam_a = np.concatenate([-s.pi, lam_c], axis=1).reshape(-1)
        ok = s.success and bool(np.all(np.isfinite(dw)))
        return QpSolution(dw=dw, lam_x=lam_x, lam_a=lam_a, success=ok, status=s.status,
                          iterations=s.iterations, time_s=dt, objective=s.objective)  # fmt: skip

    def feedback(
        self, data: QpData, x0: Arr, lam_x0: Arr | None = None, lam_a0: Arr | None = None
    ) -> QpSolution:
        """Solve the prepared QP with ``dx_0 = x0 - x_0``."""
        if data.stage is not None:
            return self._feedback_riccati(data, x0)
        x0_index = self.lay.x_index(0)
        d0 = np.asarray(x0, dtype=float) - data.w[x0_index]
        lbx, ubx = data.lbx, data.ubx
        lbx[x0_index] = d0
        ubx[x0_index] = d0
        args: dict[str, Any] = {"h": data.H, "g": data.g, "a": data.A, "lba": data.lba,
                                "uba": data.uba, "lbx": lbx, "ubx": ubx}  # fmt: skip
        if lam_x0 is not None:
            args["lam_x0"] = lam_x0
        if lam_a0 is not None:
            args["lam_a0"] = lam_a0
        t0 = time.perf_counter()
        sol = self.qp(**args)
        dt = time.perf_counter() - t0
        st = self.qp.stats()
        dw = np.array(sol["x"]).reshape(-1)
        ok = bool(st.get("success", False)) and bool(np.all(np.isfinite(dw)))
        return QpSolution(
            dw=dw,
            lam_x=np.array(sol["lam_x"]).reshape(-1),
            lam_a=np.array(sol["lam_a"]).reshape(-1),
            success=ok,
            status=str(st.get("return_status", "unknown")),
            iterations=int(st.get("iter_count", -1)),
            time_s=dt,
            objective=float(sol["cost"]),
        )


def l1_merit_function(nlp: dict[str, ca.SX], lay: StageLayout, lbg: Arr, ubg: Arr) -> ca.Function:
    """The exact L1 merit function of the NLP with ``x_0`` fixed to ``x0`` (Nocedal & Wright,
    sec. 18.3): ``phi(w, P, x0, mu) = f + mu (|gaps|_1 + |x_0 - x0|_1 + row violations)``."""
    w, P, g = nlp["x"], nlp["p"], nlp["g"]
    x0 = ca.SX.sym("x0", lay.nx)
    mu = ca.SX.sym("mu")
    viol = ca.sum1(ca.fmax(ca.DM(lbg) - g, 0) + ca.fmax(g - ca.DM(ubg), 0))
    viol = viol + ca.sum1(ca.fabs(w[lay.x_index(0)] - x0))
    return ca.Function("nmpc_merit", [w, P, x0, mu], [nlp["f"] + mu * viol])
