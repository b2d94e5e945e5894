"""First integrals of the models' free flows, for ``test_model_properties.py``.

Each :class:`Invariant` is a quantity ``I(x)`` (one row per sample of a trajectory) with
the law that makes it constant; the relative-motion integrals are derived in their
docstrings.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from dynamics.arpos import ArposModel, heading_rotation
from dynamics.cw import ClohessyWiltshire
from dynamics.relative_nonlinear import CircularRelativeMotion, EllipticRelativeMotion

Arr = NDArray[np.float64]


def rows(f: ca.Function, X: Arr, p: Arr | None = None, out: str | None = None) -> Arr:
    """Output ``out`` (default the first) of ``f(x[, p])`` at every row of ``X``, one row per
    time, ``(N, size)``."""
    F = f.map(X.shape[0])
    args = {"x": X.T}
    if p is not None and "p" in f.name_in():
        args["p"] = np.tile(np.reshape(p, (-1, 1)), (1, X.shape[0]))
    res = F(**args)
    return np.asarray(res[out or f.name_out(0)], dtype=float).reshape(-1, X.shape[0]).T


@dataclass(frozen=True)
class Invariant:
    """A first integral of a case's free flow: ``value(model, X, p) -> (N, k)``."""

    name: str
    law: str
    value: Callable[[Any, Arr, Arr], Arr]


def function_output(method: str, out: str | None = None) -> Callable[[Any, Arr, Arr], Arr]:
    """The invariant is output ``out`` of the model's Function ``method`` (called when it is
    a method, as ``RigidBody6DOF.energy()``, or read when a cached property)."""

    def value(model: Any, X: Arr, p: Arr) -> Arr:
        f = getattr(model, method)
        f = f if isinstance(f, ca.Function) else f()
        return rows(f, X, p, out)

    return value


def block(name: str, scale: float = 1.0) -> Callable[[Any, Arr, Arr], Arr]:
    """The invariant is ``scale`` times a state block (e.g. ``m v`` for ``v``)."""
    return lambda model, X, p: scale * X[:, model.state_slice(name)]


def attitude_constraint(name: str) -> Invariant:
    """``|q|^2`` (unit sphere) or ``R^T R`` (orthogonality) of the state block ``name``."""
    if name == "R":

        def gram(model: Any, X: Arr, p: Arr) -> Arr:
            R = X[:, model.state_slice("R")].reshape(-1, 3, 3).transpose(0, 2, 1)  # column-major
            return np.einsum("nki,nkj->nij", R, R).reshape(-1, 9)

        return Invariant("R^T R", "R' = R Om^ keeps R in SO(3) (equations.md §1)", gram)
    return Invariant(
        f"|{name}|^2",
        "q' = 1/2 q (x) (0, Om) keeps |q| = 1 (equations.md §1)",
        lambda model, X, p: np.sum(X[:, model.state_slice(name)] ** 2, axis=1, keepdims=True),
    )


ENERGY_EULER = (
    "torque-free rigid body: T = 1/2 Om^T J Om + 1/2 m |v|^2 constant (Euler's equations)"
)
MOMENTUM_H = "no external moment or force: total angular momentum constant (Euler's second law)"
MOMENTUM_P = "no external force: linear momentum m v constant (Newton's first law)"


def cw_jacobi(model: ClohessyWiltshire, X: Arr, p: Arr) -> Arr:
    """``J = 1/2 |v|^2 - 3/2 n^2 x^2 + 1/2 n^2 z^2``: ``dJ/dt = v . (a - (3 n^2 x, 0, -n^2 z))
    = v . (2 n vy, -2 n vx, 0) = 0`` along ``x'' = 3n^2 x + 2n y', y'' = -2n x', z'' = -n^2 z``."""
    n = model.n
    v = X[:, 3:6]
    J = 0.5 * np.sum(v**2, axis=1) - 1.5 * n**2 * X[:, 0] ** 2 + 0.5 * n**2 * X[:, 2] ** 2
    return J[:, None]


def circular_jacobi(model: CircularRelativeMotion, X: Arr, p: Arr) -> Arr:
    """``J = 1/2 |rho'|^2 - mu / |R| - 1/2 n^2 (R_x^2 + R_y^2)``, ``R = (a + x, y, z)`` the
    chaser from the Earth's centre in the LVLH frame, which rotates uniformly at ``n`` about
    ``z``: the Jacobi integral of a particle in a uniformly rotating frame.

    Returned minus its value at the target (``-3/2 mu / a``), written without cancellation,
    so that the drift is measured against the relative motion and not against the orbit's
    own energy: ``J + 3/2 mu/a = 1/2 |rho'|^2 + (mu/a - mu/|R|) - 1/2 n^2 (2 a x + x^2 +
    y^2)`` with ``mu/a - mu/|R| = mu s / (a |R| (|R| + a))``, ``s = |R|^2 - a^2 = 2 a x +
    |rho|^2``."""
    a, n2 = model.a, model.n**2
    x, y = X[:, 0], X[:, 1]
    rho2 = np.sum(X[:, 0:3] ** 2, axis=1)
    R = np.sqrt((a + x) ** 2 + y**2 + X[:, 2] ** 2)
    well = model.mu * (2 * a * x + rho2) / (a * R * (R + a))
    J = 0.5 * np.sum(X[:, 3:6] ** 2, axis=1) + well - 0.5 * n2 * (2 * a * x + x**2 + y**2)
    return J[:, None]


def _chaser_inertial(model: EllipticRelativeMotion, X: Arr) -> tuple[Arr, Arr]:
    """Chaser position and inertial velocity from the Earth's centre, LVLH components:
    ``r = r_t e_x + rho``, ``v = r_t' e_x + rho' + nu' e_z x r``."""
    tm = model.target_motion().map(X.shape[0])(nu=X[:, 6])
    r_t, r_t_dot, nu_dot = (
        np.asarray(tm[k], dtype=float).ravel() for k in ("r_t", "r_t_dot", "nu_dot")
    )
    r = X[:, 0:3].copy()
    r[:, 0] += r_t
    w = np.zeros_like(r)
    w[:, 2] = nu_dot
    v = X[:, 3:6] + np.cross(w, r)
    v[:, 0] += r_t_dot
    return r, v


def elliptic_energy(model: EllipticRelativeMotion, X: Arr, p: Arr) -> Arr:
    """Two-body energy of the chaser ``|v|^2 / 2 - mu / |r|`` minus the target's
    ``-mu / (2 a)`` (the drift is measured against the difference of the two orbits)."""
    r, v = _chaser_inertial(model, X)
    E = 0.5 * np.sum(v**2, axis=1) - model.mu / np.linalg.norm(r, axis=1)
    return E[:, None] + model.mu / (2.0 * model.a)


def elliptic_angular_momentum(model: EllipticRelativeMotion, X: Arr, p: Arr) -> Arr:
    """Chaser angular momentum about the Earth's centre, ``|r x v|`` and its component along
    the target's orbit normal ``e_z`` (fixed in inertial space for a Keplerian target),
    each minus the target's ``sqrt(mu p)``."""
    r, v = _chaser_inertial(model, X)
    h = np.cross(r, v)
    return np.column_stack([np.linalg.norm(h, axis=1), h[:, 2]]) - np.sqrt(model.mu * model.p)


def arpos_lab_velocity(model: ArposModel, X: Arr, p: Arr) -> Arr:
    """Base velocity in the lab ``v_g = R_psi nu_g`` (thesis eq. 12)."""
    sl = model.state_slices
    return np.array(
        [np.asarray(heading_rotation(x[sl["psi"]][0]), dtype=float) @ x[sl["nu_g"]] for x in X]
    )
