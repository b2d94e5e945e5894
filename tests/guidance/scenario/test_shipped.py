"""Shipped scenarios by name (:mod:`guidance.scenario.shipped`).

From a source checkout the files come from its ``scenarios/``; from an installed wheel from
the package data of ``guidance.scenario.data`` (``tests/test_wheel.py``, ``.ci/run``). The
tests compare contents, so they hold for either.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from dynamics.errors import ScenarioError
from guidance.scenario import load_scenario
from guidance.scenario.shipped import (
    resolve_scenario,
    shipped_names,
    shipped_scenario,
    shipped_scenarios,
)

ROOT = Path(__file__).resolve().parents[3]


def test_names_are_the_scenario_files() -> None:
    files = sorted((ROOT / "scenarios").glob("*.toml"))
    assert shipped_names() == tuple(p.stem for p in files)
    # The same files, whether this run imports the checkout or an installed copy.
    assert [s.path.read_bytes() for s in shipped_scenarios()] == [p.read_bytes() for p in files]
    assert all(s.description and "\n" not in s.description for s in shipped_scenarios())


@pytest.mark.parametrize("arg", ["docking_tumbling", "docking_tumbling.toml"])
def test_a_name_resolves_to_the_shipped_file(arg: str, tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # no such file here: the name is looked up
    path = resolve_scenario(arg)
    assert path.read_bytes() == (ROOT / "scenarios" / "docking_tumbling.toml").read_bytes()
    assert load_scenario(path).name == "docking_tumbling"


def test_a_path_with_a_folder_is_never_a_name(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError, match="neither a file nor a shipped scenario") as exc:
        resolve_scenario("sub/docking_tumbling")
    assert "docking_tumbling" in str(exc.value) and "cw_transfer" in str(exc.value)
    with pytest.raises(ScenarioError, match="no shipped scenario named 'x'"):
        shipped_scenario("x")


def test_scenario_error_is_a_value_error() -> None:
    with pytest.raises(ValueError):
        resolve_scenario("no_such_scenario")
