"""Attitude parameterisations carried in model states (one enum for every model)."""

from __future__ import annotations

import enum

from dynamics.errors import ModelParameterError

__all__ = ["Attitude"]


class Attitude(enum.Enum):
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

    @classmethod
    def parse(cls, value: Attitude | str | enum.Enum) -> Attitude:
        """Return ``value`` as an ``Attitude``; strings (any case) are the enum values."""
        if isinstance(value, Attitude):
            return value
        raw = value.value if isinstance(value, enum.Enum) else value
        try:
            return cls(str(raw).strip().lower())
        except ValueError:
            raise ModelParameterError(
                f"attitude = {value!r} is invalid: use 'rotation_matrix' (vec(R), 9 entries, "
                "column-major) or 'quaternion' (q_wxyz, 4 entries), or an Attitude member"
            ) from None
