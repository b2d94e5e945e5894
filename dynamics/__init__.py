"""Symbolic CasADi models of spacecraft for rendezvous and proximity operations.

Layering: ``dynamics`` imports neither ``ocp`` nor ``guidance``. Conventions (equations.md
section 0): SI units, quaternions scalar-first ``(w, x, y, z)`` Hamilton product with
``R(q)`` mapping body to inertial, LVLH ``x`` radial, ``y`` along-track, ``z`` orbit normal.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from dynamics.errors import (
    ArpoError,
    DimensionError,
    ModelParameterError,
    ScenarioError,
    SolverError,
    StateError,
)

try:
    __version__ = version("arpo-toolkit")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "ArpoError",
    "DimensionError",
    "ModelParameterError",
    "ScenarioError",
    "SolverError",
    "StateError",
    "__version__",
]
