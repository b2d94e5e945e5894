"""Fixed-step explicit Runge–Kutta maps and CVODES truth propagation.

Every integrator built here is a ``casadi.Function`` with the *same* named inputs and
outputs as ``casadi.integrator`` (CasADi 3.8)::

    inputs : x0, z0, p, u, adj_xf, adj_zf, adj_qf      [+ tf, see below]
    outputs: xf, zf, qf, adj_x0, adj_z0, adj_p, adj_u

so ``F(x0=..., p=..., u=...)["xf"]`` works identically whether ``F`` is a fixed-step RK map
(:func:`rk_integrator`, symbolic, usable inside an NLP with SX or MX arguments) or CVODES
(:func:`cvodes_integrator`, adaptive, MX only). There are no algebraic states and no
quadratures: ``z0``/``zf``/``qf`` are empty and the ``adj_*`` slots are 0x0 placeholders
(exactly what ``casadi.integrator`` reports when no adjoint directions are requested).

The model is the project's ODE contract (``equations.md`` §0): a ``casadi.Function``
``ode(x, u, p) -> xdot`` with input names exactly ``x, u, p`` and output ``xdot`` (``u`` or
``p`` may have size 0). The control ``u`` and parameter ``p`` are held constant over the
integration interval (zero-order hold).

Free final time. Pass ``tf=None``: the Function gets one more input, ``tf`` (scalar, s),
the duration of the interval, appended after ``adj_qf``. For the RK map the step is
``h = tf / n_steps``; for CVODES the ODE is integrated in normalised time
``tau in [0, 1]`` as ``dx/dtau = tf * f(x, u, p)``, which is the same time scaling an OCP
with free horizon ``T`` would do by hand (``x' = T f`` on ``[0, 1]``). With a fixed ``tf``
there is no ``tf`` input.

References: J. C. Butcher, *Numerical Methods for Ordinary Differential Equations*,
3rd ed., Wiley 2016 (tableaux, order conditions, sec. 23/32); E. Hairer, S. P. Nørsett,
G. Wanner, *Solving ODEs I*, Springer 1993, sec. II.1 (Table 1.1-1.2: Kutta's RK3, RK4
and the 3/8 rule); A. C. Hindmarsh et al., "SUNDIALS", ACM TOMS 31 (2005) (CVODES).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.errors import DimensionError, ModelParameterError, SolverError, StateError
from dynamics.hints import ParseableEnum
from dynamics.validation import as_vector, check_positive

__all__ = [
    "INTEGRATOR_INPUTS",
    "INTEGRATOR_OUTPUTS",
    "ButcherTableau",
    "OdeShape",
    "RKMethod",
    "check_ode",
    "cvodes_integrator",
    "explicit_rk_step",
    "integrator_function",
    "one_step_function",
    "propagate",
    "rk_integrator",
]

#: Input names of ``casadi.integrator`` in CasADi 3.8, in order.
INTEGRATOR_INPUTS: tuple[str, ...] = ("x0", "z0", "p", "u", "adj_xf", "adj_zf", "adj_qf")
#: Output names of ``casadi.integrator`` in CasADi 3.8, in order.
INTEGRATOR_OUTPUTS: tuple[str, ...] = ("xf", "zf", "qf", "adj_x0", "adj_z0", "adj_p", "adj_u")


# --------------------------------------------------------------------------- tableaux


@dataclass(frozen=True)
class ButcherTableau:
    """Coefficients of an explicit Runge–Kutta method (Butcher 2016, sec. 23).

    Stage ``i`` evaluates ``k_i = f(x + h * sum_j a[i][j] k_j)`` at time ``t + c[i] h``;
    the step is ``x + h * sum_i b[i] k_i``.
    """

    name: str
    """Human-readable name, e.g. ``"classic RK4"``."""
    a: tuple[tuple[float, ...], ...]
    """``s x s`` stage matrix, strictly lower triangular (explicit method)."""
    b: tuple[float, ...]
    """Weights, length ``s``, summing to 1."""
    c: tuple[float, ...]
    """Nodes, length ``s``, ``c[i] = sum_j a[i][j]`` (row-sum condition)."""
    order: int
    """Classical order of convergence ``p`` (global error ``O(h^p)``)."""

    def __post_init__(self) -> None:
        s = len(self.b)
        if s == 0 or len(self.c) != s or len(self.a) != s or any(len(r) != s for r in self.a):
            raise DimensionError(
                f"Butcher tableau {self.name!r}: a must be {s}x{s} and c of length {s} "
                f"(len(b) = {s}), got a with rows {[len(r) for r in self.a]}, len(c) = "
                f"{len(self.c)}"
            )
        for i, row in enumerate(self.a):
            if any(row[j] != 0.0 for j in range(i, s)):
                raise ModelParameterError(
                    f"Butcher tableau {self.name!r}: a[{i}] = {row} has entries on or above "
                    "the diagonal; only explicit methods (strictly lower triangular a) are "
                    "supported"
                )
            if abs(sum(row) - self.c[i]) > 1e-14:
                raise ModelParameterError(
                    f"Butcher tableau {self.name!r}: c[{i}] = {self.c[i]} but sum(a[{i}]) = "
                    f"{sum(row)}; the row-sum condition c_i = sum_j a_ij must hold"
                )
        if abs(sum(self.b) - 1.0) > 1e-14:
            raise ModelParameterError(
                f"Butcher tableau {self.name!r}: sum(b) = {sum(self.b)} must be 1 (consistency)"
            )
        if self.order < 1:
            raise ModelParameterError(f"Butcher tableau {self.name!r}: order must be >= 1")

    @property
    def stages(self) -> int:
        """Number of stages ``s``."""
        return len(self.b)


_THIRD = 1.0 / 3.0
_SIXTH = 1.0 / 6.0

_TABLEAUX: dict[str, ButcherTableau] = {
    "euler": ButcherTableau("explicit Euler", ((0.0,),), (1.0,), (0.0,), 1),
    "midpoint": ButcherTableau(
        "explicit midpoint (RK2)", ((0.0, 0.0), (0.5, 0.0)), (0.0, 1.0), (0.0, 0.5), 2
    ),
    "heun": ButcherTableau(
        "Heun (explicit trapezoid)", ((0.0, 0.0), (1.0, 0.0)), (0.5, 0.5), (0.0, 1.0), 2
    ),
    "rk3": ButcherTableau(
        "Kutta's third-order method",
        ((0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (-1.0, 2.0, 0.0)),
        (_SIXTH, 2.0 * _THIRD, _SIXTH),
        (0.0, 0.5, 1.0),
        3,
    ),
    "rk4": ButcherTableau(
        "classic RK4",
        ((0.0, 0.0, 0.0, 0.0), (0.5, 0.0, 0.0, 0.0), (0.0, 0.5, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0)),
        (_SIXTH, _THIRD, _THIRD, _SIXTH),
        (0.0, 0.5, 0.5, 1.0),
        4,
    ),
    "rk38": ButcherTableau(
        "Kutta's 3/8 rule",
        (
            (0.0, 0.0, 0.0, 0.0),
            (_THIRD, 0.0, 0.0, 0.0),
            (-_THIRD, 1.0, 0.0, 0.0),
            (1.0, -1.0, 1.0, 0.0),
        ),
        (0.125, 0.375, 0.375, 0.125),
        (0.0, _THIRD, 2.0 * _THIRD, 1.0),
        4,
    ),
}

_ALIASES = {"rk2": "midpoint", "rk1": "euler", "kutta3": "rk3", "rk3/8": "rk38", "3/8": "rk38"}


class RKMethod(
    str, ParseableEnum, error=ModelParameterError, label="method",
    invalid="unknown Runge-Kutta method {value!r}", aliases=_ALIASES,
):
    """Explicit Runge–Kutta methods available by name (Hairer et al. 1993, sec. II.1).

    ``RKMethod.parse`` accepts a member, a member value (any case) or the aliases ``rk2``
    (midpoint), ``rk1`` (Euler), ``kutta3`` (RK3) and ``3/8`` / ``rk3/8`` (RK38).
    """

    EULER = "euler"
    MIDPOINT = "midpoint"
    HEUN = "heun"
    RK3 = "rk3"
    RK4 = "rk4"
    RK38 = "rk38"

    @property
    def tableau(self) -> ButcherTableau:
        """The method's Butcher tableau."""
        return _TABLEAUX[self.value]


# --------------------------------------------------------------------------- ODE contract


class OdeShape(NamedTuple):
    """Sizes of the ODE contract ``ode(x, u, p) -> xdot``."""

    nx: int
    nu: int
    np: int


def check_ode(ode: Any, name: str = "ode") -> OdeShape:
    """Validate the ODE contract of ``equations.md`` §0 and return its sizes.

    ``ode`` must be a ``casadi.Function`` with inputs named exactly ``x, u, p`` and a single
    output ``xdot``, all column vectors, ``xdot`` of the size of ``x``.
    """
    if not isinstance(ode, ca.Function):
        raise ModelParameterError(
            f"{name} must be a casadi.Function ode(x, u, p) -> xdot, got {type(ode).__name__}"
        )
    if list(ode.name_in()) != ["x", "u", "p"] or list(ode.name_out()) != ["xdot"]:
        raise ModelParameterError(
            f"{name} has inputs {ode.name_in()} and outputs {ode.name_out()}; the ODE contract "
            "is ode(x, u, p) -> xdot with those exact names (u or p may have size 0); build "
            "it as casadi.Function(name, [x, u, p], [xdot], ['x', 'u', 'p'], ['xdot'])"
        )
    for i, arg in enumerate(("x", "u", "p")):
        if ode.size2_in(i) != 1 and ode.numel_in(i) != 0:
            raise DimensionError(
                f"{name}: input {arg!r} must be a column vector, got shape {ode.size_in(i)}"
            )
    nx = ode.numel_in(0)
    if ode.size2_out(0) != 1 or ode.numel_out(0) != nx or nx == 0:
        raise DimensionError(
            f"{name}: output 'xdot' has shape {ode.size_out(0)} but input 'x' has {nx} "
            "entries; xdot must be a column vector of the size of x (and x non-empty)"
        )
    return OdeShape(nx, ode.numel_in(1), ode.numel_in(2))


def _check_steps(n_steps: int) -> int:
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
        raise ModelParameterError(f"n_steps = {n_steps!r} must be an integer >= 1")
    return int(n_steps)


def _check_tf(tf: Any) -> float | None:
    if tf is None:
        return None
    if isinstance(tf, (ca.SX, ca.MX)):
        raise ModelParameterError(
            "tf must be a number (s) or None; for a symbolic (free) horizon pass tf=None and "
            "feed the duration through the Function's 'tf' input"
        )
    return check_positive(tf, "tf", "s")


def _sym_type(ode: ca.Function) -> Any:
    return ca.SX if ode.is_a("SXFunction") else ca.MX


def integrator_function(
    name: str,
    sym: Any,
    x0: Any,
    p: Any,
    u: Any,
    xf: Any,
    tf: Any | None = None,
) -> ca.Function:
    """Wrap a symbolic map ``(x0, p, u[, tf]) -> xf`` in the ``casadi.integrator`` signature.

    ``sym`` is ``casadi.SX`` or ``casadi.MX`` (the type of the symbols); ``x0``, ``p``,
    ``u`` (and ``tf`` if not None) must be purely symbolic column vectors of that type.
    Shared by every fixed-step integrator of the toolkit so that they all swap with
    ``casadi.integrator``.
    """
    ins = [
        x0,
        sym.sym("z0", 0, 1),
        p,
        u,
        sym.sym("adj_xf", 0, 0),
        sym.sym("adj_zf", 0, 0),
        sym.sym("adj_qf", 0, 0),
    ]
    names_in = list(INTEGRATOR_INPUTS)
    if tf is not None:
        ins.append(tf)
        names_in.append("tf")
    outs = [xf, sym(0, 1), sym(0, 1), sym(0, 0), sym(0, 0), sym(0, 0), sym(0, 0)]
    return ca.Function(name, ins, outs, names_in, list(INTEGRATOR_OUTPUTS))


def one_step_function(
    name: str, sym: Any, shape: OdeShape, step: Callable[[Any, Any, Any, Any], Any]
) -> ca.Function:
    """``casadi.Function`` ``(x, u, p, h) -> x_next`` of a one-step map ``step(x, u, p, h)``.

    Multi-step integrators call it ``n_steps`` times, so the (Python-level) graph of one step
    is built once: for SX the calls are inlined, for MX they are call nodes.
    """
    x, u, p, h = (
        sym.sym("x", shape.nx),
        sym.sym("u", shape.nu),
        sym.sym("p", shape.np),
        sym.sym("h"),
    )
    return ca.Function(name, [x, u, p, h], [step(x, u, p, h)], ["x", "u", "p", "h"], ["x_next"])


# --------------------------------------------------------------------------- explicit RK


def explicit_rk_step(f: Callable[[Any], Any], x: Any, h: Any, tableau: ButcherTableau) -> Any:
    """One explicit Runge–Kutta step ``x + h sum_i b_i k_i`` (Butcher 2016, eq. 230a).

    ``f`` maps a state to its time derivative (autonomous; close over ``u`` and ``p``).
    Works on CasADi expressions (SX/MX/DM) and on NumPy arrays alike; ``h`` may be symbolic.
    Zero tableau entries are skipped, so the expression graph has no dead terms.
    """
    ks: list[Any] = []
    for i in range(tableau.stages):
        xi = x
        for j in range(i):
            if tableau.a[i][j] != 0.0:
                xi = xi + (h * tableau.a[i][j]) * ks[j]
        ks.append(f(xi))
    incr = 0
    for bi, k in zip(tableau.b, ks, strict=True):
        if bi != 0.0:
            incr = incr + bi * k
    return x + h * incr


def rk_integrator(
    name: str,
    ode: ca.Function,
    tf: float | None,
    n_steps: int = 1,
    method: RKMethod | str = RKMethod.RK4,
) -> ca.Function:
    """Fixed-step explicit RK map over one interval, with the ``casadi.integrator`` signature.

    Args:
        name: name of the returned Function.
        ode: ``ode(x, u, p) -> xdot`` (equations.md §0); ``u``, ``p`` held constant.
        tf: interval duration [s] (> 0), or ``None`` to add a scalar input ``tf`` [s]
            (free final time; see the module docstring).
        n_steps: number of equal RK steps ``h = tf / n_steps`` inside the interval.
        method: an :class:`RKMethod` or its name (``"rk4"``, ``"euler"``, ...).

    Returns:
        ``F(x0, z0, p, u, adj_xf, adj_zf, adj_qf[, tf]) -> (xf, zf, qf, adj_x0, adj_z0,
        adj_p, adj_u)``; only ``xf`` is meaningful. Built from SX when ``ode`` is an SX
        Function (then callable with SX or MX), from MX otherwise.
    """
    shape = check_ode(ode)
    steps = _check_steps(n_steps)
    tableau = RKMethod.parse(method).tableau
    tf_val = _check_tf(tf)
    sym = _sym_type(ode)
    x0 = sym.sym("x0", shape.nx)
    p = sym.sym("p", shape.np)
    u = sym.sym("u", shape.nu)
    tf_sym = sym.sym("tf") if tf_val is None else None
    duration: Any = tf_sym if tf_val is None else tf_val
    h = duration / steps

    step = one_step_function(
        f"{name}_step",
        sym,
        shape,
        lambda x, uu, pp, hh: explicit_rk_step(lambda y: ode(y, uu, pp), x, hh, tableau),
    )
    x = x0
    for _ in range(steps):
        x = step(x, u, p, h)
    return integrator_function(name, sym, x0, p, u, x, tf_sym)


# --------------------------------------------------------------------------- CVODES

_RESERVED_OPTS = ("t0", "tf", "grid", "output_t0", "abstol", "reltol")


def _check_grid(grid: ArrayLike, name: str = "t_grid") -> NDArray[np.float64]:
    t = np.asarray(grid, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise DimensionError(
            f"{name}: expected a 1-D array of at least 2 times [s], got shape {t.shape}"
        )
    if not np.all(np.isfinite(t)):
        raise StateError(f"{name} contains NaN or inf")
    if np.any(np.diff(t) <= 0.0):
        k = int(np.argmax(np.diff(t) <= 0.0))
        raise ModelParameterError(
            f"{name} must be strictly increasing; t[{k}] = {t[k]!r} >= t[{k + 1}] = {t[k + 1]!r}"
        )
    return t


def cvodes_integrator(
    name: str,
    ode: ca.Function,
    tf: float | Sequence[float] | NDArray[np.float64] | None,
    abstol: float = 1e-10,
    reltol: float = 1e-10,
    **opts: Any,
) -> ca.Function:
    """CVODES (BDF/Adams, adaptive) integrator with the ``casadi.integrator`` signature.

    Args:
        name: name of the returned Function.
        ode: ``ode(x, u, p) -> xdot`` (equations.md §0).
        tf: one of
            * a number: the interval duration [s]; ``xf`` is the state at ``t = tf``;
            * a grid ``[t0, t1, ..., tN]`` [s], strictly increasing, ``N >= 1``: ``xf`` is
              ``nx x N`` (states at ``t1..tN``) and ``u`` is ``nu x N``, column ``k`` held
              on ``[t_k, t_{k+1}]`` (sample-and-hold);
            * ``None``: free duration, an extra scalar input ``tf`` [s] is appended after
              ``adj_qf`` and the ODE is integrated in normalised time ``tau in [0, 1]``.
        abstol, reltol: CVODES absolute / relative tolerances (> 0).
        **opts: further ``casadi.integrator`` options (e.g. ``max_num_steps``); unknown
            options are rejected.

    Returns:
        A ``casadi.Function`` (callable numerically and with MX, not with SX).
    """
    shape = check_ode(ode)
    abstol = check_positive(abstol, "abstol")
    reltol = check_positive(reltol, "reltol")
    bad = [k for k in opts if k in _RESERVED_OPTS]
    if bad:
        raise ModelParameterError(
            f"option(s) {bad} are set by cvodes_integrator itself; give the horizon through "
            "tf and the tolerances through abstol/reltol"
        )
    all_opts = {"abstol": abstol, "reltol": reltol, **opts}
    sym = _sym_type(ode)
    x = sym.sym("x", shape.nx)
    u = sym.sym("u", shape.nu)
    p = sym.sym("p", shape.np)

    def build(dae: dict[str, Any], t0: float, tout: float | list[float]) -> ca.Function:
        try:
            return ca.integrator(name, "cvodes", dae, t0, tout, all_opts)
        except RuntimeError as exc:
            raise ModelParameterError(
                f"casadi.integrator('cvodes') rejected the options {sorted(all_opts)}: {exc}"
            ) from exc

    if tf is None:
        T = sym.sym("T")
        dae = {"x": x, "u": u, "p": ca.vertcat(p, T), "ode": T * ode(x, u, p)}
        inner = build(dae, 0.0, 1.0)
        mx = ca.MX
        x0 = mx.sym("x0", shape.nx)
        pm = mx.sym("p", shape.np)
        um = mx.sym("u", shape.nu)
        tf_m = mx.sym("tf")
        xf = inner(x0=x0, p=ca.vertcat(pm, tf_m), u=um)["xf"]
        return integrator_function(name, mx, x0, pm, um, xf, tf_m)

    dae = {"x": x, "u": u, "p": p, "ode": ode(x, u, p)}
    if np.ndim(tf) == 0:
        return build(dae, 0.0, check_positive(float(tf), "tf", "s"))  # type: ignore[arg-type]
    grid = _check_grid(tf, "tf (time grid)")
    return build(dae, float(grid[0]), [float(t) for t in grid[1:]])


# --------------------------------------------------------------------------- propagation

ControlLaw = Callable[[float, NDArray[np.float64]], ArrayLike]


def propagate(
    ode: ca.Function,
    x0: ArrayLike,
    t_grid: ArrayLike,
    u: ArrayLike | ControlLaw | None = None,
    p: ArrayLike | None = None,
    abstol: float = 1e-10,
    reltol: float = 1e-10,
    **opts: Any,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Truth propagation with CVODES and sample-and-hold controls.

    Args:
        ode: ``ode(x, u, p) -> xdot`` (equations.md §0).
        x0: initial state at ``t_grid[0]``, ``nx`` entries.
        t_grid: strictly increasing times ``t_0 < ... < t_N`` [s], ``N >= 1``.
        u: control held constant on each ``[t_k, t_{k+1})``: ``None`` (zero control), a
            constant vector (``nu``), an ``(N, nu)`` array (row ``k`` on interval ``k``), or a
            callable ``u(t_k, x_k) -> (nu,)`` evaluated at the start of each interval with
            the propagated state (feedback, sample-and-hold).
        p: model parameters (``np`` entries); may be omitted only when ``np == 0``.
        abstol, reltol: CVODES tolerances (> 0).
        **opts: further CVODES options passed to :func:`cvodes_integrator`, e.g.
            ``linear_multistep_method="adams"`` (drifts less than BDF on conservative
            rigid-body problems at tight tolerances).

    Returns:
        ``(t, X)``: a copy of ``t_grid`` (``N + 1``) and the states ``X`` of shape
        ``(N + 1, nx)`` with ``X[0] = x0``.

    Raises:
        DimensionError: wrong sizes of ``x0``, ``u``, ``p`` or of ``u(t, x)``'s result.
        SolverError: CVODES failed on an interval (the message gives the interval).
    """
    shape = check_ode(ode)
    t = _check_grid(t_grid)
    n_int = t.size - 1
    x0v = as_vector(x0, shape.nx, "x0")
    if p is None:
        if shape.np:
            raise DimensionError(f"p: the model has {shape.np} parameters; pass p")
        pv = np.zeros(0)
    else:
        pv = as_vector(p, shape.np, "p")

    if callable(u):

        def control(k: int, xk: NDArray[np.float64]) -> NDArray[np.float64]:
            return as_vector(u(float(t[k]), xk.copy()), shape.nu, f"u(t={t[k]:g}, x)")

    else:
        if u is None:
            U = np.zeros((n_int, shape.nu))
        else:
            arr = np.asarray(u, dtype=float)
            if arr.ndim <= 1:
                U = np.tile(as_vector(arr, shape.nu, "u"), (n_int, 1))
            elif arr.shape == (n_int, shape.nu):
                U = arr
            else:
                raise DimensionError(
                    f"u: expected a vector of {shape.nu} controls or an array of shape "
                    f"({n_int}, {shape.nu}) (one row per interval), got shape {arr.shape}"
                )
            if not np.all(np.isfinite(U)):
                raise StateError("u contains NaN or inf")

        if n_int == 1 or np.all(U == U[0]):
            # Constant control: one continuous CVODES run with output at the grid points
            # (no restarts, so no accumulated restart error on long conservative runs).
            G = cvodes_integrator("propagate", ode, t, abstol, reltol, **opts)
            try:
                xf = G(x0=x0v, p=pv, u=np.tile(U[0][:, None], (1, n_int)))["xf"]
            except RuntimeError as exc:
                raise SolverError(
                    f"CVODES failed propagating over [{t[0]:g}, {t[-1]:g}] s: {exc}"
                ) from exc
            X = np.vstack([x0v, np.asarray(xf, dtype=float).reshape(shape.nx, n_int).T])
            return t.copy(), X

        def control(k: int, xk: NDArray[np.float64]) -> NDArray[np.float64]:
            del xk
            return U[k]

    # Switching controls: one CVODES call per interval (restarted at every switch), not one
    # call with several output times, which is unreliable at tight tolerances when u jumps
    # (casadi/casadi#3189); the restart is what sample-and-hold means physically.
    F = cvodes_integrator("propagate_step", ode, None, abstol, reltol, **opts)
    X = np.empty((t.size, shape.nx))
    X[0] = x0v
    for k in range(n_int):
        uk = control(k, X[k])
        try:
            xf = F(x0=X[k], p=pv, u=uk, tf=t[k + 1] - t[k])["xf"]
        except RuntimeError as exc:
            raise SolverError(
                f"CVODES failed on [{t[k]:g}, {t[k + 1]:g}] s from x = {X[k]}: {exc}"
            ) from exc
        X[k + 1] = np.asarray(xf, dtype=float).reshape(-1)
    return t.copy(), X
