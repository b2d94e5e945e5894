"""``arpo examples list|copy``, ``arpo schema`` and shipped names in place of SCENARIO paths.

Run in-process (``guidance.apps.cli.main``). The shipped files are the checkout's
``scenarios/*.toml`` (the installed wheel's copy is checked by ``tests/test_wheel.py`` and
exercised by ``.ci/run``); each expectation is read from those files independently.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from guidance.apps.cli import main

tomllib = pytest.importorskip("tomllib", reason="tomllib is in the standard library from 3.11")

ROOT = Path(__file__).resolve().parents[3]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
NAMES = [p.stem for p in SCENARIOS]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def _one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def _listed(out: str) -> dict[str, list[tuple[str, str]]]:
    """``arpo examples list`` output as {group title: [(name, description), ...]}."""
    groups: dict[str, list[tuple[str, str]]] = {}
    for line in out.strip().splitlines():
        if not line.startswith(" "):
            title = line.split()[0]
            groups[title] = []
        else:
            name, description = line.strip().split(None, 1)
            groups[title].append((name, description))
    return groups


def test_list_names_every_shipped_file_with_its_description(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["examples", "list"]) == 0
    groups = _listed(capsys.readouterr().out)
    assert list(groups) == ["scenarios", "notebooks"]
    expected = []
    for path in SCENARIOS:
        table = tomllib.loads(path.read_text()).get("scenario", {})
        first = path.read_text().splitlines()[0].lstrip("#").strip()
        expected.append((path.stem, table.get("description", first)))
    assert groups["scenarios"] == expected
    titles = []
    for path in NOTEBOOKS:
        cells = json.loads(path.read_text())["cells"]
        cell = next(c for c in cells if c["cell_type"] == "markdown")
        titles.append((path.stem, "".join(cell["source"]).splitlines()[0].lstrip("# ")))
    assert groups["notebooks"] == titles
    assert groups["notebooks"][0][1].startswith("01 — Dynamics")


def test_copy_a_notebook(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["examples", "copy", "03_rendezvous_ocp", str(tmp_path)]) == 0
    src = ROOT / "notebooks" / "03_rendezvous_ocp.ipynb"
    assert (tmp_path / src.name).read_bytes() == src.read_bytes()



@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_a_copied_notebook_needs_no_checkout(path: Path) -> None:
    """No code cell reaches into the repository by a relative path: scenarios are found by
    name (``shipped_scenario``), so a notebook copied out of an installed wheel runs."""
    cells = json.loads(path.read_text())["cells"]
    code = "".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")
    assert 'Path("..")' not in code and "scenarios/" not in code


def test_copy_is_byte_exact_and_refuses_to_overwrite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dest_dir = tmp_path / "new" / "folder"
    assert main(["examples", "copy", "docking_tumbling", str(dest_dir)]) == 0
    dest = dest_dir / "docking_tumbling.toml"
    assert f"wrote {dest}" in capsys.readouterr().out
    assert dest.read_bytes() == (ROOT / "scenarios" / "docking_tumbling.toml").read_bytes()
    assert os.listdir(dest_dir) == ["docking_tumbling.toml"]  # no temporary left behind

    dest.write_text("# my edits\n")
    assert main(["examples", "copy", "docking_tumbling", str(dest_dir)]) == 2
    line = _one_error_line(capsys)
    assert str(dest) in line and "--force" in line
    assert dest.read_text() == "# my edits\n"

    assert main(["examples", "copy", "docking_tumbling", str(dest_dir), "--force"]) == 0
    assert dest.read_bytes() == (ROOT / "scenarios" / "docking_tumbling.toml").read_bytes()


def test_copy_unknown_name_or_into_a_file_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["examples", "copy", "docking_tumbing", str(tmp_path)]) == 2
    line = _one_error_line(capsys)
    assert "'docking_tumbing'" in line and all(n in line for n in NAMES)
    assert all(p.stem in line for p in NOTEBOOKS)
    assert list(tmp_path.iterdir()) == []
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert main(["examples", "copy", "cw_transfer", str(afile)]) == 2
    assert "is a file" in _one_error_line(capsys)


@pytest.mark.parametrize("command", ["solve", "nmpc", "track", "campaign"])
def test_unknown_scenario_names_the_shipped_ones(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [command, "no_such_scenario", "--out", str(tmp_path / "o")]
    if command == "campaign":
        argv += ["--runs", "1"]
    assert main(argv) == 2
    line = _one_error_line(capsys)
    assert "'no_such_scenario'" in line and all(n in line for n in NAMES)
    assert not (tmp_path / "o").exists()


def test_solve_by_name_uses_the_shipped_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``arpo solve min_time_slew`` solves scenarios/min_time_slew.toml and, without --out,
    writes to arpo-out/min_time_slew like the path form."""
    monkeypatch.chdir(tmp_path)
    assert main(["solve", "min_time_slew", "--N", "10", "--no-plots"]) == 0
    manifest = json.loads((tmp_path / "arpo-out" / "min_time_slew" / "manifest.json").read_text())
    source = Path(manifest["scenario"]["source"])
    assert source.name == "min_time_slew.toml"
    assert source.read_bytes() == (ROOT / "scenarios" / "min_time_slew.toml").read_bytes()
    assert manifest["verified"] is True


def test_an_existing_path_wins_over_a_name(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A local file called like a shipped scenario is the one read (the user's edit)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "min_time_slew.toml").write_text("not = [valid")
    assert main(["solve", "min_time_slew.toml", "--out", "o"]) == 2
    assert "min_time_slew.toml: not valid TOML" in _one_error_line(capsys)


def test_schema_prints_the_committed_reference(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    committed = (ROOT / "docs" / "scenario-schema.md").read_text()
    assert main(["schema"]) == 0
    assert capsys.readouterr().out == committed
    assert main(["schema", "--out", str(tmp_path / "schema.md")]) == 0
    assert (tmp_path / "schema.md").read_text() == committed
