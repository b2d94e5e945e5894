"""Declaration of a continuous-time optimal control problem, independent of transcription.

Declare, transcribe, solve are separate steps (rockit's separation)::

    prob = OptimalControlProblem(cw.ode(), state_names=("x", "y", "z", "vx", "vy", "vz"))
    prob.set_horizon(3000.0)                                # fixed T [s]
    xf = prob.parameter("x_target", 6)                      # value given at solve time
    prob.set_initial_state([1000.0, 0, 0, 0, 0, 0])
    prob.add_terminal_constraint("rendezvous", prob.x - xf, 0.0, 0.0)
    prob.add_lagrange_term("energy", ca.sumsqr(prob.u))     # J = int u^T u dt
    nlp = MultipleShooting(N=40).transcribe(prob)            # one parametric SX NLP
    res = nlp.solve(parameters={"x_target": np.zeros(6)})

Expressions are CasADi ``SX`` built from the problem's symbols: :attr:`x` (state),
:attr:`u` (the ODE's control), :attr:`aux` (auxiliary controls: slacks that enter costs and
constraints but not the ODE), :attr:`t` (time since the start of the horizon [s]),
:attr:`T` (horizon length [s]) and the parameter symbols returned by :meth:`parameter`.
A ``casadi.Function`` is accepted wherever an expression is, and is called with its inputs
matched by name among ``x``, ``u``, ``aux``, ``t``, ``T`` and ``p`` (``p`` = all parameters
stacked in declaration order, :attr:`p`).

The ODE follows the project contract ``ode(x, u, p) -> xdot`` (named inputs ``x``, ``u``,
``p``, output ``xdot``; ``u``/``p`` may be empty). Its ``p`` is fed by
:meth:`set_ode_parameter`. Units are SI throughout.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ocp.errors import OcpDefinitionError

Expr = ca.SX | ca.Function | float | int | Sequence[float] | NDArray[np.float64]

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
#: Names reserved for built-in constraint groups and function inputs.
RESERVED_NAMES = frozenset(
    {
        "dynamics", "collocation", "initial_state", "state_bounds", "control_bounds",
        "aux_bounds", "horizon_bounds", "horizon_continuity", "x", "u", "aux", "t", "T", "p",
        "x_guess", "u_guess", "aux_guess", "T_guess", "states", "controls", "cost",
    }
)  # fmt: skip


class CostKind(Enum):
    """How an objective term is evaluated."""

    LAGRANGE = "lagrange"  #: running cost, integrated over [0, T]
    MAYER = "mayer"  #: terminal cost at t = T
    TIME = "time"  #: the horizon length T itself (minimum time)


class ConstraintKind(Enum):
    """Where a constraint group is enforced."""

    PATH = "path"  #: at every node of the grid (the final node too if it has no u/aux)
    TERMINAL = "terminal"  #: at t = T only


@dataclass(frozen=True)
class Parameter:
    """A named NLP parameter, given a value at each solve without rebuilding.

    Attributes:
        name: identifier, used as the key of ``parameters=`` and as a ``to_function`` input.
        size: number of scalar entries per node.
        per_node: ``True`` for a time-varying parameter with one value per grid node
            (a reference trajectory: value array of shape ``(N + 1, size)``, one row per
            node); ``False`` for
            a single value over the horizon.
        symbol: the ``SX`` symbol to use in expressions.
        default: value used when a solve does not give one (``None``: must be given).
    """

    name: str
    size: int
    per_node: bool
    symbol: ca.SX
    default: NDArray[np.float64] | None


@dataclass(frozen=True)
class ConstraintGroup:
    """A named block of constraints ``lb <= expr <= ub`` (violations reported by name).

    Attributes:
        name: identifier shown in results and failure messages.
        kind: path or terminal.
        expr: ``SX`` column expression in the problem's symbols.
        lb, ub: numeric bounds of the same length (``-inf``/``inf`` for one-sided).
        scale: the NLP sees ``expr / scale``; choose the expression's typical magnitude.
    """

    name: str
    kind: ConstraintKind
    expr: ca.SX
    lb: NDArray[np.float64]
    ub: NDArray[np.float64]
    scale: NDArray[np.float64]


@dataclass(frozen=True)
class CostTerm:
    """A named objective term; the objective is the sum of ``weight * term``.

    Attributes:
        name: identifier shown in the result's cost breakdown.
        kind: Lagrange (integrated), Mayer (terminal) or minimum time.
        expr: ``SX`` scalar (the integrand for Lagrange terms; ``T`` for minimum time).
        weight: multiplies the term.
        residual: for a least-squares term, the residual column ``r`` with ``expr =
            |r|^2 / 2`` (Gauss-Newton solvers use ``r``; the others use ``expr``); ``None``
            otherwise.
    """

    name: str
    kind: CostKind
    expr: ca.SX
    weight: float
    residual: ca.SX | None = None


@dataclass(frozen=True)
class SoftConstraint:
    """A path constraint made soft by :meth:`OptimalControlProblem.add_soft_path_constraint`.

    Attributes:
        name: the constraint group's name (its rows carry the slack).
        slack: the slack symbols (auxiliary controls ``<name>_slack``, >= 0), one per row.
    """

    name: str
    slack: ca.SX


@dataclass(frozen=True)
class FixedHorizon:
    """Fixed horizon length ``T`` [s]."""

    T: float


@dataclass(frozen=True)
class FreeHorizon:
    """Free horizon length, optimised within ``[lb, ub]`` [s]; ``guess`` starts the solver."""

    lb: float
    ub: float
    guess: float


@dataclass(frozen=True)
class Scaling:
    """Nominal magnitudes: the NLP works with ``x / states``, ``u / controls`` etc.

    Good scaling (every scaled variable of order one) is what makes IPOPT converge fast and
    to tight tolerances on problems such as CW rendezvous, where positions are 1e3 m,
    velocities 1 m/s and accelerations 1e-3 m/s^2.
    """

    states: NDArray[np.float64]
    controls: NDArray[np.float64]
    aux: NDArray[np.float64]
    time: float
    cost: float


def _check_name(name: str, taken: set[str]) -> str:
    if not isinstance(name, str) or not _NAME.match(name):
        raise OcpDefinitionError(
            f"name {name!r} is invalid: use an identifier (letters, digits, '_'), "
            "e.g. 'keep_out_zone'"
        )
    if name in RESERVED_NAMES:
        raise OcpDefinitionError(
            f"name {name!r} is reserved (built-in groups and inputs: "
            f"{sorted(RESERVED_NAMES)}); choose another"
        )
    if name in taken:
        raise OcpDefinitionError(f"name {name!r} is already used in this problem; names are unique")
    return name


def _as_bounds(value: Any, size: int, label: str, default: float) -> NDArray[np.float64]:
    if value is None:
        return np.full(size, default)
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 1 and size != 1:
        arr = np.full(size, float(arr[0]))
    if arr.size != size:
        raise OcpDefinitionError(
            f"{label}: expected {size} value(s) (or one scalar), got shape {np.shape(value)}"
        )
    if np.any(np.isnan(arr)):
        raise OcpDefinitionError(f"{label} contains NaN: {arr}")
    return arr


def _check_lb_ub(lb: NDArray[np.float64], ub: NDArray[np.float64], label: str) -> None:
    bad = np.nonzero(lb > ub)[0]
    if bad.size:
        raise OcpDefinitionError(
            f"{label}: lower bound exceeds upper bound at index {bad.tolist()} "
            f"(lb = {lb[bad]}, ub = {ub[bad]})"
        )


def _positive_vector(value: Any, size: int, label: str) -> NDArray[np.float64]:
    arr = _as_bounds(value, size, label, 1.0)
    if np.any(~np.isfinite(arr)) or np.any(arr <= 0.0):
        raise OcpDefinitionError(f"{label} must be finite and > 0, got {arr}")
    return arr


class OptimalControlProblem:
    """A continuous-time optimal control problem (declaration only; no NLP yet).

    Args:
        ode: ``casadi.Function`` ``ode(x, u, p) -> xdot`` (project ODE contract).
        state_names: one name per state component (default ``x0, x1, ...``).
        control_names: one name per control component (default ``u0, u1, ...``).
        name: used to name the generated CasADi functions.

    Raises:
        OcpDefinitionError: if ``ode`` does not follow the contract.
    """

    def __init__(
        self,
        ode: ca.Function,
        *,
        state_names: Sequence[str] | None = None,
        control_names: Sequence[str] | None = None,
        name: str = "ocp",
    ) -> None:
        if not isinstance(ode, ca.Function):
            raise OcpDefinitionError(
                f"ode must be a casadi.Function ode(x, u, p) -> xdot, got {type(ode).__name__}"
            )
        if ode.name_in() != ["x", "u", "p"] or ode.n_out() < 1 or ode.name_out()[0] != "xdot":
            raise OcpDefinitionError(
                f"ode must have inputs ('x', 'u', 'p') and first output 'xdot' (project ODE "
                f"contract), got inputs {ode.name_in()} and outputs {ode.name_out()}"
            )
        for i in range(3):
            if ode.size2_in(i) not in (0, 1) or (ode.size2_in(i) == 0 and ode.size1_in(i) > 0):
                raise OcpDefinitionError(
                    f"ode input '{ode.name_in(i)}' must be a column vector, got "
                    f"{ode.size_in(i)}"
                )
        self.ode = ode
        self.nx = int(ode.numel_in(0))
        self.nu = int(ode.numel_in(1))
        self.np_ode = int(ode.numel_in(2))
        if self.nx < 1 or ode.numel_out(0) != self.nx:
            raise OcpDefinitionError(
                f"ode: xdot must have the size of x (>= 1), got x {ode.size_in(0)} and xdot "
                f"{ode.size_out(0)}"
            )
        self.name = name
        self.state_names = self._names(state_names, self.nx, "x", "state_names")
        self.control_names = self._names(control_names, self.nu, "u", "control_names")
        self.x = ca.SX.sym("x", self.nx)
        self.u = ca.SX.sym("u", self.nu)
        self.t = ca.SX.sym("t")
        self.T = ca.SX.sym("T")
        self.aux = ca.SX(0, 1)
        self.aux_names: list[str] = []
        self.aux_groups: list[tuple[str, int]] = []
        self.aux_lb = np.zeros(0)
        self.aux_ub = np.zeros(0)
        self.parameters: list[Parameter] = []
        self.constraints: list[ConstraintGroup] = []
        self.costs: list[CostTerm] = []
        self.soft_constraints: list[SoftConstraint] = []
        self.horizon: FixedHorizon | FreeHorizon | None = None
        self.state_lb = np.full(self.nx, -np.inf)
        self.state_ub = np.full(self.nx, np.inf)
        self.control_lb = np.full(self.nu, -np.inf)
        self.control_ub = np.full(self.nu, np.inf)
        self.initial_state: ca.SX | None = None
        self.ode_parameter: ca.SX = ca.SX(0, 1) if self.np_ode == 0 else None  # type: ignore
        self._scaling_in: dict[str, Any] = {}
        self._names_taken: set[str] = set()

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _names(names: Sequence[str] | None, size: int, prefix: str, label: str) -> tuple[str, ...]:
        if names is None:
            return tuple(f"{prefix}{i}" for i in range(size))
        out = tuple(str(n) for n in names)
        if len(out) != size:
            raise OcpDefinitionError(f"{label}: expected {size} names, got {len(out)}: {out}")
        return out

    @property
    def p(self) -> ca.SX:
        """All parameter symbols stacked in declaration order (per-node: one node's value)."""
        if not self.parameters:
            return ca.SX(0, 1)
        return ca.vertcat(*[par.symbol for par in self.parameters])

    @property
    def n_aux(self) -> int:
        """Number of auxiliary controls."""
        return int(self.aux.numel())

    def _as_expr(self, value: Expr, label: str) -> ca.SX:
        """Turn an SX, a Function (called by input name) or a number into an SX column."""
        if isinstance(value, ca.Function):
            table = {"x": self.x, "u": self.u, "aux": self.aux, "t": self.t, "T": self.T,
                     "p": self.p}  # fmt: skip
            args = {}
            for nm in value.name_in():
                if nm not in table:
                    raise OcpDefinitionError(
                        f"{label}: Function input '{nm}' is not one of {sorted(table)}; name "
                        "its inputs after the problem symbols they take"
                    )
                if value.size_in(nm) != table[nm].shape:
                    raise OcpDefinitionError(
                        f"{label}: Function input '{nm}' has shape {value.size_in(nm)}, the "
                        f"problem's '{nm}' has shape {table[nm].shape}"
                    )
                args[nm] = table[nm]
            out = value.call(args)
            value = out[value.name_out(0)]
        if isinstance(value, ca.MX):
            raise OcpDefinitionError(
                f"{label}: got an MX expression; build expressions from the problem's SX "
                "symbols (prob.x, prob.u, ...) or pass a casadi.Function"
            )
        if isinstance(value, ca.SX):
            expr = value
        else:
            try:
                expr = ca.SX(ca.DM(np.asarray(value, dtype=float).reshape(-1, 1)))
            except (TypeError, ValueError, RuntimeError) as exc:
                raise OcpDefinitionError(
                    f"{label}: expected an SX expression, a casadi.Function or numbers, got "
                    f"{type(value).__name__}"
                ) from exc
        if expr.size2() != 1:
            if expr.size1() == 1:
                expr = expr.T
            else:
                raise OcpDefinitionError(f"{label}: expected a column vector, got {expr.shape}")
        return expr

    def _check_symbols(self, expr: ca.SX, allowed: dict[str, ca.SX], label: str) -> None:
        names = list(allowed)
        fn = ca.Function("check", [allowed[n] for n in names], [expr], names, ["out"],
                         {"allow_free": True})  # fmt: skip
        if fn.has_free():
            free = [str(s) for s in fn.free_sx()]
            allowed_text = ", ".join(names)
            raise OcpDefinitionError(
                f"{label} depends on symbol(s) {free} that it may not use here; allowed: "
                f"{allowed_text} and declared parameters"
                + (" (terminal terms are evaluated at t = T: use prob.x, not prob.u)"
                   if any(s.startswith(("u", "aux")) for s in free) else "")
            )  # fmt: skip

    def _path_symbols(self) -> dict[str, ca.SX]:
        return {"x": self.x, "u": self.u, "aux": self.aux, "t": self.t, "T": self.T,
                "p": self.p}  # fmt: skip

    def _terminal_symbols(self) -> dict[str, ca.SX]:
        return {"x": self.x, "T": self.T, "p": self.p}

    # ------------------------------------------------------------------ declarations
    def parameter(
        self, name: str, size: int = 1, *, per_node: bool = False, default: Any = None
    ) -> ca.SX:
        """Declare a parameter; returns its ``SX`` symbol (size ``size``) for expressions.

        A per-node parameter takes a value array of shape ``(N + 1, size)`` at solve time
        (its symbol stands for the value at the node being evaluated; on interval ``k`` the
        value of node ``k`` is used).
        """
        _check_name(name, self._names_taken)
        if not isinstance(size, (int, np.integer)) or size < 1:
            raise OcpDefinitionError(
                f"parameter '{name}': size must be an integer >= 1, got {size!r}"
            )
        dflt = None
        if default is not None:
            dflt = np.asarray(default, dtype=float)
            if not per_node:
                dflt = _as_bounds(dflt, int(size), f"parameter '{name}' default", 0.0)
        sym = ca.SX.sym(name, int(size))
        self.parameters.append(Parameter(name, int(size), bool(per_node), sym, dflt))
        self._names_taken.add(name)
        return sym

    def auxiliary_control(
        self, name: str, size: int = 1, *, lb: Any = None, ub: Any = None
    ) -> ca.SX:
        """Declare auxiliary controls (piecewise constant, not ODE inputs); returns the symbol.

        Typical use: slack variables of an L1 (fuel) cost, ``-s <= u <= s``, cost ``sum(s)``.
        The symbols are slices of :attr:`aux`.
        """
        _check_name(name, self._names_taken)
        if not isinstance(size, (int, np.integer)) or size < 1:
            raise OcpDefinitionError(f"auxiliary control '{name}': size must be >= 1, got {size!r}")
        lbv = _as_bounds(lb, int(size), f"auxiliary control '{name}' lb", -np.inf)
        ubv = _as_bounds(ub, int(size), f"auxiliary control '{name}' ub", np.inf)
        _check_lb_ub(lbv, ubv, f"auxiliary control '{name}'")
        sym = ca.SX.sym(name, int(size))
        self.aux = ca.vertcat(self.aux, sym)
        self.aux_groups.append((name, int(size)))
        self.aux_names.extend(f"{name}{i}" if size > 1 else name for i in range(int(size)))
        self.aux_lb = np.concatenate([self.aux_lb, lbv])
        self.aux_ub = np.concatenate([self.aux_ub, ubv])
        self._names_taken.add(name)
        return sym

    def set_horizon(self, T: float) -> None:
        """Fix the horizon length ``T`` [s] (> 0)."""
        Tv = float(T)
        if not np.isfinite(Tv) or Tv <= 0.0:
            raise OcpDefinitionError(
                f"horizon T = {T!r} s is invalid: it must be a finite number > 0"
            )
        self.horizon = FixedHorizon(Tv)

    def set_free_horizon(self, lb: float, ub: float, guess: float | None = None) -> None:
        """Optimise the horizon length within ``[lb, ub]`` [s], ``0 < lb <= ub``."""
        lo, hi = float(lb), float(ub)
        if not (np.isfinite(lo) and lo > 0.0 and np.isfinite(hi) and hi >= lo):
            raise OcpDefinitionError(
                f"free horizon bounds [{lb!r}, {ub!r}] s are invalid: need 0 < lb <= ub < inf"
            )
        g = 0.5 * (lo + hi) if guess is None else float(guess)
        if not lo <= g <= hi:
            raise OcpDefinitionError(f"horizon guess {guess!r} s is outside [{lo}, {hi}]")
        self.horizon = FreeHorizon(lo, hi, g)

    def set_state_bounds(self, lb: Any = None, ub: Any = None) -> None:
        """Box bounds on the state at every node (``None`` / ``+-inf``: unbounded)."""
        lbv = _as_bounds(lb, self.nx, "state lb", -np.inf)
        ubv = _as_bounds(ub, self.nx, "state ub", np.inf)
        _check_lb_ub(lbv, ubv, "state bounds")
        self.state_lb, self.state_ub = lbv, ubv

    def set_control_bounds(self, lb: Any = None, ub: Any = None) -> None:
        """Box bounds on the ODE control on every interval."""
        lbv = _as_bounds(lb, self.nu, "control lb", -np.inf)
        ubv = _as_bounds(ub, self.nu, "control ub", np.inf)
        _check_lb_ub(lbv, ubv, "control bounds")
        self.control_lb, self.control_ub = lbv, ubv

    def set_initial_state(self, value: Expr) -> None:
        """Constrain ``x(0)`` to ``value``: numbers, or an expression in the parameters.

        For NMPC, pass a parameter symbol (``prob.parameter('x0', nx)``) so each solve takes
        the measured state without rebuilding. Reported as the group ``'initial_state'``.
        """
        expr = self._as_expr(value, "initial state")
        if expr.numel() != self.nx:
            raise OcpDefinitionError(
                f"initial state: expected {self.nx} values, got {expr.numel()}"
            )
        self._check_symbols(expr, {"p": self.p}, "initial state")
        self.initial_state = expr

    def set_ode_parameter(self, value: Expr) -> None:
        """Give the ODE's ``p`` input: numbers or an expression in the parameters."""
        expr = self._as_expr(value, "ode parameter")
        if expr.numel() != self.np_ode:
            raise OcpDefinitionError(
                f"ode parameter: the ODE's p has {self.np_ode} entries, got {expr.numel()}"
            )
        self._check_symbols(expr, {"p": self.p}, "ode parameter")
        self.ode_parameter = expr

    def add_path_constraint(
        self, name: str, expr: Expr, lb: Any = None, ub: Any = None, *, scale: Any = 1.0
    ) -> None:
        """Add a named path constraint group ``lb <= expr(x, u, aux, t, T, p) <= ub``.

        Enforced at nodes ``0 .. N-1`` (with that interval's control), and at node ``N``
        too when ``expr`` does not depend on ``u``/``aux``.
        """
        self._add_constraint(name, expr, lb, ub, scale, ConstraintKind.PATH)

    def add_terminal_constraint(
        self, name: str, expr: Expr, lb: Any = None, ub: Any = None, *, scale: Any = 1.0
    ) -> None:
        """Add a named terminal constraint group ``lb <= expr(x(T), T, p) <= ub``."""
        self._add_constraint(name, expr, lb, ub, scale, ConstraintKind.TERMINAL)

    def _add_constraint(
        self, name: str, expr: Expr, lb: Any, ub: Any, scale: Any, kind: ConstraintKind
    ) -> None:
        _check_name(name, self._names_taken)
        e = self._as_expr(expr, f"constraint '{name}'")
        if e.numel() == 0:
            raise OcpDefinitionError(f"constraint '{name}' is empty")
        allowed = self._path_symbols() if kind is ConstraintKind.PATH else self._terminal_symbols()
        self._check_symbols(e, allowed, f"{kind.value} constraint '{name}'")
        n = int(e.numel())
        if lb is None and ub is None:
            raise OcpDefinitionError(
                f"constraint '{name}': give lb and/or ub (equal values for an equality)"
            )
        lbv = _as_bounds(lb, n, f"constraint '{name}' lb", -np.inf)
        ubv = _as_bounds(ub, n, f"constraint '{name}' ub", np.inf)
        _check_lb_ub(lbv, ubv, f"constraint '{name}'")
        sc = _positive_vector(scale, n, f"constraint '{name}' scale")
        self.constraints.append(ConstraintGroup(name, kind, e, lbv, ubv, sc))
        self._names_taken.add(name)

    def add_soft_path_constraint(
        self,
        name: str,
        expr: Expr,
        lb: Any = None,
        ub: Any = None,
        *,
        l1: Expr,
        l2: Expr = 0.0,
        scale: Any = 1.0,
    ) -> ca.SX:
        """Add a path constraint that may be violated at a price: one slack ``s >= 0`` per
        row (auxiliary controls ``<name>_slack``), the rows ``expr + s >= lb`` (or ``expr -
        s <= ub``: each row one-sided), and the cost ``int l1 sum(s) + l2 |s|^2 / 2 dt``
        (Lagrange terms ``<name>_l1`` and, for ``l2 != 0``, the least-squares term
        ``<name>_l2``).

        The exact penalty ``l1`` makes the constraint hold exactly whenever it can and
        ``l1`` exceeds its multiplier (Fletcher, *Practical Methods of Optimization*, 2nd ed.
        1987, sec. 14.3); ``l2`` keeps a Gauss-Newton Hessian positive definite in the
        slacks. ``l1`` and ``l2`` are numbers or expressions in global parameters (retuned
        per solve). Like every row with auxiliary controls, the one-shot transcriptions
        impose it at nodes ``0 .. N-1`` with each interval's slack (add a terminal constraint
        for node ``N``); receding-horizon stages (:mod:`ocp.rhc.declared`) impose a row free
        of ``u`` at the END node of each interval instead (nodes ``1 .. N``: ``x_0`` is
        measured).

        Returns:
            the slack symbols.

        Raises:
            OcpDefinitionError: a row with both bounds finite or none, or ``l1``/``l2`` not
                scalar or depending on anything but parameters.
        """
        _check_name(name, self._names_taken)
        e = self._as_expr(expr, f"soft constraint '{name}'")
        n = int(e.numel())
        lbv = _as_bounds(lb, n, f"soft constraint '{name}' lb", -np.inf)
        ubv = _as_bounds(ub, n, f"soft constraint '{name}' ub", np.inf)
        one_sided = np.isfinite(lbv) != np.isfinite(ubv)
        if n == 0 or not one_sided.all():
            raise OcpDefinitionError(
                f"soft constraint '{name}': every row needs exactly one finite bound (lb "
                f"{lbv}, ub {ubv}); declare the two sides of a range as two soft constraints"
            )
        prices = []
        for label, value in (("l1", l1), ("l2", l2)):
            v = self._as_expr(value, f"soft constraint '{name}' {label}")
            if v.numel() != 1:
                raise OcpDefinitionError(
                    f"soft constraint '{name}': {label} must be a scalar, got shape {v.shape}"
                )
            self._check_symbols(v, {"p": self.p}, f"soft constraint '{name}' {label}")
            prices.append(v)
        s = self.auxiliary_control(f"{name}_slack", n, lb=0.0)
        sign = ca.DM(np.where(np.isfinite(lbv), 1.0, -1.0))
        self._add_constraint(name, e + sign * s, lbv, ubv, scale, ConstraintKind.PATH)
        self.add_lagrange_term(f"{name}_l1", prices[0] * ca.sum1(s))
        if not (prices[1].is_constant() and float(prices[1]) == 0.0):
            self.add_least_squares_term(f"{name}_l2", ca.sqrt(prices[1]) * s)
        self.soft_constraints.append(SoftConstraint(name, s))
        return s

    def add_least_squares_term(self, name: str, residual: Expr, *, weight: float = 1.0) -> None:
        """Add ``weight * int_0^T |r(x, u, aux, t, T, p)|^2 / 2 dt`` to the objective, with
        its residual ``r`` kept for Gauss-Newton solvers (:class:`CostTerm`)."""
        r = self._residual(name, residual, weight, self._path_symbols(), "least-squares term")
        self.costs.append(CostTerm(name, CostKind.LAGRANGE, 0.5 * ca.sumsqr(r), float(weight),
                                   residual=r))  # fmt: skip
        self._names_taken.add(name)

    def add_least_squares_terminal_term(
        self, name: str, residual: Expr, *, weight: float = 1.0
    ) -> None:
        """Add ``weight * |r(x(T), T, p)|^2 / 2`` to the objective (residual kept)."""
        r = self._residual(name, residual, weight, self._terminal_symbols(),
                           "terminal least-squares term")  # fmt: skip
        self.costs.append(CostTerm(name, CostKind.MAYER, 0.5 * ca.sumsqr(r), float(weight),
                                   residual=r))  # fmt: skip
        self._names_taken.add(name)

    def _residual(
        self, name: str, residual: Expr, weight: float, allowed: dict[str, ca.SX], label: str
    ) -> ca.SX:
        _check_name(name, self._names_taken)
        self._check_weight(name, weight)
        if float(weight) < 0.0:
            raise OcpDefinitionError(f"{label} '{name}': weight {weight!r} must be >= 0")
        r = self._as_expr(residual, f"{label} '{name}'")
        if r.numel() == 0:
            raise OcpDefinitionError(f"{label} '{name}' has an empty residual")
        self._check_symbols(r, allowed, f"{label} '{name}'")
        return r

    def add_lagrange_term(self, name: str, integrand: Expr, *, weight: float = 1.0) -> None:
        """Add ``weight * int_0^T integrand(x, u, aux, t, T, p) dt`` to the objective."""
        e = self._scalar_term(name, integrand, weight)
        self._check_symbols(e, self._path_symbols(), f"Lagrange term '{name}'")
        self.costs.append(CostTerm(name, CostKind.LAGRANGE, e, float(weight)))
        self._names_taken.add(name)

    def add_mayer_term(self, name: str, expr: Expr, *, weight: float = 1.0) -> None:
        """Add ``weight * expr(x(T), T, p)`` to the objective."""
        e = self._scalar_term(name, expr, weight)
        self._check_symbols(e, self._terminal_symbols(), f"Mayer term '{name}'")
        self.costs.append(CostTerm(name, CostKind.MAYER, e, float(weight)))
        self._names_taken.add(name)

    def add_minimum_time(self, name: str = "time", *, weight: float = 1.0) -> None:
        """Add ``weight * T`` to the objective (needs a free horizon when transcribed)."""
        _check_name(name, self._names_taken)
        self._check_weight(name, weight)
        self.costs.append(CostTerm(name, CostKind.TIME, self.T, float(weight)))
        self._names_taken.add(name)

    def _scalar_term(self, name: str, expr: Expr, weight: float) -> ca.SX:
        _check_name(name, self._names_taken)
        self._check_weight(name, weight)
        e = self._as_expr(expr, f"cost term '{name}'")
        if e.numel() != 1:
            raise OcpDefinitionError(
                f"cost term '{name}' must be scalar, got shape {e.shape} (sum it, e.g. "
                "ca.sumsqr(u))"
            )
        return e

    def adopt(self, other: OptimalControlProblem, x_other: Expr, u_other: Expr) -> None:
        """Take over ``other``'s declaration on this problem's dynamics: its parameters and
        auxiliary controls (the same symbols, so values and slacks keep their names and
        order), its path and terminal constraint groups, cost terms and soft constraints,
        each expression with ``other.x`` replaced by ``x_other`` and ``other.u`` by
        ``u_other`` (expressions in this problem's ``x``, ``u``, parameters), and
        ``other.t``, ``other.T`` by this problem's. One declaration then serves a model and
        a refinement of it: e.g. a rigid chaser's docking terms on a VSCMG chaser whose
        state starts with the rigid one and whose body torque is a function of its state
        and servo accelerations.

        Not taken: ``other``'s state / control bounds, initial state, horizon and ODE
        parameter (they belong to its variables; declare what they become here). A terminal
        term of ``other`` stays terminal, so ``x_other`` must not depend on ``u`` there.

        Raises:
            OcpDefinitionError: ``x_other`` / ``u_other`` of the wrong size, a name of
                ``other`` already declared here, or a substituted expression that uses a
                symbol its kind may not (a terminal term that now depends on ``u``).
        """
        if not isinstance(other, OptimalControlProblem):
            raise OcpDefinitionError(f"adopt needs an OptimalControlProblem, got {type(other)}")
        xo = self._as_expr(x_other, "adopt: x_other")
        uo = self._as_expr(u_other, "adopt: u_other")
        if xo.numel() != other.nx or uo.numel() != other.nu:
            raise OcpDefinitionError(
                f"adopt: x_other / u_other need {other.nx} / {other.nu} entries (the adopted "
                f"problem's state / control), got {xo.numel()} / {uo.numel()}"
            )
        clash = sorted(self._names_taken & other._names_taken)
        if clash:
            raise OcpDefinitionError(
                f"adopt: {clash} already declared in '{self.name}'; adopt before declaring "
                "your own terms or rename them"
            )

        def sub(e: ca.SX) -> ca.SX:
            return ca.substitute([e], [other.x, other.u, other.t, other.T],
                                 [xo, uo, self.t, self.T])[0]  # fmt: skip

        # everything substituted and checked first: a refused adoption changes nothing
        p_all = ca.vertcat(self.p, other.p)
        path = {"x": self.x, "u": self.u, "aux": ca.vertcat(self.aux, other.aux), "t": self.t,
                "T": self.T, "p": p_all}  # fmt: skip
        terminal = {"x": self.x, "T": self.T, "p": p_all}
        groups: list[ConstraintGroup] = []
        for grp in other.constraints:
            e = sub(grp.expr)
            allowed = path if grp.kind is ConstraintKind.PATH else terminal
            self._check_symbols(e, allowed, f"adopted {grp.kind.value} constraint '{grp.name}'")
            groups.append(ConstraintGroup(grp.name, grp.kind, e, grp.lb, grp.ub, grp.scale))
        costs: list[CostTerm] = []
        for term in other.costs:
            e = sub(term.expr)
            r = None if term.residual is None else sub(term.residual)
            allowed = terminal if term.kind is CostKind.MAYER else path
            self._check_symbols(e, allowed, f"adopted cost term '{term.name}'")
            costs.append(CostTerm(term.name, term.kind, e, term.weight, residual=r))
        self.parameters.extend(other.parameters)
        self.aux = ca.vertcat(self.aux, other.aux)
        self.aux_groups.extend(other.aux_groups)
        self.aux_names.extend(other.aux_names)
        self.aux_lb = np.concatenate([self.aux_lb, other.aux_lb])
        self.aux_ub = np.concatenate([self.aux_ub, other.aux_ub])
        self._names_taken |= other._names_taken
        self.constraints.extend(groups)
        self.costs.extend(costs)
        self.soft_constraints.extend(other.soft_constraints)

    @staticmethod
    def _check_weight(name: str, weight: float) -> None:
        w = float(weight)
        if not np.isfinite(w):
            raise OcpDefinitionError(f"cost term '{name}': weight {weight!r} must be finite")

    def set_scaling(
        self,
        *,
        states: Any = None,
        controls: Any = None,
        aux: Any = None,
        time: float | None = None,
        cost: float | None = None,
    ) -> None:
        """Nominal magnitudes of states, controls, auxiliaries, horizon and objective.

        The NLP variables are ``x / states`` etc., dynamics defects are divided by
        ``states`` and the objective by ``cost``. Results are always in SI units.
        """
        for key, val in (("states", states), ("controls", controls), ("aux", aux),
                         ("time", time), ("cost", cost)):  # fmt: skip
            if val is not None:
                self._scaling_in[key] = val

    def scaling(self) -> Scaling:
        """The validated :class:`Scaling` (defaults 1; time defaults to the horizon)."""
        sin = self._scaling_in
        if isinstance(self.horizon, FreeHorizon):
            t_nom = self.horizon.guess
        elif isinstance(self.horizon, FixedHorizon):
            t_nom = self.horizon.T
        else:
            t_nom = 1.0
        time = float(_positive_vector(sin.get("time", t_nom), 1, "time scale")[0])
        cost = float(_positive_vector(sin.get("cost", 1.0), 1, "cost scale")[0])
        return Scaling(
            states=_positive_vector(sin.get("states", 1.0), self.nx, "state scale"),
            controls=_positive_vector(sin.get("controls", 1.0), self.nu, "control scale")
            if self.nu
            else np.zeros(0),
            aux=_positive_vector(sin.get("aux", 1.0), self.n_aux, "aux scale")
            if self.n_aux
            else np.zeros(0),
            time=time,
            cost=cost,
        )

    def copy(self) -> OptimalControlProblem:
        """An independent declaration of the same problem.

        The symbols, expressions and Functions are shared (CasADi expressions are
        immutable); the lists of parameters, constraints, costs and auxiliary controls and
        the scaling are the copy's own, so declaring more on it (e.g. the time warp of
        :func:`ocp.mesh.warp_time`) leaves this problem as it is.
        """
        out = copy.copy(self)
        for name in ("aux_names", "aux_groups", "parameters", "constraints", "costs",
                     "soft_constraints"):  # fmt: skip
            setattr(out, name, list(getattr(self, name)))
        out._scaling_in = dict(self._scaling_in)
        out._names_taken = set(self._names_taken)
        return out

    def check_complete(self) -> None:
        """Raise :class:`OcpDefinitionError` if the problem cannot be transcribed yet."""
        if self.horizon is None:
            raise OcpDefinitionError(
                "the horizon is not set: call prob.set_horizon(T) or "
                "prob.set_free_horizon(lb, ub, guess)"
            )
        if self.ode_parameter is None:
            raise OcpDefinitionError(
                f"the ODE takes p with {self.np_ode} entries: call prob.set_ode_parameter(...) "
                "with numbers or an expression in declared parameters"
            )
        if any(c.kind is CostKind.TIME for c in self.costs) and isinstance(
            self.horizon, FixedHorizon
        ):
            raise OcpDefinitionError(
                "a minimum-time term needs a free horizon: call prob.set_free_horizon(lb, ub)"
            )


__all__ = [
    "ConstraintGroup",
    "ConstraintKind",
    "CostKind",
    "CostTerm",
    "FixedHorizon",
    "FreeHorizon",
    "OptimalControlProblem",
    "Parameter",
    "Scaling",
    "SoftConstraint",
]
