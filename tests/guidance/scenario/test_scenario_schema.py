"""The scenario schema machinery (guidance.scenario.schema): validation, units, markdown.

Each check is a property of :func:`read_section`: a wrong key, type, size, range, choice or
group is ONE ``ScenarioError`` line naming the file and the ``[section] key``; values come
back in SI (degrees -> radians, km -> m, converted once); absent optional keys take their
defaults, converted the same way.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dynamics.errors import ScenarioError
from guidance.scenario.schema import REQUIRED, Key, KeyType, Section, read_section, schema_markdown

DEG = math.pi / 180.0

SEC = Section(
    "cone",
    (
        Key("half_angle_deg", KeyType.FLOAT, "half-angle", "deg", DEG, minimum=0.0, maximum=90.0,
            exclusive_minimum=True, exclusive_maximum=True),
        Key("altitude_km", KeyType.FLOAT, "altitude", "km", 1000.0, 400.0, minimum=0.0),
        Key("N", KeyType.INT, "intervals", default=40, minimum=1),
        Key("on", KeyType.BOOL, "switch", default=True),
        Key("mode", KeyType.CHOICE, "mode", default="radau", choices=("radau", "legendre")),
        Key("axis", KeyType.VECTOR, "axis", default=[0.0, 0.0, 1.0], sizes=(3,)),
        Key("rate_deg_s", KeyType.VECTOR, "rate", "deg/s", DEG, [1.0, 2.0, 3.0], sizes=(1, 3)),
        Key("options", KeyType.TABLE, "options", default=None),
        Key("a", KeyType.FLOAT, "a", default=None),
        Key("b", KeyType.FLOAT, "b", default=None),
    ),
    "A test section.",
    exclusive=(("a", "b"),),
)


def _err(table: dict, match: str) -> str:
    with pytest.raises(ScenarioError, match=match) as info:
        read_section(table, SEC, "s.toml")
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("s.toml: [cone]")
    return msg


def test_values_are_converted_to_si_once_and_defaults_filled() -> None:
    """deg -> rad, km -> m on given values and on defaults; vectors become float arrays."""
    out = read_section({"half_angle_deg": 20.0, "rate_deg_s": [10, 20, 30]}, SEC, "s.toml")
    assert out["half_angle_deg"] == pytest.approx(math.radians(20.0), rel=1e-15)
    np.testing.assert_allclose(out["rate_deg_s"], np.radians([10.0, 20.0, 30.0]), rtol=1e-15)
    assert out["altitude_km"] == 400e3 and out["N"] == 40 and out["on"] is True
    assert out["mode"] == "radau" and out["options"] is None and out["a"] is None
    np.testing.assert_array_equal(out["axis"], [0.0, 0.0, 1.0])


def test_missing_required_key_is_named() -> None:
    """The message names the key, its meaning and unit."""
    msg = _err({}, "half_angle_deg is missing")
    assert "[deg]" in msg


def test_unknown_key_suggests_the_closest_valid_name() -> None:
    """A key written with the wrong unit suffix (half_angle_rad) is unknown; did-you-mean."""
    msg = _err({"half_angle_rad": 0.3}, "unknown key 'half_angle_rad'")
    assert "did you mean 'half_angle_deg'" in msg


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"half_angle_deg": "20"}, r"half_angle_deg = '20' is a str; expected a number in deg"),
        ({"half_angle_deg": True}, r"is a bool; expected a number"),
        ({"half_angle_deg": 20.0, "N": 2.5}, r"\[cone\] N = 2.5 must be an integer"),
        ({"half_angle_deg": 20.0, "on": 1}, r"on = 1 must be true or false"),
        ({"half_angle_deg": 20.0, "axis": [1, 0]}, r"axis has 2 entries; expected 3"),
        ({"half_angle_deg": 20.0, "axis": "z"}, r"axis = 'z' must be an array of numbers"),
        ({"half_angle_deg": 20.0, "options": 3}, r"options must be a table"),
    ],
)
def test_wrong_types_and_sizes_are_one_line_naming_the_key(table: dict, match: str) -> None:
    """Types are checked strictly (TOML booleans are not numbers, floats not integers)."""
    _err(table, match)


@pytest.mark.parametrize("angle", [0.0, 90.0, 95.0, -5.0])
def test_open_interval_bounds_are_exclusive(angle: float) -> None:
    """(0, 90) deg: both ends and beyond are rejected, the valid range is printed."""
    msg = _err({"half_angle_deg": angle}, r"half_angle_deg = .* deg is out of range")
    assert "valid (0, 90) deg" in msg


def test_range_of_vector_entries_and_non_finite_values() -> None:
    """Each vector entry is range-checked with its index; inf/nan are refused."""
    _err({"half_angle_deg": 20.0, "N": 0}, r"N = 0 is out of range: valid >= 1")
    _err({"half_angle_deg": float("inf")}, r"must be finite")


def test_choices_are_case_insensitive_with_a_suggestion() -> None:
    """'Radau' is accepted (lower-cased); 'legendr' gets 'did you mean legendre'."""
    assert read_section({"half_angle_deg": 1.0, "mode": "Radau"}, SEC)["mode"] == "radau"
    _err({"half_angle_deg": 1.0, "mode": "legendr"}, r"did you mean 'legendre'")


def test_exclusive_and_one_of_groups() -> None:
    """At most one of an exclusive group; exactly one of a one_of group."""
    _err({"half_angle_deg": 1.0, "a": 1.0, "b": 2.0}, r"give at most one of a, b")
    sec = Section("g", (Key("x", KeyType.FLOAT, "x"), Key("y", KeyType.FLOAT, "y")), "g",
                  one_of=(("x", "y"),))  # fmt: skip
    assert read_section({"x": 1.0}, sec)["y"] is None
    with pytest.raises(ScenarioError, match=r"\[g\]: give exactly one of x, y$"):
        read_section({}, sec)
    with pytest.raises(ScenarioError, match=r"give exactly one of x, y \(got x, y\)"):
        read_section({"x": 1.0, "y": 2.0}, sec)


def test_missing_required_and_optional_tables() -> None:
    """A required table that is absent names its required keys; an optional one defaults."""
    with pytest.raises(ScenarioError, match=r"s.toml: missing table \[cone\]; it needs the keys "
                       r"half_angle_deg"):  # fmt: skip
        read_section(None, SEC, "s.toml")
    opt = Section("o", (Key("k", KeyType.INT, "k", default=3),), "o", required=False)
    assert read_section(None, opt) == {"k": 3}
    assert REQUIRED is SEC.key("half_angle_deg").default and SEC.key("half_angle_deg").required


def test_markdown_lists_every_key_with_unit_default_and_range() -> None:
    """The user-guide table comes from the same objects the loader uses."""
    md = schema_markdown([SEC])
    assert md.startswith("#### `[cone]`")
    assert "Rules: give at most one of `a`, `b`." in md
    assert "| `half_angle_deg` | number | deg | required | (0, 90) | half-angle |" in md
    assert ("| `rate_deg_s` | array of numbers (1 or 3) | deg/s | `[1.0, 2.0, 3.0]` | — | rate |"
            in md)
    assert "| `mode` | one of | — | `radau` | `radau`, `legendre` | mode |" in md
    assert md.count("\n| `") == len(SEC.keys)


def test_every_number_of_every_table_has_a_plausibility_range() -> None:
    """Every numeric key (number, integer, array of numbers) of every scenario table, the
    ``[closed_loop]`` ones included, states both ends of its valid range, so an absurd
    magnitude (a mass of 1e300 kg) is refused when the file is read; the shipped scenarios
    lie inside them."""
    from guidance.scenario import load_scenario
    from guidance.scenario.closed_loop import CLOSED_LOOP_SECTIONS, closed_loop_config
    from guidance.scenario.schema import KeyType
    from guidance.scenario.sections import KIND_SECTIONS

    numeric = (KeyType.FLOAT, KeyType.INT, KeyType.VECTOR)
    open_ended = [
        f"[{s.name}] {k.name}"
        for sections in (*KIND_SECTIONS.values(), CLOSED_LOOP_SECTIONS) for s in sections
        for k in s.keys if k.type in numeric and (k.minimum is None or k.maximum is None)
    ]
    assert open_ended == []
    root = Path(__file__).resolve().parents[3] / "scenarios"
    for name in ("docking_tumbling.toml", "cw_transfer.toml", "min_time_slew.toml"):
        sc = load_scenario(root / name)
        if name.startswith("docking"):
            closed_loop_config(sc)
