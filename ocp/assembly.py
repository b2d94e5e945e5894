"""The NLP of a :class:`~ocp.stages.StageModel`, assembled flat or stage by stage.

Both assemblies give the same NLP (same ``w``, ``g``, objective and layout, see
:mod:`ocp.transcription`), so a result does not depend on how it was built:

* :func:`assemble_flat`: the stage Functions called on SX symbols node after node, which
  inlines ``N`` copies into one flat SX graph; ``nlpsol`` then generates every derivative
  over that graph (the classic CasADi way: build time and memory grow with ``N``).
* :func:`assemble_mapped`: an MX NLP over ONE stage Function mapped over the horizon
  (``Function.map``), and its derivatives assembled from the stage's own block
  derivatives: the constraint Jacobian from the ``N`` blocks ``dg_k / d(z_k, z_{k+1})``,
  the gradient from ``dl_k / dz_k``, the exact Hessian of the Lagrangian from the ``N + 1``
  diagonal blocks. They are handed to ``nlpsol`` as ``grad_f``, ``jac_g`` and
  ``hess_lag``, so ``nlpsol`` differentiates nothing and the build is independent of
  ``N``. The stage Functions may be compiled ones (:mod:`ocp.jit`): they are only
  evaluated, never differentiated.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ocp.errors import OcpDefinitionError
from ocp.jit import (
    CompiledLibrary,
    JitOptions,
    compile_in_background,
    compile_library,
    load_library,
)
from ocp.problem import OptimalControlProblem
from ocp.stages import StageModel, stage_derivatives


@dataclass(frozen=True)
class StageFunctions:
    """The six Functions an assembly evaluates (interpreted SX or compiled)."""

    stage: ca.Function
    final: ca.Function
    stage_jac: ca.Function
    final_jac: ca.Function
    stage_hess: ca.Function
    final_hess: ca.Function

    @staticmethod
    def of(model: StageModel) -> StageFunctions:
        """The model's own (interpreted) Functions."""
        return StageFunctions(model.stage, model.final, *model.derivatives)


@dataclass
class AssembledNlp:
    """An assembled NLP: ``nlp = {'x', 'p', 'f', 'g'}``, the weighted cost terms (SI) as an
    expression of ``x`` and ``p``, the node parameter matrix ``(n_p, N + 1)`` as an
    expression of ``p``, and the ``nlpsol`` options that supply its derivatives."""

    nlp: dict[str, Any]
    terms: Any
    node_params: Any
    derivative_options: dict[str, ca.Function] = field(default_factory=dict)


#: Version of the recipe that derives the stage library from ``stage`` and ``final``
#: (bump it when the derivative Functions change: the library key depends on it).
STAGE_RECIPE = "stage-blocks-2"
#: Flags of the stage libraries: -O1 runs within ~1.4x of -O2 on these large,
#: straight-line Functions and compiles several times faster.
STAGE_JIT = JitOptions(flags=("-O1",))


def stage_key(model: StageModel) -> str:
    """SHA-256 (hex) of what determines a model's stage library: equal keys, one library
    (numbers fed as inputs or parameters do not enter it)."""
    return hashlib.sha256(_library(model)[2].encode()).hexdigest()


def _library(model: StageModel) -> tuple[str, list[str], str]:
    """``(library name, Function names, key material)`` of a model's stage library."""
    st, fi = model.stage.name(), model.final.name()
    names = [st, fi, f"{st}_jac", f"{fi}_jac", f"{st}_hess", f"{fi}_hess"]
    key = STAGE_RECIPE + "\0" + model.serialized
    return f"{st}s", names, key


def _members(stage: ca.Function, final: ca.Function,
             derivatives: tuple[ca.Function, ...]) -> list[ca.Function]:  # fmt: skip
    """What a stage library holds: the six Functions of :class:`StageFunctions` and the
    reverse derivatives of ``stage`` and ``final`` (``adj1_<name>``, which
    ``casadi.external`` finds by name: nlpsol's post-solve multiplier function
    differentiates ``f`` and ``g`` once, through them)."""
    return [stage, final, *derivatives, stage.reverse(1), final.reverse(1)]


def stage_library_functions(fns: list[ca.Function]) -> list[ca.Function]:
    """:func:`_members` from ``[stage, final]`` alone (the background worker's builder)."""
    stage, final = fns
    return _members(stage, final, stage_derivatives(stage, final))


def load_stage_functions(
    model: StageModel, options: JitOptions = STAGE_JIT
) -> tuple[StageFunctions, CompiledLibrary] | None:
    """The compiled stage Functions if their library is cached (no code generated)."""
    name, names, key = _library(model)
    lib = load_library(name, names, key, options)
    return (StageFunctions(*lib.functions), lib) if lib is not None else None


def compile_stage_functions(
    model: StageModel, options: JitOptions = STAGE_JIT
) -> tuple[StageFunctions, CompiledLibrary]:
    """The stage Functions compiled into one cached library (now, in this process).

    Raises:
        OcpDefinitionError: no compiler, or the compilation failed.
    """
    name, _, key = _library(model)
    fns = _members(model.stage, model.final, model.derivatives)
    lib = compile_library(name, fns, options, key_material=key)
    return StageFunctions(*lib.functions[:6]), lib


def compile_stage_functions_later(model: StageModel, options: JitOptions = STAGE_JIT) -> bool:
    """Start compiling the stage library in a detached process (:func:`ocp.jit.
    compile_in_background`); ``True`` when a compilation was started."""
    name, _, key = _library(model)
    started = compile_in_background(
        name, [model.stage, model.final], options, key_material=key,
        builder="ocp.assembly:stage_library_functions",
    )  # fmt: skip
    return started is not None


def node_parameter_matrix(prob: OptimalControlProblem, P: Any, N: int) -> Any:
    """Column ``k`` = the stacked parameter vector (``prob.p`` order) of node ``k``.

    ``P`` holds the global parameters, then each per-node parameter as ``N + 1`` rows of
    its ``size`` values (node-major), in declaration order (``TranscribedOcp.pack_parameters``).
    """
    sym = type(P)
    rows: list[Any] = []
    off = sum(p.size for p in prob.parameters if not p.per_node)
    g_off = 0
    for par in prob.parameters:
        if par.per_node:
            rows.append(ca.reshape(P[off : off + par.size * (N + 1)], par.size, N + 1))
            off += par.size * (N + 1)
        else:
            rows.append(ca.repmat(P[g_off : g_off + par.size], 1, N + 1))
            g_off += par.size
    return ca.vertcat(*rows) if rows else sym(0, N + 1)


def _initial_rows(model: StageModel, w: Any, Pi: Any) -> Any:
    """``(x_0 - x_init(p_0)) / D_x`` (scaled), or no rows without an initial state."""
    if model.x0_fn is None:
        return type(w)(0, 1)
    Dx = ca.DM(model.init_entries.scale)
    return (Dx * w[: model.nx] - model.x0_fn(Pi[:, 0])) / Dx


def _stack_g(model: StageModel, G: Any, init: Any, gN: Any) -> Any:
    """``g`` in the engine's order from the stage rows ``G (ng, N)``."""
    ng = model.n_gap
    return ca.vertcat(G[:ng, 0], init, G[ng:, 0], ca.vec(G[:, 1:]), gN)


def assemble_flat(model: StageModel, prob: OptimalControlProblem, n_P: int) -> AssembledNlp:
    """One flat SX graph (module docstring)."""
    N, nz, ns = model.N, model.nz, model.ns
    w = ca.SX.sym("w", model.n_w)
    P = ca.SX.sym("P", n_P)
    Pi = node_parameter_matrix(prob, P, N)
    grid, scales = ca.DM(model.grid), ca.DM(model.scales)
    cols, terms = [], []
    for k in range(N):
        g, q = model.stage(w[k * nz : (k + 1) * nz], w[(k + 1) * nz : (k + 1) * nz + ns],
                           Pi[:, k], k, grid, scales)  # fmt: skip
        cols.append(g)
        terms.append(q)
    gN, m = model.final(w[N * nz :], Pi[:, N], grid, scales)
    G = ca.horzcat(*cols)
    tv = ca.sum2(ca.horzcat(*terms)) + m if m.numel() else ca.SX(0, 1)
    g = _stack_g(model, G, _initial_rows(model, w, Pi), gN)
    f = ca.sum1(tv) / model.cost_scale if tv.numel() else ca.SX(0)
    return AssembledNlp({"x": w, "p": P, "f": f, "g": g}, tv, Pi)


def gather_sparse(
    shape: tuple[int, int], rows: NDArray[np.int64], cols: NDArray[np.int64], src: Any
) -> Any:
    """The sparse MX matrix whose nonzero at ``(rows[i], cols[i])`` is ``src[i]``."""
    order = np.lexsort((rows, cols))
    r, c = rows[order], cols[order]
    colind = np.searchsorted(c, np.arange(shape[1] + 1)).tolist()
    sp = ca.Sparsity(shape[0], shape[1], colind, r.tolist())
    return ca.MX(sp, src[order.tolist()])


def engine_threads() -> int:
    """Threads that evaluate the mapped stages: ``$ARPO_THREADS``, else one per core (at
    most 8). Campaign workers set 1 (their processes already use every core)."""
    raw = os.environ.get("ARPO_THREADS", "").strip()
    if raw:
        try:
            return max(1, int(raw))
        except ValueError:
            raise OcpDefinitionError(
                f"ARPO_THREADS = {raw!r} is not an integer: set it to the number of threads "
                "(e.g. 1) or unset it"
            ) from None
    return max(1, min(os.cpu_count() or 1, 8))


def _map(fn: ca.Function, N: int, threads: int) -> ca.Function:
    return fn.map(N, "thread", threads) if threads > 1 else fn.map(N, "serial")


def nonzeros(M: Any) -> Any:
    """The nonzeros of ``M`` as a column (in its CCS order)."""
    return ca.vec(M.nz[:])


def block_triplets(sp: ca.Sparsity) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    r, c = sp.get_triplet()
    return np.asarray(r, dtype=np.int64), np.asarray(c, dtype=np.int64)


def assemble_mapped(
    model: StageModel,
    prob: OptimalControlProblem,
    n_P: int,
    fns: StageFunctions | None = None,
    threads: int = 1,
) -> AssembledNlp:
    """An MX NLP over the mapped stage, with block derivatives (module docstring).

    ``threads > 1`` evaluates the N stages on that many threads (``Function.map``'s
    ``thread`` mode)."""
    fns = fns or StageFunctions.of(model)
    N, nz, ns, ng, n_init = model.N, model.nz, model.ns, model.ng, model.n_init
    n_w, n_g = model.n_w, model.n_g
    w = ca.MX.sym("w", n_w)
    P = ca.MX.sym("P", n_P)
    Pi = node_parameter_matrix(prob, P, N)
    Z = ca.reshape(w[: N * nz], nz, N)
    sN = w[N * nz :]
    SN = ca.horzcat(Z[:ns, 1:], sN)
    K = ca.DM(np.arange(N, dtype=float)).T
    PiS = Pi[:, :N]
    init = _initial_rows(model, w, Pi)

    grid, scales = ca.DM(model.grid), ca.DM(model.scales)
    G, Q = _map(fns.stage, N, threads)(Z, SN, PiS, K, grid, scales)
    gN, m = fns.final(sN, Pi[:, N], grid, scales)
    g = _stack_g(model, G, init, gN)
    tv = ca.sum2(Q) + m
    f = ca.densify(ca.sum1(tv) / model.cost_scale)

    # constraint Jacobian from the blocks dg_k/d(z_k, s_{k+1}) and dg_N/ds_N
    Gj, J, L, DL = _map(fns.stage_jac, N, threads)(Z, SN, PiS, K, grid, scales)
    gNj, JN, lN, dlN = fns.final_jac(sN, Pi[:, N], grid, scales)
    rk, ck = block_triplets(fns.stage_jac.sparsity_out(1))
    rN, cN = block_triplets(fns.final_jac.sparsity_out(1))
    nnz = rk.size
    ks = np.repeat(np.arange(N), nnz)
    r_loc = np.tile(rk, N)
    row = ks * ng + r_loc + np.where((ks > 0) | (r_loc >= model.n_gap), n_init, 0)
    col = ks * nz + np.tile(ck, N)
    init_r = model.n_gap + np.arange(n_init)
    rows = np.concatenate([row, N * ng + n_init + rN, init_r])
    cols = np.concatenate([col, N * nz + cN, np.arange(n_init)])
    src = ca.vertcat(nonzeros(J), nonzeros(JN), ca.DM.ones(n_init))
    jac = gather_sparse((n_g, n_w), rows, cols, src)
    g_j = _stack_g(model, Gj, init, gNj)
    grad = ca.densify(ca.vertcat(ca.vec(DL), dlN))
    f_j = ca.densify(ca.sum2(L) + lN)

    # exact Hessian of the Lagrangian: N + 1 diagonal blocks (upper triangles)
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", n_g)
    ng0 = model.n_gap
    lam0 = ca.vertcat(lam_g[:ng0], lam_g[ng0 + n_init : ng + n_init])
    LAM = ca.horzcat(lam0, ca.reshape(lam_g[ng + n_init : N * ng + n_init], ng, N - 1))
    Hs = _map(fns.stage_hess, N, threads)(Z, SN, PiS, K, grid, scales, lam_f, LAM)
    HN = fns.final_hess(sN, Pi[:, N], grid, scales, lam_f, lam_g[N * ng + n_init :])
    rh, ch = block_triplets(fns.stage_hess.sparsity_out(0))
    rhN, chN = block_triplets(fns.final_hess.sparsity_out(0))
    kh = np.repeat(np.arange(N), rh.size)
    h_rows = np.concatenate([kh * nz + np.tile(rh, N), N * nz + rhN])
    h_cols = np.concatenate([kh * nz + np.tile(ch, N), N * nz + chN])
    H = gather_sparse((n_w, n_w), h_rows, h_cols, ca.vertcat(nonzeros(Hs), nonzeros(HN)))

    names = ["x", "p"]
    opts = {
        "grad_f": ca.Function("nlp_grad_f", [w, P], [f_j, grad], names, ["f", "grad_f_x"]),
        "jac_g": ca.Function("nlp_jac_g", [w, P], [g_j, jac], names, ["g", "jac_g_x"]),
        "hess_lag": ca.Function("nlp_hess_l", [w, P, lam_f, lam_g], [H],
                                names + ["lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
    }  # fmt: skip
    return AssembledNlp({"x": w, "p": P, "f": f, "g": g}, tv, Pi, opts)


__all__ = [
    "AssembledNlp",
    "block_triplets",
    "gather_sparse",
    "nonzeros",
    "STAGE_JIT",
    "STAGE_RECIPE",
    "compile_stage_functions",
    "compile_stage_functions_later",
    "engine_threads",
    "load_stage_functions",
    "stage_key",
    "stage_library_functions",
    "StageFunctions",
    "assemble_flat",
    "assemble_mapped",
    "node_parameter_matrix",
]
