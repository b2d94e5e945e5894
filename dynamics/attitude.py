"""Attitude parameterisations carried in model states (one enum for every model)."""

from __future__ import annotations

from dynamics.errors import ModelParameterError
from dynamics.hints import ParseableEnum

__all__ = ["Attitude"]


class Attitude(ParseableEnum, error=ModelParameterError, label="attitude"):
    """How a model stores the rotation body -> inertial (or body -> LVLH) in its state.

    - ``QUATERNION``: unit quaternion ``q_wxyz`` (4 entries, scalar first, Hamilton),
      ``q' = 1/2 q ⊗ (0, Om)``.
    - ``ROTATION_MATRIX``: ``vec(R)`` column-major (9 entries), ``R' = R Om^``.
    """

    ROTATION_MATRIX = "rotation_matrix"
    QUATERNION = "quaternion"

    @property
    def size(self) -> int:
        """Number of state entries of the parameterisation (4 or 9)."""
        return 4 if self is Attitude.QUATERNION else 9

    @property
    def state_name(self) -> str:
        """Name of the attitude block in state layouts: ``q_wxyz`` or ``R``."""
        return "q_wxyz" if self is Attitude.QUATERNION else "R"
