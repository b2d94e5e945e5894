"""The shared building blocks of ``dynamics.hints``: parseable enums and frozen arrays."""

from __future__ import annotations

import enum

import numpy as np
import pytest

from dynamics.errors import ModelParameterError
from dynamics.hints import ParseableEnum, format_array, frozen_array


class Colour(ParseableEnum, error=ModelParameterError, label="colour", aliases={"crimson": "red"}):
    RED = "red"
    DARK_BLUE = "dark_blue"


class Shade(
    str, ParseableEnum, error=KeyError, label="shade", invalid="{value!r} is not a {label}"
):
    LIGHT = "light"


class Other(enum.Enum):
    RED = "red"


@pytest.mark.parametrize("given", [Colour.RED, "red", " RED ", "Red\n", "crimson", Other.RED])
def test_parse_accepts_members_values_any_case_aliases_and_foreign_members(given: object) -> None:
    assert Colour.parse(given) is Colour.RED  # type: ignore[arg-type]


def test_parse_error_is_the_configured_class_and_lists_the_valid_values() -> None:
    with pytest.raises(ModelParameterError, match=r"colour = 'green' is invalid; valid: "
                       r"'red', 'dark_blue' \(aliases: 'crimson'\), or a member of Colour"):
        Colour.parse("green")
    with pytest.raises(ModelParameterError, match=r"^spec.tint = 'green'"):
        Colour.parse("green", "spec.tint")
    with pytest.raises(KeyError, match="'dark' is not a shade; valid: 'light'"):
        Shade.parse("dark")


def test_str_mixin_members_stay_strings() -> None:
    assert Shade.parse("LIGHT") == "light"


def test_frozen_array_is_a_read_only_float_copy() -> None:
    src = [1, 2, 3]
    arr = frozen_array(src)
    assert arr.dtype == np.float64 and not arr.flags.writeable
    with pytest.raises(ValueError):
        arr[0] = 5.0
    mutable = np.zeros(2)
    frozen = frozen_array(mutable)
    mutable[0] = 1.0
    assert frozen[0] == 0.0


def test_format_array() -> None:
    assert format_array([1, 0.5, 1e-7]) == "[1.e+00, 5.e-01, 1.e-07]"
    assert format_array([1.0, 0.0, 0.0]) == "[1., 0., 0.]"
