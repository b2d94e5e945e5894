"""Model mismatch: the controller's mass properties differ from the plant's true ones.

The truth plant integrates the TRUE masses and inertias; a controller built from
:meth:`ModelMismatch.controller_params` sees perturbed ones:

    m_ctrl = f_m m,         J_ctrl = S J S,   S = diag(sqrt(f_J))

with a mass factor ``f_m > 0`` and inertia factors ``f_J`` (one number, or three body-axis
factors). ``S J S`` keeps ``J_ctrl`` symmetric positive definite; for a principal-axis
(diagonal) inertia it scales each principal moment, ``J_ctrl,ii = f_J,i J_ii``, and one
number scales the whole matrix. Per-axis factors that break the triangle inequality
``J1 + J2 >= J3`` are refused (no rigid body has such an inertia).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.rigid_body import RigidBodyParams
from dynamics.validation import check_positive

__all__ = ["ControllerParams", "ModelMismatch", "perturb_params"]


class ControllerParams(NamedTuple):
    """Mass properties the controller assumes (perturbed from the plant's true ones)."""

    chaser: RigidBodyParams
    target: RigidBodyParams


def _factors(value: Any, name: str) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.repeat(arr, 3)
    if arr.size != 3:
        raise DimensionError(f"{name}: give one factor or 3 (body x, y, z), got {value!r}")
    for i, v in enumerate(arr):
        check_positive(v, f"{name}[{i}]")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def perturb_params(
    params: RigidBodyParams, mass_factor: float = 1.0, inertia_factor: Any = 1.0
) -> RigidBodyParams:
    """``params`` with ``m -> f_m m`` and ``J -> S J S``, ``S = diag(sqrt(f_J))`` (module
    docstring); the name gets the suffix ``" (controller model)"`` when anything changes."""
    fm = check_positive(mass_factor, "mass_factor")
    fj = _factors(inertia_factor, "inertia_factor")
    if fm == 1.0 and fj == (1.0, 1.0, 1.0):
        return params
    S = np.diag(np.sqrt(fj))
    J = S @ np.asarray(params.inertia_kgm2) @ S
    try:
        return RigidBodyParams(fm * params.mass_kg, J, f"{params.name} (controller model)")
    except ModelParameterError as exc:
        raise ModelParameterError(
            f"inertia factors {fj} applied to {params.name}'s inertia give an impossible "
            f"inertia ({exc}); use factors closer to each other"
        ) from exc


@dataclass(frozen=True)
class ModelMismatch:
    """Factors between the controller's assumed and the plant's true mass properties.

    Attributes:
        chaser_mass_factor: ``m_ctrl / m_true`` of the chaser (> 0).
        chaser_inertia_factor: inertia factor(s) of the chaser: one number or 3 body-axis
            factors (module docstring).
        target_mass_factor: same for the target.
        target_inertia_factor: same for the target.
    """

    chaser_mass_factor: float = 1.0
    chaser_inertia_factor: Any = 1.0
    target_mass_factor: float = 1.0
    target_inertia_factor: Any = 1.0

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "chaser_mass_factor", check_positive(self.chaser_mass_factor, "chaser_mass_factor"))
        s(self, "target_mass_factor", check_positive(self.target_mass_factor, "target_mass_factor"))
        s(
            self,
            "chaser_inertia_factor",
            _factors(self.chaser_inertia_factor, "chaser_inertia_factor"),
        )
        s(
            self,
            "target_inertia_factor",
            _factors(self.target_inertia_factor, "target_inertia_factor"),
        )

    def controller_params(
        self, chaser: RigidBodyParams, target: RigidBodyParams
    ) -> ControllerParams:
        """The perturbed ``(chaser, target)`` mass properties for the controller."""
        return ControllerParams(
            perturb_params(chaser, self.chaser_mass_factor, self.chaser_inertia_factor),
            perturb_params(target, self.target_mass_factor, self.target_inertia_factor),
        )
