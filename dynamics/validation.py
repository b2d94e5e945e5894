"""Validation of numeric model parameters and states at the API boundary.

Each check raises a named project exception whose message names the parameter, shows the
value given, says what is valid and suggests the fix. Checks never use ``assert`` (they
must survive ``python -O``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dynamics.errors import DimensionError, ModelParameterError, StateError
from dynamics.hints import format_array

#: Default tolerance for unit-norm and orthogonality checks of numeric inputs.
UNIT_TOL = 1e-6


def as_vector(value: Any, size: int, name: str) -> NDArray[np.float64]:
    """Return ``value`` as a float vector of length ``size`` or raise ``DimensionError``."""
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name}: expected {size} numbers, got {value!r}") from exc
    if arr.size != size:
        raise DimensionError(
            f"{name}: expected a vector of length {size}, got shape {np.shape(value)}"
        )
    if not np.all(np.isfinite(arr)):
        raise StateError(
            f"{name}: contains NaN or inf: {format_array(arr)}; all entries must be finite"
        )
    return arr


def as_matrix(value: Any, shape: tuple[int, int], name: str) -> NDArray[np.float64]:
    """Return ``value`` as a float matrix of ``shape`` or raise ``DimensionError``."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise DimensionError(f"{name}: expected shape {shape}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise StateError(f"{name}: contains NaN or inf; all entries must be finite")
    return arr


def check_positive(value: float, name: str, unit: str = "") -> float:
    """Require a finite scalar ``value > 0``; returns it as float."""
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        u = f" {unit}" if unit else ""
        raise ModelParameterError(
            f"{name} = {value!r}{u} is invalid: it must be a finite number > 0"
        )
    return v


def check_nonnegative(value: float, name: str, unit: str = "") -> float:
    """Require a finite scalar ``value >= 0``; returns it as float."""
    v = float(value)
    if not np.isfinite(v) or v < 0.0:
        u = f" {unit}" if unit else ""
        raise ModelParameterError(
            f"{name} = {value!r}{u} is invalid: it must be a finite number >= 0"
        )
    return v


def check_fields(
    obj: object,
    positive: Mapping[str, str] | None = None,
    nonnegative: Mapping[str, str] | None = None,
) -> None:
    """Validate float fields of a (frozen) dataclass instance in place: each field named in
    ``positive`` finite and > 0 (:func:`check_positive`), in ``nonnegative`` finite and >= 0
    (:func:`check_nonnegative`); the mappings give each field's unit for the message, which
    names it ``Class.field``. The fields are stored back as floats."""
    cls = type(obj).__name__
    for fields, check in ((positive or {}, check_positive), (nonnegative or {}, check_nonnegative)):
        for name, unit in fields.items():
            object.__setattr__(obj, name, check(getattr(obj, name), f"{cls}.{name}", unit))


def check_eccentricity(value: float, name: str = "e (eccentricity)") -> float:
    """Require a finite eccentricity in ``[0, 1)`` (a bound, elliptic orbit); returns it as
    float."""
    e = float(value)
    if not np.isfinite(e) or e < 0.0 or e >= 1.0:
        raise ModelParameterError(
            f"{name} = {value!r} is invalid: it must be in [0, 1) (only bound, elliptic orbits "
            "are supported)"
        )
    return e


def check_inertia(value: Any, name: str = "inertia", rtol: float = 1e-9) -> NDArray[np.float64]:
    """Validate a 3x3 inertia matrix about the centre of mass [kg m^2].

    Requires symmetry (to ``rtol`` of its largest entry), positive definiteness and the
    triangle inequality on the principal moments (``J1 + J2 >= J3`` for every permutation),
    which every physical rigid body satisfies. A length-3 input is read as a diagonal.
    """
    arr = np.asarray(value, dtype=float)
    if arr.shape == (3,):
        arr = np.diag(arr)
    if arr.shape != (3, 3):
        raise DimensionError(
            f"{name}: expected a 3x3 matrix or 3 principal moments, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ModelParameterError(f"{name} contains NaN or inf: {format_array(arr)}")
    scale = max(float(np.max(np.abs(arr))), 1e-300)
    if np.max(np.abs(arr - arr.T)) > rtol * scale:
        raise ModelParameterError(
            f"{name} = {format_array(arr)} is not symmetric; an inertia matrix must equal its "
            "transpose (did you swap a product of inertia's sign in one entry?)"
        )
    arr = 0.5 * (arr + arr.T)
    eig = np.linalg.eigvalsh(arr)
    if eig[0] <= 0.0:
        raise ModelParameterError(
            f"{name} = {format_array(arr)} is not positive definite (principal moments "
            f"{format_array(eig)} kg m^2); every principal moment must be > 0"
        )
    tol = rtol * scale
    if eig[0] + eig[1] < eig[2] - tol:
        raise ModelParameterError(
            f"{name} has principal moments {format_array(eig)} kg m^2 that violate the triangle "
            "inequality J1 + J2 >= J3; no rigid body has this inertia (check units and "
            "that the matrix is about the centre of mass)"
        )
    return arr


def check_unit_vector(value: Any, name: str, tol: float = UNIT_TOL) -> NDArray[np.float64]:
    """Require a 3-vector of unit norm (to ``tol``); returns it exactly normalised."""
    v = as_vector(value, 3, name)
    n = float(np.linalg.norm(v))
    if abs(n - 1.0) > tol:
        raise ModelParameterError(
            f"{name} = {format_array(v)} has norm {n:.9g}; a unit vector is required "
            f"(|norm - 1| <= {tol:g}); normalise it first"
        )
    return v / n


def check_unit_quaternion(
    value: Any, name: str = "q_wxyz", tol: float = UNIT_TOL
) -> NDArray[np.float64]:
    """Require a scalar-first unit quaternion (to ``tol``); returns it exactly normalised."""
    q = as_vector(value, 4, name)
    n = float(np.linalg.norm(q))
    if abs(n - 1.0) > tol:
        raise StateError(
            f"{name} = {format_array(q)} has norm {n:.9g}; a unit quaternion (w, x, y, z) is "
            f"required (|norm - 1| <= {tol:g}); normalise it first"
        )
    return q / n


def check_rotation(value: Any, name: str = "R", tol: float = UNIT_TOL) -> NDArray[np.float64]:
    """Require a proper rotation matrix: ``|R^T R - I|_max <= tol`` and ``det R > 0``."""
    R = as_matrix(value, (3, 3), name)
    err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if err > tol or np.linalg.det(R) <= 0.0:
        raise StateError(
            f"{name} is not a rotation matrix: max|R^T R - I| = {err:.3g} (tolerance {tol:g}),"
            f" det R = {np.linalg.det(R):.6g} (must be +1); re-orthonormalise it "
            "(e.g. via a quaternion) or check the row/column order"
        )
    return R


def as_samples(
    value: Any, shape: tuple[int, ...], name: str, *, finite: bool = True,
    sample: str = "sample", fix: str = "",
) -> NDArray[np.float64]:  # fmt: skip
    """``value`` as a read-only float array of exactly ``shape``, axis 0 running over the
    samples (time knots, nodes) of a trajectory.

    Raises:
        DimensionError: not numbers, or another shape.
        StateError: (``finite``) NaN or inf, naming the first bad ``sample``; ``fix`` is
            appended to that message.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name}: expected numbers, got {value!r} ({exc})") from exc
    if arr.shape != shape:
        raise DimensionError(
            f"{name}: expected shape {shape}, got {arr.shape}"
            + (f" (one row per {sample})" if len(shape) > 1 else "")
        )
    if finite and not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero((~np.isfinite(arr.reshape(shape[0], -1))).any(axis=1))[0])
        raise StateError(
            f"{name}: NaN or inf at {sample} {bad}; all entries must be finite{fix}"
        )
    arr.setflags(write=False)
    return arr


def check_rotations(
    R: NDArray[np.float64], name: str = "R", tol: float = UNIT_TOL, *,
    sample: str = "sample", fix: str = "",
) -> None:  # fmt: skip
    """Require every ``R[k]`` of an ``(N, 3, 3)`` array to be a proper rotation
    (``|R^T R - I|_max <= tol``, ``det R > 0``); the error names the first bad ``k``, how
    many fail, and ends with ``fix``.

    Raises:
        StateError: some ``R[k]`` is not a rotation matrix.
    """
    err = np.max(np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)), axis=(1, 2))
    det = np.linalg.det(R)
    bad = np.flatnonzero((err > tol) | (det <= 0.0))
    if bad.size:
        k = int(bad[0])
        raise StateError(
            f"{name}[{k}] is not a rotation matrix: max|R^T R - I| = {err[k]:.3g} "
            f"(tolerance {tol:g}), det R = {det[k]:.6g} (must be +1); {bad.size} {sample}(s) "
            f"fail{fix}"
        )
