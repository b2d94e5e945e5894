"""Shipped data folders (:mod:`guidance.io.package_data`): the installed package data is
preferred, the checkout's folder is the fallback, and a broken install says so."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from guidance.io import package_data
from guidance.io.package_data import PackageDataError, copy_out, data_folder

ROOT = Path(__file__).resolve().parents[3]


def test_installed_package_data_is_preferred(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """A regular package with a data folder (what the wheel installs) is found through
    importlib.resources, not the checkout's folder of the same name."""
    pkg = tmp_path / "fake_arpo_pkg"
    (pkg / "data").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "data" / "x.toml").write_text("a = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        assert data_folder("fake_arpo_pkg.data", "scenarios") == pkg / "data"
    finally:
        sys.modules.pop("fake_arpo_pkg", None)


def test_checkout_fallback_and_broken_install(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """No data package (a source checkout): the repository folder; neither: the error."""
    (tmp_path / "scenarios").mkdir()
    monkeypatch.setattr(package_data, "_CHECKOUT", tmp_path)
    assert data_folder("guidance.scenario.no_such_data", "scenarios") == tmp_path / "scenarios"
    with pytest.raises(PackageDataError, match="missing.*reinstall"):
        data_folder("guidance.scenario.no_such_data", "no_such_folder")


def test_the_shipped_scenarios_are_the_repository_files() -> None:
    """Whichever copy this run imports (checkout or installed), the same bytes."""
    folder = data_folder("guidance.scenario.data", "scenarios")
    files = sorted((ROOT / "scenarios").glob("*.toml"))
    assert sorted(p.name for p in folder.glob("*.toml")) == [p.name for p in files]
    assert all((folder / p.name).read_bytes() == p.read_bytes() for p in files)


def test_copy_out_refuses_to_overwrite_and_leaves_no_temporary(tmp_path: Path) -> None:
    src = tmp_path / "src.toml"
    src.write_bytes(b"a = 1\n")
    dest = copy_out(src, tmp_path / "out")
    dest.write_bytes(b"edited\n")
    with pytest.raises(PackageDataError, match="exists; pass --force"):
        copy_out(src, tmp_path / "out")
    assert dest.read_bytes() == b"edited\n"
    assert copy_out(src, tmp_path / "out", force=True).read_bytes() == b"a = 1\n"
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["src.toml"]
