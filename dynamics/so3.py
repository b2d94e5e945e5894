"""The rotation group SO(3): hat/vee, exponential, logarithm and Jacobians (equations.md §1).

Every function here is written once with CasADi operations and works on

* ``casadi.SX``: the formula is inlined into the caller's expression graph;
* ``casadi.MX``: a call node to a cached SX ``casadi.Function`` is returned;
* ``casadi.DM``: evaluated by that cached Function, returns ``DM``;
* numpy arrays / sequences / floats: validated, evaluated by the cached Function (built once
  per formula, on first numeric use; about 20 us per call), returned as numpy (vectors of
  shape ``(n,)``, matrices ``(n, m)``).

The dispatch is :class:`LiftedFormula` (decorator :func:`lift`), shared by ``se3``,
``quaternion`` and ``euler``. Closed forms whose coefficients are singular-looking at zero
angle (``sin t / t`` ...) are evaluated as functions of ``t^2`` with a Taylor branch selected
by ``casadi.if_else`` below ``SERIES_T2``: no ``sqrt`` is ever evaluated (or differentiated) at
0, so every function is smooth and CasADi's AD gives finite, exact Jacobians at zero angle.

Conventions (equations.md §0): ``hat(a) @ c = a x c``; ``R`` maps body to inertial.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from dynamics.errors import DimensionError
from dynamics.validation import as_matrix, as_vector

#: Argument and result of the one-argument functions: numpy in, numpy out; SX in, SX out ...
Sym = TypeVar("Sym", NDArray[np.float64], ca.SX, ca.MX, ca.DM)
#: Any argument of a multi-argument function (arguments may mix kinds, e.g. an SX symbol and
#: a numpy constant); such functions return ``Any``: the kind of the most symbolic argument
#: (SX, else MX, else DM, else numpy).
SymLike = NDArray[Any] | ca.SX | ca.MX | ca.DM | Sequence[float] | float
#: A scalar argument (angle [rad], interpolation parameter ...).
Scalar = float | ca.SX | ca.MX | ca.DM
#: Shape of a formula argument or result: ``()`` scalar, ``(n,)`` vector, ``(n, m)`` matrix.
Shape = tuple[int, ...]

#: ``t^2`` [rad^2] below which the Taylor branches are used. At this threshold the
#: truncation error of every series here is below 1e-17 and the closed forms lose at most
#: ~1e-13 (relative) of a coefficient that multiplies ``(w^)^2 ~ t^2``.
SERIES_T2 = 1e-2

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def _casadi_shape(shape: Shape) -> tuple[int, int]:
    if len(shape) == 0:
        return (1, 1)
    if len(shape) == 1:
        return (shape[0], 1)
    return (shape[0], shape[1])


class LiftedFormula:
    """A formula written once in CasADi operations, callable on SX, MX, DM and numpy.

    ``formula`` takes CasADi column vectors / matrices (``SX`` when building the cached
    Function) of the declared ``in_shapes`` and returns one expression of ``out_shape``.
    Numeric arguments are validated (wrong size -> ``DimensionError``, NaN/inf ->
    ``StateError``); vector arguments may be given as ``(n,)``, ``(n, 1)`` or ``(1, n)``.
    """

    def __init__(
        self,
        formula: Callable[..., Any],
        in_shapes: tuple[Shape, ...],
        out_shape: Shape,
        out_name: str,
        name: str | None = None,
    ) -> None:
        self.formula = formula
        self.name = name if name is not None else formula.__name__.lstrip("_")
        self.in_names = tuple(inspect.signature(formula).parameters)
        if len(self.in_names) != len(in_shapes):
            raise TypeError(
                f"{self.name}: {len(self.in_names)} parameters, {len(in_shapes)} shapes"
            )
        self.in_shapes = in_shapes
        self.out_shape = out_shape
        self.out_name = out_name
        self._function: ca.Function | None = None

    @property
    def function(self) -> ca.Function:
        """The cached SX ``casadi.Function`` (named inputs = formula parameters)."""
        if self._function is None:
            syms = [
                ca.SX.sym(n, *_casadi_shape(s))
                for n, s in zip(self.in_names, self.in_shapes, strict=True)
            ]
            self._function = ca.Function(
                self.name, syms, [self.formula(*syms)], list(self.in_names), [self.out_name]
            )
        return self._function

    def _check_casadi(self, x: Any, shape: Shape, name: str) -> Any:
        want = _casadi_shape(shape)
        if x.shape == want:
            return x
        if len(shape) == 1 and x.shape == (1, shape[0]):
            return x.T
        raise DimensionError(f"{self.name}: {name} must have shape {want}, got {x.shape}")

    def _numeric(self, x: Any, shape: Shape, name: str) -> Any:
        if isinstance(x, ca.DM):
            return self._check_casadi(x, shape, name)
        label = f"{self.name}: {name}"
        if len(shape) == 0:
            return float(as_vector(x, 1, label)[0])
        if len(shape) == 1:
            return as_vector(x, shape[0], label)
        return as_matrix(x, (shape[0], shape[1]), label)

    def __call__(self, *args: Any) -> Any:
        if len(args) != len(self.in_shapes):
            raise TypeError(
                f"{self.name}() takes {len(self.in_shapes)} arguments "
                f"({', '.join(self.in_names)}), got {len(args)}"
            )
        spec = list(zip(args, self.in_shapes, self.in_names, strict=True))
        if any(isinstance(a, ca.SX) for a in args):
            sx = [
                self._check_casadi(
                    a if isinstance(a, _CASADI_TYPES) else ca.DM(self._numeric(a, s, n)), s, n
                )
                for a, s, n in spec
            ]
            return self.formula(*[ca.SX(a) if isinstance(a, ca.DM) else a for a in sx])
        if any(isinstance(a, ca.MX) for a in args):
            mx = [
                self._check_casadi(a, s, n) if isinstance(a, ca.MX) else self._numeric(a, s, n)
                for a, s, n in spec
            ]
            return self.function(*mx)
        out = self.function(*[self._numeric(a, s, n) for a, s, n in spec])
        if any(isinstance(a, ca.DM) for a in args):
            return out
        if len(self.out_shape) == 0:
            return float(out)
        arr = out.full()
        return arr.reshape(-1) if len(self.out_shape) == 1 else arr


def lift(
    *in_shapes: Shape, out: Shape, out_name: str
) -> Callable[[Callable[..., Any]], LiftedFormula]:
    """Decorator: turn a CasADi formula into a :class:`LiftedFormula` (SX/MX/DM/numpy)."""

    def wrap(formula: Callable[..., Any]) -> LiftedFormula:
        return LiftedFormula(formula, in_shapes, out, out_name)

    return wrap


# ---------------------------------------------------------------------------------------
# Smooth coefficient functions of t^2 (symbolic building blocks, SX/MX in, same out).
# ---------------------------------------------------------------------------------------


def _safe_sqrt(t2: Any, small: Any) -> Any:
    """``sqrt(t2)`` where the closed form is used, ``1`` in the series branch (never sqrt(0))."""
    return ca.sqrt(ca.if_else(small, 1.0, t2))


def sinc_t2(t2: Any) -> Any:
    """``sin(t) / t`` as a smooth function of ``t2 = t^2``."""
    small = t2 < SERIES_T2
    t = _safe_sqrt(t2, small)
    series = 1 - t2 / 6 * (1 - t2 / 20 * (1 - t2 / 42 * (1 - t2 / 72 * (1 - t2 / 110))))
    return ca.if_else(small, series, ca.sin(t) / t)


def cos_sqrt_t2(t2: Any) -> Any:
    """``cos(t)`` as a smooth function of ``t2 = t^2`` (avoids differentiating sqrt at 0)."""
    small = t2 < SERIES_T2
    t = _safe_sqrt(t2, small)
    series = 1 - t2 / 2 * (1 - t2 / 12 * (1 - t2 / 30 * (1 - t2 / 56 * (1 - t2 / 90))))
    return ca.if_else(small, series, ca.cos(t))


def one_minus_cos_t2(t2: Any) -> Any:
    """``(1 - cos t) / t^2 = 2 sin^2(t/2) / t^2`` from ``t2`` (no cancellation)."""
    a = sinc_t2(t2 / 4)
    return 0.5 * a * a


def t_minus_sin_t3(t2: Any) -> Any:
    """``(t - sin t) / t^3`` as a smooth function of ``t2 = t^2``."""
    small = t2 < SERIES_T2
    t = _safe_sqrt(t2, small)
    series = (1 - t2 / 20 * (1 - t2 / 42 * (1 - t2 / 72 * (1 - t2 / 110)))) / 6
    return ca.if_else(small, series, (t - ca.sin(t)) / (t2 * t))


def dexp_inv_coef_t2(t2: Any) -> Any:
    """``(1 - (t/2) cot(t/2)) / t^2`` from ``t2`` (coefficient of ``(w^)^2`` in J_l^-1).

    Singular at ``t = 2 pi``; finite and smooth on ``0 <= t < 2 pi``.
    """
    small = t2 < SERIES_T2
    t = _safe_sqrt(t2, small)
    series = 1 / 12 + t2 * (1 / 720 + t2 * (1 / 30240 + t2 * (1 / 1209600 + t2 / 47900160)))
    half = t / 2
    return ca.if_else(small, series, (1 - half * ca.cos(half) / ca.sin(half)) / t2)


# ---------------------------------------------------------------------------------------
# Formulas.
# ---------------------------------------------------------------------------------------


@lift((3,), out=(3, 3), out_name="W")
def _hat(w: Any) -> Any:
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


@lift((3, 3), out=(3,), out_name="w")
def _vee(W: Any) -> Any:
    return 0.5 * ca.vertcat(W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1])


@lift((3,), out=(3, 3), out_name="R")
def _exp_so3(w: Any) -> Any:
    W = _hat(w)
    t2 = ca.sumsqr(w)
    return ca.DM.eye(3) + sinc_t2(t2) * W + one_minus_cos_t2(t2) * (W @ W)


@lift((3, 3), out=(3,), out_name="w")
def _log_so3(R: Any) -> Any:
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1)  # cos t
    v = _vee(R)  # sin(t) * axis
    s2 = ca.sumsqr(v)
    small = ca.logic_and(s2 < 1e-4, c > 0)
    near_pi = c < -0.5
    generic = ca.logic_not(ca.logic_or(small, near_pi))
    # Near zero: t / sin t as a series in s2 = sin^2 t (t = asin s).
    w_small = (1 + s2 * (1 / 6 + s2 * (3 / 40 + s2 * (5 / 112 + s2 * 35 / 1152)))) * v
    # Generic: t = atan2(sin t, cos t).
    s = _safe_sqrt(s2, ca.logic_not(generic))
    w_generic = ca.atan2(s, c) / s * v
    # Near pi: axis from the symmetric part (R + R^T)/2 - c I = (1 - c) a a^T, taking the
    # column of largest diagonal entry; its sign from a . v (v = sin t a).
    B = 0.5 * (R + R.T) - c * ca.DM.eye(3)
    first = ca.logic_and(B[0, 0] >= B[1, 1], B[0, 0] >= B[2, 2])
    second = B[1, 1] >= B[2, 2]
    col = ca.if_else(first, B[:, 0], ca.if_else(second, B[:, 1], B[:, 2]))
    bkk = ca.if_else(first, B[0, 0], ca.if_else(second, B[1, 1], B[2, 2]))
    a = col / ca.sqrt(ca.if_else(near_pi, bkk * (1 - c), 1.0))
    d = ca.dot(a, v)
    sgn = ca.if_else(d < 0, -1.0, 1.0)
    w_pi = ca.atan2(sgn * d, c) * sgn * a
    return ca.if_else(small, w_small, ca.if_else(near_pi, w_pi, w_generic))


@lift((3,), out=(3, 3), out_name="J")
def _left_jacobian_so3(w: Any) -> Any:
    W = _hat(w)
    t2 = ca.sumsqr(w)
    return ca.DM.eye(3) + one_minus_cos_t2(t2) * W + t_minus_sin_t3(t2) * (W @ W)


@lift((3,), out=(3, 3), out_name="J")
def _right_jacobian_so3(w: Any) -> Any:
    return _left_jacobian_so3(-w)


@lift((3,), out=(3, 3), out_name="Jinv")
def _dexp_inv_so3(w: Any) -> Any:
    W = _hat(w)
    return ca.DM.eye(3) - 0.5 * W + dexp_inv_coef_t2(ca.sumsqr(w)) * (W @ W)


@lift((3,), out=(3, 3), out_name="Jinv")
def _right_jacobian_inv_so3(w: Any) -> Any:
    return _dexp_inv_so3(-w)


# ---------------------------------------------------------------------------------------
# Public API.
# ---------------------------------------------------------------------------------------


def hat(w: Sym) -> Sym:
    """Skew matrix ``w^`` of a 3-vector, with ``hat(a) @ c = a x c`` (equations.md §0)."""
    return _hat(w)


def vee(W: Sym) -> Sym:
    """Inverse of :func:`hat`: the vector of the skew part ``(W - W^T)/2`` of a 3x3 matrix."""
    return _vee(W)


def exp_so3(w: Sym) -> Sym:
    """Rotation matrix of rotation vector ``w`` [rad] (Rodrigues, equations.md §1).

    ``exp(w^) = I + (sin t / t) w^ + ((1 - cos t) / t^2) (w^)^2``, ``t = |w|``; smooth at
    ``t = 0`` (Taylor branch), so ``d exp(w) / d w_i`` at 0 is ``hat(e_i)``.
    """
    return _exp_so3(w)


def log_so3(R: Sym) -> Sym:
    """Rotation vector ``w`` (``|w| <= pi`` [rad]) with ``exp_so3(w) = R``.

    Three branches (equations.md §1): a series in ``sin^2 t`` near ``t = 0`` (smooth there),
    ``atan2(sin t, cos t)`` in between, and the axis from the symmetric part
    ``(R + R^T)/2 - cos t I`` when ``cos t < -1/2`` (robust at ``t -> pi``). At exactly
    ``t = pi`` either of the two equivalent vectors ``+-pi a`` may be returned.
    """
    return _log_so3(R)


def left_jacobian_so3(w: Sym) -> Sym:
    """Left Jacobian ``J_l(w) = I + ((1-cos t)/t^2) w^ + ((t - sin t)/t^3) (w^)^2``.

    ``exp(w + d) ~ exp(J_l(w) d) exp(w)``; it is Munthe-Kaas' right-trivialised ``dexp_w``
    (``d/dt exp(u) = hat(J_l(u) u') exp(u)``) and the ``V`` matrix of SE(3) (equations.md §1).
    """
    return _left_jacobian_so3(w)


def right_jacobian_so3(w: Sym) -> Sym:
    """Right Jacobian ``J_r(w) = J_l(-w)``: ``exp(w + d) ~ exp(w) exp(J_r(w) d)``.

    For ``R(t) = R0 exp(u(t))`` the body rate is ``Om = J_r(u) u'``.
    """
    return _right_jacobian_so3(w)


def dexp_inv_so3(w: Sym) -> Sym:
    """``J_l(w)^-1 = I - w^/2 + ((1 - (t/2) cot(t/2)) / t^2) (w^)^2``, valid for ``|w| < 2 pi``.

    This is ``dexp^-1`` of the *right-trivialised* differential used by RKMK methods (Iserles,
    Munthe-Kaas et al. 2000): for ``R' = hat(om_I) R`` (inertial rate) and ``R = exp(u) R0``,
    ``u' = dexp_inv_so3(u) @ om_I``. For body rates (``R' = R hat(Om)``, ``R = R0 exp(u)``) use
    the right version ``u' = right_jacobian_inv_so3(u) @ Om = dexp_inv_so3(-u) @ Om``.
    """
    return _dexp_inv_so3(w)


def right_jacobian_inv_so3(w: Sym) -> Sym:
    """``J_r(w)^-1 = dexp_inv_so3(-w)``: ``u' = J_r(u)^-1 Om`` for ``R = R0 exp(u)``."""
    return _right_jacobian_inv_so3(w)


def project_to_so3(M: Any) -> NDArray[np.float64]:
    """Nearest rotation matrix to ``M`` in the Frobenius norm (SVD; numpy only).

    ``M = U S V^T`` gives ``R = U diag(1, 1, det(U V^T)) V^T`` (proper rotation, det = +1).
    """
    A = as_matrix(M, (3, 3), "project_to_so3: M")
    U, _, Vt = np.linalg.svd(A)
    d = np.sign(np.linalg.det(U @ Vt))
    d = 1.0 if d == 0.0 else d
    return np.asarray(U @ np.diag([1.0, 1.0, d]) @ Vt, dtype=float)


__all__ = [
    "SERIES_T2",
    "LiftedFormula",
    "Scalar",
    "Sym",
    "SymLike",
    "dexp_inv_so3",
    "exp_so3",
    "hat",
    "left_jacobian_so3",
    "lift",
    "log_so3",
    "project_to_so3",
    "right_jacobian_inv_so3",
    "right_jacobian_so3",
    "vee",
]
