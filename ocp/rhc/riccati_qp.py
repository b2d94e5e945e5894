"""The stage-structured QP of a real-time iteration, solved by a compiled Riccati interior
point (``riccati_qp.c``, beside this module).

The QP (per stage ``k < N``, ``z_k = [x_k; u_k]``, ``x_0`` given)::

    min  sum_k 1/2 z_k' H_k z_k + h_k' z_k + 1/2 x_N' H_N x_N + h_N' x_N
    s.t. x_{k+1} = A_k x_k + B_k u_k + b_k
         lbu_k <= u_k <= ubu_k,        lg_k <= Cx_k x_k + Cu_k u_k <= ug_k

is solved by Mehrotra's predictor-corrector interior point (Nocedal & Wright 2006, alg.
16.4), every Newton step by the discrete Riccati recursion (Rao, Wright & Rawlings 1998):
``O(N (nx + nu)^3)`` per iteration, no sparse matrix is formed. The C source is compiled once
per machine with the machine's own instruction set (``-O3 -march=native``) into the private
cache of :mod:`ocp.jit` and called through :mod:`ctypes`; the solver keeps its last iterate
for a warm start.

:func:`riccati_qp_available` says whether a compiler exists; without one, the real-time
iteration uses HPIPM through ``casadi.conic`` instead.
"""

from __future__ import annotations

import ctypes
import platform
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError
from ocp.jit import JitOptions, compile_c_source, compiler_available

__all__ = [
    "RICCATI_FLAGS",
    "RiccatiQp",
    "RiccatiQpStatus",
    "StageQp",
    "load_riccati_library",
    "riccati_qp_available",
]

#: Compiler flags of the solver (the library is specific to this machine's CPU).
RICCATI_FLAGS: tuple[str, ...] = ("-O3", "-march=native")

_STATUS = {0: "converged", 1: "iteration limit", 2: "factorisation failed", 3: "non-finite",
           4: "sizes differ from the library's", 5: "predictor rejected (active set changed)"}
_LIB: dict[Path, ctypes.CDLL] = {}


class RiccatiQpStatus:
    """Return codes of ``rqp_solve``."""

    CONVERGED = 0
    ITERATION_LIMIT = 1
    FACTORISATION_FAILED = 2
    NON_FINITE = 3
    WRONG_SIZES = 4
    PREDICTOR_REJECTED = 5


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(("model name", "flags")):
                return line
    except OSError:
        pass
    return platform.processor() or platform.machine()


def riccati_qp_available(options: JitOptions | None = None) -> bool:
    """Whether the solver can be compiled here (a C compiler on ``PATH``)."""
    return compiler_available(options)


def load_riccati_library(
    options: JitOptions | None = None, sizes: tuple[int, int, int] | None = None
) -> ctypes.CDLL:
    """The compiled solver (compiled on first use, then loaded from the cache); with
    ``sizes = (nx, nu, ng)`` a library specialised to them (constant loop bounds: about
    twice as fast), which refuses other sizes (status 4).

    Raises:
        OcpDefinitionError: no compiler, or compilation failed.
    """
    base = options or JitOptions()
    fixed: tuple[str, ...] = ()
    if sizes is not None:
        fixed = tuple(f"-DRQP_{n}={v}" for n, v in zip(("NX", "NU", "NG"), sizes, strict=True))
    opts = JitOptions(base.cache_dir, base.compiler, RICCATI_FLAGS + fixed)
    source = resources.files("ocp.rhc").joinpath("riccati_qp.c").read_text()
    path = compile_c_source("arpo_riccati_qp", source, opts, key_material=_cpu_model())
    lib = _LIB.get(path)
    if lib is None:
        lib = ctypes.CDLL(str(path))
        lib.rqp_work_size.restype = ctypes.c_size_t
        lib.rqp_work_size.argtypes = [ctypes.c_int] * 4
        i, p, d = ctypes.c_int, ctypes.c_void_p, ctypes.c_double
        solve_args: list[Any] = [i] * 4 + [p] * 14 + [i, i, d] + [p] * 6
        predict_args: list[Any] = [i] * 4 + [p] * 9 + [d] + [p] * 6
        lib.rqp_solve.restype = ctypes.c_int
        lib.rqp_solve.argtypes = solve_args
        lib.rqp_predict.restype = ctypes.c_int
        lib.rqp_predict.argtypes = predict_args
        _LIB[path] = lib
    return lib


@dataclass(eq=False)
class StageQp:
    """The data of one QP, stage blocks row-major (C-contiguous ``float64`` arrays).

    Attributes:
        A: ``(N, nx, nx)``; B: ``(N, nx, nu)``; b: ``(N, nx)`` dynamics.
        H: ``(N, nz, nz)``; h: ``(N, nz)`` stage cost in ``z = [x; u]``.
        HN: ``(nx, nx)``; hN: ``(nx,)`` terminal cost.
        lbu, ubu: ``(N, nu)`` input bounds (``+-inf``: none).
        Cx: ``(N, ng, nx)``; Cu: ``(N, ng, nu)``; lg, ug: ``(N, ng)`` stage rows.
    """

    A: Arr
    B: Arr
    b: Arr
    H: Arr
    h: Arr
    HN: Arr
    hN: Arr
    lbu: Arr
    ubu: Arr
    Cx: Arr
    Cu: Arr
    lg: Arr
    ug: Arr

    def __post_init__(self) -> None:
        for name in ("A", "B", "b", "H", "h", "HN", "hN", "lbu", "ubu", "Cx", "Cu", "lg", "ug"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name), dtype=np.float64))

    def dims(self) -> tuple[int, int, int, int]:
        """``(N, nx, nu, ng)``."""
        N, nx, nu = self.B.shape
        return N, nx, nu, self.Cx.shape[1]


@dataclass(frozen=True)
class RiccatiSolution:
    """One solve: states ``x`` ``(N+1, nx)``, inputs ``u`` ``(N, nu)``, dynamics multipliers
    ``pi`` ``(N, nx)``, inequality multipliers (>= 0) ``lam_u_lower``, ``lam_u_upper``
    ``(N, nu)`` and ``lam_g_lower``, ``lam_g_upper`` ``(N, ng)``; the status code and text,
    the interior-point iterations, the max-norm residuals (stationarity, dynamics,
    inequalities), the final complementarity ``mu`` and the objective."""

    x: Arr
    u: Arr
    pi: Arr
    lam_u_lower: Arr
    lam_u_upper: Arr
    lam_g_lower: Arr
    lam_g_upper: Arr
    code: int
    status: str
    iterations: int
    residuals: tuple[float, float, float]
    mu: float
    objective: float

    @property
    def success(self) -> bool:
        """Converged, and every number finite."""
        return self.code == RiccatiQpStatus.CONVERGED


class RiccatiQp:
    """A solver for one problem size (the workspace keeps the last iterate).

    Args:
        N, nx, nu, ng: horizon, state, input and row counts per stage.
        max_iter, tol: iteration limit; tolerance on the max-norm of every residual and on
            the mean complementarity.
        options: compiler and cache (the flags are always :data:`RICCATI_FLAGS`).
    """

    def __init__(self, N: int, nx: int, nu: int, ng: int, max_iter: int = 50,
                 tol: float = 1e-8, options: JitOptions | None = None) -> None:
        if min(N, nx, nu) < 1 or ng < 0:
            raise OcpDefinitionError(
                f"RiccatiQp needs N, nx, nu >= 1 and ng >= 0, got N={N}, nx={nx}, nu={nu}, "
                f"ng={ng}"
            )
        self._lib = load_riccati_library(options, (nx, nu, ng))
        self.N, self.nx, self.nu, self.ng = N, nx, nu, ng
        self.max_iter, self.tol = int(max_iter), float(tol)
        nbytes = int(self._lib.rqp_work_size(N, nx, nu, ng))
        self._work = np.zeros(nbytes // 8 + 1)
        self._x = np.zeros((N + 1, nx))
        self._u = np.zeros((N, nu))
        self._pi = np.zeros((N, nx))
        self._lam = np.zeros((N, 2 * nu + 2 * ng))
        self._info = np.zeros(6)
        self._has_iterate = False
        self._factorised = False

    def solve(self, qp: StageQp, x0: Arr, warm: bool | int = False) -> RiccatiSolution:
        """Solve ``qp`` from the initial state ``x0``. ``warm`` (ignored before the first
        solve): ``True`` or 1 starts from the last iterate; 2 (the next sample's QP of a
        receding horizon) starts the primal step at zero with the last multipliers shifted
        by one stage; 3 likewise without the shift; ``False``/0 starts cold. A warm solve
        that does not converge is repeated cold (``iterations`` counts both).

        Raises:
            OcpDefinitionError: the data's shapes do not match the solver's sizes.
        """
        if qp.dims() != (self.N, self.nx, self.nu, self.ng):
            raise OcpDefinitionError(
                f"QP of sizes (N, nx, nu, ng) = {qp.dims()} given to a solver built for "
                f"{(self.N, self.nx, self.nu, self.ng)}"
            )
        x0c = np.ascontiguousarray(x0, dtype=np.float64).reshape(-1)
        if x0c.size != self.nx:
            raise OcpDefinitionError(f"x0 has {x0c.size} entries, the QP has nx = {self.nx}")
        ptr = [a.ctypes.data for a in (qp.A, qp.B, qp.b, qp.H, qp.h, qp.HN, qp.hN, qp.lbu,
                                       qp.ubu, qp.Cx, qp.Cu, qp.lg, qp.ug, x0c)]  # fmt: skip
        mode = int(warm) if self._has_iterate else 0
        code = int(self._lib.rqp_solve(self.N, self.nx, self.nu, self.ng, *ptr, mode,
                                       self.max_iter, self.tol, *self._outputs()))  # fmt: skip
        iterations = int(self._info[0])
        if code != RiccatiQpStatus.CONVERGED and mode != 0:
            # a warm start far from the central path can stall the interior point (seen
            # after a change of the docking phase): start again cold
            code = int(self._lib.rqp_solve(self.N, self.nx, self.nu, self.ng, *ptr, 0,
                                           self.max_iter, self.tol, *self._outputs()))  # fmt: skip
            iterations += int(self._info[0])
            self._info[0] = iterations
        self._has_iterate = code in (RiccatiQpStatus.CONVERGED, RiccatiQpStatus.ITERATION_LIMIT)
        self._factorised = code == RiccatiQpStatus.CONVERGED
        return self._solution(code)

    def predict(self, qp: StageQp, dx0: Arr) -> RiccatiSolution | None:
        """The solution of the last solved QP (``qp``, the same data) with its initial state
        moved by ``dx0``, by the tangential predictor from the factorisation at its
        solution (one forward pass), or ``None`` when the active set changes (the predicted
        point leaves the feasible region or breaks complementarity beyond the tolerance):
        then call :meth:`solve` with ``warm=True``. An accepted prediction is the moved
        QP's solution to the solver's tolerance and becomes the stored iterate.

        Raises:
            OcpDefinitionError: no converged solve to predict from, or wrong sizes.
        """
        if not self._factorised:
            raise OcpDefinitionError("RiccatiQp.predict needs a converged solve() first")
        d = np.ascontiguousarray(dx0, dtype=np.float64).reshape(-1)
        if d.size != self.nx:
            raise OcpDefinitionError(f"dx0 has {d.size} entries, the QP has nx = {self.nx}")
        ptr = [a.ctypes.data for a in (qp.A, qp.B, qp.H, qp.h, qp.HN, qp.hN, qp.Cx, qp.Cu, d)]
        code = int(self._lib.rqp_predict(self.N, self.nx, self.nu, self.ng, *ptr, self.tol,
                                         *self._outputs()))  # fmt: skip
        if code != RiccatiQpStatus.CONVERGED:
            return None
        return self._solution(code)

    def _outputs(self) -> list[int]:
        return [a.ctypes.data for a in (self._work, self._x, self._u, self._pi, self._lam,
                                        self._info)]  # fmt: skip

    def _solution(self, code: int) -> RiccatiSolution:
        nu, ng = self.nu, self.ng
        lam: NDArray[np.float64] = self._lam
        info = self._info
        return RiccatiSolution(
            x=self._x.copy(), u=self._u.copy(), pi=self._pi.copy(),
            lam_u_lower=lam[:, :nu].copy(), lam_u_upper=lam[:, nu : 2 * nu].copy(),
            lam_g_lower=lam[:, 2 * nu : 2 * nu + ng].copy(),
            lam_g_upper=lam[:, 2 * nu + ng :].copy(),
            code=code, status=_STATUS.get(code, f"code {code}"), iterations=int(info[0]),
            residuals=(float(info[1]), float(info[2]), float(info[3])), mu=float(info[4]),
            objective=float(info[5]),
        )  # fmt: skip
