"""Declarative schema of scenario files: keys, types, units, defaults and ranges.

A scenario is a TOML file read once at the boundary. Each ``[section]`` is described by a
:class:`Section` of :class:`Key` s; :func:`read_section` checks a parsed table against it
(unknown keys, types, sizes, ranges, choices, mutually exclusive keys), converts user units
to SI (degrees to radians, km to m) and returns plain values. Every problem raises a
:class:`~dynamics.errors.ScenarioError` naming the file, the key's full path, the value
given and what is valid. :func:`schema_markdown` renders the same schema as the tables of
the user guide, so the documentation cannot drift from the loader.
"""

from __future__ import annotations

import difflib
import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dynamics.errors import ScenarioError

__all__ = ["REQUIRED", "Key", "KeyType", "Section", "read_section", "schema_markdown"]


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: Sentinel default of a key that must be given.
REQUIRED: Any = _Required()


class KeyType(enum.Enum):
    """Type of a scenario value."""

    FLOAT = "number"
    INT = "integer"
    BOOL = "boolean"
    STR = "string"
    CHOICE = "one of"
    VECTOR = "array of numbers"
    TABLE = "table"  #: free-form table passed on unchanged (e.g. solver options)


@dataclass(frozen=True)
class Key:
    """One key of a section.

    Attributes:
        name: the TOML key; by convention it carries its unit (``mass_kg``, ``rate_deg_s``).
        type: the value's type.
        doc: one-line description for the user guide.
        unit: the unit the user writes (``"deg/s"``); ``""`` for dimensionless.
        scale: factor from the user unit to SI (``pi/180`` for degrees, 1000 for km).
        default: value used when the key is absent (in the user unit), or ``REQUIRED``.
        minimum, maximum: inclusive bounds in the user unit (``None``: unbounded).
        exclusive_minimum, exclusive_maximum: make the bounds strict.
        sizes: allowed lengths of a vector (e.g. ``(1, 3)``; ``(9,)`` or ``(3, 3)`` shape
            for matrices is given as ``(9,)`` and nested lists are flattened).
        choices: allowed strings of a ``CHOICE``.
    """

    name: str
    type: KeyType
    doc: str
    unit: str = ""
    scale: float = 1.0
    default: Any = REQUIRED
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    exclusive_maximum: bool = False
    sizes: tuple[int, ...] = ()
    choices: tuple[str, ...] = ()

    @property
    def required(self) -> bool:
        """True when the key has no default."""
        return self.default is REQUIRED

    def range_text(self) -> str:
        """Human-readable valid range, e.g. ``(0, 90)`` or ``>= 1``."""
        if self.type is KeyType.CHOICE:
            return ", ".join(f"`{c}`" for c in self.choices)
        lo, hi = self.minimum, self.maximum
        if lo is None and hi is None:
            return ""
        if hi is None:
            return f"{'>' if self.exclusive_minimum else '>='} {lo:g}"
        if lo is None:
            return f"{'<' if self.exclusive_maximum else '<='} {hi:g}"
        left = "(" if self.exclusive_minimum else "["
        right = ")" if self.exclusive_maximum else "]"
        return f"{left}{lo:g}, {hi:g}{right}"


@dataclass(frozen=True)
class Section:
    """A ``[section]`` (or a ``[section.sub]`` table) of a scenario file.

    Attributes:
        name: the table's name as written in the file (``"chaser"``, ``"ports.target"``).
        keys: its keys.
        doc: one paragraph for the user guide.
        required: whether the table must be present.
        exclusive: groups of keys of which at most one may be given.
        one_of: groups of keys of which exactly one must be given.
    """

    name: str
    keys: tuple[Key, ...]
    doc: str
    required: bool = True
    exclusive: tuple[tuple[str, ...], ...] = ()
    one_of: tuple[tuple[str, ...], ...] = field(default_factory=tuple)

    def key(self, name: str) -> Key:
        """The key called ``name``."""
        for k in self.keys:
            if k.name == name:
                return k
        raise KeyError(name)


def _where(source: str, section: str, key: str | None = None) -> str:
    loc = f"[{section}]" if key is None else f"[{section}] {key}"
    return f"{source}: {loc}" if source else loc


def _fmt_value(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _check_number(value: Any, key: Key, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(
            f"{where} = {_fmt_value(value)} is a {type(value).__name__}; expected a number"
            f"{' in ' + key.unit if key.unit else ''}"
        )
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError(f"{where} = {value!r} must be finite")
    lo, hi = key.minimum, key.maximum
    bad_lo = lo is not None and (v <= lo if key.exclusive_minimum else v < lo)
    bad_hi = hi is not None and (v >= hi if key.exclusive_maximum else v > hi)
    if bad_lo or bad_hi:
        unit = f" {key.unit}" if key.unit else ""
        raise ScenarioError(
            f"{where} = {value!r}{unit} is out of range: valid {key.range_text()}{unit}"
        )
    return v


def _convert(value: Any, key: Key, where: str) -> Any:
    t = key.type
    if t is KeyType.FLOAT:
        return _check_number(value, key, where) * key.scale
    if t is KeyType.INT:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where} = {_fmt_value(value)} must be an integer")
        _check_number(value, key, where)
        return int(value)
    if t is KeyType.BOOL:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where} = {_fmt_value(value)} must be true or false")
        return value
    if t is KeyType.STR:
        if not isinstance(value, str):
            raise ScenarioError(f"{where} = {_fmt_value(value)} must be a string")
        return value
    if t is KeyType.CHOICE:
        if not isinstance(value, str) or value.lower() not in key.choices:
            hint = difflib.get_close_matches(str(value).lower(), key.choices, n=1)
            extra = f"; did you mean {hint[0]!r}?" if hint else ""
            raise ScenarioError(
                f"{where} = {_fmt_value(value)} is not valid: use one of "
                f"{', '.join(repr(c) for c in key.choices)}{extra}"
            )
        return value.lower()
    if t is KeyType.TABLE:
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{where} must be a table ({{key = value, ...}})")
        return dict(value)
    # VECTOR
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        items: list[Any] = [value]
    elif isinstance(value, Sequence) and not isinstance(value, str):
        items = list(np.asarray(value, dtype=object).reshape(-1)) if value else []
    else:
        raise ScenarioError(f"{where} = {_fmt_value(value)} must be an array of numbers")
    if key.sizes and len(items) not in key.sizes:
        sizes = " or ".join(str(s) for s in key.sizes)
        raise ScenarioError(
            f"{where} has {len(items)} entries; expected {sizes}"
            f"{' (' + key.unit + ')' if key.unit else ''}"
        )
    out = [_check_number(v, key, f"{where}[{i}]") for i, v in enumerate(items)]
    return np.asarray(out, dtype=float) * key.scale


def read_section(
    table: Mapping[str, Any] | None, section: Section, source: str = ""
) -> dict[str, Any]:
    """Validate ``table`` against ``section`` and return ``{key: SI value}``.

    Absent optional keys take their default (converted too; a ``None`` default stays
    ``None``). Nested tables are not allowed unless declared as separate sections (the
    caller reads ``[a.b]`` with its own :class:`Section`).

    Raises:
        ScenarioError: unknown key (with the closest valid name), wrong type or size, value
            out of range, missing required key, or a violated exclusive / one-of group.
    """
    if table is None:
        if section.required:
            raise ScenarioError(
                f"{source + ': ' if source else ''}missing table [{section.name}]; it needs "
                f"the keys {', '.join(k.name for k in section.keys if k.required) or '(none)'}"
            )
        table = {}
    if not isinstance(table, Mapping):
        raise ScenarioError(f"{_where(source, section.name)} must be a table")
    names = [k.name for k in section.keys]
    for given in table:
        if given not in names and not isinstance(table[given], Mapping):
            hint = difflib.get_close_matches(given, names, n=1, cutoff=0.5)
            extra = f"; did you mean {hint[0]!r}?" if hint else ""
            raise ScenarioError(
                f"{_where(source, section.name)}: unknown key {given!r}{extra} (valid keys: "
                f"{', '.join(names)})"
            )
    for group in section.exclusive:
        present = [g for g in group if g in table]
        if len(present) > 1:
            raise ScenarioError(
                f"{_where(source, section.name)}: give at most one of {', '.join(group)} "
                f"(got {', '.join(present)})"
            )
    for group in section.one_of:
        present = [g for g in group if g in table]
        if len(present) != 1:
            raise ScenarioError(
                f"{_where(source, section.name)}: give exactly one of {', '.join(group)}"
                f"{' (got ' + ', '.join(present) + ')' if present else ''}"
            )
    grouped = {g for grp in section.one_of + section.exclusive for g in grp}
    out: dict[str, Any] = {}
    for key in section.keys:
        where = _where(source, section.name, key.name)
        if key.name in table:
            out[key.name] = _convert(table[key.name], key, where)
        elif key.required and key.name not in grouped:
            raise ScenarioError(
                f"{where} is missing: {key.doc}{' [' + key.unit + ']' if key.unit else ''}"
            )
        elif key.default is REQUIRED or key.default is None:
            out[key.name] = None
        else:
            out[key.name] = _convert(key.default, key, where)
    return out


def schema_markdown(sections: Sequence[Section]) -> str:
    """Markdown tables (one per section) listing every key, type, unit, default and range."""
    lines: list[str] = []
    for sec in sections:
        req = "" if sec.required else " (optional)"
        lines += [f"#### `[{sec.name}]`{req}", "", sec.doc, ""]
        notes = [f"give at most one of {', '.join(f'`{g}`' for g in grp)}" for grp in
                 sec.exclusive] + [f"give exactly one of {', '.join(f'`{g}`' for g in grp)}"
                                   for grp in sec.one_of]
        if notes:
            lines += ["Rules: " + "; ".join(notes) + ".", ""]
        lines += ["| key | type | unit | default | valid | meaning |",
                  "| --- | --- | --- | --- | --- | --- |"]
        for k in sec.keys:
            typ = k.type.value
            if k.type is KeyType.VECTOR and k.sizes:
                typ += f" ({' or '.join(str(s) for s in k.sizes)})"
            default = "required" if k.default is REQUIRED else (
                "—" if k.default is None else f"`{k.default}`"
            )
            lines.append(
                f"| `{k.name}` | {typ} | {k.unit or '—'} | {default} | "
                f"{k.range_text() or '—'} | {k.doc} |"
            )
        lines.append("")
    return "\n".join(lines)
