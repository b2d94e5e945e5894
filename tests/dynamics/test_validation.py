"""Bad-input checks of dynamics.validation: every rejection names the parameter and the rule."""

from __future__ import annotations

import numpy as np
import pytest

from dynamics.errors import ArpoError, DimensionError, ModelParameterError, StateError
from dynamics.validation import (
    check_inertia,
    check_positive,
    check_rotation,
    check_unit_quaternion,
    check_unit_vector,
)


def test_errors_subclass_builtins() -> None:
    assert issubclass(ModelParameterError, ValueError)
    assert issubclass(StateError, ValueError)
    assert issubclass(DimensionError, ValueError)
    assert issubclass(ModelParameterError, ArpoError)


def test_inertia_accepts_physical_body() -> None:
    # A solid box 1 x 2 x 3 m of 6 kg: J = m/12 (b^2 + c^2, ...), satisfies the triangle rule.
    m, a, b, c = 6.0, 1.0, 2.0, 3.0
    J = m / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    np.testing.assert_allclose(check_inertia(J), J)
    np.testing.assert_allclose(check_inertia(np.diag(J)), J)


@pytest.mark.parametrize(
    ("J", "pattern"),
    [
        (np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), "not symmetric"),
        (np.diag([1.0, -1.0, 1.0]), "not positive definite"),
        (np.diag([1.0, 1.0, 3.0]), "triangle inequality"),
        (np.eye(2), "3x3"),
    ],
)
def test_inertia_rejections(J: np.ndarray, pattern: str) -> None:
    with pytest.raises((ModelParameterError, DimensionError), match=pattern):
        check_inertia(J, "chaser.inertia_kgm2")


def test_positive_names_parameter() -> None:
    with pytest.raises(ModelParameterError, match=r"mass_kg = -1.*> 0"):
        check_positive(-1.0, "mass_kg", "kg")


def test_unit_vector_and_quaternion() -> None:
    np.testing.assert_allclose(check_unit_vector([0, 0, 1], "g"), [0, 0, 1])
    with pytest.raises(ModelParameterError, match="g.*norm 2"):
        check_unit_vector([0, 0, 2], "g")
    with pytest.raises(StateError, match="unit quaternion"):
        check_unit_quaternion([1.0, 0.1, 0.0, 0.0])
    with pytest.raises(DimensionError, match="length 4"):
        check_unit_quaternion([1.0, 0.0, 0.0])


def test_rotation_rejects_reflection_and_shear() -> None:
    with pytest.raises(StateError, match="det R"):
        check_rotation(np.diag([1.0, 1.0, -1.0]))
    shear = np.eye(3)
    shear[0, 1] = 1e-3
    with pytest.raises(StateError, match="not a rotation"):
        check_rotation(shear)
    with pytest.raises(StateError, match="NaN"):
        check_rotation(np.full((3, 3), np.nan))
