"""Type aliases and small typed building blocks shared by every layer.

``Arr`` is the numpy array of float64 that the numeric (non-symbolic) side of the toolkit
passes around; shapes and units are stated where each array is documented. Array
orientation at public boundaries: time (or the node index) runs along axis 0, so a
trajectory of ``n`` samples of a ``d``-vector is ``(n, d)``.

``ParseableEnum`` is the base of every option enum that users may also name by string
(a TOML value, a keyword argument); ``frozen_array`` and ``format_array`` are the one
read-only copy and the one message formatting of numeric arrays.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from typing import Any, ClassVar, TypeVar

import numpy as np
from numpy.typing import NDArray

#: A float64 numpy array (any shape).
Arr = NDArray[np.float64]

_E = TypeVar("_E", bound="ParseableEnum")


class ParseableEnum(enum.Enum):
    """An enum whose members can also be given by their string value.

    A subclass states, as class keywords, how a wrong value is reported::

        class GravityModel(ParseableEnum, error=ModelParameterError, label="gravity",
                           invalid="{label} = {value!r} is not a gravity model"):
            NONE = "none"
            ...

    Keywords:
        error: the exception class raised for a value that names no member (one of the
            project's classes, ``dynamics.errors`` / ``ocp.errors``).
        label: what the value is called in the message (a key or a field name); a caller
            may override it per call (``parse(value, label)``).
        invalid: the first part of the message, a ``str.format`` template of ``label`` and
            ``value``; the valid values (and aliases) are appended to it.
        aliases: extra accepted names, ``{alias: member value}`` (lower case).
    """

    _parse_error: ClassVar[type[Exception]]
    _parse_label: ClassVar[str]
    _parse_invalid: ClassVar[str]
    _parse_aliases: ClassVar[Mapping[str, str]]

    def __init_subclass__(
        cls,
        *,
        error: type[Exception] = ValueError,
        label: str = "value",
        invalid: str = "{label} = {value!r} is invalid",
        aliases: Mapping[str, str] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init_subclass__(**kwargs)
        cls._parse_error = error
        cls._parse_label = label
        cls._parse_invalid = invalid
        cls._parse_aliases = dict(aliases or {})

    @classmethod
    def parse(cls: type[_E], value: _E | str | enum.Enum, label: str | None = None) -> _E:
        """The member ``value`` names: a member itself, or its value as a string (any case,
        surrounding whitespace ignored), an alias, or a member of another enum whose value
        is one of these.

        Raises:
            the class's ``error``: naming ``value`` and listing the valid values.
        """
        if isinstance(value, cls):
            return value
        raw = value.value if isinstance(value, enum.Enum) else value
        key = str(raw).strip().lower()
        key = cls._parse_aliases.get(key, key)
        for member in cls:
            if member.value == key:
                return member
        valid = ", ".join(repr(m.value) for m in cls)
        aliases = (
            f" (aliases: {', '.join(repr(a) for a in cls._parse_aliases)})"
            if cls._parse_aliases
            else ""
        )
        head = cls._parse_invalid.format(label=label or cls._parse_label, value=value)
        raise cls._parse_error(
            f"{head}; valid: {valid}{aliases}, or a member of {cls.__name__}"
        ) from None


def frozen_array(value: Any) -> Arr:
    """A read-only float64 copy of ``value`` (the arrays held by frozen dataclasses)."""
    arr = np.array(value, dtype=float)
    arr.setflags(write=False)
    return arr


def format_array(value: Any) -> str:
    """``value`` as a float array for error messages: 6 significant digits, ``", "``
    between entries (``[1., 0., 0.]`` -> ``"[1., 0., 0.]"``), on ONE line whatever the
    shape (a 3x3 matrix reads ``[[1., 0., 0.], [0., 1., 0.], [0., 0., 1.]]``), so a message
    that quotes it stays one line."""
    text = np.array2string(np.asarray(value, dtype=float), precision=6, separator=", ",
                           max_line_width=1_000_000)
    return " ".join(text.split()).replace("[ ", "[")


__all__ = ["Arr", "ParseableEnum", "format_array", "frozen_array"]
